"""mgcore.study.sweep, mgcore.sweep_* and `mg sweep`: grids, path-only walks and their foot skate, the results table,
statistics (significance, bootstrap, fronts), verdicts, the fair comparison and the outputs."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from mgcore.study.report import (
    FAILS,
    HOLDS,
    PARTLY,
    UNMEASURABLE,
    density_analysis,
    density_markdown,
    evaluate_claims,
    front_at,
    pareto_front,
    spearman,
    spearman_test,
    split_curve,
    trend_verdict,
)
from mgcore.study.sweep import (
    COLUMNS,
    REPORT_GRID,
    TIMING_COLUMNS,
    GraphSpec,
    Grid,
    GridError,
    build_spec_graph,
    empty_table,
    load_grid_file,
    make_grid,
    parse_values,
    read_csv,
    run_sweep,
    simulate_transitions,
    value_range,
    walk_distances,
    write_csv,
)
from mgcore.synthesis.walk import Walker

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


# ---- grids --------------------------------------------------------------------------------------------------------


def test_report_grid_is_the_reports_1110_graphs():
    assert REPORT_GRID.pc == (0.003, 0.006, 0.009, 0.012, 0.015, 0.018, 0.021, 0.024, 0.027, 0.03)
    assert REPORT_GRID.lin == tuple(float(v) for v in range(10, 101, 10))
    assert REPORT_GRID.ang == (1.5, 3.0, 4.5, 6.0, 7.5, 9.0, 10.5, 12.0, 13.5, 15.0)
    assert [REPORT_GRID.count(m) for m in REPORT_GRID.modes] == [10, 100, 1000] and len(REPORT_GRID) == 1110
    modes, pc, lin, ang = REPORT_GRID.points()
    assert modes.shape == pc.shape == (1110,)
    pcm = modes == "pointcloud"
    assert np.isnan(lin[pcm]).all() and np.isnan(ang[pcm]).all() and np.isnan(pc[modes == "momentum"]).all()
    hyb = modes == "hybrid"
    assert len({(a, b, c) for a, b, c in zip(pc[hyb], lin[hyb], ang[hyb])}) == 1000


def test_parse_values_ranges_and_lists():
    assert parse_values("0.003:0.030:0.003") == REPORT_GRID.pc
    assert parse_values("0.02, 0.01,0.02") == (0.01, 0.02)
    assert parse_values("5") == (5.0,)
    assert value_range(1, 2, 0.5) == (1.0, 1.5, 2.0)
    for bad in ("1:2", "a,b", "1:0:0.1", "0:1:0", "-1,2", "", "nan"):
        with pytest.raises(GridError):
            parse_values(bad, "--pc")


def test_grid_rejects_unknown_modes_and_keeps_canonical_order():
    with pytest.raises(GridError):
        Grid(modes=("pointcloud", "bogus"), pc=(0.01,), lin=(10,), ang=(1.5,))
    g = make_grid(modes=("hybrid", "pointcloud"), pc=(0.02, 0.01))
    assert g.modes == ("pointcloud", "hybrid") and g.pc == (0.01, 0.02) and len(g) == 2 + 2 * 100


def test_grid_files_toml_and_json(tmp_path):
    toml = tmp_path / "g.toml"
    toml.write_text('modes = ["pointcloud", "hybrid"]\npc = "0.01:0.03:0.01"\nlin = [10, 20]\n'
                    'ang = {start = 1.5, stop = 3.0, step = 1.5}\n')
    got = load_grid_file(toml)
    assert got == {"modes": ("pointcloud", "hybrid"), "pc": (0.01, 0.02, 0.03), "lin": (10.0, 20.0),
                   "ang": (1.5, 3.0)}
    js = tmp_path / "g.json"
    js.write_text(json.dumps({"modes": "momentum", "lin": "10,30", "ang": 4.5}))
    assert load_grid_file(js) == {"modes": ("momentum",), "lin": (10.0, 30.0), "ang": (4.5,)}
    for name, text in (("bad.json", "{"), ("bad2.json", '{"pcc": [1]}'), ("bad3.toml", "pc = [-1]"),
                       ("bad.txt", "pc = [1]")):
        p = tmp_path / name
        p.write_text(text)
        with pytest.raises(GridError) as info:
            load_grid_file(p)
        assert name in str(info.value)


# ---- path-only walks ----------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def g105(games105_30fps):
    from mgcore.database.distance import build_database
    from mgcore.physics.body import build_body, compute_momentum

    group = games105_30fps
    return group, build_database(group, compute_momentum(group, build_body(group.skeleton)))


@pytest.mark.parametrize("policy", ["uniform", "weighted"])
@pytest.mark.parametrize("min_transition_s", [0.0, 1.0])
@pytest.mark.parametrize("mode,pc,lin,ang", [("pointcloud", 0.03, 0, 0), ("momentum", 0, 50, 7.5),
                                             ("hybrid", 0.015, 30, 4.5)])
def test_simulated_transitions_are_the_walkers(g105, policy, min_transition_s, mode, pc, lin, ang):
    from mgcore.synthesis.graph import build_graph

    group, db = g105
    graph = build_graph(db, group, mode, pc, lin, ang)
    assert graph.n_transitions > 0
    starts = np.asarray(group.clip_ranges)[:, 0]
    clip = np.asarray(group.clip_index)
    for seed in (0, 7, 12345):
        walker = Walker(graph, seed=seed, policy=policy, min_transition_s=min_transition_s)
        walker.take(900)
        ref = [(t.from_frame, t.to_frame, t.D) for t in walker.transitions]
        idx = simulate_transitions(graph, seed, 900, policy, min_transition_s=min_transition_s)
        a, b = graph.trans_a[idx], graph.trans_b[idx]
        mine = list(zip((a - starts[clip[a]]).tolist(), (b - starts[clip[b]]).tolist(), graph.trans_D[idx].tolist()))
        assert mine == ref
        assert len(ref) > 0
        means, counts = walk_distances(graph, [seed], 900, policy, min_transition_s=min_transition_s)
        assert counts[0] == len(ref) and means[0] == pytest.approx(walker.mean_transition_distance, rel=1e-12)


@pytest.mark.parametrize("n", [2, 3, 7, 1000, 2**31 + 1, 3 * 2**30, 2**32 - 5])
def test_bounded_draws_equal_numpy_generator_integers(n):
    """The walk kernel's port of numpy's bounded integers, including rejections (likely for n near 2³¹)."""
    from mgcore.study.sweep import _bounded, _unit_double

    rng = np.random.default_rng(42)
    ref = [int(rng.integers(n)) if i % 3 else float(rng.random()) for i in range(300)]
    raw = np.random.default_rng(42).bit_generator.random_raw(2000)
    st = np.zeros(4, np.uint64)
    mine = [int(_bounded(raw, st, n)) if i % 3 else float(_unit_double(raw, st)) for i in range(300)]
    assert mine == ref and st[3] == 0


def test_walk_kernel_reports_a_short_random_stream(g105):
    from mgcore.study.sweep import WalkTables, _walk_kernel
    from mgcore.synthesis.graph import build_graph

    group, db = g105
    graph = build_graph(db, group, "pointcloud", 0.03, 0, 0)
    tab = WalkTables.from_graph(graph)
    out = np.empty(1801, np.int64)
    start, ptr, order, seg = tab.for_gap(0)
    args = (tab.n_nodes, start, ptr, order, tab.edge_kind, tab.edge_dst, tab.edge_trans, tab.edge_frames, tab.edge_d,
            seg, 0, False, tab.sigma, 3, 1800, out, np.zeros(2, np.int64))
    assert _walk_kernel(np.random.default_rng(0).bit_generator.random_raw(2), *args) == -1
    full = _walk_kernel(np.random.default_rng(0).bit_generator.random_raw(2000), *args)
    edges = out[:full]
    trans = tab.edge_trans[edges[tab.edge_kind[edges] == 1]]
    assert full > 0 and np.array_equal(trans, simulate_transitions(graph, 0, 1800, min_transition_s=0.0))


@pytest.mark.parametrize("policy", ["uniform", "weighted"])
def test_path_only_walks_equal_the_walker_where_the_gap_traps_and_repeats(cmu_short_db, policy):
    """On short real clips the gap view drops trap edges and the repeat rule draws again: the numba walk makes the
    same choices as the Walker there too."""
    from mgcore.synthesis.graph import build_graph

    group, db = cmu_short_db
    graph = build_graph(db, group)
    for seed in (0, 3):
        walker = Walker(graph, seed=seed, policy=policy)
        walker.take(1800)
        ref = [(t.from_frame, t.to_frame) for t in walker.transitions]
        idx = simulate_transitions(graph, seed, 1800, policy)
        starts = np.asarray(group.clip_ranges)[:, 0]
        clip = np.asarray(group.clip_index)
        a, b = graph.trans_a[idx], graph.trans_b[idx]
        assert list(zip((a - starts[clip[a]]).tolist(), (b - starts[clip[b]]).tolist())) == ref


def test_empty_graph_walk_takes_no_transition(g105):
    from mgcore.synthesis.graph import build_graph

    group, db = g105
    graph = build_graph(db, group, "pointcloud", 0.0, 0, 0)
    assert graph.is_empty
    assert simulate_transitions(graph, 0, 100).shape == (0,)
    means, counts = walk_distances(graph, [0, 1], 100)
    assert np.isnan(means).all() and (counts == 0).all()


# ---- the sweep table ----------------------------------------------------------------------------------------------

SMALL = make_grid(pc=(0.006, 0.03), lin=(20.0, 100.0), ang=(3.0, 15.0))  # 2 + 4 + 8 graphs


def test_run_sweep_rows_match_graph_stats_and_walks(g105):
    from mgcore.synthesis.graph import build_graph

    group, db = g105
    res = run_sweep(db, group, SMALL, seconds=20, seeds=(3, 4, 5))
    t = res.table
    assert len(res) == 14 and set(t) == set(COLUMNS)
    assert list(t["mode"]).count("pointcloud") == 2 and list(t["mode"]).count("hybrid") == 8
    r = int(np.flatnonzero((t["mode"] == "hybrid") & (t["pc"] == 0.03) & (t["lin"] == 100) & (t["ang"] == 15))[0])
    s = build_graph(db, group, "hybrid", 0.03, 100, 15).stats()
    for k in ("nodes", "edges", "transitions", "density_report", "density_directed", "coverage", "mean_D", "max_D"):
        assert t[k][r] == pytest.approx(s[k], rel=1e-12)
    assert t["before_nodes"][r] == s["before_pruning"]["nodes"]
    assert t["edges_per_node"][r] == pytest.approx(s["edges"] / s["nodes"])
    g = build_graph(db, group, "hybrid", 0.03, 100, 15)
    per_seed = []
    for seed in (3, 4, 5):
        w = Walker(g, seed=seed)  # the sweep's default min_transition_s = 1.0, as mg walk
        w.take(600)
        per_seed.append(w.mean_transition_distance)
    assert t["walk_mean_D"][r] == pytest.approx(np.mean(per_seed), rel=1e-12)
    assert t["walk_std_D"][r] == pytest.approx(np.std(per_seed, ddof=1), rel=1e-9)
    assert t["walk_min_D"][r] <= t["walk_mean_D"][r] <= t["walk_max_D"][r]
    assert res.info["walk"]["frames"] == 600 and res.info["grid"]["graphs"] == {"pointcloud": 2, "momentum": 4,
                                                                                 "hybrid": 8}


def test_sweep_is_deterministic_and_csv_round_trips(g105, tmp_path):
    group, db = g105
    a = run_sweep(db, group, SMALL, seconds=10, seeds=(0, 1))
    b = run_sweep(db, group, SMALL, seconds=10, seeds=(0, 1))
    write_csv(a.table, tmp_path / "a.csv")
    write_csv(b.table, tmp_path / "b.csv")

    def without_timing(path):
        rows = (tmp_path / path).read_text().splitlines()
        header = rows[0].split(",")
        keep = [i for i, c in enumerate(header) if c not in TIMING_COLUMNS]
        return [[r.split(",")[i] for i in keep] for r in rows]

    assert without_timing("a.csv") == without_timing("b.csv")
    back = read_csv(tmp_path / "a.csv")
    for c in COLUMNS:
        if c == "mode":
            assert list(back[c]) == list(a.table[c])
        else:
            np.testing.assert_array_equal(back[c], a.table[c])
    c = run_sweep(db, group, SMALL, seconds=10, seeds=(5, 6))
    assert not np.array_equal(c.table["walk_mean_D"], a.table["walk_mean_D"], equal_nan=True)


# ---- verdicts on crafted tables ------------------------------------------------------------------------------------


def crafted(pc_walk, hyb_factor=0.8, pc_density=None, hyb_density=None, mom_walk=0.05, pcs=None):
    """A table with a point-cloud curve, momentum graphs (lin 10/20 × ang 1.5/3) and hybrid graphs at lin 10,
    ang 1.5 whose walk distance is hyb_factor × point cloud's; graphs of 100+ nodes, each a different graph."""
    n_pc = len(pc_walk)
    pcs = pcs if pcs is not None else [0.003 * (i + 1) for i in range(n_pc)]
    pc_density = pc_density if pc_density is not None else [0.02] * n_pc
    hyb_density = hyb_density if hyb_density is not None else [0.02] * n_pc
    moms = [(10.0, 1.5), (10.0, 3.0), (20.0, 1.5), (20.0, 3.0)]
    n = n_pc + len(moms) + n_pc
    t = empty_table(n)
    t["mode"][:n_pc] = "pointcloud"
    t["pc"][:n_pc] = pcs
    t["walk_mean_D"][:n_pc] = pc_walk
    t["density_report"][:n_pc] = pc_density
    for i, (lin, ang) in enumerate(moms):
        r = n_pc + i
        t["mode"][r], t["lin"][r], t["ang"][r] = "momentum", lin, ang
        t["walk_mean_D"][r] = mom_walk * (1 + 0.1 * i)
        t["density_report"][r] = 0.03
    h = slice(n_pc + len(moms), n)
    t["mode"][h] = "hybrid"
    t["pc"][h], t["lin"][h], t["ang"][h] = pcs, 10.0, 1.5
    t["walk_mean_D"][h] = np.asarray(pc_walk) * hyb_factor
    t["density_report"][h] = hyb_density
    t["nodes"][:] = 100 + np.arange(n)
    t["edges"][:] = 2 * t["nodes"]
    t["transitions"][:] = t["nodes"]
    t["edges_per_node"][:] = 2.0
    t["coverage"][:] = 0.8
    t["mean_D"][:] = t["walk_mean_D"]
    for c in ("walk_std_D", "walk_min_D", "walk_max_D"):
        t[c][:] = t["walk_mean_D"]
    return t


def verdicts(t):
    return {c.key: c.verdict for c in evaluate_claims(t)}


def test_distance_trend_verdict_needs_significance():
    rising = [0.001 * (i + 1) for i in range(10)]
    assert verdicts(crafted(rising))["pc_distance_grows"] == HOLDS
    assert verdicts(crafted(rising[::-1]))["pc_distance_grows"] == FAILS
    # ρ ≈ +0.5 over 10 graphs is not significant (p ≈ 0.14): no longer "partly holds"
    wobbly = [0.005, 0.001, 0.006, 0.002, 0.007, 0.003, 0.008, 0.004, 0.009, 0.0045]
    rho, p, n = spearman_test(range(10), wobbly)
    assert 0.3 < rho < 0.6 and p > 0.05 and n == 10
    assert verdicts(crafted(wobbly))["pc_distance_grows"] == FAILS
    # significant but moderate (0.65 < ρ < 0.8): partly holds
    moderate = [0.002, 0.001, 0.004, 0.003, 0.006, 0.002, 0.005, 0.008, 0.007, 0.004]
    rho, p, _ = spearman_test(range(10), moderate)
    assert p < 0.05 and 0.0 < rho < 0.8
    assert verdicts(crafted(moderate))["pc_distance_grows"] == PARTLY


def test_trend_verdict_rules():
    assert trend_verdict(0.02, +1, 0.95) == FAILS  # the review's ρ = +0.02 is no trend
    assert trend_verdict(0.9, +1, 0.001) == HOLDS
    assert trend_verdict(0.7, +1, 0.03) == PARTLY
    assert trend_verdict(-0.9, +1, 0.001) == FAILS
    assert trend_verdict(math.nan, +1, math.nan) == UNMEASURABLE


def test_percentage_verdicts_compare_with_the_report():
    rising = [0.001 * (i + 1) for i in range(10)]
    assert verdicts(crafted(rising, hyb_factor=0.81))["hybrid_vs_pc_distance"] == HOLDS  # 19 % lower
    assert verdicts(crafted(rising, hyb_factor=0.4))["hybrid_vs_pc_distance"] == PARTLY  # 60 %: lower, not 19 %
    assert verdicts(crafted(rising, hyb_factor=1.2))["hybrid_vs_pc_distance"] == FAILS
    v = verdicts(crafted(rising, hyb_factor=1.2))
    assert v["hybrid_curve_below_pc"] == FAILS
    assert verdicts(crafted(rising, hyb_factor=0.9))["hybrid_curve_below_pc"] == HOLDS
    # hybrid best 0.0008 vs momentum best 0.05: 98.4 % lower, within 10 points of the report's 97 %
    assert verdicts(crafted(rising))["hybrid_vs_momentum_distance"] == HOLDS
    assert verdicts(crafted(rising, mom_walk=0.0005))["hybrid_vs_momentum_distance"] == FAILS
    assert verdicts(crafted(rising, mom_walk=0.0005))["momentum_far_worse"] == FAILS
    assert verdicts(crafted(rising))["momentum_far_worse"] == HOLDS


def test_density_verdicts_use_max_against_max():
    rising = [0.001 * (i + 1) for i in range(10)]
    up = [0.01 * (i + 1) for i in range(10)]
    down = up[::-1]
    assert verdicts(crafted(rising, pc_density=up))["pc_density_grows"] == HOLDS
    assert verdicts(crafted(rising, pc_density=down))["pc_density_grows"] == FAILS
    # the hybrid curve's maximum 18.85 % below point cloud's maximum, wherever the maxima lie
    below = crafted(rising, pc_density=up, hyb_density=[0.8115 * d for d in down])
    assert verdicts(below)["hybrid_density_below_pc"] == HOLDS
    claim = next(c for c in evaluate_claims(below) if c.key == "hybrid_density_below_pc")
    assert claim.numbers["reduction_pct"] == pytest.approx(18.85, abs=0.01)
    above = crafted(rising, pc_density=up, hyb_density=[1.3 * d for d in up])
    assert verdicts(above)["hybrid_density_below_pc"] == FAILS


def test_a_degenerate_report_slice_is_not_measurable():
    rising = [0.001 * (i + 1) for i in range(10)]
    t = crafted(rising)
    hyb = t["mode"] == "hybrid"
    t["nodes"][hyb], t["edges"][hyb], t["transitions"][hyb] = 2, 2, 1  # every graph of the slice: 2 nodes
    v = verdicts(t)
    assert v["hybrid_curve_below_pc"] == v["hybrid_density_falls"] == v["hybrid_density_below_pc"] == UNMEASURABLE
    claim = next(c for c in evaluate_claims(t) if c.key == "hybrid_density_falls")
    assert "degenerate slice" in claim.measured
    t = crafted(rising)
    t["nodes"][hyb], t["edges"][hyb], t["transitions"][hyb] = 50, 90, 40  # one graph, ten times
    assert verdicts(t)["hybrid_density_falls"] == UNMEASURABLE


def test_density_split_is_exact_and_names_the_cause():
    # |V| grows with edges per node fixed: all of the fall is the size part
    t = empty_table(5)
    t["mode"][:] = "pointcloud"
    t["pc"][:] = [0.003, 0.006, 0.009, 0.012, 0.015]
    v = np.array([50, 80, 120, 200, 300])
    t["nodes"][:], t["edges"][:] = v, 2 * v
    t["before_nodes"][:], t["before_edges"][:] = v + 10, 2 * v + 10
    t["edges_per_node"][:] = 2.0
    t["density_report"][:] = 2 * t["edges"] / (v * (v - 1))
    t["before_density_report"][:] = 2 * t["before_edges"] / (t["before_nodes"] * (t["before_nodes"] - 1))
    t["coverage"][:] = 0.8
    s = split_curve(t, np.arange(5), "pc", "pc")
    assert s.dlog_density == pytest.approx(s.dlog_edges_per_node + s.dlog_size, abs=1e-12)
    assert s.dlog_edges_per_node == pytest.approx(0.0) and s.size_share == pytest.approx(1.0)
    assert "Cause on this data: the |V|-dependence of the formula" in density_markdown(t)
    assert density_analysis(t)["before_pruning_falls"] == 1
    # |V| fixed, edges per node falls: a loss of connectivity
    t["nodes"][:] = 100
    t["edges"][:] = [300, 260, 220, 180, 140]
    t["edges_per_node"][:] = t["edges"] / 100
    t["density_report"][:] = 2 * t["edges"] / (100 * 99)
    assert "Cause on this data: a loss of connectivity" in density_markdown(t)


def test_spearman_handles_ties_and_degenerate_input():
    assert spearman([1, 2, 3, 4], [10, 20, 30, 40]) == pytest.approx(1.0)
    assert spearman([1, 2, 3, 4], [4, 3, 2, 1]) == pytest.approx(-1.0)
    assert math.isnan(spearman([1, 2], [1, 2]))
    assert math.isnan(spearman([1, 2, 3], [5, 5, 5]))
    assert spearman([1, 2, 3, 4], [1, 1, 2, 2]) == pytest.approx(0.894427, rel=1e-5)
    rho, p, n = spearman_test([1, 2, 3, 4, np.nan], [1, 3, 2, 4, 7])
    assert n == 4 and rho == pytest.approx(0.8) and 0 < p < 1


# ---- statistics: fronts and the bootstrap --------------------------------------------------------------------------


def test_pareto_front_and_its_value_at_equal_x():
    x = np.array([0.1, 0.5, 0.5, 0.9, 0.3, np.nan])
    y = np.array([1.0, 2.0, 1.5, 3.0, 0.5, 0.1])
    assert pareto_front(x, y).tolist() == [4, 2, 3]  # 0.3/0.5, 0.5/1.5, 0.9/3.0; the NaN point is left out
    np.testing.assert_array_equal(front_at(x, y, np.array([0.0, 0.4, 0.6, 1.0])), [0.5, 1.5, 3.0, np.nan])
    reps = np.stack([y, 2 * y], axis=1)  # [G, B]: the front is re-selected per resample
    np.testing.assert_array_equal(front_at(x, reps, np.array([0.4])), [[1.5, 3.0]])


def test_bootstrap_ratio_is_the_pooled_mean_and_resamples_are_seeded():
    from mgcore.study.stats import bootstrap_ratio, percentile_ci, resamples

    rng = np.random.default_rng(1)
    num, den = rng.random((3, 4, 5)), rng.integers(1, 4, (3, 4, 5)).astype(float)
    a, b = resamples(4, 5, n=200), resamples(4, 5, n=200)
    np.testing.assert_array_equal(a.seed_w, b.seed_w)
    assert a.seed_w.shape == (200, 4) and (a.seed_w.sum(axis=1) == 4).all() and (a.clip_w.sum(axis=1) == 5).all()
    reps = bootstrap_ratio(num, den, a)
    ones = type(a)(np.ones((1, 4)), np.ones((1, 5)))
    np.testing.assert_allclose(bootstrap_ratio(num, den, ones)[:, 0], num.sum((1, 2)) / den.sum((1, 2)))
    lo, hi = percentile_ci(reps, axis=1)
    point = num.sum((1, 2)) / den.sum((1, 2))
    assert reps.shape == (3, 200) and np.all(lo <= point) and np.all(point <= hi)


def test_compare_fronts_finds_a_real_difference_and_none_in_noise():
    from mgcore.study.stats import Boot, HeldOut, compare_fronts

    g = 40
    t = empty_table(2 * g)
    t["grid"][:] = "fine"
    t["mode"][:g], t["mode"][g:] = "hybrid", "pointcloud"
    cov = np.tile(np.linspace(0.05, 0.95, g), 2)
    t["coverage"][:] = cov
    base = 0.001 + 0.01 * cov
    rng = np.random.default_rng(0)
    b = 300
    noise = 1 + 0.02 * rng.standard_normal((2 * g, b))

    def boot_for(y):
        reps = (y[:, None] * noise).astype(np.float32)
        return Boot(reps, None, reps, b, 0, {"walk_mean_D": HeldOut(y, y, reps, reps)})

    y = base * np.where(np.arange(2 * g) < g, 0.7, 1.0)  # hybrid 30 % lower everywhere
    t["walk_mean_D"][:] = y
    c = compare_fronts(t, boot_for(y), "hybrid", "pointcloud")
    assert c.verdict() == "lower" and c.lower == c.n > 10
    np.testing.assert_allclose(c.change_pct, -30.0, atol=1e-9)
    y = base.copy()  # the same front: no significant difference
    t["walk_mean_D"][:] = y
    c = compare_fronts(t, boot_for(y), "hybrid", "pointcloud")
    assert c.verdict() == "no significant difference" and c.lower == c.higher == 0


# ---- the fair comparison's graphs and the walks' foot skate ------------------------------------------------------


def test_random_control_keeps_as_many_candidates_as_its_hybrid_graph(g105):
    group, db = g105
    from mgcore.synthesis.graph import build_graph

    hyb = build_graph(db, group, "hybrid", 0.015, 30, 3)
    keep = hyb.stats()["before_pruning"]["transitions"]
    spec = GraphSpec("control", "random", pc=0.015, lin=30.0, ang=3.0, keep=keep)
    a, b = build_spec_graph(db, group, spec, 0), build_spec_graph(db, group, spec, 0)
    assert a.stats()["before_pruning"]["transitions"] == keep
    np.testing.assert_array_equal(a.trans_a, b.trans_a)  # seeded
    assert np.all(a.trans_D <= 0.015)
    c = build_spec_graph(db, group, spec, 1)
    assert not np.array_equal(c.trans_a, a.trans_a) or keep == 0


def test_force_mode_filters_on_force_and_torque(g105):
    group, db = g105
    pcc = db.candidates["pointcloud"]
    grf, tq = float(np.median(pcc.force)), float(np.median(pcc.torque))
    g = build_spec_graph(db, group, GraphSpec("fine", "force", pc=0.02, grf=grf, torque=tq), 0)
    before = g.stats()["before_pruning"]["transitions"]
    assert before == int(np.count_nonzero((pcc.D <= 0.02) & (pcc.force <= grf) & (pcc.torque <= tq)))


@pytest.mark.parametrize("mode,pc,lin,ang", [("pointcloud", 0.005, 0, 0), ("hybrid", 0.015, 30, 3)])
def test_walk_foot_skate_equals_mgcore_quality_on_the_synthesized_walk(g105, mode, pc, lin, ang):
    """The path-only foot skate (no pose made) against mgcore.physics.quality.measure_walk on Walker's frames."""
    from mgcore.physics.body import build_body
    from mgcore.physics.quality import measure_walk
    from mgcore.study.replay_quality import SkateTables
    from mgcore.study.sweep import walk_parts
    from mgcore.synthesis.graph import build_graph

    group, db = g105
    table = db.candidates["pointcloud"]
    skate = SkateTables(group, db.window, table)
    graph = build_graph(db, group, mode, pc, lin, ang)
    parts = walk_parts(graph, [0, 3], 900, skate=skate)
    body = build_body(group.skeleton)
    for s, seed in enumerate((0, 3)):
        frames = Walker(graph, seed=seed, cleanup=False).take(900)  # the raw blends the metric chose
        q = measure_walk(frames, group, body, db.window, momentum=False)
        assert parts.foot_skate[s] == pytest.approx(q["foot_skate_m_s"], rel=0.01)
        assert parts.blend[s, 0] / parts.blend[s, 1] == pytest.approx(q["foot_skate_blend_m_s"], rel=0.02)
        assert parts.frames[s].sum() == 900


def test_threshold_candidates_hold_every_pair_below_the_threshold(g105):
    from mgcore.study.sweep import threshold_database

    group, db = g105
    grid = make_grid(pc=(0.002,), lin=(10.0,), ang=(1.5,))
    thr = threshold_database(db, grid)
    pcc = thr.candidates["pointcloud"]
    assert len(pcc) > 0 and np.all(pcc.D <= 0.002)
    minima = db.candidates["pointcloud"]
    assert np.count_nonzero(minima.D <= 0.002) < len(pcc)  # minima are a subset of the pairs below threshold
    clip = np.asarray(group.clip_index)
    assert not np.any((clip[pcc.a] == clip[pcc.b]) & (np.abs(pcc.a - pcc.b) < db.window))


# ---- outputs and the CLI ------------------------------------------------------------------------------------------


def test_cli_sweep_writes_every_output(shared_bvh, tmp_path, capsys):
    from mgcore.cli import main

    out = tmp_path / "out"
    rc = main(["sweep", str(shared_bvh / "games105"), "--out", str(out), "--pc", "0.006,0.03", "--lin", "20,100",
               "--ang", "3:15:12", "--seconds", "10", "--walks", "4", "--fine", "4,3,2,3", "--no-cache",
               "--no-progress"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "graphs (pointcloud 2, momentum 4, hybrid 8, fair comparison" in text and "wrote" in text
    t = read_csv(out / "results.csv")
    assert list(t["grid"]).count("report") == 14 and "control" in set(t["grid"])
    assert {"pointcloud", "momentum", "hybrid", "force", "random"} <= set(t["mode"])
    assert (out / "results.csv").read_text().splitlines()[0].split(",") == list(COLUMNS)
    live = t["nodes"] > 0
    assert np.isfinite(t["foot_skate_m_s"][live]).all() and (t["foot_skate_m_s"][live] >= 0).all()
    assert np.isfinite(t["transitions_per_s"][live]).all()
    rand = t["mode"] == "random"  # the control keeps as many candidates as its hybrid graph
    for r in np.flatnonzero(rand)[:4]:
        h = np.flatnonzero((t["mode"] == "hybrid") & (t["grid"] == "fine") & (t["pc"] == t["pc"][r])
                           & (t["lin"] == t["lin"][r]) & (t["ang"] == t["ang"][r]))
        assert t["before_transitions"][h[0]] == t["before_transitions"][r]
    fronts = (out / "fronts.csv").read_text().splitlines()
    assert fronts[0].split(",")[:5] == ["mode", "metric", "x", "x_value", "value"] and len(fronts) > 10
    for line in fronts[1:]:  # plain numbers (or empty), no numpy reprs
        cells = line.split(",")
        for cell in cells[3:]:
            assert cell == "" or cell in ("report", "fine", "control") or float(cell) == float(cell)
    pngs = sorted(out.glob("*.png"))
    assert {p.name for p in pngs} >= {"fig4_pc_distance.png", "fig5_pc_density.png", "fig6_momentum_distance.png",
                                      "fig7_momentum_density.png", "fig9_hybrid_vs_pc_distance.png",
                                      "fig10_hybrid_vs_pc_density.png", "density_explained.png", "fronts.png"}
    import matplotlib.image

    for p in pngs:
        assert p.read_bytes()[:8] == PNG_MAGIC
        img = matplotlib.image.imread(p)
        assert img.ndim == 3 and img.shape[0] > 100 and img.shape[1] > 100
    summary = (out / "summary.md").read_text()
    for key in ("## The fair comparison: fronts at equal coverage", "**Mean walk transition D, at equal coverage:**",
                "**Foot skate, at equal coverage:**", "hybrid vs pointcloud", "hybrid vs random", "force vs pointcloud",
                "## The report's claims", "## Why the density falls", "## Graph model", "fronts.png"):
        assert key in summary
    claims = summary.split("## The report's claims")[1].split("## Graph model")[0]
    assert claims.count("**holds**") + claims.count("**does not hold**") + claims.count("**partly holds**") \
        + claims.count("**not measurable**") == len(evaluate_claims(t))
    assert "| 0.006 | 20 | 3 |" in (out / "table.md").read_text()
    info = json.loads((out / "info.json").read_text())
    assert info["timings"]["total_s"] > 0 and len(info["claims"]) == len(evaluate_claims(t))
    assert info["info"]["momentum_pairing"] == "corresponding" and info["fair"]
    # a second run replaces the folder as a whole
    rc = main(["sweep", str(shared_bvh / "games105"), "--out", str(out), "--pc", "0.03", "--lin", "100", "--ang", "15",
               "--seconds", "5", "--walks", "1", "--no-fair", "--no-charts", "--no-cache", "--no-progress",
               "--momentum-pairing", "endpoints"])
    assert rc == 0 and not (out / "fronts.png").exists()
    assert json.loads((out / "info.json").read_text())["info"]["momentum_pairing"] == "endpoints"
    capsys.readouterr()


def test_cli_sweep_bad_grid_is_a_one_line_error(shared_bvh, tmp_path, capsys):
    from mgcore.cli import main

    rc = main(["sweep", str(shared_bvh / "games105"), "--out", str(tmp_path / "o"), "--pc", "0.01:0.02"])
    assert rc == 2
    err = capsys.readouterr().err
    assert "--pc" in err and err.strip().count("\n") == 0
    rc = main(["sweep", str(shared_bvh / "games105"), "--out", str(tmp_path / "o"), "--modes", "pc"])
    assert rc == 2 and "modes" in capsys.readouterr().err
    for flags, word in ((["--fine", "4,3"], "--fine"), (["--min-transition", "-1"], "--min-transition")):
        rc = main(["sweep", str(shared_bvh / "games105"), "--out", str(tmp_path / "o"), *flags])
        err = capsys.readouterr().err
        assert rc == 2 and word in err and err.strip().count("\n") == 0
    assert not (tmp_path / "o").exists()


def test_report_figure8_densities_fit_the_directed_formula_only():
    from mgcore.study.report import report_density_note, report_implied_edges

    imp = report_implied_edges()
    assert np.allclose(imp["directed"], np.round(imp["directed"]), atol=1e-3)
    assert not np.allclose(imp["report"], np.round(imp["report"]), atol=1e-3)
    note = report_density_note({})
    assert "the directed density" in note and "a fractional edge count in 10 of 20 rows" in note


def test_matched_cause_names_the_dominant_factor():
    from mgcore.study.writeup import _matched_cause

    assert "denser mainly because it has fewer nodes" in _matched_cause(0.3, 0.9)
    assert "sparser mainly because it has more nodes" in _matched_cause(-0.3, 0.9)
    assert "sparser mainly because it has fewer edges per node" in _matched_cause(-0.3, 0.2)
    assert "denser mainly because it has more edges per node" in _matched_cause(0.3, 0.2)


def test_experiment_markdown_states_the_answer_with_intervals(g105):
    from mgcore.study.sweep import FineGrids
    from mgcore.study.writeup import analyse, experiment_markdown

    group, db = g105
    res = run_sweep(db, group, SMALL, seconds=10, seeds=range(4), fine=FineGrids(3, 2, 2, 2))
    res.info["path"] = "games105"
    an = analyse(res, resamples=200)
    assert an.boot.n == 200 and an.fair
    text = experiment_markdown({"games105": an}, {}, {"games105": {"minima": res}}, "landed: all parts",
                               {"games105, no minimum time": an})
    for key in ("## The answer: does momentum make better motion?", "| hybrid vs pointcloud | mean walk transition D",
                "| hybrid vs random | foot skate", "What the answer depends on", "games105, no minimum time against "
                "games105: no verdict changes", "## The report's claims at a glance", "## Graph model", "landed: all"):
        assert key in text
    assert "[" in text.split("## The report's numbers against mg's")[1]  # intervals beside the report's numbers


def test_walk_and_skate_machine_code_equals_numbas_jit(cmu_short_db, monkeypatch):
    """The sweep's walk and foot skate kernels run as machine code compiled at install (sweep.WALK_KERNEL,
    replay_quality.WALK_SKATE; mgcore.database.aot): on the calls a sweep's walks make, both policies, with and
    without the gap, they return and write what numba's JIT does, bit for bit."""
    from mgcore.study import replay_quality, sweep
    from mgcore.study.replay_quality import SkateTables
    from mgcore.study.sweep import walk_parts
    from mgcore.synthesis.graph import build_graph
    from tests.aot_helpers import assert_native_equals_jit, record_calls

    group, db = cmu_short_db
    walks = record_calls(monkeypatch, sweep.WALK_KERNEL)
    skates = record_calls(monkeypatch, replay_quality.WALK_SKATE)
    graph = build_graph(db, group)
    skate = SkateTables(group, db.window, db.candidates["pointcloud"])
    for policy in ("uniform", "weighted"):
        for gap in (0.0, 1.0):
            walk_parts(graph, [0, 5], 1800, policy, min_transition_s=gap, skate=skate)
    assert len(walks) == len(skates) == 8
    assert_native_equals_jit(sweep.WALK_KERNEL, walks)
    assert_native_equals_jit(replay_quality.WALK_SKATE, skates)
