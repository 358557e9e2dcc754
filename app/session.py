"""A walk session: the core walker on the current graph, advanced by wall time, plus what the scene shows of it.

The session owns the mgcore objects (graph, walker) and reacts once per frame to the requests in AppState
(thresholds, restart, steps, the method). It never computes motion: poses come from `Walker.next_frame()` — or, with
the method "matching", from `mgcore.synthesis.matching.Matcher.next_frame()`, the same interface — graphs from the
session's mgcore.pipeline, and the average transition distance is the mean D of the walker's transition log (for
matching: the mean match cost of its jumps).
"""

from __future__ import annotations

import contextlib
import threading

import numpy as np

from app.control_session import ControlDriver, control_overlays
from app.live_quality import LIVE_WINDOW, RECORD_EVERY, FrameRing, LiveQuality
from app.scene import L_COLOR, P_COLOR, SceneFrame
from app.state import AppState
from app.walk_ahead import WalkAhead

MAX_FRAMES_PER_UPDATE = 8   # after a stall, catch up at most this many motion frames (no spiral of death)
HISTORY = 300               # frames kept for stepping back while paused
TRAIL = 900                 # root trail length in frames (30 s at 30 fps)
MAX_MARKERS = 200


def average_transition_distance(records) -> float:
    """The report's live measure: mean D (m²) of the transitions taken so far; NaN before the first."""
    if not records:
        return float("nan")
    return float(np.mean([r.D for r in records]))


class GraphBuilder:
    """Builds graphs for threshold requests; in a background thread (viewer) or at once (recorder, tests).

    Requests are coalesced: while a build runs, only the newest request waits, so dragging a slider never queues up
    stale builds.
    """

    def __init__(self, data, threaded: bool):
        self.data, self.threaded = data, threaded
        self._lock = threading.Condition()
        self._request = None       # (version, params)
        self._result = None        # (version, graph or None, error message)
        self._closed = False
        self._thread = None
        if threaded:
            self._thread = threading.Thread(target=self._run, name="graph-builder", daemon=True)
            self._thread.start()

    def _build(self, params):
        try:
            return self.data.graph(*params), ""
        except ValueError as exc:
            return None, str(exc)

    def request(self, version: int, params) -> None:
        if not self.threaded:
            self._result = (version, *self._build(params))
            return
        with self._lock:
            self._request = (version, params)
            self._lock.notify()

    def poll(self):
        """(version, graph, error) of a finished build, once; else None."""
        with self._lock:
            out, self._result = self._result, None
        return out

    @property
    def busy(self) -> bool:
        with self._lock:
            return self._request is not None

    def _run(self) -> None:
        while True:
            with self._lock:
                while self._request is None and not self._closed:
                    self._lock.wait()
                if self._closed:
                    return
                version, params = self._request
            graph, err = self._build(params)
            with self._lock:
                self._result = (version, graph, err)
                if self._request is not None and self._request[0] == version:
                    self._request = None

    def close(self) -> None:
        with self._lock:
            self._closed = True
            self._lock.notify()
        if self._thread is not None:
            self._thread.join(timeout=2.0)


class LiveAverager:
    """A background thread that recomputes the average transition distance from snapshots of the walker's log
    (as the report's background process did). The render thread only reads `.result`."""

    def __init__(self, get_records, interval_s: float = 0.05, also=None, also_every: int = 10, get_shown=None):
        """`also`: a callable run on this thread every `also_every` intervals (the walk's quality numbers).
        `get_shown`: how many of the log's transitions have been shown (the walk runs ahead under footskate
        cleanup); all of them when None."""
        self._get_records = get_records
        self._get_shown = get_shown
        self.interval_s = interval_s
        self._also, self._also_every = also, max(int(also_every), 1)
        # (mean D, number of transitions, id() of the log it was computed from: a restart brings a new walker and
        # log), replaced as one tuple so that the render thread never reads a half-updated result.
        self.result: tuple[float, int, int | None] = (float("nan"), 0, None)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="live-average", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        tick = 0
        while not self._stop.wait(self.interval_s):
            log = self._get_records()
            records = list(log)   # a snapshot: the walker only appends
            if self._get_shown is not None:
                records = records[:self._get_shown()]
            self.result = (average_transition_distance(records), len(records), id(log))
            tick += 1
            if self._also is not None and tick % self._also_every == 0:
                self._also()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)


def _yaw_between(q_world, q_source) -> float:
    """Yaw (rad) of the rotation taking the source root rotation to the walk's: the walker's world transform."""
    from mgcore.motion.kinematics import quat_conj, quat_mul

    rel = quat_mul(np.asarray(q_world, float), quat_conj(np.asarray(q_source, float)))
    return float(2.0 * np.arctan2(rel[1], rel[3]))


class WalkSession:
    """The walker on the current graph, its clock, history, trail and transition markers."""

    def __init__(self, state: AppState, data, *, threaded: bool, smooth: bool = True,
                 quality_frames: int = LIVE_WINDOW, live_quality: bool = True, walk_ahead: int = 0):
        self.state, self.data = state, data
        self._walk_ahead = int(walk_ahead)   # the viewer: frames made ahead on a background thread (app.walk_ahead)
        self._ahead: WalkAhead | None = None
        self.smooth = smooth   # interpolate between motion frames when rendering faster than the motion's fps
        self.group = data.group
        self.threaded = threaded
        self.builder = GraphBuilder(data, threaded=threaded)
        self.graph = None
        self.walker = None
        self._fill_data_state()
        self._build_now()
        self.control = ControlDriver(state)
        self._ring_capacity = int(quality_frames)   # walk frames kept for the quality numbers
        self._live_quality = live_quality           # measure while walking (the Live panel shows it)
        self.quality = LiveQuality(data, int(data.db.window), lambda: (self._ring, self.walker.transitions))
        self._new_walker()
        # The viewer: the live average and, every 0.5 s, the walk's quality on one background thread.
        self.live = (LiveAverager(lambda: self.walker.transitions, also=self.quality.measure_safely,
                                  get_shown=lambda: self._n_seen_transitions) if threaded else None)

    # -- setup -------------------------------------------------------------------------------------------------
    def _fill_data_state(self) -> None:
        s, d, g = self.state, self.data, self.data.group
        s.folder = str(d.folder)
        s.clip_names = list(g.clip_names)
        s.group_ids = [grp.id for grp in d.result.groups]
        s.group_labels = [f"group {grp.id}: {len(grp.clip_names)} clips, {grp.n_frames} frames, "
                          f"{len(grp.skeleton.names)} joints" for grp in d.result.groups]
        s.group_id = g.id
        s.n_frames = g.n_frames
        s.fps = float(g.fps)
        s.unit_scale_m = [float(x) for x in g.scale_to_m]
        s.body_mass_kg = float(d.body.total_mass_kg)
        s.load_errors = [str(e) for e in d.result.errors]

    def _build_now(self) -> None:
        """The first graph is built synchronously: the walk needs it."""
        s = self.state
        try:
            self.graph = self.data.graph(*s.graph_params())
        except ValueError as exc:
            s.error_message = str(exc)
            from mgcore.synthesis.graph import empty_graph

            self.graph = empty_graph(self.group, int(self.data.db.window), s.mode, str(exc))
        self._publish_stats(self.graph, s.graph_params_version)
        self._requested_version = s.graph_params_version

    def _publish_stats(self, graph, version: int) -> None:
        s = self.state
        # The keys of `mg graph --json`.
        s.graph_stats = {**graph.stats(), "mode": graph.mode, "thresholds": graph.thresholds,
                         "group": int(self.group.id)}
        s.graph_stats_version = version
        s.graph_message = ""
        if graph.is_empty:
            s.graph_message = (graph.message or "empty graph") + ": the clip plays straight through"

    def _new_walker(self) -> None:
        s = self.state
        self._method_version = s.method_version
        if self._ahead is not None:
            self._ahead.close()
        if s.method == "matching":
            self.walker = self._new_matcher()
        else:
            from mgcore.synthesis.walk import Walker

            self.walker = Walker(self.graph, seed=s.seed, min_transition_s=s.min_transition_s, cleanup=s.cleanup)
        self._walker_options_version = s.walker_options_version
        self.control.attach(self.walker, self.graph)   # before the first frame: the controller picks its first edge
        self._ahead = WalkAhead(self.walker, self._walk_ahead) if self._walk_ahead > 0 else None
        self.fps = float(self.group.fps)
        self._clock = 0.0                   # motion frames owed (fractional), advanced by wall time × speed
        n_j = len(self.group.skeleton.names)
        self._hist_pos = np.zeros((HISTORY, n_j, 3))
        self._hist_info = np.zeros((HISTORY, 4), np.int64)   # walk index, blending, clip, frame
        self._hist_src = np.zeros(HISTORY, np.int64)         # group frame of the source pose
        self._hist_yaw = np.zeros(HISTORY)
        self._hist_root = np.zeros((HISTORY, 3))
        self._n_emitted = 0
        self._ring = FrameRing(self._ring_capacity, n_j)
        s.quality = {}
        self._cursor = -1                  # walk index shown
        self._trail = np.zeros((TRAIL, 3))
        self._markers: list[np.ndarray] = []
        self._n_seen_transitions = 0
        s.avg_history.clear()
        s.avg_distance = float("nan")
        s.n_transitions = 0
        s.last_transition = None
        s.walk_time_s = 0.0
        self._pull()   # the first frame

    def _new_matcher(self):
        """A motion matcher (mgcore.synthesis.matching) on the group, starting where the character stands (after the
        first walk): its features for this momentum weight are built once per session."""
        from mgcore.synthesis.features import FeatureWeights
        from mgcore.synthesis.matching import Matcher, MatchOptions

        s = self.state
        opts = MatchOptions(weights=FeatureWeights(momentum=float(s.momentum_weight)))
        db = self.data.pipeline.features(self.group, opts.weights)
        m = Matcher(self.group, seed=s.seed, momentum=self.data.momentum, options=opts, features=db,
                    cleanup=s.cleanup)
        if self.walker is not None and getattr(self, "_n_emitted", 0):   # go on from where the character is
            h = self._cursor % HISTORY
            root = self._hist_root[h]
            from mgcore.synthesis.walk import root_heading

            src = int(self._hist_src[h])
            heading = float(self._hist_yaw[h] + root_heading(self.group.local_quat[src, 0]))
            m.place(float(root[0]), float(root[2]), heading)
        return m

    # -- per frame ---------------------------------------------------------------------------------------------
    def update(self, dt_s: float) -> int:
        """React to the state's requests and advance the walk by dt_s of wall time. Returns motion frames stepped."""
        s = self.state
        if s.restart_request or s.method_version != self._method_version:
            s.restart_request = False
            self._new_walker()
        if s.walker_options_version != self._walker_options_version:   # take effect at the walker's next node/frame
            self._walker_options_version = s.walker_options_version
            with self._walker_lock():
                self.walker.min_transition_s = s.min_transition_s
                self.walker.cleanup = s.cleanup
        if s.graph_params_version != self._requested_version:
            self._requested_version = s.graph_params_version
            self.builder.request(s.graph_params_version, s.graph_params())
        done = self.builder.poll()
        if done is not None:
            version, graph, err = done
            if graph is not None:
                self.graph = graph
                with self._walker_lock():
                    self.walker.swap_graph(graph)   # takes effect at the walker's next node
                    self.control.on_graph_swap(graph)
                self._publish_stats(graph, version)
                s.error_message = ""
            else:
                s.error_message = err
        s.graph_building = self.threaded and (self.builder.busy or s.graph_stats_version != s.graph_params_version)

        stepped = 0
        if s.paused:
            self._clock = 0.0
            while s.step_request > 0:
                s.step_request -= 1
                self._forward()
                stepped += 1
            while s.step_request < 0:
                s.step_request += 1
                self._cursor = max(self._cursor - 1, self._n_emitted - HISTORY, 0)
        else:
            s.step_request = 0
            self._clock += max(dt_s, 0.0) * s.speed * self.fps
            n = int(self._clock)
            self._clock -= n
            if n > MAX_FRAMES_PER_UPDATE:
                n, self._clock = MAX_FRAMES_PER_UPDATE, 0.0
            for _ in range(n):
                self._forward()
            stepped = n
        # New goals, paths, directions; then the route, target and error to show.
        with self._walker_lock():
            self.control.update(self._hist_root[self._cursor % HISTORY][[0, 2]])
        desired = getattr(self.walker, "desired_xz", None)   # matching: its desired trajectory is the route
        if desired is not None and self.control.controller is not None and s.control_mode != "random":
            s.route_xz = desired.tolist() if len(desired) >= 2 else None
        self._update_live_state()
        return stepped

    def _forward(self) -> None:
        if self._cursor < self._n_emitted - 1:   # replay frames stepped back over
            self._cursor += 1
        else:
            self._pull()

    def _walker_lock(self):
        """Held while the main thread changes the walker or its controller (a no-op when walking in step)."""
        return self._ahead.lock if self._ahead is not None else contextlib.nullcontext()

    def _pull(self) -> None:
        fr = self._ahead.next_frame() if self._ahead is not None else self.walker.next_frame()
        h = self._n_emitted % HISTORY
        self._hist_pos[h] = fr.world_pos_m
        start = int(self.group.clip_ranges[fr.clip, 0])
        src = start + fr.frame
        self._hist_info[h] = (fr.index, fr.blending, fr.clip, fr.frame)
        self._hist_src[h] = src
        self._hist_root[h] = fr.root_pos_m
        self._hist_yaw[h] = _yaw_between(fr.local_quat[0], self.group.local_quat[src, 0])
        self._trail[self._n_emitted % TRAIL] = fr.root_pos_m
        self._n_emitted += 1
        self._ring.append(fr)
        if self._live_quality and not self.threaded and self._ring.n % RECORD_EVERY == 0:   # recorder: in step
            self.quality.measure()
        self._cursor = self._n_emitted - 1
        log = self.walker.transitions
        # A transition is logged when the walk makes its first blended frame; with footskate cleanup that is up to
        # ~0.8 s before the frame comes out: mark it when it is shown.
        while self._n_seen_transitions < len(log) and log[self._n_seen_transitions].frame <= fr.index:
            rec = log[self._n_seen_transitions]
            self._n_seen_transitions += 1
            self._markers.append(fr.root_pos_m.copy())
            del self._markers[:-MAX_MARKERS]
            self.state.last_transition = {"D": rec.D, "lin": rec.lin, "ang": rec.ang,
                                          "from": f"{rec.from_clip}:{rec.from_frame}",
                                          "to": f"{rec.to_clip}:{rec.to_frame}", "frame": rec.frame}

    def _update_live_state(self) -> None:
        s = self.state
        q, ring = self.quality.result
        if ring is self._ring:   # not yet measured for a restarted walk: keep it empty
            s.quality = q
        h = self._cursor % HISTORY
        _, blending, clip, frame = self._hist_info[h]
        s.current_clip = str(self.group.clip_names[clip])
        s.current_frame = int(frame)
        s.blending = bool(blending)
        s.walk_time_s = self._cursor / self.fps
        if self.live is not None:
            value, count, source = self.live.result
            if source == id(self.walker.transitions):   # not yet computed for a restarted walk: keep NaN
                s.avg_distance, s.n_transitions = value, count
        else:
            shown = self.walker.transitions[:self._n_seen_transitions]
            s.avg_distance = average_transition_distance(shown)
            s.n_transitions = len(shown)
        if not np.isnan(s.avg_distance) and (s.avg_history.n == 0 or s.avg_history.view()[0][-1] < s.walk_time_s):
            s.avg_history.append(s.walk_time_s, s.avg_distance)

    # -- what the scene shows ------------------------------------------------------------------------------------
    @property
    def frame_index(self) -> int:
        return self._cursor

    def _lerp(self, array: np.ndarray) -> np.ndarray:
        """array[cursor], or with smoothing the point `clock` of the way from the previous frame to it. Showing the
        motion one fraction of a frame late keeps it continuous at any render rate without pulling frames early."""
        cur = array[self._cursor % HISTORY]
        if not self.smooth or self.state.paused or self._cursor < 1 or self._cursor < self._n_emitted - 1:
            return cur
        prev = array[(self._cursor - 1) % HISTORY]
        return prev + min(self._clock, 1.0) * (cur - prev)

    def scene_frame(self) -> SceneFrame:
        s = self.state
        h = self._cursor % HISTORY
        pos = self._lerp(self._hist_pos)
        blending = bool(self._hist_info[h, 1])
        src = int(self._hist_src[h])
        yaw = self._hist_yaw[h]
        root_w, root_src = pos[0], self.group.root_pos_m[src]
        c, sn = np.cos(yaw), np.sin(yaw)
        rot = np.array([[c, 0.0, sn], [0.0, 1.0, 0.0], [-sn, 0.0, c]])   # R_y(yaw), mg convention
        mom = self.data.momentum
        frame = SceneFrame(joint_pos_m=pos, blend_weight=1.0 if blending and s.show_blend_tint else 0.0,
                           figure=s.figure)
        com = rot @ (mom.com_m[src] - root_src) + root_w
        if s.show_com:
            frame.com_m = com
        if s.show_momentum:
            frame.arrow_origin_m = np.stack([com, com])
            frame.arrow_vector_m = np.stack([rot @ mom.linear[src] * s.p_scale_m, rot @ mom.angular[src] * s.l_scale_m])
            frame.arrow_color = np.array([P_COLOR, L_COLOR])
        if s.show_trail:
            n = min(self._n_emitted, TRAIL, self._cursor + 1)
            idx = (self._cursor - np.arange(n)[::-1]) % TRAIL
            # Every third frame (10 Hz at 30 fps) draws a smooth enough path with a third of the segments.
            frame.trail_m = np.concatenate([self._trail[idx[:-1:3]], self._trail[idx[-1:]]]) if n > 2 else None
        if s.show_markers and self._markers:
            frame.markers_m = np.array(self._markers)
        frame.ground_lines, frame.ground_flags = control_overlays(s, root_w)
        return frame

    @property
    def root_m(self) -> np.ndarray:
        """[3] world root position of the frame shown."""
        return self._hist_root[self._cursor % HISTORY].copy()

    def camera_focus(self) -> np.ndarray:
        """Where the follow camera looks: above the root, at chest height."""
        root = self._lerp(self._hist_root)
        return np.array([root[0], 1.0, root[2]])

    def heatmap(self):
        """(values [R, C], marks x, marks y, title) for the current clip and the clip of the last transition."""
        db = self.data.db
        if db.dense is None and db.frame_inputs is None:
            return None
        ranges = self.group.clip_ranges
        ca = int(self._hist_info[self._cursor % HISTORY, 2])
        t = self.state.last_transition
        cb = self.group.clip_names.index(t["to"].rsplit(":", 1)[0]) if t else ca
        key = (ca, cb, id(self.graph))
        if getattr(self, "_heat_key", None) != key:
            (a0, a1), (b0, b1) = ranges[ca], ranges[cb]
            step = max(1, max(a1 - a0, b1 - b0) // 160)
            # mgcore.database.distance.GroupDatabase.fields: the clip pair's block on demand (milliseconds), then
            # subsampled
            values = np.nan_to_num(db.fields((a0, a1), (b0, b1))["D"][::step, ::step], nan=0.0).astype(np.float32)
            g = self.graph
            sel = (g.trans_a >= a0) & (g.trans_a < a1) & (g.trans_b >= b0) & (g.trans_b < b1)
            # ImPlot draws row 0 at the top: y counts rows from the top edge.
            ys = values.shape[0] - (g.trans_a[sel] - a0) / step
            xs = (g.trans_b[sel] - b0) / step
            names = self.group.clip_names
            self._heat = (values, xs, ys, f"{names[ca]} (rows) x {names[cb]} (cols), every {step} frames")
            self._heat_key = key
        return self._heat

    def close(self) -> None:
        if self._ahead is not None:
            self._ahead.close()
        self.builder.close()
        if self.live is not None:
            self.live.close()
