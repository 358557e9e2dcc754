"""Random walks over a motion graph, played back with Kovar's alignment and blend.

Playback
--------
The walker keeps a running world transform T = (yaw θ, translation x, z) applied to the clip that is playing:
`p_world = R_y(θ)·p + (x, 0, z)`, and the root rotation is pre-multiplied by the yaw quaternion. A transition
A_i → B_j with alignment (θ_t, x0, z0), which maps B into A's frame, composes `T ← T ∘ (θ_t, x0, z0)`. It plays k
blended frames p = 0..k−1: A_{i+p} under the old T and B_{j−k+1+p} under the new one, with
α(p) = 2((p+1)/k)³ − 3((p+1)/k)² + 1 on A: the root is lerped, every joint rotation slerped (METHOD.md §1). Then it
continues from B_{j+1}. Root paths stay continuous because the alignment minimised the distance of exactly these
two windows.

Walk
----
At each node the walker picks one of the node's out-edges. A minimum time between transitions comes first:
`min_transition_s` (default 1.0 s) is turned into `min_frames = round(min_transition_s · fps)`, and a counter
`since` counts the frames of motion played along clips since the last transition's blend ended (or since the start
of the walk; restarts and graph swaps do not reset it). At a node:
- if `since < min_frames` and the node has a clip-continuation (segment) out-edge, the walker takes it, drawing no
  random number;
- otherwise (eligible, or a node without continuation: the last node of a clip, which forces a transition) it picks
  among all the node's out-edges as before: a single out-edge is taken without a draw; else `policy="uniform"` picks
  uniformly (`rng.integers(deg)`); `policy="weighted"` picks with probability ∝ exp(−(D − min D)/σ) by inverse CDF
  on `rng.random()`, D the transition's distance (0 for playing on along the clip) and σ the mean D of the graph's
  transitions, so low-D transitions are favoured.
After a transition edge `since = 0`; after a segment edge `since += ` its frames. The walk starts at a random node
(`rng.integers(n_nodes)`; a node it may not use, below, moves on to the next one it may) with identity world
transform, `since = 0`. It is deterministic: the same graph, seed, policy and min_transition_s give the same frames.

Walks that cannot be trapped. The random choice uses only the part of the graph a walker with this gap can walk
forever (`MotionGraph.gap_view(min_frames)`, mgcore.synthesis.graph): the SCC pruning alone ignores the gap, and a
short clip whose last node leads back 30 frames with a 1 s gap at 30 fps would repeat that one transition forever.
And a transition is not taken more than `MAX_REPEAT` times in a row: a fourth pick of the transition just taken
three times draws again among the node's other usable edges (`rng.integers(deg − 1)`, or the weighted draw over
them). Only where the node offers nothing else is it repeated, counted in `forced_repeats` (with a warning, once).
`repeat_stats()` reports the longest run, the forced repeats and the edges the gap made unusable (`trap_edges`).
What changed against earlier versions: nothing on a graph where the gap traps nothing and no transition comes up a
fourth time in a row (`min_transition_s = 0` still gives the walk of the versions before the gap); elsewhere the walk
differs from the first avoided trap edge or repeat on. A node outside the usable part (reached under a controller,
or after a graph swap) uses all its out-edges.

Control
-------
`set_controller(c)` hands the choice at each node to a controller (mgcore.synthesis.control): the walker computes the
edges the rule above allows (the continuation alone while `since < min_frames`, else every out-edge) and calls
`c.choose_edge(decision, allowed)` with a `Decision` (node, world root floor position and heading at the node,
since, min_frames, the graph); the controller returns one of `allowed` (or −1: the random choice). A controller
with a `transition_gap_s(min_transition_s) -> s` method sets the gap that applies while it is set
(mgcore.synthesis.control's lowers it to 0.5 s in path/goal/steer mode, keeps the walker's in random mode);
`walker.min_frames` stays the walker's own. `place(x, z,
heading)` puts the walk's start at a floor point and heading before the first frame. The walker stays the only thing
that makes frames.

Frames are produced in chunks: at most `CHUNK` frames along a clip, or one blend, whose slerps and forward
kinematics run `BLEND_BLOCK` frames at a time under `next_frame()` (a small bounded cost per frame, for the viewer)
and all at once under `take(n)` (bulk, for `mg walk`). Both give the same frames.

Off the graph: swaps, empty graphs, clip ends
---------------------------------------------
`swap_graph(g)` takes effect at once if the walker is playing along a clip, or at the end of the blend in progress.
From there the walker plays its current clip forward until it reaches a node of the new graph, and continues with
the new graph's edges. If the clip ends first, the walker *restarts*: at a random node of the graph, or, if the
graph is empty, at the start of its own clip (an empty graph loops its clip; a walker created on an empty graph
plays clip 0 from its start). A restart re-anchors the world transform so that the root continues with the last
frame's step and heading: the root path has no jump (the pose itself cuts, there being no motion to blend with).
In a non-empty pruned graph a walk never meets a clip end.

The transition log (`Walker.transitions`) records each transition when its first blended frame is produced.

Footskate cleanup
-----------------
`Walker(..., cleanup=True)` (or `walker.cleanup = True` at any time) returns frames cleaned by
mgcore.physics.footskate.StreamCleaner: planted toes locked, legs solved by two-bone IK, the root lowered where a leg
cannot reach. The walk runs up to `BLOCK + lookahead` frames (32, ~1.1 s at 30 fps) ahead of the frames returned; root
floor positions (x, z) and the source clip/frame are unchanged, so controllers are not affected. next_frame() and
take() give the same frames. Offline, on a finished walk: mgcore.physics.footskate.clean_frames(frames, group).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mgcore.motion.kinematics import forward_kinematics, quat_mul, slerp, yaw_quat
from mgcore.synthesis.graph import TRANSITION, MotionGraph

POLICIES = ("uniform", "weighted")
MAX_REPEAT = 3  # the most times one transition is taken in a row while the node offers another edge
CHUNK = 16  # frames computed at once along a clip: bounds the cost of one next_frame()
BLEND_BLOCK = 8  # blended frames (slerp + forward kinematics) computed at once by next_frame()


def blend_weights(k: int) -> np.ndarray:
    """Kovar's α(p) = 2((p+1)/k)³ − 3((p+1)/k)² + 1 for p = 0..k−1 (the weight of A); `[k]`."""
    t = (np.arange(k, dtype=np.float64) + 1.0) / k
    return 2.0 * t**3 - 3.0 * t**2 + 1.0


@dataclass(frozen=True)
class Decision:
    """What a controller sees at a node: the node id, the world root floor position (x_m, z_m) and heading (rad, the
    root's yaw, `root_heading`) of the frame about to play, the world transform (theta, tx, tz) the current clip is
    played under, `since` frames since the last blend ended, the walker's `min_frames`, the graph, and `index`, the
    walk index of the next frame."""

    node: int
    x_m: float
    z_m: float
    heading_rad: float
    theta: float
    tx: float
    tz: float
    since: int
    min_frames: int
    graph: MotionGraph
    index: int


@dataclass(frozen=True)
class WalkFrame:
    """One synthesized frame in world space: root_pos_m `[3]`, local_quat `[J, 4]` (root yawed into the world),
    world_pos_m `[J, 3]`; `blending` inside a transition; `clip` (index) and `frame` (clip-local) of the source frame
    (the side with the larger weight during a blend); `index` in the walk."""

    root_pos_m: np.ndarray
    local_quat: np.ndarray
    world_pos_m: np.ndarray
    blending: bool
    clip: int
    frame: int
    index: int


@dataclass(frozen=True)
class WalkFrames:
    """n frames in bulk: root_pos_m `[n, 3]`, local_quat `[n, J, 4]`, world_pos_m `[n, J, 3]`, blending `[n]` bool,
    clip `[n]`, frame `[n]` (clip-local)."""

    root_pos_m: np.ndarray
    local_quat: np.ndarray
    world_pos_m: np.ndarray
    blending: np.ndarray
    clip: np.ndarray
    frame: np.ndarray

    def __len__(self) -> int:
        return int(self.root_pos_m.shape[0])


@dataclass(frozen=True)
class TransitionRecord:
    """A transition taken: `frame` = walk index of its first blended frame; from (A, i) → to (B, j) in clip-local
    frames, i.e. A_i → B_j in Kovar's notation (playback continues at B_{j+1}); D (m²), lin (kg·m/s), ang (kg·m²/s)."""

    frame: int
    from_clip: str
    from_frame: int
    to_clip: str
    to_frame: int
    D: float
    lin: float
    ang: float

    def to_dict(self) -> dict:
        return {"frame": self.frame, "from": {"clip": self.from_clip, "frame": self.from_frame},
                "to": {"clip": self.to_clip, "frame": self.to_frame}, "D": self.D, "lin": self.lin, "ang": self.ang}


class _Chunk:
    """Frames computed ahead: arrays over n frames, filled up to `done`, and, for a blend, what fills the rest.

    A blend fills BLEND_BLOCK frames at a time when played frame by frame (bounding the cost of one next_frame())
    and everything asked for at once in bulk (take)."""

    __slots__ = ("root", "quat", "world", "blending", "clip", "frame", "is_blend", "start_frame", "done", "_blend")

    def __init__(self, root, quat, world, blending, clip, frame, is_blend, start_frame, done, blend=None):
        self.root, self.quat, self.world = root, quat, world
        self.blending, self.clip, self.frame = blending, clip, frame
        self.is_blend, self.start_frame = is_blend, start_frame
        self.done, self._blend = done, blend

    def __len__(self) -> int:
        return int(self.root.shape[0])

    def ensure(self, p1: int) -> None:
        """Make frames [0, p1) available."""
        if p1 <= self.done:
            return
        ra, qa, rb, qb, alpha, parents, offsets = self._blend
        s, e = self.done, min(len(self), max(p1, self.done + BLEND_BLOCK))
        a = alpha[s:e, None]
        self.root[s:e] = a * ra[s:e] + (1.0 - a) * rb[s:e]
        self.quat[s:e] = slerp(qb[s:e], qa[s:e], a)  # weight α on A
        self.world[s:e] = forward_kinematics(parents, offsets, self.quat[s:e], self.root[s:e])[0]
        self.done = e



def take_through_cleanup(stream, cleanup: bool, n: int, take_raw) -> WalkFrames:
    """The next n frames of a synthesizer through its footskate cleanup (the walker's and the matcher's one rule).

    `stream` is the synthesizer's mgcore.physics.footskate.StreamCleaner (or None), `take_raw(k)` makes its next k
    raw frames. With cleanup on, the stream is filled as far as it needs and n cleaned frames come out; switched off,
    the frames the stream already holds come out as they are, then raw ones (so no frame is lost or repeated)."""
    if not cleanup and not (stream is not None and stream.pending_raw() > 0):
        return take_raw(n)
    if not cleanup:
        k = min(n, stream.pending_raw())
        rest = take_raw(n - k)
        parts = [stream.pop_raw(k), (rest.root_pos_m, rest.local_quat, rest.world_pos_m, rest.blending, rest.clip,
                                     rest.frame)]
    else:
        need = stream.needed(n)
        if need:
            raw = take_raw(need)
            stream.push(raw.root_pos_m, raw.local_quat, raw.world_pos_m, raw.blending, raw.clip, raw.frame)
        parts = [stream.pop(n)]
    return WalkFrames(*(np.concatenate(c) for c in zip(*parts, strict=True)))

class Walker:
    """A seeded random walk over a MotionGraph; `next_frame()` one frame at a time, `take(n)` in bulk."""

    def __init__(self, graph: MotionGraph, seed: int | None = 0, policy: str = "uniform",
                 min_transition_s: float = 1.0, cleanup: bool = False):
        if policy not in POLICIES:
            raise ValueError(f"policy must be one of {POLICIES}, got {policy!r}")
        self._fps = float(graph.group.fps)
        self.min_transition_s = min_transition_s
        self._since = 0  # frames played along clips since the last blend ended
        self._controller = None
        self._n_out = 0  # frames returned (the raw walk, `_emitted`, runs ahead of it under cleanup)
        self._cleanup = False
        self._cleaner = None
        self._stream = None
        self._graph = graph
        self._pending: MotionGraph | None = None
        self.policy = policy
        self._rng = np.random.default_rng(seed)
        g = graph.group
        self._group = g
        self._ranges = np.asarray(g.clip_ranges, dtype=np.int64)
        self._clip_index = np.asarray(g.clip_index, dtype=np.int64)
        self._names = [str(n) for n in g.clip_names]
        self._parents = np.asarray(g.skeleton.parents)
        self._offsets = np.asarray(g.skeleton.offsets, dtype=np.float64)
        self._alpha = blend_weights(graph.window)
        self._theta = 0.0
        self._tx = 0.0
        self._tz = 0.0
        self._chunk: _Chunk | None = None
        self._pos = 0  # next frame of the current chunk
        self._emitted = 0
        self._last_root: np.ndarray | None = None  # world root of the last two frames: continuity on restarts
        self._prev_root: np.ndarray | None = None
        self._last_heading = 0.0
        self.transitions: list[TransitionRecord] = []
        self._last_trans = -1  # the transition taken last and how many times in a row
        self._run = 0
        self._longest_run = 0
        self._forced_repeats = 0
        if graph.is_empty:
            self._clip, self._frame = 0, int(self._ranges[0, 0])
        else:
            n = self._random_node(graph)
            self._clip, self._frame = int(graph.node_clip[n]), int(graph.node_frame[n])
        if cleanup:
            self.cleanup = True

    # ---- public ----------------------------------------------------------------------------------------------
    @property
    def graph(self) -> MotionGraph:
        """The graph in use (a swapped-in graph once it took effect)."""
        return self._graph

    @property
    def frames_emitted(self) -> int:
        """Frames returned so far (with cleanup the walk itself has run up to 32 frames further: its transitions and
        controller decisions are that far ahead)."""
        return self._n_out

    @property
    def mean_transition_distance(self) -> float | None:
        """The report's average aligned distance: mean D over the transitions taken so far (None before any)."""
        if not self.transitions:
            return None
        return float(np.mean([t.D for t in self.transitions]))

    def repeat_stats(self) -> dict:
        """`longest_repeat` (the most times one transition was taken in a row), `forced_repeats` (takes beyond
        MAX_REPEAT in a row because the node offered nothing else) and `trap_edges` (edges of the graph that would
        lead a walker with this gap where it could never come back from, unused: `MotionGraph.gap_view`)."""
        g = self._graph
        traps = 0 if g.is_empty else g.gap_view(self.min_frames).trap_edges
        return {"longest_repeat": self._longest_run, "forced_repeats": self._forced_repeats,
                "trap_edges": traps}

    @property
    def min_transition_s(self) -> float:
        """Minimum seconds played along clips between transitions (see the module docstring); settable, effective
        at the next node."""
        return self._min_transition_s

    @min_transition_s.setter
    def min_transition_s(self, value: float) -> None:
        value = float(value)
        if not (np.isfinite(value) and value >= 0):
            raise ValueError(f"min_transition_s must be a finite number >= 0, got {value}")
        self._min_transition_s = value
        self.min_frames = int(round(value * self._fps))

    @property
    def frames_since_transition(self) -> int:
        """`since`: frames played along clips since the last blend ended (or the start)."""
        return self._since

    @property
    def controller(self):
        return self._controller

    def set_controller(self, controller) -> None:
        """Hand the edge choice at each node to `controller` (mgcore.synthesis.control), or back to the random walk
        (None); takes effect at the next node."""
        self._controller = controller

    def place(self, x_m: float, z_m: float, heading_rad: float, node: int | None = None) -> None:
        """Before the first frame: start at `node` (default: the random start node) with the world transform that
        puts the root of its frame at floor point (x_m, z_m) with root heading `heading_rad`."""
        if self._emitted or self._chunk is not None:
            raise ValueError("place() must come before the first frame")
        g = self._graph
        if node is not None:
            if not 0 <= node < g.n_nodes:
                raise ValueError(f"node {node} is not in the graph ({g.n_nodes} nodes)")
            self._clip, self._frame = int(g.node_clip[node]), int(g.node_frame[node])
        f = self._frame
        grp = self._group
        self._theta = float(heading_rad) - _heading(grp.local_quat[f, 0])
        c, s = np.cos(self._theta), np.sin(self._theta)
        x, z = grp.root_pos_m[f, 0], grp.root_pos_m[f, 2]
        self._tx = float(x_m) - (c * x + s * z)
        self._tz = float(z_m) - (-s * x + c * z)

    def swap_graph(self, new_graph: MotionGraph) -> None:
        """Continue on `new_graph` (built over the same group) from the next node of it that the walk reaches;
        see the module docstring."""
        if (new_graph.group is not self._group
                and not np.array_equal(np.asarray(new_graph.group.clip_ranges), self._ranges)):
            raise ValueError("swap_graph needs a graph over the same motion group (same clips and frames)")
        if new_graph.window != self._graph.window:
            raise ValueError(f"swap_graph needs the same blend window ({new_graph.window} != {self._graph.window})")
        ch = self._chunk
        if ch is not None and ch.is_blend and self._pos < len(ch):
            self._pending = new_graph  # a blend always finishes
            return
        if ch is not None and self._pos < len(ch):
            self._frame = ch.start_frame + self._pos  # replay the unplayed part of the run from the new graph's view
            self._since -= len(ch) - self._pos
        self._chunk = None
        self._graph = new_graph
        self._pending = None

    def next_frame(self) -> WalkFrame:
        if self._cleanup or self._stream_pending():
            fr = self.take(1)
            idx = self._n_out - 1
            return WalkFrame(fr.root_pos_m[0], fr.local_quat[0], fr.world_pos_m[0], bool(fr.blending[0]),
                             int(fr.clip[0]), int(fr.frame[0]), idx)
        self._n_out += 1
        return self._raw_next_frame()

    def take(self, n: int) -> WalkFrames:
        """The next n frames in bulk (the same frames next_frame() would give)."""
        n = int(n)
        frames = take_through_cleanup(self._stream, self._cleanup, n, self._take_raw)
        self._n_out += max(n, 0)
        return frames

    @property
    def cleanup(self) -> bool:
        """Footskate cleanup of the frames next_frame()/take() return (mgcore.physics.footskate.StreamCleaner: blocks of
        8 frames, computed up to 32 frames ahead); settable, effective from the next frame."""
        return self._cleanup

    @cleanup.setter
    def cleanup(self, on: bool) -> None:
        on = bool(on)
        if on and not self._cleanup and not self._stream_pending():  # (re)start: the stream's history is gone
            from mgcore.physics.footskate import Cleaner, StreamCleaner

            if self._cleaner is None:
                self._cleaner = Cleaner(self._group)
            self._stream = StreamCleaner(self._cleaner)
        self._cleanup = on

    def _stream_pending(self) -> bool:
        return self._stream is not None and self._stream.pending_raw() > 0

    def _raw_next_frame(self) -> WalkFrame:
        ch = self._chunk
        if ch is None or self._pos >= len(ch):
            ch = self._next_chunk()
        p = self._pos
        ch.ensure(p + 1)
        self._pos += 1
        self._note_root(ch.root[p], ch.quat[p, 0])
        idx = self._emitted
        self._emitted += 1
        return WalkFrame(ch.root[p], ch.quat[p], ch.world[p], bool(ch.blending[p]), int(ch.clip[p]),
                         int(ch.frame[p]), idx)

    def _take_raw(self, n: int) -> WalkFrames:
        parts: list[tuple] = []
        left = int(n)
        while left > 0:
            ch = self._chunk
            if ch is None or self._pos >= len(ch):
                ch = self._next_chunk()
            p0 = self._pos
            p1 = min(len(ch), p0 + left)
            ch.ensure(p1)
            parts.append((ch.root[p0:p1], ch.quat[p0:p1], ch.world[p0:p1], ch.blending[p0:p1], ch.clip[p0:p1],
                          ch.frame[p0:p1]))
            self._pos = p1
            left -= p1 - p0
            self._emitted += p1 - p0
            if p1 - p0 >= 2:
                self._prev_root = ch.root[p1 - 2]
                self._last_root = ch.root[p1 - 1]
                self._last_heading = _heading(ch.quat[p1 - 1, 0])
            else:
                self._note_root(ch.root[p1 - 1], ch.quat[p1 - 1, 0])
        n_j = self._offsets.shape[0]
        if not parts:
            return WalkFrames(np.zeros((0, 3)), np.zeros((0, n_j, 4)), np.zeros((0, n_j, 3)), np.zeros(0, bool),
                              np.zeros(0, np.int64), np.zeros(0, np.int64))
        cols = list(zip(*parts, strict=True))
        return WalkFrames(*(np.concatenate(c) for c in cols))

    def take_seconds(self, seconds: float) -> WalkFrames:
        return self.take(int(round(seconds * float(self._group.fps))))

    # ---- internals -------------------------------------------------------------------------------------------
    def _note_root(self, root: np.ndarray, root_quat: np.ndarray) -> None:
        self._prev_root = self._last_root
        self._last_root = root
        self._last_heading = _heading(root_quat)

    def _next_chunk(self) -> _Chunk:
        if self._pending is not None:
            self._graph, self._pending = self._pending, None
        g = self._graph
        c, f = self._clip, self._frame
        stop = int(self._ranges[c, 1])
        node = g.node_at(c, f) if not g.is_empty else -1
        if node >= 0:
            e = self._choose_edge(node)
            if g.edge_kind[e] == TRANSITION:
                return self._set(self._blend_chunk(int(g.edge_trans[e])))
        if f >= stop:
            self._restart()
            return self._next_chunk()
        nxt = g.next_node_after(c, f) if not g.is_empty else -1
        end = int(g.node_frame[nxt]) if nxt >= 0 else stop
        end = min(end, f + CHUNK)
        return self._set(self._run_chunk(c, f, end))

    def _set(self, chunk: _Chunk) -> _Chunk:
        self._chunk = chunk
        self._pos = 0
        return chunk

    def _choose_edge(self, node: int) -> int:
        g = self._graph
        ptr, order = g.out_edges()
        edges = order[ptr[node]:ptr[node + 1]]
        seg = int(g.segment_out_edge()[node])
        min_frames = self._min_frames_now()
        if self._controller is not None:
            forced = self._since < min_frames and seg >= 0  # too soon after the last blend: play on
            allowed = np.array([seg], dtype=edges.dtype) if forced else edges
            e = int(self._controller.choose_edge(self._decision(node, min_frames), allowed))
            if e >= 0:
                if e not in allowed:
                    raise ValueError(f"the controller chose edge {e}, which is not allowed at node {node}")
                return e
        view = g.gap_view(min_frames)
        if view.node_ok[node]:  # the random choice stays where the gap cannot trap it
            edges = edges[view.edge_ok[edges]]
            seg = seg if seg >= 0 and view.edge_ok[seg] else -1
        if self._since < min_frames and seg >= 0:  # too soon after the last blend: play on
            return seg
        e = self._draw(edges)
        if g.edge_kind[e] == TRANSITION and int(g.edge_trans[e]) == self._last_trans and self._run >= MAX_REPEAT:
            others = edges[edges != e]
            if others.shape[0]:
                e = self._draw(others)
            else:
                self._forced_repeats += 1
                if self._forced_repeats == 1:
                    import warnings

                    warnings.warn(f"mg: the walk takes the transition at node {node} more than {MAX_REPEAT} times in "
                                  "a row: the graph offers nothing else there", RuntimeWarning, stacklevel=2)
        return e

    def _draw(self, edges: np.ndarray) -> int:
        """The random pick among `edges` (no draw for a single one): uniform or weighted by D."""
        if edges.shape[0] == 1:
            return int(edges[0])
        if self.policy == "uniform":
            return int(edges[self._rng.integers(edges.shape[0])])
        d = self._graph.edge_D()[edges]
        sigma = self._graph.mean_D or 1.0
        w = np.exp(-(d - d.min()) / max(sigma, 1e-12))
        cum = np.cumsum(w)
        return int(edges[min(int(np.searchsorted(cum, self._rng.random() * cum[-1], side="right")),
                             edges.shape[0] - 1)])

    def _random_node(self, g: MotionGraph) -> int:
        """A random start node among those the walker's gap lets it use (`MotionGraph.gap_view`)."""
        return int(g.gap_view(self.min_frames).start_node[self._rng.integers(g.n_nodes)])

    def _min_frames_now(self) -> int:
        """The minimum gap (frames) at this node: the walker's own, or the one its controller asks for
        (`controller.transition_gap_s(min_transition_s)`, mgcore.synthesis.control: lower in path/goal/steer mode)."""
        gap = getattr(self._controller, "transition_gap_s", None)
        if gap is None:
            return self.min_frames
        return int(round(float(gap(self._min_transition_s)) * self._fps))

    def _decision(self, node: int, min_frames: int) -> Decision:
        f = self._frame
        grp = self._group
        c, s = np.cos(self._theta), np.sin(self._theta)
        x, z = grp.root_pos_m[f, 0], grp.root_pos_m[f, 2]
        return Decision(node=node, x_m=float(c * x + s * z + self._tx), z_m=float(-s * x + c * z + self._tz),
                        heading_rad=float(self._theta + _heading(grp.local_quat[f, 0])), theta=self._theta,
                        tx=self._tx, tz=self._tz, since=self._since, min_frames=min_frames, graph=self._graph,
                        index=self._emitted)

    def _run_chunk(self, c: int, f0: int, f1: int) -> _Chunk:
        """Frames f0..f1−1 of clip c, unchanged but for the world transform."""
        g = self._group
        root, quat, world = _apply_transform(self._theta, self._tx, self._tz, g.root_pos_m[f0:f1],
                                             g.local_quat[f0:f1], g.world_pos_m[f0:f1])
        n = f1 - f0
        start = int(self._ranges[c, 0])
        chunk = _Chunk(root, quat, world, np.zeros(n, bool), np.full(n, c, np.int64),
                       np.arange(f0, f1, dtype=np.int64) - start, False, f0, done=n)
        self._frame = f1
        self._since += n
        return chunk

    def _blend_chunk(self, t: int) -> _Chunk:
        """The k blended frames of transition t; composes the world transform and moves to B_{j+1}."""
        g, grp = self._graph, self._group
        k = g.window
        i, j = int(g.trans_a[t]), int(g.trans_b[t])
        ca, cb = int(self._clip_index[i]), int(self._clip_index[j])
        ra, qa, _ = _apply_transform(self._theta, self._tx, self._tz, grp.root_pos_m[i:i + k],
                                     grp.local_quat[i:i + k], None)
        th, x0, z0 = float(g.trans_theta[t]), float(g.trans_x0[t]), float(g.trans_z0[t])
        c, s = np.cos(self._theta), np.sin(self._theta)
        self._tx, self._tz = c * x0 + s * z0 + self._tx, -s * x0 + c * z0 + self._tz
        self._theta = float(np.remainder(self._theta + th + np.pi, 2.0 * np.pi) - np.pi)
        rb, qb, _ = _apply_transform(self._theta, self._tx, self._tz, grp.root_pos_m[j - k + 1:j + 1],
                                     grp.local_quat[j - k + 1:j + 1], None)
        alpha = self._alpha
        on_a = alpha >= 0.5
        sa, sb = int(self._ranges[ca, 0]), int(self._ranges[cb, 0])
        p = np.arange(k, dtype=np.int64)
        n_j = self._offsets.shape[0]
        chunk = _Chunk(np.empty((k, 3)), np.empty((k, n_j, 4)), np.empty((k, n_j, 3)), np.ones(k, bool),
                       np.where(on_a, ca, cb), np.where(on_a, i + p - sa, j - k + 1 + p - sb), True, i, done=0,
                       blend=(ra, qa, rb, qb, alpha, self._parents, self._offsets))
        self.transitions.append(TransitionRecord(
            frame=self._emitted, from_clip=self._names[ca], from_frame=i - sa, to_clip=self._names[cb],
            to_frame=j - sb, D=float(g.trans_D[t]), lin=float(g.trans_lin[t]), ang=float(g.trans_ang[t])))
        self._run = self._run + 1 if t == self._last_trans else 1
        self._last_trans = t
        self._longest_run = max(self._longest_run, self._run)
        self._clip, self._frame = cb, j + 1
        self._since = 0
        return chunk

    def _restart(self) -> None:
        """Jump to a random node of the graph (or loop the current clip if it is empty), re-anchored so that the
        root continues with the last step and heading."""
        g = self._graph
        if g.is_empty:
            c = self._clip
            f = int(self._ranges[c, 0])
        else:
            n = self._random_node(g)
            c, f = int(g.node_clip[n]), int(g.node_frame[n])
        grp = self._group
        if self._last_root is None:
            self._theta = self._tx = self._tz = 0.0
        else:
            step = self._last_root - self._prev_root if self._prev_root is not None else np.zeros(3)
            target = self._last_root + step
            self._theta = self._last_heading - _heading(grp.local_quat[f, 0])
            cth, sth = np.cos(self._theta), np.sin(self._theta)
            x, z = grp.root_pos_m[f, 0], grp.root_pos_m[f, 2]
            self._tx = target[0] - (cth * x + sth * z)
            self._tz = target[2] - (-sth * x + cth * z)
        self._clip, self._frame = c, f


def root_heading(root_quat: np.ndarray) -> np.ndarray:
    """Yaw (rad) of root rotations `[..., 4]`: the angle about +y of the rotated z axis (x axis where z is nearly
    vertical), so that yawing by θ adds θ and the z axis points along (sin h, cos h) on the floor."""
    q = np.asarray(root_quat, dtype=np.float64)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    fx, fz = 2.0 * (x * z + y * w), 1.0 - 2.0 * (x * x + y * y)  # rotated z axis, x and z components
    gx, gz = 1.0 - 2.0 * (y * y + z * z), 2.0 * (x * z - y * w)  # rotated x axis
    flat = fx * fx + fz * fz < 1e-6
    return np.where(flat, np.arctan2(gx, gz) - np.pi / 2.0, np.arctan2(fx, fz))


def _heading(root_quat: np.ndarray) -> float:
    """root_heading of one rotation, in plain floats (the walker calls it per frame)."""
    x, y, z, w = (float(v) for v in root_quat)
    fx, fz = 2.0 * (x * z + y * w), 1.0 - 2.0 * (x * x + y * y)
    if fx * fx + fz * fz < 1e-6:
        fx, fz = 1.0 - 2.0 * (y * y + z * z), 2.0 * (x * z - y * w)
        return float(np.arctan2(fx, fz)) - np.pi / 2.0
    return float(np.arctan2(fx, fz))


def _apply_transform(theta: float, tx: float, tz: float, root_m: np.ndarray, quat: np.ndarray,
                     world_m: np.ndarray | None):
    """Yaw by θ then translate by (tx, 0, tz): roots `[n, 3]`, local quats `[n, J, 4]` (root joint yawed), and
    optionally world joint positions `[n, J, 3]`."""
    c, s = np.cos(theta), np.sin(theta)
    root = root_m.copy()
    root[:, 0] = c * root_m[:, 0] + s * root_m[:, 2] + tx
    root[:, 2] = -s * root_m[:, 0] + c * root_m[:, 2] + tz
    q = quat.copy()
    q[:, 0] = quat_mul(yaw_quat(theta), quat[:, 0])
    world = None
    if world_m is not None:
        world = world_m.copy()
        world[..., 0] = c * world_m[..., 0] + s * world_m[..., 2] + tx
        world[..., 2] = -s * world_m[..., 0] + c * world_m[..., 2] + tz
    return root, q, world
