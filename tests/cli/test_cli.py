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
    # Not walk's own output (issue 24's rule refuses it first); with --force, still one of the inputs
    one_error_line(run_mg("walk", str(one_clip), "--window", "5", "--seconds", "1", "--out", str(clip),
                          "--cache", str(tmp_path)), "mg replaces only its own earlier output")
    one_error_line(run_mg("walk", str(one_clip), "--window", "5", "--seconds", "1", "--out", str(clip),
                          "--cache", str(tmp_path), "--force"), "input clips")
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


# ---------------------------------------------------------------------------------------------------------------
# Issue 24: nothing of yours is overwritten, nothing crashes (docs/errors.md lists the lines)

TINY = Path(__file__).resolve().parents[1] / "fixtures" / "good" / "tiny.bvh"


def mg_main(capsys, *argv: str) -> tuple[int, str, str]:
    """`mg ARGV` in this process: (exit status, stdout, stderr)."""
    rc = main(list(argv))
    out = capsys.readouterr()
    return rc, out.out, out.err


def one_line(rc: int, err: str, *needles: str) -> str:
    assert rc == 2, err
    err = err.strip()
    assert "Traceback" not in err and err.count("\n") == 0 and ": error: " in err, err
    for n in needles:
        assert n in err, (n, err)
    return err


@pytest.fixture
def foreign(tmp_path, monkeypatch):
    """A user's mocap file and a folder of the user's files, and a ledger of mg's outputs of this test's own."""
    monkeypatch.setenv("MG_CACHE_DIR", str(tmp_path / "ledger"))
    mine = tmp_path / "mine.bvh"
    mine.write_bytes(TINY.read_bytes())
    folder = tmp_path / "my-folder"
    folder.mkdir()
    (folder / "walk_1.2.bvh").write_bytes(TINY.read_bytes())
    (folder / "notes.txt").write_text("mine")
    return mine, folder


WRITERS_OVER_A_BVH = {
    "walk": ["walk", "--seconds", "2", "--out", "{bvh}"],
    "path": ["path", "--path", "0,0 4,0", "--out", "{bvh}"],
    "export-sqlite": ["export-sqlite", "{data}", "{bvh}"],
    "graphml": ["graph", "--mode", "pointcloud", "--pc", "0.1", "--graphml", "{bvh}"],
    "screenshot": ["view", "--frames", "1", "--screenshot", "{bvh}"],
    "view stats": ["view", "--frames", "1", "--stats", "{bvh}"],
    "record mp4": ["record", "--seconds", "1", "--out", "{new}", "--mp4", "{bvh}"],
}
WRITERS_INTO_A_FOLDER = {
    "record": ["record", "--seconds", "1", "--out", "{folder}"],
    "sweep": ["sweep", "--out", "{folder}", "--no-fair"],
    "synth": ["synth", "{folder}"],
}


@pytest.mark.parametrize("name", sorted(WRITERS_OVER_A_BVH))
def test_no_writing_command_replaces_a_foreign_bvh(name, foreign, tmp_path, capsys):
    mine, _ = foreign
    before = mine.read_bytes()
    argv = [a.format(bvh=mine, data=TINY, new=tmp_path / "new") for a in WRITERS_OVER_A_BVH[name]]
    rc, _, err = mg_main(capsys, *argv)
    one_line(rc, err, str(mine))
    assert mine.read_bytes() == before
    assert not (tmp_path / "new").exists()


@pytest.mark.parametrize("name", sorted(WRITERS_INTO_A_FOLDER))
def test_no_writing_command_writes_into_a_folder_of_foreign_files(name, foreign, capsys):
    _, folder = foreign
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    rc, _, err = mg_main(capsys, *[a.format(folder=folder) for a in WRITERS_INTO_A_FOLDER[name]])
    one_line(rc, err, str(folder), "walk_1.2.bvh")
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before


def test_walk_replaces_its_own_output_and_force_replaces_a_foreign_one(foreign, tmp_path, capsys):
    mine, _ = foreign
    cache = str(tmp_path / "cache")
    out = tmp_path / "walk.bvh"
    for _ in range(2):  # the second run replaces the first one's output without --force
        rc, text, err = mg_main(capsys, "walk", "--seconds", "2", "--out", str(out), "--cache", cache)
        assert rc == 0 and "wrote" in text, err
    rc, _, err = mg_main(capsys, "path", "--path", "0,0 4,0", "--out", str(out), "--cache", cache)
    one_line(rc, err, "mg walk's output, not mg path's", "--force")
    rc, _, err = mg_main(capsys, "walk", "--seconds", "2", "--out", str(mine), "--cache", cache, "--force")
    assert rc == 0 and mine.read_bytes() != TINY.read_bytes()


def test_synth_rewrites_its_own_folder_and_the_builtin_set(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("MG_CACHE_DIR", str(tmp_path / "ledger"))
    out = tmp_path / "clips"
    assert mg_main(capsys, "synth", str(out), "--seed", "4")[0] == 0
    assert mg_main(capsys, "synth", str(out), "--seed", "5")[0] == 0  # its own files, by the ledger
    monkeypatch.setenv("MG_CACHE_DIR", str(tmp_path / "other-ledger"))
    rc, _, err = mg_main(capsys, "synth", str(out), "--seed", "6")  # not known to this ledger: refused
    one_line(rc, err, "did not write")
    builtin = Path(__file__).resolve().parents[2] / "assets" / "clips"
    copy = tmp_path / "builtin"
    copy.mkdir()
    for f in builtin.glob("*.bvh"):
        (copy / f.name).write_bytes(f.read_bytes())
    assert mg_main(capsys, "synth", str(copy))[0] == 0  # byte-identical to what it writes: a fresh clone's assets


def _huge_clip(folder: Path) -> Path:
    lines = TINY.read_text().splitlines()
    row = lines.index("MOTION") + 4
    vals = lines[row].split()
    vals[0] = "1e308"
    lines[row] = " ".join(vals)
    bad = folder / "huge.bvh"
    bad.write_text("\n".join(lines) + "\n")
    return bad


def test_info_json_with_a_huge_value_is_strict_json_and_names_the_line(tmp_path, capsys):
    (tmp_path / "good.bvh").write_bytes(TINY.read_bytes())
    _huge_clip(tmp_path)
    rc, out, err = mg_main(capsys, "info", str(tmp_path), "--json")
    info = json.loads(out, parse_constant=lambda c: pytest.fail(f"non-JSON token {c}"))
    assert rc == 0 and len(info["clips"]) == 1
    assert any("huge.bvh:34: frame 1, value 1: '1e308' is out of range" in e["message"] for e in info["errors"])


def test_duplicate_joint_names_are_skipped_naming_both_lines(tmp_path, capsys):
    (tmp_path / "dup.bvh").write_text(TINY.read_text().replace("JOINT Spine", "JOINT Left Leg"))
    rc, _, err = mg_main(capsys, "info", str(tmp_path / "dup.bvh"))
    assert rc == 2 and "dup.bvh:15: joint name 'Left Leg' is used twice (line 6 and line 15)" in err


@pytest.mark.parametrize("option, needle", [
    (["--device", "quantum"], "--device: unknown device 'quantum'"),
    (["--scheduler", "notaurl"], "--scheduler 'notaurl'"),
    (["--scheduler", "local:0"], "--scheduler 'local:0'"),
    (["--scheduler", "local:1000"], "cores"),
    (["--scheduler-timeout", "-1"], "--scheduler-timeout"),
    (["--max-memory", "1e300"], "1e+300 bytes"),
])
def test_build_options_are_checked_before_the_cache_lookup(option, needle, tmp_path, capsys):
    cache = str(tmp_path / "cache")
    assert mg_main(capsys, "build", str(TINY), "--cache", cache)[0] == 0  # a warm cache
    rc, _, err = mg_main(capsys, "build", str(TINY), "--cache", cache, *option)
    assert len(one_line(rc, err, needle)) < 200


@pytest.mark.parametrize("argv", [
    ["info", str(TINY)],
    ["info", str(TINY), "--json"],
    ["quality", str(TINY)],
    ["graph", "--mode", "pointcloud", "--pc", "0.1"],
    ["graph", "--mode", "pointcloud", "--pc", "0.1", "--json"],
    ["walk", "--seconds", "2"],
    ["cache"],
])
def test_a_closed_pipe_exits_0_quietly_for_every_output_form(argv):
    """`mg info DIR | head -1`: the reader has gone; mg stops without a word (the read end is closed at once,
    so the first write fails whatever the output's size)."""
    read_end, write_end = os.pipe()
    os.close(read_end)
    try:
        res = subprocess.run([sys.executable, "-m", "mgcore.cli", *argv], stdout=write_end, stderr=subprocess.PIPE,
                             text=True, timeout=300)
    finally:
        os.close(write_end)
    assert res.returncode == 0, res.stderr
    assert "Traceback" not in res.stderr and "Broken pipe" not in res.stderr


@pytest.mark.parametrize("command", [["path", "--path-file"], ["record", "--seconds", "1", "--out", "OUT", "--script"],
                                     ["view", "--frames", "1", "--script"], ["sweep", "--out", "OUT", "--grid"]])
def test_a_binary_text_input_is_one_line_naming_the_file(command, tmp_path, capsys):
    f = tmp_path / "input.json"
    f.write_bytes(b"\x00\x01\x02\xff\xfe binary")
    argv = [a.replace("OUT", str(tmp_path / "out")) for a in command] + [str(f)]
    rc, _, err = mg_main(capsys, *argv)
    one_line(rc, err, "input.json: not a text file")


def test_wording_of_special_files_and_options(tmp_path, monkeypatch, capsys):
    rc, _, err = mg_main(capsys, "quality", os.devnull)
    one_line(rc, err, "/dev/null: not a BVH file or folder")
    blocker = tmp_path / "cache-file"
    blocker.write_text("")
    monkeypatch.setenv("MG_CACHE_DIR", str(blocker))
    rc, _, err = mg_main(capsys, "build", str(TINY))
    assert rc == 0 and "$MG_CACHE_DIR names a file, not a folder" in err and "File exists" not in err
    with pytest.raises(SystemExit) as info:
        main(["walk", "--bogus", "1"])
    assert info.value.code == 2
    assert "mg walk: error: unrecognized arguments: --bogus" in capsys.readouterr().err


def test_info_says_which_joint_is_the_root_under_a_static_top(shared_bvh, tmp_path, capsys):
    from tests.motion.test_dataset import six_channel_with_static_top

    (tmp_path / "ref.bvh").write_text(six_channel_with_static_top(shared_bvh / "games105" / "walk_forward.bvh"))
    rc, out, err = mg_main(capsys, "info", str(tmp_path / "ref.bvh"), "--json")
    clip = json.loads(out)["clips"][0]
    assert rc == 0 and clip["root_joint"] == "RootJoint" and clip["static_top_joint"] == "Reference"
    assert clip["mean_speed_m_s"] > 0.5
    assert "'RootJoint' is the motion's root" in err


def test_every_time_budget_is_capped(capsys):
    """`mg view --frames`, `mg walk --seconds`, `mg path --max-seconds`: a run's length is bounded, given or not."""
    for argv, needle in ((["view", "--frames", "1000000000"], "--frames must be < 216001"),
                         (["walk", "--seconds", "1e9"], "--seconds must be at most 3600 s"),
                         (["path", "--path", "0,0 4,0", "--max-seconds", "1e9"], "--max-seconds must be <= 3600")):
        rc, _, err = mg_main(capsys, *argv)
        one_line(rc, err, needle)
