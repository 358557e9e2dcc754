"""mgcore.motion.retarget: clips of two subjects (same joints and tree, other bone lengths) form one group on one
skeleton."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import FIXTURES

from mgcore.motion import retarget
from mgcore.motion.dataset import load_motions

MIXED = FIXTURES / "real_world" / "mixed"  # subject_b: thighs and shanks 14 % longer (make_real_world.py)
LEGS = ("LeftLeg", "RightLeg", "LeftFoot", "RightFoot")  # a BVH OFFSET is the bone ending there: thighs, shanks


def _bone_lengths_per_frame(group) -> np.ndarray:
    """`[F, J-1]` distance of each joint from its parent in the group's world positions."""
    j = np.arange(1, group.skeleton.n_joints)
    return np.linalg.norm(group.world_pos_m[:, j] - group.world_pos_m[:, group.skeleton.parents[j]], axis=-1)


def test_two_subjects_are_one_group_on_one_skeleton():
    result = load_motions(MIXED, fps=60)
    assert len(result.groups) == 1
    g = result.groups[0]
    assert g.clip_names == ["subject_a", "subject_b"]
    assert g.n_skeletons == 2 and g.skeleton_set.tolist() == [0, 1]
    assert g.max_bone_length_diff == pytest.approx(0.14, abs=1e-4)
    # Every frame of the group has the group skeleton's bones (no switching between clips).
    lengths = _bone_lengths_per_frame(g)
    np.testing.assert_allclose(lengths, np.broadcast_to(retarget.bone_lengths_m(g.skeleton.offsets)[1:],
                                                        lengths.shape), atol=1e-9)
    # ... while each clip keeps its own bones for reporting, and its own height.
    thigh, hip = g.skeleton.names.index("LeftLeg"), g.skeleton.names.index("LeftUpLeg")
    np.testing.assert_allclose(g.clip_offsets_m[1, thigh], 1.14 * g.clip_offsets_m[0, thigh], atol=1e-9)
    np.testing.assert_allclose(g.clip_offsets_m[1, hip], g.clip_offsets_m[0, hip])
    assert g.height_m[1] > g.height_m[0] + 0.05
    # The root translation is scaled by the leg ratio: the retargeted feet stay on the floor.
    assert g.root_scale[0] == 1.0 and g.root_scale[1] == pytest.approx(0.97 / (0.06 + 1.14 * 0.86 + 0.05), rel=1e-3)
    lowest = g.world_pos_m[..., 1].min(axis=1)
    for c in range(2):
        assert np.abs(lowest[g.clip_slice(c)]).max() < 0.05
    assert any("mixes 2 bone-length sets" in w and "--group-by skeleton" in w for w in g.warnings)


def test_group_by_skeleton_keeps_the_subjects_apart():
    result = load_motions(MIXED, fps=60, group_by="skeleton")
    assert [g.clip_names for g in result.groups] == [["subject_a"], ["subject_b"]]
    a, b = result.groups
    assert a.n_skeletons == b.n_skeletons == 1 and b.max_bone_length_diff == 0.0
    assert b.root_scale.tolist() == [1.0]
    mixed = load_motions(MIXED, fps=60).groups[0]
    np.testing.assert_allclose(a.world_pos_m, mixed.world_pos_m[mixed.clip_slice(0)])
    legs = [b.skeleton.names.index(n) for n in LEGS]
    np.testing.assert_allclose(b.skeleton.offsets[legs], mixed.clip_offsets_m[1][legs])


def test_leg_length_and_bone_sets():
    g = load_motions(MIXED, fps=60).groups[0]
    parents = g.skeleton.parents
    assert retarget.leg_length_m(parents, g.clip_offsets_m[0]) == pytest.approx(0.06 + 0.86 + 0.05)
    same = g.clip_offsets_m[[0, 0, 1]] * np.array([1.0, 1.005, 1.0])[:, None, None]  # 0.5 %: the same set
    assert retarget.bone_length_sets(same).tolist() == [0, 0, 1]


def _second_subject(src, dst, factor: float = 1.14) -> None:
    """dst/<name>.bvh: src's takes as a subject with `factor` longer thighs and shanks, root scaled by the leg."""
    from mgcore.motion.bvh import read_bvh

    sk = read_bvh(next(src.glob("*.bvh"))).skeleton
    stretched = sk.offsets.copy()
    bones = set(LEGS)
    for j, name in enumerate(sk.names):
        if name in bones:
            stretched[j] *= factor
    ratio = retarget.leg_length_m(sk.parents, stretched) / retarget.leg_length_m(sk.parents, sk.offsets)
    dst.mkdir()
    for f in sorted(src.glob("*.bvh")):
        out, current, motion = [], None, False
        for line in f.read_text().splitlines():
            t = line.split()
            if motion and t and not t[0].startswith("Frame"):
                line = " ".join([f"{float(v) * ratio:.5f}" for v in t[:3]] + t[3:])
            elif t and t[0] in ("ROOT", "JOINT"):
                current = " ".join(t[1:])
            elif t and t[0] == "End":
                current = None
            elif t and t[0] == "OFFSET" and current in bones:
                line = "OFFSET " + " ".join(f"{float(v) * factor:.5f}" for v in t[1:])
            elif t and t[0] == "MOTION":
                motion = True
            out.append(line)
        (dst / f"s2_{f.name}").write_text("\n".join(out) + "\n")


def _walk_skates(group, seeds) -> list[float]:
    """Foot skate (m/s, mgcore.physics.quality) of a 20 s walk per seed over `group`'s default graph (as `mg walk`)."""
    from mgcore.database.distance import build_database
    from mgcore.physics import quality
    from mgcore.physics.body import build_body, compute_momentum
    from mgcore.synthesis.graph import build_graph
    from mgcore.synthesis.walk import Walker

    body = build_body(group.skeleton)
    graph = build_graph(build_database(group, compute_momentum(group, body), body=body), group)
    ref = quality.source_reference(group, body)
    out = []
    for seed in seeds:
        walker = Walker(graph, seed=seed)
        frames = walker.take_seconds(20.0)
        assert len(frames) == 600 and len(walker.transitions) > 5
        q = quality.measure_walk(frames, group, body, graph.window, reference=ref, momentum=False,
                                 transition_frames=[t.frame for t in walker.transitions])
        out.append(q["foot_skate_m_s"])
    return out


def test_walk_over_two_subjects_skates_no_more_than_over_one(shared_bvh, tmp_path):
    src = shared_bvh / "cmu-walks"
    mixed = tmp_path / "mixed"
    mixed.mkdir()
    for f in src.glob("*.bvh"):
        (mixed / f.name).symlink_to(f)
    _second_subject(src, mixed / "subject2")
    result = load_motions(mixed, fps=30)
    assert len(result.groups) == 1
    g = result.groups[0]
    assert g.n_clips == 24 and g.n_skeletons == 2 and g.max_bone_length_diff == pytest.approx(0.14, abs=1e-3)
    one = g.skeleton_set == 0
    assert np.all(g.height_m[~one] > g.height_m[one].max())  # each clip reports its own height
    # 20 s walks, the same seeds over both folders. One seed's skate varies 1.7x between seeds on one subject
    # (0.017-0.029 m/s), so the means over five seeds are compared (walks are cheap; loading and the database
    # are the cost).
    seeds = range(5)
    single = np.mean(_walk_skates(load_motions(src, fps=30).groups[0], seeds))
    both = np.mean(_walk_skates(g, seeds))
    assert both <= 1.5 * single, (both, single)


@pytest.mark.parametrize("factor", [0.8, 1.07, 1.25])
def test_a_uniformly_scaled_subject_retargets_exactly_onto_the_original(tmp_path, factor):
    from mgcore.motion.bvh import write_bvh

    a = load_motions(MIXED / "subject_a.bvh", fps=0).groups[0]
    folder = tmp_path / "two"
    folder.mkdir()
    write_bvh(folder / "a.bvh", a.skeleton, a.root_pos_m, a.local_quat, a.dt_s)
    big = a.skeleton.scaled(factor)
    write_bvh(folder / "b.bvh", big, a.root_pos_m * factor, a.local_quat, a.dt_s)
    g = load_motions(folder, fps=0, scale=1.0).groups[0]
    assert g.n_skeletons == 2 and g.root_scale[1] == pytest.approx(1.0 / factor, rel=1e-6)
    # Same rotations, root scaled back by the leg ratio: the same world motion, frame for frame.
    np.testing.assert_allclose(g.world_pos_m[g.clip_slice(1)], g.world_pos_m[g.clip_slice(0)], atol=1e-5)
    assert g.height_m[1] == pytest.approx(factor * g.height_m[0], rel=1e-4)
