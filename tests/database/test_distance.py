"""mgcore.database.distance: the streaming candidate kernel and the on-demand dense kernel against a direct per-pair
float64 implementation (both momentum pairings, force and torque), alignment invariants, validity masking, candidate
extraction (8-neighbour minima across tile edges), equality with the previous kernel's candidates, determinism, and
the memory plan."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize

from mgcore.database import tiling
from mgcore.database.distance import (
    CANDIDATE_KINDS,
    FIELDS,
    build_database,
    build_from_arrays,
    compute_block,
    default_window,
    dense_fields,
    extract_candidates,
    momentum_distance,
    pair_distance,
    prepare_kernel,
)

REFERENCE = Path(__file__).resolve().parents[1] / "reference_data" / "old_kernel_pointcloud.npz"


def random_walk(lengths, n_points=12, seed=0):
    """Smooth synthetic motion: a drifting, turning body of n_points joints per frame, random momenta."""
    rng = np.random.default_rng(seed)
    f = int(sum(lengths))
    rest = rng.normal(size=(n_points, 3)) * 0.3 + np.array([0.0, 1.0, 0.0])
    heading = np.cumsum(rng.normal(size=f) * 0.05)
    c, s = np.cos(heading), np.sin(heading)
    rot = np.zeros((f, 3, 3))
    rot[:, 0, 0], rot[:, 0, 2], rot[:, 1, 1], rot[:, 2, 0], rot[:, 2, 2] = c, s, 1.0, -s, c
    wiggle = np.cumsum(rng.normal(size=(f, n_points, 3)) * 0.01, axis=0)
    drift = np.cumsum(rng.normal(size=(f, 3)) * 0.03, axis=0) * np.array([1.0, 0.0, 1.0])
    pos = np.einsum("fij,fpj->fpi", rot, rest[None] + wiggle) + drift[:, None, :] + np.array([3.0, 0.0, -2.0])
    stops = np.cumsum(lengths)
    ranges = np.stack([stops - np.asarray(lengths), stops], axis=1)
    lin = rng.normal(size=(f, 3)) * 40.0
    ang = rng.normal(size=(f, 3)) * 4.0
    weights = rng.uniform(0.5, 2.0, n_points)
    return pos, weights, ranges, lin, ang


def random_forces(n, seed=0):
    rng = np.random.default_rng(seed + 100)
    return rng.normal(size=(n, 3)) * 300.0, rng.normal(size=(n, 3)) * 30.0


def rel_err(got, ref, floor):
    return abs(got - ref) / max(abs(ref), floor)


def angle_diff(a, b):
    return abs((a - b + math.pi) % (2 * math.pi) - math.pi)


def check_against_reference(pos, weights, ranges, k, lin, ang, dense, pairs, force=None, torque=None,
                            pairing="corresponding"):
    """Max relative error per field over `pairs`. D: relative with a floor of 1e-6 m² (only the identity pairs
    j = i + k − 1, where the reference is 0, reach it); the vector distances relative with a floor of 2e-3 of the
    vector's RMS magnitude (with corresponding pairing a distance near 0 is a square root of a float64 cancellation,
    absolute error ~sqrt(ε·k·|v|²·n) ≈ 1e-7·|v|: see the mgcore.database.distance docstring); theta, x0, z0: relative
    with a floor of 1e-2 rad / 1e-2 m, since they cross zero. Invalid pairs must be NaN in every field."""
    vectors = {"lin": lin, "ang": ang, "force": force, "torque": torque}
    floors = {f: 2e-3 * float(np.sqrt(np.mean(np.sum(np.asarray(v) ** 2, axis=1)))) for f, v in vectors.items()
              if v is not None}
    names = [f for f in FIELDS if (f != "force" or force is not None) and (f != "torque" or torque is not None)]
    worst = dict.fromkeys(names, 0.0)
    n_valid = 0
    for i, j in pairs:
        ref = pair_distance(pos, weights, ranges, k, lin, ang, int(i), int(j), force=force, torque=torque,
                            pairing=pairing)
        got = {f: float(dense[f][i, j]) for f in names}
        if ref is None:
            assert all(math.isnan(v) for v in got.values()), (i, j, got)
            continue
        n_valid += 1
        worst["D"] = max(worst["D"], rel_err(got["D"], ref["D"], 1e-6))
        for f in ("lin", "ang", "force", "torque"):
            if f in names:
                worst[f] = max(worst[f], rel_err(got[f], ref[f], floors[f]))
        worst["theta"] = max(worst["theta"], angle_diff(got["theta"], ref["theta"]) / max(abs(ref["theta"]), 1e-2))
        for f in ("x0", "z0"):
            worst[f] = max(worst[f], rel_err(got[f], ref[f], 1e-2))
    return worst, n_valid


@pytest.mark.parametrize("pairing", ["corresponding", "endpoints"])
def test_kernel_matches_per_pair_reference_on_random_pairs(pairing):
    pos, w, ranges, lin, ang = random_walk([260, 170, 190])
    force, torque = random_forces(pos.shape[0])
    k = 9
    db = build_from_arrays(pos, w, ranges, k, lin, ang, force=force, torque=torque, momentum_pairing=pairing,
                           block=97, dense=True)  # several tiles, uneven edges
    assert db.dense is not None and db.momentum_pairing == pairing
    rng = np.random.default_rng(1)
    pairs = np.concatenate([rng.integers(0, pos.shape[0], size=(2600, 2)),
                            np.stack([np.arange(0, 200, 7), np.arange(0, 200, 7) + k - 1], axis=1)])  # identities
    worst, n_valid = check_against_reference(pos, w, ranges, k, lin, ang, db.dense, pairs, force, torque, pairing)
    assert n_valid >= 2000
    assert max(worst.values()) <= 1e-4, worst
    # The candidates carry the same numbers as the dense fields (streamed, not read back from a matrix).
    for kind in CANDIDATE_KINDS:
        t = db.candidates[kind]
        assert len(t) > 100
        for f in FIELDS:
            np.testing.assert_allclose(getattr(t, f), db.dense[f][t.a, t.b], rtol=2e-6, atol=1e-6, err_msg=f)


def test_identical_windows_have_zero_distances():
    """Two copies of one clip: the pair whose B window is the copy of the A window has D = 0 and, with corresponding
    pairing, lin = ang = force = torque = 0 (to float64 cancellation); the endpoint reading is far from 0."""
    pos, w, _, lin, ang = random_walk([50], n_points=6, seed=3)
    force, torque = random_forces(50)
    k = 8
    two = (np.concatenate([pos, pos]), w, [[0, 50], [50, 100]], k, *(np.concatenate([v, v]) for v in (lin, ang)))
    i = np.arange(0, 50 - k + 1)
    j = 50 + i + k - 1
    for pairing in ("corresponding", "endpoints"):
        fields = compute_block(prepare_kernel(*two, force=np.concatenate([force, force]),
                                              torque=np.concatenate([torque, torque]), pairing=pairing),
                               (0, 100), (0, 100))
        assert np.all(fields["D"][i, j] < 1e-9)
        for f, scale in (("lin", 40.0), ("ang", 4.0), ("force", 300.0), ("torque", 30.0)):
            if pairing == "corresponding":
                assert np.all(fields[f][i, j] < 1e-6 * scale * k), (f, float(np.max(fields[f][i, j])))
            else:
                assert np.median(fields[f][i, j]) > 0.1 * scale, f
        ref = pair_distance(*two, int(i[3]), int(j[3]), pairing=pairing)
        assert ref["D"] < 1e-20
        assert (ref["lin"] < 1e-9) == (pairing == "corresponding")


def test_mg_distance_identical_windows(shared_bvh, capsys):
    """The issue's check: `mg distance games105 --a walkF:10 --b walkF:19 --json` compares two identical windows."""
    import json

    from mgcore.cli import main

    for pairing, zero in (("corresponding", True), ("endpoints", False)):
        assert main(["distance", str(shared_bvh / "games105"), "--a", "walkF:10", "--b", "walkF:19", "--json",
                     "--momentum-pairing", pairing]) == 0
        out = json.loads(capsys.readouterr().out)
        assert out["D"] < 1e-12 and out["momentum_pairing"] == pairing
        for key in ("linear_momentum_distance", "angular_momentum_distance", "force_distance", "torque_distance"):
            assert (out[key] < 1e-9) == zero, (pairing, key, out[key])
    # The report's reading (issue #14): 18.9 kg·m/s from the raw capture; 18.2 from the low-passed one (issue 22).
    assert out["linear_momentum_distance"] == pytest.approx(18.2, abs=0.1)
    assert main(["distance", str(shared_bvh / "games105"), "--a", "walkF:10", "--b", "walkF:19", "--json",
                 "--momentum-pairing", "endpoints", "--filter-hz", "0"]) == 0
    assert json.loads(capsys.readouterr().out)["linear_momentum_distance"] == pytest.approx(18.9, abs=0.1)


@pytest.mark.parametrize("name,fps", [("games105", 30), ("cmu131", 30)])
def test_endpoints_candidates_equal_the_previous_kernel(shared_bvh, name, fps):
    """With momentum_pairing="endpoints" the point-cloud candidates and their D, θ, x0, z0 equal those of the
    previous (dense, then minima) kernel, recorded in tests/reference_data before it was replaced."""
    from mgcore.motion.dataset import load_motions
    from mgcore.physics.body import build_body, compute_momentum

    g = load_motions(shared_bvh / name, fps=fps).groups[0]
    db = build_database(g, compute_momentum(g, build_body(g.skeleton)), momentum_pairing="endpoints")
    ref = np.load(REFERENCE)
    t = db.candidates["pointcloud"]
    key = f"{name}_{fps}.pointcloud."
    np.testing.assert_array_equal(t.a, ref[key + "a"])
    np.testing.assert_array_equal(t.b, ref[key + "b"])
    for f in ("D", "theta", "x0", "z0"):
        np.testing.assert_allclose(getattr(t, f), ref[key + f], rtol=1e-6, atol=1e-7, err_msg=f)


def test_kernel_matches_reference_on_real_data(games105_30fps):
    from mgcore.physics.body import build_body, compute_momentum

    g = games105_30fps
    body = build_body(g.skeleton)
    mom = compute_momentum(g, body)
    db = build_database(g, mom)
    assert db.window == 10 and db.dense is None and db.mode == "candidates"
    dense = db.fields((0, g.n_frames), (0, g.n_frames))  # on demand, from the per-frame inputs
    assert dense["D"].shape == (g.n_frames, g.n_frames)
    pos = g.world_pos_m[:, g.joint_mask]
    rng = np.random.default_rng(2)
    valid = np.argwhere(np.isfinite(dense["D"]))
    pairs = np.concatenate([valid[rng.choice(len(valid), 2100, replace=False)],
                            rng.integers(0, g.n_frames, size=(300, 2))])
    worst, n_valid = check_against_reference(pos, np.ones(pos.shape[1]), g.clip_ranges, 10, mom.linear, mom.angular,
                                             dense, pairs, mom.grf_n, mom.torque_n_m)
    assert n_valid >= 2000
    assert max(worst.values()) <= 1e-4, worst
    same = dense_fields(g, mom)
    for f in FIELDS:
        assert np.array_equal(same[f], dense[f], equal_nan=True), f


def test_mass_weights_match_reference(games105_30fps):
    from mgcore.physics.body import build_body, compute_momentum, joint_weights

    g = games105_30fps
    body = build_body(g.skeleton)
    mom = compute_momentum(g, body)
    db = build_database(g, mom, weights="mass", body=body, dense=True)
    w = joint_weights(body, g.skeleton)[g.joint_mask]
    pos = g.world_pos_m[:, g.joint_mask]
    rng = np.random.default_rng(3)
    pairs = rng.integers(0, g.n_frames, size=(300, 2))
    worst, _ = check_against_reference(pos, w, g.clip_ranges, db.window, mom.linear, mom.angular, db.dense, pairs)
    assert max(worst.values()) <= 1e-4, worst
    uniform = build_database(g, mom, dense=True)
    assert not np.allclose(np.nan_to_num(uniform.dense["D"]), np.nan_to_num(db.dense["D"]))


def test_reference_closed_form_is_the_optimum():
    """pair_distance's atan2 closed form equals a numerical minimisation of the weighted mean squared distance."""
    pos, w, ranges, lin, ang = random_walk([80, 60], seed=4)
    k = 6
    rng = np.random.default_rng(5)
    for _ in range(8):
        i = int(rng.integers(0, 70))
        j = int(rng.integers(85, 140))
        ref = pair_distance(pos, w, ranges, k, lin, ang, i, j)
        a = pos[i:i + k].reshape(-1, 3)
        b = pos[j - k + 1:j + 1].reshape(-1, 3)
        ww = np.tile(w, k)

        def cost(x, a=a, b=b, ww=ww):
            c, s = math.cos(x[0]), math.sin(x[0])
            bx = b[:, 0] * c + b[:, 2] * s + x[1]
            bz = -b[:, 0] * s + b[:, 2] * c + x[2]
            d = (a[:, 0] - bx) ** 2 + (a[:, 1] - b[:, 1]) ** 2 + (a[:, 2] - bz) ** 2
            return ww @ d / ww.sum()

        best = min((minimize(cost, [t0, 0.0, 0.0], method="Nelder-Mead",
                             options={"xatol": 1e-10, "fatol": 1e-14, "maxiter": 20000}) for t0 in (-2.5, 0.0, 2.5)),
                   key=lambda r: r.fun)
        assert ref["D"] <= best.fun + 1e-12
        assert ref["D"] == pytest.approx(best.fun, rel=1e-6)
        assert angle_diff(ref["theta"], best.x[0]) < 1e-4
        assert cost([ref["theta"], ref["x0"], ref["z0"]]) == pytest.approx(ref["D"], rel=1e-12)


@settings(max_examples=25, deadline=None)
@given(theta=st.floats(-math.pi + 1e-3, math.pi - 1e-3), x0=st.floats(-20, 20), z0=st.floats(-20, 20))
def test_rigid_transform_of_one_clip(theta, x0, z0):
    """Clip 1 = clip 0 moved by the inverse of (θ, x0, z0): D is unchanged and aligning a clip-1 window onto the
    same clip-0 window recovers exactly (θ, x0, z0)."""
    pos0, w, _, lin0, ang0 = random_walk([40], n_points=8, seed=6)
    c, s = math.cos(theta), math.sin(theta)
    rot = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])  # R_y(θ), METHOD.md
    moved = (pos0 - np.array([x0, 0.0, z0])) @ rot  # R_yᵀ (p − t), row vectors
    ranges = np.array([[0, 40], [40, 80]])
    k = 5
    same = build_from_arrays(np.concatenate([pos0, pos0]), w, ranges, k, np.concatenate([lin0, lin0]),
                             np.concatenate([ang0, ang0]), dense=True)
    db = build_from_arrays(np.concatenate([pos0, moved]), w, ranges, k, np.concatenate([lin0, lin0 @ rot]),
                           np.concatenate([ang0, ang0 @ rot]), dense=True)
    block = (slice(0, 40), slice(40, 80))
    for f in ("D", "lin", "ang"):
        a, b = same.dense[f][block], db.dense[f][block]
        assert np.array_equal(np.isnan(a), np.isnan(b))
        ok = ~np.isnan(a)
        scale = 1.0 if f == "D" else float(np.nanmax(a))
        assert np.allclose(a[ok], b[ok], rtol=1e-4, atol=1e-6 * scale), f
    i = np.arange(0, 40 - k + 1)
    j = 40 + i + k - 1  # the B window j−k+1..j is the moved copy of the A window i..i+k−1
    assert np.all(db.dense["D"][i, j] < 1e-9)
    assert np.all(angle_diff(db.dense["theta"][i, j].astype(np.float64), theta) < 2e-6)
    assert np.allclose(db.dense["x0"][i, j], x0, atol=2e-5)
    assert np.allclose(db.dense["z0"][i, j], z0, atol=2e-5)


def test_invalid_pairs_are_exactly_the_windows_past_a_clip():
    pos, w, ranges, lin, ang = random_walk([30, 25, 40], n_points=5, seed=7)
    k = 6
    db = build_from_arrays(pos, w, ranges, k, lin, ang, dense=True)
    n = pos.shape[0]
    clip = np.repeat(np.arange(3), ranges[:, 1] - ranges[:, 0])
    frames = np.arange(n)
    row_ok = frames + k - 1 < ranges[clip, 1]
    col_ok = frames - k + 1 >= ranges[clip, 0]
    expected = row_ok[:, None] & col_ok[None, :]
    for f in FIELDS:
        if f not in ("force", "torque"):  # not given: NaN everywhere
            assert np.array_equal(np.isfinite(db.dense[f]), expected), f
    for table in db.candidates.values():
        assert np.all(expected[table.a, table.b])


def brute_force_minima(value, ok, clip, k, window_exclusion=True):
    """Strict 8-neighbour minima of `value` with the same rules, by shifting whole arrays (numpy, no numba)."""
    n = value.shape[0]
    pad = np.full((n + 2, n + 2), np.nan)
    pad[1:-1, 1:-1] = value
    cpad = np.full(n + 2, -1)
    cpad[1:-1] = clip
    is_min = ok & np.isfinite(value)
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            if dr == 0 and dc == 0:
                continue
            nb = pad[1 + dr:n + 1 + dr, 1 + dc:n + 1 + dc]
            same = (cpad[1 + dr:n + 1 + dr] == clip)[:, None] & (cpad[1 + dc:n + 1 + dc] == clip)[None, :]
            compare = same & np.isfinite(nb)
            is_min &= ~compare | (value < nb)
    if window_exclusion:
        i, j = np.indices((n, n))
        is_min &= ~((clip[:, None] == clip[None, :]) & (np.abs(i - j) < k))
    return is_min


def test_candidates_are_the_strict_local_minima():
    pos, w, ranges, lin, ang = random_walk([70, 50, 60], n_points=6, seed=8)
    k = 5
    caps = {"D": 0.05, "lin": 90.0, "ang": 9.0}
    db = build_from_arrays(pos, w, ranges, k, lin, ang, caps=caps, dense=True)
    clip = np.repeat(np.arange(3), ranges[:, 1] - ranges[:, 0])
    d = db.dense["D"].astype(np.float64)
    m = momentum_distance(db.dense["lin"], db.dense["ang"]).astype(np.float64)
    want = {
        "pointcloud": brute_force_minima(d, d <= caps["D"], clip, k),
        "momentum": brute_force_minima(m, (db.dense["lin"] <= caps["lin"]) & (db.dense["ang"] <= caps["ang"]), clip, k),
    }
    for kind in CANDIDATE_KINDS:
        table = db.candidates[kind]
        got = np.zeros_like(want[kind])
        got[table.a, table.b] = True
        assert len(table) > 10
        assert np.array_equal(got, want[kind]), kind
        for f in ("D", "lin", "ang"):  # what the minima were tested on: equal to the bit
            assert np.array_equal(getattr(table, f), db.dense[f][table.a, table.b].astype(np.float64)), f
        assert np.all((clip[table.a] != clip[table.b]) | (np.abs(table.a - table.b) >= k))


def assert_same_candidates(want, got, min_len=1):
    """Candidate tables equal pair for pair, with D, lin and ang equal to the bit (what the minima were tested on)
    and θ, x0, z0 within float32 rounding."""
    for kind in CANDIDATE_KINDS:
        a, b = want[kind], got[kind]
        assert len(a) >= min_len
        np.testing.assert_array_equal(a.a, b.a)
        np.testing.assert_array_equal(a.b, b.b)
        for name in ("D", "lin", "ang"):
            assert np.array_equal(a.arrays()[name], b.arrays()[name]), (kind, name)
        for name in ("theta", "x0", "z0"):
            np.testing.assert_allclose(a.arrays()[name], b.arrays()[name], rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("block", [7, 16, 33])
@pytest.mark.parametrize("pairing", ["corresponding", "endpoints"])
def test_tiled_candidates_equal_dense_candidates(block, pairing):
    """Streaming builds with small tiles (minima on tile edges) give exactly the candidates of the minima of the
    dense fields, pair for pair, with the same values (D, lin, ang bit for bit)."""
    pos, w, ranges, lin, ang = random_walk([45, 38, 52], n_points=6, seed=9)
    k = 4
    inp = prepare_kernel(pos, w, ranges, k, lin, ang, pairing=pairing)
    n = inp.n_frames
    want = extract_candidates(compute_block(inp, (0, n), (0, n)), inp, (0, n), (0, n), (0, n), (0, n))
    tiled = build_from_arrays(pos, w, ranges, k, lin, ang, block=block, momentum_pairing=pairing)
    assert tiled.dense is None
    assert_same_candidates(want, tiled.candidates)


def test_results_do_not_depend_on_threads_or_runs():
    """Row chunks are fixed by the tiling plan, so 1 thread, 2 threads and a repeated run give the same bits."""
    import numba

    pos, w, ranges, lin, ang = random_walk([300, 200], n_points=6, seed=13)
    force, torque = random_forces(pos.shape[0], 13)
    args = (pos, w, ranges, 5, lin, ang)
    before = numba.get_num_threads()
    runs = []
    try:
        for threads in (1, max(2, before), max(2, before)):
            numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
            runs.append(build_from_arrays(*args, force=force, torque=torque, block=128))
    finally:
        numba.set_num_threads(before)
    for db in runs[1:]:
        for kind in CANDIDATE_KINDS:
            for name, col in runs[0].candidates[kind].arrays().items():
                assert np.array_equal(col, db.candidates[kind].arrays()[name]), (kind, name)


def test_compute_block_is_a_window_of_the_whole():
    pos, w, ranges, lin, ang = random_walk([60, 50], n_points=5, seed=10)
    inp = prepare_kernel(pos, w, ranges, 7, lin, ang)
    whole = compute_block(inp, (0, 110), (0, 110))
    part = compute_block(inp, (13, 71), (40, 109))
    for f in FIELDS:  # the vector distances of identity pairs are float64 cancellations of ~1e-6 (docstring)
        atol = 1e-6 if f in ("D", "theta", "x0", "z0") else 1e-4
        np.testing.assert_allclose(part[f], whole[f][13:71, 40:109], rtol=1e-5, atol=atol, err_msg=f)


def test_memory_plan_and_candidates_only_mode():
    plan = tiling.plan_tiles(3343, 40, 2e9)
    assert plan.tile == tiling.DEFAULT_TILE and len(plan.tiles) == 4
    assert sum(t.n_pairs for t in plan.tiles) == 3343 ** 2
    small = tiling.plan_tiles(50_000, 10, 2e8)
    assert small.tile >= 256 and small.workspace_bytes <= 0.25 * 2e8
    pos, w, ranges, lin, ang = random_walk([120, 80], n_points=5, seed=11)
    db = build_from_arrays(pos, w, ranges, 6, lin, ang, max_memory_bytes=1e6)
    assert db.dense is None and db.mode == "candidates"
    assert len(db.candidates["pointcloud"]) > 0


def test_default_window_and_bad_inputs():
    assert default_window(120) == 40
    assert default_window(30) == 10
    assert default_window(100) == 33
    assert default_window(1) == 1
    pos, w, ranges, lin, ang = random_walk([20], n_points=4)
    with pytest.raises(ValueError):
        prepare_kernel(pos, w[:3], ranges, 4, lin, ang)
    with pytest.raises(ValueError):
        prepare_kernel(pos, w, [[0, 10]], 4, lin, ang)
    with pytest.raises(ValueError):
        prepare_kernel(pos, w, ranges, 0, lin, ang)


def test_candidates_stay_within_the_budget_and_record_the_cut():
    """A budget too small for every candidate keeps the smallest ones and records the tightened caps."""
    from mgcore.database import distance as md

    pos, w, ranges, lin, ang = random_walk([300, 260], n_points=5, seed=12)
    k = 4
    full = build_from_arrays(pos, w, ranges, k, lin, ang, block=128)
    n_mom = len(full.candidates["momentum"])
    assert n_mom > 1500
    inp = prepare_kernel(pos, w, ranges, k, lin, ang)
    budget = tiling.tile_bytes(130, 130, k) + inp.nbytes() + md.CANDIDATE_BYTES * 2 * 1000
    cut = build_from_arrays(pos, w, ranges, k, lin, ang, block=128, max_memory_bytes=budget)
    plan = tiling.plan_tiles(pos.shape[0], k, budget, 128)
    limit = (budget - plan.workspace_bytes - inp.nbytes()) / md.CANDIDATE_BYTES / 2
    assert "m" in cut.caps and len(cut.candidates["momentum"]) <= limit < n_mom
    m_full = momentum_distance(full.candidates["momentum"].lin, full.candidates["momentum"].ang)
    keep = m_full <= cut.caps["m"]
    for name, col in full.candidates["momentum"].arrays().items():
        assert np.array_equal(col[keep], cut.candidates["momentum"].arrays()[name], equal_nan=True), name


def test_mirror_symmetry_halves_the_work_without_changing_the_candidates(monkeypatch):
    """Corresponding pairing: the build streams only tiles on or above the mirror line and mirrors their
    candidates; the tables equal those of the full streaming pass over every tile (same pairs, same values)."""
    from mgcore.database import distance

    pos, w, ranges, lin, ang = random_walk([150, 120, 130], n_points=6, seed=14)
    force, torque = random_forces(pos.shape[0], 14)
    half = build_from_arrays(pos, w, ranges, 6, lin, ang, force=force, torque=torque, block=64)
    plan = tiling.plan_tiles(pos.shape[0], 6, 2e9, 64, symmetric=True)
    assert len(plan.tiles) < len(tiling.plan_tiles(pos.shape[0], 6, 2e9, 64).tiles)
    monkeypatch.setattr(distance, "is_symmetric", lambda inp: False)
    full = build_from_arrays(pos, w, ranges, 6, lin, ang, force=force, torque=torque, block=64)
    for kind in CANDIDATE_KINDS:
        a, b = full.candidates[kind], half.candidates[kind]
        assert len(a) > 50
        np.testing.assert_array_equal(a.a, b.a)
        np.testing.assert_array_equal(a.b, b.b)
        for f in FIELDS:
            np.testing.assert_allclose(getattr(a, f), getattr(b, f), rtol=2e-6, atol=1e-5, err_msg=f)


def test_diagonal_tiles_skip_their_lower_left_without_changing_the_candidates(monkeypatch):
    """A symmetric build's row chunks of a tile on the mirror line compute only from the first column their rows
    read (Grams included). With Gram buffers that start as NaN (an entry a chunk did not compute would poison its
    sums) and tiles of several row chunks, the candidates still equal the minima of the dense fields, pair for
    pair and bit for bit. Many short clips put many cross-clip pairs next to the mirror line."""
    from mgcore.database import distance

    lengths = np.random.default_rng(15).integers(9, 20, 60).tolist()
    pos, w, ranges, lin, ang = random_walk(lengths, n_points=6, seed=15)
    k = 4
    inp = prepare_kernel(pos, w, ranges, k, lin, ang)
    assert distance.is_symmetric(inp)
    n = inp.n_frames
    assert tiling.chunk_rows(514, k) < 514  # several row chunks per full tile
    want = extract_candidates(compute_block(inp, (0, n), (0, n)), inp, (0, n), (0, n), (0, n), (0, n))
    plain = distance.Workspace.thread_grams

    def nan_grams(self, rows, cols):
        grams = plain(self, rows, cols)
        for g in grams:
            g.fill(np.nan)
        return grams

    monkeypatch.setattr(distance.Workspace, "thread_grams", nan_grams)
    got = build_from_arrays(pos, w, ranges, k, lin, ang, block=512)
    assert_same_candidates(want, got.candidates, min_len=21)


@pytest.mark.parametrize("pairing", ["corresponding", "endpoints"])
def test_native_stream_kernel_equals_numbas_jit(pairing, monkeypatch):
    """The streaming pass as machine code (`stream_kernel`: installed, saved or compiled) and numba's JIT dispatcher
    of the same kernel give the same candidate tables, every field bit for bit."""
    from mgcore.database import aot, distance

    assert isinstance(distance.stream_kernel(), aot.NativeKernel)
    pos, w, ranges, lin, ang = random_walk([45, 38, 52, 41], n_points=6, seed=5)
    force, torque = random_forces(len(pos), seed=5)
    kw = dict(force=force, torque=torque, block=33, momentum_pairing=pairing)
    native = build_from_arrays(pos, w, ranges, 4, lin, ang, **kw)
    monkeypatch.setattr(distance, "stream_kernel", lambda: distance._candidate_rows)
    jit = build_from_arrays(pos, w, ranges, 4, lin, ang, **kw)
    for kind in CANDIDATE_KINDS:
        a, b = native.candidates[kind].arrays(), jit.candidates[kind].arrays()
        assert len(native.candidates[kind]) > 20
        for name in a:
            assert np.array_equal(a[name], b[name]), (kind, name)


def test_first_build_with_the_installed_kernel_compiles_nothing(tmp_path):
    """What a fresh install's first `mg build` does: with the kernel file `pip install` put beside the package (or,
    when an edit made that one stale, one compiled here) and an empty numba cache, building the built-in set
    compiles no numba kernel and saves no kernel file."""
    import json
    import os
    import subprocess
    import sys

    from mgcore.database import distance

    installed = distance.AOT_INSTALLED
    if distance.installed_stream_kernel() is None:  # an edit since the install made it stale
        installed = str(tmp_path / "installed")
        distance.compile_stream_kernel(installed)
    script = (
        "import json, sys\n"
        "from numba.core import event\n"
        "compiled = []\n"
        "class Compiles(event.Listener):\n"
        "    def on_start(self, e): compiled.append(str(e.data.get('dispatcher')))\n"
        "    def on_end(self, e): pass\n"
        "event.register('numba:compile', Compiles())\n"
        "from mgcore.database import distance\n"
        "from mgcore.cli import main\n"
        "distance.AOT_INSTALLED = sys.argv[1]\n"
        "main(['build', sys.argv[2], '--json'])\n"
        "print(json.dumps({'compiled': compiled, 'kernel': type(distance.stream_kernel()).__name__}))\n")
    numba_cache = tmp_path / "numba"
    env = {**os.environ, "NUMBA_CACHE_DIR": str(numba_cache), "MG_CACHE_DIR": str(tmp_path / "mg")}
    clips = Path(__file__).resolve().parents[2] / "assets" / "clips"
    out = subprocess.run([sys.executable, "-c", script, installed, str(clips)], env=env, capture_output=True,
                         text=True, check=True).stdout
    report = json.loads(out.strip().splitlines()[-1])
    assert report == {"compiled": [], "kernel": "NativeKernel"}
    assert not (numba_cache / "mg-aot").exists()  # aot_cache_dir(): nothing compiled, nothing saved


def test_stream_kernel_falls_back_to_numbas_jit_with_a_warning(monkeypatch):
    """Should compiling or loading the kernel ahead of time fail (numba's internals moved, a missing libm symbol),
    builds still run, on numba's JIT dispatcher, and say so once."""
    from mgcore.database import aot, distance

    def broken(*a, **k):
        raise RuntimeError("no MCJIT here")

    monkeypatch.setattr(aot, "native_kernel", broken)
    distance.stream_kernel.cache_clear()
    try:
        with pytest.warns(RuntimeWarning, match="no MCJIT here"):
            assert distance.stream_kernel() is distance._candidate_rows
        pos, w, ranges, lin, ang = random_walk([30, 34], n_points=5, seed=2)
        assert len(build_from_arrays(pos, w, ranges, 4, lin, ang).candidates["pointcloud"]) > 0
    finally:
        distance.stream_kernel.cache_clear()  # the next test loads the native kernel again
