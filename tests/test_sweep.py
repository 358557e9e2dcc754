"""mgcore.sweep / mgcore.sweep_report / `mg sweep`: grids, path-only walks, the results table, verdicts, outputs."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from mgcore.sweep import (
    COLUMNS,
    REPORT_GRID,
    TIMING_COLUMNS,
    Grid,
    GridError,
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
from mgcore.sweep_report import (
    FAILS,
    HOLDS,
    PARTLY,
    density_analysis,
    density_markdown,
    evaluate_claims,
    spearman,
    split_curve,
)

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
    from mgcore.body import build_body, compute_momentum
    from mgcore.distance import build_database

    group = games105_30fps
    return group, build_database(group, compute_momentum(group, build_body(group.skeleton)))


@pytest.mark.parametrize("policy", ["uniform", "weighted"])
@pytest.mark.parametrize("mode,pc,lin,ang", [("pointcloud", 0.03, 0, 0), ("momentum", 0, 50, 7.5),
                                             ("hybrid", 0.015, 30, 4.5)])
def test_simulated_transitions_are_the_walkers(g105, policy, mode, pc, lin, ang):
    from mgcore.graph import build_graph

    group, db = g105
    graph = build_graph(db, group, mode, pc, lin, ang)
    assert graph.n_transitions > 0
    starts = np.asarray(group.clip_ranges)[:, 0]
    clip = np.asarray(group.clip_index)
    for seed in (0, 7, 12345):
        walker = graph.walker(seed, policy)
        walker.take(900)
        ref = [(t.from_frame, t.to_frame, t.D) for t in walker.transitions]
        idx = simulate_transitions(graph, seed, 900, policy)
        a, b = graph.trans_a[idx], graph.trans_b[idx]
        mine = list(zip((a - starts[clip[a]]).tolist(), (b - starts[clip[b]]).tolist(), graph.trans_D[idx].tolist()))
        assert mine == ref
        assert len(ref) > 0
        means, counts = walk_distances(graph, [seed], 900, policy)
        assert counts[0] == len(ref) and means[0] == pytest.approx(walker.mean_transition_distance, rel=1e-12)


@pytest.mark.parametrize("n", [2, 3, 7, 1000, 2**31 + 1, 3 * 2**30, 2**32 - 5])
def test_bounded_draws_equal_numpy_generator_integers(n):
    """The walk kernel's port of numpy's bounded integers, including rejections (likely for n near 2³¹)."""
    from mgcore.sweep import _bounded, _unit_double

    rng = np.random.default_rng(42)
    ref = [int(rng.integers(n)) if i % 3 else float(rng.random()) for i in range(300)]
    raw = np.random.default_rng(42).bit_generator.random_raw(2000)
    st = np.zeros(4, np.uint64)
    mine = [int(_bounded(raw, st, n)) if i % 3 else float(_unit_double(raw, st)) for i in range(300)]
    assert mine == ref and st[3] == 0


def test_walk_kernel_reports_a_short_random_stream(g105):
    from mgcore.graph import build_graph
    from mgcore.sweep import WalkTables, _walk_kernel

    group, db = g105
    graph = build_graph(db, group, "pointcloud", 0.03, 0, 0)
    tab = WalkTables.from_graph(graph)
    out = np.empty(1801, np.int64)
    args = (tab.n_nodes, tab.ptr, tab.order, tab.edge_kind, tab.edge_dst, tab.edge_trans, tab.edge_frames, tab.edge_d,
            False, tab.sigma, 1800, out)
    assert _walk_kernel(np.random.default_rng(0).bit_generator.random_raw(2), *args) == -1
    full = _walk_kernel(np.random.default_rng(0).bit_generator.random_raw(2000), *args)
    assert full > 0 and np.array_equal(out[:full], simulate_transitions(graph, 0, 1800))


def test_empty_graph_walk_takes_no_transition(g105):
    from mgcore.graph import build_graph

    group, db = g105
    graph = build_graph(db, group, "pointcloud", 0.0, 0, 0)
    assert graph.is_empty
    assert simulate_transitions(graph, 0, 100).shape == (0,)
    means, counts = walk_distances(graph, [0, 1], 100)
    assert np.isnan(means).all() and (counts == 0).all()


# ---- the sweep table ----------------------------------------------------------------------------------------------

SMALL = make_grid(pc=(0.006, 0.03), lin=(20.0, 100.0), ang=(3.0, 15.0))  # 2 + 4 + 8 graphs


def test_run_sweep_rows_match_graph_stats_and_walks(g105):
    from mgcore.graph import build_graph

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
        w = g.walker(seed)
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
    ang 1.5 whose walk distance is hyb_factor × point cloud's; every graph covers 80 % of the frames."""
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
    t["nodes"][:] = 100
    t["edges"][:] = 200
    t["edges_per_node"][:] = 2.0
    t["coverage"][:] = 0.8
    t["mean_D"][:] = t["walk_mean_D"]
    for c in ("walk_std_D", "walk_min_D", "walk_max_D"):
        t[c][:] = t["walk_mean_D"]
    return t


def verdicts(t):
    return {c.key: c.verdict for c in evaluate_claims(t)}


def test_distance_trend_verdict_flips_with_the_data():
    rising = [0.001 * (i + 1) for i in range(10)]
    assert verdicts(crafted(rising))["pc_distance_grows"] == HOLDS
    assert verdicts(crafted(rising[::-1]))["pc_distance_grows"] == FAILS
    wobbly = [0.005, 0.001, 0.006, 0.002, 0.007, 0.003, 0.008, 0.004, 0.009, 0.0045]
    assert verdicts(crafted(wobbly))["pc_distance_grows"] == PARTLY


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


def test_density_verdicts_flip_with_the_data():
    rising = [0.001 * (i + 1) for i in range(10)]
    up = [0.01 * (i + 1) for i in range(10)]
    down = up[::-1]
    assert verdicts(crafted(rising, pc_density=up))["pc_density_grows"] == HOLDS
    assert verdicts(crafted(rising, pc_density=down))["pc_density_grows"] == FAILS
    # hybrid 18.85 % below point cloud at every pc
    below = crafted(rising, pc_density=up, hyb_density=[0.8115 * d for d in up])
    assert verdicts(below)["hybrid_density_below_pc"] == HOLDS
    above = crafted(rising, pc_density=up, hyb_density=[1.3 * d for d in up])
    assert verdicts(above)["hybrid_density_below_pc"] == FAILS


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


# ---- outputs and the CLI ------------------------------------------------------------------------------------------


def test_cli_sweep_writes_every_output(shared_bvh, tmp_path, capsys):
    from mgcore.cli import main

    out = tmp_path / "out"
    rc = main(["sweep", str(shared_bvh / "games105"), "--out", str(out), "--pc", "0.006,0.03", "--lin", "20,100",
               "--ang", "3:15:12", "--seconds", "10", "--walks", "2", "--no-cache", "--no-progress"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "14 graphs" in text and "wrote" in text
    t = read_csv(out / "results.csv")
    assert len(t["mode"]) == 14
    assert (out / "results.csv").read_text().splitlines()[0].split(",") == list(COLUMNS)
    pngs = sorted(out.glob("*.png"))
    assert {p.name for p in pngs} >= {"fig4_pc_distance.png", "fig5_pc_density.png", "fig6_momentum_distance.png",
                                      "fig7_momentum_density.png", "fig9_hybrid_vs_pc_distance.png",
                                      "fig10_hybrid_vs_pc_density.png", "density_explained.png"}
    import matplotlib.image

    for p in pngs:
        assert p.read_bytes()[:8] == PNG_MAGIC
        img = matplotlib.image.imread(p)
        assert img.ndim == 3 and img.shape[0] > 100 and img.shape[1] > 100
    summary = (out / "summary.md").read_text()
    for key in ("## The report's claims", "## Why the density falls", "fig9_hybrid_vs_pc_distance.png"):
        assert key in summary
    assert summary.count("**holds**") + summary.count("**does not hold**") + summary.count("**partly holds**") \
        + summary.count("**not measurable**") == len(evaluate_claims(t))
    assert "| 0.006 | 20 | 3 |" in (out / "table.md").read_text()
    info = json.loads((out / "info.json").read_text())
    assert info["timings"]["total_s"] > 0 and len(info["claims"]) == len(evaluate_claims(t))


def test_cli_sweep_bad_grid_is_a_one_line_error(shared_bvh, tmp_path, capsys):
    from mgcore.cli import main

    rc = main(["sweep", str(shared_bvh / "games105"), "--out", str(tmp_path / "o"), "--pc", "0.01:0.02"])
    assert rc == 2
    err = capsys.readouterr().err
    assert "--pc" in err and err.strip().count("\n") == 0
    rc = main(["sweep", str(shared_bvh / "games105"), "--out", str(tmp_path / "o"), "--modes", "pc"])
    assert rc == 2 and "modes" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_report_figure8_densities_fit_the_directed_formula_only():
    from mgcore.sweep_report import report_density_note, report_implied_edges

    imp = report_implied_edges()
    assert np.allclose(imp["directed"], np.round(imp["directed"]), atol=1e-3)
    assert not np.allclose(imp["report"], np.round(imp["report"]), atol=1e-3)
    note = report_density_note({})
    assert "the directed density" in note and "a fractional edge count in 10 of 20 rows" in note


def test_matched_cause_names_the_dominant_factor():
    from mgcore.sweep_report import _matched_cause

    assert "denser mainly because it has fewer nodes" in _matched_cause(0.3, 0.9)
    assert "sparser mainly because it has more nodes" in _matched_cause(-0.3, 0.9)
    assert "sparser mainly because it has fewer edges per node" in _matched_cause(-0.3, 0.2)
    assert "denser mainly because it has more edges per node" in _matched_cause(0.3, 0.2)
