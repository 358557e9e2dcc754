"""Turning statistics (mgcore.physics.turning): synthetic facing signals, the built-in turns and the real ones."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mgcore.motion.dataset import load_motions
from mgcore.physics.body import build_body, compute_momentum
from mgcore.physics.turning import facing_rad, facing_rate_rad_s, turn_stats

ASSETS = Path(__file__).resolve().parents[2] / "assets" / "clips"  # this tree's built-in set


@settings(max_examples=30, deadline=None)
@given(heading=st.floats(-np.pi, np.pi), rate=st.floats(-3.0, 3.0))
def test_facing_and_its_rate_follow_a_rotating_hip_line(heading, rate):
    fps = 60.0
    t = np.arange(240) / fps
    h = heading + rate * t
    world = np.zeros((240, 2, 3))
    # left hip at +x of the facing frame: left = (cos h, 0, −sin h) for forward (sin h, 0, cos h)
    world[:, 0] = 0.1 * np.stack([np.cos(h), np.zeros_like(h), -np.sin(h)], axis=1)
    world[:, 1] = -world[:, 0]
    face = facing_rad(world, 0, 1)
    assert np.allclose(np.angle(np.exp(1j * (face - h))), 0.0, atol=1e-9)
    omega = facing_rate_rad_s(face, fps)
    assert np.allclose(omega[60:-60], rate, atol=1e-4)       # away from the smoothing's ends


@pytest.fixture(scope="module")
def builtin_stats():
    g = load_motions(ASSETS, fps=30).groups[0]
    return dict(zip(g.clip_names, turn_stats(g, compute_momentum(g, build_body(g.skeleton))), strict=True))


def test_straight_walks_do_not_turn_and_turn_clips_do(builtin_stats):
    for name in ("walk_0.9", "walk_1.2", "walk_1.5", "jog_2.5", "walk_start_stop", "idle"):
        assert builtin_stats[name]["turn_frames"] == 0, name
    for side in ("left", "right"):
        s = builtin_stats[f"turn_in_place_{side}"]
        assert 330 <= s["turned_deg"] <= 370          # 90 + 180 + 90
        assert s["turn_speed_m_s"] < 0.3               # on the spot
        for v in ("0.9", "1.3"):
            s = builtin_stats[f"walk_sharp_{side}_{v}"]
            assert s["turn_lean_deg"] > 0              # into the turn, both ways
            assert 1.0 <= s["mean_turn_rate_rad_s"] <= 2.5


def test_builtin_sharp_turns_are_within_30_percent_of_the_real_ones(builtin_stats, shared_bvh):
    """assets/README.md's table: walk_sharp_*_1.3 against games105 walk_and_turn_left and turns/long_walk."""
    real = {}
    for path in (shared_bvh / "games105" / "walk_and_turn_left.bvh", shared_bvh / "turns" / "long_walk.bvh"):
        g = load_motions(path, fps=30).groups[0]
        real[path.stem] = turn_stats(g, compute_momentum(g, build_body(g.skeleton)))[0]
    keys = ("mean_turn_rate_rad_s", "turn_speed_m_s", "turn_lean_deg", "turn_angular_momentum",
            "turn_linear_momentum", "step_time_s")
    for side in ("left", "right"):
        ours = builtin_stats[f"walk_sharp_{side}_1.3"]
        for k in keys:
            lo = min(r[k] for r in real.values())
            hi = max(r[k] for r in real.values())
            assert 0.7 * lo <= ours[k] <= 1.3 * hi, (side, k, ours[k], lo, hi)
