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
    os.environ.pop("MG_CACHE_DIR", None)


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


def test_the_ui_overlay_appears_and_is_absent_with_no_ui(sessions):
    with_ui, without = _frame(sessions["ui"], 10), _frame(sessions["no_ui"], 10)
    # The Data panel sits in the top-left corner: dark ImGui window background over the bright sky.
    corner = (slice(3, 40), slice(3, 80))
    dark_ui = (with_ui[corner].astype(int).sum(-1) < 150).mean()
    dark_plain = (without[corner].astype(int).sum(-1) < 150).mean()
    assert dark_ui > 0.4 and dark_plain < 0.05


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
                          capture_output=True, text=True, env=env, cwd=Path(__file__).resolve().parents[1],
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
