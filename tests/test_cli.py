"""The `mg` command: every subcommand is registered, errors are one line, and `mg info` reports what the issue asks."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from mgcore.cli import COMMANDS, build_parser, main


def run_mg(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "mgcore.cli", *args], capture_output=True, text=True, timeout=300)


def test_every_subcommand_is_registered():
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    assert sorted(sub.choices) == sorted(c.replace("_", "-") for c in COMMANDS)


def test_import_mgcore_pulls_in_no_gl():
    code = ("import sys, mgcore, mgcore.dataset, mgcore.body, mgcore.cli; mgcore.cli.build_parser(); "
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
