"""app/control_session.py: the driver that keeps the walker's mgcore.synthesis.control controller in step with the
AppState, the control overlays it hands the scene, and the renderer drawing them."""

from __future__ import annotations

import numpy as np
import pytest
from gl_helpers import gl_ctx_fixture, offscreen, read_rgb, release_fbo  # noqa: F401

from app import control_actions as ca
from app.control_session import (
    ERROR_COLOR,
    FOLLOWED_COLOR,
    GOAL_COLOR,
    PATH_COLOR,
    ROUTE_COLOR,
    ControlDriver,
    control_overlays,
)
from app.scene import GroundFlag, GroundLine
from app.state import AppState


def _line(lines, color) -> GroundLine:
    found = [ln for ln in lines if ln.color == color]
    assert len(found) == 1, f"one line of colour {color}"
    return found[0]


def test_path_mode_draws_the_path_the_route_and_the_error():
    s = AppState()
    ca.set_path(s, [[0, 0], [6, 0], [6, 6]])
    s.route_xz = [[2.0, 1.0], [3.0, 0.5], [4.0, 0.2]]
    s.path_error_m = 1.0
    s.followed_xz = [[0, 0], [5, 0], [6, 1], [6, 6]]   # the planner's, corner rounded
    lines, flags = control_overlays(s, np.array([2.0, 0.95, 1.0]))
    np.testing.assert_array_equal(_line(lines, PATH_COLOR).points_m, s.path_xz)
    np.testing.assert_array_equal(_line(lines, ROUTE_COLOR).points_m, s.route_xz)
    np.testing.assert_array_equal(_line(lines, FOLLOWED_COLOR).points_m, s.followed_xz)
    err = _line(lines, ERROR_COLOR).points_m
    np.testing.assert_allclose(err, [[2.0, 1.0], [2.0, 0.0]])   # root -> nearest path point: 1 m, the error
    assert any(np.allclose(f.pos_m, [6, 6]) for f in flags), "the path's end is flagged"


def test_goal_and_steer_modes_draw_their_markers_and_random_draws_nothing():
    s = AppState()
    assert control_overlays(s, np.zeros(3)) == ([], [])
    ca.set_goal(s, [3.0, -4.0])
    lines, flags = control_overlays(s, np.zeros(3))
    assert [f.color for f in flags] == [GOAL_COLOR] and np.allclose(flags[0].pos_m, [3, -4])
    ca.set_steer(s, [1.0, 0.0])
    s.target_xz = [[5.0, 5.0], [5.0, 6.2]]   # the controller's: root at its decision -> + direction·speed·1 s
    lines, flags = control_overlays(s, np.array([1.0, 0.9, 1.0]))
    np.testing.assert_allclose(lines[0].points_m, [[1.0, 1.0], [1.0, 2.2]])   # moved to the root shown


def test_a_stroke_being_drawn_is_shown():
    s = AppState(control_mode="path", drawing_xz=[[0, 0], [1, 0], [1, 1]])
    lines, _ = control_overlays(s, np.zeros(3))
    assert len(lines) == 1 and lines[0].points_m.shape == (3, 2)


class _Controller:
    """A test double with mgcore.synthesis.control's Controller interface (NOTES.md, D 06:37), recording the calls."""

    def __init__(self, mode, graph, **params):
        self.mode, self.calls = mode, [("make", mode, params)]

    def set_goal(self, goal_xz):
        self.mode = "goal"
        self.calls.append(("goal", list(goal_xz)))

    def set_path(self, path_xz):
        self.mode = "path"
        self.calls.append(("path", np.asarray(path_xz).tolist()))

    def set_steer(self, direction_xz, speed_m_s=None):
        self.mode = "steer"
        self.calls.append(("steer", list(direction_xz), speed_m_s))

    def on_graph_swap(self, graph):
        self.calls.append(("swap", graph))

    def route_xz(self):
        return np.array([[0.0, 0.0], [1.0, 0.0]])

    def planned_path_xz(self):
        return np.array([[0.0, 0.0], [0.9, 0.1], [1.0, 1.0]]) if self.mode == "path" else np.zeros((0, 2))

    def target_xz(self):
        return np.array([[1.0, 1.0]])

    path_error_m = 0.25
    reached = False


class _Walker:
    def __init__(self):
        self.controllers = []

    def set_controller(self, c):
        self.controllers.append(c)


def test_the_driver_creates_one_controller_retargets_it_and_hands_back_to_random(monkeypatch):
    import mgcore

    fake = type("M", (), {"make_controller": staticmethod(_Controller)})
    monkeypatch.setitem(__import__("sys").modules, "mgcore.synthesis.control", fake)
    monkeypatch.setattr(mgcore, "control", fake, raising=False)
    s = AppState()
    drv, walker = ControlDriver(s), _Walker()
    drv.attach(walker, "graph-1")
    assert walker.controllers == [] and drv.controller is None, "random: the walker's own choice"
    ca.set_control_mode(s, "goal")
    drv.update()
    assert walker.controllers == [] and s.route_xz is None, "goal mode without a goal walks on at random"
    ca.set_goal(s, [2.0, 3.0])
    drv.update()
    c = drv.controller
    assert walker.controllers == [c] and c.calls[0][:2] == ("make", "goal")
    assert s.route_xz == [[0.0, 0.0], [1.0, 0.0]] and s.path_error_m == 0.25 and s.target_xz == [[1.0, 1.0]]
    assert np.isnan(s.path_error_mean_m), "mean and max of the path error only in path mode"
    drv.update()   # nothing new: no call
    assert len(c.calls) == 1
    ca.set_path(s, [[0, 0], [1, 1]])
    drv.update()
    assert c.calls[-1] == ("path", [[0.0, 0.0], [1.0, 1.0]]) and walker.controllers == [c]
    assert s.followed_xz == [[0.0, 0.0], [0.9, 0.1], [1.0, 1.0]], "the planner's rounded path, to draw"
    c.path_error_m = 0.75
    drv.update()
    assert s.path_error_mean_m == pytest.approx(0.5) and s.path_error_max_m == 0.75
    drv.on_graph_swap("graph-2")
    assert c.calls[-1] == ("swap", "graph-2")
    ca.set_control_mode(s, "random")
    drv.update()
    assert walker.controllers == [c, None] and s.route_xz is None and np.isnan(s.path_error_m)
    assert s.followed_xz is None
    ca.set_steer(s, [0.0, 1.0], 1.1)
    drv.update()
    assert c.calls[-1] == ("steer", [0.0, 1.0], 1.1) and walker.controllers == [c, None, c]


def test_a_refused_request_is_shown_and_the_walk_goes_on_at_random(monkeypatch):
    import mgcore

    def refuse(mode, graph, **params):
        raise ValueError("the graph is empty: nothing to plan over")

    fake = type("M", (), {"make_controller": staticmethod(refuse)})
    monkeypatch.setitem(__import__("sys").modules, "mgcore.synthesis.control", fake)
    monkeypatch.setattr(mgcore, "control", fake, raising=False)
    s = AppState()
    drv, walker = ControlDriver(s), _Walker()
    drv.attach(walker, "g")
    ca.set_goal(s, [1.0, 1.0])
    drv.update()
    assert "graph is empty" in s.control_message and walker.controllers == [None] and drv.controller is None


# -- drawing ----------------------------------------------------------------------------------------------------------
W, H = 320, 240


@pytest.fixture
def scene(gl_ctx):
    from app.renderer import SceneRenderer

    renderer = SceneRenderer(gl_ctx, shadow_map_size=256)
    fbo = offscreen(gl_ctx, W, H)
    yield renderer, fbo
    renderer.release()
    release_fbo(gl_ctx, fbo)


def _draw(scene, frame):
    from app.camera import OrbitCamera
    from app.scene import CharacterModel

    renderer, fbo = scene
    cam = OrbitCamera(yaw_rad=0.0, pitch_rad=0.9, distance_m=6.0)
    cam.snap_to(np.array([0.0, 0.0, 0.0]))
    model = CharacterModel.from_skeleton(["Hips", "Spine"], [-1, 0])
    renderer.render(fbo, (W, H), cam, model, frame)
    return read_rgb(fbo, W, H), cam


def _near_color(img, rgba, tol=60):
    return (np.abs(img.astype(int) - np.array(rgba[:3]) * 255).sum(-1) < tol)


def test_ground_lines_and_flags_are_drawn_where_they_lie(scene):
    from app.control_input import pick_ground
    from app.scene import SceneFrame

    pose = np.array([[5.0, 0.9, 5.0], [5.0, 1.4, 5.0]])   # the character out of view
    red = (1.0, 0.0, 0.0, 1.0)
    line = GroundLine(np.array([[-1.0, 0.5], [1.0, 0.5]]), red, 0.04)
    base, _ = _draw(scene, SceneFrame(pose))
    img, cam = _draw(scene, SceneFrame(pose, ground_lines=[line], ground_flags=[GroundFlag(np.array([0.0, -1.5]),
                                                                                           GOAL_COLOR)]))
    mask = _near_color(img, red, 120) & ~_near_color(base, red, 120)
    assert mask.sum() > 50, "the red line is drawn"
    ys, xs = np.nonzero(mask)
    for x, y in zip(xs[::17], ys[::17], strict=False):   # its pixels pick floor points on the line
        hit = pick_ground(cam, x + 0.5, y + 0.5, (W, H))
        assert abs(hit[1] - 0.5) < 0.12 and -1.1 < hit[0] < 1.1
    flag = (np.abs(img.astype(int) - base.astype(int)).sum(-1) > 60) & ~mask
    ys, xs = np.nonzero(flag)
    assert len(xs) > 30, "the flag is drawn"
    assert ys.mean() < np.nonzero(mask)[0].mean(), "the flag at z = -1.5 lies beyond the line (higher on screen)"


def test_a_path_away_from_the_character_starts_with_a_segment_from_it():
    from app.control_session import joined_path

    assert joined_path([0.0, 0.0], [[0.5, 0.0], [3.0, 0.0]]) == [[0.5, 0.0], [3.0, 0.0]]
    assert joined_path([0.0, 0.0], [[2.0, 0.0], [3.0, 0.0]]) == [[0.0, 0.0], [2.0, 0.0], [3.0, 0.0]]
