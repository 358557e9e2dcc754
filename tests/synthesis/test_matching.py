"""mgcore.synthesis.matching (and features): the matcher's frame interface, determinism, inertialization continuity,
responsiveness to a scripted steer, path following, and `mg walk` / `mg path` with `--method matching`."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mgcore.cli import main as run_cli
from mgcore.synthesis import control
from mgcore.synthesis.features import FEATURE_GROUPS, FeatureWeights, build_features, raw_features
from mgcore.synthesis.matching import Matcher, MatchOptions, follow_path, momentum_for
from mgcore.synthesis.walk import root_heading

ROOT = Path(__file__).resolve().parents[2]
FPS = 30


@pytest.fixture(scope="module")
def builtin():
    from mgcore.motion.dataset import load_motions

    return load_motions(ROOT / "assets" / "clips", fps=FPS).groups[0]


@pytest.fixture(scope="module")
def games105_turns(shared_bvh, tmp_path_factory):
    """games105 and turns in one group (they share the skeleton): symlinks in one folder."""
    from mgcore.motion.dataset import load_motions

    if not (shared_bvh / "turns").is_dir():
        pytest.skip(f"no turns clips at {shared_bvh / 'turns'}")
    root = tmp_path_factory.mktemp("g105t")
    for name in ("games105", "turns"):
        (root / name).mkdir()
        for f in (shared_bvh / name).glob("*.bvh"):
            (root / name / f.name).symlink_to(f)
    groups = load_motions(root, fps=FPS).groups
    assert len(groups) == 1
    return groups[0]


def _yawed(group, theta: float, dx: float, dz: float):
    """The group turned about +y by θ and moved on the floor: the same motion elsewhere."""
    from types import SimpleNamespace

    from mgcore.motion.kinematics import forward_kinematics, quat_mul, yaw_quat

    c, s = np.cos(theta), np.sin(theta)
    root = np.asarray(group.root_pos_m).copy()
    x, z = root[:, 0].copy(), root[:, 2].copy()
    root[:, 0], root[:, 2] = c * x + s * z + dx, -s * x + c * z + dz
    q = np.asarray(group.local_quat).copy()
    q[:, 0] = quat_mul(yaw_quat(theta), q[:, 0])
    pos, rot = forward_kinematics(np.asarray(group.skeleton.parents), np.asarray(group.skeleton.offsets), q, root)
    return SimpleNamespace(root_pos_m=root, local_quat=q, world_pos_m=pos, world_rot=rot,
                           clip_ranges=group.clip_ranges, dt_s=group.dt_s, fps=group.fps, skeleton=group.skeleton)


def test_features_are_in_the_root_frame_and_normalised(builtin):
    """Turning and moving the whole data set changes no feature; each stored group has unit mean std × its weight."""
    raw = raw_features(builtin)
    moved = raw_features(_yawed(builtin, 1.1, 3.0, -2.0))
    for name in raw:
        np.testing.assert_allclose(moved[name], raw[name], atol=1e-6, err_msg=name)
    w = FeatureWeights(foot_pos=2.0)
    db = build_features(builtin, None, w)
    assert db.features.dtype == np.float32 and db.n_dims == 27
    assert list(db.columns) == [g for g in FEATURE_GROUPS if not g.startswith("mom_")]
    for name, s in db.columns.items():
        assert db.features[:, s].std(axis=0).mean() == pytest.approx(w.of(name), rel=1e-3)
    # the trajectory 1 s ahead of a walking frame lies about 1 s · speed ahead (z is forward, within the facing)
    assert np.median(np.hypot(raw["traj_pos"][:, 4], raw["traj_pos"][:, 5])) > 0.5
    # candidates leave at least the end margin of their clip
    for s, e in builtin.clip_ranges:
        assert not db.candidate[e - 10:e].any() and db.candidate[s]


def test_momentum_features_need_momenta_and_are_only_there_when_weighted(builtin):
    with pytest.raises(ValueError, match="need the group's momenta"):
        build_features(builtin, None, FeatureWeights(momentum=1.0))
    mom = momentum_for(builtin)
    db = build_features(builtin, mom, FeatureWeights(momentum=0.5))
    assert db.n_dims == 33 and {"mom_lin", "mom_ang"} <= set(db.columns)
    assert build_features(builtin, mom, FeatureWeights()).n_dims == 27  # weight 0: classic matching
    with pytest.raises(ValueError, match="feature weight"):
        FeatureWeights(traj_pos=-1.0)
    assert FeatureWeights.parse("traj_dir=2,momentum=0.5") == FeatureWeights(traj_dir=2.0, momentum=0.5)
    with pytest.raises(ValueError, match="unknown feature group"):
        FeatureWeights.parse("hands=1")


def test_the_same_seed_gives_the_same_frames_and_next_frame_equals_take(builtin):
    a = Matcher(builtin, seed=5).take(400)
    b = Matcher(builtin, seed=5).take(400)
    c = Matcher(builtin, seed=6).take(400)
    np.testing.assert_array_equal(a.world_pos_m, b.world_pos_m)
    assert not np.allclose(a.root_pos_m, c.root_pos_m)
    m = Matcher(builtin, seed=5)
    parts = [m.next_frame().world_pos_m[None] for _ in range(37)]
    parts.append(m.take(50).world_pos_m)
    parts += [m.next_frame().world_pos_m[None] for _ in range(313)]
    np.testing.assert_array_equal(np.concatenate(parts), a.world_pos_m)
    assert m.frames_emitted == 400 and len(m.transitions) > 3
    # with cleanup too: the walker's streamed footskate cleanup, frame by frame as in bulk
    bulk = Matcher(builtin, seed=5, cleanup=True).take(120)
    one = Matcher(builtin, seed=5, cleanup=True)
    np.testing.assert_allclose(np.stack([one.next_frame().world_pos_m for _ in range(120)]), bulk.world_pos_m)
    assert not np.allclose(bulk.world_pos_m, a.world_pos_m[:120])


def _second_difference(x: np.ndarray) -> np.ndarray:
    """|Δv| per frame (m/s per frame) of positions `[F, ..., 3]` at 30 fps."""
    return np.linalg.norm(np.diff(x, 2, axis=0) * FPS, axis=-1)


def _source_p99(group) -> tuple[float, float]:
    root, pose = [], []
    for s, e in np.asarray(group.clip_ranges):
        root.append(_second_difference(np.asarray(group.root_pos_m)[s:e]))
        pose.append(_second_difference(np.asarray(group.world_pos_m)[s:e]).max(axis=1))
    return float(np.percentile(np.concatenate(root), 99)), float(np.percentile(np.concatenate(pose), 99))


def _jumps(m: Matcher, fr) -> tuple[np.ndarray, np.ndarray]:
    """Per transition, the largest root and joint |Δv| over the frames around its first frame."""
    ar, ap = _second_difference(fr.root_pos_m), _second_difference(fr.world_pos_m).max(axis=1)
    t = np.array([r.frame for r in m.transitions])
    t = t[(t >= 2) & (t < len(ar))]
    return (np.array([ar[k - 2:k + 1].max() for k in t]), np.array([ap[k - 2:k + 1].max() for k in t]))


@pytest.mark.parametrize("data", ["builtin", "games105_turns"])
def test_inertialization_leaves_no_root_or_pose_jump(data, request):
    """Across the jumps of a 60 s random-stick walk, the root's and the joints' |Δv| stay at what the source clips
    themselves show (their p99); the same walk with the offset gone after a millisecond jumps far beyond it."""
    group = request.getfixturevalue(data)
    p99_root, p99_pose = _source_p99(group)
    m = Matcher(group, seed=3)
    root, pose = _jumps(m, m.take(60 * FPS))
    assert len(root) > 60
    assert np.median(root) < 0.6 * p99_root and np.percentile(root, 90) < p99_root
    assert np.median(pose) < 0.75 * p99_pose
    assert np.all(np.linalg.norm(np.diff(Matcher(group, seed=3).take(600).root_pos_m, axis=0), axis=1) < 0.2)
    cut = Matcher(group, seed=3, options=MatchOptions(halflife_s=1e-3))
    root_cut, pose_cut = _jumps(cut, cut.take(60 * FPS))
    # without it the jumps are several times larger (issue 25's turning clips raised the built-in set's own p99
    # root |Δv| to 0.33 m/s per frame, so the cut walk is compared with the inertialized one, not the source's p99)
    assert np.median(root_cut) > 2.0 * np.median(root) and np.median(pose_cut) > 2.0 * np.median(pose)
    assert np.percentile(root_cut, 90) > p99_root


def _turn_times(group, angle_deg: float, seeds=range(4)) -> list[float]:
    """Seconds until the facing is within 20° of a stick turned by angle_deg after 3 s of walking straight."""
    fo = control.facing_offset(group)
    out = []
    for seed in seeds:
        m = Matcher(group, seed=seed)
        ctl = control.make_controller("steer", None, direction_xz=[0.0, 1.0], turn_radius_m=1.0)
        m.set_controller(ctl)
        m.take(3 * FPS)
        a = root_heading(m.take(1).local_quat[:, 0])[0] + fo + np.radians(angle_deg)
        ctl.set_steer([np.sin(a), np.cos(a)])
        face = root_heading(m.take(10 * FPS).local_quat[:, 0]) + fo
        err = np.degrees(np.abs(np.remainder(face - a + np.pi, 2 * np.pi) - np.pi))
        ok = np.flatnonzero(err < 20.0)
        out.append(ok[0] / FPS if len(ok) else np.inf)
    return out


def test_a_scripted_steer_turns_the_character_within_the_bound(games105_turns, builtin):
    """games105 + turns has sharp turns: 90° in ≤ 1 s, 180° in ≤ 2 s; the built-in clips only curve gently (3.5 m
    radius), 90° in ≤ 2.5 s."""
    assert max(_turn_times(games105_turns, 90)) <= 1.0
    assert max(_turn_times(games105_turns, -180)) <= 2.0
    assert max(_turn_times(builtin, -90)) <= 2.5


def test_path_and_goal_are_followed(builtin, games105_turns):
    square = np.array([[0, 0], [6, 0], [6, 6], [0, 6], [0, 0]], float)
    frames, m, ctl, end = follow_path(builtin, square, seed=0)
    met = control.path_metrics(frames, square, ctl.reach_radius_m)
    assert met["reached_end"] and met["mean_error_m"] < 0.5 and len(m.transitions) > 5
    start = frames.root_pos_m[0, [0, 2]]
    np.testing.assert_allclose(start, [0, 0], atol=1e-9)
    m = Matcher(games105_turns, seed=1)
    ctl = control.make_controller("goal", None, goal_xz=[3.0, -3.0], turn_radius_m=1.0)
    m.place(0.0, 0.0, 0.0)
    m.set_controller(ctl)
    fr = m.take(12 * FPS)
    d = np.linalg.norm(fr.root_pos_m[:, [0, 2]] - [3.0, -3.0], axis=1)
    assert d.min() < 0.5 and d[-1] < 1.0


def test_options_and_place_are_checked(builtin):
    with pytest.raises(ValueError, match="halflife_s"):
        MatchOptions(halflife_s=0.0)
    with pytest.raises(ValueError, match="stay_bias"):
        MatchOptions(stay_bias=1.0)
    m = Matcher(builtin, seed=0)
    with pytest.raises(ValueError, match="not a candidate"):
        m.place(0, 0, 0, frame=int(builtin.clip_ranges[0, 1]) - 1)
    m.place(1.0, 2.0, 0.5)
    fr = m.take(1)
    np.testing.assert_allclose(fr.root_pos_m[0, [0, 2]], [1.0, 2.0], atol=1e-9)
    with pytest.raises(ValueError, match="before the first frame"):
        m.place(0, 0, 0)


def test_cli_walk_and_path_with_matching(tmp_path, capsys):
    out = tmp_path / "walk.bvh"
    rc = run_cli(["walk", "--method", "matching", "--seconds", "8", "--seed", "2", "--json", "--out", str(out),
                  "--momentum-weight", "0.5"])
    assert rc == 0
    data = json.loads(capsys.readouterr().out)
    assert data["method"] == "matching" and data["frames"] == 240 and data["transitions"]
    assert data["matching"]["momentum_weight"] == 0.5 and data["matching"]["searches"] > 60
    assert 0 <= data["quality"]["foot_skate_m_s"] < 1.0
    from mgcore.motion.bvh import read_bvh

    assert read_bvh(out).n_frames == 240
    again = tmp_path / "again.bvh"
    assert run_cli(["walk", "--method", "matching", "--seconds", "8", "--seed", "2", "--out", str(again),
                    "--momentum-weight", "0.5"]) == 0
    assert "matching" in capsys.readouterr().out
    assert again.read_text() == out.read_text()
    rc = run_cli(["path", "--method", "matching", "--path", "0,0 5,0 5,4", "--json"])
    assert rc == 0
    data = json.loads(capsys.readouterr().out)
    assert data["method"] == "matching" and data["reached_end"] and data["mean_error_m"] < 0.6
    assert run_cli(["walk", "--method", "matching", "--momentum-weight", "-1"]) == 2
    assert "--momentum-weight" in capsys.readouterr().err


def test_every_front_end_defaults_to_the_chosen_momentum_weight():
    """docs/matching.md chooses DEFAULT_MOMENTUM_WEIGHT; the viewer, recorder and CLI start from it."""
    from app.loader import SessionOptions
    from app.state import AppState
    from mgcore.cli import build_parser
    from mgcore.synthesis.matching import DEFAULT_MOMENTUM_WEIGHT

    assert AppState().momentum_weight == DEFAULT_MOMENTUM_WEIGHT
    assert SessionOptions(folder=Path(".")).momentum_weight == DEFAULT_MOMENTUM_WEIGHT
    parser = build_parser()
    for argv in (["walk"], ["path", "--path", "0,0 1,0"], ["record", "--out", "x"], ["view"]):
        assert parser.parse_args(argv).momentum_weight == DEFAULT_MOMENTUM_WEIGHT, argv[0]
