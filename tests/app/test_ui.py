"""app/ui.py, app/state.py, app/session.py and app/imgui_renderer.py: ImGui panels drawn headless on EGL and driven by
synthetic ImGui input, the UI callbacks, and the walk session that reacts to them (graph rebuilds, steps, restarts)."""

from __future__ import annotations

import time

import numpy as np
import pytest
from gl_helpers import gl_ctx_fixture, read_rgb, release_fbo  # noqa: F401

from app import ui
from app.state import PC_RANGE, AppState, ScrollingBuffer

W, H = 1280, 720


@pytest.fixture(scope="module")
def games105_data(shared_bvh):
    from app.loader import load_data
    from mgcore.pipeline import Options

    return load_data(shared_bvh / "games105", Options(fps=30, use_cache=False))


@pytest.fixture
def imgui_frame(gl_ctx):
    """A fresh ImGui + ImPlot context with our renderer; yields draw(state) -> RGB image of one UI frame."""
    from imgui_bundle import imgui, implot

    from app.imgui_renderer import ImGuiRenderer

    imgui.create_context()
    implot.create_context()
    io = imgui.get_io()
    io.set_ini_filename(None)
    io.display_size = (W, H)
    io.delta_time = 1.0 / 60.0
    renderer = ImGuiRenderer(gl_ctx)
    fbo = gl_ctx.simple_framebuffer((W, H))

    def draw(state: AppState, heatmap=None) -> np.ndarray:
        imgui.new_frame()
        ui.draw_ui(state, W, H, heatmap)
        imgui.render()
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 1.0)
        renderer.render(imgui.get_draw_data(), fbo)
        return read_rgb(fbo, W, H)

    yield draw
    renderer.release()
    release_fbo(gl_ctx, fbo)
    implot.destroy_context()
    imgui.destroy_context()


def _drag(draw, state, name: str, to_fraction: float, steps: int = 4) -> None:
    """Press on the slider bar `name`, move to `to_fraction` of its width, release: one ImGui frame per event."""
    from imgui_bundle import imgui

    io = imgui.get_io()
    x0, y0, x1, y1 = state.widget_rects[name]
    y = (y0 + y1) / 2
    start = x0 + 0.5 * (x1 - x0)
    io.add_mouse_pos_event(start, y)
    draw(state)
    io.add_mouse_button_event(0, True)
    draw(state)
    for k in range(1, steps + 1):
        io.add_mouse_pos_event(start + (x0 + to_fraction * (x1 - x0) - start) * k / steps, y)
        draw(state)
    io.add_mouse_button_event(0, False)
    draw(state)


# -- renderer and panels ---------------------------------------------------------------------------------------------
def test_panels_are_drawn_and_the_font_atlas_is_uploaded(imgui_frame):
    from imgui_bundle import imgui

    state = AppState(folder="/data", clip_names=["a", "b"], n_frames=100, graph_stats={"nodes": 3, "edges": 4})
    img = imgui_frame(state)
    img = imgui_frame(state)   # second frame: windows have their size
    assert (img.sum(-1) > 30).mean() > 0.05, "panel backgrounds and text cover part of the frame"
    assert (img[:, W // 2 - 100:W // 2 + 100].sum(-1) > 30).mean() < 0.05, "the middle stays free for the scene"
    textures = list(imgui.get_platform_io().textures)
    assert textures and all(t.status == imgui.ImTextureStatus.ok for t in textures)
    assert {"pc", "lin", "ang"} <= set(state.widget_rects)


def test_help_overlay_toggles_with_h(imgui_frame):
    state = AppState()
    imgui_frame(state)
    without = imgui_frame(state)
    ui.handle_key(state, "h")
    imgui_frame(state)
    with_help = imgui_frame(state)
    centre = (slice(H // 2 - 40, H // 2 + 40), slice(W // 2 - 100, W // 2 + 100))
    assert np.abs(with_help[centre].astype(int) - without[centre].astype(int)).sum() > 1000


def test_dragging_the_pc_slider_changes_the_threshold_and_the_graph_stats(imgui_frame, games105_data):
    from app.session import WalkSession

    state = AppState(mode="pointcloud", pc=0.003)
    session = WalkSession(state, games105_data, threaded=False)
    before = dict(state.graph_stats)
    imgui_frame(state)
    imgui_frame(state)
    version = state.graph_params_version
    _drag(imgui_frame, state, "pc", 0.95)
    assert state.pc > 0.03 and state.graph_params_version > version
    assert PC_RANGE[0] <= state.pc <= PC_RANGE[1]
    session.update(1 / 60)
    assert state.graph_stats_version == state.graph_params_version
    assert state.graph_stats["transitions"] > before["transitions"]
    assert state.graph_stats["nodes"] != before["nodes"]
    session.close()


def test_dragging_lin_left_shrinks_the_hybrid_graph(imgui_frame, games105_data):
    from app.session import WalkSession

    state = AppState(mode="hybrid", pc=0.02, lin=100.0, ang=20.0)
    session = WalkSession(state, games105_data, threaded=False)
    before = state.graph_stats["transitions"]
    imgui_frame(state)
    imgui_frame(state)
    _drag(imgui_frame, state, "lin", 0.1)
    assert state.lin < 30
    session.update(1 / 60)
    assert state.graph_stats["transitions"] < before
    session.close()


# -- callbacks ------------------------------------------------------------------------------------------------------
def test_keys_and_callbacks_edit_the_state():
    s = AppState()
    ui.handle_key(s, "space")
    assert s.paused
    ui.handle_key(s, "right")
    ui.handle_key(s, "right")
    ui.handle_key(s, "left")
    assert s.step_request == 1
    ui.handle_key(s, "+")
    assert s.speed == 1.5
    for _ in range(20):
        ui.handle_key(s, "-")
    assert s.speed == 0.1
    for _ in range(20):
        ui.handle_key(s, "+")
    assert s.speed == 4.0
    seed = s.seed
    ui.handle_key(s, "r")
    assert s.restart_request and s.seed == seed + 1
    ui.handle_key(s, "f")
    assert not s.follow
    ui.handle_key(s, "escape")
    assert s.quit_request
    v = s.graph_params_version
    ui.set_threshold(s, "lin", 1e9)
    assert s.lin == 150.0 and s.graph_params_version == v + 1
    ui.set_threshold(s, "lin", 150.0)   # no change, no rebuild
    assert s.graph_params_version == v + 1
    with pytest.raises(ValueError):
        ui.set_mode(s, "nonsense")


def test_scrolling_buffer_keeps_the_newest_points_in_order():
    buf = ScrollingBuffer(capacity=5)
    for i in range(8):
        buf.append(i, 10 * i)
    xs, ys = buf.view()
    assert xs.tolist() == [3, 4, 5, 6, 7] and ys.tolist() == [30, 40, 50, 60, 70]


# -- the walk session -------------------------------------------------------------------------------------------------
def test_session_advances_by_wall_time_at_the_motion_fps(games105_data):
    from app.session import WalkSession

    state = AppState()
    session = WalkSession(state, games105_data, threaded=False)
    start = session.frame_index
    for _ in range(60):          # one second at 60 Hz rendering
        session.update(1 / 60)
    assert session.frame_index - start == pytest.approx(30, abs=1)
    state.speed = 2.0
    for _ in range(30):          # half a second at double speed
        session.update(1 / 60)
    assert session.frame_index - start == pytest.approx(60, abs=1)
    session.close()


def test_pause_and_single_steps_back_and_forward(games105_data):
    from app.session import WalkSession

    state = AppState()
    session = WalkSession(state, games105_data, threaded=False)
    for _ in range(20):
        session.update(1 / 30)
    ui.handle_key(state, "space")
    shown = session.scene_frame().joint_pos_m.copy()
    index = session.frame_index
    session.update(1.0)
    assert session.frame_index == index   # paused: time does not move it
    for _ in range(3):
        ui.handle_key(state, "left")
    session.update(0.0)
    assert session.frame_index == index - 3
    for _ in range(3):
        ui.handle_key(state, "right")
    session.update(0.0)
    assert session.frame_index == index
    np.testing.assert_array_equal(session.scene_frame().joint_pos_m, shown)   # replayed, not re-walked
    session.close()


def test_threshold_change_keeps_the_character_moving_without_a_jump(games105_data):
    from app.session import WalkSession

    state = AppState(mode="hybrid", pc=0.015, lin=50.0, ang=7.5)
    session = WalkSession(state, games105_data, threaded=False)
    roots = []
    for i in range(240):
        if i == 60:
            ui.set_threshold(state, "pc", 0.004)
        if i == 120:
            ui.set_mode(state, "momentum")
        session.update(1 / 30)
        roots.append(session.camera_focus())
    steps = np.linalg.norm(np.diff(np.array(roots)[:, [0, 2]], axis=0), axis=1)
    assert steps.max() < 0.25, "no root jump (metres per frame)"
    assert (steps > 1e-4).mean() > 0.5, "the character keeps moving"
    session.close()


def test_thresholds_that_leave_no_graph_play_the_clip_straight_through(games105_data):
    from app.session import WalkSession

    state = AppState(mode="momentum", lin=0.0, ang=0.0)
    session = WalkSession(state, games105_data, threaded=False)
    assert state.graph_stats["nodes"] == 0
    assert "straight through" in state.graph_message
    first = session.scene_frame().joint_pos_m.copy()
    for _ in range(10):
        session.update(1 / 30)
    assert np.abs(session.scene_frame().joint_pos_m - first).max() > 1e-3
    assert state.n_transitions == 0
    session.close()


def test_threaded_rebuild_reaches_the_ui_within_a_few_frames(games105_data):
    from app.session import WalkSession

    state = AppState(mode="pointcloud", pc=0.005)
    session = WalkSession(state, games105_data, threaded=True)
    before = state.graph_stats["transitions"]
    ui.set_threshold(state, "pc", 0.03)
    t0 = time.perf_counter()
    while state.graph_stats_version != state.graph_params_version and time.perf_counter() - t0 < 2.0:
        session.update(1 / 60)
        time.sleep(0.005)
    assert state.graph_stats_version == state.graph_params_version, "the stats never updated"
    assert state.graph_stats["transitions"] > before
    session.close()


def test_live_average_is_the_mean_distance_of_the_transitions_taken(games105_data):
    from app.session import LiveAverager, WalkSession, average_transition_distance

    state = AppState(pc=0.02, lin=100.0, ang=20.0)
    session = WalkSession(state, games105_data, threaded=False)
    for _ in range(300):
        session.update(1 / 30)
    # The transitions shown so far (with footskate cleanup the walk, and its log, run up to ~0.8 s ahead).
    records = [r for r in session.walker.transitions if r.frame <= session.frame_index]
    assert len(records) > 0 and state.n_transitions == len(records)
    assert state.avg_distance == pytest.approx(np.mean([r.D for r in records]))
    assert state.avg_history.n > 0
    live = LiveAverager(lambda: records, interval_s=0.01)
    time.sleep(0.1)
    live.close()
    value, count, source = live.result
    assert value == pytest.approx(average_transition_distance(records)) and count == len(records)
    assert source == id(records)
    assert np.isnan(average_transition_distance([]))
    session.close()


def test_restart_uses_the_new_seed(games105_data):
    from app.session import WalkSession

    state = AppState(pc=0.02, lin=100.0, ang=20.0)
    session = WalkSession(state, games105_data, threaded=False)
    a = session.scene_frame().joint_pos_m.copy()
    ui.restart(state, seed=12345)
    session.update(0.0)
    assert state.seed == 12345 and session.frame_index == 0
    assert not np.allclose(session.scene_frame().joint_pos_m, a)
    session.close()


def test_heat_map_of_the_current_clip_pair_marks_the_graph_transitions(imgui_frame, games105_data):
    from app.session import WalkSession

    state = AppState(pc=0.02, lin=100.0, ang=20.0, show_heatmap=True)
    session = WalkSession(state, games105_data, threaded=False)
    for _ in range(90):
        session.update(1 / 30)
    values, xs, ys, title = session.heatmap()
    assert values.ndim == 2 and values.size > 0 and np.isfinite(values).all()
    assert len(xs) == len(ys) and len(xs) > 0, "the graph has transitions inside the pair"
    assert 0 <= xs.min() and xs.max() <= values.shape[1] and 0 <= ys.min() and ys.max() <= values.shape[0]
    assert state.current_clip in title

    imgui_frame(state, session.heatmap())
    shown = imgui_frame(state, session.heatmap())
    state.show_heatmap = False
    imgui_frame(state, session.heatmap())
    hidden = imgui_frame(state, session.heatmap())
    panel = (slice(480, 700), slice(20, 330))   # where the "Distance matrix" window opens
    assert np.abs(shown[panel].astype(int) - hidden[panel].astype(int)).sum(-1).astype(bool).mean() > 0.3
    session.close()


def test_mouse_orbits_zooms_and_pans_the_camera_outside_the_panels(imgui_frame):
    from imgui_bundle import imgui

    from app.camera import OrbitCamera
    from app.viewer import _handle_input

    state = AppState()
    cam = OrbitCamera()
    io = imgui.get_io()

    def frame():
        imgui.new_frame()
        ui.draw_ui(state, W, H)
        _handle_input(state, cam)
        imgui.render()

    frame()
    io.add_mouse_pos_event(W / 2, H / 2)   # the middle of the window: no panel there
    frame()
    io.add_mouse_button_event(0, True)
    frame()
    yaw = cam.yaw_rad
    io.add_mouse_pos_event(W / 2 + 80, H / 2)
    frame()
    assert cam.yaw_rad != yaw, "left drag orbits"
    io.add_mouse_button_event(0, False)
    frame()
    dist = cam.distance_m
    io.add_mouse_wheel_event(0.0, 2.0)
    frame()
    assert cam.distance_m < dist, "wheel zooms in"
    io.add_mouse_button_event(1, True)
    frame()
    target = cam.target.copy()
    io.add_mouse_pos_event(W / 2, H / 2 + 60)
    frame()
    io.add_mouse_button_event(1, False)
    frame()
    assert not np.allclose(cam.target, target) and not state.follow, "right drag pans and leaves follow mode"
    # Over a panel the mouse belongs to ImGui.
    x0, y0, x1, y1 = state.widget_rects["pc"]
    io.add_mouse_pos_event(x0 + 5, (y0 + y1) / 2)
    frame()
    io.add_mouse_button_event(0, True)
    frame()
    yaw = cam.yaw_rad
    io.add_mouse_pos_event(x0 + 60, (y0 + y1) / 2)
    frame()
    io.add_mouse_button_event(0, False)
    frame()
    assert cam.yaw_rad == yaw


def test_keys_reach_the_state_through_imgui(imgui_frame):
    from imgui_bundle import imgui

    from app.camera import OrbitCamera
    from app.viewer import _handle_input

    state = AppState()
    io = imgui.get_io()
    for key, check in ((imgui.Key.space, lambda: state.paused), (imgui.Key.h, lambda: state.show_help),
                       (imgui.Key.f, lambda: not state.follow)):
        io.add_key_event(key, True)
        imgui.new_frame()
        _handle_input(state, OrbitCamera())
        imgui.render()
        io.add_key_event(key, False)
        imgui.new_frame()
        imgui.render()
        assert check()


def test_reopening_a_folder_uses_the_cache(shared_bvh, tmp_path):
    from app.loader import load_data
    from mgcore.pipeline import Options

    progress = []
    first = load_data(shared_bvh / "games105", Options(cache_dir=tmp_path), progress=lambda f, m: progress.append(f))
    again = load_data(shared_bvh / "games105", Options(cache_dir=tmp_path))
    assert not first.cache_hit and again.cache_hit
    assert progress[0] == 0.0 and progress[-1] == 1.0 and progress == sorted(progress)
    np.testing.assert_array_equal(first.db.candidates["pointcloud"].a, again.db.candidates["pointcloud"].a)


def test_a_database_built_in_a_child_process_lands_in_the_cache(shared_bvh, tmp_path):
    from app.loader import load_data
    from mgcore.pipeline import Options

    seen = []
    data = load_data(shared_bvh / "games105", Options(cache_dir=tmp_path), build_in_child=True,
                     progress=lambda f, m: seen.append(m))
    assert not data.cache_hit and list(tmp_path.glob("db-*.json"))
    assert any("pairs" in m for m in seen), "the child's progress reached the parent"
    assert load_data(shared_bvh / "games105", Options(cache_dir=tmp_path)).cache_hit


# -- layout and live plot (issue 13) ---------------------------------------------------------------------------------
@pytest.fixture
def imgui_at(gl_ctx):
    """draw(state, w, h, scale) -> RGB image of one UI frame on a w x h framebuffer, laid out as the recorder does
    (a virtual display of w/scale x h/scale units)."""
    from imgui_bundle import imgui, implot

    from app.imgui_renderer import ImGuiRenderer

    imgui.create_context()
    implot.create_context()
    io = imgui.get_io()
    io.set_ini_filename(None)
    io.delta_time = 1.0 / 30.0
    renderer = ImGuiRenderer(gl_ctx)
    fbos = {}

    def draw(state: AppState, w: int, h: int, scale: float = 1.0, heatmap=None) -> np.ndarray:
        io.display_size = (w / scale, h / scale)
        io.display_framebuffer_scale = (scale, scale)
        fbo = fbos.setdefault((w, h), gl_ctx.simple_framebuffer((w, h)))
        imgui.new_frame()
        ui.draw_ui(state, w / scale, h / scale, heatmap)
        imgui.render()
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 1.0)
        renderer.render(imgui.get_draw_data(), fbo)
        return read_rgb(fbo, w, h)

    yield draw
    renderer.release()
    for fbo in fbos.values():
        release_fbo(gl_ctx, fbo)
    implot.destroy_context()
    imgui.destroy_context()


def _long_state() -> AppState:
    """A state whose texts are longer than a panel is wide: a deep folder, a long clip name, a load error, a graph
    message (as long as real ones get)."""
    state = AppState(folder="/home/someone/mocap/cmu-subject-131/converted_bvh_files_2024", clip_names=["a", "b"],
                     n_frames=2850, current_clip="131_04_walk_and_turn_around_slowly",
                     graph_stats={"nodes": 123456, "edges": 987654, "transitions": 555555, "density_report": 0.01,
                                  "density_directed": 0.005, "coverage": 0.8},
                     graph_message="no candidate transition under the thresholds: the clip plays straight through",
                     error_message="/home/someone/mocap/broken.bvh:123: bad channel count in JOINT LeftFoot "
                                   "(expected 3, got 7); the rest of the folder loaded")
    for i in range(40):
        state.avg_history.append(0.1 * i, 0.001 + 0.0001 * i)
    return state


def _assert_panels_fit(state: AppState, display_w: float, display_h: float) -> None:
    from imgui_bundle import imgui

    style = imgui.get_style()
    assert {"Data", "Graph", "Live", "##status"} <= set(state.panel_rects)
    for name, (x0, y0, x1, y1, ideal_w, ideal_h) in state.panel_rects.items():
        if name in ("Data", "Graph", "Live", "##status"):
            assert x0 >= 0 and y0 >= 0 and x1 <= display_w + 0.5 and y1 <= display_h + 0.5, f"{name} is off screen"
        inner_w = (x1 - x0) - 2 * style.window_padding.x
        assert ideal_w <= inner_w + 1.0, f"{name}: content {ideal_w:.0f} wide in {inner_w:.0f}: text is cut"
        assert ideal_h <= (y1 - y0), f"{name}: content {ideal_h:.0f} high in {y1 - y0:.0f}: text is cut"
    left = [state.panel_rects[n] for n in ("Data", "Graph")]
    live = state.panel_rects["Live"]
    assert all(r[2] < live[0] for r in left), "the left and right panels do not overlap"
    assert left[0][3] <= left[1][1], "Data ends above Graph"


@pytest.mark.parametrize("size", [(1280, 720), (640, 360)])
def test_panel_text_is_wrapped_inside_the_panels(imgui_at, size):
    from app.record import ui_scale_for_height

    w, h = size
    scale = ui_scale_for_height(h)
    state = _long_state()
    for _ in range(3):   # windows size themselves to the content of the previous frame
        img = imgui_at(state, w, h, scale)
    _assert_panels_fit(state, w / scale, h / scale)
    assert (img.sum(-1) > 30).mean() > 0.05


def test_text_is_legible_at_640x360(imgui_at):
    from imgui_bundle import imgui

    from app.record import ui_scale_for_height

    scale = ui_scale_for_height(360)
    state = _long_state()
    imgui_at(state, 640, 360, scale)
    img = imgui_at(state, 640, 360, scale)
    assert imgui.get_font_size() * scale >= 10.0, "glyphs at least 10 px high"
    # The text rows of the Data panel: bright glyph pixels on the dark panel, in rows at least 10 px apart.
    x0, y0, x1, y1, *_ = (v * scale for v in state.panel_rects["Data"])
    panel = img[int(y0) + 20:int(y1) - 4, int(x0) + 4:int(x1) - 4].astype(int).sum(-1)
    rows = (panel > 300).any(axis=1)
    starts = np.flatnonzero(rows[1:] & ~rows[:-1])
    assert len(starts) >= 4 and np.diff(starts).min() >= 10


def test_the_average_distance_plot_follows_its_data(imgui_frame):
    state = AppState()
    ys = 0.001 + 0.002 * np.sin(np.linspace(0, 3, 60)) ** 2
    for i, y in enumerate(ys[:30]):
        state.avg_history.append(0.1 * i, y)
    imgui_frame(state)
    imgui_frame(state)   # the first frame only sizes the panel
    x0, x1, y0, y1 = state.avg_plot_limits
    assert y0 <= ys[:30].min() and y1 >= ys[:30].max() and x0 <= 0.0 and x1 >= 2.9
    for i, y in enumerate(ys[30:], start=30):   # new data beyond the old range: the axes follow in the same frame
        state.avg_history.append(0.1 * i, y)
        imgui_frame(state)
        x0, x1, y0, y1 = state.avg_plot_limits
        got = state.avg_history.view()[1]
        assert y0 <= got.min() and y1 >= got.max() and x1 >= 0.1 * i - 1e-5
    assert y1 - y0 < 3 * (ys.max() - ys.min()), "the axis fits the curve, not a fixed range"
    assert ui.avg_plot_limits(np.zeros(0), np.zeros(0)) == (0.0, 1.0, 0.0, 1.0)
    flat = ui.avg_plot_limits(np.array([1.0, 2.0]), np.array([0.002, 0.002]))
    assert flat[2] < 0.002 < flat[3]


def test_figure_and_blend_tint_are_ui_state():
    state = AppState()
    assert state.figure == "body" and not state.show_blend_tint, "defaults: the body, no tint"
    ui.set_figure(state, "stick")
    assert state.figure == "stick"
    with pytest.raises(ValueError):
        ui.set_figure(state, "mesh")


def test_blend_tint_and_figure_reach_the_scene_frame(games105_data):
    from app.session import WalkSession

    state = AppState(pc=0.02, lin=100.0, ang=20.0)
    session = WalkSession(state, games105_data, threaded=False)
    seen_blend = False
    for _ in range(300):
        session.update(1 / 30)
        frame = session.scene_frame()
        seen_blend |= state.blending
        assert frame.blend_weight == 0.0 and frame.figure == "body"
    assert seen_blend, "the walk blends"
    state.show_blend_tint, state.figure = True, "stick"
    for _ in range(300):
        session.update(1 / 30)
        if state.blending:
            break
    frame = session.scene_frame()
    assert state.blending and frame.blend_weight == 1.0 and frame.figure == "stick"
    session.close()


def test_walker_options_from_the_control_panel_reach_the_same_walk(games105_data):
    from app import control_actions as ca
    from app.session import WalkSession

    state = AppState()
    session = WalkSession(state, games105_data, threaded=False)
    try:
        walker = session.walker
        assert walker.cleanup is True and walker.min_transition_s == 1.0, "on by default, 1 s"
        ca.set_cleanup(state, False)
        ca.set_min_transition(state, 2.5)
        session.update(1 / 30)
        assert session.walker is walker, "no restart: the walk goes on"
        assert walker.cleanup is False and walker.min_transition_s == 2.5
    finally:
        session.close()


def test_walk_ahead_gives_the_frames_of_the_walk_in_step(games105_data):
    """The viewer's walk made ahead on a background thread (app.walk_ahead) hands out the very frames the walker makes
    in step, and a steering request under its lock still reaches the walk."""
    from app.session import WalkSession
    from app.state import AppState

    ref_state, state = AppState(mode="hybrid"), AppState(mode="hybrid")
    ref = WalkSession(ref_state, games105_data, threaded=False)
    ahead = WalkSession(state, games105_data, threaded=False, walk_ahead=3)
    try:
        for _ in range(40):
            ref.update(1 / 30)
            ahead.update(1 / 30)
        assert ahead._n_emitted == ref._n_emitted > 30
        assert np.array_equal(ahead._hist_pos, ref._hist_pos) and np.array_equal(ahead._hist_info, ref._hist_info)
        state.control_mode, state.steer_xz = "steer", [0.0, -1.0]
        state.control_version += 1
        for _ in range(90):
            ahead.update(1 / 30)
        assert ahead.walker.controller is not None and ahead.walker.controller.mode == "steer"
    finally:
        ref.close()
        ahead.close()
