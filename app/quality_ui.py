"""The Live panel's quality lines: the walk's foot skate and continuity (mgcore.physics.quality numbers, measured by the
session's background thread, app/live_quality.py), as text. Nothing is computed here."""

from __future__ import annotations

from imgui_bundle import imgui

from app.state import AppState
from app.widgets import YELLOW, wrapped_text

# (label, key) of the continuity ratios: mean per-transition max over the source clips' p99 (1 = as in the data).
RATIOS = (("root", "root_dv_transition_ratio"), ("COM", "com_dv_transition_ratio"),
          ("p", "lin_jump_transition_ratio"), ("L", "ang_jump_transition_ratio"))


def _f(x, spec: str) -> str:
    return "-" if x is None else format(x, spec)


def quality_lines(q: dict) -> list[tuple[str, bool]]:
    """(text, warn) lines for a quality dict of mgcore.physics.quality.measure_walk (+ seconds, transitions_per_s)."""
    if not q:
        return [("quality: measuring ...", False)]
    skate, src = q.get("foot_skate_m_s"), q.get("source_foot_skate_m_s")
    ratio = q.get("foot_skate_ratio")
    lines = [(f"quality, last {q.get('seconds', 0):.0f} s: {q.get('transitions', 0)} transitions "
              f"({_f(q.get('transitions_per_s'), '.2f')}/s)", False),
             (f"foot skate {_f(skate, '.3f')} m/s, blends {_f(q.get('foot_skate_blend_m_s'), '.3f')}, "
              f"source {_f(src, '.3f')}" + (f" ({ratio:.1f}x)" if ratio is not None else ""),
              ratio is not None and ratio > 1.3)]
    parts = [f"{label} {q[key]:.2f}" for label, key in RATIOS if q.get(key) is not None]
    if parts:
        lines.append(("jumps / source p99: " + "  ".join(parts), False))
    return lines


def gui_quality(state: AppState) -> None:
    """Call inside the Live panel."""
    for text, warn in quality_lines(state.quality):
        wrapped_text(text, YELLOW if warn else None)
    if imgui.is_item_hovered():
        imgui.set_tooltip("mgcore.physics.quality (METHOD.md §7): MANN foot skate (m/s), mean over frames and feet; "
                          "jumps are the mean per-transition max of root/COM |dv| and momentum |dp|, |dL| over the "
                          "source clips' p99")
