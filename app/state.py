"""AppState: every value the UI shows or edits, in one object (no static or global UI variables).

The viewer and the recorder own one AppState each. UI panels (app/ui.py) read and write it; the session
(app/session.py) turns the requests in it into graph rebuilds, restarts and steps, and writes back what happened.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

MODES = ("pointcloud", "momentum", "hybrid")
MODE_LABELS = {"pointcloud": "point cloud", "momentum": "momentum", "hybrid": "hybrid"}
FIGURES = ("body", "stick")
FIGURE_LABELS = {"body": "body", "stick": "stick figure"}
# Slider ranges cover the report's grids (pc 0.003–0.030 m², lin 10–100 kg·m/s, ang 1.5–15 kg·m²/s).
PC_RANGE = (0.001, 0.1)      # m², log scale
LIN_RANGE = (0.0, 150.0)     # kg·m/s
ANG_RANGE = (0.0, 30.0)      # kg·m²/s
SPEED_RANGE = (0.1, 4.0)
SPEED_STEPS = (0.1, 0.25, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0)
CONTROL_MODES = ("random", "path", "goal", "steer")
MIN_TRANSITION_RANGE = (0.0, 10.0)  # s
METHODS = ("graph", "matching")    # mgcore.synthesis.matching.METHODS: the walker or the motion matcher
MOMENTUM_WEIGHT_RANGE = (0.0, 4.0)
STEER_SPEED_RANGE = (0.3, 2.5)     # m/s


class ScrollingBuffer:
    """A fixed-capacity numpy ring of (x, y) points for ImPlot live series; `view()` returns them in order."""

    def __init__(self, capacity: int = 2000):
        self.x = np.zeros(capacity, np.float32)
        self.y = np.zeros(capacity, np.float32)
        self.n = 0
        self.capacity = capacity

    def append(self, x: float, y: float) -> None:
        i = self.n % self.capacity
        self.x[i], self.y[i] = x, y
        self.n += 1

    def view(self) -> tuple[np.ndarray, np.ndarray]:
        if self.n <= self.capacity:
            return self.x[:self.n], self.y[:self.n]
        i = self.n % self.capacity
        return np.concatenate([self.x[i:], self.x[:i]]), np.concatenate([self.y[i:], self.y[:i]])

    def clear(self) -> None:
        self.n = 0


@dataclass
class AppState:
    # -- data (filled by the session after loading) --
    folder: str = ""
    clip_names: list[str] = field(default_factory=list)
    group_ids: list[int] = field(default_factory=list)
    group_labels: list[str] = field(default_factory=list)
    group_id: int = 0
    n_frames: int = 0
    fps: float = 30.0
    unit_scale_m: list[float] = field(default_factory=list)
    body_mass_kg: float = 75.0
    load_errors: list[str] = field(default_factory=list)

    # -- loading / database build --
    loading: bool = False
    load_progress: float = 0.0        # 0..1
    load_message: str = ""
    error_message: str = ""           # shown in a red line in the UI (and on the terminal)

    # -- graph parameters and results --
    mode: str = "hybrid"
    pc: float = 0.01                  # m²
    lin: float = 50.0                 # kg·m/s
    ang: float = 10.0                 # kg·m²/s
    graph_params_version: int = 0     # bumped by every parameter change; the session rebuilds when it moves
    graph_stats: dict = field(default_factory=dict)
    graph_stats_version: int = -1     # the params version the stats belong to
    graph_building: bool = False
    graph_message: str = ""           # e.g. "no transitions: the clip plays straight through"

    # -- playback --
    paused: bool = False
    speed: float = 1.0
    seed: int = 0
    step_request: int = 0             # frames to step while paused (+1 / -1 from the arrow keys)
    restart_request: bool = False
    group_request: int | None = None  # a different skeleton group chosen in the Data panel

    # -- view --
    follow: bool = True
    show_ui: bool = True
    show_help: bool = False
    show_com: bool = True
    show_momentum: bool = True
    show_trail: bool = True
    show_markers: bool = True
    show_heatmap: bool = False
    show_blend_tint: bool = False     # tint the character while a transition blend plays (off: most frames blend)
    figure: str = "body"              # "body" (the body's capsules) or "stick" (bones as lines, joints as dots)
    p_scale_m: float = 0.01           # arrow metres per kg·m/s
    l_scale_m: float = 0.05           # arrow metres per kg·m²/s
    quit_request: bool = False

    # -- control (app/control_ui.py edits these, app/control_session.py hands them to mgcore.synthesis.control) --
    control_mode: str = "random"      # one of CONTROL_MODES
    goal_xz: list[float] | None = None         # [x, z] m, the goal of "goal" mode
    path_xz: list[list[float]] | None = None   # [[x, z], ...] m, the path of "path" mode
    steer_xz: list[float] = field(default_factory=lambda: [0.0, -1.0])   # unit floor direction of "steer" mode
    steer_speed_m_s: float = 1.3      # desired walking speed of "steer" mode
    control_version: int = 0          # bumped by every control request; the session reacts when it moves
    min_transition_s: float = 1.0     # the walker's minimum time between transitions
    cleanup: bool = True              # footskate cleanup of the walker's output
    walker_options_version: int = 0   # bumped when min_transition_s or cleanup change
    method: str = "graph"             # one of METHODS: what makes the frames (the graph walker or motion matching)
    momentum_weight: float = 0.25     # matching: weight of the momentum features (0: classic; docs/matching.md)
    method_version: int = 0           # bumped by method / momentum_weight changes; the session starts a new walk
    drawing_xz: list[list[float]] | None = None   # the stroke being dragged, shown until the path is set
    route_xz: list[list[float]] | None = None     # the controller's planned floor route (published per frame)
    followed_xz: list[list[float]] | None = None  # path mode: the polyline the planner follows (corners rounded)
    target_xz: list[float] | None = None          # the point the controller aims at now
    path_error_m: float = float("nan")            # distance of the root to the target path (path mode)
    path_error_mean_m: float = float("nan")       # ... its mean and max over the frames since the path was set
    path_error_max_m: float = float("nan")
    control_reached: bool = False
    control_message: str = ""         # why a request could not be followed (shown in the Control panel)

    # -- live walk statistics --
    current_clip: str = ""
    current_frame: int = 0
    blending: bool = False
    n_transitions: int = 0
    last_transition: dict | None = None   # {"D", "lin", "ang", "from", "to"}
    avg_distance: float = float("nan")    # m², mean D of the transitions taken so far
    avg_history: ScrollingBuffer = field(default_factory=ScrollingBuffer)
    walk_time_s: float = 0.0
    # the walk's quality numbers (mgcore.physics.quality), from the background thread
    quality: dict = field(default_factory=dict)

    # -- diagnostics --
    frame_ms: dict = field(default_factory=dict)   # name -> ms of the last frame (walk, scene, ui, present)
    fps_measured: float = 0.0
    widget_rects: dict = field(default_factory=dict)  # name -> (x0, y0, x1, y1) of a slider's bar, for input tests
    # panel title -> (x0, y0, x1, y1, ideal content width, ideal content height) of the last frame, for layout tests
    panel_rects: dict = field(default_factory=dict)
    avg_plot_limits: tuple = ()       # (x0, x1, y0, y1) of the average-distance plot's axes, last frame

    def graph_params(self) -> tuple[str, float, float, float]:
        return self.mode, self.pc, self.lin, self.ang
