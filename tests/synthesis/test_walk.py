"""mgcore.synthesis.walk: seeded walks, Kovar's alignment and blend, swaps, empty graphs, BVH export and the `mg walk`
CLI."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mgcore.database.distance import CandidateTable
from mgcore.motion.bvh import Skeleton
from mgcore.motion.kinematics import forward_kinematics, quat_mul, slerp, yaw_quat
from mgcore.synthesis.graph import build_graph, empty_graph
from mgcore.synthesis.walk import POLICIES, Walker, blend_weights

# ---- a synthetic, exactly periodic motion ----------------------------------------------------------------------
# A canonical motion m(t): period P frames, drifting v m/frame along +x, so m(t + P) = m(t) shifted by v·P. Each clip
# c plays m(t0_c + f) placed in the world by a yaw transform G_c. A pair (A_i, B_j) whose windows are a whole number
# of periods apart is then an exact match, with a known alignment.
P, V, K = 20, 0.05, 5
PARENTS = np.array([-1, 0, 1, 2])
OFFSETS = np.array([[0.0, 1.0, 0.0], [0.0, 0.5, 0.0], [0.3, 0.0, 0.0], [0.3, 0.0, 0.0]])


def yaw_apply(T, xz):
    th, x, z = T
    c, s = np.cos(th), np.sin(th)
    return np.stack([c * xz[..., 0] + s * xz[..., 1] + x, -s * xz[..., 0] + c * xz[..., 1] + z], axis=-1)


def compose(T1, T2):
    """T1 ∘ T2 (apply T2 first)."""
    x, z = yaw_apply((T1[0], 0.0, 0.0), np.array([T2[1], T2[2]]))
    return (T1[0] + T2[0], x + T1[1], z + T1[2])


def inverse(T):
    x, z = yaw_apply((-T[0], 0.0, 0.0), np.array([T[1], T[2]]))
    return (-T[0], -x, -z)


def canonical(t):
    t = np.asarray(t, float)
    ph = 2 * np.pi * t / P
    root = np.stack([V * t, 1.0 + 0.05 * np.sin(ph), np.zeros_like(t)], axis=-1)
    q = np.zeros((t.shape[0], 4, 4))
    q[..., 3] = 1.0
    q[:, 0] = yaw_quat(0.2 * np.sin(ph))
    q[:, 1] = np.stack([np.sin(0.15 * np.sin(ph)), 0 * t, 0 * t, np.cos(0.15 * np.sin(ph))], -1)
    q[:, 2] = np.stack([0 * t, 0 * t, np.sin(0.25 * np.cos(ph)), np.cos(0.25 * np.cos(ph))], -1)
    return root, q


def periodic_group(placements, length=60):
    """Clips c = 0.. with (t0_c, G_c) from `placements`; returns a MotionGroup-like namespace."""
    roots, quats = [], []
    for t0, G in placements:
        r, q = canonical(t0 + np.arange(length))
        r[:, [0, 2]] = yaw_apply(G, r[:, [0, 2]])
        q[:, 0] = quat_mul(yaw_quat(G[0]), q[:, 0])
        roots.append(r)
        quats.append(q)
    root = np.concatenate(roots)
    quat = np.concatenate(quats)
    world, world_rot = forward_kinematics(PARENTS, OFFSETS, quat, root)
    n = len(placements)
    ranges = np.stack([np.arange(n) * length, np.arange(1, n + 1) * length], axis=1).astype(np.int64)
    skel = Skeleton(names=("Hips", "Spine", "Arm", "Arm_End"), parents=PARENTS, offsets=OFFSETS,
                    is_end_site=np.array([False, False, False, True]))
    return SimpleNamespace(id=0, skeleton=skel, fps=30.0, dt_s=1 / 30, clip_names=[f"c{i}" for i in range(n)],
                           clip_ranges=ranges, clip_index=np.repeat(np.arange(n), length).astype(np.int64),
                           root_pos_m=root, local_quat=quat, world_pos_m=world, world_rot=world_rot,
                           n_frames=n * length)


PLACEMENTS = [(0, (0.0, 0.0, 0.0)), (7, (0.7, 3.0, -2.0)), (13, (-2.0, -1.0, 4.0))]


def exact_table(group, placements, d_of=lambda i, j: 0.001):
    """Every pair (A_i, B_j) whose windows are whole periods apart (skipping trivial self-transitions), with its exact
    alignment M = G_A ∘ shift(vΔ) ∘ G_B⁻¹ (maps B into A's frame)."""
    ranges = group.clip_ranges
    rows = []
    for ca, (ta, Ga) in enumerate(placements):
        for cb, (tb, Gb) in enumerate(placements):
            for i in range(int(ranges[ca, 0]), int(ranges[ca, 1]) - K + 1):
                for j in range(int(ranges[cb, 0]) + K - 1, int(ranges[cb, 1])):
                    delta = (ta + i - ranges[ca, 0]) - (tb + j - K + 1 - ranges[cb, 0])
                    if delta % P or (ca == cb and abs(i - j) < K):
                        continue
                    M = compose(Ga, compose((0.0, V * delta, 0.0), inverse(Gb)))
                    rows.append((i, j, d_of(i, j), *M))
    r = np.array(rows)
    return CandidateTable(a=r[:, 0].astype(np.int64), b=r[:, 1].astype(np.int64), D=r[:, 2], theta=r[:, 3],
                          x0=r[:, 4], z0=r[:, 5], lin=np.ones(len(r)), ang=np.ones(len(r)), force=np.ones(len(r)),
                          torque=np.ones(len(r)))


@pytest.fixture(scope="module")
def periodic():
    group = periodic_group(PLACEMENTS)
    rng = np.random.default_rng(5)
    table = exact_table(group, PLACEMENTS)
    table.D[:] = rng.uniform(0.0, 0.02, len(table))
    db = SimpleNamespace(window=K, candidates={"pointcloud": table, "momentum": table})
    return group, db


def test_blend_weights_match_kovar_at_k10():
    expected = [0.972, 0.896, 0.784, 0.648, 0.5, 0.352, 0.216, 0.104, 0.028, 0.0]
    np.testing.assert_allclose(blend_weights(10), expected, atol=5e-4)
    assert blend_weights(1).tolist() == [0.0]


def test_alignment_keeps_the_world_root_path_exact(periodic):
    """All transitions are exact matches, so whatever the walk does, the world root moves on one straight line at
    v per frame: any sign error in the alignment or its composition would bend or break it."""
    group, db = periodic
    g = build_graph(db, group, "pointcloud", 0.02, 0, 0)
    assert g.n_transitions > 50
    for seed in range(3):
        w = Walker(g, seed)
        fr = w.take(600)
        assert len(w.transitions) > 10 and {t.from_clip for t in w.transitions} == {"c0", "c1", "c2"}
        step = np.diff(fr.root_pos_m[:, [0, 2]], axis=0)
        np.testing.assert_allclose(np.linalg.norm(step, axis=1), V, atol=1e-9)
        np.testing.assert_allclose(step, np.broadcast_to(step[0], step.shape), atol=1e-9)
        # world joints agree with FK of the output rotations and roots (root rotation yawed into the world)
        world, _ = forward_kinematics(PARENTS, OFFSETS, fr.local_quat, fr.root_pos_m)
        np.testing.assert_allclose(fr.world_pos_m, world, atol=1e-9)
        # a transition is logged at its first blended frame; the last blend may run past the 600 frames taken
        starts = np.array([t.frame for t in w.transitions])
        expect = np.zeros(600, bool)
        for f0 in starts:
            expect[f0:f0 + K] = True
        np.testing.assert_array_equal(fr.blending, expect)


def test_same_seed_same_walk_and_next_frame_equals_take(periodic):
    group, db = periodic
    g = build_graph(db, group, "pointcloud", 0.02, 0, 0)
    a, b, c = Walker(g, 11), Walker(g, 11), Walker(g, 12)
    fa = a.take(400)
    frames = [b.next_frame() for _ in range(400)]
    np.testing.assert_array_equal(fa.root_pos_m, np.array([f.root_pos_m for f in frames]))
    np.testing.assert_array_equal(fa.local_quat, np.array([f.local_quat for f in frames]))
    np.testing.assert_array_equal(fa.blending, [f.blending for f in frames])
    assert [f.index for f in frames] == list(range(400))
    assert a.transitions == b.transitions
    fc = c.take(400)
    assert not np.array_equal(fa.root_pos_m, fc.root_pos_m)


def test_blend_formula_root_lerp_and_joint_slerp():
    """Misaligned on purpose: a two-node cycle A20 → A34 (arrive A35) → A20, alignment (0.4, 0.3, −0.2)."""
    k = 10
    group = periodic_group([(0, (0.0, 0.0, 0.0))], length=60)
    table = CandidateTable(a=np.array([40]), b=np.array([24]), D=np.array([0.004]), theta=np.array([0.4]),
                           x0=np.array([0.3]), z0=np.array([-0.2]), lin=np.array([2.0]), ang=np.array([0.5]),
                           force=np.array([30.0]), torque=np.array([4.0]))
    g = build_graph(SimpleNamespace(window=k, candidates={"pointcloud": table}), group, "pointcloud", 1, 0, 0)
    assert g.stats()["nodes"] == 2
    w = Walker(g, 0)
    fr = w.take(80)
    t0 = w.transitions[0]
    assert (t0.from_clip, t0.from_frame, t0.to_clip, t0.to_frame) == ("c0", 40, "c0", 24)
    assert (t0.D, t0.lin, t0.ang) == (0.004, 2.0, 0.5)
    f0 = t0.frame  # before the first transition the world transform is the identity
    i, j = 40, 24
    alpha = blend_weights(k)
    ra = group.root_pos_m[i:i + k]
    rb = group.root_pos_m[j - k + 1:j + 1].copy()
    rb[:, [0, 2]] = yaw_apply((0.4, 0.3, -0.2), rb[:, [0, 2]])
    np.testing.assert_allclose(fr.root_pos_m[f0:f0 + k], alpha[:, None] * ra + (1 - alpha[:, None]) * rb, atol=1e-12)
    qa = group.local_quat[i:i + k]
    qb = group.local_quat[j - k + 1:j + 1].copy()
    qb[:, 0] = quat_mul(yaw_quat(0.4), qb[:, 0])
    expect = slerp(qb, qa, alpha[:, None])
    dots = np.abs(np.sum(fr.local_quat[f0:f0 + k] * expect, axis=-1))
    np.testing.assert_allclose(dots, 1.0, atol=1e-12)
    assert fr.blending[f0:f0 + k].all() and not fr.blending[f0 + k]
    # After the blend: B_{j+1} under the composed transform
    rnext = group.root_pos_m[j + 1].copy()
    rnext[[0, 2]] = yaw_apply((0.4, 0.3, -0.2), rnext[[0, 2]])
    np.testing.assert_allclose(fr.root_pos_m[f0 + k], rnext, atol=1e-12)
    assert fr.frame[f0 + k] == j + 1 and fr.frame[f0] == i  # clip-local source frames
    assert w.mean_transition_distance == pytest.approx(0.004)


def test_weighted_policy_prefers_low_d(periodic):
    group, _ = periodic
    table = exact_table(group, PLACEMENTS, d_of=lambda i, j: 0.0001 if (i + j) % 2 else 0.02)
    db = SimpleNamespace(window=K, candidates={"pointcloud": table})
    g = build_graph(db, group, "pointcloud", 1.0, 0, 0)
    uni, wei = Walker(g, 3, policy="uniform"), Walker(g, 3, policy="weighted")
    uni.take(3000)
    wei.take(3000)
    assert wei.mean_transition_distance < uni.mean_transition_distance
    with pytest.raises(ValueError, match="policy"):
        Walker(g, 0, policy="greedy")


def max_step(fr):
    return float(np.max(np.linalg.norm(np.diff(fr.root_pos_m, axis=0), axis=1)))


def test_empty_graph_loops_the_clip_without_a_root_jump(periodic):
    group, db = periodic
    g = build_graph(SimpleNamespace(window=K, candidates={"pointcloud": CandidateTable.empty()}), group,
                    "pointcloud", 0.0, 0, 0)
    assert g.is_empty
    w = Walker(g, 0)
    fr = w.take(200)  # clip c0 is 60 frames: it loops three times
    assert w.transitions == [] and w.mean_transition_distance is None
    assert fr.clip.tolist() == [0] * 200 and fr.frame.tolist()[58:62] == [58, 59, 0, 1]
    step = np.linalg.norm(np.diff(fr.root_pos_m[:, [0, 2]], axis=0), axis=1)
    np.testing.assert_allclose(step, V, atol=1e-9)  # the loop re-anchors the root: a step like any other
    assert Walker(empty_graph(group, K), 1).take(5).root_pos_m.shape == (5, 3)


def test_swap_graph_switches_at_a_node_and_keeps_the_root_continuous(periodic):
    group, db = periodic
    g1 = build_graph(db, group, "pointcloud", 0.02, 0, 0)
    # g2 keeps only the transitions into or out of clip c2, so it differs from g1.
    t = db.candidates["pointcloud"]
    keep = (t.a >= 120) | (t.b >= 120)
    t2 = CandidateTable(**{f: v[keep] for f, v in t.arrays().items()})
    g2 = build_graph(SimpleNamespace(window=K, candidates={"pointcloud": t2}), group, "pointcloud", 0.02, 0, 0)
    assert not g2.is_empty and g2.n_transitions < g1.n_transitions
    pairs2 = set(zip(g2.trans_a.tolist(), g2.trans_b.tolist(), strict=True))
    w = Walker(g1, 4)
    first = w.take(97)
    w.swap_graph(g2)
    second = w.take(900)
    n_before = sum(1 for r in w.transitions if r.frame < 97)  # a blend under way finishes on g1
    after = w.transitions[n_before:]
    assert after, "the walk goes on taking transitions after the swap"
    starts = group.clip_ranges[:, 0]
    names = {n: c for c, n in enumerate(group.clip_names)}
    for r in after:
        i = starts[names[r.from_clip]] + r.from_frame
        j = starts[names[r.to_clip]] + r.to_frame
        assert (i, j) in pairs2
    assert w.graph is g2
    both = np.concatenate([first.root_pos_m, second.root_pos_m])
    np.testing.assert_allclose(np.linalg.norm(np.diff(both[:, [0, 2]], axis=0), axis=1), V, atol=1e-9)


def test_swap_to_empty_and_back(periodic):
    group, db = periodic
    g1 = build_graph(db, group, "pointcloud", 0.02, 0, 0)
    empty = empty_graph(group, K)
    w = Walker(g1, 2)
    a = w.take(50)
    w.swap_graph(empty)
    b = w.take(150)  # no transition: the clip plays out and loops, re-anchored
    n_tr = len(w.transitions)
    assert all(r.frame < 50 + K for r in w.transitions)
    w.swap_graph(g1)
    c = w.take(300)
    assert len(w.transitions) > n_tr
    both = np.concatenate([a.root_pos_m, b.root_pos_m, c.root_pos_m])
    np.testing.assert_allclose(np.linalg.norm(np.diff(both[:, [0, 2]], axis=0), axis=1), V, atol=1e-9)
    with pytest.raises(ValueError, match="same motion group"):
        w.swap_graph(empty_graph(periodic_group(PLACEMENTS[:1]), K))


def test_swap_to_a_graph_elsewhere_restarts_at_its_node_at_clip_end(periodic):
    """The new graph has nodes in clip c2 only: the walker plays c0 to its end, then restarts at a c2 node with the
    root re-anchored (no jump), and walks the new graph from there."""
    group, db = periodic
    t = db.candidates["pointcloud"]
    keep = (t.a >= 120) & (t.b >= 120)
    g2 = build_graph(SimpleNamespace(window=K, candidates={"pointcloud": CandidateTable(
        **{f: v[keep] for f, v in t.arrays().items()})}), group, "pointcloud", 0.02, 0, 0)
    assert set(g2.node_clip.tolist()) == {2}
    w = Walker(empty_graph(group, K), 0)
    a = w.take(10)
    w.swap_graph(g2)
    b = w.take(300)
    clips = np.concatenate([a.clip, b.clip])
    assert clips[:60].tolist() == [0] * 60 and set(clips[60:].tolist()) == {2}
    assert w.transitions and all(r.from_clip == r.to_clip == "c2" for r in w.transitions)
    both = np.concatenate([a.root_pos_m, b.root_pos_m])
    np.testing.assert_allclose(np.linalg.norm(np.diff(both[:, [0, 2]], axis=0), axis=1), V, atol=1e-9)


@settings(max_examples=50, deadline=None)
@given(st.data())
def test_random_graphs_and_swaps_never_break_the_root_path(periodic, data):
    """Random subsets of the exact transitions, random seeds and policies, swaps at random times (empty graphs
    included): the walk never fails and its root always moves by exactly v per frame."""
    group, db = periodic
    t = db.candidates["pointcloud"]

    def random_graph():
        rng = np.random.default_rng(data.draw(st.integers(0, 2**31)))
        keep = rng.random(len(t)) < data.draw(st.sampled_from([0.0, 0.01, 0.1, 1.0]))
        sub = CandidateTable(**{f: v[keep] for f, v in t.arrays().items()})
        pc = data.draw(st.floats(0.0, 0.03))
        return build_graph(SimpleNamespace(window=K, candidates={"pointcloud": sub}), group, "pointcloud", pc, 0, 0)

    w = Walker(random_graph(), data.draw(st.integers(0, 2**31)), policy=data.draw(st.sampled_from(POLICIES)),
               min_transition_s=data.draw(st.sampled_from([0.0, 0.3, 1.0])))
    parts = []
    for _ in range(data.draw(st.integers(1, 4))):
        n = data.draw(st.integers(1, 150))
        if data.draw(st.booleans()):
            parts.append(w.take(n).root_pos_m)
        else:
            parts.append(np.array([w.next_frame().root_pos_m for _ in range(n)]))
        w.swap_graph(random_graph())
    roots = np.concatenate(parts)
    assert w.frames_emitted == roots.shape[0]
    np.testing.assert_allclose(np.linalg.norm(np.diff(roots[:, [0, 2]], axis=0), axis=1), V, atol=1e-9)


# ---- real data -------------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def cmu(cmu131_30fps):
    from mgcore.database.distance import build_database
    from mgcore.physics.body import build_body, compute_momentum

    group = cmu131_30fps
    return group, build_database(group, compute_momentum(group, build_body(group.skeleton)))


@pytest.mark.parametrize("mode", ["pointcloud", "hybrid", "momentum"])
def test_real_walk_root_jumps_within_twice_the_p99_step(cmu, mode):
    """The issue's criterion: across the blended transitions of a 60 s walk, the largest root displacement between
    consecutive frames is at most 2× the 99th percentile of within-clip root displacement."""
    from mgcore.synthesis.graph import DEFAULT_ANG, DEFAULT_LIN, DEFAULT_PC

    group, db = cmu
    same_clip = group.clip_index[1:] == group.clip_index[:-1]
    p99 = np.percentile(np.linalg.norm(np.diff(group.root_pos_m, axis=0), axis=1)[same_clip], 99)
    g = build_graph(db, group, mode, DEFAULT_PC, DEFAULT_LIN, DEFAULT_ANG)
    w = Walker(g, 0)
    fr = w.take_seconds(60.0)
    assert len(fr) == 1800 and len(w.transitions) >= 20
    step = np.linalg.norm(np.diff(fr.root_pos_m, axis=0), axis=1)
    blended = fr.blending[1:] | fr.blending[:-1]
    assert step[blended].max() <= 2.0 * p99
    assert w.mean_transition_distance == pytest.approx(np.mean([t.D for t in w.transitions]))


def run_cli(argv):
    import argparse

    from mgcore.cli import walk as cli_walk

    parser = argparse.ArgumentParser(prog="mg")
    cli_walk.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(argv)
    return args.func(args)


def test_cli_walk_writes_bvh_readable_by_mg_and_pypi_bvh(shared_bvh, cmu, tmp_path, capsys):
    from bvh import Bvh

    from mgcore.motion.bvh import read_bvh
    from mgcore.motion.dataset import load_motions

    out = tmp_path / "walk.bvh"
    rc = run_cli(["walk", str(shared_bvh / "cmu131"), "--seconds", "10", "--seed", "3", "--out", str(out),
                  "--json", "--no-cleanup", "--cache", str(tmp_path / "cache")])
    assert rc == 0
    data = json.loads(capsys.readouterr().out)
    assert data["frames"] == 300 and data["seconds"] == pytest.approx(10.0) and data["cleanup"] is False
    assert {"nodes", "edges", "coverage", "mean_D"} <= set(data["graph"])
    assert data["transitions"] and set(data["transitions"][0]) == {"frame", "from", "to", "D", "lin", "ang"}
    assert data["mean_transition_distance"] == pytest.approx(np.mean([t["D"] for t in data["transitions"]]))

    f = read_bvh(out)
    assert f.n_frames == 300 and f.frame_time_s == pytest.approx(1 / 30, rel=1e-6)
    with open(out) as fh:
        parsed = Bvh(fh.read())
    assert parsed.nframes == 300
    assert len(parsed.get_joints_names()) == int((~f.skeleton.is_end_site).sum())
    # mg loads it back (native rate) as the walk the API gives for the same seed, to the file's 6 decimals
    back = load_motions(out, fps=0).groups[0]
    group, db = cmu
    walk = Walker(build_graph(db, group), seed=3).take(300)
    assert back.n_frames == 300
    np.testing.assert_allclose(back.root_pos_m, walk.root_pos_m, atol=1e-5)
    np.testing.assert_allclose(back.world_pos_m, walk.world_pos_m, atol=1e-3)


def test_cli_walk_and_graph_text_output(shared_bvh, tmp_path, capsys):
    import argparse

    from mgcore.cli import graph as cli_graph

    cache = ["--cache", str(tmp_path / "cache")]
    assert run_cli(["walk", str(shared_bvh / "cmu131"), "--seconds", "3", "--policy", "weighted", *cache]) == 0
    out = capsys.readouterr().out
    assert "90 frames" in out and "mean transition D" in out
    parser = argparse.ArgumentParser(prog="mg")
    cli_graph.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["graph", str(shared_bvh / "cmu131"), "--mode", "momentum", *cache])
    assert args.func(args) == 0
    out = capsys.readouterr().out
    assert "density_report" in out and "before pruning" in out


def test_cli_walk_rejects_bad_input(shared_bvh, tmp_path):
    from mgcore.cli.common import CLIError

    cache = ["--cache", str(tmp_path / "cache")]
    with pytest.raises(CLIError, match="seconds"):
        run_cli(["walk", str(shared_bvh / "cmu131"), "--seconds", "0", *cache])
    with pytest.raises(CLIError, match="pc"):
        run_cli(["walk", str(shared_bvh / "cmu131"), "--pc", "-1", *cache])


def test_cli_walk_empty_graph_plays_straight(shared_bvh, tmp_path, capsys):
    rc = run_cli(["walk", str(shared_bvh / "cmu131"), "--mode", "pointcloud", "--pc", "0", "--seconds", "2",
                  "--json", "--cache", str(tmp_path / "cache")])
    assert rc == 0
    captured = capsys.readouterr()
    data = json.loads(captured.out)
    assert data["frames"] == 60 and data["transitions"] == [] and data["mean_transition_distance"] is None
    assert "no candidate transition" in captured.err


# ---- minimum time between transitions, placement, controller hook, cleanup -------------------------------------

def replay_rule(graph, seed, n_frames, policy, min_frames):
    """The documented rule (module docstring of mgcore.synthesis.walk), replayed edge by edge with the walker's rng
    stream: returns [(walk frame of the blend's start, transition index)]."""
    rng = np.random.default_rng(seed)
    ptr, order = graph.out_edges()
    seg = graph.segment_out_edge()
    node = int(rng.integers(graph.n_nodes))
    t, since, out = 0, 0, []
    while t < n_frames:
        edges = order[ptr[node]:ptr[node + 1]]
        if since < min_frames and seg[node] >= 0:
            e = int(seg[node])
        elif edges.shape[0] == 1:
            e = int(edges[0])
        elif policy == "uniform":
            e = int(edges[rng.integers(edges.shape[0])])
        else:
            d = graph.edge_D()[edges]
            w = np.exp(-(d - d.min()) / max(graph.mean_D or 1.0, 1e-12))
            cum = np.cumsum(w)
            e = int(edges[min(int(np.searchsorted(cum, rng.random() * cum[-1], side="right")), edges.shape[0] - 1)])
        if graph.edge_kind[e] == 1:
            out.append((t, int(graph.edge_trans[e])))
            since, t = 0, t + graph.window
        else:
            n = int(graph.node_frame[graph.edge_dst[e]] - graph.node_frame[graph.edge_src[e]])
            since, t = since + n, t + n
        node = int(graph.edge_dst[e])
    return out


@pytest.mark.parametrize("policy", POLICIES)
@pytest.mark.parametrize("min_s", [0.0, 0.4, 1.0])
def test_min_transition_rule_is_the_documented_one(periodic, policy, min_s):
    group, db = periodic
    g = build_graph(db, group, "pointcloud", 0.02, 0, 0)
    w = Walker(g, 7, policy=policy, min_transition_s=min_s)
    w.take(900)
    starts = group.clip_ranges[:, 0]
    names = {n: c for c, n in enumerate(group.clip_names)}
    got = [(r.frame, starts[names[r.from_clip]] + r.from_frame, starts[names[r.to_clip]] + r.to_frame)
           for r in w.transitions]
    ref = [(f, int(g.trans_a[t]), int(g.trans_b[t])) for f, t in replay_rule(g, 7, 900, policy, w.min_frames)]
    assert got == ref and len(got) > 5
    assert w.min_frames == round(min_s * 30)


def test_min_transition_gap_and_setter(periodic):
    group, db = periodic
    g = build_graph(db, group, "pointcloud", 0.02, 0, 0)
    fast, slow = Walker(g, 3, min_transition_s=0.0), Walker(g, 3, min_transition_s=1.5)
    fast.take(1200)
    slow.take(1200)
    assert len(slow.transitions) < len(fast.transitions)
    seg = g.segment_out_edge()
    starts = group.clip_ranges[:, 0]
    names = {n: c for c, n in enumerate(group.clip_names)}
    for prev, cur in zip(slow.transitions, slow.transitions[1:], strict=False):
        if cur.frame - (prev.frame + K) < slow.min_frames:  # too soon: only from a node without continuation
            c = names[cur.from_clip]
            assert seg[g.node_at(c, starts[c] + cur.from_frame)] < 0
    slow.min_transition_s = 0.5
    assert slow.min_frames == 15 and slow.min_transition_s == 0.5
    with pytest.raises(ValueError, match="min_transition_s"):
        slow.min_transition_s = -1
    with pytest.raises(ValueError, match="min_transition_s"):
        Walker(g, 0, min_transition_s=float("nan"))


def test_place_sets_the_start_point_and_heading(periodic):
    from mgcore.synthesis.walk import root_heading

    group, db = periodic
    g = build_graph(db, group, "pointcloud", 0.02, 0, 0)
    w = Walker(g, 0)
    w.place(2.0, -3.0, 0.7, node=5)
    f = w.next_frame()
    np.testing.assert_allclose(f.root_pos_m[[0, 2]], [2.0, -3.0], atol=1e-12)
    assert float(root_heading(f.local_quat[0])) == pytest.approx(0.7)
    assert (f.clip, f.frame + group.clip_ranges[f.clip, 0]) == (g.node_clip[5], g.node_frame[5])
    with pytest.raises(ValueError, match="before the first frame"):
        w.place(0, 0, 0)


def test_controller_hook_checks_the_edge(periodic):
    group, db = periodic
    g = build_graph(db, group, "pointcloud", 0.02, 0, 0)

    class Bad:
        def choose_edge(self, decision, allowed):
            return int(g.n_edges + 5)

    class Defer:
        def choose_edge(self, decision, allowed):
            return -1

    w = Walker(g, 1)
    w.set_controller(Bad())
    with pytest.raises(ValueError, match="not allowed"):
        w.take(100)
    a, b = Walker(g, 9), Walker(g, 9)
    b.set_controller(Defer())  # −1: the walker's own random choice, the same stream
    np.testing.assert_array_equal(a.take(300).root_pos_m, b.take(300).root_pos_m)
    assert b.controller is not None


def test_cleanup_stream_equals_between_next_frame_and_take_and_keeps_the_floor_path(shared_bvh, games105_db):
    group, db = games105_db
    g = build_graph(db, group)
    a, b, raw = Walker(g, 2, cleanup=True), Walker(g, 2), Walker(g, 2)
    fa = a.take(200)
    b.cleanup = True
    fb = [b.next_frame() for _ in range(200)]
    fr = raw.take(200)
    np.testing.assert_array_equal(fa.world_pos_m, np.array([f.world_pos_m for f in fb]))
    assert [f.index for f in fb] == list(range(200)) and a.frames_emitted == 200
    np.testing.assert_array_equal(fa.root_pos_m[:, [0, 2]], fr.root_pos_m[:, [0, 2]])
    assert not np.allclose(fa.world_pos_m, fr.world_pos_m)
    # switched off: the frames already made come out uncleaned, then the raw walk goes on seamlessly
    a.cleanup = False
    rest = a.take(100)
    np.testing.assert_array_equal(rest.root_pos_m[:, [0, 2]], raw.take(100).root_pos_m[:, [0, 2]])
    a.cleanup = True
    assert len(a.take(50)) == 50


def test_cli_walk_cleans_the_feet_by_default(shared_bvh, tmp_path, capsys):
    cache = ["--cache", str(tmp_path / "cache")]
    out = {}
    for flag in ([], ["--no-cleanup"]):
        assert run_cli(["walk", str(shared_bvh / "games105"), "--seconds", "20", "--json", *flag, *cache]) == 0
        out[bool(flag)] = json.loads(capsys.readouterr().out)
    clean, raw = out[False], out[True]
    assert clean["cleanup"] is True and raw["cleanup"] is False
    assert clean["transitions"] == raw["transitions"]  # the same walk
    q, q0 = clean["quality"], raw["quality"]
    assert q["foot_skate_m_s"] < q0["foot_skate_m_s"] and q["foot_skate_blend_m_s"] < q0["foot_skate_blend_m_s"]
    assert q["foot_skate_m_s"] <= 1.3 * q["source_foot_skate_m_s"] + 0.01


@pytest.mark.parametrize("policy", POLICIES)
def test_walks_on_short_real_clips_are_never_trapped(cmu_short_db, policy):
    """Eleven 2 s CMU walks: the SCC-pruned graph has loops the 1 s gap cannot leave (a walker that ignored the gap
    took one transition ~100 times in a row in 120 s, every seed). On the gap view, 120 s walks repeat a transition at
    most MAX_REPEAT times in a row, and keep taking transitions."""
    from mgcore.synthesis.walk import MAX_REPEAT

    group, db = cmu_short_db
    graph = build_graph(db, group)
    assert graph.gap_view(30).trap_edges > 0 and graph.gap_view(0).complete
    for seed in range(4):
        walker = Walker(graph, seed=seed, policy=policy)
        walker.take(120 * 30)
        stats = walker.repeat_stats()
        assert stats["longest_repeat"] <= MAX_REPEAT and stats["forced_repeats"] == 0
        assert stats["trap_edges"] == graph.gap_view(30).trap_edges
        taken = {(t.from_clip, t.from_frame, t.to_clip, t.to_frame) for t in walker.transitions}
        assert len(walker.transitions) > 60 and len(taken) > 20  # it walks the graph, not one loop
