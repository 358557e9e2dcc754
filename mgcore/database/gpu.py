"""The distance-database tile kernel on PyTorch tensors: CUDA GPUs, or the CPU for tests (issue #9).

It computes what `mgcore.database.distance.compute_block` / `block_candidates` compute, from the same `KernelInputs` and
the same `mgcore.database.tiling` plan, with the same formulas in the same float64 order, rounded to the same float32
fields; only the k-long diagonal sums differ in summation order. The CPU path slides them down each row; here each
window sum is one GEMM over "unfolded" windows: row i of A_win holds the k frames i..i+k−1 of the row-side Gram factor
side by side, so (A_win · B_winᵀ)[i, j] = Σ_t Σ_q a[i+t, q] b[j+t, q], the sum the CPU kernel slides. The
corresponding-frame vector distances (p, L, F, τ) are the same kind of sum over per-frame 3-vectors. GEMM is what a GPU
does best, and it needs no sequential recurrence. Local minima use the same rules as the CPU streaming pass (strict
8-neighbour minima within each clip pair, caps, trivial self-transitions excluded), evaluated as 8 shifted comparisons
on the device, so only candidates travel back to the host.

torch is optional (the `gpu` extra): nothing here imports it at module import time; `resolve_device` says clearly why
a device cannot be used.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from mgcore.database import tiling
from mgcore.database.distance import (
    CANDIDATE_KINDS,
    DEFAULT_CAPS,
    DEFAULT_PAIRING,
    FIELDS,
    MOMENTUM_ANG_UNIT,
    MOMENTUM_LIN_UNIT,
    VECTOR_FIELDS,
    CandidateAccumulator,
    CandidateTable,
    GroupDatabase,
    KernelInputs,
    default_window,
    finish_database,
    is_symmetric,
    point_cloud_weights,
    prepare_kernel,
    with_mirrors,
)

DEVICES_HELP = "cpu (numba, the default) or cuda / cuda:N (PyTorch on a CUDA GPU)"


class DeviceUnavailableError(RuntimeError):
    """The requested compute device cannot be used; the message says why and what to install."""


def _import_torch():
    try:
        import torch
    except ImportError:
        return None
    return torch


def normalize_device(device: str) -> str:
    """The canonical name of `device` ("cpu", "torch-cpu", "cuda:N"; "cuda" means "cuda:0") without importing
    torch; ValueError for an unknown name. "torch-cpu" runs the torch kernel on the CPU (tests, debugging)."""
    name = str(device).strip().lower()
    if name in ("cpu", "torch-cpu"):
        return name
    if name == "cuda":
        return "cuda:0"
    if name.startswith("cuda:") and name[5:].isdigit():
        return name
    raise ValueError(f"unknown device {device!r}; use {DEVICES_HELP}")


def resolve_device(device: str) -> str:
    """`normalize_device`, then check that this process can use it: DeviceUnavailableError, saying why, when torch
    or a CUDA device is missing."""
    name = normalize_device(device)
    if name == "cpu":
        return name
    torch = _import_torch()
    if torch is None:
        need = "PyTorch" if name == "torch-cpu" else "PyTorch with CUDA"
        raise DeviceUnavailableError(f"device {device!r} needs {need}, which is not installed "
                                     "(pip install 'mg[gpu]'; for a GPU, the CUDA build of torch for your driver)")
    if name == "torch-cpu":
        return name
    if not torch.cuda.is_available():
        build = "a CPU-only build" if torch.version.cuda is None else f"built for CUDA {torch.version.cuda}"
        raise DeviceUnavailableError(f"device {device!r}: no CUDA GPU is available (torch {torch.__version__}, "
                                     f"{build}; torch.cuda.is_available() is False)")
    index = int(name[5:])
    if index >= torch.cuda.device_count():
        raise DeviceUnavailableError(f"device {device!r}: only {torch.cuda.device_count()} CUDA device(s) present")
    return name


def _torch_device(name: str):
    torch = _import_torch()
    return torch.device("cpu" if name == "torch-cpu" else name)


class TorchBlockKernel:
    """`compute_block` and `block_candidates` for one `KernelInputs` on a torch device.

    Only the slices a block needs are copied to the device, block by block ((R + C)·(k+1) small rows), so a
    distributed worker never holds the whole input on its GPU.
    """

    def __init__(self, inp: KernelInputs, device: str = "cuda"):
        name = resolve_device(device)
        if name == "cpu":
            raise ValueError("TorchBlockKernel needs a torch device ('cuda', 'cuda:N' or 'torch-cpu')")
        self.torch = _import_torch()
        self.inp = inp
        self.device = _torch_device(name)
        t = self.torch
        # 0-dim float32 device tensors, not Python floats: the CPU kernel computes m = lin/10 + ang/1.5 in float32,
        # and CUDA divides by a CPU scalar as a multiply by its reciprocal, which can round differently.
        self._lin_unit = t.tensor(MOMENTUM_LIN_UNIT, dtype=t.float32, device=self.device)
        self._ang_unit = t.tensor(MOMENTUM_ANG_UNIT, dtype=t.float32, device=self.device)

    def _dev(self, array, dtype=None):
        t = self.torch
        return t.as_tensor(np.ascontiguousarray(array), device=self.device, dtype=dtype)

    def _windows(self, factor: np.ndarray, start: int, count: int, k: int | None = None):
        """[count, Q·k] float64: row r holds factor rows start+r .. start+r+k−1 (the padded window of pair r)."""
        k = self.inp.window if k is None else k
        x = self._dev(factor[start:start + count + k - 1])
        return x.unfold(0, k, 1).reshape(count, -1)  # [count, Q, k] → [count, Q·k], same order on both sides

    def fields(self, rows: tuple[int, int], cols: tuple[int, int]) -> dict:
        """Float32 device tensors [R, C] keyed by FIELDS for pairs rows × cols (global frame ranges), NaN where the
        pair is invalid; the same values as `distance.compute_block` up to float64 summation order."""
        inp = self.inp
        t = self.torch
        i0, i1 = int(rows[0]), int(rows[1])
        j0, j1 = int(cols[0]), int(cols[1])
        if not (0 <= i0 <= i1 <= inp.n_frames and 0 <= j0 <= j1 <= inp.n_frames):
            raise ValueError(f"block rows {rows} cols {cols} outside 0..{inp.n_frames}")
        n_r, n_c = i1 - i0, j1 - j0
        if n_r == 0 or n_c == 0:
            return {f: t.empty((n_r, n_c), dtype=t.float32, device=self.device) for f in FIELDS}
        k = inp.window
        inv_k = 1.0 / k
        a_xz = self._windows(inp.a_xz, i0, n_r)
        s1 = a_xz @ self._windows(inp.b_xz, j0, n_c).T  # Σ_t Σ_p w (x_a x_b + z_a z_b), centroid terms included
        s2 = a_xz @ self._windows(inp.b_zx, j0, n_c).T  # Σ_t Σ_p w (x_a z_b − z_a x_b)
        del a_xz
        s3 = self._windows(inp.a_y, i0, n_r) @ self._windows(inp.b_y, j0, n_c).T  # Σ_t Σ_p w y_a y_b

        def col(a):  # [R] → [R, 1] on the device
            return self._dev(a[i0:i1]).reshape(-1, 1)

        def row(a):  # [C] → [1, C]
            return self._dev(a[j0:j1]).reshape(1, -1)

        ax, az, a_self = col(inp.a_sx), col(inp.a_sz), col(inp.a_self)
        bx, bz, b_self = row(inp.b_sx), row(inp.b_sz), row(inp.b_self)
        # The CPU kernel's expressions, term by term and in its order, so float64 rounding matches.
        qa = a_self - (ax * ax + az * az) * inv_k
        sc = s1 - (ax * bx + az * bz) * inv_k
        ss = s2 - (ax * bz - bx * az) * inv_k
        del s1, s2
        qb = b_self - (bx * bx + bz * bz) * inv_k
        rr = t.sqrt(sc * sc + ss * ss)
        tot = qa + qb - 2.0 * s3 - 2.0 * rr
        del s3
        positive = rr > 0.0
        inv_r = t.where(positive, t.reciprocal(t.where(positive, rr, t.ones_like(rr))), t.zeros_like(rr))
        cs = t.where(positive, sc * inv_r, t.ones_like(rr))
        sn = ss * inv_r
        del inv_r, positive
        out = {
            "D": t.clamp(tot, min=0.0) * inv_k,
            "theta": t.atan2(ss, sc),
            "x0": (ax - bx * cs - bz * sn) * inv_k + inp.mx - (cs * inp.mx + sn * inp.mz),
            "z0": (az + bx * sn - bz * cs) * inv_k + inp.mz - (cs * inp.mz - sn * inp.mx),
        }
        del tot, sc, ss, rr
        km = inp.vec_window
        for q, name in enumerate(VECTOR_FIELDS):
            va, vb = inp.va[q], inp.vb[q]  # [3, F+km−1]: x, y, z by component
            if km == 1:  # endpoints: |a − R b| directly, as the CPU kernel
                pa0, pa1, pa2 = (self._dev(va[d, i0:i1]).reshape(-1, 1) for d in range(3))
                pb0, pb1, pb2 = (self._dev(vb[d, j0:j1]).reshape(1, -1) for d in range(3))
                dx = pa0 - (cs * pb0 + sn * pb2)
                dy = pa1 - pb1
                dz = pa2 - (cs * pb2 - sn * pb0)
                out[name] = t.sqrt(dx * dx + dy * dy + dz * dz)
                continue
            # Corresponding frames: X = Σ_t (a_x b_x + a_z b_z), Y = Σ_t (a_x b_z − a_z b_x), Z = Σ_t a_y b_y as
            # GEMMs over unfolded windows, then |a − Rb|² summed = Σ|a|² + Σ|b|² − 2(Z + cosθ X + sinθ Y).
            a_xz = self._windows(np.stack([va[0], va[2]], axis=1), i0, n_r, km)
            xx = a_xz @ self._windows(np.stack([vb[0], vb[2]], axis=1), j0, n_c, km).T
            yy = a_xz @ self._windows(np.stack([vb[2], -vb[0]], axis=1), j0, n_c, km).T
            zz = self._windows(va[1].reshape(-1, 1), i0, n_r, km) @ self._windows(vb[1].reshape(-1, 1), j0, n_c,
                                                                                   km).T
            sq = (self._dev(inp.va_self[q, i0:i1]).reshape(-1, 1) + self._dev(inp.vb_self[q, j0:j1]).reshape(1, -1)
                  - 2.0 * (zz + cs * xx + sn * yy))
            out[name] = t.sqrt(t.clamp(sq, min=0.0) * (1.0 / km))
        valid = self._dev(inp.row_valid[i0:i1]).reshape(-1, 1) & self._dev(inp.col_valid[j0:j1]).reshape(1, -1)
        nan = t.tensor(float("nan"), dtype=t.float32, device=self.device)
        return {f: t.where(valid, out[f].to(t.float32), nan) for f in FIELDS}

    def compute_block(self, rows: tuple[int, int], cols: tuple[int, int]) -> dict[str, np.ndarray]:
        """`fields` as host numpy float32 arrays (the `distance.compute_block` contract)."""
        return {f: v.cpu().numpy() for f, v in self.fields(rows, cols).items()}

    def _minima(self, kind: int, f: dict, caps: dict, rclip, cclip, rframe, cframe, inner_r, inner_c):
        """Boolean [r1−r0, c1−c0] mask of candidates over the inner cells, as `distance._minima_masks`: float32
        values, compared with each other in float32 and with the float64 caps in float64."""
        t = self.torch
        if kind == 0:
            val = f["D"]
            ok = val.double() <= caps["D"]
        else:
            val = f["lin"] / self._lin_unit + f["ang"] / self._ang_unit  # float32, as the CPU kernel
            ok = ((f["lin"].double() <= caps["lin"]) & (f["ang"].double() <= caps["ang"])
                  & (val.double() <= caps.get("m", float("inf"))))
        r0, r1 = inner_r
        c0, c1 = inner_c
        rc, cc = rclip[r0:r1].reshape(-1, 1), cclip[c0:c1].reshape(1, -1)
        ok = ok[r0:r1, c0:c1]
        trivial = (rc == cc) & ((rframe[r0:r1].reshape(-1, 1) - cframe[c0:c1].reshape(1, -1)).abs() < self.inp.window)
        ok &= ~trivial
        v = val[r0:r1, c0:c1]
        # Pad by one NaN cell and clip −1: a missing neighbour (matrix edge) is skipped like an invalid one.
        vp = t.nn.functional.pad(val[None], (1, 1, 1, 1), value=float("nan"))[0]
        minus = t.full((1,), -1, dtype=rclip.dtype, device=self.device)
        rp, cp = t.cat([minus, rclip, minus]), t.cat([minus, cclip, minus])
        for dr in (-1, 0, 1):
            same_r = (rp[1 + r0 + dr:1 + r1 + dr].reshape(-1, 1) == rc)
            for dc in (-1, 0, 1):
                if dr == 0 and dc == 0:
                    continue
                nv = vp[1 + r0 + dr:1 + r1 + dr, 1 + c0 + dc:1 + c1 + dc]
                same_c = (cp[1 + c0 + dc:1 + c1 + dc].reshape(1, -1) == cc)
                ok &= ~(same_r & same_c & (nv == nv) & ~(v < nv))  # a valid neighbour that is not larger
        return ok

    def block_candidates(self, rows: tuple[int, int], cols: tuple[int, int],
                         caps: dict[str, float] | None = None) -> dict[str, CandidateTable]:
        """Candidates owned by the tile rows × cols, computed with the same one-pair halo as
        `distance.block_candidates` (`tiling.with_halo`), so tiles merge by concatenation (`merge_candidates`).
        `caps` may hold "m", a cap on lin/10 + ang/1.5 (see `distance.CandidateAccumulator`). A symmetric database
        (`distance.is_symmetric`) is handled as on the CPU: only pairs with j − i ≥ k − 1 are tested, and each
        candidate above that line also yields its mirror (j − k + 1, i + k − 1) with θ → −θ and the translation
        inverted."""
        caps = {**DEFAULT_CAPS, **(caps or {})}
        inp = self.inp
        tile = tiling.with_halo(rows, cols, inp.n_frames)
        hr, hc = tile.computed_rows, tile.computed_cols
        f = self.fields(hr, hc)
        t = self.torch
        rclip = self._dev(inp.clip_index[hr[0]:hr[1]])
        cclip = self._dev(inp.clip_index[hc[0]:hc[1]])
        rframe = t.arange(hr[0], hr[1], dtype=t.int64, device=self.device)
        cframe = t.arange(hc[0], hc[1], dtype=t.int64, device=self.device)
        inner_r = (rows[0] - hr[0], rows[1] - hr[0])
        inner_c = (cols[0] - hc[0], cols[1] - hc[0])
        k = inp.window
        symmetric = is_symmetric(inp)
        tables = {}
        for kind_id, kind in enumerate(CANDIDATE_KINDS):
            mask = self._minima(kind_id, f, caps, rclip, cclip, rframe, cframe, inner_r, inner_c)
            if symmetric:
                above = (cframe[inner_c[0]:inner_c[1]].reshape(1, -1)
                         - rframe[inner_r[0]:inner_r[1]].reshape(-1, 1)) >= k - 1
                mask &= above
            rr, cc = t.nonzero(mask, as_tuple=True)
            rr = rr + inner_r[0]
            cc = cc + inner_c[0]
            values = {name: f[name][rr, cc].double().cpu().numpy() for name in FIELDS}
            a = (rr + hr[0]).cpu().numpy().astype(np.int64)
            b = (cc + hc[0]).cpu().numpy().astype(np.int64)
            table = CandidateTable(a, b, *(values[name] for name in FIELDS))
            tables[kind] = with_mirrors(table, inp) if symmetric else table
        return tables


def build_from_arrays_torch(positions_m, weights, clip_ranges, window: int, linear, angular, *, device: str = "cuda",
                            force=None, torque=None, momentum_pairing: str = DEFAULT_PAIRING,
                            max_memory_bytes: float = 2e9, caps: dict[str, float] | None = None,
                            progress: Callable[[int, int], None] | None = None, block: int | None = None,
                            ) -> GroupDatabase:
    """`distance.build_from_arrays` with the tile kernel on a torch `device` (see `resolve_device`).

    Same plan as the CPU build (`tiling.plan_tiles`): the same tiles in the same order through the same
    `distance.CandidateAccumulator`, so the candidate budget cuts where the CPU build cuts.
    """
    t0 = time.perf_counter()
    caps = {**DEFAULT_CAPS, **(caps or {})}
    inp = prepare_kernel(positions_m, weights, clip_ranges, window, linear, angular, force=force, torque=torque,
                         pairing=momentum_pairing)
    kernel = TorchBlockKernel(inp, device)
    n = inp.n_frames
    plan = tiling.plan_tiles(n, inp.window, max_memory_bytes, block, symmetric=is_symmetric(inp))
    acc = CandidateAccumulator.for_plan(inp, caps, plan)
    done = 0
    for tile in plan.tiles:  # a loop over tiles, never over pairs
        acc.add(kernel.block_candidates(tile.rows, tile.cols, acc.caps))
        done += tile.n_pairs
        if progress is not None:
            progress(plan.covered(done), n * n)
    return finish_database(inp, acc, t0, positions_m, weights)


def build_database_gpu(group, momentum, *, device: str = "cuda", window: int | None = None, weights: str = "uniform",
                       body=None, max_memory_bytes: float = 2e9, progress: Callable[[int, int], None] | None = None,
                       caps: dict[str, float] | None = None, block: int | None = None,
                       momentum_pairing: str = DEFAULT_PAIRING) -> GroupDatabase:
    """`distance.build_database` on a torch device: same arguments and return, plus `device` and `block`."""
    k = default_window(group.fps) if window is None else int(window)
    w = point_cloud_weights(group, weights, body)
    positions = group.world_pos_m[:, group.joint_mask]
    db = build_from_arrays_torch(positions, w, group.clip_ranges, k, momentum.linear, momentum.angular, device=device,
                                 force=getattr(momentum, "grf_n", None), torque=getattr(momentum, "torque_n_m", None),
                                 momentum_pairing=momentum_pairing, max_memory_bytes=max_memory_bytes, caps=caps,
                                 progress=progress, block=block)
    db.weights = weights
    db.group_id = int(group.id)
    return db
