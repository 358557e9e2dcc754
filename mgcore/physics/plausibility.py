"""Plausibility of a clip's dynamics (METHOD.md §8): the frames where a walk's forces or momenta cannot be real.

- **GRF of a walk**: in walking the vertical ground reaction force stays within 0-3 body weights (peaks 1.1-1.5
  M·g, never below 0; even running peaks at 2-3 M·g). A clip is taken as a walk when its mean horizontal root speed
  is within WALK_SPEED_M_S (slower: standing, dancing, turning on the spot; faster: running, where flight gives 0).
- **|L| jump**: a step |L(t+1) − L(t)| beyond L_JUMP_FACTOR times the clip's own 99th-percentile step, for any clip
  (a frame that was not captured — a T-pose left in, a joint that flips — or noise the filter did not remove).

One finding per clip and kind, at its worst frame (clip-local, at the working rate), so `mg info` can say it in one
line naming the clip and the frame.
"""

from __future__ import annotations

import numpy as np

from mgcore.physics.body import GRAVITY_M_S2

WALK_SPEED_M_S = (0.7, 2.5)
GRF_RANGE_BODY_WEIGHTS = (0.0, 3.0)
L_JUMP_FACTOR = 3.0  # clean clips measured ≤ 1.9× their p99 step (bench/physics.py data, any filter setting)
MIN_STEPS = 10  # fewer steps: no p99 to judge a jump by


def check_clips(group, momentum, body) -> list[dict]:
    """Findings `[{clip, frame, kind, value, limit, message}]` for the clips of `group` (a MotionGroup) with its
    `momentum` (mgcore.physics.body.Momentum) and `body`; kind is "grf" (value in body weights) or "angular_jump"
    (value in kg·m²/s per frame, limit = L_JUMP_FACTOR × the clip's p99 step)."""
    weight_n = body.total_mass_kg * -GRAVITY_M_S2[1]
    grf_bw = np.asarray(momentum.grf_n)[:, 1] / weight_n
    angular = np.asarray(momentum.angular)
    speed = group.mean_root_speed_m_s()
    lo, hi = GRF_RANGE_BODY_WEIGHTS
    found = []
    for c in range(group.n_clips):
        sl = group.clip_slice(c)
        name = group.clip_names[c]
        if WALK_SPEED_M_S[0] <= speed[c] <= WALK_SPEED_M_S[1] and sl.stop > sl.start:
            g = grf_bw[sl]
            worst = int(np.argmax(np.maximum(g - hi, lo - g)))
            if g[worst] < lo or g[worst] > hi:
                found.append({"clip": name, "frame": worst, "kind": "grf", "value": float(g[worst]),
                              "limit": lo if g[worst] < lo else hi,
                              "message": f"vertical GRF {g[worst]:.2f} body weights at frame {worst}, outside the "
                              f"{lo:g}-{hi:g} of a walk ({speed[c]:.2f} m/s)"})
        if sl.stop - sl.start > MIN_STEPS:
            step = np.linalg.norm(np.diff(angular[sl], axis=0), axis=1)
            p99 = float(np.percentile(step, 99))
            t = int(np.argmax(step))
            if p99 > 0 and step[t] > L_JUMP_FACTOR * p99:
                found.append({"clip": name, "frame": t + 1, "kind": "angular_jump", "value": float(step[t]),
                              "limit": L_JUMP_FACTOR * p99,
                              "message": f"|L| jumps by {step[t]:.2f} kg·m²/s into frame {t + 1}, "
                              f"{step[t] / p99:.1f}× the clip's own p99 step"})
    return found
