"""Rotations, forward kinematics and resampling. This module owns mg's conventions:

- Right-handed coordinates, **y up**, lengths in **metres**, time in **seconds**. Angles are radians inside mg;
  BVH files store degrees.
- Quaternions are **scalar-last `(x, y, z, w)`**, the order of `scipy.spatial.transform.Rotation`, shape `[..., 4]`.
- Rotation matrices act on column vectors (`v_world = R @ v_local`), shape `[..., 3, 3]`.
- Composition along the hierarchy: `G_child = G_parent · [R_local | offset]`, i.e.
  `world_rot[j] = world_rot[p] @ local_rot[j]` and `world_pos[j] = world_pos[p] + world_rot[p] @ offset[j]`.
  Position channels replace the OFFSET on their axes (Blender's reading, METHOD.md §5): the root's translation is
  its position channels, the absolute root position (`mgcore.motion.dataset` reads them; `root_offset="add"` for the
  other reading). A MotionGroup's root offset is therefore 0 0 0.
- Euler channels apply in the order they are listed: `Zrotation Xrotation Yrotation` means
  `R = Rz(a1) · Rx(a2) · Ry(a3)` — scipy's *intrinsic* (upper-case) sequence `"ZXY"`.
- Yaw about +y by θ: `R_y(θ) = [[c, 0, s], [0, 1, 0], [−s, 0, c]]`, quaternion `(0, sin θ/2, 0, cos θ/2)`.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

IDENTITY_QUAT = np.array([0.0, 0.0, 0.0, 1.0])


def euler_to_quat(angles_deg: np.ndarray, order: str) -> np.ndarray:
    """Euler angles `[..., n]` in degrees, applied in `order` (e.g. "ZXY" for Zrotation Xrotation Yrotation)
    → quaternions `[..., 4]` (x, y, z, w).

    The product of the elementary quaternions, q = q(a1) ⊗ q(a2) ⊗ q(a3), in the operation order of scipy's
    `Rotation.from_euler(order.upper(), degrees=True)` (the same floats, tests/motion/test_kinematics.py) but vectorised
    over the whole array: 6–8× faster, which is half of loading a folder."""
    angles = np.deg2rad(np.asarray(angles_deg, dtype=np.float64))
    lead = angles.shape[:-1]
    if not order:
        return np.broadcast_to(IDENTITY_QUAT, (*lead, 4)).copy()
    axes = order.upper()

    def elementary(n: int) -> list:
        half = angles[..., n] / 2
        e = [0.0, 0.0, 0.0, np.cos(half)]
        e["XYZ".index(axes[n])] = np.sin(half)
        return e

    px, py, pz, pw = elementary(0)
    for n in range(1, len(axes)):
        ex, ey, ez, ew = elementary(n)
        # p ⊗ e as scipy sums it: p_w·e_v + e_w·p_v + p_v × e_v, then p_w·e_w − p_v·e_v (zeros kept: same floats)
        px, py, pz, pw = (pw * ex + ew * px + (py * ez - pz * ey), pw * ey + ew * py + (pz * ex - px * ez),
                          pw * ez + ew * pz + (px * ey - py * ex), pw * ew - (px * ex + py * ey + pz * ez))
    return np.stack(np.broadcast_arrays(px, py, pz, pw), axis=-1)


def quat_to_euler(quat: np.ndarray, order: str) -> np.ndarray:
    """Quaternions `[..., 4]` → Euler angles `[..., 3]` in degrees for the 3-axis `order` (inverse of euler_to_quat)."""
    quat = np.asarray(quat, dtype=np.float64)
    lead = quat.shape[:-1]
    e = Rotation.from_quat(quat.reshape(-1, 4)).as_euler(order.upper(), degrees=True)
    return e.reshape(*lead, 3)


def quat_to_matrix(quat: np.ndarray) -> np.ndarray:
    """`[..., 4]` (x, y, z, w) → `[..., 3, 3]`. Quaternions need not be normalised."""
    q = np.asarray(quat, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    m = np.empty(q.shape[:-1] + (3, 3))
    m[..., 0, 0] = 1 - 2 * (y * y + z * z)
    m[..., 0, 1] = 2 * (x * y - z * w)
    m[..., 0, 2] = 2 * (x * z + y * w)
    m[..., 1, 0] = 2 * (x * y + z * w)
    m[..., 1, 1] = 1 - 2 * (x * x + z * z)
    m[..., 1, 2] = 2 * (y * z - x * w)
    m[..., 2, 0] = 2 * (x * z - y * w)
    m[..., 2, 1] = 2 * (y * z + x * w)
    m[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return m


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product `a · b` (rotation b first, then a), broadcast over leading axes."""
    ax, ay, az, aw = np.moveaxis(np.asarray(a, dtype=np.float64), -1, 0)
    bx, by, bz, bw = np.moveaxis(np.asarray(b, dtype=np.float64), -1, 0)
    return np.stack(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ],
        axis=-1,
    )


def quat_conj(q: np.ndarray) -> np.ndarray:
    """Conjugate (the inverse for unit quaternions)."""
    out = np.array(q, dtype=np.float64, copy=True)
    out[..., :3] *= -1.0
    return out


def yaw_quat(theta_rad: np.ndarray | float) -> np.ndarray:
    """Rotation about +y by θ as a quaternion `[..., 4]`."""
    half = 0.5 * np.asarray(theta_rad, dtype=np.float64)
    zero = np.zeros_like(half)
    return np.stack([zero, np.sin(half), zero, np.cos(half)], axis=-1)


def slerp(q0: np.ndarray, q1: np.ndarray, t: np.ndarray | float) -> np.ndarray:
    """Spherical interpolation from q0 (t=0) to q1 (t=1) along the shorter arc, broadcast over leading axes.
    `t` broadcasts against `q[..., 0]`."""
    q0 = np.asarray(q0, dtype=np.float64)
    q1 = np.asarray(q1, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)[..., None]
    dot = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(dot < 0.0, -q1, q1)  # shorter arc: q and −q are the same rotation
    dot = np.abs(dot)
    omega = np.arccos(np.clip(dot, -1.0, 1.0))
    sin_omega = np.sin(omega)
    near = sin_omega < 1e-6  # nearly equal: lerp is exact to first order and avoids 0/0
    safe = np.where(near, 1.0, sin_omega)
    w0 = np.where(near, 1.0 - t, np.sin((1.0 - t) * omega) / safe)
    w1 = np.where(near, t, np.sin(t * omega) / safe)
    out = w0 * q0 + w1 * q1
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


def forward_kinematics(
    parents: np.ndarray, offsets_m: np.ndarray, local_quat: np.ndarray, root_pos_m: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """World joint positions and rotations for every frame.

    parents `[J]` (−1 for the root, `parents[j] < j`), offsets_m `[J, 3]`, local_quat `[F, J, 4]`,
    root_pos_m `[F, 3]` (the absolute root position; the root's own offset is not used).
    Returns `(world_pos_m [F, J, 3], world_rot [F, J, 3, 3])`.
    Vectorised over frames; the loop runs over joints only.
    """
    local_rot = quat_to_matrix(local_quat)
    n_frames, n_joints = local_rot.shape[:2]
    world_rot = np.empty_like(local_rot)
    world_pos = np.empty((n_frames, n_joints, 3))
    for j in range(n_joints):
        p = parents[j]
        if p < 0:
            world_rot[:, j] = local_rot[:, j]
            world_pos[:, j] = root_pos_m
        else:
            world_rot[:, j] = world_rot[:, p] @ local_rot[:, j]
            world_pos[:, j] = world_pos[:, p] + world_rot[:, p] @ offsets_m[j]
    return world_pos, world_rot


def rest_pose_positions(parents: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Joint positions `[J, 3]` with every rotation at identity and the root at its OFFSET (the BVH zero pose)."""
    pos = np.zeros((len(parents), 3))
    for j, p in enumerate(parents):
        pos[j] = offsets[j] if p < 0 else pos[p] + offsets[j]
    return pos


def resample(
    root_pos_m: np.ndarray, local_quat: np.ndarray, src_fps: float, dst_fps: float
) -> tuple[np.ndarray, np.ndarray]:
    """Resample one clip from src_fps to dst_fps over the same duration: lerp the root, slerp every rotation.

    Frame f of the output is at time f/dst_fps; the last output frame is at or before the last input frame.
    """
    n_src = root_pos_m.shape[0]
    if n_src < 2 or abs(src_fps - dst_fps) < 1e-6 * dst_fps:  # rates equal up to a Frame Time's printed digits
        return root_pos_m.copy(), local_quat.copy()
    duration_s = (n_src - 1) / src_fps
    # 1e-3 frame of slack: a Frame Time printed with few digits must not drop the last frame.
    n_dst = int(np.floor(duration_s * dst_fps + 1e-3)) + 1
    u = np.arange(n_dst) / dst_fps * src_fps  # fractional source frame index
    i0 = np.minimum(np.floor(u).astype(np.int64), n_src - 2)
    frac = np.clip(u - i0, 0.0, 1.0)
    root = root_pos_m[i0] * (1.0 - frac[:, None]) + root_pos_m[i0 + 1] * frac[:, None]
    quat = slerp(local_quat[i0], local_quat[i0 + 1], frac[:, None])
    return root, quat


def rotation_angle(q: np.ndarray) -> np.ndarray:
    """Angle in radians `[...]` of each rotation `[..., 4]`, in [0, π]."""
    q = np.asarray(q, dtype=np.float64)
    v = np.linalg.norm(q[..., :3], axis=-1)
    return 2.0 * np.arctan2(v, np.abs(q[..., 3]))
