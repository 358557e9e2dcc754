"""mg's built-in procedural locomotion data set (issue #5): walks, a jog, a run, curved walks, start-stop and idle.

Real motion capture cannot be bundled, so mg generates its own clips of a 27-bone humanoid. Each clip is built as a
root trajectory plus local joint rotations at 60 fps, from a phase-driven gait model:

- cadence and step length follow speed as in human gait data (Grieve-style cadence ~ speed^0.45, 1.9 steps/s at
  1.4 m/s; runners' cadence 2.6-2.9 steps/s), with a duty factor above 0.5 for walking and below it (flight) when
  running;
- each foot is planted on the ground along the (possibly curved) path: heel rocker, flat foot, toe rocker, each about
  a fixed contact point, so stance feet neither sink nor slide; swing is a C1 Hermite curve with toe clearance;
- the legs reach the feet by analytic two-bone IK (vectorised over frames); the walking pelvis height is where the
  leading stance leg has the standard knee curve (so the bob emerges, inverted-pendulum style), running uses a
  spring-mass bob, and a smooth soft minimum lowers the pelvis wherever a foot would be out of reach;
- the pelvis bobs (twice per stride), sways, rotates and drops on the swing side; the spine counter-rotates, the arms
  swing opposite the legs and the head is stabilised;
- seeded per-clip details (stride, arm swing, step width, toe-out, lean, slow phase noise) make every clip different
  and no cycle exactly periodic. The same seed gives identical arrays (and so byte-identical BVH).

Conventions are mg's: y up, metres, seconds, scalar-last quaternions, the character faces +z at yaw 0 and its left
is +x. Positive yaw turns left.

API: `CLIPS` (the set's `ClipSpec`s), `generate_clip(spec, seed, fps, index) -> SynthClip`, `generate_set(seed, fps)`,
`write_clips(clips, outdir)`, `write_set(outdir, seed, fps)`, `build_skeleton()`, `skeleton_arrays()`,
`cadence_steps_s(speed, gait)`. The CLI is `mg synth OUTDIR [--seed N] [--fps F]` (mgcore/cli/synth.py).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

DEFAULT_SEED = 5
DEFAULT_FPS = 60.0
# BVH Euler order for the written files. Knee, elbow, hip and foot flexion are about x and the root's heading about
# y, so neither may be the middle axis (the one limited to ±90°); z (ab/adduction, roll) stays small everywhere.
ROTATION_ORDER = "YZX"

# ---------------------------------------------------------------------------------------------------------------
# Skeleton: an adult of about 1.75 m, rest pose standing with the arms hanging down, facing +z, left = +x.

THIGH_M = 0.43
SHANK_M = 0.43
ANKLE_HEIGHT_M = 0.07             # ankle joint above the ground with the foot flat
TOE_OFFSET = np.array([0.0, -0.05, 0.135])      # ankle -> ball of the foot (LeftToeBase), foot frame
HEEL_OFFSET = np.array([0.0, -ANKLE_HEIGHT_M, -0.06])  # ankle -> heel contact point on the ground, foot frame
TOE_TIP_OFFSET = np.array([0.0, 0.0, 0.06])     # ball -> toe tip (End Site), toe frame
HIP_OFFSET = np.array([0.09, -0.06, 0.0])       # pelvis centre -> left hip joint
_SIDES = (("Left", 1.0), ("Right", -1.0))


def _skeleton_table() -> list[tuple[str, str | None, tuple[float, float, float]]]:
    """(name, parent, offset in metres) in BVH (depth-first) order, End Sites included."""
    t: list[tuple[str, str | None, tuple[float, float, float]]] = [("Hips", None, (0.0, 0.0, 0.0))]
    for side, s in _SIDES:
        t += [
            (f"{side}UpLeg", "Hips", (s * HIP_OFFSET[0], HIP_OFFSET[1], HIP_OFFSET[2])),
            (f"{side}Leg", f"{side}UpLeg", (0.0, -THIGH_M, 0.0)),
            (f"{side}Foot", f"{side}Leg", (0.0, -SHANK_M, 0.0)),
            (f"{side}ToeBase", f"{side}Foot", tuple(TOE_OFFSET)),
            (f"{side}ToeBase_End", f"{side}ToeBase", tuple(TOE_TIP_OFFSET)),
        ]
    t += [
        ("Spine", "Hips", (0.0, 0.10, 0.0)),
        ("Spine1", "Spine", (0.0, 0.11, 0.0)),
        ("Spine2", "Spine1", (0.0, 0.11, 0.0)),
        ("Neck", "Spine2", (0.0, 0.16, -0.01)),
        ("Neck1", "Neck", (0.0, 0.05, 0.01)),
        ("Head", "Neck1", (0.0, 0.05, 0.01)),
        ("Head_End", "Head", (0.0, 0.18, 0.02)),
    ]
    for side, s in _SIDES:
        t += [
            (f"{side}Shoulder", "Spine2", (s * 0.03, 0.13, 0.0)),
            (f"{side}Arm", f"{side}Shoulder", (s * 0.15, 0.0, 0.0)),
            (f"{side}ForeArm", f"{side}Arm", (0.0, -0.30, 0.0)),
            (f"{side}Hand", f"{side}ForeArm", (0.0, -0.26, 0.0)),
            (f"{side}Hand_End", f"{side}Hand", (0.0, -0.19, 0.0)),
        ]
    return t


JOINT_NAMES: tuple[str, ...] = tuple(n for n, _, _ in _skeleton_table())
_J = {n: i for i, n in enumerate(JOINT_NAMES)}
N_JOINTS = len(JOINT_NAMES)     # 28 joints incl. 5 End Sites -> 27 bones (joint -> child pairs), as the report's body


def skeleton_arrays() -> tuple[tuple[str, ...], np.ndarray, np.ndarray, np.ndarray]:
    """(names, parents [J] int64, offsets_m [J,3] float64, is_end_site [J] bool) of the synthetic humanoid."""
    table = _skeleton_table()
    parents = np.array([-1 if p is None else _J[p] for _, p, _ in table], dtype=np.int64)
    offsets = np.array([o for _, _, o in table], dtype=np.float64)
    is_end = np.array([n.endswith("_End") for n, _, _ in table], dtype=bool)
    return JOINT_NAMES, parents, offsets, is_end


def build_skeleton():
    """The humanoid as an `mgcore.motion.bvh.Skeleton` (offsets in metres)."""
    from mgcore.motion.bvh import Skeleton

    names, parents, offsets, is_end = skeleton_arrays()
    return Skeleton(names=names, parents=parents, offsets=offsets, is_end_site=is_end)


def standing_hip_height_m() -> float:
    """Pelvis (root) height with straight legs and flat feet."""
    return float(ANKLE_HEIGHT_M + SHANK_M + THIGH_M - HIP_OFFSET[1])


# ---------------------------------------------------------------------------------------------------------------
# The clips.


@dataclass(frozen=True)
class ClipSpec:
    """One clip of the set. `speed_m_s` is the cruise speed; `turn_rate_rad_s` > 0 turns left (a constant curve).

    `speed_keys` ((time s, speed m/s), ...): the speed eases (smoothstep) from each key to the next, holding the first
    before and the last after; empty: `speed_m_s` throughout (or the start-stop profile). `turns` ((start s,
    angle deg, duration s), ...): sharp turns added to the heading, each a raised-cosine burst of facing rate (> 0
    left) whose mean rate is angle / duration; the character turns on the spot where the speed is 0."""

    name: str
    gait: str               # "walk", "run" or "idle"
    speed_m_s: float
    duration_s: float
    turn_rate_rad_s: float = 0.0
    start_stop: bool = False
    speed_keys: tuple[tuple[float, float], ...] = ()
    turns: tuple[tuple[float, float, float], ...] = ()


def _mirror(name: str, spec: ClipSpec) -> ClipSpec:
    """The same clip turning the other way."""
    return ClipSpec(name, spec.gait, spec.speed_m_s, spec.duration_s, -spec.turn_rate_rad_s, spec.start_stop,
                    spec.speed_keys, tuple((t0, -a, d) for t0, a, d in spec.turns))


# Turns in place (from standing): 90°, 180° and 90° at different rates, standing still in between; the total makes
# a whole turn. Rates as the real sharp turns of ../shared/data/bvh/turns (about 1.5-2 rad/s mean, 2.5-3 peak).
_TURN_IN_PLACE = ClipSpec("turn_in_place_left", "walk", 0.0, 9.0, speed_keys=((0.0, 0.0),),
                          turns=((1.0, 90.0, 1.25), (3.3, 180.0, 2.3), (6.5, 90.0, 1.5)))
# Sharp walking turns (90-150° within one to two steps), slowing down into each turn as the real clips do (to
# about 0.7 of the walking speed; almost to a stop for the sharpest), from standing and back to standing.
_SHARP_SLOW = ClipSpec("walk_sharp_left_0.9", "walk", 0.9, 11.0,
                       speed_keys=((0.5, 0.0), (1.4, 0.9), (1.9, 0.9), (2.3, 0.7), (3.2, 0.7), (3.6, 0.9), (4.1, 0.9),
                                   (4.5, 0.55), (5.9, 0.55), (6.3, 0.9), (6.7, 0.9), (7.1, 0.65), (8.3, 0.65),
                                   (8.7, 0.9), (9.3, 0.9), (10.3, 0.0)),
                       turns=((2.1, 100.0, 1.25), (4.4, 150.0, 1.85), (6.9, 120.0, 1.5), (9.0, 90.0, 1.15)))
_SHARP_FAST = ClipSpec("walk_sharp_left_1.3", "walk", 1.3, 10.0,
                       speed_keys=((0.0, 1.3), (0.9, 1.3), (1.3, 0.95), (2.1, 0.95), (2.6, 1.3), (3.0, 1.3),
                                   (3.4, 0.75), (4.5, 0.75), (5.0, 1.3), (5.5, 1.3), (6.0, 0.85), (7.0, 0.85),
                                   (7.5, 1.3), (7.9, 1.3), (8.4, 0.95), (9.2, 0.95), (9.7, 1.3)),
                       turns=((1.2, 90.0, 1.15), (3.3, 135.0, 1.65), (5.9, 120.0, 1.5), (8.3, 100.0, 1.25)))

# Stop, turn on the spot and start again (the quick way to a goal behind): walking at 1.3 m/s, stop within a second
# while starting to turn, 180° on the spot, walk off; stop again, 90°, walk off.
_STOP_TURN = ClipSpec("walk_stop_turn_left", "walk", 1.3, 9.0,
                      speed_keys=((0.0, 1.3), (1.0, 1.3), (1.9, 0.0), (3.7, 0.0), (4.5, 1.2), (6.0, 1.2), (6.8, 0.0),
                                  (7.8, 0.0), (8.6, 1.2)),
                      turns=((1.5, 180.0, 2.3), (6.5, 90.0, 1.35)))

CLIPS: tuple[ClipSpec, ...] = (
    ClipSpec("walk_0.6", "walk", 0.6, 6.0),
    ClipSpec("walk_0.9", "walk", 0.9, 6.0),
    ClipSpec("walk_1.2", "walk", 1.2, 6.0),
    ClipSpec("walk_1.5", "walk", 1.5, 6.0),
    ClipSpec("walk_1.8", "walk", 1.8, 6.0),
    ClipSpec("jog_2.5", "run", 2.5, 6.0),
    ClipSpec("run_3.5", "run", 3.5, 6.0),
    ClipSpec("walk_curve_left", "walk", 1.2, 7.0, turn_rate_rad_s=0.4),
    ClipSpec("walk_curve_right", "walk", 1.2, 7.0, turn_rate_rad_s=-0.4),
    ClipSpec("walk_start_stop", "walk", 1.3, 9.0, start_stop=True),
    _TURN_IN_PLACE,
    _mirror("turn_in_place_right", _TURN_IN_PLACE),
    _SHARP_SLOW,
    _mirror("walk_sharp_right_0.9", _SHARP_SLOW),
    _SHARP_FAST,
    _mirror("walk_sharp_right_1.3", _SHARP_FAST),
    _STOP_TURN,
    _mirror("walk_stop_turn_right", _STOP_TURN),
    ClipSpec("idle", "idle", 0.0, 6.0),
)

# Start-stop timing (s): stand, speed up, walk, slow down, stand.
_START_STAND_S, _RAMP_S, _END_STAND_S = 1.5, 2.0, 1.5
_PAD_S = 2.5                   # simulated before and after the clip so that steps at either end are whole
TURN_STEP_M_PER_RAD = 0.5      # turning on the spot steps like walking at this many m/s per rad/s of turn
LEAN_GAIN = 0.9                # lean into turns: this share of the centripetal-balance angle
LEAN_HEIGHT_M = 0.95           # the feet land outside a turn by this times tan(lean)


@dataclass
class SynthClip:
    """One generated clip. Per-frame arrays; contact codes per foot (left, right): 0 swing, 1 heel rocker (heel
    planted), 2 foot flat, 3 toe rocker (ball planted)."""

    spec: ClipSpec
    fps: float
    root_pos_m: np.ndarray          # [F,3]
    local_quat: np.ndarray          # [F,J,4] xyzw, identity at End Sites
    contact: np.ndarray             # [F,2] int8
    target_speed_m_s: np.ndarray    # [F]
    phase: np.ndarray               # [F] stride phase (cycles; left heel strike at integers)
    params: dict = field(default_factory=dict)

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def n_frames(self) -> int:
        return int(self.root_pos_m.shape[0])


# ---------------------------------------------------------------------------------------------------------------
# Small batched rotation helpers (matrices act on column vectors).


def _rx(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    c, s = np.cos(a), np.sin(a)
    m = np.zeros(a.shape + (3, 3))
    m[..., 0, 0] = 1.0
    m[..., 1, 1], m[..., 1, 2], m[..., 2, 1], m[..., 2, 2] = c, -s, s, c
    return m


def _ry(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    c, s = np.cos(a), np.sin(a)
    m = np.zeros(a.shape + (3, 3))
    m[..., 1, 1] = 1.0
    m[..., 0, 0], m[..., 0, 2], m[..., 2, 0], m[..., 2, 2] = c, s, -s, c
    return m


def _rz(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    c, s = np.cos(a), np.sin(a)
    m = np.zeros(a.shape + (3, 3))
    m[..., 2, 2] = 1.0
    m[..., 0, 0], m[..., 0, 1], m[..., 1, 0], m[..., 1, 1] = c, -s, s, c
    return m


def _ypr(yaw, roll, pitch) -> np.ndarray:
    """Ry(yaw)·Rz(roll)·Rx(pitch): heading, then sideways roll, then forward pitch (positive x-rotation leans the
    +y axis toward +z)."""
    return _ry(yaw) @ _rz(roll) @ _rx(pitch)


def _mv(m: np.ndarray, v: np.ndarray) -> np.ndarray:
    return np.einsum("...ij,...j->...i", m, v)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _smoothstep(x):
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def _hermite(x0, m0, x1, m1, u):
    """Cubic Hermite on u in [0,1]; x*, m* broadcast against u[..., None] for vectors."""
    u2, u3 = u * u, u * u * u
    return ((2 * u3 - 3 * u2 + 1) * x0 + (u3 - 2 * u2 + u) * m0 + (-2 * u3 + 3 * u2) * x1 + (u3 - u2) * m1)


def _slow_noise(rng: np.random.Generator, t: np.ndarray, n: int = 4, f_lo: float = 0.07, f_hi: float = 0.45):
    """Smooth zero-mean noise of unit RMS from a few random low-frequency sinusoids."""
    f = rng.uniform(f_lo, f_hi, n)
    ph = rng.uniform(0.0, 2 * np.pi, n)
    return np.sqrt(2.0 / n) * np.sin(2 * np.pi * f[:, None] * t[None, :] + ph[:, None]).sum(axis=0)


# ---------------------------------------------------------------------------------------------------------------
# Gait parameters as functions of speed (m/s).


def cadence_steps_s(speed_m_s, gait: str) -> np.ndarray:
    """Steps per second at a speed: walking ~ 1.9·(v/1.4)^0.45 (1.9 at 1.4 m/s, 1.3 at 0.6, 2.1 at 1.8),
    running 2.6 steps/s at 2.5 m/s rising 0.25 per m/s."""
    v = np.asarray(speed_m_s, dtype=np.float64)
    if gait == "run":
        return 2.6 + 0.25 * (v - 2.5)
    return 1.9 * (np.maximum(v, 0.3) / 1.4) ** 0.45


def _step_params(gait: str, v: np.ndarray) -> dict[str, np.ndarray]:
    """Per-step foot-roll timing (fractions of the gait cycle) and angles (rad) at the step's speed."""
    if gait == "run":
        df = np.clip(0.40 - 0.05 * (v - 2.5), 0.30, 0.42)
        return dict(df=df, p_ff=0.06 * df / 0.4, p_ho=0.22 * df / 0.4, p_mid=0.13 + 0.0 * v,
                    th_hs=np.radians(8.0) + 0.0 * v, th_to=np.radians(60.0 + 3.0 * (v - 2.5)),
                    lift=0.15 + 0.08 * (v - 2.5), kick=0.12 + 0.06 * (v - 2.5), delay=0.6 + 0.0 * v)
    # Duty factor from the swing fraction of real walks (cmu-walks, games105: the ankle moves faster than 1 m/s for
    # 36-40 % of the cycle at 0.9-1.0 m/s, 41-43 % at 1.2-1.4, 44-49 % at 1.5-1.9): 0.56 at 1.2 m/s, 0.11 less per
    # m/s, never below 0.53 (6 % double support remains).
    df = np.clip(0.56 - 0.11 * (v - 1.2), 0.53, 0.68)
    return dict(df=df, p_ff=0.10 + 0.0 * v, p_ho=df - 0.32, p_mid=0.245 - 0.03 * (v - 1.2),
                th_hs=np.radians(np.clip(8.0 + 6.0 * v, 10.0, 20.0)),
                th_to=np.radians(np.clip(45.0 + 15.0 * v, 50.0, 70.0)),
                lift=0.03 + 0.02 * v, kick=0.02 + 0.03 * v, delay=0.0 * v)


# ---------------------------------------------------------------------------------------------------------------
# Foot kinematics.


def _stance_state(steps: dict, k: np.ndarray, p: np.ndarray, act: np.ndarray):
    """Ankle position [N,3], foot pitch [N] (rad, toe-down positive), toe joint angle [N] and contact code [N] in
    stance of step k at cycle fraction p (0 <= p <= df). Each roll phase rotates the foot about a fixed point (heel,
    whole foot, ball), so that point neither sinks nor slides. `act` (0..1) fades the roll out for standing."""
    p_ff, p_ho, df = steps["p_ff"][k], steps["p_ho"][k], steps["df"][k]
    heel = p < p_ff
    toe = p > p_ho
    # The foot lands rotating (fastest at heel strike, easing into foot flat) and leaves rotating (fastest at toe-off):
    # the swing then starts and ends at the speed real feet have there (about 1 m/s), not at rest.
    th_heel = -steps["th_hs"][k] * (1.0 - np.clip(p / p_ff, 0.0, 1.0)) ** 2
    x = np.clip((p - p_ho) / (df - p_ho), 0.0, 1.0)
    th_toe = steps["th_to"][k] * x ** 3
    theta = np.where(heel, th_heel, np.where(toe, th_toe, 0.0)) * act
    pivot = np.where(heel[:, None], HEEL_OFFSET, np.where(toe[:, None], TOE_OFFSET, 0.0))
    yaw_m = _ry(steps["yaw"][k])
    ankle = steps["plant"][k] + _mv(yaw_m, pivot - _mv(_rx(theta), pivot))
    toe_angle = np.where(toe, -theta, 0.0)
    rolling = np.abs(theta) > 1e-4          # a standing foot (roll faded out) is flat: heel and ball both planted
    code = np.where(heel & rolling, 1, np.where(toe & rolling, 3, 2)).astype(np.int8)
    return ankle, theta, toe_angle, code


def _foot_track(steps: dict, phase_foot: np.ndarray, act: np.ndarray, n0: int):
    """Ankle [F,3], foot yaw [F], foot pitch [F] (NaN in swing), toe angle [F], contact code [F] and swing
    fraction [F] (NaN in stance) of one foot over the frames."""
    n = np.floor(phase_foot).astype(np.int64)
    p = phase_foot - n
    k = n - n0
    df = steps["df"][k]
    stance = p < df
    ankle, theta, toe_angle, code = _stance_state(steps, k, np.minimum(p, df), act)
    yaw = steps["yaw"][k].copy()

    # Swing from the toe-off of step k to the heel strike of step k+1 (C1: tangents from the stance curves).
    sw = ~stance
    ks, u = k[sw], (p[sw] - df[sw]) / (1.0 - df[sw])
    a_to, a_hs = steps["act_to"][ks], steps["act_hs"][ks + 1]
    h = 1e-4
    dfs = steps["df"][ks]
    x0, _, g0, _ = _stance_state(steps, ks, dfs, a_to)
    xm, _, _, _ = _stance_state(steps, ks, dfs - h, a_to)
    zero = np.zeros_like(u)
    x1, _, _, _ = _stance_state(steps, ks + 1, zero, a_hs)
    xp, _, _, _ = _stance_state(steps, ks + 1, zero + h, a_hs)
    span = 1.0 - dfs
    m0, m1 = (x0 - xm) / h * span[:, None], (xp - x1) / h * span[:, None]
    # Horizontal progress is delayed (g(u) = u - c·u(1-u)) so that the knee stays bent until late swing and the leg
    # does not reach straight out for the next footstep long before the heel strikes.
    c_delay = steps["delay"][ks][:, None]
    uu = u[:, None]
    g = uu - c_delay * uu * (1.0 - uu)
    pos = _hermite(x0, m0, x1, m1, uu)
    pos_h = _hermite(x0, m0 / (1.0 - c_delay), x1, m1 / (1.0 + c_delay), g)
    pos[:, [0, 2]] = pos_h[:, [0, 2]]
    # Toe clearance: lift (and kick the heel back) most in early swing; u^2(1-u)^4 peaks at u = 1/3, C1 at the ends.
    bump = 45.5625 * u * u * (1.0 - u) ** 4 * np.sqrt(steps["act_to"][ks] * steps["act_hs"][ks + 1])
    yaw_sw = steps["yaw"][ks] + (steps["yaw"][ks + 1] - steps["yaw"][ks]) * _smoothstep(u)
    fwd = np.stack([np.sin(yaw_sw), zero, np.cos(yaw_sw)], axis=-1)
    pos[:, 1] += steps["lift"][ks] * bump
    pos -= (steps["kick"][ks] * bump)[:, None] * fwd
    ankle[sw] = pos
    theta[sw] = np.nan       # set after the leg IK, relative to the shank (see _swing_foot_pitch)
    # Toes relax from their toe-off dorsiflexion over the first 60% of swing.
    w = np.clip(u / 0.6, 0.0, 1.0)
    toe_angle[sw] = g0 * (1.0 - _smoothstep(w))
    yaw[sw] = yaw_sw
    code[sw] = 0
    u_all = np.full(p.shape, np.nan)
    u_all[sw] = u
    return ankle, yaw, theta, toe_angle, code, u_all


def _pelvis_height_from_knee(feet, root: np.ndarray, pelvis_rot: np.ndarray, phase: np.ndarray, v: np.ndarray):
    """Root height [F] at which the leading stance leg follows the standard stance knee curve (deg vs cycle fraction),
    blended across the hand-over from one leg to the other."""
    load = np.clip(6.0 + 8.0 * v, 8.0, 20.0)              # loading-response knee flexion grows with speed
    num = np.zeros(phase.shape)
    den = np.zeros(phase.shape)
    for side, (_, s) in enumerate(_SIDES):
        q = np.mod(phase + 0.5 * side + 0.15, 1.0) - 0.15      # cycle fraction, terminal swing as q < 0
        knee_deg = np.where(
            q < 0.0, 3.0,
            np.where(q < 0.12, 3.0 + (load - 3.0) * _smoothstep(q / 0.12),
                     np.where(q < 0.38, 4.0 + (load - 4.0) * (1.0 - _smoothstep((q - 0.12) / 0.26)),
                              4.0 + 6.0 * _smoothstep((q - 0.38) / 0.12))))
        kr = np.radians(knee_deg)
        d = np.sqrt(THIGH_M ** 2 + SHANK_M ** 2 + 2.0 * THIGH_M * SHANK_M * np.cos(kr))
        hip_rel = _mv(pelvis_rot, HIP_OFFSET * np.array([s, 1.0, 1.0]))
        dv = feet[side][0] - (root + hip_rel)
        horiz2 = dv[:, 0] ** 2 + dv[:, 2] ** 2
        h = feet[side][0][:, 1] + np.sqrt(np.maximum(d * d - horiz2, 0.0)) - hip_rel[:, 1]
        w = _smoothstep((q + 0.15) / 0.15) * (1.0 - _smoothstep((q - 0.35) / 0.15)) + 1e-9
        num += w * h
        den += w
    from scipy.ndimage import gaussian_filter1d

    return gaussian_filter1d(num / den, sigma=2.0, mode="nearest")


def _swing_foot_pitch(pitch: np.ndarray, yaw: np.ndarray, g_shank: np.ndarray, u_swing: np.ndarray) -> np.ndarray:
    """Fill the swing frames (NaN pitch) of a foot: the ankle angle (foot relative to shank) goes from its toe-off
    value to its heel-strike value by 60% of swing (ankle near neutral from mid swing, as in gait data)."""
    bone = -g_shank[:, :, 1]
    fwd = np.stack([np.sin(yaw), np.zeros_like(yaw), np.cos(yaw)], axis=-1)
    shank_pitch = np.arctan2(-(bone * fwd).sum(-1), -bone[:, 1])   # the foot pitch that makes the ankle neutral
    rel = pitch - shank_pitch
    stance = ~np.isnan(pitch)
    idx = np.arange(pitch.shape[0])
    prev = np.maximum.accumulate(np.where(stance, idx, 0))
    nxt = np.minimum.accumulate(np.where(stance, idx, idx[-1])[::-1])[::-1]
    u = np.nan_to_num(u_swing)
    rel_sw = rel[prev] + (rel[nxt] - rel[prev]) * _smoothstep(u / 0.6)
    # Over the last 40% the foot settles on its heel-strike pitch in the world, so that it does not turn with the
    # fast-extending shank in the last frame before the heel strikes.
    settle = _smoothstep((u - 0.6) / 0.4)
    swing = (1.0 - settle) * (shank_pitch + rel_sw) + settle * pitch[nxt]
    return np.where(stance, pitch, swing)


def _two_bone_ik(hip: np.ndarray, ankle: np.ndarray, pole: np.ndarray, l1: float, l2: float):
    """World rotations [F,3,3] of thigh and shank (rest bones along -y, hinge about local x) that put the ankle at
    `ankle` with the knee bending toward `pole`. Out-of-reach targets are clamped just short of full extension."""
    d_vec = ankle - hip
    d = np.linalg.norm(d_vec, axis=-1)
    dir_u = d_vec / d[:, None]
    dc = np.clip(d, abs(l1 - l2) + 1e-6, (l1 + l2) * 0.99995)
    cos_a = (l1 * l1 + dc * dc - l2 * l2) / (2 * l1 * dc)
    sin_a = np.sqrt(np.clip(1.0 - cos_a * cos_a, 0.0, 1.0))
    pole_p = _unit(pole - (pole * dir_u).sum(-1, keepdims=True) * dir_u)
    knee = hip + l1 * (cos_a[:, None] * dir_u + sin_a[:, None] * pole_p)
    ankle_c = hip + dc[:, None] * dir_u
    x_axis = _unit(np.cross(pole_p, dir_u))

    def frame(bone_dir):
        y_axis = -bone_dir
        return np.stack([x_axis, y_axis, np.cross(x_axis, y_axis)], axis=-1)

    return frame(_unit(knee - hip)), frame(_unit(ankle_c - knee))


# ---------------------------------------------------------------------------------------------------------------
# Clip generation.


def _speed_profile(spec: ClipSpec, t: np.ndarray) -> np.ndarray:
    if spec.gait == "idle":
        return np.zeros_like(t)
    if spec.speed_keys:
        k = np.asarray(spec.speed_keys, dtype=np.float64)
        v = np.full_like(t, k[0, 1])
        for (t0, v0), (t1, v1) in zip(k[:-1], k[1:], strict=True):  # a handful of keys
            v = np.where(t >= t0, v0 + (v1 - v0) * _smoothstep((t - t0) / max(t1 - t0, 1e-9)), v)
        return v
    if not spec.start_stop:
        return np.full_like(t, spec.speed_m_s)
    up = _smoothstep((t - _START_STAND_S) / _RAMP_S)
    down = 1.0 - _smoothstep((t - (spec.duration_s - _END_STAND_S - _RAMP_S)) / _RAMP_S)
    return spec.speed_m_s * up * down


def _turn_rate_profile(spec: ClipSpec, t: np.ndarray) -> np.ndarray:
    """The sharp turns' facing rate (rad/s, > 0 left) at times t: per turn a raised cosine
    (angle / duration)·(1 − cos 2πx), x the fraction of the turn's duration."""
    rate = np.zeros_like(t)
    for t0, angle_deg, dur in spec.turns:  # a few turns per clip
        x = (t - t0) / dur
        on = (x >= 0.0) & (x <= 1.0)
        rate += np.where(on, np.radians(angle_deg) / dur * (1.0 - np.cos(2.0 * np.pi * x)), 0.0)
    return rate


def _whole_half_cycles(phase_inc: np.ndarray, active: np.ndarray) -> np.ndarray:
    """Scale the phase gained over each run of stepping frames that starts and ends standing to whole half-cycles
    (at least one), so that every stop is in the same double-support configuration as the start before it."""
    out = phase_inc.copy()
    d = np.diff(np.concatenate([[0], active.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    inc = np.diff(phase_inc, prepend=phase_inc[0])
    for a, b in zip(starts.tolist(), ends.tolist(), strict=True):  # a few stops and starts per clip
        if a == 0 or b == active.shape[0]:
            continue        # walks on past the padding: nothing to line up
        total = inc[a:b + 1].sum()
        if total > 0:
            inc[a:b + 1] *= max(0.5, np.round(total / 0.5) * 0.5) / total
    out = np.cumsum(inc)
    return out - out[0]


def generate_clip(spec: ClipSpec, seed: int = DEFAULT_SEED, fps: float = DEFAULT_FPS, index: int = 0) -> SynthClip:
    """Generate one clip. Deterministic in (spec, seed, index, fps)."""
    rng = np.random.default_rng([int(seed), int(index)])
    run = spec.gait == "run"
    # Per-clip personality.
    stride_scale = rng.uniform(0.95, 1.05)
    arm_scale = rng.uniform(0.8, 1.2)
    width = rng.uniform(0.045, 0.06) if spec.gait != "idle" else rng.uniform(0.09, 0.11)
    toe_out = np.radians(rng.uniform(3.0, 8.0))
    lean_extra = np.radians(rng.uniform(-1.5, 1.5))
    elbow_extra = np.radians(rng.uniform(-5.0, 5.0))
    phase_noise = rng.uniform(0.02, 0.035)
    phase0 = rng.uniform(0.0, 1.0)

    dt = 1.0 / fps
    n_out = int(round(spec.duration_s * fps))
    n_pad = int(round(_PAD_S * fps))
    t = (np.arange(n_out + 2 * n_pad) - n_pad) * dt          # padded time axis (s), clip frames at t >= 0
    t_clip = np.clip(t, 0.0, spec.duration_s)
    v = _speed_profile(spec, t_clip)
    omega_turn = _turn_rate_profile(spec, t)                 # sharp turns' facing rate (rad/s)
    noise_phase = _slow_noise(rng, t)
    noise_arm = _slow_noise(rng, t)
    noise_body = _slow_noise(rng, t, f_lo=0.1, f_hi=0.3)
    noise_sway = _slow_noise(rng, t, f_lo=0.08, f_hi=0.25)
    v_act = 0.6 if not run else 1.0
    # Turning on the spot steps too: the stepping drive is the speed or, turning, TURN_STEP_M_PER_RAD·|rate|.
    drive = np.maximum(v, TURN_STEP_M_PER_RAD * np.abs(omega_turn))
    act = _smoothstep(drive / (0.5 * v_act)) if spec.gait != "idle" else np.zeros_like(t)

    # Stride phase: stride frequency = cadence / 2, with slow noise so no two cycles are identical.
    gait_for_cad = "run" if run else "walk"
    rate = 0.5 * cadence_steps_s(np.maximum(drive, 0.3), gait_for_cad) / stride_scale
    stepping = drive > 1e-3
    rate = rate * (1.0 + phase_noise * noise_phase) * stepping
    phase_inc = np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * dt)])
    # Stop in the same double-support configuration it started from: whole half-cycles per walk between stands.
    phase_inc = _whole_half_cycles(phase_inc, stepping)
    if not stepping[0] or spec.gait == "idle":
        phase0 = 0.06     # left heel just down, right on its toes: both feet on the ground
    phase = phase0 + phase_inc
    phase_strict = phase + 1e-7 * (t - t[0])              # strictly increasing for inversion

    # Path: heading and ground position of the root's path at each time.
    arc_m = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * dt)])
    turn = spec.turn_rate_rad_s / spec.speed_m_s if spec.speed_m_s > 0 else 0.0
    turned = np.concatenate([[0.0], np.cumsum(0.5 * (omega_turn[1:] + omega_turn[:-1]) * dt)])
    heading = turn * (arc_m - arc_m[n_pad]) + turned - turned[n_pad]   # heading 0 (facing +z) at the first frame
    # Lean into the turn (centripetal balance, tan = v·ω / g), scaled to the real clips' COM lean (LEAN_GAIN).
    yaw_rate = np.gradient(heading, dt)
    lean_in = LEAN_GAIN * np.arctan(v * yaw_rate / 9.81)
    fwd = np.stack([np.sin(heading), np.zeros_like(t), np.cos(heading)], axis=-1)
    left = np.stack([np.cos(heading), np.zeros_like(t), -np.sin(heading)], axis=-1)
    vel = v[:, None] * fwd
    path = np.concatenate([np.zeros((1, 3)), np.cumsum(0.5 * (vel[1:] + vel[:-1]) * dt, axis=0)])
    path -= path[n_pad]

    def at_time(arr, tq):
        return np.stack([np.interp(tq, t, arr[:, c]) for c in range(arr.shape[1])], axis=-1)

    # Footsteps for each foot: per-step parameters at the step's heel strike, plant where the pelvis will be at p_mid.
    feet = []
    for side, (_, s) in enumerate(_SIDES):
        off = 0.0 if side == 0 else 0.5
        pf = phase + off
        n0 = int(np.floor(pf.min())) - 1
        n_steps = int(np.floor(pf.max())) - n0 + 3
        n_idx = np.arange(n_steps) + n0
        t_hs = np.interp(n_idx - off, phase_strict, t)
        v_hs = np.interp(t_hs, t, v)
        st = _step_params(gait_for_cad, v_hs)
        st = {key: np.broadcast_to(val, (n_steps,)).astype(np.float64) for key, val in st.items()}
        t_mid = np.interp(n_idx - off + st["p_mid"], phase_strict, t)
        t_to = np.interp(n_idx - off + st["df"], phase_strict, t)
        jit_along = rng.normal(0.0, 0.012, n_steps) * np.interp(t_mid, t, act)
        jit_side = rng.normal(0.0, 0.008, n_steps) * np.interp(t_mid, t, act)
        base = at_time(path, t_mid) + (jit_along[:, None]) * at_time(fwd, t_mid)
        # Into a turn the feet land outside the path (the body leans in over them, as in the real turns).
        lean_shift = -LEAN_HEIGHT_M * np.tan(np.interp(t_mid, t, lean_in))
        plant = base + (s * width + jit_side + lean_shift)[:, None] * at_time(left, t_mid)
        plant[:, 1] = ANKLE_HEIGHT_M
        st["plant"] = plant
        st["yaw"] = np.interp(t_mid, t, heading) + s * toe_out
        st["act_to"] = np.interp(t_to, t, act)
        st["act_hs"] = np.interp(t_hs, t, act)
        track = _foot_track(st, pf, act, n0)
        feet.append(track)

    # Pelvis: path + sway + surge (+ bob when running), with yaw, roll (swing side drops) and tilt.
    two_pi = 2.0 * np.pi
    A = act
    root = path.copy()
    if run:
        bob_amp, sway_amp, yaw_amp, roll_amp = 0.035 + 0.005 * (v - 2.5), 0.008, np.radians(9.0), np.radians(5.0)
        # Lowest at mid-stance, highest in flight (spring-mass running).
        root[:, 1] = standing_hip_height_m() - 0.065 - 0.02 * (v - 2.5) - bob_amp * np.cos(2 * two_pi * (phase - 0.17))
        tilt_mean, lean = np.radians(10.0), np.radians(7.0 + 2.0 * (v - 2.5))
    else:
        # Walking height comes from the stance knee (below); standing knees are almost straight.
        sway_amp = np.clip(0.035 - 0.008 * v, 0.018, 0.03)
        yaw_amp = np.radians(np.clip(2.0 + 3.0 * v, 2.0, 8.0))
        roll_amp = np.radians(np.clip(2.5 + 1.5 * v, 2.5, 5.5))
        root[:, 1] = standing_hip_height_m() - 0.008
        tilt_mean, lean = np.radians(6.0), np.radians(1.5 + 1.5 * v)
    sway = sway_amp * np.sin(two_pi * (phase - 0.02)) * A
    # Fore-aft surge of the pelvis, in step with the legs' forward momentum (fastest just after the trailing toe-off).
    surge = -0.012 * np.sin(2 * two_pi * (phase - 0.36)) * A * (not run)
    pelvis_yaw = -yaw_amp * np.cos(two_pi * phase) * A
    pelvis_roll = roll_amp * np.sin(two_pi * (phase + 0.1)) * A
    pelvis_tilt = tilt_mean + np.radians(1.5) * np.cos(2 * two_pi * (phase - 0.1)) * A
    lean = lean * A + lean_extra
    # Into the turn the pelvis rolls with the lean (the feet were placed outside the path for it).
    root += sway[:, None] * left + surge[:, None] * fwd
    pelvis_roll = pelvis_roll - lean_in

    if spec.gait == "idle":
        # Weight shifts from foot to foot, a little pelvis rotation, breathing in the spine.
        shift = 0.035 * np.tanh(1.5 * noise_sway)
        root = root + shift[:, None] * left
        pelvis_roll = pelvis_roll - 0.6 * shift - np.radians(0.5) * noise_body
        pelvis_yaw = pelvis_yaw + np.radians(2.0) * noise_body
        root[:, 1] -= 0.01 + 0.004 * (1 + noise_body)

    pelvis_rot = _ypr(heading + pelvis_yaw, pelvis_roll, pelvis_tilt)
    if spec.gait == "walk":
        # Inverted pendulum: the pelvis height is where the leg in the first half of its stance has the knee
        # flexion of the standard gait curve (loading response, then near-straight), so the bob emerges.
        y_gait = _pelvis_height_from_knee(feet, root, pelvis_rot, phase, v)
        root[:, 1] = A * y_gait + (1.0 - A) * root[:, 1]

    # Keep both feet within reach: a soft minimum (4 mm scale) of the gait height and each leg's full-reach height
    # (knee at ~4°) is smooth and never above the hard minimum.
    reach = 0.9975 * (THIGH_M + SHANK_M)
    heights = [root[:, 1]]
    for side, (_, s) in enumerate(_SIDES):
        hip_rel = _mv(pelvis_rot, HIP_OFFSET * np.array([s, 1.0, 1.0]))
        dv = feet[side][0] - (root + hip_rel)
        horiz2 = dv[:, 0] ** 2 + dv[:, 2] ** 2
        heights.append(feet[side][0][:, 1] + np.sqrt(np.maximum(reach * reach - horiz2, 0.0)) - hip_rel[:, 1])
    hs = np.stack(heights)
    k_soft = 0.004
    lo = hs.min(axis=0)
    y_soft = lo - k_soft * np.log(np.exp(-(hs - lo) / k_soft).sum(axis=0))
    # Anticipate: a smooth lower envelope lowers the pelvis before a leg would snap straight, instead of
    # dropping it abruptly when the swing leg reaches out for the next heel strike.
    from scipy.ndimage import gaussian_filter1d, minimum_filter1d

    w_env = max(1, int(round(0.07 * fps)))
    y_env = gaussian_filter1d(minimum_filter1d(y_soft, size=2 * w_env + 1, mode="nearest"), sigma=w_env / 2.0,
                              mode="nearest")
    root[:, 1] = np.minimum(y_env, y_soft)

    # Legs: IK to the ankles; feet and toes from their tracks.
    n_all = t.shape[0]
    local = np.zeros((n_all, N_JOINTS, 3, 3))
    local[:] = np.eye(3)
    local[:, _J["Hips"]] = pelvis_rot
    contact = np.zeros((n_all, 2), dtype=np.int8)
    for side, (name, s) in enumerate(_SIDES):
        ankle, fyaw, fpitch, toe_angle, code, u_swing = feet[side]
        contact[:, side] = code
        hip = root + _mv(pelvis_rot, HIP_OFFSET * np.array([s, 1.0, 1.0]))
        knee_dir = np.stack([np.sin(fyaw - s * 0.5 * toe_out), np.zeros(n_all), np.cos(fyaw - s * 0.5 * toe_out)], -1)
        g_thigh, g_shank = _two_bone_ik(hip, ankle, knee_dir, THIGH_M, SHANK_M)
        fpitch = _swing_foot_pitch(fpitch, fyaw, g_shank, u_swing)
        # In swing, never point the toes up so far that the heel dips below the ground (late swing).
        hy, hz = HEEL_OFFSET[1], HEEL_OFFSET[2]
        r_heel, phi0 = np.hypot(hy, hz), np.arctan2(-hy, -hz)
        pitch_min = phi0 + np.arcsin(np.clip(-ankle[:, 1] / r_heel, -1.0, 1.0))
        fpitch = np.where(code == 0, np.maximum(fpitch, pitch_min), fpitch)
        g_foot = _ry(fyaw) @ _rx(fpitch)
        # In swing, hold the toes up as far as needed to keep the toe tip 3 mm above the ground.
        ball_y = ankle[:, 1] + _mv(g_foot, TOE_OFFSET)[:, 1]
        lim = np.arcsin(np.clip((ball_y - 0.003) / TOE_TIP_OFFSET[2], -1.0, 1.0)) - fpitch
        toe_angle = np.where(code == 0, np.minimum(toe_angle, lim), toe_angle)
        local[:, _J[f"{name}UpLeg"]] = np.swapaxes(pelvis_rot, -1, -2) @ g_thigh
        local[:, _J[f"{name}Leg"]] = np.swapaxes(g_thigh, -1, -2) @ g_shank
        local[:, _J[f"{name}Foot"]] = np.swapaxes(g_shank, -1, -2) @ g_foot
        local[:, _J[f"{name}ToeBase"]] = _rx(toe_angle)

    # Spine: counter-rotate the thorax against the pelvis, keep the trunk upright, lean forward with speed.
    thorax_amp = np.radians(10.0 if run else 4.0) * (0.8 + 0.4 * arm_scale)
    thorax_yaw = thorax_amp * np.cos(two_pi * phase) * A
    rel_yaw = thorax_yaw - pelvis_yaw
    rel_roll = -0.85 * (pelvis_roll + lean_in) + np.radians(0.6) * noise_body * (spec.gait == "idle")
    # The lumbar spine takes up the pelvis's twice-per-stride tilt, the thorax rocking the other way, so that the upper
    # trunk is not carried fore and aft by it.
    rel_pitch = lean - pelvis_tilt - (pelvis_tilt - tilt_mean)
    breath = np.radians(0.8) * np.sin(two_pi * 0.25 * t) * (spec.gait == "idle")
    for jn, wgt in (("Spine", 0.25), ("Spine1", 0.35), ("Spine2", 0.40)):
        local[:, _J[jn]] = _ypr(wgt * rel_yaw, wgt * rel_roll, wgt * rel_pitch + breath * (jn == "Spine2"))
    # Head: cancel most of the thorax rotation and lean, with a slow look-around.
    look = np.radians(4.0 if spec.gait == "idle" else 1.5) * noise_body
    head_yaw = -0.85 * thorax_yaw + look
    head_pitch = -0.8 * lean + np.radians(3.0) + np.radians(1.0) * np.sin(2 * two_pi * phase) * A
    for jn, wgt in (("Neck", 0.4), ("Neck1", 0.3), ("Head", 0.3)):
        local[:, _J[jn]] = _ypr(wgt * head_yaw, -0.1 * wgt * rel_roll, wgt * head_pitch)

    # Arms swing opposite the legs (left arm forward when the right leg is), with a slight lag; elbows follow.
    arm_noise = 1.0 + 0.08 * noise_arm
    if run:
        sh_amp, sh_mean = np.radians(30.0 + 5.0 * (v - 2.5)), np.radians(-5.0)
        el_base, el_amp = np.radians(80.0) + elbow_extra, np.radians(15.0)
    else:
        sh_amp, sh_mean = np.radians(np.clip(4.0 + 11.0 * v, 5.0, 25.0)), np.radians(-4.0)
        el_base, el_amp = np.radians(12.0 + 3.0 * v) + elbow_extra, np.radians(4.0 + 6.0 * v)
    for side, (name, s) in enumerate(_SIDES):
        ph = phase + 0.5 * side - 0.04
        swing_fwd = -np.cos(two_pi * ph)                  # -1 at own heel strike (arm back), +1 half a cycle later
        alpha = sh_mean - lean * 0.7 + sh_amp * arm_scale * arm_noise * swing_fwd * A
        if spec.gait == "idle":
            alpha = alpha + np.radians(2.0) * noise_arm
        beta = el_base * (0.5 + 0.5 * A) + el_amp * arm_scale * 0.5 * (1.0 + swing_fwd) * A
        abd = np.radians(6.0 + 4.0 * run)
        clav = swing_fwd * A       # the clavicle follows the arm a little (protraction forward, slight lift)
        local[:, _J[f"{name}Shoulder"]] = _rz(s * np.radians(1.0) * clav) @ _ry(-s * np.radians(3.0) * clav)
        local[:, _J[f"{name}Arm"]] = _rz(s * abd) @ _rx(-alpha)
        local[:, _J[f"{name}ForeArm"]] = _rx(-beta)
        local[:, _J[f"{name}Hand"]] = _rx(-np.radians(8.0) - 0.3 * beta * 0.2) @ _ry(-s * np.radians(10.0))

    sl = slice(n_pad, n_pad + n_out)
    quat = Rotation.from_matrix(local[sl].reshape(-1, 3, 3)).as_quat().reshape(n_out, N_JOINTS, 4)
    quat[quat[..., 3] < 0] *= -1.0
    is_end = np.array([n.endswith("_End") for n in JOINT_NAMES])
    quat[:, is_end] = (0.0, 0.0, 0.0, 1.0)
    params = dict(seed=int(seed), index=int(index), stride_scale=float(stride_scale), arm_scale=float(arm_scale),
                  step_width_m=float(2 * width), toe_out_deg=float(np.degrees(toe_out)),
                  phase_noise=float(phase_noise), )
    return SynthClip(spec=spec, fps=float(fps), root_pos_m=np.ascontiguousarray(root[sl]),
                     local_quat=np.ascontiguousarray(quat), contact=contact[sl], target_speed_m_s=v[sl].copy(),
                     phase=phase[sl].copy(), params=params)


def generate_set(seed: int = DEFAULT_SEED, fps: float = DEFAULT_FPS) -> list[SynthClip]:
    """All clips of the built-in set."""
    return [generate_clip(spec, seed=seed, fps=fps, index=i) for i, spec in enumerate(CLIPS)]


def format_clips(clips: list[SynthClip]) -> dict[str, str]:
    """Each clip's BVH text, by file name (`<name>.bvh`)."""
    from mgcore.motion.bvh import format_bvh

    skeleton = build_skeleton()
    return {f"{clip.name}.bvh": format_bvh(skeleton, clip.root_pos_m, clip.local_quat, 1.0 / clip.fps,
                                           rotation_order=ROTATION_ORDER, units_per_m=1.0) for clip in clips}


def write_clips(clips: list[SynthClip], outdir: str | Path, texts: dict[str, str] | None = None) -> list[Path]:
    """Write each clip as `<outdir>/<name>.bvh` (atomically; the folder is created if needed). `texts`: the clips'
    format_clips() when the caller has it already."""
    from mgcore.base.atomic import atomic_write_text

    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, text in (texts or format_clips(clips)).items():
        atomic_write_text(out / name, text)
        paths.append(out / name)
    return paths


def write_set(outdir: str | Path, seed: int = DEFAULT_SEED, fps: float = DEFAULT_FPS) -> list[Path]:
    """Generate the built-in set and write one BVH per clip into `outdir`. Returns the paths written."""
    return write_clips(generate_set(seed=seed, fps=fps), outdir)
