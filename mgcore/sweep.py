"""The report's threshold sweep (section 3.2) as one fast experiment: grids → graphs → stats and walk distances.

What is measured, per graph
---------------------------
For every grid point (mode, pc, lin, ang) the sweep builds the SCC-pruned graph (mgcore.graph.build_graph) and
records its `stats()` — the keys of `mg graph --json`: nodes, edges, transitions, density_report (2|E|/(|V|(|V|−1)),
the report's formula), density_directed (|E|/(|V|(|V|−1))), coverage, mean_D and max_D over all the graph's
transitions, the same before pruning — plus edges_per_node = |E|/|V|, and the report's *average aligned distance*:
the mean D of the transitions taken during a fixed-length random walk, for several seeds (mean, spread, min, max).

Walks without poses
-------------------
The average aligned distance only needs the sequence of transitions a walk takes, not the blended frames, so
`simulate_transitions` replays `mgcore.walk.Walker`'s path on the graph's flat arrays inside a numba loop over the
walk's steps (one step per node visited). It makes the same choices as the Walker with the same seed — it consumes
the same `np.random.default_rng(seed)` stream the same way (uniform: Lemire's bounded integers on 32-bit halves of
the PCG64 output, as numpy's `Generator.integers`; weighted: `Generator.random`) — so a sweep row can be checked
against `mg walk --seed N` (tests/test_sweep.py compares them transition for transition).

Grids
-----
The report's grids are the default (`REPORT_GRID`): point cloud alone over pc = 0.003…0.030 m² (10 graphs),
momentum alone over lin = 10…100 kg·m/s × ang = 1.5…15 kg·m²/s (100 graphs), hybrid over all three (1,000 graphs).
`parse_values` reads "start:stop:step" (inclusive) or "a,b,c"; `load_grid_file` reads TOML or JSON.

Results are a struct of arrays (`dict[str, np.ndarray]`, one row per graph, columns `COLUMNS`); `write_csv` /
`read_csv` round-trip it. Charts, the Figure-8 table and the verdicts on the report's claims live in
mgcore.sweep_report.
"""

from __future__ import annotations

import csv
import json
import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numba as nb
import numpy as np

from mgcore.atomic import atomic_write
from mgcore.graph import MODES, TRANSITION, build_graph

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
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise GridError(f"{path}: {exc.strerror or exc}") from None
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


@nb.njit(cache=True)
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


@nb.njit(cache=True)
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


@nb.njit(cache=True)
def _unit_double(raw, st):  # pragma: no cover - numba
    """numpy Generator.random(): (next_uint64 >> 11) · 2⁻⁵³; does not touch the 32-bit buffer."""
    if st[0] >= raw.shape[0]:
        st[3] = np.uint64(1)
        return 0.0
    v = raw[st[0]]
    st[0] += np.uint64(1)
    return np.float64(v >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@nb.njit(cache=True)
def _walk_kernel(raw, n_nodes, ptr, order, edge_kind, edge_dst, edge_trans, edge_frames, edge_d, weighted, sigma,
                 n_frames, out):  # pragma: no cover - numba
    """Replays Walker's choices for `n_frames` frames; writes the transition indices taken into `out`.
    Returns the count, or −1 if `raw` ran out (the caller retries with more), −2 on a dead end."""
    st = np.zeros(4, np.uint64)
    node = _bounded(raw, st, n_nodes) if n_nodes > 1 else np.int64(0)
    t = 0
    taken = 0
    while t < n_frames:
        lo = ptr[node]
        deg = ptr[node + 1] - lo
        if deg == 0:
            return -2
        if deg == 1:
            e = order[lo]
        elif not weighted:
            e = order[lo + _bounded(raw, st, deg)]
        else:  # w ∝ exp(−(D − min D)/σ), chosen by inverse CDF as in Walker._choose_edge
            dmin = edge_d[order[lo]]
            for q in range(1, deg):
                dmin = min(dmin, edge_d[order[lo + q]])
            sig = max(sigma, 1e-12)
            total = 0.0
            for q in range(deg):
                total += math.exp(-(edge_d[order[lo + q]] - dmin) / sig)
            target = _unit_double(raw, st) * total
            cum = 0.0
            pick = 0
            for q in range(deg):
                cum += math.exp(-(edge_d[order[lo + q]] - dmin) / sig)
                if cum <= target:
                    pick = q + 1
            e = order[lo + min(pick, deg - 1)]
        if st[3] != 0:
            return -1
        if edge_kind[e] == 1:
            out[taken] = edge_trans[e]
            taken += 1
        t += edge_frames[e]
        node = edge_dst[e]
    return taken


@dataclass
class WalkTables:
    """The arrays a path-only walk reads, derived once per graph: CSR out-edges, edge kinds, targets, lengths in
    frames (segment: frames played; transition: the window k), edge D (0 for segments) and σ of the weighted policy."""

    n_nodes: int
    ptr: np.ndarray
    order: np.ndarray
    edge_kind: np.ndarray
    edge_dst: np.ndarray
    edge_trans: np.ndarray
    edge_frames: np.ndarray
    edge_d: np.ndarray
    sigma: float
    trans_D: np.ndarray

    @classmethod
    def from_graph(cls, graph) -> WalkTables:
        ptr, order = graph.out_edges()
        kind = np.asarray(graph.edge_kind, dtype=np.int64)
        dst = np.asarray(graph.edge_dst, dtype=np.int64)
        src = np.asarray(graph.edge_src, dtype=np.int64)
        frames = np.where(kind == TRANSITION, int(graph.window), graph.node_frame[dst] - graph.node_frame[src])
        mean_d = graph.stats()["mean_D"]
        return cls(n_nodes=graph.n_nodes, ptr=np.asarray(ptr, np.int64), order=np.asarray(order, np.int64),
                   edge_kind=kind, edge_dst=dst, edge_trans=np.asarray(graph.edge_trans, np.int64),
                   edge_frames=frames.astype(np.int64), edge_d=np.asarray(graph.edge_D(), np.float64),
                   sigma=float(mean_d) if mean_d else 1.0, trans_D=np.asarray(graph.trans_D, np.float64))


def simulate_transitions(graph, seed: int | None, n_frames: int, policy: str = "uniform",
                         tables: WalkTables | None = None) -> np.ndarray:
    """The transitions (indices into `graph.trans_*`, in order) that `graph.walker(seed, policy).take(n_frames)`
    takes, computed without synthesizing a single pose. An empty graph takes none."""
    if policy not in POLICIES:
        raise ValueError(f"policy must be one of {POLICIES}, got {policy!r}")
    n_frames = int(n_frames)
    if graph.is_empty or n_frames <= 0:
        return np.zeros(0, np.int64)
    if graph.n_nodes >= 2**32:
        raise ValueError("graphs of 2^32 nodes or more are not supported")
    tab = tables if tables is not None else WalkTables.from_graph(graph)
    out = np.empty(n_frames + 1, np.int64)  # every step plays at least one frame
    n_raw = n_frames + 16 if policy == "weighted" else n_frames // 2 + 16
    while True:
        raw = np.random.default_rng(seed).bit_generator.random_raw(n_raw)
        taken = _walk_kernel(raw, tab.n_nodes, tab.ptr, tab.order, tab.edge_kind, tab.edge_dst, tab.edge_trans,
                             tab.edge_frames, tab.edge_d, policy == "weighted", tab.sigma, n_frames, out)
        if taken >= 0:
            return out[:taken].copy()
        if taken == -2:
            raise ValueError("the walk reached a node without out-edges: the graph is not SCC-pruned")
        n_raw *= 4  # rejections in the bounded draws (probability ~deg/2³² each) used up the stream


def walk_distances(graph, seeds: Sequence[int], n_frames: int, policy: str = "uniform"
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Per seed: the walk's average aligned distance (mean D of the transitions taken, m²; NaN if it took none)
    and its number of transitions. Both `[S]`."""
    means = np.full(len(seeds), np.nan)
    counts = np.zeros(len(seeds), np.int64)
    if graph.is_empty:
        return means, counts
    tab = WalkTables.from_graph(graph)
    for s, seed in enumerate(seeds):  # a handful of seeds
        idx = simulate_transitions(graph, seed, n_frames, policy, tab)
        counts[s] = idx.shape[0]
        if idx.shape[0]:
            means[s] = float(tab.trans_D[idx].mean())
    return means, counts


# ----------------------------------------------------------------------------------------------------------------
# The sweep

# One row per graph. Thresholds a mode ignores are NaN (empty in the CSV); D statistics of graphs without any
# transition are NaN. graph_s and walk_s are timings (the only columns that differ between identical runs).
STATS_COLUMNS = ("nodes", "edges", "transitions", "density_report", "density_directed", "edges_per_node", "coverage",
                 "mean_D", "max_D")
BEFORE_COLUMNS = ("before_nodes", "before_edges", "before_transitions", "before_density_report",
                  "before_density_directed", "before_mean_D")
WALK_COLUMNS = ("walk_mean_D", "walk_std_D", "walk_min_D", "walk_max_D", "walk_transitions", "walks_without_transition")
TIMING_COLUMNS = ("graph_s", "walk_s")
COLUMNS = ("mode", "pc", "lin", "ang", *STATS_COLUMNS, *BEFORE_COLUMNS, *WALK_COLUMNS, *TIMING_COLUMNS)
INT_COLUMNS = frozenset({"nodes", "edges", "transitions", "before_nodes", "before_edges", "before_transitions",
                         "walks_without_transition"})


@dataclass
class SweepResult:
    """The sweep's table (struct of arrays keyed by COLUMNS, one row per graph), what was swept (`info`: data set,
    group, frames, window, grid, walk settings) and where the time went (`timings`, seconds)."""

    table: dict[str, np.ndarray]
    info: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.table["mode"].shape[0])


def empty_table(n: int) -> dict[str, np.ndarray]:
    t: dict[str, np.ndarray] = {"mode": np.full(n, "", dtype="<U10")}
    for c in COLUMNS[1:]:
        t[c] = np.zeros(n, np.int64) if c in INT_COLUMNS else np.full(n, np.nan)
    return t


def _nan(v) -> float:
    return math.nan if v is None else float(v)


def run_sweep(db, group, grid: Grid = REPORT_GRID, *, seconds: float = 60.0, seeds: Sequence[int] = (0, 1, 2, 3, 4),
              policy: str = "uniform", progress: Callable[[int, int], None] | None = None) -> SweepResult:
    """Build every graph of `grid` from `db` (a GroupDatabase of `group`) and measure it; see the module docstring.
    Walks are `round(seconds · fps)` frames long, one per seed. `progress(done, total)` after each graph."""
    if policy not in POLICIES:
        raise ValueError(f"policy must be one of {POLICIES}, got {policy!r}")
    if not seeds:
        raise ValueError("at least one walk seed is needed")
    seeds = [int(s) for s in seeds]
    n_walk = int(round(float(seconds) * float(group.fps)))
    if n_walk <= 0:
        raise ValueError(f"seconds must give at least one frame at {group.fps:g} fps, got {seconds}")
    modes, pc, lin, ang = grid.points()
    n = modes.shape[0]
    t = empty_table(n)
    t["mode"][:] = modes
    t["pc"][:], t["lin"][:], t["ang"][:] = pc, lin, ang
    t_graph = t_walk = 0.0
    for r in range(n):  # one iteration per graph (~1,110): each is a handful of array operations
        t0 = time.perf_counter()
        g = build_graph(db, group, str(modes[r]), _zero(pc[r]), _zero(lin[r]), _zero(ang[r]))
        s = g.stats()
        t1 = time.perf_counter()
        means, counts = walk_distances(g, seeds, n_walk, policy)
        t2 = time.perf_counter()
        _fill_row(t, r, s, means, counts)
        t["graph_s"][r] = t1 - t0
        t["walk_s"][r] = t2 - t1
        t_graph += t1 - t0
        t_walk += t2 - t1
        if progress is not None:
            progress(r + 1, n)
    info = {
        "group": int(group.id), "clips": [str(c) for c in group.clip_names], "frames": int(group.n_frames),
        "fps": float(group.fps), "window": int(db.window),
        "candidates": {k: len(v) for k, v in db.candidates.items()},
        "pointcloud_candidates": _candidate_summary(db.candidates.get("pointcloud"), grid),
        "grid": {"modes": list(grid.modes), "pc": list(grid.pc), "lin": list(grid.lin), "ang": list(grid.ang),
                 "graphs": {m: grid.count(m) for m in grid.modes}},
        "walk": {"seconds": float(seconds), "frames": n_walk, "seeds": seeds, "policy": policy},
    }
    return SweepResult(table=t, info=info, timings={"graphs_s": t_graph, "walks_s": t_walk})


def _candidate_summary(table, grid: Grid) -> dict:
    """Momentum distances of the point-cloud candidates (what the hybrid thresholds cut): medians and the share that
    passes the grid's smallest lin and ang."""
    if table is None or len(table) == 0:
        return {"median_lin": None, "median_ang": None, "pass_smallest": None}
    lin, ang = np.asarray(table.lin), np.asarray(table.ang)
    passing = (lin <= grid.lin[0]) & (ang <= grid.ang[0])
    return {"median_lin": float(np.median(lin)), "median_ang": float(np.median(ang)),
            "pass_smallest": float(passing.mean()), "smallest": [grid.lin[0], grid.ang[0]]}


def _zero(v: float) -> float:
    return 0.0 if math.isnan(v) else float(v)


def _fill_row(t: dict, r: int, s: dict, means: np.ndarray, counts: np.ndarray) -> None:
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
    ok = np.isfinite(means)
    if ok.any():
        m = means[ok]
        t["walk_mean_D"][r] = float(m.mean())
        t["walk_std_D"][r] = float(m.std(ddof=1)) if m.shape[0] > 1 else 0.0
        t["walk_min_D"][r] = float(m.min())
        t["walk_max_D"][r] = float(m.max())
    t["walk_transitions"][r] = float(counts.mean())
    t["walks_without_transition"][r] = int(np.count_nonzero(~ok))


# ----------------------------------------------------------------------------------------------------------------
# Data → database (timed)


def prepare(path: str | os.PathLike, *, fps: float = 30.0, scale: float | None = None, group_id: int | None = None,
            mass_kg: float = 75.0, body_table: str = "male", window: int | None = None, weights: str = "uniform",
            cache_dir=None, use_cache: bool = False):
    """Load `path`, pick the group (the one with most frames by default), compute momenta and the distance database.
    Returns `(group, db, timings)` with timings load_s, momentum_s, database_s. By default the database is built
    here (so the time includes it); `use_cache` goes through mgcore.cache instead."""
    from mgcore.body import build_body, compute_momentum
    from mgcore.dataset import load_motions

    t0 = time.perf_counter()
    result = load_motions(path, fps=fps, scale=scale)
    group = result.select_group(group_id)
    t1 = time.perf_counter()
    body = build_body(group.skeleton, mass_kg=mass_kg, table=body_table)
    momentum = compute_momentum(group, body)
    t2 = time.perf_counter()
    params = None
    if use_cache:
        from mgcore.cache import DatabaseParams

        params = DatabaseParams(fps=fps, scale=scale, window=window, weights=weights, body_table=body_table,
                                mass_kg=mass_kg)
    db = group_database(group, body, momentum, params=params, cache_dir=cache_dir, use_cache=use_cache,
                        window=window, weights=weights)
    t3 = time.perf_counter()
    return group, db, {"load_s": t1 - t0, "momentum_s": t2 - t1, "database_s": t3 - t2}


def group_database(group, body, momentum, *, params=None, cache_dir=None, use_cache: bool = True,
                   window: int | None = None, weights: str = "uniform"):
    """The group's distance database: through mgcore.cache (`params`: a mgcore.cache.DatabaseParams, the way
    `mg graph` gets it) when `use_cache`, else built here with the same window and weights."""
    if use_cache:
        from mgcore.cache import load_or_build

        dbs, _ = load_or_build([group], params, cache_dir=cache_dir, momenta=[momentum])
        return dbs[0]
    from mgcore.distance import build_database

    if params is not None:
        window, weights = params.window, params.weights
    return build_database(group, momentum, window=window, weights=weights, body=body)


# ----------------------------------------------------------------------------------------------------------------
# CSV


def _fmt(v, col: str) -> str:
    if col == "mode":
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
        if c == "mode":
            t[c] = np.array(vals, dtype="<U10")
        elif c in INT_COLUMNS:
            t[c] = np.array([int(v) if v else 0 for v in vals], np.int64)
        else:
            t[c] = np.array([float(v) if v else math.nan for v in vals], np.float64)
    return t
