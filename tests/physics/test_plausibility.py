"""mgcore.physics.plausibility: a walk's GRF outside 0-3 body weights and |L| jumps, found at their frame."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import FIXTURES

from mgcore.motion.dataset import load_motions
from mgcore.physics.body import build_body, compute_momentum
from mgcore.physics.plausibility import check_clips


def _findings(path, **kw):
    g = load_motions(path, **kw).groups[0]
    body = build_body(g.skeleton)
    return g, check_clips(g, compute_momentum(g, body), body)


@pytest.mark.parametrize("fps", [30.0, 0.0])
def test_shared_clips_are_plausible_once_filtered(shared_bvh, fps):
    for f in sorted(shared_bvh.rglob("*.bvh")):
        _, found = _findings(f, fps=fps)
        assert found == [], (f.name, found)


def test_a_t_pose_left_in_is_found_at_its_frame():
    g, found = _findings(FIXTURES / "real_world" / "flipping_thumb.bvh", fps=0, trim="none")
    (f,) = found
    assert f["kind"] == "grf" and f["clip"] == "flipping_thumb" and f["frame"] < 10 and f["value"] > 3.0
    assert f"at frame {f['frame']}" in f["message"]
    _, trimmed = _findings(FIXTURES / "real_world" / "flipping_thumb.bvh", fps=0)
    assert trimmed == []


def test_angular_jumps_against_the_clips_own_p99(shared_bvh):
    _, found = _findings(shared_bvh / "cmu-walks" / "07_12.bvh", fps=0, trim="none", filter_hz=0)
    jumps = [f for f in found if f["kind"] == "angular_jump"]
    assert len(jumps) == 1 and jumps[0]["frame"] <= 3 and jumps[0]["value"] > jumps[0]["limit"]


def test_a_run_is_not_held_to_a_walks_grf(shared_bvh):
    g, found = _findings(shared_bvh / "games105" / "run_forward.bvh", fps=0, filter_hz=0)
    assert g.mean_root_speed_m_s()[0] > 2.5 and not [f for f in found if f["kind"] == "grf"]
    assert np.isfinite(g.mean_root_speed_m_s()).all()
