"""Quality of a motion (METHOD.md §7): foot contact, foot skate, root/COM continuity and momentum jumps.

Numbers on the motion itself, not on the metric that chose it; metres, seconds, kg. Everything is vectorised over
frames; the only loops are over clips, feet and transitions (a few dozen), so a 60 s walk is measured in a few ms
(plus its momentum, when asked for).

Definitions
-----------
- **Feet** (`foot_joints`): per side the toe joint (the proximal joint of the first toe bone), else the distal joint
  of the foot bone, else the ankle; from mgcore.physics.body's name heuristics.
- **Floor**: per clip, the 5th percentile of both toes' heights (y). h = toe height above the floor. Optionally
  (`floor_window_s`) a local floor, the same percentile within a sliding window, for floors that are not level.
- **Contact**: h < H = 2.5 cm.
- **Foot skate** (MANN, Zhang et al. 2018): s = v·(2 − 2^{h/H}) for h < H, else 0, with v the toe's horizontal (xz)
  speed in m/s from central differences inside each clip (one-sided at clip ends, never across clips). Below the
  floor (h < 0, the lowest 5 % by construction) h counts as 0, so the weight is at most 1. `foot_skate_m_s` is the
  mean of s over frames and both feet.
- **Root and COM continuity**: |Δv| at frame t = |x(t+1) − 2x(t) + x(t−1)| / Δt (m/s per frame), the change of the
  forward-difference velocity; defined where t−1, t, t+1 lie in one clip (NaN elsewhere). Per transition: its max
  over the transition's span (the k blended frames plus the k after), against the source clips' p99.
- **Momentum jump**: |p(t+1) − p(t)| (kg·m/s) and |L(t+1) − L(t)| (kg·m²/s) at t, inside one clip; per transition
  its max over the span, against the source p99.
- **Confidence**: `bootstrap_ci`, a seeded percentile bootstrap (≥ 1,000 resamples) over any units (walks, clips).

Public API (see the docstrings):
`foot_joints(skeleton)`, `frame_quality(...) -> FrameQuality`, `source_reference(group, body) -> QualityReference`,
`summarize(fq, ...) -> dict`, `measure_motion(...) -> dict`, `measure_walk(frames, group, body, window, ...) -> dict`,
`measure_frames(world_pos_m, blending, skeleton, dt_s, window, reference=...) -> dict`,
`clip_summaries(fq, names, reference) -> list[dict]`, `concat_frame_quality(parts)`,
`transition_spans_from_blending(blending, window)`,
`bootstrap_ci(samples, ...) -> BootstrapCI`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mgcore.physics.body import build_body, central_difference, classify_bones, compute_momentum, derivative_kinematics

CONTACT_HEIGHT_M = 0.025  # H of METHOD.md §7
FLOOR_PERCENTILE = 5.0
SOURCE_PERCENTILE = 99.0
BOOTSTRAP_RESAMPLES = 2000


# --- Feet -----------------------------------------------------------------------------------------------------------


def foot_joints(skeleton) -> np.ndarray:
    """Joint indices `[K]` (K = 2 for a biped: left, then right) of the toe of each foot; see the module docstring.
    ValueError when the skeleton has no recognisable foot, toe or shank."""
    parents = np.asarray(skeleton.parents)
    bones = [j for j in range(len(parents)) if parents[j] >= 0]
    segments, sides = classify_bones(skeleton)
    level = np.zeros(len(parents), dtype=np.int64)
    for j in range(len(parents)):
        if parents[j] >= 0:
            level[j] = level[parents[j]] + 1
    feet = []
    for side in ("L", "R", ""):
        def first(seg, use_parent, side=side):
            joints = [int(parents[j]) if use_parent else j for b, j in enumerate(bones)
                      if segments[b] == seg and sides[b] == side]
            return min(joints, key=lambda k: level[k]) if joints else None

        j = first("toe", True)
        if j is None:
            j = first("foot", False)
        if j is None:
            j = first("shank", False)
        if j is not None:
            feet.append(j)
        if side == "R" and len(feet) == 2:
            break
    if not feet:
        names = ", ".join(skeleton.names[:8])
        raise ValueError(f"no foot found: no toe, foot or shank bone among the joints ({names}, ...)")
    return np.array(feet[:2] if len(feet) > 2 else feet, dtype=np.int64)


# --- Per-frame numbers ------------------------------------------------------------------------------------------


def _ranges(clip_ranges, n_frames: int) -> np.ndarray:
    if clip_ranges is None:
        return np.array([[0, n_frames]], dtype=np.int64)
    r = np.asarray(clip_ranges, dtype=np.int64).reshape(-1, 2)
    if r.size == 0 or r[0, 0] != 0 or r[-1, 1] != n_frames or np.any(r[1:, 0] != r[:-1, 1]) \
            or np.any(r[:, 1] <= r[:, 0]):
        raise ValueError(f"clip_ranges {r.tolist()} do not tile the {n_frames} frames")
    return r


def _clip_id(ranges: np.ndarray, n: int) -> np.ndarray:
    return np.repeat(np.arange(len(ranges)), ranges[:, 1] - ranges[:, 0])[:n]


def velocity_jump(x: np.ndarray, ranges: np.ndarray, dt_s: float) -> np.ndarray:
    """|x(t+1) − 2x(t) + x(t−1)| / Δt `[F]` for positions `x [F, 3]` (m/s per frame); NaN where t−1 or t+1 lies
    outside t's clip."""
    n = x.shape[0]
    out = np.full(n, np.nan)
    if n >= 3:
        d2 = np.linalg.norm(x[2:] - 2.0 * x[1:-1] + x[:-2], axis=1) / dt_s
        cid = _clip_id(ranges, n)
        ok = (cid[2:] == cid[1:-1]) & (cid[:-2] == cid[1:-1])
        out[1:-1] = np.where(ok, d2, np.nan)
    return out


def step_jump(x: np.ndarray, ranges: np.ndarray) -> np.ndarray:
    """|x(t+1) − x(t)| `[F]` for `x [F, 3]`; NaN where t+1 lies outside t's clip (and at the last frame)."""
    n = x.shape[0]
    out = np.full(n, np.nan)
    if n >= 2:
        cid = _clip_id(ranges, n)
        out[:-1] = np.where(cid[1:] == cid[:-1], np.linalg.norm(x[1:] - x[:-1], axis=1), np.nan)
    return out


@dataclass(frozen=True, eq=False)
class FrameQuality:
    """Per-frame quality numbers of one motion of F frames, K feet (`feet` joint indices)."""

    clip_ranges: np.ndarray  # [C, 2]
    dt_s: float
    feet: np.ndarray  # [K] joint indices
    floor_m: np.ndarray  # [C] floor height per clip
    height_m: np.ndarray  # [F, K] toe height above the clip's floor
    toe_speed_m_s: np.ndarray  # [F, K] horizontal toe speed
    skate_m_s: np.ndarray  # [F, K] MANN foot skate
    contact: np.ndarray  # [F, K] bool, h < H
    root_dv_m_s: np.ndarray  # [F] root |Δv| per frame, NaN where undefined
    com_dv_m_s: np.ndarray  # [F] COM |Δv| per frame, NaN where undefined
    lin_jump_kg_m_s: np.ndarray | None  # [F] |p(t+1) − p(t)|, NaN where undefined; None without momenta
    ang_jump_kg_m2_s: np.ndarray | None  # [F] |L(t+1) − L(t)|

    @property
    def n_frames(self) -> int:
        return int(self.height_m.shape[0])


def local_floor(heights_m: np.ndarray, ranges: np.ndarray, half_window: int) -> np.ndarray:
    """Per-frame floor `[F]`: the FLOOR_PERCENTILE of `heights_m [F, K]` over frames t ± half_window inside t's clip."""
    from numpy.lib.stride_tricks import sliding_window_view

    out = np.empty(heights_m.shape[0])
    w = 2 * half_window + 1
    for s, e in ranges:
        h = heights_m[s:e]
        n = e - s
        if n > w:  # full windows: one vectorised percentile; the clip's first and last frames: truncated windows
            win = sliding_window_view(h, w, axis=0)  # [n − w + 1, K, w]
            out[s + half_window:e - half_window] = np.percentile(win.reshape(n - w + 1, -1), FLOOR_PERCENTILE, axis=1)
            edge = [*range(half_window), *range(n - half_window, n)]
        else:
            edge = range(n)
        for t in edge:
            out[s + t] = np.percentile(h[max(0, t - half_window):t + half_window + 1], FLOOR_PERCENTILE)
    return out


def com_weights(body) -> np.ndarray:
    """Per-joint weights `[J]` (sum 1) with COM = Σ_j w_j x_j for the body's cylinders (mass at com_fraction)."""
    w = np.zeros(body.n_joints)
    np.add.at(w, body.parent_joint, body.mass_kg * (1.0 - body.com_fraction))
    np.add.at(w, body.child_joint, body.mass_kg * body.com_fraction)
    return w / w.sum()


def frame_quality(world_pos_m: np.ndarray, skeleton, dt_s: float, clip_ranges=None, *, body=None,
                  linear: np.ndarray | None = None, angular: np.ndarray | None = None,
                  feet: np.ndarray | None = None, floor_window_s: float | None = None,
                  velocity_pos_m: np.ndarray | None = None, lowpass_hz: float = 0.0) -> FrameQuality:
    """Per-frame numbers of a motion: world_pos_m `[F, J, 3]` (m, y up), `skeleton` (for the feet and, without
    `body`, a default 75 kg male body for the COM), dt_s, clip_ranges `[C, 2]` (default: one clip). `linear` /
    `angular` `[F, 3]` (kg·m/s, kg·m²/s, e.g. mgcore.physics.body.Momentum.linear/.angular) give the momentum jumps.
    `velocity_pos_m` `[F, J, 3]`: the positions the root/COM |Δv| (second differences) are taken of, e.g. the
    low-passed `MotionGroup.filtered_pos_m` (METHOD.md §11); default world_pos_m. Heights and the toe speed of the
    foot skate always use world_pos_m: foot skate scores the feet as shown (and mgcore.study's path-only replay
    reproduces it from the source frames). `lowpass_hz` > 0 low-passes the root and COM paths (zero-lag, per clip,
    mgcore.motion.filtering) before their |Δv|: a walk's, at the cutoff its source clips had.

    `floor_window_s`: None (METHOD.md §7) takes one floor per clip; a duration takes, at each frame, the 5th
    percentile of the toe heights within ±floor_window_s/2 inside the clip, for captures whose floor is not level
    (cmu-walks rises ~2 cm per step) and walks stitched from them. `floor_m` is then each clip's mean floor."""
    pos = np.asarray(world_pos_m, dtype=np.float64)
    n = pos.shape[0]
    ranges = _ranges(clip_ranges, n)
    if feet is None:
        feet = foot_joints(skeleton)
    if body is None:
        body = build_body(skeleton)
    toes = pos[:, feet]  # [F, K, 3]
    if floor_window_s is None:
        floor = np.array([np.percentile(toes[s:e, :, 1], FLOOR_PERCENTILE) for s, e in ranges])
        height = toes[:, :, 1] - np.repeat(floor, ranges[:, 1] - ranges[:, 0])[:, None]
    else:
        local = local_floor(toes[:, :, 1], ranges, max(1, int(round(floor_window_s / dt_s / 2.0))))
        floor = np.array([local[s:e].mean() for s, e in ranges])
        height = toes[:, :, 1] - local[:, None]
    vel = central_difference(toes[:, :, [0, 2]], ranges, dt_s)  # foot skate: the feet the viewer shows
    moving = pos if velocity_pos_m is None else np.asarray(velocity_pos_m, dtype=np.float64)
    speed = np.linalg.norm(vel, axis=-1)
    contact = height < CONTACT_HEIGHT_M
    weight = 2.0 - np.exp2(np.maximum(height, 0.0) / CONTACT_HEIGHT_M)
    skate = np.where(contact, speed * weight, 0.0)
    com = np.einsum("fjk,j->fk", moving, com_weights(body))
    root = moving[:, 0]
    if lowpass_hz > 0:
        from mgcore.motion.filtering import lowpass

        paths = np.stack([root, com], axis=1)  # [F, 2, 3]: a linear filter commutes with the COM's weighted sum
        paths = np.concatenate([lowpass(paths[s:e], 1.0 / dt_s, lowpass_hz) for s, e in ranges])
        root, com = paths[:, 0], paths[:, 1]
    lin = step_jump(np.asarray(linear, dtype=np.float64), ranges) if linear is not None else None
    ang = step_jump(np.asarray(angular, dtype=np.float64), ranges) if angular is not None else None
    return FrameQuality(clip_ranges=ranges, dt_s=float(dt_s), feet=np.asarray(feet), floor_m=floor, height_m=height,
                        toe_speed_m_s=speed, skate_m_s=skate, contact=contact,
                        root_dv_m_s=velocity_jump(root, ranges, dt_s),
                        com_dv_m_s=velocity_jump(com, ranges, dt_s),
                        lin_jump_kg_m_s=lin, ang_jump_kg_m2_s=ang)


def concat_frame_quality(parts: list[FrameQuality]) -> FrameQuality:
    """Several motions' FrameQuality (e.g. one per skeleton group) on one frame axis, clips kept apart; they must
    have the same number of feet and dt_s. Momentum jumps are kept only if every part has them."""
    if not parts:
        raise ValueError("no motion to concatenate")
    if len(parts) == 1:
        return parts[0]
    if len({p.feet.shape[0] for p in parts}) > 1 or len({p.dt_s for p in parts}) > 1:
        raise ValueError("the motions differ in their number of feet or frame rate; measure them separately")
    offsets = np.cumsum([0] + [p.n_frames for p in parts[:-1]])
    ranges = np.concatenate([p.clip_ranges + o for p, o in zip(parts, offsets, strict=True)])

    def cat(attr):
        xs = [getattr(p, attr) for p in parts]
        return None if any(x is None for x in xs) else np.concatenate(xs)

    return FrameQuality(clip_ranges=ranges, dt_s=parts[0].dt_s, feet=parts[0].feet, floor_m=cat("floor_m"),
                        height_m=cat("height_m"), toe_speed_m_s=cat("toe_speed_m_s"), skate_m_s=cat("skate_m_s"),
                        contact=cat("contact"), root_dv_m_s=cat("root_dv_m_s"), com_dv_m_s=cat("com_dv_m_s"),
                        lin_jump_kg_m_s=cat("lin_jump_kg_m_s"), ang_jump_kg_m2_s=cat("ang_jump_kg_m2_s"))


# --- Source reference ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class QualityReference:
    """What the source clips themselves give: their foot skate and contact, and the p99 of each continuity number
    over all their frames (the yardstick for a synthesized motion's jumps). Build once per group and reuse."""

    foot_skate_m_s: float
    contact_fraction: float
    root_dv_p99_m_s: float
    com_dv_p99_m_s: float
    lin_jump_p99_kg_m_s: float | None
    ang_jump_p99_kg_m2_s: float | None

    def to_dict(self) -> dict:
        return {"source_foot_skate_m_s": self.foot_skate_m_s, "source_contact_fraction": self.contact_fraction,
                "source_root_dv_p99_m_s": self.root_dv_p99_m_s, "source_com_dv_p99_m_s": self.com_dv_p99_m_s,
                "source_lin_jump_p99_kg_m_s": self.lin_jump_p99_kg_m_s,
                "source_ang_jump_p99_kg_m2_s": self.ang_jump_p99_kg_m2_s}


def _p99(x: np.ndarray | None) -> float | None:
    if x is None:
        return None
    x = x[np.isfinite(x)]
    return float(np.percentile(x, SOURCE_PERCENTILE)) if x.size else None


def reference_from(fq: FrameQuality) -> QualityReference:
    """The QualityReference of motion `fq` (taken as the source)."""
    return QualityReference(foot_skate_m_s=float(fq.skate_m_s.mean()), contact_fraction=float(fq.contact.mean()),
                            root_dv_p99_m_s=_p99(fq.root_dv_m_s), com_dv_p99_m_s=_p99(fq.com_dv_m_s),
                            lin_jump_p99_kg_m_s=_p99(fq.lin_jump_kg_m_s),
                            ang_jump_p99_kg_m2_s=_p99(fq.ang_jump_kg_m2_s))


def source_reference(group, body, momentum=None, floor_window_s: float | None = None) -> QualityReference:
    """Reference numbers of a MotionGroup's clips (momenta computed with `body` unless `momentum` is given);
    `floor_window_s` as in frame_quality."""
    if momentum is None:
        momentum = compute_momentum(group, body)
    fq = frame_quality(group.world_pos_m, group.skeleton, group.dt_s, group.clip_ranges, body=body,
                       linear=momentum.linear, angular=momentum.angular, floor_window_s=floor_window_s,
                       velocity_pos_m=derivative_kinematics(group)[0])
    return reference_from(fq)


# --- Summaries ----------------------------------------------------------------------------------------------------


def transition_spans_from_blending(blending: np.ndarray, window: int) -> np.ndarray:
    """Spans `[T, 2]` (start, stop) of the transitions of a walk from its per-frame blending mask: each run of
    blended frames is one or more back-to-back blends of `window` frames; a span is the k blended frames plus the k
    after (cut at the walk's end)."""
    b = np.asarray(blending, dtype=bool)
    n, k = b.shape[0], int(window)
    if k < 1:
        raise ValueError(f"window must be >= 1, got {window}")
    edges = np.diff(np.concatenate([[0], b.astype(np.int8), [0]]))
    run_start, run_stop = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    starts = [np.arange(s, e, k) for s, e in zip(run_start, run_stop, strict=True)]
    st = np.concatenate(starts) if starts else np.zeros(0, np.int64)
    return np.stack([st, np.minimum(st + 2 * k, n)], axis=1).astype(np.int64)


def _nanmax_spans(x: np.ndarray, spans: np.ndarray) -> np.ndarray:
    """Max of x over each span, ignoring NaN (NaN for a span with no finite value)."""
    if len(spans) == 0:
        return np.zeros(0)
    clean = np.where(np.isfinite(x), x, -np.inf)
    out = np.maximum.reduceat(np.concatenate([clean, [-np.inf]]), spans.ravel())[::2]
    # reduceat over (start, stop) pairs: element 2i is max over [start_i, stop_i); an empty span is impossible here.
    return np.where(np.isfinite(out), out, np.nan)


def _opt(x) -> float | None:
    return None if x is None or not np.isfinite(x) else float(x)


def _continuity(name: str, unit: str, per_frame: np.ndarray | None, spans: np.ndarray | None,
                p99: float | None) -> dict:
    """Keys for one continuity number: p99 and max over the frames, and with transitions the mean and max over
    transitions of the per-transition max, the ratio of their mean to the source p99 and the fraction of
    transitions above it."""
    out: dict = {}
    if per_frame is None:
        return out
    finite = per_frame[np.isfinite(per_frame)]
    out[f"{name}_p99_{unit}"] = float(np.percentile(finite, SOURCE_PERCENTILE)) if finite.size else None
    out[f"{name}_max_{unit}"] = float(finite.max()) if finite.size else None
    if spans is not None:
        per_t = _nanmax_spans(per_frame, spans)
        per_t = per_t[np.isfinite(per_t)]
        mean_t = float(per_t.mean()) if per_t.size else None
        out[f"{name}_transition_max_mean_{unit}"] = mean_t
        out[f"{name}_transition_max_{unit}"] = float(per_t.max()) if per_t.size else None
        ok = p99 is not None and p99 > 0 and mean_t is not None
        out[f"{name}_transition_ratio"] = mean_t / p99 if ok else None
        out[f"{name}_transition_over_p99_fraction"] = float((per_t > p99).mean()) if ok else None
    if p99 is not None and spans is None and out[f"{name}_max_{unit}"] is not None and p99 > 0:
        out[f"{name}_max_ratio"] = out[f"{name}_max_{unit}"] / p99
    return out


CONTINUITY = (("root_dv", "m_s", "root_dv_m_s", "root_dv_p99_m_s"),
              ("com_dv", "m_s", "com_dv_m_s", "com_dv_p99_m_s"),
              ("lin_jump", "kg_m_s", "lin_jump_kg_m_s", "lin_jump_p99_kg_m_s"),
              ("ang_jump", "kg_m2_s", "ang_jump_kg_m2_s", "ang_jump_p99_kg_m2_s"))


def summarize(fq: FrameQuality, frames: slice | np.ndarray | None = None, *, blend_mask: np.ndarray | None = None,
              transition_spans: np.ndarray | None = None, reference: QualityReference | None = None) -> dict:
    """The §7 numbers of the frames `frames` (a slice or index/bool array; default all) of `fq`.

    Keys: `frames`, `foot_skate_m_s` (mean over frames and feet), `contact_fraction` (frames × feet in contact),
    with `blend_mask [F]`: `blend_frames`, `foot_skate_blend_m_s` (blended frames only; None without any);
    per continuity number X in root_dv (m/s per frame), com_dv (m/s per frame), lin_jump (kg·m/s), ang_jump
    (kg·m²/s; the last two only with momenta): `X_p99_<unit>`, `X_max_<unit>`; with `transition_spans [T, 2]`
    (frame indices of fq, inside `frames`): `transitions`, `X_transition_max_mean_<unit>`,
    `X_transition_max_<unit>`, `X_transition_ratio` (mean per-transition max / source p99) and
    `X_transition_over_p99_fraction`; without spans but with a reference, `X_max_ratio`. With `reference` also
    `source_foot_skate_m_s` and the reference's p99s (`source_*`)."""
    sel = slice(None) if frames is None else frames
    skate = fq.skate_m_s[sel]
    out: dict = {"frames": int(skate.shape[0]), "foot_skate_m_s": float(skate.mean()) if skate.size else None,
                 "contact_fraction": float(fq.contact[sel].mean()) if skate.size else None}
    if blend_mask is not None:
        bm = np.asarray(blend_mask, dtype=bool)[sel]
        out["blend_frames"] = int(bm.sum())
        out["foot_skate_blend_m_s"] = float(skate[bm].mean()) if bm.any() else None
    spans = None if transition_spans is None else np.asarray(transition_spans, dtype=np.int64).reshape(-1, 2)
    if spans is not None:
        out["transitions"] = int(len(spans))
    for name, unit, attr, ref_attr in CONTINUITY:
        per_frame = getattr(fq, attr)
        if per_frame is None:
            continue
        p99 = getattr(reference, ref_attr) if reference is not None else None
        x = per_frame if spans is not None else per_frame[sel]
        out.update(_continuity(name, unit, x, spans, p99))
        if spans is not None:  # the per-frame p99 and max still over the selected frames only
            finite = per_frame[sel][np.isfinite(per_frame[sel])]
            out[f"{name}_p99_{unit}"] = float(np.percentile(finite, SOURCE_PERCENTILE)) if finite.size else None
            out[f"{name}_max_{unit}"] = float(finite.max()) if finite.size else None
    if reference is not None:
        out.update(reference.to_dict())
    return out


def measure_motion(world_pos_m: np.ndarray, skeleton, dt_s: float, clip_ranges=None, *,
                   blend_mask: np.ndarray | None = None, transition_spans: np.ndarray | None = None,
                   linear: np.ndarray | None = None, angular: np.ndarray | None = None, body=None,
                   reference: QualityReference | None = None, floor_window_s: float | None = None) -> dict:
    """`summarize(frame_quality(...))` over the whole motion: see both for the arguments and keys."""
    fq = frame_quality(world_pos_m, skeleton, dt_s, clip_ranges, body=body, linear=linear, angular=angular,
                       floor_window_s=floor_window_s)
    return summarize(fq, blend_mask=blend_mask, transition_spans=transition_spans, reference=reference)


def clip_summaries(fq: FrameQuality, names: list[str], reference: QualityReference | None = None) -> list[dict]:
    """One summary per clip of `fq` (keys of `summarize`, plus `name`)."""
    out = []
    for c, (s, e) in enumerate(fq.clip_ranges):
        out.append({"name": names[c], **summarize(fq, slice(int(s), int(e)), reference=reference)})
    return out


def walk_cutoff_hz(group) -> float:
    """The low-pass cutoff (Hz) a walk over `group` is filtered with: the median of its clips' cutoffs
    (MotionGroup.filter_cutoff_hz; 0 when none was filtered, so --filter-hz 0 leaves walks raw too)."""
    cut = np.asarray(getattr(group, "filter_cutoff_hz", None) if getattr(group, "filter_cutoff_hz", None) is not None
                     else [0.0], dtype=np.float64)
    cut = cut[cut > 0]
    return float(np.median(cut)) if cut.size else 0.0


def walk_kinematics(frames, group) -> tuple[np.ndarray, np.ndarray]:
    """(positions `[n, J, 3]`, rotations `[n, J, 3, 3]`) a walk's derivatives are taken of: forward kinematics of
    its joint signals, low-passed as one clip at the group's rate with `walk_cutoff_hz` (METHOD.md §11), as the
    source clips were."""
    from mgcore.motion.filtering import lowpass, lowpass_quat
    from mgcore.motion.kinematics import forward_kinematics

    root, quat = frames.root_pos_m, frames.local_quat
    cutoff = walk_cutoff_hz(group)
    if cutoff > 0:
        root, quat = lowpass(root, group.fps, cutoff), lowpass_quat(quat, group.fps, cutoff)
    return forward_kinematics(np.asarray(group.skeleton.parents), np.asarray(group.skeleton.offsets), quat, root)


def walk_momentum(frames, group, body, kinematics=None):
    """Momentum (mgcore.physics.body.Momentum) of a walk's frames (`mgcore.synthesis.walk.WalkFrames`) on `group`'s
    skeleton: `walk_kinematics` (or the `kinematics` it returned), then mgcore.physics.body.compute_momentum over
    one clip."""
    from types import SimpleNamespace

    pos, rot = walk_kinematics(frames, group) if kinematics is None else kinematics
    shim = SimpleNamespace(world_pos_m=pos, world_rot=rot, clip_ranges=np.array([[0, len(frames)]]),
                           dt_s=group.dt_s)
    return compute_momentum(shim, body)


def measure_frames(world_pos_m: np.ndarray, blending: np.ndarray, skeleton, dt_s: float, window: int, *,
                   reference: QualityReference, transition_frames=None, body=None,
                   linear: np.ndarray | None = None, angular: np.ndarray | None = None,
                   floor_window_s: float | None = None, lowpass_hz: float = 0.0) -> dict:
    """Quality of a synthesized motion given as arrays: world_pos_m `[F, J, 3]` (m), blending `[F]` bool, the
    skeleton, dt_s and the blend window k; one clip (continuous frames). For a live viewer's last frames too.

    Transition spans are [f, f + 2k) from `transition_frames` (indices into these frames of each transition's first
    blended frame), else from the blending mask. `linear`/`angular` `[F, 3]` add the momentum jumps. Keys: those of
    `summarize` with the blend mask, spans and reference (`foot_skate_m_s`, `foot_skate_blend_m_s`,
    `source_foot_skate_m_s`, `contact_fraction`, `transitions`, `X_transition_ratio`, ...), and `foot_skate_ratio` =
    foot_skate_m_s / source_foot_skate_m_s. `lowpass_hz`: see frame_quality (measure_walk passes the walk's cutoff)."""
    n = int(np.asarray(world_pos_m).shape[0])
    if n == 0:
        raise ValueError("the motion has no frames")
    blending = np.asarray(blending, dtype=bool)
    if transition_frames is not None:
        st = np.asarray(list(transition_frames), dtype=np.int64).reshape(-1)
        st = st[(st >= 0) & (st < n)]
        spans = np.stack([st, np.minimum(st + 2 * int(window), n)], axis=1)
    else:
        spans = transition_spans_from_blending(blending, window)
    fq = frame_quality(world_pos_m, skeleton, dt_s, None, body=body, linear=linear, angular=angular,
                       floor_window_s=floor_window_s, lowpass_hz=lowpass_hz)
    out = summarize(fq, blend_mask=blending, transition_spans=spans, reference=reference)
    src = reference.foot_skate_m_s
    out["foot_skate_ratio"] = out["foot_skate_m_s"] / src if src and src > 0 else None
    return out


def measure_walk(frames, group, body, window: int, *, reference: QualityReference | None = None,
                 transition_frames=None, momentum: bool = True, floor_window_s: float | None = None) -> dict:
    """Quality of a walk (`mgcore.synthesis.walk.WalkFrames` over MotionGroup `group`) with blend window `window` (k):
    see `measure_frames` for the keys. `transition_frames`: walk indices of each transition's first blended frame (e.g.
    `[t.frame for t in walker.transitions]`), else from the blending mask. `reference`: the source's
    QualityReference (computed from `group` when None; pass it when measuring many walks of one group).
    `momentum=False` skips the momentum jumps (the costly part: forward kinematics and momenta). `floor_window_s`:
    see frame_quality (use the same for the reference)."""
    if len(frames) == 0:
        raise ValueError("the walk has no frames")
    if reference is None:
        reference = source_reference(group, body, floor_window_s=floor_window_s)
    lin = ang = None
    if momentum:
        mom = walk_momentum(frames, group, body)
        lin, ang = mom.linear, mom.angular
    return measure_frames(frames.world_pos_m, frames.blending, group.skeleton, group.dt_s, window,
                          reference=reference, transition_frames=transition_frames, body=body, linear=lin,
                          angular=ang, floor_window_s=floor_window_s, lowpass_hz=walk_cutoff_hz(group))


# --- Bootstrap ----------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class BootstrapCI:
    """A statistic and its percentile-bootstrap interval."""

    estimate: float
    low: float
    high: float
    level: float
    n: int
    n_resamples: int

    def to_dict(self) -> dict:
        return {"estimate": self.estimate, "low": self.low, "high": self.high, "level": self.level, "n": self.n,
                "n_resamples": self.n_resamples}


def bootstrap_ci(samples, statistic="mean", *, n_resamples: int = BOOTSTRAP_RESAMPLES, level: float = 0.95,
                 seed: int = 0) -> BootstrapCI:
    """Percentile bootstrap of `statistic` over the units (rows) of `samples` `[n, ...]` (walks, clips, ...).

    `statistic`: "mean", "median", or a callable f(x, axis) reducing axis 1 of the resampled `[B, n, ...]` array to
    `[B]` (e.g. a difference of two columns' means for paired comparisons). Seeded (`seed`), vectorised over the
    resamples; n_resamples must be ≥ 1000. NaN rows are dropped; fewer than 2 rows give NaN bounds."""
    if n_resamples < 1000:
        raise ValueError(f"n_resamples must be >= 1000, got {n_resamples}")
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must be in (0, 1), got {level}")
    x = np.asarray(samples, dtype=np.float64)
    if x.ndim == 0:
        x = x.reshape(1)
    keep = np.isfinite(x.reshape(len(x), -1)).all(axis=1)
    x = x[keep]
    if callable(statistic):
        stat = statistic
    elif statistic == "mean":
        def stat(a, axis):
            return np.mean(a, axis=axis)
    elif statistic == "median":
        def stat(a, axis):
            return np.median(a, axis=axis)
    else:
        raise ValueError(f"statistic must be 'mean', 'median' or a callable, got {statistic!r}")
    n = len(x)
    if n == 0:
        return BootstrapCI(float("nan"), float("nan"), float("nan"), level, 0, n_resamples)
    est = float(np.asarray(stat(x[None], 1)).reshape(-1)[0])
    if n < 2:
        return BootstrapCI(est, float("nan"), float("nan"), level, n, n_resamples)
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, n, size=(n_resamples, n))
    boot = np.asarray(stat(x[idx], 1), dtype=np.float64).reshape(n_resamples)
    a = (1.0 - level) / 2.0
    lo, hi = np.quantile(boot, [a, 1.0 - a])
    return BootstrapCI(est, float(lo), float(hi), level, n, n_resamples)
