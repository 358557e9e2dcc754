"""Footskate cleanup (Kovar, Schreiner, Gleicher, SCA 2002; METHOD.md §9) on synthesized walks.

Steps, per foot, vectorised over frames (the only loops run over the feet and the legs' three joints):
1. **Plants.** The toe (mgcore.physics.quality.foot_joints) is planted where its height above the floor is below
   `contact_height_m` — the floor the quality measure uses: each frame's source clip's floor, blends interpolated
   (mgcore.physics.quality.clip_floors / walk_floor_m), never one recomputed from the motion being cleaned — whatever
   its speed (`contact_speed_m_s` is no gate by default: a fast slide inside the contact band is the worst skate,
   not a swing); gaps of ≤ 2 frames are closed, runs shorter than 2 frames dropped; then each plant is held up to
   EXTEND_FRAMES more each side while the toe is still below the contact height.
2. **Lock.** Each plant's toe is locked at its mean world position over the plant's first `mean_frames` frames
   (Kovar: the whole plant; a bounded window lets the viewer clean a stream with a fixed lookahead, and the toe of a
   planted foot hardly moves anyway). The ankle target keeps the foot's own world rotation:
   `ankle = toe_lock − R_foot · toe_offset`.
3. **Blend.** The lock weight ramps in over `blend_frames` before a plant and out over as many after it (smoothstep);
   the ankle target is the lerp of the original ankle and the locked one (its height with w⁴). While a ramp moves
   the toe along the floor (0 < w < 1) its target is kept at least `contact_height_m` above the floor: a lock is
   released by lifting the toe, then sliding it to catch up, never by dragging it through the contact band.
4. **Root height.** Where a leg cannot reach its target (hip–ankle distance beyond 0.995 of the leg's length), the
   root is lowered (at most MAX_ROOT_DROP_M) by the height that makes it reachable, as a max filter then a moving
   average over ±`blend_frames` so that the drop is smooth; where the root is lowered, a foot that is not planted
   keeps its original world position (the IK bends its knee) instead of sinking with the root.
5. **Two-bone IK.** Thigh and shin are rotated analytically (law of cosines) so that the ankle reaches its target,
   the knee staying on the side of its original pose (nudged towards where the foot points, which keeps the plane
   steady when the leg is nearly straight); the foot keeps its world rotation. World positions are
   recomputed by forward kinematics.

`clean_frames(frames, group)` cleans a finished walk (mgcore.synthesis.walk.WalkFrames). `StreamCleaner` does the same
on a stream: it outputs blocks of `BLOCK` frames, each computed from the raw frames `HISTORY` before to `lookahead`
after it, so that playing frame by frame or in bulk gives the same frames (Walker(cleanup=True) uses it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from mgcore.motion.kinematics import forward_kinematics
from mgcore.physics.quality import CONTACT_HEIGHT_M, clip_floors, foot_joints, walk_floor_m

CONTACT_SPEED_M_S = math.inf  # no speed gate: a 1 m/s gate let 4 m/s slides inside the band through
BLEND_FRAMES = 3
MEAN_FRAMES = 6
EXTEND_FRAMES = 4
REACH_FRACTION = 0.995
MAX_ROOT_DROP_M = 0.05  # a deeper crouch looks worse than the little skate it would remove
BLOCK = 8
HISTORY = 90  # raw frames a block sees before it: a plant (no speed gate: up to ~2 s in band) must start inside


@dataclass(frozen=True)
class Leg:
    """Joint indices of one leg (hip = thigh joint, knee, ankle, toe) and its bone lengths (m)."""

    hip: int
    knee: int
    ankle: int
    toe: int
    thigh_m: float
    shin_m: float


def legs(skeleton) -> list[Leg]:
    """The legs of a biped skeleton: per toe joint (mgcore.physics.quality.foot_joints) the ankle, knee and hip above
    it. ValueError when the chain is shorter."""
    parents = np.asarray(skeleton.parents)
    offsets = np.asarray(skeleton.offsets, dtype=np.float64)
    out = []
    for toe in foot_joints(skeleton).tolist():
        ankle = int(parents[toe])
        knee = int(parents[ankle]) if ankle >= 0 else -1
        hip = int(parents[knee]) if knee >= 0 else -1
        if min(ankle, knee, hip) < 0 or parents[hip] < 0:
            raise ValueError(f"footskate cleanup needs hip–knee–ankle–toe chains; joint {skeleton.names[toe]} has "
                             "fewer joints above it")
        out.append(Leg(hip, knee, ankle, int(toe), float(np.linalg.norm(offsets[knee])),
                       float(np.linalg.norm(offsets[ankle]))))
    return out


def source_floors_m(group, legs_: list[Leg]) -> np.ndarray:
    """The floor each source clip sets `[C]` (m): mgcore.physics.quality.clip_floors of the legs' toes."""
    return clip_floors(group.world_pos_m, group.skeleton, group.clip_ranges,
                       feet=np.array([leg.toe for leg in legs_]))


def _runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Starts and ends (exclusive) of the True runs of a boolean `[n]`."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return np.flatnonzero(d == 1), np.flatnonzero(d == -1)


def plants(toe_pos_m: np.ndarray, floor_y, fps: float, contact_height_m: float = CONTACT_HEIGHT_M,
           contact_speed_m_s: float = CONTACT_SPEED_M_S) -> np.ndarray:
    """`[n]` bool: the toe is planted (height above `floor_y` — a number or `[n]` per frame — and speed below the
    thresholds; gaps ≤ 2 frames closed, runs < 2 frames dropped)."""
    n = toe_pos_m.shape[0]
    if n == 0:
        return np.zeros(0, bool)
    step = np.zeros(n)
    step[1:] = np.linalg.norm(np.diff(toe_pos_m[:, [0, 2]], axis=0), axis=1)
    if n > 1:
        step[0] = step[1]
    contact = (toe_pos_m[:, 1] - floor_y < contact_height_m) & (step * fps < contact_speed_m_s)
    s, e = _runs(~contact)
    inner = (s > 0) & (e < n) & (e - s <= 2)
    for a, b in zip(s[inner].tolist(), e[inner].tolist(), strict=True):  # per gap, a few per second
        contact[a:b] = True
    s, e = _runs(contact)
    for a, b in zip(s[e - s < 2].tolist(), e[e - s < 2].tolist(), strict=True):
        contact[a:b] = False
    # Hold a plant while the toe is still in the contact zone, whatever its speed (toe-off, touch-down), up to
    # EXTEND_FRAMES each side: the lock is then released, and blended, above the floor, not along it.
    low = toe_pos_m[:, 1] - floor_y < contact_height_m
    grown = contact.copy()
    fwd = contact.copy()
    bwd = contact.copy()
    for _ in range(EXTEND_FRAMES):
        fwd[1:] = fwd[1:] | (fwd[:-1] & low[1:])
        bwd[:-1] = bwd[:-1] | (bwd[1:] & low[:-1])
    grown |= fwd | bwd
    return grown


def _smoothstep(x):
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def lock_targets(toe_pos_m: np.ndarray, planted: np.ndarray, blend_frames: int = BLEND_FRAMES,
                 mean_frames: int = MEAN_FRAMES) -> tuple[np.ndarray, np.ndarray]:
    """Per frame the lock weight `[n]` (1 inside a plant, smoothstep ramps of `blend_frames` around it) and the
    locked toe position `[n, 3]` of the plant with the largest weight there."""
    n = toe_pos_m.shape[0]
    w = np.zeros(n)
    target = toe_pos_m.copy()
    s, e = _runs(planted)
    if s.shape[0] == 0:
        return w, target
    cum = np.concatenate([np.zeros((1, 3)), np.cumsum(toe_pos_m, axis=0)])
    m_end = np.minimum(e, s + mean_frames)
    locks = (cum[m_end] - cum[s]) / (m_end - s)[:, None]
    # Height: the lowest over the same frames (a mean would lift the foot of a toe that comes down onto the floor).
    locks[:, 1] = [toe_pos_m[a:b, 1].min() for a, b in zip(s.tolist(), m_end.tolist(), strict=True)]
    f = np.arange(n)
    prev = np.searchsorted(s, f, side="right") - 1  # the plant that starts at or before f
    nxt = prev + 1  # the next plant
    b = max(int(blend_frames), 1)
    w_prev = np.zeros(n)
    ok = prev >= 0
    after = f[ok] - e[prev[ok]]  # ≥ 0 once the plant has ended
    w_prev[ok] = np.where(after < 0, 1.0, _smoothstep(1.0 - (after + 1) / (b + 1)))
    w_next = np.zeros(n)
    ok_n = nxt < s.shape[0]
    before = s[nxt[ok_n]] - f[ok_n]
    w_next[ok_n] = _smoothstep(1.0 - before / (b + 1))
    use_next = w_next > w_prev
    w = np.maximum(w_prev, w_next)
    pick = np.where(use_next, nxt, prev)
    has = w > 0
    target[has] = locks[pick[has]]
    return w, target


def _rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """`[n, 3, 3]` the smallest rotation taking direction a `[n, 3]` to direction b (Rodrigues)."""
    a = a / np.maximum(np.linalg.norm(a, axis=-1, keepdims=True), 1e-12)
    b = b / np.maximum(np.linalg.norm(b, axis=-1, keepdims=True), 1e-12)
    v = np.cross(a, b)
    c = np.sum(a * b, axis=-1)
    k = np.zeros(a.shape[:-1] + (3, 3))
    k[..., 0, 1], k[..., 0, 2] = -v[..., 2], v[..., 1]
    k[..., 1, 0], k[..., 1, 2] = v[..., 2], -v[..., 0]
    k[..., 2, 0], k[..., 2, 1] = -v[..., 1], v[..., 0]
    scale = 1.0 / np.maximum(1.0 + c, 1e-9)
    return np.eye(3) + k + (k @ k) * scale[..., None, None]


def _matrix_to_quat(m: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    shape = m.shape[:-2]
    return Rotation.from_matrix(m.reshape(-1, 3, 3)).as_quat().reshape(shape + (4,))


@dataclass(frozen=True)
class CleanupParams:
    contact_height_m: float = CONTACT_HEIGHT_M
    contact_speed_m_s: float = CONTACT_SPEED_M_S
    blend_frames: int = BLEND_FRAMES
    mean_frames: int = MEAN_FRAMES

    @property
    def lookahead(self) -> int:
        """Raw frames after a frame that its cleaned pose depends on: the root drop's two filters, a plant's ramp-in,
        its lock mean and its extension back in time, the gap closing and the speed difference."""
        return 3 * self.blend_frames + 1 + self.mean_frames + EXTEND_FRAMES + 4  # + gap closing and speed


def clean_arrays(root_pos_m: np.ndarray, local_quat: np.ndarray, world_pos_m: np.ndarray, skeleton, legs_: list[Leg],
                 floor_y, fps: float, params: CleanupParams = CleanupParams()):
    """Cleaned (root_pos_m [n, 3], local_quat [n, J, 4], world_pos_m [n, J, 3]) of one continuous motion;
    `floor_y`: the floor (m), a number or `[n]` per frame (the source clips' floors under the frames)."""
    n = root_pos_m.shape[0]
    if n == 0:
        return root_pos_m, local_quat, world_pos_m
    parents = np.asarray(skeleton.parents)
    offsets = np.asarray(skeleton.offsets, dtype=np.float64)
    _, world_rot = forward_kinematics(parents, offsets, local_quat, root_pos_m)
    up = np.array([0.0, 1.0, 0.0])
    floor_arr = np.broadcast_to(np.asarray(floor_y, dtype=np.float64), (n,))
    targets, weights = [], []
    drop = np.zeros(n)
    for leg in legs_:
        toe = world_pos_m[:, leg.toe]
        planted = plants(toe, floor_arr, fps, params.contact_height_m, params.contact_speed_m_s)
        w, lock = lock_targets(toe, planted, params.blend_frames, params.mean_frames)
        r_foot = world_rot[:, leg.ankle]
        locked_ankle = lock - r_foot @ offsets[leg.toe]
        ankle = world_pos_m[:, leg.ankle]
        # Along the floor the lock blends with w; its height lets go faster (w⁴), so that a released toe rises to
        # its own swing height before it slides to catch up.
        wv = np.stack([w, w**4, w], axis=1)
        tgt = ankle + wv * (locked_ankle - ankle)
        # A ramp slides the toe to catch up: lift it out of the contact band first (release without dragging).
        ramp = (w > 0) & (w < 1)
        lift = np.maximum(0.0, floor_arr + params.contact_height_m - (toe[:, 1] + tgt[:, 1] - ankle[:, 1]))
        tgt[:, 1] += np.where(ramp, lift, 0.0)
        d = tgt - world_pos_m[:, leg.hip]
        reach = REACH_FRACTION * (leg.thigh_m + leg.shin_m)
        r2 = d[:, 0] ** 2 + d[:, 2] ** 2
        need = -d[:, 1] - np.sqrt(np.maximum(reach * reach - r2, 0.0))
        drop = np.maximum(drop, np.where(w > 0, np.clip(need, 0.0, MAX_ROOT_DROP_M), 0.0))
        targets.append(tgt)
        weights.append(w)
    if not any(w.any() for w in weights):
        return root_pos_m, local_quat, world_pos_m
    b = max(int(params.blend_frames), 1)
    pad = np.pad(drop, b, mode="edge")
    win = np.lib.stride_tricks.sliding_window_view(pad, 2 * b + 1)
    drop = win.max(axis=1)
    pad = np.pad(drop, b, mode="edge")
    drop = np.lib.stride_tricks.sliding_window_view(pad, 2 * b + 1).mean(axis=1)
    root = root_pos_m.copy()
    root[:, 1] -= drop
    quat = local_quat.copy()
    rot = world_rot.copy()
    shift = drop[:, None] * up
    for leg, tgt, w in zip(legs_, targets, weights, strict=True):
        f = np.flatnonzero((w > 0) | (drop > 1e-9))  # a lowered root: the other foot keeps its place too
        if f.shape[0] == 0:
            continue
        hip = world_pos_m[f, leg.hip] - shift[f]
        knee = world_pos_m[f, leg.knee] - shift[f]
        ankle = world_pos_m[f, leg.ankle] - shift[f]
        t = tgt[f]
        l1, l2 = leg.thigh_m, leg.shin_m
        dvec = t - hip
        dist = np.linalg.norm(dvec, axis=1)
        u = dvec / np.maximum(dist, 1e-9)[:, None]
        dist = np.clip(dist, abs(l1 - l2) + 1e-4, REACH_FRACTION * (l1 + l2))
        # The knee's side: its original offset from the hip–target line, plus a little of the foot's direction
        # (where the foot points, the knee bends), which keeps the plane steady when the leg is nearly straight.
        toe_dir = world_pos_m[f, leg.toe] - world_pos_m[f, leg.ankle]
        pole = (knee - hip) + 0.1 * (l1 + l2) * toe_dir / np.maximum(np.linalg.norm(toe_dir, axis=1, keepdims=True),
                                                                    1e-9)
        pole = pole - np.sum(pole * u, axis=1, keepdims=True) * u
        pole /= np.maximum(np.linalg.norm(pole, axis=1, keepdims=True), 1e-9)
        cos_a = np.clip((l1 * l1 + dist * dist - l2 * l2) / (2.0 * l1 * dist), -1.0, 1.0)
        knee_new = hip + l1 * (cos_a[:, None] * u + np.sqrt(1.0 - cos_a * cos_a)[:, None] * pole)
        ankle_new = hip + dist[:, None] * u
        r1 = _rotation_between(knee - hip, knee_new - hip)
        shin_old = np.einsum("nij,nj->ni", r1, ankle - knee)
        r2 = _rotation_between(shin_old, ankle_new - knee_new)
        g_hip = r1 @ rot[f, leg.hip]
        g_knee = r2 @ r1 @ rot[f, leg.knee]
        g_parent = rot[f, parents[leg.hip]]
        g_foot = rot[f, leg.ankle]  # the foot keeps its world rotation
        quat[f, leg.hip] = _matrix_to_quat(np.swapaxes(g_parent, 1, 2) @ g_hip)
        quat[f, leg.knee] = _matrix_to_quat(np.swapaxes(g_hip, 1, 2) @ g_knee)
        quat[f, leg.ankle] = _matrix_to_quat(np.swapaxes(g_knee, 1, 2) @ g_foot)
        rot[f, leg.hip], rot[f, leg.knee] = g_hip, g_knee
    # Keep each quaternion in the hemisphere of the original (no sign flips for exporters that interpolate).
    flip = np.sum(quat * local_quat, axis=-1) < 0
    quat[flip] *= -1.0
    world, _ = forward_kinematics(parents, offsets, quat, root)
    return root, quat, world


class Cleaner:
    """What cleanup needs of a group, computed once: its legs, its clips' floors (`clip_floor_m [C]`), fps, the blend
    window k of the walks it cleans (`window`: blends interpolate the floor; None: a blended frame takes its own
    clip's floor) and the parameters."""

    def __init__(self, group, params: CleanupParams = CleanupParams(), window: int | None = None):
        self.skeleton = group.skeleton
        self.legs = legs(group.skeleton)
        self.clip_floor_m = source_floors_m(group, self.legs)
        self.fps = float(group.fps)
        self.params = params
        self.window = window

    def floor(self, clip, blending) -> np.ndarray:
        """The floor under frames from clips `clip [n]` (`blending [n]`): mgcore.physics.quality.walk_floor_m."""
        clip = np.asarray(clip, dtype=np.int64)
        if self.window is None:
            return self.clip_floor_m[clip]
        return walk_floor_m(clip, blending, self.clip_floor_m, self.window)

    def arrays(self, root_pos_m, local_quat, world_pos_m, clip, blending):
        return clean_arrays(root_pos_m, local_quat, world_pos_m, self.skeleton, self.legs, self.floor(clip, blending),
                            self.fps, self.params)


def clean_frames(frames, group, params: CleanupParams = CleanupParams(), cleaner: Cleaner | None = None,
                 window: int | None = None):
    """A cleaned copy of a walk (mgcore.synthesis.walk.WalkFrames): same frames, feet locked where planted, against
    the floor of the clip each frame came from (`window`: the walk's blend window, so that blends interpolate it).
    (A `replace` of the frames, so that this module does not import the walker that uses it.)"""
    c = cleaner or Cleaner(group, params, window)
    root, quat, world = c.arrays(frames.root_pos_m, frames.local_quat, frames.world_pos_m, frames.clip,
                                 frames.blending)
    return replace(frames, root_pos_m=root, local_quat=quat, world_pos_m=world)


def clean_clips(group, params: CleanupParams = CleanupParams()) -> np.ndarray:
    """The source clips themselves cleaned, each on its own floor: world positions `[F, J, 3]` (m) of the group's
    frames. What "clean" can mean on this data: score it against the same floors (METHOD.md §7)."""
    c = Cleaner(group, params)
    out = np.empty_like(np.asarray(group.world_pos_m, dtype=np.float64))
    clip = np.asarray(group.clip_index, dtype=np.int64)
    for s, e in np.asarray(group.clip_ranges):  # one call per clip: locks never cross clips
        out[s:e] = c.arrays(group.root_pos_m[s:e], group.local_quat[s:e], group.world_pos_m[s:e], clip[s:e],
                            np.zeros(e - s, bool))[2]
    return out


class StreamCleaner:
    """Cleans a stream of raw frames in blocks of BLOCK, each from the raw frames HISTORY before it to the lookahead
    after it. `push(...)` raw arrays; `ready()` is how many cleaned frames `pop(n)` can give now; `needed(n)` how
    many more raw frames must be pushed before n can be popped."""

    def __init__(self, cleaner: Cleaner):
        self.cleaner = cleaner
        self.lookahead = cleaner.params.lookahead
        self._raw: list[np.ndarray] | None = None  # root, quat, world, blending, clip, frame over [base, base + len)
        self._base = 0
        self._out = 0  # absolute index of the next frame to pop
        self._done: list[np.ndarray] | None = None  # cleaned root, quat, world over [done_base, done_base + len)
        self._done_base = 0

    def _raw_len(self) -> int:
        return 0 if self._raw is None else int(self._raw[0].shape[0])

    def push(self, root, quat, world, blending, clip, frame) -> None:
        cols = [root, quat, world, blending, clip, frame]
        if self._raw is None:
            self._raw = [np.asarray(c).copy() for c in cols]
        else:
            self._raw = [np.concatenate([a, c]) for a, c in zip(self._raw, cols, strict=True)]

    def needed(self, n: int) -> int:
        """Raw frames still to push before pop(n)."""
        end = self._out + n
        g0 = self._done_base if self._done is not None else self._out  # where the block grid starts
        block_end = g0 + -(-(end - g0) // BLOCK) * BLOCK
        return max(0, block_end + self.lookahead - (self._base + self._raw_len()))

    def pending_raw(self) -> int:
        """Raw frames pushed but not popped yet."""
        return self._base + self._raw_len() - self._out

    def pop(self, n: int):
        """The next n cleaned frames: (root, quat, world, blending, clip, frame)."""
        if self.needed(n):
            raise ValueError(f"pop({n}) needs {self.needed(n)} more raw frames")
        end = self._out + n
        while self._done is None or self._done_base + self._done[0].shape[0] < end:
            self._clean_block(self._done_base + (0 if self._done is None else self._done[0].shape[0]))
        o0 = self._out - self._done_base
        cleaned = [c[o0:o0 + n] for c in self._done]
        r0 = self._out - self._base
        raw_tail = [c[r0:r0 + n] for c in self._raw[3:]]
        self._out = end
        self._trim()
        return (*cleaned, *raw_tail)

    def pop_raw(self, n: int):
        """The next n frames uncleaned (cleanup switched off with frames still buffered)."""
        n = min(n, self.pending_raw())
        r0 = self._out - self._base
        out = [c[r0:r0 + n] for c in self._raw]
        self._out += n
        self._done = None
        self._done_base = self._out
        self._trim()
        return out

    def _clean_block(self, b0: int) -> None:
        lo = max(self._base, b0 - HISTORY)
        hi = b0 + BLOCK + self.lookahead
        s, e = lo - self._base, hi - self._base
        root, quat, world = self.cleaner.arrays(self._raw[0][s:e], self._raw[1][s:e], self._raw[2][s:e],
                                                self._raw[4][s:e], self._raw[3][s:e])
        k0 = b0 - lo
        block = [root[k0:k0 + BLOCK], quat[k0:k0 + BLOCK], world[k0:k0 + BLOCK]]
        if self._done is None:
            self._done, self._done_base = block, b0
        else:
            self._done = [np.concatenate([a, c]) for a, c in zip(self._done, block, strict=True)]

    def _trim(self) -> None:
        keep_from = self._out - HISTORY
        cut = keep_from - self._base
        if self._raw is not None and cut > 4 * BLOCK:
            self._raw = [c[cut:] for c in self._raw]
            self._base += cut
        if self._done is not None:
            cut_d = self._out - self._done_base
            if cut_d > 4 * BLOCK:
                self._done = [c[cut_d:] for c in self._done]
                self._done_base += cut_d
