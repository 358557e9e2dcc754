"""Turning statistics per clip: facing rate, speed and momenta while turning, step timing, lean into the turn.

All from world joint positions (the skeleton's legs, `mgcore.physics.footskate.legs`) and the whole-body COM
(`mgcore.physics.body.compute_momentum`), so that synthetic and captured clips are measured the same way
(`mg info --json` reports these per clip; assets/README.md compares the built-in set with real turns):

- **facing** is the floor direction perpendicular to the line from the right hip to the left hip
  (forward = (left − right) × up), low-passed (Gaussian, σ = 0.2 s) so that the pelvis's rotation with each stride
  (±2–9°, about 1 Hz) is not counted as turning; its rate `omega` (rad/s, > 0 turns left) is a central difference;
- a frame is **turning** where |omega| > TURN_RATE_RAD_S (0.6 rad/s: a 90° turn in under 2.6 s);
- **steps** start where a toe becomes planted (`mgcore.physics.footskate.plants`, the floor per clip: captured
  clips of one group stand on floors up to 4 cm apart); the step time is the median interval between successive
  plant starts of either foot;
- **lean** (degrees, > 0 into the turn) is the angle from vertical of the line from the ankles' midpoint to the COM,
  resolved on the facing's left axis and signed by the turn's direction (centripetal balance: tan(lean) ≈ v·ω/g).
"""

from __future__ import annotations

import numpy as np

from mgcore.physics.footskate import legs, plants
from mgcore.physics.quality import FLOOR_PERCENTILE

TURN_RATE_RAD_S = 0.6
SMOOTH_S = 0.2


def facing_rad(world_pos_m: np.ndarray, left_hip: int, right_hip: int) -> np.ndarray:
    """`[F]` facing heading (rad, 0 = +z, positive towards +x) from the hips: forward = (left − right) × up."""
    d = world_pos_m[:, left_hip] - world_pos_m[:, right_hip]
    # (dx, dy, dz) × (0, 1, 0) = (−dz, 0, dx)
    return np.arctan2(-d[:, 2], d[:, 0])


def facing_rate_rad_s(facing: np.ndarray, fps: float, smooth_s: float = SMOOTH_S) -> np.ndarray:
    """`[F]` rate (rad/s) of one clip's unwrapped facing, Gaussian-smoothed over `smooth_s` (σ, seconds)."""
    from scipy.ndimage import gaussian_filter1d

    n = facing.shape[0]
    if n < 2:
        return np.zeros(n)
    h = gaussian_filter1d(np.unwrap(facing), sigma=max(smooth_s * fps, 1e-3), mode="nearest")
    return np.gradient(h, 1.0 / fps)


def clip_turn_stats(world_pos_m: np.ndarray, com_m: np.ndarray, angular: np.ndarray, linear: np.ndarray,
                    fps: float, hips: tuple[int, int], ankles: tuple[int, int], toes: tuple[int, int]) -> dict:
    """The turning numbers of one clip (arrays `[F, J, 3]`, `[F, 3]`; see the module docstring). Values are None
    where undefined (no turning frame, fewer than two steps)."""
    n = world_pos_m.shape[0]
    face = facing_rad(world_pos_m, *hips)
    omega = facing_rate_rad_s(face, fps)
    turning = np.abs(omega) > TURN_RATE_RAD_S
    vel = np.zeros((n, 2))
    if n > 1:
        vel = np.gradient(com_m[:, [0, 2]], 1.0 / fps, axis=0)
    speed = np.linalg.norm(vel, axis=1)
    # Lean: COM relative to the ankles' midpoint, on the facing's left axis (left = (cos h, −sin h) on (x, z)).
    mid = 0.5 * (world_pos_m[:, ankles[0]] + world_pos_m[:, ankles[1]])
    rel = com_m - mid
    lateral = rel[:, 0] * np.cos(face) - rel[:, 2] * np.sin(face)
    lean_deg = np.degrees(np.arctan2(lateral * np.sign(omega), np.maximum(rel[:, 1], 1e-3)))
    floor_y = float(np.percentile(world_pos_m[:, list(toes), 1], FLOOR_PERCENTILE)) if n else 0.0
    starts = []
    for toe in toes:  # two feet
        p = plants(world_pos_m[:, toe], floor_y, fps)
        starts.append(np.flatnonzero(p[1:] & ~p[:-1]) + 1)
    st = np.sort(np.concatenate(starts))
    step_s = np.diff(st) / fps
    step_s = step_s[step_s > 0.15]  # a foot re-planting within a few frames is a shuffle, not a step
    l_norm = np.linalg.norm(angular, axis=1)
    p_norm = np.linalg.norm(linear, axis=1)
    turned = np.abs(np.diff(np.unwrap(face))) if n > 1 else np.zeros(0)

    def mean_on(x, mask):
        return round(float(x[mask].mean()), 4) if mask.any() else None

    return {
        "turn_frames": int(turning.sum()),
        "turned_deg": round(float(np.degrees(turned[turning[1:]].sum())) if n > 1 else 0.0, 1),
        "peak_turn_rate_rad_s": round(float(np.percentile(np.abs(omega), 98)), 4) if n else None,
        "mean_turn_rate_rad_s": mean_on(np.abs(omega), turning),
        "turn_speed_m_s": mean_on(speed, turning),
        "turn_lean_deg": mean_on(lean_deg, turning),
        "turn_angular_momentum": mean_on(l_norm, turning),
        "turn_linear_momentum": mean_on(p_norm, turning),
        "steps": int(st.shape[0]),
        "step_time_s": round(float(np.median(step_s)), 4) if step_s.shape[0] else None,
    }


def turn_stats(group, momentum) -> list[dict]:
    """clip_turn_stats for every clip of a MotionGroup (momentum: its `compute_momentum`); [] without two legs."""
    try:
        lg = legs(group.skeleton)
    except ValueError:
        return [{} for _ in range(group.n_clips)]
    if len(lg) < 2:
        return [{} for _ in range(group.n_clips)]
    world = np.asarray(group.world_pos_m)
    out = []
    for c in range(group.n_clips):  # per clip: the differences must not cross clip boundaries
        sl = group.clip_slice(c)
        out.append(clip_turn_stats(world[sl], momentum.com_m[sl], momentum.angular[sl], momentum.linear[sl],
                                   float(group.fps), (lg[0].hip, lg[1].hip), (lg[0].ankle, lg[1].ankle),
                                   (lg[0].toe, lg[1].toe)))
    return out
