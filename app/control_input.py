"""Turning user input into control requests: cursor rays onto the floor, drag strokes into paths, keys and gamepad
sticks into steering directions relative to the camera.

Pure functions over numpy arrays and the camera's matrices (app/camera.py): no GL, no glfw, no ImGui, so they are
tested with synthetic input. The floor is the plane y = 0; directions are unit [2] vectors (x, z) in the world.
"""

from __future__ import annotations

import numpy as np

from app.camera import OrbitCamera

MAX_PICK_DISTANCE_M = 100.0    # farther floor hits (near the horizon) are too imprecise to aim with
PATH_SPACING_M = 0.25          # a drawn stroke keeps a point every this many metres
GAMEPAD_DEADZONE = 0.2         # stick deflection below this is read as no input (sticks rest slightly off 0)
STEER_KEYS = {"w": (1, 0), "up": (1, 0), "s": (-1, 0), "down": (-1, 0), "d": (0, 1), "right": (0, 1),
              "a": (0, -1), "left": (0, -1)}   # key -> (forward, right) component


def cursor_ray(camera: OrbitCamera, x_px: float, y_px: float, size_px: tuple[float, float]):
    """(origin [3], unit direction [3]) of the ray from the camera through the cursor at (x_px, y_px), measured in
    pixels from the top-left corner of a viewport of size_px = (w, h)."""
    w, h = float(size_px[0]), float(size_px[1])
    ndc_x = 2.0 * x_px / max(w, 1.0) - 1.0
    ndc_y = 1.0 - 2.0 * y_px / max(h, 1.0)
    inv = np.linalg.inv(camera.view_proj(w / max(h, 1.0)))
    near = inv @ np.array([ndc_x, ndc_y, -1.0, 1.0])
    far = inv @ np.array([ndc_x, ndc_y, 1.0, 1.0])
    near, far = near[:3] / near[3], far[:3] / far[3]
    d = far - near
    return near, d / np.linalg.norm(d)


def pick_ground(camera: OrbitCamera, x_px: float, y_px: float, size_px: tuple[float, float]) -> np.ndarray | None:
    """The floor point [x, z] (m) under the cursor, or None when the ray misses the floor (sky, or beyond
    MAX_PICK_DISTANCE_M from the camera's target)."""
    origin, d = cursor_ray(camera, x_px, y_px, size_px)
    if d[1] >= -1e-6 or origin[1] <= 0.0:   # looking up or level, or the eye below the floor
        return None
    hit = origin - d * (origin[1] / d[1])
    xz = hit[[0, 2]]
    if np.linalg.norm(xz - np.asarray(camera.target)[[0, 2]]) > MAX_PICK_DISTANCE_M:
        return None
    return xz


def extend_stroke(stroke_xz: np.ndarray, point_xz, spacing_m: float = PATH_SPACING_M) -> np.ndarray:
    """A drag stroke [n, 2] with `point_xz` appended if it lies at least spacing_m from the last kept point."""
    p = np.asarray(point_xz, float).reshape(1, 2)
    if len(stroke_xz) and np.linalg.norm(p[0] - stroke_xz[-1]) < spacing_m:
        return stroke_xz
    return np.concatenate([np.asarray(stroke_xz, float).reshape(-1, 2), p])


def camera_axes_xz(camera_yaw_rad: float) -> tuple[np.ndarray, np.ndarray]:
    """(forward, right) unit [2] floor directions (x, z) of an orbit camera with this yaw: forward is where it looks
    (away from the eye), right is to the right of the screen."""
    forward = np.array([-np.sin(camera_yaw_rad), -np.cos(camera_yaw_rad)])
    right = np.array([-forward[1], forward[0]])
    return forward, right


def steer_from_keys(held: set[str] | frozenset[str], camera_yaw_rad: float) -> np.ndarray | None:
    """The unit floor direction [2] asked for by the held steering keys (w a s d, arrows: forward, left, back, right
    relative to the camera), or None when none is held or they cancel out."""
    fwd = sum(STEER_KEYS[k][0] for k in held if k in STEER_KEYS)
    rgt = sum(STEER_KEYS[k][1] for k in held if k in STEER_KEYS)
    if fwd == 0 and rgt == 0:
        return None
    forward, right = camera_axes_xz(camera_yaw_rad)
    d = np.sign(fwd) * forward + np.sign(rgt) * right
    return d / np.linalg.norm(d)


def steer_from_stick(axis_x: float, axis_y: float, camera_yaw_rad: float,
                     deadzone: float = GAMEPAD_DEADZONE) -> tuple[np.ndarray | None, float]:
    """(unit floor direction [2] or None, deflection 0..1) of a gamepad stick. glfw's axes run −1..1 with +y pointing
    down (stick pulled back), so pushing forward walks away from the camera. The deflection is rescaled so it starts
    at 0 at the edge of the dead zone (a radial dead zone: diagonals are not favoured)."""
    v = np.array([float(axis_x), float(axis_y)])
    m = float(np.linalg.norm(v))
    if not np.isfinite(m) or m <= deadzone:
        return None, 0.0
    forward, right = camera_axes_xz(camera_yaw_rad)
    d = v[0] * right - v[1] * forward
    return d / np.linalg.norm(d), min((m - deadzone) / (1.0 - deadzone), 1.0)


def read_gamepad(glfw) -> tuple[float, float] | None:
    """The left stick (x, y) of the first connected gamepad (glfw's standard gamepad mapping), or None. Takes the
    glfw module so this file stays importable without it."""
    for jid in range(glfw.JOYSTICK_1, glfw.JOYSTICK_LAST + 1):
        if glfw.joystick_present(jid) and glfw.joystick_is_gamepad(jid):
            state = glfw.get_gamepad_state(jid)
            if state:
                return float(state.axes[glfw.GAMEPAD_AXIS_LEFT_X]), float(state.axes[glfw.GAMEPAD_AXIS_LEFT_Y])
    return None
