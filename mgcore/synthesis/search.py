"""Exact nearest-frame search over motion-matching features: bounding boxes over frame blocks, and brute force.

The problem (both functions solve exactly this): over the allowed frames — `candidate[i]`, and outside the excluded
window `[excl_lo, excl_hi)` (the frames around the one playing), plus the playing frame `cur` itself when it is a
candidate — the frame i with the smallest squared Euclidean distance `Σ_k (F[i, k] − q[k])²`, ties to the smaller
index; (−1, inf) when nothing is allowed. Sums run over k in order in float32, so both compute the same cost for a
frame to the last bit.

`search` (after orangeduck's Motion-Matching bounding boxes): the axis-aligned bounds of every block of BOX = 8
consecutive frames give each block a lower bound `Σ_k dist(q_k, [lo_k, hi_k])²`, all computed first (SIMD over
blocks); the block with the lowest bound is visited first, then every block in order whose bound does not exceed the
best cost so far. A visited block's 8 costs are summed together (SIMD over frames, the block stored transposed),
stopping once all of them exceed the best. Rounding is monotone, so a bound (or a partial sum) computed in the same
order of k never exceeds the frame's cost: the pruning is exact, and `search` equals `brute_force`
(tests/synthesis/test_search.py, hypothesis). It starts from the playing frame's cost; the feature columns put the
trajectory (what a query changes) first, so partial sums outgrow the best sooner.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

BOX = 8  # frames per block: bounds over 8 consecutive frames are tight (bench/matching.py visits ~5 % of blocks)


@dataclass(frozen=True, eq=False)
class SearchIndex:
    """Features `[F, D]` float32 (C order), `candidate [F]` uint8, the block bounds `lo/hi [D, ⌈F/8⌉]` (transposed:
    all blocks' bounds are computed dimension by dimension, in SIMD), and `blocks [⌈F/8⌉, D, 8]`: each block's features
    transposed (frames last, padded with the last frame), so that its 8 costs are summed in SIMD too."""

    features: np.ndarray
    candidate: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    blocks: np.ndarray


def build_index(features: np.ndarray, candidate: np.ndarray) -> SearchIndex:
    """The SearchIndex of feature rows `[F, D]` and the candidate mask `[F]` (vectorised; ~10 ms at 100k frames)."""
    f = np.ascontiguousarray(features, dtype=np.float32)
    if f.ndim != 2 or f.shape[0] == 0:
        raise ValueError(f"features must be [F, D] with F > 0, got shape {f.shape}")
    cand = np.ascontiguousarray(candidate, dtype=np.uint8)
    if cand.shape != (f.shape[0],):
        raise ValueError(f"candidate must be [{f.shape[0]}], got shape {cand.shape}")
    n, d = f.shape
    n_b = -(-n // BOX)
    padded = np.concatenate([f, np.repeat(f[-1:], n_b * BOX - n, axis=0)]).reshape(n_b, BOX, d)
    lo = np.ascontiguousarray(padded.min(axis=1).T)
    hi = np.ascontiguousarray(padded.max(axis=1).T)
    blocks = np.ascontiguousarray(padded.transpose(0, 2, 1))
    return SearchIndex(f, cand, lo, hi, blocks)


@nb.njit(cache=True, nogil=True)
def _frame_cost(row, q):  # pragma: no cover - numba
    s = np.float32(0.0)
    for k in range(q.shape[0]):
        t = row[k] - q[k]
        s += t * t
    return s


@nb.njit(cache=True, nogil=True)
def _visit(blk, acc, q, best):  # pragma: no cover - numba
    """The block's 8 costs into acc, dimension by dimension; False once all of them exceed `best` (stopped early)."""
    acc[:] = 0.0
    for k in range(q.shape[0]):
        qk = q[k]
        row = blk[k]
        for t in range(BOX):
            v = row[t] - qk
            acc[t] += v * v
        if k & 3 == 3 and acc.min() > best:
            return False
    return True


@nb.njit(cache=True, nogil=True)
def _take(acc, i0, n, cand, cur, excl_lo, excl_hi, best, best_i):  # pragma: no cover - numba
    for t in range(BOX):
        j = i0 + t
        if j >= n or cand[j] == 0 or (excl_lo <= j < excl_hi and j != cur):
            continue
        c = acc[t]
        if c < best or (c == best and j < best_i):
            best = c
            best_i = j
    return best, best_i


@nb.njit(cache=True, nogil=True)
def _search(blocks, cand, lo, hi, q, cur, excl_lo, excl_hi, row_cur):  # pragma: no cover - numba
    n = cand.shape[0]
    d, n_b = lo.shape
    best_i = -1
    best = np.float32(np.inf)
    if 0 <= cur < n and cand[cur]:
        best = _frame_cost(row_cur, q)
        best_i = cur
    # every block's lower bound Σ_k dist(q_k, [lo_k, hi_k])², dimension by dimension over all blocks
    lb = np.zeros(n_b, np.float32)
    for k in range(d):
        qk = q[k]
        lk, hk = lo[k], hi[k]
        for b in range(n_b):
            v = max(lk[b] - qk, qk - hk[b], np.float32(0.0))
            lb[b] += v * v
    acc = np.empty(BOX, np.float32)
    first = int(np.argmin(lb))  # the most promising block first: a low best prunes the rest
    if _visit(blocks[first], acc, q, best):
        best, best_i = _take(acc, first * BOX, n, cand, cur, excl_lo, excl_hi, best, best_i)
    for b in range(n_b):
        if lb[b] > best or b == first:
            continue
        if _visit(blocks[b], acc, q, best):
            best, best_i = _take(acc, b * BOX, n, cand, cur, excl_lo, excl_hi, best, best_i)
    return best_i, best


@nb.njit(cache=True, nogil=True)
def _brute(f, cand, q, cur, excl_lo, excl_hi):  # pragma: no cover - numba
    best_i = -1
    best = np.float32(np.inf)
    for j in range(f.shape[0]):
        if cand[j] == 0 or (excl_lo <= j < excl_hi and j != cur):
            continue
        c = np.float32(0.0)
        for k in range(q.shape[0]):
            t = f[j, k] - q[k]
            c += t * t
        if c < best or (c == best and j < best_i):
            best = c
            best_i = j
    return best_i, best


def _query(index: SearchIndex, q) -> np.ndarray:
    q = np.ascontiguousarray(q, dtype=np.float32).reshape(-1)
    if q.shape[0] != index.features.shape[1]:
        raise ValueError(f"the query has {q.shape[0]} numbers, the features {index.features.shape[1]}")
    return q


def search(index: SearchIndex, query, cur: int = -1, excl_lo: int = 0, excl_hi: int = 0) -> tuple[int, float]:
    """The nearest allowed frame (module docstring) and its cost, with the block bounds."""
    q = _query(index, query)
    cur = int(cur)
    row = index.features[cur] if 0 <= cur < index.features.shape[0] else index.features[0]
    i, c = _search(index.blocks, index.candidate, index.lo, index.hi, q, cur, int(excl_lo), int(excl_hi), row)
    return int(i), float(c)


def brute_force(index: SearchIndex, query, cur: int = -1, excl_lo: int = 0, excl_hi: int = 0) -> tuple[int, float]:
    """The reference: every allowed frame's full cost, the same problem as `search`."""
    q = _query(index, query)
    i, c = _brute(index.features, index.candidate, q, int(cur), int(excl_lo), int(excl_hi))
    return int(i), float(c)


def warm_up() -> None:
    """Compile (or load from numba's cache) both searches once, so that no search a caller times pays for it."""
    idx = build_index(np.zeros((9, 2), np.float32), np.ones(9, bool))
    search(idx, np.zeros(2, np.float32), 0, 0, 1)
    brute_force(idx, np.zeros(2, np.float32), 0, 0, 1)
