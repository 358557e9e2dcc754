"""mgcore.database.cache: keyed by file bytes and parameters, atomic, corrupt/truncated entries rebuilt, small entries
(candidates + per-frame inputs, dense fields on demand); `mg build`."""

from __future__ import annotations

import argparse
import json
import shutil

import numpy as np
import pytest

from mgcore.database.cache import (
    DatabaseParams,
    build_folder,
    cache_root,
    group_key,
    load_database,
    load_or_build,
)
from mgcore.database.distance import CANDIDATE_KINDS, FIELDS


@pytest.fixture()
def clips(shared_bvh, tmp_path):
    """A private copy of the games105 clips (so tests may change a file)."""
    dst = tmp_path / "clips"
    shutil.copytree(shared_bvh / "games105", dst)
    return dst


def load(path, fps=30):
    from mgcore.motion.dataset import load_motions

    return load_motions(path, fps=fps)


def same_db(a, b):
    assert a.window == b.window and a.n_frames == b.n_frames and a.mode == b.mode
    assert a.momentum_pairing == b.momentum_pairing
    for kind in CANDIDATE_KINDS:
        for name, col in a.candidates[kind].arrays().items():
            assert np.array_equal(col, b.candidates[kind].arrays()[name], equal_nan=True), (kind, name)
    for name in ("positions_m", "weights", "vectors"):
        assert np.array_equal(getattr(a.frame_inputs, name), getattr(b.frame_inputs, name), equal_nan=True)


def test_second_run_is_cached_and_identical(clips, tmp_path):
    res = load(clips)
    cache = tmp_path / "cache"
    dbs1, info1 = load_or_build(res, cache_dir=cache)
    assert not info1["cached"] and info1["groups"][0]["cached"] is False
    dbs2, info2 = load_or_build(res, cache_dir=cache)
    assert info2["cached"] and info2["pairs"] == info1["pairs"] == res.groups[0].n_frames ** 2
    same_db(dbs1[0], dbs2[0])
    # Dense fields of a cached database, on demand from its stored per-frame inputs, equal the fresh ones.
    n = dbs1[0].n_frames
    fresh, cached = dbs1[0].fields((0, 90), (0, n)), dbs2[0].fields((0, 90), (0, n))
    for f in FIELDS:
        assert np.array_equal(fresh[f], cached[f], equal_nan=True), f


def test_entries_are_small_and_cheaper_to_write_than_to_build(clips, tmp_path):
    """Candidates (int32, float32) and per-frame inputs only: a few hundred bytes per frame, not 32 per pair."""
    import time

    from mgcore.database.cache import save_database

    res = load(clips)
    dbs, _ = load_or_build(res, cache_dir=tmp_path / "a")
    db = dbs[0]
    size = sum(p.stat().st_size for p in (tmp_path / "a").glob("db-*"))
    dense_size = 4 * 8 * db.n_pairs
    assert size < 0.1 * dense_size, (size, dense_size)
    t0 = time.perf_counter()
    save_database(tmp_path / "b", "0" * 32, db)
    assert time.perf_counter() - t0 < max(db.seconds, 0.05)


def test_key_changes_with_parameters_and_file_bytes(clips, tmp_path):
    res = load(clips)
    g = res.groups[0]
    base = group_key(g, DatabaseParams())
    assert group_key(g, DatabaseParams()) == base
    for change in ({"window": 7}, {"weights": "mass"}, {"mass_kg": 80.0}, {"body_table": "female"},
                   {"momentum_method": "report"}, {"caps": {"D": 0.2, "lin": 150.0, "ang": 30.0}},
                   {"max_memory_bytes": 1e5}, {"momentum_pairing": "endpoints"}, {"load": {"trim": "none"}}):
        assert group_key(g, DatabaseParams(**change)) != base, change
    victim = sorted(clips.glob("*.bvh"))[0]
    text = victim.read_text().splitlines()
    text[-1] = " ".join(f"{float(v) + 0.5:.6f}" for v in text[-1].split())  # nudge the last frame
    victim.write_text("\n".join(text) + "\n")
    assert group_key(load(clips).groups[0], DatabaseParams()) != base


def test_changed_file_rebuilds(clips, tmp_path):
    cache = tmp_path / "cache"
    _, info = build_folder(clips, cache_dir=cache)
    assert not info["cached"]
    _, info = build_folder(clips, cache_dir=cache, load=lambda: pytest.fail("an unchanged folder must not load"))
    assert info["cached"]
    victim = sorted(clips.glob("*.bvh"))[1]
    victim.write_bytes(victim.read_bytes() + b"\n")  # same motion, different bytes
    _, info = build_folder(clips, cache_dir=cache)
    assert not info["cached"]
    _, info = build_folder(clips, cache_dir=cache, params=DatabaseParams(window=6))
    assert not info["cached"] and info["groups"][0]["window"] == 6


@pytest.mark.parametrize("damage", ["truncate", "flip", "manifest", "delete_data"])
def test_corrupt_entries_are_detected_and_rebuilt(clips, tmp_path, damage):
    res = load(clips)
    cache = tmp_path / "cache"
    dbs, info = load_or_build(res, cache_dir=cache)
    key = info["keys"][0]
    data, manifest = cache / f"db-{key}.bin", cache / f"db-{key}.json"
    if damage == "truncate":
        data.write_bytes(data.read_bytes()[: data.stat().st_size // 2])
    elif damage == "flip":
        raw = bytearray(data.read_bytes())
        raw[len(raw) // 3] ^= 0xFF
        data.write_bytes(bytes(raw))
    elif damage == "manifest":
        manifest.write_text(manifest.read_text()[:40])
    else:
        data.unlink()
    warnings = []
    dbs2, info2 = load_or_build(res, cache_dir=cache, warn=warnings.append)
    assert not info2["cached"] and len(warnings) == 1 and "rebuilding" in warnings[0]
    same_db(dbs[0], dbs2[0])
    dbs3, info3 = load_or_build(res, cache_dir=cache, warn=warnings.append)
    assert info3["cached"] and len(warnings) == 1
    assert not list(cache.glob("*.tmp"))


@pytest.mark.parametrize("pairing", ["corresponding", "endpoints"])
def test_candidates_only_entries_round_trip(clips, tmp_path, pairing):
    res = load(clips)
    params = DatabaseParams(max_memory_bytes=4e6, momentum_pairing=pairing)  # small tiles, room for every candidate
    dbs, _ = load_or_build(res, params, cache_dir=tmp_path)
    assert dbs[0].dense is None
    manifest = json.loads(next(tmp_path.glob("db-*.json")).read_text())
    assert manifest["mode"] == "candidates" and manifest["caps"] == {"D": 0.1, "lin": 150.0, "ang": 30.0}
    assert manifest["momentum_pairing"] == pairing
    same_db(dbs[0], load_database(tmp_path, manifest["key"]))


def test_bad_pairing_is_refused():
    with pytest.raises(ValueError, match="momentum_pairing"):
        DatabaseParams(momentum_pairing="middle")


def test_cache_root_precedence(tmp_path, monkeypatch):
    monkeypatch.setenv("MG_CACHE_DIR", str(tmp_path / "env"))
    assert cache_root(tmp_path / "arg") == tmp_path / "arg"
    assert cache_root(None) == tmp_path / "env"
    monkeypatch.delenv("MG_CACHE_DIR")
    import platformdirs

    assert str(cache_root(None)).startswith(platformdirs.user_cache_dir("mg", appauthor=False))


def run_cli(argv, capsys):
    from mgcore.cli import build as build_cli

    parser = argparse.ArgumentParser(prog="mg")
    sub = parser.add_subparsers(dest="command")
    build_cli.register(sub)
    args = parser.parse_args(argv)
    assert args.func(args) == 0
    return capsys.readouterr().out


def test_mg_build_json(clips, tmp_path, capsys):
    argv = ["build", str(clips), "--cache", str(tmp_path / "c"), "--json"]
    out = json.loads(run_cli(argv, capsys))
    assert set(out) >= {"groups", "pairs", "seconds", "pairs_per_s", "cache_path", "cached"}
    assert out["cached"] is False and out["pairs_per_s"] > 0
    assert {"frames", "pairs", "seconds"} <= set(out["groups"][0])
    assert out["cache_path"] == str(tmp_path / "c")
    again = json.loads(run_cli(argv, capsys))
    assert again["cached"] is True and again["pairs"] == out["pairs"]
    text = run_cli(["build", str(clips), "--cache", str(tmp_path / "c"), "--window", "5"], capsys)
    assert "window 5" in text


def test_a_changed_filter_rebuilds(clips, tmp_path):
    """The low-pass of what is differentiated (mgcore.motion.filtering) is part of the key: through the group's load
    options and through the parameters, so `mg build --filter-hz 8` after a 6 Hz build rebuilds, and the stored
    momenta are the filtered ones."""
    from mgcore.motion.dataset import load_motions
    from mgcore.physics.body import build_body, compute_momentum

    cache = tmp_path / "cache"
    keys = set()
    for fh in (6.0, 8.0, 0.0, "auto"):
        res = load_motions(clips, fps=30, filter_hz=fh)
        g = res.groups[0]
        keys.add(group_key(g, DatabaseParams()))
        params = DatabaseParams(load={"filter_hz": fh})
        dbs, info = load_or_build(res, params, cache_dir=cache)
        assert not info["cached"], fh
        mom = compute_momentum(g, build_body(g.skeleton))
        np.testing.assert_array_equal(dbs[0].frame_inputs.vectors[0], mom.linear)
        _, again = load_or_build(res, params, cache_dir=cache)
        assert again["cached"], fh
    assert len(keys) == 4
    folder_cache = tmp_path / "folder-cache"
    _, info = build_folder(clips, DatabaseParams(load={"filter_hz": 6.0}), cache_dir=folder_cache)
    assert not info["cached"]
    _, info = build_folder(clips, DatabaseParams(load={"filter_hz": 8.0}), cache_dir=folder_cache)
    assert not info["cached"]  # another filter: rebuilt, not served from the 6 Hz entry
    _, info = build_folder(clips, DatabaseParams(load={"filter_hz": 8.0}), cache_dir=folder_cache,
                           load=lambda: pytest.fail("an unchanged folder and filter must not load"))
    assert info["cached"]
def test_the_cli_and_the_api_share_one_cache_entry(tmp_path):
    """Issue 24: `mg build` (which passes the loader's options) and `load_or_build([group])` (which leaves them
    out) key the same data with the same fps and window alike."""
    from mgcore.cli import build_parser
    from mgcore.cli.common import options_from_args
    from mgcore.database.cache import DatabaseParams, group_key
    from mgcore.motion.dataset import load_motions
    from tests.conftest import FIXTURES

    group = load_motions(FIXTURES / "good" / "tiny.bvh").groups[0]
    args = build_parser().parse_args(["build", str(FIXTURES / "good" / "tiny.bvh")])
    cli = options_from_args(args).checked().database_params()
    assert cli.load and group_key(group, cli) == group_key(group, DatabaseParams())
    assert group_key(group, DatabaseParams(load={"trim": "none"})) != group_key(group, DatabaseParams())
