"""`mg info` on files as users have them: trimmed clips, mixed subjects, absurd frame times, folders of bad files."""

from __future__ import annotations

import json
import resource
import subprocess
import sys
import time

import pytest
from conftest import FIXTURES

from mgcore.cli import main

BAD = FIXTURES / "bad"


def _info(capsys, *argv) -> tuple[int, str, str]:
    code = main(["info", *map(str, argv)])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cmu_walks_report_trimmed_frames_and_true_speeds(shared_bvh, capsys):
    code, out, err = _info(capsys, shared_bvh / "cmu-walks", "--json")
    assert code == 0, err
    info = json.loads(out)  # the warnings went to stderr, not into the JSON on stdout
    clips = {c["name"]: c for c in info["clips"]}
    assert len(clips) == 12 and all(c["trimmed_frames"] >= 1 for c in clips.values())
    assert clips["07_12"]["trimmed_frames"] == 2
    assert 1.8 <= clips["07_12"]["mean_speed_m_s"] <= 2.0
    assert all(0.9 <= c["mean_speed_m_s"] <= 2.0 for c in clips.values())
    assert all(1.5 <= c["height_m"] <= 1.9 for c in clips.values())  # one adult subject
    assert info["groups"][0]["skeletons"] == 1 and info["groups"][0]["max_bone_length_diff"] == 0.0
    # One line per kind of warning (issue 22): eleven clips lost their T-pose frame 0, 07_12 frames 0-1.
    warnings = [line for line in err.splitlines() if line.startswith("warning: ")]
    assert len(warnings) == 2, err
    assert warnings[0].startswith("warning: 11 clips: dropped frame 0 (converter artefacts; --trim none keeps them): "
                                  "07_01, 07_02, 07_03, 07_04, ... (+7 more; --verbose lists every clip)")
    assert "07_12.bvh: dropped frames 0-1 of 264" in warnings[1]
    assert len(info["warnings"]) == 12 and all("dropped frame" in w for w in info["warnings"])  # the JSON: all
    assert info["plausibility"] == []  # filtered walks: GRF within 0-3 M·g, no |L| jumps
    assert all(c["filter_cutoff_hz"] == 6.0 and c["min_vertical_grf_body_weights"] > 0 for c in clips.values())
    code, _, err = _info(capsys, shared_bvh / "cmu-walks", "--json", "--verbose")
    assert code == 0 and sum(line.startswith("warning: ") for line in err.splitlines()) == 12


def test_info_names_clip_and_frame_of_implausible_dynamics(shared_bvh, capsys):
    # Untrimmed and unfiltered, at 120 fps: the T-pose frames give GRF spikes and |L| jumps; each finding names its
    # clip and frame, in the JSON and, summarised per kind, on stderr.
    code, out, err = _info(capsys, shared_bvh / "cmu-walks", "--json", "--fps", "0", "--trim", "none",
                           "--filter-hz", "0")
    assert code == 0, err
    found = json.loads(out)["plausibility"]
    grf = [f for f in found if f["kind"] == "grf"]
    assert len(grf) >= 10 and all(f["frame"] <= 3 for f in grf)
    assert all(f["value"] < 0 or f["value"] > 3 for f in grf)
    jumps = [f for f in found if f["kind"] == "angular_jump"]
    assert jumps and any(f["clip"] == "07_12" for f in jumps)
    lines = [line for line in err.splitlines() if "GRF" in line]
    assert len(lines) == 1 and "clips: vertical GRF outside 0-3 body weights in a walk: 07_01 frame" in lines[0]
    code, out, err = _info(capsys, FIXTURES / "real_world" / "flipping_thumb.bvh", "--fps", "0", "--trim", "none")
    assert code == 0
    (line,) = [line for line in err.splitlines() if "GRF" in line]
    assert line.startswith("warning: flipping_thumb: vertical GRF ") and " at frame " in line


def test_mixed_subjects_each_report_their_own_height(capsys):
    code, out, err = _info(capsys, FIXTURES / "real_world" / "mixed", "--json", "--fps", "60")
    assert code == 0, err
    info = json.loads(out)
    (group,) = info["groups"]
    assert group["skeletons"] == 2 and group["max_bone_length_diff"] == pytest.approx(0.14, abs=1e-3)
    a, b = info["clips"]
    assert b["height_m"] > a["height_m"] + 0.1  # stature from each file's own legs (14 % longer in b)
    assert (a["skeleton"], b["skeleton"]) == (0, 1) and b["root_scale"] < 1.0
    assert sum("mixes 2 bone-length sets" in line for line in err.splitlines()) == 1
    code, out, _ = _info(capsys, FIXTURES / "real_world" / "mixed", "--json", "--fps", "60",
                         "--group-by", "skeleton")
    assert code == 0 and [g["skeletons"] for g in json.loads(out)["groups"]] == [1, 1]


def _bad_folder(tmp_path, names):
    for name in names:
        (tmp_path / f"{name}.bvh").write_bytes((BAD / f"{name}.bvh").read_bytes())
    return tmp_path


NAMES = ("frame_time_ms", "frame_time_huge", "truncated_motion", "non_numeric")


def test_folder_of_bad_files_says_why_one_line_each(tmp_path, capsys):
    folder = _bad_folder(tmp_path, NAMES)
    code, out, err = _info(capsys, folder)
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    for name in NAMES:
        assert sum(f"{name}.bvh:" in line for line in lines) == 1, err
    assert any("milliseconds?" in line for line in lines)
    assert "no loadable BVH clip (4 bad files" in lines[-1] and "Traceback" not in err


def test_folder_of_bad_files_json_has_errors_and_exits_2(tmp_path, capsys):
    folder = _bad_folder(tmp_path, NAMES)
    code, out, err = _info(capsys, folder, "--json")
    assert code == 2
    info = json.loads(out)
    assert info["clips"] == [] and info["groups"] == []
    assert sorted(e["file"].rsplit("/", 1)[-1] for e in info["errors"]) == sorted(f"{n}.bvh" for n in NAMES)
    assert all("\n" not in e["message"] and e["message"].startswith(e["file"]) for e in info["errors"])


@pytest.mark.parametrize("case", ["fps_option", "frame_time"])
def test_absurd_rates_end_in_one_clean_line_quickly(shared_bvh, tmp_path, case):
    if case == "fps_option":
        argv = [str(shared_bvh / "cmu-walks"), "--fps", "1e6"]
    else:
        argv = [str(_bad_folder(tmp_path, ["frame_time_huge"]))]
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, "-m", "mgcore.cli", "info", *argv], capture_output=True, text=True,
                         timeout=60)
    assert time.perf_counter() - t0 < 10.0
    assert max(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss, before) * 1024 < 1e9
    assert res.returncode == 2 and res.stdout == "" and "Traceback" not in res.stderr
    lines = res.stderr.strip().splitlines()
    if case == "fps_option":
        assert len(lines) == 1 and "--fps" in lines[0], res.stderr
    else:
        assert len(lines) == 2 and "frame_time_huge.bvh:32: " in lines[0] and "no loadable" in lines[1], res.stderr


@pytest.mark.parametrize("value", ["-3", "fast", "nan"])
def test_a_bad_filter_cutoff_is_one_line(value, capsys):
    try:
        code = main(["info", "--filter-hz", value, "--json"])
    except SystemExit as exc:  # argparse's own exit
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2 and "--filter-hz: must be a cutoff in Hz (>= 0; 0 = off) or 'auto'" in err
    assert "Traceback" not in err
