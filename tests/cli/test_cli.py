"""The `mg` command: every subcommand is registered, errors are one line, and `mg info` reports what the issue asks."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from mgcore.cli import COMMANDS, build_parser, main


def run_mg(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "mgcore.cli", *args], capture_output=True, text=True, timeout=300)


def test_every_subcommand_is_registered():
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    assert sorted(sub.choices) == sorted(c.replace("_", "-") for c in COMMANDS)


def test_import_mgcore_pulls_in_no_gl():
    code = ("import sys, mgcore, mgcore.motion.dataset, mgcore.physics.body, mgcore.cli; mgcore.cli.build_parser(); "
            "bad = [m for m in ('moderngl', 'glfw', 'imgui_bundle', 'glcontext') if m in sys.modules]; print(bad)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_help_for_each_subcommand():
    for name in COMMANDS:
        with pytest.raises(SystemExit) as info:
            main([name.replace("_", "-"), "--help"])
        assert info.value.code == 0


def test_missing_folder_is_a_one_line_error(tmp_path):
    res = run_mg("info", str(tmp_path / "nope"))
    assert res.returncode == 2
    assert res.stderr.strip().count("\n") == 0 and "no such file or folder" in res.stderr
    assert "Traceback" not in res.stderr


def test_empty_folder_is_a_clear_error(tmp_path):
    res = run_mg("info", str(tmp_path))
    assert res.returncode == 2 and "no loadable BVH clip" in res.stderr and "Traceback" not in res.stderr


@pytest.mark.parametrize("dataset, n_clips, scale", [("games105", 6, 1.0), ("cmu131", 3, 0.056444)])
def test_info_json_on_real_data(shared_bvh, dataset, n_clips, scale):
    # One data set per run: ../shared/data/bvh grows (it holds cmu-walks too), so nothing counts the whole folder.
    res = run_mg("info", str(shared_bvh / dataset), "--json")
    assert res.returncode == 0, res.stderr
    info = json.loads(res.stdout)
    assert set(info) >= {"clips", "groups", "body", "errors"}
    keys = {"name", "file", "frames", "fps", "native_fps", "duration_s", "group", "scale_to_m", "height_m",
            "mean_speed_m_s", "mean_linear_momentum", "mean_angular_momentum"}
    assert len(info["clips"]) == n_clips and all(keys <= set(c) for c in info["clips"])
    assert len(info["groups"]) == 1 and all({"id", "joints", "clips"} <= set(g) for g in info["groups"])
    assert info["body"]["mass_kg"] == 75.0 and info["body"]["segments"]
    assert info["errors"] == []
    # cmu131 is in CMU units (0.056444 m): it must come out an adult's height, games105 in metres as is.
    for c in info["clips"]:
        assert 1.6 <= c["height_m"] <= 1.8, c
        assert c["scale_to_m"] == scale
    if dataset == "games105":
        # A walking clip: mean |p| is within 10% of mass × mean root horizontal speed.
        walk = next(c for c in info["clips"] if c["name"].endswith("walkF"))
        assert walk["mean_linear_momentum"] == pytest.approx(75.0 * walk["mean_speed_m_s"], rel=0.10)


def test_info_reports_bad_files_and_keeps_good_ones(tmp_path, shared_bvh):
    (tmp_path / "good.bvh").write_bytes((shared_bvh / "games105" / "walkF.bvh").read_bytes())
    (tmp_path / "bad.bvh").write_text("HIERARCHY\nROOT Hips\n{\n")
    res = run_mg("info", str(tmp_path), "--json")
    assert res.returncode == 0, res.stderr
    info = json.loads(res.stdout)
    assert [c["name"] for c in info["clips"]] == ["good"]
    assert len(info["errors"]) == 1 and "bad.bvh" in info["errors"][0]["message"]


# ---------------------------------------------------------------------------------------------------------------
# Issue 13: every bad input or output answers one clear line (docs/errors.md lists them)


def one_error_line(res: subprocess.CompletedProcess, *needles: str) -> str:
    assert res.returncode == 2, (res.returncode, res.stdout[-500:], res.stderr[-2000:])
    err = res.stderr.strip()
    assert "Traceback" not in err and err.count("\n") == 0, err
    assert err.startswith("mg ") and ": error: " in err, err
    for n in needles:
        assert n in err, (n, err)
    return err


@pytest.fixture(scope="module")
def one_clip(tmp_path_factory):
    """A folder with one built-in clip: enough for the checks that need loaded data, fast to build."""
    from mgcore.base.resources import default_data_dir

    folder = tmp_path_factory.mktemp("one_clip")
    (folder / "idle.bvh").write_bytes((default_data_dir() / "idle.bvh").read_bytes())
    return folder


def test_version():
    import mgcore

    res = run_mg("--version")
    assert res.returncode == 0 and res.stdout.strip() == f"mg {mgcore.__version__}"


def test_export_sqlite_never_takes_a_bvh_as_the_output(one_clip):
    clip = one_clip / "idle.bvh"
    before = clip.read_bytes()
    one_error_line(run_mg("export-sqlite", str(clip)), "is data, not the output")
    one_error_line(run_mg("export-sqlite", str(one_clip), str(clip), "--force"), "never replaces input data")
    one_error_line(run_mg("export-sqlite", str(one_clip), str(one_clip)), "is a folder")
    assert clip.read_bytes() == before


@pytest.mark.parametrize("command", ["walk", "record", "view", "sweep"])
def test_negative_seed(command, tmp_path):
    extra = ["--out", str(tmp_path / "o")] if command in ("record", "sweep") else []
    one_error_line(run_mg(command, "--seed", "-1", *extra), "--seed", "2**63")


def test_window_that_cannot_fit_in_memory():
    one_error_line(run_mg("build", "--window", "100000"), "--window", "GiB", "lower --window")


def test_window_longer_than_every_clip(one_clip, tmp_path):
    one_error_line(run_mg("build", str(one_clip), "--window", "5000", "--cache", str(tmp_path)), "longest clip")


def test_walk_seconds_bounded():
    one_error_line(run_mg("walk", "--seconds", "1e9"), "--seconds", "3600")
    one_error_line(run_mg("walk", "--seconds", "nan"), "--seconds")


def test_info_fps_bounded():
    one_error_line(run_mg("info", "--fps", "1e6"), "--fps", "1000")


@pytest.mark.parametrize("args, option", [
    (["record", "--lin", "nan", "--out", "OUT"], "--lin"),
    (["view", "--pc", "-1"], "--pc"),
    (["graph", "--ang", "inf"], "--ang"),
    (["walk", "--mode", "pointcloud", "--pc", "-0.001"], "--pc"),
])
def test_thresholds_rejected_the_same_everywhere(args, option, tmp_path):
    args = [str(tmp_path / "o") if a == "OUT" else a for a in args]
    one_error_line(run_mg(*args), option)


def test_unknown_group_is_an_error_listing_the_groups(one_clip, tmp_path):
    for command in ("build", "graph", "info"):
        extra = ["--cache", str(tmp_path)] if command != "info" else []
        one_error_line(run_mg(command, str(one_clip), "--group", "5", *extra), "--group 5", "groups are 0 (")


def test_implausible_scale_needs_force(one_clip):
    one_error_line(run_mg("info", str(one_clip), "--scale", "1000"), "m tall", "--force")
    res = run_mg("info", str(one_clip), "--scale", "1000", "--force", "--json")
    assert res.returncode == 0, res.stderr


def test_broken_pipe_exits_quietly(one_clip, tmp_path):
    env = {**os.environ, "MG_CACHE_DIR": str(tmp_path)}
    proc = subprocess.Popen([sys.executable, "-m", "mgcore.cli", "distance", str(one_clip), "--a", "idle:0",
                             "--b", "idle:30", "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    proc.stdout.close()  # the reader is gone before mg writes: `mg distance ... --json | head -0`
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=300) == 0, err
    assert "Traceback" not in err and "BrokenPipe" not in err and "Exception ignored" not in err, err


def test_unwritable_cache_warns_once(one_clip, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    res = run_mg("build", str(one_clip), "--window", "5", "--cache", str(blocker / "cache"))
    assert res.returncode == 0, res.stderr
    lines = [line for line in res.stderr.splitlines() if line.startswith("mg cache:")]
    assert len(lines) == 1 and "cannot use the cache folder" in lines[0], res.stderr


def test_sweep_out_holding_other_files_is_refused(tmp_path):
    (tmp_path / "thesis.tex").write_text("mine")
    one_error_line(run_mg("sweep", "--out", str(tmp_path), "--force"), "thesis.tex")
    assert (tmp_path / "thesis.tex").read_text() == "mine"


def test_walk_out_never_replaces_other_kinds(tmp_path):
    note = tmp_path / "notes.db"
    import sqlite3

    sqlite3.connect(note).execute("create table t(x)").connection.commit()
    one_error_line(run_mg("walk", "--seconds", "1", "--out", str(note)), "--out", "not a bvh file")


def test_cache_lists_entries_and_clears_only_its_own_files(one_clip, tmp_path):
    cache = tmp_path / "cache"
    assert run_mg("build", str(one_clip), "--window", "5", "--cache", str(cache)).returncode == 0
    (cache / "mine.txt").write_text("not the cache's")
    res = run_mg("cache", "--cache", str(cache), "--json")
    assert res.returncode == 0, res.stderr
    listing = json.loads(res.stdout)
    dbs = [e for e in listing["entries"] if e["kind"] == "database"]
    assert len(dbs) == 1 and dbs[0]["complete"] and dbs[0]["window"] == 5 and dbs[0]["clips"] == 1
    assert Path(dbs[0]["source"]).resolve() == one_clip.resolve()
    folders = [e for e in listing["entries"] if e["kind"] == "folder manifest"]
    assert len(folders) == 1 and Path(folders[0]["source"]).resolve() == one_clip.resolve()
    on_disk = sum(p.stat().st_size for p in cache.iterdir() if p.name != "mine.txt")
    assert listing["bytes"] == on_disk and dbs[0]["bytes"] > 0
    text = run_mg("cache", "--cache", str(cache))
    assert text.returncode == 0 and "database" in text.stdout and str(one_clip) in text.stdout
    res = run_mg("cache", "clear", "--cache", str(cache), "--json")
    assert res.returncode == 0 and json.loads(res.stdout)["bytes"] == on_disk
    assert sorted(p.name for p in cache.iterdir()) == ["mine.txt"]
    assert json.loads(run_mg("cache", "--cache", str(cache), "--json").stdout)["entries"] == []


def test_walk_never_writes_over_an_input_clip(one_clip, tmp_path):
    clip = one_clip / "idle.bvh"
    before = clip.read_bytes()
    one_error_line(run_mg("walk", str(one_clip), "--window", "5", "--seconds", "1", "--out", str(clip),
                          "--cache", str(tmp_path)), "input clips")
    assert clip.read_bytes() == before


def test_recorder_and_viewer_outputs_are_one_line(tmp_path):
    folder = tmp_path / "d"
    folder.mkdir()
    afile = tmp_path / "f.png"
    afile.write_bytes(b"")
    one_error_line(run_mg("record", "--mp4", str(folder), "--out", str(tmp_path / "o"), "--seconds", "0.1"),
                   "--mp4", "is a folder")
    one_error_line(run_mg("record", "--out", str(afile), "--seconds", "0.1"), "--out", "not a folder")
    one_error_line(run_mg("view", "--screenshot", str(folder), "--frames", "1"), "--screenshot", "is a folder")
    one_error_line(run_mg("view", "--stats", str(folder), "--frames", "1"), "--stats", "is a folder")
    if os.path.isdir("/proc/1") and not os.access("/proc/1", os.W_OK):  # a folder even root cannot write
        one_error_line(run_mg("record", "--out", "/proc/1/rec", "--seconds", "0.1"), "permission denied")


def test_bad_script_is_one_line_before_rendering(tmp_path):
    script = tmp_path / "s.json"
    script.write_text('[{"frame": 3, "pc": "abc"}]')
    one_error_line(run_mg("record", "--script", str(script), "--out", str(tmp_path / "o"), "--seconds", "0.1"),
                   "action 0", "pc")
    assert not (tmp_path / "o").exists()
