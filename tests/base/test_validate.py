"""mgcore.base.validate: each check returns the clean value or raises one line naming the option and what it accepts."""

from __future__ import annotations

import math
import sqlite3

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mgcore.base import validate as v
from mgcore.base.validate import ValidationError


def one_line(exc_info) -> str:
    msg = str(exc_info.value)
    assert "\n" not in msg and msg
    return msg


@pytest.mark.parametrize("bad", [-1, 2**63, 1.5, "abc", None, True, float("nan")])
def test_seed_rejects_what_numpy_cannot_seed(bad):
    with pytest.raises(ValidationError) as e:
        v.check_seed(bad)
    assert "--seed" in one_line(e)


@given(st.integers(min_value=0, max_value=2**63 - 1))
def test_every_accepted_seed_seeds_numpy(seed):
    assert v.check_seed(seed) == seed
    np.random.default_rng(v.check_seed(seed))


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -1.0, 0.5, 1001.0, 1e6])
def test_fps_is_zero_or_1_to_1000(bad):
    with pytest.raises(ValidationError) as e:
        v.check_fps(bad)
    assert "--fps" in one_line(e) and "1000" in str(e.value)


def test_fps_accepts_native_and_ordinary_rates():
    assert v.check_fps(0) == 0.0 and v.check_fps(30) == 30.0 and v.check_fps(1000) == 1000.0


@pytest.mark.parametrize("bad", [0, -1, float("nan"), float("inf"), 1e9, 3601])
def test_seconds_finite_positive_bounded(bad):
    with pytest.raises(ValidationError) as e:
        v.check_seconds(bad)
    assert "--seconds" in one_line(e)


def test_seconds_limit_is_one_hour():
    assert v.check_seconds(3600) == 3600.0
    assert v.check_seconds(0.2) == 0.2


@pytest.mark.parametrize("mode, kw, option", [
    ("hybrid", {"pc": float("nan"), "lin": 40, "ang": 6}, "--pc"),
    ("pointcloud", {"pc": -1}, "--pc"),
    ("momentum", {"lin": -0.1, "ang": 6}, "--lin"),
    ("hybrid", {"pc": 0.01, "lin": 40, "ang": float("inf")}, "--ang"),
    ("hybrid", {"pc": 0.01, "grf": -5}, "--grf"),
])
def test_thresholds_finite_and_not_negative(mode, kw, option):
    with pytest.raises(ValidationError) as e:
        v.check_thresholds(mode, **kw)
    assert option in one_line(e)


def test_thresholds_unknown_mode_and_none_passes():
    with pytest.raises(ValidationError):
        v.check_thresholds("nope", pc=0.01)
    assert v.check_thresholds("hybrid", pc=None, lin=40, ang=6) == {"pc": None, "lin": 40.0, "ang": 6.0}
    assert v.check_thresholds("pointcloud", pc=0) == {"pc": 0.0}  # no transitions: an empty graph, not an error


def test_memory_guard_names_the_option():
    v.check_memory(10, "x", "lower --y", available=100)
    with pytest.raises(ValidationError, match="lower --y$"):
        v.check_memory(90, "x", "lower --y", available=100)
    with pytest.raises(ValidationError, match="lower --seconds"):
        v.check_frames(1e9, 1000, "a walk", "lower --seconds", available=16e9)


class _G:
    def __init__(self, gid, frames):
        self.id, self.n_frames, self.n_clips = gid, frames, 1


def test_group_unknown_id_lists_the_groups():
    groups = [_G(0, 100), _G(1, 300)]
    assert v.check_group(groups, None).id == 1
    assert v.check_group(groups, 0).id == 0
    with pytest.raises(ValidationError) as e:
        v.check_group(groups, 5)
    msg = one_line(e)
    assert "--group 5" in msg and "0 (" in msg and "1 (" in msg


def test_scale_value():
    assert v.check_scale_value(None) is None
    for bad in (0, -1, float("nan")):
        with pytest.raises(ValidationError, match="--scale"):
            v.check_scale_value(bad)


# ---------------------------------------------------------------------------------------------------------------
# Output paths


def _bvh(path):
    path.write_text("HIERARCHY\nROOT Hips\n{\n}\nMOTION\nFrames: 0\nFrame Time: 0.033\n")
    return path


def test_output_file_never_replaces_a_bvh(tmp_path):
    clip = _bvh(tmp_path / "clip.bvh")
    for force in (False, True):
        with pytest.raises(ValidationError, match="never replaces input data"):
            v.check_output_file(clip, "sqlite", force=force)
    # named .db but holding BVH text: still recognised by content
    disguised = _bvh(tmp_path / "clip.db")
    with pytest.raises(ValidationError, match="BVH"):
        v.check_output_file(disguised, "sqlite", force=True)


def test_output_file_kinds(tmp_path):
    db = tmp_path / "out.db"
    sqlite3.connect(db).execute("create table t(x)").connection.commit()
    assert v.check_output_file(db, "sqlite") == db  # same kind: replaced
    note = tmp_path / "notes.txt"
    note.write_text("mine")
    with pytest.raises(ValidationError, match="--force"):
        v.check_output_file(note, "sqlite")
    assert v.check_output_file(note, "sqlite", force=True) == note
    with pytest.raises(ValidationError, match="is a folder"):
        v.check_output_file(tmp_path, "png", force=True)
    with pytest.raises(ValidationError, match=r"\.db name"):
        v.check_output_file(tmp_path / "new.bvh", "sqlite")
    assert v.check_output_file(tmp_path / "sub" / "new.db", "sqlite")  # parents are created by the writer
    (tmp_path / "empty.png").write_bytes(b"")
    assert v.check_output_file(tmp_path / "empty.png", "sqlite")  # an empty file holds nothing to lose


def test_output_under_a_file_is_refused(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(ValidationError, match="not a folder"):
        v.check_output_file(blocker / "out.db", "sqlite")
    with pytest.raises(ValidationError, match="not a folder"):
        v.check_output_dir(blocker / "out", ("*.png",))


def _read_only_folder(tmp_path):
    """A folder this process cannot write: a chmod 555 one, or (as root, who may write anywhere) /proc/1."""
    import os

    if os.geteuid() != 0:
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o555)
        return ro
    if not os.access("/proc/1", os.W_OK) and os.path.isdir("/proc/1"):
        from pathlib import Path

        return Path("/proc/1")
    pytest.skip("no folder that root cannot write")


def test_output_in_read_only_folder(tmp_path):
    ro = _read_only_folder(tmp_path)
    with pytest.raises(ValidationError, match="permission denied") as e:
        v.check_output_file(ro / "out.db", "sqlite")
    one_line(e)
    with pytest.raises(ValidationError, match="permission denied"):
        v.check_output_dir(ro / "rec", ("*.png",))
    if ro.is_relative_to(tmp_path):
        ro.chmod(0o755)


def test_output_dir_keeps_foreign_files(tmp_path):
    out = tmp_path / "rec"
    assert v.check_output_dir(out, ("frame_*.png", "session.json")) == out  # new
    out.mkdir()
    (out / "frame_00000.png").write_bytes(b"")
    (out / "session.json").write_text("{}")
    assert v.check_output_dir(out, ("frame_*.png", "session.json")) == out  # a previous run's output
    (out / "thesis.tex").write_text("mine")
    for force in (False, True):  # the folder is replaced whole: force never deletes someone's files
        with pytest.raises(ValidationError, match="thesis.tex"):
            v.check_output_dir(out, ("frame_*.png", "session.json"), force=force)
    with pytest.raises(ValidationError, match="not a folder"):
        v.check_output_dir(out / "session.json", ("*",))


def test_sniff_kind(tmp_path):
    (tmp_path / "a.png").write_bytes(b"\x89PNG\r\n\x1a\n....")
    assert v.sniff_kind(tmp_path / "a.png") == "png"
    _bvh(tmp_path / "b.txt")
    assert v.sniff_kind(tmp_path / "b.txt") == "bvh"
    (tmp_path / "c.bvh").write_bytes(b"\xef\xbb\xbfHIERARCHY\r\n")
    assert v.sniff_kind(tmp_path / "c.bvh") == "bvh"


def test_numbers():
    assert v.check_number("2.5", "--x", lo=0) == 2.5
    assert math.isclose(v.check_positive(1e-9, "--x"), 1e-9)
    with pytest.raises(ValidationError, match="--x must be a number"):
        v.check_number("abc", "--x")
    assert v.check_int(3.0, "--n") == 3
    with pytest.raises(ValidationError, match="integer"):
        v.check_int(3.5, "--n")
    assert v.check_mass(75) == 75.0
    with pytest.raises(ValidationError, match="--mass"):
        v.check_mass(0)


def test_not_input(tmp_path):
    clip = _bvh(tmp_path / "a.bvh")
    v.check_not_input(tmp_path / "b.bvh", [clip])
    with pytest.raises(ValidationError, match="input clips"):
        v.check_not_input(tmp_path / "." / "a.bvh", [str(clip)])


def test_memory_budget_must_exist():
    assert v.check_budget(2e9, physical=16e9) == 2e9
    with pytest.raises(ValidationError, match="lower --max-memory") as e:
        v.check_budget(1e12, physical=16e9)
    assert "931.3 GiB" in one_line(e)
    with pytest.raises(ValidationError):
        v.check_budget(0)


# ---- issue 24: numbers in range, capped time budgets, text files decoded by one helper --------------------------


def test_floor_points_are_finite_and_on_the_floor():
    import numpy as np

    from mgcore.base.validate import FLOOR_EXTENT_M, check_floor_points

    assert check_floor_points([[0, 0], [3, 4]], "--path").shape == (2, 2)
    assert check_floor_points([3, 4], "goal").shape == (1, 2)
    for bad, needle in (([[0, 0], [1e308, 0]], "1e\\+308 m from the origin"), ([[0, 0], [1e6, 0]], "±10000 m"),
                        ([[0, np.nan]], "finite"), ([[0, 0, 0]], "pairs"), ("abc", "numbers")):
        with pytest.raises(ValidationError, match=needle):
            check_floor_points(bad, "--path")
    assert check_floor_points([[FLOOR_EXTENT_M, -FLOOR_EXTENT_M]], "p").shape == (1, 2)


def test_time_budgets_are_capped_given_or_defaulted():
    from mgcore.base.validate import SECONDS_MAX, check_time_budget

    assert check_time_budget(1e9) == SECONDS_MAX  # a default computed from a long path is capped too
    assert check_time_budget(10.0, need_s=5.0) == 10.0
    with pytest.raises(ValidationError, match="needs about 7500 s"):
        check_time_budget(1e6, need_s=7500.0)
    with pytest.raises(ValidationError, match="finite"):
        check_time_budget(float("inf"))


def test_a_huge_memory_size_is_printed_in_a_few_digits():
    from mgcore.base.validate import check_budget

    with pytest.raises(ValidationError) as info:
        check_budget(1e300, physical=16 * 1024**3)
    assert "1e+300 bytes" in str(info.value) and len(str(info.value)) < 120


def test_text_files_decode_with_one_helper(tmp_path):
    from mgcore.base.validate import read_text_file

    good = tmp_path / "path.json"
    good.write_bytes(b"\xef\xbb\xbf[[0, 0], [1, 0]]")
    assert read_text_file(good) == "[[0, 0], [1, 0]]"
    binary = tmp_path / "script.json"
    binary.write_bytes(bytes(range(256)))
    with pytest.raises(ValidationError, match=r"script\.json: not a text file \(it holds NUL bytes\)"):
        read_text_file(binary, "script")
    latin = tmp_path / "grid.json"
    latin.write_bytes(b'{"pc": [0.1]}\n{"caf\xe9"}')
    with pytest.raises(ValidationError, match=r"grid\.json:2: not UTF-8 text \(byte 0xe9"):
        read_text_file(latin, "grid file")
    with pytest.raises(ValidationError, match="is a folder, not a script"):
        read_text_file(tmp_path, "script")
    with pytest.raises(ValidationError, match="cannot read the script"):
        read_text_file(tmp_path / "missing.json", "script")
