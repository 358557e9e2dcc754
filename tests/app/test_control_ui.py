"""app/control_ui.py: the viewer's control input (goal clicks, path strokes, steering keys, the gamepad stick) driven
by synthetic ImGui input, and the Control panel drawn headless."""

from __future__ import annotations

import numpy as np
import pytest
from gl_helpers import gl_ctx_fixture, read_rgb, release_fbo  # noqa: F401

from app.camera import OrbitCamera
from app.control_input import pick_ground, steer_from_keys
from app.control_ui import ControlInput
from app.state import AppState

W, H = 800.0, 600.0


@pytest.fixture
def frame():
    """A bare ImGui context (no panels, nothing drawn): step(state, camera, control, gamepad) runs one frame."""
    from imgui_bundle import imgui

    imgui.create_context()
    io = imgui.get_io()
    io.set_ini_filename(None)
    io.display_size = (W, H)
    io.delta_time = 1.0 / 60.0
    io.backend_flags |= imgui.BackendFlags_.renderer_has_textures

    def step(state, camera, control, gamepad=None):
        imgui.new_frame()
        used = control.handle(state, camera, gamepad)
        imgui.render()
        return used

    yield step, io
    imgui.destroy_context()


def _camera() -> OrbitCamera:
    cam = OrbitCamera(yaw_rad=0.4, pitch_rad=0.6, distance_m=6.0)
    cam.snap_to(np.array([1.0, 0.9, -1.0]))
    return cam


def test_a_click_in_goal_mode_sets_the_goal_under_the_cursor(frame):
    step, io = frame
    s, cam, ctl = AppState(control_mode="goal"), _camera(), ControlInput()
    io.add_mouse_pos_event(500.0, 420.0)
    step(s, cam, ctl)
    io.add_mouse_button_event(0, True)
    step(s, cam, ctl)
    io.add_mouse_button_event(0, False)
    step(s, cam, ctl)
    np.testing.assert_allclose(s.goal_xz, pick_ground(cam, 500.0, 420.0, (W, H)), atol=1e-9)
    assert s.control_mode == "goal" and s.control_version == 1


def test_a_drag_in_goal_mode_orbits_and_sets_no_goal(frame):
    step, io = frame
    s, cam, ctl = AppState(control_mode="goal"), _camera(), ControlInput()
    io.add_mouse_pos_event(400.0, 400.0)
    step(s, cam, ctl)
    io.add_mouse_button_event(0, True)
    step(s, cam, ctl)
    for x in (420.0, 460.0):
        io.add_mouse_pos_event(x, 400.0)
        assert step(s, cam, ctl) is False, "the camera may orbit"
    io.add_mouse_button_event(0, False)
    step(s, cam, ctl)
    assert s.goal_xz is None and s.control_version == 0


def _stroke(step, io, s, cam, ctl, xs, y, ctrl=False):
    from imgui_bundle import imgui

    if ctrl:   # what the glfw backend sends: the key and the modifier
        io.add_key_event(imgui.Key.left_ctrl, True)
        io.add_key_event(imgui.Key.mod_ctrl, True)
    io.add_mouse_pos_event(xs[0], y)
    step(s, cam, ctl)
    io.add_mouse_button_event(0, True)
    used = [step(s, cam, ctl)]
    for x in xs[1:]:
        io.add_mouse_pos_event(x, y)
        used.append(step(s, cam, ctl))
    io.add_mouse_button_event(0, False)
    used.append(step(s, cam, ctl))
    if ctrl:
        io.add_key_event(imgui.Key.left_ctrl, False)
        io.add_key_event(imgui.Key.mod_ctrl, False)
        step(s, cam, ctl)
    return used


def test_a_drag_in_path_mode_draws_the_path_on_the_ground(frame):
    step, io = frame
    s, cam, ctl = AppState(control_mode="path"), _camera(), ControlInput()
    xs = np.linspace(200.0, 600.0, 25)
    used = _stroke(step, io, s, cam, ctl, xs, 450.0)
    assert all(used), "the left button draws: the camera does not orbit"
    path = np.asarray(s.path_xz)
    assert s.control_mode == "path" and s.drawing_xz is None and len(path) >= 5
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    assert seg.min() >= 0.25 - 1e-9, "points kept a spacing apart"
    np.testing.assert_allclose(path[0], pick_ground(cam, xs[0], 450.0, (W, H)), atol=1e-9)
    ends = [pick_ground(cam, x, 450.0, (W, H)) for x in xs]
    assert min(np.linalg.norm(path[-1] - e) for e in ends) < 1e-9, "every point is a picked floor point"


def test_ctrl_drag_in_path_mode_orbits_instead(frame):
    step, io = frame
    s, cam, ctl = AppState(control_mode="path"), _camera(), ControlInput()
    used = _stroke(step, io, s, cam, ctl, np.linspace(200.0, 600.0, 10), 450.0, ctrl=True)
    assert not any(used) and s.path_xz is None and s.control_version == 0


def test_held_keys_steer_relative_to_the_camera_and_arrows_only_in_steer_mode(frame):
    from imgui_bundle import imgui

    step, io = frame
    s, cam, ctl = AppState(), _camera(), ControlInput()
    io.add_key_event(imgui.Key.left_arrow, True)
    step(s, cam, ctl)
    assert s.control_mode == "random", "outside steer mode the arrows step frames (the viewer's keys)"
    io.add_key_event(imgui.Key.left_arrow, False)
    io.add_key_event(imgui.Key.w, True)
    step(s, cam, ctl)
    assert s.control_mode == "steer"
    np.testing.assert_allclose(s.steer_xz, steer_from_keys({"w"}, cam.yaw_rad), atol=1e-9)
    io.add_key_event(imgui.Key.right_arrow, True)
    step(s, cam, ctl)
    np.testing.assert_allclose(s.steer_xz, steer_from_keys({"w", "right"}, cam.yaw_rad), atol=1e-9)
    io.add_key_event(imgui.Key.w, False)
    io.add_key_event(imgui.Key.right_arrow, False)
    version = s.control_version
    step(s, cam, ctl)
    assert s.control_version == version, "released keys keep the last direction"


def test_the_gamepad_stick_steers_and_sets_the_speed(frame):
    from app.state import STEER_SPEED_RANGE

    step, _ = frame
    s, cam, ctl = AppState(), _camera(), ControlInput()
    step(s, cam, ctl, (0.05, 0.05))
    assert s.control_mode == "random", "inside the dead zone: no input"
    step(s, cam, ctl, (0.0, -1.0))
    assert s.control_mode == "steer" and s.steer_speed_m_s == pytest.approx(STEER_SPEED_RANGE[1])
    np.testing.assert_allclose(s.steer_xz, steer_from_keys({"w"}, cam.yaw_rad), atol=1e-9)


def test_the_control_panel_shows_each_mode(gl_ctx):
    from imgui_bundle import imgui, implot

    from app import control_actions as ca
    from app import ui
    from app.imgui_renderer import ImGuiRenderer

    imgui.create_context()
    implot.create_context()
    io = imgui.get_io()
    io.set_ini_filename(None)
    io.display_size = (1280, 720)
    io.delta_time = 1 / 60
    renderer = ImGuiRenderer(gl_ctx)
    fbo = gl_ctx.simple_framebuffer((1280, 720))
    try:
        s = AppState(path_error_m=0.42)
        images = {}
        for mode, act in (("random", None), ("goal", lambda: ca.set_goal(s, [1, 2])),
                          ("path", lambda: ca.set_path(s, [[0, 0], [3, 4]])),
                          ("steer", lambda: ca.set_steer(s, [1, 0]))):
            if act:
                act()
            for _ in range(3):
                imgui.new_frame()
                ui.draw_ui(s, 1280, 720)
                imgui.render()
                fbo.use()
                fbo.clear(0, 0, 0, 1)
                renderer.render(imgui.get_draw_data(), fbo)
            images[mode] = read_rgb(fbo, 1280, 720)
            assert s.control_mode == mode
        x0, y0, x1, y1, ideal_w, _ = s.panel_rects["Control"]
        live = s.panel_rects["Live"]
        graph = s.panel_rects["Graph"]
        assert x1 < live[0] and abs(x0 - graph[0]) < 1 and y0 >= graph[3], "left column, under the Graph panel"
        assert y1 <= 720, "on screen"
        assert ideal_w <= (x1 - x0), "no text runs past the panel's edge"
        crop = (slice(int(y0), int(y1)), slice(int(x0), int(x1)))
        for a, b in (("random", "goal"), ("goal", "path"), ("path", "steer")):
            assert (np.abs(images[a][crop].astype(int) - images[b][crop].astype(int)).sum(-1) > 60).sum() > 200
    finally:
        renderer.release()
        release_fbo(gl_ctx, fbo)
        implot.destroy_context()
        imgui.destroy_context()
