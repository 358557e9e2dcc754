"""Zero-lag low-pass of a clip's joint signals before anything differentiates them (METHOD.md §11).

Momenta are first derivatives of the pose, forces and torques second derivatives; capture noise is roughly white, so
a central difference amplifies it by ~1/Δt and a second one by ~1/Δt². Biomechanics' remedy, used here: a
Butterworth low-pass run forward and backward (`scipy.signal.sosfiltfilt`: zero phase lag, the order doubled), on
the signals the physics differentiates — the root position (metres) and each joint's local rotation (quaternion
components, made sign-continuous first, renormalised after) — per clip, at the clip's native rate, padded at the
clip's ends by odd extension (filtfilt's default), never across clips; the loader then resamples. The poses the
graph plays and the point clouds it compares stay the raw capture: only what is differentiated is filtered.

- `cutoff_hz` > 0: a 2nd-order Butterworth applied twice (4th order overall, the gait standard's "4th-order
  zero-lag"), cutoff at `cutoff_hz` per pass (no two-pass correction; the response is −6 dB there).
- `"auto"`: Winter's residual analysis (Winter 1990, §2.2.4.4; Jackson 1979) per clip — the RMS residual between raw
  and filtered signal against the cutoff flattens into a straight line (the noise floor) at high cutoffs; the
  cutoff is where the residual first falls to that line's intercept at 0 Hz. Done per signal (the sign-continuous
  quaternion components of moving joints and the root position) and the clip's cutoff is their median, so a joint
  that was never captured (a CMU thumb flipping every frame) cannot move it.
- 0 switches the filter off: the loader then keeps today's numbers bit for bit.

Units: frames at `fps` (Hz), arrays `[F, ...]` on axis 0.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import butter, sosfiltfilt

# Default cutoff: the gait standard (METHOD.md §11). Measured on the shared data (bench/physics.py, docs/
# benchmarks.md): it makes |p|, |L| and the GRF agree across 30, 60 and 120 fps and removes 0.3° jitter, while a
# 60 fps run (games105 run_forward) keeps its mean |p| within 1 % of the unfiltered value.
DEFAULT_CUTOFF_HZ = 6.0
BUTTER_ORDER = 2  # per pass; forward-backward doubles it
NYQUIST_SHARE = 0.9  # a cutoff at or above this share of the Nyquist rate leaves the clip unfiltered
MIN_AUTO_HZ = 2.0  # Winter's residual analysis searches [MIN_AUTO_HZ, AUTO_TOP_SHARE · fps]
AUTO_TOP_SHARE = 0.4
AUTO_STEP_HZ = 0.5
AUTO_MOVING = 1e-3  # a signal (quaternion component, metres) whose std is below this carries no motion to judge


def check_filter_hz(value) -> float | str:
    """`value` as the loader takes it: "auto", or a cutoff in Hz >= 0 (0 = off). ValueError naming --filter-hz."""
    if isinstance(value, str):
        if value.strip().lower() == "auto":
            return "auto"
        try:
            value = float(value)
        except ValueError:
            raise ValueError(f"--filter-hz must be a cutoff in Hz (>= 0; 0 = off) or 'auto', got {value!r}") from None
    value = float(value)
    if not np.isfinite(value) or value < 0:
        raise ValueError(f"--filter-hz must be a cutoff in Hz (>= 0; 0 = off) or 'auto', got {value:g}")
    return value


def filter_applies(cutoff_hz: float, fps: float, n_frames: int) -> bool:
    """Whether a `cutoff_hz` low-pass changes a clip of `n_frames` at `fps` (it must lie below the Nyquist rate)."""
    return cutoff_hz > 0 and cutoff_hz < NYQUIST_SHARE * 0.5 * fps and n_frames >= 2


def lowpass(x: np.ndarray, fps: float, cutoff_hz: float) -> np.ndarray:
    """Zero-lag Butterworth low-pass of `x [F, ...]` along frames (a new float64 array). Odd-extension padding of
    the filter's default length, shortened for short clips; `x` unchanged (copied) where the filter does not apply."""
    x = np.asarray(x, dtype=np.float64)
    n = x.shape[0]
    if not filter_applies(cutoff_hz, fps, n):
        return x.copy()
    sos = butter(BUTTER_ORDER, cutoff_hz / (0.5 * fps), output="sos")
    padlen = min(3 * (2 * len(sos) + 1), n - 1)  # scipy's default, at most what the clip allows
    return sosfiltfilt(sos, x, axis=0, padlen=padlen)


def continuous_quat(quat: np.ndarray) -> np.ndarray:
    """`quat [F, ..., 4]` with signs flipped so that consecutive frames lie on the same hemisphere (q and −q are one
    rotation; a low-pass across a sign flip would pass through zero)."""
    q = np.array(quat, dtype=np.float64, copy=True)
    if q.shape[0] < 2:
        return q
    dots = np.sum(q[1:] * q[:-1], axis=-1)
    flips = np.concatenate([np.ones((1, *dots.shape[1:])), np.where(dots < 0, -1.0, 1.0)])
    return q * np.cumprod(flips, axis=0)[..., None]


def lowpass_quat(quat: np.ndarray, fps: float, cutoff_hz: float) -> np.ndarray:
    """Zero-lag low-pass of rotations `[F, J, 4]` (x, y, z, w): sign-continuous components filtered, renormalised.
    A frame whose filtered components nearly cancel (a joint spinning by ~180° every frame) keeps its raw value."""
    q = continuous_quat(quat)
    f = lowpass(q, fps, cutoff_hz)
    norm = np.linalg.norm(f, axis=-1, keepdims=True)
    ok = norm > 1e-6
    return np.where(ok, f / np.where(ok, norm, 1.0), q)


def residual_cutoff(signals: np.ndarray, fps: float) -> np.ndarray:
    """Winter's residual analysis: a cutoff (Hz) for each column of `signals [F, S]` (see the module docstring).

    The residual R(fc) = RMS(x − lowpass(x, fc)) is evaluated on a 0.5 Hz grid from MIN_AUTO_HZ to
    AUTO_TOP_SHARE · fps; a line is fitted to its upper half (the noise floor); the cutoff is the first grid value
    whose residual is at or below that line's value at 0 Hz."""
    x = np.asarray(signals, dtype=np.float64)
    top = AUTO_TOP_SHARE * fps
    grid = np.arange(MIN_AUTO_HZ, top + 1e-9, AUTO_STEP_HZ)
    if len(grid) < 4 or x.shape[0] < 8:
        return np.full(x.shape[1], max(MIN_AUTO_HZ, min(DEFAULT_CUTOFF_HZ, top)))
    resid = np.stack([np.sqrt(np.mean((x - lowpass(x, fps, fc)) ** 2, axis=0)) for fc in grid])  # [G, S]
    upper = grid >= 0.5 * (grid[0] + grid[-1])
    g = grid[upper]
    _, intercept = np.polyfit(g, resid[upper], 1)  # per column: a line over the noise floor
    below = resid <= intercept[None, :]
    first = np.where(below.any(axis=0), np.argmax(below, axis=0), len(grid) - 1)
    return grid[first]


def auto_cutoff(root_pos_m: np.ndarray, local_quat: np.ndarray, fps: float) -> float:
    """One clip's cutoff (Hz) by Winter's residual analysis: the median of the per-signal cutoffs of its moving
    signals (sign-continuous quaternion components `[F, J, 4]`, root position `[F, 3]`)."""
    q = continuous_quat(local_quat).reshape(local_quat.shape[0], -1)
    signals = np.concatenate([q, np.asarray(root_pos_m, dtype=np.float64)], axis=1)
    moving = signals.std(axis=0) > AUTO_MOVING
    if not moving.any():
        return float(max(MIN_AUTO_HZ, min(DEFAULT_CUTOFF_HZ, AUTO_TOP_SHARE * fps)))
    return float(np.median(residual_cutoff(signals[:, moving], fps)))


def filter_clip(root_pos_m: np.ndarray, local_quat: np.ndarray, fps: float,
                filter_hz: float | str) -> tuple[np.ndarray, np.ndarray, float]:
    """(filtered root `[F, 3]`, filtered rotations `[F, J, 4]`, the cutoff used in Hz; 0 when unfiltered) of one
    clip at its native `fps`. `filter_hz` as check_filter_hz returns it."""
    cutoff = auto_cutoff(root_pos_m, local_quat, fps) if filter_hz == "auto" else float(filter_hz)
    if not filter_applies(cutoff, fps, root_pos_m.shape[0]):
        return root_pos_m, local_quat, 0.0
    return lowpass(root_pos_m, fps, cutoff), lowpass_quat(local_quat, fps, cutoff), cutoff
