"""The report's threshold sweep (section 3.2) and a fair comparison of its metrics: grids → graphs → stats and walks.

What is measured, per graph
---------------------------
For every grid point the sweep builds the SCC-pruned graph (mgcore.synthesis.graph.build_graph) and records its
`stats()` — the keys of `mg graph --json`: nodes, edges, transitions, density_report (2|E|/(|V|(|V|−1)), the report's
formula), density_directed (|E|/(|V|(|V|−1))), coverage, mean_D and max_D over all the graph's transitions, the same
before pruning — plus edges_per_node = |E|/|V|, the report's *average aligned distance* (the mean D of the transitions
taken during a fixed-length random walk, for several seeds: mean, spread, min, max), transitions per second, and the
walks' foot skate (METHOD.md §7; mgcore.study.replay_quality measures it exactly without making a pose).

Walks without poses
-------------------
The walk measures only need the sequence of edges a walk plays, not the blended frames, so `simulate_edges` replays
`mgcore.synthesis.walk.Walker(graph, seed, policy, min_transition_s)` on the graph's flat arrays inside a numba loop
over the walk's steps (one step per node visited). It makes the same choices as the Walker with the same seed — the
minimum time between transitions (clip frames played since the last blend) first, on the part of the graph that gap
cannot trap (`MotionGraph.gap_view`) and with at most `MAX_REPEAT` takes of one transition in a row, then the same
`np.random.default_rng(seed)` stream consumed the same way (uniform: Lemire's bounded integers on 32-bit halves of the
PCG64 output, as numpy's `Generator.integers`; weighted: `Generator.random`) — so a sweep row can be checked against `mg
walk --seed N` (tests/study/test_sweep.py compares them transition for transition). `walk_parts` splits what each walk
took by seed and source clip, for the bootstrap (mgcore.study.stats).

Grids
-----
The report's grids are the default (`REPORT_GRID`): point cloud alone over pc = 0.003…0.030 m² (10 graphs),
momentum alone over lin = 10…100 kg·m/s × ang = 1.5…15 kg·m²/s (100 graphs), hybrid over all three (1,000 graphs).
`parse_values` reads "start:stop:step" (inclusive) or "a,b,c"; `load_grid_file` reads TOML or JSON. The fair
comparison (METHOD.md §10; `FineGrids`) adds, per metric, thresholds at quantiles of its own candidate values —
point cloud, momentum, hybrid and force (pc with the ground-reaction-force and torque distances) — and the random
control: per fine hybrid graph, one keeping the same number of point-cloud candidates (D ≤ the same pc) at random,
seeded. `candidates="threshold"` replaces Kovar's local minima by every pair below the thresholds (the graph model
that may explain the report's Figure 8).

Results are a struct of arrays (`dict[str, np.ndarray]`, one row per graph, columns `COLUMNS`); `write_csv` /
`read_csv` round-trip it. Statistics, verdicts, charts and the write-up live in mgcore.study.stats,
mgcore.study.verdicts, mgcore.study.charts and mgcore.study.writeup (mgcore.study.report keeps the entry point).
"""

from __future__ import annotations

import csv
import json
import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path

import numba as nb
import numpy as np

from mgcore.base.atomic import atomic_write
from mgcore.database import aot
from mgcore.synthesis.graph import MODES, TRANSITION, build_graph
from mgcore.synthesis.walk import MAX_REPEAT

POLICIES = ("uniform", "weighted")


class GridError(ValueError):
    """A bad grid specification (flag or file); the message names the flag or file."""


# ----------------------------------------------------------------------------------------------------------------
# Grids


def value_range(start: float, stop: float, step: float) -> tuple[float, ...]:
    """start, start+step, …, stop (inclusive, within 1e-9 of a step), each rounded to 12 significant digits so
    that 0.003·3 is 0.009, not 0.009000000000000001."""
    start, stop, step = float(start), float(stop), float(step)
    if not (math.isfinite(start) and math.isfinite(stop) and math.isfinite(step)):
        raise GridError(f"range {start}:{stop}:{step} must be finite")
    if step <= 0:
        raise GridError(f"range {start}:{stop}:{step}: step must be > 0")
    if stop < start:
        raise GridError(f"range {start}:{stop}:{step}: stop must be >= start")
    n = int(math.floor((stop - start) / step + 1e-9)) + 1
    if n > 100_000:
        raise GridError(f"range {start}:{stop}:{step} has {n} values (at most 100000)")
    return tuple(float(f"{start + step * i:.12g}") for i in range(n))


def parse_values(spec: str, name: str = "value") -> tuple[float, ...]:
    """"start:stop:step" (inclusive) or a comma list "a,b,c" (or one number) → sorted unique thresholds ≥ 0."""
    text = str(spec).strip()
    try:
        if ":" in text:
            parts = text.split(":")
            if len(parts) != 3:
                raise GridError(f"{name}: expected start:stop:step, got {spec!r}")
            values = value_range(*(float(p) for p in parts))
        else:
            values = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError as exc:
        if isinstance(exc, GridError):
            raise GridError(f"{name}: {exc}") from None
        raise GridError(f"{name}: not a number list or start:stop:step: {spec!r}") from None
    return _check_values(values, name)


def _check_values(values, name: str) -> tuple[float, ...]:
    values = tuple(float(v) for v in values)
    if not values:
        raise GridError(f"{name}: no values")
    bad = [v for v in values if not (math.isfinite(v) and v >= 0)]
    if bad:
        raise GridError(f"{name}: thresholds must be finite numbers >= 0, got {bad[0]}")
    return tuple(sorted(set(values)))


@dataclass(frozen=True)
class Grid:
    """Threshold values per axis (pc m², lin kg·m/s, ang kg·m²/s) and the modes to sweep. pointcloud sweeps pc,
    momentum sweeps lin × ang, hybrid sweeps pc × lin × ang."""

    modes: tuple[str, ...]
    pc: tuple[float, ...]
    lin: tuple[float, ...]
    ang: tuple[float, ...]

    def __post_init__(self):
        bad = [m for m in self.modes if m not in MODES]
        if bad or not self.modes:
            raise GridError(f"modes must be a non-empty subset of {', '.join(MODES)}; got {', '.join(self.modes)}")
        for name in ("pc", "lin", "ang"):
            object.__setattr__(self, name, _check_values(getattr(self, name), name))
        object.__setattr__(self, "modes", tuple(m for m in MODES if m in self.modes))  # canonical order

    def count(self, mode: str) -> int:
        return {"pointcloud": len(self.pc), "momentum": len(self.lin) * len(self.ang),
                "hybrid": len(self.pc) * len(self.lin) * len(self.ang)}[mode]

    def __len__(self) -> int:
        return sum(self.count(m) for m in self.modes)

    def points(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """`(mode [G] str, pc [G], lin [G], ang [G])` for the G graphs; a threshold the mode ignores is NaN.
        Order: modes in MODES order, then pc, lin, ang (ang fastest)."""
        modes, cols = [], []
        nan = (math.nan,)
        for mode in self.modes:
            pcs = self.pc if mode != "momentum" else nan
            lins = self.lin if mode != "pointcloud" else nan
            angs = self.ang if mode != "pointcloud" else nan
            g = np.stack(np.meshgrid(pcs, lins, angs, indexing="ij"), axis=-1).reshape(-1, 3)
            modes.append(np.full(g.shape[0], mode, dtype=object))
            cols.append(g)
        pts = np.concatenate(cols) if cols else np.zeros((0, 3))
        return np.concatenate(modes).astype(str), pts[:, 0].copy(), pts[:, 1].copy(), pts[:, 2].copy()


REPORT_GRID = Grid(modes=MODES, pc=value_range(0.003, 0.030, 0.003), lin=value_range(10, 100, 10),
                   ang=value_range(1.5, 15, 1.5))


def load_grid_file(path: str | os.PathLike) -> dict:
    """Read a grid file: TOML (.toml) or JSON (.json) with optional keys `modes` (list or "a,b"), `pc`, `lin`, `ang`
    (each a list of numbers, a "start:stop:step" / "a,b" string, or a table {start, stop, step}). Returns the keys
    found, parsed (GridError naming the file on any problem)."""
    from mgcore.base.validate import ValidationError, read_text_file

    path = Path(path)
    try:
        raw = read_text_file(path, "grid file").encode("utf-8")
    except ValidationError as exc:
        raise GridError(str(exc)) from None
    if path.suffix.lower() == ".toml":
        try:
            import tomllib
        except ImportError:  # Python 3.10
            raise GridError(f"{path}: TOML grid files need Python 3.11+ (tomllib); use a .json grid file") from None
        try:
            data = tomllib.loads(raw.decode("utf-8"))
        except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
            raise GridError(f"{path}: not valid TOML: {exc}") from None
    elif path.suffix.lower() == ".json":
        try:
            data = json.loads(raw.decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise GridError(f"{path}: not valid JSON: {exc}") from None
    else:
        raise GridError(f"{path}: grid files must end in .toml or .json")
    if not isinstance(data, dict):
        raise GridError(f"{path}: expected a table of modes/pc/lin/ang")
    unknown = sorted(set(data) - {"modes", "pc", "lin", "ang"})
    if unknown:
        raise GridError(f"{path}: unknown key {unknown[0]!r} (expected modes, pc, lin, ang)")
    out: dict = {}
    try:
        if "modes" in data:
            m = data["modes"]
            out["modes"] = parse_modes(m if isinstance(m, str) else ",".join(str(x) for x in m))
        for name in ("pc", "lin", "ang"):
            if name in data:
                out[name] = _grid_axis(data[name], name)
    except GridError as exc:
        raise GridError(f"{path}: {exc}") from None
    return out


def _grid_axis(value, name: str) -> tuple[float, ...]:
    if isinstance(value, str):
        return parse_values(value, name)
    if isinstance(value, dict):
        if set(value) != {"start", "stop", "step"}:
            raise GridError(f"{name}: a range table needs exactly start, stop, step")
        try:
            return _check_values(value_range(value["start"], value["stop"], value["step"]), name)
        except (TypeError, ValueError) as exc:
            raise GridError(f"{name}: {exc}") from None
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return _check_values([value], name)
    if isinstance(value, list) and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        return _check_values(value, name)
    raise GridError(f"{name}: expected numbers, a \"start:stop:step\" string or a {{start, stop, step}} table")


def parse_modes(spec: str) -> tuple[str, ...]:
    modes = tuple(m.strip() for m in str(spec).split(",") if m.strip())
    bad = [m for m in modes if m not in MODES]
    if bad or not modes:
        raise GridError(f"modes: expected a comma list of {', '.join(MODES)}; got {spec!r}")
    return modes


def make_grid(base: Grid = REPORT_GRID, **overrides) -> Grid:
    """`base` with the given axes (modes, pc, lin, ang) replaced; None leaves an axis as it is."""
    kw = {k: getattr(base, k) for k in ("modes", "pc", "lin", "ang")}
    kw.update({k: v for k, v in overrides.items() if v is not None})
    return Grid(**kw)


# ----------------------------------------------------------------------------------------------------------------
# Path-only walks


@nb.njit(cache=True, error_model="numpy")
def _next_u32(raw, st):  # pragma: no cover - numba
    """PCG64's next_uint32 over the pre-drawn 64-bit outputs `raw`: low half first, the high half buffered.
    st = [next raw index, has buffered half, buffered half, overflow flag] (uint64)."""
    if st[1] != 0:
        st[1] = np.uint64(0)
        return st[2]
    if st[0] >= raw.shape[0]:
        st[3] = np.uint64(1)
        return np.uint64(0)
    v = raw[st[0]]
    st[0] += np.uint64(1)
    st[1] = np.uint64(1)
    st[2] = v >> np.uint64(32)
    return v & np.uint64(0xFFFFFFFF)


@nb.njit(cache=True, error_model="numpy")
def _bounded(raw, st, n):  # pragma: no cover - numba
    """numpy Generator.integers(n) for 2 ≤ n ≤ 2³²: Lemire's multiply-shift with rejection on 32-bit draws."""
    n64 = np.uint64(n)
    m = _next_u32(raw, st) * n64
    left = m & np.uint64(0xFFFFFFFF)
    if left < n64:
        threshold = (np.uint64(0x100000000) - n64) % n64
        while left < threshold and st[3] == 0:
            m = _next_u32(raw, st) * n64
            left = m & np.uint64(0xFFFFFFFF)
    return np.int64(m >> np.uint64(32))


@nb.njit(cache=True, error_model="numpy")
def _unit_double(raw, st):  # pragma: no cover - numba
    """numpy Generator.random(): (next_uint64 >> 11) · 2⁻⁵³; does not touch the 32-bit buffer."""
    if st[0] >= raw.shape[0]:
        st[3] = np.uint64(1)
        return 0.0
    v = raw[st[0]]
    st[0] += np.uint64(1)
    return np.float64(v >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@nb.njit(cache=True, error_model="numpy")
def _pick(raw, st, order, lo, deg, skip, weighted, sigma, edge_d):  # pragma: no cover - numba
    """Walker._draw over the edges order[lo:lo+deg] but the one at position `skip` (−1: none): the position picked
    (no draw for a single candidate)."""
    m = deg - (1 if skip >= 0 else 0)
    if m == 1:
        for q in range(deg):
            if q != skip:
                return q
    if not weighted:
        r = _bounded(raw, st, m)
        for q in range(deg):
            if q == skip:
                continue
            if r == 0:
                return q
            r -= 1
        return deg - 1
    # w ∝ exp(−(D − min D)/σ), chosen by inverse CDF as in Walker._draw
    dmin = np.inf
    for q in range(deg):
        if q != skip:
            dmin = min(dmin, edge_d[order[lo + q]])
    sig = max(sigma, 1e-12)
    total = 0.0
    for q in range(deg):
        if q != skip:
            total += math.exp(-(edge_d[order[lo + q]] - dmin) / sig)
    target = _unit_double(raw, st) * total
    cum = 0.0
    pick = 0
    for q in range(deg):
        if q == skip:
            continue
        cum += math.exp(-(edge_d[order[lo + q]] - dmin) / sig)
        if cum <= target:
            pick += 1
    pick = min(pick, m - 1)
    for q in range(deg):
        if q == skip:
            continue
        if pick == 0:
            return q
        pick -= 1
    return deg - 1


@nb.njit(cache=True, error_model="numpy")
def _walk_kernel(raw, n_nodes, start_node, ptr, order, edge_kind, edge_dst, edge_trans, edge_frames, edge_d, seg_out,
                 min_frames, weighted, sigma, max_repeat, n_frames, out, repeats):  # pragma: no cover - numba
    """Replays Walker's choices for `n_frames` frames; writes the edges taken, in order, into `out` (the last one
    may be played only in part) and [longest run of one transition, forced repeats] into `repeats`. Returns the
    count, or −1 if `raw` ran out (the caller retries with more), −2 on a dead end. `since` counts the segment frames
    played since the last transition, as Walker does: below `min_frames` a node with a segment out-edge plays on
    without a draw. `ptr`/`order`/`seg_out` are the walker's usable out-edges (`WalkTables.for_gap`); a fourth pick
    in a row of the same transition draws again among the node's other edges (`max_repeat`)."""
    st = np.zeros(4, np.uint64)
    node = start_node[_bounded(raw, st, n_nodes) if n_nodes > 1 else 0]
    t = 0
    steps = 0
    since = 0
    last_t = -1
    run = 0
    longest = 0
    forced = 0
    while t < n_frames:
        lo = ptr[node]
        deg = ptr[node + 1] - lo
        if deg == 0:
            return -2
        if since < min_frames and seg_out[node] >= 0:
            e = seg_out[node]
        else:
            q = _pick(raw, st, order, lo, deg, -1, weighted, sigma, edge_d)
            e = order[lo + q]
            if edge_kind[e] == 1 and edge_trans[e] == last_t and run >= max_repeat:
                if deg > 1:
                    e = order[lo + _pick(raw, st, order, lo, deg, q, weighted, sigma, edge_d)]
                else:
                    forced += 1
        if st[3] != 0:
            return -1
        out[steps] = e
        steps += 1
        if edge_kind[e] == 1:
            run = run + 1 if edge_trans[e] == last_t else 1
            last_t = edge_trans[e]
            longest = max(longest, run)
            since = 0
        else:
            since += edge_frames[e]
        t += edge_frames[e]
        node = edge_dst[e]
    repeats[0] = longest
    repeats[1] = forced
    return steps


# Compiled at install (mgcore.database.aot), as the planner's and the distance kernels: no numba compile on a fresh
# install's first sweep. A change to _walk_kernel's parameters needs this signature changed alike.
WALK_KERNEL = aot.Kernel("walk_kernel", _walk_kernel, (
    "raw: u8[1]; n_nodes: i8; start_node ptr order edge_kind edge_dst edge_trans edge_frames: i8[1]; edge_d: f8[1]; "
    "seg_out: i8[1]; min_frames: i8; weighted: ?; sigma: f8; max_repeat n_frames: i8; out repeats: i8[1] -> i8"))


@dataclass
class WalkTables:
    """The arrays a path-only walk reads, derived once per graph: CSR out-edges, edge kinds, targets, lengths in
    frames (segment: frames played; transition: the window k), edge D (0 for segments), each node's segment out-edge
    (−1: none) and σ of the weighted policy; plus, for the walk's measures, each edge's first frame (global) and the
    clip it plays (a transition: its departure clip)."""

    n_nodes: int
    ptr: np.ndarray
    order: np.ndarray
    edge_kind: np.ndarray
    edge_dst: np.ndarray
    edge_trans: np.ndarray
    edge_frames: np.ndarray
    edge_d: np.ndarray
    seg_out: np.ndarray
    sigma: float
    trans_D: np.ndarray
    edge_start: np.ndarray
    edge_clip: np.ndarray
    graph: object = field(default=None, repr=False)
    _gaps: dict = field(default_factory=dict, repr=False)

    def for_gap(self, min_frames: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(start_node [V], ptr [V+1], order, seg_out [V]) of the out-edges a Walker with this gap draws from:
        at a node of `MotionGraph.gap_view(min_frames)` its usable edges, elsewhere all (memoised per gap)."""
        if min_frames not in self._gaps:
            view = self.graph.gap_view(min_frames)
            src = np.repeat(np.arange(self.n_nodes), np.diff(self.ptr))
            keep = ~view.node_ok[src] | view.edge_ok[self.order]
            ptr = np.zeros(self.n_nodes + 1, np.int64)
            np.cumsum(np.bincount(src[keep], minlength=self.n_nodes), out=ptr[1:])
            seg = np.where(view.node_ok & (self.seg_out >= 0) & ~view.edge_ok[np.maximum(self.seg_out, 0)], -1,
                           self.seg_out)
            self._gaps[min_frames] = (view.start_node, ptr, np.ascontiguousarray(self.order[keep]), seg)
        return self._gaps[min_frames]

    @classmethod
    def from_graph(cls, graph) -> WalkTables:
        ptr, order = graph.out_edges()
        kind = np.asarray(graph.edge_kind, dtype=np.int64)
        dst = np.asarray(graph.edge_dst, dtype=np.int64)
        src = np.asarray(graph.edge_src, dtype=np.int64)
        frames = np.where(kind == TRANSITION, int(graph.window), graph.node_frame[dst] - graph.node_frame[src])
        mean_d = graph.stats()["mean_D"]
        trans = np.asarray(graph.edge_trans, np.int64)
        start = np.where(kind == TRANSITION, np.asarray(graph.trans_a)[np.maximum(trans, 0)] if graph.n_transitions
                         else 0, graph.node_frame[src])
        return cls(n_nodes=graph.n_nodes, ptr=np.asarray(ptr, np.int64), order=np.asarray(order, np.int64),
                   edge_kind=kind, edge_dst=dst, edge_trans=trans, edge_frames=frames.astype(np.int64),
                   edge_d=np.asarray(graph.edge_D(), np.float64),
                   seg_out=np.asarray(graph.segment_out_edge(), np.int64), sigma=float(mean_d) if mean_d else 1.0,
                   trans_D=np.asarray(graph.trans_D, np.float64), edge_start=start.astype(np.int64),
                   edge_clip=np.asarray(graph.node_clip, np.int64)[src], graph=graph)


def min_frames_of(min_transition_s: float, fps: float) -> int:
    """The Walker's minimum number of clip frames between transitions."""
    if not (math.isfinite(min_transition_s) and min_transition_s >= 0):
        raise ValueError(f"min_transition_s must be a finite number >= 0, got {min_transition_s}")
    return int(round(float(min_transition_s) * float(fps)))


def simulate_edges(graph, seed: int | None, n_frames: int, policy: str = "uniform",
                   tables: WalkTables | None = None, min_transition_s: float = 1.0) -> np.ndarray:
    """The edges (indices into `graph.edge_*`, in order) that `Walker(graph, seed, policy, min_transition_s)
    .take(n_frames)` plays, computed without synthesizing a single pose; the last one may be played only in part.
    An empty graph plays none."""
    if policy not in POLICIES:
        raise ValueError(f"policy must be one of {POLICIES}, got {policy!r}")
    n_frames = int(n_frames)
    min_frames = min_frames_of(min_transition_s, graph.group.fps)
    if graph.is_empty or n_frames <= 0:
        return np.zeros(0, np.int64)
    if graph.n_nodes >= 2**32:
        raise ValueError("graphs of 2^32 nodes or more are not supported")
    tab = tables if tables is not None else WalkTables.from_graph(graph)
    out = np.empty(n_frames + 1, np.int64)  # every step plays at least one frame
    repeats = np.zeros(2, np.int64)
    start_node, ptr, order, seg_out = tab.for_gap(min_frames)
    n_raw = n_frames + 16 if policy == "weighted" else n_frames // 2 + 16
    while True:
        raw = np.random.default_rng(seed).bit_generator.random_raw(n_raw)
        steps = WALK_KERNEL(raw, tab.n_nodes, start_node, ptr, order, tab.edge_kind, tab.edge_dst, tab.edge_trans,
                             tab.edge_frames, tab.edge_d, seg_out, min_frames, policy == "weighted", tab.sigma,
                             MAX_REPEAT, n_frames, out, repeats)
        if steps >= 0:
            return out[:steps].copy()
        if steps == -2:
            raise ValueError("the walk reached a node without out-edges: the graph is not SCC-pruned")
        n_raw *= 4  # rejections in the bounded draws (probability ~deg/2³² each) used up the stream


def simulate_transitions(graph, seed: int | None, n_frames: int, policy: str = "uniform",
                         tables: WalkTables | None = None, min_transition_s: float = 1.0) -> np.ndarray:
    """The transitions (indices into `graph.trans_*`, in order) that the Walker takes in `n_frames` frames, computed
    without synthesizing a single pose. An empty graph takes none."""
    if graph.is_empty:
        return np.zeros(0, np.int64)
    tab = tables if tables is not None else WalkTables.from_graph(graph)
    edges = simulate_edges(graph, seed, n_frames, policy, tab, min_transition_s)
    return tab.edge_trans[edges[tab.edge_kind[edges] == TRANSITION]]


@dataclass
class WalkParts:
    """What S seeded walks on one graph took, split by source clip (C clips) for the bootstrap over clips and seeds:
    `d_sum [S, C]` (Σ D of the transitions departing from the clip, m²), `n_trans [S, C]`, and, when foot skate was
    measured, `skate_sum [S, C]` (Σ over the clip's frames played of the mean foot skate of both feet, m/s) and
    `frames [S, C]` (frames played; a blend counts to its departure clip)."""

    d_sum: np.ndarray
    n_trans: np.ndarray
    skate_sum: np.ndarray | None = None
    frames: np.ndarray | None = None
    blend: np.ndarray | None = None  # [S, 2]: Σ foot skate and frames of the blended frames

    @property
    def walk_mean_D(self) -> np.ndarray:
        """[S] each walk's average aligned distance (NaN without a transition)."""
        n = self.n_trans.sum(axis=1)
        return np.divide(self.d_sum.sum(axis=1), n, out=np.full(n.shape, np.nan), where=n > 0)

    @property
    def foot_skate(self) -> np.ndarray | None:
        """[S] each walk's foot skate (m/s), or None."""
        if self.skate_sum is None:
            return None
        return self.skate_sum.sum(axis=1) / np.maximum(self.frames.sum(axis=1), 1)


def walk_parts(graph, seeds: Sequence[int], n_frames: int, policy: str = "uniform", *,
               min_transition_s: float = 1.0, skate=None) -> WalkParts:
    """Walk the graph once per seed (path only) and split what the walks took by source clip. `skate`: a
    mgcore.study.replay_quality.SkateTables of this group and candidate table (None: foot skate is not measured)."""
    n_clips = int(np.asarray(graph.group.clip_ranges).shape[0])
    d_sum = np.zeros((len(seeds), n_clips))
    n_trans = np.zeros((len(seeds), n_clips))
    sk = fr = bl = None
    if skate is not None:
        sk, fr, bl = np.zeros((len(seeds), n_clips)), np.zeros((len(seeds), n_clips)), np.zeros((len(seeds), 2))
    if graph.is_empty:
        return WalkParts(d_sum, n_trans, sk, fr, bl)
    tab = WalkTables.from_graph(graph)
    gskate = skate.for_graph(graph, tab) if skate is not None else None
    for s, seed in enumerate(seeds):  # a handful of seeds
        edges = simulate_edges(graph, seed, n_frames, policy, tab, min_transition_s)
        is_t = tab.edge_kind[edges] == TRANSITION
        clip = tab.edge_clip[edges]
        d_sum[s] = np.bincount(clip[is_t], weights=tab.trans_D[tab.edge_trans[edges[is_t]]], minlength=n_clips)
        n_trans[s] = np.bincount(clip[is_t], minlength=n_clips)
        if gskate is not None:
            sk[s], fr[s], bl[s] = gskate.walk_sums(edges, n_frames, n_clips)
    return WalkParts(d_sum, n_trans, sk, fr, bl)


def walk_distances(graph, seeds: Sequence[int], n_frames: int, policy: str = "uniform",
                   min_transition_s: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Per seed: the walk's average aligned distance (mean D of the transitions taken, m²; NaN if it took none)
    and its number of transitions. Both `[S]`."""
    parts = walk_parts(graph, seeds, n_frames, policy, min_transition_s=min_transition_s)
    return parts.walk_mean_D, parts.n_trans.sum(axis=1).astype(np.int64)


# ----------------------------------------------------------------------------------------------------------------
# The sweep

# One row per graph. Thresholds a mode ignores are NaN (empty in the CSV); D statistics of graphs without any
# transition are NaN. graph_s and walk_s are timings (the only columns that differ between identical runs).
# `grid`: "report" (the report's grids, which the claims are judged on), "fine" (the fair comparison's grids) or
# "control" (the random filter: a graph per fine hybrid graph, same pc, the same number of candidates kept at random;
# its lin/ang are those of the hybrid graph it matches).
SWEEP_MODES = ("pointcloud", "momentum", "hybrid", "force", "random")
GRID_LABELS = ("report", "fine", "control")
STATS_COLUMNS = ("nodes", "edges", "transitions", "density_report", "density_directed", "edges_per_node", "coverage",
                 "mean_D", "max_D")
BEFORE_COLUMNS = ("before_nodes", "before_edges", "before_transitions", "before_density_report",
                  "before_density_directed", "before_mean_D")
WALK_COLUMNS = ("walk_mean_D", "walk_std_D", "walk_min_D", "walk_max_D", "walk_transitions", "walks_without_transition",
                "transitions_per_s")
QUALITY_COLUMNS = ("foot_skate_m_s", "foot_skate_std_m_s", "foot_skate_blend_m_s")
TIMING_COLUMNS = ("graph_s", "walk_s")
COLUMNS = ("grid", "mode", "pc", "lin", "ang", "grf", "torque", *STATS_COLUMNS, *BEFORE_COLUMNS, *WALK_COLUMNS,
           *QUALITY_COLUMNS, *TIMING_COLUMNS)
TEXT_COLUMNS = frozenset({"grid", "mode"})
INT_COLUMNS = frozenset({"nodes", "edges", "transitions", "before_nodes", "before_edges", "before_transitions",
                         "walks_without_transition"})
CANDIDATE_RULES = ("minima", "threshold")
SKATE_MAX_CANDIDATES = 200_000  # blends made once per candidate for the foot skate ([M, k, J] forward kinematics)
THRESHOLD_MAX_FRAMES = 6000  # the threshold rule reads every pair (32 B each in float32 fields)


@dataclass
class SweepResult:
    """The sweep's table (struct of arrays keyed by COLUMNS, one row per graph), what was swept (`info`: data set,
    group, frames, window, grid, walk settings), where the time went (`timings`, seconds) and, for the bootstrap,
    each graph's walks split by seed and source clip (`parts`: arrays `[G, S, C]` d_sum, n_trans, skate_sum, frames;
    NaN-free, zeros for graphs without walks)."""

    table: dict[str, np.ndarray]
    info: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)
    parts: dict[str, np.ndarray] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.table["mode"].shape[0])


def empty_table(n: int) -> dict[str, np.ndarray]:
    t: dict[str, np.ndarray] = {"grid": np.full(n, "report", dtype="<U10"), "mode": np.full(n, "", dtype="<U10")}
    for c in COLUMNS:
        if c in TEXT_COLUMNS:
            continue
        t[c] = np.zeros(n, np.int64) if c in INT_COLUMNS else np.full(n, np.nan)
    return t


def _nan(v) -> float:
    return math.nan if v is None else float(v)


@dataclass(frozen=True)
class FineGrids:
    """The fair comparison's grids (METHOD.md §10): thresholds at quantiles of each metric's own candidate values, so
    that every metric's front is traced over its whole range whatever its units or pairing. `pc` quantiles for point
    cloud alone; `joint` quantiles per axis for the combined modes (hybrid: pc × lin × ang over the point-cloud
    candidates; force: pc × grf × torque; momentum: lin × ang over the momentum candidates, `momentum` per axis)."""

    pc: int = 40
    joint_pc: int = 20
    joint: int = 8
    momentum: int = 20

    def axes(self, db) -> dict[str, dict[str, tuple[float, ...]]]:
        pcc, mom = db.candidates["pointcloud"], db.candidates["momentum"]
        out = {"pointcloud": {"pc": _quantiles(pcc.D, self.pc)},
               "momentum": {"lin": _quantiles(mom.lin, self.momentum), "ang": _quantiles(mom.ang, self.momentum)},
               "hybrid": {"pc": _quantiles(pcc.D, self.joint_pc), "lin": _quantiles(pcc.lin, self.joint),
                          "ang": _quantiles(pcc.ang, self.joint)}}
        force, torque = getattr(pcc, "force", None), getattr(pcc, "torque", None)
        if force is not None and torque is not None:
            out["force"] = {"pc": out["hybrid"]["pc"], "grf": _quantiles(force, self.joint),
                            "torque": _quantiles(torque, self.joint)}
        return out


def _quantiles(values, n: int) -> tuple[float, ...]:
    """n thresholds at the (i/n)-quantiles, i = 1..n, of the finite values (rounded to 6 significant digits)."""
    v = np.asarray(values, np.float64)
    v = v[np.isfinite(v)]
    if v.size == 0 or n <= 0:
        return ()
    q = np.quantile(v, np.arange(1, n + 1) / n)
    return tuple(sorted({float(f"{x:.6g}") for x in q}))


@dataclass(frozen=True)
class GraphSpec:
    grid: str
    mode: str
    pc: float = math.nan
    lin: float = math.nan
    ang: float = math.nan
    grf: float = math.nan
    torque: float = math.nan
    keep: int = -1  # random control: candidates kept


def sweep_specs(grid: Grid, db=None, fine: FineGrids | None = None, control: bool = True) -> list[GraphSpec]:
    """The graphs of a sweep: `grid` (the report's), then the fine grids and the random control (if `fine`)."""
    modes, pc, lin, ang = grid.points()
    specs = [GraphSpec("report", str(m), float(a), float(b), float(c)) for m, a, b, c in zip(modes, pc, lin, ang)]
    if fine is None or db is None:
        return specs
    ax = fine.axes(db)
    specs += [GraphSpec("fine", "pointcloud", pc=v) for v in ax["pointcloud"]["pc"]]
    specs += [GraphSpec("fine", "momentum", lin=a, ang=b) for a in ax["momentum"]["lin"] for b in ax["momentum"]["ang"]]
    h = ax["hybrid"]
    specs += [GraphSpec("fine", "hybrid", pc=p, lin=a, ang=b) for p in h["pc"] for a in h["lin"] for b in h["ang"]]
    if "force" in ax:
        f = ax["force"]
        specs += [GraphSpec("fine", "force", pc=p, grf=a, torque=b) for p in f["pc"] for a in f["grf"]
                  for b in f["torque"]]
    if control:  # the random filter of equal strength: one per fine hybrid graph
        pcc = db.candidates["pointcloud"]
        D, L, A = np.asarray(pcc.D), np.asarray(pcc.lin), np.asarray(pcc.ang)
        for p in h["pc"]:
            under = D <= p
            for a in h["lin"]:
                keep_a = under & (L <= a)
                for b in h["ang"]:
                    specs.append(GraphSpec("control", "random", pc=p, lin=a, ang=b,
                                           keep=int(np.count_nonzero(keep_a & (A <= b)))))
    return specs


def _subset_db(db, table, sel: np.ndarray):
    """A database view whose point-cloud candidates are `table[sel]` (for graphs mgcore.synthesis.graph has no mode for:
    the random control and the force filter); mgcore.synthesis.graph.build_graph reads only `window` and
    `candidates`."""
    from types import SimpleNamespace

    sub = type(table)(**{f.name: np.asarray(getattr(table, f.name))[sel] for f in fields(table)})
    return SimpleNamespace(window=db.window, candidates={"pointcloud": sub, "momentum": db.candidates["momentum"]})


def build_spec_graph(db, group, spec: GraphSpec, control_seed: int = 0):
    """The SCC-pruned graph of one sweep row."""
    if spec.mode in ("pointcloud", "momentum", "hybrid"):
        return build_graph(db, group, spec.mode, _zero(spec.pc), _zero(spec.lin), _zero(spec.ang))
    pcc = db.candidates["pointcloud"]
    D = np.asarray(pcc.D)
    if spec.mode == "force":
        sel = np.flatnonzero((D <= spec.pc) & (np.asarray(pcc.force) <= spec.grf) & (np.asarray(pcc.torque)
                                                                                      <= spec.torque))
    elif spec.mode == "random":
        under = np.flatnonzero(D <= spec.pc)
        key = (int(control_seed), int(round(spec.pc * 1e9)), int(round(spec.lin * 1e6)), int(round(spec.ang * 1e6)))
        rng = np.random.default_rng(key)  # seeded per row: the same control whatever else the sweep holds
        sel = np.sort(rng.choice(under, size=min(spec.keep, under.size), replace=False))
    else:
        raise ValueError(f"unknown sweep mode {spec.mode!r}")
    return build_graph(_subset_db(db, pcc, sel), group, "pointcloud", float(spec.pc), 0.0, 0.0)


def run_sweep(db, group, grid: Grid = REPORT_GRID, *, seconds: float = 60.0, seeds: Sequence[int] = (0, 1, 2, 3, 4),
              policy: str = "uniform", progress: Callable[[int, int], None] | None = None,
              min_transition_s: float = 1.0, fine: FineGrids | None = None, control: bool = True,
              skate: bool = True, control_seed: int = 0, candidates: str = "minima") -> SweepResult:
    """Build every graph of `grid` (and of the fair comparison's `fine` grids and random control) from `db` (a
    GroupDatabase of `group`) and measure it; see the module docstring. Walks are `round(seconds · fps)` frames long,
    one per seed, as `mgcore.synthesis.walk.Walker(graph, seed, policy, min_transition_s)` plays them. `skate`: measure
    the walks' foot skate (mgcore.study.replay_quality). `candidates`: "minima" (Kovar's local minima, the database's)
    or "threshold" (every pair below the grid's largest thresholds). `progress(done, total)` after each graph."""
    if policy not in POLICIES:
        raise ValueError(f"policy must be one of {POLICIES}, got {policy!r}")
    if candidates not in CANDIDATE_RULES:
        raise ValueError(f"candidates must be one of {CANDIDATE_RULES}, got {candidates!r}")
    if not seeds:
        raise ValueError("at least one walk seed is needed")
    seeds = [int(s) for s in seeds]
    min_frames_of(min_transition_s, group.fps)
    n_walk = int(round(float(seconds) * float(group.fps)))
    if n_walk <= 0:
        raise ValueError(f"seconds must give at least one frame at {group.fps:g} fps, got {seconds}")
    t_prep = time.perf_counter()
    if candidates == "threshold":
        db = threshold_database(db, grid, fine)
    specs = sweep_specs(grid, db, fine, control)
    n = len(specs)
    n_clips = int(np.asarray(group.clip_ranges).shape[0])
    t = empty_table(n)
    for c in ("grid", "mode", "pc", "lin", "ang", "grf", "torque"):
        t[c][:] = [getattr(s, c) for s in specs]
    parts = {k: np.zeros((n, len(seeds), n_clips)) for k in ("d_sum", "n_trans", "skate_sum", "frames")}
    blend = np.zeros((n, len(seeds), 2))  # Σ skate and frames of the blended frames
    tables = {}
    if skate:
        from mgcore.study.replay_quality import SkateTables

        # A kind's blends are all made once: with the threshold rule's hundreds of thousands of candidates that is
        # too much, and those graphs get no foot skate (NaN).
        tables = {kind: SkateTables(group, db.window, db.candidates[kind]) for kind in ("pointcloud", "momentum")
                  if 0 < len(db.candidates[kind]) <= SKATE_MAX_CANDIDATES}
    t_prep = time.perf_counter() - t_prep
    t_graph = t_walk = 0.0
    for r, spec in enumerate(specs):  # one iteration per graph: each is a handful of array operations
        t0 = time.perf_counter()
        g = build_spec_graph(db, group, spec, control_seed)
        s = g.stats()
        t1 = time.perf_counter()
        sk = tables.get("momentum" if spec.mode == "momentum" else "pointcloud")
        wp = walk_parts(g, seeds, n_walk, policy, min_transition_s=min_transition_s, skate=sk)
        t2 = time.perf_counter()
        parts["d_sum"][r], parts["n_trans"][r] = wp.d_sum, wp.n_trans
        if wp.skate_sum is not None:
            parts["skate_sum"][r], parts["frames"][r] = wp.skate_sum, wp.frames
            blend[r] = wp.blend
        _fill_row(t, r, s, wp, float(seconds))
        t["graph_s"][r] = t1 - t0
        t["walk_s"][r] = t2 - t1
        t_graph += t1 - t0
        t_walk += t2 - t1
        if progress is not None:
            progress(r + 1, n)
    if skate:
        with np.errstate(invalid="ignore", divide="ignore"):
            bl = blend.sum(axis=1)
            t["foot_skate_blend_m_s"][:] = np.where(bl[:, 1] > 0, bl[:, 0] / np.maximum(bl[:, 1], 1), np.nan)
    else:
        parts.pop("skate_sum")
        parts.pop("frames")
    info = {
        "group": int(group.id), "clips": [str(c) for c in group.clip_names], "frames": int(group.n_frames),
        "fps": float(group.fps), "window": int(db.window), "candidate_rule": candidates,
        "momentum_pairing": str(getattr(db, "momentum_pairing", "endpoints")),
        "candidates": {k: len(v) for k, v in db.candidates.items()},
        "pointcloud_candidates": _candidate_summary(db.candidates.get("pointcloud"), grid),
        "grid": {"modes": list(grid.modes), "pc": list(grid.pc), "lin": list(grid.lin), "ang": list(grid.ang),
                 "graphs": {m: grid.count(m) for m in grid.modes}},
        "fine": ({"graphs": {m: int(np.count_nonzero((t["grid"] != "report") & (t["mode"] == m)))
                             for m in SWEEP_MODES}, "quantiles": fine.__dict__, "control_seed": int(control_seed)}
                 if fine is not None else None),
        "walk": {"seconds": float(seconds), "frames": n_walk, "seeds": seeds, "policy": policy,
                 "min_transition_s": float(min_transition_s)},
        "skate": ({"source_foot_skate_m_s": tables["pointcloud"].source_foot_skate_m_s,
                   "source_contact_fraction": tables["pointcloud"].source_contact_fraction,
                   "floor_m": [float(v) for v in tables["pointcloud"].floor_m],
                   "measured": sorted(tables)} if "pointcloud" in tables else None),
        "force_available": getattr(db.candidates["pointcloud"], "force", None) is not None,
    }
    return SweepResult(table=t, info=info, timings={"prepare_s": t_prep, "graphs_s": t_graph, "walks_s": t_walk},
                       parts=parts)


def threshold_database(db, grid: Grid, fine: FineGrids | None = None):
    """The threshold-only candidate rule (every pair below threshold, as some frameworks do; METHOD.md §10): a
    database view whose candidate tables hold every valid pair with D ≤ the largest pc (point cloud) or lin ≤ the
    largest lin and ang ≤ the largest ang (momentum), from the dense distance arrays. Trivial self-transitions (same
    clip, |i − j| < k) are left out as in the minima rule."""
    from types import SimpleNamespace

    from mgcore.database.distance import CandidateTable

    n = int(db.n_frames)
    if n > THRESHOLD_MAX_FRAMES:
        raise ValueError(f"--candidates threshold evaluates every pair: {n} frames is more than "
                         f"{THRESHOLD_MAX_FRAMES}; use the minima rule or a smaller data set")
    dense = db.dense if db.dense is not None else db.fields((0, n), (0, n))
    clip = np.repeat(np.arange(len(db.clip_ranges)), np.diff(np.asarray(db.clip_ranges), axis=1).ravel())
    pc_max = max(grid.pc)
    lin_max, ang_max = max(grid.lin), max(grid.ang)
    if fine is not None:
        pc_max = max(pc_max, float(np.nanmax(db.candidates["pointcloud"].D)))
    ok = np.isfinite(dense["D"])
    i, j = np.nonzero(ok)
    trivial = (clip[i] == clip[j]) & (np.abs(i - j) < db.window)
    i, j = i[~trivial], j[~trivial]

    needs_pc = fine is not None or any(m in grid.modes for m in ("pointcloud", "hybrid"))
    needs_mom = fine is not None or "momentum" in grid.modes

    def table(mask):
        if mask is None:
            return CandidateTable.empty()
        a, b = i[mask], j[mask]
        cols = {f: np.asarray(dense[f][a, b], np.float64) for f in ("D", "theta", "x0", "z0", "lin", "ang")}
        extra = {f: np.asarray(dense[f][a, b], np.float64) for f in ("force", "torque") if f in dense}
        return CandidateTable(a=a.astype(np.int64), b=b.astype(np.int64), **cols, **extra)

    return SimpleNamespace(window=db.window, n_frames=n, clip_ranges=db.clip_ranges, dense=dense,
                           momentum_pairing=getattr(db, "momentum_pairing", "endpoints"),
                           candidates={"pointcloud": table(dense["D"][i, j] <= pc_max if needs_pc else None),
                                       "momentum": table((dense["lin"][i, j] <= lin_max)
                                                         & (dense["ang"][i, j] <= ang_max) if needs_mom else None)})


def _candidate_summary(table, grid: Grid) -> dict:
    """Momentum distances of the point-cloud candidates (what the hybrid thresholds cut): medians and the share that
    passes the grid's smallest lin and ang."""
    if table is None or len(table) == 0:
        return {"median_lin": None, "median_ang": None, "pass_smallest": None, "min_D": None}
    lin, ang = np.asarray(table.lin), np.asarray(table.ang)
    passing = (lin <= grid.lin[0]) & (ang <= grid.ang[0])
    return {"median_lin": float(np.median(lin)), "median_ang": float(np.median(ang)),
            "pass_smallest": float(passing.mean()), "smallest": [grid.lin[0], grid.ang[0]],
            "min_D": float(np.min(table.D))}


def _zero(v: float) -> float:
    return 0.0 if math.isnan(v) else float(v)


def _fill_row(t: dict, r: int, s: dict, wp: WalkParts, seconds: float) -> None:
    for c in ("nodes", "edges", "transitions"):
        t[c][r] = int(s[c])
    for c in ("density_report", "density_directed", "coverage", "mean_D", "max_D"):
        t[c][r] = _nan(s[c])
    t["edges_per_node"][r] = s["edges"] / s["nodes"] if s["nodes"] else math.nan
    b = s["before_pruning"]
    t["before_nodes"][r], t["before_edges"][r], t["before_transitions"][r] = b["nodes"], b["edges"], b["transitions"]
    t["before_density_report"][r] = _nan(b["density_report"])
    t["before_density_directed"][r] = _nan(b["density_directed"])
    t["before_mean_D"][r] = _nan(b["mean_D"])
    means = wp.walk_mean_D
    counts = wp.n_trans.sum(axis=1)
    ok = np.isfinite(means)
    if ok.any():
        m = means[ok]
        t["walk_mean_D"][r] = float(m.mean())
        t["walk_std_D"][r] = float(m.std(ddof=1)) if m.shape[0] > 1 else 0.0
        t["walk_min_D"][r] = float(m.min())
        t["walk_max_D"][r] = float(m.max())
    t["walk_transitions"][r] = float(counts.mean())
    t["transitions_per_s"][r] = float(counts.mean()) / seconds
    t["walks_without_transition"][r] = int(np.count_nonzero(~ok))
    fs = wp.foot_skate
    if fs is not None and s["nodes"]:
        t["foot_skate_m_s"][r] = float(fs.mean())
        t["foot_skate_std_m_s"][r] = float(fs.std(ddof=1)) if fs.shape[0] > 1 else 0.0


# ----------------------------------------------------------------------------------------------------------------
# Data → database (timed)


def prepare(path: str | os.PathLike, *, fps: float = 30.0, scale: float | None = None, group_id: int | None = None,
            mass_kg: float = 75.0, body_table: str = "male", window: int | None = None, weights: str = "uniform",
            cache_dir=None, use_cache: bool = False, momentum_pairing: str = "corresponding"):
    """Load `path` (mgcore.pipeline), pick the group (the one with most frames by default), compute momenta and the
    distance database. Returns `(group, db, timings)` with timings load_s, momentum_s, database_s. By default the
    database is built here (so the time includes it); `use_cache` goes through mgcore.database.cache instead."""
    from mgcore import pipeline

    pipe = pipeline.open(path, fps=fps, scale=scale, mass_kg=mass_kg, body_table=body_table, window=window,
                         weights=weights, cache_dir=cache_dir, use_cache=use_cache, momentum_pairing=momentum_pairing)
    return timed_stages(pipe, group_id)


def timed_stages(pipe, group_id: int | None = None):
    """`(group, db, timings)` of a mgcore.pipeline.Pipeline: each stage timed (load_s, momentum_s, database_s)."""
    t0 = time.perf_counter()
    group = pipe.group(group_id)
    t1 = time.perf_counter()
    pipe.momentum(group)
    t2 = time.perf_counter()
    db = pipe.database(group)
    t3 = time.perf_counter()
    return group, db, {"load_s": t1 - t0, "momentum_s": t2 - t1, "database_s": t3 - t2}


# ----------------------------------------------------------------------------------------------------------------
# CSV


def _fmt(v, col: str) -> str:
    if col in TEXT_COLUMNS:
        return str(v)
    if col in INT_COLUMNS:
        return str(int(v))
    v = float(v)
    return "" if math.isnan(v) else repr(v)  # shortest round-trip text: same numbers → same bytes


def write_csv(table: dict[str, np.ndarray], path: str | os.PathLike) -> None:
    """Write the table as CSV (header = COLUMNS), atomically."""
    path = Path(path)
    n = int(table["mode"].shape[0])
    cols = [c for c in COLUMNS if c in table]

    def write(f):
        w = csv.writer(f, lineterminator="\n")
        w.writerow(cols)
        for r in range(n):  # one line per graph
            w.writerow([_fmt(table[c][r], c) for c in cols])

    atomic_write(path, write)


def read_csv(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Read a results.csv back into a table (columns it lacks stay NaN / 0)."""
    path = Path(path)
    with path.open(newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    if not rows or "mode" not in rows[0]:
        raise ValueError(f"{path}: not a sweep results.csv (no 'mode' column)")
    header = rows[0]
    body = rows[1:]
    t = empty_table(len(body))
    for ci, c in enumerate(header):
        if c not in t:
            continue
        vals = [row[ci] if ci < len(row) else "" for row in body]
        if c in TEXT_COLUMNS:
            t[c] = np.array(vals, dtype="<U10")
        elif c in INT_COLUMNS:
            t[c] = np.array([int(v) if v else 0 for v in vals], np.int64)
        else:
            t[c] = np.array([float(v) if v else math.nan for v in vals], np.float64)
    return t
