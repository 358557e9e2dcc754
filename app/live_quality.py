"""The walk's quality (mgcore.physics.quality, METHOD.md §7: foot skate, continuity) while it plays.

The session appends each frame it pulls from the walker to a `FrameRing` (a few array writes under a lock); a
`LiveQuality` measures a snapshot of the ring's newest frames with `mgcore.physics.quality.measure_walk`: in the viewer
on the session's background thread (app.session.LiveAverager, every 0.5 s; the render thread only reads `.result`), in
the recorder synchronously every `RECORD_EVERY` motion frames, so a recording stays deterministic. The app only
gathers frames: every number comes from mgcore.physics.quality.
"""

from __future__ import annotations

import threading

import numpy as np

LIVE_WINDOW = 900        # frames measured for the Live panel: the last 30 s at 30 fps
RECORD_EVERY = 15        # recorder: motion frames between two synchronous measurements
MAX_RING = 18000         # at most 10 min at 30 fps kept for a recording's final numbers


class FrameRing:
    """The newest `capacity` walk frames (mgcore.synthesis.walk.WalkFrame fields) and the walk indices of the walker's
    transitions, as numpy rings; `snapshot(n)` copies the newest n in order, as a mgcore.synthesis.walk.WalkFrames."""

    def __init__(self, capacity: int, n_joints: int):
        self.capacity = int(capacity)
        self.root = np.zeros((capacity, 3))
        self.quat = np.zeros((capacity, n_joints, 4))
        self.world = np.zeros((capacity, n_joints, 3))
        self.blending = np.zeros(capacity, bool)
        self.clip = np.zeros(capacity, np.int64)
        self.frame = np.zeros(capacity, np.int64)
        self.n = 0                      # frames appended so far (walk index of the next one)
        self._lock = threading.Lock()

    def append(self, fr) -> None:
        with self._lock:
            i = self.n % self.capacity
            self.root[i], self.quat[i], self.world[i] = fr.root_pos_m, fr.local_quat, fr.world_pos_m
            self.blending[i], self.clip[i], self.frame[i] = fr.blending, fr.clip, fr.frame
            self.n += 1

    def snapshot(self, n: int | None = None):
        """(WalkFrames of the newest min(n, held) frames, walk index of its first frame)."""
        from mgcore.synthesis.walk import WalkFrames

        with self._lock:
            held = min(self.n, self.capacity)
            m = held if n is None else min(int(n), held)
            idx = (self.n - m + np.arange(m)) % self.capacity
            frames = WalkFrames(self.root[idx], self.quat[idx], self.world[idx], self.blending[idx],
                                self.clip[idx], self.frame[idx])
            return frames, self.n - m


class LiveQuality:
    """Quality numbers of the newest frames of a session's walk. `result` is (dict, ring) of the last measurement,
    replaced as one tuple; `measure()` runs one: on the session's background thread in the viewer
    (app.session.LiveAverager, through `measure_safely`), in step in the recorder."""

    def __init__(self, data, window: int, get_state, *, frames: int = LIVE_WINDOW):
        self.data, self.window, self.frames = data, int(window), int(frames)
        self._get_state = get_state     # () -> (FrameRing, transition log) of the current walk
        self._reference = None
        self.result: tuple[dict, FrameRing | None] = ({}, None)
        self.error = ""

    def reference(self):
        """The source clips' QualityReference, built once (mgcore.physics.quality.source_reference)."""
        if self._reference is None:
            from mgcore.physics.quality import source_reference

            self._reference = source_reference(self.data.group, self.data.body, momentum=self.data.momentum)
        return self._reference

    def measure(self, n_frames: int | None = -1) -> dict:
        """measure_walk over the newest `n_frames` of the walk (-1: self.frames; None: all the ring holds); {} with
        fewer than 3 frames. Also stored in `result`."""
        from mgcore.physics.quality import measure_walk

        ring, log = self._get_state()
        frames, first = ring.snapshot(self.frames if n_frames == -1 else n_frames)
        if len(frames) < 3:
            return {}
        starts = [t.frame - first for t in list(log)]   # a snapshot: the walker only appends
        try:
            q = measure_walk(frames, self.data.group, self.data.body, self.window, reference=self.reference(),
                             transition_frames=starts)
        except ValueError as exc:
            self.error = str(exc)
            return {}
        seconds = len(frames) * float(self.data.group.dt_s)
        q = {**q, "seconds": seconds, "transitions_per_s": q.get("transitions", 0) / seconds if seconds else None}
        self.result = (q, ring)
        return q

    def measure_safely(self) -> None:
        """measure(), for a background thread: a failed measurement is kept in `error`, never raised."""
        try:
            self.measure()
        except Exception as exc:  # noqa: BLE001 - a failed measurement must not kill the viewer's thread
            self.error = f"{type(exc).__name__}: {exc}"
