"""app/control_input.py: floor picking through the camera's matrices, drag strokes, keys and gamepad sticks."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from app.camera import OrbitCamera
from app.control_input import (
    camera_axes_xz,
    cursor_ray,
    extend_stroke,
    pick_ground,
    read_gamepad,
    steer_from_keys,
    steer_from_stick,
)

SIZE = (1280.0, 720.0)


def _project(camera: OrbitCamera, p_m: np.ndarray, size=SIZE) -> np.ndarray:
    """World point -> (x, y) pixels from the top-left corner."""
    clip = camera.view_proj(size[0] / size[1]) @ np.append(p_m, 1.0)
    ndc = clip[:3] / clip[3]
    return np.array([(ndc[0] + 1) / 2 * size[0], (1 - ndc[1]) / 2 * size[1]])


@settings(max_examples=60, deadline=None)
@given(yaw=st.floats(-np.pi, np.pi), pitch=st.floats(0.05, 1.5), dist=st.floats(1.0, 30.0),
       tx=st.floats(-20, 20), tz=st.floats(-20, 20), u=st.floats(0.0, 1.0), v=st.floats(0.0, 1.0))
def test_a_picked_floor_point_projects_back_under_the_cursor(yaw, pitch, dist, tx, tz, u, v):
    cam = OrbitCamera(target=np.array([tx, 0.9, tz]), yaw_rad=yaw, pitch_rad=pitch, distance_m=dist)
    px = (u * SIZE[0], v * SIZE[1])
    hit = pick_ground(cam, *px, SIZE)
    if hit is None:
        origin, d = cursor_ray(cam, *px, SIZE)
        # a miss: the ray does not go down, or it meets the floor too far away to aim with
        assert d[1] > -1e-6 or np.linalg.norm((origin - d * origin[1] / d[1])[[0, 2]] - [tx, tz]) > 99.0
        return
    back = _project(cam, np.array([hit[0], 0.0, hit[1]]))
    np.testing.assert_allclose(back, px, atol=1e-3 * max(1.0, dist))


def test_the_screen_centre_picks_the_floor_behind_the_camera_target():
    cam = OrbitCamera(target=np.array([1.0, 0.9, -2.0]), yaw_rad=0.0, pitch_rad=0.3, distance_m=4.5)
    hit = pick_ground(cam, SIZE[0] / 2, SIZE[1] / 2, SIZE)
    eye = cam.eye()
    d = cam.target - eye
    expected = eye + d * (-eye[1] / d[1])   # the view axis meets y = 0 beyond the target
    np.testing.assert_allclose(hit, expected[[0, 2]], atol=1e-6)
    assert hit[1] < -2.0, "yaw 0 looks along -z: the floor point lies beyond the target"


def test_the_sky_is_not_the_floor():
    cam = OrbitCamera(pitch_rad=0.05)
    assert pick_ground(cam, SIZE[0] / 2, 5.0, SIZE) is None   # the top rows look above the horizon


def test_a_stroke_keeps_points_a_spacing_apart():
    stroke = np.zeros((0, 2))
    for x in np.linspace(0.0, 2.0, 81):   # 2.5 cm apart
        stroke = extend_stroke(stroke, [x, 0.0], spacing_m=0.25)
    assert len(stroke) == 9
    assert np.all(np.diff(stroke[:, 0]) >= 0.25 - 1e-9)


def test_keys_steer_relative_to_the_camera():
    # yaw 0: the eye sits on +z, looking along -z; the screen's right is +x.
    np.testing.assert_allclose(steer_from_keys({"w"}, 0.0), [0.0, -1.0], atol=1e-12)
    np.testing.assert_allclose(steer_from_keys({"up"}, 0.0), [0.0, -1.0], atol=1e-12)
    np.testing.assert_allclose(steer_from_keys({"d"}, 0.0), [1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(steer_from_keys({"s"}, 0.0), [0.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(steer_from_keys({"w", "a"}, 0.0), [-np.sqrt(0.5), -np.sqrt(0.5)], atol=1e-12)
    assert steer_from_keys(set(), 0.0) is None
    assert steer_from_keys({"w", "s"}, 0.0) is None
    assert steer_from_keys({"r", "space"}, 0.0) is None


@pytest.mark.parametrize("yaw", [-2.5, -0.7, 0.3, 1.9, 3.1])
def test_forward_is_where_the_camera_looks_and_right_is_screen_right(yaw):
    cam = OrbitCamera(target=np.array([0.0, 0.9, 0.0]), yaw_rad=yaw)
    look = (cam.target - cam.eye())[[0, 2]]
    np.testing.assert_allclose(steer_from_keys({"w"}, yaw), look / np.linalg.norm(look), atol=1e-12)
    # a floor point to the right of the target appears right of the screen centre
    _, right = camera_axes_xz(yaw)
    px = _project(cam, np.array([right[0], 0.9, right[1]]))
    assert px[0] > SIZE[0] / 2 + 50 and abs(px[1] - SIZE[1] / 2) < 1.0


def test_the_gamepad_stick_maps_like_the_keys_with_a_dead_zone():
    assert steer_from_stick(0.1, -0.1, 0.0) == (None, 0.0)
    assert steer_from_stick(float("nan"), 0.0, 0.0) == (None, 0.0)
    d, m = steer_from_stick(0.0, -1.0, 0.0)   # pushed forward (glfw's y is down)
    np.testing.assert_allclose(d, steer_from_keys({"w"}, 0.0), atol=1e-12)
    assert m == pytest.approx(1.0)
    d, m = steer_from_stick(0.6, 0.0, 1.2)    # right, at 0.6 of the way
    np.testing.assert_allclose(d, steer_from_keys({"d"}, 1.2), atol=1e-12)
    assert m == pytest.approx((0.6 - 0.2) / 0.8)
    d, m = steer_from_stick(1.0, 1.0, 0.0)    # a corner saturates at full deflection
    assert m == 1.0 and np.linalg.norm(d) == pytest.approx(1.0)


def test_read_gamepad_takes_the_first_connected_gamepad():
    states = {2: SimpleNamespace(axes=[0.5, -0.25, 0, 0, -1, -1])}
    fake = SimpleNamespace(JOYSTICK_1=0, JOYSTICK_LAST=15, GAMEPAD_AXIS_LEFT_X=0, GAMEPAD_AXIS_LEFT_Y=1,
                           joystick_present=lambda j: j in (1, 2), joystick_is_gamepad=lambda j: j == 2,
                           get_gamepad_state=lambda j: states.get(j))
    assert read_gamepad(fake) == (0.5, -0.25)
    none = SimpleNamespace(**{**vars(fake), "joystick_present": lambda j: False})
    assert read_gamepad(none) is None
