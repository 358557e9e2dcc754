"""Orbit camera that follows the character: yaw/pitch/distance around a target point (y up, metres).

Matrices are numpy float64 acting on column vectors; `gl_bytes` hands them to GLSL in column-major order.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def perspective(fov_y_rad: float, aspect: float, near: float, far: float) -> np.ndarray:
    f = 1.0 / np.tan(fov_y_rad / 2.0)
    m = np.zeros((4, 4))
    m[0, 0] = f / aspect
    m[1, 1] = f
    m[2, 2] = (far + near) / (near - far)
    m[2, 3] = 2.0 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


def orthographic(half_w: float, half_h: float, near: float, far: float) -> np.ndarray:
    m = np.eye(4)
    m[0, 0] = 1.0 / half_w
    m[1, 1] = 1.0 / half_h
    m[2, 2] = -2.0 / (far - near)
    m[2, 3] = -(far + near) / (far - near)
    return m


def look_at(eye: np.ndarray, target: np.ndarray, up=(0.0, 1.0, 0.0)) -> np.ndarray:
    f = np.asarray(target, float) - np.asarray(eye, float)
    f /= np.linalg.norm(f)
    s = np.cross(f, up)
    n = np.linalg.norm(s)
    s = s / n if n > 1e-9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    m[:3, 3] = -m[:3, :3] @ np.asarray(eye, float)
    return m


def gl_bytes(m: np.ndarray) -> bytes:
    """A 4x4 matrix as GLSL mat4 bytes (column-major float32)."""
    return np.ascontiguousarray(m.T, dtype=np.float32).tobytes()


@dataclass
class OrbitCamera:
    target: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.9, 0.0]))
    yaw_rad: float = 0.6            # around +y, 0 looks along -z
    pitch_rad: float = 0.30         # above the horizon
    distance_m: float = 4.5
    fov_y_rad: float = np.radians(45.0)
    follow: bool = True
    follow_stiffness: float = 6.0   # 1/s: how fast the target catches up with the character

    def eye(self) -> np.ndarray:
        cp = np.cos(self.pitch_rad)
        offset = np.array([np.sin(self.yaw_rad) * cp, np.sin(self.pitch_rad), np.cos(self.yaw_rad) * cp])
        return self.target + self.distance_m * offset

    def view(self) -> np.ndarray:
        return look_at(self.eye(), self.target)

    def projection(self, aspect: float) -> np.ndarray:
        return perspective(self.fov_y_rad, max(aspect, 1e-3), 0.05, 300.0)

    def view_proj(self, aspect: float) -> np.ndarray:
        return self.projection(aspect) @ self.view()

    def orbit(self, dx_px: float, dy_px: float) -> None:
        self.yaw_rad -= dx_px * 0.008
        self.pitch_rad = float(np.clip(self.pitch_rad + dy_px * 0.008, np.radians(-10), np.radians(88)))

    def zoom(self, wheel_steps: float) -> None:
        self.distance_m = float(np.clip(self.distance_m * 0.9 ** wheel_steps, 0.5, 60.0))

    def pan(self, dx_px: float, dy_px: float, viewport_h_px: float) -> None:
        """Move the target in the view plane so the ground point under the cursor follows it."""
        view = self.view()
        right, up = view[0, :3], view[1, :3]
        m_per_px = 2.0 * self.distance_m * np.tan(self.fov_y_rad / 2.0) / max(viewport_h_px, 1.0)
        self.target = self.target + (-dx_px * right + dy_px * up) * m_per_px
        self.follow = False  # panning means the user wants to look somewhere else

    def update_follow(self, focus_m: np.ndarray, dt_s: float) -> None:
        """Ease the target towards the character (critically damped-ish, frame-rate independent)."""
        if not self.follow:
            return
        a = 1.0 - np.exp(-self.follow_stiffness * max(dt_s, 0.0))
        self.target = self.target + a * (np.asarray(focus_m, float) - self.target)

    def snap_to(self, focus_m: np.ndarray) -> None:
        self.target = np.asarray(focus_m, float).copy()
