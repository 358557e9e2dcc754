"""Load a folder of BVH clips into skeleton groups: metres, one frame rate, struct-of-arrays.

`load_motions(path)` finds every `*.bvh` (any case, recursively), parses each (a bad file becomes one `LoadError`
and the rest still load), converts units to metres, resamples every clip to the working frame rate, and
concatenates the clips of each skeleton (same joint names and topology) on one frame axis. Conventions are those of
`mgcore.kinematics`: y up, metres, seconds, quaternions (x, y, z, w).

Unit detection: the rest-pose (zero-rotation) extent of a human is 1.2–2.2 m; the candidate units (m, cm, mm, inch,
CMU's 0.056444 m) map disjoint ranges of file units into that interval, so at most one fits.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mgcore.bvh import BVHError, BVHFile, Skeleton, find_bvh_files, read_bvh
from mgcore.kinematics import euler_to_quat, forward_kinematics, resample, rest_pose_positions

# metres per file unit, by name (METHOD.md §5: CMU is (1/0.45)·2.54/100).
UNIT_CANDIDATES = {"m": 1.0, "cm": 0.01, "mm": 0.001, "inch": 0.0254, "cmu": 0.056444}
HUMAN_HEIGHT_RANGE_M = (1.2, 2.2)


@dataclass
class LoadError:
    path: str
    message: str  # already includes "path:line:"

    def __str__(self) -> str:
        return self.message


@dataclass(eq=False)
class MotionGroup:
    """All clips of one skeleton on one frame axis. F frames, J joints (End Sites included), C clips."""

    id: int
    skeleton: Skeleton  # offsets in metres (the group's first clip)
    fps: float
    clip_names: list[str]
    clip_files: list[str]
    clip_sha256: list[str]
    clip_ranges: np.ndarray  # [C, 2] int64, (start, stop) with stop exclusive
    native_fps: np.ndarray  # [C]
    native_frames: np.ndarray  # [C]
    scale_to_m: np.ndarray  # [C] metres per file unit
    height_m: np.ndarray  # [C] standing height: 95th percentile over frames of the posed vertical joint extent
    root_pos_m: np.ndarray  # [F, 3] root position (channels + OFFSET)
    local_quat: np.ndarray  # [F, J, 4] (x, y, z, w); identity at End Sites
    world_pos_m: np.ndarray  # [F, J, 3]
    world_rot: np.ndarray  # [F, J, 3, 3]
    clip_index: np.ndarray  # [F] int64
    warnings: list[str] = field(default_factory=list)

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
    def joint_mask(self) -> np.ndarray:
        """[J] True for ROOT/JOINT entries (the point cloud), False for End Sites."""
        return ~self.skeleton.is_end_site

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


@dataclass
class _Clip:
    name: str
    bvh: BVHFile
    scale: float
    root_pos_m: np.ndarray
    local_quat: np.ndarray
    offsets_m: np.ndarray
    warnings: list[str]


def detect_scale(skeleton: Skeleton) -> tuple[float, float]:
    """(metres per unit, rest extent in file units). Raises ValueError when no candidate unit gives a human size."""
    rest = rest_pose_positions(skeleton.parents, skeleton.offsets)
    extent = float(np.max(rest.max(axis=0) - rest.min(axis=0)))  # largest axis: robust to z-up rest poses
    lo, hi = HUMAN_HEIGHT_RANGE_M
    for scale in UNIT_CANDIDATES.values():
        if lo <= extent * scale <= hi:
            return scale, extent
    raise ValueError(
        f"cannot detect units: the rest pose is {extent:.4g} file units tall, which is no human height "
        f"({lo}-{hi} m) in m, cm, mm, inch or CMU units; pass --scale METRES_PER_UNIT"
    )


def _convert(bvh: BVHFile, name: str, scale: float | None) -> _Clip:
    """Raw channels → metres and quaternions at the native rate."""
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
            values = np.zeros((n_frames, 3))
            for axis, col in pos:
                values[:, axis] = bvh.motion[:, col] * scale
            if j == 0:
                root_pos += values
            else:
                # Non-root translation channels are folded into the offset (mg's pose = root position + rotations).
                mean = values.mean(axis=0)
                offsets_m[j] += mean
                spread = float(np.abs(values - mean).max()) if n_frames else 0.0
                if spread > 1e-3:
                    warnings.append(f"{bvh.path}: joint {sk.names[j]!r} translates by up to {spread * 1000:.1f} mm; "
                                    "mg keeps its mean offset")
    return _Clip(name, bvh, scale, root_pos, local_quat, offsets_m, warnings)


def load_motions(path: str | os.PathLike, fps: float = 30.0, scale: float | None = None) -> LoadResult:
    """Load every BVH under `path` into skeleton groups at `fps` (0: keep native rates, which must agree per group).

    `scale` (metres per file unit) overrides unit detection for every file.
    """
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
            clips.append(_convert(bvh, name, scale))
        except BVHError as exc:
            errors.append(LoadError(str(f), str(exc)))
    by_key: dict[str, list[_Clip]] = {}
    for clip in clips:
        by_key.setdefault(clip.bvh.skeleton.topology_key(), []).append(clip)
    groups = []
    for gid, members in enumerate(by_key.values()):
        group_fps = fps
        if fps == 0:
            rates = {round(1.0 / c.bvh.frame_time_s, 6) for c in members}
            if len(rates) > 1:
                raise ValueError(f"--fps 0 keeps native rates, but the clips of skeleton group {gid} have "
                                 f"{sorted(rates)} fps; choose a working rate with --fps")
            group_fps = rates.pop()
        groups.append(_assemble(gid, members, group_fps))
    return LoadResult(groups=groups, errors=errors, root=str(root))


def _assemble(gid: int, clips: list[_Clip], fps: float) -> MotionGroup:
    roots, quats, positions, rotations, ranges, heights = [], [], [], [], [], []
    start = 0
    first = clips[0]
    group_names = first.bvh.skeleton.names
    for clip in clips:
        # Same joints and parents, but children may be listed in another order: map to the first clip's order.
        index = {n: j for j, n in enumerate(clip.bvh.skeleton.names)}
        perm = np.array([index[n] for n in group_names])
        root, quat = resample(clip.root_pos_m, clip.local_quat[:, perm], 1.0 / clip.bvh.frame_time_s, fps)
        pos, rot = forward_kinematics(first.bvh.skeleton.parents, clip.offsets_m[perm], quat, root)
        heights.append(float(np.percentile(np.ptp(pos[..., 1], axis=1), 95)))  # robust to crouches and jumps
        roots.append(root)
        quats.append(quat)
        positions.append(pos)
        rotations.append(rot)
        ranges.append((start, start + len(root)))
        start += len(root)
    skeleton = Skeleton(first.bvh.skeleton.names, first.bvh.skeleton.parents, first.offsets_m,
                        first.bvh.skeleton.is_end_site)
    clip_ranges = np.array(ranges, dtype=np.int64)
    return MotionGroup(
        id=gid,
        skeleton=skeleton,
        fps=float(fps),
        clip_names=[c.name for c in clips],
        clip_files=[str(Path(c.bvh.path).resolve()) for c in clips],
        clip_sha256=[c.bvh.sha256 for c in clips],
        clip_ranges=clip_ranges,
        native_fps=np.array([1.0 / c.bvh.frame_time_s for c in clips]),
        native_frames=np.array([c.bvh.n_frames for c in clips], dtype=np.int64),
        scale_to_m=np.array([c.scale for c in clips]),
        height_m=np.array(heights),
        root_pos_m=np.concatenate(roots),
        local_quat=np.concatenate(quats),
        world_pos_m=np.concatenate(positions),
        world_rot=np.concatenate(rotations),
        clip_index=np.repeat(np.arange(len(clips)), np.diff(clip_ranges, axis=1)[:, 0]),
        warnings=[w for c in clips for w in c.warnings],
    )
