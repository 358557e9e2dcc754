"""Export distance databases to the report's SQLite schema (for interoperability with the original framework).

Tables (as in the report's Figures 2 and 3):
- `animations(id, filename, max_timekey)`: one row per clip, ids from 1; max_timekey = the last frame's time (s).
- `transitions(from_anim_id, to_anim_id, from_timekey, to_timekey, distance, linearMomentumDistance,
  angularMomentumDistance, world_rotation, translation_x, translation_z)`: one row per pair (A_i → B_j), timekeys in
  seconds from the clip start, distance = D (m²), world_rotation = θ (rad), translations x0, z0 (m).

Rows are the candidates (the union of the pointcloud and momentum candidates) by default, or every valid pair
(recomputed block by block from the database's per-frame inputs). The momentum distances follow the database's
`momentum_pairing` (corresponding frames by default, or the report's endpoints).
Written with stdlib sqlite3, batched inserts in one transaction, into a temp file renamed over the target.
"""

from __future__ import annotations

import os
import sqlite3
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

from mgcore.base.atomic import atomic_path
from mgcore.database.distance import FIELDS, GroupDatabase

SCHEMA = """
CREATE TABLE animations (id INTEGER PRIMARY KEY, filename TEXT NOT NULL, max_timekey REAL NOT NULL);
CREATE TABLE transitions (
    from_anim_id INTEGER NOT NULL REFERENCES animations(id),
    to_anim_id INTEGER NOT NULL REFERENCES animations(id),
    from_timekey REAL NOT NULL,
    to_timekey REAL NOT NULL,
    distance REAL NOT NULL,
    linearMomentumDistance REAL NOT NULL,
    angularMomentumDistance REAL NOT NULL,
    world_rotation REAL NOT NULL,
    translation_x REAL NOT NULL,
    translation_z REAL NOT NULL
);
"""
BATCH_ROWS = 100_000
ROW_BLOCK = 256  # rows of the dense matrix per batch when exporting every pair


def candidate_pairs(db: GroupDatabase) -> dict[str, np.ndarray]:
    """The union of the pointcloud and momentum candidates, each pair once, sorted by (a, b)."""
    tabs = [t for t in db.candidates.values() if len(t)]
    if not tabs:
        return {"a": np.zeros(0, np.int64), "b": np.zeros(0, np.int64), **{f: np.zeros(0) for f in FIELDS}}
    cols = {name: np.concatenate([t.arrays()[name] for t in tabs]) for name in ("a", "b", *FIELDS)}
    code = cols["a"] * (db.n_frames + 1) + cols["b"]
    _, first = np.unique(code, return_index=True)  # sorted by code, i.e. by (a, b)
    return {name: v[first] for name, v in cols.items()}


def _all_pairs(db: GroupDatabase, block_fields: Callable | None) -> Iterator[dict[str, np.ndarray]]:
    """Every valid pair, ROW_BLOCK rows at a time: from `block_fields(i0, i1)` if given, else the database's
    dense fields (`GroupDatabase.fields`: kept matrices, or recomputed on demand from its per-frame inputs)."""
    n = db.n_frames
    if block_fields is None and db.dense is None and db.frame_inputs is None:
        raise ValueError("this database has neither dense fields nor per-frame inputs; exporting every pair "
                         "needs block_fields to recompute rows")
    for i0 in range(0, n, ROW_BLOCK):
        i1 = min(i0 + ROW_BLOCK, n)
        fields = block_fields(i0, i1) if block_fields is not None else db.fields((i0, i1), (0, n))
        rr, cc = np.nonzero(np.isfinite(fields["D"]))
        yield {"a": rr + i0, "b": cc, **{f: fields[f][rr, cc].astype(np.float64) for f in FIELDS}}


def _rows(chunk: dict[str, np.ndarray], group, anim_base: int) -> Iterator[tuple]:
    """SQL rows for a chunk of pairs (vectorised; zip only hands the columns to sqlite)."""
    clip = np.asarray(group.clip_index)
    start = np.asarray(group.clip_ranges)[:, 0]
    a, b = chunk["a"], chunk["b"]
    ca, cb = clip[a], clip[b]
    dt = 1.0 / float(group.fps)
    cols = [
        (ca + anim_base).tolist(), (cb + anim_base).tolist(),
        ((a - start[ca]) * dt).tolist(), ((b - start[cb]) * dt).tolist(),
        chunk["D"].tolist(), chunk["lin"].tolist(), chunk["ang"].tolist(),
        chunk["theta"].tolist(), chunk["x0"].tolist(), chunk["z0"].tolist(),
    ]
    return zip(*cols)


def export_sqlite(out_path: str | os.PathLike, groups, dbs: list[GroupDatabase], *, all_pairs: bool = False,
                  block_fields: list[Callable] | None = None) -> dict:
    """Write `groups` (MotionGroups) and their databases to `out_path` atomically; returns row counts.

    `block_fields[g](i0, i1)` (optional) recomputes rows i0..i1 of group g's fields for `all_pairs` when the
    database kept no dense matrices (e.g. `lambda i0, i1: compute_block(inp, (i0, i1), (0, n))`).
    """
    out_path = Path(out_path)
    n_anim = 0
    n_rows = 0
    with atomic_path(out_path) as tmp:
        con = sqlite3.connect(tmp, isolation_level=None)
        try:
            con.execute("PRAGMA journal_mode = OFF")
            con.execute("PRAGMA synchronous = OFF")
            con.execute("BEGIN")
            for statement in SCHEMA.split(";"):
                if statement.strip():
                    con.execute(statement)
            anim_base = 1
            for gi, (group, db) in enumerate(zip(groups, dbs)):
                if db.n_frames != group.n_frames:
                    raise ValueError(f"database of group {group.id} has {db.n_frames} frames, the group "
                                     f"{group.n_frames}")
                anim = []
                for c in range(group.n_clips):
                    s, e = (int(x) for x in group.clip_ranges[c])
                    anim.append((anim_base + c, str(group.clip_files[c]), (e - s - 1) / float(group.fps)))
                con.executemany("INSERT INTO animations VALUES (?, ?, ?)", anim)
                n_anim += len(anim)
                chunks = (_all_pairs(db, block_fields[gi] if block_fields else None) if all_pairs
                          else iter([candidate_pairs(db)]))
                for chunk in chunks:
                    for s in range(0, len(chunk["a"]), BATCH_ROWS):
                        part = {k: v[s:s + BATCH_ROWS] for k, v in chunk.items()}
                        con.executemany("INSERT INTO transitions VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                                        _rows(part, group, anim_base))
                        n_rows += len(part["a"])
                anim_base += group.n_clips
            con.execute("COMMIT")
        finally:
            con.close()
    return {"path": str(out_path), "animations": n_anim, "transitions": n_rows, "all": bool(all_pairs)}
