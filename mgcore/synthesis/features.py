"""Motion-matching features: one vector per frame of a group, in that frame's root frame (METHOD.md §13).

The root frame of frame f is the root's floor point r_f = (x, z) and root heading h_f (mgcore.synthesis.walk
.root_heading); a world vector v becomes `R_y(−h_f)·v` (y unchanged), a world floor point p becomes
`R_y(−h_f)·(p − r_f)`. Per frame, in that frame (the groups of FEATURE_GROUPS, stored trajectory first: the search
prunes best so):
- `foot_pos` [6]: left and right toe (mgcore.physics.quality.foot_joints) positions, x and z relative to the root,
  y the height above the world floor (m);
- `foot_vel` [6]: their velocities (m/s, central differences inside each clip);
- `root_vel` [3]: the root's velocity (m/s);
- `traj_pos` [6]: the root's floor point (x, z) at `TRAJECTORY_S` = ⅓, ⅔ and 1 s ahead (m; clamped to the clip's last
  frame, so a frame near its clip's end sees the motion stop there);
- `traj_dir` [6]: the root's heading there, as the floor unit vector (sin Δh, cos Δh), Δh = h_{f+t} − h_f;
- `mom_lin` [3], `mom_ang` [3]: the whole-body linear (kg·m/s) and angular (kg·m²/s, about the COM) momentum
  (mgcore.physics.body.compute_momentum), only when their weight is above 0.
Each group is normalised by one scale, the mean over its columns of the standard deviation over the data (the
columns' mean is subtracted), then multiplied by its weight (`FeatureWeights`), so that the squared Euclidean distance
of two stored rows is the matching cost. The rows are float32 `[F, D]`; `columns[name]` is each group's slice.

Candidates: a frame is a candidate when at least `end_margin_s` of its clip follows it (the matcher plays at least one
search interval from any frame it jumps to). Building is vectorised over frames: ~0.1 s for 100k frames without
momentum (bench/matching.py).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np

from mgcore.synthesis.walk import root_heading

FEATURE_GROUPS = ("traj_pos", "traj_dir", "root_vel", "foot_vel", "foot_pos", "mom_lin", "mom_ang")  # stored order
TRAJECTORY_S = (1.0 / 3.0, 2.0 / 3.0, 1.0)
TRAJECTORY_GROUPS = ("traj_pos", "traj_dir")
DEFAULT_END_MARGIN_S = 0.35


@dataclass(frozen=True)
class FeatureWeights:
    """Weight of each feature group (≥ 0; 0 leaves the group out). `momentum` weights both momentum groups."""

    foot_pos: float = 0.75
    foot_vel: float = 1.0
    root_vel: float = 1.0
    traj_pos: float = 1.0
    traj_dir: float = 1.5
    momentum: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v) or v < 0:
                raise ValueError(f"feature weight {f.name} must be a finite number >= 0, got {v!r}")

    def of(self, group: str) -> float:
        return float(self.momentum if group.startswith("mom_") else getattr(self, group))

    @classmethod
    def parse(cls, text: str, **base) -> FeatureWeights:
        """`"foot_pos=1,traj_dir=2"` → weights (the rest from `base` or the defaults); a one-line ValueError."""
        vals = dict(base)
        names = {f.name for f in fields(cls)}
        for tok in [t for t in text.replace(" ", "").split(",") if t]:
            key, _, val = tok.partition("=")
            if key not in names:
                raise ValueError(f"unknown feature group {key!r}; groups are {', '.join(sorted(names))}")
            try:
                vals[key] = float(val)
            except ValueError:
                raise ValueError(f"feature weight {key}={val!r} is not a number") from None
        return cls(**vals)


@dataclass(frozen=True, eq=False)
class FeatureDatabase:
    """Normalised, weighted feature rows of a group (module docstring): `features [F, D]` float32, per group its
    column slice `columns`, `mean [D]` and `scale [D]` (raw = stored / (weight · 1/scale) + mean, for queries),
    `candidate [F]` bool; `fps`, `traj_frames` (frames ahead of each trajectory sample), `weights`."""

    features: np.ndarray
    columns: dict
    mean: np.ndarray
    scale: np.ndarray
    gain: np.ndarray  # [D] weight / scale: stored = (raw − mean) · gain
    candidate: np.ndarray
    fps: float
    traj_frames: tuple
    weights: FeatureWeights
    raw_dims: dict = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        return int(self.features.shape[0])

    @property
    def n_dims(self) -> int:
        return int(self.features.shape[1])

    def normalise(self, raw: np.ndarray, group: str) -> np.ndarray:
        """Raw values `[..., d]` of one group → stored units (float32)."""
        s = self.columns[group]
        return ((np.asarray(raw, np.float64) - self.mean[s]) * self.gain[s]).astype(np.float32)


def _local(h: np.ndarray, v: np.ndarray) -> np.ndarray:
    """World vectors `[F, ..., 3]` into the root frames of headings `h [F]`: R_y(−h)·v."""
    c = np.cos(h).reshape(-1, *([1] * (v.ndim - 2)))
    s = np.sin(h).reshape(-1, *([1] * (v.ndim - 2)))
    out = np.empty_like(v)
    out[..., 0] = c * v[..., 0] - s * v[..., 2]
    out[..., 1] = v[..., 1]
    out[..., 2] = s * v[..., 0] + c * v[..., 2]
    return out


def clip_end_of(clip_ranges: np.ndarray, n_frames: int) -> np.ndarray:
    """`[F]` the exclusive end frame of each frame's clip."""
    ranges = np.asarray(clip_ranges, np.int64)
    end = np.empty(n_frames, np.int64)
    for s, e in ranges.tolist():  # per clip: a handful
        end[s:e] = e
    return end


def raw_features(group, momentum=None, traj_s=TRAJECTORY_S) -> dict[str, np.ndarray]:
    """The un-normalised feature groups of every frame (module docstring), `{name: [F, d]}` float64; the momentum
    groups only when `momentum` (a mgcore.physics.body.Momentum over the group's frames) is given."""
    from mgcore.physics.body import central_difference
    from mgcore.physics.quality import foot_joints

    root = np.asarray(group.root_pos_m, np.float64)
    world = np.asarray(group.world_pos_m)
    ranges = np.asarray(group.clip_ranges, np.int64)
    n = root.shape[0]
    dt = float(group.dt_s)
    h = root_heading(np.asarray(group.local_quat)[:, 0])
    toes = foot_joints(group.skeleton)
    toes = np.concatenate([toes, toes])[:2]  # one foot found: it fills both slots
    feet = np.asarray(world[:, toes], np.float64)  # [F, 2, 3]
    rel = feet - root[:, None, :]
    rel[..., 1] = feet[..., 1]
    out = {"foot_pos": _local(h, rel).reshape(n, 6),
           "foot_vel": _local(h, central_difference(feet, ranges, dt)).reshape(n, 6),
           "root_vel": _local(h, central_difference(root, ranges, dt))}
    end = clip_end_of(ranges, n)
    fps = float(group.fps)
    idx = np.arange(n)
    pos, dirs = [], []
    for t in traj_s:
        k = np.minimum(idx + int(round(t * fps)), end - 1)
        d = np.zeros((n, 3))
        d[:, 0], d[:, 2] = root[k, 0] - root[:, 0], root[k, 2] - root[:, 2]
        loc = _local(h, d)
        pos.append(loc[:, [0, 2]])
        dh = h[k] - h
        dirs.append(np.stack([np.sin(dh), np.cos(dh)], axis=1))
    out["traj_pos"] = np.concatenate(pos, axis=1)
    out["traj_dir"] = np.concatenate(dirs, axis=1)
    if momentum is not None:
        out["mom_lin"] = _local(h, np.asarray(momentum.linear, np.float64))
        out["mom_ang"] = _local(h, np.asarray(momentum.angular, np.float64))
    return out


def build_features(group, momentum=None, weights: FeatureWeights = FeatureWeights(),
                   end_margin_s: float = DEFAULT_END_MARGIN_S, traj_s=TRAJECTORY_S) -> FeatureDatabase:
    """The FeatureDatabase of `group` (module docstring). `momentum` is needed when `weights.momentum > 0`."""
    if weights.momentum > 0 and momentum is None:
        raise ValueError("momentum features (weight > 0) need the group's momenta")
    raw = raw_features(group, momentum if weights.momentum > 0 else None, traj_s)
    names = [g for g in FEATURE_GROUPS if g in raw and weights.of(g) > 0]
    if not names:
        raise ValueError("every feature weight is 0: nothing to match on")
    n = int(np.asarray(group.root_pos_m).shape[0])
    cols, mean, scale, gain, dims = {}, [], [], [], {}
    at = 0
    for g in names:
        x = raw[g]
        d = x.shape[1]
        cols[g] = slice(at, at + d)
        dims[g] = d
        at += d
        m = x.mean(axis=0)
        sd = float(x.std(axis=0).mean())
        sd = sd if sd > 1e-9 else 1.0  # a constant group (e.g. no turning at all) keeps its units
        mean.append(m)
        scale.append(np.full(d, sd))
        gain.append(np.full(d, weights.of(g) / sd))
    mean_a, scale_a, gain_a = np.concatenate(mean), np.concatenate(scale), np.concatenate(gain)
    feats = np.empty((n, at), np.float32)
    for g in names:
        s = cols[g]
        feats[:, s] = (raw[g] - mean_a[s]) * gain_a[s]
    end = clip_end_of(np.asarray(group.clip_ranges), n)
    margin = max(1, int(round(end_margin_s * float(group.fps))))
    candidate = np.arange(n) + margin < end
    return FeatureDatabase(features=feats, columns=cols, mean=mean_a, scale=scale_a, gain=gain_a,
                           candidate=candidate, fps=float(group.fps),
                           traj_frames=tuple(int(round(t * float(group.fps))) for t in traj_s), weights=weights,
                           raw_dims=dims)
