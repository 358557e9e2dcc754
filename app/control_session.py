"""The Control panel's requests, applied to the walk: an mgcore.synthesis.control controller on the session's walker,
and what the scene draws of it (the path or goal asked for, the planned route, the target point and the path error).

The planners live in mgcore.synthesis.control (the app never plans): this module creates a controller for the mode in
the AppState, hands it new goals, paths and directions when the state's control_version moves, tells it about graph
swaps, and reads back its route, target and error once per frame for the overlays and the Control panel.
"""

from __future__ import annotations

import numpy as np

from app.scene import GroundFlag, GroundLine
from app.state import AppState
from mgcore.synthesis.control import nearest_on_polyline

PATH_COLOR = (0.96, 0.96, 0.96, 1.0)     # the path asked for (and the stroke being drawn)
FOLLOWED_COLOR = (0.95, 0.85, 0.35, 1.0)  # the polyline the planner follows: the path, corners rounded
ROUTE_COLOR = (0.10, 0.78, 0.35, 1.0)    # the planner's route
GOAL_COLOR = (0.90, 0.20, 0.60, 1.0)     # goal flag
TARGET_COLOR = (0.10, 0.75, 0.95, 1.0)   # the point the controller aims at now
ERROR_COLOR = (0.92, 0.15, 0.10, 1.0)    # root -> target point: the path error
STEER_COLOR = (0.10, 0.75, 0.95, 1.0)    # the steering direction, from the root
STEER_ARROW_M = 1.5
PATH_JOIN_M = 1.0   # a path starting farther than this from the character starts with a segment from it


class ControlDriver:
    """Keeps the walker's controller in step with the AppState's control requests."""

    def __init__(self, state: AppState):
        self.state = state
        self.walker = None
        self.graph = None
        self.controller = None
        self._applied_version = -1
        self._mode = None
        self._errors: list[float] = []   # path error per update since the path was set

    def attach(self, walker, graph) -> None:
        """A new walker (start, restart, new walker options): the requests are applied to it afresh."""
        self.walker, self.graph = walker, graph
        self.controller, self._mode = None, None
        self._applied_version = -1
        self.update()

    def on_graph_swap(self, graph) -> None:
        self.graph = graph
        if self.controller is not None:
            self.controller.on_graph_swap(graph)

    def update(self, root_xz=None) -> None:
        """Apply a changed request (cheap when nothing changed), then publish route, target and error. `root_xz`:
        where the character is now ([2] m; None before its first frame)."""
        s = self.state
        if self.walker is None:
            return
        if s.control_version != self._applied_version:
            self._applied_version = s.control_version
            try:
                if s.control_mode == "path" and s.path_xz is not None and root_xz is not None:
                    s.path_xz = joined_path(root_xz, s.path_xz)
                self._apply()
                s.control_message = ""
            except ValueError as exc:   # e.g. a goal off the graph's reach, or an empty graph
                s.control_message = str(exc)
                self.walker.set_controller(None)
                self.controller, self._mode = None, None
                s.followed_xz = None
        self._publish()

    def _apply(self) -> None:
        s = self.state
        mode = s.control_mode
        if (mode == "goal" and s.goal_xz is None) or (mode == "path" and s.path_xz is None):
            mode = "random"   # nothing asked for yet: walk on at random until a goal or path is given
        if mode == "random":
            if self._mode is not None:
                self.walker.set_controller(None)   # the walker's own random choice
            self._mode = None
            s.followed_xz = None
            return
        c = self.controller
        if c is None:   # one controller per walker; set_* retarget it and switch its mode
            from mgcore.synthesis.control import make_controller

            if mode == "goal":
                c = make_controller("goal", self.graph, goal_xz=np.asarray(s.goal_xz, float))
            elif mode == "path":
                c = make_controller("path", self.graph, path_xz=np.asarray(s.path_xz, float))
            else:
                c = make_controller("steer", self.graph, direction_xz=np.asarray(s.steer_xz, float),
                                    speed_m_s=float(s.steer_speed_m_s))
        elif mode == "goal":
            c.set_goal(np.asarray(s.goal_xz, float))
        elif mode == "path":
            c.set_path(np.asarray(s.path_xz, float))
        else:
            c.set_steer(np.asarray(s.steer_xz, float), float(s.steer_speed_m_s))
        if self._mode is None:
            self.walker.set_controller(c)
        self.controller, self._mode = c, mode
        self._errors = []
        followed = np.asarray(c.planned_path_xz(), float) if mode == "path" else np.zeros((0, 2))
        s.followed_xz = followed.tolist() if len(followed) >= 2 else None

    def _publish(self) -> None:
        s, c = self.state, self.controller
        if c is None or self._mode is None:
            s.route_xz = s.target_xz = None
            s.path_error_m, s.control_reached = float("nan"), False
            s.path_error_mean_m = s.path_error_max_m = float("nan")
            return
        route = np.asarray(c.route_xz(), float)
        s.route_xz = route.tolist() if len(route) >= 2 else None
        target = np.asarray(c.target_xz(), float)
        s.target_xz = target.tolist() if len(target) else None
        s.path_error_m = float(c.path_error_m)
        s.control_reached = bool(c.reached)
        if self._mode == "path" and np.isfinite(s.path_error_m):
            self._errors.append(s.path_error_m)
            s.path_error_mean_m, s.path_error_max_m = float(np.mean(self._errors)), float(np.max(self._errors))
        elif self._mode != "path":
            s.path_error_mean_m = s.path_error_max_m = float("nan")


def joined_path(root_xz, path_xz) -> list[list[float]]:
    """The path to follow from where the character is: a path that starts more than PATH_JOIN_M away from the root
    gets the root as its first point (the walk goes to the path, then along it)."""
    root = np.asarray(root_xz, float)
    path = np.asarray(path_xz, float)
    if np.linalg.norm(path[0] - root) > PATH_JOIN_M:
        path = np.concatenate([root[None], path])
    return path.tolist()


def control_overlays(state: AppState, root_m: np.ndarray) -> tuple[list[GroundLine], list[GroundFlag]]:
    """The ground lines and flags of the control state: the stroke being drawn, the path or goal asked for, the
    controller's planned route, the path error (root to the nearest point of the path, which is marked) and the
    steering direction."""
    lines: list[GroundLine] = []
    flags: list[GroundFlag] = []
    root_xz = np.asarray(root_m, float)[[0, 2]]
    mode = state.control_mode
    if state.drawing_xz is not None and len(state.drawing_xz) > 1:
        lines.append(GroundLine(np.asarray(state.drawing_xz), PATH_COLOR, 0.02, 0.004))
    if mode == "path" and state.path_xz is not None:
        path = np.asarray(state.path_xz)
        lines.append(GroundLine(path, PATH_COLOR, 0.025, 0.0))
        flags.append(GroundFlag(path[-1], PATH_COLOR, 0.10, 0.35))
    if mode == "goal" and state.goal_xz is not None:
        flags.append(GroundFlag(np.asarray(state.goal_xz), GOAL_COLOR, 0.18, 0.6))
    if state.route_xz is not None:
        lines.append(GroundLine(np.asarray(state.route_xz), ROUTE_COLOR, 0.018, 0.006))
    if mode == "path" and state.followed_xz is not None:
        lines.append(GroundLine(np.asarray(state.followed_xz), FOLLOWED_COLOR, 0.012, 0.003))
    if mode == "path" and state.path_xz is not None and not np.isnan(state.path_error_m):
        # The path error, as a line: to the polyline the planner follows (the controller measures against it).
        near = nearest_on_polyline(root_xz, np.asarray(state.followed_xz or state.path_xz))[0][0]
        lines.append(GroundLine(np.stack([root_xz, near]), ERROR_COLOR, 0.02, 0.01))
        flags.append(GroundFlag(near, TARGET_COLOR, 0.06, 0.2))
    if mode == "steer":
        # The controller's target (root -> root + direction · speed · 1 s at its last decision), moved to the root
        # shown; before its first decision, the direction asked for.
        t = state.target_xz
        step = (np.subtract(t[1], t[0]) if t is not None and len(t) >= 2
                else STEER_ARROW_M * np.asarray(state.steer_xz, float))
        tip = root_xz + step
        lines.append(GroundLine(np.stack([root_xz, tip]), STEER_COLOR, 0.03, 0.008))
        flags.append(GroundFlag(tip, STEER_COLOR, 0.06, 0.1))
    return lines, flags
