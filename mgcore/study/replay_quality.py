"""Foot skate of path-only walks: every graph of a sweep measured on the motion it makes, without synthesizing walks.

Why it can be exact
-------------------
A walk (mgcore.synthesis.walk.Walker) plays source frames under a running yaw-and-translation transform, and blends of k
frames. Foot skate (METHOD.md §7, mgcore.physics.quality) uses the toe's *horizontal speed* and *height*, and both are
invariant under a yaw-and-translation: a played source frame has the speed and height it has in its clip, and a
blend those of the same blend built in A's own frame (the *canonical* blend: A untransformed, B under the
candidate's alignment θ, x0, z0). So one pass over the source frames and one over the candidate transitions
(vectorised slerp and forward kinematics of all their blends) give every frame a walk can play. A walk is then a
visit count per source frame plus the blends it takes: its floor (mgcore.physics.quality treats a walk as one clip: the
5th percentile of its toe heights) is a weighted percentile of those heights, and its skate a weighted sum. Speeds are
central differences as in mgcore.physics.quality: the frame before a blend sees the blend's first frame (a per-candidate
correction), the frame after it sees B_j, which the last blended frame equals (α(k−1) = 0).

What differs from `mgcore.physics.quality.measure_walk` on the synthesized walk: only the walk's first and last frames
(one-sided differences there, the source's central ones here) and back-to-back transitions (none with a minimum
time between transitions). tests/study/test_sweep.py checks the two agree.

The walks are the raw ones (`Walker(..., cleanup=False)`): footskate cleanup (mgcore.physics.footskate) would hide the
differences between the metrics that chose the transitions.

Note on the floor: on cmu-walks the toe joint stands 3–5 cm above its clip's 5th percentile through most of the
stance (the percentile is set by toe-off), so "contact" (h < 2.5 cm) depends strongly on which frames set the floor:
a walk looping through part of the gait cycle gets its own floor. Numbers are comparable between graphs of one data
set, and with `mg walk --json` / `mg quality`, which use the same definition.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from mgcore.database import aot
from mgcore.motion.kinematics import forward_kinematics, quat_mul, slerp, yaw_quat
from mgcore.physics.quality import CONTACT_HEIGHT_M, foot_joints, frame_quality
from mgcore.synthesis.graph import TRANSITION
from mgcore.synthesis.walk import blend_weights

BLEND_CHUNK = 1024  # candidate transitions blended at once (bounds the [chunk, k, J, 4] workspace)


def _yaw_xz(theta: np.ndarray, x0: np.ndarray, z0: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Points `p [M, ..., 3]` yawed by θ `[M]` and moved by (x0, 0, z0), as mgcore.synthesis.walk applies a
    transform."""
    shape = (-1,) + (1,) * (p.ndim - 2)
    c, s = np.cos(theta).reshape(shape), np.sin(theta).reshape(shape)
    out = p.copy()
    out[..., 0] = c * p[..., 0] + s * p[..., 2] + x0.reshape(shape)
    out[..., 2] = -s * p[..., 0] + c * p[..., 2] + z0.reshape(shape)
    return out


class SkateTables:
    """Toe heights and speeds of one group's source frames and of the blends of one candidate table (see the module
    docstring): `src_y`, `src_speed` `[F, K]`; `blend_y`, `blend_speed` `[M, k, K]`; `prev_speed [M, K]`, the
    speed of the frame before the blend (`prev_frame [M]`) as a walk plays it. Heights are absolute (m, y up)."""

    def __init__(self, group, window: int, table):
        from mgcore.physics.body import central_difference
        from mgcore.physics.quality import FLOOR_PERCENTILE

        ranges = np.asarray(group.clip_ranges, dtype=np.int64)
        self.n_frames = int(ranges[-1, 1])
        self.window = k = int(window)
        self.clip_index = np.asarray(group.clip_index, dtype=np.int64)
        self.feet = feet = foot_joints(group.skeleton)
        self.floor_percentile = FLOOR_PERCENTILE
        toes = np.asarray(group.world_pos_m, np.float64)[:, feet]
        self.src_y = np.ascontiguousarray(toes[..., 1])  # C order: the compiled kernel reads raw memory
        self.src_speed = np.linalg.norm(central_difference(toes[..., [0, 2]], ranges, group.dt_s), axis=-1)
        self.sorted_src = np.argsort(self.src_y.ravel(), kind="stable").astype(np.int64)  # flat index f·K + foot
        fq = frame_quality(group.world_pos_m, group.skeleton, group.dt_s, ranges, feet=feet)
        self.source_foot_skate_m_s = float(fq.skate_m_s.mean()) if fq.skate_m_s.size else float("nan")
        self.source_contact_fraction = float(fq.contact.mean()) if fq.contact.size else float("nan")
        self.floor_m = fq.floor_m
        a, b = np.asarray(table.a, np.int64), np.asarray(table.b, np.int64)
        self._keys = a * self.n_frames + b
        self._order = np.argsort(self._keys, kind="stable")
        self._sorted_keys = self._keys[self._order]
        m = a.shape[0]
        self.blend_y = np.zeros((m, k, len(feet)))
        self.blend_speed = np.zeros((m, k, len(feet)))
        self.prev_speed = np.zeros((m, len(feet)))
        self.prev_frame = np.zeros(m, np.int64)
        alpha = blend_weights(k)
        parents = np.asarray(group.skeleton.parents)
        offsets = np.asarray(group.skeleton.offsets, dtype=np.float64)
        for lo in range(0, m, BLEND_CHUNK):  # a few chunks of vectorised blends
            hi = min(m, lo + BLEND_CHUNK)
            self._blend_chunk(group, slice(lo, hi), a[lo:hi], b[lo:hi], np.asarray(table.theta[lo:hi]),
                              np.asarray(table.x0[lo:hi]), np.asarray(table.z0[lo:hi]), alpha, parents, offsets, ranges)

    def _blend_chunk(self, group, out, a, b, theta, x0, z0, alpha, parents, offsets, ranges) -> None:
        k, feet = self.window, self.feet
        m = a.shape[0]
        p = np.arange(k)
        fa = a[:, None] + p  # A_{i+p}
        fb = b[:, None] - k + 1 + p  # B_{j−k+1+p}
        ra = group.root_pos_m[fa]
        qa = group.local_quat[fa]
        rb = _yaw_xz(theta, x0, z0, group.root_pos_m[fb])
        qb = group.local_quat[fb].copy()
        qb[:, :, 0] = quat_mul(yaw_quat(theta)[:, None, :], qb[:, :, 0])
        w = alpha[None, :, None]
        root = w * ra + (1.0 - w) * rb
        quat = slerp(qb, qa, alpha[None, :, None])
        world = forward_kinematics(parents, offsets, quat.reshape(m * k, *quat.shape[2:]), root.reshape(m * k, 3))[0]
        toes = world[:, feet].reshape(m, k, len(feet), 3)
        # A_{i−1}, the frame before the blend (untransformed), and B_{j+1} under the alignment; clamped to the clip for
        # candidates that leave a clip start or reach a clip end, which no pruned graph keeps.
        starts = ranges[self.clip_index, 0]
        ends = ranges[self.clip_index, 1] - 1
        am1 = np.maximum(a - 1, starts[a])
        prev = group.world_pos_m[am1][:, feet]
        nxt = _yaw_xz(theta, x0, z0, group.world_pos_m[np.minimum(b + 1, ends[b])][:, feet])
        seq = np.concatenate([prev[:, None], toes, nxt[:, None]], axis=1)  # [m, k+2, K, 3]
        dt = float(group.dt_s)
        self.blend_speed[out] = np.linalg.norm(seq[:, 2:, :, [0, 2]] - seq[:, :-2, :, [0, 2]], axis=-1) / (2.0 * dt)
        self.blend_y[out] = toes[..., 1]
        # The frame before: its speed now sees the blend's first frame instead of A_i.
        im2 = np.maximum(am1 - 1, starts[a])
        steps = np.maximum(a - im2, 1).astype(np.float64)  # 2 (central) or 1 (A_{i−1} starts its clip)
        before = group.world_pos_m[im2][:, feet]
        self.prev_speed[out] = np.linalg.norm(toes[:, 0, :, :][..., [0, 2]] - before[..., [0, 2]], axis=-1) \
            / (steps[:, None] * dt)
        self.prev_frame[out] = am1

    def candidate_index(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Row of each transition (A_i, B_j) in the candidate table; ValueError for one it does not hold."""
        keys = np.asarray(a, np.int64) * self.n_frames + np.asarray(b, np.int64)
        pos = np.minimum(np.searchsorted(self._sorted_keys, keys), max(self._sorted_keys.shape[0] - 1, 0))
        if keys.size and (self._sorted_keys.size == 0 or np.any(self._sorted_keys[pos] != keys)):
            raise ValueError("a transition of the graph is not in the candidate table the skate tables were built on")
        return self._order[pos]

    def for_graph(self, graph, tables) -> GraphSkate:
        """The per-edge lookups of one graph (`tables`: its mgcore.study.sweep.WalkTables)."""
        cand = self.candidate_index(graph.trans_a, graph.trans_b)
        edge_cand = np.where(tables.edge_kind == TRANSITION, cand[np.maximum(tables.edge_trans, 0)]
                             if cand.size else 0, -1)
        return GraphSkate(self, tables, edge_cand)


@dataclass
class GraphSkate:
    """SkateTables seen from one graph's edges."""

    skate: SkateTables
    tables: object  # mgcore.study.sweep.WalkTables
    edge_cand: np.ndarray  # [E] candidate row of a transition edge, −1 for a segment

    def walk_sums(self, edges: np.ndarray, n_frames: int, n_clips: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(Σ foot skate `[C]`, frames `[C]`, [Σ skate, frames] of the blended frames `[2]`) of the walk that plays
        `edges` (mgcore.study.sweep.simulate_edges) for `n_frames` frames, split by the clip each edge plays (a blend:
        its departure clip). Skate per frame is the mean of both feet (m/s), over the walk's own floor."""
        tab, sk = self.tables, self.skate
        sums, frames, blend = np.zeros(n_clips), np.zeros(n_clips), np.zeros(2)
        if edges.shape[0]:
            WALK_SKATE(np.ascontiguousarray(edges, np.int64), int(n_frames), tab.edge_frames, tab.edge_start,
                       self.edge_cand, tab.edge_clip, sk.src_y, sk.src_speed, sk.sorted_src, sk.clip_index, sk.blend_y,
                       sk.blend_speed, sk.prev_speed, sk.prev_frame, sk.floor_percentile / 100.0, CONTACT_HEIGHT_M,
                       sums, frames, blend)
        return sums, frames, blend


@nb.njit(cache=True, error_model="numpy")
def _skate1(speed, h, contact_h):  # pragma: no cover - numba
    if h >= contact_h:
        return 0.0
    return speed * (2.0 - 2.0 ** (max(h, 0.0) / contact_h))


@nb.njit(cache=True, error_model="numpy")
def _walk_skate(edges, n_frames, edge_frames, edge_start, edge_cand, edge_clip, src_y, src_speed, sorted_src,
                clip_index, blend_y, blend_speed, prev_speed, prev_frame, q, contact_h, sums, frames,
                blend):  # pragma: no cover - numba
    """The walk's visit count per source frame and its blends; its floor (the q-quantile of its toe heights, as
    np.percentile interpolates it) and its foot skate sums per clip (see GraphSkate.walk_sums)."""
    n_f, n_k = src_y.shape
    k = blend_y.shape[1]
    count = np.zeros(n_f + 1, np.int64)
    n_steps = edges.shape[0]
    played = np.empty(n_steps, np.int64)
    total = 0
    for s in range(n_steps):
        played[s] = edge_frames[edges[s]]
        total += played[s]
    played[n_steps - 1] -= max(total - n_frames, 0)
    n_blend = 0
    for s in range(n_steps):
        e = edges[s]
        if edge_cand[e] < 0:
            count[edge_start[e]] += 1
            count[min(edge_start[e] + played[s], n_f)] -= 1
        else:
            n_blend += min(played[s], k)
    for f in range(1, n_f):
        count[f] += count[f - 1]
    # Blend heights, sorted, to merge with the pre-sorted source heights.
    bvals = np.empty(n_blend * n_k)
    i = 0
    for s in range(n_steps):
        c = edge_cand[edges[s]]
        if c >= 0:
            for p in range(min(played[s], k)):
                for j in range(n_k):
                    bvals[i] = blend_y[c, p, j]
                    i += 1
    bvals.sort()
    n_total = n_frames * n_k
    pos = q * (n_total - 1)
    lo_rank = int(math.floor(pos))
    want = (lo_rank, min(lo_rank + 1, n_total - 1))
    found = np.zeros(2)
    rank = 0
    bi = 0
    si = 0
    got = 0
    while got < 2 and (si < sorted_src.shape[0] or bi < bvals.shape[0]):
        take_blend = False
        if bi < bvals.shape[0]:
            if si >= sorted_src.shape[0]:
                take_blend = True
            else:
                f0 = sorted_src[si] // n_k
                take_blend = bvals[bi] < src_y[f0, sorted_src[si] % n_k]
        if take_blend:
            v = bvals[bi]
            w = 1
            bi += 1
        else:
            f0 = sorted_src[si] // n_k
            v = src_y[f0, sorted_src[si] % n_k]
            w = count[f0]
            si += 1
        while w > 0 and got < 2 and rank + w > want[got]:
            found[got] = v
            got += 1
        rank += w
    floor = found[0] + (pos - lo_rank) * (found[1] - found[0])
    for f in range(n_f):
        if count[f] > 0:
            sf = 0.0
            for j in range(n_k):
                sf += _skate1(src_speed[f, j], src_y[f, j] - floor, contact_h)
            sums[clip_index[f]] += count[f] * sf / n_k
            frames[clip_index[f]] += count[f]
    for s in range(n_steps):
        e = edges[s]
        c = edge_cand[e]
        if c < 0 or played[s] <= 0:
            continue
        cl = edge_clip[e]
        acc = 0.0
        m = min(played[s], k)
        for p in range(m):
            for j in range(n_k):
                acc += _skate1(blend_speed[c, p, j], blend_y[c, p, j] - floor, contact_h) / n_k
        pf = prev_frame[c]
        for j in range(n_k):  # the frame before the blend sees the blend's first frame
            acc += (_skate1(prev_speed[c, j], src_y[pf, j] - floor, contact_h)
                    - _skate1(src_speed[pf, j], src_y[pf, j] - floor, contact_h)) / n_k
        sums[cl] += acc
        frames[cl] += m
        blend[0] += acc
        blend[1] += m


# Compiled at install (mgcore.database.aot): no numba compile on a fresh install's first sweep. A change to
# _walk_skate's parameters needs this signature changed alike.
WALK_SKATE = aot.Kernel("walk_skate", _walk_skate, (
    "edges: i8[1]; n_frames: i8; edge_frames edge_start edge_cand edge_clip: i8[1]; src_y src_speed: f8[2]; "
    "sorted_src clip_index: i8[1]; blend_y blend_speed: f8[3]; prev_speed: f8[2]; prev_frame: i8[1]; "
    "q contact_h: f8; sums frames blend: f8[1]"))
