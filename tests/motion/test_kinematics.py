"""mgcore.motion.kinematics: the pinned conventions, slerp, FK and resampling."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from mgcore.motion.kinematics import (
    euler_to_quat,
    forward_kinematics,
    quat_conj,
    quat_mul,
    quat_to_euler,
    quat_to_matrix,
    resample,
    rotation_angle,
    slerp,
    yaw_quat,
)

angles = st.lists(st.floats(-179, 179), min_size=3, max_size=3)


def _axis(axis: str, deg: float) -> np.ndarray:
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return {"X": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
            "Y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
            "Z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])}[axis]


@given(angles, st.sampled_from(["ZXY", "XYZ", "ZYX", "YZX"]))
@settings(max_examples=60, deadline=None)
def test_euler_order_is_composition_in_listed_order(a, order):
    expected = _axis(order[0], a[0]) @ _axis(order[1], a[1]) @ _axis(order[2], a[2])
    np.testing.assert_allclose(quat_to_matrix(euler_to_quat(np.array(a), order)), expected, atol=1e-12)


@pytest.mark.parametrize("order", ["ZXY", "ZYX", "XYZ", "XZY", "YXZ", "YZX", "zxy", "Z", "XY", ""])
def test_euler_to_quat_is_scipys_from_euler(order):
    """The vectorised product equals scipy's Rotation.from_euler (intrinsic, degrees) on a frames × joints array,
    zeros, right angles and whole turns included (to the bit with scipy 1.17; within 1e-15 asked here)."""
    rng = np.random.default_rng(3)
    a = rng.uniform(-720, 720, size=(500, 7, len(order)))
    a[:50] = np.round(a[:50] / 90) * 90
    a[50:60] = 0.0
    got = euler_to_quat(a, order)
    want = (Rotation.from_euler(order.upper(), a.reshape(-1, len(order)), degrees=True).as_quat() if order
            else np.tile([0.0, 0.0, 0.0, 1.0], (a.shape[0] * a.shape[1], 1)))
    assert got.shape == (500, 7, 4) and got.dtype == np.float64
    np.testing.assert_allclose(got, want.reshape(500, 7, 4), rtol=0, atol=1e-15)


@given(angles)
@settings(max_examples=40, deadline=None)
def test_euler_roundtrip(a):
    q = euler_to_quat(np.array(a), "ZXY")
    q2 = euler_to_quat(quat_to_euler(q, "ZXY"), "ZXY")
    assert abs(abs(np.dot(q, q2)) - 1.0) < 1e-12


def test_quat_helpers_match_scipy():
    rng = np.random.default_rng(0)
    a, b = Rotation.random(50, random_state=1).as_quat(), Rotation.random(50, random_state=2).as_quat()
    np.testing.assert_allclose(quat_to_matrix(a), Rotation.from_quat(a).as_matrix(), atol=1e-12)
    prod = quat_mul(a, b)
    expected = Rotation.from_quat(a).as_matrix() @ Rotation.from_quat(b).as_matrix()
    np.testing.assert_allclose(quat_to_matrix(prod), expected, atol=1e-12)
    np.testing.assert_allclose(quat_mul(a, quat_conj(a))[:, 3], 1.0, atol=1e-12)
    theta = rng.uniform(-3, 3)
    np.testing.assert_allclose(quat_to_matrix(yaw_quat(theta)), _axis("Y", np.degrees(theta)), atol=1e-12)


@given(st.floats(0, 1))
@settings(max_examples=40, deadline=None)
def test_slerp_moves_at_constant_rate_on_the_shorter_arc(t):
    q0 = euler_to_quat(np.array([10.0, 20.0, 30.0]), "ZXY")
    q1 = euler_to_quat(np.array([-40.0, 60.0, 5.0]), "ZXY")
    total = rotation_angle(quat_mul(q1, quat_conj(q0)))
    qt = slerp(q0, -q1, t)  # −q1 is the same rotation: slerp must not take the long way round
    np.testing.assert_allclose(rotation_angle(quat_mul(qt, quat_conj(q0))), t * total, atol=1e-7)
    np.testing.assert_allclose(rotation_angle(quat_mul(q1, quat_conj(qt))), (1 - t) * total, atol=1e-7)


def test_forward_kinematics_two_bone_chain():
    parents = np.array([-1, 0, 1])
    offsets = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    q = np.zeros((1, 3, 4))
    q[..., 3] = 1
    q[0, 1] = euler_to_quat(np.array([90.0]), "Z")  # joint 1 turns its child +90° about z
    pos, rot = forward_kinematics(parents, offsets, q, np.array([[0.0, 1.0, 0.0]]))
    np.testing.assert_allclose(pos[0], [[0, 1, 0], [1, 1, 0], [1, 2, 0]], atol=1e-12)
    np.testing.assert_allclose(rot[0, 2], _axis("Z", 90), atol=1e-12)


def test_resample_constant_rotation_rate_is_exact():
    src_fps, dst_fps = 120.0, 30.0
    t = np.arange(121) / src_fps  # 1 s
    q = euler_to_quat(np.stack([90 * t, 0 * t, 0 * t], axis=1), "YXZ")[:, None]
    root = np.stack([t, 0 * t, 2 * t], axis=1)
    r, qq = resample(root, q, src_fps, dst_fps)
    assert r.shape == (31, 3) and qq.shape == (31, 1, 4)
    td = np.arange(31) / dst_fps
    np.testing.assert_allclose(r[:, 0], td, atol=1e-12)
    np.testing.assert_allclose(rotation_angle(qq[:, 0]), np.radians(90 * td), atol=1e-9)
    # Non-integer ratio (100 → 30 fps): lerp between neighbours.
    r2, _ = resample(root[:101], q[:101], 100.0, 30.0)
    np.testing.assert_allclose(r2[:, 0], np.arange(len(r2)) / 30.0 * 100 / 120, atol=1e-12)


def test_resample_same_rate_is_identity():
    q = Rotation.random(10, random_state=3).as_quat()[:, None]
    root = np.random.default_rng(1).normal(size=(10, 3))
    r, qq = resample(root, q, 60.0, 60.0)
    np.testing.assert_array_equal(r, root)
    np.testing.assert_array_equal(qq, q)


@pytest.mark.parametrize("bad", [np.array([1.0, 2.0, 3.0, 4.0])])
def test_quat_to_matrix_normalises(bad):
    m = quat_to_matrix(bad)
    np.testing.assert_allclose(m @ m.T, np.eye(3), atol=1e-12)
