"""`mg record` (app/record.py): headless EGL sessions on the shared games105 clips, checked through the PNG frames
and session.json. Small frames and short sessions keep it fast."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest
from gl_helpers import character_mask, grey_mask, require_egl

from mgcore.cli import main

SIZE = (320, 180)
SECONDS = 1.5
FRAMES = int(SECONDS * 30)
SCRIPT = [{"frame": 15, "pc": 0.003}, {"frame": 30, "mode": "pointcloud"}]


@pytest.fixture(autouse=True, scope="module")
def _egl():
    require_egl()


def _record(data: Path, out: Path, *extra: str) -> int:
    return main(["record", str(data), "--seconds", str(SECONDS), "--seed", "3", "--size", f"{SIZE[0]}x{SIZE[1]}",
                 "--out", str(out), *extra])


@pytest.fixture(scope="module")
def sessions(shared_bvh, tmp_path_factory):
    """Three runs: with the UI and a script, the same again, and without the UI."""
    root = tmp_path_factory.mktemp("record")
    before = os.environ.get("MG_CACHE_DIR")
    os.environ["MG_CACHE_DIR"] = str(root / "cache")
    script = root / "script.json"
    script.write_text(json.dumps(SCRIPT))
    data = shared_bvh / "games105"
    runs = {}
    for name, extra in (("ui", ["--script", str(script)]), ("ui_again", ["--script", str(script)]),
                        ("no_ui", ["--script", str(script), "--no-ui"])):
        assert _record(data, root / name, *extra) == 0
        runs[name] = root / name
    yield runs
    if before is None:
        os.environ.pop("MG_CACHE_DIR", None)
    else:
        os.environ["MG_CACHE_DIR"] = before  # the session's temporary cache (tests/conftest.py)


def _frame(run: Path, i: int) -> np.ndarray:
    return iio.imread(run / f"frame_{i:05d}.png")


def _session(run: Path) -> dict:
    return json.loads((run / "session.json").read_text())


def test_frames_are_written_one_png_per_frame(sessions):
    files = sorted(sessions["ui"].glob("frame_*.png"))
    assert len(files) == FRAMES
    assert files[0].name == "frame_00000.png"
    assert _frame(sessions["ui"], 0).shape == (SIZE[1], SIZE[0], 3)


def test_the_character_is_visible_and_moves(sessions):
    first, last = _frame(sessions["no_ui"], 0), _frame(sessions["no_ui"], FRAMES - 1)
    a, b = character_mask(first), character_mask(last)
    assert a.sum() > 100 and b.sum() > 100, "the body's side colours are on screen"
    assert (a ^ b).sum() > 50, "the pose changed between the first and the last frame"


def test_the_ground_plane_is_present(sessions):
    img = _frame(sessions["no_ui"], FRAMES // 2)
    assert grey_mask(img[SIZE[1] // 2:]).mean() > 0.5


@pytest.mark.parametrize("frame", [0, 10], ids=["first frame (no flash)", "frame 10"])
def test_the_ui_overlay_appears_and_is_absent_with_no_ui(sessions, frame):
    with_ui, without = _frame(sessions["ui"], frame), _frame(sessions["no_ui"], frame)
    # The Data panel sits in the top-left corner: dark ImGui window background over the bright sky.
    corner = (slice(3, 40), slice(3, 80))
    dark_ui = (with_ui[corner].astype(int).sum(-1) < 150).mean()
    dark_plain = (without[corner].astype(int).sum(-1) < 150).mean()
    assert dark_ui > 0.4 and dark_plain < 0.05
    right = (slice(3, 40), slice(SIZE[0] - 80, SIZE[0] - 3))   # the Live panel, top right
    assert (with_ui[right].astype(int).sum(-1) < 150).mean() > 0.4


def test_a_scripted_threshold_change_changes_the_graph_stats(sessions):
    s = _session(sessions["ui"])
    changes = s["graph_changes"]
    assert [c["frame"] for c in changes] == [0, 15, 30]
    assert changes[1]["params"]["pc"] == 0.003 and changes[2]["params"]["mode"] == "pointcloud"
    assert changes[1]["stats"]["transitions"] < changes[0]["stats"]["transitions"]
    assert changes[2]["stats"] != changes[1]["stats"]
    assert [e["frame"] for e in s["script"]] == [15, 30]
    assert s["script"][0]["graph_stats_after"] == changes[1]["stats"]
    assert s["final_graph_stats"] == changes[2]["stats"]


def test_session_json_holds_the_run(sessions):
    s = _session(sessions["ui"])
    assert s["dataset"]["clips"] and s["dataset"]["fps"] == 30
    assert s["parameters"]["seed"] == 3 and s["parameters"]["size"] == list(SIZE)
    graph_keys = {"nodes", "edges", "transitions", "density_report", "density_directed", "coverage", "mean_D",
                  "max_D", "before_pruning"}
    assert graph_keys <= set(s["graph_stats"])
    assert len(s["avg_transition_distance"]) == FRAMES == s["frames"]
    assert s["transitions"], "a 1.5 s walk on the default graph takes transitions"
    for t in s["transitions"]:
        assert 0 <= t["record_frame"] < FRAMES and {"D", "lin", "ang", "from", "to", "walk_frame"} <= set(t)
    assert s["avg_transition_distance"][-1] == pytest.approx(np.mean([t["D"] for t in s["transitions"]]))
    timings = s["timings"]
    assert len(timings["render_ms"]) == len(timings["encode_ms"]) == FRAMES


def test_the_same_command_gives_the_same_session_and_frames(sessions):
    a, b = _session(sessions["ui"]), _session(sessions["ui_again"])
    a.pop("timings"), b.pop("timings")
    a["parameters"].pop("script"), b["parameters"].pop("script")
    assert a == b
    for i in (0, FRAMES // 2, FRAMES - 1):
        np.testing.assert_array_equal(_frame(sessions["ui"], i), _frame(sessions["ui_again"], i))


def test_mp4_output_uses_the_bundled_ffmpeg(shared_bvh, tmp_path, monkeypatch):
    import imageio_ffmpeg

    monkeypatch.setenv("MG_CACHE_DIR", str(tmp_path / "cache"))
    mp4 = tmp_path / "walk.mp4"
    assert main(["record", str(shared_bvh / "games105"), "--seconds", "0.5", "--size", "96x64", "--no-ui",
                 "--out", str(tmp_path / "out"), "--mp4", str(mp4)]) == 0
    assert mp4.stat().st_size > 0
    assert not list((tmp_path / "out").glob("*.png"))
    n_frames, _ = imageio_ffmpeg.count_frames_and_secs(str(mp4))
    assert n_frames == 15
    assert (tmp_path / "out" / "session.json").exists()


@pytest.mark.parametrize("args, message", [
    (["--size", "big"], "--size must look like"),
    (["--seconds", "0"], "--seconds must be > 0"),
])
def test_bad_arguments_give_one_line_errors(shared_bvh, tmp_path, capsys, args, message):
    assert main(["record", str(shared_bvh / "games105"), "--out", str(tmp_path), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err


def test_missing_folder_and_bad_script_are_reported(tmp_path, capsys):
    assert main(["record", str(tmp_path / "nowhere"), "--out", str(tmp_path / "o")]) == 2
    assert "no such file or folder" in capsys.readouterr().err
    (tmp_path / "s.json").write_text('[{"frame": 1, "pc": 0.1}, {"frame": 2}]')
    assert main(["record", str(tmp_path), "--out", str(tmp_path / "o"), "--script", str(tmp_path / "s.json")]) == 2
    assert "action 1" in capsys.readouterr().err


def test_an_empty_folder_is_a_clear_error(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("MG_CACHE_DIR", str(tmp_path / "cache"))
    (tmp_path / "empty").mkdir()
    assert main(["record", str(tmp_path / "empty"), "--out", str(tmp_path / "o"), "--seconds", "0.1"]) == 2
    assert "no loadable BVH clip" in capsys.readouterr().err


def test_without_egl_the_error_names_the_system_packages(tmp_path):
    env = dict(os.environ, __EGL_VENDOR_LIBRARY_FILENAMES=str(tmp_path / "no-vendor.json"), MG_CACHE_DIR=str(tmp_path))
    proc = subprocess.run([sys.executable, "-m", "mgcore.cli", "record", str(tmp_path), "--out", str(tmp_path / "o")],
                          capture_output=True, text=True, env=env, cwd=Path(__file__).resolve().parents[2],
                          timeout=120)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "libegl1 libgl1" in lines[0]


def test_graph_stats_have_the_keys_and_values_of_mg_graph_json(sessions, shared_bvh, capsys):
    s = _session(sessions["ui"])
    capsys.readouterr()
    assert main(["graph", str(shared_bvh / "games105"), "--json"]) == 0   # the same default thresholds
    expected = json.loads(capsys.readouterr().out)
    assert s["graph_stats"] == expected


def test_scripted_keys_pause_and_restart_are_recorded_with_their_effect(shared_bvh, tmp_path, monkeypatch):
    monkeypatch.setenv("MG_CACHE_DIR", str(tmp_path / "cache"))
    script = tmp_path / "keys.json"
    script.write_text(json.dumps([{"frame": 5, "key": "space"}, {"frame": 12, "key": "space"},
                                  {"frame": 16, "restart": 7}, {"frame": 18, "speed": 2.0}]))
    out = tmp_path / "out"
    assert main(["record", str(shared_bvh / "games105"), "--seconds", "1", "--size", "96x64", "--no-ui",
                 "--out", str(out), "--script", str(script)]) == 0
    s = _session(out)
    assert [(e["frame"], e["paused"]) for e in s["script"][:2]] == [(5, True), (12, False)]
    shown = s["walk_frame"]
    assert len(set(shown[5:12])) == 1, "paused: the same walk frame is shown"
    assert shown[12] == shown[11] + 1
    assert shown[16] <= 1 < shown[15], "restart: a new walk from its start"
    assert shown[20] - shown[19] == 2 and s["script"][3]["speed"] == 2.0


def test_stick_figure_draws_lines_and_dots_instead_of_the_body(sessions, shared_bvh, tmp_path, monkeypatch):
    monkeypatch.setenv("MG_CACHE_DIR", str(tmp_path / "cache"))
    out = tmp_path / "stick"
    assert main(["record", str(shared_bvh / "games105"), "--seconds", "0.2", "--seed", "3", "--no-ui", "--size",
                 f"{SIZE[0]}x{SIZE[1]}", "--figure", "stick", "--blend-tint", "--out", str(out)]) == 0
    params = _session(out)["parameters"]
    assert params["figure"] == "stick" and params["blend_tint"] is True
    assert _session(sessions["no_ui"])["parameters"]["blend_tint"] is False, "off by default"
    body, stick = character_mask(_frame(sessions["no_ui"], 0)), character_mask(_frame(out, 0))
    assert stick.sum() > 15, "the stick figure's coloured bones are visible"
    assert stick.sum() < 0.5 * body.sum(), "thin lines, not the body's capsules"
    ys, xs = np.nonzero(body)
    ys2, xs2 = np.nonzero(stick)
    assert abs(xs.mean() - xs2.mean()) < 10 and abs(ys.mean() - ys2.mean()) < 10, "the same pose, same place"


# -- outputs and arguments (issue 13) --------------------------------------------------------------------------------
def _one_line_error(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert err and "\n" not in err and "Traceback" not in err, err
    return err


def _unwritable(tmp_path: Path) -> Path:
    """A folder this process cannot write in: permission bits for a normal user, a read-only sysfs for root."""
    if os.geteuid() == 0:
        return Path("/sys/mg-test")
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    return ro


@pytest.mark.parametrize("case", ["mp4 is a folder", "out is a file", "out holds other files", "out unwritable",
                                  "mp4 unwritable"])
def test_bad_outputs_are_one_line_errors_before_any_work(tmp_path, capsys, case):
    (tmp_path / "adir").mkdir()
    (tmp_path / "afile").write_text("mine")
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("keep")
    ro = _unwritable(tmp_path)
    args, message = {
        "mp4 is a folder": (["--out", str(tmp_path / "o"), "--mp4", str(tmp_path / "adir")], "is a folder"),
        "out is a file": (["--out", str(tmp_path / "afile")], "not a folder"),
        "out holds other files": (["--out", str(tmp_path / "mine")], "notes.txt"),
        "out unwritable": (["--out", str(ro / "o")], "cannot write"),
        "mp4 unwritable": (["--out", str(tmp_path / "o"), "--mp4", str(ro / "w.mp4")], "cannot write"),
    }[case]
    assert main(["record", *args]) == 2   # the built-in data: refused before it is loaded
    assert message in _one_line_error(capsys)
    assert (tmp_path / "afile").read_text() == "mine" and (tmp_path / "mine" / "notes.txt").exists()
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("args, message", [
    (["--lin", "nan"], "--lin must be a finite number"),
    (["--pc", "-1"], "--pc must be"),
    (["--seed", "-1"], "--seed must be an integer"),
])
def test_bad_numbers_are_rejected_like_mg_graph(shared_bvh, tmp_path, capsys, args, message):
    assert main(["record", str(shared_bvh / "games105"), "--out", str(tmp_path / "o"), *args]) == 2
    ours = _one_line_error(capsys)
    assert main(["walk" if args[0] == "--seed" else "graph", str(shared_bvh / "games105"), *args]) == 2
    theirs = _one_line_error(capsys)
    assert message in ours and ours.split("error: ", 1)[1] == theirs.split("error: ", 1)[1], "the same message"


@pytest.mark.parametrize("script, message", [
    ([{"frame": 5, "pc": 0.01}, {"frame": 10, "pc": "abc"}], "action 1 (pc): must be a finite number"),
    ([{"frame": 1, "show": {"trail": True, "bogus": True}}], "action 0 (show): unknown overlay 'bogus'"),
    ([{"frame": 1, "show": {"trail": "yes"}}], "action 0 (show): overlay 'trail' must be true or false"),
    ([{"frame": 1, "key": "q"}], "action 0 (key): must be one of"),
    ([{"frame": 1, "speed": 0}], "action 0 (speed): must be from"),
    ([{"frame": 1, "figure": "mesh"}], "action 0 (figure): must be one of body, stick"),
    ([{"frame": 1, "mode": "pointcloud"}, {"frame": 2, "restart": "x"}], "action 1 (restart)"),
    ([{"frame": 2.5, "lin": 10}], "action 0: \"frame\" must be a whole number"),
    ([{"frame": 1, "dance": 1}], "action 0: exactly one of"),
])
def test_scripts_are_checked_fully_before_the_first_frame(tmp_path, capsys, script, message):
    path = tmp_path / "s.json"
    path.write_text(json.dumps(script))
    assert main(["record", "--seconds", "1", "--out", str(tmp_path / "o"), "--script", str(path)]) == 2
    assert message in _one_line_error(capsys)
    assert not (tmp_path / "o").exists(), "not a single frame was written"


INTERRUPT = """
import os, signal, sys, threading, time
from pathlib import Path
import app.record as rec
out = Path(sys.argv[1])
real_write = rec._FrameSink.write

def write(self, index, rgb):   # Ctrl-C once 10 frames of the new recording are on their way
    real_write(self, index, rgb)
    if index == 10:
        os.kill(os.getpid(), signal.SIGINT)

rec._FrameSink.write = write
from mgcore.cli import main
sys.exit(main(["record", sys.argv[2], "--seconds", "3", "--size", "96x64", "--no-ui", "--seed", "5",
               "--out", str(out), *sys.argv[3:]]))
"""


@pytest.mark.parametrize("kind", ["png", "mp4"])
def test_ctrl_c_leaves_the_old_recording_intact(shared_bvh, tmp_path, kind, monkeypatch):
    monkeypatch.setenv("MG_CACHE_DIR", str(tmp_path / "cache"))
    out = tmp_path / "out"
    extra = ["--mp4", str(out / "walk.mp4")] if kind == "mp4" else []
    assert main(["record", str(shared_bvh / "games105"), "--seconds", "0.3", "--size", "96x64", "--no-ui",
                 "--out", str(out), *extra]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert "session.json" in before and len(before) == (2 if kind == "mp4" else 10)
    env = dict(os.environ, MG_CACHE_DIR=str(tmp_path / "cache"))
    proc = subprocess.run([sys.executable, "-c", INTERRUPT, str(out), str(shared_bvh / "games105"), *extra],
                          capture_output=True, text=True, env=env, cwd=Path(__file__).resolve().parents[2],
                          timeout=120)
    assert proc.returncode == 130, proc.stderr
    assert proc.stderr.strip() == "mg record: interrupted"
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before, "the old output, untouched"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cache", "out"], "no temp folder or file left behind"


def test_a_new_recording_replaces_the_old_one_as_a_whole(shared_bvh, tmp_path, monkeypatch):
    monkeypatch.setenv("MG_CACHE_DIR", str(tmp_path / "cache"))
    out = tmp_path / "out"
    base = ["record", str(shared_bvh / "games105"), "--size", "96x64", "--no-ui", "--out", str(out)]
    assert main([*base, "--seconds", "0.5"]) == 0
    assert len(list(out.glob("frame_*.png"))) == 15
    assert main([*base, "--seconds", "0.2"]) == 0
    assert len(list(out.glob("frame_*.png"))) == 6, "no stale frames of the longer run"
    assert _session(out)["frames"] == 6
    assert main([*base, "--seconds", "0.2", "--mp4", str(out / "walk.mp4")]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["session.json", "walk.mp4"]
    assert main([*base, "--seconds", "0.1"]) == 0, "an earlier recording's MP4 is part of it"
    assert len(list(out.glob("frame_*.png"))) == 3 and not (out / "walk.mp4").exists()


def test_a_scripted_goal_is_reached_and_the_trajectory_recorded(shared_bvh, tmp_path, monkeypatch):
    monkeypatch.setenv("MG_CACHE_DIR", str(tmp_path / "cache"))
    data = str(shared_bvh / "games105")
    common = ["--size", "96x64", "--no-ui", "--seed", "1"]
    assert main(["record", data, "--seconds", "0.1", "--out", str(tmp_path / "start"), *common]) == 0
    start = np.array(_session(tmp_path / "start")["trajectory"][0])
    goal = (start + [3.0, -3.0]).tolist()   # 4.2 m away: about 4 s of walking
    script = tmp_path / "goal.json"
    script.write_text(json.dumps([{"frame": 0, "goal": goal}]))
    out = tmp_path / "goal"
    assert main(["record", data, "--seconds", "10", "--out", str(out), "--script", str(script), *common]) == 0
    s = _session(out)
    traj = np.array(s["trajectory"])
    assert traj.shape == (s["frames"], 2)
    np.testing.assert_allclose(traj[0], start)
    assert np.all(np.linalg.norm(np.diff(traj, axis=0), axis=1) < 0.2), "a root path, no jumps (< 6 m/s)"
    dist = np.linalg.norm(traj - goal, axis=1)
    assert dist[-1] <= 1.0, f"ends {dist[-1]:.2f} m from the goal"
    assert s["control"]["mode"] == "goal" and s["control"]["goal_xz"] == goal
    q = s["quality"]
    assert q["frames"] == s["walk_frame"][-1] + 1 and 0 < q["foot_skate_m_s"] < 1.0
    assert {"foot_skate_blend_m_s", "source_foot_skate_m_s", "root_dv_transition_ratio"} <= set(q)


def test_a_scripted_goal_straight_behind_is_reached_on_the_builtin_set(tmp_path, monkeypatch):
    """Issue 25: on the built-in clips (this tree's assets/clips), a goal 4 m straight behind the walking character
    is reached (0.5 m) within 4 m / 1.2 m/s + 4 s, and held: the clips turn on the spot and sharply now."""
    monkeypatch.setenv("MG_CACHE_DIR", str(tmp_path / "cache"))
    data = str(Path(__file__).resolve().parents[2] / "assets" / "clips")
    common = ["--size", "96x64", "--no-ui", "--seed", "1"]
    assert main(["record", data, "--seconds", "1", "--out", str(tmp_path / "start"), *common]) == 0
    first = np.array(_session(tmp_path / "start")["trajectory"])
    ahead = first[15] - first[0]
    assert np.linalg.norm(ahead) / 0.5 > 0.8, "seed 1 starts walking (so that 'behind' is defined)"
    goal = (first[0] - 4.0 * ahead / np.linalg.norm(ahead)).tolist()
    script = tmp_path / "behind.json"
    script.write_text(json.dumps([{"frame": 0, "goal": goal}]))
    out = tmp_path / "behind"
    assert main(["record", data, "--seconds", "10", "--out", str(out), "--script", str(script), *common]) == 0
    s = _session(out)
    traj = np.array(s["trajectory"])
    np.testing.assert_allclose(traj[:16], first[:16])
    dist = np.linalg.norm(traj - goal, axis=1)
    hit = np.flatnonzero(dist <= 0.5)
    assert hit.size, f"never within 0.5 m (closest {dist.min():.2f} m)"
    assert hit[0] / 30.0 <= 4.0 / 1.2 + 4.0, f"reached after {hit[0] / 30.0:.1f} s"
    assert dist[hit[0]:].max() <= 1.0 and dist[-1] <= 1.0, "held once reached"


# ---- issue 24: a full disk is one line, no finaliser tracebacks, no temp files --------------------------------------


def test_a_full_disk_while_writing_frames_is_one_error_and_nothing_more(tmp_path, monkeypatch, capfd):
    import errno
    import gc

    from app import record as rec

    def full(path, data):
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(rec, "_write_bytes", full)
    sink = rec._FrameSink(tmp_path, None, (16, 16), 30.0, 4, names=(Path("out"), None))
    frame = np.zeros((16, 16, 3), np.uint8)
    sink.write(0, frame)
    with pytest.raises(rec.RecordError, match=r"^out: cannot write the frames \(No space left on device\)$"):
        for i in range(1, 4):
            sink.write(i, frame)
        sink.close()
    sink.abort()
    gc.collect()  # an imageio plugin left open would raise again from its __del__ here
    assert "Exception ignored" not in capfd.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_a_full_disk_during_a_recording_leaves_no_temp_folder(shared_bvh, tmp_path, monkeypatch, capsys):
    import errno

    from app import record as rec

    def full(path, data):
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(rec, "_write_bytes", full)
    monkeypatch.setenv("MG_CACHE_DIR", str(tmp_path / "cache"))
    rc = _record(shared_bvh / "games105", tmp_path / "rec")
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and err[-1].startswith(f"mg record: error: {tmp_path / 'rec'}: cannot write")
    assert "No space left on device" in err[-1] and not any("Traceback" in ln for ln in err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cache"]  # no .rec.*.tmp left behind


def test_a_binary_script_is_one_line(tmp_path):
    from app.record import RecordError, load_script

    f = tmp_path / "s.json"
    f.write_bytes(b"\xff\xfe\x00\x00")
    with pytest.raises(RecordError, match=r"s\.json: not a text file"):
        load_script(str(f))


def test_script_goals_and_paths_stay_on_the_floor(tmp_path):
    from app.record import RecordError, load_script

    for action, needle in (({"goal": [1e308, 0]}, "1e\\+308 m from the origin"),
                           ({"path": [[0, 0], [0, 1e300]]}, "a path: a point lies"),
                           ({"steer": [1e308, 1e308]}, None)):
        f = tmp_path / "s.json"
        f.write_text(json.dumps([{"frame": 0, **action}]))
        if needle is None:  # a huge direction is only a direction: normalised without overflow
            assert load_script(str(f))[0]["steer"] == [1e308, 1e308]
            continue
        with pytest.raises(RecordError, match=needle):
            load_script(str(f))
