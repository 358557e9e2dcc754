"""mgcore.database.sqlite_export and `mg export-sqlite`: the report's schema, candidates or every pair, atomic writes;
`mg distance` prints one pair."""

from __future__ import annotations

import argparse
import json
import sqlite3

import numpy as np
import pytest

from mgcore.database.distance import FIELDS, build_database, compute_block, prepare_kernel
from mgcore.database.sqlite_export import candidate_pairs, export_sqlite


@pytest.fixture(scope="module")
def group_and_db(games105_30fps):
    from mgcore.physics.body import build_body, compute_momentum

    mom = compute_momentum(games105_30fps, build_body(games105_30fps.skeleton))
    return games105_30fps, mom, build_database(games105_30fps, mom, dense=True)


def columns(con, table):
    return [r[1] for r in con.execute(f"PRAGMA table_info({table})")]


def test_schema_and_candidate_rows(group_and_db, tmp_path):
    g, _, db = group_and_db
    out = tmp_path / "db.sqlite"
    info = export_sqlite(out, [g], [db])
    con = sqlite3.connect(out)
    assert columns(con, "animations") == ["id", "filename", "max_timekey"]
    assert columns(con, "transitions") == ["from_anim_id", "to_anim_id", "from_timekey", "to_timekey", "distance",
                                           "linearMomentumDistance", "angularMomentumDistance", "world_rotation",
                                           "translation_x", "translation_z"]
    anim = con.execute("SELECT id, filename, max_timekey FROM animations ORDER BY id").fetchall()
    assert [a[0] for a in anim] == list(range(1, g.n_clips + 1))
    lengths = g.clip_ranges[:, 1] - g.clip_ranges[:, 0]
    np.testing.assert_allclose([a[2] for a in anim], (lengths - 1) / g.fps)
    cand = candidate_pairs(db)
    pc = db.candidates["pointcloud"]
    assert len(pc) <= len(cand["a"]) <= len(pc) + len(db.candidates["momentum"])
    assert info["transitions"] == len(cand["a"]) == con.execute("SELECT COUNT(*) FROM transitions").fetchone()[0]
    rows = np.array(con.execute("SELECT * FROM transitions").fetchall())
    i, j = cand["a"], cand["b"]
    ci, cj = g.clip_index[i], g.clip_index[j]
    np.testing.assert_array_equal(rows[:, 0], ci + 1)
    np.testing.assert_array_equal(rows[:, 1], cj + 1)
    np.testing.assert_allclose(rows[:, 2], (i - g.clip_ranges[ci, 0]) / g.fps)
    np.testing.assert_allclose(rows[:, 3], (j - g.clip_ranges[cj, 0]) / g.fps)
    for col, f in zip(range(4, 10), ("D", "lin", "ang", "theta", "x0", "z0")):
        np.testing.assert_allclose(rows[:, col], db.dense[f][i, j].astype(np.float64), rtol=1e-6, atol=1e-6)
    con.close()
    assert [p.name for p in tmp_path.iterdir()] == ["db.sqlite"]  # no temp file left


def test_all_pairs_from_dense_and_recomputed(group_and_db, tmp_path):
    g, mom, db = group_and_db
    n_valid = int(np.isfinite(db.dense["D"]).sum())
    info = export_sqlite(tmp_path / "all.db", [g], [db], all_pairs=True)
    assert info["transitions"] == n_valid
    # A candidates-only database exports every pair by recomputing row blocks from its per-frame inputs (or from
    # block_fields): same rows.
    inp = prepare_kernel(g.world_pos_m[:, g.joint_mask], np.ones(int(g.joint_mask.sum())), g.clip_ranges, db.window,
                         mom.linear, mom.angular)
    sparse = type(db)(**{**db.__dict__, "dense": None, "_kernel_inputs": None})
    export_sqlite(tmp_path / "all2.db", [g], [sparse], all_pairs=True)
    export_sqlite(tmp_path / "all3.db", [g], [type(db)(**{**sparse.__dict__, "frame_inputs": None})], all_pairs=True,
                  block_fields=[lambda i0, i1: compute_block(inp, (i0, i1), (0, inp.n_frames))])
    with pytest.raises(ValueError):
        export_sqlite(tmp_path / "x.db", [g], [type(db)(**{**sparse.__dict__, "frame_inputs": None})], all_pairs=True)
    assert not (tmp_path / "x.db").exists()
    q = "SELECT * FROM transitions ORDER BY from_anim_id, from_timekey, to_anim_id, to_timekey"
    a = np.array(sqlite3.connect(tmp_path / "all.db").execute(q).fetchall())
    assert a.shape == (n_valid, 10)
    for other in ("all2.db", "all3.db"):
        b = np.array(sqlite3.connect(tmp_path / other).execute(q).fetchall())
        np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-4)
    assert set(FIELDS) == {"D", "theta", "x0", "z0", "lin", "ang", "force", "torque"}


def make_parser():
    from mgcore.cli import build, distance, export_sqlite

    parser = argparse.ArgumentParser(prog="mg")
    sub = parser.add_subparsers(dest="command")
    for mod in (build, distance, export_sqlite):
        mod.register(sub)
    return parser


def test_cli_export_sqlite(shared_bvh, tmp_path, capsys):
    args = make_parser().parse_args(["export-sqlite", str(shared_bvh / "games105"), str(tmp_path / "o.db"),
                                     "--cache", str(tmp_path / "c"), "--json"])
    assert args.func(args) == 0
    info = json.loads(capsys.readouterr().out)
    con = sqlite3.connect(tmp_path / "o.db")
    assert info["transitions"] == con.execute("SELECT COUNT(*) FROM transitions").fetchone()[0] > 0
    assert info["animations"] == 6


def test_cli_distance_matches_database(shared_bvh, group_and_db, tmp_path, capsys):
    from mgcore.cli.common import CLIError

    g, _, db = group_and_db
    c = 1
    start = int(g.clip_ranges[c, 0])
    name = g.clip_names[c]
    args = make_parser().parse_args(["distance", str(shared_bvh / "games105"), "--a", f"{name}:3",
                                     "--b", f"{g.clip_names[0]}:15", "--json"])
    assert args.func(args) == 0
    out = json.loads(capsys.readouterr().out)
    i, j = start + 3, int(g.clip_ranges[0, 0]) + 15
    assert out["window"] == 10 and out["valid"] and out["scale_to_m"]["a"] == pytest.approx(1.0)
    for key, f in (("D", "D"), ("theta", "theta"), ("x0", "x0"), ("z0", "z0"), ("linear_momentum_distance", "lin"),
                   ("angular_momentum_distance", "ang"), ("force_distance", "force"), ("torque_distance", "torque")):
        assert out[key] == pytest.approx(float(db.dense[f][i, j]), rel=1e-5, abs=1e-6), key
    args = make_parser().parse_args(["distance", str(shared_bvh / "games105"), "--a", f"{name}:3",
                                     "--b", f"{name}:2", "--json"])
    assert args.func(args) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["valid"] is False and out["D"] is None
    bad = make_parser().parse_args(["distance", str(shared_bvh / "games105"), "--a", "nope:1", "--b", f"{name}:20"])
    with pytest.raises(CLIError):
        bad.func(bad)


def test_cli_export_sqlite_onto_a_full_disk_is_one_line(tmp_path, monkeypatch, capsys):
    """Issue 24: SQLite's "database or disk is full" is one line naming OUT.db, and no temp file is left."""
    from pathlib import Path

    from mgcore.cli import main
    from mgcore.database import sqlite_export

    real_connect = sqlite3.connect

    class FullDisk:
        def __init__(self, path, **kw):
            self.con = real_connect(path, **kw)

        def execute(self, *a):
            return self.con.execute(*a)

        def executemany(self, *a):
            raise sqlite3.OperationalError("database or disk is full")

        def close(self):
            self.con.close()

    monkeypatch.setattr(sqlite_export.sqlite3, "connect", FullDisk)
    tiny = Path(__file__).resolve().parents[1] / "fixtures" / "good" / "tiny.bvh"
    out = tmp_path / "out" / "x.db"
    out.parent.mkdir()
    rc = main(["export-sqlite", str(tiny), str(out), "--all", "--cache", str(tmp_path / "cache"), "--json"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and err == f"mg export-sqlite: error: {out}: cannot write (database or disk is full)"
    assert list(out.parent.iterdir()) == []
