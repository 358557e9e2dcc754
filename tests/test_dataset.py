"""mgcore.dataset on the real clips: units, groups, frame rates, joint order."""

from __future__ import annotations

import numpy as np
import pytest

from mgcore.bvh import read_bvh
from mgcore.dataset import UNIT_CANDIDATES, detect_scale, load_motions


@pytest.mark.parametrize("dataset, n_clips", [("games105", 6), ("cmu131", 3), ("cmu-walks", 12)])
def test_each_shared_data_set_is_one_skeleton_group(shared_bvh, dataset, n_clips):
    # Counted per data set: the shared folder grows, and each data set is one subject's skeleton.
    result = load_motions(shared_bvh / dataset, fps=30)
    assert result.errors == []
    assert [g.n_clips for g in result.groups] == [n_clips]


def test_units_are_detected(shared_bvh):
    cmu = load_motions(shared_bvh / "cmu131", fps=30).groups[0]
    games = load_motions(shared_bvh / "games105", fps=30).groups[0]
    np.testing.assert_allclose(cmu.scale_to_m, UNIT_CANDIDATES["cmu"])
    np.testing.assert_allclose(games.scale_to_m, 1.0)
    # A standing adult: 1.3–1.9 m of joint extent (End Sites sit inside the skin, so below stature).
    assert np.all((cmu.height_m > 1.3) & (cmu.height_m < 1.9))
    assert np.all((games.height_m > 1.4) & (games.height_m < 1.9))
    # Feet on the ground: the lowest joint of a walking clip stays within 10 cm of y = 0.
    assert abs(np.percentile(games.world_pos_m[..., 1].min(axis=1), 50)) < 0.1


def test_scale_override_and_cm_detection(shared_bvh):
    sk = read_bvh(shared_bvh / "games105" / "walkF.bvh").skeleton
    assert detect_scale(sk.scaled(100.0))[0] == UNIT_CANDIDATES["cm"]
    assert detect_scale(sk.scaled(1000.0))[0] == UNIT_CANDIDATES["mm"]
    g = load_motions(shared_bvh / "games105" / "walkF.bvh", fps=30, scale=0.5).groups[0]
    np.testing.assert_allclose(g.scale_to_m, 0.5)
    with pytest.raises(ValueError, match="--scale"):
        detect_scale(sk.scaled(10.0))


def test_resampling_to_common_rate(shared_bvh):
    native = load_motions(shared_bvh / "cmu131", fps=0).groups[0]
    assert native.n_frames == 3343 and native.fps == pytest.approx(120.0, rel=1e-4)
    g30 = load_motions(shared_bvh / "cmu131", fps=30).groups[0]
    assert g30.fps == 30.0
    durations_native = np.diff(native.clip_ranges, axis=1)[:, 0] / native.fps
    durations_30 = np.diff(g30.clip_ranges, axis=1)[:, 0] / 30.0
    assert np.all(np.abs(durations_native - durations_30) <= 1.5 / 30.0)
    # A resampled frame equals the native frame at the same time (every 4th frame at 120 → 30 fps).
    np.testing.assert_allclose(g30.world_pos_m[:50], native.world_pos_m[:200:4], atol=2e-3)
    with pytest.raises(ValueError, match="--fps"):
        load_motions(shared_bvh / "games105", fps=0)  # 60 and 100 fps in one group


def test_child_order_differences_are_reconciled(shared_bvh):
    # walkF.bvh lists the hierarchy's children in another order than walk_forward.bvh: one group, one joint order.
    group = load_motions(shared_bvh / "games105", fps=30).groups[0]
    alone = load_motions(shared_bvh / "games105" / "walkF.bvh", fps=30).groups[0]
    c = group.clip_by_name("walkF")
    index = [alone.skeleton.names.index(n) for n in group.skeleton.names]
    np.testing.assert_allclose(group.world_pos_m[group.clip_slice(c)], alone.world_pos_m[:, index], atol=1e-12)
    assert np.all(group.skeleton.parents[1:] < np.arange(1, group.skeleton.n_joints))
