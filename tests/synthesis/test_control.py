"""mgcore.synthesis.control: edge tables, polyline helpers, the beam search, the path/goal/steer controllers and `mg
path`."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mgcore.synthesis import control
from mgcore.synthesis.graph import build_graph
from mgcore.synthesis.walk import Walker
from tests.synthesis.test_walk import PLACEMENTS, K, exact_table, periodic_group

SQUARE = np.array([[0, 0], [6, 0], [6, 6], [0, 6], [0, 0]], float)


class Recorder:
    """A controller that picks a random allowed edge and records what it saw."""

    def __init__(self, seed=0):
        self.rng = np.random.default_rng(seed)
        self.decisions, self.edges = [], []

    def choose_edge(self, decision, allowed):
        e = int(allowed[self.rng.integers(len(allowed))])
        self.decisions.append(decision)
        self.edges.append(e)
        return e


@pytest.fixture(scope="module")
def periodic_graph():
    from types import SimpleNamespace

    group = periodic_group(PLACEMENTS)
    table = exact_table(group, PLACEMENTS)
    table.D[:] = np.random.default_rng(2).uniform(0.0, 0.02, len(table))
    # misaligned transitions too: the tables must follow the walker's blend, not only exact matches
    table.theta[::7] += 0.3
    table.x0[::5] += 0.2
    db = SimpleNamespace(window=K, candidates={"pointcloud": table})
    return group, build_graph(db, group, "pointcloud", 0.02, 0, 0)


@pytest.fixture(scope="module")
def builtin_graph(builtin_db):
    group, db = builtin_db
    return group, build_graph(db, group)


def test_edge_tables_reproduce_the_walkers_root_path_exactly(periodic_graph, builtin_graph):
    """Composing the per-edge tables from the first decision's pose gives the root floor path the walker plays,
    blends included, to rounding."""
    for _, graph in (periodic_graph, builtin_graph):
        tab = control.EdgeTables.from_graph(graph)
        rec = Recorder(1)
        w = Walker(graph, seed=4, min_transition_s=0.2)
        w.set_controller(rec)
        fr = w.take(500)
        assert sum(graph.edge_kind[e] == 1 for e in rec.edges) >= 5
        d0 = rec.decisions[0]
        pts, starts = control.rollout_xz(tab, np.array(rec.edges), d0.x_m, d0.z_m, d0.heading_rad)
        n = min(len(pts), 500 - d0.index)
        np.testing.assert_allclose(pts[:n], fr.root_pos_m[d0.index:d0.index + n][:, [0, 2]], atol=1e-9)
        # a decision's pose is the node's (unblended) frame: the first frame its edge plays, if a segment
        seg = [i for i, e in enumerate(rec.edges) if graph.edge_kind[e] == 0 and starts[i] < n]
        for i in seg[3::7]:
            di = rec.decisions[i]
            np.testing.assert_allclose(pts[starts[i]], [di.x_m, di.z_m], atol=1e-9)


def test_nearest_point_on_a_polyline():
    def nearest(p, poly):
        return control.nearest_on_polyline(p, poly)[0][0]

    poly = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0]])
    np.testing.assert_allclose(nearest(np.array([1.0, 2.0]), poly), [1.0, 0.0])
    np.testing.assert_allclose(nearest(np.array([5.0, 3.0]), poly), [4.0, 3.0])
    np.testing.assert_allclose(nearest(np.array([-3.0, -1.0]), poly), [0.0, 0.0])
    rng = np.random.default_rng(0)
    for _ in range(20):   # never farther than any vertex, and on the polyline
        p = rng.normal(size=2) * 5
        q = nearest(p, poly)
        assert np.linalg.norm(q - p) <= np.linalg.norm(poly - p, axis=1).min() + 1e-12
        assert min(abs(q[1]) if 0 <= q[0] <= 4 else np.inf, abs(q[0] - 4) if 0 <= q[1] <= 4 else np.inf) < 1e-12


def test_distance_and_projection_on_a_polyline():
    path = np.array([[0, 0], [4, 0], [4, 3]], float)
    pts = np.array([[2, 1], [5, 1.5], [-1, 0], [4, 5]], float)
    np.testing.assert_allclose(control.distance_to_polyline(pts, path), [1, 1, 1, 2])
    cum = control.polyline_arclength(path)
    assert cum.tolist() == [0, 4, 7]
    s, d = control.project_on_polyline([5, 1.5], path, cum, 0.0, 10.0)
    assert s == pytest.approx(5.5) and d == pytest.approx(1.0)
    # a window keeps the projection near the progress so far
    s, d = control.project_on_polyline([4.1, 0.1], path, cum, 4.5, 6.0)
    assert 4.5 <= s <= 6.0


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.floats(-20, 20), st.floats(-20, 20)), min_size=3, max_size=7), st.floats(0.3, 4.0))
def test_round_corners_keeps_the_ends_and_stays_near_the_corners(points, radius):
    p = np.array(points)
    assume_ok = np.all(np.linalg.norm(np.diff(p, axis=0), axis=1) > 0.5)
    if not assume_ok:
        return
    q = control.round_corners(p, radius)
    np.testing.assert_allclose(q[0], p[0])
    np.testing.assert_allclose(q[-1], p[-1])
    # never farther from the polyline than a full fillet of that radius can be (r/cos(φ/2) − r ≤ r·(√2 − 1) only for
    # right angles; bound generously by the radius itself) and never longer than it
    assert control.distance_to_polyline(q, p).max() <= radius + 1e-6
    assert control.polyline_arclength(q)[-1] <= control.polyline_arclength(p)[-1] + 1e-6


def test_round_corners_of_a_square_is_the_inscribed_circle():
    q = control.round_corners(SQUARE, 3.0, step_m=0.05)
    r = np.linalg.norm(q[1:-1] - [3, 3], axis=1)
    np.testing.assert_allclose(r, 3.0, atol=1e-9)


def _brute_force_cost(tab, node, x, z, h, since, min_frames, horizon, prm, path):
    """The best path-mode cost over every edge sequence of ≥ horizon frames (tiny graphs only)."""
    best = np.inf
    cum = control.polyline_arclength(path)

    def rec(node, x, z, h, since, t, arc, sig, cost, lx, lz):
        nonlocal best
        if t >= horizon:
            best = min(best, cost)
            return
        lo, hi = tab.ptr[node], tab.ptr[node + 1]
        seg = tab.seg_out[node]
        edges = [seg] if since < min_frames and seg >= 0 else tab.order[lo:hi].tolist()
        c, s = np.cos(h), np.sin(h)
        for e in edges:
            cc, a, sg, tt, px, pz = cost, arc, sig, t, lx, lz
            for k in range(tab.samp_ptr[e], tab.samp_ptr[e + 1]):
                wx = x + c * tab.samp_x[k] + s * tab.samp_z[k]
                wz = z - s * tab.samp_x[k] + c * tab.samp_z[k]
                step = np.hypot(wx - px, wz - pz)
                a += step
                px, pz = wx, wz
                if tt < horizon:
                    fc, sg = control._frame_cost(0, wx, wz, a, step, sg, tt / tab.fps, prm, path[:, 0].copy(),
                                                 path[:, 1].copy(), cum, 0.0)
                    cc += fc
                tt += 1
            nx = x + c * tab.dx[e] + s * tab.dz[e]
            nz = z - s * tab.dx[e] + c * tab.dz[e]
            rec(tab.dst[e], nx, nz, h + tab.dh[e], 0 if tab.kind[e] == 1 else since + tab.frames[e], tt, a, sg, cc,
                px, pz)

    rec(node, x, z, h, since, 0, 0.0, prm[1], 0.0, x, z)
    return best


def test_beam_search_with_a_wide_beam_is_exhaustive_on_a_tiny_graph():
    """Two clips, a handful of transitions: the widest beam finds the brute-force optimum, and a narrow beam a walk
    that is never better than it (the search can fail only one way)."""
    from types import SimpleNamespace

    from mgcore.database.distance import CandidateTable

    group = periodic_group(PLACEMENTS[:2], length=40)
    full = exact_table(group, PLACEMENTS[:2])
    for seed in range(50):  # a random handful of transitions that still leaves a cycle
        pick = np.random.default_rng(seed).choice(len(full), 6, replace=False)
        table = CandidateTable(**{f: v[pick] for f, v in full.arrays().items()})
        table.theta[:] += np.linspace(-0.6, 0.6, len(pick))
        graph = build_graph(SimpleNamespace(window=K, candidates={"pointcloud": table}), group, "pointcloud", 1.0,
                            0, 0)
        if graph.n_transitions >= 2:
            break
    assert graph.n_transitions >= 2
    tab = control.EdgeTables.from_graph(graph)
    path = np.array([[0.0, 0.0], [1.0, 0.5], [2.0, -0.5]])
    cum = control.polyline_arclength(path)
    # path mode's parameters; the reference time along the path (pace_profile) at a constant 1.5 m/s
    prm = np.concatenate([[1.5, 0.0, float(cum[-1]), 2.0, 0.0, 0.0, 0.0], cum / 1.5])
    horizon = 24
    for node in range(min(graph.n_nodes, 4)):
        ref = _brute_force_cost(tab, node, 0.1, -0.1, 0.3, 5, 3, horizon, prm, path)
        costs = {}
        for beam in (1, 10_000):
            out = np.empty(horizon + 1, np.int64)
            n, _ = control._beam_search(tab.ptr, tab.order, tab.dst, tab.kind, tab.frames, tab.dx, tab.dz, tab.dh,
                                        tab.samp_ptr, tab.samp_x, tab.samp_z, tab.seg_out, node, 0.1, -0.1, 0.3, 5, 3,
                                        horizon, tab.fps, beam, 0.0, 0, prm, path[:, 0].copy(), path[:, 1].copy(),
                                        control.polyline_arclength(path), out)
            assert n > 0 and tab.frames[out[:n]].sum() >= horizon
            costs[beam] = _walk_cost(tab, out[:n], node, horizon, prm, path)
        assert costs[10_000] == pytest.approx(ref, rel=1e-9)
        assert costs[1] >= ref - 1e-9


def _walk_cost(tab, edges, node, horizon, prm, path):
    pts, _ = control.rollout_xz(tab, edges, 0.1, -0.1, 0.3)
    cum = control.polyline_arclength(path)
    cost, arc, sig, lx, lz = 0.0, 0.0, prm[1], 0.1, -0.1
    for t, (wx, wz) in enumerate(pts[:horizon]):
        step = np.hypot(wx - lx, wz - lz)
        arc += step
        lx, lz = wx, wz
        fc, sig = control._frame_cost(0, wx, wz, arc, step, sig, t / tab.fps, prm, path[:, 0].copy(), path[:, 1].copy(),
                                      cum, 0.0)
        cost += fc
    return cost


def test_controller_contract(builtin_graph):
    group, graph = builtin_graph
    c = control.make_controller("path", graph, path_xz=[[0, 0], [5, 0]])
    assert c.mode == "path" and c.target_xz().shape == (2, 2) and c.route_xz().shape == (0, 2)
    w = Walker(graph, seed=0)
    w.set_controller(c)
    w.take(40)
    assert c.route_xz().shape[0] > 0 and np.isfinite(c.path_error_m)
    c.set_goal([1.0, 2.0])
    assert c.mode == "goal" and c.target_xz().tolist() == [[1.0, 2.0]]
    w.take(20)
    assert c.path_error_m == pytest.approx(np.linalg.norm(np.array([1.0, 2.0]) - c._root))
    c.set_steer([0.0, 2.0], speed_m_s=1.0)
    w.take(20)
    tgt = c.target_xz()
    assert c.mode == "steer" and tgt.shape == (2, 2) and np.isnan(c.path_error_m)
    np.testing.assert_allclose(tgt[1] - tgt[0], [0.0, 1.0])
    c.set_random()
    w.take(10)
    assert c.route_xz().shape == (0, 2) and not c.reached
    c.on_graph_swap(graph)
    s = c.stats()
    assert s["decisions"] > 0 and s["plans"] > 0 and s["planning_ms_max"] >= s["planning_ms_mean"] >= 0
    with pytest.raises(ValueError, match="mode"):
        control.make_controller("fly", graph)
    with pytest.raises(ValueError, match="path_xz"):
        control.make_controller("path", graph)
    with pytest.raises(ValueError, match="at least 2"):
        control.make_controller("path", graph, path_xz=[[0, 0]])
    with pytest.raises(ValueError, match="goal_xz"):
        control.make_controller("goal", graph, goal_xz=[1, 2, 3])


def _gaps(walker, graph, group, min_frames):
    """Frames played along clips between consecutive transitions; asserts each is ≥ min_frames except where the clip
    offered no continuation (a clip's last node forces a transition). Returns the gaps where it did."""
    gaps = np.diff([t.frame for t in walker.transitions]) - graph.window
    seg = graph.segment_out_edge()
    names = list(group.clip_names)
    free = []
    for t, gap in zip(walker.transitions[1:], gaps, strict=True):
        c = names.index(t.from_clip)
        has_continuation = seg[graph.node_at(c, group.clip_ranges[c, 0] + t.from_frame)] >= 0
        if has_continuation:
            assert gap >= min_frames, (gap, min_frames)
            free.append(int(gap))
    return free


def test_controllers_lower_the_walkers_minimum_gap_and_random_mode_keeps_it(builtin_graph):
    """The walker's 1 s (the viewer's default) keeps random walks calm; a controller in a controlled mode applies
    min(walker's, its own 0.5 s), so that it can turn; min_transition_s=None and random mode keep the walker's."""
    group, graph = builtin_graph
    fps = float(group.fps)
    dirs = [[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]]

    def steer_walk(**kw):
        w = Walker(graph, seed=1, min_transition_s=1.0)
        c = control.make_controller("steer", graph, direction_xz=dirs[0], **kw)
        w.set_controller(c)
        for i in range(4):  # a new direction every 2 s: the controller wants to turn often
            c.set_steer(dirs[i])
            w.take(int(2 * fps))
        return w, c

    w, c = steer_walk()
    assert c.min_transition_s == 0.5 and c.transition_gap_s(1.0) == 0.5 and c.transition_gap_s(0.2) == 0.2
    assert w.min_frames == 30, "the walker's own gap is unchanged"
    free = _gaps(w, graph, group, 15)
    assert min(free) < 30, "the controller turned sooner than the walker's 1 s would allow"
    w, c = steer_walk(min_transition_s=None)
    assert c.transition_gap_s(1.0) == 1.0
    _gaps(w, graph, group, 30)
    w, c = steer_walk(min_transition_s=0.8)
    _gaps(w, graph, group, 24)
    c.set_random()
    assert c.transition_gap_s(1.0) == 1.0
    with pytest.raises(ValueError, match="min_transition_s"):
        control.make_controller("goal", graph, goal_xz=[0, 0], min_transition_s=-1.0)
    # mg path asks for its --min-transition-s and gets exactly that
    _, pw, pc, _ = control.follow_path(graph, np.array([[0.0, 0.0], [8.0, 0.0]]), min_transition_s=1.0)
    assert pc.transition_gap_s(pw.min_transition_s) == 1.0
    _gaps(pw, graph, group, 30)
    # random mode: exactly the walker's own random walk (its gap and its draws)
    plain = Walker(graph, seed=5, min_transition_s=1.0)
    ctl = Walker(graph, seed=5, min_transition_s=1.0)
    ctl.set_controller(control.make_controller("random", graph))
    a, b = plain.take(400), ctl.take(400)
    np.testing.assert_array_equal(a.root_pos_m, b.root_pos_m)
    assert [t.frame for t in plain.transitions] == [t.frame for t in ctl.transitions]


def path_walk(graph, path, **kw):
    frames, walker, ctl, end = control.follow_path(graph, np.asarray(path, float), **kw)
    return control.path_metrics(frames, np.asarray(path, float), 1.0), frames, ctl


def test_builtin_square_is_followed_within_the_done_when_limits(builtin_graph):
    _, graph = builtin_graph
    m, frames, ctl = path_walk(graph, SQUARE)
    assert m["end_distance_m"] <= 1.0 and m["mean_error_m"] <= 0.35 and m["max_error_m"] <= 1.0
    assert m["walked_length_m"] >= 0.75 * m["path_length_m"]
    assert ctl.stats()["planning_ms_mean"] < 50.0  # generous: the 10 ms target is measured by bench/control.py


def test_builtin_circle_and_line(builtin_graph):
    _, graph = builtin_graph
    a = np.linspace(0, 2 * np.pi, 33)
    circle = np.c_[3.2 * np.sin(a), 3.2 - 3.2 * np.cos(a)]
    m, _, _ = path_walk(graph, circle)
    assert m["end_distance_m"] <= 1.0 and m["mean_error_m"] <= 0.35 and m["max_error_m"] <= 1.0
    m, frames, _ = path_walk(graph, [[0, 0], [10, 0]])
    assert m["mean_error_m"] <= 0.1 and m["end_distance_m"] <= 1.0
    np.testing.assert_allclose(frames.root_pos_m[0, [0, 2]], [0, 0], atol=1e-9)  # starts at the first point


def test_games105_two_right_angle_turns(games105_db):
    group, db = games105_db
    graph = build_graph(db, group)
    m, _, _ = path_walk(graph, [[0, 0], [4, 0], [4, 4], [8, 4]])
    assert m["mean_error_m"] <= 0.6 and m["end_distance_m"] <= 1.0


def test_steering_turns_the_walk_to_the_desired_direction(builtin_graph):
    _, graph = builtin_graph
    for direction in ([1.0, 0.0], [0.0, -1.0]):
        w = Walker(graph, seed=3)
        w.set_controller(control.make_controller("steer", graph, direction_xz=direction, speed_m_s=1.2))
        fr = w.take(450)
        xz = fr.root_pos_m[:, [0, 2]]
        for s in (xz[-90] - xz[-180], xz[-1] - xz[-90]):
            assert np.dot(s / np.linalg.norm(s), direction) > 0.8


def test_goal_is_approached(builtin_graph, games105_db):
    """A goal ahead-and-aside on the built-in clips, and goals behind on games105 (~1.5 m turns)."""
    from mgcore.synthesis.walk import root_heading

    group, db = games105_db
    cases = [(builtin_graph[1], None), (build_graph(db, group), [3.0, -3.0]), (build_graph(db, group), [-2.0, 3.0])]
    for graph, rel in cases:
        w = Walker(graph, seed=0)
        if rel is None:  # walking along +x from the origin (mg path's start), the goal ahead and to the side
            node, x, z, h = control.start_pose(control.EdgeTables.from_graph(graph), np.array([[0, 0], [1, 0]]))
            w.place(x, z, h, node=node)
            first = w.next_frame()
            assert float(root_heading(first.local_quat[0])) == pytest.approx(h)
            goal = np.array([5.0, 1.5])
        else:
            goal = w.next_frame().root_pos_m[[0, 2]] + rel
        c = control.make_controller("goal", graph, goal_xz=goal)
        w.set_controller(c)
        d = np.linalg.norm(w.take(450).root_pos_m[:, [0, 2]] - goal, axis=1)
        assert d.min() <= 1.0, (rel, d.min())
        assert c.target_xz().tolist() == [goal.tolist()]


@pytest.mark.parametrize("seed, offset", [(4, [3.0, -3.0]), (5, [4.0, 1.0]), (1, [3.0, -3.0])])
def test_goal_is_held_once_reached(games105_db, seed, offset):
    """As `mg record --script` with a goal 4.1–4.2 m from the start (walker gap 1 s, footskate cleanup on): once
    within 1 m, the root stays within 1 m, and ends there after 10 s (these two drifted 1.5–1.7 m away before)."""
    group, db = games105_db
    graph = build_graph(db, group)
    w = Walker(graph, seed=seed, min_transition_s=1.0, cleanup=True)
    first = w.next_frame()
    goal = first.root_pos_m[[0, 2]] + offset
    c = control.make_controller("goal", graph, goal_xz=goal)
    w.set_controller(c)
    xz = np.concatenate([first.root_pos_m[None, [0, 2]], w.take(299).root_pos_m[:, [0, 2]]])
    d = np.linalg.norm(xz - goal, axis=1)
    inside = np.flatnonzero(d <= 1.0)
    assert inside.size, f"never within 1 m (closest {d.min():.2f} m)"
    assert d[inside[0]:].max() <= 1.05, f"left the goal after reaching it: {d[inside[0]:].max():.2f} m"
    assert d[-1] <= 1.0
    assert c.stats()["planning_ms_mean"] < 50.0  # generous: the 10 ms target is measured by bench/control.py


@pytest.mark.parametrize("bad, match", [
    (["--path", "0,0 1"], "point 2"),
    (["--path", "0,0"], "at least 2"),
    (["--path", "0,0 0,0"], "zero length"),
])
def test_cli_path_rejects_bad_paths(bad, match, tmp_path):
    from mgcore.cli.common import CLIError

    with pytest.raises(CLIError, match=match):
        run_cli(["path", *bad, "--cache", str(tmp_path / "cache")])


def test_cli_path_file_errors(tmp_path):
    from mgcore.cli.common import CLIError

    f = tmp_path / "p.json"
    f.write_text("{ not json")
    with pytest.raises(CLIError, match="p.json: not JSON"):
        run_cli(["path", "--path-file", str(f)])
    f.write_text(json.dumps({"points": [[0, 0], [1, 1]]}))
    with pytest.raises(CLIError, match='"path" key'):
        run_cli(["path", "--path-file", str(f)])


def run_cli(argv):
    import argparse

    from mgcore.cli import path as cli_path

    parser = argparse.ArgumentParser(prog="mg")
    cli_path.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(argv)
    return args.func(args)


def test_cli_path_square_json_and_bvh(builtin_db, tmp_path, capsys):
    """The issue's done-when, measured on the exported BVH."""
    from mgcore.motion.bvh import read_bvh

    f = tmp_path / "square.json"
    f.write_text(json.dumps({"path": SQUARE.tolist()}))
    out = tmp_path / "walk.bvh"
    cache = tmp_path / "cache"
    rc = run_cli(["path", "--path-file", str(f), "--out", str(out), "--json", "--cache", str(cache)])
    assert rc == 0
    data = json.loads(capsys.readouterr().out)
    keys = {"frames", "seconds", "path_length_m", "walked_length_m", "mean_error_m", "max_error_m", "reached_end",
            "transitions", "planning_ms_mean", "planning_ms_max", "quality"}
    assert keys <= set(data)
    assert data["path_length_m"] == pytest.approx(24.0) and data["cleanup"] is True
    back = read_bvh(out)
    assert back.n_frames == data["frames"]
    from mgcore.motion.dataset import load_motions

    root = load_motions(out, fps=0).groups[0].root_pos_m[:, [0, 2]]
    err = control.distance_to_polyline(root, SQUARE)
    assert err.mean() == pytest.approx(data["mean_error_m"], abs=1e-4) and err.mean() <= 0.35
    assert err.max() <= 1.0 and np.linalg.norm(root[-1] - SQUARE[-1]) <= 1.0
    assert data["quality"]["foot_skate_m_s"] >= 0
    rc = run_cli(["path", "--path", "0,0 4,0", "--cache", str(cache), "--no-cleanup"])
    text = capsys.readouterr().out
    assert rc == 0 and "error to the path" in text and "planning" in text


def test_all_path_costs_run(builtin_graph):
    _, graph = builtin_graph
    for cost in control.PATH_COSTS:
        m, _, _ = path_walk(graph, [[0, 0], [6, 0]], path_cost=cost)
        assert m["mean_error_m"] < 0.5


def test_product_of_options_is_validated(builtin_graph):
    _, graph = builtin_graph
    for key, value in itertools.product(["speed_m_s", "reach_radius_m"], [-1.0, float("nan")]):
        with pytest.raises(ValueError, match=key):
            control.make_controller("goal", graph, goal_xz=[0, 0], **{key: value})
    with pytest.raises(ValueError, match="path_cost"):
        control.make_controller("path", graph, path_xz=[[0, 0], [1, 0]], path_cost="l1")


def test_controllers_on_an_empty_graph_defer_to_the_clip(games105_db):
    from mgcore.synthesis.graph import empty_graph

    group, db = games105_db
    g = empty_graph(group, db.window)
    c = control.make_controller("path", g, path_xz=[[0, 0], [3, 0]])
    w = Walker(g, seed=0)
    w.set_controller(c)
    assert len(w.take(50)) == 50 and c.route_xz().shape == (0, 2) and c.stats()["decisions"] == 0


def test_turning_ability_of_the_builtin_set_turns_on_the_spot_and_sharply(builtin_graph):
    """Issue 25: the built-in clips turn on the spot (~2 rad/s) and walk tight corners (radius under 0.5 m at
    0.5-0.9 m/s), where they used to turn on 3 m circles at most."""
    group, _ = builtin_graph
    ab = control.turning_ability(group)
    assert ab.in_place_rad_s > 1.2
    slow = (ab.speed_m_s > 0.4) & (ab.speed_m_s < 1.0)
    assert slow.any() and (ab.speed_m_s[slow] / ab.rate_rad_s[slow]).min() < 0.5
    assert ab.corner_radius_m < 0.5
    # a goal straight behind: turning on the spot (or on a tight walking circle) beats a 3 m loop
    t_behind = control.time_to_points(np.array([0.0]), np.array([-4.0]), 1.2, ab)[0]
    assert t_behind <= 4.0 / 1.2 + 4.0
    one_radius = control.TurningAbility(np.array([1.2]), np.array([0.4]), 0.0, 3.0)
    assert control.time_to_points(np.array([0.0]), np.array([-4.0]), 1.2, one_radius)[0] > t_behind + 3.0


@settings(max_examples=40, deadline=None)
@given(gx=st.floats(-8.0, 8.0), gz=st.floats(-8.0, 8.0), r=st.floats(0.2, 3.0))
def test_turn_then_straight_length_matches_the_sampled_route(gx, gz, r):
    """The vectorised turn-then-straight parts (the goal cost's table) give the length of dubins_path_xz's route."""
    if min(np.hypot(gx - r, gz), np.hypot(gx + r, gz)) < r + 0.05:
        return  # inside (or on) a turning circle: the route takes another way round
    phi, st_m = control._dubins_parts_np(np.array([gx]), np.array([gz]), r)
    route = control.dubins_path_xz(0.0, 0.0, 0.0, [gx, gz], r, step_m=0.01)
    length = np.linalg.norm(np.diff(route, axis=0), axis=1).sum()
    assert r * phi[0] + st_m[0] == pytest.approx(length, rel=2e-3, abs=2e-3)


@settings(max_examples=25, deadline=None)
@given(turn=st.floats(20.0, 160.0), leg=st.floats(1.0, 6.0))
def test_pace_profile_keeps_the_pace_on_straights_and_slows_for_corners(turn, leg):
    """The reference time along a rounded corner: never faster than the pace, and slower through a sharp corner
    that the graph can only make slowly (a shallow one is spread over the straights beside it)."""
    ab = control.TurningAbility(np.array([0.6, 1.2]), np.array([2.0, 0.4]), 2.0, 0.3)
    h = np.radians(turn)
    path = control.round_corners(np.array([[0.0, 0.0], [0.0, leg], [leg * np.sin(h), leg + leg * np.cos(h)]]), 0.3)
    cum = control.polyline_arclength(path)
    tcum = control.pace_profile(path, cum, ab, 1.2)
    speed = np.diff(cum) / np.diff(tcum)
    assert np.all(speed <= 1.2 + 1e-9) and tcum[-1] >= cum[-1] / 1.2 - 1e-9
    assert np.all(np.diff(tcum) > 0)
    # a sharp corner on a 0.3 m radius is too tight at 1.2 m/s (0.4 rad/s): slow to 0.6 on its arc (a 60-100° arc
    # has one or two points, so that the slowest stretch, between them and the straights, averages up to 0.76)
    if turn >= 100.0:
        assert speed.min() <= 0.6 + 1e-6
    elif turn >= 60.0:
        assert speed.min() <= 0.8


def test_goal_straight_behind_is_reached_in_time_on_the_builtin_set(builtin_graph):
    """Issue 25's goal target on the built-in clips, from walking forward at 1.2 m/s: goals 2, 4 and 8 m straight
    behind (and 3 m at 135°) reached within 0.5 m in (distance / 1.2 m/s + 4 s), turning on the spot or sharply."""
    _, graph = builtin_graph
    tab = control.EdgeTables.from_graph(graph)
    start = control.standing_or_walking_start(tab, speed_m_s=1.2)
    for goal in ([0.0, -2.0], [0.0, -4.0], [0.0, -8.0], [3.0 * np.sin(2.36), 3.0 * np.cos(2.36)]):
        d = float(np.hypot(*goal))
        budget = d / 1.2 + 4.0
        frames, _, ctl, hit = control.follow_goal(graph, goal, start=start, max_seconds=budget + 1.0)
        assert hit is not None and hit / 30.0 <= budget, (goal, None if hit is None else hit / 30.0, budget)
        assert ctl.stats()["planning_cpu_ms_mean"] < 30.0  # generous here; bench/control.py measures the target


def test_beam_search_machine_code_equals_numbas_jit(builtin_graph, monkeypatch):
    """The planner's beam search runs as machine code compiled at install (control.BEAM_SEARCH, mgcore.database.aot):
    on the calls a path, a goal and a steer walk make, it returns and writes what numba's JIT does, bit for bit."""
    from tests.aot_helpers import assert_native_equals_jit, record_calls

    _, graph = builtin_graph
    calls = record_calls(monkeypatch, control.BEAM_SEARCH)
    for mode, target in (("path", {"path_xz": [[0, 0], [4, 0], [4, 4]]}), ("goal", {"goal_xz": [-3.0, -2.0]}),
                         ("steer", {"direction_xz": [0.0, -1.0]})):
        walker = Walker(graph, seed=1, min_transition_s=0.5)
        walker.set_controller(control.Controller(graph, mode, **target))
        walker.take(150)
    assert len(calls) > 10
    assert_native_equals_jit(control.BEAM_SEARCH, calls[:: max(1, len(calls) // 12)])
# ---- issue 24: coverage and honest failure, points and budgets in range ------------------------------------------


def test_path_metrics_report_coverage_and_a_failed_walk(builtin_graph):
    _, graph = builtin_graph
    m, frames, ctl = path_walk(graph, SQUARE)
    assert m["covered_fraction"] >= 0.9 and m["followed"] and not m["left_path"]
    # Stopped by the budget after 3 s of a 24 m square: reported as what it is
    m, frames, ctl = path_walk(graph, SQUARE, max_seconds=3.0)
    assert not m["reached_end"] and not m["followed"] and m["covered_fraction"] < 0.3
    # A walk that leaves the path: the root 5 m off it
    off = np.array([[0.0, 5.0], [20.0, 5.0]])
    m = control.path_metrics(frames, off, 1.0, progress_m=1.0)
    assert m["left_path"] and not m["followed"] and m["covered_fraction"] == pytest.approx(1.0 / 20.0)


def test_follow_path_refuses_points_off_the_floor_and_paths_past_the_budget(builtin_graph):
    from mgcore.base.validate import ValidationError

    _, graph = builtin_graph
    with pytest.raises(ValidationError, match="1e\\+308 m from the origin"):
        control.follow_path(graph, np.array([[0.0, 0.0], [1e308, 0.0]]))
    with pytest.raises(ValidationError, match="the path is 9000 m long.*more than the 3600 s"):
        control.follow_path(graph, np.array([[0.0, 0.0], [9000.0, 0.0]]))
    with pytest.raises(ValueError, match="goal_xz: a point lies 1e\\+308 m"):
        control.make_controller("goal", graph, goal_xz=[1e308, 0.0])
    with pytest.raises(ValueError, match="speed_m_s must be a number from 0 to 20"):
        control.make_controller("steer", graph, direction_xz=[1, 0], speed_m_s=1e308)


@pytest.mark.parametrize("bad, match", [
    (["--path", "0,0 1e308,0"], "1e\\+308 m from the origin"),
    (["--path", "0,0 1e6,0"], "±10000 m"),
    (["--path", "0,0 9000,0"], "needs about 7500 s, more than the 3600 s"),
    (["--path", "0,0 10,0", "--speed", "1e308"], "--speed must be <= 20 m/s, got 1e\\+308"),
])
def test_cli_path_refuses_overflowing_and_endless_paths_at_once(bad, match, tmp_path):
    import time

    from mgcore.cli.common import CLIError

    t0 = time.perf_counter()
    with pytest.raises(CLIError, match=match):
        run_cli(["path", *bad, "--cache", str(tmp_path / "cache")])
    assert time.perf_counter() - t0 < 5.0  # refused before any work, never minutes of planning


def test_cli_path_file_that_is_binary_is_one_line(tmp_path):
    from mgcore.cli.common import CLIError

    f = tmp_path / "p.json"
    f.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\xff")
    with pytest.raises(CLIError, match=r"p\.json: not a text file"):
        run_cli(["path", "--path-file", str(f)])


def test_cli_path_warns_when_the_walk_did_not_follow(builtin_db, tmp_path, capsys):
    rc = run_cli(["path", "--path", "0,0 20,0", "--max-seconds", "3", "--cache", str(tmp_path / "cache"),
                  "--json"])
    captured = capsys.readouterr()
    data = json.loads(captured.out)
    assert rc == 0 and data["reached_end"] is False and data["followed"] is False
    assert 0.0 <= data["covered_fraction"] < 0.5
    lines = [ln for ln in captured.err.splitlines() if ln.startswith("warning: the walk did not follow")]
    assert len(lines) == 1 and "the time limit (--max-seconds)" in lines[0]
