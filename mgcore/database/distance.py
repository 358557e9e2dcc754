"""All-pairs Kovar point-cloud distance database with momentum, force and torque distances (issues #3, #14, #16).

Pairs. For every ordered pair (i, j) on a group's frame axis the A window is frames ``i..i+k-1`` and the B window is
``j-k+1..j``; both must lie inside their clips, otherwise the pair is invalid (NaN, never a candidate). B's window
is aligned to A's by a rotation θ about +y and a translation (x0, z0) (METHOD.md §1, closed form with atan2):
``x = x' cosθ + z' sinθ + x0``, ``z = −x' sinθ + z' cosθ + z0``. ``D`` is the weighted *mean* squared distance after
alignment (m²).

Vector distances (METHOD.md §6, §8). For a per-frame vector v (linear momentum p, angular momentum L, ground reaction
force F, torque τ about the COM) the distance of a pair is, with ``momentum_pairing="corresponding"`` (default), the
root mean square over the frames that the blend pairs, after the window's alignment:
``sqrt((1/k) Σ_t |v(A_{i+t}) − R_y(θ) v(B_{j−k+1+t})|²)`` (0 for identical windows), or with ``"endpoints"`` the
report's reading ``|v(A_i) − R_y(θ) v(B_j)|``. Fields: lin (kg·m/s), ang (kg·m²/s), force (N), torque (N·m).

How it is fast (candidates first). Every sum of the closed form is a per-window sum of a per-frame quantity (prefix
sums) or a sum along a diagonal of a frame×frame Gram matrix; positions are split into per-frame weighted centroid +
residual so three float64 BLAS products give all point-cloud cross sums with small magnitudes. The vector distances
expand as |a − Rb|² = |a|² + |b|² − 2[cosθ(a_x b_x + a_z b_z) + sinθ(a_x b_z − a_z b_x) + a_y b_y]: per-window sums of
|v|² plus three diagonal sums of per-frame products, which the kernel slides along with the Gram sums (add the entering
term, drop the leaving one), so every pair costs O(1) whatever k is. A build streams each tile's rows once
(`_candidate_rows`): it evaluates only D and the combined momentum distance m = lin/10 + ang/1.5 (with lin and ang for
their caps) into a rolling three-row neighbourhood, tests the strict 8-neighbour local minima of the row behind, and
only for those candidates evaluates θ (one atan2), x0, z0 and the force and torque distances (direct O(k) sums). No
field matrix is ever written. With corresponding pairing the database is symmetric under (i, j) → (j − k + 1,
i + k − 1) (the same two windows, swapped: `is_symmetric`), so only tiles on or above that mirror line are streamed
and each candidate above it also yields its mirror; inside a tile on the line each row chunk starts at the first
column its rows read (`block_candidates`), so about half the pairs are computed. Dense fields are computed on
demand for a block (`compute_block`, `GroupDatabase.fields`, `dense_fields`), e.g. the viewer's heat map of one clip
pair.

Per pair the streaming pass needs one square root for |(sc, ss)| (= the aligned cross sum), one division (1/|(sc, ss)|,
for cosθ and sinθ of the momentum terms) and two square roots (lin, ang); no transcendental call.

Error analysis (why float64 where it is and float32 where it is).
- D·k = qa + qb − 2·s_y − 2·|(sc, ss)| is a difference of sums of size S ≈ k·(Σ w|r|² + |c|²) ≲ k·10² m² (centroids
  within ~10 m of the mean centroid), while the D of a candidate is ~1e-4–1e-1 m². Each sliding step adds one rounding
  of relative size ε₆₄ = 1.1e-16 on terms of size ≤ S/k, so after n ≤ chunk_rows (≤ 16k + 128, `tiling.chunk_rows`)
  steps the absolute error of D·k is ≲ n·ε₆₄·S/k·4 ≈ 3e-11 m² (k = 40), plus the GEMM's own ~K·ε₆₄·S/k per entry
  (K ≈ 64); D itself is then off by ≲ 1e-12 m², relative to D ≥ 1e-6 m² ≤ 1e-6, well inside the required 1e-4
  (measured: ≤ 6e-8, the float32 rounding, on real and synthetic data, tests/database/test_distance.py). The same sums
  in float32 (ε₃₂ = 6e-8) would give an absolute error ~4e-4 m² (k = 40), as large as typical candidates: the Grams
  and the sliding sums must be float64.
- The vector distances have the same structure with S ≈ k·|v|² (|p| ≈ 100 kg·m/s → S ≈ k·1e4); float64 gives an
  absolute error of lin² ≲ 1e-8, i.e. lin ≲ 1e-4 kg·m/s even at lin = 0 (identical windows), against thresholds of
  10 kg·m/s and more. The endpoint pairing uses the same expansion with single exact products (k = 1).
- Everything compared is float32: D and m are rounded once to float32 (relative error ≤ 6e-8) and the minimum test
  and the caps use those float32 values, exactly as stored in the candidate tables (and as the dense path stores its
  fields), so a candidate's stored values are the ones it was selected on. float32 is thus used for storage and
  comparisons, where its 6e-8 rounding is far below the 1e-4 tolerance; float64 where cancellation needs it.

Compiled ahead of time. `_candidate_rows` runs as machine code that `pip install` compiled (`stream_kernel`,
`mgcore.database.aot`): a fresh install's first build pays no numba compile (4–5 s of CPU). The code is numba's own for
this kernel, so the floats are those of numba's JIT (tested against the dispatcher); a kernel file that does not fit
this process is compiled again and saved beside numba's cache.

Public pieces, usable without loaders (e.g. from dask workers): `prepare_kernel` → `KernelInputs` (picklable arrays),
`block_candidates` (one tile of a `mgcore.database.tiling` plan), `merge_candidates`, `compute_block` (dense fields of a
block), `extract_candidates` (minima of dense fields), and the per-pair reference `pair_distance`.
"""

from __future__ import annotations

import functools
import math
import os
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field


def _set_numba_cache_dir() -> None:
    """Numba's on-disk cache in the user cache folder (works from a read-only install): $NUMBA_CACHE_DIR if the user
    set it, else <user cache>/mg/numba. Set before numba is imported (and on its config if it already was)."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    import platformdirs

    path = os.path.join(platformdirs.user_cache_dir("mg", appauthor=False), "numba")
    os.environ["NUMBA_CACHE_DIR"] = path  # also reaches child processes (Dask workers)
    import sys

    if "numba" in sys.modules:
        sys.modules["numba"].config.CACHE_DIR = path


_set_numba_cache_dir()

import numba as nb  # noqa: E402
import numpy as np  # noqa: E402

from mgcore.database import aot, tiling  # noqa: E402

FIELDS = ("D", "theta", "x0", "z0", "lin", "ang", "force", "torque")
VECTOR_FIELDS = ("lin", "ang", "force", "torque")  # per-frame vectors: p, L, F_grf, τ
STREAM_VECTORS = 2  # lin and ang enter the momentum candidates, so the streaming pass slides their sums
CANDIDATE_KINDS = ("pointcloud", "momentum")
MOMENTUM_PAIRINGS = ("corresponding", "endpoints")
DEFAULT_PAIRING = "corresponding"
# Candidate caps: generous, the tops of the viewer's sliders. A minimum above them can never become an edge.
DEFAULT_CAPS = {"D": 0.1, "lin": 150.0, "ang": 30.0}
# The combined momentum distance, each term in units of the report's smallest threshold step.
MOMENTUM_LIN_UNIT = 10.0
MOMENTUM_ANG_UNIT = 1.5
_STREAM_VALUES = len(FIELDS)  # per candidate from the streaming pass, in FIELDS order


def default_window(fps: float) -> int:
    """The frame count nearest 1/3 s at `fps` (40 at 120 fps, 10 at 30 fps), at least 1."""
    return max(1, int(math.floor(fps / 3.0 + 0.5)))


def momentum_distance(lin, ang):
    """The combined momentum distance m = lin/10 + ang/1.5 used for momentum candidates (in the dtype of lin/ang:
    the kernels evaluate it in float32 on the float32-rounded lin and ang)."""
    lin = np.asarray(lin)
    ang = np.asarray(ang)
    return lin / lin.dtype.type(MOMENTUM_LIN_UNIT) + ang / ang.dtype.type(MOMENTUM_ANG_UNIT)


def check_pairing(pairing: str) -> str:
    if pairing not in MOMENTUM_PAIRINGS:
        raise ValueError(f"momentum_pairing must be one of {', '.join(MOMENTUM_PAIRINGS)}, got {pairing!r}")
    return pairing


@dataclass
class CandidateTable:
    """Flat arrays of equal length M: global frame indices `a` (i), `b` (j) and the pair's fields (float64):
    D (m²), theta (rad), x0, z0 (m), lin (kg·m/s), ang (kg·m²/s), force (N), torque (N·m)."""

    a: np.ndarray
    b: np.ndarray
    D: np.ndarray
    theta: np.ndarray
    x0: np.ndarray
    z0: np.ndarray
    lin: np.ndarray
    ang: np.ndarray
    force: np.ndarray
    torque: np.ndarray

    def __len__(self) -> int:
        return int(self.a.shape[0])

    @classmethod
    def empty(cls) -> CandidateTable:
        return cls(np.zeros(0, np.int64), np.zeros(0, np.int64), *(np.zeros(0) for _ in FIELDS))

    def arrays(self) -> dict[str, np.ndarray]:
        return {"a": self.a, "b": self.b, **{f: getattr(self, f) for f in FIELDS}}

    def select(self, mask) -> CandidateTable:
        return CandidateTable(**{k: v[mask] for k, v in self.arrays().items()})


@dataclass
class FrameInputs:
    """The per-frame inputs of a database (what the cache stores besides the candidates): point cloud
    `positions_m` [F, P, 3] (m), `weights` [P], and `vectors` [4, F, 3] = p (kg·m/s), L (kg·m²/s), F_grf (N),
    τ (N·m); NaN rows where a quantity was not given. Enough to recompute any block of dense fields."""

    positions_m: np.ndarray
    weights: np.ndarray
    vectors: np.ndarray

    def nbytes(self) -> int:
        return int(self.positions_m.nbytes + self.weights.nbytes + self.vectors.nbytes)


@dataclass
class GroupDatabase:
    """The distance database of one skeleton group.

    `candidates`: "pointcloud" (local minima of D) and "momentum" (local minima of lin/10 + ang/1.5), trivial
    self-transitions (same clip, |i − j| < window) excluded. `dense` holds [N, N] float32 arrays for every field
    only when a caller forced a dense build (tests, benchmarks); builds keep candidates and `frame_inputs`, from which
    `fields(rows, cols)` computes any block of dense fields on demand.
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
    momentum_pairing: str = DEFAULT_PAIRING
    frame_inputs: FrameInputs | None = None
    _kernel_inputs: KernelInputs | None = field(default=None, repr=False, compare=False)

    @property
    def mode(self) -> str:
        return "dense" if self.dense is not None else "candidates"

    @property
    def n_pairs(self) -> int:
        return self.n_frames * self.n_frames

    def kernel_inputs(self) -> KernelInputs:
        """The kernel inputs of this database (prepared once from `frame_inputs`)."""
        if self._kernel_inputs is None:
            if self.frame_inputs is None:
                raise ValueError("this database has no per-frame inputs to recompute fields from")
            fi = self.frame_inputs
            v = fi.vectors
            self._kernel_inputs = prepare_kernel(fi.positions_m, fi.weights, self.clip_ranges, self.window, v[0], v[1],
                                                 force=v[2], torque=v[3], pairing=self.momentum_pairing)
        return self._kernel_inputs

    def fields(self, rows: tuple[int, int], cols: tuple[int, int]) -> dict[str, np.ndarray]:
        """Dense float32 fields [R, C] (FIELDS, NaN where invalid) for pairs rows × cols (global frame ranges),
        from the dense matrices if kept, else computed now (milliseconds for a clip pair)."""
        if self.dense is not None:
            return {f: np.asarray(self.dense[f][rows[0]:rows[1], cols[0]:cols[1]]) for f in FIELDS}
        return compute_block(self.kernel_inputs(), rows, cols)


# ----------------------------------------------------------------------------------------------------------------
# Kernel inputs


@dataclass
class KernelInputs:
    """Everything the kernels need, as plain arrays (picklable for distributed builders).

    Each point is split as p = c + r, c the frame's weighted centroid (weights normalised to sum 1) and r the
    residual; c's xz is shifted by (mx, mz), the mean centroid, to keep float64 sums small. The Gram factors hold
    sqrt(w)·r for every point plus c as one extra column, so one float64 product gives Σ_p w a·b = Σ_p w r_a·r_b +
    c_a·c_b exactly (the cross terms vanish because Σ_p w r = 0). Row-side factors ("a_") are padded with k−1 zero
    frames at the end, column-side ("b_") with k−1 at the start, so pair (i, j) reads rows i..i+k−1 and padded
    columns j..j+k−1 without index checks; padding only ever meets invalid pairs. The per-frame vectors are padded
    the same way with `vec_window` − 1 frames (k for corresponding pairing, 1 for endpoints), component-major.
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
    pairing: str
    vec_window: int  # km: frames compared per vector distance
    va: np.ndarray  # [4, 3, F+km−1] p, L, F, τ by component, padded at the end (A side)
    vb: np.ndarray  # [4, 3, F+km−1] padded at the start (B side)
    va_self: np.ndarray  # [4, F] Σ_t |v(i+t)|² over the A side's km frames
    vb_self: np.ndarray  # [4, F] Σ_t |v(j−km+1+t)|²
    mx: float
    mz: float

    @property
    def linear(self) -> np.ndarray:
        return self.vectors(0)

    @property
    def angular(self) -> np.ndarray:
        return self.vectors(1)

    def vectors(self, index: int) -> np.ndarray:
        """[F, 3] per-frame vector `index` (0 p, 1 L, 2 F_grf, 3 τ) without padding."""
        return np.ascontiguousarray(self.va[index, :, :self.n_frames].T)

    def nbytes(self) -> int:
        return sum(v.nbytes for v in self.__dict__.values() if isinstance(v, np.ndarray))


def _vector_stack(n: int, linear, angular, force, torque) -> np.ndarray:
    out = np.full((4, n, 3), np.nan)
    for q, v in enumerate((linear, angular, force, torque)):
        if v is not None:
            out[q] = np.asarray(v, dtype=np.float64).reshape(n, 3)
    return out


def prepare_kernel(positions_m, weights, clip_ranges, window: int, linear, angular, *, force=None, torque=None,
                   pairing: str = DEFAULT_PAIRING) -> KernelInputs:
    """Per-frame sums and padded Gram factors for the point cloud `positions_m` [F, P, 3] (metres).

    `weights` [P] (any positive scale; normalised here), `clip_ranges` [C, 2] (start, stop exclusive) tiling
    0..F, `linear`/`angular` momentum [F, 3], optional `force` (F_grf, N) and `torque` (N·m) [F, 3] (their fields are
    NaN when not given), `pairing` of the vector distances ("corresponding" or "endpoints").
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
    check_pairing(pairing)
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

    def pad_end(x, m=k, axis=0):
        shape = list(x.shape)
        shape[axis] = m - 1
        return np.ascontiguousarray(np.concatenate([x, np.zeros(shape, x.dtype)], axis=axis))

    def pad_start(x, m=k, axis=0):
        shape = list(x.shape)
        shape[axis] = m - 1
        return np.ascontiguousarray(np.concatenate([np.zeros(shape, x.dtype), x], axis=axis))

    xz = np.concatenate([rx, rz, cx, cz], axis=1)
    zx = np.concatenate([rz, -rx, cz, -cx], axis=1)
    yy = np.concatenate([ry, cy], axis=1)

    def window_sum_a(v, m=k):  # Σ_t v[i+t], t=0..m−1 (zero beyond F), along the last axis
        cs = np.concatenate([np.zeros(v.shape[:-1] + (1,)), np.cumsum(pad_end(v, m, -1), axis=-1)], axis=-1)
        return cs[..., m:m + n] - cs[..., :n]

    def window_sum_b(v, m=k):  # Σ_t v[j−m+1+t] (zero before 0)
        cs = np.concatenate([np.zeros(v.shape[:-1] + (1,)), np.cumsum(pad_start(v, m, -1), axis=-1)], axis=-1)
        return cs[..., m:m + n] - cs[..., :n]

    km = k if pairing == "corresponding" else 1
    vec = np.ascontiguousarray(_vector_stack(n, linear, angular, force, torque).transpose(0, 2, 1))  # [4, 3, F]
    vsq = np.einsum("qdf,qdf->qf", vec, vec)
    return KernelInputs(
        window=k, n_frames=n, clip_ranges=ranges, clip_index=clip_index, row_valid=row_valid, col_valid=col_valid,
        a_xz=pad_end(xz), a_y=pad_end(yy), b_xz=pad_start(xz), b_zx=pad_start(zx), b_y=pad_start(yy),
        a_sx=window_sum_a(cen[:, 0]), a_sz=window_sum_a(cen[:, 2]), a_self=window_sum_a(self_f),
        b_sx=window_sum_b(cen[:, 0]), b_sz=window_sum_b(cen[:, 2]), b_self=window_sum_b(self_f),
        pairing=pairing, vec_window=km, va=pad_end(vec, km, -1), vb=pad_start(vec, km, -1),
        va_self=np.ascontiguousarray(window_sum_a(vsq, km)), vb_self=np.ascontiguousarray(window_sum_b(vsq, km)),
        mx=mx, mz=mz,
    )


# ----------------------------------------------------------------------------------------------------------------
# Numba kernels (nogil, run on a thread pool over fixed row chunks: compile fast, results independent of threads)


_TAN_PI_8 = math.tan(math.pi / 8)
# atan(t) = t·P(t²) on |t| ≤ tan(π/8): least-squares fit, max error 1e-11 rad (float32 storage rounds at ~1e-7).
_ATAN_C = (0.9999999999913114, -0.33333332424662543, 0.19999902334124986, -0.14282002112413203,
           0.11044819454941372, -0.08477515516952616, 0.047472042814135564)


@nb.njit(inline="always", cache=True, error_model="numpy")
def _atan2(y, x):  # pragma: no cover
    """atan2 without a libm call (only selects), so the dense pair loop around it vectorises. Same branch as
    math.atan2."""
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


# Helpers are inlined at numba IR level (inline="always"): each kernel below is then one LLVM module, compiled
# once (a call to another @njit function links and recompiles the callee's code in every caller).


@nb.njit(inline="always", cache=True, error_model="numpy")
def _direct_sums(s, r, gxz, gs, gy, va, vb, nv, k, km):  # pragma: no cover
    """Direct diagonal sums of row r for every column: s[0..2] the three Grams over k frames, s[3+3q..] the
    vector cross sums X, Y, Z of vector q over km frames (km = 1, the endpoint pairing: one exact product)."""
    n_cols = s.shape[1]
    for q in range(3):
        s[q, :] = 0.0
    for t in range(k):
        g1 = gxz[r + t]
        g2 = gs[r + t]
        g3 = gy[r + t]
        for c in range(n_cols):
            s[0, c] += g1[c + t]
            s[1, c] += g2[c + t]
            s[2, c] += g3[c + t]
    for q in range(nv):
        x = 3 + 3 * q
        s[x, :] = 0.0
        s[x + 1, :] = 0.0
        s[x + 2, :] = 0.0
        for t in range(km):
            ax = va[q, 0, r + t]
            ay = va[q, 1, r + t]
            az = va[q, 2, r + t]
            bx = vb[q, 0]
            by = vb[q, 1]
            bz = vb[q, 2]
            for c in range(n_cols):
                s[x, c] += ax * bx[c + t] + az * bz[c + t]
                s[x + 1, c] += ax * bz[c + t] - az * bx[c + t]
                s[x + 2, c] += ay * by[c + t]


@nb.njit(inline="always", cache=True, error_model="numpy")
def _column0_sums(s, r, gxz, gs, gy, va, vb, nv, k, km):  # pragma: no cover
    """Row r's sums of column 0, which starts a new diagonal (a direct sum)."""
    t1 = 0.0
    t2 = 0.0
    t3 = 0.0
    for t in range(k):
        t1 += gxz[r + t, t]
        t2 += gs[r + t, t]
        t3 += gy[r + t, t]
    s[0, 0] = t1
    s[1, 0] = t2
    s[2, 0] = t3
    for q in range(nv):
        u1 = 0.0
        u2 = 0.0
        u3 = 0.0
        for t in range(km):
            ax = va[q, 0, r + t]
            az = va[q, 2, r + t]
            bx = vb[q, 0, t]
            bz = vb[q, 2, t]
            u1 += ax * bx + az * bz
            u2 += ax * bz - az * bx
            u3 += va[q, 1, r + t] * vb[q, 1, t]
        s[3 + 3 * q, 0] = u1
        s[4 + 3 * q, 0] = u2
        s[5 + 3 * q, 0] = u3


@nb.njit(inline="always", cache=True, error_model="numpy")
def _slide_sums(s, o, r, gxz, gs, gy, va, vb, nv, k, km):  # pragma: no cover
    """Row r's diagonal sums from row r−1's (`o`): (r, c) follows (r−1, c−1), adding the entering term and dropping
    the leaving one; column 0 starts a new diagonal."""
    n_cols = s.shape[1]
    # Whole-array 2-D indexing (not row views): one base pointer per array, so LLVM's runtime alias checks stay few
    # and the loops vectorise.
    ri = r + k - 1
    ro = r - 1
    for c in range(1, n_cols):
        s[0, c] = o[0, c - 1] + gxz[ri, c + k - 1] - gxz[ro, c - 1]
        s[1, c] = o[1, c - 1] + gs[ri, c + k - 1] - gs[ro, c - 1]
        s[2, c] = o[2, c - 1] + gy[ri, c + k - 1] - gy[ro, c - 1]
    for q in range(nv):
        x = 3 + 3 * q
        if km == 1:  # the endpoint pairing: each "sum" is one product, computed exactly (no sliding)
            ax = va[q, 0, r]
            ay = va[q, 1, r]
            az = va[q, 2, r]
            for c in range(n_cols):
                s[x, c] = ax * vb[q, 0, c] + az * vb[q, 2, c]
                s[x + 1, c] = ax * vb[q, 2, c] - az * vb[q, 0, c]
                s[x + 2, c] = ay * vb[q, 1, c]
        else:
            ex = va[q, 0, r + km - 1]
            ey = va[q, 1, r + km - 1]
            ez = va[q, 2, r + km - 1]
            lx = va[q, 0, r - 1]
            ly = va[q, 1, r - 1]
            lz = va[q, 2, r - 1]
            for c in range(1, n_cols):
                e = c + km - 1
                d = c - 1
                s[x, c] = o[x, d] + (ex * vb[q, 0, e] + ez * vb[q, 2, e]) - (lx * vb[q, 0, d] + lz * vb[q, 2, d])
                s[x + 1, c] = (o[x + 1, d] + (ex * vb[q, 2, e] - ez * vb[q, 0, e])
                               - (lx * vb[q, 2, d] - lz * vb[q, 0, d]))
                s[x + 2, c] = o[x + 2, d] + ey * vb[q, 1, e] - ly * vb[q, 1, d]
    _column0_sums(s, r, gxz, gs, gy, va, vb, nv, k, km)


@nb.njit(inline="always", cache=True, error_model="numpy")
def _align(s0, s1, s2, ax, az, qa, bx, bz, qb, inv_k):  # pragma: no cover
    """(D·k, sc, ss, cosθ, sinθ) of a pair from its three diagonal sums: one square root, one division."""
    sc = s0 - (ax * bx + az * bz) * inv_k
    ss = s1 - (ax * bz - bx * az) * inv_k
    rr = math.sqrt(sc * sc + ss * ss)
    tot = qa + qb - 2.0 * s2 - 2.0 * rr
    pos_r = rr > 0.0
    inv_r = 1.0 / (rr if pos_r else 1.0)
    cs = sc * inv_r if pos_r else 1.0
    sn = ss * inv_r if pos_r else 0.0
    return tot, sc, ss, cs, sn


@nb.njit(inline="always", cache=True, error_model="numpy")
def _rms(a_self, b_self, x, y, z, cs, sn, inv_km):  # pragma: no cover
    """RMS over km frame pairs of |a − R_y(θ) b| from Σ|a|², Σ|b|² and the cross sums X, Y, Z."""
    v = a_self + b_self - 2.0 * (z + cs * x + sn * y)
    return math.sqrt(max(v, 0.0) * inv_km)


@nb.njit(inline="always", cache=True, error_model="numpy")
def _direct_rms(va, vb, q, r, c, cs, sn, km):  # pragma: no cover
    """The vector distance of vector q for pair (r, c) directly over its km frame pairs (padded B index c + t)."""
    acc = 0.0
    for t in range(km):
        bx = vb[q, 0, c + t]
        bz = vb[q, 2, c + t]
        dx = va[q, 0, r + t] - (cs * bx + sn * bz)
        dy = va[q, 1, r + t] - vb[q, 1, c + t]
        dz = va[q, 2, r + t] - (cs * bz - sn * bx)
        acc += dx * dx + dy * dy + dz * dz
    return math.sqrt(acc / km)


@nb.njit(inline="always", cache=True, error_model="numpy")
def _minima_row(du, dc, dd, mu, mc, md, up, dn, left, right, keep, cap_d, c_lo, c_hi, mask_d, mask_m
                ):  # pragma: no cover
    """Strict 8-neighbour minima of the centre row (rows padded by one NaN cell each side; `up`/`dn` whether the
    row above/below is a neighbour; left/right[c] whether column c∓1 is; `keep` not a trivial self-transition).
    A NaN neighbour never blocks (`x <= v` is false). The m rows carry the momentum caps in their sign (negative:
    the cell fails a cap, so it cannot be a candidate, yet it blocks its neighbours with |m|). Returns whether any
    cell is a candidate."""
    found = False
    for c in range(c_lo, c_hi):
        lf = left[c]
        rt = right[c]
        v = dc[c + 1]
        side = (lf & (dc[c] <= v)) | (rt & (dc[c + 2] <= v))
        above = (lf & (du[c] <= v)) | (du[c + 1] <= v) | (rt & (du[c + 2] <= v))
        below = (lf & (dd[c] <= v)) | (dd[c + 1] <= v) | (rt & (dd[c + 2] <= v))
        a1 = (v <= cap_d) & keep[c] & ~(side | (up & above) | (dn & below))
        w = mc[c + 1]
        v = abs(w)
        side = (lf & (abs(mc[c]) <= v)) | (rt & (abs(mc[c + 2]) <= v))
        above = (lf & (abs(mu[c]) <= v)) | (abs(mu[c + 1]) <= v) | (rt & (abs(mu[c + 2]) <= v))
        below = (lf & (abs(md[c]) <= v)) | (abs(md[c + 1]) <= v) | (rt & (abs(md[c + 2]) <= v))
        a2 = (w >= 0.0) & keep[c] & ~(side | (up & above) | (dn & below))
        mask_d[c] = a1
        mask_m[c] = a2
        found |= a1 | a2
    return found


@nb.njit(cache=True, error_model="numpy")
def _row_values(s, colc, rd, rm, ax, az, qa, inv_k, pa, la, inv_km, rv, cap_lin, cap_ang, cap_m):  # pragma: no cover
    """D and m of one row from its sums `s` into the ring rows rd, rm (offset by one: the NaN padding), m carrying
    the momentum caps in its sign. A function of its own (not inlined at numba IR level): inside the streaming
    kernel LLVM left this loop scalar (its many arrays defeat the alias checks); here it vectorises, square roots
    and divisions included (measured: 52 -> 28-34 ns of CPU per pair on a 2048² tile, the same floats)."""
    n_cols = s.shape[1]
    ten = np.float32(MOMENTUM_LIN_UNIT)
    one5 = np.float32(MOMENTUM_ANG_UNIT)
    nan32 = np.float32(np.nan)
    for c in range(n_cols):
        tot, sc, ss, cs, sn = _align(s[0, c], s[1, c], s[2, c], ax, az, qa, colc[0, c], colc[1, c], colc[2, c],
                                     inv_k)
        lin = np.float32(_rms(pa, colc[3, c], s[3, c], s[4, c], s[5, c], cs, sn, inv_km))
        ang = np.float32(_rms(la, colc[4, c], s[6, c], s[7, c], s[8, c], cs, sn, inv_km))
        m = lin / ten + ang / one5
        ok = rv & (colc[5, c] > 0.0)
        caps_ok = (lin <= cap_lin) & (ang <= cap_ang) & (m <= cap_m)
        rd[c + 1] = np.float32(max(tot, 0.0) * inv_k) if ok else nan32
        rm[c + 1] = (m if caps_ok else -m) if ok else nan32


@nb.njit(nogil=True, cache=True, error_model="numpy")
def _candidate_rows(gxz, gs, gy, a_sx, a_sz, a_self, b_sx, b_sz, b_self, row_ok, col_ok, va, vb, va_self, vb_self,
                    k, km, mx, mz, row_clip, col_clip, row_frame, col_frame, caps, o0, o1, c_lo, c_hi,
                    out_idx, out_val, counts, symmetric, colc, sums, ring, flags):  # pragma: no cover
    """The streaming candidate pass over one row chunk of a computed block (local indices).

    Computes rows max(o0−1, 0)..min(o1+1, R) − 1 (the chunk's owned rows o0..o1−1 and their halo), keeping D and m in
    a rolling three-row neighbourhood, and tests the owned cells [o0, o1) × [c_lo, c_hi) for strict 8-neighbour
    minima (same clip pair, valid neighbours only; caps; trivial self-transitions excluded; the rules of
    `_minima_masks`). Candidates go to out_idx[n, kind, :] = (i, j) (global frames) and
    out_val[n, kind, :] = D, θ, x0, z0, lin, ang (the float32 values compared), force, torque (direct O(km) sums,
    θ by one atan2); counts[kind] is set to n. km = 1 is the endpoint pairing (the
    vector "sums" are then the single products of the A window's first and the B window's last frame).
    `symmetric` (corresponding pairing, see `is_symmetric`): only cells with j − i ≥ k − 1 are tested (the caller
    adds the mirrors, `with_mirrors`).

    The caller passes every buffer (`_candidate_scratch`; allocating inside would compile numba's np.empty /
    np.zeros / np.full specialisations on a fresh cache, ~0.4 s): `colc` [6, C] the per-column inputs b_sx, b_sz,
    qb = b_self − (b_sx² + b_sz²)/k, vb_self of p and L, col_ok as 0/1 (one array: one base pointer for LLVM's
    alias checks, so the row loop vectorises); `sums` [2, 3 + 3·STREAM_VECTORS, C] float64 scratch; `ring`
    [2, 3, C + 2] float32 all NaN (the D and m rows, NaN-padded); `flags` [5, C] bool: scratch masks of D and m,
    keep, and left/right (column c∓1 exists and is in c's clip)."""
    n_rows = gxz.shape[0] - k + 1
    rs = max(o0 - 1, 0)
    re = min(o1 + 1, n_rows)
    s = sums[0]
    o = sums[1]
    ring_d = ring[0]
    ring_m = ring[1]
    mask_d = flags[0]
    mask_m = flags[1]
    keep = flags[2]
    left = flags[3]
    right = flags[4]
    inv_k = 1.0 / k
    inv_km = 1.0 / km
    cap_lin = caps[1]
    cap_ang = caps[2]
    cap_m = caps[3]
    n_d = 0
    n_m = 0
    for r in range(rs, re + 1):
        if r < re:
            rv = row_ok[r]
            ax = a_sx[r]
            az = a_sz[r]
            qa = a_self[r] - (ax * ax + az * az) * inv_k
            rd = ring_d[r % 3]
            rm = ring_m[r % 3]
            if r == rs:
                _direct_sums(s, r, gxz, gs, gy, va, vb, STREAM_VECTORS, k, km)
            else:
                s, o = o, s
                _slide_sums(s, o, r, gxz, gs, gy, va, vb, STREAM_VECTORS, k, km)
            _row_values(s, colc, rd, rm, ax, az, qa, inv_k, va_self[0, r], va_self[1, r], inv_km, rv, cap_lin,
                        cap_ang, cap_m)
        rc = r - 1  # the row whose neighbourhood is now complete
        if rc < o0 or rc >= o1 or rc < rs:
            continue
        t = o if r < re else s  # row rc's sums
        rclip = row_clip[rc]
        up = rc - 1 >= rs and row_clip[rc - 1] == rclip
        dn = rc + 1 < re and row_clip[rc + 1] == rclip
        fr = row_frame[rc]
        for c in range(c_lo, c_hi):
            keep[c] = (not ((rclip == col_clip[c]) & (abs(fr - col_frame[c]) < k))
                       and (not symmetric or col_frame[c] - fr >= k - 1))
        iu = (rc - 1) % 3 if up else rc % 3
        idn = (rc + 1) % 3 if dn else rc % 3
        found = _minima_row(ring_d[iu], ring_d[rc % 3], ring_d[idn], ring_m[iu], ring_m[rc % 3], ring_m[idn],
                            up, dn, left, right, keep, caps[0], c_lo, c_hi, mask_d, mask_m)
        if not found:
            continue
        ax = a_sx[rc]
        az = a_sz[rc]
        qa = a_self[rc] - (ax * ax + az * az) * inv_k
        dc = ring_d[rc % 3]
        for c in range(c_lo, c_hi):
            if not (mask_d[c] or mask_m[c]):
                continue
            bx = b_sx[c]
            bz = b_sz[c]
            tot, sc, ss, cs, sn = _align(t[0, c], t[1, c], t[2, c], ax, az, qa, bx, bz, colc[2, c], inv_k)
            x0 = (ax - bx * cs - bz * sn) * inv_k + mx - (cs * mx + sn * mz)
            z0 = (az + bx * sn - bz * cs) * inv_k + mz - (cs * mz - sn * mx)
            lin = _rms(va_self[0, rc], colc[3, c], t[3, c], t[4, c], t[5, c], cs, sn, inv_km)
            ang = _rms(va_self[1, rc], colc[4, c], t[6, c], t[7, c], t[8, c], cs, sn, inv_km)
            theta = np.float32(math.atan2(ss, sc))
            force = np.float32(_direct_rms(va, vb, 2, rc, c, cs, sn, km))
            torque = np.float32(_direct_rms(va, vb, 3, rc, c, cs, sn, km))
            for q in range(2):
                if q == 0 and not mask_d[c] or q == 1 and not mask_m[c]:
                    continue
                n = n_d if q == 0 else n_m
                out_idx[n, q, 0] = fr
                out_idx[n, q, 1] = col_frame[c]
                row = out_val[n, q]
                row[0] = dc[c + 1]
                row[1] = theta
                row[2] = np.float32(x0)
                row[3] = np.float32(z0)
                row[4] = np.float32(lin)
                row[5] = np.float32(ang)
                row[6] = force
                row[7] = torque
                if q == 0:
                    n_d += 1
                else:
                    n_m += 1
    counts[0] = n_d
    counts[1] = n_m


AOT_KERNEL = "candidate_rows"
STREAM_KERNEL = aot.Kernel(AOT_KERNEL, _candidate_rows, (
    "gxz gs gy: f8[2]; a_sx a_sz a_self b_sx b_sz b_self: f8[1]; row_ok col_ok: ?[1]; va vb: f8[3]; "
    "va_self vb_self: f8[2]; k km: i8; mx mz: f8; row_clip col_clip row_frame col_frame: i8[1]; caps: f8[1]; "
    "o0 o1 c_lo c_hi: i8; out_idx: i8[3]; out_val: f8[3]; counts: i8[1]; symmetric: ?; colc: f8[2]; sums: f8[3]; "
    "ring: f4[3]; flags: ?[2]"))
AOT_INSTALLED = aot.INSTALLED  # written by `pip install`


def aot_cache_dir() -> str:
    """Where a process that had to compile the streaming kernel saves it for the next: beside numba's cache."""
    return aot.cache_dir()


def compile_stream_kernel(folder: str) -> str:
    """Compile the streaming pass ahead of time into `folder` (what `pip install` runs); returns the file's path."""
    return STREAM_KERNEL.compile_to(folder)


def installed_stream_kernel() -> str | None:
    """The path of the streaming kernel `pip install` compiled (`AOT_INSTALLED`) if it fits this process (its sources,
    numba, CPU: `aot.fingerprint`) and is whole, else None (then the first build compiles it)."""
    return STREAM_KERNEL.installed_path(AOT_INSTALLED)


@functools.cache
def stream_kernel():
    """The streaming pass `_candidate_rows` as machine code (`mgcore.database.aot`): the installed file, or the one a
    previous process saved, or compiled now and saved; numba's JIT dispatcher only if that fails (with a warning).
    Memoised: one load per process."""
    try:
        return STREAM_KERNEL.native(AOT_INSTALLED)
    except Exception as exc:  # noqa: BLE001 (numba internals moved, no libm symbol, ...): the JIT still works
        import warnings

        warnings.warn(f"mg: the ahead-of-time streaming kernel is unavailable ({exc}); using numba's JIT",
                      RuntimeWarning, stacklevel=2)
        return _candidate_rows


@nb.njit(nogil=True, cache=True, error_model="numpy")
def _dense_rows(gxz, gs, gy, a_sx, a_sz, a_self, b_sx, b_sz, b_self, row_ok, col_ok, va, vb, va_self, vb_self,
                k, km, mx, mz, r0, r1, out):  # pragma: no cover
    """Every field of rows r0..r1−1 (local) of a block into out[8, R, C] (float32, NaN where invalid)."""
    n_cols = gxz.shape[1] - k + 1
    nsum = 3 + 3 * 4
    s = np.empty((nsum, n_cols))
    o = np.empty((nsum, n_cols))
    inv_k = 1.0 / k
    inv_km = 1.0 / km
    nan32 = np.float32(np.nan)
    qb = np.empty(n_cols)
    for c in range(n_cols):
        qb[c] = b_self[c] - (b_sx[c] * b_sx[c] + b_sz[c] * b_sz[c]) * inv_k
    for r in range(r0, r1):
        if r == r0:
            _direct_sums(s, r, gxz, gs, gy, va, vb, 4, k, km)
        else:
            s, o = o, s
            _slide_sums(s, o, r, gxz, gs, gy, va, vb, 4, k, km)
        rv = row_ok[r]
        ax = a_sx[r]
        az = a_sz[r]
        qa = a_self[r] - (ax * ax + az * az) * inv_k
        for c in range(n_cols):
            bx = b_sx[c]
            bz = b_sz[c]
            tot, sc, ss, cs, sn = _align(s[0, c], s[1, c], s[2, c], ax, az, qa, bx, bz, qb[c], inv_k)
            ok = rv and col_ok[c]
            out[0, r, c] = np.float32(max(tot, 0.0) * inv_k) if ok else nan32
            out[1, r, c] = np.float32(_atan2(ss, sc)) if ok else nan32
            out[2, r, c] = np.float32((ax - bx * cs - bz * sn) * inv_k + mx - (cs * mx + sn * mz)) if ok else nan32
            out[3, r, c] = np.float32((az + bx * sn - bz * cs) * inv_k + mz - (cs * mz - sn * mx)) if ok else nan32
            for q in range(4):
                x = 3 + 3 * q
                v = _rms(va_self[q, r], vb_self[q, c], s[x, c], s[x + 1, c], s[x + 2, c], cs, sn, inv_km)
                out[4 + q, r, c] = np.float32(v) if ok else nan32


@nb.njit(parallel=True, fastmath=False, cache=True)
def _minima_masks(d, lin, ang, cap_d, cap_lin, cap_ang, cap_m, row_clip, col_clip, row_frame, col_frame, k,
                  r_lo, r_hi, c_lo, c_hi):  # pragma: no cover
    """Strict 8-neighbour local minima over cells [r_lo, r_hi) × [c_lo, c_hi) of dense fields: of D (first mask) and
    of m = lin/10 + ang/1.5 in float32 (second mask), with the rules of the streaming pass `_candidate_rows`.

    Neighbours are compared only when valid (not NaN) and in the same clip pair (same row clip and same column
    clip): a minimum on the valid-region edge is compared with its valid neighbours only. A minimum must also pass
    the caps (D ≤ cap_d; lin ≤ cap_lin, ang ≤ cap_ang and m ≤ cap_m) and not be a trivial self-transition (same
    clip, |i − j| < k). Trivial pairs still count as neighbours.
    """
    n_rows, n_cols = d.shape
    w = c_hi - c_lo
    mask_d = np.zeros((r_hi - r_lo, w), np.bool_)
    mask_m = np.zeros((r_hi - r_lo, w), np.bool_)
    left = np.zeros(n_cols, np.bool_)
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
            keep = not ((rc == col_clip[c]) & (abs(fr - col_frame[c]) < k))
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


def _blas_single_threaded() -> None:
    """Make numpy's OpenBLAS single-threaded in the calling thread (`openblas_set_num_threads_local`, OpenBLAS ≥
    0.3.27), when that BLAS is loaded; else nothing. The tile pass runs its Gram GEMMs on its own worker threads,
    one chunk each: a multi-threaded BLAS there would oversubscribe the cores, and its idle threads spin while
    the kernels run (measured: ~15 ns of CPU per pair)."""
    if not _BLAS_LOCAL:
        import ctypes
        import glob

        fn = None
        libs = os.path.join(os.path.dirname(os.path.dirname(np.__file__)), "numpy.libs")
        for path in sorted(glob.glob(os.path.join(libs, "*openblas*"))):
            try:
                fn = getattr(ctypes.CDLL(path), "openblas_set_num_threads_local", None)
            except OSError:
                fn = None
            if fn is not None:
                fn.argtypes = [ctypes.c_int]
                break
        _BLAS_LOCAL.append(fn)
    if _BLAS_LOCAL[0] is not None:
        _BLAS_LOCAL[0](1)


_BLAS_LOCAL: list = []  # memo of the BLAS entry point (a library handle, like a module import)


class Workspace:
    """Reusable buffers and the worker threads (`threads`, default numba's thread count) of a build. Fresh memory is
    slow to fault in, so a build allocates its buffers once, at their first use, instead of per tile: the Grams of a
    whole block (`gram_views`, dense blocks), each worker thread's chunk Grams (`thread_grams`) and the candidate
    outputs. `close()` stops the threads."""

    def __init__(self, window: int, threads: int | None = None):
        self.window = window
        self._grams = [np.empty(0) for _ in range(3)]
        self._thread_grams: dict[int, list[np.ndarray]] = {}
        self._slots = 0
        self._idx = self._val = None
        self.threads = max(1, nb.get_num_threads() if threads is None else int(threads))
        self._pool = None

    def gram_views(self, rows: int, cols: int) -> list[np.ndarray]:
        """Three C-contiguous [rows, cols] float64 views (rows, cols include the k−1 window overhang)."""
        if rows * cols > self._grams[0].shape[0]:
            self._grams = [np.empty(rows * cols) for _ in range(3)]
        return [g[:rows * cols].reshape(rows, cols) for g in self._grams]

    def thread_grams(self, rows: int, cols: int) -> list[np.ndarray]:
        """`gram_views` of the calling worker thread (each thread computes its own chunk's Grams)."""
        import threading

        key = threading.get_ident()
        bufs = self._thread_grams.get(key)
        if bufs is None or rows * cols > bufs[0].shape[0]:
            bufs = self._thread_grams[key] = [np.empty(rows * cols) for _ in range(3)]
        return [g[:rows * cols].reshape(rows, cols) for g in bufs]

    def candidate_buffers(self, slots: int) -> tuple[np.ndarray, np.ndarray]:
        """([slots, 2, 2] int64 (i, j), [slots, 2, 8] float64 values), one column per kind, so a chunk's slice of
        slots is C-contiguous; untouched slots cost no memory."""
        if slots > self._slots:
            self._slots = slots
            self._idx = np.empty((slots, 2, 2), np.int64)
            self._val = np.empty((slots, 2, _STREAM_VALUES))
        return self._idx, self._val

    def map(self, fn, items: list) -> list:
        """fn(item) for every item on the workspace's worker threads (kernels and BLAS release the GIL), in
        order. Always on the workers, also with one thread, so every chunk runs with the same BLAS settings."""
        if self._pool is None:
            self._pool = ThreadPoolExecutor(max_workers=self.threads, initializer=_blas_single_threaded)
        return list(self._pool.map(fn, items))

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None

    def __del__(self):
        pool = getattr(self, "_pool", None)
        if pool is not None:
            pool.shutdown(wait=False)


def _threads() -> int:
    return max(1, nb.get_num_threads())


def _map_chunks(fn, chunks: list) -> list:
    """fn(chunk) for every chunk, on up to numba's thread count (the kernels release the GIL), results in order."""
    if len(chunks) == 1 or _threads() == 1:
        return [fn(c) for c in chunks]
    with ThreadPoolExecutor(max_workers=min(_threads(), len(chunks))) as pool:
        return list(pool.map(fn, chunks))


def gram_blocks(inp: KernelInputs, rows: tuple[int, int], cols: tuple[int, int], workspace: Workspace | None):
    """The three float64 Gram blocks of computed rows × cols (with the k−1 overhang), in `workspace`'s buffers:
    the GEMM floor of a tile (public for benchmarks)."""
    k = inp.window
    shape = (rows[1] - rows[0], cols[1] - cols[0])
    if workspace is None:
        workspace = Workspace(k)
    gxz, gs, gy = workspace.gram_views(shape[0] + k - 1, shape[1] + k - 1)
    ar = slice(rows[0], rows[1] + k - 1)
    bc = slice(cols[0], cols[1] + k - 1)
    np.matmul(inp.a_xz[ar], inp.b_xz[bc].T, out=gxz)
    np.matmul(inp.a_xz[ar], inp.b_zx[bc].T, out=gs)
    np.matmul(inp.a_y[ar], inp.b_y[bc].T, out=gy)
    return (gxz, gs, gy), workspace


def _block_args(inp: KernelInputs, rows: tuple[int, int], cols: tuple[int, int], grams) -> tuple:
    i0, i1 = rows
    j0, j1 = cols
    km = inp.vec_window
    return (*grams, inp.a_sx[i0:i1], inp.a_sz[i0:i1], inp.a_self[i0:i1], inp.b_sx[j0:j1], inp.b_sz[j0:j1],
            inp.b_self[j0:j1], inp.row_valid[i0:i1], inp.col_valid[j0:j1],
            np.ascontiguousarray(inp.va[:, :, i0:i1 + km - 1]), np.ascontiguousarray(inp.vb[:, :, j0:j1 + km - 1]),
            np.ascontiguousarray(inp.va_self[:, i0:i1]), np.ascontiguousarray(inp.vb_self[:, j0:j1]),
            inp.window, km, inp.mx, inp.mz)


def compute_block(inp: KernelInputs, rows: tuple[int, int], cols: tuple[int, int],
                  out: dict[str, np.ndarray] | None = None, workspace: Workspace | None = None
                  ) -> dict[str, np.ndarray]:
    """Dense fields for pairs rows[0] ≤ i < rows[1], cols[0] ≤ j < cols[1] (global frame indices), on demand.

    Returns (or fills `out`) float32 arrays [R, C] keyed by FIELDS, NaN where invalid. Large blocks are computed in
    row strips (`tiling.dense_row_blocks`) so the Gram workspace stays bounded.
    """
    i0, i1 = int(rows[0]), int(rows[1])
    j0, j1 = int(cols[0]), int(cols[1])
    if not (0 <= i0 <= i1 <= inp.n_frames and 0 <= j0 <= j1 <= inp.n_frames):
        raise ValueError(f"block rows {rows} cols {cols} outside 0..{inp.n_frames}")
    shape = (i1 - i0, j1 - j0)
    strips = tiling.dense_row_blocks((i0, i1), (j0, j1), inp.window) if shape[0] and shape[1] else []
    stack = None if len(strips) == 1 else np.empty((len(FIELDS),) + shape, np.float32)
    for s0, s1 in strips:
        grams, workspace = gram_blocks(inp, (s0, s1), (j0, j1), workspace)
        args = _block_args(inp, (s0, s1), (j0, j1), grams)
        part = np.empty((len(FIELDS), s1 - s0, shape[1]), np.float32)
        # Fixed row chunks (tiling.row_chunks), each writing its own rows: the same floats on any thread count.
        _map_chunks(lambda ch, args=args, part=part: _dense_rows(*args, ch[0], ch[1], part),
                    tiling.row_chunks(s1 - s0, inp.window))
        if stack is None:
            stack = part
        else:
            stack[:, s0 - i0:s1 - i0] = part
    if stack is None:
        stack = np.empty((len(FIELDS),) + shape, np.float32)
    fields = {f: stack[q] for q, f in enumerate(FIELDS)}
    if out is None:
        return fields
    for f in FIELDS:
        out[f][...] = fields[f]
    return out


def extract_candidates(fields: dict[str, np.ndarray], inp: KernelInputs, rows: tuple[int, int],
                       cols: tuple[int, int], inner_rows: tuple[int, int], inner_cols: tuple[int, int],
                       caps: dict[str, float] | None = None) -> dict[str, CandidateTable]:
    """Candidates whose pair lies in inner_rows × inner_cols, from dense `fields` covering rows × cols (global
    ranges; the outer ranges must include every neighbour of the inner ones that exists in the matrix)."""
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


def _caps_vector(caps: dict[str, float]) -> np.ndarray:
    return np.array([caps["D"], caps["lin"], caps["ang"], caps.get("m", np.inf)], np.float64)


def is_symmetric(inp: KernelInputs) -> bool:
    """Whether the database is symmetric under the mirror (i, j) → (j − k + 1, i + k − 1), which swaps the A and B
    windows: D, lin, ang, force and torque are unchanged (the alignment of B onto A, inverted, aligns A onto B, and
    |a − R b| = |R⁻¹a − b|), so are validity and the 8-neighbourhood, so the candidates are mirror-symmetric up to
    the trivial-pair exclusion, which is tested per pair. Holds for corresponding pairing; the endpoint pairing
    compares frames that do not swap (the first of A with the last of B)."""
    return inp.vec_window == inp.window


def _column_inputs(inp: KernelInputs, cols: tuple[int, int], col_clip: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The streaming pass's per-column inputs of computed columns `cols`: `colc` [6, C] (see `_candidate_rows`; qb
    in the kernel's operation order, so the same floats) and [2, C] bool left/right clip neighbours."""
    j0, j1 = cols
    bsx, bsz = inp.b_sx[j0:j1], inp.b_sz[j0:j1]
    qb = inp.b_self[j0:j1] - (bsx * bsx + bsz * bsz) * (1.0 / inp.window)
    colc = np.ascontiguousarray(np.stack([bsx, bsz, qb, inp.vb_self[0, j0:j1], inp.vb_self[1, j0:j1],
                                          inp.col_valid[j0:j1].astype(np.float64)]))
    side = np.zeros((2, j1 - j0), np.bool_)
    side[0, 1:] = col_clip[1:] == col_clip[:-1]  # left: column c−1 is in c's clip
    side[1, :-1] = side[0, 1:]  # right
    return colc, side


def _candidate_scratch(side: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One chunk's scratch buffers for `_candidate_rows`: sums, the NaN ring, flags (left/right from `side`)."""
    n_cols = side.shape[1]
    sums = np.empty((2, 3 + 3 * STREAM_VECTORS, n_cols))
    ring = np.full((2, 3, n_cols + 2), np.nan, np.float32)
    flags = np.zeros((5, n_cols), np.bool_)
    flags[3:] = side
    return sums, ring, flags


def block_candidates(inp: KernelInputs, rows: tuple[int, int], cols: tuple[int, int],
                     caps: dict[str, float] | None = None, workspace: Workspace | None = None,
                     ) -> dict[str, CandidateTable]:
    """Candidates owned by the tile rows × cols (the unit of work of every backend; see `mgcore.database.tiling`).

    Streams the tile with its one-pair halo (`tiling.with_halo`), so every minimum test sees all 8 neighbours. Each
    pair is owned by exactly one tile, so tiles that cover the matrix merge by concatenation (`merge_candidates`).
    With a symmetric database (`is_symmetric`) a tile tests only its pairs on or above the mirror line j − i = k − 1
    and also returns their mirrors (which may lie in other tiles); `tiling.plan_tiles(symmetric=True)` then leaves
    out the tiles below the line: half the work.
    """
    caps = {**DEFAULT_CAPS, **(caps or {})}
    tile = tiling.with_halo(rows, cols, inp.n_frames)
    if tile.n_pairs == 0:
        return {kind: CandidateTable.empty() for kind in CANDIDATE_KINDS}
    hr, hc = tile.computed_rows, tile.computed_cols
    n_r, n_c = tile.computed_shape
    k = inp.window
    own = workspace is None
    if own:
        workspace = Workspace(k)
    rclip = inp.clip_index[hr[0]:hr[1]]
    cclip = inp.clip_index[hc[0]:hc[1]]
    rframe = np.arange(hr[0], hr[1], dtype=np.int64)
    cframe = np.arange(hc[0], hc[1], dtype=np.int64)
    lo_r, hi_r = rows[0] - hr[0], rows[1] - hr[0]
    lo_c, hi_c = cols[0] - hc[0], cols[1] - hc[0]
    chunks = [(max(a0, lo_r), min(a1, hi_r)) for a0, a1 in tiling.row_chunks(n_r, k)]
    chunks = [c for c in chunks if c[0] < c[1]]
    ci = inp.clip_index
    col_clips = int(ci[cols[1] - 1] - ci[cols[0]] + 1)
    row_clips = [int(ci[hr[0] + c1 - 1] - ci[hr[0] + c0] + 1) for c0, c1 in chunks]
    symmetric = is_symmetric(inp)
    offsets = np.cumsum([0] + [tiling.candidate_buffer_slots(c1 - c0, hi_c - lo_c, nc, col_clips)
                               for (c0, c1), nc in zip(chunks, row_clips)])
    idx, val = workspace.candidate_buffers(int(offsets[-1]))
    counts = np.zeros((len(chunks), 2), np.int64)
    capv = _caps_vector(caps)
    first = [max(c0 - 1, 0) for c0, _ in chunks]  # each chunk computes its owned rows and a one-row halo
    bc = slice(hc[0], hc[1] + k - 1)
    b_xz_t, b_zx_t, b_y_t = inp.b_xz[bc].T, inp.b_zx[bc].T, inp.b_y[bc].T
    colc, side = _column_inputs(inp, hc, cclip)
    kernel = stream_kernel()

    def run(n):
        """One chunk on a worker thread: its own Gram rows (single-threaded BLAS), then the streaming pass."""
        c0, c1 = chunks[n]
        r0, r1 = first[n], min(c1 + 1, n_r)
        g0, g1 = hr[0] + r0, hr[0] + r1
        # Symmetric: row g tests columns j ≥ g + k − 1 and reads its neighbours' from j − 1, so no row of the chunk
        # reads a column left of g0 + k − 3; the chunk computes from there (a diagonal tile's lower left is left out,
        # Grams included). The cells it needs keep their floats: each of their diagonals still starts at row r0.
        e0 = max(g0 - hc[0] + k - 3, 0) if symmetric else 0
        if e0 >= hi_c:
            return
        grams = workspace.thread_grams(r1 - r0 + k - 1, n_c - e0 + k - 1)
        ar = slice(g0, g1 + k - 1)
        np.matmul(inp.a_xz[ar], b_xz_t[:, e0:], out=grams[0])
        np.matmul(inp.a_xz[ar], b_zx_t[:, e0:], out=grams[1])
        np.matmul(inp.a_y[ar], b_y_t[:, e0:], out=grams[2])
        args = _block_args(inp, (g0, g1), (hc[0] + e0, hc[1]), grams)
        s0, s1 = offsets[n], offsets[n + 1]
        kernel(*args, rclip[r0:r1], cclip[e0:], rframe[r0:r1], cframe[e0:], capv, c0 - r0, c1 - r0,
               max(lo_c - e0, 0), hi_c - e0, idx[s0:s1], val[s0:s1], counts[n], symmetric,
               np.ascontiguousarray(colc[:, e0:]), *_candidate_scratch(side[:, e0:]))  # no copy at e0 = 0

    try:
        workspace.map(run, list(range(len(chunks))))
    finally:
        if own:
            workspace.close()
    tables = {}
    for q, kind in enumerate(CANDIDATE_KINDS):
        parts_a, parts_b, parts_v = [], [], []
        for n in range(len(chunks)):
            pairs = idx[offsets[n]:offsets[n] + counts[n, q], q]
            parts_a.append(pairs[:, 0].copy())
            parts_b.append(pairs[:, 1].copy())
            parts_v.append(val[offsets[n]:offsets[n] + counts[n, q], q])
        vals = np.concatenate(parts_v)
        table = CandidateTable(np.concatenate(parts_a), np.concatenate(parts_b),
                               *(vals[:, f].copy() for f in range(_STREAM_VALUES)))
        tables[kind] = with_mirrors(table, inp) if symmetric else table
    return tables


def with_mirrors(table: CandidateTable, inp: KernelInputs) -> CandidateTable:
    """`table` (candidates on or above the mirror line j − i = k − 1 of a symmetric database) plus the mirror
    (j − k + 1, i + k − 1) of each one strictly above it: the same two windows with B aligned onto A the other way,
    so D, lin, ang, force and torque are the same, θ → −θ and the translation t → −R_y(−θ)·t (from the stored
    float32 θ, x0, z0: within float32 rounding of a direct evaluation). A mirror that is a trivial self-transition
    (same clip, |i − j| < k) is dropped, as the minima rules drop it. Every backend uses this."""
    k = inp.window
    ma, mb = table.b - k + 1, table.a + k - 1
    keep = (table.b - table.a > k - 1) & ~((inp.clip_index[table.a] == inp.clip_index[table.b])
                                           & (np.abs(ma - mb) < k))
    th, x0, z0 = table.theta[keep], table.x0[keep], table.z0[keep]
    cs, sn = np.cos(th), np.sin(th)
    mirror = {**{name: getattr(table, name)[keep] for name in FIELDS}, "theta": -th,
              "x0": (-(cs * x0 - sn * z0)).astype(np.float32).astype(np.float64),
              "z0": (-(sn * x0 + cs * z0)).astype(np.float32).astype(np.float64)}
    return CandidateTable(np.concatenate([table.a, ma[keep]]), np.concatenate([table.b, mb[keep]]),
                          *(np.concatenate([getattr(table, name), mirror[name]]) for name in FIELDS))


def merge_candidates(parts: list[dict[str, CandidateTable]]) -> dict[str, CandidateTable]:
    """Concatenate per-tile candidate tables (tiles must cover the matrix without overlap), sorted by (a, b)."""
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


# ----------------------------------------------------------------------------------------------------------------
# Whole database


def point_cloud_weights(group, weights: str = "uniform", body=None) -> np.ndarray:
    """[P] weights of the point-cloud joints (ROOT/JOINT, not End Sites): uniform, or body segment masses."""
    n_points = int(np.count_nonzero(group.joint_mask))
    if weights == "uniform":
        return np.ones(n_points)
    if weights == "mass":
        from mgcore.physics.body import build_body, joint_weights

        if body is None:
            body = build_body(group.skeleton)
        w = np.asarray(joint_weights(body, group.skeleton), dtype=np.float64)
        if w.shape[0] == group.joint_mask.shape[0]:
            w = w[group.joint_mask]
        if w.shape[0] != n_points or not w.sum() > 0:
            raise ValueError(f"joint_weights gave {w.shape[0]} weights for {n_points} point-cloud joints")
        return w
    raise ValueError(f"weights must be 'uniform' or 'mass', got {weights!r}")


CANDIDATE_BYTES = 128  # per candidate while building: compact parts (48 B) + float64 table (80 B)


class CandidateAccumulator:
    """Collects per-tile candidates compactly (int32 indices, float32 fields) within a memory budget.

    When a kind's count passes `limit`, only its smallest values (D, or m = lin/10 + ang/1.5) are kept — 80% of the
    limit — and the kind's cap becomes that cut (caps "D" or "m"), applied to later tiles too; the tightened caps
    are recorded in the database (and so in the cache manifest). Fed the same tiles in the same order, it makes the
    same cuts (every backend feeds it the `tiling` plan's tiles in order).
    """

    def __init__(self, caps: dict[str, float], limit: int):
        self.caps = dict(caps)
        self.limit = max(1000, int(limit))
        self.parts: dict[str, list[dict[str, np.ndarray]]] = {k: [] for k in CANDIDATE_KINDS}
        self.count = dict.fromkeys(CANDIDATE_KINDS, 0)

    @classmethod
    def for_plan(cls, inp: KernelInputs, caps: dict[str, float], plan: tiling.TilingPlan) -> CandidateAccumulator:
        """The accumulator with what is left of the plan's budget after one tile's working set and the inputs."""
        spare = plan.max_memory_bytes - plan.workspace_bytes - inp.nbytes()
        return cls(caps, spare / CANDIDATE_BYTES / len(CANDIDATE_KINDS))

    @staticmethod
    def _value(kind: str, part: dict[str, np.ndarray]) -> np.ndarray:
        if kind == "pointcloud":
            return part["D"]
        return momentum_distance(part["lin"], part["ang"])  # float32, exactly as the kernels compute it

    def add(self, tables: dict[str, CandidateTable]) -> None:
        """Add one tile's tables (found with caps at least as loose as the current ones; see `restrict`)."""
        for kind, t in restrict_to_caps(tables, self.caps).items():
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


def restrict_to_caps(tables: dict[str, CandidateTable], caps: dict[str, float]) -> dict[str, CandidateTable]:
    """The candidates of `tables` (found with caps at least as loose as `caps`) that pass `caps`, compared exactly
    as the kernels compare them: float32 fields against float64 caps, m = lin/10 + ang/1.5 in float32. The
    local-minimum test does not depend on the caps, so this equals extracting with `caps` in the first place."""
    out = {}
    for kind, t in tables.items():
        if kind == "pointcloud":
            keep = t.D <= caps["D"]
        else:
            m = momentum_distance(t.lin.astype(np.float32), t.ang.astype(np.float32)).astype(np.float64)
            keep = (t.lin <= caps["lin"]) & (t.ang <= caps["ang"]) & (m <= caps.get("m", np.inf))
        out[kind] = t if keep.all() else t.select(keep)
    return out


def build_from_arrays(positions_m, weights, clip_ranges, window: int, linear, angular, *, force=None, torque=None,
                      momentum_pairing: str = DEFAULT_PAIRING, max_memory_bytes: float = 2e9,
                      caps: dict[str, float] | None = None, progress: Callable[[int, int], None] | None = None,
                      block: int | None = None, dense: bool = False) -> GroupDatabase:
    """The database from raw arrays (see `prepare_kernel`). `progress(pairs_done, pairs_total)` after each tile.

    Candidates come from the streaming pass over the `tiling.plan_tiles` plan (`block` = tile side), kept within
    `max_memory_bytes` (`CandidateAccumulator`; the caps record any cut). `dense=True` also keeps every field as
    [N, N] float32 matrices (tests and benchmarks; the candidates still come from the streaming pass).
    """
    t0 = time.perf_counter()
    caps = {**DEFAULT_CAPS, **(caps or {})}
    inp = prepare_kernel(positions_m, weights, clip_ranges, window, linear, angular, force=force, torque=torque,
                         pairing=momentum_pairing)
    n = inp.n_frames
    plan = tiling.plan_tiles(n, inp.window, max_memory_bytes, block, symmetric=is_symmetric(inp))
    acc = CandidateAccumulator.for_plan(inp, caps, plan)
    workspace = Workspace(inp.window)
    done = 0
    try:
        for tile in plan.tiles:  # a loop over tiles (a handful), never over pairs
            acc.add(block_candidates(inp, tile.rows, tile.cols, acc.caps, workspace=workspace))
            done += tile.n_pairs
            if progress is not None:
                progress(plan.covered(done), n * n)
    finally:
        workspace.close()
    del workspace
    mats = None
    if dense:
        mats = compute_block(inp, (0, n), (0, n))
    return finish_database(inp, acc, t0, positions_m, weights, dense=mats)


def build_database(group, momentum, *, window: int | None = None, weights: str = "uniform", body=None,
                   max_memory_bytes: float = 2e9, progress: Callable[[int, int], None] | None = None,
                   caps: dict[str, float] | None = None, momentum_pairing: str = DEFAULT_PAIRING,
                   dense: bool = False) -> GroupDatabase:
    """The distance database of a `MotionGroup` with its `Momentum` (mgcore.physics.body.compute_momentum; its grf_n and
    torque_n_m give the force and torque distances).

    `window` defaults to the frame count nearest 1/3 s at the group's fps; `weights` is "uniform" or "mass"
    (segment masses via mgcore.physics.body.joint_weights, `body` from build_body); `momentum_pairing` "corresponding"
    (METHOD.md §6, default) or "endpoints" (the report's reading).
    """
    k = default_window(group.fps) if window is None else int(window)
    w = point_cloud_weights(group, weights, body)
    positions = group.world_pos_m[:, group.joint_mask]
    db = build_from_arrays(positions, w, group.clip_ranges, k, momentum.linear, momentum.angular,
                           force=getattr(momentum, "grf_n", None), torque=getattr(momentum, "torque_n_m", None),
                           momentum_pairing=momentum_pairing, max_memory_bytes=max_memory_bytes, caps=caps,
                           progress=progress, dense=dense)
    db.weights = weights
    db.group_id = int(group.id)
    return db


def dense_fields(group, momentum, *, window: int | None = None, weights: str = "uniform", body=None,
                 momentum_pairing: str = DEFAULT_PAIRING, rows: tuple[int, int] | None = None,
                 cols: tuple[int, int] | None = None) -> dict[str, np.ndarray]:
    """Dense float32 fields [R, C] keyed by FIELDS (D m², theta rad, x0/z0 m, lin kg·m/s, ang kg·m²/s, force N,
    torque N·m; NaN where the pair is invalid) of a group on demand: pairs rows × cols (default all × all, global
    frame indices). Same parameters and values as `build_database`'s candidates. Memory: 32 bytes per pair (use it
    for groups up to ~5k frames, or blocks); ~30 ns of CPU per pair."""
    k = default_window(group.fps) if window is None else int(window)
    w = point_cloud_weights(group, weights, body)
    inp = prepare_kernel(group.world_pos_m[:, group.joint_mask], w, group.clip_ranges, k, momentum.linear,
                         momentum.angular, force=getattr(momentum, "grf_n", None),
                         torque=getattr(momentum, "torque_n_m", None), pairing=momentum_pairing)
    n = inp.n_frames
    return compute_block(inp, rows or (0, n), cols or (0, n))


def finish_database(inp: KernelInputs, acc: CandidateAccumulator, t0: float, positions_m=None, weights=None, *,
                    dense: dict[str, np.ndarray] | None = None) -> GroupDatabase:
    """The GroupDatabase of a finished build (single-process, Dask or GPU): the candidates the accumulator kept
    (with the caps its budget tightened) and the per-frame inputs for on-demand fields."""
    frame_inputs = None
    if positions_m is not None:
        vectors = np.stack([inp.vectors(q) for q in range(4)])
        w = np.asarray(weights, np.float64).reshape(-1)
        frame_inputs = FrameInputs(np.ascontiguousarray(positions_m, np.float64), w, vectors)
    return GroupDatabase(window=inp.window, n_frames=inp.n_frames, clip_ranges=inp.clip_ranges, dense=dense,
                         candidates=acc.tables(), caps=acc.caps, seconds=time.perf_counter() - t0,
                         momentum_pairing=inp.pairing, frame_inputs=frame_inputs, _kernel_inputs=inp)


# ----------------------------------------------------------------------------------------------------------------
# Per-pair reference


def pair_distance(positions_m, weights, clip_ranges, window: int, linear, angular, i: int, j: int, *, force=None,
                  torque=None, pairing: str = DEFAULT_PAIRING) -> dict | None:
    """One pair, computed directly from its two windows in float64 (the reference the kernels are tested against,
    and what `mg distance` prints). Returns None when the pair is invalid (a window leaves its clip). The force and
    torque entries are None when `force` / `torque` [F, 3] are not given."""
    check_pairing(pairing)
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

    def vector_distance(v):
        if v is None:
            return None
        v = np.asarray(v, dtype=np.float64)
        if pairing == "endpoints":
            return float(np.linalg.norm(v[i] - rot @ v[j]))
        diff = v[i:i + k] - v[j - k + 1:j + 1] @ rot.T
        return float(math.sqrt(np.sum(diff * diff) / k))

    return {"D": d, "theta": theta, "x0": x0, "z0": z0, "lin": vector_distance(linear),
            "ang": vector_distance(angular), "force": vector_distance(force), "torque": vector_distance(torque)}
