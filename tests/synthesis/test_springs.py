"""mgcore.synthesis.springs: closed-form critically damped springs and quaternion exp/log."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mgcore.motion.kinematics import quat_mul
from mgcore.synthesis.springs import damping, decay, quat_exp, quat_log, spring_to_velocity

finite = st.floats(-5.0, 5.0)


@settings(max_examples=100, deadline=None)
@given(finite, finite, st.floats(0.03, 1.0))
def test_decay_starts_at_the_offset_and_its_velocity_and_settles(x0, v0, halflife):
    y = damping(halflife)
    t = np.array([0.0, 1e-6, 20 * halflife])
    x, v = decay(np.array(x0), np.array(v0), y, t)
    assert x[0] == pytest.approx(x0) and v[0] == pytest.approx(v0)
    assert (x[1] - x[0]) / 1e-6 == pytest.approx(v0, abs=1e-3 * (1 + abs(v0) + abs(x0) * y * y))
    assert abs(x[2]) < 1e-3 * (abs(x0) + abs(v0) + 1e-9) + 1e-12
    # critically damped: an offset released at rest never crosses zero
    xs, _ = decay(np.array(x0), np.array(0.0), y, np.linspace(0, 10 * halflife, 200))
    assert np.all(xs * np.sign(x0) >= -1e-12)
    # released at rest: 0.60, 0.24, 0.08 of the offset after 1, 2, 3 halflives
    x1, _ = decay(np.array(1.0), np.array(0.0), y, np.array([1, 2, 3]) * halflife)
    assert np.allclose(x1, [0.597, 0.236, 0.0806], atol=2e-3)


@settings(max_examples=100, deadline=None)
@given(finite, finite, st.floats(0.05, 1.0))
def test_spring_to_velocity_integrates_its_velocity(v0, vg, halflife):
    y = damping(halflife)
    t = np.linspace(0.0, 3.0, 3001)
    x, v = spring_to_velocity(np.array(v0), np.array(vg), y, t)
    assert x[0] == pytest.approx(0.0, abs=1e-12) and v[0] == pytest.approx(v0)
    integral = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
    assert np.allclose(x, integral, atol=1e-5)
    assert v[-1] == pytest.approx(vg, abs=1e-3 * (1 + abs(v0 - vg)) if 3.0 > 10 * halflife else 1.0)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(-1.8, 1.8), min_size=3, max_size=3))  # |r| < π: log is the shorter way
def test_quat_exp_and_log_are_inverse(r):
    r = np.array(r)
    q = quat_exp(r)
    assert np.linalg.norm(q) == pytest.approx(1.0)
    back = quat_log(q)
    assert np.allclose(back, r, atol=1e-9)
    assert np.allclose(quat_log(-q), r, atol=1e-9)  # q and −q are one rotation
    half = quat_exp(0.5 * r)
    assert np.allclose(quat_mul(half, half), q, atol=1e-12)


def test_damping_rejects_bad_halflives():
    with pytest.raises(ValueError, match="halflife"):
        damping(0.0)
