"""mgcore.distance: the all-pairs kernel against a direct per-pair implementation, alignment invariants,
validity masking, candidate extraction (8-neighbour minima across block edges) and the memory plan."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize

from mgcore.distance import (
    CANDIDATE_KINDS,
    FIELDS,
    build_database,
    build_from_arrays,
    compute_block,
    default_window,
    momentum_distance,
    pair_distance,
    plan_blocks,
    prepare_kernel,
)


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


def rel_err(got, ref, floor):
    return abs(got - ref) / max(abs(ref), floor)


def angle_diff(a, b):
    return abs((a - b + math.pi) % (2 * math.pi) - math.pi)


def check_against_reference(pos, weights, ranges, k, lin, ang, dense, pairs):
    """Max relative error per field over `pairs`. D, lin, ang: relative, with a floor of 1e-6 (m², kg·m/s, kg·m²/s)
    only for the identity pairs j = i + k − 1 where the reference is 0; theta, x0, z0: relative with a floor of
    1e-2 rad / 1e-2 m, since they cross zero. Invalid pairs must be NaN in every field."""
    worst = dict.fromkeys(FIELDS, 0.0)
    n_valid = 0
    for i, j in pairs:
        ref = pair_distance(pos, weights, ranges, k, lin, ang, int(i), int(j))
        got = {f: float(dense[f][i, j]) for f in FIELDS}
        if ref is None:
            assert all(math.isnan(v) for v in got.values()), (i, j, got)
            continue
        n_valid += 1
        for f in ("D", "lin", "ang"):
            worst[f] = max(worst[f], rel_err(got[f], ref[f], 1e-6))
        worst["theta"] = max(worst["theta"], angle_diff(got["theta"], ref["theta"]) / max(abs(ref["theta"]), 1e-2))
        for f in ("x0", "z0"):
            worst[f] = max(worst[f], rel_err(got[f], ref[f], 1e-2))
    return worst, n_valid


def test_kernel_matches_per_pair_reference_on_random_pairs():
    pos, w, ranges, lin, ang = random_walk([260, 170, 190])
    k = 9
    db = build_from_arrays(pos, w, ranges, k, lin, ang, block=97)  # several blocks, uneven edges
    assert db.dense is not None
    rng = np.random.default_rng(1)
    pairs = rng.integers(0, pos.shape[0], size=(2600, 2))
    worst, n_valid = check_against_reference(pos, w, ranges, k, lin, ang, db.dense, pairs)
    assert n_valid >= 2000
    assert max(worst.values()) <= 1e-4, worst


def test_kernel_matches_reference_on_real_data(games105_30fps):
    from mgcore.body import build_body, compute_momentum

    g = games105_30fps
    body = build_body(g.skeleton)
    mom = compute_momentum(g, body)
    db = build_database(g, mom)
    assert db.window == 10 and db.dense["D"].shape == (g.n_frames, g.n_frames)
    pos = g.world_pos_m[:, g.joint_mask]
    rng = np.random.default_rng(2)
    valid = np.argwhere(np.isfinite(db.dense["D"]))
    pairs = np.concatenate([valid[rng.choice(len(valid), 2100, replace=False)],
                            rng.integers(0, g.n_frames, size=(300, 2))])
    worst, n_valid = check_against_reference(pos, np.ones(pos.shape[1]), g.clip_ranges, 10, mom.linear, mom.angular,
                                             db.dense, pairs)
    assert n_valid >= 2000
    assert max(worst.values()) <= 1e-4, worst


def test_mass_weights_match_reference(games105_30fps):
    from mgcore.body import build_body, compute_momentum, joint_weights

    g = games105_30fps
    body = build_body(g.skeleton)
    mom = compute_momentum(g, body)
    db = build_database(g, mom, weights="mass", body=body)
    w = joint_weights(body, g.skeleton)[g.joint_mask]
    pos = g.world_pos_m[:, g.joint_mask]
    rng = np.random.default_rng(3)
    pairs = rng.integers(0, g.n_frames, size=(300, 2))
    worst, _ = check_against_reference(pos, w, g.clip_ranges, db.window, mom.linear, mom.angular, db.dense, pairs)
    assert max(worst.values()) <= 1e-4, worst
    uniform = build_database(g, mom)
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
                             np.concatenate([ang0, ang0]))
    db = build_from_arrays(np.concatenate([pos0, moved]), w, ranges, k, np.concatenate([lin0, lin0 @ rot]),
                           np.concatenate([ang0, ang0 @ rot]))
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
    db = build_from_arrays(pos, w, ranges, k, lin, ang)
    n = pos.shape[0]
    clip = np.repeat(np.arange(3), ranges[:, 1] - ranges[:, 0])
    frames = np.arange(n)
    row_ok = frames + k - 1 < ranges[clip, 1]
    col_ok = frames - k + 1 >= ranges[clip, 0]
    expected = row_ok[:, None] & col_ok[None, :]
    for f in FIELDS:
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
    db = build_from_arrays(pos, w, ranges, k, lin, ang, caps=caps)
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
        for f in FIELDS:
            assert np.array_equal(getattr(table, f), db.dense[f][table.a, table.b].astype(np.float64))
        assert np.all((clip[table.a] != clip[table.b]) | (np.abs(table.a - table.b) >= k))


@pytest.mark.parametrize("block", [7, 16, 33])
def test_blocked_candidates_equal_dense_candidates(block):
    """Candidates-only builds with small blocks (minima on block edges) give exactly the dense build's table."""
    pos, w, ranges, lin, ang = random_walk([45, 38, 52], n_points=6, seed=9)
    k = 4
    dense = build_from_arrays(pos, w, ranges, k, lin, ang)
    blocked = build_from_arrays(pos, w, ranges, k, lin, ang, block=block, dense=False)
    assert blocked.dense is None
    for kind in CANDIDATE_KINDS:
        a, b = dense.candidates[kind], blocked.candidates[kind]
        assert len(a) > 0
        for name, col in a.arrays().items():
            assert np.array_equal(col, b.arrays()[name]), (kind, name)


def test_compute_block_is_a_window_of_the_whole():
    pos, w, ranges, lin, ang = random_walk([60, 50], n_points=5, seed=10)
    inp = prepare_kernel(pos, w, ranges, 7, lin, ang)
    whole = compute_block(inp, (0, 110), (0, 110))
    part = compute_block(inp, (13, 71), (40, 109))
    for f in FIELDS:
        np.testing.assert_allclose(part[f], whole[f][13:71, 40:109], rtol=1e-5, atol=1e-6)


def test_memory_plan_and_candidates_only_mode():
    assert plan_blocks(3343, 40, 2e9)[0] is True
    dense, b = plan_blocks(50_000, 10, 2e9)
    assert dense is False and b >= 256
    pos, w, ranges, lin, ang = random_walk([120, 80], n_points=5, seed=11)
    db = build_from_arrays(pos, w, ranges, 6, lin, ang, max_memory_bytes=1e5)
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
    from mgcore import distance as md

    pos, w, ranges, lin, ang = random_walk([300, 260], n_points=5, seed=12)
    k = 4
    full = build_from_arrays(pos, w, ranges, k, lin, ang, block=128, dense=False)
    n_mom = len(full.candidates["momentum"])
    assert n_mom > 1500
    inp = prepare_kernel(pos, w, ranges, k, lin, ang)
    budget = md.block_bytes(128, 128, k) + md._inputs_bytes(inp) + md.CANDIDATE_BYTES * 2 * 1000
    cut = build_from_arrays(pos, w, ranges, k, lin, ang, block=128, dense=False, max_memory_bytes=budget)
    b = plan_blocks(pos.shape[0], k, budget, 128)[1]
    limit = (budget - md.block_bytes(b, b, k) - md._inputs_bytes(inp)) / md.CANDIDATE_BYTES / 2
    assert "m" in cut.caps and len(cut.candidates["momentum"]) <= limit < n_mom
    m_full = momentum_distance(full.candidates["momentum"].lin, full.candidates["momentum"].ang)
    keep = m_full <= cut.caps["m"]
    for name, col in full.candidates["momentum"].arrays().items():
        assert np.array_equal(col[keep], cut.candidates["momentum"].arrays()[name]), name
