"""Motion matching: every frame of the data a candidate, a feature search a few times a second, inertialization.

A peer of the graph walker (mgcore.synthesis.walk.Walker) with its frame interface — `next_frame()`, `take(n)`,
`take_seconds(s)`, `WalkFrame`/`WalkFrames`, the `transitions` log, `set_controller`, `place`, `cleanup` — so that the
viewer, the recorder, `mg walk`/`mg path` and the controllers of mgcore.synthesis.control drive either (METHOD.md §13;
Clavet 2016, Holden et al. 2020, Bollo 2016).

Playback
--------
The matcher plays one source frame f of the group at a time, under a world transform T = (yaw θ, x, z) as the walker
does. At every frame it tells its controller where the root is (`Controller.observe`) and forms the desired velocity
(below); it searches (mgcore.synthesis.search, exact) when `search_interval_s` (0.1 s) has passed since the last
search, when the desired velocity turned by more than `replan_deg` (30°) or changed by more than `replan_speed_m_s`
(0.4 m/s) since then, and when f is no longer a candidate (within `end_margin_s` of its clip's end). The query is f's
own features (mgcore.synthesis.features) with the trajectory part replaced by the desired one; the frames within
`ignore_surrounding_s` of f in the data are excluded, f itself included as the option to play on. If the best frame b
is not f and costs less than (1 − `stay_bias`) (0.75) times f's own cost (or f is no candidate), the matcher jumps to
b: the bias keeps it from jumping between near-equal frames at every search.

Desired trajectory: a critically damped spring (mgcore.synthesis.springs, halflife `trajectory_halflife_s`) from the
root's current floor velocity to the desired one, and from the current facing to the desired facing (the direction
of the desired velocity; the facing is root heading + the group's `facing_offset`), sampled at ⅓, ⅔ and 1 s and put in
the root frame. The desired velocity, by the controller's mode: steer, its direction · speed; goal, towards the goal at
its speed, slowing within 1 m and 0 within 0.25 m; path, towards the point `max(0.8 s · speed, 0.6 m)` further along
the controller's (corner-rounded) path than its progress, slowing over the last 0.5 m; random mode (no controller, or
its random mode), a seeded stick: a new direction (the facing + U(−π, π)) and speed (U(`random_speed_m_s`)) every U(2,
4) s.

Transitions: inertialization
----------------------------
At a jump from f to b, T changes so that b's root floor point and heading are where the output would have been at f
(root paths stay continuous). The difference between the output pose at f (with any offset still decaying) and b's
pose under the new T — the root position (only its height differs) and velocity, the root's world rotation and every
joint's local rotation (as rotation vectors) and their angular velocities — becomes an offset that decays to 0 by a
critically damped spring of halflife `halflife_s` (0.1 s), added on top of the new motion: no cross-fade of two
motions. Frames within 3 halflives of a jump are flagged `blending`. The transition log records each jump when its
first frame is made: `from_frame` the last frame played, `to_frame` the first frame played (clip-local), `D` the
match cost (the squared feature distance of b), `lin`/`ang` the jump in whole-body momentum between f and b in the
world (kg·m/s, kg·m²/s; NaN without momenta).

Seeds and cleanup
-----------------
The seed draws the start frame (`rng.integers` over the candidates) and the random stick; everything else is
deterministic: the same group, options and seed give the same frames. `cleanup=True` returns frames cleaned by
mgcore.physics.footskate.StreamCleaner exactly as the walker does (the matching runs up to 32 frames ahead).
`follow_path` is `mgcore.synthesis.control.follow_path` for the matcher.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from mgcore.motion.kinematics import forward_kinematics, quat_conj, quat_mul, yaw_quat
from mgcore.synthesis.features import DEFAULT_END_MARGIN_S, FeatureDatabase, FeatureWeights, build_features
from mgcore.synthesis.search import build_index, search, warm_up
from mgcore.synthesis.springs import damping, decay, quat_exp, quat_log, spring_to_velocity
from mgcore.synthesis.walk import TransitionRecord, WalkFrame, WalkFrames, _heading, take_through_cleanup

METHODS = ("graph", "matching")
DEFAULT_MOMENTUM_WEIGHT = 0.25  # chosen by bench/matching_compare.py on its selection seeds (docs/matching.md)


@dataclass(frozen=True)
class MatchOptions:
    """The matcher's options (module docstring); `weights` the feature weights (their default, momentum 0, is classic
    matching; the front ends — `--momentum-weight`, the viewer — start from DEFAULT_MOMENTUM_WEIGHT)."""

    weights: FeatureWeights = FeatureWeights()
    search_interval_s: float = 0.1
    halflife_s: float = 0.1
    trajectory_halflife_s: float = 0.25
    ignore_surrounding_s: float = 0.25
    end_margin_s: float = DEFAULT_END_MARGIN_S
    replan_deg: float = 30.0
    replan_speed_m_s: float = 0.4
    random_speed_m_s: tuple = (0.8, 1.6)
    stay_bias: float = 0.25

    def __post_init__(self) -> None:
        for name in ("search_interval_s", "halflife_s", "trajectory_halflife_s", "end_margin_s"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a number of seconds > 0, got {v}")
        if not (0.0 <= self.stay_bias < 1.0):
            raise ValueError(f"stay_bias must be from 0 to below 1, got {self.stay_bias}")
        for name in ("ignore_surrounding_s", "replan_deg", "replan_speed_m_s"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v}")


def _rot_xz(theta: float, x, z):
    """R_y(θ)·(x, z), the walker's convention (yawing adds θ to a heading)."""
    c, s = math.cos(theta), math.sin(theta)
    return c * x + s * z, -s * x + c * z


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class _Offset:
    """An inertialization offset made at a jump: root position x0, velocity v0 `[3]` (world), rotation vectors r0 and
    angular velocities w0 `[J, 3]` (joint 0: the root's world rotation; others local); the root's six numbers (position,
    rotation vector) also as floats, with j = v0 + y·x0, for the per-frame reads."""

    __slots__ = ("x0", "v0", "r0", "w0", "root_x0", "root_v0", "root_j")

    def __init__(self, x0, v0, r0, w0, y):
        self.x0, self.v0, self.r0, self.w0 = x0, v0, r0, w0
        self.root_x0 = [float(a) for a in (*x0, *r0[0])]
        self.root_v0 = [float(b) for b in (*v0, *w0[0])]
        self.root_j = [b + y * a for a, b in zip(self.root_x0, self.root_v0, strict=True)]


def _qexp(rx: float, ry: float, rz: float) -> tuple:
    a = math.sqrt(rx * rx + ry * ry + rz * rz)
    f = math.sin(0.5 * a) / a if a > 1e-12 else 0.5
    return rx * f, ry * f, rz * f, math.cos(0.5 * a)


def _qmul(a: tuple, b: tuple) -> tuple:
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz)


class Matcher:
    """Motion matching over a MotionGroup; `next_frame()` one frame at a time, `take(n)` in bulk (module docstring).

    `momentum`: the group's mgcore.physics.body.Momentum (needed for momentum features, and for the log's lin/ang);
    `features`: a FeatureDatabase built for these options, to share between matchers (one is built otherwise)."""

    def __init__(self, group, *, seed: int | None = 0, momentum=None, options: MatchOptions = MatchOptions(),
                 features: FeatureDatabase | None = None, cleanup: bool = False):
        self.options = options
        self._group = group
        self._fps = float(group.fps)
        self._dt = float(group.dt_s)
        self.db = features if features is not None else build_features(group, momentum, options.weights,
                                                                       options.end_margin_s)
        if self.db.n_frames != group.n_frames:
            raise ValueError(f"the features cover {self.db.n_frames} frames, the group {group.n_frames}")
        self.index = build_index(self.db.features, self.db.candidate)
        warm_up()
        self._root = np.asarray(group.root_pos_m, np.float64)
        self._quat = np.asarray(group.local_quat, np.float64)
        self._ranges = np.asarray(group.clip_ranges, np.int64)
        self._clip_of = np.asarray(group.clip_index, np.int64)
        self._names = [str(n) for n in group.clip_names]
        self._parents = np.asarray(group.skeleton.parents)
        self._offsets_m = np.asarray(group.skeleton.offsets, np.float64)
        from mgcore.physics.body import central_difference
        from mgcore.synthesis.control import facing_offset
        from mgcore.synthesis.walk import root_heading

        self._heading = root_heading(self._quat[:, 0])
        self._root_vel = central_difference(self._root, self._ranges, self._dt)
        self._facing = facing_offset(group)
        self._lin = None if momentum is None else np.asarray(momentum.linear, np.float64)
        self._ang = None if momentum is None else np.asarray(momentum.angular, np.float64)
        self._y = damping(options.halflife_s)
        self._y_traj = damping(options.trajectory_halflife_s)
        self._interval = max(1, int(round(options.search_interval_s * self._fps)))
        self._surround = int(round(options.ignore_surrounding_s * self._fps))
        self._blend_s = 3.0 * options.halflife_s
        self._traj_t = np.array(self.db.traj_frames, np.float64) / self._fps
        self._rng = np.random.default_rng(seed)
        cand = np.flatnonzero(self.db.candidate)
        if cand.shape[0] == 0:
            raise ValueError("no frame can be matched: every clip is shorter than the end margin "
                             f"({options.end_margin_s:g} s)")
        self._f = int(cand[self._rng.integers(cand.shape[0])])
        self._theta = self._tx = self._tz = 0.0
        self._offset: _Offset | None = None
        self._offs: dict[int, _Offset] = {}
        self._seg = -1  # id of the offset in effect (−1: none yet)
        self._t_off = 0.0  # seconds since that offset was made
        self._since_search = self._interval  # search at the first frame
        self._last_goal: np.ndarray | None = None
        self._controller = None
        self._stick_dir = None  # random mode: the seeded stick
        self._stick_speed = 1.0
        self._stick_next = 0
        self._emitted = 0  # raw frames made (the log's `frame`); frames made ahead wait in _buf
        self._buf: WalkFrames | None = None
        self._buf_pos = 0
        self._n_out = 0
        self._cleanup = False
        self._cleaner = None
        self._stream = None
        self.min_transition_s = 0.0  # the walker's option; matching jumps when the search says (kept for the UI)
        self.policy = "matching"
        self.transitions: list[TransitionRecord] = []
        self.searches = 0
        self.search_ms: list[float] = []
        self.desired_xz = np.zeros((0, 2))  # the last desired trajectory's world floor points (for overlays)
        if cleanup:
            self.cleanup = True

    # ---- the walker's interface ------------------------------------------------------------------------------
    @property
    def graph(self):
        """No graph: None (the viewer keeps its graph for the walker)."""
        return None

    def swap_graph(self, new_graph) -> None:
        """The viewer rebuilt its graph: nothing to do for matching."""

    @property
    def frames_emitted(self) -> int:
        return self._n_out

    @property
    def frames_since_transition(self) -> int:
        return int(round(self._t_off * self._fps)) if self._seg >= 0 else self._emitted

    @property
    def mean_transition_distance(self) -> float | None:
        """Mean match cost of the jumps taken so far (None before any)."""
        if not self.transitions:
            return None
        return float(np.mean([t.D for t in self.transitions]))

    @property
    def controller(self):
        return self._controller

    @property
    def blend_frames(self) -> int:
        """Frames flagged `blending` after a jump (3 halflives): the window of the quality measures' spans."""
        return max(1, int(math.ceil(self._blend_s * self._fps - 1e-9)))

    def set_controller(self, controller) -> None:
        """Take the desired motion from `controller` (mgcore.synthesis.control.Controller: its mode and target),
        or from the seeded random stick (None); from the next frame."""
        self._controller = controller

    def place(self, x_m: float, z_m: float, heading_rad: float, frame: int | None = None) -> None:
        """Before the first frame: start at group frame `frame` (default: the seeded start) with its root at floor
        point (x_m, z_m) and root heading `heading_rad`."""
        if self._emitted:
            raise ValueError("place() must come before the first frame")  # (nothing is made ahead before it)
        if frame is not None:
            if not (0 <= frame < self.db.n_frames and self.db.candidate[frame]):
                raise ValueError(f"frame {frame} is not a candidate frame of the group")
            self._f = int(frame)
        f = self._f
        self._theta = float(heading_rad) - float(self._heading[f])
        x, z = _rot_xz(self._theta, self._root[f, 0], self._root[f, 2])
        self._tx, self._tz = float(x_m) - x, float(z_m) - z

    def start_frame(self, speed_m_s: float) -> int:
        """The candidate frame whose next second best matches walking straight ahead (the facing) at `speed_m_s`:
        the smallest distance over the trajectory features."""
        db = self.db
        want = np.zeros(db.features.shape[1], np.float32)
        sin_f, cos_f = math.sin(self._facing), math.cos(self._facing)
        pos = np.concatenate([[sin_f * speed_m_s * t, cos_f * speed_m_s * t] for t in self._traj_t])
        dirs = np.tile([0.0, 1.0], len(self._traj_t))
        cols = [db.columns[g] for g in ("traj_pos", "traj_dir") if g in db.columns]
        if "traj_pos" in db.columns:
            want[db.columns["traj_pos"]] = db.normalise(pos, "traj_pos")
        if "traj_dir" in db.columns:
            want[db.columns["traj_dir"]] = db.normalise(dirs, "traj_dir")
        if not cols:
            return int(np.flatnonzero(db.candidate)[0])
        idx = np.concatenate([np.arange(s.start, s.stop) for s in cols])
        cost = ((db.features[:, idx] - want[idx]) ** 2).sum(axis=1)
        cost[~db.candidate] = np.inf
        return int(np.argmin(cost))

    def next_frame(self) -> WalkFrame:
        """The next frame. Without cleanup the frames up to the next scheduled search are made together (at most
        `search_interval_s` ahead: one pose batch instead of one per frame); the same frames as take()."""
        fr = self.take(1, ahead=max(1, self._interval - self._since_search))
        return WalkFrame(fr.root_pos_m[0], fr.local_quat[0], fr.world_pos_m[0], bool(fr.blending[0]),
                         int(fr.clip[0]), int(fr.frame[0]), self._n_out - 1)

    def take(self, n: int, ahead: int = 0) -> WalkFrames:
        """The next n frames in bulk (the same frames n calls of next_frame() give). `ahead`: make up to that many
        frames now, to return later."""
        n = int(n)
        frames = take_through_cleanup(self._stream, self._cleanup, n, lambda k: self._raw(k, ahead))
        self._n_out += max(n, 0)
        return frames

    def _raw(self, n: int, ahead: int = 0) -> WalkFrames:
        """n raw frames, those made ahead first; when more must be made, max(n, ahead) are."""
        n = max(int(n), 0)
        parts = []
        buf = self._buf
        if buf is not None and self._buf_pos < len(buf):
            k = min(n, len(buf) - self._buf_pos)
            parts.append(_cut(buf, self._buf_pos, self._buf_pos + k))
            self._buf_pos += k
            n -= k
        if n > 0 or not parts:
            m = max(n, int(ahead)) if n > 0 else 0
            fr = self._take_raw(m)
            self._buf, self._buf_pos = fr, n
            parts.append(_cut(fr, 0, n))
        if len(parts) == 1:
            return parts[0]
        return WalkFrames(*(np.concatenate(c) for c in zip(*[_cols(p) for p in parts], strict=True)))

    def take_seconds(self, seconds: float) -> WalkFrames:
        return self.take(int(round(seconds * self._fps)))

    @property
    def cleanup(self) -> bool:
        """Footskate cleanup of the frames returned (as the walker's); settable, effective from the next frame."""
        return self._cleanup

    @cleanup.setter
    def cleanup(self, on: bool) -> None:
        on = bool(on)
        pending = self._stream is not None and self._stream.pending_raw() > 0
        if on and not self._cleanup and not pending:
            from mgcore.physics.footskate import Cleaner, StreamCleaner

            if self._cleaner is None:
                self._cleaner = Cleaner(self._group)
            self._stream = StreamCleaner(self._cleaner)
        self._cleanup = on

    def stats(self) -> dict:
        ms = np.asarray(self.search_ms) if self.search_ms else np.zeros(1)
        return {"searches": self.searches, "transitions": len(self.transitions),
                "search_ms_mean": float(ms.mean()), "search_ms_max": float(ms.max())}

    # ---- frames ----------------------------------------------------------------------------------------------
    def _take_raw(self, n: int) -> WalkFrames:
        n = max(int(n), 0)
        fs = np.empty(n, np.int64)
        tr = np.empty((n, 3))
        seg = np.empty(n, np.int64)
        tt = np.empty(n)
        for k in range(n):  # per frame: a few scalars and, now and then, a search
            self._tick()
            fs[k] = self._f
            tr[k] = self._theta, self._tx, self._tz
            seg[k], tt[k] = self._seg, self._t_off
            self._f += 1
            self._t_off += self._dt
            self._since_search += 1
            self._emitted += 1
        out = self._poses(fs, tr, seg, tt)
        self._offs = {k: v for k, v in self._offs.items() if k == self._seg}
        return out

    def _poses(self, fs, tr, seg, tt) -> WalkFrames:
        """Frames fs under transforms tr `[n, 3]`, with the offsets seg decayed to times tt (vectorised)."""
        th, tx, tz = tr[:, 0], tr[:, 1], tr[:, 2]
        c, s = np.cos(th), np.sin(th)
        src = self._root[fs]
        root = src.copy()
        root[:, 0] = c * src[:, 0] + s * src[:, 2] + tx
        root[:, 2] = -s * src[:, 0] + c * src[:, 2] + tz
        quat = self._quat[fs].copy()
        quat[:, 0] = quat_mul(yaw_quat(th), quat[:, 0])
        for sid in np.unique(seg[seg >= 0]).tolist():
            sel = np.flatnonzero(seg == sid)
            o = self._offs[sid]
            x, _ = decay(o.x0, o.v0, self._y, tt[sel])
            r, _ = decay(o.r0, o.w0, self._y, tt[sel])
            root[sel] += x
            quat[sel] = quat_mul(quat_exp(r), quat[sel])
        world = forward_kinematics(self._parents, self._offsets_m, quat, root)[0]
        starts = self._ranges[self._clip_of[fs], 0]
        blending = (seg >= 0) & (tt < self._blend_s - 1e-9)
        return WalkFrames(root, quat, world, blending, self._clip_of[fs], fs - starts)

    # ---- decisions -------------------------------------------------------------------------------------------
    def _output_now(self):
        """The output at frame f (offset included): root position and velocity `[3]` (world), root heading. Plain
        floats: it runs every frame."""
        f = self._f
        th = self._theta
        c, s = math.cos(th), math.sin(th)
        rx, ry, rz = self._root[f]
        vx, vy, vz = self._root_vel[f]
        p = [c * rx + s * rz + self._tx, ry, -s * rx + c * rz + self._tz]
        v = [c * vx + s * vz, vy, -s * vx + c * vz]
        h = th + float(self._heading[f])
        if self._seg >= 0:
            o = self._offs[self._seg]
            t = self._t_off
            e = math.exp(-self._y * t)
            x = [e * (a + j * t) for a, j in zip(o.root_x0, o.root_j, strict=True)]
            dx = [e * (b - j * self._y * t) for b, j in zip(o.root_v0, o.root_j, strict=True)]
            p = [p[0] + x[0], p[1] + x[1], p[2] + x[2]]
            v = [v[0] + dx[0], v[1] + dx[1], v[2] + dx[2]]
            qx, qy, qz, qw = self._quat[f, 0]
            sh, ch = math.sin(0.5 * th), math.cos(0.5 * th)
            yq = (ch * qx + sh * qz, ch * qy + sh * qw, ch * qz - sh * qx, ch * qw - sh * qy)  # yaw(θ)·q
            h = _heading(_qmul(_qexp(x[3], x[4], x[5]), yq))
        return np.array(p), np.array(v), h

    def _tick(self) -> None:
        """Before frame f plays: observe, form the desired velocity, search when due and jump if it says so."""
        p, v, h = self._output_now()
        ctl = self._controller
        if ctl is not None:
            ctl.observe(p[[0, 2]])
        goal = self._desired_velocity(p[[0, 2]], h)
        f = self._f
        due = self._since_search >= self._interval or not self.db.candidate[f]
        if not due and self._last_goal is not None:
            due = _sharp_change(self._last_goal, goal, self.options.replan_deg, self.options.replan_speed_m_s)
        if not due:
            return
        q = self._query(f, v, h, goal, p)
        lo = max(int(self._ranges[self._clip_of[f], 0]), f - self._surround)
        hi = min(int(self._ranges[self._clip_of[f], 1]), f + self._surround + 1)
        t0 = time.perf_counter()
        b, cost = search(self.index, q, f, lo, hi)
        self.search_ms.append((time.perf_counter() - t0) * 1e3)
        self.searches += 1
        self._since_search = 0
        self._last_goal = goal
        if b < 0:  # nothing allowed (tiny data): back to the start of the clip
            b, cost = int(self._ranges[self._clip_of[f], 0]), float("nan")
        if b != f and self.db.candidate[f] and self.options.stay_bias > 0:
            stay = float(np.sum((self.db.features[f] - q) ** 2, dtype=np.float64))
            if cost >= (1.0 - self.options.stay_bias) * stay:  # not enough better: play on
                b = f
        if b != f:
            self._jump(b, cost, p, v, h)

    def _desired_velocity(self, root_xz: np.ndarray, h: float) -> np.ndarray:
        """`[2]` the floor velocity (m/s, world) the controller (or the random stick) asks for now."""
        ctl = self._controller
        mode = "random" if ctl is None else ctl.mode
        if mode == "steer":
            t = ctl.target_xz()
            return (t[1] - t[0]) if len(t) >= 2 else np.zeros(2)
        if mode == "goal":
            to = ctl.target_xz()[0] - root_xz
            d = float(np.linalg.norm(to))
            speed = ctl.speed_m_s * min(1.0, max(0.0, (d - 0.25) / 0.75))
            return to / d * speed if d > 1e-9 else np.zeros(2)
        if mode == "path":
            return self._path_velocity(ctl, root_xz)
        if self._emitted >= self._stick_next:  # the seeded random stick
            ang = h + self._facing + float(self._rng.uniform(-math.pi, math.pi))
            self._stick_dir = np.array([math.sin(ang), math.cos(ang)])
            self._stick_speed = float(self._rng.uniform(*self.options.random_speed_m_s))
            self._stick_next = self._emitted + int(round(float(self._rng.uniform(2.0, 4.0)) * self._fps))
        return self._stick_dir * self._stick_speed

    def _path_velocity(self, ctl, root_xz: np.ndarray) -> np.ndarray:
        path = ctl.planned_path_xz()
        cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
        length = float(cum[-1])
        speed = ctl.speed_m_s
        s = min(ctl.progress_m + max(0.8 * speed, 0.6), length)
        carrot = np.array([np.interp(s, cum, path[:, 0]), np.interp(s, cum, path[:, 1])])
        to = carrot - root_xz
        d = float(np.linalg.norm(to))
        left = float(np.linalg.norm(path[-1] - root_xz)) if s >= length else d + length - s
        if ctl.reached or d < 1e-9:
            return np.zeros(2)
        return to / d * speed * min(1.0, left / 0.5)

    def _query(self, f: int, v: np.ndarray, h: float, goal: np.ndarray, p: np.ndarray) -> np.ndarray:
        """f's features with the desired trajectory (module docstring) in place of its own."""
        db = self.db
        q = db.features[f].copy()
        t = self._traj_t
        disp, _ = spring_to_velocity(v[[0, 2]], goal, self._y_traj, t)  # [3, 2] world floor displacement
        c, s = math.cos(h), math.sin(h)
        local = np.stack([c * disp[:, 0] - s * disp[:, 1], s * disp[:, 0] + c * disp[:, 1]], axis=1)
        self.desired_xz = p[[0, 2]] + np.concatenate([np.zeros((1, 2)), disp])
        phi0 = h + self._facing
        speed = float(np.linalg.norm(goal))
        phi_goal = math.atan2(goal[0], goal[1]) if speed > 0.1 else phi0
        yaw_rate = self._yaw_rate(f)
        dphi, _ = decay(np.array(_wrap(phi0 - phi_goal)), np.array(yaw_rate), self._y_traj, t)
        dh = (phi_goal + dphi.reshape(-1)) - phi0  # heading change at each sample
        if "traj_pos" in db.columns:
            q[db.columns["traj_pos"]] = db.normalise(local.reshape(-1), "traj_pos")
        if "traj_dir" in db.columns:
            q[db.columns["traj_dir"]] = db.normalise(np.stack([np.sin(dh), np.cos(dh)], axis=1).reshape(-1),
                                                     "traj_dir")
        return q

    def _yaw_rate(self, f: int) -> float:
        lo, hi = self._pair(f)
        return _wrap(float(self._heading[hi] - self._heading[lo])) / ((hi - lo) * self._dt) if hi > lo else 0.0

    def _pair(self, f: int) -> tuple[int, int]:
        """The frames a forward difference at f uses (backward at its clip's last frame)."""
        e = int(self._ranges[self._clip_of[f], 1])
        s = int(self._ranges[self._clip_of[f], 0])
        return (f, f + 1) if f + 1 < e else (max(s, f - 1), f)

    def _angular_velocity(self, f: int, theta: float) -> tuple[np.ndarray, np.ndarray]:
        """Pose at f under yaw θ: local quaternions `[J, 4]` (root in the world) and angular velocities `[J, 3]`
        (rad/s; root in the world, others in their parent's frame)."""
        lo, hi = self._pair(f)
        y = yaw_quat(theta)
        q_lo, q_hi = self._quat[lo].copy(), self._quat[hi].copy()
        q_lo[0], q_hi[0] = quat_mul(y, q_lo[0]), quat_mul(y, q_hi[0])
        w = quat_log(quat_mul(q_hi, quat_conj(q_lo))) / (max(hi - lo, 1) * self._dt)
        q = self._quat[f].copy()
        q[0] = quat_mul(y, q[0])
        return q, w

    def _jump(self, b: int, cost: float, p: np.ndarray, v: np.ndarray, h: float) -> None:
        """Play b next, aligned to the output at f, with the difference as an inertialization offset."""
        f = self._f
        q_src, w_src = self._angular_velocity(f, self._theta)
        q_out, w_out = q_src, w_src
        if self._seg >= 0:
            o = self._offs[self._seg]
            r, w = decay(o.r0, o.w0, self._y, [self._t_off])
            q_out = quat_mul(quat_exp(r[0]), q_src)
            w_out = w_src + w[0]
        theta_b = h - float(self._heading[b])
        x, z = _rot_xz(theta_b, self._root[b, 0], self._root[b, 2])
        tx, tz = float(p[0] - x), float(p[2] - z)
        vx, vz = _rot_xz(theta_b, self._root_vel[b, 0], self._root_vel[b, 2])
        q_b, w_b = self._angular_velocity(b, theta_b)
        x0 = np.array([0.0, p[1] - self._root[b, 1], 0.0])
        v0 = v - np.array([vx, self._root_vel[b, 1], vz])
        r0 = quat_log(quat_mul(q_out, quat_conj(q_b)))
        w0 = w_out - w_b
        lin = ang = float("nan")
        if self._lin is not None:
            lin = float(np.linalg.norm(_yaw_vec(self._theta, self._lin[f]) - _yaw_vec(theta_b, self._lin[b])))
            ang = float(np.linalg.norm(_yaw_vec(self._theta, self._ang[f]) - _yaw_vec(theta_b, self._ang[b])))
        ca, cb = int(self._clip_of[f]), int(self._clip_of[b])
        self.transitions.append(TransitionRecord(
            frame=self._emitted, from_clip=self._names[ca], from_frame=f - 1 - int(self._ranges[ca, 0]),
            to_clip=self._names[cb], to_frame=b - int(self._ranges[cb, 0]), D=float(cost), lin=lin, ang=ang))
        self._seg += 1
        self._offs[self._seg] = _Offset(x0, v0, r0, w0, self._y)
        self._t_off = 0.0
        self._theta, self._tx, self._tz = theta_b, tx, tz
        self._f = b


def _cols(fr: WalkFrames) -> tuple:
    return fr.root_pos_m, fr.local_quat, fr.world_pos_m, fr.blending, fr.clip, fr.frame


def _cut(fr: WalkFrames, a: int, b: int) -> WalkFrames:
    return WalkFrames(*(c[a:b] for c in _cols(fr)))


def _yaw_vec(theta: float, v: np.ndarray) -> np.ndarray:
    x, z = _rot_xz(theta, v[0], v[2])
    return np.array([x, v[1], z])


def _sharp_change(old: np.ndarray, new: np.ndarray, max_deg: float, max_speed: float) -> bool:
    """Whether the desired velocity turned by more than max_deg (both faster than 0.2 m/s) or changed speed by more
    than max_speed m/s."""
    a, b = math.hypot(old[0], old[1]), math.hypot(new[0], new[1])
    if abs(a - b) > max_speed:
        return True
    if a < 0.2 or b < 0.2:
        return False
    cos = (old[0] * new[0] + old[1] * new[1]) / (a * b)
    return cos < math.cos(math.radians(max_deg))


def momentum_for(group, body_table: str = "male", mass_kg: float = 75.0):
    """The group's whole-body momenta (mgcore.physics.body.compute_momentum) on a body built for its skeleton."""
    from mgcore.physics.body import build_body, compute_momentum

    return compute_momentum(group, build_body(group.skeleton, mass_kg=mass_kg, table=body_table))


def follow_path(group, path_xz: np.ndarray, *, seed: int = 0, speed_m_s: float | None = None,
                max_seconds: float | None = None, chunk: int = 4, momentum=None,
                options: MatchOptions = MatchOptions(), features: FeatureDatabase | None = None,
                **controller_params):
    """Match along `path_xz` `[P, 2]`: the matcher counterpart of mgcore.synthesis.control.follow_path (same
    controller, the same stop at the closest approach to the end). Returns (frames, matcher, controller, end)."""
    from mgcore.synthesis.control import make_controller, turning_radius_m, walk_path

    params = dict(controller_params)
    if speed_m_s is not None:
        params["speed_m_s"] = float(speed_m_s)
    params.setdefault("turn_radius_m", turning_radius_m(group))
    ctl = make_controller("path", None, path_xz=path_xz, **params)
    m = Matcher(group, seed=seed, momentum=momentum, options=options, features=features)
    d = np.asarray(path_xz[1], np.float64) - np.asarray(path_xz[0], np.float64)
    m.place(float(path_xz[0][0]), float(path_xz[0][1]), float(np.arctan2(d[0], d[1])) - m._facing,
            frame=m.start_frame(ctl.speed_m_s))
    m.set_controller(ctl)
    frames, end = walk_path(m, ctl, path_xz, float(group.fps), max_seconds, chunk)
    return frames, m, ctl, end
