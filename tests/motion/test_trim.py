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


# --- Robust to joints that were never captured (issue 22, METHOD.md §11) -------------------------------------------

TRIM_BEFORE = FIXTURES / "trim_before_issue22.json"  # plan_trim on every shared clip, computed before the change


def test_a_flipping_thumb_no_longer_hides_the_t_pose():
    # cmu-walks 07_01 with both thumbs flipping by 175° every frame (tests/fixtures/make_flipping_thumb.py): a mean
    # over joints rose with the thumbs (~11° every step) and frame 0, the converter's T-pose, was kept.
    path = REAL_WORLD / "flipping_thumb.bvh"
    group = load_motions(path, fps=0).groups[0]
    assert group.trimmed_frames.tolist() == [1]
    assert "dropped frame 0 of 150" in group.warnings[0] and "pose jump" in group.warnings[0]


def test_implausible_joints_are_left_out_of_the_pose_step():
    from mgcore.motion.trim import IMPLAUSIBLE_STEP_DEG, implausible_joints, joint_steps_deg, step_sizes

    root, quat = _smooth_clip(120, 60.0, 1.3, 20.0, 0.0, seed=3)
    flip = euler_to_quat(np.stack([np.zeros(120), np.zeros(120), np.where(np.arange(120) % 2, 175.0, 0.0)], 1)
                         [:, None], "ZXY")
    both = np.concatenate([quat, flip], axis=1)
    steps = joint_steps_deg(both)
    assert implausible_joints(steps).tolist() == [False] * 8 + [True]
    assert np.median(steps[:, 8]) > IMPLAUSIBLE_STEP_DEG
    np.testing.assert_allclose(step_sizes(root, both)[0], step_sizes(root, quat)[0], rtol=1e-12)


def test_no_shared_clip_loses_a_frame_it_kept_before(shared_bvh):
    import json

    from mgcore.motion import dataset
    from mgcore.motion.bvh import read_bvh

    before = json.loads(TRIM_BEFORE.read_text())
    for rel, old in before.items():
        path = shared_bvh / rel
        if not path.is_file():
            continue
        bvh = read_bvh(path)
        clip = dataset._convert(bvh, path.stem, None)
        zero = ~np.any(bvh.motion != 0.0, axis=1)
        plan = plan_trim(clip.root_pos_m, clip.local_quat[:, ~bvh.skeleton.is_end_site], clip.fps, zero)
        assert plan.n_frames == old["frames"], rel
        assert plan.start <= old["start"] and plan.stop >= old["stop"], (rel, plan.describe())
        assert plan.teleports.tolist() == old["teleports"], rel
