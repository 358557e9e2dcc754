"""Paired verdicts per coverage level (METHOD.md §12): lower / higher / equivalent within ±δ / inconclusive with the
minimum detectable effect, for one comparison or for many (coverage levels) with a multiplicity correction
(mgcore.study.power; mgcore.study.paired is the per-seed variant motion matching uses).

The effect is the relative change of a's mean against b's, e = ā/b̄ − 1 (−0.2: a is 20 % lower), over n paired units
(walks with the same seed and start on both arms: common random numbers). It is tested on the log scale,
l = log ā − log b̄, whose delta-method standard error SE(l) = sd(a_i/ā − b_i/b̄) / √n uses the pairing (a positive
correlation between a_i and b_i shrinks it), stays valid without one, and makes the verdict of a against b the
mirror of b against a. Tests use Student's t with n − 1 degrees of freedom:
- **lower / higher**: the two-sided p of l = 0 is significant (after Holm or Benjamini–Hochberg across levels);
- **equivalent within ±δ**: two one-sided tests (TOST) reject |l| ≥ log(1 + δ) at α, i.e. the (1 − 2α) interval of
  the ratio lies inside [1/(1 + δ), 1 + δ];
- otherwise **inconclusive**, with the minimum detectable effect MDE = 1 − exp(−(t_{1−α/2} + t_{power}) · SE): the
  smallest true reduction the design would have called significant with probability `power` (80 %).
Never "not better" from a wide interval.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

LOWER, HIGHER, EQUIVALENT, INCONCLUSIVE = "lower", "higher", "equivalent", "inconclusive"
KINDS = (LOWER, HIGHER, EQUIVALENT, INCONCLUSIVE)
DELTA = 0.10  # ±10 %: the equivalence margin (half the report's claimed −19 %)
ALPHA = 0.05
POWER = 0.80


@dataclass(frozen=True)
class Verdict:
    """One paired comparison: `kind` (KINDS), `effect` = ā/b̄ − 1, its (1 − α) interval `ci`, `mde` (fraction, at
    `POWER`), two-sided `p` (as tested: adjusted when the verdict came from `level_verdicts`), TOST `p_equiv`, units
    `n`, margin `delta`."""

    kind: str
    effect: float
    ci: tuple[float, float]
    mde: float
    p: float
    p_equiv: float
    n: int
    delta: float = DELTA

    def words(self) -> str:
        """'lower (−21 % [−30, −12])', 'equivalent within ±10 % (+2 % [−4, +8])', 'inconclusive, MDE 35 % (…)'."""
        if not math.isfinite(self.effect):
            return "not measurable"
        est = f"{100 * self.effect:+.0f} % [{100 * self.ci[0]:+.0f}, {100 * self.ci[1]:+.0f}]"
        if self.kind == EQUIVALENT:
            return f"equivalent within ±{100 * self.delta:.0f} % ({est})"
        if self.kind == INCONCLUSIVE:
            return f"inconclusive, MDE {100 * self.mde:.0f} % ({est})"
        return f"{self.kind} ({est})"

    def to_dict(self) -> dict:
        return {"kind": self.kind, "effect": self.effect, "ci": list(self.ci), "mde": self.mde, "p": self.p,
                "p_equiv": self.p_equiv, "n": self.n, "delta": self.delta}


def _t():
    from scipy.stats import t

    return t


def paired_stats(a, b) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(log ratio l = log ā − log b̄, its delta-method SE, n) per row of paired samples `a, b [L, n]` (or `[n]`).
    Pairs with a non-finite side are dropped per row; NaN where fewer than 2 pairs or a mean ≤ 0."""
    a = np.atleast_2d(np.asarray(a, np.float64))
    b = np.atleast_2d(np.asarray(b, np.float64))
    if a.shape != b.shape:
        raise ValueError(f"paired samples must have the same shape, got {a.shape} and {b.shape}")
    ok = np.isfinite(a) & np.isfinite(b)
    n = ok.sum(axis=1)
    a0, b0 = np.where(ok, a, 0.0), np.where(ok, b, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        ma, mb = a0.sum(axis=1) / n, b0.sum(axis=1) / n
        d = np.where(ok, a0 / ma[:, None] - b0 / mb[:, None], 0.0)  # Σ d = 0 by construction
        se = np.sqrt((d * d).sum(axis=1) / (n - 1) / n)
        lr = np.log(ma) - np.log(mb)
    bad = (n < 2) | ~(ma > 0) | ~(mb > 0)
    return np.where(bad, np.nan, lr), np.where(bad, np.nan, se), n


def holm(p, alpha: float = ALPHA) -> np.ndarray:
    """Holm's step-down adjusted p-values `[L]` (reject where adjusted p < alpha); NaN stays NaN."""
    p = np.asarray(p, np.float64)
    out = np.full(p.shape, np.nan)
    idx = np.flatnonzero(np.isfinite(p))
    m = idx.size
    if m:
        order = idx[np.argsort(p[idx], kind="stable")]
        adj = np.maximum.accumulate(np.minimum(1.0, (m - np.arange(m)) * p[order]))
        out[order] = adj
    return out


def benjamini_hochberg(p) -> np.ndarray:
    """Benjamini–Hochberg adjusted p-values (q-values) `[L]`; NaN stays NaN."""
    p = np.asarray(p, np.float64)
    out = np.full(p.shape, np.nan)
    idx = np.flatnonzero(np.isfinite(p))
    m = idx.size
    if m:
        order = idx[np.argsort(p[idx], kind="stable")]
        q = p[order] * m / np.arange(1, m + 1)
        out[order] = np.minimum(1.0, np.minimum.accumulate(q[::-1])[::-1])
    return out


CORRECTIONS = {"holm": holm, "bh": lambda p, alpha=ALPHA: benjamini_hochberg(p), "none": lambda p, alpha=ALPHA: p}


def level_verdicts(a, b, delta: float = DELTA, alpha: float = ALPHA, power: float = POWER,
                   correction: str = "holm", extra_var=None) -> list[Verdict]:
    """One Verdict per row (coverage level) of paired samples `a, b [L, n]`; "lower"/"higher" only where the
    adjusted p (`correction`: "holm", "bh" or "none" across the L rows) is below alpha; equivalence by TOST at alpha
    per row (each level's own claim, so no correction is needed for it). `extra_var` (a number or `[L]`): variance
    of the log ratio that the paired units do not see (e.g. which of many equally good graphs an arm happened to
    get), added to SE²."""
    if correction not in CORRECTIONS:
        raise ValueError(f"correction must be one of {sorted(CORRECTIONS)}, got {correction!r}")
    lr, se, n = paired_stats(a, b)
    if extra_var is not None:
        se = np.sqrt(se * se + np.maximum(np.broadcast_to(np.asarray(extra_var, np.float64), se.shape), 0.0))
    t = _t()
    df = np.maximum(n - 1, 1)
    m = math.log1p(delta)
    with np.errstate(invalid="ignore", divide="ignore"):
        p = np.where(se > 0, 2.0 * t.sf(np.abs(lr / se), df), np.where(lr == 0, 1.0, 0.0))
        p = np.where(np.isfinite(lr), p, np.nan)
        p_lo = t.sf((lr + m) / se, df)  # H0: l ≤ −log(1 + δ)
        p_hi = t.cdf((lr - m) / se, df)  # H0: l ≥ +log(1 + δ)
        p_eq = np.where(se > 0, np.maximum(p_lo, p_hi), np.where(np.abs(lr) < m, 0.0, 1.0))
        crit = t.ppf(1.0 - alpha / 2.0, df)
        mde = -np.expm1(-(crit + t.ppf(power, df)) * se)
    adj = CORRECTIONS[correction](p, alpha)
    out = []
    for i in range(lr.shape[0]):  # a few dozen levels
        if not math.isfinite(lr[i]):
            out.append(Verdict(INCONCLUSIVE, math.nan, (math.nan, math.nan), math.nan, math.nan, math.nan, int(n[i]),
                               delta))
            continue
        if adj[i] < alpha:
            kind = LOWER if lr[i] < 0 else HIGHER
        elif p_eq[i] < alpha:
            kind = EQUIVALENT
        else:
            kind = INCONCLUSIVE
        half = crit[i] * se[i] if se[i] > 0 else 0.0
        out.append(Verdict(kind, float(math.expm1(lr[i])), (float(math.expm1(lr[i] - half)),
                                                            float(math.expm1(lr[i] + half))),
                           float(mde[i]), float(adj[i]), float(p_eq[i]), int(n[i]), delta))
    return out


def paired_verdict(a, b, delta: float = DELTA, alpha: float = ALPHA, power: float = POWER) -> Verdict:
    """The Verdict of a against b over paired units `a, b [n]` (e.g. per-walk numbers of two arms with the same
    seeds): see the module docstring. `delta` is the equivalence margin as a fraction (0.10: ±10 %)."""
    return level_verdicts(np.asarray(a, np.float64)[None], np.asarray(b, np.float64)[None], delta, alpha, power,
                          "none")[0]


@dataclass(frozen=True)
class Summary:
    """Verdicts over the levels of one comparison: counts per kind, the overall verdict and the median MDE."""

    kind: str
    counts: dict
    n: int
    median_effect: float
    median_mde: float

    def words(self) -> str:
        c = self.counts
        tail = (f"lower at {c[LOWER]}, higher at {c[HIGHER]}, equivalent at {c[EQUIVALENT]}, inconclusive at "
                f"{c[INCONCLUSIVE]} of {self.n} levels; median change {100 * self.median_effect:+.0f} %, median MDE "
                f"{100 * self.median_mde:.0f} %")
        if self.kind == INCONCLUSIVE:
            return f"inconclusive (MDE {100 * self.median_mde:.0f} %; {tail})"
        return f"{self.kind} ({tail})"


def summarize_levels(verdicts: list[Verdict]) -> Summary:
    """The overall verdict of a comparison over its levels: "lower" ("higher") where a majority of the levels is
    significantly lower (higher) and none the other way; "mixed" where both occur; "equivalent" where a majority
    is equivalent and none differs; else "inconclusive" (with the median MDE); "not measurable" without levels."""
    vs = [v for v in verdicts if math.isfinite(v.effect)]
    counts = {k: sum(v.kind == k for v in vs) for k in KINDS}
    n = len(vs)
    eff = float(np.median([v.effect for v in vs])) if vs else math.nan
    mde = float(np.median([v.mde for v in vs])) if vs else math.nan
    if n == 0:
        kind = "not measurable"
    elif counts[LOWER] and counts[HIGHER]:
        kind = "mixed"
    elif counts[LOWER] * 2 > n:
        kind = LOWER
    elif counts[HIGHER] * 2 > n:
        kind = HIGHER
    elif counts[EQUIVALENT] * 2 > n and not (counts[LOWER] or counts[HIGHER]):
        kind = EQUIVALENT
    else:
        kind = INCONCLUSIVE
    return Summary(kind, counts, n, eff, mde)
