"""Controllers that steer a walk over the motion graph: path following, goal reaching, steering.

The walker (mgcore.synthesis.walk.Walker) stays the only thing that makes frames; at each node it asks its controller
which out-edge to take (`choose_edge(decision, allowed)`), and the controller answers from flat per-edge tables, never
by synthesizing poses.

Edge tables (once per graph, `EdgeTables.from_graph`)
----------------------------------------------------
A node's *frame* is the root floor point (x, z) and root heading h (`mgcore.synthesis.walk.root_heading`) of the frame
about to play; local coordinates are `R_y(−h)·(p − root)`, so that world = `R_y(H)·local + P` for a node reached at
world point P and heading H. Per edge: its duration in frames (segment: the frames it plays; transition: the window k),
the root displacement to the next node and the heading change in the start node's frame, and the root floor point
of every frame it plays (blended frames: Kovar's root lerp of A and the aligned B, exactly as the walker plays them)
as a CSR list. A walk's root floor path is then a composition of these rigid 2-D transforms: exact, array work.

Planning (numba beam search with branch-and-bound pruning, METHOD.md §9)
------------------------------------------------------------------------
From the walker's node and world pose, partial walks are extended edge by edge (respecting the walker's minimum time
between transitions: `since < min_frames` plays on along the clip). The search is time-synchronous: walks wait in a
bucket per frame count, and at each count the `beam` cheapest (one per graph node) are extended; a walk that already
costs more than the best complete one is pruned (costs are sums of non-negative terms). Cost per played frame over a
horizon of `horizon_s` (frames beyond it not counted), plus a cost-to-go at the horizon:
The graph's turning ability (issue 25) is `turning_ability(group)`: per speed bin, the fastest sustained facing rate
its clips make (95th percentile over 1 s windows), turning on the spot included; not a single radius.
- path: the polyline's corners are first rounded to the tightest walking turn (`TurningAbility.corner_radius_m`,
  `round_corners`), then per frame the squared distance to the path (`path_cost="nearest"`: its nearest point,
  progress tracked forward; "arc": Kovar's point at equal arc length; "time": a point moving at the reference pace),
  plus `pace_weight`·lag², lag = how far the progress falls behind the reference pace: v = `speed_m_s` on the
  straights, slowing through each corner to the fastest speed whose turn rate makes it (`pace_profile`, 1 m/s²),
  so that standing still is not a solution and slowing down for a sharp corner is not penalised;
- goal: per frame the distance d (m) to the goal, i.e. the time-integrated distance, so that getting there soon
  and staying there are both cheap, plus GOAL_OUTSIDE_M per frame outside the reach radius (the time until it is
  reached); beyond 2 reach radii (1 m), per edge, `GOAL_TURN_WEIGHT`·(v·T − d) for its frames, T the least time
  there by the turning ability (`time_to_points`: turn on the spot, stop and start included, or walk a turn at any
  of the ability's speeds, then straight on at the pace; read from a table per graph and pace, `time_table`,
  `_time_lookup`), so that standing beside a goal that lies inside a turning circle, or walking away from one
  behind, is not cheap; at the horizon the integral over the rest of the way, (v·T)²/2v·fps, + GOAL_OUTSIDE_M per
  frame of T. Once there the cheapest walks stay close: the tightest loops the graph has, or standing where the
  graph reaches it. Horizon 4 s, beam GOAL_BEAM (128); within GOAL_HOLD_NEAR_M (1.5 m) of the goal 6 s and beam 64,
  long enough to see a way into such a loop. bench/goal_hold.py (games105, walker gap 1 s, cleanup on, 36 goals
  4.1–4.2 m away, 10 s): all 36 come within 1 m, none leaves 1 m again, all end within 1 m (before issue 25; the
  hold test in tests/synthesis/test_control.py still passes). The 0.5 s gap below matters: at 1 s, 6 of 18;
- steer: heading error `heading_weight`·(1 − cos) + the speed error, per frame; at the horizon the turn still owed at
  the clips' fastest turn rate (`_turn_owed`), so that standing facing away is not the cheapest answer.
Facing = root heading + the group's facing offset (`facing_offset`). The best complete walk is the plan; its first
`commit_s` seconds are played before replanning (path: PATH_COMMIT_S, 0.2 s, beam PATH_BEAM, 64), or it is
replanned at every node with a choice (goal, steer: `commit_s = 0`). A node where the walker is not where the plan
expected, or a new target, replans.

Minimum time between transitions
--------------------------------
The walker's `min_transition_s` (the viewer's slider, 1 s by default) keeps random walks calm, but a controller
that may only turn once a second follows paths poorly (a games105 arc path: mean error 1.09 m at 1 s against 0.36 m
with no gap). So a controller in a controlled mode (path, goal, steer) lowers it: the gap that applies is
`min(walker.min_transition_s, controller.min_transition_s)` (`transition_gap_s`; controller default 0.5 s, as
`mg path`; `None` = the walker's gap). In random mode, and for a walker without a controller, the walker's own gap
applies unchanged (the sweep replays exactly that walk).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numba as nb
import numpy as np

from mgcore.base import validate
from mgcore.database import aot
from mgcore.synthesis.graph import TRANSITION
from mgcore.synthesis.walk import Walker, WalkFrames, blend_weights, root_heading

MODES = ("random", "path", "goal", "steer")
PATH_COSTS = ("nearest", "arc", "time")
_MODE_CODE = {"path": 0, "goal": 1, "steer": 2}
_HORIZON_S = {"path": 3.0, "goal": 4.0, "steer": 1.5}
DEFAULT_SPEED_M_S = 1.2
DEFAULT_REACH_RADIUS_M = 0.5
DEFAULT_MIN_TRANSITION_S = 0.5  # controlled modes: see "Minimum time between transitions"
GOAL_TURN_WEIGHT = 0.35  # goal mode, outside 2 reach radii: the share of the turn-then-straight detour in the cost
GOAL_BEAM = 128  # goal mode's beam (4 s horizon): bench/control.py, issue 25
GOAL_HOLD_NEAR_M, GOAL_HOLD_HORIZON_S, GOAL_HOLD_BEAM = 1.5, 6.0, 64  # within this of the goal: hold it
PATH_BEAM = 64  # path mode's beam (3 s horizon), and its plan is played for PATH_COMMIT_S before replanning
PATH_COMMIT_S = 0.2
GOAL_OUTSIDE_M = 2.0  # goal mode: the cost of a frame outside the reach radius, on top of its distance (m)
GOAL_TABLE_AT = 7  # goal mode's parameters: where the time-to-point table (time_table) starts
GOAL_TABLE = (12.0, 121, 61)  # its reach (m), distance and bearing samples (0.1 m, 3°)


def _rot(h: np.ndarray, x: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """R_y(h)·(x, z): yaw by h (world = R_y(H)·local)."""
    c, s = np.cos(h), np.sin(h)
    return c * x + s * z, -s * x + c * z


def _wrap(a):
    return np.remainder(a + np.pi, 2.0 * np.pi) - np.pi


def facing_offset(group) -> float:
    """Facing minus root heading (rad): the circular mean, over frames moving faster than 0.3 m/s, of the angle of
    the root's floor velocity relative to its root heading; 0 when nothing moves. The character faces
    `root_heading + facing_offset` (it walks forward)."""
    root = np.asarray(group.root_pos_m, dtype=np.float64)
    clip = np.asarray(group.clip_index)
    same = clip[1:] == clip[:-1]
    v = np.diff(root[:, [0, 2]], axis=0) / float(group.dt_s)
    moving = same & (np.linalg.norm(v, axis=1) > 0.3)
    if not moving.any():
        return 0.0
    h = root_heading(np.asarray(group.local_quat)[:-1, 0])
    ang = np.arctan2(v[:, 0], v[:, 1]) - h
    return float(np.arctan2(np.sin(ang[moving]).mean(), np.cos(ang[moving]).mean()))


@dataclass
class EdgeTables:
    """Per-graph planning tables (see the module docstring): CSR out-edges `ptr [V+1]`, `order [E]`; per edge `dst`,
    `kind`, `frames`, `dx`, `dz` (m), `dh` (rad); played-frame root points `samp_ptr [E+1]`, `samp_x`, `samp_z` (m,
    start node frame); per node `seg_out` (−1: none), root floor point `node_x`, `node_z` and heading `node_h` in clip
    coordinates; `facing` offset (rad) and `fps`."""

    graph: object
    ptr: np.ndarray
    order: np.ndarray
    dst: np.ndarray
    kind: np.ndarray
    frames: np.ndarray
    dx: np.ndarray
    dz: np.ndarray
    dh: np.ndarray
    samp_ptr: np.ndarray
    samp_x: np.ndarray
    samp_z: np.ndarray
    seg_out: np.ndarray
    node_x: np.ndarray
    node_z: np.ndarray
    node_h: np.ndarray
    facing: float
    fps: float
    turn_radius_m: float
    ability: TurningAbility | None = None

    @classmethod
    def from_graph(cls, graph, facing: float | None = None) -> EdgeTables:
        grp = graph.group
        root = np.asarray(grp.root_pos_m, dtype=np.float64)
        heading = root_heading(np.asarray(grp.local_quat)[:, 0])
        k = int(graph.window)
        src = np.asarray(graph.edge_src, np.int64)
        dst = np.asarray(graph.edge_dst, np.int64)
        kind = np.asarray(graph.edge_kind, np.int64)
        f_src = np.asarray(graph.node_frame, np.int64)[src]
        f_dst = np.asarray(graph.node_frame, np.int64)[dst]
        is_tr = kind == TRANSITION
        frames = np.where(is_tr, k, f_dst - f_src).astype(np.int64)
        n_e = src.shape[0]
        # Destination root point and heading in the source clip's coordinates (transitions: B aligned by M).
        tr = np.asarray(graph.edge_trans, np.int64)
        tt = tr[is_tr]
        th_m = np.zeros(n_e)
        x0 = np.zeros(n_e)
        z0 = np.zeros(n_e)
        th_m[is_tr] = graph.trans_theta[tt]
        x0[is_tr] = graph.trans_x0[tt]
        z0[is_tr] = graph.trans_z0[tt]
        end_frame = np.where(is_tr, 0, f_dst)
        end_frame[is_tr] = np.asarray(graph.trans_b, np.int64)[tt] + 1
        ex, ez = _rot(th_m, root[end_frame, 0], root[end_frame, 2])
        ex, ez = ex + x0, ez + z0
        h0 = heading[f_src]
        rx0, rz0 = root[f_src, 0], root[f_src, 2]
        dx, dz = _rot(-h0, ex - rx0, ez - rz0)
        dh = _wrap(th_m + heading[end_frame] - h0)

        samp_ptr = np.zeros(n_e + 1, np.int64)
        np.cumsum(frames, out=samp_ptr[1:])
        n_s = int(samp_ptr[-1])
        px = np.empty(n_s)
        pz = np.empty(n_s)
        # Segments: frames f_src .. f_dst − 1 unchanged.
        seg = np.flatnonzero(~is_tr)
        if seg.shape[0]:
            lens = frames[seg]
            e_rep = np.repeat(seg, lens)
            p = np.arange(int(lens.sum())) - np.repeat(np.cumsum(lens) - lens, lens)
            fr = f_src[e_rep] + p
            px[samp_ptr[e_rep] + p], pz[samp_ptr[e_rep] + p] = root[fr, 0], root[fr, 2]
        # Transitions: α(p)·A_{i+p} + (1 − α(p))·M(B_{j−k+1+p}), as the walker blends the root.
        trs = np.flatnonzero(is_tr)
        if trs.shape[0]:
            alpha = blend_weights(k)
            a = np.asarray(graph.trans_a, np.int64)[tt][:, None] + np.arange(k)
            b = np.asarray(graph.trans_b, np.int64)[tt][:, None] - k + 1 + np.arange(k)
            bx, bz = _rot(th_m[trs][:, None], root[b, 0], root[b, 2])
            bx, bz = bx + x0[trs][:, None], bz + z0[trs][:, None]
            idx = samp_ptr[trs][:, None] + np.arange(k)
            px[idx] = alpha * root[a, 0] + (1.0 - alpha) * bx
            pz[idx] = alpha * root[a, 2] + (1.0 - alpha) * bz
        e_all = np.repeat(np.arange(n_e), frames)
        sx, sz = _rot(-h0[e_all], px - rx0[e_all], pz - rz0[e_all])
        ptr, order = graph.out_edges()
        nf = np.asarray(graph.node_frame, np.int64)
        ability = turning_ability(grp)
        return cls(graph=graph, ptr=np.asarray(ptr, np.int64), order=np.asarray(order, np.int64), dst=dst,
                   kind=kind, frames=frames, dx=dx, dz=dz, dh=dh, samp_ptr=samp_ptr, samp_x=sx, samp_z=sz,
                   seg_out=np.asarray(graph.segment_out_edge(), np.int64), node_x=root[nf, 0], node_z=root[nf, 2],
                   node_h=heading[nf], facing=facing_offset(grp) if facing is None else float(facing),
                   fps=float(grp.fps), turn_radius_m=ability.corner_radius_m, ability=ability)


# ---- polyline helpers -----------------------------------------------------------------------------------------

ABILITY_SPEED_EDGES_M_S = (0.0, 0.25, 0.6, 0.9, 1.2, 1.6, 2.2, np.inf)
ABILITY_WINDOW_S = 1.0      # a whole stride: the pelvis's yaw with each step cancels out
ABILITY_PERCENTILE = 95.0
STOP_START_S = 1.0          # what stopping and starting again add to a turn on the spot (s)


@dataclass(frozen=True)
class TurningAbility:
    """How fast the clips can turn at each speed (mgcore.synthesis.control.turning_ability): per speed bin with
    frames, its median speed `speed_m_s [K]` and the `ABILITY_PERCENTILE` of |facing rate| `rate_rad_s [K]` over
    ABILITY_WINDOW_S windows; the first bin (below 0.25 m/s) is turning on the spot (`in_place_rad_s`, 0 when the
    clips never turn standing). `corner_radius_m`: the tightest walking turn (speed / rate over the bins from
    0.5 m/s), 5 m when no clip turns; clamped to [0.2, 5]."""

    speed_m_s: np.ndarray
    rate_rad_s: np.ndarray
    in_place_rad_s: float
    corner_radius_m: float


def turning_ability(group, min_frames: int = 10) -> TurningAbility:
    """The clips' turning ability per speed (see TurningAbility): facing rate and root speed over windows of
    ABILITY_WINDOW_S within each clip, binned by speed (ABILITY_SPEED_EDGES_M_S)."""
    root = np.asarray(group.root_pos_m, dtype=np.float64)
    heading = root_heading(np.asarray(group.local_quat)[:, 0])
    fps = float(group.fps)
    w = max(1, int(round(0.5 * ABILITY_WINDOW_S * fps)))
    rates, speeds = [], []
    for s, e in np.asarray(group.clip_ranges).tolist():  # per clip: no differences across clips
        if e - s <= 2 * w:
            continue
        h = np.unwrap(heading[s:e])
        rates.append(np.abs(h[2 * w:] - h[:-2 * w]) / (2 * w / fps))
        speeds.append(np.linalg.norm(root[s + 2 * w:e, [0, 2]] - root[s:e - 2 * w, [0, 2]], axis=1) / (2 * w / fps))
    rate = np.concatenate(rates) if rates else np.zeros(0)
    speed = np.concatenate(speeds) if speeds else np.zeros(0)
    edges = np.asarray(ABILITY_SPEED_EDGES_M_S)
    bin_v, bin_r = [], []
    in_place = 0.0
    for k in range(edges.shape[0] - 1):  # a few speed bins
        m = (speed >= edges[k]) & (speed < edges[k + 1])
        if m.sum() < min_frames:
            continue
        r = float(np.percentile(rate[m], ABILITY_PERCENTILE))
        if k == 0:
            in_place = r if r > 0.5 else 0.0  # standing clips sway a little; turning on the spot is faster
            continue
        bin_v.append(float(np.median(speed[m])))
        bin_r.append(r)
    v_arr, r_arr = np.asarray(bin_v), np.asarray(bin_r)
    ok = (v_arr >= 0.5) & (r_arr > 0.05)
    corner = float(np.clip((v_arr[ok] / r_arr[ok]).min(), 0.2, 5.0)) if ok.any() else 5.0
    return TurningAbility(speed_m_s=v_arr, rate_rad_s=r_arr, in_place_rad_s=in_place, corner_radius_m=corner)


def turning_radius_m(group, min_speed_m_s: float = 0.5, percentile: float = 25.0) -> float:
    """The tightest turn the clips make, as a radius (m): the `percentile` of speed / |yaw rate| over the frames
    that move faster than `min_speed_m_s` and turn (yaw rate over a 0.5 s window above 0.05 rad/s); 5 m when no
    clip turns. Clamped to [0.3, 5]."""
    root = np.asarray(group.root_pos_m, dtype=np.float64)
    heading = root_heading(np.asarray(group.local_quat)[:, 0])
    fps = float(group.fps)
    w = max(1, int(round(0.25 * fps)))
    radii = []
    for s, e in np.asarray(group.clip_ranges).tolist():  # per clip: no differences across clips
        if e - s <= 2 * w:
            continue
        h = np.unwrap(heading[s:e])
        rate = (h[2 * w:] - h[:-2 * w]) / (2 * w / fps)
        speed = np.linalg.norm(root[s + 2 * w:e, [0, 2]] - root[s:e - 2 * w, [0, 2]], axis=1) / (2 * w / fps)
        ok = (speed > min_speed_m_s) & (np.abs(rate) > 0.05)
        radii.append(speed[ok] / np.abs(rate[ok]))
    r = np.concatenate(radii) if radii else np.zeros(0)
    if r.shape[0] == 0:
        return 5.0
    return float(np.clip(np.percentile(r, percentile), 0.3, 5.0))


def dubins_path_xz(x: float, z: float, facing_h: float, goal_xz, radius_m: float, step_m: float = 0.25
                   ) -> np.ndarray:
    """The shortest route `[n, 2]` from (x, z) facing `facing_h` to the goal for a walker that turns on circles of
    radius ≥ `radius_m`: an arc on the goal's side until it faces the goal, then straight (a goal inside both turning
    circles: straight on for one diameter first, then that). Sampled every `step_m`."""
    g = np.asarray(goal_xz, dtype=np.float64)
    p = np.array([x, z], dtype=np.float64)
    f = np.array([np.sin(facing_h), np.cos(facing_h)])
    r = float(radius_m)
    best = None
    for side in (-1.0, 1.0):
        n = side * np.array([f[1], -f[0]])
        c = p + r * n
        q = g - c
        dd = float(np.linalg.norm(q))
        if dd < r:
            continue
        a = -r * n
        sense = 1.0 if a[0] * f[1] - a[1] * f[0] > 0 else -1.0
        ang_t = np.arctan2(q[1], q[0]) - sense * np.arccos(r / dd)
        phi = float(np.remainder((ang_t - np.arctan2(a[1], a[0])) * sense, 2.0 * np.pi))
        phi = 0.0 if phi > 2.0 * np.pi - 1e-9 else phi  # facing the goal already: no turn, not a whole one
        length = r * phi + np.sqrt(dd * dd - r * r)
        if best is None or length < best[0]:
            best = (length, c, a, sense, phi)
    if best is None:  # too close beside: walk on a diameter, then turn
        ahead = p + f * 2.0 * r
        line = np.linspace(p, ahead, max(2, int(np.ceil(2.0 * r / step_m)) + 1))
        return np.concatenate([line[:-1], dubins_path_xz(ahead[0], ahead[1], facing_h, g, r, step_m)])
    _, c, a, sense, phi = best
    n_arc = max(2, int(np.ceil(r * phi / step_m)) + 1)
    ang = np.arctan2(a[1], a[0]) + sense * phi * np.linspace(0.0, 1.0, n_arc)
    arc = c + r * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    t = arc[-1]
    n_line = max(2, int(np.ceil(np.linalg.norm(g - t) / step_m)) + 1)
    line = np.linspace(t, g, n_line)
    out = np.concatenate([arc, line[1:]])
    keep = np.concatenate([[True], np.linalg.norm(np.diff(out, axis=0), axis=1) > 1e-9])
    return out[keep]


def round_corners(path_xz: np.ndarray, radius_m: float, step_m: float = 0.25) -> np.ndarray:
    """The polyline with each corner replaced by a circular arc of `radius_m` tangent to both segments (smaller
    where a segment is too short for it: the tangent length is at most half of each adjacent segment), sampled every
    `step_m`. The first and last points stay."""
    p = np.asarray(path_xz, dtype=np.float64)
    if radius_m <= 0 or p.shape[0] < 3:
        return p.copy()
    seg = np.diff(p, axis=0)
    ln = np.linalg.norm(seg, axis=1)
    out = [p[0]]
    for i in range(1, p.shape[0] - 1):  # per corner: a path has a handful
        u0, u1 = seg[i - 1] / ln[i - 1], seg[i] / ln[i]
        phi = float(np.arccos(np.clip(np.dot(u0, u1), -1.0, 1.0)))  # turn angle
        if phi < 1e-3:
            out.append(p[i])
            continue
        t = radius_m * np.tan(phi / 2.0)
        t = min(t, 0.5 * ln[i - 1], 0.5 * ln[i])
        r = t / np.tan(phi / 2.0)
        a, b = p[i] - u0 * t, p[i] + u1 * t
        cross = u0[0] * u1[1] - u0[1] * u1[0]
        normal = np.array([-u0[1], u0[0]]) * (1.0 if cross > 0 else -1.0)  # towards the inside of the turn
        center = a + normal * r
        a0 = np.arctan2(*(a - center)[::-1])
        a1 = np.arctan2(*(b - center)[::-1])
        da = np.remainder(a1 - a0 + np.pi, 2 * np.pi) - np.pi
        n = max(2, int(np.ceil(abs(da) * r / step_m)) + 1)
        ang = a0 + da * np.linspace(0.0, 1.0, n)
        out.extend(center + r * np.stack([np.cos(ang), np.sin(ang)], axis=1))
    out.append(p[-1])
    q = np.asarray(out)
    keep = np.concatenate([[True], np.linalg.norm(np.diff(q, axis=0), axis=1) > 1e-9])
    return q[keep]


PATH_ACCEL_M_S2 = 1.0  # the reference pace slows down into corners and speeds up out of them at most this fast
PATH_TCUM_AT = 7  # path mode's parameters: where the reference time at each path point starts


def pace_profile(path_xz: np.ndarray, cum: np.ndarray, ability: TurningAbility, pace_m_s: float) -> np.ndarray:
    """`[P]` the time (s) at which a walker keeping to the pace where the path is straight, and slowing to the
    fastest speed at which the graph can turn as tightly as the path (TurningAbility: speed × curvature ≤ that
    speed's rate) where it bends, passes each point (with PATH_ACCEL_M_S2 to slow down and speed up)."""
    p = np.asarray(path_xz, np.float64)
    n = p.shape[0]
    v = np.full(n, float(pace_m_s))
    if n >= 3:
        seg = np.diff(p, axis=0)
        ln = np.maximum(np.linalg.norm(seg, axis=1), 1e-9)
        u = seg / ln[:, None]
        turn = np.arccos(np.clip((u[:-1] * u[1:]).sum(axis=1), -1.0, 1.0))
        kappa = turn / (0.5 * (ln[:-1] + ln[1:]))  # [P-2] at the inner points
        sp, rt = ability.speed_m_s, ability.rate_rad_s
        ok_bins = (sp <= pace_m_s) & (rt > 0.0)
        sp, rt = sp[ok_bins], rt[ok_bins]
        # where no speed turns that tightly: the speed that turns tightest
        v_tight = float(sp[np.argmin(sp / rt)]) if sp.shape[0] else float(pace_m_s)
        # per point: the fastest bin that turns this tightly (a handful of bins; vectorised over points), with 10 %
        # to spare (the corners are rounded to the tightest radius itself)
        fits = sp[None, :] * kappa[:, None] <= 1.1 * rt[None, :]
        best = np.where(fits, sp[None, :], 0.0).max(axis=1) if sp.shape[0] else np.full(n - 2, pace_m_s)
        v[1:-1] = np.minimum(v[1:-1], np.where(best > 0.0, best, v_tight))
        v[1:-1] = np.where(kappa > 1e-3, v[1:-1], pace_m_s)
        a2 = 2.0 * PATH_ACCEL_M_S2 * ln
        for i in range(n - 2, -1, -1):  # slow down in time for a corner (a pass over the points)
            v[i] = min(v[i], math.sqrt(v[i + 1] ** 2 + a2[i]))
        for i in range(1, n):  # and speed up out of it
            v[i] = min(v[i], math.sqrt(v[i - 1] ** 2 + a2[i - 1]))
    ds = np.diff(cum)
    return np.concatenate([[0.0], np.cumsum(ds / np.maximum(0.5 * (v[1:] + v[:-1]), 0.05))])


def polyline_arclength(path_xz: np.ndarray) -> np.ndarray:
    """`[P]` cumulative arc length (m) along a polyline `[P, 2]`."""
    seg = np.linalg.norm(np.diff(path_xz, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(seg)])


def nearest_on_polyline(points_xz: np.ndarray, path_xz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The nearest point `[N, 2]` of the polyline `[P, 2]` to each floor point `[N, 2]` (or one `[2]`), and its
    distance `[N]` (m). A one-point polyline is that point."""
    p = np.asarray(points_xz, dtype=np.float64).reshape(-1, 2)
    path = np.asarray(path_xz, dtype=np.float64).reshape(-1, 2)
    if len(path) == 1:
        path = np.concatenate([path, path])
    a, b = path[:-1], path[1:]
    ab = b - a
    den = np.maximum(np.sum(ab * ab, axis=1), 1e-18)
    near = np.empty_like(p)
    dist = np.empty(p.shape[0])
    for lo in range(0, p.shape[0], 4096):  # chunks bound the [n, P] temporaries
        q = p[lo:lo + 4096, None, :]
        t = np.clip(np.sum((q - a) * ab, axis=2) / den, 0.0, 1.0)
        on = a + t[..., None] * ab  # [n, P-1, 2] nearest point of each segment
        d = np.linalg.norm(q - on, axis=2)
        k = d.argmin(axis=1)
        rows = np.arange(len(k))
        near[lo:lo + 4096] = on[rows, k]
        dist[lo:lo + 4096] = d[rows, k]
    return near, dist


def distance_to_polyline(points_xz: np.ndarray, path_xz: np.ndarray) -> np.ndarray:
    """`[N]` distance (m) of each floor point `[N, 2]` to the polyline `[P, 2]` (nearest point on any segment)."""
    return nearest_on_polyline(points_xz, path_xz)[1]


def project_on_polyline(point_xz, path_xz: np.ndarray, cum: np.ndarray, s_lo: float, s_hi: float
                        ) -> tuple[float, float]:
    """The arc length (m) and distance of the point of the polyline nearest to `point_xz` among the points with arc
    length in [s_lo, s_hi] (a window, so that a closed path's end is not mistaken for its start)."""
    q = np.asarray(point_xz, dtype=np.float64)
    a, b = path_xz[:-1], path_xz[1:]
    ab = b - a
    ln = np.maximum(np.linalg.norm(ab, axis=1), 1e-12)
    t = np.clip(np.sum((q - a) * ab, axis=1) / (ln * ln), 0.0, 1.0)
    s = cum[:-1] + t * ln
    s_clamped = np.clip(s, np.maximum(s_lo, cum[:-1]), np.minimum(s_hi, cum[1:]))
    ok = (cum[1:] >= s_lo) & (cum[:-1] <= s_hi)
    tc = np.clip((s_clamped - cum[:-1]) / ln, 0.0, 1.0)
    d = np.linalg.norm(q - (a + tc[:, None] * ab), axis=1)
    d = np.where(ok, d, np.inf)
    i = int(np.argmin(d))
    return float(s_clamped[i]), float(d[i])


# ---- the search ---------------------------------------------------------------------------------------------

@nb.njit(cache=True, error_model="numpy")
def _poly_at(s, px, pz, cum):  # pragma: no cover - numba
    n = cum.shape[0]
    if s <= 0.0:
        return px[0], pz[0]
    if s >= cum[n - 1]:
        return px[n - 1], pz[n - 1]
    i = np.searchsorted(cum, s, side="right") - 1
    ln = cum[i + 1] - cum[i]
    t = (s - cum[i]) / ln if ln > 0 else 0.0
    return px[i] + t * (px[i + 1] - px[i]), pz[i] + t * (pz[i + 1] - pz[i])


@nb.njit(cache=True, error_model="numpy")
def _project_window(wx, wz, sig, px, pz, cum):  # pragma: no cover - numba
    """Nearest point of the polyline to (wx, wz) among arc lengths [sig − 0.3, sig + 0.6] m: (arc, distance²)."""
    n = cum.shape[0]
    lo_s, hi_s = sig - 0.3, sig + 0.6
    i = max(np.searchsorted(cum, lo_s, side="right") - 1, 0)
    best_s, best_d = sig, np.inf
    while i < n - 1 and cum[i] <= hi_s:
        ln = cum[i + 1] - cum[i]
        ax, az = px[i], pz[i]
        bx, bz = px[i + 1] - ax, pz[i + 1] - az
        t = ((wx - ax) * bx + (wz - az) * bz) / (ln * ln) if ln > 0 else 0.0
        s = min(max(cum[i] + t * ln, max(lo_s, cum[i])), min(hi_s, cum[i + 1]))
        t = (s - cum[i]) / ln if ln > 0 else 0.0
        d = (wx - ax - t * bx) ** 2 + (wz - az - t * bz) ** 2
        if d < best_d:
            best_s, best_d = s, d
        i += 1
    return best_s, best_d


@nb.njit(cache=True, error_model="numpy")
def _frame_cost(mode, wx, wz, arc, step, sig, tq, prm, poly_x, poly_z, poly_cum, facing_h):  # pragma: no cover
    """The cost of one played frame at world floor point (wx, wz), arc walked `arc` (m), `step` (m) moved in this
    frame, time tq (s), and the progress `sig` (m along the path) it reaches: (cost, new sig)."""
    v = prm[0]
    if mode == 0:  # path: the error + the lag behind the pace
        s0, w_pace, arc_cost = prm[1], prm[3], prm[4]
        if arc_cost == 1.0:  # Kovar: the target point at equal arc length
            sig = s0 + arc
            tx, tz = _poly_at(sig, poly_x, poly_z, poly_cum)
            e = (wx - tx) ** 2 + (wz - tz) ** 2
        # where the pace would be by now: at the pace on straights, slower through the corners (pace_profile)
        s_ref = np.interp(prm[6] + tq, prm[PATH_TCUM_AT:], poly_cum)
        if arc_cost == 2.0:  # a target point moving along the path at that pace
            tx, tz = _poly_at(s_ref, poly_x, poly_z, poly_cum)
            return (wx - tx) ** 2 + (wz - tz) ** 2, sig
        else:  # the nearest point of the path, progress tracked forward
            sig, e = _project_window(wx, wz, sig, poly_x, poly_z, poly_cum)
        lag = s_ref - sig
        if lag > 0.0:
            e += w_pace * lag * lag
        return e, sig
    if mode == 1:  # goal: the distance to it (summed: the time-integrated distance), plus a constant per frame
        # outside the reach radius (the time until it is reached); the detour is per edge
        d = math.sqrt((wx - prm[1]) ** 2 + (wz - prm[2]) ** 2)
        return (d + prm[6] if d > prm[4] else d), sig
    # steer: face along d and move at the speed asked for
    ux, uz, w_head = prm[3], prm[4], prm[5]
    e = ((step * prm[7] - v) / max(v, 0.3)) ** 2
    if ux * ux + uz * uz > 0.0:
        e += w_head * (1.0 - (math.sin(facing_h) * ux + math.cos(facing_h) * uz))
    return e, sig


def _dubins_parts_np(gx: np.ndarray, gz: np.ndarray, r: float) -> tuple[np.ndarray, np.ndarray]:
    """(turn angle [N], straight length [N]) of the shortest turn-then-straight way (as `_dubins_to_point`) from the
    origin facing +z to each point (gx, gz), turning on circles of radius r; a point inside both circles: half a
    turn and the distance."""
    best = np.full(gx.shape, np.inf)
    phi_b = np.full(gx.shape, np.pi)
    st_b = np.hypot(gx, gz)
    for side in (-1.0, 1.0):  # the two turning circles
        cx, cz = side * r, 0.0  # centre: origin + r·n, n = side·(fz, −fx) = side·(1, 0) facing +z
        qx, qz = gx - cx, gz - cz
        dd = np.hypot(qx, qz)
        ok = dd >= r
        ax, az = -side * r, 0.0  # centre → walker
        sense = 1.0 if ax * 1.0 - az * 0.0 > 0.0 else -1.0
        with np.errstate(invalid="ignore", divide="ignore"):
            ang_t = np.arctan2(qz, qx) - sense * np.arccos(np.clip(r / np.maximum(dd, 1e-12), -1.0, 1.0))
        phi = np.remainder((ang_t - np.arctan2(az, ax)) * sense, 2.0 * np.pi)
        phi = np.where(phi > 2.0 * np.pi - 1e-9, 0.0, phi)  # facing the goal already: no turn, not a whole one
        st = np.sqrt(np.maximum(dd * dd - r * r, 0.0))
        better = ok & (r * phi + st < best)
        best = np.where(better, r * phi + st, best)
        phi_b = np.where(better, phi, phi_b)
        st_b = np.where(better, st, st_b)
    return phi_b, st_b


def time_to_points(gx: np.ndarray, gz: np.ndarray, pace_m_s: float, ability: TurningAbility,
                   max_speed_m_s: float = np.inf) -> np.ndarray:
    """The least time (s) `[N]` to reach each point (gx, gz) from the origin facing +z at the pace, by the graph's
    turning ability: turn on the spot (stop, turn, start: STOP_START_S + angle / in-place rate) then walk straight,
    or turn walking at one of the ability's speeds up to `max_speed_m_s` (angle / its rate, on its radius) then
    walk straight; the fastest of these (straight on at the pace when no ability is known)."""
    v = max(float(pace_m_s), 0.1)
    gx, gz = np.asarray(gx, np.float64), np.asarray(gz, np.float64)
    d = np.hypot(gx, gz)
    best = np.full(d.shape, np.inf)
    if ability.in_place_rad_s > 0.0:
        bearing = np.abs(np.arctan2(gx, gz))
        best = STOP_START_S + bearing / ability.in_place_rad_s + d / v
    for vk, wk in zip(ability.speed_m_s.tolist(), ability.rate_rad_s.tolist(), strict=True):  # a few speed bins
        if vk < ABILITY_SPEED_EDGES_M_S[1] or wk <= 0.05 or vk > max_speed_m_s:
            continue
        phi, st = _dubins_parts_np(gx, gz, vk / wk)
        best = np.minimum(best, phi / wk + st / v)
    best = np.where(np.isfinite(best), best, d / v)
    return np.where(d < 1e-9, 0.0, best)


def time_table(pace_m_s: float, ability: TurningAbility, d_max: float, nd: int, na: int,
               max_speed_m_s: float = np.inf) -> np.ndarray:
    """`[nd·na]` time_to_points to the points at distance d_max·i/(nd − 1) and bearing π·j/(na − 1) (either side:
    the ability is the same both ways), row-major in (i, j): what `_time_lookup` reads."""
    dist = d_max * np.arange(nd) / (nd - 1)
    bearing = np.pi * np.arange(na) / (na - 1)
    gx = dist[:, None] * np.sin(bearing)[None, :]
    gz = dist[:, None] * np.cos(bearing)[None, :]
    return time_to_points(gx, gz, pace_m_s, ability, max_speed_m_s).reshape(-1)


@nb.njit(cache=True, error_model="numpy")
def _time_lookup(x, z, facing_h, gx, gz, v, prm, off):  # pragma: no cover - numba
    """The least time to (gx, gz) from the table (time_table) packed in prm[off:] as [d_max, nd, na, table...]:
    bilinear in distance and |bearing| from (x, z) facing `facing_h`; beyond d_max, the rest at the pace."""
    d_max, nd, na = prm[off], int(prm[off + 1]), int(prm[off + 2])
    rx, rz = gx - x, gz - z
    d = math.sqrt(rx * rx + rz * rz)
    fx, fz = math.sin(facing_h), math.cos(facing_h)
    a = abs(math.atan2(fx * rz - fz * rx, fx * rx + fz * rz))
    extra = 0.0
    if d > d_max:
        extra = (d - d_max) / max(v, 0.1)
        d = d_max
    fi = d / d_max * (nd - 1)
    i = min(int(fi), nd - 2)
    ti = fi - i
    fj = a / math.pi * (na - 1)
    j = min(int(fj), na - 2)
    tj = fj - j
    b = off + 3 + i * na + j
    t0 = prm[b] + tj * (prm[b + 1] - prm[b])
    t1 = prm[b + na] + tj * (prm[b + na + 1] - prm[b + na])
    return t0 + ti * (t1 - t0) + extra


@nb.njit(cache=True, error_model="numpy")
def _turn_owed(facing_h, ux, uz, w_head, omega, fps):  # pragma: no cover - numba
    """A cost-to-go for the heading: the frames the turn from `facing_h` to the unit direction (ux, uz) takes at
    `omega` rad/s, each at half the heading cost of the gap (a walk that stands facing away pays for the U-turn it
    still has to make, so that standing still is not the cheapest answer)."""
    if ux * ux + uz * uz <= 0.0 or omega <= 0.0:
        return 0.0
    c = min(1.0, max(-1.0, math.sin(facing_h) * ux + math.cos(facing_h) * uz))
    gap = math.acos(c)
    return w_head * (1.0 - c) * 0.5 * (gap / omega) * fps


@nb.njit(cache=True, error_model="numpy")
def _terminal_cost(mode, x, z, facing_h, sig, prm, poly_x, poly_z, poly_cum, fps):  # pragma: no cover - numba
    """Path mode, at the horizon: where walking on along the facing for `prm[5]` s at the pace would lead, against
    the path point as far ahead, squared and counted for half those frames (a walk that reaches the horizon facing
    away from the path's next stretch pays for the turn it still owes)."""
    if mode == 2:  # steer: the turn still owed towards the desired direction, at the graph's fastest turn rate
        return _turn_owed(facing_h, prm[3], prm[4], prm[5], prm[6], fps)
    if mode == 1:  # goal: the distance summed over the time still needed to get there (turning ability, pace)
        t_left = _time_lookup(x, z, facing_h, prm[1], prm[2], prm[0], prm, GOAL_TABLE_AT)
        ln = max(prm[0], 0.1) * t_left
        t_out = max(t_left - prm[4] / max(prm[0], 0.1), 0.0)  # frames still outside the reach radius
        return (ln * ln / (2.0 * max(prm[0], 0.1)) + prm[6] * t_out) * fps
    if prm[5] <= 0.0:
        return 0.0
    v, t_ext = prm[0], prm[5]
    ex = x + math.sin(facing_h) * v * t_ext
    ez = z + math.cos(facing_h) * v * t_ext
    tx, tz = _poly_at(min(prm[2], sig + v * t_ext), poly_x, poly_z, poly_cum)
    return ((ex - tx) ** 2 + (ez - tz) ** 2) * 0.5 * t_ext * fps


@nb.njit(cache=True, error_model="numpy")
def _beam_search(ptr, order, dst, kind, frames, dx, dz, dh, samp_ptr, samp_x, samp_z, seg_out,
                 node0, px0, pz0, h0, since0, min_frames, horizon, fps, beam, facing,
                 mode, prm, poly_x, poly_z, poly_cum, out_edges):  # pragma: no cover - numba
    """Best walk of ≥ `horizon` frames from (node0, world pose); writes its edges into out_edges, returns the count
    and the number of edge extensions evaluated (see the module docstring).

    Time-synchronous: partial walks wait in a bucket per frame count t; at each t the `beam` cheapest of its bucket
    (one per graph node) are extended, so that only walks of equal length compete."""
    n_pool = (horizon + 1) * beam * 8 + 1
    st_node = np.empty(n_pool, np.int64)
    st_x = np.empty(n_pool)
    st_z = np.empty(n_pool)
    st_h = np.empty(n_pool)
    st_arc = np.empty(n_pool)
    st_sig = np.empty(n_pool)
    st_lx = np.empty(n_pool)
    st_lz = np.empty(n_pool)
    st_since = np.empty(n_pool, np.int64)
    st_cost = np.empty(n_pool)
    st_parent = np.empty(n_pool, np.int64)
    st_edge = np.empty(n_pool, np.int64)
    st_next = np.empty(n_pool, np.int64)  # the next walk in the same bucket (−1: none)
    head = np.full(horizon, -1, np.int64)
    st_node[0], st_x[0], st_z[0], st_h[0], st_arc[0], st_sig[0] = node0, px0, pz0, h0, 0.0, prm[1]
    st_lx[0], st_lz[0], st_since[0], st_cost[0], st_parent[0], st_edge[0] = px0, pz0, since0, 0.0, -1, -1
    st_next[0] = -1
    head[0] = 0
    n_st = 1
    mark = np.full(ptr.shape[0] - 1, -1, np.int64)
    pend_t = np.full(ptr.shape[0] - 1, -1, np.int64)  # per node: the bucket and walk last queued for it
    pend_s = np.full(ptr.shape[0] - 1, -1, np.int64)
    best = -1
    best_cost = np.inf
    evaluated = 0
    bucket = np.empty(n_pool, np.int64)
    bcost = np.empty(n_pool)
    for t0 in range(horizon):
        n_b = 0
        s = head[t0]
        while s >= 0:
            if st_cost[s] < best_cost:  # branch and bound: already dearer than the best complete walk
                bucket[n_b] = s
                bcost[n_b] = st_cost[s]
                n_b += 1
            s = st_next[s]
        if n_b == 0:
            continue
        idx = np.argsort(bcost[:n_b])
        kept = 0
        for r in range(n_b):
            if kept >= beam:
                break
            s = bucket[idx[r]]
            node = st_node[s]
            if mark[node] == t0:
                continue  # one partial walk per node and length: the cheapest
            mark[node] = t0
            kept += 1
            lo, hi = ptr[node], ptr[node + 1]
            forced = st_since[s] < min_frames and seg_out[node] >= 0
            if forced:
                lo, hi = 0, 1
            c, sn = math.cos(st_h[s]), math.sin(st_h[s])
            for q in range(lo, hi):
                e = seg_out[node] if forced else order[q]
                cost = st_cost[s]
                arc = st_arc[s]
                sig = st_sig[s]
                lx, lz = st_lx[s], st_lz[s]
                t = t0
                for k in range(samp_ptr[e], samp_ptr[e + 1]):
                    wx = st_x[s] + c * samp_x[k] + sn * samp_z[k]
                    wz = st_z[s] - sn * samp_x[k] + c * samp_z[k]
                    step = math.sqrt((wx - lx) ** 2 + (wz - lz) ** 2)
                    arc += step
                    lx, lz = wx, wz
                    if t < horizon:
                        fh = st_h[s] + facing
                        fc, sig = _frame_cost(mode, wx, wz, arc, step, sig, t / fps, prm, poly_x, poly_z,
                                              poly_cum, fh)
                        cost += fc
                    t += 1
                evaluated += 1
                if cost >= best_cost:
                    continue
                nx_ = st_x[s] + c * dx[e] + sn * dz[e]
                nz_ = st_z[s] - sn * dx[e] + c * dz[e]
                if mode == 1 and prm[3] > 0.0:  # goal, outside the hold radius: a share of the detour the turn
                    # there takes (the edge's end pose), for each of the edge's frames within the horizon
                    dg = math.sqrt((nx_ - prm[1]) ** 2 + (nz_ - prm[2]) ** 2)
                    if dg > prm[5]:
                        lg = prm[0] * _time_lookup(nx_, nz_, st_h[s] + dh[e] + facing, prm[1], prm[2], prm[0],
                                                   prm, GOAL_TABLE_AT)
                        cost += prm[3] * max(lg - dg, 0.0) * (min(t, horizon) - t0)
                        if cost >= best_cost:
                            continue
                nd = dst[e]
                if t < horizon and pend_t[nd] == t:  # a walk to this node of this length is queued: keep the cheaper
                    ch = pend_s[nd]
                    if st_cost[ch] <= cost:
                        continue
                    queued = True
                else:
                    if n_st >= n_pool:
                        continue
                    ch = n_st
                    n_st += 1
                    queued = False
                st_node[ch] = nd
                st_x[ch] = nx_
                st_z[ch] = nz_
                st_h[ch] = st_h[s] + dh[e]
                st_arc[ch], st_sig[ch], st_lx[ch], st_lz[ch], st_cost[ch] = arc, sig, lx, lz, cost
                st_since[ch] = 0 if kind[e] == 1 else st_since[s] + frames[e]
                st_parent[ch], st_edge[ch] = s, e
                if t >= horizon:
                    cost += _terminal_cost(mode, st_x[ch], st_z[ch], st_h[ch] + facing, sig, prm, poly_x, poly_z,
                                           poly_cum, fps)
                    st_cost[ch] = cost
                    if cost < best_cost:
                        best, best_cost = ch, cost
                    st_next[ch] = -1
                elif not queued:
                    st_next[ch] = head[t]
                    head[t] = ch
                    pend_t[nd], pend_s[nd] = t, ch
    if best < 0:  # nothing reached the horizon (a tiny graph or a full pool): the cheapest per frame
        bs = np.inf
        for s in range(1, n_st):
            v = st_cost[s] / max(st_arc[s], 1e-3)
            if v < bs:
                bs, best = v, s
    depth = 0
    s = best
    while s > 0:
        depth += 1
        s = st_parent[s]
    s = best
    i = depth - 1
    while s > 0:
        if i < out_edges.shape[0]:
            out_edges[i] = st_edge[s]
        i -= 1
        s = st_parent[s]
    return min(depth, out_edges.shape[0]), evaluated


# Compiled at install (mgcore.database.aot): a fresh install's first plan pays no numba compile (~3.7 s of CPU).
# A change to _beam_search's parameters needs this signature changed alike (else the JIT runs, with a warning).
BEAM_SEARCH = aot.Kernel("beam_search", _beam_search, (
    "ptr order dst kind frames: i8[1]; dx dz dh: f8[1]; samp_ptr: i8[1]; samp_x samp_z: f8[1]; seg_out: i8[1]; "
    "node0: i8; px0 pz0 h0: f8; since0 min_frames horizon: i8; fps: f8; beam: i8; facing: f8; mode: i8; "
    "prm poly_x poly_z poly_cum: f8[1]; out_edges: i8[1] -> i8 i8"))


def _warm_up(tab: EdgeTables) -> None:
    """One tiny search, so that numba's compile (or load from its disk cache, ~0.5 s) is paid when the tables are
    built, not inside the first decision."""
    if tab.ptr.shape[0] < 2:
        return
    out = np.empty(3, np.int64)
    one = np.zeros(2)
    goal = np.array([1.0, 1.0, 0.0, 1.0, 0.5, 0.0, 1.0, 1.0, 2.0, 2.0, 0.0, 0.0, 1.0, 1.0])  # + a 2 × 2 time table
    for mode, prm in ((0, np.array([1.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0])), (1, goal),
                      (2, np.array([1.0, 0.0, 0.0, 1.0, 0.0, 1.0, 1.0, tab.fps]))):
        BEAM_SEARCH(tab.ptr, tab.order, tab.dst, tab.kind, tab.frames, tab.dx, tab.dz, tab.dh, tab.samp_ptr,
                    tab.samp_x, tab.samp_z, tab.seg_out, 0, 0.0, 0.0, 0.0, 0, 0, 2, tab.fps, 1, 0.0, mode, prm,
                    one, one, np.array([0.0, 1.0]), out)


def rollout_xz(tab: EdgeTables, edges: np.ndarray, x: float, z: float, h: float) -> tuple[np.ndarray, np.ndarray]:
    """World root floor points `[n, 2]` of the frames played by `edges` from world pose (x, z, h), and the frame
    index at which each edge starts `[len(edges) + 1]` (the last: the total)."""
    pts = []
    starts = [0]
    for e in np.asarray(edges, np.int64).tolist():
        a, b = tab.samp_ptr[e], tab.samp_ptr[e + 1]
        wx, wz = _rot(h, tab.samp_x[a:b], tab.samp_z[a:b])
        pts.append(np.stack([wx + x, wz + z], axis=1))
        ddx, ddz = _rot(h, tab.dx[e], tab.dz[e])
        x, z, h = x + float(ddx), z + float(ddz), h + float(tab.dh[e])
        starts.append(starts[-1] + int(tab.frames[e]))
    pts_a = np.concatenate(pts) if pts else np.zeros((0, 2))
    return pts_a, np.asarray(starts, np.int64)


# ---- the controller -------------------------------------------------------------------------------------------

class Controller:
    """Chooses the walker's edges for one of MODES; see the module docstring and make_controller.

    Minimum time between transitions: in path, goal and steer mode the walker applies `transition_gap_s(its own
    min_transition_s)` = min(walker's, `self.min_transition_s`) (default 0.5 s; None: the walker's), so that a
    controller can turn although random walks keep the calmer 1 s default; in random mode the walker's own gap.
    `min_transition_s` is a plain settable attribute, effective at the walker's next node."""

    def __init__(self, graph, mode: str = "random", *, speed_m_s: float = DEFAULT_SPEED_M_S,
                 reach_radius_m: float = DEFAULT_REACH_RADIUS_M, horizon_s: float | None = None,
                 commit_s: float | None = None, beam: int | None = None, pace_weight: float = 2.0,
                 heading_weight: float = 2.0, path_cost: str = "nearest", lookahead_s: float = 0.0,
                 turn_radius_m: float | None = None,
                 min_transition_s: float | None = DEFAULT_MIN_TRANSITION_S, **target):
        if mode not in MODES:
            raise ValueError(f"controller mode must be one of {MODES}, got {mode!r}")
        for name, v, hi in (("speed_m_s", speed_m_s, validate.SPEED_M_S[1]),
                            ("reach_radius_m", reach_radius_m, validate.FLOOR_EXTENT_M)):
            if not (np.isfinite(v) and 0 <= v <= hi):
                raise ValueError(f"{name} must be a number from 0 to {hi:g}, got {v}")
        if beam is not None and not (isinstance(beam, int) and beam >= 1):
            raise ValueError(f"beam must be an int >= 1, got {beam}")
        if min_transition_s is not None and not (np.isfinite(min_transition_s) and min_transition_s >= 0):
            raise ValueError(f"min_transition_s must be a finite number >= 0 or None, got {min_transition_s}")
        self.min_transition_s = None if min_transition_s is None else float(min_transition_s)
        if path_cost not in PATH_COSTS:
            raise ValueError(f"path_cost must be one of {PATH_COSTS}, got {path_cost!r}")
        self.path_cost = path_cost
        self.lookahead_s = float(lookahead_s)
        self.turn_radius_m = None if turn_radius_m is None else float(turn_radius_m)
        self.speed_m_s = float(speed_m_s)
        self.reach_radius_m = float(reach_radius_m)
        self._horizon_s = horizon_s
        self._commit_s = commit_s
        self.beam = beam
        self.pace_weight = float(pace_weight)
        self.heading_weight = float(heading_weight)
        self._tables: dict[int, EdgeTables] = {}
        self._graph = graph
        self.mode = "random"
        self._path = None
        self._cum = None
        self._goal = None
        self._dir = None
        self._reset_plan()
        self._s_track = 0.0
        self.path_error_m = float("nan")
        self.reached = False
        self._root = None
        self._decisions = 0
        self._plans = 0
        self._ms: list[float] = []  # wall-clock ms per decision
        self._cpu_ms: list[float] = []  # this thread's CPU ms per decision (robust to a busy machine)
        self._table_key = None
        self._table = np.zeros(0)
        if mode == "path":
            self.set_path(_need(target, "path_xz", mode))
        elif mode == "goal":
            self.set_goal(_need(target, "goal_xz", mode))
        elif mode == "steer":
            self.set_steer(_need(target, "direction_xz", mode))
        elif target:
            raise ValueError(f"random mode takes no target, got {sorted(target)}")

    # ---- targets ---------------------------------------------------------------------------------------------
    def set_path(self, path_xz) -> None:
        p = _points(path_xz, "path_xz")
        if p.shape[0] < 2:
            raise ValueError(f"path_xz needs at least 2 points, got {p.shape[0]}")
        keep = np.concatenate([[True], np.linalg.norm(np.diff(p, axis=0), axis=1) > 1e-9])
        p = p[keep]
        if p.shape[0] < 2:
            raise ValueError("path_xz has zero length")
        self._user_path = p
        tab = self.tables() if self._graph is not None else None  # none: a synthesizer without a graph
        r = self.turn_radius_m if self.turn_radius_m is not None else tab.turn_radius_m
        self._path = round_corners(p, r)
        self.mode, self._cum = "path", polyline_arclength(self._path)
        self._tcum = pace_profile(self._path, self._cum, self._ability(tab), self.speed_m_s)
        self._s_track = 0.0
        self.reached = False
        self._new_target()

    def set_goal(self, goal_xz) -> None:
        g = _points(goal_xz, "goal_xz").reshape(-1)
        if g.shape[0] != 2:
            raise ValueError(f"goal_xz must be [x, z], got {g.shape[0]} numbers")
        self.mode, self._goal = "goal", g
        self.reached = False
        self._new_target()

    def set_steer(self, direction_xz, speed_m_s: float | None = None) -> None:
        d = _points(direction_xz, "direction_xz").reshape(-1)
        if d.shape[0] != 2:
            raise ValueError(f"direction_xz must be [dx, dz], got {d.shape[0]} numbers")
        if speed_m_s is not None:
            if not (np.isfinite(speed_m_s) and 0 <= speed_m_s <= validate.SPEED_M_S[1]):
                raise ValueError(f"speed_m_s must be a number from 0 to {validate.SPEED_M_S[1]:g} m/s, got "
                                 f"{speed_m_s}")
            self.speed_m_s = float(speed_m_s)
        n = float(np.linalg.norm(d))
        self.mode, self._dir = "steer", (d / n if n > 1e-9 else np.zeros(2))
        self.reached = False
        self._new_target()

    def set_random(self) -> None:
        self.mode = "random"
        self.reached = False
        self._new_target()

    def transition_gap_s(self, walker_min_transition_s: float) -> float:
        """The minimum time between transitions (s) the walker applies with this controller: its own gap in random
        mode or with `min_transition_s` None, else the smaller of the two (see the class docstring)."""
        w = float(walker_min_transition_s)
        if self.mode == "random" or self.min_transition_s is None:
            return w
        return min(w, self.min_transition_s)

    def on_graph_swap(self, graph) -> None:
        """The graph changed (the viewer rebuilt it): drop the plan; tables for it are built at the next decision."""
        self._graph = graph
        self._reset_plan()

    def observe(self, root_xz) -> None:
        """Where the character is now (`[2]` m), for a synthesizer that asks no edge choices (the motion matcher,
        mgcore.synthesis.matching): updates progress_m, path_error_m, reached and the steer target."""
        self._root = np.asarray(root_xz, dtype=np.float64).reshape(2)
        self._observe(self._root)

    # ---- reads (cheap) ---------------------------------------------------------------------------------------
    def planned_path_xz(self) -> np.ndarray:
        """Path mode: the polyline the planner follows, its corners rounded to the graph's turning radius."""
        return self._path.copy() if self.mode == "path" else np.zeros((0, 2))

    def route_xz(self) -> np.ndarray:
        if self._plan_pts is None:
            return np.zeros((0, 2))
        return self._plan_pts[min(self._elapsed, self._plan_pts.shape[0]):]

    def target_xz(self) -> np.ndarray:
        if self.mode == "path":
            return self._user_path.copy()
        if self.mode == "goal":
            return self._goal[None, :].copy()
        if self.mode == "steer" and self._root is not None:
            return np.stack([self._root, self._root + self._dir * self.speed_m_s * 1.0])
        return np.zeros((0, 2))

    @property
    def progress_m(self) -> float:
        """Path mode: the arc length (m) of the root's projection on the polyline (tracked forward)."""
        return self._s_track

    @property
    def path_length_m(self) -> float:
        return float(self._cum[-1]) if self._cum is not None else 0.0

    def stats(self) -> dict:
        ms = np.asarray(self._ms) if self._ms else np.zeros(1)
        cpu = np.asarray(self._cpu_ms) if self._cpu_ms else np.zeros(1)
        return {"decisions": self._decisions, "plans": self._plans, "planning_ms_mean": float(ms.mean()),
                "planning_ms_max": float(ms.max()), "planning_cpu_ms_mean": float(cpu.mean()),
                "planning_cpu_ms_p99": float(np.percentile(cpu, 99))}

    def tables(self, graph=None) -> EdgeTables:
        g = self._graph if graph is None else graph
        t = self._tables.get(id(g))
        if t is None or t.graph is not g:
            t = EdgeTables.from_graph(g)
            _warm_up(t)
            self._tables = {k: v for k, v in self._tables.items() if v.graph is self._graph}  # at most two
            self._tables[id(g)] = t
        return t

    # ---- the walker's call -----------------------------------------------------------------------------------
    def choose_edge(self, decision, allowed: np.ndarray) -> int:
        """The edge to take at `decision.node` (one of `allowed`), or −1 for the walker's random choice."""
        c0 = time.thread_time()
        e = self._choose_edge(decision, allowed)
        self._cpu_ms.append((time.thread_time() - c0) * 1e3)
        return e

    def _choose_edge(self, decision, allowed: np.ndarray) -> int:
        t0 = time.perf_counter()
        self._decisions += 1
        if decision.graph is not self._graph:
            self.on_graph_swap(decision.graph)
        root = np.array([decision.x_m, decision.z_m])
        self._root = root
        self._observe(root)
        if self.mode == "random" or decision.graph.is_empty:
            self._ms.append((time.perf_counter() - t0) * 1e3)
            return -1
        if self._plan is not None and self._plan_pos < len(self._plan):
            self._elapsed = int(self._plan_starts[self._plan_pos])
        planned = self._planned_here(decision, allowed)
        if allowed.shape[0] == 1:  # no choice here: keep the plan if it agrees (else plan anew, for route_xz)
            e = int(allowed[0])
            if planned != e:
                self._replan(self.tables(decision.graph), decision)
                planned = self._planned_here(decision, allowed)
            if planned == e:
                self._plan_pos += 1
            else:
                self._reset_plan()
        elif planned >= 0 and (self._plan_pos == 0 or self._plan_starts[self._plan_pos] < self._commit_frames):
            e = planned
            self._plan_pos += 1
        else:
            self._replan(self.tables(decision.graph), decision)
            e = self._planned_here(decision, allowed)
            if e < 0:  # the search found nothing from here (should not happen): the first allowed edge
                e = int(allowed[0])
                self._reset_plan()
            else:
                self._plan_pos += 1
        self._ms.append((time.perf_counter() - t0) * 1e3)
        return e

    # ---- internals -------------------------------------------------------------------------------------------
    def _reset_plan(self) -> None:
        self._plan = None
        self._plan_nodes = None
        self._plan_pts = None
        self._plan_starts = None
        self._plan_pos = 0
        self._elapsed = 0
        self._commit_frames = 0

    def _new_target(self) -> None:
        self._reset_plan()
        if self._root is not None:
            self._observe(self._root)

    def _observe(self, root: np.ndarray) -> None:
        if self.mode == "path":
            L = float(self._cum[-1])
            s, d = project_on_polyline(root, self._path, self._cum, self._s_track - 0.5, self._s_track + 2.0)
            if np.isfinite(d):
                self._s_track = max(self._s_track, s)
            self.path_error_m = float(distance_to_polyline(root[None], self._user_path)[0])
            end_d = float(np.linalg.norm(root - self._path[-1]))
            self.reached = self.reached or (self._s_track >= L - 1.0 and end_d <= self.reach_radius_m)
        elif self.mode == "goal":
            self.path_error_m = float(np.linalg.norm(root - self._goal))
            self.reached = self.path_error_m <= self.reach_radius_m
        else:
            self.path_error_m = float("nan")

    def _planned_here(self, decision, allowed: np.ndarray) -> int:
        """The plan's next edge if the walker is at the node the plan expects and the edge is allowed, else −1."""
        if self._plan is None or self._plan_pos >= len(self._plan):
            return -1
        if self._plan_nodes[self._plan_pos] != decision.node:
            return -1
        e = int(self._plan[self._plan_pos])
        return e if np.any(allowed == e) else -1

    def _ability(self, tab: EdgeTables | None) -> TurningAbility:
        """The graph's turning ability; with `turn_radius_m` given (or no graph), one walking turn of that radius at
        the pace."""
        if self.turn_radius_m is None and tab is not None and tab.ability is not None:
            return tab.ability
        r = self.turn_radius_m if self.turn_radius_m is not None else (tab.turn_radius_m if tab is not None else 5.0)
        v = max(self.speed_m_s, 0.5)
        return TurningAbility(np.array([v]), np.array([v / max(r, 0.1)]), 0.0, float(r))

    def _time_table(self, tab: EdgeTables) -> np.ndarray:
        """[d_max, nd, na, table...]: the least time to any point within GOAL_TABLE's reach at this pace by the
        graph's turning ability (time_table), computed once per graph and pace."""
        key = (id(tab), self.speed_m_s, self.turn_radius_m)
        if self._table_key != key:
            d_max, nd, na = GOAL_TABLE
            table = time_table(self.speed_m_s, self._ability(tab), d_max, nd, na,
                               max_speed_m_s=1.15 * max(self.speed_m_s, 0.5))
            self._table = np.concatenate([[d_max, nd, na], table])
            self._table_key = key
        return self._table

    def _replan(self, tab: EdgeTables, d) -> None:
        fps = tab.fps
        mode = _MODE_CODE[self.mode]
        horizon_s = self._horizon_s if self._horizon_s is not None else _HORIZON_S[self.mode]
        beam = self.beam if self.beam is not None else {"goal": GOAL_BEAM, "path": PATH_BEAM}.get(self.mode, 32)
        if self.mode == "goal" and self._horizon_s is None and self.beam is None and \
                math.hypot(d.x_m - self._goal[0], d.z_m - self._goal[1]) <= GOAL_HOLD_NEAR_M:
            # near the goal: a longer look (6 s, beam 64) finds the loops and stands that stay there
            horizon_s, beam = GOAL_HOLD_HORIZON_S, GOAL_HOLD_BEAM
        commit_s = self._commit_s if self._commit_s is not None else (PATH_COMMIT_S if self.mode == "path" else 0.0)
        horizon = max(1, int(round(horizon_s * fps)))
        v = self.speed_m_s
        ab = self._ability(tab)  # the fastest sustained turn (rad/s) the graph makes, on the spot or walking
        omega = max([ab.in_place_rad_s, *ab.rate_rad_s.tolist()]) if ab.rate_rad_s.shape[0] or ab.in_place_rad_s \
            else max(v, 0.5) / max(tab.turn_radius_m, 0.1)
        poly_x = poly_z = poly_cum = np.zeros(1)
        if self.mode == "path":
            t0 = float(np.interp(self._s_track, self._cum, self._tcum))
            prm = np.concatenate([[v, self._s_track, float(self._cum[-1]), self.pace_weight,
                                   float(PATH_COSTS.index(self.path_cost)), self.lookahead_s, t0], self._tcum])
            poly_x, poly_z, poly_cum = self._path[:, 0].copy(), self._path[:, 1].copy(), self._cum
        elif self.mode == "goal":  # the time-integrated distance to the goal (module docstring)
            prm = np.concatenate([[v, self._goal[0], self._goal[1], GOAL_TURN_WEIGHT, self.reach_radius_m,
                                   2.0 * self.reach_radius_m, GOAL_OUTSIDE_M], self._time_table(tab)])
        else:
            prm = np.array([v, d.x_m, d.z_m, self._dir[0], self._dir[1], self.heading_weight, omega, fps])
        out = np.empty(horizon + 1, np.int64)
        n, _ = BEAM_SEARCH(tab.ptr, tab.order, tab.dst, tab.kind, tab.frames, tab.dx, tab.dz, tab.dh,
                           tab.samp_ptr, tab.samp_x, tab.samp_z, tab.seg_out, int(d.node), d.x_m, d.z_m,
                           d.heading_rad, int(d.since), int(d.min_frames), horizon, fps, beam, tab.facing,
                           mode, prm, poly_x, poly_z, poly_cum, out)
        self._plans += 1
        if n == 0:
            self._reset_plan()
            return
        plan = out[:n].copy()
        nodes = np.empty(n, np.int64)
        nodes[0] = d.node
        nodes[1:] = tab.dst[plan[:-1]]
        self._plan, self._plan_nodes, self._plan_pos = plan, nodes, 0
        self._plan_pts, self._plan_starts = rollout_xz(tab, plan, d.x_m, d.z_m, d.heading_rad)
        self._elapsed = 0
        self._commit_frames = max(1, int(round(commit_s * fps)))


def _need(target: dict, key: str, mode: str):
    extra = sorted(set(target) - {key})
    if extra:
        raise ValueError(f"{mode} mode takes {key}, not {extra}")
    if key not in target:
        raise ValueError(f"{mode} mode needs {key}")
    return target[key]


def _points(value, name: str) -> np.ndarray:
    try:
        p = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be numbers, got {value!r}") from None
    if p.ndim == 1:
        p = p.reshape(-1, 2) if p.shape[0] % 2 == 0 and p.shape[0] > 2 else p
    if not np.all(np.isfinite(p)):
        raise ValueError(f"{name} must be finite numbers")
    if p.ndim == 2 and p.shape[1] != 2:
        raise ValueError(f"{name} must be [[x, z], ...], got shape {p.shape}")
    if p.size and np.abs(p).max() > validate.FLOOR_EXTENT_M:  # 1e308 squared overflows the planner and renderer
        raise ValueError(f"{name}: a point lies {np.abs(p).max():.3g} m from the origin; mg plans on a floor of "
                         f"±{validate.FLOOR_EXTENT_M:g} m")
    return p


def make_controller(mode: str, graph, **params) -> Controller:
    """A controller for `mode` on `graph`: "random" (no params), "path" (path_xz [P, 2] m), "goal" (goal_xz [2]),
    "steer" (direction_xz [2], speed_m_s). Optional: speed_m_s (pace, default 1.2 m/s), reach_radius_m (0.5 m),
    horizon_s (path 3 s, goal 4 s (6 s within 1.5 m of it), steer 1.5 s), commit_s (path 0.2 s; goal/steer 0:
    replan at every node with a choice), beam (goal 128 (64 near it), path 64, steer 32), min_transition_s (0.5 s:
    the walker's gap is lowered to it in path/goal/steer mode; None keeps the walker's), pace_weight (2),
    heading_weight (2), path_cost ("nearest" | "arc" | "time"), turn_radius_m (None: the graph's turning ability,
    `turning_ability(graph.group)`; a number: one walking turn of that radius at the pace), lookahead_s (path: a
    heading cost-to-go over this many seconds; 0 off)."""
    return Controller(graph, mode, **params)


def start_pose(tab: EdgeTables, path_xz: np.ndarray, speed_m_s: float = DEFAULT_SPEED_M_S,
               lookahead_s: float = 1.0) -> tuple[int, float, float, float]:
    """Where a path walk starts: the node whose next `lookahead_s` along its clip best matches walking forward at
    `speed_m_s`, placed at the first point facing the first segment. Returns (node, x, z, root heading)."""
    g = tab.graph
    grp = g.group
    n_ahead = max(1, int(round(lookahead_s * tab.fps)))
    f = np.asarray(g.node_frame, np.int64)
    stop = np.asarray(grp.clip_ranges, np.int64)[np.asarray(g.node_clip), 1]
    f2 = np.minimum(f + n_ahead, stop - 1)
    root = np.asarray(grp.root_pos_m)
    lx, lz = _rot(-tab.node_h, root[f2, 0] - tab.node_x, root[f2, 2] - tab.node_z)
    span = (f2 - f) / tab.fps
    want_x = np.sin(tab.facing) * speed_m_s * span
    want_z = np.cos(tab.facing) * speed_m_s * span
    err = np.hypot(lx - want_x, lz - want_z) + 10.0 * (span < 0.5 * lookahead_s)
    node = int(np.argmin(err))
    d = np.asarray(path_xz[1], np.float64) - np.asarray(path_xz[0], np.float64)
    facing = float(np.arctan2(d[0], d[1]))
    return node, float(path_xz[0][0]), float(path_xz[0][1]), facing - tab.facing


def follow_path(graph, path_xz: np.ndarray, *, seed: int = 0, min_transition_s: float = 0.5,
                speed_m_s: float | None = None, max_seconds: float | None = None, chunk: int = 4,
                **controller_params):
    """Walk `graph` along `path_xz` `[P, 2]`. Returns (frames, walker, controller, end index) with frames cut at the
    closest approach to the end (mgcore.synthesis.walk.WalkFrames, raw: not cleaned); `mg path` is this plus cleanup,
    path_metrics and the export."""
    path_xz = validate.check_floor_points(path_xz, "path")
    params = dict(controller_params)
    params.setdefault("min_transition_s", min_transition_s)  # the gap asked for here is the one applied
    if speed_m_s is not None:
        params["speed_m_s"] = float(speed_m_s)
    ctl = make_controller("path", graph, path_xz=path_xz, **params)
    tab = ctl.tables()
    node, x, z, h = start_pose(tab, path_xz, ctl.speed_m_s)
    walker = Walker(graph, seed=seed, min_transition_s=min_transition_s)
    walker.place(x, z, h, node=node)
    walker.set_controller(ctl)
    frames, end = walk_path(walker, ctl, path_xz, float(graph.group.fps), max_seconds, chunk)
    return frames, walker, ctl, end


def walk_path(synth, ctl, path_xz: np.ndarray, fps: float, max_seconds: float | None, chunk: int = 4):
    """Run a synthesizer (the walker or the matcher) under its path controller `ctl` until the end is reached or the
    time budget is spent (`max_seconds`; default 3 × the time at the pace + 10 s, capped like a given one), and cut
    the frames at the closest approach to the path's last point. Returns (WalkFrames, end index)."""
    length = ctl.path_length_m
    need_s = length / max(ctl.speed_m_s, 0.1)
    if max_seconds is None:
        if need_s > validate.SECONDS_MAX:
            raise validate.ValidationError(
                f"the path is {length:.4g} m long: at {ctl.speed_m_s:g} m/s it needs about {need_s:.4g} s, more "
                f"than the {validate.SECONDS_MAX:g} s a walk may last; shorten the path")
        max_seconds = min(3.0 * need_s + 10.0, validate.SECONDS_MAX)
    else:
        max_seconds = validate.check_seconds(max_seconds, "max_seconds")
    n_max = max(1, int(math.ceil(max_seconds * fps)))
    parts, n = [], 0
    near_from = None  # first frame after which the root may be finishing (progress within 1.5 m of the end)
    while n < n_max and not ctl.reached:
        fr = synth.take(min(chunk, n_max - n))
        parts.append(fr)
        if near_from is None and ctl.progress_m >= length - 1.5:
            near_from = n
        n += len(fr)
    frames = WalkFrames(*(np.concatenate(c) for c in zip(*[(p.root_pos_m, p.local_quat, p.world_pos_m, p.blending,
                                                            p.clip, p.frame) for p in parts], strict=True)))
    if near_from is None:  # never came close: keep the whole walk
        end = len(frames)
    else:
        d_end = np.linalg.norm(frames.root_pos_m[near_from:, [0, 2]] - np.asarray(path_xz)[-1], axis=1)
        end = near_from + int(np.argmin(d_end)) + 1
    return WalkFrames(frames.root_pos_m[:end], frames.local_quat[:end], frames.world_pos_m[:end],
                      frames.blending[:end], frames.clip[:end], frames.frame[:end]), end


def standing_or_walking_start(tab: EdgeTables, x: float = 0.0, z: float = 0.0, facing_h: float = 0.0,
                              speed_m_s: float = DEFAULT_SPEED_M_S) -> tuple[int, float, float, float]:
    """A start walking forward at `speed_m_s` (0: the node that best stands still) at (x, z) facing `facing_h`:
    (node, x, z, root heading), as `start_pose`."""
    d = np.array([math.sin(facing_h), math.cos(facing_h)])
    node, _, _, h = start_pose(tab, np.array([[x, z], [x + d[0], z + d[1]]]), speed_m_s)
    return node, float(x), float(z), h


def follow_goal(graph, goal_xz, *, start: tuple[int, float, float, float] | None = None, seed: int = 0,
                min_transition_s: float = 0.5, max_seconds: float | None = None, chunk: int = 4,
                **controller_params):
    """Walk `graph` to the floor point `goal_xz` from `start` (node, x, z, root heading; default: walking forward
    at the pace from the origin facing +z). Stops when the root first comes within the reach radius, or after
    `max_seconds` (default: the straight-line time at the pace + 10 s). Returns (frames, walker, controller, the
    frame at which the goal was reached or None)."""
    ctl = make_controller("goal", graph, goal_xz=goal_xz, min_transition_s=min_transition_s, **controller_params)
    tab = ctl.tables()
    node, x, z, h = start if start is not None else standing_or_walking_start(tab, speed_m_s=ctl.speed_m_s)
    walker = Walker(graph, seed=seed, min_transition_s=min_transition_s)
    walker.place(x, z, h, node=node)
    walker.set_controller(ctl)
    g = np.asarray(goal_xz, np.float64).reshape(2)
    if max_seconds is None:
        max_seconds = float(np.hypot(g[0] - x, g[1] - z)) / max(ctl.speed_m_s, 0.1) + 10.0
    n_max = max(1, int(math.ceil(max_seconds * float(graph.group.fps))))
    parts, n, reached = [], 0, None
    while n < n_max and reached is None:
        fr = walker.take(min(chunk, n_max - n))
        parts.append(fr)
        d = np.linalg.norm(fr.root_pos_m[:, [0, 2]] - g, axis=1)
        hit = np.flatnonzero(d <= ctl.reach_radius_m)
        if hit.shape[0]:
            reached = n + int(hit[0])
        n += len(fr)
    frames = WalkFrames(*(np.concatenate(c) for c in zip(*[(p.root_pos_m, p.local_quat, p.world_pos_m, p.blending,
                                                            p.clip, p.frame) for p in parts], strict=True)))
    return frames, walker, ctl, reached


LEFT_PATH_M = 2.0  # a walk more than this far off the path at some frame has left it (a warning, not a result)
COVERED_MIN = 0.9  # a walk that covered less of the path than this share did not follow it


def path_metrics(frames, path_xz: np.ndarray, reach_m: float, progress_m: float | None = None) -> dict:
    """Errors of the root floor path `frames.root_pos_m[:, (x, z)]` against the polyline, whether it reached the end,
    and `covered_fraction`: the share of the path's length the walk covered (`progress_m`, the controller's
    forward-tracked arc length, over the length; without it the arc length of the point nearest the last frame).
    `followed` is False when the walk left the path (more than LEFT_PATH_M off it) or covered less than
    COVERED_MIN of it, or did not reach the end: then the numbers describe a failure, not a result."""
    root = frames.root_pos_m[:, [0, 2]]
    err = distance_to_polyline(root, path_xz)
    end_d = float(np.linalg.norm(root[-1] - path_xz[-1]))
    cum = polyline_arclength(path_xz)
    if progress_m is None:
        progress_m = project_on_polyline(root[-1], path_xz, cum, 0.0, float(cum[-1]))[0]
    covered = float(np.clip(progress_m / max(float(cum[-1]), 1e-9), 0.0, 1.0))
    reached = bool(end_d <= reach_m)
    return {
        "covered_fraction": covered,
        "left_path": bool(err.max() > LEFT_PATH_M),
        "followed": bool(reached and covered >= COVERED_MIN and err.max() <= LEFT_PATH_M),
        "path_length_m": float(polyline_arclength(path_xz)[-1]),
        "walked_length_m": float(np.linalg.norm(np.diff(root, axis=0), axis=1).sum()),
        "mean_error_m": float(err.mean()),
        "max_error_m": float(err.max()),
        "end_distance_m": end_d,
        "reached_end": reached,
    }
