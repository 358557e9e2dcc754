"""mgcore.motion.dataset on the real clips: units, groups, frame rates, joint order."""

from __future__ import annotations

import numpy as np
import pytest

from mgcore.motion.bvh import read_bvh
from mgcore.motion.dataset import UNIT_CANDIDATES, detect_scale, load_motions


@pytest.mark.parametrize("dataset, n_clips", [("games105", 6), ("cmu131", 3), ("cmu-walks", 12)])
def test_each_shared_data_set_is_one_skeleton_group(shared_bvh, dataset, n_clips):
    # Counted per data set: the shared folder grows, and each data set is one subject's skeleton.
    result = load_motions(shared_bvh / dataset, fps=30)
    assert result.errors == []
    assert [g.n_clips for g in result.groups] == [n_clips]


def test_units_are_detected(shared_bvh):
    cmu = load_motions(shared_bvh / "cmu131", fps=30).groups[0]
    games = load_motions(shared_bvh / "games105", fps=30).groups[0]
    np.testing.assert_allclose(cmu.scale_to_m, UNIT_CANDIDATES["cmu"])
    np.testing.assert_allclose(games.scale_to_m, 1.0)
    # A standing adult: 1.3–1.9 m of joint extent (End Sites sit inside the skin, so below stature).
    assert np.all((cmu.height_m > 1.3) & (cmu.height_m < 1.9))
    assert np.all((games.height_m > 1.4) & (games.height_m < 1.9))
    # Feet on the ground: the lowest joint of a walking clip stays within 10 cm of y = 0.
    assert abs(np.percentile(games.world_pos_m[..., 1].min(axis=1), 50)) < 0.1


def test_scale_override_and_cm_detection(shared_bvh):
    sk = read_bvh(shared_bvh / "games105" / "walkF.bvh").skeleton
    assert detect_scale(sk.scaled(100.0))[0] == UNIT_CANDIDATES["cm"]
    assert detect_scale(sk.scaled(1000.0))[0] == UNIT_CANDIDATES["mm"]
    g = load_motions(shared_bvh / "games105" / "walkF.bvh", fps=30, scale=0.5).groups[0]
    np.testing.assert_allclose(g.scale_to_m, 0.5)
    with pytest.raises(ValueError, match="--scale"):
        detect_scale(sk.scaled(10.0))


def test_resampling_to_common_rate(shared_bvh):
    native = load_motions(shared_bvh / "cmu131", fps=0).groups[0]
    assert native.n_frames == 3343 and native.fps == pytest.approx(120.0, rel=1e-4)
    g30 = load_motions(shared_bvh / "cmu131", fps=30).groups[0]
    assert g30.fps == 30.0
    durations_native = np.diff(native.clip_ranges, axis=1)[:, 0] / native.fps
    durations_30 = np.diff(g30.clip_ranges, axis=1)[:, 0] / 30.0
    assert np.all(np.abs(durations_native - durations_30) <= 1.5 / 30.0)
    # A resampled frame equals the native frame at the same time (every 4th frame at 120 → 30 fps).
    np.testing.assert_allclose(g30.world_pos_m[:50], native.world_pos_m[:200:4], atol=2e-3)
    with pytest.raises(ValueError, match="--fps"):
        load_motions(shared_bvh / "games105", fps=0)  # 60 and 100 fps in one group


def test_child_order_differences_are_reconciled(shared_bvh):
    # walkF.bvh lists the hierarchy's children in another order than walk_forward.bvh: one group, one joint order.
    group = load_motions(shared_bvh / "games105", fps=30).groups[0]
    alone = load_motions(shared_bvh / "games105" / "walkF.bvh", fps=30).groups[0]
    c = group.clip_by_name("walkF")
    index = [alone.skeleton.names.index(n) for n in group.skeleton.names]
    np.testing.assert_allclose(group.world_pos_m[group.clip_slice(c)], alone.world_pos_m[:, index], atol=1e-12)
    assert np.all(group.skeleton.parents[1:] < np.arange(1, group.skeleton.n_joints))


# --- Real motion capture as it comes (issue 12): cmu-walks, as the cgspeed converter left it ---------------------


@pytest.fixture(scope="module")
def cmu_walks(shared_bvh):
    return load_motions(shared_bvh / "cmu-walks", fps=30).groups[0]


def test_cmu_walks_speeds_heights_and_momentum(cmu_walks):
    from mgcore.physics.body import build_body, compute_momentum

    g = cmu_walks
    assert g.n_clips == 12 and np.all(g.trimmed_frames >= 1)
    speed = dict(zip(g.clip_names, g.mean_root_speed_m_s()))
    # SOURCE.md: 0.94–1.90 m/s; 07_12 is a steady 1.9 m/s brisk walk (2.91 m/s with the zero frame's 2.25 m jump).
    assert 1.8 <= speed["07_12"] <= 2.0
    assert all(0.9 <= v <= 2.0 for v in speed.values()), speed
    # Mean hip height about 0.93 m (SOURCE.md); joint extent of one standing subject, the same for every take.
    assert np.all((g.height_m > 1.3) & (g.height_m < 1.6)) and np.ptp(g.height_m) < 0.03
    hip = np.array([g.root_pos_m[g.clip_slice(c), 1].mean() for c in range(g.n_clips)])
    assert np.all(np.abs(hip - 0.93) < 0.05), hip
    # A steady walk's mean |p| is M·v, per clip, within 10 % (no spike from a T-pose or a 2 m jump).
    body = build_body(g.skeleton, mass_kg=75.0)
    p = np.linalg.norm(compute_momentum(g, body).linear, axis=1)
    for c in range(g.n_clips):
        mv = 75.0 * speed[g.clip_names[c]]
        assert abs(p[g.clip_slice(c)].mean() - mv) < 0.1 * mv, g.clip_names[c]


def test_cmu_walks_untrimmed_show_the_artefacts(shared_bvh, cmu_walks):
    raw = load_motions(shared_bvh / "cmu-walks" / "07_12.bvh", fps=0, trim="none").groups[0]
    assert raw.n_frames == 264 and raw.trimmed_frames.tolist() == [0]
    assert raw.mean_root_speed_m_s()[0] > 2.5  # the 2.25 m jump out of the zero frame
    trimmed = load_motions(shared_bvh / "cmu-walks" / "07_12.bvh", fps=0).groups[0]
    assert trimmed.n_frames == 262 and trimmed.native_frames.tolist() == [264]
    np.testing.assert_allclose(trimmed.world_pos_m, raw.world_pos_m[2:])


def test_resampling_that_would_not_fit_is_refused_before_allocating(shared_bvh):
    import resource
    import time

    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match=r"lower --fps") as info:
        load_motions(shared_bvh / "cmu-walks", fps=1e6)
    assert time.perf_counter() - t0 < 10.0 and "\n" not in str(info.value)
    assert "1e+06 fps" in str(info.value) and "GiB" in str(info.value)
    assert (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before) * 1024 < 1e9  # ru_maxrss is KiB on Linux
    with pytest.raises(ValueError, match=r"limit of 1\.0 MiB; lower --fps"):
        load_motions(shared_bvh / "cmu-walks" / "07_01.bvh", fps=30, max_memory_bytes=2**20)


def test_loader_options_are_checked_and_recorded(shared_bvh):
    with pytest.raises(ValueError, match="trim must be one of auto, none"):
        load_motions(shared_bvh / "games105", trim="yes")
    result = load_motions(shared_bvh / "games105" / "idle.bvh", fps=30, trim="none", root_offset="add")
    assert result.options == {"fps": 30, "scale": None, "trim": "none", "root_offset": "add", "group_by": "names",
                              "filter_hz": 6.0}
    assert result.groups[0].load_options == {"trim": "none", "root_offset": "add", "group_by": "names",
                                             "filter_hz": 6.0}
    with pytest.raises(ValueError, match="--filter-hz must be"):
        load_motions(shared_bvh / "games105", filter_hz="fast")
    assert load_motions(shared_bvh / "games105" / "idle.bvh", filter_hz="auto").options["filter_hz"] == "auto"


def test_scale_must_give_a_plausible_human(games105_30fps):
    from mgcore.base.validate import ValidationError
    from mgcore.motion.dataset import LoadResult, check_scale, rest_extent

    result = LoadResult(groups=[games105_30fps], errors=[], root="games105")
    check_scale(result, None)  # detected: already checked by the loader
    h = rest_extent(games105_30fps.skeleton)
    assert 1.2 <= h <= 2.2
    # An explicit scale that made the loaded skeleton 1,000x too tall: refused, with a scale that would fit.
    big = LoadResult(groups=[_scaled(games105_30fps, 1000.0)], errors=[], root="x")
    with pytest.raises(ValidationError) as e:
        check_scale(big, 1000.0)
    msg = str(e.value)
    assert "\n" not in msg and "--force" in msg and "m tall" in msg
    check_scale(big, 1000.0, force=True)


def _scaled(group, factor):
    import dataclasses

    sk = dataclasses.replace(group.skeleton, offsets=group.skeleton.offsets * factor)
    return dataclasses.replace(group, skeleton=sk)


# ---- issue 24: position channels on any joint; a static top joint above the joint that walks ----------------------


def six_channel_with_static_top(src, top_rot_deg=(0.0, 0.0, 0.0), top_pos=(0.0, 0.0, 0.0)) -> str:
    """`src` as another pipeline writes it: a static top joint 'Reference' above its root, and every joint with 6
    channels (the non-root joints' position channels holding their OFFSET, as such exporters write them)."""
    bvh = read_bvh(src)
    sk, cols = bvh.skeleton, bvh.channel_columns()
    children = [[] for _ in sk.names]
    for j, p in enumerate(sk.parents):
        if p >= 0:
            children[p].append(j)
    out = ["HIERARCHY", "ROOT Reference", "{", f"\tOFFSET {top_pos[0]!r} {top_pos[1]!r} {top_pos[2]!r}",
           "\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"]
    data = [np.tile(np.array([*top_pos, top_rot_deg[2], top_rot_deg[0], top_rot_deg[1]], float), (bvh.n_frames, 1))]

    def emit(j, depth):
        pad = "\t" * depth
        offset = f"{pad}\tOFFSET {' '.join(repr(float(v)) for v in sk.offsets[j])}"
        if sk.is_end_site[j]:
            out.extend([f"{pad}End Site", f"{pad}{{", offset, f"{pad}}}"])
            return
        chans, vals = list(bvh.channels[j]), bvh.motion[:, cols[j]]
        if not any(c.endswith("position") for c in chans):
            chans = ["Xposition", "Yposition", "Zposition", *chans]
            vals = np.concatenate([np.tile(sk.offsets[j], (bvh.n_frames, 1)), vals], axis=1)
        out.extend([f"{pad}JOINT {sk.names[j]}", f"{pad}{{", offset, f"{pad}\tCHANNELS {len(chans)} {' '.join(chans)}"])
        data.append(vals)
        for c in children[j]:
            emit(c, depth + 1)
        out.append(f"{pad}}}")

    emit(0, 1)
    out += ["}", "MOTION", f"Frames: {bvh.n_frames}", f"Frame Time: {bvh.frame_time_s!r}"]
    rows = np.concatenate(data, axis=1)
    return "\n".join(out) + "\n" + "\n".join(" ".join(repr(float(v)) for v in r) for r in rows) + "\n"


@pytest.fixture(scope="module")
def rerooted_pair(shared_bvh, tmp_path_factory):
    """(original folder, the same clips with a static top joint and 6 channels everywhere)."""
    base = tmp_path_factory.mktemp("static-top")
    (base / "a").mkdir()
    (base / "b").mkdir()
    for name in ("walk_forward", "walk_and_turn_left", "run_forward"):
        src = shared_bvh / "games105" / f"{name}.bvh"
        (base / "a" / f"{name}.bvh").write_bytes(src.read_bytes())
        (base / "b" / f"{name}.bvh").write_text(six_channel_with_static_top(src))
    return base / "a", base / "b"


def test_a_static_top_joint_is_folded_into_the_joint_that_walks(rerooted_pair):
    a, b = (load_motions(p) for p in rerooted_pair)
    ga, gb = a.groups[0], b.groups[0]
    assert gb.skeleton.names == ga.skeleton.names and gb.skeleton.topology_key() == ga.skeleton.topology_key()
    assert gb.clip_static_top == ["Reference"] * 3 and ga.clip_static_top == [None] * 3
    np.testing.assert_allclose(gb.root_pos_m, ga.root_pos_m, atol=1e-9)
    np.testing.assert_allclose(gb.world_pos_m, ga.world_pos_m, atol=1e-9)  # the same FK
    np.testing.assert_allclose(gb.mean_root_speed_m_s(), ga.mean_root_speed_m_s(), rtol=1e-9)
    assert ga.mean_root_speed_m_s().min() > 0.5  # it walks (not on the spot, as the mean offset made it)
    assert any("'Reference' is static and 'RootJoint' under it carries the motion" in w for w in b.warnings)
    assert not any("mean offset" in w for w in b.warnings)


def test_the_folded_file_gives_the_same_walk(rerooted_pair, tmp_path):
    from mgcore.database.cache import load_or_build
    from mgcore.synthesis.graph import build_graph
    from mgcore.synthesis.walk import Walker

    walks = []
    for folder in rerooted_pair:
        group = load_motions(folder).groups[0]
        (db,), _ = load_or_build([group], cache_dir=tmp_path / folder.name, warn=lambda msg: None)
        frames = Walker(build_graph(db, group, "pointcloud", 0.05, 0, 0), seed=3).take_seconds(4.0)
        walks.append(frames)
    np.testing.assert_allclose(walks[1].root_pos_m, walks[0].root_pos_m, atol=1e-6)
    np.testing.assert_allclose(walks[1].local_quat, walks[0].local_quat, atol=1e-6)


def test_a_rotated_static_top_moves_the_root_as_blenders_fk_does(shared_bvh, tmp_path):
    from mgcore.motion.kinematics import euler_to_quat, quat_to_matrix

    src = shared_bvh / "games105" / "walk_forward.bvh"
    (tmp_path / "b.bvh").write_text(six_channel_with_static_top(src, top_rot_deg=(0.0, 90.0, 0.0),
                                                                top_pos=(3.0, 0.0, -2.0)))
    ga = load_motions(src).groups[0]
    gb = load_motions(tmp_path / "b.bvh").groups[0]
    r = quat_to_matrix(euler_to_quat(np.array([[0.0, 0.0, 90.0]]), "ZXY"))[0]  # the file's Z X Y channels: Y 90°
    # Every joint's world position is the top joint's fixed transform applied to the original's
    np.testing.assert_allclose(gb.world_pos_m, ga.world_pos_m @ r.T + [3.0, 0.0, -2.0], atol=1e-6)
    np.testing.assert_allclose(gb.mean_root_speed_m_s(), ga.mean_root_speed_m_s(), rtol=1e-6)


def test_a_top_joint_that_moves_stays_the_root(shared_bvh, tmp_path):
    src = shared_bvh / "games105" / "walk_forward.bvh"
    text = six_channel_with_static_top(src)
    lines = text.splitlines()
    first = lines.index("MOTION") + 3
    vals = lines[first].split()
    vals[0] = "0.5"  # the top joint moves on one frame: not a static reference node
    lines[first] = " ".join(vals)
    (tmp_path / "moving.bvh").write_text("\n".join(lines) + "\n")
    g = load_motions(tmp_path / "moving.bvh", trim="none").groups[0]
    assert g.skeleton.names[0] == "Reference" and g.clip_static_top == [None]
