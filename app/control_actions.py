"""Control requests as callbacks over the AppState, shared by the Control panel, the viewer's mouse, keys and gamepad
(app/control_ui.py) and `mg record --script` actions: how the character is driven (random / path / goal / steer),
the walker's minimum time between transitions and its footskate cleanup, and what makes the frames (the graph walker
or motion matching, with its momentum weight).

The callbacks only edit the AppState; app/control_session.py turns it into mgcore.synthesis.control requests once per
frame. No ImGui here, so scripts are checked without it.
"""

from __future__ import annotations

import math

import numpy as np

from app.state import CONTROL_MODES, METHODS, MIN_TRANSITION_RANGE, MOMENTUM_WEIGHT_RANGE, STEER_SPEED_RANGE, AppState
from mgcore.base import validate


def _finite_xz(value) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        a = np.zeros(0)
    if a.shape != (2,) or not np.all(np.isfinite(a)):
        raise ValueError(f"expected [x, z] (two finite numbers, metres), got {value!r}")
    return validate.check_floor_points(a, "[x, z]")[0]  # within the floor mg plans on (no overflow downstream)


def _as_path(points) -> np.ndarray:
    try:
        a = np.asarray(points, dtype=float)
    except (TypeError, ValueError):
        a = np.zeros((0,))
    if a.ndim != 2 or a.shape[1] != 2 or len(a) < 2 or not np.all(np.isfinite(a)):
        raise ValueError("a path is a list of at least two [x, z] points (finite numbers, metres)")
    a = validate.check_floor_points(a, "a path")
    if float(np.sum(np.linalg.norm(np.diff(a, axis=0), axis=1))) < 1e-6:
        raise ValueError("a path needs some length: all its points are the same")
    return a


def _as_direction(value) -> np.ndarray:
    try:
        d = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        d = np.zeros(0)
    if d.shape != (2,) or not np.all(np.isfinite(d)):
        raise ValueError(f"expected [dx, dz] (two finite numbers), got {value!r}")
    d = d / max(float(np.abs(d).max()), 1e-300)  # a direction of any size: scaled first, so its norm cannot overflow
    n = float(np.linalg.norm(d))
    if n < 1e-9:
        raise ValueError("a steering direction [dx, dz] must not be zero")
    return d / n


# -- callbacks shared by widgets, input and scripts --------------------------------------------------------------------
def set_control_mode(state: AppState, mode: str) -> None:
    if mode not in CONTROL_MODES:
        raise ValueError(f"unknown control mode {mode!r}; modes are {', '.join(CONTROL_MODES)}")
    if state.control_mode != mode:
        state.control_mode = mode
        state.control_version += 1


def set_goal(state: AppState, goal_xz) -> None:
    """Walk to the floor point [x, z] (m); switches to goal mode."""
    state.goal_xz = [float(v) for v in _finite_xz(goal_xz)]
    state.control_mode = "goal"
    state.control_version += 1


def set_path(state: AppState, path_xz) -> None:
    """Follow the floor polyline [[x, z], ...] (m); switches to path mode."""
    state.path_xz = _as_path(path_xz).tolist()
    state.drawing_xz = None
    state.control_mode = "path"
    state.control_version += 1


def set_steer(state: AppState, direction_xz, speed_m_s: float | None = None) -> None:
    """Walk in the floor direction [dx, dz] (normalised here), at speed_m_s if given; switches to steer mode. A
    repeated request for the same direction and speed changes nothing (keys held down ask every frame)."""
    d = [float(v) for v in _as_direction(direction_xz)]
    speed = state.steer_speed_m_s if speed_m_s is None else float(np.clip(speed_m_s, *STEER_SPEED_RANGE))
    if state.control_mode == "steer" and np.allclose(d, state.steer_xz, atol=1e-6) and speed == state.steer_speed_m_s:
        return
    state.steer_xz, state.steer_speed_m_s = d, speed
    state.control_mode = "steer"
    state.control_version += 1


def set_min_transition(state: AppState, seconds: float) -> None:
    value = float(np.clip(seconds, *MIN_TRANSITION_RANGE))
    if value != state.min_transition_s:
        state.min_transition_s = value
        state.walker_options_version += 1


def set_cleanup(state: AppState, on: bool) -> None:
    if bool(on) != state.cleanup:
        state.cleanup = bool(on)
        state.walker_options_version += 1


def set_method(state: AppState, method: str) -> None:
    """What makes the frames: "graph" (the walker) or "matching" (mgcore.synthesis.matching); a new walk starts
    where the character is."""
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; methods are {', '.join(METHODS)}")
    if method != state.method:
        state.method = method
        state.method_version += 1


def set_momentum_weight(state: AppState, weight: float) -> None:
    """Matching: the weight of the momentum features (0: classic matching); restarts a matching walk."""
    value = float(np.clip(weight, *MOMENTUM_WEIGHT_RANGE))
    if value != state.momentum_weight:
        state.momentum_weight = value
        if state.method == "matching":
            state.method_version += 1


# -- recorder script actions ------------------------------------------------------------------------------------------
def _check(fn):
    def check(value) -> str | None:
        try:
            fn(value)
        except (TypeError, ValueError) as exc:
            return str(exc)
        return None
    return check


def _check_mode(value) -> None:
    if value not in CONTROL_MODES:
        raise ValueError(f"control must be one of {', '.join(CONTROL_MODES)}")


def _check_seconds(value) -> None:
    lo, hi = MIN_TRANSITION_RANGE
    if (isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value)
            or not lo <= value <= hi):
        raise ValueError(f"min_transition_s must be a number of seconds from {lo:g} to {hi:g}")


def _check_bool(value) -> None:
    if not isinstance(value, bool):
        raise ValueError("cleanup must be true or false")


def _check_method(value) -> None:
    if value not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}")


def _check_weight(value) -> None:
    lo, hi = MOMENTUM_WEIGHT_RANGE
    if (isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value)
            or not lo <= value <= hi):
        raise ValueError(f"momentum_weight must be a number from {lo:g} to {hi:g}")


def _check_steer(value) -> None:
    # {"steer": [dx, dz]} or {"steer": {"direction": [dx, dz], "speed_m_s": v}}
    if isinstance(value, dict):
        unknown = set(value) - {"direction", "speed_m_s"}
        if unknown or "direction" not in value:
            raise ValueError('steer is [dx, dz] or {"direction": [dx, dz], "speed_m_s": v}')
        _as_direction(value["direction"])
        if "speed_m_s" in value:
            s = value["speed_m_s"]
            if isinstance(s, bool) or not isinstance(s, (int, float)) or not math.isfinite(s) or s <= 0:
                raise ValueError("steer speed_m_s must be a number > 0")  # clipped to STEER_SPEED_RANGE when set
    else:
        _as_direction(value)


SCRIPT_CHECKS = {"goal": _check(_finite_xz), "path": _check(_as_path), "steer": _check(_check_steer),
                 "control": _check(_check_mode), "min_transition_s": _check(_check_seconds),
                 "cleanup": _check(_check_bool), "method": _check(_check_method),
                 "momentum_weight": _check(_check_weight)}


def apply_script_action(state: AppState, kind: str, value) -> None:
    """One of SCRIPT_CHECKS' actions (already checked), through the callbacks above."""
    if kind == "goal":
        set_goal(state, value)
    elif kind == "path":
        set_path(state, value)
    elif kind == "steer":
        if isinstance(value, dict):
            set_steer(state, value["direction"], value.get("speed_m_s"))
        else:
            set_steer(state, value)
    elif kind == "control":
        set_control_mode(state, value)
    elif kind == "min_transition_s":
        set_min_transition(state, value)
    elif kind == "cleanup":
        set_cleanup(state, value)
    elif kind == "method":
        set_method(state, value)
    elif kind == "momentum_weight":
        set_momentum_weight(state, value)
    else:
        raise ValueError(f"not a control action: {kind!r}")
