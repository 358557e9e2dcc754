"""Motion graph from a distance database: thresholds → transitions → SCC-pruned graph, all in flat arrays.

Modes and thresholds
--------------------
- `pointcloud`: the pointcloud candidates (Kovar's local minima of D within each clip pair) with `D ≤ pc` (m²).
- `momentum`: the momentum candidates with `lin ≤ lin` (kg·m/s) and `ang ≤ ang` (kg·m²/s). Those candidates are the
  local minima of the *combined momentum distance* `m = lin/10 + ang/1.5`: each momentum distance in units of the
  report's smallest grid step (10 kg·m/s and 1.5 kg·m²/s), so that the two count equally (mgcore.database.distance).
- `hybrid`: the pointcloud candidates with all three thresholds.

Transitions, nodes and edges
----------------------------
A transition A_i → B_j (i, j global frame indices on the group frame axis) plays A up to A_{i−1}, then k blended
frames A_{i+p} ⊕ B_{j−k+1+p} (p = 0..k−1, B aligned first), and continues from B_{j+1}, as Kovar does.

A node is a *position before a frame*: node (c, f) means "about to play frame f of clip c", with
`start_c ≤ f ≤ stop_c`; f = stop_c is the clip's end (nothing left to play). Nodes are the clip starts, the clip
ends, the departures (A, i) and the arrivals (B, j + 1) of the transitions that pass the thresholds. Internally a
node is an index into the *extended* frame axis `pos = f + c`, which gives each clip its own end slot.
- A segment edge joins two consecutive nodes of one clip and plays frames f_src..f_dst−1 unchanged.
- A transition edge goes (A, i) → (B, j+1) and plays the k blended frames. It carries D, lin, ang, θ, x0, z0.
Clip starts have no in-edge and clip ends no out-edge, so pruning to the largest strongly connected component (SCC)
always removes them; every node left has an out-edge inside the SCC, so a walk never dead-ends.

Stats (`MotionGraph.stats()`)
-----------------------------
`nodes`, `edges`, `transitions`; `density_report` = 2|E|/(|V|(|V|−1)) (the report's formula) and `density_directed`
= |E|/(|V|(|V|−1)) (networkx.density of the DiGraph), both 0 for |V| < 2; `coverage` = the fraction of the group's
frames that lie on a segment edge of the pruned graph (frames a walk can play unblended); `mean_D`, `max_D` over the
graph's transitions (None without transitions); `before_pruning` holds the same keys for the graph before pruning.
|E| counts distinct ordered node pairs, as networkx.DiGraph does: a same-clip transition that lands on the very node
its segment edge reaches shares that edge (both stay usable by the walker).

Walking with a minimum gap between transitions (`MotionGraph.gap_view`)
-------------------------------------------------------------------------
A walker that may only take a transition `min_frames` clip frames after the previous one (mgcore.synthesis.walk)
walks a different graph than the one pruned above: after arriving at node d it must play on along the clip to
e(d), the first node at least `min_frames` frames later (or the end of d's run of segments, where only transitions
leave). The SCC above ignores that, so a walk could enter a cycle it cannot leave — e.g. a clip whose last node
has a single transition back 30 frames, with a 1 s gap at 30 fps: that one transition forever. `gap_view(m)` prunes
with the gap: the largest strongly connected component S of the *free-state graph* (nodes where a walker may
choose; edges: each segment, and each transition a → d replaced by a → e(d)); usable are the segments between kept
nodes and the transitions a → d with a and e(d) in S; kept are S and the nodes a usable transition's arrival plays
through on its way to e(d). A walker restricted to it never dead-ends and can always reach every node of S again.
With `min_frames = 0` (or a graph that has no such trap) everything is usable and the walk is unchanged.

Speed: a rebuild is a threshold mask, a boolean marker over the extended frame axis (no sort), one
scipy.sparse.csgraph SCC and a few gathers. The networkx view (`to_networkx`) and the walker's CSR out-edge table
are built lazily. The graph knows nothing of playback: walks are `mgcore.synthesis.walk.Walker(graph, ...)`.

Force and torque filters (hybrid mode)
--------------------------------------
`build_graph(..., grf=N, torque=NM)` also drops the hybrid candidates whose ground-reaction-force distance exceeds
`grf` (N) or whose torque distance exceeds `torque` (N·m): the candidate table's `force` and `torque` fields
(METHOD.md §8). None (the default) applies no such filter; a database without those fields is a ValueError. Set
filters appear in `thresholds` as "grf" and "torque".
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from mgcore.base.atomic import atomic_path

MODES = ("pointcloud", "momentum", "hybrid")

# Defaults that give a well connected graph on the shared data at 30 fps (see docs/benchmarks.md "Graph rebuild"):
# the middle of the report's grids (pc 0.003–0.030 m², lin 10–100 kg·m/s, ang 1.5–15 kg·m²/s).
DEFAULT_PC = 0.015
DEFAULT_LIN = 50.0
DEFAULT_ANG = 7.5

SEGMENT, TRANSITION = 0, 1


@dataclass(frozen=True)
class GapView:
    """The part of a MotionGraph that a walker with a minimum gap of `min_frames` clip frames between transitions can
    walk forever (see the module docstring): `node_ok [V]`, `edge_ok [E]` (bool), `start_node [V]` (where a walk
    drawn to start at node n starts: n if kept, else the next kept node, wrapping round) and `trap_edges`, the edges
    a walker could choose at a node of S that lead where it could never come back from (the ones the gap makes
    unusable; transitions from nodes a walker only passes within the gap are unusable too, but were never a choice)."""

    min_frames: int
    node_ok: np.ndarray
    edge_ok: np.ndarray
    start_node: np.ndarray
    trap_edges: int

    @property
    def complete(self) -> bool:
        """Everything usable: the gap changes nothing on this graph."""
        return bool(self.node_ok.all() and self.edge_ok.all())


@dataclass
class MotionGraph:
    """An SCC-pruned motion graph over one MotionGroup, as flat arrays (see the module docstring for the model).

    Nodes `[V]`, sorted by position on the extended frame axis: `node_clip`, `node_frame` (global frame index f of
    "about to play frame f"; f = clip stop for a clip end). Edges `[E]`: `edge_src`, `edge_dst` (node ids),
    `edge_kind` (SEGMENT or TRANSITION), `edge_trans` (index into the transition arrays, −1 for segments).
    Transitions `[T]` (kept ones only): `trans_a`, `trans_b` (global frames i and j), `trans_D` (m²),
    `trans_lin` (kg·m/s), `trans_ang` (kg·m²/s), `trans_theta` (rad), `trans_x0`, `trans_z0` (m).
    """

    group: object  # MotionGroup
    window: int
    mode: str
    thresholds: dict
    node_clip: np.ndarray
    node_frame: np.ndarray
    edge_src: np.ndarray
    edge_dst: np.ndarray
    edge_kind: np.ndarray
    edge_trans: np.ndarray
    trans_a: np.ndarray
    trans_b: np.ndarray
    trans_D: np.ndarray
    trans_lin: np.ndarray
    trans_ang: np.ndarray
    trans_theta: np.ndarray
    trans_x0: np.ndarray
    trans_z0: np.ndarray
    message: str | None
    _stats: dict
    _lazy: dict = field(default_factory=dict, repr=False)

    # ---- sizes and stats -------------------------------------------------------------------------------------
    @property
    def n_nodes(self) -> int:
        return int(self.node_clip.shape[0])

    @property
    def n_edges(self) -> int:
        return int(self.edge_src.shape[0])

    @property
    def n_transitions(self) -> int:
        return int(self.trans_a.shape[0])

    @property
    def is_empty(self) -> bool:
        return self.n_nodes == 0

    @property
    def mean_D(self) -> float | None:
        """Mean D over the graph's transitions (None without transitions)."""
        return self._stats["mean_D"]

    def stats(self) -> dict:
        """Graph statistics (key names in the module docstring); plain Python scalars, JSON-ready."""
        out = dict(self._stats)
        out["before_pruning"] = dict(self._stats["before_pruning"])
        return out

    # ---- lookups used by the walker --------------------------------------------------------------------------
    @property
    def node_pos(self) -> np.ndarray:
        """`[V]` node positions on the extended frame axis (f + clip), sorted ascending."""
        if "node_pos" not in self._lazy:
            self._lazy["node_pos"] = self.node_frame + self.node_clip
        return self._lazy["node_pos"]

    def node_at(self, clip: int, frame: int) -> int:
        """Node id of (clip, global frame), or −1."""
        pos = frame + clip
        pos_all = self.node_pos
        n = int(np.searchsorted(pos_all, pos))
        return n if n < pos_all.shape[0] and pos_all[n] == pos else -1

    def next_node_after(self, clip: int, frame: int) -> int:
        """The first node of `clip` strictly after global frame `frame`, or −1."""
        pos_all = self.node_pos
        n = int(np.searchsorted(pos_all, frame + clip, side="right"))
        return n if n < pos_all.shape[0] and self.node_clip[n] == clip else -1

    def out_edges(self) -> tuple[np.ndarray, np.ndarray]:
        """CSR out-edge table `(ptr [V+1], edges [E])`: the out-edges of node n are `edges[ptr[n]:ptr[n+1]]`."""
        if "csr" not in self._lazy:
            order = np.argsort(self.edge_src, kind="stable")
            ptr = np.zeros(self.n_nodes + 1, dtype=np.int64)
            np.cumsum(np.bincount(self.edge_src, minlength=self.n_nodes), out=ptr[1:])
            self._lazy["csr"] = (ptr, order)
        return self._lazy["csr"]

    def edge_D(self) -> np.ndarray:
        """`[E]` D of each edge: the transition's D, 0 for a segment (playing on is a perfect match)."""
        if "edge_D" not in self._lazy:
            d = np.zeros(self.n_edges)
            t = self.edge_kind == TRANSITION
            d[t] = self.trans_D[self.edge_trans[t]]
            self._lazy["edge_D"] = d
        return self._lazy["edge_D"]

    def segment_out_edge(self) -> np.ndarray:
        """`[V]` the segment (clip-continuation) out-edge of each node, or −1 where the node has none (the last node
        of a clip in the pruned graph: only transitions leave it)."""
        if "seg_out" not in self._lazy:
            out = np.full(self.n_nodes, -1, dtype=np.int64)
            seg = np.flatnonzero(self.edge_kind == SEGMENT)
            out[self.edge_src[seg]] = seg
            self._lazy["seg_out"] = out
        return self._lazy["seg_out"]

    def gap_view(self, min_frames: int) -> GapView:
        """The graph a walker with a minimum gap of `min_frames` frames between transitions can walk forever
        (memoised per gap; see the module docstring)."""
        key = ("gap", int(min_frames))
        if key not in self._lazy:
            self._lazy[key] = _gap_view(self, int(min_frames))
        return self._lazy[key]

    # ---- networkx view ---------------------------------------------------------------------------------------
    def node_labels(self) -> list[tuple[str, int]]:
        """`(clip name, clip-local frame)` per node, the node keys of `to_networkx()`."""
        names = _unique_clip_names(self.group.clip_names)
        starts = np.asarray(self.group.clip_ranges)[:, 0]
        local = (self.node_frame - starts[self.node_clip]).tolist()
        return [(names[c], f) for c, f in zip(self.node_clip.tolist(), local, strict=True)]

    def to_networkx(self):
        """The graph as a `networkx.DiGraph`: nodes `(clip name, clip-local frame)` with attributes `clip`, `frame`,
        `global_frame`; edges with `kind` ("segment" or "transition") and `frames` (frames played), transitions also
        `D`, `lin`, `ang`, `theta`, `x0`, `z0`. All attributes are Python scalars (GraphML-ready)."""
        import networkx as nx

        g = nx.DiGraph(mode=self.mode, window=self.window)
        labels = self.node_labels()
        for n, (name, f) in enumerate(labels):
            g.add_node((name, f), clip=name, frame=int(f), global_frame=int(self.node_frame[n]))
        seg = np.flatnonzero(self.edge_kind == SEGMENT)
        nf = self.node_frame
        for s, d in zip(self.edge_src[seg].tolist(), self.edge_dst[seg].tolist(), strict=True):
            g.add_edge(labels[s], labels[d], kind="segment", frames=int(nf[d] - nf[s]))
        tr = np.flatnonzero(self.edge_kind == TRANSITION)
        cols = [self.trans_D, self.trans_lin, self.trans_ang, self.trans_theta, self.trans_x0, self.trans_z0]
        for e in tr.tolist():
            t = int(self.edge_trans[e])
            D, lin, ang, th, x0, z0 = (float(c[t]) for c in cols)
            g.add_edge(labels[self.edge_src[e]], labels[self.edge_dst[e]], kind="transition", frames=int(self.window),
                       D=D, lin=lin, ang=ang, theta=th, x0=x0, z0=z0)
        return g

    def write_graphml(self, path: str | os.PathLike) -> None:
        """Write the graph as GraphML (Gephi, yEd) atomically; node ids are "clip:frame" strings."""
        import networkx as nx

        g = self.to_networkx()
        g = nx.relabel_nodes(g, {n: f"{n[0]}:{n[1]}" for n in g.nodes})
        with atomic_path(path) as tmp:
            nx.write_graphml(g, tmp)


def _gap_view(g: MotionGraph, min_frames: int) -> GapView:
    n = g.n_nodes
    tr = np.flatnonzero(g.edge_kind == TRANSITION)
    if min_frames <= 0 or n == 0:
        return GapView(max(min_frames, 0), np.ones(n, bool), np.ones(g.n_edges, bool), np.arange(n, dtype=np.int64), 0)
    seg_out = g.segment_out_edge()
    frame = np.asarray(g.node_frame, np.int64)
    # Runs of nodes joined by segments (consecutive ids); node i + 1 continues i's run iff i has a segment out-edge.
    run = np.concatenate([[0], np.cumsum(seg_out[:-1] < 0)]).astype(np.int64)
    run_last = np.concatenate([np.flatnonzero(np.diff(run)), [n - 1]])  # last node of each run
    span = int(frame.max()) + min_frames + 1
    key = run * span + frame  # ascending: runs are contiguous, frames grow within a run
    dst = np.asarray(g.edge_dst, np.int64)[tr]
    src = np.asarray(g.edge_src, np.int64)[tr]
    e = np.searchsorted(key, run[dst] * span + frame[dst] + min_frames, side="left")
    e = np.where((e < n) & (run[np.minimum(e, n - 1)] == run[dst]), e, run_last[run[dst]])
    seg = np.flatnonzero(g.edge_kind == SEGMENT)
    rows = np.concatenate([np.asarray(g.edge_src, np.int64)[seg], src])
    cols = np.concatenate([np.asarray(g.edge_dst, np.int64)[seg], e])
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    adj = sp.csr_matrix((np.ones(rows.shape[0], np.int8), (rows, cols)), shape=(n, n))
    _, labels = connected_components(adj, directed=True, connection="strong")
    sizes = np.bincount(labels)
    best = np.flatnonzero(sizes == sizes.max())
    big = int(best[0]) if best.shape[0] == 1 else int(labels[np.argmax(np.isin(labels, best))])
    free = labels == big
    if sizes[big] == 1 and not np.any((src == e) & free[src]):
        free[:] = False  # no cycle at all (cannot happen on an SCC-pruned graph: every free state has a way on)
    t_ok = free[src] & free[e]
    # Kept: S, and each usable arrival's run from d up to e(d) (consecutive node ids).
    cover = np.zeros(n + 1, np.int64)
    np.add.at(cover, dst[t_ok], 1)
    np.add.at(cover, e[t_ok] + 1, -1)
    node_ok = free | (np.cumsum(cover[:-1]) > 0)
    edge_ok = node_ok[g.edge_src] & node_ok[g.edge_dst]
    edge_ok[tr] = t_ok
    kept = np.flatnonzero(node_ok)
    start = kept[np.searchsorted(kept, np.arange(n)) % kept.shape[0]] if kept.shape[0] else np.zeros(n, np.int64)
    traps = int(np.count_nonzero(free[g.edge_src] & ~edge_ok))
    return GapView(min_frames, node_ok, edge_ok, start.astype(np.int64), traps)


def _unique_clip_names(names) -> list[str]:
    names = [str(n) for n in names]
    if len(set(names)) == len(names):
        return names
    return [f"{c}_{n}" for c, n in enumerate(names)]


def _density(n_nodes: int, n_edges: int) -> tuple[float, float]:
    if n_nodes < 2:
        return 0.0, 0.0
    directed = n_edges / (n_nodes * (n_nodes - 1))
    return 2.0 * directed, directed


def _d_stats(d: np.ndarray) -> tuple[float | None, float | None]:
    if d.size == 0:
        return None, None
    return float(d.mean()), float(d.max())


def check_thresholds(mode: str, pc: float, lin: float, ang: float, grf: float | None = None,
                     torque: float | None = None) -> None:
    """ValueError unless `mode` is known and every threshold is a finite number ≥ 0 (grf and torque: hybrid only)."""
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    for name, value in (("pc", pc), ("lin", lin), ("ang", ang), ("grf", grf), ("torque", torque)):
        if value is None and name in ("grf", "torque"):
            continue
        if not np.isfinite(value) or value < 0:
            raise ValueError(f"threshold {name} must be a finite number >= 0, got {value}")
    if mode != "hybrid" and (grf is not None or torque is not None):
        raise ValueError(f"the grf and torque thresholds apply to hybrid mode only, not {mode}")


def select_candidates(db, mode: str, pc: float, lin: float, ang: float, grf: float | None = None,
                      torque: float | None = None):
    """The candidate table of `mode` and the indices of the candidates that pass its thresholds."""
    check_thresholds(mode, pc, lin, ang, grf, torque)
    table = db.candidates["momentum" if mode == "momentum" else "pointcloud"]
    if mode == "pointcloud":
        mask = table.D <= pc
    elif mode == "momentum":
        mask = (table.lin <= lin) & (table.ang <= ang)
    else:
        mask = (table.D <= pc) & (table.lin <= lin) & (table.ang <= ang)
        for name, limit in (("force", grf), ("torque", torque)):
            if limit is None:
                continue
            values = getattr(table, name, None)
            if values is None:
                unit = "N" if name == "force" else "N·m"
                raise ValueError(f"the distance database has no {name} distances ({unit}) to filter on: rebuild it "
                                 "with a version of mg that computes them (mg build)")
            mask &= np.asarray(values) <= limit
    return table, np.flatnonzero(mask)


def build_graph(db, group, mode: str = "hybrid", pc: float = DEFAULT_PC, lin: float = DEFAULT_LIN,
                ang: float = DEFAULT_ANG, grf: float | None = None, torque: float | None = None) -> MotionGraph:
    """Threshold the database's candidates and build the SCC-pruned motion graph of `group`.

    `db` is a mgcore.database.distance.GroupDatabase of this group (`.window`, `.candidates`). Thresholds a mode does
    not use are ignored (and reported as None in `thresholds`). `grf` (N) and `torque` (N·m), hybrid mode only, also
    filter on the candidates' force and torque distances (see the module docstring). Thresholds that leave no transition
    or no cycle give an empty graph with `.message` saying why; never an exception (bad thresholds: ValueError).
    """
    table, sel = select_candidates(db, mode, pc, lin, ang, grf, torque)
    thresholds = {
        "pc": float(pc) if mode != "momentum" else None,
        "lin": float(lin) if mode != "pointcloud" else None,
        "ang": float(ang) if mode != "pointcloud" else None,
    }
    if grf is not None:
        thresholds["grf"] = float(grf)
    if torque is not None:
        thresholds["torque"] = float(torque)
    return _assemble(group, int(db.window), mode, thresholds, table, sel)


def _assemble(group, window: int, mode: str, thresholds: dict, table, sel: np.ndarray) -> MotionGraph:
    ranges = np.asarray(group.clip_ranges, dtype=np.int64)
    n_clips = ranges.shape[0]
    n_frames = int(ranges[-1, 1]) if n_clips else 0
    clip_index = np.asarray(group.clip_index, dtype=np.int64)
    a = table.a[sel]
    b = table.b[sel]
    src_pos = a + clip_index[a]  # extended axis: each clip has its own end slot
    dst_pos = b + 1 + clip_index[b]

    # Nodes: a boolean marker over the extended axis, then a running count gives node ids (sorted, no np.unique).
    is_node = np.zeros(n_frames + n_clips, dtype=bool)
    clip_ids = np.arange(n_clips, dtype=np.int64)
    is_node[ranges[:, 0] + clip_ids] = True
    is_node[ranges[:, 1] + clip_ids] = True
    is_node[src_pos] = True
    is_node[dst_pos] = True
    node_pos = np.flatnonzero(is_node)
    id_of_pos = np.cumsum(is_node, dtype=np.int64) - 1
    # Clip of each position on the extended axis: clip c owns positions start_c + c .. stop_c + c.
    node_clip = np.searchsorted(ranges[:, 1] + clip_ids, node_pos, side="left").astype(np.int64)
    node_frame = node_pos - node_clip
    n_nodes0 = node_pos.shape[0]

    seg_src = np.flatnonzero(node_clip[:-1] == node_clip[1:])
    seg_dst = seg_src + 1
    t_src = id_of_pos[src_pos]
    t_dst = id_of_pos[dst_pos]
    # A same-clip transition onto the segment's own end node duplicates that (u, v) pair in a DiGraph.
    dup0 = int(np.count_nonzero((t_dst == t_src + 1) & (node_clip[t_src] == node_clip[t_dst])))
    n_edges0 = seg_src.shape[0] + t_src.shape[0] - dup0

    D_all = table.D[sel]
    mean0, max0 = _d_stats(D_all)
    dens0 = _density(n_nodes0, n_edges0)
    before = {
        "nodes": int(n_nodes0), "edges": int(n_edges0), "transitions": int(sel.shape[0]),
        "density_report": dens0[0], "density_directed": dens0[1],
        "coverage": 1.0 if n_frames > 0 else 0.0, "mean_D": mean0, "max_D": max0,
    }

    # Largest SCC, array-based.
    rows = np.concatenate([seg_src, t_src])
    cols = np.concatenate([seg_dst, t_dst])
    keep_node = np.zeros(n_nodes0, dtype=bool)
    if rows.shape[0]:
        import scipy.sparse as sp  # here, not at import: `mg --help` must not pay for scipy.sparse
        from scipy.sparse.csgraph import connected_components

        adj = sp.csr_matrix((np.ones(rows.shape[0], dtype=np.int8), (rows, cols)), shape=(n_nodes0, n_nodes0))
        _, labels = connected_components(adj, directed=True, connection="strong")
        sizes = np.bincount(labels)
        best = np.flatnonzero(sizes == sizes.max())
        # Ties: the component that holds the earliest node (nodes are sorted by clip and frame).
        big = int(best[0]) if best.shape[0] == 1 else int(labels[np.argmax(np.isin(labels, best))])
        if sizes[big] > 1:
            keep_node = labels == big
        else:  # only singletons: a node with a self-loop is still a cycle
            loops = t_src[t_src == t_dst]
            if loops.shape[0]:
                keep_node[loops.min()] = True

    message = None
    if sel.shape[0] == 0:
        message = f"no candidate transition passes the thresholds ({_describe(mode, thresholds)}): the graph is empty"
    elif not keep_node.any():
        message = (f"{sel.shape[0]} transitions pass the thresholds ({_describe(mode, thresholds)}) but none lies on "
                   "a cycle: the largest strongly connected component is empty")

    new_id = np.cumsum(keep_node, dtype=np.int64) - 1
    seg_keep = keep_node[seg_src] & keep_node[seg_dst]
    t_keep = np.flatnonzero(keep_node[t_src] & keep_node[t_dst])
    seg_src_k = new_id[seg_src[seg_keep]]
    seg_dst_k = new_id[seg_dst[seg_keep]]
    n_seg = seg_src_k.shape[0]
    n_tr = t_keep.shape[0]
    node_clip_k = node_clip[keep_node]
    node_frame_k = node_frame[keep_node]
    edge_src = np.concatenate([seg_src_k, new_id[t_src[t_keep]]])
    edge_dst = np.concatenate([seg_dst_k, new_id[t_dst[t_keep]]])
    edge_kind = np.concatenate([np.zeros(n_seg, np.int8), np.ones(n_tr, np.int8)])
    edge_trans = np.concatenate([np.full(n_seg, -1, np.int64), np.arange(n_tr, dtype=np.int64)])

    idx = sel[t_keep]
    ts, td = edge_src[n_seg:], edge_dst[n_seg:]
    dup = int(np.count_nonzero((td == ts + 1) & (node_clip_k[ts] == node_clip_k[td])))
    n_nodes = int(node_clip_k.shape[0])
    n_edges = n_seg + n_tr - dup
    D_k = table.D[idx]
    mean_k, max_k = _d_stats(D_k)
    dens = _density(n_nodes, n_edges)
    covered = int(np.sum(node_frame_k[seg_dst_k] - node_frame_k[seg_src_k]))
    stats = {
        "nodes": n_nodes, "edges": int(n_edges), "transitions": int(n_tr),
        "density_report": dens[0], "density_directed": dens[1],
        "coverage": covered / n_frames if n_frames else 0.0, "mean_D": mean_k, "max_D": max_k,
        "before_pruning": before, "message": message,
    }
    return MotionGraph(
        group=group, window=window, mode=mode, thresholds=thresholds,
        node_clip=node_clip_k, node_frame=node_frame_k,
        edge_src=edge_src, edge_dst=edge_dst, edge_kind=edge_kind, edge_trans=edge_trans,
        trans_a=table.a[idx], trans_b=table.b[idx], trans_D=D_k,
        trans_lin=table.lin[idx], trans_ang=table.ang[idx], trans_theta=table.theta[idx],
        trans_x0=table.x0[idx], trans_z0=table.z0[idx], message=message, _stats=stats,
    )


def _describe(mode: str, thresholds: dict) -> str:
    parts = []
    if thresholds.get("pc") is not None:
        parts.append(f"D ≤ {thresholds['pc']:g} m²")
    if thresholds.get("lin") is not None:
        parts.append(f"lin ≤ {thresholds['lin']:g} kg·m/s")
    if thresholds.get("ang") is not None:
        parts.append(f"ang ≤ {thresholds['ang']:g} kg·m²/s")
    if thresholds.get("grf") is not None:
        parts.append(f"grf ≤ {thresholds['grf']:g} N")
    if thresholds.get("torque") is not None:
        parts.append(f"torque ≤ {thresholds['torque']:g} N·m")
    return f"{mode}: " + ", ".join(parts)


def empty_graph(group, window: int, mode: str = "pointcloud", message: str = "empty graph") -> MotionGraph:
    """A graph with no node (the walker then plays its clip straight through)."""
    e_i = np.zeros(0, np.int64)
    e_f = np.zeros(0)
    stats_zero = {"nodes": 0, "edges": 0, "transitions": 0, "density_report": 0.0, "density_directed": 0.0,
                  "coverage": 0.0, "mean_D": None, "max_D": None}
    stats = dict(stats_zero, before_pruning=dict(stats_zero), message=message)
    return MotionGraph(group=group, window=int(window), mode=mode, thresholds={"pc": None, "lin": None, "ang": None},
                       node_clip=e_i, node_frame=e_i, edge_src=e_i, edge_dst=e_i, edge_kind=np.zeros(0, np.int8),
                       edge_trans=e_i, trans_a=e_i, trans_b=e_i, trans_D=e_f, trans_lin=e_f, trans_ang=e_f,
                       trans_theta=e_f, trans_x0=e_f, trans_z0=e_f, message=message, _stats=stats)


def naive_reference_graph(db, group, mode: str, pc: float, lin: float, ang: float):
    """The slow reference for bench/ and tests: the full networkx DiGraph with every node and edge as Python objects,
    pruned with nx.strongly_connected_components. Returns the pruned DiGraph (nodes are (clip, global frame))."""
    import networkx as nx

    table, sel = select_candidates(db, mode, pc, lin, ang)
    ranges = np.asarray(group.clip_ranges)
    clip_index = np.asarray(group.clip_index)
    nodes = set()
    for c, (s, e) in enumerate(ranges.tolist()):
        nodes.add((c, s))
        nodes.add((c, e))
    trans = []
    for t in sel.tolist():
        i, j = int(table.a[t]), int(table.b[t])
        u, v = (int(clip_index[i]), i), (int(clip_index[j]), j + 1)
        nodes.update((u, v))
        trans.append((u, v, {"D": float(table.D[t]), "lin": float(table.lin[t]), "ang": float(table.ang[t])}))
    g = nx.DiGraph()
    ordered = sorted(nodes)
    g.add_nodes_from(ordered)
    for u, v in zip(ordered[:-1], ordered[1:], strict=False):
        if u[0] == v[0]:
            g.add_edge(u, v, kind="segment")
    for u, v, attrs in trans:
        g.add_edge(u, v, kind="transition", **attrs)
    comps = [c for c in nx.strongly_connected_components(g) if len(c) > 1 or any(g.has_edge(n, n) for n in c)]
    # The largest; ties go to the component holding the earliest node, as in build_graph.
    best = min(comps, key=lambda c: (-len(c), min(c))) if comps else set()
    return g.subgraph(best).copy()
