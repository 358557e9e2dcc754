"""The answer first: docs/experiment.md's opening screen (per data set, the three-way verdicts, the calibration and the
figure) and the power section of a sweep's summary.md, from mgcore.study.power."""

from __future__ import annotations

import math

from mgcore.study.levels import DELTA
from mgcore.study.levels import INCONCLUSIVE as INCONCLUSIVE_KIND
from mgcore.study.power import INJECTED, PAIRS, STUDY_METRICS, Study

ANSWER_PAIRS = (("hybrid", "pointcloud"), ("hybrid", "random"), ("momentum", "pointcloud"), ("force", "pointcloud"),
                ("random", "pointcloud"))


def _pct(v) -> str:
    return "—" if v is None or not math.isfinite(v) else f"{100 * v:.0f} %"


def cell(st: Study | None, a: str, b: str, metric: str, robust: bool = False) -> str:
    """'**lower** at 12/15 (−29 %, MDE 5 %)', '**inconclusive**, MDE 36 % (…)', '—'."""
    if st is None:
        return "—"
    c = st.get(a, b, metric, robust=robust)
    if c is None or c.summary.n == 0:
        return "—"
    s = c.summary
    k = s.counts
    tail = f"{100 * s.median_effect:+.0f} %, MDE {_pct(s.median_mde)}"
    if s.kind == "inconclusive":
        extra = f"; ↓{k['lower']} ↑{k['higher']} of {s.n}" if k["lower"] or k["higher"] else ""
        return f"**inconclusive** ({tail}{extra})"
    if s.kind == "equivalent":
        return f"**equivalent** within ±{100 * DELTA:.0f} % at {k['equivalent']}/{s.n} ({tail})"
    if s.kind == "mixed":
        return f"**mixed**: ↓{k['lower']} ↑{k['higher']} of {s.n} ({tail})"
    return f"**{s.kind}** at {k[s.kind]}/{s.n} ({tail})"


def answer_lines(studies: dict[str, Study | None], metrics=tuple(STUDY_METRICS), pairs=ANSWER_PAIRS) -> list[str]:
    """The verdict table: a row per comparison and metric, per data set the verdict on these graphs (paired walks)
    and the verdict robust to which graph a filter of that strength happens to give."""
    names = list(studies)
    lines = ["| comparison | outcome | " + " | ".join(f"{n}: these graphs | {n}: robust" for n in names) + " |",
             "|---|---|" + "---|---|" * len(names)]
    for a, b in pairs:
        for m in metrics:
            cells = [f"{cell(studies[n], a, b, m)} | {cell(studies[n], a, b, m, robust=True)}" for n in names]
            if all(c.startswith("— |") for c in cells):
                continue
            lines.append(f"| {a} vs {b} | {STUDY_METRICS[m]} | " + " | ".join(cells) + " |")
    return lines


SHORT = {"walk_mean_D": "mean D", "foot_skate_m_s": "foot skate", "com_dv_ratio": "COM Δv jump",
         "ang_jump_ratio": "ΔL jump", "speed_mismatch_m_s": "speed mismatch"}


def short(st: Study | None, a: str, b: str, metric: str, robust: bool) -> str:
    """'lower −29 %', 'inconclusive (MDE 36 %)', 'mixed 12↓2↑', '—'."""
    return _short_pair(st.get(a, b, metric, robust=robust) if st is not None else None)


def compact_lines(studies: dict[str, Study | None], a: str, b: str, metrics=tuple(STUDY_METRICS)) -> list[str]:
    """One row per data set, one column per outcome: 'these graphs · robust' verdicts of a against b."""
    lines = ["| data set | " + " | ".join(SHORT[m] for m in metrics) + " |", "|---|" + "---|" * len(metrics)]
    for n, st in studies.items():
        cells = [f"{short(st, a, b, m, False)} · {short(st, a, b, m, True)}" for m in metrics]
        lines.append(f"| {n} | " + " | ".join(cells) + " |")
    return lines


def held_out_lines(studies: dict[str, Study | None], metrics=tuple(STUDY_METRICS)) -> list[str]:
    """Hybrid against point cloud with each front's thresholds chosen on the even clips' graphs and scored on the odd
    clips' graphs (mgcore.study.power.held_out_clips): one row per data set."""
    lines = ["| data set | " + " | ".join(SHORT[m] for m in metrics) + " |", "|---|" + "---|" * len(metrics)]
    for n, st in studies.items():
        ho = st.evaluation.held_out if st is not None else None
        if ho is None:
            continue
        cells = []
        for m in metrics:
            c, r = ho.comparisons.get(m), ho.robust.get(m)
            cells.append(f"{_short_pair(c)} · {_short_pair(r)}")
        lines.append(f"| {n} | " + " | ".join(cells) + " |")
    return lines


def _short_pair(c) -> str:
    if c is None or c.summary.n == 0:
        return "—"
    s = c.summary
    if s.kind == INCONCLUSIVE_KIND:
        return f"inconclusive (MDE {_pct(s.median_mde)})"
    if s.kind == "mixed":
        return f"mixed {s.counts['lower']}↓{s.counts['higher']}↑"
    return f"**{s.kind}** {100 * s.median_effect:+.0f} %"


def calibration_lines(studies: dict[str, Study | None], metrics=tuple(STUDY_METRICS)) -> list[str]:
    """Per data set and outcome: A/A 'no difference' rate, injected 0.8× 'lower' rate, MDE, the random control's
    realization spread and the robust MDE."""
    lines = ["| data set | outcome | A/A: no difference | injected 0.8×: lower | MDE (these graphs) | two random "
             "controls: no difference | graph-realization sd | MDE (robust) |", "|---|---|---|---|---|---|---|---|"]
    for n, st in studies.items():
        if st is None:
            continue
        cal = st.calibration
        for m in metrics:
            if m not in cal.aa:
                continue
            aa, inj, rr = cal.aa[m], cal.injected[m], cal.aa_random.get(m)
            lines.append(f"| {n} | {STUDY_METRICS[m]} | {aa[0]}/{aa[1]} ({_pct(aa[0] / aa[1])}) | {inj[0]}/{inj[1]} "
                         f"({_pct(inj[0] / inj[1])}) | {_pct(cal.mde.get(m))} | "
                         + (f"{rr[0]}/{rr[1]} ({_pct(rr[0] / rr[1])})" if rr else "—")
                         + f" | {_pct(cal.realization_sd.get(m))} | {_pct(cal.mde_robust.get(m))} |")
    return lines


def headline(name: str, st: Study | None) -> str:
    """One sentence per data set: hybrid against point cloud and against the random control on mean transition D."""
    if st is None:
        return f"- **{name}**: no power analysis (no fine grids or evaluation walks)."

    def word(a, b, robust):
        c = st.get(a, b, "walk_mean_D", robust=robust)
        if c is None or c.summary.n == 0:
            return "not measurable"
        s = c.summary
        if s.kind == "inconclusive":
            return f"inconclusive (median {100 * s.median_effect:+.0f} %, MDE {_pct(s.median_mde)})"
        return f"{s.kind} (median {100 * s.median_effect:+.0f} %)"

    return (f"- **{name}**: hybrid vs point cloud on mean transition D — on these graphs "
            f"{word('hybrid', 'pointcloud', False)}, robust to the graph realization "
            f"{word('hybrid', 'pointcloud', True)}; hybrid vs the random control of equal strength — "
            f"{word('hybrid', 'random', False)} / robust {word('hybrid', 'random', True)}.")


METHOD_LINES = [
    f"How to read it. Every arm (a metric's graphs, or the random control of equal strength) has a front: at each "
    "coverage level 0.05…0.95, its graph of lowest value among those covering at least that share of the frames, "
    "chosen on the sweep's 10 selection walks per graph. Each front graph is then scored on 200 fresh evaluation walks "
    "of 60 s whose seeds (and so start nodes) are the same for every arm (common random numbers), disjoint from the "
    "selection seeds. At each level the two arms' walks are paired by seed and compared on the log ratio of their "
    "means (mgcore/study/levels.py): **lower / higher** only where significant after Holm's correction across the "
    f"levels (α = 0.05); **equivalent** where two one-sided tests put the ratio within ±{100 * DELTA:.0f} %; otherwise "
    "**inconclusive**, with the minimum detectable effect at 80 % power (MDE). A comparison's verdict is the "
    "majority of its levels (lower/higher at more than half and none the other way; both ways: mixed). "
    "*These graphs*: the walk-to-walk variance only — what holds for the graphs this data gives. *Robust*: adds the "
    "variance of which graph a filter of given strength happens to give, measured by the random control with three "
    "seeds (its own graphs, its own selection): a difference no larger than what two equally strong random filters "
    "show is not attributed to a metric.",
    "",
    f"Calibration (run inside every sweep, METHOD.md §12): *A/A* — each arm's front graphs against themselves on the "
    f"other half of the evaluation walks (expected: no difference at ≥ 95 % of levels); *injected* — the same with one "
    f"half's values × {INJECTED:g} (every transition distance 20 % lower; expected: lower at most levels; half the "
    "walks of a real comparison, so a lower bound on its power); *two random controls* — the control with seed 1 "
    "and 2 against seed 0 on the walks alone: where it fails, equally strong filters really differ, by the "
    "graph-realization sd, and only the robust verdicts account for it.",
]


def power_markdown(st: Study | None, heading: str = "##") -> str:
    """The power section of a sweep's summary.md."""
    if st is None:
        return ""
    lines = [f"{heading} The answer with power: fronts scored on common evaluation walks", "", *METHOD_LINES, "",
             *answer_lines({"this data": st}, pairs=PAIRS), "", f"{heading}# Calibration", "",
             *calibration_lines({"this data": st}), ""]
    return "\n".join(lines) + "\n"
