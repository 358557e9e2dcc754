"""mgcore.motion.trim: converter artefacts at the clip ends are dropped, real starts are kept, teleports are
repaired."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import FIXTURES
from hypothesis import given, settings
from hypothesis import strategies as st

from mgcore.motion.dataset import load_motions
from mgcore.motion.kinematics import euler_to_quat, quat_mul
from mgcore.motion.trim import plan_trim

REAL_WORLD = FIXTURES / "real_world"


def _smooth_clip(n: int, fps: float, speed_m_s: float, amp_deg: float, still_s: float, seed: int):
    """A clip that stands still for `still_s`, then walks forward with joints swinging (sinusoids)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / fps
    moving = np.clip(t - still_s, 0.0, None)
    root = np.stack([0.02 * np.sin(moving), 0.9 + 0.01 * np.sin(4 * moving), speed_m_s * moving], axis=1)
    phase = rng.uniform(0, 2 * np.pi, size=(1, 8, 3))
    angles = amp_deg * (np.sin(2 * np.pi * moving[:, None, None] + phase) - np.sin(phase))  # continuous from rest
    return root, euler_to_quat(angles, "ZXY")


@given(speed=st.floats(0.0, 6.0), amp=st.floats(0.0, 60.0), still=st.floats(0.0, 2.0),
       fps=st.sampled_from([30.0, 60.0, 120.0]), seed=st.integers(0, 1000))
@settings(max_examples=40, deadline=None)
def test_smooth_motion_and_starts_from_standing_are_never_trimmed(speed, amp, still, fps, seed):
    root, quat = _smooth_clip(int(3 * fps), fps, speed, amp, still, seed)
    plan = plan_trim(root, quat, fps)
    assert plan.n_trimmed == 0 and len(plan.teleports) == 0, plan.describe()


@given(jump_deg=st.floats(40.0, 90.0), fps=st.sampled_from([30.0, 60.0, 120.0]), seed=st.integers(0, 1000))
@settings(max_examples=30, deadline=None)
def test_a_rest_frame_before_a_pose_jump_is_dropped(jump_deg, fps, seed):
    root, quat = _smooth_clip(int(3 * fps), fps, 1.3, 20.0, 0.0, seed)
    # The capture sits jump_deg from the rest pose; the converter's frame 0 is the rest pose (identity rotations).
    offset = euler_to_quat(np.full((8, 3), jump_deg / np.sqrt(3)), "ZXY")
    capture = quat_mul(offset[None], quat)
    rest = euler_to_quat(np.zeros((1, 8, 3)), "ZXY")
    plan = plan_trim(np.concatenate([root[:1], root]), np.concatenate([rest, capture]), fps)
    assert (plan.start, plan.stop) == (1, len(root) + 1), plan.describe()
    assert "pose jump" in plan.describe()


def test_isolated_root_teleport_is_repaired_not_trimmed():
    group = load_motions(REAL_WORLD / "teleport.bvh", fps=0).groups[0]
    assert group.trimmed_frames.tolist() == [0] and group.repaired_frames.tolist() == [1]
    step = np.linalg.norm(np.diff(group.root_pos_m, axis=0), axis=1)
    assert step.max() < 0.1  # the 3 m jump away and back is gone
    raw = load_motions(REAL_WORLD / "teleport.bvh", fps=0, trim="none").groups[0]
    assert np.linalg.norm(np.diff(raw.root_pos_m, axis=0), axis=1).max() > 2.9
    assert len(group.warnings) == 1 and "teleport" in group.warnings[0]


@pytest.mark.parametrize("name, head, tail", [("tpose_start", 1, 0), ("zero_frames", 2, 2)])
def test_fixture_artefacts_are_dropped(name, head, tail):
    path = REAL_WORLD / f"{name}.bvh"
    trimmed = load_motions(path, fps=0).groups[0]
    kept = load_motions(path, fps=0, trim="none").groups[0]
    assert trimmed.trimmed_frames.tolist() == [head + tail]
    assert trimmed.native_frames.tolist() == [kept.n_frames]
    np.testing.assert_allclose(trimmed.world_pos_m, kept.world_pos_m[head:kept.n_frames - tail])
    assert len(trimmed.warnings) == 1 and f"of {kept.n_frames}" in trimmed.warnings[0]
    assert kept.trimmed_frames.tolist() == [0] and kept.warnings == []


def test_cmu_walks_lose_exactly_their_converter_frames(shared_bvh):
    # SOURCE.md: frame 0 of every take is the converter's T-pose; 07_12's frame 1 is all zeros at the origin.
    group = load_motions(shared_bvh / "cmu-walks", fps=0).groups[0]
    expected = [2 if n == "07_12" else 1 for n in group.clip_names]
    assert group.trimmed_frames.tolist() == expected
    assert len(group.warnings) == 12


@pytest.mark.parametrize("dataset", ["games105", "cmu131"])
def test_real_clips_without_artefacts_keep_every_frame(shared_bvh, dataset):
    # games105 idle starts standing still; cmu131 (the 3dsMax release) has no T-pose frame.
    group = load_motions(shared_bvh / dataset, fps=0 if dataset == "cmu131" else 30).groups[0]
    assert group.trimmed_frames.tolist() == [0] * group.n_clips
    assert group.repaired_frames.tolist() == [0] * group.n_clips


def test_synthetic_clips_keep_every_frame():
    from mgcore.cli.common import DEFAULT_DATA_DIR

    group = load_motions(DEFAULT_DATA_DIR, fps=30).groups[0]
    assert "walk_start_stop" in group.clip_names and "idle" in group.clip_names
    assert group.trimmed_frames.tolist() == [0] * group.n_clips
    assert group.repaired_frames.tolist() == [0] * group.n_clips
