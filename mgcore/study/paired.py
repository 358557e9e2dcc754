"""Paired verdicts for seed-replicated comparisons (METHOD.md §12): lower / higher / equivalent / inconclusive (MDE).

Two arms run on the same seeds (common random numbers: the same paths, sticks, goals and start frames), so the
per-seed differences d_i = arm_i − base_i carry the comparison. With n seeds, mean d̄ and standard error s/√n:
- a two-sided paired t-test gives p; across the metrics of one comparison the p-values are Holm-adjusted;
- "lower" / "higher" when the adjusted p < α (0.05);
- else "equivalent within ±δ" when the 90 % interval of d̄ (two one-sided tests at α) lies inside ±δ·|mean base|
  (δ = 10 %);
- else "inconclusive (MDE x %)", x the minimum detectable effect at 80 % power, (t_{1−α/2} + t_{0.8})·s/√n, as a
  percentage of |mean base|.
A calibration (`calibrate`) runs the same verdicts on an A/A split (one arm's seeds against its other seeds: should say
"lower"/"higher" at most at about the nominal rate) and on an injected effect (one half scaled by 0.8 against the
other: "lower" wherever the design has the power to see 20 % without pairing).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

from mgcore.study.levels import holm  # one Holm step-down for the whole study

ALPHA = 0.05
POWER = 0.8
DELTA = 0.10


@dataclass(frozen=True)
class Paired:
    """One paired comparison: n seeds, base mean, mean difference (arm − base) with its 95 % interval, p (raw), the
    90 % interval (for equivalence), the minimum detectable effect (same units), and the percentages of |base mean|."""

    n: int
    base_mean: float
    arm_mean: float
    diff: float
    ci_lo: float
    ci_hi: float
    ci90_lo: float
    ci90_hi: float
    p: float
    mde: float

    def pct(self, v: float) -> float:
        return 100.0 * v / abs(self.base_mean) if self.base_mean else math.nan


def paired(arm, base, alpha: float = ALPHA, power: float = POWER) -> Paired:
    """The paired t statistics of `arm` against `base` (`[n]` each, matched by seed)."""
    a, b = np.asarray(arm, np.float64), np.asarray(base, np.float64)
    if a.shape != b.shape or a.ndim != 1 or a.shape[0] < 2:
        raise ValueError(f"paired comparison needs two [n] arrays with n >= 2, got {a.shape} and {b.shape}")
    d = a - b
    n = d.shape[0]
    md = float(d.mean())
    se = float(d.std(ddof=1)) / math.sqrt(n)
    t2 = float(stats.t.ppf(1.0 - alpha / 2.0, n - 1))
    t1 = float(stats.t.ppf(1.0 - alpha, n - 1))
    tp = float(stats.t.ppf(power, n - 1))
    if se > 0:
        p = float(2.0 * stats.t.sf(abs(md) / se, n - 1))
    else:
        p = 0.0 if md != 0 else 1.0
    return Paired(n=n, base_mean=float(b.mean()), arm_mean=float(a.mean()), diff=md, ci_lo=md - t2 * se,
                  ci_hi=md + t2 * se, ci90_lo=md - t1 * se, ci90_hi=md + t1 * se, p=p, mde=(t2 + tp) * se)


def verdict(c: Paired, p_adjusted: float, alpha: float = ALPHA, delta: float = DELTA) -> str:
    """The words for one comparison (module docstring)."""
    if p_adjusted < alpha:
        return "lower" if c.diff < 0 else "higher"
    bound = delta * abs(c.base_mean)
    if c.ci90_lo >= -bound and c.ci90_hi <= bound:
        return f"equivalent within ±{100 * delta:.0f} %"
    mde = c.pct(c.mde)
    return f"inconclusive (MDE {mde:.0f} %)" if np.isfinite(mde) else "inconclusive"


def verdicts(arms: dict, bases: dict, alpha: float = ALPHA, delta: float = DELTA) -> dict:
    """Per metric name, (Paired, Holm-adjusted p, verdict) for `arms[name]` against `bases[name]`; the Holm family is
    the metrics given."""
    names = list(arms)
    cs = [paired(arms[k], bases[k], alpha) for k in names]
    adj = holm([c.p for c in cs])
    return {k: (c, float(a), verdict(c, float(a), alpha, delta)) for k, c, a in zip(names, cs, adj, strict=True)}


def calibrate(values: dict, alpha: float = ALPHA, delta: float = DELTA) -> dict:
    """The instrument's checks on one arm's per-seed values `{metric: [n]}`: A/A (the first half of the seeds against
    the second half, paired by position: the same arm on other paths, sticks and goals) and an injected −20 % effect
    (the first half × 0.8 against the second half: a real effect amid the seed-to-seed spread, with no pairing to
    help). Returns {"aa": verdicts, "injected": verdicts}."""
    vals = {k: np.asarray(v, np.float64) for k, v in values.items()}
    n = min(v.shape[0] for v in vals.values()) // 2
    first = {k: v[:n] for k, v in vals.items()}
    second = {k: v[n:2 * n] for k, v in vals.items()}
    aa = verdicts(first, second, alpha, delta)
    inj = verdicts({k: 0.8 * v for k, v in first.items()}, second, alpha, delta)
    return {"aa": aa, "injected": inj}
