"""The built-in procedural locomotion set (mgcore/motion/synth.py, `mg synth`): content, determinism and the issue's
physical checks, measured on the BVH files read back through mg's own loader (so writer and reader are in the loop)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mgcore.motion import synth

# Normative sagittal joint angles over one gait cycle (degrees at 0, 10, ..., 100 % from heel strike), after
# Winter / Perry: hip flexion, knee flexion, ankle dorsiflexion.
REFERENCE_CURVES = {
    "hip": [30, 25, 17, 8, 0, -7, -5, 10, 25, 32, 30],
    "knee": [5, 15, 17, 10, 5, 8, 38, 60, 45, 15, 5],
    "ankle": [0, -5, 3, 7, 10, 5, -15, -5, 0, 0, 0],
}
WALKS = ("walk_0.6", "walk_0.9", "walk_1.2", "walk_1.5", "walk_1.8")
STEADY = WALKS + ("jog_2.5", "run_3.5", "walk_curve_left", "walk_curve_right")


@pytest.fixture(scope="module")
def clips():
    return {c.name: c for c in synth.generate_set()}


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    out = tmp_path_factory.mktemp("synth_set")
    paths = synth.write_set(out)
    return out, paths


@pytest.fixture(scope="module")
def group(written):
    from mgcore.motion.dataset import load_motions

    result = load_motions(written[0], fps=60)
    assert result.errors == []
    assert len(result.groups) == 1
    return result.groups[0]


def _clip(group, name):
    return group.clip_slice(group.clip_by_name(name))


def _points(group, sl, side):
    """World heel point, ball (ToeBase) and toe tip `[F,3]` of one foot."""
    names = list(group.skeleton.names)
    foot, ball, tip = (names.index(f"{side}{n}") for n in ("Foot", "ToeBase", "ToeBase_End"))
    heel = group.world_pos_m[sl, foot] + group.world_rot[sl, foot] @ synth.HEEL_OFFSET
    return heel, group.world_pos_m[sl, ball], group.world_pos_m[sl, tip]


def _segments(mask):
    """(start, stop) of each run of True."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


# --------------------------------------------------------------------------------------------------------------
# Skeleton and content


def test_skeleton_has_27_conventionally_named_bones_the_body_recognises():
    from mgcore.physics.body import KNOWN_SEGMENTS, build_body, classify_bones

    sk = synth.build_skeleton()
    assert sk.n_joints == 28 and int(sk.is_end_site.sum()) == 5
    assert int((sk.parents >= 0).sum()) == 27          # bones = joint -> child pairs, End Sites included
    for name in ("Hips", "Spine", "Spine1", "Spine2", "Neck", "Head", "LeftShoulder", "LeftArm", "LeftForeArm",
                 "LeftHand", "RightHand", "LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase", "RightToeBase"):
        assert name in sk.names
    segments, _ = classify_bones(sk)
    assert "other" not in segments and "finger" not in segments
    assert set(KNOWN_SEGMENTS) <= set(segments)      # every segment of the body table has a bone
    body = build_body(sk)
    assert body.n_bones == 27 and body.total_mass_kg == pytest.approx(75.0)
    from mgcore.motion.kinematics import rest_pose_positions

    rest = rest_pose_positions(sk.parents, sk.offsets)
    height = rest[:, 1].max() - (rest[:, 1].min() - (synth.ANKLE_HEIGHT_M + synth.TOE_OFFSET[1]))
    assert 1.70 <= height <= 1.80                    # an adult of about 1.75 m, in metres


def test_set_content_matches_the_issue(clips, group):
    specs = {c.name: c for c in synth.CLIPS}
    assert len(specs) >= 10
    walk_speeds = sorted(s.speed_m_s for s in specs.values() if s.gait == "walk" and not s.turn_rate_rad_s
                         and not s.start_stop and not s.turns and not s.speed_keys)
    assert walk_speeds == [0.6, 0.9, 1.2, 1.5, 1.8]
    # Issue 25: turns in place (90° and 180°, both ways) and sharp walking turns (90-150°) at two speeds, both ways.
    for side, sign in (("left", 1.0), ("right", -1.0)):
        in_place = specs[f"turn_in_place_{side}"]
        assert {abs(a) for _, a, _ in in_place.turns} == {90.0, 180.0}
        assert all(np.sign(a) == sign for _, a, _ in in_place.turns) and max(v for _, v in in_place.speed_keys) == 0
        for v in ("0.9", "1.3"):
            sharp = specs[f"walk_sharp_{side}_{v}"]
            angles = [a * sign for _, a, _ in sharp.turns]
            assert min(angles) >= 90.0 and max(angles) >= 135.0 and max(angles) <= 150.0
    assert specs["jog_2.5"].speed_m_s == 2.5 and specs["run_3.5"].speed_m_s == 3.5
    assert specs["walk_curve_left"].turn_rate_rad_s > 0 > specs["walk_curve_right"].turn_rate_rad_s
    assert specs["walk_start_stop"].start_stop and specs["idle"].gait == "idle"
    assert group.fps == 60.0 and np.allclose(group.native_fps, 60.0, rtol=1e-6)
    durations = np.diff(group.clip_ranges, axis=1)[:, 0] / 60.0
    assert durations.min() >= 6.0 and durations.max() <= 12.0


def test_round_trip_through_the_bvh_writer_and_loader(clips, group):
    from mgcore.motion.kinematics import quat_conj, quat_mul, rotation_angle

    for name, clip in clips.items():
        sl = _clip(group, name)
        assert sl.stop - sl.start == clip.n_frames
        assert np.abs(group.root_pos_m[sl] - clip.root_pos_m).max() < 1e-5
        err = rotation_angle(quat_mul(group.local_quat[sl], quat_conj(clip.local_quat)))
        assert err.max() < 1e-4


# --------------------------------------------------------------------------------------------------------------
# Determinism


def test_same_seed_gives_byte_identical_files_and_another_seed_differs(written, tmp_path):
    out, paths = written
    again = synth.write_set(tmp_path / "again")
    other = synth.write_set(tmp_path / "other", seed=synth.DEFAULT_SEED + 1)
    assert [p.name for p in again] == [p.name for p in paths]
    for a, b, c in zip(paths, again, other):
        assert a.read_bytes() == b.read_bytes()
        assert a.read_bytes() != c.read_bytes()


def test_no_two_clips_are_copies_and_cycles_are_not_periodic(clips):
    keys = ("stride_scale", "arm_scale", "step_width_m", "toe_out_deg", "phase_noise")
    params = [tuple(c.params[k] for k in keys) for c in clips.values()]
    assert len(set(params)) == len(params)
    for name in WALKS:
        c = clips[name]
        strikes = np.flatnonzero((c.contact[1:, 0] == 1) & (c.contact[:-1, 0] == 0)) + 1
        stride_frames = np.diff(strikes)
        assert len(stride_frames) >= 3
        # Stride times vary (slow phase noise), and so do the footstep positions.
        assert stride_frames.std() > 0 or len(set(stride_frames.tolist())) > 1
        lengths = np.linalg.norm(np.diff(c.root_pos_m[strikes][:, [0, 2]], axis=0), axis=1)
        assert lengths.std() > 0.002


# --------------------------------------------------------------------------------------------------------------
# The issue's physical checks (on the read-back files)


@pytest.mark.parametrize("name", [c.name for c in synth.CLIPS])
def test_stance_feet_are_on_the_ground_and_do_not_slide(name, clips, group):
    clip = clips[name]
    sl = _clip(group, name)
    for s, side in enumerate(("Left", "Right")):
        code = clip.contact[:, s]
        heel, ball, tip = _points(group, sl, side)
        # Heel planted in the heel rocker and foot flat, the ball in foot flat and the toe rocker.
        # Heights are of the sole under each point: the heel point is on the sole, the ball joint 2 cm above it.
        sole = synth.ANKLE_HEIGHT_M + synth.TOE_OFFSET[1]
        for point, mask, above in ((heel, (code == 1) | (code == 2), 0.0), (ball, (code == 2) | (code == 3), sole)):
            assert mask.any()
            assert np.all(np.abs(point[mask, 1] - above) <= 0.02), "stance foot more than 2 cm from the ground"
            assert np.abs(point[mask, 1] - above).max() < 0.002                  # in fact within 2 mm
            for a, b in _segments(mask):
                slide = np.linalg.norm(point[a:b, [0, 2]] - point[a, [0, 2]], axis=1).max()
                assert slide <= 0.01, f"{side} foot slides {slide * 100:.2f} cm in one step"
        # No part of the foot sinks into the ground, ever.
        assert min(heel[:, 1].min(), ball[:, 1].min(), tip[:, 1].min()) >= -0.003


@pytest.mark.parametrize("name", STEADY)
def test_mean_speed_is_within_5_percent_of_the_target(name, group):
    sl = _clip(group, name)
    xz = group.root_pos_m[sl][:, [0, 2]]
    # Path length of the root averaged over one second (removes the lateral sway), per second.
    kernel = np.ones(60) / 60.0
    smooth = np.stack([np.convolve(xz[:, i], kernel, mode="valid") for i in range(2)], axis=1)
    speed = np.linalg.norm(np.diff(smooth, axis=0), axis=1).sum() * 60.0 / (len(smooth) - 1)
    target = next(c.speed_m_s for c in synth.CLIPS if c.name == name)
    assert abs(speed - target) <= 0.05 * target


def test_start_stop_speeds_up_walks_and_stops_and_idle_stays(clips, group):
    c = clips["walk_start_stop"]
    sl = _clip(group, "walk_start_stop")
    xz = group.root_pos_m[sl][:, [0, 2]]
    distance = np.linalg.norm(xz[-1] - xz[0])
    expected = c.target_speed_m_s[:-1].sum() / 60.0
    assert abs(distance - expected) <= 0.05 * expected
    step = np.linalg.norm(np.diff(xz, axis=0), axis=1) * 60.0
    assert step[:30].max() < 0.1 and step[-30:].max() < 0.1          # standing at both ends
    assert np.all(c.contact[:30] > 0) and np.all(c.contact[-30:] > 0)  # both feet on the ground there
    sl = _clip(group, "idle")
    root = group.root_pos_m[sl]
    assert np.linalg.norm(root[:, [0, 2]] - root[0, [0, 2]], axis=1).max() < 0.1
    assert np.ptp(root[:, 0]) > 0.02                                 # but it shifts its weight


@pytest.mark.parametrize("name", [c.name for c in synth.CLIPS])
def test_no_discontinuity_in_any_joint_angle(name, group):
    from mgcore.motion.kinematics import quat_conj, quat_mul, rotation_angle

    sl = _clip(group, name)
    q = group.local_quat[sl]
    w = rotation_angle(quat_mul(q[1:], quat_conj(q[:-1])))            # [F-1, J] rad per frame
    assert w.max() < np.radians(25.0)
    # A jump is a frame whose change dwarfs both neighbours'.
    mid, nb = w[1:-1], np.maximum(w[:-2], w[2:])
    assert np.all(mid <= 2.5 * nb + np.radians(2.0))
    root_step = np.linalg.norm(np.diff(group.root_pos_m[sl], axis=0), axis=1)
    assert root_step.max() < 5.0 / 60.0


def test_cadence_and_step_length_follow_speed_as_in_human_gait(clips):
    cadence, step = {}, {}
    for name in WALKS + ("jog_2.5", "run_3.5"):
        c = clips[name]
        strikes = [np.flatnonzero((c.contact[1:, s] > 0) & (c.contact[:-1, s] == 0)) + 1 for s in (0, 1)]
        n = sum(len(x) - 1 for x in strikes)
        span = sum(x[-1] - x[0] for x in strikes) / 60.0
        cadence[name] = 2.0 * n / span                                # steps per second (two per stride)
        step[name] = c.spec.speed_m_s / cadence[name]
    speeds = [clips[n].spec.speed_m_s for n in WALKS]
    c14 = np.interp(1.4, speeds, [cadence[n] for n in WALKS])
    assert 1.8 <= c14 <= 2.0                                          # the issue's 1.8–2.0 steps/s at 1.4 m/s
    assert all(np.diff([cadence[n] for n in WALKS]) > 0) and all(np.diff([step[n] for n in WALKS]) > 0)
    assert 1.2 <= cadence["walk_0.6"] <= 1.55 and 2.0 <= cadence["walk_1.8"] <= 2.3
    assert 0.4 <= step["walk_0.6"] <= 0.5 and 0.78 <= step["walk_1.8"] <= 0.9
    assert 2.4 <= cadence["jog_2.5"] <= 3.0 and 2.6 <= cadence["run_3.5"] <= 3.1


def test_walks_have_double_support_and_runs_a_flight_phase(clips):
    for name in WALKS:
        both = (clips[name].contact > 0).all(axis=1).mean()
        assert 0.05 < both < 0.4
        assert not ((clips[name].contact == 0).all(axis=1)).any()
    for name in ("jog_2.5", "run_3.5"):
        contact = clips[name].contact > 0
        assert contact.mean() < 0.5                                   # duty factor < 0.5
        assert (~contact).all(axis=1).mean() > 0.05                   # flight
        assert not contact.all(axis=1).any()


def _sagittal_angles(group, sl, side="Left"):
    """Hip flexion, knee flexion and ankle dorsiflexion (deg) in the pelvis's sagittal plane."""
    names = list(group.skeleton.names)
    P, hips = group.world_pos_m[sl], group.world_rot[sl, 0]
    fwd, up = hips[:, :, 2], hips[:, :, 1]

    def angle(v):
        return np.degrees(np.arctan2((v * fwd).sum(-1), -(v * up).sum(-1)))

    hip, knee, ankle, ball = (P[:, names.index(side + n)] for n in ("UpLeg", "Leg", "Foot", "ToeBase"))
    thigh, shank, foot = angle(knee - hip), angle(ankle - knee), angle(ball - ankle)
    rest = np.degrees(np.arctan2(synth.TOE_OFFSET[2], -synth.TOE_OFFSET[1]))
    return {"hip": thigh, "knee": thigh - shank, "ankle": foot - shank - rest}


def _mean_cycle(x, phase):
    n = np.floor(phase)
    cycles = [np.interp(np.linspace(0, 1, 11), phase[n == k] - k, x[n == k]) for k in np.unique(n)[1:-1]]
    return np.mean(cycles, axis=0)


@pytest.mark.parametrize("name", WALKS)
def test_hip_knee_ankle_curves_have_the_shape_of_standard_gait_curves(name, clips, group):
    sl = _clip(group, name)
    curves = {k: _mean_cycle(v, clips[name].phase) for k, v in _sagittal_angles(group, sl).items()}
    r = {k: np.corrcoef(curves[k], REFERENCE_CURVES[k])[0, 1] for k in curves}
    assert r["hip"] >= 0.85 and r["knee"] >= 0.7 and r["ankle"] >= 0.6, r
    hip, knee, ankle = curves["hip"], curves["knee"], curves["ankle"]
    assert 20 <= hip[0] <= 45 and np.argmax(hip[5:]) + 5 >= 8          # flexed at heel strike, again in late swing
    assert hip.min() < 10 and 3 <= np.argmin(hip) <= 7                 # extension at terminal stance
    assert knee[0] < 25 and 50 <= knee.max() <= 75 and 7 <= np.argmax(knee) <= 8  # swing peak at 70–80 %
    assert knee[1:3].max() > knee[0]                                   # loading-response flexion
    assert 6 <= np.argmin(ankle) <= 7 and ankle.min() < -5             # plantarflexion at toe-off
    assert 3 <= np.argmax(ankle) <= 5 and ankle.max() > 8              # dorsiflexion in late stance


@pytest.fixture(scope="module")
def synth_30fps(written):
    from mgcore.motion.dataset import load_motions

    return load_motions(written[0], fps=30).groups[0]


def _mean_abs_l(group, name=None):
    """Mean |L| (kg·m²/s) per clip at the group's rate, 75 kg Plagenhoef male body (as `mg info`)."""
    from mgcore.physics.body import build_body, compute_momentum

    mom = compute_momentum(group, build_body(group.skeleton))
    norm = np.linalg.norm(mom.angular, axis=1)
    return {n: float(norm[group.clip_slice(c)].mean()) for c, n in enumerate(group.clip_names)}


def test_walking_angular_momentum_is_that_of_real_walks_at_1_2_m_s(synth_30fps):
    """Issue 14: the set's |L| was 5.4 kg·m²/s at 1.2 m/s, 2.4x real; the calibrated gait gives 1.6-3.8 and stays
    flat with speed as real walks do (assets/README.md, "Angular momentum calibration")."""
    l_mean = _mean_abs_l(synth_30fps)
    assert 1.6 <= l_mean["walk_1.2"] <= 3.8
    assert 1.6 <= l_mean["walk_curve_left"] <= 3.8 and 1.6 <= l_mean["walk_curve_right"] <= 3.8
    walks = [l_mean[n] for n in WALKS[1:]]  # 0.9-1.8 m/s: real walks give 2.1-2.9 over 0.94-1.91 m/s
    assert max(walks) < 1.5 * min(walks)


def test_walking_angular_momentum_is_within_30_percent_of_real_walks(synth_30fps, shared_bvh):
    """At matched speeds: cmu-walks 07_06 and games105 walk_forward (both 1.24 m/s) against walk_1.2, cmu-walks
    07_04 (0.94 m/s) against walk_0.9, 07_09 (1.51 m/s) against walk_1.5."""
    from mgcore.motion.dataset import load_motions

    if not (shared_bvh / "cmu-walks").is_dir():
        pytest.skip("cmu-walks not found")
    synth_l = _mean_abs_l(synth_30fps)
    cmu = _mean_abs_l(load_motions(shared_bvh / "cmu-walks", fps=30).groups[0])
    g105 = _mean_abs_l(load_motions(shared_bvh / "games105" / "walk_forward.bvh", fps=30).groups[0])
    for ours, real in (("walk_1.2", cmu["07_06"]), ("walk_1.2", g105["walk_forward"]), ("walk_0.9", cmu["07_04"]),
                       ("walk_1.5", cmu["07_09"])):
        assert abs(synth_l[ours] - real) <= 0.3 * real, (ours, synth_l[ours], real)


def test_running_knee_flexes_more_than_walking(clips, group):
    peaks = {}
    for name in ("walk_1.2", "jog_2.5", "run_3.5"):
        sl = _clip(group, name)
        peaks[name] = _mean_cycle(_sagittal_angles(group, sl)["knee"], clips[name].phase).max()
    assert peaks["walk_1.2"] < peaks["jog_2.5"] < peaks["run_3.5"] and peaks["run_3.5"] > 85


@pytest.mark.parametrize("name", WALKS + ("jog_2.5", "run_3.5"))
def test_pelvis_bobs_twice_per_stride_and_rotates(name, clips, group):
    sl = _clip(group, name)
    y = group.root_pos_m[sl, 1] - group.root_pos_m[sl, 1].mean()
    phase = clips[name].phase
    assert np.ptp(_mean_cycle(y, phase)) > 0.012
    # The bob's dominant frequency is twice the stride frequency.
    spectrum = np.abs(np.fft.rfft(y * np.hanning(len(y))))
    freqs = np.fft.rfftfreq(len(y), 1.0 / 60.0)
    stride_hz = (phase[-1] - phase[0]) / ((len(y) - 1) / 60.0)
    assert abs(freqs[np.argmax(spectrum[1:]) + 1] - 2 * stride_hz) < 0.35 * stride_hz
    # Pelvis yaw oscillates once per stride, relative to the heading of travel.
    fwd = group.world_rot[sl, 0][:, :, 2]
    yaw = np.unwrap(np.arctan2(fwd[:, 0], fwd[:, 2]))
    vel = np.gradient(np.convolve(group.root_pos_m[sl, 0], np.ones(30) / 30, "same")), np.gradient(
        np.convolve(group.root_pos_m[sl, 2], np.ones(30) / 30, "same"))
    osc = yaw - np.unwrap(np.arctan2(vel[0], vel[1]))
    assert np.degrees(np.ptp(_mean_cycle(osc[30:-30] - osc[30:-30].mean(), phase[30:-30]))) > 3.0


@pytest.mark.parametrize("name", WALKS + ("jog_2.5", "run_3.5"))
def test_arms_swing_opposite_the_legs(name, group):
    names = list(group.skeleton.names)
    sl = _clip(group, name)
    P, hips = group.world_pos_m[sl], group.world_rot[sl, 0]
    fwd = hips[:, :, 2]

    def ahead(joint):                           # forward position relative to the pelvis
        return ((P[:, names.index(joint)] - P[:, 0]) * fwd).sum(-1)

    for side, other in (("Left", "Right"), ("Right", "Left")):
        hand = ahead(f"{side}Hand")
        assert np.corrcoef(hand, ahead(f"{side}Foot"))[0, 1] < -0.6
        assert np.corrcoef(hand, ahead(f"{other}Foot"))[0, 1] > 0.6


# --------------------------------------------------------------------------------------------------------------
# CLI and the motion graph over the set


def test_cli_writes_the_set_and_rejects_bad_options(tmp_path, capsys):
    from mgcore.cli import main

    assert main(["synth", str(tmp_path / "set"), "--seed", "3", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["seed"] == 3 and len(out["clips"]) == len(synth.CLIPS)
    assert sorted(p.name for p in (tmp_path / "set").glob("*.bvh")) == sorted(f"{c.name}.bvh" for c in synth.CLIPS)
    assert main(["synth", str(tmp_path / "x"), "--fps", "0"]) == 2
    (tmp_path / "file").write_text("")
    assert main(["synth", str(tmp_path / "file")]) == 2
    assert "not a folder" in capsys.readouterr().err


def test_pruned_motion_graph_with_default_thresholds_covers_half_the_frames(written, tmp_path, capsys):
    pytest.importorskip("mgcore.synthesis.graph")
    from mgcore.cli import main

    assert main(["graph", str(written[0]), "--json", "--cache", str(tmp_path / "cache")]) == 0
    stats = json.loads(capsys.readouterr().out)
    assert stats["coverage"] >= 0.5


@settings(max_examples=6, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), index=st.integers(0, len(synth.CLIPS) - 1), fps=st.sampled_from([30.0, 60.0]))
def test_any_seed_and_rate_keeps_feet_planted_and_speed_on_target(seed, index, fps):
    from mgcore.motion.kinematics import forward_kinematics, quat_conj, quat_mul, rotation_angle

    spec = synth.CLIPS[index]
    clip = synth.generate_clip(spec, seed=seed, fps=fps, index=index)
    _, parents, offsets, _ = synth.skeleton_arrays()
    pos, rot = forward_kinematics(parents, offsets, clip.local_quat, clip.root_pos_m)
    names = list(synth.JOINT_NAMES)
    for s, side in enumerate(("Left", "Right")):
        code = clip.contact[:, s]
        foot = names.index(f"{side}Foot")
        heel = pos[:, foot] + rot[:, foot] @ synth.HEEL_OFFSET
        ball = pos[:, names.index(f"{side}ToeBase")]
        for point, mask in ((heel, (code == 1) | (code == 2)), (ball, (code == 2) | (code == 3))):
            for a, b in _segments(mask):
                assert np.linalg.norm(point[a:b, [0, 2]] - point[a, [0, 2]], axis=1).max() <= 0.01
        assert heel[:, 1].min() >= -0.003 and ball[:, 1].min() >= 0.0
    w = rotation_angle(quat_mul(clip.local_quat[1:], quat_conj(clip.local_quat[:-1])))
    assert w.max() < np.radians(25.0) * 60.0 / fps
    if spec.speed_m_s > 0:
        # where it walks (turning on the spot, the pelvis sways over the stepping feet without going anywhere)
        walking = clip.target_speed_m_s[:-1] > 0.2
        travelled = np.linalg.norm(np.diff(clip.root_pos_m[:, [0, 2]], axis=0), axis=1)[walking].sum()
        expected = clip.target_speed_m_s[:-1][walking].sum() / fps
        assert abs(travelled - expected) <= 0.06 * expected         # sway adds a little path length
