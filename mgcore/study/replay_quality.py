"""Quality of path-only walks: every graph of a sweep measured on the motion it makes, without synthesizing walks.

Why it can be exact
-------------------
A walk (mgcore.synthesis.walk.Walker) plays source frames under a running yaw-and-translation transform, and blends of k
frames. Foot skate (METHOD.md §7, mgcore.physics.quality) uses the toe's *horizontal speed* and *height above the
floor*, and the floor belongs to the data: each frame is scored against its source clip's floor, a blend against
α·floor(A) + (1 − α)·floor(B) (mgcore.physics.quality.walk_floor_m). Speed and height are invariant under a
yaw-and-translation, so a played source frame skates as it does in its clip, and a blend as the same blend built in
A's own frame (the *canonical* blend: A untransformed, B under the candidate's alignment θ, x0, z0). One pass over the
source frames and one over the candidate transitions (vectorised slerp and forward kinematics of all their blends)
give every frame a walk can play, so a walk's skate is a sum of looked-up numbers: cumulative sums over the segments
it plays plus its blends. Speeds are central differences as in mgcore.physics.quality: the frame before a blend sees
the blend's first frame (a per-candidate correction), the frame after it sees B_j, which the last blended frame
equals (α(k−1) = 0).

What differs from `mgcore.physics.quality.measure_walk` on the synthesized walk: only the walk's first and last frames
(one-sided differences there, the source's central ones here) and back-to-back transitions (none with a minimum
time between transitions). tests/study/test_sweep.py checks the two agree.

Transition outcomes (METHOD.md §12), per candidate, so a walk's value is a mean over the transitions it takes:
- `com_dv_ratio`: the COM velocity jump |Δv| (m/s per frame, mgcore.physics.quality.velocity_jump) at its largest
  over the transition's span (the k blended frames and the k after) against the source clips' own p99: max / p99;
  above 1 the transition is rougher than the worst 1 % of the mocap's own frames (a per-transition excess
  max(0, ratio − 1) is mostly 0 and far too noisy per walk to compare);
- `ang_jump_ratio`: the same for |L(t+1) − L(t)| (kg·m²/s, angular momentum about the COM, computed on the blend
  with a few frames of context each side);
- `speed_mismatch_m_s`: |mean root speed over the second before the transition (A up to A_i) − over the second
  after (B_{j+1} on)|, horizontal, from the source clips (a 0.9 m/s walk joined to a 1.9 m/s one is 1.0).
All three are invariant under the walk's yaw-and-translation, so they are properties of the candidate.

The walks are the raw ones (`Walker(..., cleanup=False)`): footskate cleanup (mgcore.physics.footskate) would hide the
differences between the metrics that chose the transitions.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace

import numba as nb
import numpy as np

from mgcore.database import aot
from mgcore.motion.kinematics import forward_kinematics, quat_mul, slerp, yaw_quat
from mgcore.physics.quality import (
    CONTACT_HEIGHT_M,
    clip_floors,
    com_weights,
    foot_joints,
    frame_quality,
    step_jump,
    velocity_jump,
)
from mgcore.synthesis.graph import TRANSITION
from mgcore.synthesis.walk import blend_weights

BLEND_CHUNK = 512  # candidate transitions blended at once (bounds the [chunk, frames, J, 3, 3] workspace)
CONTEXT = 1  # frames of A before a blend (and CONTEXT + 1 of B after it), for the differences at its ends
OUTCOMES = ("com_dv_ratio", "ang_jump_ratio", "speed_mismatch_m_s")


def _yaw_xz(theta: np.ndarray, x0: np.ndarray, z0: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Points `p [M, ..., 3]` yawed by θ `[M]` and moved by (x0, 0, z0), as mgcore.synthesis.walk applies a
    transform."""
    shape = (-1,) + (1,) * (p.ndim - 2)
    c, s = np.cos(theta).reshape(shape), np.sin(theta).reshape(shape)
    out = p.copy()
    out[..., 0] = c * p[..., 0] + s * p[..., 2] + x0.reshape(shape)
    out[..., 2] = -s * p[..., 0] + c * p[..., 2] + z0.reshape(shape)
    return out


def _skate(speed: np.ndarray, h: np.ndarray) -> np.ndarray:
    """MANN foot skate per frame and foot (mgcore.physics.quality's formula)."""
    return np.where(h < CONTACT_HEIGHT_M, speed * (2.0 - np.exp2(np.maximum(h, 0.0) / CONTACT_HEIGHT_M)), 0.0)


def _mean_root_speed(group, ranges: np.ndarray, clip: np.ndarray, first: np.ndarray, last: np.ndarray) -> np.ndarray:
    """Mean horizontal root speed (m/s) over source frames first..last (inclusive, clamped to clip `clip`)."""
    root = np.asarray(group.root_pos_m, np.float64)
    step = np.zeros(root.shape[0])
    step[1:] = np.linalg.norm(np.diff(root[:, [0, 2]], axis=0), axis=1)
    cum = np.cumsum(step)  # cum[f] − cum[g] = path length from g to f (within a clip)
    c = clip
    hi = np.minimum(last, ranges[c, 1] - 1)
    lo = np.minimum(np.maximum(first, ranges[c, 0]), hi)
    frames = np.maximum(hi - lo, 1)
    return np.where(hi > lo, (cum[hi] - cum[lo]) / (frames * float(group.dt_s)), np.nan)


class SkateTables:
    """Per source frame and per candidate transition, everything a path-only walk's quality sums (see the module
    docstring): `src_skate [F]` (mean over both feet, against the frame's clip floor) with its cumulative sum,
    `blend_skate [M, k]`, `prev_fix [M]` (the change of the skate of the frame before the blend, whose speed now
    sees the blend), and `outcomes` (name → `[M]`, OUTCOMES). `clip_floor_m [C]` are the source clips' floors; the
    source's own foot skate, contact fraction and p99s are kept for the write-up. `momentum`: the group's
    *unfiltered* momenta (computed here when None; a filtered group's would not match the blends')."""

    def __init__(self, group, window: int, table, body=None, momentum=None, outcomes: bool = True):
        from mgcore.physics.body import build_body, central_difference, compute_momentum

        ranges = np.asarray(group.clip_ranges, dtype=np.int64)
        self.n_frames = int(ranges[-1, 1])
        self.window = k = int(window)
        self.clip_index = np.asarray(group.clip_index, dtype=np.int64)
        self.feet = feet = foot_joints(group.skeleton)
        self.clip_floor_m = clip_floors(group.world_pos_m, group.skeleton, ranges, feet=feet)
        self.floor_m = self.clip_floor_m  # (the name the write-up reads)
        toes = np.asarray(group.world_pos_m, np.float64)[:, feet]
        self.src_y = toes[..., 1]
        self.src_speed = np.linalg.norm(central_difference(toes[..., [0, 2]], ranges, group.dt_s), axis=-1)
        src_floor = self.clip_floor_m[self.clip_index]
        self.src_skate = _skate(self.src_speed, self.src_y - src_floor[:, None]).mean(axis=1)
        self.src_cum = np.concatenate([[0.0], np.cumsum(self.src_skate)])
        self.source_foot_skate_m_s = float(self.src_skate.mean()) if self.src_skate.size else float("nan")
        self.source_contact_fraction = float((self.src_y - src_floor[:, None] < CONTACT_HEIGHT_M).mean())
        self.body = body if body is not None else build_body(group.skeleton)
        if outcomes:
            # Unfiltered on both sides: a blend's few frames cannot be low-passed as its clips are (METHOD.md §11),
            # so the source's p99 is taken of the raw kinematics too, not of a filtered group's momenta.
            raw = SimpleNamespace(world_pos_m=group.world_pos_m, world_rot=group.world_rot, clip_ranges=ranges,
                                  dt_s=group.dt_s)
            mom = momentum if momentum is not None else compute_momentum(raw, self.body)
            fq = frame_quality(group.world_pos_m, group.skeleton, group.dt_s, ranges, body=self.body,
                               linear=mom.linear, angular=mom.angular, feet=feet, floor_m=self.clip_floor_m)
            self.src_com_dv, self.src_ang_jump = fq.com_dv_m_s, fq.ang_jump_kg_m2_s  # [F], NaN at clip ends
            fin = fq.com_dv_m_s[np.isfinite(fq.com_dv_m_s)]
            self.com_dv_p99 = float(np.percentile(fin, 99.0)) if fin.size else float("nan")
            fin = fq.ang_jump_kg_m2_s[np.isfinite(fq.ang_jump_kg_m2_s)]
            self.ang_jump_p99 = float(np.percentile(fin, 99.0)) if fin.size else float("nan")
        a, b = np.asarray(table.a, np.int64), np.asarray(table.b, np.int64)
        self._keys = a * self.n_frames + b
        self._order = np.argsort(self._keys, kind="stable")
        self._sorted_keys = self._keys[self._order]
        m = a.shape[0]
        self.blend_skate = np.zeros((m, k))
        self.blend_frame_skate = np.zeros((m, k, len(feet)))  # per foot, for tests and charts
        self.prev_fix = np.zeros(m)
        self.outcomes = {name: np.full(m, np.nan) for name in OUTCOMES} if outcomes else {}
        alpha = blend_weights(k)
        parents = np.asarray(group.skeleton.parents)
        offsets = np.asarray(group.skeleton.offsets, dtype=np.float64)
        for lo in range(0, m, BLEND_CHUNK):  # a few chunks of vectorised blends
            hi = min(m, lo + BLEND_CHUNK)
            self._blend_chunk(group, slice(lo, hi), a[lo:hi], b[lo:hi], np.asarray(table.theta[lo:hi]),
                              np.asarray(table.x0[lo:hi]), np.asarray(table.z0[lo:hi]), alpha, parents, offsets, ranges)
        self.blend_cum = np.concatenate([np.zeros((m, 1)), np.cumsum(self.blend_skate, axis=1)], axis=1)
        if outcomes and m:
            fps = int(round(float(group.fps)))
            before = _mean_root_speed(group, ranges, self.clip_index[a], a - fps, a)
            after = _mean_root_speed(group, ranges, self.clip_index[b], b + 1, b + fps)
            # (NaN only for a candidate at a clip's first or last frame, which no pruned graph keeps)
            self.outcomes["speed_mismatch_m_s"] = np.nan_to_num(np.abs(after - before))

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
        starts = ranges[self.clip_index, 0]
        ends = ranges[self.clip_index, 1] - 1
        # The canonical motion around the blend: A_{i−1}, the k blended frames, then B_{j+1}, B_{j+2} (aligned),
        # clamped to the clips (candidates leaving a clip are never kept by a pruned graph). From B_{j+1} on, the
        # walk's numbers are the source's own (the last blended frame is B_j), read from the source arrays.
        fpre = np.maximum(a[:, None] - CONTEXT + np.arange(CONTEXT), starts[a][:, None])  # [m, c]
        fpost = np.minimum(b[:, None] + 1 + np.arange(CONTEXT + 1), ends[b][:, None])  # [m, c + 1]
        qb_post = group.local_quat[fpost].copy()
        qb_post[:, :, 0] = quat_mul(yaw_quat(theta)[:, None, :], qb_post[:, :, 0])
        roots = np.concatenate([group.root_pos_m[fpre], root, _yaw_xz(theta, x0, z0, group.root_pos_m[fpost])], axis=1)
        quats = np.concatenate([group.local_quat[fpre], quat, qb_post], axis=1)
        n_f = roots.shape[1]
        world, rot = forward_kinematics(parents, offsets, quats.reshape(m * n_f, *quats.shape[2:]),
                                        roots.reshape(m * n_f, 3))
        world = world.reshape(m, n_f, *world.shape[1:])
        c = CONTEXT
        toes = world[:, c:c + k][:, :, feet]  # the blended frames' toes [m, k, K, 3]
        seq = world[:, c - 1:c + k + 1][:, :, feet]  # with A_{i−1} before and B_{j+1} after
        dt = float(group.dt_s)
        speed = np.linalg.norm(seq[:, 2:, :, [0, 2]] - seq[:, :-2, :, [0, 2]], axis=-1) / (2.0 * dt)
        floor = (alpha[None, :] * self.clip_floor_m[self.clip_index[a]][:, None]
                 + (1.0 - alpha[None, :]) * self.clip_floor_m[self.clip_index[b]][:, None])  # [m, k]
        sk = _skate(speed, toes[..., 1] - floor[:, :, None])
        self.blend_frame_skate[out] = sk
        self.blend_skate[out] = sk.mean(axis=2)
        # The frame before the blend (A_{i−1}): its central difference now sees the blend's first frame.
        am1 = np.maximum(a - 1, starts[a])
        im2 = np.maximum(am1 - 1, starts[a])
        steps = np.maximum(a - im2, 1).astype(np.float64)  # 2 (central) or 1 (A_{i−1} starts its clip)
        before = group.world_pos_m[im2][:, feet]
        new_speed = np.linalg.norm(toes[:, 0, :, :][..., [0, 2]] - before[..., [0, 2]], axis=-1) / (steps[:, None] * dt)
        h_prev = self.src_y[am1] - self.clip_floor_m[self.clip_index[am1]][:, None]
        self.prev_fix[out] = (_skate(new_speed, h_prev) - _skate(self.src_speed[am1], h_prev)).mean(axis=1)
        if not self.outcomes:
            return
        clips = np.stack([np.arange(m) * n_f, np.arange(1, m + 1) * n_f], axis=1)  # each candidate its own clip
        flat = world.reshape(m * n_f, *world.shape[2:])
        com = np.einsum("fjk,j->fk", flat, com_weights(self.body))
        span = slice(c, c + k + 1)  # the blended frames and B_{j+1}
        after = np.minimum(b[:, None] + 1 + np.arange(k), ends[b][:, None])  # B_{j+1} … B_{j+k}: the source's
        dv = np.concatenate([velocity_jump(com, clips, dt).reshape(m, n_f)[:, span], self.src_com_dv[after]], axis=1)
        self.outcomes["com_dv_ratio"][out] = np.nanmax(dv, axis=1) / self.com_dv_p99
        from mgcore.physics.body import compute_momentum

        shim = SimpleNamespace(world_pos_m=flat, world_rot=rot, clip_ranges=clips, dt_s=dt, fps=1.0 / dt)
        ang = compute_momentum(shim, self.body).angular
        dl = np.concatenate([step_jump(ang, clips).reshape(m, n_f)[:, span], self.src_ang_jump[after]], axis=1)
        self.outcomes["ang_jump_ratio"][out] = np.nanmax(dl, axis=1) / self.ang_jump_p99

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
        its departure clip). Skate per frame is the mean of both feet (m/s), on the source clips' floors."""
        tab, sk = self.tables, self.skate
        sums, frames, blend = np.zeros(n_clips), np.zeros(n_clips), np.zeros(2)
        edges = np.asarray(edges, np.int64)
        if edges.shape[0]:
            WALK_SKATE(np.ascontiguousarray(edges, np.int64), int(n_frames), tab.edge_frames, tab.edge_start,
                       self.edge_cand, tab.edge_clip, sk.src_cum, np.ascontiguousarray(sk.blend_cum), sk.prev_fix,
                       int(sk.window), sums, frames, blend)
        return sums, frames, blend

    def transition_outcomes(self, edges: np.ndarray) -> dict[str, np.ndarray]:
        """Each OUTCOMES value `[T]` of the transitions (in order) among `edges`."""
        cand = self.edge_cand[np.asarray(edges, np.int64)]
        cand = cand[cand >= 0]
        return {name: v[cand] for name, v in self.skate.outcomes.items()}


@nb.njit(cache=True, error_model="numpy")
def _walk_sums(edges, n_frames, edge_frames, edge_start, edge_cand, edge_clip, src_cum, blend_cum, prev_fix, k, sums,
               frames, blend):  # pragma: no cover - numba
    """GraphSkate.walk_sums over the walk's steps: a segment adds its frames' cumulative skate, a blend its played
    frames' and the correction of the frame before it."""
    n_src = src_cum.shape[0] - 1
    total = 0
    last = edges.shape[0] - 1
    for s in range(edges.shape[0]):
        e = edges[s]
        played = edge_frames[e]
        if s == last:
            played = min(played, n_frames - total)
        total += edge_frames[e]
        if played <= 0:
            continue
        c = edge_cand[e]
        cl = edge_clip[e]
        if c < 0:
            a = edge_start[e]
            b = min(a + played, n_src)
            sums[cl] += src_cum[b] - src_cum[a]
            frames[cl] += b - a
        else:
            m = min(played, k)
            v = blend_cum[c, m] + prev_fix[c]
            sums[cl] += v
            frames[cl] += m
            blend[0] += v
            blend[1] += m


# Compiled at install (mgcore.database.aot): no numba compile on a fresh install's first sweep. A change to
# _walk_sums's parameters needs this signature changed alike.
WALK_SKATE = aot.Kernel("walk_skate", _walk_sums, (
    "edges: i8[1]; n_frames: i8; edge_frames edge_start edge_cand edge_clip: i8[1]; src_cum: f8[1]; "
    "blend_cum: f8[2]; prev_fix: f8[1]; k: i8; sums frames blend: f8[1]"))
