"""Find the frames of a clip that are not captured motion: converter artefacts at its ends and root teleports.

Real BVH conversions add frames that were never captured: the cgspeed CMU release puts a T-pose in frame 0, and
some clips add all-zero frames at the origin before the capture starts (cmu-walks 07_12: T-pose, zero frame, then a
2.25 m root jump into frame 2; METHOD.md §5). Blending into such a frame, or differentiating across it, gives a
T-pose in a walk and a momentum spike.

Every threshold is relative to the clip itself, at its native rate: a step (frame f → f+1) is a *jump* when its pose
change (mean over joints of the local rotation angle) or its root displacement is beyond JUMP_FACTOR times the
clip's own 99th-percentile step, measured away from the ends, and above an absolute floor (so that a perfectly
still clip does not turn sensor noise into jumps). Measured on the shared data at native rates: the cmu-walks
T-pose steps are 10–16× p99; the first and last steps of games105, cmu131 and the synthetic clips (including
idle and start-walk-stop, which start standing still) are at most 1.2×.

- Head / tail: the frames before the last jump within the first HEAD_S seconds (at least MIN_END_FRAMES, and
  extended over a leading run of all-zero frames) are dropped, and likewise after the first jump in the tail.
  A clip with no jump there keeps every frame: a start from standing still is real motion.
- Robust to joints that were never captured (METHOD.md §11): a joint whose own step is implausible all clip long
  (its median step beyond IMPLAUSIBLE_STEP_DEG per frame, e.g. a CMU thumb flipping by ~175° every frame) is left
  out of the pose step, so it can neither raise the clip's p99 nor hide a T-pose frame behind it.
- Interior (found first, so that a teleport neither moves the p99 of a short clip nor looks like an end jump): a
  single frame whose root jumps away and back, both steps beyond JUMP_FACTOR times the distance between its
  neighbours (and the clip's median step, and ROOT_FLOOR_M), is an isolated teleport; its root is replaced by the
  mean of its neighbours (the frame itself is kept, so the clip's timing does not change).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mgcore.motion.kinematics import quat_conj, quat_mul, rotation_angle

JUMP_FACTOR = 5.0  # a jump is beyond 5× the clip's own p99 step (artefacts measured 10–16×, real ends ≤ 1.2×)
POSE_FLOOR_DEG = 3.0  # mean joint rotation per step below which nothing is a jump (still clips: p99 ≈ 0.05°)
ROOT_FLOOR_M = 0.1  # root displacement per step below which nothing is a jump
HEAD_S = 0.05  # converter artefacts are one or two frames: look this far into each end
MIN_END_FRAMES = 3
MIN_INTERIOR_STEPS = 10  # fewer steps away from the ends: no reliable p99, trim nothing
# A joint whose median step over the clip is beyond this is not captured motion (no joint turns 60° every frame, at
# any capture rate; the flipping CMU thumbs step ~175°): it is left out of the pose step.
IMPLAUSIBLE_STEP_DEG = 60.0


@dataclass(frozen=True)
class TrimPlan:
    """What to keep of one clip (native frames): `[start, stop)`, and interior frames whose root is repaired."""

    n_frames: int
    start: int
    stop: int
    teleports: np.ndarray  # [T] int64 native frame indices (inside [start, stop))
    reasons: tuple[str, ...]  # one short phrase per dropped run / repair, for the warning line

    @property
    def n_trimmed(self) -> int:
        return self.n_frames - (self.stop - self.start)

    @property
    def changed(self) -> bool:
        return self.n_trimmed > 0 or len(self.teleports) > 0

    def describe(self) -> str:
        """One line: "dropped frames 0-1 of 264 (...); repaired the root at frame 99 (...)"."""
        return "; ".join(self.reasons)


def keep_all(n_frames: int) -> TrimPlan:
    return TrimPlan(n_frames, 0, n_frames, np.zeros(0, dtype=np.int64), ())


def joint_steps_deg(local_quat: np.ndarray) -> np.ndarray:
    """`[F-1, J]` each joint's local rotation angle (degrees) between frames f and f+1."""
    dq = quat_mul(quat_conj(local_quat[:-1]), local_quat[1:])
    return np.degrees(rotation_angle(dq))


def implausible_joints(steps_deg: np.ndarray) -> np.ndarray:
    """`[J]` bool: joints whose median step `steps_deg [F-1, J]` is beyond IMPLAUSIBLE_STEP_DEG (never captured)."""
    if steps_deg.shape[0] == 0:
        return np.zeros(steps_deg.shape[1], dtype=bool)
    return np.median(steps_deg, axis=0) > IMPLAUSIBLE_STEP_DEG


def step_sizes(root_pos_m: np.ndarray, local_quat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(pose step in degrees `[F-1]`: mean over the plausible joints (all but `implausible_joints`) of the local
    rotation angle between frames f and f+1, root step in metres `[F-1]`)."""
    steps = joint_steps_deg(local_quat)
    keep = ~implausible_joints(steps)
    if not keep.any():  # nothing plausible: keep the plain mean rather than no pose step at all
        keep[:] = True
    pose_deg = steps.mean(axis=1) if keep.all() else steps[:, keep].mean(axis=1)
    root_m = np.linalg.norm(np.diff(root_pos_m, axis=0), axis=1)
    return pose_deg, root_m


def _run_length(flags: np.ndarray) -> int:
    """Length of the leading run of True."""
    off = np.flatnonzero(~flags)
    return int(off[0]) if len(off) else len(flags)


def plan_trim(root_pos_m: np.ndarray, local_quat: np.ndarray, fps: float,
              zero_frames: np.ndarray | None = None) -> TrimPlan:
    """Plan the trimming of one clip at its native rate.

    root_pos_m `[F, 3]`, local_quat `[F, J, 4]` (joints with rotations; End Sites may be included as identity),
    fps the native rate, zero_frames `[F]` bool (rows of the MOTION block that are all zero), optional.
    """
    n = int(root_pos_m.shape[0])
    zero = np.zeros(n, dtype=bool) if zero_frames is None else np.asarray(zero_frames, dtype=bool)
    end = max(MIN_END_FRAMES, math.ceil(HEAD_S * fps))
    head = min(max(end, _run_length(zero) + 1), n // 4)
    tail = min(max(end, _run_length(zero[::-1]) + 1), n // 4)
    n_steps = n - 1
    if n_steps - head - tail < MIN_INTERIOR_STEPS:
        return keep_all(n)
    pose, root = step_sizes(root_pos_m, local_quat)
    inner = np.zeros(n_steps, dtype=bool)
    inner[head:n_steps - tail] = True
    # Interior teleports first, against the local bridge f-1 → f+1 (robust in short clips, where two teleport steps
    # would move the clip's p99): both steps of frame f far beyond the bridge and the clip's median step.
    f = np.arange(1, n - 1)
    bridge = np.linalg.norm(root_pos_m[f + 1] - root_pos_m[f - 1], axis=1)
    local = JUMP_FACTOR * np.maximum(bridge, float(np.median(root[inner])))
    away = np.maximum(local, ROOT_FLOOR_M)
    tele = f[(root[f - 1] > away) & (root[f] > away)]
    if len(tele):
        root_pos_m = np.array(root_pos_m, dtype=np.float64, copy=True)
        root_pos_m[tele] = 0.5 * (root_pos_m[tele - 1] + root_pos_m[tele + 1])
        tele_m = root[tele].copy()
        root = np.linalg.norm(np.diff(root_pos_m, axis=0), axis=1)
    pose_thr = max(JUMP_FACTOR * float(np.percentile(pose[inner], 99)), POSE_FLOOR_DEG)
    root_thr = max(JUMP_FACTOR * float(np.percentile(root[inner], 99)), ROOT_FLOOR_M)
    pose_jump, root_jump = pose > pose_thr, root > root_thr
    jump = pose_jump | root_jump
    reasons: list[str] = []

    def why(steps: np.ndarray, kept_side: str) -> str:
        parts = []
        if zero[steps.min():steps.max() + 2].any():
            parts.append("all-zero frames")
        if pose_jump[steps].any():
            parts.append(f"pose jump {pose[steps].max():.1f}° mean per joint, "
                         f"{pose[steps].max() / max(pose_thr / JUMP_FACTOR, 1e-12):.0f}× the clip's p99 step")
        if root_jump[steps].any():
            parts.append(f"root jump {root[steps].max():.2f} m")
        return ", ".join(parts) + f" {kept_side}"

    start = 0
    head_jumps = np.flatnonzero(jump[:head])
    if len(head_jumps):
        start = int(head_jumps[-1]) + 1
        reasons.append(f"dropped frame{'s' if start > 1 else ''} {_span(0, start)} of {n} "
                       f"({why(np.arange(start), 'into the first captured frame')})")
    stop = n
    tail_jumps = np.flatnonzero(jump[n_steps - tail:]) + (n_steps - tail)
    if len(tail_jumps):
        stop = int(tail_jumps[0]) + 1
        reasons.append(f"dropped frame{'s' if n - stop > 1 else ''} {_span(stop, n)} of {n} "
                       f"({why(np.arange(stop - 1, n_steps), 'after the last captured frame')})")
    if len(tele):
        kept = (tele >= start) & (tele < stop)
        tele, tele_m = tele[kept], tele_m[kept]
    if len(tele):
        listed = ", ".join(str(int(t)) for t in tele[:5]) + (", ..." if len(tele) > 5 else "")
        reasons.append(f"repaired the root at {len(tele)} isolated teleport frame{'s' if len(tele) > 1 else ''} "
                       f"({listed}; up to {tele_m.max():.2f} m away)")
    return TrimPlan(n, start, stop, tele.astype(np.int64), tuple(reasons))


def _span(a: int, b: int) -> str:
    """Frames [a, b) as "3" or "3-5"."""
    return str(a) if b - a == 1 else f"{a}-{b - 1}"


def apply_trim(root_pos_m: np.ndarray, local_quat: np.ndarray, plan: TrimPlan) -> tuple[np.ndarray, np.ndarray]:
    """The kept frames, with teleport roots replaced by their neighbours' mean. Returns new arrays."""
    root = np.array(root_pos_m, dtype=np.float64, copy=True)
    t = plan.teleports
    if len(t):
        root[t] = 0.5 * (root[t - 1] + root[t + 1])
    sl = slice(plan.start, plan.stop)
    return root[sl], np.array(local_quat[sl], dtype=np.float64, copy=True)
