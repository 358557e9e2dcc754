"""All-pairs Kovar point-cloud distance database with momentum distances (issue #3).

For every ordered pair (i, j) on a group's frame axis the A window is frames ``i..i+k-1`` and the B window is
``j-k+1..j``; both must lie inside their clips, otherwise the pair is invalid (NaN, never a candidate). B's window
is aligned to A's by a rotation θ about +y and a translation (x0, z0) (METHOD.md §1, closed form with atan2):
``x = x' cosθ + z' sinθ + x0``, ``z = −x' sinθ + z' cosθ + z0``. ``D`` is the weighted *mean* squared distance after
alignment (m²); ``lin = |p(A_i) − R_y(θ) p(B_j)|`` and ``ang = |L(A_i) − R_y(θ) L(B_j)|``.

How it is fast: every sum of the closed form is either a per-window sum of a per-frame quantity (1-D prefix sums) or
a sum along a diagonal of a frame×frame Gram matrix. Positions are split into per-frame weighted centroid + residual;
the residual Gram matrices come from BLAS, the centroid cross terms are rank-2 and are added on the fly in float64.
A numba kernel slides the k-long diagonal sums down each row (add the entering entry, drop the leaving one), so the
cost per pair does not depend on k, and fuses all elementwise steps (alignment, D, θ, x0, z0, momenta) per pair.
Pairs are processed in blocks so memory stays bounded; candidates (strict 8-neighbour local minima within each clip
pair) are found per block with a one-pair halo, so merging blocks is a plain concatenation (`merge_candidates`).

Public pieces, usable without loaders (e.g. from dask workers): `prepare_kernel` → `KernelInputs` (picklable arrays),
`compute_block`, `block_candidates`, `merge_candidates`, and the per-pair reference `pair_distance`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numba as nb
import numpy as np

FIELDS = ("D", "theta", "x0", "z0", "lin", "ang")
CANDIDATE_KINDS = ("pointcloud", "momentum")
# Candidate caps: generous, the tops of the viewer's sliders. A minimum above them can never become an edge.
DEFAULT_CAPS = {"D": 0.1, "lin": 150.0, "ang": 30.0}
# The combined momentum distance, each term in units of the report's smallest threshold step.
MOMENTUM_LIN_UNIT = 10.0
MOMENTUM_ANG_UNIT = 1.5
DEFAULT_BLOCK = 2048


def default_window(fps: float) -> int:
    """The frame count nearest 1/3 s at `fps` (40 at 120 fps, 10 at 30 fps), at least 1."""
    return max(1, int(math.floor(fps / 3.0 + 0.5)))


def momentum_distance(lin, ang):
    """The combined momentum distance m = lin/10 + ang/1.5 used for momentum candidates."""
    return lin / MOMENTUM_LIN_UNIT + ang / MOMENTUM_ANG_UNIT


@dataclass
class CandidateTable:
    """Flat arrays of equal length M: global frame indices `a` (i), `b` (j) and the pair's fields (float64)."""

    a: np.ndarray
    b: np.ndarray
    D: np.ndarray
    theta: np.ndarray
    x0: np.ndarray
    z0: np.ndarray
    lin: np.ndarray
    ang: np.ndarray

    def __len__(self) -> int:
        return int(self.a.shape[0])

    @classmethod
    def empty(cls) -> CandidateTable:
        return cls(np.zeros(0, np.int64), np.zeros(0, np.int64), *(np.zeros(0) for _ in FIELDS))

    def arrays(self) -> dict[str, np.ndarray]:
        return {"a": self.a, "b": self.b, **{f: getattr(self, f) for f in FIELDS}}


@dataclass
class GroupDatabase:
    """The distance database of one skeleton group.

    `dense` holds [N, N] float32 arrays for every field in FIELDS (NaN where the pair is invalid), or is None when
    they did not fit the memory budget. `candidates` is always there: "pointcloud" (local minima of D) and "momentum"
    (local minima of lin/10 + ang/1.5), trivial self-transitions (same clip, |i − j| < window) excluded.
    """

    window: int
    n_frames: int
    clip_ranges: np.ndarray
    dense: dict[str, np.ndarray] | None
    candidates: dict[str, CandidateTable]
    weights: str = "uniform"
    caps: dict[str, float] = field(default_factory=lambda: dict(DEFAULT_CAPS))
    seconds: float = 0.0
    group_id: int = 0

    @property
    def mode(self) -> str:
        return "dense" if self.dense is not None else "candidates"

    @property
    def n_pairs(self) -> int:
        return self.n_frames * self.n_frames


# ----------------------------------------------------------------------------------------------------------------
# Kernel inputs


@dataclass
class KernelInputs:
    """Everything the block kernel needs, as plain arrays (picklable for distributed builders).

    Coordinates are split as p = c + r with c the per-frame weighted centroid (weights normalised to sum 1), whose
    xz is shifted by (mx, mz), the mean centroid, to keep float64 sums small. Row-side arrays ("a_") are padded with
    k−1 zero frames at the end, column-side ("b_") with k−1 at the start, so pair (i, j) reads rows i..i+k−1 and
    padded columns j..j+k−1 without index checks; padding only ever meets invalid pairs.
    """

    window: int
    n_frames: int
    clip_ranges: np.ndarray  # [C, 2] int64
    clip_index: np.ndarray  # [F] int64
    row_valid: np.ndarray  # [F] bool: the A window i..i+k−1 is inside i's clip
    col_valid: np.ndarray  # [F] bool: the B window j−k+1..j is inside j's clip
    a_xz: np.ndarray  # [F+k−1, 2P] sqrt(w)·(rx, rz), Gram dtype
    a_y: np.ndarray  # [F+k−1, P] sqrt(w)·ry
    b_xz: np.ndarray  # [F+k−1, 2P]
    b_zx: np.ndarray  # [F+k−1, 2P] sqrt(w)·(rz, −rx): the sine Gram
    b_y: np.ndarray  # [F+k−1, P]
    a_c: np.ndarray  # [F+k−1, 3] float64 shifted centroid
    b_c: np.ndarray  # [F+k−1, 3]
    a_sx: np.ndarray  # [F] Σ_t cx over the A window starting at i
    a_sz: np.ndarray
    a_self: np.ndarray  # [F] Σ_t Σ_p w |p|² (shifted) over the A window
    b_sx: np.ndarray  # [F] over the B window ending at j
    b_sz: np.ndarray
    b_self: np.ndarray
    linear: np.ndarray  # [F, 3] float64 kg·m/s
    angular: np.ndarray  # [F, 3] float64 kg·m²/s
    mx: float
    mz: float


def prepare_kernel(positions_m, weights, clip_ranges, window: int, linear, angular,
                   gram_dtype=np.float32) -> KernelInputs:
    """Per-frame sums and padded residual matrices for the point cloud `positions_m` [F, P, 3] (metres).

    `weights` [P] (any positive scale; normalised here), `clip_ranges` [C, 2] (start, stop exclusive) covering
    0..F, `linear`/`angular` momentum [F, 3]. `gram_dtype` is the BLAS precision of the residual Gram matrices
    (float32 by default: residuals are body-sized, so float32 products keep D to ~1e-6 relative).
    """
    pos = np.asarray(positions_m, dtype=np.float64)
    if pos.ndim != 3 or pos.shape[2] != 3:
        raise ValueError(f"positions_m must be [F, P, 3], got {pos.shape}")
    n, p = pos.shape[0], pos.shape[1]
    w = np.asarray(weights, dtype=np.float64).reshape(-1)
    if w.shape[0] != p or not np.all(w >= 0) or not w.sum() > 0:
        raise ValueError(f"weights must be [{p}] non-negative with a positive sum")
    w = w / w.sum()
    k = int(window)
    if k < 1:
        raise ValueError(f"window must be >= 1, got {window}")
    ranges = np.asarray(clip_ranges, dtype=np.int64).reshape(-1, 2)
    clip_index = np.zeros(n, np.int64)
    for c, (s, e) in enumerate(ranges):  # loop over clips, not frames
        clip_index[s:e] = c
    if ranges.shape[0] == 0 or ranges[0, 0] != 0 or ranges[-1, 1] != n or np.any(ranges[1:, 0] != ranges[:-1, 1]):
        raise ValueError("clip_ranges must tile the frame axis 0..F in order")
    frames = np.arange(n)
    row_valid = frames + k - 1 < ranges[clip_index, 1]
    col_valid = frames - k + 1 >= ranges[clip_index, 0]

    cen = np.einsum("fpd,p->fd", pos, w)  # [F, 3] weighted centroid
    res = pos - cen[:, None, :]
    mx, mz = (float(cen[:, 0].mean()), float(cen[:, 2].mean())) if n else (0.0, 0.0)
    cen = cen - np.array([mx, 0.0, mz])
    self_f = np.einsum("fpd,p->f", res * res, w) + np.einsum("fd,fd->f", cen, cen)  # Σ_p w |p|², shifted

    sw = np.sqrt(w)
    rx, ry, rz = (res[:, :, d] * sw for d in range(3))
    pad = k - 1

    def pad_end(x):
        return np.concatenate([x, np.zeros((pad,) + x.shape[1:], x.dtype)])

    def pad_start(x):
        return np.concatenate([np.zeros((pad,) + x.shape[1:], x.dtype), x])

    g = np.dtype(gram_dtype)
    xz = np.concatenate([rx, rz], axis=1)
    zx = np.concatenate([rz, -rx], axis=1)

    def window_sum_a(v):  # Σ_t v[i+t], t=0..k−1 (zero beyond F)
        cs = np.concatenate([[0.0], np.cumsum(pad_end(v))])
        return cs[k:k + n] - cs[:n]

    def window_sum_b(v):  # Σ_t v[j−k+1+t] (zero before 0)
        cs = np.concatenate([[0.0], np.cumsum(pad_start(v))])
        return cs[k:k + n] - cs[:n]

    return KernelInputs(
        window=k, n_frames=n, clip_ranges=ranges, clip_index=clip_index, row_valid=row_valid, col_valid=col_valid,
        a_xz=np.ascontiguousarray(pad_end(xz), g), a_y=np.ascontiguousarray(pad_end(ry), g),
        b_xz=np.ascontiguousarray(pad_start(xz), g), b_zx=np.ascontiguousarray(pad_start(zx), g),
        b_y=np.ascontiguousarray(pad_start(ry), g),
        a_c=np.ascontiguousarray(pad_end(cen)), b_c=np.ascontiguousarray(pad_start(cen)),
        a_sx=window_sum_a(cen[:, 0]), a_sz=window_sum_a(cen[:, 2]), a_self=window_sum_a(self_f),
        b_sx=window_sum_b(cen[:, 0]), b_sz=window_sum_b(cen[:, 2]), b_self=window_sum_b(self_f),
        linear=np.ascontiguousarray(linear, np.float64).reshape(n, 3),
        angular=np.ascontiguousarray(angular, np.float64).reshape(n, 3),
        mx=mx, mz=mz,
    )


# ----------------------------------------------------------------------------------------------------------------
# Numba kernels


@nb.njit(parallel=True, fastmath=False, cache=True)
def _block_kernel(gxz, gs, gy, a_c, b_c, a_sx, a_sz, a_self, b_sx, b_sz, b_self, row_ok, col_ok,
                  pa, la, pb, lb, k, mx, mz, chunk, out_d, out_t, out_x, out_z, out_l, out_a):  # pragma: no cover
    """Fields for an R×C block. g* are [R+k−1, C+k−1] residual Grams, a_c [R+k−1, 3], b_c [C+k−1, 3], the
    window sums and validity [R] / [C], momenta pa/la [R, 3], pb/lb [C, 3]. Outputs [R, C] (float32, any layout)."""
    n_rows, n_cols = out_d.shape
    n_chunks = (n_rows + chunk - 1) // chunk
    inv_k = 1.0 / k
    for ch in nb.prange(n_chunks):
        r0 = ch * chunk
        r1 = min(r0 + chunk, n_rows)
        s1 = np.empty(n_cols)  # Σ_t (xz dot) along the diagonal
        s2 = np.empty(n_cols)  # Σ_t (x_a z_b − x_b z_a)
        s3 = np.empty(n_cols)  # Σ_t y_a y_b
        for r in range(r0, r1):
            if r == r0:
                for c in range(n_cols):
                    t1 = 0.0
                    t2 = 0.0
                    t3 = 0.0
                    for t in range(k):
                        ra = r + t
                        cb = c + t
                        t1 += gxz[ra, cb] + a_c[ra, 0] * b_c[cb, 0] + a_c[ra, 2] * b_c[cb, 2]
                        t2 += gs[ra, cb] + a_c[ra, 0] * b_c[cb, 2] - b_c[cb, 0] * a_c[ra, 2]
                        t3 += gy[ra, cb] + a_c[ra, 1] * b_c[cb, 1]
                    s1[c] = t1
                    s2[c] = t2
                    s3[c] = t3
            else:
                # Slide each diagonal by one: (r, c) follows (r−1, c−1). Go right to left to update in place.
                ri = r + k - 1
                ro = r - 1
                for c in range(n_cols - 1, 0, -1):
                    ci = c + k - 1
                    co = c - 1
                    s1[c] = (s1[c - 1] + (gxz[ri, ci] + a_c[ri, 0] * b_c[ci, 0] + a_c[ri, 2] * b_c[ci, 2])
                             - (gxz[ro, co] + a_c[ro, 0] * b_c[co, 0] + a_c[ro, 2] * b_c[co, 2]))
                    s2[c] = (s2[c - 1] + (gs[ri, ci] + a_c[ri, 0] * b_c[ci, 2] - b_c[ci, 0] * a_c[ri, 2])
                             - (gs[ro, co] + a_c[ro, 0] * b_c[co, 2] - b_c[co, 0] * a_c[ro, 2]))
                    s3[c] = (s3[c - 1] + (gy[ri, ci] + a_c[ri, 1] * b_c[ci, 1])
                             - (gy[ro, co] + a_c[ro, 1] * b_c[co, 1]))
                t1 = 0.0
                t2 = 0.0
                t3 = 0.0
                for t in range(k):
                    ra = r + t
                    t1 += gxz[ra, t] + a_c[ra, 0] * b_c[t, 0] + a_c[ra, 2] * b_c[t, 2]
                    t2 += gs[ra, t] + a_c[ra, 0] * b_c[t, 2] - b_c[t, 0] * a_c[ra, 2]
                    t3 += gy[ra, t] + a_c[ra, 1] * b_c[t, 1]
                s1[0] = t1
                s2[0] = t2
                s3[0] = t3
            ax = a_sx[r]
            az = a_sz[r]
            qa = a_self[r] - (ax * ax + az * az) * inv_k
            rv = row_ok[r]
            for c in range(n_cols):
                if not (rv and col_ok[c]):
                    out_d[r, c] = np.nan
                    out_t[r, c] = np.nan
                    out_x[r, c] = np.nan
                    out_z[r, c] = np.nan
                    out_l[r, c] = np.nan
                    out_a[r, c] = np.nan
                    continue
                bx = b_sx[c]
                bz = b_sz[c]
                sc = s1[c] - (ax * bx + az * bz) * inv_k
                ss = s2[c] - (ax * bz - bx * az) * inv_k
                rr = math.sqrt(sc * sc + ss * ss)
                tot = qa + b_self[c] - (bx * bx + bz * bz) * inv_k - 2.0 * s3[c] - 2.0 * rr
                if rr > 0.0:
                    cs = sc / rr
                    sn = ss / rr
                else:
                    cs = 1.0
                    sn = 0.0
                x0 = (ax - bx * cs - bz * sn) * inv_k + mx - (cs * mx + sn * mz)
                z0 = (az + bx * sn - bz * cs) * inv_k + mz - (cs * mz - sn * mx)
                out_d[r, c] = max(tot, 0.0) * inv_k
                out_t[r, c] = math.atan2(ss, sc)
                out_x[r, c] = x0
                out_z[r, c] = z0
                dx = pa[r, 0] - (cs * pb[c, 0] + sn * pb[c, 2])
                dy = pa[r, 1] - pb[c, 1]
                dz = pa[r, 2] - (cs * pb[c, 2] - sn * pb[c, 0])
                out_l[r, c] = math.sqrt(dx * dx + dy * dy + dz * dz)
                dx = la[r, 0] - (cs * lb[c, 0] + sn * lb[c, 2])
                dy = la[r, 1] - lb[c, 1]
                dz = la[r, 2] - (cs * lb[c, 2] - sn * lb[c, 0])
                out_a[r, c] = math.sqrt(dx * dx + dy * dy + dz * dz)


@nb.njit(parallel=True, fastmath=False, cache=True)
def _minima_mask(v, cap, x1, cap1, x2, cap2, row_clip, col_clip, row_frame, col_frame, k,
                 r_lo, r_hi, c_lo, c_hi):  # pragma: no cover
    """Strict 8-neighbour local minima of v over cells [r_lo, r_hi) × [c_lo, c_hi) of a block.

    Neighbours are compared only when they are valid (not NaN) and in the same clip pair (same row clip and same
    column clip): minima on the valid-region edge compare with their valid neighbours only. A minimum must also
    satisfy v ≤ cap, x1 ≤ cap1, x2 ≤ cap2, and not be a trivial self-transition (same clip, |i − j| < k).
    """
    n_rows, n_cols = v.shape
    mask = np.zeros((r_hi - r_lo, c_hi - c_lo), np.bool_)
    for r in nb.prange(r_lo, r_hi):
        rc = row_clip[r]
        for c in range(c_lo, c_hi):
            val = v[r, c]
            if not (val <= cap and x1[r, c] <= cap1 and x2[r, c] <= cap2):  # also rejects NaN
                continue
            cc = col_clip[c]
            if rc == cc and abs(row_frame[r] - col_frame[c]) < k:
                continue
            ok = True
            for dr in range(-1, 2):
                rn = r + dr
                if rn < 0 or rn >= n_rows or row_clip[rn] != rc:
                    continue
                for dc in range(-1, 2):
                    cn = c + dc
                    if (dr == 0 and dc == 0) or cn < 0 or cn >= n_cols or col_clip[cn] != cc:
                        continue
                    nv = v[rn, cn]
                    if nv == nv and not val < nv:  # a valid neighbour that is not larger
                        ok = False
                        break
                if not ok:
                    break
            mask[r - r_lo, c - c_lo] = ok
    return mask


# ----------------------------------------------------------------------------------------------------------------
# Blocks


def _chunk_rows(n_rows: int, k: int) -> int:
    threads = max(1, nb.get_num_threads())
    # Each chunk starts with a direct k-long sum per column; chunks of >= 8k rows keep that under 1/8 of the work.
    return max(8 * k, 64, -(-n_rows // (4 * threads)))


def compute_block(inp: KernelInputs, rows: tuple[int, int], cols: tuple[int, int],
                  out: dict[str, np.ndarray] | None = None) -> dict[str, np.ndarray]:
    """All fields for pairs rows[0] ≤ i < rows[1], cols[0] ≤ j < cols[1] (global frame indices).

    Returns (or fills `out`, e.g. views of dense matrices) float32 arrays [R, C] keyed by FIELDS, NaN where invalid.
    """
    i0, i1 = int(rows[0]), int(rows[1])
    j0, j1 = int(cols[0]), int(cols[1])
    if not (0 <= i0 <= i1 <= inp.n_frames and 0 <= j0 <= j1 <= inp.n_frames):
        raise ValueError(f"block rows {rows} cols {cols} outside 0..{inp.n_frames}")
    shape = (i1 - i0, j1 - j0)
    if out is None:
        out = {f: np.empty(shape, np.float32) for f in FIELDS}
    if shape[0] == 0 or shape[1] == 0:
        return out
    k = inp.window
    ar = slice(i0, i1 + k - 1)
    bc = slice(j0, j1 + k - 1)
    gxz = inp.a_xz[ar] @ inp.b_xz[bc].T
    gs = inp.a_xz[ar] @ inp.b_zx[bc].T
    gy = inp.a_y[ar] @ inp.b_y[bc].T
    _block_kernel(gxz, gs, gy, inp.a_c[ar], inp.b_c[bc],
                  inp.a_sx[i0:i1], inp.a_sz[i0:i1], inp.a_self[i0:i1],
                  inp.b_sx[j0:j1], inp.b_sz[j0:j1], inp.b_self[j0:j1],
                  inp.row_valid[i0:i1], inp.col_valid[j0:j1],
                  inp.linear[i0:i1], inp.angular[i0:i1], inp.linear[j0:j1], inp.angular[j0:j1],
                  k, inp.mx, inp.mz, _chunk_rows(shape[0], k),
                  out["D"], out["theta"], out["x0"], out["z0"], out["lin"], out["ang"])
    return out


def _extract(fields: dict[str, np.ndarray], inp: KernelInputs, rows: tuple[int, int], cols: tuple[int, int],
             inner_rows: tuple[int, int], inner_cols: tuple[int, int], caps: dict[str, float]):
    """Candidates whose pair lies in inner_rows × inner_cols, from `fields` covering rows × cols (global ranges)."""
    i0, j0 = rows[0], cols[0]
    rf = np.arange(rows[0], rows[1], dtype=np.int64)
    cf = np.arange(cols[0], cols[1], dtype=np.int64)
    rclip = inp.clip_index[rows[0]:rows[1]]
    cclip = inp.clip_index[cols[0]:cols[1]]
    lo_r, hi_r = inner_rows[0] - i0, inner_rows[1] - i0
    lo_c, hi_c = inner_cols[0] - j0, inner_cols[1] - j0
    d, lin, ang = fields["D"], fields["lin"], fields["ang"]
    inf = np.inf
    masks = {
        "pointcloud": _minima_mask(d, caps["D"], d, inf, d, inf, rclip, cclip, rf, cf, inp.window,
                                   lo_r, hi_r, lo_c, hi_c),
        "momentum": _minima_mask(momentum_distance(lin, ang), inf, lin, caps["lin"], ang, caps["ang"],
                                 rclip, cclip, rf, cf, inp.window, lo_r, hi_r, lo_c, hi_c),
    }
    tables = {}
    for kind, mask in masks.items():
        rr, cc = np.nonzero(mask)
        rr += lo_r
        cc += lo_c
        tables[kind] = CandidateTable(rr.astype(np.int64) + i0, cc.astype(np.int64) + j0,
                                      *(fields[f][rr, cc].astype(np.float64) for f in FIELDS))
    return tables


def block_candidates(inp: KernelInputs, rows: tuple[int, int], cols: tuple[int, int],
                     caps: dict[str, float] | None = None,
                     keep_fields: bool = False):
    """Candidates owned by the block rows × cols: computes the block with a one-pair halo (clamped to the matrix),
    so every minimum test sees all 8 neighbours. Each pair is owned by exactly one block, so blocks that tile the
    matrix merge by concatenation (`merge_candidates`). Returns (tables, fields of the inner block or None)."""
    caps = {**DEFAULT_CAPS, **(caps or {})}
    n = inp.n_frames
    hr = (max(rows[0] - 1, 0), min(rows[1] + 1, n))
    hc = (max(cols[0] - 1, 0), min(cols[1] + 1, n))
    fields = compute_block(inp, hr, hc)
    tables = _extract(fields, inp, hr, hc, rows, cols, caps)
    inner = None
    if keep_fields:
        sl = (slice(rows[0] - hr[0], rows[1] - hr[0]), slice(cols[0] - hc[0], cols[1] - hc[0]))
        inner = {f: a[sl] for f, a in fields.items()}
    return tables, inner


def merge_candidates(parts: list[dict[str, CandidateTable]]) -> dict[str, CandidateTable]:
    """Concatenate per-block candidate tables (blocks must tile the matrix without overlap), sorted by (a, b)."""
    merged = {}
    for kind in CANDIDATE_KINDS:
        tabs = [p[kind] for p in parts if kind in p and len(p[kind])]
        if not tabs:
            merged[kind] = CandidateTable.empty()
            continue
        cols = {name: np.concatenate([t.arrays()[name] for t in tabs]) for name in ("a", "b", *FIELDS)}
        order = np.lexsort((cols["b"], cols["a"]))
        merged[kind] = CandidateTable(**{name: v[order] for name, v in cols.items()})
    return merged


def _block_bytes(rows: int, cols: int, k: int, gram_itemsize: int) -> int:
    fields = (rows + 2) * (cols + 2) * (4 * len(FIELDS) + 4 + 2)  # fields, the momentum sum, two masks
    grams = 3 * (rows + k + 1) * (cols + k + 1) * gram_itemsize
    return fields + grams


def dense_bytes(n_frames: int) -> int:
    return 4 * len(FIELDS) * n_frames * n_frames


def plan_blocks(n_frames: int, window: int, max_memory_bytes: float, gram_itemsize: int = 4,
                block: int = DEFAULT_BLOCK) -> tuple[bool, int]:
    """(dense?, block size): dense when the dense matrices plus one block's working set fit the budget."""
    b = max(16, min(block, n_frames))
    while b > 64 and _block_bytes(b, b, window, gram_itemsize) > 0.5 * max_memory_bytes:
        b //= 2
    dense = dense_bytes(n_frames) + _block_bytes(b, b, window, gram_itemsize) <= max_memory_bytes
    return dense, b


# ----------------------------------------------------------------------------------------------------------------
# Whole database


def point_cloud_weights(group, weights: str = "uniform", body=None) -> np.ndarray:
    """[P] weights of the point-cloud joints (ROOT/JOINT, not End Sites): uniform, or body segment masses."""
    n_points = int(np.count_nonzero(group.joint_mask))
    if weights == "uniform":
        return np.ones(n_points)
    if weights == "mass":
        from mgcore.body import build_body, joint_weights

        if body is None:
            body = build_body(group.skeleton)
        w = np.asarray(joint_weights(body, group.skeleton), dtype=np.float64)
        if w.shape[0] == group.joint_mask.shape[0]:
            w = w[group.joint_mask]
        if w.shape[0] != n_points or not w.sum() > 0:
            raise ValueError(f"joint_weights gave {w.shape[0]} weights for {n_points} point-cloud joints")
        return w
    raise ValueError(f"weights must be 'uniform' or 'mass', got {weights!r}")


def build_from_arrays(positions_m, weights, clip_ranges, window: int, linear, angular, *,
                      max_memory_bytes: float = 2e9, caps: dict[str, float] | None = None,
                      progress: Callable[[int, int], None] | None = None, gram_dtype=np.float32,
                      block: int = DEFAULT_BLOCK, force_dense: bool | None = None) -> GroupDatabase:
    """The database from raw arrays (see `prepare_kernel`). `progress(pairs_done, pairs_total)` after each block."""
    t0 = time.perf_counter()
    caps = {**DEFAULT_CAPS, **(caps or {})}
    inp = prepare_kernel(positions_m, weights, clip_ranges, window, linear, angular, gram_dtype=gram_dtype)
    n = inp.n_frames
    dense_ok, b = plan_blocks(n, inp.window, max_memory_bytes, np.dtype(gram_dtype).itemsize, block)
    if force_dense is not None:
        dense_ok = force_dense
    dense = {f: np.empty((n, n), np.float32) for f in FIELDS} if dense_ok else None
    starts = list(range(0, n, b))
    total = n * n
    done = 0
    parts = []
    for i0 in starts:  # loop over blocks (a handful), never over pairs
        i1 = min(i0 + b, n)
        for j0 in starts:
            j1 = min(j0 + b, n)
            if dense is not None:
                compute_block(inp, (i0, i1), (j0, j1), out={f: dense[f][i0:i1, j0:j1] for f in FIELDS})
            else:
                parts.append(block_candidates(inp, (i0, i1), (j0, j1), caps)[0])
            done += (i1 - i0) * (j1 - j0)
            if progress is not None:
                progress(done, total)
    if dense is not None:
        candidates = _extract(dense, inp, (0, n), (0, n), (0, n), (0, n), caps)
    else:
        candidates = merge_candidates(parts)
    return GroupDatabase(window=inp.window, n_frames=n, clip_ranges=inp.clip_ranges, dense=dense,
                         candidates=candidates, caps=caps, seconds=time.perf_counter() - t0)


def build_database(group, momentum, *, window: int | None = None, weights: str = "uniform", body=None,
                   max_memory_bytes: float = 2e9, progress: Callable[[int, int], None] | None = None,
                   caps: dict[str, float] | None = None, gram_dtype=np.float32) -> GroupDatabase:
    """The distance database of a `MotionGroup` with its `Momentum` (mgcore.body.compute_momentum).

    `window` defaults to the frame count nearest 1/3 s at the group's fps; `weights` is "uniform" or "mass"
    (segment masses via mgcore.body.joint_weights, `body` from build_body). Dense matrices are kept while they fit
    `max_memory_bytes`; candidates are always computed.
    """
    k = default_window(group.fps) if window is None else int(window)
    w = point_cloud_weights(group, weights, body)
    positions = group.world_pos_m[:, group.joint_mask]
    db = build_from_arrays(positions, w, group.clip_ranges, k, momentum.linear, momentum.angular,
                           max_memory_bytes=max_memory_bytes, caps=caps, progress=progress, gram_dtype=gram_dtype)
    db.weights = weights
    db.group_id = int(group.id)
    return db


# ----------------------------------------------------------------------------------------------------------------
# Per-pair reference


def pair_distance(positions_m, weights, clip_ranges, window: int, linear, angular, i: int, j: int) -> dict | None:
    """One pair, computed directly from its two windows (the reference the kernel is tested against, and what
    `mg distance` prints). Returns None when the pair is invalid (a window leaves its clip)."""
    pos = np.asarray(positions_m, dtype=np.float64)
    ranges = np.asarray(clip_ranges, dtype=np.int64).reshape(-1, 2)
    k = int(window)
    ca = int(np.searchsorted(ranges[:, 1], i, side="right"))
    cb = int(np.searchsorted(ranges[:, 1], j, side="right"))
    if not (0 <= i < pos.shape[0] and 0 <= j < pos.shape[0]):
        raise IndexError(f"frame out of range 0..{pos.shape[0] - 1}: {i}, {j}")
    if i + k - 1 >= ranges[ca, 1] or j - k + 1 < ranges[cb, 0]:
        return None
    a = pos[i:i + k].reshape(-1, 3)
    b = pos[j - k + 1:j + 1].reshape(-1, 3)
    w = np.tile(np.asarray(weights, dtype=np.float64), k)
    big_w = w.sum()
    xa, za, xb, zb = a[:, 0], a[:, 2], b[:, 0], b[:, 2]
    sxa, sza, sxb, szb = w @ xa, w @ za, w @ xb, w @ zb
    num = w @ (xa * zb - xb * za) - (sxa * szb - sxb * sza) / big_w
    den = w @ (xa * xb + za * zb) - (sxa * sxb + sza * szb) / big_w
    theta = math.atan2(num, den)
    c, s = math.cos(theta), math.sin(theta)
    x0 = (sxa - sxb * c - szb * s) / big_w
    z0 = (sza + sxb * s - szb * c) / big_w
    rot = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    moved = b @ rot.T + np.array([x0, 0.0, z0])
    d = float(w @ np.sum((a - moved) ** 2, axis=1) / big_w)
    lin = float(np.linalg.norm(np.asarray(linear)[i] - rot @ np.asarray(linear)[j]))
    ang = float(np.linalg.norm(np.asarray(angular)[i] - rot @ np.asarray(angular)[j]))
    return {"D": d, "theta": theta, "x0": x0, "z0": z0, "lin": lin, "ang": ang}
