"""mgcore.physics.quality and `mg quality`: foot contact and skate (MANN), continuity, momentum jumps, bootstrap
intervals."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mgcore.cli import main
from mgcore.motion.bvh import Skeleton
from mgcore.physics import quality

H = quality.CONTACT_HEIGHT_M

# A minimal biped: root, two legs (hip -> knee -> ankle -> toe -> end).
NAMES = ["Hips", "LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase", "LeftToeBase_End",
         "RightUpLeg", "RightLeg", "RightFoot", "RightToeBase", "RightToeBase_End"]
PARENTS = np.array([-1, 0, 1, 2, 3, 4, 0, 6, 7, 8, 9])
OFFSETS = np.array([[0, 0, 0], [0.1, -0.05, 0], [0, -0.43, 0], [0, -0.43, 0], [0, -0.05, 0.13], [0, 0, 0.06],
                    [-0.1, -0.05, 0], [0, -0.43, 0], [0, -0.43, 0], [0, -0.05, 0.13], [0, 0, 0.06]], float)
SKELETON = Skeleton(NAMES, PARENTS, OFFSETS, np.array([n.endswith("_End") for n in NAMES]))
LTOE, RTOE = 4, 9


def motion(n: int, toe_y: np.ndarray, toe_x: np.ndarray) -> np.ndarray:
    """[n, J, 3] positions: every joint still at its rest place but the two toes, which follow (toe_x, toe_y)."""
    rest = np.zeros((len(NAMES), 3))
    for j, p in enumerate(PARENTS):
        rest[j] = OFFSETS[j] + (rest[p] if p >= 0 else np.array([0.0, 1.0, 0.0]))
    pos = np.broadcast_to(rest, (n, len(NAMES), 3)).copy()
    for j, side in ((LTOE, 0.1), (RTOE, -0.1)):
        pos[:, j] = np.stack([side + toe_x, toe_y, np.zeros(n)], axis=1)
    return pos


def test_foot_joints_on_the_known_skeletons():
    from mgcore.motion.synth import build_skeleton

    sk = build_skeleton()
    assert [sk.names[j] for j in quality.foot_joints(sk)] == ["LeftToeBase", "RightToeBase"]
    assert list(quality.foot_joints(SKELETON)) == [LTOE, RTOE]
    # Without toe joints, the foot's own end (the distal joint of the foot bone) stands in.
    keep = [0, 1, 2, 3, 4, 6, 7, 8, 9]
    names = [NAMES[i] for i in keep]
    names[4], names[8] = "LeftFoot_End", "RightFoot_End"
    parents = np.array([-1, 0, 1, 2, 3, 0, 5, 6, 7])
    no_toes = Skeleton(names, parents, OFFSETS[keep], np.array([False] * 4 + [True] + [False] * 3 + [True]))
    assert [no_toes.names[j] for j in quality.foot_joints(no_toes)] == ["LeftFoot_End", "RightFoot_End"]
    arm = Skeleton(["Hips", "LeftArm", "LeftForeArm"], np.array([-1, 0, 1]), np.eye(3) * 0.3,
                   np.array([False, False, True]))
    with pytest.raises(ValueError, match="no foot found"):
        quality.foot_joints(arm)


def test_skate_is_the_mann_formula():
    n, dt, v = 40, 1 / 30, 0.5
    x = v * dt * np.arange(n)
    for h, weight in ((0.0, 1.0), (H / 2, 2.0 - 2.0 ** 0.5), (0.9 * H, 2.0 - 2.0 ** 0.9), (H, 0.0), (0.1, 0.0)):
        y = np.full(n, h)
        y[:3] = 0.0  # the floor: the 5th percentile of the toe heights is 0
        fq = quality.frame_quality(motion(n, y, x), SKELETON, dt)
        assert fq.floor_m[0] == pytest.approx(0.0, abs=1e-12)
        np.testing.assert_allclose(fq.toe_speed_m_s, v, rtol=1e-9)
        np.testing.assert_allclose(fq.skate_m_s[3:], v * weight, rtol=1e-9, atol=1e-12)
        assert (fq.contact[3:] == (h < H)).all()


def test_planted_feet_do_not_skate_and_clip_boundaries_are_not_crossed():
    n = 30
    y = np.zeros(n)
    a = motion(n, y, np.zeros(n))
    b = motion(n, y + 0.3, np.full(n, 5.0))  # a second clip 5 m away and 30 cm up: its own floor, no jump
    pos = np.concatenate([a, b])
    fq = quality.frame_quality(pos, SKELETON, 1 / 30, np.array([[0, n], [n, 2 * n]]))
    assert fq.skate_m_s.max() == 0.0 and fq.contact.all()
    np.testing.assert_allclose(fq.floor_m, [0.0, 0.3])
    assert np.nanmax(fq.root_dv_m_s) == 0.0 and np.isnan(fq.root_dv_m_s[[0, n - 1, n, 2 * n - 1]]).all()
    # One clip over the same frames: the 5 m jump shows as skate and as a COM velocity jump.
    one = quality.frame_quality(pos, SKELETON, 1 / 30)
    assert one.skate_m_s.max() > 10.0


def test_local_floor_follows_a_floor_that_is_not_level():
    """Steps on a slope (the planted toe 2 cm higher at each step, as in cmu-walks): one floor per clip finds only
    the first steps in contact; a 1 s local floor finds every stance. On level ground both agree."""
    dt, n = 1 / 30, 240
    t = np.arange(n)
    step = t // 30  # a 1 s step: 20 frames planted, 10 frames of swing 8 cm up
    swing = (t % 30) >= 20
    level = np.where(swing, 0.08 * np.sin(np.pi * ((t % 30) - 20) / 10), 0.0)
    x = np.cumsum(np.where(swing, 0.1, 0.0))
    sloped = level + 0.02 * step
    clip = quality.frame_quality(motion(n, sloped, x), SKELETON, dt)
    local = quality.frame_quality(motion(n, sloped, x), SKELETON, dt, floor_window_s=1.0)
    planted = ~swing
    assert clip.contact[planted].mean() < 0.4
    assert local.contact[planted].all() and not local.contact[swing & (level > 0.03)].any()
    flat_clip = quality.frame_quality(motion(n, level, x), SKELETON, dt)
    flat_local = quality.frame_quality(motion(n, level, x), SKELETON, dt, floor_window_s=1.0)
    np.testing.assert_array_equal(flat_clip.contact, flat_local.contact)
    np.testing.assert_allclose(flat_clip.skate_m_s, flat_local.skate_m_s, atol=1e-12)
    # Clips shorter than the window and clip boundaries: the floor never mixes clips.
    two = quality.frame_quality(np.concatenate([motion(20, level[:20], x[:20]), motion(20, level[:20] + 1.0, x[:20])]),
                                SKELETON, dt, np.array([[0, 20], [20, 40]]), floor_window_s=2.0)
    np.testing.assert_allclose(two.floor_m, [0.0, 1.0], atol=1e-12)


def test_velocity_jump_and_step_jump():
    dt = 0.1
    x = np.zeros((6, 3))
    x[:, 0] = [0, 1, 2, 3, 5, 7]  # speed 10 m/s, then 20 m/s from frame 3
    r = np.array([[0, 6]])
    dv = quality.velocity_jump(x, r, dt)
    np.testing.assert_allclose(dv[1:-1], [0, 0, 10, 0])
    assert np.isnan(dv[[0, -1]]).all()
    np.testing.assert_allclose(quality.step_jump(x, r)[:-1], [1, 1, 1, 2, 2])


def test_transition_spans_and_summary():
    blending = np.zeros(40, bool)
    blending[5:10] = True
    blending[20:30] = True  # two back-to-back blends of k = 5
    spans = quality.transition_spans_from_blending(blending, 5)
    np.testing.assert_array_equal(spans, [[5, 15], [20, 30], [25, 35]])
    per_frame = np.arange(40, dtype=float)
    np.testing.assert_array_equal(quality._nanmax_spans(per_frame, spans), [14, 29, 34])
    fq = quality.frame_quality(motion(40, np.zeros(40), np.zeros(40)), SKELETON, 1 / 30)
    ref = quality.QualityReference(0.01, 0.5, 0.2, 0.2, None, None)
    s = quality.summarize(fq, blend_mask=blending, transition_spans=spans, reference=ref)
    assert s["transitions"] == 3 and s["blend_frames"] == 15 and s["foot_skate_blend_m_s"] == 0.0
    assert s["root_dv_transition_ratio"] == 0.0 and s["source_foot_skate_m_s"] == 0.01


@settings(max_examples=25, deadline=None)
@given(st.floats(-np.pi, np.pi), st.floats(-50, 50), st.floats(-50, 50), st.integers(0, 2**31 - 1))
def test_skate_is_invariant_to_yaw_and_horizontal_moves(theta, dx, dz, seed):
    rng = np.random.default_rng(seed)
    n = 25
    pos = motion(n, np.abs(rng.normal(0, 0.02, n)), np.cumsum(rng.normal(0, 0.01, n)))
    pos += rng.normal(0, 0.005, pos.shape)
    c, s = np.cos(theta), np.sin(theta)
    moved = pos.copy()
    moved[..., 0] = c * pos[..., 0] + s * pos[..., 2] + dx
    moved[..., 2] = -s * pos[..., 0] + c * pos[..., 2] + dz
    a = quality.frame_quality(pos, SKELETON, 1 / 30)
    b = quality.frame_quality(moved, SKELETON, 1 / 30)
    np.testing.assert_allclose(a.skate_m_s, b.skate_m_s, atol=1e-9)
    np.testing.assert_allclose(a.root_dv_m_s, b.root_dv_m_s, atol=1e-9)
    assert (a.skate_m_s >= 0).all()


def test_bootstrap_is_seeded_and_covers_the_mean():
    rng = np.random.default_rng(1)
    x = rng.normal(3.0, 1.0, 200)
    a = quality.bootstrap_ci(x, seed=7)
    assert a == quality.bootstrap_ci(x, seed=7) and a.n_resamples >= 1000
    assert a.low < x.mean() < a.high and a.low < 3.0 < a.high
    assert a.high - a.low == pytest.approx(2 * 1.96 / np.sqrt(200), rel=0.25)
    small = quality.bootstrap_ci(x[:20], seed=7)
    assert small.high - small.low > a.high - a.low
    paired = np.stack([x, x + 1.0], axis=1)
    d = quality.bootstrap_ci(paired, lambda s, axis: (s[..., 1] - s[..., 0]).mean(axis=axis))
    assert d.estimate == pytest.approx(1.0) and d.low == pytest.approx(1.0) and d.high == pytest.approx(1.0)
    med = quality.bootstrap_ci(x, "median")
    assert med.estimate == pytest.approx(np.median(x))
    with pytest.raises(ValueError, match="1000"):
        quality.bootstrap_ci(x, n_resamples=100)
    assert np.isnan(quality.bootstrap_ci([1.0]).low)


@pytest.fixture(scope="module")
def synth_walk(tmp_path_factory):
    """A 60 s uniform walk over the built-in set's default graph (30 fps)."""
    from mgcore.cli import build_parser
    from mgcore.cli.graph import build
    from mgcore.physics.body import build_body
    from mgcore.synthesis.walk import Walker

    _, group, graph = build(build_parser().parse_args(["walk", "--cache", str(tmp_path_factory.mktemp("cache"))]))
    walker = Walker(graph, seed=0)
    frames = walker.take_seconds(60)
    body = build_body(group.skeleton)
    return group, graph, walker, frames, body


def test_measure_walk_keys_and_speed(synth_walk):
    group, graph, walker, frames, body = synth_walk
    ref = quality.source_reference(group, body)
    starts = [t.frame for t in walker.transitions]
    q = quality.measure_walk(frames, group, body, graph.window, reference=ref, transition_frames=starts)
    assert q == quality.measure_walk(frames, group, body, graph.window, reference=ref)  # spans from the blend mask
    for key in ("foot_skate_m_s", "foot_skate_blend_m_s", "source_foot_skate_m_s", "contact_fraction",
                "root_dv_transition_ratio", "com_dv_transition_ratio", "lin_jump_transition_ratio",
                "ang_jump_transition_ratio"):
        assert isinstance(q[key], float) and np.isfinite(q[key]), key
    assert q["transitions"] == len(starts) > 0 and q["frames"] == len(frames)
    # The walk's blends skate more than the clips they come from (the 0.10 vs 0-0.06 m/s).
    assert q["foot_skate_blend_m_s"] > q["source_foot_skate_m_s"]
    assert 0.2 < q["contact_fraction"] < 0.9
    t = time.perf_counter()
    for _ in range(5):
        quality.measure_walk(frames, group, body, graph.window, reference=ref, momentum=False)
    assert (time.perf_counter() - t) / 5 < 0.05  # a few ms on an idle machine


def test_walks_are_differentiated_like_their_source(synth_walk):
    """A walk's momenta and continuity velocities come from its joint signals low-passed at the group's cutoff
    (METHOD.md §11), as the source clips' do; a group loaded with the filter off leaves walks raw."""
    from dataclasses import replace

    from mgcore.motion.kinematics import forward_kinematics

    group, graph, walker, frames, body = synth_walk
    assert quality.walk_cutoff_hz(group) == 6.0
    pos, rot = quality.walk_kinematics(frames, group)
    raw_pos, raw_rot = forward_kinematics(group.skeleton.parents, group.skeleton.offsets, frames.local_quat,
                                          frames.root_pos_m)
    assert 0 < np.abs(pos - raw_pos).max() < 0.05  # a low-pass of the same walk
    off = replace(group, filter_cutoff_hz=np.zeros(group.n_clips), filtered_pos_m=None, filtered_rot=None)
    assert quality.walk_cutoff_hz(off) == 0.0
    raw = quality.walk_kinematics(frames, off)
    assert np.array_equal(raw[0], raw_pos) and np.array_equal(raw[1], raw_rot)
    on = quality.walk_momentum(frames, group, body)
    unfiltered = quality.walk_momentum(frames, off, body)
    assert np.abs(np.diff(on.angular, axis=0)).max() < np.abs(np.diff(unfiltered.angular, axis=0)).max()
    ref = quality.source_reference(group, body)
    q = quality.measure_walk(frames, group, body, graph.window, reference=ref)
    q_off = quality.measure_walk(frames, off, body, graph.window, reference=ref)
    assert q["foot_skate_m_s"] == q_off["foot_skate_m_s"]  # foot skate scores the feet as shown
    assert q["root_dv_max_m_s"] < q_off["root_dv_max_m_s"]


def plain_skate(pos: np.ndarray, toes: list[int], dt: float) -> tuple[float, float]:
    """METHOD.md §7 written out plainly, loops over frames: floor = the 5th percentile of both toes' heights (linear
    interpolation between order statistics), central-difference horizontal speed (one-sided at the ends),
    s = v (2 - 2^(h/H)) for h < H with h clamped at 0. Returns (mean skate, contact fraction)."""
    n = len(pos)
    heights = sorted(float(pos[f, j, 1]) for f in range(n) for j in toes)
    rank = 0.05 * (len(heights) - 1)
    lo = int(rank)
    floor = heights[lo] + (rank - lo) * (heights[min(lo + 1, len(heights) - 1)] - heights[lo])
    total, contacts = 0.0, 0
    for f in range(n):
        a, b = max(f - 1, 0), min(f + 1, n - 1)
        for j in toes:
            dx = pos[b, j, 0] - pos[a, j, 0]
            dz = pos[b, j, 2] - pos[a, j, 2]
            v = (dx * dx + dz * dz) ** 0.5 / ((b - a) * dt)
            h = pos[f, j, 1] - floor
            if h < H:
                contacts += 1
                total += v * (2.0 - 2.0 ** (max(h, 0.0) / H))
    return total / (n * len(toes)), contacts / (n * len(toes))


@pytest.mark.parametrize("data, clip, toes", [("games105", "walk_and_turn_left", ("lToeJoint", "rToeJoint")),
                                              ("cmu131", "131_01", ("LeftToe", "RightToe"))])
def test_mg_quality_agrees_with_a_plain_implementation(shared_bvh, capsys, data, clip, toes):
    from mgcore.motion.dataset import load_motions

    path = shared_bvh / data / f"{clip}.bvh"
    g = load_motions(path, fps=30).groups[0]
    skate, contact = plain_skate(g.world_pos_m, [g.skeleton.names.index(t) for t in toes], g.dt_s)
    assert main(["quality", str(path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    (row,) = out["clips"]
    assert row["name"] == clip and row["frames"] == g.n_frames and row["feet"] == list(toes)
    assert skate > 0.005 and abs(row["foot_skate_m_s"] - skate) <= 0.3 * skate
    assert row["foot_skate_m_s"] == pytest.approx(skate, rel=1e-4, abs=1e-6)  # in fact the same number
    assert row["contact_fraction"] == pytest.approx(contact, abs=1e-6)
    assert out["overall"]["foot_skate_m_s"] == row["foot_skate_m_s"]


def test_mg_quality_folder_json_and_source(shared_bvh, capsys, tmp_path):
    assert main(["quality", str(shared_bvh / "games105"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["clips"]) == 6 and out["overall"]["frames"] == sum(c["frames"] for c in out["clips"])
    for c in out["clips"]:
        for key in ("name", "frames", "foot_skate_m_s", "contact_fraction", "root_dv_max_m_s", "com_dv_max_m_s",
                    "lin_jump_max_kg_m_s", "ang_jump_max_kg_m2_s", "root_dv_max_ratio"):
            assert key in c, key
        assert 0.0 <= c["foot_skate_m_s"] < 0.1
    idle = next(c for c in out["clips"] if c["name"] == "idle")
    assert idle["contact_fraction"] > 0.9 and idle["foot_skate_m_s"] < 0.01
    walk = shared_bvh / "games105" / "walk_forward.bvh"
    assert main(["quality", str(walk), "--source", str(shared_bvh / "games105"), "--json"]) == 0
    src = json.loads(capsys.readouterr().out)
    assert src["reference"]["source_foot_skate_m_s"] == pytest.approx(out["overall"]["foot_skate_m_s"], rel=1e-5)
    assert main(["quality", str(walk)]) == 0
    assert "walk_forward" in capsys.readouterr().out
    assert main(["quality", str(walk), "--floor-window", "1", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["floor_window_s"] == 1.0
    assert main(["quality", str(walk), "--floor-window", "-1"]) == 2
    assert "--floor-window" in capsys.readouterr().err
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\nROOT Hips\n{\n")
    assert main(["quality", str(bad)]) == 2
    assert "bad.bvh" in capsys.readouterr().err


def test_mg_walk_json_reports_the_walks_quality(capsys, tmp_path):
    assert main(["walk", "--seconds", "20", "--seed", "3", "--json", "--cache", str(tmp_path / "cache")]) == 0
    out = json.loads(capsys.readouterr().out)
    q = out["quality"]
    assert q["frames"] == out["frames"] and q["transitions"] == len(out["transitions"])
    for key in ("foot_skate_m_s", "foot_skate_blend_m_s", "source_foot_skate_m_s", "root_dv_transition_ratio",
                "com_dv_transition_ratio", "lin_jump_transition_ratio", "ang_jump_transition_ratio"):
        assert q[key] is None or q[key] >= 0.0, key
    assert 0.0 < q["source_foot_skate_m_s"] < 0.1
