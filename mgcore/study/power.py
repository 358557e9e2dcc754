"""The study's power (METHOD.md §12): fronts chosen on the sweep's walks, scored on fresh common-random-number walks,
compared level by level with paired verdicts, and calibrated inside the sweep by A/A comparisons and an injected
0.8× effect.

Design
------
1. **Select.** The sweep measures every graph on its selection walks (seeds 0…S−1). For each arm (a metric's graphs,
   or the random control), quality number and coverage level, the arm's front graph is the one of lowest value among
   its graphs covering at least the level (`front_rows`).
2. **Score.** Every front graph is walked again with `n` evaluation seeds, the same for every arm (common random
   numbers: the same seeds, so the same random stream and the same relative start node), disjoint from the selection
   seeds (`EVAL_SEED0` on): what a graph is worth is never measured on the walks that chose it. The walks are the
   exact path-only replays of mgcore.study.sweep and mgcore.study.replay_quality.
3. **Compare.** At each level, the two arms' per-walk values are paired by seed: mgcore.study.levels.level_verdicts
   (Holm across the levels; equivalence within ±δ by TOST; otherwise inconclusive with the MDE).
   Walks alone are not the only noise: two random filters of equal strength (the control with two seeds) give
   different graphs whose true values differ, by more than 200 walks can ignore. That *graph-realization* variance
   (of the log of an arm's value) is estimated from the control's realizations (`realization_var`: the spread of
   their log means, pooled over the levels, less the part the walks explain) and added to every comparison's SE²:
   a difference no larger than what two equally strong random filters show is not attributed to a metric.
4. **Calibrate.** Inside the same sweep: *A/A* — the random control with another seed (its own graphs, its own
   selection) against the random control (`AA_PAIRS`); a design with the nominal error rate calls "no difference"
   (nothing lower or higher) at ≥ 95 % of those levels. *Injected effect* — the same A/A pairs with the first arm's
   values scaled by 0.8 (every transition distance 20 % lower, and likewise each other quality number); a design with
   power calls "lower" at most levels. Both are reported beside the results: they are the study's own tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mgcore.study.levels import (
    ALPHA,
    DELTA,
    EQUIVALENT,
    HIGHER,
    INCONCLUSIVE,
    LOWER,
    Summary,
    Verdict,
    level_verdicts,
    summarize_levels,
)

EVAL_WALKS = 200  # evaluation walks per front graph (the width of an interval shrinks with √walks)
EVAL_SEED0 = 1_000_000  # evaluation seeds EVAL_SEED0 … EVAL_SEED0 + n − 1, disjoint from the selection seeds
EXTRA_CONTROL_SEEDS = (1, 2)  # the random control again, for the A/A arms
INJECTED = 0.8  # the known effect: one arm's values × 0.8
LEVELS = tuple(round(0.05 * i, 2) for i in range(1, 20))  # coverage 0.05 … 0.95
STUDY_METRICS = {"walk_mean_D": "mean walk transition D", "foot_skate_m_s": "foot skate",
                 "com_dv_ratio": "COM velocity jump / source p99", "ang_jump_ratio": "ΔL jump / source p99",
                 "speed_mismatch_m_s": "speed mismatch across transitions"}
PAIRS = (("hybrid", "pointcloud"), ("momentum", "pointcloud"), ("force", "pointcloud"), ("hybrid", "random"),
         ("force", "random"), ("random", "pointcloud"))
AA_PAIRS = (("random@1", "random"), ("random@2", "random"))


def arm_rows(t: dict, arm: str) -> np.ndarray:
    """Rows of an arm: a mode over the report's, fine and control grids; "random@i" the i-th extra control seed."""
    if "@" in arm:
        mode, i = arm.split("@")
        return np.flatnonzero((t["mode"] == mode) & (t["grid"] == f"control{i}"))
    return np.flatnonzero((t["mode"] == arm) & np.isin(t["grid"], ("report", "fine", "control")))


def front_rows(t: dict, rows: np.ndarray, metric: str, levels=LEVELS) -> np.ndarray:
    """`[L]` the row of lowest `metric` among `rows` with coverage ≥ each level (−1 where none)."""
    rows = rows[np.isfinite(t[metric][rows]) & np.isfinite(t["coverage"][rows])]
    out = np.full(len(levels), -1, np.int64)
    if rows.size == 0:
        return out
    order = rows[np.argsort(-t["coverage"][rows], kind="stable")]
    cov = t["coverage"][order]
    vals = t[metric][order]
    best = np.minimum.accumulate(vals)
    arg = np.zeros(order.size, np.int64)
    for i in range(1, order.size):  # running argmin (a few thousand rows, once per arm and metric)
        arg[i] = i if vals[i] < best[i - 1] else arg[i - 1]
    count = np.searchsorted(-cov, -np.asarray(levels, float), side="right")
    has = count > 0
    out[has] = order[arg[count[has] - 1]]
    return out


@dataclass
class Evaluation:
    """The evaluation walks: for each arm and metric the front row at each level (`fronts[(arm, metric)] [L]`), and
    for each evaluated row its per-walk values (`values[metric] [R, n]`, rows in `rows`, NaN where a walk had no
    transition); `seeds` the evaluation seeds."""

    levels: np.ndarray
    rows: np.ndarray
    values: dict
    fronts: dict
    seeds: list
    seconds: float = 0.0
    held_out: object = None  # HeldOut: thresholds chosen on half of the clips, scored on the other half
    held_out_seconds: float = 0.0

    def samples(self, arm: str, metric: str) -> np.ndarray:
        """`[L, n]` per-walk values of the arm's front graph at each level (NaN rows where there is none)."""
        fr = self.fronts.get((arm, metric))
        n = len(self.seeds)
        out = np.full((len(self.levels), n), np.nan)
        if fr is None:
            return out
        pos = np.searchsorted(self.rows, np.maximum(fr, 0))
        ok = fr >= 0
        out[ok] = self.values[metric][pos[ok]]
        return out


def evaluate_fronts(t: dict, build, walk, arms, metrics, levels=LEVELS, n_walks: int = EVAL_WALKS,
                    seed0: int = EVAL_SEED0, progress=None) -> Evaluation:
    """Score every arm's front graphs on `n_walks` common evaluation walks: `build(row) -> graph`, `walk(graph,
    seeds) -> mgcore.study.sweep.WalkParts`; `progress(done, total)` after each graph. See the module docstring."""
    import time

    t0 = time.perf_counter()
    fronts = {}
    for arm in arms:
        rows = arm_rows(t, arm)
        for metric in metrics:
            if metric in t and rows.size and np.isfinite(t[metric][rows]).any():
                fronts[(arm, metric)] = front_rows(t, rows, metric, levels)
    every = np.unique(np.concatenate([f[f >= 0] for f in fronts.values()] or [np.zeros(0, np.int64)]))
    seeds = list(range(seed0, seed0 + int(n_walks)))
    values = {m: np.full((every.size, len(seeds)), np.nan) for m in metrics}
    for i, row in enumerate(every):  # a few hundred graphs
        wp = walk(build(int(row)), seeds)
        per = {"walk_mean_D": wp.walk_mean_D, "foot_skate_m_s": wp.foot_skate}
        for m in metrics:
            v = per[m] if m in per else wp.outcome(m)
            if v is not None:
                values[m][i] = v
        if progress is not None:
            progress(i + 1, every.size)
    return Evaluation(np.asarray(levels, float), every, values, fronts, seeds, time.perf_counter() - t0)


@dataclass
class PairResult:
    """One comparison of arm a against arm b on one metric: its levels (where both fronts exist), the verdict per
    level and their summary."""

    a: str
    b: str
    metric: str
    levels: np.ndarray
    verdicts: list
    summary: Summary

    def to_dict(self) -> dict:
        return {"a": self.a, "b": self.b, "metric": self.metric, "levels": self.levels.tolist(),
                "verdicts": [v.to_dict() for v in self.verdicts], "summary": self.summary.kind,
                "counts": self.summary.counts, "median_effect": self.summary.median_effect,
                "median_mde": self.summary.median_mde}


def realization_var(ev: Evaluation, metric: str, arms=("random", "random@1", "random@2")) -> float:
    """The variance of log(an arm's mean) that comes from which graph a filter of given strength happens to give:
    over the random control's realizations (`arms`), the variance of their log means at each level (pooled over the
    levels where all exist) less the mean squared walk standard error of each; 0 when the walks explain it all."""
    s = [ev.samples(a, metric) for a in arms if (a, metric) in ev.fronts]
    if len(s) < 2:
        return 0.0
    x = np.stack(s)  # [R, L, n]
    ok = np.all(np.isfinite(x).any(axis=2), axis=0)
    if not ok.any():
        return 0.0
    x = x[:, ok]
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.nanmean(x, axis=2)  # [R, L]
        keep = np.all(mean > 0, axis=0)
        if not keep.any():
            return 0.0
        logm = np.log(mean[:, keep])
        n = np.isfinite(x[:, keep]).sum(axis=2)
        se2 = np.nanvar(x[:, keep] / mean[:, keep, None], axis=2, ddof=1) / n
    between = float(np.mean(np.var(logm, axis=0, ddof=1)))
    return max(0.0, between - float(np.mean(se2)))


def compare(ev: Evaluation, a: str, b: str, metric: str, scale_a: float = 1.0, delta: float = DELTA,
            alpha: float = ALPHA, correction: str = "holm", extra_var: float | None = None) -> PairResult:
    """Arm a (its values × `scale_a`: the injected effect) against arm b on `metric`, paired by evaluation seed, at
    every level where both fronts exist; `extra_var` (default: twice `realization_var`, one graph per arm) is added
    to each level's SE² (0: walks only)."""
    if extra_var is None:
        extra_var = 2.0 * realization_var(ev, metric)
    sa, sb = ev.samples(a, metric) * scale_a, ev.samples(b, metric)
    ok = np.isfinite(sa).any(axis=1) & np.isfinite(sb).any(axis=1)
    vs = level_verdicts(sa[ok], sb[ok], delta, alpha, correction=correction, extra_var=extra_var) if ok.any() else []
    return PairResult(a, b, metric, ev.levels[ok], vs, summarize_levels(vs))


@dataclass
class Calibration:
    """The study's own tests on its own data, per metric as (levels that passed, levels):
    - `aa`: each arm's front graphs against themselves on the other half of the evaluation walks ("no difference"
      expected: nothing lower or higher);
    - `injected`: the same with the first half's values × 0.8 ("lower" expected);
    - `aa_random`: the random control with another seed (other graphs, own selection) against the random control,
      on the walks alone — where this fails, two equally strong filters really differ, by `realization_sd` (the sd of
      the log of an arm's value from which graph it gets), and `robust` verdicts add that variance;
    - `mde`: the median MDE of the real comparisons' levels (walks only; `mde_robust` with the realization variance).
    The halves have half the walks of a real comparison, so the power shown is a lower bound."""

    aa: dict = field(default_factory=dict)
    injected: dict = field(default_factory=dict)
    aa_random: dict = field(default_factory=dict)
    mde: dict = field(default_factory=dict)
    mde_robust: dict = field(default_factory=dict)
    realization_sd: dict = field(default_factory=dict)

    def rate(self, which: str, metric: str | None = None) -> float:
        d = getattr(self, which)
        items = [d[metric]] if metric is not None and metric in d else ([] if metric is not None else list(d.values()))
        hit, n = sum(h for h, _ in items), sum(k for _, k in items)
        return hit / n if n else math.nan


def _halves(ev: Evaluation, arm: str, metric: str) -> tuple[np.ndarray, np.ndarray]:
    s = ev.samples(arm, metric)
    h = s.shape[1] // 2
    return s[:, :h], s[:, h:2 * h]


def calibrate(ev: Evaluation, metrics, aa_pairs=AA_PAIRS, injected: float = INJECTED, arms=None) -> Calibration:
    cal = Calibration()
    arms = sorted({a for a, _ in ev.fronts if "@" not in a}) if arms is None else arms
    for m in metrics:
        same = lower = n = 0
        for arm in arms:
            if (arm, m) not in ev.fronts:
                continue
            x, y = _halves(ev, arm, m)
            ok = np.isfinite(x).any(axis=1) & np.isfinite(y).any(axis=1)
            if not ok.any():
                continue
            v0 = level_verdicts(x[ok], y[ok])
            v1 = level_verdicts(injected * x[ok], y[ok])
            same += sum(v.kind in (EQUIVALENT, INCONCLUSIVE) for v in v0)
            lower += sum(v.kind == LOWER for v in v1)
            n += len(v0)
        if n:
            cal.aa[m], cal.injected[m] = (same, n), (lower, n)
        same_r = n_r = 0
        for a, b in aa_pairs:
            if (a, m) in ev.fronts and (b, m) in ev.fronts:
                r = compare(ev, a, b, m, extra_var=0.0)
                same_r += sum(v.kind in (EQUIVALENT, INCONCLUSIVE) for v in r.verdicts)
                n_r += len(r.verdicts)
        if n_r:
            cal.aa_random[m] = (same_r, n_r)
        cal.realization_sd[m] = math.sqrt(realization_var(ev, m))
    return cal


@dataclass
class Study:
    """Everything the power analysis says about one sweep: the evaluation, every comparison on the walks
    (`comparisons`) and robust to the graph realization (`robust`), and the calibration."""

    evaluation: Evaluation
    comparisons: list
    robust: list
    calibration: Calibration

    def get(self, a: str, b: str, metric: str, robust: bool = False) -> PairResult | None:
        return next((c for c in (self.robust if robust else self.comparisons)
                     if c.a == a and c.b == b and c.metric == metric), None)


def study(ev: Evaluation, metrics=tuple(STUDY_METRICS), pairs=PAIRS) -> Study:
    arms = {a for a, _ in ev.fronts}
    todo = [(a, b, m) for a, b in pairs for m in metrics
            if a in arms and b in arms and (a, m) in ev.fronts and (b, m) in ev.fronts]
    comps = [compare(ev, a, b, m, extra_var=0.0) for a, b, m in todo]
    robust = [compare(ev, a, b, m) for a, b, m in todo]
    cal = calibrate(ev, [m for m in metrics if any(k[1] == m for k in ev.fronts)])
    for m in cal.realization_sd:
        cs = [c for c in comps if c.metric == m]
        rs = [c for c in robust if c.metric == m]
        cal.mde[m] = float(np.median([v.mde for c in cs for v in c.verdicts])) if cs and any(c.verdicts for c in cs) \
            else math.nan
        cal.mde_robust[m] = float(np.median([v.mde for c in rs for v in c.verdicts])) \
            if rs and any(c.verdicts for c in rs) else math.nan
    return Study(ev, comps, robust, cal)


def verdict_words(v: Verdict) -> str:
    return v.words()


__all__ = ["AA_PAIRS", "EVAL_WALKS", "EXTRA_CONTROL_SEEDS", "HIGHER", "INJECTED", "LOWER", "PAIRS", "STUDY_METRICS",
           "Calibration", "Evaluation", "PairResult", "Study", "calibrate", "compare", "evaluate_fronts", "front_rows",
           "study"]


# ----------------------------------------------------------------------------------------------------------------
# Held-out clips: thresholds chosen on half of the clips' graphs, scored on the other half

HELD_OUT_ARMS = ("pointcloud", "hybrid")


def half_database(db, group, half: int):
    """A database view holding only the candidates between clips of one half (clip index % 2 == half), both kinds;
    mgcore.synthesis.graph.build_graph reads only `window` and `candidates`."""
    from dataclasses import fields
    from types import SimpleNamespace

    clip = np.asarray(group.clip_index)
    cands = {}
    for kind, table in db.candidates.items():
        a, b = np.asarray(table.a), np.asarray(table.b)
        sel = (clip[a] % 2 == half) & (clip[b] % 2 == half)
        cands[kind] = type(table)(**{f.name: np.asarray(getattr(table, f.name))[sel] for f in fields(table)})
    return SimpleNamespace(window=db.window, candidates=cands)


@dataclass
class HeldOut:
    """Per arm, the thresholds each level's front picked on half 0 of the clips (`picked[arm] [L]` spec indices), and
    the comparisons of those thresholds' graphs on half 1, scored on the common evaluation walks (`comparisons`:
    metric → PairResult, walks only; `robust`: with the full data's realization variance)."""

    levels: np.ndarray
    picked: dict
    comparisons: dict
    robust: dict
    graphs: int


def held_out_clips(t: dict, specs, build_half, walk, metrics, n_walks: int = EVAL_WALKS, seed0: int = EVAL_SEED0,
                   select_seeds=range(10), levels=LEVELS, arms=HELD_OUT_ARMS, realization=None,
                   frames_fraction: tuple[float, float] = (0.5, 0.5)) -> HeldOut:
    """Choose each arm's front thresholds on the graphs of half 0 of the clips (selection walks, coverage of that
    half's frames) and score the same thresholds' graphs on half 1 (common evaluation walks): `build_half(spec,
    half) -> graph`, `walk(graph, seeds) -> WalkParts`; `realization`: metric → variance added in `robust`."""
    levels = np.asarray(levels, float)
    picked, n_graphs = {}, 0
    seeds = list(range(seed0, seed0 + int(n_walks)))
    values = {}
    for arm in arms:
        rows = np.flatnonzero((t["mode"] == arm) & np.isin(t["grid"], ("report", "fine")))
        cov = np.full(rows.size, np.nan)
        val = {m: np.full(rows.size, np.nan) for m in metrics}
        for i, r in enumerate(rows):  # the arm's graphs on half 0: one build and a few walks each
            g = build_half(specs[r], 0)
            n_graphs += 1
            if g.is_empty:
                continue
            cov[i] = g.stats()["coverage"] / frames_fraction[0]
            wp = walk(g, list(select_seeds))
            per = {"walk_mean_D": _pooled(wp.d_sum, wp.n_trans), "foot_skate_m_s":
                   _pooled(wp.skate_sum, wp.frames) if wp.skate_sum is not None else np.nan}
            for m in metrics:
                val[m][i] = per[m] if m in per else _pooled(wp.outcome_sums[m], wp.n_trans) \
                    if wp.outcome_sums and m in wp.outcome_sums else np.nan
        for m in metrics:
            sub = {"coverage": cov, m: val[m]}
            fr = front_rows(sub, np.arange(rows.size), m, levels)
            picked[(arm, m)] = np.where(fr >= 0, rows[np.maximum(fr, 0)], -1)
    cache: dict = {}
    for (arm, m), rows_picked in picked.items():
        out = np.full((levels.size, len(seeds)), np.nan)
        for li, r in enumerate(rows_picked):
            if r < 0:
                continue
            if r not in cache:
                g = build_half(specs[r], 1)
                n_graphs += 1
                cache[r] = None if g.is_empty else walk(g, seeds)
            wp = cache[r]
            if wp is None:
                continue
            per = {"walk_mean_D": wp.walk_mean_D, "foot_skate_m_s": wp.foot_skate}
            v = per[m] if m in per else wp.outcome(m)
            if v is not None:
                out[li] = v
        values[(arm, m)] = out
    comps, robust = {}, {}
    a, b = arms[1], arms[0]
    for m in metrics:
        sa, sb = values[(a, m)], values[(b, m)]
        ok = np.isfinite(sa).any(axis=1) & np.isfinite(sb).any(axis=1)
        for store, extra in ((comps, 0.0), (robust, 2.0 * (realization or {}).get(m, 0.0))):
            vs = level_verdicts(sa[ok], sb[ok], extra_var=extra) if ok.any() else []
            store[m] = PairResult(a, b, m, levels[ok], vs, summarize_levels(vs))
    return HeldOut(levels, {k: v.tolist() for k, v in picked.items()}, comps, robust, n_graphs)


def _pooled(num: np.ndarray, den: np.ndarray) -> float:
    d = float(np.sum(den))
    return float(np.sum(num)) / d if d > 0 else math.nan
