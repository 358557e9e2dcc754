"""ImGui panels: small `gui_x(state)` functions over one AppState, plus the callbacks they share with scripts.

A widget never acts on the session directly: it calls a callback (`set_threshold`, `set_mode`, `handle_key`, ...)
that edits the AppState, and the session reacts to the state once per frame. Scripted sessions (`mg record
--script`) call the same callbacks, so a scripted change takes exactly the path of a user's.
"""

from __future__ import annotations

import math

import numpy as np
from imgui_bundle import imgui, implot

from app.control_ui import gui_control
from app.quality_ui import gui_quality
from app.state import (
    ANG_RANGE,
    FIGURE_LABELS,
    FIGURES,
    LIN_RANGE,
    MODE_LABELS,
    MODES,
    PC_RANGE,
    SPEED_RANGE,
    SPEED_STEPS,
    AppState,
)
from app.widgets import (
    RED,
    YELLOW,
    panel,
    panel_width,
    push_width_for_label,
    remember_panel,
    remember_rect,
    same_line_if_fits,
    wrapped_text,
)

KEYS_HELP = (
    ("Space", "pause / resume"),
    ("Left / Right", "step one frame back / forward (paused; they steer in steer mode)"),
    ("+ / -", "playback speed x0.1 .. x4"),
    ("R", "restart the walk with a new seed"),
    ("F", "camera: follow the character / free"),
    ("H", "this help"),
    ("U", "hide / show the panels"),
    ("Esc", "quit"),
    ("Mouse", "left drag orbit, right or middle drag pan, wheel zoom"),
    ("W A S D", "steer (relative to the camera; arrows too, in steer mode)"),
    ("Gamepad", "left stick steers, its deflection sets the speed"),
    ("Click", "goal mode: set the goal on the ground"),
    ("Drag", "path mode: draw the path on the ground (Ctrl + drag orbits)"),
)


# -- callbacks shared by widgets, keys and scripts --------------------------------------------------------------------
def set_threshold(state: AppState, name: str, value: float) -> None:
    lo, hi = {"pc": PC_RANGE, "lin": LIN_RANGE, "ang": ANG_RANGE}[name]
    value = float(min(max(value, lo), hi))
    if getattr(state, name) != value:
        setattr(state, name, value)
        state.graph_params_version += 1


def set_mode(state: AppState, mode: str) -> None:
    if mode not in MODES:
        raise ValueError(f"unknown mode {mode!r}; modes are {', '.join(MODES)}")
    if state.mode != mode:
        state.mode = mode
        state.graph_params_version += 1


def set_figure(state: AppState, figure: str) -> None:
    if figure not in FIGURES:
        raise ValueError(f"unknown figure {figure!r}; figures are {', '.join(FIGURES)}")
    state.figure = figure


def set_speed(state: AppState, speed: float) -> None:
    state.speed = float(min(max(speed, SPEED_RANGE[0]), SPEED_RANGE[1]))


def change_speed(state: AppState, direction: int) -> None:
    """One step up or down the speed ladder (the +/- keys)."""
    steps = np.array(SPEED_STEPS)
    i = int(np.argmin(np.abs(steps - state.speed)))
    set_speed(state, steps[min(max(i + direction, 0), len(steps) - 1)])


def restart(state: AppState, seed: int | None = None) -> None:
    state.seed = state.seed + 1 if seed is None else int(seed)
    state.restart_request = True


KEY_NAMES = ("space", "left", "right", "+", "-", "r", "f", "h", "u", "escape")   # handle_key's names


def handle_key(state: AppState, key: str) -> None:
    """A key by name: "space", "left", "right", "+", "-", "r", "f", "h", "u", "escape"."""
    if key == "space":
        state.paused = not state.paused
    elif key in ("left", "right"):
        state.paused = True
        state.step_request += 1 if key == "right" else -1
    elif key == "+":
        change_speed(state, +1)
    elif key == "-":
        change_speed(state, -1)
    elif key == "r":
        restart(state)
    elif key == "f":
        state.follow = not state.follow
    elif key == "h":
        state.show_help = not state.show_help
    elif key == "u":
        state.show_ui = not state.show_ui
    elif key == "escape":
        state.quit_request = True


# -- panels ---------------------------------------------------------------------------------------------------------
def gui_data(state: AppState) -> None:
    if panel("Data", 10, 10, state=state):
        wrapped_text(f"folder: {_shown_folder(state.folder)}")
        wrapped_text(f"clips: {len(state.clip_names)}    frames: {state.n_frames}    fps: {state.fps:g}")
        if len(state.group_ids) > 1:
            idx = state.group_ids.index(state.group_id) if state.group_id in state.group_ids else 0
            changed, idx = imgui.combo("skeleton", idx, state.group_labels)
            if changed:
                state.group_request = state.group_ids[idx]
        else:
            wrapped_text(f"skeleton group: {state.group_id}")
        scales = sorted(set(round(s, 6) for s in state.unit_scale_m))
        wrapped_text("unit scale: " + ", ".join(f"{s:g} m/unit" for s in scales))
        wrapped_text(f"body mass: {state.body_mass_kg:g} kg")
        if state.load_errors:
            wrapped_text(f"{len(state.load_errors)} files skipped", RED)
            if imgui.is_item_hovered():
                imgui.set_tooltip("\n".join(state.load_errors[:20]))
        if state.clip_names and imgui.tree_node("clip list"):
            for name in state.clip_names:
                imgui.bullet_text(name)
            imgui.tree_pop()
    imgui.end()


def gui_graph(state: AppState) -> None:
    if panel("Graph", 10, 190, state=state, below="Data"):
        for mode in MODES:
            if imgui.radio_button(MODE_LABELS[mode], state.mode == mode):
                set_mode(state, mode)
            imgui.same_line()
        imgui.new_line()
        uses_pc = state.mode in ("pointcloud", "hybrid")
        uses_mom = state.mode in ("momentum", "hybrid")
        push_width_for_label("ang (kg·m²/s)")
        imgui.begin_disabled(not uses_pc)
        changed, v = imgui.slider_float("pc (m²)", state.pc, *PC_RANGE, "%.4f", imgui.SliderFlags_.logarithmic)
        remember_rect(state, "pc")
        if changed:
            set_threshold(state, "pc", v)
        imgui.end_disabled()
        imgui.begin_disabled(not uses_mom)
        changed, v = imgui.slider_float("lin (kg·m/s)", state.lin, *LIN_RANGE, "%.1f")
        remember_rect(state, "lin")
        if changed:
            set_threshold(state, "lin", v)
        changed, v = imgui.slider_float("ang (kg·m²/s)", state.ang, *ANG_RANGE, "%.2f")
        remember_rect(state, "ang")
        if changed:
            set_threshold(state, "ang", v)
        imgui.end_disabled()
        imgui.pop_item_width()
        imgui.separator()
        s = state.graph_stats
        if state.graph_building:
            imgui.text_colored(YELLOW, "rebuilding graph ...")
        if s:
            wrapped_text(f"nodes {s.get('nodes', 0)}    edges {s.get('edges', 0)}    "
                  f"transitions {s.get('transitions', 0)}")
            wrapped_text(f"density {_fmt(s.get('density_report'))} (report)   "
                  f"{_fmt(s.get('density_directed'))} (directed)")
            if imgui.is_item_hovered():
                imgui.set_tooltip("report: 2|E| / (|V|(|V|-1));  directed: |E| / (|V|(|V|-1)), as networkx")
            cov = s.get("coverage", float("nan"))
            wrapped_text(f"coverage {_fmt(cov, '.1%')} of frames")
        if state.graph_message:
            wrapped_text(state.graph_message, YELLOW)
    imgui.end()


def gui_live(state: AppState, viewport_w: float) -> None:
    if panel("Live", viewport_w - panel_width() - 10, 10, state=state):
        wrapped_text(f"clip: {state.current_clip}   frame {state.current_frame}")
        if state.blending:
            imgui.text_colored(YELLOW, "playing a transition blend")
        else:
            imgui.text("playing the clip")
        wrapped_text(f"transitions taken: {state.n_transitions}    walk time {state.walk_time_s:.1f} s")
        t = state.last_transition
        matching = state.method == "matching"   # its log's D is the match cost (feature units), lin/ang the jumps
        unit = "" if matching else " m²"
        if t:
            wrapped_text(f"last: {'cost' if matching else 'D'} {t['D']:.4f}{unit}  lin {t['lin']:.1f}  "
                         f"ang {t['ang']:.2f}")
        else:
            wrapped_text("last: none yet")
        what = "average match cost" if matching else "average transition distance"
        wrapped_text(f"{what}: {_fmt(state.avg_distance, '.5f')}{unit}")
        gui_avg_plot(state)
        gui_quality(state)
        imgui.separator()
        wrapped_text(f"speed x{state.speed:g}" + ("   PAUSED" if state.paused else "")
              + ("   follow" if state.follow else "   free camera"))
        changed, v = imgui.slider_float("speed", state.speed, *SPEED_RANGE, "x%.2f", imgui.SliderFlags_.logarithmic)
        if changed:
            set_speed(state, v)
        if imgui.button("restart (R)"):
            restart(state)
        imgui.same_line()
        if imgui.button("resume" if state.paused else "pause"):
            handle_key(state, "space")
        gui_overlays(state)
    imgui.end()


def avg_plot_limits(xs: np.ndarray, ys: np.ndarray) -> tuple[float, float, float, float]:
    """(x0, x1, y0, y1) axes of the average-distance plot: the whole series with a margin, so the curve is never cut
    off (ImPlot's auto-fit lags the data and let the curve run out of the plot)."""
    finite = np.isfinite(ys)
    if not finite.any():
        return 0.0, 1.0, 0.0, 1.0
    lo, hi = float(ys[finite].min()), float(ys[finite].max())
    pad = 0.08 * (hi - lo) if hi > lo else max(0.1 * abs(hi), 1e-4)
    x0 = float(xs[0])
    return x0, max(float(xs[-1]), x0 + 1.0), lo - pad, hi + pad


def gui_avg_plot(state: AppState) -> None:
    """The average transition distance over walk time; its axes follow the data every frame."""
    xs, ys = state.avg_history.view()
    x0, x1, y0, y1 = avg_plot_limits(xs, ys)
    # Shorter on short displays, so that the Live panel still fits (a 640x360 recording lays out 450 px high).
    height = float(np.clip(imgui.get_io().display_size.y - 370, 70, 130))
    if implot.begin_plot("##avg", imgui.ImVec2(-1, height), implot.Flags_.no_legend):   # one line: no legend
        # A short plot keeps its tick labels and drops the axis titles (the line above the plot names it).
        titles = ("walk time (s)", "avg D (m²)") if height >= 100 else ("", "")
        implot.setup_axes(*titles)
        implot.setup_axis_limits(implot.ImAxis_.x1, x0, x1, implot.Cond_.always)
        implot.setup_axis_limits(implot.ImAxis_.y1, y0, y1, implot.Cond_.always)
        # Few enough y ticks for their labels never to overlap (ImPlot's own crowd a short plot).
        ticks = np.linspace(y0, y1, max(2, min(5, int(height // 32))) + 2)[1:-1]
        implot.setup_axis_ticks(implot.ImAxis_.y1, ticks.tolist(), [f"{v:.3g}" for v in ticks])
        if len(xs):
            implot.plot_line("avg D", np.ascontiguousarray(xs), np.ascontiguousarray(ys))
        lim = implot.get_plot_limits()
        state.avg_plot_limits = (lim.x.min, lim.x.max, lim.y.min, lim.y.max)
        implot.end_plot()


def gui_overlays(state: AppState) -> None:
    for i, (label, name) in enumerate((("COM", "show_com"), ("p, L arrows", "show_momentum"), ("trail", "show_trail"),
                                       ("transitions", "show_markers"), ("tint blends", "show_blend_tint"))):
        if i:
            same_line_if_fits(label)
        _, value = imgui.checkbox(label, getattr(state, name))
        setattr(state, name, value)
        if name == "show_blend_tint" and imgui.is_item_hovered():
            imgui.set_tooltip("tint the character yellow while a transition blend plays")
    _, state.show_heatmap = imgui.checkbox("distance matrix", state.show_heatmap)
    if imgui.is_item_hovered():
        imgui.set_tooltip("the distance matrix of the current clip pair, with the graph's transitions")
    imgui.text("figure:")
    for figure in FIGURES:
        same_line_if_fits(FIGURE_LABELS[figure])
        if imgui.radio_button(FIGURE_LABELS[figure], state.figure == figure):
            set_figure(state, figure)
    if state.show_momentum:
        imgui.text_colored(imgui.ImVec4(0.15, 0.85, 0.35, 1), f"p: 1 m = {1 / state.p_scale_m:g} kg·m/s")
        same_line_if_fits(f"L: 1 m = {1 / state.l_scale_m:g} kg·m²/s")
        imgui.text_colored(imgui.ImVec4(0.85, 0.25, 0.85, 1), f"L: 1 m = {1 / state.l_scale_m:g} kg·m²/s")


def gui_help(state: AppState, viewport_w: float, viewport_h: float) -> None:
    if not state.show_help:
        return
    imgui.set_next_window_pos(imgui.ImVec2(viewport_w / 2, viewport_h / 2), imgui.Cond_.always, imgui.ImVec2(0.5, 0.5))
    flags = imgui.WindowFlags_.always_auto_resize | imgui.WindowFlags_.no_collapse
    expanded, opened = imgui.begin("Help (H)", True, flags)
    if expanded:
        for key, what in KEYS_HELP:
            imgui.text(f"{key:<14}{what}")
    imgui.end()
    if opened is False:
        state.show_help = False


def gui_status(state: AppState, viewport_w: float, viewport_h: float) -> None:
    """Loading progress and errors, centred at the bottom; frame time breakdown in the corner."""
    if state.loading or state.error_message:
        imgui.set_next_window_pos(imgui.ImVec2(viewport_w / 2, viewport_h - 20), imgui.Cond_.always,
                                  imgui.ImVec2(0.5, 1.0))
        imgui.set_next_window_size(imgui.ImVec2(min(560, viewport_w - 20), 0))
        flags = imgui.WindowFlags_.no_title_bar | imgui.WindowFlags_.no_resize | imgui.WindowFlags_.no_move
        imgui.begin("##status", None, flags)
        remember_panel(state, "##status")
        if state.loading:
            wrapped_text(state.load_message or "loading ...")
            imgui.progress_bar(state.load_progress, imgui.ImVec2(-1, 0), f"{state.load_progress:.0%}")
        if state.error_message:
            wrapped_text(state.error_message, RED)
        imgui.end()
    if state.frame_ms:
        imgui.set_next_window_pos(imgui.ImVec2(viewport_w - 10, viewport_h - 10), imgui.Cond_.always,
                                  imgui.ImVec2(1.0, 1.0))
        flags = (imgui.WindowFlags_.no_title_bar | imgui.WindowFlags_.always_auto_resize
                 | imgui.WindowFlags_.no_inputs | imgui.WindowFlags_.no_background)
        imgui.begin("##timing", None, flags)
        parts = "  ".join(f"{k} {v:.1f}" for k, v in state.frame_ms.items())
        imgui.text(f"{state.fps_measured:.0f} fps   ms: {parts}")
        imgui.end()


def gui_heatmap(state: AppState, heatmap) -> None:
    """The distance matrix of the current clip pair (rows: the current clip) with the graph's transitions marked."""
    if heatmap is None or not state.show_heatmap:
        return
    values, marks_x, marks_y, title = heatmap
    y = max(10.0, min(470.0, imgui.get_io().display_size.y - 260))
    if panel("Distance matrix", 10, y, 250, state=state):
        wrapped_text(title)
        implot.push_colormap(implot.Colormap_.viridis)
        if implot.begin_plot("##heat", imgui.ImVec2(-1, -1), implot.Flags_.no_legend):
            n_rows, n_cols = values.shape
            flags = implot.AxisFlags_.no_grid_lines
            implot.setup_axes("to frame", "from frame", flags, flags)
            implot.plot_heatmap("D", values, 0.0, float(np.nanpercentile(values, 95)) if values.size else 1.0, "",
                                implot.Point(0, 0), implot.Point(n_cols, n_rows))
            if len(marks_x):
                implot.plot_scatter("transitions", np.ascontiguousarray(marks_x, np.float64),
                                    np.ascontiguousarray(marks_y, np.float64))
            implot.end_plot()
        implot.pop_colormap()
    imgui.end()


def draw_ui(state: AppState, viewport_w: float, viewport_h: float, heatmap=None) -> None:
    """Every panel, in order. Call between imgui.new_frame() and imgui.render()."""
    if state.show_ui:
        gui_data(state)
        gui_graph(state)
        gui_live(state, viewport_w)
        gui_control(state, viewport_w)
        gui_heatmap(state, heatmap)
    gui_help(state, viewport_w, viewport_h)
    gui_status(state, viewport_w, viewport_h)


def _fmt(x, spec: str = ".4f") -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, spec)


def _shown_folder(folder: str) -> str:
    """The data folder as the Data panel shows it: the built-in set by name (its absolute place differs from one
    install to the next, and a README figure must not depend on it), any other folder as given."""
    from pathlib import Path

    from mgcore.base.resources import default_data_dir

    try:
        if folder and Path(folder).resolve() == default_data_dir().resolve():
            return "the built-in clips (assets/clips)"
    except OSError:
        pass
    return folder
