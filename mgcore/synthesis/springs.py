"""Critically damped springs in closed form: inertialization offsets and the desired trajectory (METHOD.md §13).

With damping y = 2·ln 2 / halflife (Holden's convention: an offset released at rest is down to 0.60 of itself after
one halflife, 0.24 after two and 0.08 after three):
- `decay(x0, v0, y, t)`: an offset x0 with velocity v0 that decays to 0 without overshoot,
  x(t) = e^{−yt}(x0 + j·t), v(t) = e^{−yt}(v0 − j·y·t), j = v0 + y·x0 (Holden's `decay_spring_damper_exact`);
- `spring_to_velocity(v0, v_goal, y, t)`: the displacement and velocity of a point whose velocity starts at v0 and
  springs to v_goal (the character's future root path when the stick asks for v_goal):
  x(t) = v_goal·t + j0/y + j1/y² − e^{−yt}((j0 + j1·t)/y + j1/y²), v(t) = v_goal + e^{−yt}(j0 + j1·t),
  j0 = v0 − v_goal, j1 = y·j0 (Holden's `simulation_positions_update` with zero initial acceleration).
Quaternions are scalar-last (x, y, z, w); rotation vectors are axis · angle (rad).
"""

from __future__ import annotations

import numpy as np

LN2 = float(np.log(2.0))


def damping(halflife_s: float) -> float:
    """y = 2·ln 2 / `halflife_s` (1/s), the damping of the module docstring."""
    if not (np.isfinite(halflife_s) and halflife_s > 0):
        raise ValueError(f"a spring halflife must be a number of seconds > 0, got {halflife_s}")
    return 2.0 * LN2 / float(halflife_s)


def decay(x0: np.ndarray, v0: np.ndarray, y: float, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Offsets `[T, ...]` and their velocities at times `t_s [T]` of offsets x0, v0 `[...]` (module docstring)."""
    x0, v0 = np.asarray(x0, np.float64), np.asarray(v0, np.float64)
    t = np.asarray(t_s, np.float64).reshape(-1, *([1] * x0.ndim))
    j = v0 + y * x0
    e = np.exp(-y * t)
    return e * (x0 + j * t), e * (v0 - j * y * t)


def spring_to_velocity(v0: np.ndarray, v_goal: np.ndarray, y: float, t_s: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Displacement `[T, ...]` from t = 0 and velocity at times `t_s [T]` of a point with velocity v0 springing to
    v_goal (zero initial acceleration), `[...]` each."""
    v0, vg = np.asarray(v0, np.float64), np.asarray(v_goal, np.float64)
    t = np.asarray(t_s, np.float64).reshape(-1, *([1] * v0.ndim))
    j0 = v0 - vg
    j1 = y * j0
    e = np.exp(-y * t)
    x = e * (-j1 / (y * y) - (j0 + j1 * t) / y) + j1 / (y * y) + j0 / y + vg * t
    return x, vg + e * (j0 + j1 * t)


def quat_log(q: np.ndarray) -> np.ndarray:
    """Rotation vectors `[..., 3]` of unit quaternions `[..., 4]` (the shorter way round: q and −q alike)."""
    q = np.asarray(q, np.float64)
    q = np.where(q[..., 3:4] < 0.0, -q, q)
    v = q[..., :3]
    s = np.linalg.norm(v, axis=-1)
    ang = 2.0 * np.arctan2(s, q[..., 3])
    f = np.divide(ang, s, out=np.full_like(s, 2.0), where=s > 1e-12)
    return v * f[..., None]


def quat_exp(r: np.ndarray) -> np.ndarray:
    """Unit quaternions `[..., 4]` of rotation vectors `[..., 3]`."""
    r = np.asarray(r, np.float64)
    a = np.linalg.norm(r, axis=-1)
    half = 0.5 * a
    f = np.divide(np.sin(half), a, out=np.full_like(a, 0.5), where=a > 1e-12)
    return np.concatenate([r * f[..., None], np.cos(half)[..., None]], axis=-1)
