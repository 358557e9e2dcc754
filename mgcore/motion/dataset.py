"""Load a folder of BVH clips into skeleton groups: metres, one frame rate, struct-of-arrays.

`load_motions(path)` finds every `*.bvh` (any case, recursively), parses each (a bad file becomes one `LoadError`
and the rest still load), converts units to metres, drops converter artefacts at the clip ends (`mgcore.motion.trim`),
low-passes what the physics differentiates at the native rate (`mgcore.motion.filtering`), resamples every clip to
the working frame rate, and concatenates the clips of each skeleton group (same joint names and topology) on one
frame axis, retargeted onto one group skeleton (`mgcore.motion.retarget`). Conventions are those of
`mgcore.motion.kinematics`: y up, metres, seconds, quaternions (x, y, z, w).

Position channels (METHOD.md §5): where a joint has them they are its translation and replace the OFFSET on those
axes (Blender, PyMO, MotionBuilder, GAMES-105); the OFFSET is used where there are none. `root_offset="add"` reads
OFFSET + channels instead. Either way `root_pos_m` is the absolute root position and the group skeleton's root
offset is 0 0 0.

Unit detection: the rest-pose (zero-rotation) extent of a human is 1.2–2.2 m; the candidate units (m, cm, mm, inch,
CMU's 0.056444 m) map disjoint ranges of file units into that interval, so at most one fits.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mgcore.base.validate import ValidationError, check_memory, format_bytes
from mgcore.motion import filtering, retarget
from mgcore.motion import trim as trimming
from mgcore.motion.bvh import BVHError, BVHFile, Skeleton, find_bvh_files, read_bvh
from mgcore.motion.kinematics import (
    euler_to_quat,
    forward_kinematics,
    quat_mul,
    quat_to_matrix,
    resample,
    rest_pose_positions,
)

# metres per file unit, by name (METHOD.md §5: CMU is (1/0.45)·2.54/100).
UNIT_CANDIDATES = {"m": 1.0, "cm": 0.01, "mm": 0.001, "inch": 0.0254, "cmu": 0.056444}
HUMAN_HEIGHT_RANGE_M = (1.2, 2.2)
TRIM_MODES = ("auto", "none")
ROOT_OFFSET_MODES = ("replace", "add")
GROUP_BY_MODES = ("names", "skeleton")
# Peak bytes per (frame, joint) while a group is assembled: the kept quaternions, positions and rotation matrices
# (16 float64), their per-clip copies before concatenation (16) and resample/FK temporaries (~16).
BYTES_PER_FRAME_JOINT = 48 * 8
FILTERED_BYTES_PER_FRAME_JOINT = 32 * 8  # the low-passed copies (mgcore.motion.filtering) and their temporaries


@dataclass
class LoadError:
    path: str
    message: str  # already includes "path:line:"

    def __str__(self) -> str:
        return self.message


@dataclass(eq=False)
class MotionGroup:
    """All clips of one skeleton group on one frame axis. F frames, J joints (End Sites included), C clips.

    Every array uses the one group skeleton: clips of other subjects (same joints and tree, other bone lengths)
    are retargeted onto it (`mgcore.motion.retarget`); `clip_offsets_m` keeps each clip's own bones for reporting."""

    id: int
    skeleton: Skeleton  # offsets in metres (the group's first clip's bones); root offset 0 0 0
    fps: float
    clip_names: list[str]
    clip_files: list[str]
    clip_sha256: list[str]
    clip_ranges: np.ndarray  # [C, 2] int64, (start, stop) with stop exclusive
    native_fps: np.ndarray  # [C]
    native_frames: np.ndarray  # [C] frames in the file (before trimming)
    scale_to_m: np.ndarray  # [C] metres per file unit
    height_m: np.ndarray  # [C] standing height: 95th percentile over frames of the posed vertical joint extent,
    #                       with the clip's own bones
    root_pos_m: np.ndarray  # [F, 3] absolute root position (on the group skeleton)
    local_quat: np.ndarray  # [F, J, 4] (x, y, z, w); identity at End Sites
    world_pos_m: np.ndarray  # [F, J, 3] forward kinematics with skeleton.offsets
    world_rot: np.ndarray  # [F, J, 3, 3]
    clip_index: np.ndarray  # [F] int64
    warnings: list[str] = field(default_factory=list)
    trimmed_frames: np.ndarray | None = None  # [C] native frames dropped at the clip ends (mgcore.motion.trim)
    repaired_frames: np.ndarray | None = None  # [C] native frames whose root teleport was repaired
    clip_offsets_m: np.ndarray | None = None  # [C, J, 3] each clip's own offsets (metres, group joint order)
    skeleton_set: np.ndarray | None = None  # [C] int64 bone-length set of each clip (0 = the group skeleton's)
    root_scale: np.ndarray | None = None  # [C] factor applied to each clip's root translation by the retargeting
    load_options: dict = field(default_factory=dict)  # trim, root_offset, group_by, filter_hz: what shaped the arrays
    # What the physics differentiates (mgcore.motion.filtering): forward kinematics of the joint signals low-passed
    # per clip at the native rate, then resampled. None when no clip is filtered (--filter-hz 0): use world_pos_m.
    filtered_pos_m: np.ndarray | None = None  # [F, J, 3]
    filtered_rot: np.ndarray | None = None  # [F, J, 3, 3]
    filter_cutoff_hz: np.ndarray | None = None  # [C] cutoff each clip was filtered with (0: unfiltered)
    # [C] the file's top joint per clip, when it is a static node folded into the joint that carries the motion (the
    # skeleton's root); None for clips rooted as written
    clip_static_top: list | None = None

    def __post_init__(self) -> None:
        c = len(self.clip_names)
        if self.trimmed_frames is None:
            self.trimmed_frames = np.zeros(c, dtype=np.int64)
        if self.repaired_frames is None:
            self.repaired_frames = np.zeros(c, dtype=np.int64)
        if self.clip_offsets_m is None:
            self.clip_offsets_m = np.broadcast_to(self.skeleton.offsets, (c, *self.skeleton.offsets.shape)).copy()
        if self.skeleton_set is None:
            self.skeleton_set = np.zeros(c, dtype=np.int64)
        if self.root_scale is None:
            self.root_scale = np.ones(c)
        if self.filter_cutoff_hz is None:
            self.filter_cutoff_hz = np.zeros(c)
        if self.clip_static_top is None:
            self.clip_static_top = [None] * c

    @property
    def derivative_pos_m(self) -> np.ndarray:
        """[F, J, 3] the joint positions to differentiate: the low-passed ones where the clips were filtered."""
        return self.world_pos_m if self.filtered_pos_m is None else self.filtered_pos_m

    @property
    def derivative_rot(self) -> np.ndarray:
        """[F, J, 3, 3] the joint rotations to differentiate (low-passed where the clips were filtered)."""
        return self.world_rot if self.filtered_rot is None else self.filtered_rot

    @property
    def dt_s(self) -> float:
        return 1.0 / self.fps

    @property
    def n_frames(self) -> int:
        return int(self.root_pos_m.shape[0])

    @property
    def n_clips(self) -> int:
        return len(self.clip_names)

    @property
    def n_skeletons(self) -> int:
        """Distinct bone-length sets among the clips (1 when every clip has the group skeleton's bones)."""
        return int(len(np.unique(self.skeleton_set))) if self.n_clips else 0

    @property
    def max_bone_length_diff(self) -> float:
        """Largest relative bone-length difference of any clip from the group skeleton (a fraction)."""
        return retarget.max_bone_length_diff(self.clip_offsets_m, self.skeleton.offsets)

    @property
    def joint_mask(self) -> np.ndarray:
        """[J] True for ROOT/JOINT entries (the point cloud), False for End Sites."""
        return ~self.skeleton.is_end_site

    def clip_skeleton(self, c: int) -> Skeleton:
        """Clip c's own skeleton (its file's bone lengths, metres, group joint order)."""
        return Skeleton(self.skeleton.names, self.skeleton.parents, self.clip_offsets_m[c], self.skeleton.is_end_site)

    def clip_slice(self, c: int) -> slice:
        start, stop = self.clip_ranges[c]
        return slice(int(start), int(stop))

    def clip_by_name(self, name: str) -> int:
        for c, n in enumerate(self.clip_names):
            if n == name or Path(self.clip_files[c]).stem == name:
                return c
        raise KeyError(f"no clip named {name!r} in group {self.id} (clips: {', '.join(self.clip_names)})")

    def mean_root_speed_m_s(self) -> np.ndarray:
        """[C] mean horizontal (xz) root speed of each clip."""
        out = np.zeros(self.n_clips)
        for c in range(self.n_clips):
            xz = self.root_pos_m[self.clip_slice(c)][:, [0, 2]]
            if len(xz) > 1:
                out[c] = np.linalg.norm(np.diff(xz, axis=0), axis=1).mean() * self.fps
        return out


@dataclass
class LoadResult:
    groups: list[MotionGroup]
    errors: list[LoadError]
    root: str
    options: dict = field(default_factory=dict)  # the load_motions options (fps, scale, trim, root_offset, group_by)

    def select_group(self, group_id: int | None = None) -> MotionGroup:
        """Group `group_id`, or the group with the most frames. ValueError (naming the ids there are) otherwise."""
        if not self.groups:
            raise ValueError(f"{self.root}: no loadable BVH clip")
        if group_id is None:
            return max(self.groups, key=lambda g: g.n_frames)
        for g in self.groups:
            if g.id == group_id:
                return g
        raise ValueError(f"no skeleton group {group_id}; groups are {[g.id for g in self.groups]}")

    @property
    def warnings(self) -> list[str]:
        """Every group's warning lines (trimmed clips, mixed proportions, translating joints)."""
        return [w for g in self.groups for w in g.warnings]


@dataclass
class _Clip:
    name: str
    bvh: BVHFile
    scale: float
    root_pos_m: np.ndarray  # [F, 3] native frames (after trimming)
    local_quat: np.ndarray  # [F, J, 4]
    offsets_m: np.ndarray  # [J, 3] file joint order, root offset 0 (absorbed into root_pos_m)
    warnings: list[str]
    trimmed: int = 0
    repaired: int = 0
    filtered_root_m: np.ndarray | None = None  # [F, 3] low-passed at the native rate (None: unfiltered)
    filtered_quat: np.ndarray | None = None  # [F, J, 4]
    cutoff_hz: float = 0.0
    static_top: str | None = None  # the file's static top joint, folded into its moving child (the root now)

    @property
    def fps(self) -> float:
        return 1.0 / self.bvh.frame_time_s


def rest_extent(skeleton: Skeleton) -> float:
    """The largest axis extent of the skeleton's rest pose (zero rotations), in its offsets' units: the size the unit
    detection and the --scale plausibility check compare with a human's. Largest axis: robust to z-up rest poses."""
    rest = rest_pose_positions(skeleton.parents, skeleton.offsets)
    return float(np.max(rest.max(axis=0) - rest.min(axis=0)))


def check_scale(result, scale, *, force: bool = False, option: str = "--scale") -> None:
    """With an explicit `scale`, every group's skeleton must come out a plausible human (1.2-2.2 m) unless
    `force`: `mg info DIR --scale 1000` on a metre file would make a 1,600 m person."""
    if scale is None or force:
        return
    lo, hi = HUMAN_HEIGHT_RANGE_M
    for g in getattr(result, "groups", result):
        h = rest_extent(g.skeleton)  # the group's offsets are in metres
        if not lo <= h <= hi:
            raise ValidationError(f"{option} {scale:g} makes group {g.id} ({g.clip_names[0]}) {h:.3g} m tall, not a "
                                  f"human {lo:g}-{hi:g} m; use {option} {scale * (1.75 / h):.3g} for 1.75 m, leave "
                                  "it out to detect the unit, or add --force")


def detect_scale(skeleton: Skeleton) -> tuple[float, float]:
    """(metres per unit, rest extent in file units). Raises ValueError when no candidate unit gives a human size."""
    extent = rest_extent(skeleton)
    lo, hi = HUMAN_HEIGHT_RANGE_M
    for scale in UNIT_CANDIDATES.values():
        if lo <= extent * scale <= hi:
            return scale, extent
    raise ValueError(
        f"cannot detect units: the rest pose is {extent:.4g} file units tall, which is no human height "
        f"({lo}-{hi} m) in m, cm, mm, inch or CMU units; pass --scale METRES_PER_UNIT"
    )


# A top joint whose channels vary by no more than this (file units or degrees) over the clip is static.
STATIC_TOP_TOLERANCE = 1e-4


def moving_child_under_static_top(bvh: BVHFile) -> int | None:
    """The joint that carries the motion when the file's top joint does not (another pipeline's static reference
    node, the pelvis under it translating): the top joint's only child with channels, when the top joint's own
    channels are constant and that child has position channels that change. None otherwise."""
    sk = bvh.skeleton
    kids = [k for k in np.flatnonzero(sk.parents == 0) if not sk.is_end_site[k]]
    if len(kids) != 1 or bvh.n_frames < 2:
        return None
    cols = bvh.channel_columns()
    top = bvh.motion[:, cols[0]]
    if top.size and float(np.ptp(top, axis=0).max()) > STATIC_TOP_TOLERANCE:
        return None
    k = int(kids[0])
    pos = [col for c, col in zip(bvh.channels[k], cols[k]) if c.endswith("position")]
    if not pos or float(np.ptp(bvh.motion[:, pos], axis=0).max()) <= STATIC_TOP_TOLERANCE:
        return None
    return k


def _subtree_bvh(bvh: BVHFile, k: int) -> BVHFile:
    """`bvh` with joint `k`'s subtree only (k the new root): its joints, channels and motion columns."""
    import dataclasses

    sk = bvh.skeleton
    keep = np.zeros(sk.n_joints, dtype=bool)
    keep[k] = True
    for j in range(k + 1, sk.n_joints):  # depth-first order: the subtree of k follows it
        keep[j] = keep[sk.parents[j]] if sk.parents[j] >= 0 else False
    index = np.cumsum(keep) - 1
    parents = np.array([index[p] if p >= 0 and keep[p] else -1 for p in sk.parents[keep]], dtype=np.int64)
    cols = bvh.channel_columns()
    kept_cols = np.concatenate([cols[j] for j in np.flatnonzero(keep)]).astype(np.int64)
    sub = Skeleton(tuple(n for n, m in zip(sk.names, keep) if m), parents, sk.offsets[keep], sk.is_end_site[keep])
    return dataclasses.replace(bvh, skeleton=sub, channels=[bvh.channels[j] for j in np.flatnonzero(keep)],
                               motion=bvh.motion[:, kept_cols])


def _convert(bvh: BVHFile, name: str, scale: float | None, root_offset: str = "replace") -> _Clip:
    """Raw channels → metres and quaternions at the native rate (the root position absolute, METHOD.md §5).

    A static top joint with one moving child (moving_child_under_static_top) is folded into that child, which
    becomes the root: its constant transform is composed into the child's per-frame position and rotation (as
    Blender's FK does), so alignment, trajectories, speed and control follow the joint that walks."""
    carrier = moving_child_under_static_top(bvh)
    if carrier is not None:
        full, bvh = bvh, _subtree_bvh(bvh, carrier)
        if scale is None:
            try:
                scale, _ = detect_scale(bvh.skeleton)
            except ValueError as exc:
                raise BVHError(bvh.path, None, str(exc)) from None
        clip = _convert_channels(bvh, name, scale, root_offset)
        top_q, top_p = _top_transform(full, scale, root_offset)
        k = carrier
        # The static top joint's transform composed into the carrier's: world = G_top · [R_k | t_k] per frame
        clip.root_pos_m = top_p + _local_translation(full, k, scale, root_offset) @ quat_to_matrix(top_q).T
        clip.local_quat[:, 0] = quat_mul(np.broadcast_to(top_q, clip.local_quat[:, 0].shape), clip.local_quat[:, 0])
        clip.warnings.append(f"{bvh.path}: the top joint {full.skeleton.names[0]!r} is static and "
                             f"{full.skeleton.names[k]!r} under it carries the motion: {full.skeleton.names[k]!r} is "
                             "the motion's root (alignment, trajectories, speed and control follow it)")
        clip.static_top = full.skeleton.names[0]
        return clip
    return _convert_channels(bvh, name, scale, root_offset)


def _convert_channels(bvh: BVHFile, name: str, scale: float | None, root_offset: str = "replace") -> _Clip:
    warnings: list[str] = []
    sk = bvh.skeleton
    if scale is None:
        try:
            scale, _ = detect_scale(sk)
        except ValueError as exc:
            raise BVHError(bvh.path, None, str(exc)) from None
    offsets_m = sk.offsets * scale
    n_frames, n_joints = bvh.n_frames, sk.n_joints
    local_quat = np.zeros((n_frames, n_joints, 4))
    local_quat[..., 3] = 1.0
    root_pos = np.broadcast_to(offsets_m[0], (n_frames, 3)).copy()
    for j, (chans, cols) in enumerate(zip(bvh.channels, bvh.channel_columns())):
        rot = [(c[0], col) for c, col in zip(chans, cols) if c.endswith("rotation")]
        pos = [("XYZ".index(c[0]), col) for c, col in zip(chans, cols) if c.endswith("position")]
        if rot:
            order = "".join(a for a, _ in rot)
            local_quat[:, j] = euler_to_quat(bvh.motion[:, [col for _, col in rot]], order)
        if pos:
            axes = [axis for axis, _ in pos]
            values = bvh.motion[:, [col for _, col in pos]] * scale  # [F, n] on `axes`
            if j == 0:
                if root_offset == "add":
                    root_pos[:, axes] += values
                else:
                    root_pos[:, axes] = values
            else:
                # Non-root translation channels are folded into the offset (mg's pose = root position + rotations).
                mean = values.mean(axis=0)
                if root_offset == "add":
                    offsets_m[j, axes] += mean
                else:
                    offsets_m[j, axes] = mean
                spread = float(np.abs(values - mean).max()) if n_frames else 0.0
                if spread > 1e-3:
                    warnings.append(f"{bvh.path}: joint {sk.names[j]!r} translates by up to {spread * 1000:.1f} mm; "
                                    "mg keeps its mean offset")
    offsets_m[0] = 0.0  # the root's OFFSET is in root_pos_m now
    return _Clip(name, bvh, scale, root_pos, local_quat, offsets_m, warnings)


def _local_translation(bvh: BVHFile, j: int, scale: float, root_offset: str) -> np.ndarray:
    """`[F, 3]` joint j's translation in its parent's frame, metres: its OFFSET with the position channels
    replacing (or, root_offset="add", added to) it on their axes."""
    t = np.broadcast_to(bvh.skeleton.offsets[j] * scale, (bvh.n_frames, 3)).copy()
    cols = bvh.channel_columns()[j]
    for c, col in zip(bvh.channels[j], cols):
        if c.endswith("position"):
            axis = "XYZ".index(c[0])
            t[:, axis] = bvh.motion[:, col] * scale + (t[:, axis] if root_offset == "add" else 0.0)
    return t


def _top_transform(bvh: BVHFile, scale: float, root_offset: str) -> tuple[np.ndarray, np.ndarray]:
    """The (static) top joint's rotation `[4]` and position `[3]` at frame 0."""
    rot = [(c[0], col) for c, col in zip(bvh.channels[0], bvh.channel_columns()[0]) if c.endswith("rotation")]
    q = np.array([0.0, 0.0, 0.0, 1.0])
    if rot:
        q = euler_to_quat(bvh.motion[:1, [col for _, col in rot]], "".join(a for a, _ in rot))[0]
    return q, _local_translation(bvh, 0, scale, root_offset)[0]


def _trim(clip: _Clip) -> None:
    """Drop the clip's converter artefacts in place (mgcore.motion.trim), with one warning line when any."""
    joints = ~clip.bvh.skeleton.is_end_site
    zero = ~np.any(clip.bvh.motion != 0.0, axis=1)
    plan = trimming.plan_trim(clip.root_pos_m, clip.local_quat[:, joints], clip.fps, zero)
    if not plan.changed:
        return
    clip.root_pos_m, clip.local_quat = trimming.apply_trim(clip.root_pos_m, clip.local_quat, plan)
    clip.trimmed, clip.repaired = plan.n_trimmed, len(plan.teleports)
    clip.warnings.append(f"{clip.bvh.path}: {plan.describe()} (converter artefacts; --trim none keeps them)")


def _filter(clip: _Clip, filter_hz: float | str) -> None:
    """Low-pass what the physics differentiates, at the clip's native rate, after trimming (mgcore.motion.filtering)."""
    root, quat, cutoff = filtering.filter_clip(clip.root_pos_m, clip.local_quat, clip.fps, filter_hz)
    if cutoff > 0:
        clip.filtered_root_m, clip.filtered_quat, clip.cutoff_hz = root, quat, cutoff


def _check_choice(value: str, name: str, choices: tuple[str, ...]) -> str:
    if value not in choices:
        raise ValueError(f"{name} must be one of {', '.join(choices)}, got {value!r}")
    return value


def load_motions(path: str | os.PathLike, fps: float = 30.0, scale: float | None = None, *, trim: str = "auto",
                 root_offset: str = "replace", group_by: str = "names",
                 filter_hz: float | str = filtering.DEFAULT_CUTOFF_HZ,
                 max_memory_bytes: float | None = None) -> LoadResult:
    """Load every BVH under `path` into skeleton groups at `fps` (0: keep native rates, which must agree per group).

    scale: metres per file unit, overriding unit detection for every file.
    trim: "auto" drops converter artefacts at the clip ends and repairs isolated root teleports (`mgcore.motion.trim`);
        "none" keeps every frame.
    root_offset: "replace" (position channels replace the OFFSET on their axes, as Blender reads them) or "add"
        (OFFSET + channels).
    group_by: "names" (one group per joint names + tree; other bone lengths are retargeted onto the group
        skeleton) or "skeleton" (one group per bone-length set too, no retargeting).
    filter_hz: low-pass cutoff (Hz) of what the physics differentiates, per clip at its native rate before
        resampling (`mgcore.motion.filtering`; `MotionGroup.filtered_pos_m`); "auto": Winter's residual analysis per
        clip; 0: off (the raw capture is differentiated).
    max_memory_bytes: refuse (ValueError naming --fps) when the resampled groups would need more; default: what
        mgcore.base.validate.check_memory allows (a share of the memory available now).
    """
    _check_choice(trim, "trim", TRIM_MODES)
    _check_choice(root_offset, "root_offset", ROOT_OFFSET_MODES)
    _check_choice(group_by, "group_by", GROUP_BY_MODES)
    filter_hz = filtering.check_filter_hz(filter_hz)
    options = {"trim": trim, "root_offset": root_offset, "group_by": group_by, "filter_hz": filter_hz}
    root = Path(path)
    files = find_bvh_files(root)
    errors: list[LoadError] = []
    clips: list[_Clip] = []
    for f in files:
        name = f.stem if root.is_file() else f.relative_to(root).with_suffix("").as_posix()
        try:
            bvh = read_bvh(f)
            if bvh.n_frames == 0:
                raise BVHError(f, None, "the clip has no frames")
            clip = _convert(bvh, name, scale, root_offset)
            if trim == "auto":
                _trim(clip)
            _filter(clip, filter_hz)
            clips.append(clip)
        except BVHError as exc:
            errors.append(LoadError(str(f), str(exc)))
    by_key: dict[tuple, list[_Clip]] = {}
    for clip in clips:
        by_key.setdefault((clip.bvh.skeleton.topology_key(),), []).append(clip)
    if group_by == "skeleton":  # split each topology by bone-length set
        split: dict[tuple, list[_Clip]] = {}
        for key, members in by_key.items():
            labels = retarget.bone_length_sets(np.stack([_in_order(c, members[0]) for c in members]))
            for clip, label in zip(members, labels.tolist()):
                split.setdefault((*key, label), []).append(clip)
        by_key = split
    plans = []
    for gid, members in enumerate(by_key.values()):
        group_fps = fps
        if fps == 0:
            rates = {round(c.fps, 6) for c in members}
            if len(rates) > 1:
                raise ValueError(f"--fps 0 keeps native rates, but the clips of skeleton group {gid} have "
                                 f"{sorted(rates)} fps; choose a working rate with --fps")
            group_fps = rates.pop()
        plans.append((gid, members, group_fps))
    _check_size(root, plans, fps, max_memory_bytes, filtered=any(c.cutoff_hz > 0 for c in clips))
    groups = [_assemble(gid, members, group_fps, options) for gid, members, group_fps in plans]
    return LoadResult(groups=groups, errors=errors, root=str(root),
                      options={"fps": fps, "scale": scale, **options})


def _resampled_frames(n_src: int, src_fps: float, dst_fps: float) -> int:
    """Frames `kinematics.resample` returns for n_src frames (without allocating them)."""
    if n_src < 2 or abs(src_fps - dst_fps) < 1e-6 * dst_fps:
        return n_src
    return int(math.floor((n_src - 1) / src_fps * dst_fps + 1e-3)) + 1


def _check_size(root: Path, plans, fps: float, max_memory_bytes: float | None, filtered: bool = False) -> None:
    """Refuse, before allocating, groups whose resampled arrays would not fit (`--fps 1e6` would need ~40 GB)."""
    frames = joints_frames = 0
    native = set()
    for _, members, group_fps in plans:
        for c in members:
            n = _resampled_frames(len(c.root_pos_m), c.fps, group_fps)
            frames += n
            joints_frames += n * c.bvh.skeleton.n_joints
            native.add(round(c.fps, 3))
    need = float(joints_frames) * (BYTES_PER_FRAME_JOINT + (FILTERED_BYTES_PER_FRAME_JOINT if filtered else 0))
    what = (f"{root}: resampling {sum(len(m) for _, m, _ in plans)} clips to {fps:g} fps ({frames:,} frames)"
            if fps else f"{root}: {frames:,} frames")
    hint = f"lower --fps (the clips are {', '.join(f'{r:g}' for r in sorted(native))} fps; 30 is the default)"
    if max_memory_bytes is None:
        check_memory(need, what, hint)
    elif need > max_memory_bytes:
        raise ValueError(f"{what} needs about {format_bytes(need)}, more than the limit of "
                         f"{format_bytes(max_memory_bytes)}; {hint}")


def _in_order(clip: _Clip, first: _Clip) -> np.ndarray:
    """The clip's offsets `[J, 3]` in the first clip's joint order."""
    index = {n: j for j, n in enumerate(clip.bvh.skeleton.names)}
    return clip.offsets_m[[index[n] for n in first.bvh.skeleton.names]]


def _assemble(gid: int, clips: list[_Clip], fps: float, options: dict) -> MotionGroup:
    roots, quats, positions, rotations, ranges, heights, scales = [], [], [], [], [], [], []
    filtered = any(c.cutoff_hz > 0 for c in clips)
    f_positions, f_rotations = [], []
    start = 0
    first = clips[0]
    sk0 = first.bvh.skeleton
    parents = sk0.parents
    own_offsets = np.stack([_in_order(c, first) for c in clips])  # [C, J, 3]
    group_offsets = own_offsets[0]
    sets = retarget.bone_length_sets(own_offsets)
    for c, clip in enumerate(clips):
        # Same joints and parents, but children may be listed in another order: map to the first clip's order.
        index = {n: j for j, n in enumerate(clip.bvh.skeleton.names)}
        perm = np.array([index[n] for n in sk0.names])
        root_m, factor = clip.root_pos_m, 1.0
        if sets[c] != sets[0]:
            root_m, factor = retarget.retarget_root(clip.root_pos_m, parents, own_offsets[c], group_offsets)
        root, quat = resample(root_m, clip.local_quat[:, perm], clip.fps, fps)
        pos, rot = forward_kinematics(parents, group_offsets, quat, root)
        if clip.cutoff_hz > 0:  # what the physics differentiates: the low-passed signals, retargeted alike
            f_root = clip.filtered_root_m
            if sets[c] != sets[0]:
                f_root, _ = retarget.retarget_root(f_root, parents, own_offsets[c], group_offsets)
            f_root, f_quat = resample(f_root, clip.filtered_quat[:, perm], clip.fps, fps)
            f_pos, f_rot = forward_kinematics(parents, group_offsets, f_quat, f_root)
            f_positions.append(f_pos)
            f_rotations.append(f_rot)
        elif filtered:
            f_positions.append(pos)
            f_rotations.append(rot)
        if sets[c] != sets[0]:  # the clip's own height: its own bones and unscaled root
            own, _ = forward_kinematics(parents, own_offsets[c], quat, root / factor)
        else:
            own = pos
        heights.append(float(np.percentile(np.ptp(own[..., 1], axis=1), 95)))  # robust to crouches and jumps
        scales.append(factor)
        roots.append(root)
        quats.append(quat)
        positions.append(pos)
        rotations.append(rot)
        ranges.append((start, start + len(root)))
        start += len(root)
    skeleton = Skeleton(sk0.names, parents, group_offsets, sk0.is_end_site)
    clip_ranges = np.array(ranges, dtype=np.int64)
    warnings = [w for c in clips for w in c.warnings]
    n_sets = len(np.unique(sets))
    if n_sets > 1:
        diff = retarget.max_bone_length_diff(own_offsets, group_offsets)
        warnings.append(f"skeleton group {gid} mixes {n_sets} bone-length sets (bones differ by up to "
                        f"{100 * diff:.1f} %): clips are retargeted onto {first.name}'s skeleton; "
                        "--group-by skeleton keeps them apart")
    return MotionGroup(
        id=gid,
        skeleton=skeleton,
        fps=float(fps),
        clip_names=[c.name for c in clips],
        clip_files=[str(Path(c.bvh.path).resolve()) for c in clips],
        clip_sha256=[c.bvh.sha256 for c in clips],
        clip_ranges=clip_ranges,
        native_fps=np.array([c.fps for c in clips]),
        native_frames=np.array([c.bvh.n_frames for c in clips], dtype=np.int64),
        scale_to_m=np.array([c.scale for c in clips]),
        height_m=np.array(heights),
        root_pos_m=np.concatenate(roots),
        local_quat=np.concatenate(quats),
        world_pos_m=np.concatenate(positions),
        world_rot=np.concatenate(rotations),
        clip_index=np.repeat(np.arange(len(clips)), np.diff(clip_ranges, axis=1)[:, 0]),
        warnings=warnings,
        trimmed_frames=np.array([c.trimmed for c in clips], dtype=np.int64),
        repaired_frames=np.array([c.repaired for c in clips], dtype=np.int64),
        clip_offsets_m=own_offsets,
        skeleton_set=sets,
        root_scale=np.array(scales),
        load_options=dict(options),
        filtered_pos_m=np.concatenate(f_positions) if filtered else None,
        filtered_rot=np.concatenate(f_rotations) if filtered else None,
        filter_cutoff_hz=np.array([c.cutoff_hz for c in clips]),
        clip_static_top=[c.static_top for c in clips],
    )
