"""All-pairs Kovar point-cloud distance database with momentum distances (issue #3).

For every ordered pair (i, j) on a group's frame axis the A window is frames ``i..i+k-1`` and the B window is
``j-k+1..j``; both must lie inside their clips, otherwise the pair is invalid (NaN, never a candidate). B's window
is aligned to A's by a rotation θ about +y and a translation (x0, z0) (METHOD.md §1, closed form with atan2):
``x = x' cosθ + z' sinθ + x0``, ``z = −x' sinθ + z' cosθ + z0``. ``D`` is the weighted *mean* squared distance after
alignment (m²); ``lin = |p(A_i) − R_y(θ) p(B_j)|`` and ``ang = |L(A_i) − R_y(θ) L(B_j)|``.

How it is fast: every sum of the closed form is either a per-window sum of a per-frame quantity (1-D prefix sums) or
a sum along a diagonal of a frame×frame Gram matrix. Positions are split into per-frame weighted centroid + residual
(the centroid one extra column of the Gram factors), so three float64 BLAS products give all cross sums with small
magnitudes, and D, a difference of large sums, keeps its precision (float32 storage rounding is the largest error).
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
DENSE_GRAM_BYTES = 64e6  # the Gram workspace of a dense build (row blocks)


def default_window(fps: float) -> int:
    """The frame count nearest 1/3 s at `fps` (40 at 120 fps, 10 at 30 fps), at least 1."""
    return max(1, int(math.floor(fps / 3.0 + 0.5)))


def momentum_distance(lin, ang):
    """The combined momentum distance m = lin/10 + ang/1.5 used for momentum candidates (in the dtype of lin/ang:
    the candidate kernel evaluates it in float32 on the stored float32 fields)."""
    lin = np.asarray(lin)
    ang = np.asarray(ang)
    return lin / lin.dtype.type(MOMENTUM_LIN_UNIT) + ang / ang.dtype.type(MOMENTUM_ANG_UNIT)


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

    Each point is split as p = c + r, c the frame's weighted centroid (weights normalised to sum 1) and r the
    residual; c's xz is shifted by (mx, mz), the mean centroid, to keep float64 sums small. The Gram factors hold
    sqrt(w)·r for every point plus c as one extra column, so one float64 product gives Σ_p w a·b = Σ_p w r_a·r_b +
    c_a·c_b exactly (the cross terms vanish because Σ_p w r = 0). Row-side factors ("a_") are padded with k−1 zero
    frames at the end, column-side ("b_") with k−1 at the start, so pair (i, j) reads rows i..i+k−1 and padded
    columns j..j+k−1 without index checks; padding only ever meets invalid pairs.
    """

    window: int
    n_frames: int
    clip_ranges: np.ndarray  # [C, 2] int64
    clip_index: np.ndarray  # [F] int64
    row_valid: np.ndarray  # [F] bool: the A window i..i+k−1 is inside i's clip
    col_valid: np.ndarray  # [F] bool: the B window j−k+1..j is inside j's clip
    a_xz: np.ndarray  # [F+k−1, 2P+2] (sqrt(w) rx, sqrt(w) rz, cx, cz)
    a_y: np.ndarray  # [F+k−1, P+1] (sqrt(w) ry, cy)
    b_xz: np.ndarray  # [F+k−1, 2P+2]
    b_zx: np.ndarray  # [F+k−1, 2P+2] (sqrt(w) rz, −sqrt(w) rx, cz, −cx): a_xz·b_zxᵀ = Σ w (x_a z_b − z_a x_b)
    b_y: np.ndarray  # [F+k−1, P+1]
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


def prepare_kernel(positions_m, weights, clip_ranges, window: int, linear, angular) -> KernelInputs:
    """Per-frame sums and padded Gram factors for the point cloud `positions_m` [F, P, 3] (metres).

    `weights` [P] (any positive scale; normalised here), `clip_ranges` [C, 2] (start, stop exclusive) tiling
    0..F, `linear`/`angular` momentum [F, 3].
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
    if ranges.shape[0] == 0 or ranges[0, 0] != 0 or ranges[-1, 1] != n or np.any(ranges[1:, 0] != ranges[:-1, 1]):
        raise ValueError("clip_ranges must tile the frame axis 0..F in order")
    clip_index = np.repeat(np.arange(ranges.shape[0], dtype=np.int64), ranges[:, 1] - ranges[:, 0])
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
    cx, cy, cz = (cen[:, d:d + 1] for d in range(3))
    pad = k - 1

    def pad_end(x):
        return np.ascontiguousarray(np.concatenate([x, np.zeros((pad,) + x.shape[1:], x.dtype)]))

    def pad_start(x):
        return np.ascontiguousarray(np.concatenate([np.zeros((pad,) + x.shape[1:], x.dtype), x]))

    xz = np.concatenate([rx, rz, cx, cz], axis=1)
    zx = np.concatenate([rz, -rx, cz, -cx], axis=1)
    yy = np.concatenate([ry, cy], axis=1)

    def window_sum_a(v):  # Σ_t v[i+t], t=0..k−1 (zero beyond F)
        cs = np.concatenate([[0.0], np.cumsum(pad_end(v))])
        return cs[k:k + n] - cs[:n]

    def window_sum_b(v):  # Σ_t v[j−k+1+t] (zero before 0)
        cs = np.concatenate([[0.0], np.cumsum(pad_start(v))])
        return cs[k:k + n] - cs[:n]

    return KernelInputs(
        window=k, n_frames=n, clip_ranges=ranges, clip_index=clip_index, row_valid=row_valid, col_valid=col_valid,
        a_xz=pad_end(xz), a_y=pad_end(yy), b_xz=pad_start(xz), b_zx=pad_start(zx), b_y=pad_start(yy),
        a_sx=window_sum_a(cen[:, 0]), a_sz=window_sum_a(cen[:, 2]), a_self=window_sum_a(self_f),
        b_sx=window_sum_b(cen[:, 0]), b_sz=window_sum_b(cen[:, 2]), b_self=window_sum_b(self_f),
        linear=np.ascontiguousarray(linear, np.float64).reshape(n, 3),
        angular=np.ascontiguousarray(angular, np.float64).reshape(n, 3),
        mx=mx, mz=mz,
    )


# ----------------------------------------------------------------------------------------------------------------
# Numba kernels


_TAN_PI_8 = math.tan(math.pi / 8)
# atan(t) = t·P(t²) on |t| ≤ tan(π/8): least-squares fit, max error 1e-11 rad (float32 storage rounds at ~1e-7).
_ATAN_C = (0.9999999999913114, -0.33333332424662543, 0.19999902334124986, -0.14282002112413203,
           0.11044819454941372, -0.08477515516952616, 0.047472042814135564)


@nb.njit(inline="always", cache=True)
def _atan2(y, x):  # pragma: no cover
    """atan2 without a libm call (only selects), so the pair loop around it vectorises. Same branch as math.atan2."""
    ax = abs(x)
    ay = abs(y)
    hi = max(ax, ay)
    a = min(ax, ay) / hi if hi > 0.0 else 0.0  # in [0, 1]
    big = a > _TAN_PI_8
    t = (a - 1.0) / (a + 1.0) if big else a  # atan(a) = π/4 + atan((a − 1)/(a + 1))
    q = t * t
    c = _ATAN_C
    r = t * (c[0] + q * (c[1] + q * (c[2] + q * (c[3] + q * (c[4] + q * (c[5] + q * c[6]))))))
    r = r + 0.25 * math.pi if big else r
    r = 0.5 * math.pi - r if ay > ax else r
    r = math.pi - r if x < 0.0 else r
    return -r if y < 0.0 else r


@nb.njit(parallel=True, fastmath=False, cache=True)
def _block_kernel(gxz, gs, gy, a_sx, a_sz, a_self, b_sx, b_sz, b_self, row_ok, col_ok,
                  pa, la, pb, lb, k, mx, mz, chunk, out_d, out_t, out_x, out_z, out_l, out_a):  # pragma: no cover
    """Fields for an R×C block. g* are the [R+k−1, C+k−1] per-frame Grams (row frame × padded column frame), the
    window sums and validity are [R] / [C], momenta pa/la [R, 3], pb/lb [C, 3]. Outputs [R, C] float32.

    The inner loops over columns have no calls and only selects (atan2 included), so LLVM vectorises them."""
    n_rows, n_cols = out_d.shape
    n_chunks = (n_rows + chunk - 1) // chunk
    inv_k = 1.0 / k
    nan = np.float32(np.nan)
    pbx = np.ascontiguousarray(pb[:, 0])
    pby = np.ascontiguousarray(pb[:, 1])
    pbz = np.ascontiguousarray(pb[:, 2])
    lbx = np.ascontiguousarray(lb[:, 0])
    lby = np.ascontiguousarray(lb[:, 1])
    lbz = np.ascontiguousarray(lb[:, 2])
    qb = np.empty(n_cols)
    for c in range(n_cols):
        qb[c] = b_self[c] - (b_sx[c] * b_sx[c] + b_sz[c] * b_sz[c]) * inv_k
    for ch in nb.prange(n_chunks):
        r0 = ch * chunk
        r1 = min(r0 + chunk, n_rows)
        # Diagonal sums of the three Grams for the current row (cur) and the previous one (old).
        s1 = np.zeros(n_cols)
        s2 = np.zeros(n_cols)
        s3 = np.zeros(n_cols)
        o1 = np.empty(n_cols)
        o2 = np.empty(n_cols)
        o3 = np.empty(n_cols)
        for t in range(k):
            g1 = gxz[r0 + t]
            g2 = gs[r0 + t]
            g3 = gy[r0 + t]
            for c in range(n_cols):
                s1[c] += g1[c + t]
                s2[c] += g2[c + t]
                s3[c] += g3[c + t]
        for r in range(r0, r1):
            if r > r0:
                # Slide every diagonal by one: (r, c) follows (r−1, c−1); column 0 starts a new diagonal.
                s1, o1 = o1, s1
                s2, o2 = o2, s2
                s3, o3 = o3, s3
                gi1 = gxz[r + k - 1]
                gi2 = gs[r + k - 1]
                gi3 = gy[r + k - 1]
                go1 = gxz[r - 1]
                go2 = gs[r - 1]
                go3 = gy[r - 1]
                for c in range(1, n_cols):
                    s1[c] = o1[c - 1] + gi1[c + k - 1] - go1[c - 1]
                    s2[c] = o2[c - 1] + gi2[c + k - 1] - go2[c - 1]
                    s3[c] = o3[c - 1] + gi3[c + k - 1] - go3[c - 1]
                t1 = 0.0
                t2 = 0.0
                t3 = 0.0
                for t in range(k):
                    t1 += gxz[r + t, t]
                    t2 += gs[r + t, t]
                    t3 += gy[r + t, t]
                s1[0] = t1
                s2[0] = t2
                s3[0] = t3
            rv = row_ok[r]
            ax = a_sx[r]
            az = a_sz[r]
            qa = a_self[r] - (ax * ax + az * az) * inv_k
            pax = pa[r, 0]
            pay = pa[r, 1]
            paz = pa[r, 2]
            lax = la[r, 0]
            lay = la[r, 1]
            laz = la[r, 2]
            od = out_d[r]
            ot = out_t[r]
            ox = out_x[r]
            oz = out_z[r]
            ol = out_l[r]
            oa = out_a[r]
            for c in range(n_cols):
                bx = b_sx[c]
                bz = b_sz[c]
                sc = s1[c] - (ax * bx + az * bz) * inv_k
                ss = s2[c] - (ax * bz - bx * az) * inv_k
                rr = math.sqrt(sc * sc + ss * ss)
                tot = qa + qb[c] - 2.0 * s3[c] - 2.0 * rr
                pos_r = rr > 0.0
                inv_r = 1.0 / rr if pos_r else 0.0
                cs = sc * inv_r if pos_r else 1.0
                sn = ss * inv_r
                x0 = (ax - bx * cs - bz * sn) * inv_k + mx - (cs * mx + sn * mz)
                z0 = (az + bx * sn - bz * cs) * inv_k + mz - (cs * mz - sn * mx)
                dx = pax - (cs * pbx[c] + sn * pbz[c])
                dy = pay - pby[c]
                dz = paz - (cs * pbz[c] - sn * pbx[c])
                lin = math.sqrt(dx * dx + dy * dy + dz * dz)
                dx = lax - (cs * lbx[c] + sn * lbz[c])
                dy = lay - lby[c]
                dz = laz - (cs * lbz[c] - sn * lbx[c])
                ang = math.sqrt(dx * dx + dy * dy + dz * dz)
                ok = rv and col_ok[c]
                od[c] = np.float32(max(tot, 0.0) * inv_k) if ok else nan
                ot[c] = np.float32(_atan2(ss, sc)) if ok else nan
                ox[c] = np.float32(x0) if ok else nan
                oz[c] = np.float32(z0) if ok else nan
                ol[c] = np.float32(lin) if ok else nan
                oa[c] = np.float32(ang) if ok else nan


@nb.njit(parallel=True, fastmath=False, cache=True)
def _minima_masks(d, lin, ang, cap_d, cap_lin, cap_ang, cap_m, row_clip, col_clip, row_frame, col_frame, k,
                  r_lo, r_hi, c_lo, c_hi):  # pragma: no cover
    """Strict 8-neighbour local minima over cells [r_lo, r_hi) × [c_lo, c_hi) of a block: of D (first mask) and of
    m = lin/10 + ang/1.5 in float32 (second mask, as `momentum_distance` on the stored float32 fields).

    Neighbours are compared only when valid (not NaN) and in the same clip pair (same row clip and same column
    clip): a minimum on the valid-region edge is compared with its valid neighbours only. A minimum must also pass
    the caps (D ≤ cap_d; lin ≤ cap_lin, ang ≤ cap_ang and m ≤ cap_m) and not be a trivial self-transition (same
    clip, |i − j| < k). Trivial pairs still count as neighbours. The column loop has no data-dependent branches:
    `not (nb <= v)` is true for a NaN neighbour, and neighbours outside the block or across a clip edge are masked
    by per-row / per-column flags.
    """
    n_rows, n_cols = d.shape
    w = c_hi - c_lo
    mask_d = np.zeros((r_hi - r_lo, w), np.bool_)
    mask_m = np.zeros((r_hi - r_lo, w), np.bool_)
    left = np.zeros(n_cols, np.bool_)  # column c−1 exists and is in c's clip
    right = np.zeros(n_cols, np.bool_)
    for c in range(1, n_cols):
        left[c] = col_clip[c - 1] == col_clip[c]
        right[c - 1] = left[c]
    ten = np.float32(MOMENTUM_LIN_UNIT)
    one5 = np.float32(MOMENTUM_ANG_UNIT)
    for r in nb.prange(r_lo, r_hi):
        rc = row_clip[r]
        up = r > 0 and row_clip[r - 1] == rc
        dn = r + 1 < n_rows and row_clip[r + 1] == rc
        ru = r - 1 if up else r
        rd = r + 1 if dn else r
        mu = np.empty(n_cols, np.float32)
        mc = np.empty(n_cols, np.float32)
        md = np.empty(n_cols, np.float32)
        c0 = max(c_lo - 1, 0)
        c1 = min(c_hi + 1, n_cols)
        for c in range(c0, c1):
            mu[c] = lin[ru, c] / ten + ang[ru, c] / one5
            mc[c] = lin[r, c] / ten + ang[r, c] / one5
            md[c] = lin[rd, c] / ten + ang[rd, c] / one5
        du = d[ru]
        dc = d[r]
        dd = d[rd]
        fr = row_frame[r]
        for c in range(c_lo, c_hi):
            lf = left[c]
            rt = right[c]
            cl = c - 1 if lf else c
            cr = c + 1 if rt else c
            ul = up & lf
            ur = up & rt
            dl = dn & lf
            dr = dn & rt
            keep = not ((rc == col_clip[c]) & (abs(fr - col_frame[c]) < k))  # not a trivial self-transition
            v = dc[c]
            blocked = ((ul & (du[cl] <= v)) | (up & (du[c] <= v)) | (ur & (du[cr] <= v)) | (lf & (dc[cl] <= v))
                       | (rt & (dc[cr] <= v)) | (dl & (dd[cl] <= v)) | (dn & (dd[c] <= v)) | (dr & (dd[cr] <= v)))
            mask_d[r - r_lo, c - c_lo] = (v <= cap_d) & keep & (not blocked)
            v = mc[c]
            blocked = ((ul & (mu[cl] <= v)) | (up & (mu[c] <= v)) | (ur & (mu[cr] <= v)) | (lf & (mc[cl] <= v))
                       | (rt & (mc[cr] <= v)) | (dl & (md[cl] <= v)) | (dn & (md[c] <= v)) | (dr & (md[cr] <= v)))
            caps_ok = (lin[r, c] <= cap_lin) & (ang[r, c] <= cap_ang) & (v <= cap_m)
            mask_m[r - r_lo, c - c_lo] = caps_ok & keep & (not blocked)
    return mask_d, mask_m


# ----------------------------------------------------------------------------------------------------------------
# Blocks


class Workspace:
    """Reusable buffers (three Grams, the block's fields) for blocks up to `rows` × `cols` pairs. Fresh memory is
    slow to fault in, so a build allocates them once instead of per block. Views are C-contiguous."""

    def __init__(self, rows: int, cols: int, window: int):
        self.window = window
        self._grams = [np.empty((rows + window - 1) * (cols + window - 1)) for _ in range(3)]
        self._fields: dict[str, np.ndarray] = {}
        self._field_size = rows * cols

    def gram_views(self, rows: int, cols: int) -> list[np.ndarray]:
        """Three C-contiguous [rows, cols] float64 views (rows, cols include the k−1 window overhang)."""
        if rows * cols > self._grams[0].shape[0]:
            self._grams = [np.empty(rows * cols) for _ in range(3)]
        return [g[:rows * cols].reshape(rows, cols) for g in self._grams]

    def field_views(self, rows: int, cols: int) -> dict[str, np.ndarray]:
        if not self._fields or rows * cols > self._field_size:
            self._field_size = max(self._field_size, rows * cols)
            self._fields = {f: np.empty(self._field_size, np.float32) for f in FIELDS}
        return {f: a[:rows * cols].reshape(rows, cols) for f, a in self._fields.items()}


def _chunk_rows(n_rows: int, k: int) -> int:
    threads = max(1, nb.get_num_threads())
    # Each chunk starts with a direct k-long sum per column; chunks of >= 8k rows keep that under 1/8 of the work.
    return max(8 * k, 16, -(-n_rows // threads))


def compute_block(inp: KernelInputs, rows: tuple[int, int], cols: tuple[int, int],
                  out: dict[str, np.ndarray] | None = None, workspace: Workspace | None = None
                  ) -> dict[str, np.ndarray]:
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
    if workspace is None:
        workspace = Workspace(*shape, k)
    gxz, gs, gy = workspace.gram_views(shape[0] + k - 1, shape[1] + k - 1)
    np.matmul(inp.a_xz[ar], inp.b_xz[bc].T, out=gxz)
    np.matmul(inp.a_xz[ar], inp.b_zx[bc].T, out=gs)
    np.matmul(inp.a_y[ar], inp.b_y[bc].T, out=gy)
    _block_kernel(gxz, gs, gy,
                  inp.a_sx[i0:i1], inp.a_sz[i0:i1], inp.a_self[i0:i1],
                  inp.b_sx[j0:j1], inp.b_sz[j0:j1], inp.b_self[j0:j1],
                  inp.row_valid[i0:i1], inp.col_valid[j0:j1],
                  inp.linear[i0:i1], inp.angular[i0:i1], inp.linear[j0:j1], inp.angular[j0:j1],
                  k, inp.mx, inp.mz, _chunk_rows(shape[0], k),
                  out["D"], out["theta"], out["x0"], out["z0"], out["lin"], out["ang"])
    return out


def extract_candidates(fields: dict[str, np.ndarray], inp: KernelInputs, rows: tuple[int, int],
                       cols: tuple[int, int], inner_rows: tuple[int, int], inner_cols: tuple[int, int],
                       caps: dict[str, float] | None = None) -> dict[str, CandidateTable]:
    """Candidates whose pair lies in inner_rows × inner_cols, from `fields` covering rows × cols (global ranges;
    the outer ranges must include every neighbour of the inner ones that exists in the matrix)."""
    caps = {**DEFAULT_CAPS, **(caps or {})}
    i0, j0 = rows[0], cols[0]
    rf = np.arange(rows[0], rows[1], dtype=np.int64)
    cf = np.arange(cols[0], cols[1], dtype=np.int64)
    rclip = inp.clip_index[rows[0]:rows[1]]
    cclip = inp.clip_index[cols[0]:cols[1]]
    lo_r, hi_r = inner_rows[0] - i0, inner_rows[1] - i0
    lo_c, hi_c = inner_cols[0] - j0, inner_cols[1] - j0
    tables = {}
    masks = _minima_masks(fields["D"], fields["lin"], fields["ang"], caps["D"], caps["lin"], caps["ang"],
                          caps.get("m", np.inf), rclip, cclip, rf, cf, inp.window, lo_r, hi_r, lo_c, hi_c)
    for kind, mask in zip(CANDIDATE_KINDS, masks):
        rr, cc = np.nonzero(mask)
        rr += lo_r
        cc += lo_c
        tables[kind] = CandidateTable(rr.astype(np.int64) + i0, cc.astype(np.int64) + j0,
                                      *(fields[f][rr, cc].astype(np.float64) for f in FIELDS))
    return tables


def block_candidates(inp: KernelInputs, rows: tuple[int, int], cols: tuple[int, int],
                     caps: dict[str, float] | None = None, workspace: Workspace | None = None,
                     ) -> dict[str, CandidateTable]:
    """Candidates owned by the block rows × cols (the unit of work of a distributed build).

    Computes the block with a one-pair halo (clamped to the matrix), so every minimum test sees all 8 neighbours.
    Each pair is owned by exactly one block, so blocks that tile the matrix merge by concatenation
    (`merge_candidates`) and the result equals the candidates of the dense matrix.
    """
    n = inp.n_frames
    hr = (max(rows[0] - 1, 0), min(rows[1] + 1, n))
    hc = (max(cols[0] - 1, 0), min(cols[1] + 1, n))
    shape = (hr[1] - hr[0], hc[1] - hc[0])
    if workspace is None:
        workspace = Workspace(*shape, inp.window)
    fields = compute_block(inp, hr, hc, out=workspace.field_views(*shape), workspace=workspace)
    return extract_candidates(fields, inp, hr, hc, rows, cols, caps)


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


def block_bytes(rows: int, cols: int, window: int) -> int:
    """Working memory of one block: three float64 Grams, the halo'd float32 fields and the minima masks."""
    grams = 3 * 8 * (rows + window + 1) * (cols + window + 1)
    fields = (rows + 2) * (cols + 2) * (4 * len(FIELDS) + 2)
    return grams + fields


def dense_bytes(n_frames: int) -> int:
    return 4 * len(FIELDS) * n_frames * n_frames


def plan_blocks(n_frames: int, window: int, max_memory_bytes: float, block: int = DEFAULT_BLOCK) -> tuple[bool, int]:
    """(dense?, block size): dense when the dense matrices plus one block's working set fit the budget."""
    b = max(1, min(block, n_frames))
    while b > 64 and block_bytes(b, b, window) > 0.25 * max_memory_bytes:
        b //= 2
    dense = dense_bytes(n_frames) + block_bytes(b, b, window) <= max_memory_bytes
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


CANDIDATE_BYTES = 128  # per candidate while building: compact parts (32 B) + float64 table (64 B) + sort temporaries


class _CandidateAccumulator:
    """Collects per-block candidates compactly (int32 indices, float32 fields) within a memory budget.

    When a kind's count passes `limit`, only its smallest values (D, or m = lin/10 + ang/1.5) are kept — 80% of the
    limit — and the kind's cap becomes that cut (caps "D" or "m"), applied to later blocks too; the tightened caps
    are recorded in the database (and so in the cache manifest).
    """

    def __init__(self, caps: dict[str, float], limit: int):
        self.caps = dict(caps)
        self.limit = max(1000, int(limit))
        self.parts: dict[str, list[dict[str, np.ndarray]]] = {k: [] for k in CANDIDATE_KINDS}
        self.count = dict.fromkeys(CANDIDATE_KINDS, 0)

    @staticmethod
    def _value(kind: str, part: dict[str, np.ndarray]) -> np.ndarray:
        if kind == "pointcloud":
            return part["D"]
        return momentum_distance(part["lin"], part["ang"])  # float32, exactly as the minima kernel computes it

    def add(self, tables: dict[str, CandidateTable]) -> None:
        for kind, t in tables.items():
            if not len(t):
                continue
            part = {"a": t.a.astype(np.int32), "b": t.b.astype(np.int32),
                    **{f: getattr(t, f).astype(np.float32) for f in FIELDS}}
            self.parts[kind].append(part)
            self.count[kind] += len(t)
            if self.count[kind] > self.limit:
                self._prune(kind, int(0.8 * self.limit))

    def _prune(self, kind: str, keep: int) -> None:
        merged = {name: np.concatenate([p[name] for p in self.parts[kind]]) for name in ("a", "b", *FIELDS)}
        self.parts[kind] = []
        value = self._value(kind, merged)
        cut = np.partition(value, keep)[keep]
        sel = value < cut  # strictly below the cut: at most `keep` survive, ties at the cut all go
        self.parts[kind] = [{name: v[sel] for name, v in merged.items()}]
        self.count[kind] = int(sel.sum())
        cap = float(np.nextafter(np.float32(cut), np.float32(-np.inf)))  # the largest float32 below the cut
        if kind == "pointcloud":
            self.caps["D"] = min(self.caps["D"], cap)
        else:
            self.caps["m"] = min(self.caps.get("m", np.inf), cap)

    def tables(self) -> dict[str, CandidateTable]:
        out = {}
        for kind in CANDIDATE_KINDS:
            parts = self.parts[kind]
            if not parts:
                out[kind] = CandidateTable.empty()
                continue
            a = np.concatenate([p["a"] for p in parts]).astype(np.int64)
            b = np.concatenate([p["b"] for p in parts]).astype(np.int64)
            order = np.lexsort((b, a))
            cols = {"a": a[order], "b": b[order]}
            del a, b
            for f in FIELDS:  # one field at a time keeps the peak low
                cols[f] = np.concatenate([p[f] for p in parts])[order].astype(np.float64)
                for p in parts:
                    del p[f]
            self.parts[kind] = []
            out[kind] = CandidateTable(**cols)
        return out


def _inputs_bytes(inp: KernelInputs) -> int:
    return sum(v.nbytes for v in inp.__dict__.values() if isinstance(v, np.ndarray))


def build_from_arrays(positions_m, weights, clip_ranges, window: int, linear, angular, *,
                      max_memory_bytes: float = 2e9, caps: dict[str, float] | None = None,
                      progress: Callable[[int, int], None] | None = None, block: int = DEFAULT_BLOCK,
                      dense: bool | None = None) -> GroupDatabase:
    """The database from raw arrays (see `prepare_kernel`). `progress(pairs_done, pairs_total)` after each block.

    `dense` forces (True) or forbids (False) dense matrices; None decides from `max_memory_bytes`. Without dense
    matrices the candidates are kept within the same budget (see `_CandidateAccumulator`; the caps record any cut).
    """
    t0 = time.perf_counter()
    caps = {**DEFAULT_CAPS, **(caps or {})}
    inp = prepare_kernel(positions_m, weights, clip_ranges, window, linear, angular)
    n = inp.n_frames
    dense_ok, b = plan_blocks(n, inp.window, max_memory_bytes, block)
    if dense is not None:
        dense_ok = bool(dense)
    total = n * n
    done = 0
    mats = acc = None
    if dense_ok:
        # Blocks of whole rows: the outputs are C-contiguous slices of the dense matrices.
        mats = {f: np.empty((n, n), np.float32) for f in FIELDS}
        rows = max(1, min(n, int(DENSE_GRAM_BYTES // (24 * (n + inp.window)))))
        workspace = Workspace(rows, n, inp.window)
        blocks = [((i0, min(i0 + rows, n)), (0, n)) for i0 in range(0, n, rows)]
    else:
        workspace = Workspace(min(b + 2, n), min(b + 2, n), inp.window)
        starts = range(0, n, b)
        blocks = [((i0, min(i0 + b, n)), (j0, min(j0 + b, n))) for i0 in starts for j0 in starts]
        spare = max_memory_bytes - block_bytes(b, b, inp.window) - _inputs_bytes(inp)
        acc = _CandidateAccumulator(caps, spare / CANDIDATE_BYTES / len(CANDIDATE_KINDS))
    for rows_, cols_ in blocks:  # a loop over blocks (a handful), never over pairs
        if mats is not None:
            compute_block(inp, rows_, cols_, out={f: m[rows_[0]:rows_[1]] for f, m in mats.items()},
                          workspace=workspace)
        else:
            acc.add(block_candidates(inp, rows_, cols_, acc.caps, workspace=workspace))
        done += (rows_[1] - rows_[0]) * (cols_[1] - cols_[0])
        if progress is not None:
            progress(done, total)
    del workspace
    return finish_database(inp, n, mats, acc, caps, t0)


def build_database(group, momentum, *, window: int | None = None, weights: str = "uniform", body=None,
                   max_memory_bytes: float = 2e9, progress: Callable[[int, int], None] | None = None,
                   caps: dict[str, float] | None = None) -> GroupDatabase:
    """The distance database of a `MotionGroup` with its `Momentum` (mgcore.body.compute_momentum).

    `window` defaults to the frame count nearest 1/3 s at the group's fps; `weights` is "uniform" or "mass"
    (segment masses via mgcore.body.joint_weights, `body` from build_body). Dense matrices are kept while they fit
    `max_memory_bytes`; candidates are always computed.
    """
    k = default_window(group.fps) if window is None else int(window)
    w = point_cloud_weights(group, weights, body)
    positions = group.world_pos_m[:, group.joint_mask]
    db = build_from_arrays(positions, w, group.clip_ranges, k, momentum.linear, momentum.angular,
                           max_memory_bytes=max_memory_bytes, caps=caps, progress=progress)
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


def finish_database(inp: KernelInputs, n: int, mats: dict | None, acc, caps: dict, t0: float) -> GroupDatabase:
    """The GroupDatabase of a finished build (single-process, Dask or GPU): candidates extracted from the dense
    matrices `mats`, or, without them, those the accumulator `acc` kept (with the caps its budget tightened)."""
    if mats is not None:
        candidates = extract_candidates(mats, inp, (0, n), (0, n), (0, n), (0, n), caps)
    else:
        candidates = acc.tables()
        caps = acc.caps
    return GroupDatabase(window=inp.window, n_frames=n, clip_ranges=inp.clip_ranges, dense=mats,
                         candidates=candidates, caps=caps, seconds=time.perf_counter() - t0)
