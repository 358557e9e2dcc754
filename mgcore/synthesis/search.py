"""Exact nearest-frame search over motion-matching features: bounding boxes over frame blocks, and brute force.

The problem (both functions solve exactly this): over the allowed frames — `candidate[i]`, and outside the excluded
window `[excl_lo, excl_hi)` (the frames around the one playing), plus the playing frame `cur` itself when it is a
candidate — the frame i with the smallest squared Euclidean distance `Σ_k (F[i, k] − q[k])²`, ties to the smaller
index; (−1, inf) when nothing is allowed. Sums run over k in order in float32, so both compute the same cost for a
frame to the last bit.

`search` (orangeduck's Motion-Matching layout): axis-aligned bounds of every block of BOX_SMALL frames and of
BOX_LARGE frames; a block whose lower bound `Σ_k dist(q_k, [lo_k, hi_k])²` already exceeds the best cost is skipped,
and a frame's sum stops as soon as it exceeds it. Rounding is monotone, so a bound (or a partial sum) computed in the
same order never exceeds the frame's cost: the pruning is exact, and `search` equals `brute_force` (tests/synthesis/
test_search.py, hypothesis). Starting from the playing frame's cost, which is usually low, prunes most blocks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

BOX_SMALL = 16
BOX_LARGE = 64


@dataclass(frozen=True, eq=False)
class SearchIndex:
    """Features `[F, D]` float32 (C order), `candidate [F]` uint8, and the block bounds `small_lo/hi [⌈F/16⌉, D]`,
    `large_lo/hi [⌈F/64⌉, D]`."""

    features: np.ndarray
    candidate: np.ndarray
    small_lo: np.ndarray
    small_hi: np.ndarray
    large_lo: np.ndarray
    large_hi: np.ndarray


def _block_bounds(f: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray]:
    n, d = f.shape
    nb_ = -(-n // size)
    pad = nb_ * size - n
    lo = np.concatenate([f, np.repeat(f[-1:], pad, axis=0)]).reshape(nb_, size, d).min(axis=1)
    hi = np.concatenate([f, np.repeat(f[-1:], pad, axis=0)]).reshape(nb_, size, d).max(axis=1)
    return np.ascontiguousarray(lo), np.ascontiguousarray(hi)


def build_index(features: np.ndarray, candidate: np.ndarray) -> SearchIndex:
    """The SearchIndex of feature rows `[F, D]` and the candidate mask `[F]` (vectorised; ~10 ms at 100k frames)."""
    f = np.ascontiguousarray(features, dtype=np.float32)
    if f.ndim != 2 or f.shape[0] == 0:
        raise ValueError(f"features must be [F, D] with F > 0, got shape {f.shape}")
    cand = np.ascontiguousarray(candidate, dtype=np.uint8)
    if cand.shape != (f.shape[0],):
        raise ValueError(f"candidate must be [{f.shape[0]}], got shape {cand.shape}")
    slo, shi = _block_bounds(f, BOX_SMALL)
    llo, lhi = _block_bounds(f, BOX_LARGE)
    return SearchIndex(f, cand, slo, shi, llo, lhi)


@nb.njit(cache=True, nogil=True)
def _box_bound(lo, hi, q, best):  # pragma: no cover - numba
    s = np.float32(0.0)
    for k in range(q.shape[0]):
        v = q[k]
        if v < lo[k]:
            t = lo[k] - v
            s += t * t
        elif v > hi[k]:
            t = v - hi[k]
            s += t * t
        if s > best:
            break
    return s


@nb.njit(cache=True, nogil=True)
def _frame_cost(row, q, best):  # pragma: no cover - numba
    s = np.float32(0.0)
    for k in range(q.shape[0]):
        t = row[k] - q[k]
        s += t * t
        if s > best:
            break
    return s


@nb.njit(cache=True, nogil=True)
def _search(f, cand, slo, shi, llo, lhi, q, cur, excl_lo, excl_hi):  # pragma: no cover - numba
    n = f.shape[0]
    best_i = -1
    best = np.float32(np.inf)
    if 0 <= cur < n and cand[cur]:
        best = _frame_cost(f[cur], q, best)
        best_i = cur
    i = 0
    while i < n:
        b = i // BOX_LARGE
        if _box_bound(llo[b], lhi[b], q, best) > best:
            i = (b + 1) * BOX_LARGE
            continue
        s = i // BOX_SMALL
        end = min((s + 1) * BOX_SMALL, n)
        if _box_bound(slo[s], shi[s], q, best) > best:
            i = end
            continue
        for j in range(i, end):
            if cand[j] == 0 or (excl_lo <= j < excl_hi and j != cur):
                continue
            c = _frame_cost(f[j], q, best)
            if c < best or (c == best and j < best_i):
                best = c
                best_i = j
        i = end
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
    i, c = _search(index.features, index.candidate, index.small_lo, index.small_hi, index.large_lo, index.large_hi,
                   q, int(cur), int(excl_lo), int(excl_hi))
    return int(i), float(c)


def brute_force(index: SearchIndex, query, cur: int = -1, excl_lo: int = 0, excl_hi: int = 0) -> tuple[int, float]:
    """The reference: every allowed frame's full cost, the same problem as `search`."""
    q = _query(index, query)
    i, c = _brute(index.features, index.candidate, q, int(cur), int(excl_lo), int(excl_hi))
    return int(i), float(c)
