"""mgcore.pipeline: options checked as a whole where they enter, each stage computed once, the same numbers as the
stages chained by hand, and one cache entry for the CLI and the API."""

from __future__ import annotations

import numpy as np
import pytest

import mgcore
from mgcore import pipeline
from mgcore.base.resources import default_data_dir
from mgcore.base.validate import ValidationError


@pytest.mark.parametrize("fields, option", [
    ({"fps": -1}, "--fps"), ({"fps": float("nan")}, "--fps"), ({"mass_kg": 0}, "--mass"),
    ({"scale": -2.0}, "--scale"), ({"window": 1}, "--window"), ({"trim": "sometimes"}, "--trim"),
    ({"weights": "heavy"}, "--weights"), ({"momentum_pairing": "x"}, "--momentum-pairing"),
    ({"max_memory_bytes": 0}, "--max-memory"), ({"body_table": "robot"}, "--body"),
    ({"filter_hz": -1}, "--filter-hz"), ({"filter_hz": "fast"}, "--filter-hz"),
])
def test_options_are_checked_as_a_whole_before_anything_is_read(fields, option, tmp_path):
    missing = tmp_path / "not-there"   # the options are checked first: the missing path is never looked at
    with pytest.raises(ValidationError, match=option) as e:
        pipeline.open(missing, **fields)
    assert "\n" not in str(e.value)


def test_a_missing_path_and_an_unknown_field():
    with pytest.raises(ValidationError, match="no such file or folder"):
        pipeline.open("/nonexistent/clips")
    with pytest.raises(TypeError, match="mgcore.open"):
        pipeline.open(None, frames_per_second=30)


def test_open_reads_nothing_until_a_stage_needs_it(tmp_path):
    pipe = pipeline.open(None, cache_dir=tmp_path)
    assert pipe.path == default_data_dir() and not pipe.loaded
    assert pipe.options.fps == 30.0 and pipe.options.cache_dir == tmp_path
    pipe.group()
    assert pipe.loaded


def test_each_stage_is_computed_once_per_group(tmp_path):
    pipe = mgcore.open(None, cache_dir=tmp_path)
    group = pipe.group()
    assert pipe.group() is group
    assert pipe.body(group) is pipe.body(group)
    assert pipe.momentum(group) is pipe.momentum(group)
    db = pipe.database(group)
    assert pipe.database(group) is db and pipe.cache_hits[int(group.id)] is False
    g1 = pipe.graph(group, "hybrid", 0.015, 50.0, 7.5)
    assert pipe.graph(group, "hybrid", 0.015, 50.0, 7.5) is g1
    assert pipe.graph(group, "pointcloud", 0.01) is not g1
    # A second pipeline on the same data finds the first one's database in the cache
    again = mgcore.open(None, cache_dir=tmp_path)
    again.database(again.group())
    assert again.cache_hits[int(group.id)] is True


def test_graphs_kept_are_bounded(tmp_path):
    pipe = mgcore.open(None, use_cache=False)
    group = pipe.group()
    first = pipe.graph(group, "pointcloud", 0.001)
    for i in range(pipeline.GRAPHS_KEPT):
        pipe.graph(group, "pointcloud", 0.002 + 0.001 * i)
    assert len(pipe._graphs) == pipeline.GRAPHS_KEPT
    assert pipe.graph(group, "pointcloud", 0.001) is not first   # the oldest was let go, and is rebuilt


def test_the_pipeline_equals_the_stages_chained_by_hand():
    """The same candidate tables bit for bit and the same walk for the same seed."""
    pipe = mgcore.open(None, use_cache=False)
    group = pipe.group()
    graph = pipe.graph(group, "hybrid", 0.015, 50.0, 7.5)
    frames = pipe.walker(graph, seed=3).take_seconds(5)

    result = mgcore.load_motions(default_data_dir(), fps=30)
    g = result.select_group()
    body = mgcore.build_body(g.skeleton, mass_kg=75.0)
    db = mgcore.build_database(g, mgcore.compute_momentum(g, body), body=body)
    for kind, table in pipe.database(group).candidates.items():
        for name in ("a", "b", "D", "theta", "x0", "z0", "lin", "ang", "force", "torque"):
            np.testing.assert_array_equal(getattr(table, name), getattr(db.candidates[kind], name))
    by_hand = mgcore.Walker(mgcore.build_graph(db, g, "hybrid", 0.015, 50.0, 7.5), seed=3).take_seconds(5)
    np.testing.assert_array_equal(frames.root_pos_m, by_hand.root_pos_m)
    np.testing.assert_array_equal(frames.local_quat, by_hand.local_quat)


def test_bad_thresholds_are_one_line():
    pipe = mgcore.open(None, use_cache=False)
    with pytest.raises(ValidationError, match="--pc"):
        pipe.graph(pipe.group(), "pointcloud", pc=float("nan"))
    with pytest.raises(ValidationError, match="no such skeleton group"):
        pipe.group(7)


def test_cli_and_api_share_one_cache_entry(tmp_path, capsys):
    """`mg build` after the API built a database finds it: one key for the same data and options."""
    from mgcore.cli import main

    pipe = mgcore.open(None, cache_dir=tmp_path)
    pipe.database(pipe.group())
    assert main(["build", "--cache", str(tmp_path), "--json"]) == 0
    import json

    info = json.loads(capsys.readouterr().out)
    assert info["groups"][0]["cached"] is True
    assert len(list(tmp_path.glob("db-*.json"))) == 1


def test_an_unchanged_folder_loads_its_databases_without_reading_a_clip(tmp_path):
    pipe = mgcore.open(None, cache_dir=tmp_path)
    pipe.databases()
    warm = mgcore.open(None, cache_dir=tmp_path)
    dbs, info = warm.databases()
    assert info["cached"] and not warm.loaded and len(dbs) == 1


def test_the_filter_is_a_pipeline_option_and_part_of_the_cache_key(tmp_path):
    """--filter-hz reaches load_motions through Options and goes into the database parameters (the cache key)."""
    on, off = pipeline.open(None, cache_dir=tmp_path), pipeline.open(None, cache_dir=tmp_path, filter_hz=0)
    assert on.options.filter_hz == 6.0 and pipeline.open(None, filter_hz="AUTO").options.filter_hz == "auto"
    assert on.options.database_params().load["filter_hz"] == 6.0 and off.options.load_kwargs()["filter_hz"] == 0.0
    g_on, g_off = on.group(), off.group()
    assert g_on.load_options["filter_hz"] == 6.0 and g_off.filtered_pos_m is None
    assert not (on.momentum(g_on).linear == off.momentum(g_off).linear).all()


def test_matching_features_are_kept_per_weight_and_bounded():
    from mgcore.synthesis.features import FeatureWeights

    pipe = mgcore.open(None, use_cache=False)
    group = pipe.group()
    first = pipe.features(group, FeatureWeights(momentum=0.25))
    assert pipe.features(group, FeatureWeights(momentum=0.25)) is first
    for w in (0.5, 1.0, 2.0):
        pipe.features(group, FeatureWeights(momentum=w))
    assert len(pipe._features) == pipeline.FEATURES_KEPT
    assert pipe.features(group, FeatureWeights(momentum=0.25)) is not first   # the oldest was let go, and is rebuilt
