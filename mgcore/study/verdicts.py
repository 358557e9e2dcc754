"""The report's claims and the rules that judge them on a sweep table.

Rules
-----
- **Trends** ("grows", "falls"): Spearman's ρ between threshold and metric over the graphs of the report's curve, with
  scipy's two-sided p and, for walk distances, a bootstrap over the walks (seeds and clips resampled, ρ recomputed in
  each resample): the p used is the larger of the two, so walk-to-walk variance counts. *holds*: significant
  (p < `ALPHA`) in the claimed direction and strong (|ρ| ≥ `STRONG_RHO`); *partly holds*: significant in the claimed
  direction but weaker; *does not hold*: significant the other way; *inconclusive*: no significant trend (a 3.7×
  growth with p = 0.054 is not evidence against the claim).
- **Percentages** ("cuts by up to 19 %"): the report's own statistic — best against best (lowest average distance of
  each mode), maximum against maximum (density) — over every graph whose walks took a transition (distances) or
  every graph of at least 3 nodes (densities: 2 nodes fix the density by the formula). Distances carry a 95 %
  bootstrap interval over walk seeds and source clips; each best graph is *selected on half of the walk seeds and
  scored on the other half* (in the estimate and in every resample), so a mode with more graphs gains nothing from
  its luckiest walks. *holds*: the reduction is positive (its interval above 0) and within `TOLERANCE_PP` points of
  the report's; *partly holds*: positive but farther off; *does not hold*: significantly not a reduction (the
  interval below 0, or no interval and no reduction); *inconclusive*: the interval contains 0. A hybrid graph that
  is the point-cloud graph of the same pc (loose momentum caps keep every candidate) is left out of "best hybrid
  against best point cloud", which would otherwise be *true by construction*.
- **Degenerate slices**: a claim about the report's slice (lin 10, ang 1.5 by default) on a slice whose graphs are
  all empty, fewer than 3, or all the same graph is *not measurable*, with the reason; numbers from other slices are
  given beside it, never in its place.
- **The fair comparison** (METHOD.md §10) is judged apart, in `fair_comparisons`: fronts at equal coverage.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mgcore.study.stats import (
    MIN_NODES,
    Boot,
    axis_values,
    best_row,
    compare_fronts,
    g3,
    live,
    matched_momentum,
    matched_pc,
    matched_ratios,
    median_slice_rho,
    percentile_ci,
    reduction_pct,
    report_slice,
    select,
    spearman,
    spearman_test,
    usable,
)

ALPHA = 0.05
STRONG_RHO = 0.8
TOLERANCE_PP = 10.0  # percentage points within which a reported percentage counts as reproduced

# The report's numbers (section 3.2), used only as the reference each measurement is compared with.
REPORT = {
    "pc_distance_range": (0.00223927, 0.0184824),  # average distance at pc = 0.003 and 0.030
    "hybrid_vs_momentum_distance_pct": 97.0,
    "hybrid_vs_pc_distance_pct": 19.0,
    "hybrid_vs_pc_density_pct": 18.85,
    "hybrid_vs_momentum_density_pct": 70.0,
}
# Figure 2: the durations (max_timekey, s) of the report's 10 walking clips.
REPORT_CLIP_SECONDS = (9.13300037384033, 13.5670003890991, 9.36699962615967, 9.13300037384033, 11.4670000076294,
                       15.6000003814697, 9.86699962615967, 7.69999980926514, 7.5, 9.56700038909912)
# Figure 8: pc, lin, ang, nodes, edge density, average aligned distance.
REPORT_FIGURE8 = [
    (0.003, 10, 1.5, 45, 0.13939394, 0.00181059), (0.003, 10, 3, 48, 0.14406028, 0.00181059),
    (0.003, 10, 4.5, 48, 0.14406028, 0.00181059), (0.003, 10, 6, 48, 0.14406028, 0.00181059),
    (0.003, 10, 7.5, 48, 0.14406028, 0.00181059), (0.003, 10, 9, 48, 0.14406028, 0.00181059),
    (0.003, 10, 10.5, 48, 0.14406028, 0.00181059), (0.003, 10, 12, 48, 0.14406028, 0.00181059),
    (0.003, 10, 13.5, 48, 0.14406028, 0.00181059), (0.003, 10, 15, 48, 0.14406028, 0.00181059),
    (0.003, 20, 1.5, 53, 0.10812772, 0.00184014), (0.003, 20, 3, 69, 0.10507246, 0.00184014),
    (0.003, 20, 4.5, 70, 0.10310559, 0.00186305), (0.003, 20, 6, 70, 0.10310559, 0.00186305),
    (0.003, 20, 7.5, 70, 0.10310559, 0.00186305), (0.003, 20, 9, 70, 0.10310559, 0.00186305),
    (0.003, 20, 10.5, 70, 0.10310559, 0.00186305), (0.003, 20, 12, 70, 0.10310559, 0.00186305),
    (0.003, 20, 13.5, 70, 0.10310559, 0.00186305), (0.003, 20, 15, 72, 0.10172144, 0.00188659),
]

HOLDS, PARTLY, FAILS, UNMEASURABLE = "holds", "partly holds", "does not hold", "not measurable"
INCONCLUSIVE = "inconclusive"  # the data cannot tell: never read as "does not hold"
BY_CONSTRUCTION = "true by construction"
VERDICTS = (HOLDS, PARTLY, FAILS, INCONCLUSIVE, BY_CONSTRUCTION, UNMEASURABLE)


@dataclass
class Claim:
    """One claim of the report and what the sweep measured: `verdict` is one of VERDICTS, judged on the report's
    own statistic; `measured` a Markdown sentence with the numbers; `numbers` the same, machine-readable; `fair`,
    where the claim compares metrics, the verdict of the fair comparison (fronts at equal coverage) in words."""

    key: str
    statement: str
    verdict: str
    measured: str
    numbers: dict = field(default_factory=dict)
    fair: str | None = None


# ----------------------------------------------------------------------------------------------------------------
# Rules


def trend_verdict(rho: float, expected: int, p: float = 0.0) -> str:
    """expected +1 (grows) or −1 (falls); p the two-sided p-value of ρ (0: treat as significant)."""
    if not (math.isfinite(rho) and math.isfinite(p)):
        return UNMEASURABLE
    if p >= ALPHA:
        return INCONCLUSIVE
    if rho * expected >= STRONG_RHO:
        return HOLDS
    if rho * expected > 0:
        return PARTLY
    return FAILS


def walk_trend_p(x: np.ndarray, reps: np.ndarray | None) -> tuple[float, float, float]:
    """(lo, hi, p) of Spearman's ρ between x `[G]` and a metric's bootstrap replicates `reps [G, B]` (walks and clips
    resampled): the 95 % interval of ρ over the resamples and the two-sided bootstrap p (twice the smaller share of
    resamples on one side of 0). NaN without replicates."""
    if reps is None or reps.size == 0:
        return math.nan, math.nan, math.nan
    x = np.asarray(x, float)
    y = np.asarray(reps, float)
    ok = np.isfinite(x) & np.all(np.isfinite(y), axis=1)
    if ok.sum() < 3:
        return math.nan, math.nan, math.nan
    from scipy.stats import rankdata

    rx = rankdata(x[ok])
    ry = rankdata(y[ok], axis=0)  # [G, B]
    rx = (rx - rx.mean()) / max(np.linalg.norm(rx - rx.mean()), 1e-12)
    ry = ry - ry.mean(axis=0)
    rho = (rx[:, None] * ry).sum(axis=0) / np.maximum(np.linalg.norm(ry, axis=0), 1e-12)
    lo, hi = np.quantile(rho, [0.025, 0.975])
    p = min(1.0, 2.0 * min(float(np.mean(rho <= 0)), float(np.mean(rho >= 0))))
    return float(lo), float(hi), p


def trend_words(rho: float, p: float, n: int, expected: int) -> str:
    """'ρ = +0.89, p = 0.001, n = 10' with what it means."""
    if not (math.isfinite(rho) and math.isfinite(p)):
        return f"ρ undefined (n = {n}: fewer than 3 graphs or a constant curve)"
    what = ("no significant trend: inconclusive" if p >= ALPHA else
            "significant, in the claimed direction" if rho * expected > 0 else "significant, the opposite way")
    return f"ρ = {rho_s(rho)}, {p_eq(p)}, n = {n}: {what}"


def percent_verdict(measured_pct: float, reported_pct: float, lo_pct: float = math.nan,
                    hi_pct: float = math.nan) -> str:
    """A reduction in percent against the report's; `lo_pct`, `hi_pct` its interval (NaN: none)."""
    if not math.isfinite(measured_pct):
        return UNMEASURABLE
    has_ci = math.isfinite(lo_pct) and math.isfinite(hi_pct)
    if has_ci and hi_pct < 0:
        return FAILS
    if has_ci and lo_pct <= 0:
        return INCONCLUSIVE
    if measured_pct <= 0:
        return FAILS
    if abs(measured_pct - reported_pct) <= TOLERANCE_PP:
        return HOLDS
    return PARTLY


def pct(v) -> str:
    return "—" if v is None or not math.isfinite(v) else f"{v:.1f} %"


def p_eq(p) -> str:
    """'p = 0.12' or 'p < 0.001'."""
    text = p_s(p)
    return f"p {text}" if text.startswith("<") else f"p = {text}"


def p_s(p) -> str:
    if p is None or not math.isfinite(p):
        return "—"
    return f"{p:.2g}" if p >= 0.001 else "< 0.001"


def ci_s(lo, hi, unit: str = "") -> str:
    """' [lo, hi]' (95 % interval) or '' without one."""
    if lo is None or hi is None or not (math.isfinite(lo) and math.isfinite(hi)):
        return ""
    return f" [{g3(lo)}, {g3(hi)}{unit}]"


def pct_ci(lo, hi) -> str:
    if lo is None or hi is None or not (math.isfinite(lo) and math.isfinite(hi)):
        return ""
    return f" [95 % CI {lo:.1f}, {hi:.1f} %]"


def lower(red) -> str:
    if red is None or not math.isfinite(red):
        return "— lower"
    return f"{red:.1f} % lower" if red >= 0 else f"{-red:.1f} % higher"


def below(red) -> str:
    """A reduction in percent as "12.3 % below" / "4.5 % above"."""
    if red is None or not math.isfinite(red):
        return "— below"
    return f"{red:.1f} % below" if red >= 0 else f"{-red:.1f} % above"


def rho_s(v) -> str:
    return "—" if v is None or not math.isfinite(v) else f"{v:+.2f}"


def _where(t: dict, r: int) -> str:
    """'pc 0.003, lin 10, ang 1.5 (45 nodes, coverage 54 %)' for row r."""
    if r < 0:
        return "no graph"
    parts = [f"{k} {t[k][r]:g}" for k in ("pc", "lin", "ang") if math.isfinite(t[k][r])]
    return f"{', '.join(parts)} ({int(t['nodes'][r])} nodes, coverage {100 * t['coverage'][r]:.0f} %)"


def _span(v: np.ndarray) -> str:
    return "—" if v.size == 0 else f"{int(v.min())}…{int(v.max())}"


def _boot_best(boot: Boot | None, rows: np.ndarray) -> np.ndarray | None:
    """[B] the lowest walk distance among `rows` in each resample (the best case re-selected), or None."""
    if boot is None or rows.size == 0:
        return None
    with np.errstate(all="ignore"):
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            return np.nanmin(boot.walk_mean_D[rows], axis=0)


def slice_state(t: dict, rows: np.ndarray) -> str | None:
    """Why a slice of graphs says nothing (None: it does): no graph, fewer than 3 non-degenerate graphs, or every
    graph the same (same nodes, edges and transitions)."""
    if rows.size == 0:
        return "the slice has no graph"
    lv = rows[live(t)[rows]]
    if lv.size < 3:
        return (f"degenerate slice: {lv.size} of its {rows.size} graphs have {MIN_NODES}+ nodes "
                f"(nodes {_span(t['nodes'][rows])})")
    sig = {(int(t["nodes"][r]), int(t["edges"][r]), int(t["transitions"][r])) for r in lv}
    if len(sig) == 1:
        return f"degenerate slice: all its {lv.size} graphs are the same graph ({lv.size} × {sig.pop()[0]} nodes)"
    return None


# ----------------------------------------------------------------------------------------------------------------
# Claims


def evaluate_claims(t: dict, boot: Boot | None = None) -> list[Claim]:
    """The report's claims, each with its verdict on table `t` (claims whose modes were not swept are left out);
    `boot` (mgcore.study.stats.bootstrap) adds the intervals and the fair comparisons' verdicts."""
    claims: list[Claim] = []
    have = {m: select(t, m).size > 0 for m in ("pointcloud", "momentum", "hybrid")}
    ok = usable(t)
    if have["pointcloud"]:
        claims += [_claim_pc_distance(t, boot), _claim_pc_density(t)]
    if have["momentum"]:
        claims += [_claim_momentum_trend(t, boot), _claim_momentum_density(t)]
    if have["momentum"] and have["pointcloud"]:
        claims.append(_claim_momentum_worse(t, ok, boot))
    if have["hybrid"] and have["momentum"]:
        claims.append(_claim_hybrid_vs_momentum(t, ok, boot))
    if have["hybrid"] and have["pointcloud"]:
        claims += [_claim_hybrid_vs_pc(t, ok, boot), _claim_hybrid_curve_below(t, boot)]
    if have["hybrid"]:
        claims.append(_claim_hybrid_density_falls(t))
    if have["hybrid"] and have["pointcloud"]:
        claims.append(_claim_hybrid_density_below(t))
    if have["hybrid"] and have["momentum"]:
        claims.append(_claim_hybrid_density_vs_momentum(t))
    return claims


def _walk_p(x, rows, boot, p: float) -> tuple[float, float, float, float]:
    """(p used, bootstrap lo, hi, p) for a walk-distance trend: the larger of the rank test's p and the bootstrap's."""
    lo, hi, pb = walk_trend_p(x, boot.walk_mean_D[rows] if boot is not None else None)
    return (max(p, pb) if math.isfinite(pb) else p), lo, hi, pb


def _claim_pc_distance(t: dict, boot: Boot | None = None) -> Claim:
    rows = select(t, "pointcloud")
    pc, walk, allm = t["pc"][rows], t["walk_mean_D"][rows], t["mean_D"][rows]
    rho, p_rank, n = spearman_test(pc, walk)
    p, blo, bhi, pb = _walk_p(pc, rows, boot, p_rank)
    rho_all, p_all, _ = spearman_test(pc, allm)
    lo, hi = report_range = REPORT["pc_distance_range"]
    fin = np.isfinite(walk)
    first, last = (float(walk[fin][0]), float(walk[fin][-1])) if fin.any() else (math.nan, math.nan)
    verdict = trend_verdict(rho, +1, p)
    drops = int(np.count_nonzero(np.diff(walk[fin]) < 0))
    return Claim(
        "pc_distance_grows", "Point cloud alone: the average distance grows with the threshold "
        f"(report: {g3(lo)} → {g3(hi)} m over pc {g3(pc[0]) if pc.size else '—'}…{g3(pc[-1]) if pc.size else '—'}).",
        verdict,
        f"walk average {g3(first)} → {g3(last)} m² ({trend_words(rho, p, n, +1)}; bootstrap over the walks: ρ "
        f"95 % interval [{rho_s(blo)}, {rho_s(bhi)}], p {p_s(pb)}; {drops} of "
        f"{max(int(fin.sum()) - 1, 0)} steps go down); mean D over all transitions ρ = {rho_s(rho_all)} "
        f"({p_eq(p_all)}), {g3(allm[0] if allm.size else math.nan)} → {g3(allm[-1] if allm.size else math.nan)} m².",
        {"rho_walk": rho, "p_walk": p, "p_rank": p_rank, "rho_boot_lo": blo, "rho_boot_hi": bhi,
         "rho_all": rho_all, "first": first, "last": last, "report": list(report_range)})


def _claim_pc_density(t: dict) -> Claim:
    rows = select(t, "pointcloud")
    rows = rows[live(t)[rows]]
    pc = t["pc"][rows]
    rho, p, n = spearman_test(pc, t["density_report"][rows])
    rho_epn = spearman(pc, t["edges_per_node"][rows])
    rho_cov = spearman(pc, t["coverage"][rows])
    d = t["density_report"][rows]
    return Claim(
        "pc_density_grows", "Point cloud alone: the edge density grows with the threshold (Figure 5).",
        trend_verdict(rho, +1, p),
        f"density_report {g3(d[0] if d.size else math.nan)} → {g3(d[-1] if d.size else math.nan)} "
        f"({trend_words(rho, p, n, +1)}); edges per node ρ = {rho_s(rho_epn)}, coverage ρ = {rho_s(rho_cov)}, nodes "
        f"{int(t['nodes'][rows][0]) if rows.size else 0} → {int(t['nodes'][rows][-1]) if rows.size else 0}.",
        {"rho_density": rho, "p_density": p, "rho_edges_per_node": rho_epn, "rho_coverage": rho_cov})


def _momentum_slice(t: dict) -> tuple[float, np.ndarray]:
    ang0 = axis_values(t, "momentum", "ang")
    a = float(ang0[0]) if ang0.size else math.nan
    return a, select(t, "momentum", ang=a)


def _claim_momentum_trend(t: dict, boot: Boot | None = None) -> Claim:
    a, rows = _momentum_slice(t)
    rho, p_rank, n = spearman_test(t["lin"][rows], t["walk_mean_D"][rows])
    p, blo, bhi, pb = _walk_p(t["lin"][rows], rows, boot, p_rank)
    w = t["walk_mean_D"][rows]
    fin = w[np.isfinite(w)]
    state = slice_state(t, rows)
    verdict = UNMEASURABLE if state else trend_verdict(rho, -1, p)
    return Claim(
        "momentum_distance_falls", f"Momentum alone (ang fixed at {g3(a)}): the average distance decreases as the "
        "linear threshold grows (Figure 6).",
        verdict,
        (f"{state}. " if state else "") +
        f"walk average {g3(fin[0] if fin.size else math.nan)} → {g3(fin[-1] if fin.size else math.nan)} m² over lin "
        f"{g3(t['lin'][rows][0] if rows.size else math.nan)}…{g3(t['lin'][rows][-1] if rows.size else math.nan)} "
        f"({trend_words(rho, p, n, -1)}; bootstrap over the walks: ρ 95 % interval [{rho_s(blo)}, {rho_s(bhi)}]).",
        {"rho": rho, "p": p, "p_rank": p_rank, "ang": a})


def _claim_momentum_density(t: dict) -> Claim:
    a, rows = _momentum_slice(t)
    state = slice_state(t, rows)
    rows = rows[live(t)[rows]]
    rho, p, n = spearman_test(t["lin"][rows], t["density_report"][rows])
    rho_epn = spearman(t["lin"][rows], t["edges_per_node"][rows])
    d = t["density_report"][rows]
    verdict = UNMEASURABLE if state else trend_verdict(rho, +1, p)
    return Claim(
        "momentum_density_grows", f"Momentum alone (ang fixed at {g3(a)}): the edge density grows with the linear "
        "threshold (Figure 7).",
        verdict,
        (f"{state}. " if state else "") +
        f"density_report {g3(d[0] if d.size else math.nan)} → {g3(d[-1] if d.size else math.nan)} "
        f"({trend_words(rho, p, n, +1)}, peak {g3(d.max() if d.size else math.nan)}); edges per node ρ = "
        f"{rho_s(rho_epn)}, nodes {_span(t['nodes'][rows])}.",
        {"rho_density": rho, "p_density": p, "rho_edges_per_node": rho_epn, "ang": a})


def _fair_words(t: dict, boot: Boot | None, a: str, b: str) -> str | None:
    """The fair comparison of modes a and b on walk distance at equal coverage, in words (None: not swept)."""
    from mgcore.study.stats import mode_rows

    if mode_rows(t, a).size == 0 or mode_rows(t, b).size == 0 or "grid" not in t or not np.any(t["grid"] == "fine"):
        return None
    return comparison_words(compare_fronts(t, boot, a, b, "walk_mean_D", "coverage"))


def comparison_words(c) -> str:
    """'hybrid vs point cloud at equal coverage: lower at 3, higher at 0 of 17 levels (median change −4.1 %)'."""
    if c.n == 0:
        return f"{c.a} vs {c.b}: no coverage level where both fronts exist"
    return (f"{c.a} vs {c.b}, fronts at equal {c.x.replace('_', ' ')}: **{c.verdict()}** — significantly lower at "
            f"{c.lower}, higher at {c.higher} of {c.n} levels ({g3(c.levels[0])}…{g3(c.levels[-1])}); median change "
            f"{c.median_change():+.1f} %")


def _held_best(boot: Boot | None, rows: np.ndarray) -> tuple[int, float, np.ndarray | None]:
    """(row, value, [B] values) of the best graph among `rows` selected on the even walk seeds and valued on the odd
    ones (mgcore.study.stats.HeldOut), in the estimate and in every resample; (−1, NaN, None) without a split."""
    held = boot.held.get("walk_mean_D") if boot is not None else None
    if held is None or rows.size == 0:
        return -1, math.nan, None
    sel = np.where(np.isfinite(held.select[rows]), held.select[rows], np.inf)
    if not np.isfinite(sel).any():
        return -1, math.nan, None
    j = int(np.argmin(sel))
    sb = np.where(np.isfinite(held.select_b[rows]), held.select_b[rows], np.inf)
    jb = np.argmin(sb, axis=0)
    vb = np.take_along_axis(held.value_b[rows], jb[None], axis=0)[0].astype(float)
    vb[~np.isfinite(np.min(sb, axis=0))] = np.nan
    return int(rows[j]), float(held.value[rows[j]]), vb


def _best_vs_best(t: dict, ok: np.ndarray, boot: Boot | None, mode_a: str, mode_b: str,
                  rows_a: np.ndarray | None = None) -> dict:
    """The report's best case against best case: lowest walk distance of each mode (graphs whose walks took a
    transition; `rows_a` replaces mode a's graphs), the reduction of a against b in percent and its bootstrap
    interval. With a held-out split (`boot`), each best is selected on half of the walk seeds and valued on the
    other half; else on the table's values."""
    ra_all = select(t, mode_a) if rows_a is None else rows_a
    rb_all = select(t, mode_b)
    ra_ok, rb_ok = ra_all[ok[ra_all]], rb_all[ok[rb_all]]
    ra, best_a, ba = _held_best(boot, ra_ok)
    rb, best_b, bb = _held_best(boot, rb_ok)
    held = ba is not None and bb is not None
    if not held:
        ra, best_a = best_row(t, ra_ok)
        rb, best_b = best_row(t, rb_ok)
        ba, bb = _boot_best(boot, ra_ok), _boot_best(boot, rb_ok)
    red = reduction_pct(best_a, best_b)
    lo = hi = math.nan
    if ba is not None and bb is not None:
        with np.errstate(all="ignore"):
            lo, hi = (float(v) for v in percentile_ci(100.0 * (1.0 - ba / bb)))
    return {"row_a": ra, "best_a": best_a, "row_b": rb, "best_b": best_b, "reduction_pct": red, "lo_pct": lo,
            "hi_pct": hi, "ratio_lo": (1 - hi / 100) if math.isfinite(hi) else math.nan,
            "ratio_hi": (1 - lo / 100) if math.isfinite(lo) else math.nan, "held_out": held}


def _tiny(t: dict, r: int) -> str:
    """A warning when a best case is a tiny graph."""
    if r < 0 or t["coverage"][r] >= 0.1:
        return ""
    return (f" (the best {t['mode'][r]} graph covers only {100 * t['coverage'][r]:.0f} % of the frames: a best case "
            "over graphs of any size favours tiny graphs)")


def _claim_momentum_worse(t: dict, ok: np.ndarray, boot: Boot | None) -> Claim:
    bb = _best_vs_best(t, ok, boot, "momentum", "pointcloud")
    best_m, best_p = bb["best_a"], bb["best_b"]
    ratio = best_m / best_p if math.isfinite(best_m) and math.isfinite(best_p) and best_p > 0 else math.nan
    r_lo = bb["ratio_lo"]
    if not math.isfinite(ratio):
        verdict = UNMEASURABLE
    elif ratio >= 2.0 and not (math.isfinite(r_lo) and r_lo <= 1.0):
        verdict = HOLDS
    elif ratio > 1.0 and not (math.isfinite(r_lo) and r_lo <= 1.0):
        verdict = PARTLY
    elif math.isfinite(r_lo) and r_lo <= 1.0 <= bb["ratio_hi"]:
        verdict = INCONCLUSIVE
    else:
        verdict = FAILS
    return Claim(
        "momentum_far_worse", "Pure momentum is far worse: even its lowest average distance is much higher than "
        "point cloud's (here: at least twice the best point-cloud graph's).",
        verdict,
        f"best momentum graph {g3(best_m)} m² at {_where(t, bb['row_a'])}; best point-cloud graph {g3(best_p)} m² at "
        f"{_where(t, bb['row_b'])}: {g3(ratio)}×{ci_s(r_lo, bb['ratio_hi'], '×')}.",
        {"best_momentum": best_m, "best_pointcloud": best_p, "ratio": ratio, "ratio_lo": r_lo,
         "ratio_hi": bb["ratio_hi"]},
        fair=_fair_words(t, boot, "momentum", "pointcloud"))


def _median(x: np.ndarray) -> float:
    """The median, NaN for no values."""
    return float(np.median(x)) if x.size else math.nan


def _matched_reductions(t: dict, ok: np.ndarray, hyb: np.ndarray, match: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Which hybrid graphs `hyb` have a usable matched graph `match` (−1: none), and each such pair's reduction (%)
    of the mean walk transition distance."""
    both = (match >= 0) & ok[hyb] & ok[np.maximum(match, 0)]
    per = np.array([reduction_pct(t["walk_mean_D"][h], t["walk_mean_D"][o]) for h, o in zip(hyb[both], match[both])])
    return both, per


def _claim_hybrid_vs_momentum(t: dict, ok: np.ndarray, boot: Boot | None) -> Claim:
    bb = _best_vs_best(t, ok, boot, "hybrid", "momentum")
    rep = REPORT["hybrid_vs_momentum_distance_pct"]
    red = bb["reduction_pct"]
    hyb = select(t, "hybrid")
    match = matched_momentum(t, hyb)
    both, per = _matched_reductions(t, ok, hyb, match)
    return Claim(
        "hybrid_vs_momentum_distance", f"Hybrid cuts the average distance against pure momentum by up to {rep:g} % "
        "(best case against best case).",
        percent_verdict(red, rep, bb["lo_pct"], bb["hi_pct"]),
        f"best hybrid {g3(bb['best_a'])} m² ({_where(t, bb['row_a'])}) vs best momentum {g3(bb['best_b'])} m² "
        f"({_where(t, bb['row_b'])}): {lower(red)}{pct_ci(bb['lo_pct'], bb['hi_pct'])}{_tiny(t, bb['row_a'])}; at "
        f"equal lin and ang the reduction is {pct(_median(per))} in the median.",
        {"reduction_pct": red, "lo_pct": bb["lo_pct"], "hi_pct": bb["hi_pct"],
         "matched_median_pct": _median(per), "report_pct": rep},
        fair=_fair_words(t, boot, "hybrid", "momentum"))


def same_as_pointcloud(t: dict, rows: np.ndarray) -> np.ndarray:
    """[len(rows)] bool: the hybrid graph is the point-cloud graph of the same pc (same nodes, edges, transitions:
    its momentum caps kept every candidate)."""
    match = matched_pc(t, rows)
    m = np.maximum(match, 0)
    return (match >= 0) & np.all([t[c][rows] == t[c][m] for c in ("nodes", "edges", "transitions")], axis=0)


def _claim_hybrid_vs_pc(t: dict, ok: np.ndarray, boot: Boot | None) -> Claim:
    hyb = select(t, "hybrid")
    same = same_as_pointcloud(t, hyb)
    full = _best_vs_best(t, ok, boot, "hybrid", "pointcloud")
    bb = _best_vs_best(t, ok, boot, "hybrid", "pointcloud", rows_a=hyb[~same])
    rep = REPORT["hybrid_vs_pc_distance_pct"]
    red = bb["reduction_pct"]
    match = matched_pc(t, hyb)
    both, per = _matched_reductions(t, ok, hyb, match)
    cov = matched_ratios(t, hyb, match, ok, "coverage")
    verdict = percent_verdict(red, rep, bb["lo_pct"], bb["hi_pct"])
    construction = ""
    if same.any():
        construction = (f" {int(same.sum())} of the {hyb.size} hybrid graphs are the point-cloud graph of their pc "
                        "(loose momentum caps), so over the whole grid best hybrid ≤ best point cloud holds by "
                        f"construction ({lower(full['reduction_pct'])} with them); they are left out here.")
        if not (~same).any():
            verdict = BY_CONSTRUCTION
    return Claim(
        "hybrid_vs_pc_distance", f"Hybrid cuts the average distance against point cloud by up to {rep:g} % (best case "
        "against best case).",
        verdict,
        f"best hybrid {g3(bb['best_a'])} m² ({_where(t, bb['row_a'])}) vs best point cloud {g3(bb['best_b'])} m² "
        f"({_where(t, bb['row_b'])}), each selected on half of the walk seeds and valued on the other half: "
        f"{lower(red)}{pct_ci(bb['lo_pct'], bb['hi_pct'])}{_tiny(t, bb['row_a'])}.{construction} At "
        f"equal pc over {int(both.sum())} pairs the median reduction is {pct(_median(per))}"
        f" while the hybrid graphs keep {pct(100 * _median(cov))} of the coverage "
        "(median): a "
        "stronger filter, which lowers the distance whatever it filters on (see the fair comparison).",
        {"reduction_pct": red, "lo_pct": bb["lo_pct"], "hi_pct": bb["hi_pct"],
         "with_pointcloud_graphs_pct": full["reduction_pct"], "same_as_pointcloud": int(same.sum()),
         "matched_median_pct": _median(per),
         "matched_coverage_ratio": _median(cov), "report_pct": rep},
        fair=_fair_words(t, boot, "hybrid", "pointcloud"))


def _claim_hybrid_curve_below(t: dict, boot: Boot | None) -> Claim:
    lin, ang = report_slice(t)
    hyb = select(t, "hybrid", lin=lin, ang=ang)
    state = slice_state(t, hyb)
    match = matched_pc(t, hyb)
    w = t["walk_mean_D"]
    both = (match >= 0) & np.isfinite(w[hyb]) & np.isfinite(w[np.maximum(match, 0)])
    h, p = hyb[both], match[both]
    below_n = int(np.count_nonzero(w[h] < w[p]))
    equal_n = int(np.count_nonzero(w[h] == w[p]))
    sig_below = sig_above = 0
    if boot is not None and h.size:
        with np.errstate(all="ignore"):
            lo, hi = percentile_ci(boot.walk_mean_D[h] - boot.walk_mean_D[p], axis=1)
        sig_below, sig_above = int(np.count_nonzero(hi < 0)), int(np.count_nonzero(lo > 0))
    m = int(h.size)
    if state or m < 3:
        verdict = UNMEASURABLE
    elif below_n == m and (boot is None or sig_above == 0):
        verdict = HOLDS
    elif below_n * 2 >= m and sig_above * 2 < m:
        verdict = PARTLY
    else:
        verdict = FAILS
    whole = select(t, "hybrid")
    wm = matched_pc(t, whole)
    wb = (wm >= 0) & np.isfinite(w[whole]) & np.isfinite(w[np.maximum(wm, 0)])
    all_below = int(np.count_nonzero(w[whole[wb]] < w[wm[wb]]))
    reason = state or (f"only {m} graphs of the slice have walks to compare" if m < 3 else None)
    return Claim(
        "hybrid_curve_below_pc", f"At lin {g3(lin)}, ang {g3(ang)} the hybrid average-distance curve always stays "
        "under the point-cloud curve (Figure 9).",
        verdict,
        (f"not measurable here: {reason}. " if reason else "") +
        f"At lin {g3(lin)}, ang {g3(ang)}: hybrid below point cloud at {below_n}, equal at {equal_n}, above at "
        f"{m - below_n - equal_n} of {m} pc values (significantly below at {sig_below}, above at {sig_above}; nodes "
        f"{_span(t['nodes'][hyb])}). For context, not as the verdict: over the whole hybrid grid at equal pc, below "
        f"in {all_below} of {int(wb.sum())} pairs.",
        {"below": below_n, "equal": equal_n, "compared": m, "significantly_below": sig_below,
         "significantly_above": sig_above, "lin": lin, "ang": ang, "degenerate": reason})


def _claim_hybrid_density_falls(t: dict) -> Claim:
    lin, ang = report_slice(t)
    hyb = select(t, "hybrid", lin=lin, ang=ang)
    state = slice_state(t, hyb)
    lv = hyb[live(t)[hyb]]
    rho, p, n = spearman_test(t["pc"][lv], t["density_report"][lv])
    per_axis = {}
    for axis, others in (("pc", ("lin", "ang")), ("lin", ("pc", "ang")), ("ang", ("pc", "lin"))):
        per_axis[axis] = median_slice_rho(t, axis, others, "density_report")
    verdict = UNMEASURABLE if state else trend_verdict(rho, -1, p)
    parts = [f"{a}: median ρ {rho_s(v[0])} over {v[1]} slices" for a, v in per_axis.items()]
    return Claim(
        "hybrid_density_falls", f"At lin {g3(lin)}, ang {g3(ang)} the hybrid edge density falls as the point-cloud "
        "threshold grows (Figure 10; the report could not explain it).",
        verdict,
        (f"not measurable here: {state}. " if state else "") +
        f"At lin {g3(lin)}, ang {g3(ang)}: {trend_words(rho, p, n, -1)} over its graphs of {MIN_NODES}+ nodes. For "
        "context, not as the verdict: over every slice of the hybrid grid, density against " + "; ".join(parts)
        + ". See the density analysis for why.",
        {"rho_report_slice": rho, "p_report_slice": p, "degenerate": state,
         **{f"median_rho_{a}": v[0] for a, v in per_axis.items()}})


def _claim_hybrid_density_below(t: dict) -> Claim:
    lin, ang = report_slice(t)
    pc = select(t, "pointcloud")
    hyb = select(t, "hybrid", lin=lin, ang=ang)
    state = slice_state(t, hyb)
    lv = live(t)
    rp, max_p = best_row(t, pc[lv[pc]], "density_report", largest=True)
    rh, max_h = best_row(t, hyb[lv[hyb]], "density_report", largest=True)
    red = reduction_pct(max_h, max_p)
    hyb_all = select(t, "hybrid")
    match = matched_pc(t, hyb_all)
    both_live = lv.copy()
    ratio = matched_ratios(t, hyb_all, match, both_live, "density_report")
    epn = matched_ratios(t, hyb_all, match, both_live, "edges_per_node")
    nodes = matched_ratios(t, hyb_all, match, both_live, "nodes")
    rep = REPORT["hybrid_vs_pc_density_pct"]

    def m(v):
        return g3(_median(v))

    return Claim(
        "hybrid_density_below_pc", f"The hybrid density is about {rep:g} % below point cloud's (the report: maximum of "
        f"the hybrid curve at lin {g3(lin)}, ang {g3(ang)} against the maximum of the point-cloud curve).",
        UNMEASURABLE if state else percent_verdict(red, rep),
        (f"not measurable here: {state}. " if state else "") +
        f"Maximum against maximum over graphs of {MIN_NODES}+ nodes: hybrid {g3(max_h)} ({_where(t, rh)}), point "
        f"cloud {g3(max_p)} ({_where(t, rp)}): {below(red)}. For context: at equal pc over the whole hybrid grid, "
        f"hybrid/point-cloud density is {m(ratio)} in the median over {ratio.size} pairs, nodes {m(nodes)}, edges per "
        f"node {m(epn)}.",
        {"reduction_pct": red, "max_hybrid": max_h, "max_pointcloud": max_p,
         "median_density_ratio": _median(ratio),
         "median_nodes_ratio": _median(nodes),
         "median_edges_per_node_ratio": _median(epn), "report_pct": rep,
         "degenerate": state})


def _claim_hybrid_density_vs_momentum(t: dict) -> Claim:
    hyb, mom = select(t, "hybrid"), select(t, "momentum")
    lv = live(t)
    rh, max_h = best_row(t, hyb[lv[hyb]], "density_report", largest=True)
    rm, max_m = best_row(t, mom[lv[mom]], "density_report", largest=True)
    red = reduction_pct(max_h, max_m)
    match = matched_momentum(t, hyb)
    ratio = matched_ratios(t, hyb, match, lv, "density_report")
    rep = REPORT["hybrid_vs_momentum_density_pct"]
    return Claim(
        "hybrid_density_below_momentum", f"The hybrid density is up to {rep:g} % below pure momentum's (the report: "
        "maximum against maximum, \"when the density values are the highest for both\").",
        percent_verdict(red, rep),
        f"Maximum against maximum over graphs of {MIN_NODES}+ nodes: hybrid {g3(max_h)} ({_where(t, rh)}), momentum "
        f"{g3(max_m)} ({_where(t, rm)}): {below(red)}. For context: at equal lin and ang, hybrid/momentum density is "
        f"{g3(_median(ratio))} in the median over {ratio.size} pairs.",
        {"reduction_pct": red, "max_hybrid": max_h, "max_momentum": max_m,
         "median_density_ratio": _median(ratio), "report_pct": rep})


# ----------------------------------------------------------------------------------------------------------------
# The fair comparison (METHOD.md §10)

FAIR_PAIRS = (("hybrid", "pointcloud"), ("momentum", "pointcloud"), ("force", "pointcloud"), ("hybrid", "random"),
              ("force", "random"), ("random", "pointcloud"))
METRICS = {"walk_mean_D": "mean walk transition D", "foot_skate_m_s": "foot skate"}


def fair_comparisons(t: dict, boot: Boot | None, x: str = "coverage") -> list:
    """Every FAIR_PAIRS comparison (both modes swept) on each metric of METRICS at equal `x`: a list of
    mgcore.study.stats.FrontComparison."""
    from mgcore.study.stats import mode_rows

    out = []
    if "grid" not in t or not np.any(t["grid"] == "fine"):
        return out  # the report's grids alone: no fine grids, no fair comparison
    for a, b in FAIR_PAIRS:
        if mode_rows(t, a).size == 0 or mode_rows(t, b).size == 0:
            continue
        for metric in METRICS:
            if metric in t and np.isfinite(t[metric][mode_rows(t, a)]).any():
                out.append(compare_fronts(t, boot, a, b, metric, x))
    return out
