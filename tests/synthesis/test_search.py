"""mgcore.synthesis.search: the block-bound search returns exactly the brute-force answer (hypothesis)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mgcore.synthesis.search import brute_force, build_index, search


@st.composite
def problems(draw):
    n = draw(st.integers(1, 400))
    d = draw(st.integers(1, 12))
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    kind = draw(st.sampled_from(["normal", "grid", "walk"]))
    if kind == "normal":
        f = rng.normal(size=(n, d))
    elif kind == "grid":  # few distinct values: many exact ties
        f = rng.integers(-2, 3, size=(n, d)).astype(float)
    else:  # smooth like motion: neighbours close, so the bounds prune
        f = np.cumsum(rng.normal(scale=0.1, size=(n, d)), axis=0)
    cand = rng.random(n) < draw(st.floats(0.0, 1.0))
    q = f[rng.integers(n)] + rng.normal(scale=draw(st.sampled_from([0.0, 0.01, 1.0])), size=d)
    cur = int(draw(st.integers(-1, n - 1)))
    lo = int(draw(st.integers(0, n)))
    hi = int(draw(st.integers(lo, n)))
    return f.astype(np.float32), cand, q.astype(np.float32), cur, lo, hi


@settings(max_examples=300, deadline=None)
@given(problems())
def test_search_equals_brute_force(problem):
    f, cand, q, cur, lo, hi = problem
    idx = build_index(f, cand)
    got = search(idx, q, cur, lo, hi)
    ref = brute_force(idx, q, cur, lo, hi)
    assert got == ref
    # and brute force solves the stated problem: argmin of the cost over the allowed frames, ties to the lower index
    allowed = cand.copy()
    allowed[lo:hi] = False
    if 0 <= cur < len(cand) and cand[cur]:
        allowed[cur] = True
    if not allowed.any():
        assert ref == (-1, float("inf"))
        return
    cost = ((f.astype(np.float64) - q) ** 2).sum(axis=1)
    cost[~allowed] = np.inf
    best = cost.min()
    assert ref[1] == pytest.approx(best, rel=1e-5, abs=1e-6)
    near = np.flatnonzero(cost <= best * (1 + 1e-5) + 1e-6)
    assert ref[0] in near


def test_search_prunes_and_still_agrees_on_motion_like_data():
    """100k smooth frames: the answer is brute force's, for queries near and far from the data."""
    rng = np.random.default_rng(0)
    f = np.cumsum(rng.normal(scale=0.05, size=(100_000, 27)), axis=0).astype(np.float32)
    cand = np.ones(len(f), bool)
    idx = build_index(f, cand)
    for k in range(30):
        cur = int(rng.integers(len(f)))
        q = f[cur] + rng.normal(scale=[0.01, 0.3, 3.0][k % 3], size=27).astype(np.float32)
        assert search(idx, q, cur, cur - 8, cur + 9) == brute_force(idx, q, cur, cur - 8, cur + 9)


def test_bad_shapes_are_one_line_errors():
    with pytest.raises(ValueError, match="features must be"):
        build_index(np.zeros((0, 3)), np.zeros(0, bool))
    with pytest.raises(ValueError, match="candidate must be"):
        build_index(np.zeros((4, 3)), np.zeros(3, bool))
    idx = build_index(np.zeros((4, 3)), np.ones(4, bool))
    with pytest.raises(ValueError, match="the query has 2 numbers"):
        search(idx, np.zeros(2))
