"""mgcore.motion.bvh: parsing any channel layout, precise errors for bad files, and lossless writing."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import FIXTURES

from mgcore.motion.bvh import BVHError, parse_bvh_text, read_bvh, write_bvh
from mgcore.motion.dataset import load_motions
from mgcore.motion.kinematics import forward_kinematics

TINY = FIXTURES / "good" / "tiny.bvh"

# fixture name → (1-based line the error must name, or None; words the message must contain)
BAD = {
    "truncated_motion": (34, "truncated MOTION"),
    "wrong_value_count": (35, "has 17 values"),
    "non_numeric": (34, "'abc' is not a number"),
    "missing_frames": (31, "expected 'Frames: ...'"),
    "bad_frames": (31, "bad 'Frames:' value"),
    "negative_frames": (31, "bad 'Frames:' value"),
    "missing_frame_time": (32, "expected 'Frame Time: ...'"),
    "zero_frame_time": (32, "must be > 0"),
    "negative_frame_time": (32, "must be > 0"),
    "unbalanced_close": (16, "unbalanced braces"),
    "unbalanced_open": (29, "unbalanced braces"),
    "unknown_channel": (9, "unknown channel name 'Wrotation'"),
    "nan_value": (34, "'nan' is not finite"),
    "inf_value": (35, "'inf' is not finite"),
    "channel_count_mismatch": (22, "CHANNELS says 4 but lists 3"),
    "missing_offset": (None, "has no OFFSET"),
    "no_hierarchy": (1, "expected 'HIERARCHY'"),
    "extra_frames": (36, "more frame lines"),
    "empty": (None, "HIERARCHY"),
    "frame_time_ms": (32, "milliseconds? (8.33333 ms = 120 fps"),
    "frame_time_huge": (32, "outside the plausible 1-1000 fps"),
    "frame_time_tiny": (32, "'Frame Time: 0.000001' is 1e+06 fps, outside the plausible 1-1000 fps"),
}


def test_tiny_file_parses_every_layout():
    bvh = read_bvh(TINY)
    sk = bvh.skeleton
    assert sk.names == ("mixamorig:Hips", "Left Leg", "Left Leg_End", "Spine", "Head", "Head_End")
    assert sk.parents.tolist() == [-1, 0, 1, 0, 3, 4]
    assert sk.is_end_site.tolist() == [False, False, True, False, False, True]
    assert bvh.channels[0][3:] == ("Zrotation", "Xrotation", "Yrotation")
    assert bvh.channels[3] == ("Xposition", "Yposition", "Zposition", "Yrotation", "Zrotation", "Xrotation")
    assert bvh.motion.shape == (3, 18)
    assert bvh.frame_time_s == pytest.approx(0.0333333)
    np.testing.assert_allclose(sk.offsets[2], [0.0, -45.0, 5.0])
    assert len(bvh.sha256) == 64


@pytest.mark.parametrize("name", sorted(BAD))
def test_malformed_file_names_file_line_and_problem(name):
    path = FIXTURES / "bad" / f"{name}.bvh"
    line, words = BAD[name]
    with pytest.raises(BVHError) as info:
        read_bvh(path)
    err = info.value
    assert err.path == str(path)
    assert words in err.message
    if line is not None:
        assert err.line == line, str(err)
        assert str(err).startswith(f"{path}:{line}: ")


def test_at_least_twelve_malformed_fixtures():
    assert len(list((FIXTURES / "bad").glob("*.bvh"))) >= 12 and len(BAD) >= 12


def test_folder_with_bad_files_loads_the_good_ones(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "GOOD.BVH").write_bytes(TINY.read_bytes())
    for name in ("non_numeric", "truncated_motion"):
        (tmp_path / f"{name}.bvh").write_bytes((FIXTURES / "bad" / f"{name}.bvh").read_bytes())
    result = load_motions(tmp_path, fps=30, scale=0.01)
    assert [g.clip_names for g in result.groups] == [["sub/GOOD"]]
    assert len(result.errors) == 2
    for err in result.errors:
        assert "\n" not in str(err) and str(err).startswith(err.path)


def test_whitespace_and_case_variants():
    text = TINY.read_text().replace("\t", "   ").replace("CHANNELS 3 Xrotation", "CHANNELS   3  xrotation")
    text = text.replace("Frame Time:", "Frame   Time:")
    bvh = parse_bvh_text(text, "variant.bvh")
    assert bvh.channels[1][0] == "Xrotation"
    np.testing.assert_array_equal(bvh.motion, read_bvh(TINY).motion)


def _world_positions(path, scale):
    group = load_motions(path, fps=0, scale=scale).groups[0]
    return group, group.world_pos_m


def test_write_read_roundtrip_world_positions(tmp_path):
    group, before = _world_positions(TINY, 0.01)
    out = tmp_path / "out.bvh"
    write_bvh(out, group.skeleton, group.root_pos_m, group.local_quat, group.dt_s, rotation_order="ZXY")
    _, after = _world_positions(out, 1.0)
    assert np.abs(after - before).max() < 1e-6


@pytest.mark.parametrize("order", ["XYZ", "ZYX", "YXZ"])
def test_roundtrip_real_clip_any_order(shared_bvh, tmp_path, order):
    group, before = _world_positions(shared_bvh / "cmu131" / "131_03.bvh", None)
    out = tmp_path / "131_03.bvh"
    write_bvh(out, group.skeleton, group.root_pos_m, group.local_quat, group.dt_s, rotation_order=order,
              units_per_m=100.0)
    _, after = _world_positions(out, 0.01)
    assert np.abs(after - before).max() < 1e-6


def test_pypi_parser_reads_mg_output(shared_bvh, tmp_path):
    bvh_pkg = pytest.importorskip("bvh", reason="the PyPI 'bvh' parser is a test dependency")
    group, _ = _world_positions(shared_bvh / "games105" / "walkF.bvh", None)
    out = tmp_path / "walkF.bvh"
    write_bvh(out, group.skeleton, group.root_pos_m, group.local_quat, group.dt_s)
    mocap = bvh_pkg.Bvh(out.read_text())
    assert mocap.nframes == group.n_frames
    assert mocap.frame_time == pytest.approx(group.dt_s, rel=1e-6)
    joints = [n for n, end in zip(group.skeleton.names, group.skeleton.is_end_site) if not end]
    assert mocap.get_joints_names() == joints
    frame = 7
    values = mocap.frame_joint_channels(frame, joints[1], ["Zrotation", "Xrotation", "Yrotation"])
    mine = read_bvh(out)
    np.testing.assert_allclose(values, mine.motion[frame, 6:9])


def test_write_is_atomic_and_leaves_no_temp_file(tmp_path):
    group, _ = _world_positions(TINY, 0.01)
    out = tmp_path / "a.bvh"
    out.write_text("previous content")
    bad_quat = group.local_quat[:, :2]  # wrong shape: the write must fail before touching the file
    with pytest.raises(ValueError):
        write_bvh(out, group.skeleton, group.root_pos_m, bad_quat, group.dt_s)
    assert out.read_text() == "previous content"
    write_bvh(out, group.skeleton, group.root_pos_m, group.local_quat, group.dt_s)
    assert [p.name for p in tmp_path.iterdir()] == ["a.bvh"]


def test_forward_kinematics_of_parsed_tiny_file():
    # tiny.bvh: root OFFSET 0 90 0 with channels 0 0 0 in frame 0; Spine OFFSET 0 10 0 with position channels 0 0 0.
    # Position channels replace the OFFSET (METHOD.md §5, Blender's reading): the root at its channels, Spine at its
    # channels (their mean: mg keeps one offset per joint), i.e. on the root.
    group = load_motions(TINY, fps=0, scale=0.01, trim="none").groups[0]
    np.testing.assert_allclose(group.root_pos_m[0], [0.0, 0.0, 0.0])
    np.testing.assert_allclose(group.world_pos_m[0, 1], [0.1, -0.45, 0.0], atol=1e-12)
    np.testing.assert_allclose(group.skeleton.offsets[0], 0.0)
    np.testing.assert_allclose(group.skeleton.offsets[3], 0.0)
    pos, _ = forward_kinematics(group.skeleton.parents, group.skeleton.offsets, group.local_quat, group.root_pos_m)
    np.testing.assert_allclose(pos, group.world_pos_m)
    # The other reading, OFFSET + channels: frame 0's root at the OFFSET, the leg joint at root + its offset.
    added = load_motions(TINY, fps=0, scale=0.01, trim="none", root_offset="add").groups[0]
    np.testing.assert_allclose(added.root_pos_m[0], [0.0, 0.9, 0.0])
    np.testing.assert_allclose(added.world_pos_m[0, 1], [0.1, 0.45, 0.0], atol=1e-12)
    np.testing.assert_allclose(added.skeleton.offsets[3], [0.0, 0.1, 0.0], atol=1e-12)
    np.testing.assert_allclose(added.root_pos_m[1:] - added.root_pos_m[:1], group.root_pos_m[1:], atol=1e-12)


ROOT_OFFSET = FIXTURES / "real_world" / "root_offset.bvh"  # OFFSET 0 93.5 0 cm, absolute root channels (cm)


def test_non_zero_root_offset_with_absolute_channels_stands_on_the_floor():
    group = load_motions(ROOT_OFFSET, fps=0).groups[0]
    assert group.scale_to_m[0] == 0.01
    lowest = group.world_pos_m[..., 1].min(axis=1)  # [F] the lowest joint of each frame
    assert np.all(np.abs(lowest) < 0.05), lowest  # feet on the floor, as Blender shows it
    floating = load_motions(ROOT_OFFSET, fps=0, root_offset="add").groups[0]
    np.testing.assert_allclose(floating.world_pos_m[..., 1].min(axis=1) - lowest, 0.935, atol=1e-9)


@pytest.mark.parametrize("reading", ["replace", "add"])
def test_export_writes_root_offset_zero_and_reads_back_identically(tmp_path, reading):
    group = load_motions(ROOT_OFFSET, fps=0, root_offset=reading).groups[0]
    out = tmp_path / "walk.bvh"
    write_bvh(out, group.skeleton, group.root_pos_m, group.local_quat, group.dt_s)
    written = read_bvh(out)
    np.testing.assert_array_equal(written.skeleton.offsets[0], 0.0)
    np.testing.assert_allclose(written.motion[:, :3], group.root_pos_m, atol=1e-6)  # absolute root channels
    for again in ("replace", "add"):  # every reader agrees on mg's export
        back = load_motions(out, fps=0, root_offset=again, scale=1.0).groups[0]
        assert np.abs(back.world_pos_m - group.world_pos_m).max() < 1e-5


def test_absurd_frame_time_fails_fast_in_one_line():
    import time

    for name in ("frame_time_huge", "frame_time_ms", "frame_time_tiny"):
        t0 = time.perf_counter()
        result = load_motions(FIXTURES / "bad" / f"{name}.bvh", fps=30)
        assert time.perf_counter() - t0 < 2.0
        assert result.groups == [] and len(result.errors) == 1
        assert "\n" not in str(result.errors[0]) and ":32: " in str(result.errors[0])


def test_reload_at_the_written_rate_keeps_every_frame(shared_bvh, tmp_path):
    group = load_motions(shared_bvh / "games105" / "walk_and_turn_left.bvh", fps=30).groups[0]
    out = tmp_path / "w.bvh"
    write_bvh(out, group.skeleton, group.root_pos_m, group.local_quat, group.dt_s)
    again = load_motions(out, fps=30).groups[0]
    assert again.n_frames == group.n_frames
    assert np.abs(again.world_pos_m - group.world_pos_m).max() < 1e-5


def test_mg_walk_export_from_a_root_offset_file_stands_on_the_floor(tmp_path, capsys, monkeypatch):
    from mgcore.cli import main

    monkeypatch.setenv("MG_CACHE_DIR", str(tmp_path / "cache"))
    out = tmp_path / "walk.bvh"
    assert main(["walk", str(ROOT_OFFSET), "--fps", "60", "--seconds", "2", "--out", str(out)]) == 0
    capsys.readouterr()
    written = read_bvh(out)
    np.testing.assert_array_equal(written.skeleton.offsets[0], 0.0)
    # Blender's reading (channels replace OFFSET) and the other one (OFFSET + channels) agree, feet on the floor.
    replace = load_motions(out, fps=0).groups[0]
    add = load_motions(out, fps=0, root_offset="add").groups[0]
    np.testing.assert_array_equal(replace.world_pos_m, add.world_pos_m)
    assert np.abs(replace.world_pos_m[..., 1].min(axis=1)).max() < 0.05


# ---- issue 24: huge values, duplicate joint names, binary tokens ---------------------------------------------------


def _tiny_lines() -> list[str]:
    return TINY.read_text().splitlines()


@pytest.mark.parametrize("value", ["1e308", "-2e7", "1e300"])
def test_a_huge_motion_value_is_an_error_naming_file_and_line(value):
    lines = _tiny_lines()
    row = lines.index("MOTION") + 4  # the second frame line (0-based)
    vals = lines[row].split()
    vals[3] = value
    lines[row] = " ".join(vals)
    with pytest.raises(BVHError, match=rf"clip\.bvh:{row + 1}: frame 1, value 4: '{value}' is out of range"):
        parse_bvh_text("\n".join(lines), "clip.bvh")


def test_a_huge_offset_is_an_error_naming_its_line():
    text = TINY.read_text().replace("OFFSET 10.0 -45.0 0.0", "OFFSET 1e308 -45.0 0.0")
    with pytest.raises(BVHError, match=r"clip\.bvh:8: OFFSET value '1e308' is out of range"):
        parse_bvh_text(text, "clip.bvh")


def test_values_up_to_the_limit_still_load():
    from mgcore.motion.bvh import VALUE_MAX

    lines = _tiny_lines()
    row = lines.index("MOTION") + 3
    vals = lines[row].split()
    vals[4] = repr(VALUE_MAX)  # ten million degrees: unwrapped, but a number
    lines[row] = " ".join(vals)
    assert parse_bvh_text("\n".join(lines), "clip.bvh").motion[0, 4] == VALUE_MAX


def test_two_joints_of_one_name_are_an_error_naming_both_lines():
    text = TINY.read_text().replace("JOINT Spine", "JOINT Left   Leg")
    with pytest.raises(BVHError, match=r"clip\.bvh:15: joint name 'Left Leg' is used twice \(line 6 and line 15\)"):
        parse_bvh_text(text, "clip.bvh")


def test_a_run_of_nul_bytes_is_not_echoed_in_full():
    text = TINY.read_text().replace("OFFSET 10.0 -45.0 0.0", "OFFSET 10.0 -45.0 " + "\x00" * 100)
    with pytest.raises(BVHError) as info:
        parse_bvh_text(text, "clip.bvh")
    msg = str(info.value)
    assert msg.count("\\x00") <= 4 and "(100 characters)" in msg and len(msg) < 120
