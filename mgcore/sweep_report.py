"""What a sweep shows: verdicts on the report's claims, the density analysis, charts, the Figure-8 table, the summary.

Everything here is computed from a sweep table (mgcore.sweep: one row per graph); no number or verdict is written
by hand. The report's own figures appear only as the claims' reference values (`REPORT`, `REPORT_FIGURE8`).

Verdicts
--------
- Trends ("grows", "falls") use Spearman's rank correlation ρ between threshold and metric over the graphs of one
  curve: *holds* for |ρ| ≥ 0.8 in the claimed direction, *partly holds* for a weaker trend in that direction,
  *does not hold* otherwise; *not measurable* with fewer than 3 usable points.
- Percentages ("cuts by up to 19 %") compare best cases as the report does: *holds* when the measured reduction is
  positive and within 10 percentage points of the report's, *partly holds* when positive but farther off, *does not
  hold* when there is no reduction.
- "Best case" only considers *usable* graphs, whose pruned graph covers at least `MIN_COVERAGE` of the frames: a
  2-node graph with one transition has a tiny average distance and a density of 2, and says nothing about a metric.
  The unfiltered number is printed next to it.

The density question
--------------------
density_report = 2|E|/(|V|(|V|−1)) = 2·(|E|/|V|)/(|V|−1), so log density = log 2 + log(|E|/|V|) − log(|V|−1): a
change of density along a curve splits exactly into a connectivity part (edges per node) and a size part (|V|).
`density_analysis` reports that split, the same density before SCC pruning (is pruning the cause?), coverage, and
the hybrid-vs-point-cloud ratios at equal pc.

`python -m mgcore.sweep_report` runs the default sweep on the shared data sets and writes docs/experiment.md with
its charts in docs/figures/ (see `main`).
"""

from __future__ import annotations

import argparse
import io
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mgcore.atomic import atomic_write
from mgcore.sweep import SweepResult, write_csv

MIN_COVERAGE = 0.25  # "usable" graph: a walk on it can play at least a quarter of the frames unblended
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


@dataclass
class Claim:
    """One claim of the report and what the sweep measured: `verdict` is one of holds / partly holds / does not
    hold / not measurable; `measured` a Markdown sentence with the numbers; `numbers` the same, machine-readable."""

    key: str
    statement: str
    verdict: str
    measured: str
    numbers: dict = field(default_factory=dict)


# ----------------------------------------------------------------------------------------------------------------
# Table helpers


def _sel(t: dict, mode: str, **fixed) -> np.ndarray:
    """Row indices of `mode` whose thresholds equal `fixed` (e.g. lin=10), sorted by the free thresholds."""
    m = t["mode"] == mode
    for k, v in fixed.items():
        m &= np.isclose(t[k], v, rtol=1e-9, atol=1e-12)
    idx = np.flatnonzero(m)
    keys = [t[k][idx] for k in ("ang", "lin", "pc")]  # lexsort: last key is primary
    return idx[np.lexsort(keys)] if idx.size else idx


def _axis(t: dict, mode: str, name: str) -> np.ndarray:
    v = t[name][t["mode"] == mode]
    v = v[np.isfinite(v)]
    return np.unique(v)


def usable(t: dict) -> np.ndarray:
    """[G] bool: graphs whose walk took transitions and which cover at least MIN_COVERAGE of the frames."""
    return np.isfinite(t["walk_mean_D"]) & (t["coverage"] >= MIN_COVERAGE)


def spearman(x, y) -> float:
    """Spearman's ρ over the finite pairs (NaN with fewer than 3, or a constant side)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    if np.count_nonzero(ok) < 3:
        return math.nan
    rx, ry = _ranks(x[ok]), _ranks(y[ok])
    if rx.std() == 0 or ry.std() == 0:
        return math.nan
    return float(np.corrcoef(rx, ry)[0, 1])


def _ranks(v: np.ndarray) -> np.ndarray:
    order = np.argsort(v, kind="stable")
    r = np.empty(v.shape[0])
    r[order] = np.arange(v.shape[0], dtype=float)
    uniq, inv = np.unique(v, return_inverse=True)  # ties share their mean rank
    sums = np.bincount(inv, weights=r)
    counts = np.bincount(inv)
    return (sums / counts)[inv]


def trend_verdict(rho: float, expected: int) -> str:
    """expected +1 (grows) or −1 (falls)."""
    if not math.isfinite(rho):
        return UNMEASURABLE
    if rho * expected >= STRONG_RHO:
        return HOLDS
    if rho * expected > 0:
        return PARTLY
    return FAILS


def percent_verdict(measured_pct: float, reported_pct: float) -> str:
    if not math.isfinite(measured_pct):
        return UNMEASURABLE
    if measured_pct <= 0:
        return FAILS
    if abs(measured_pct - reported_pct) <= TOLERANCE_PP:
        return HOLDS
    return PARTLY


def _reduction(new: float, old: float) -> float:
    """Percent by which `new` is below `old` (negative: above)."""
    if not (math.isfinite(new) and math.isfinite(old)) or old == 0:
        return math.nan
    return 100.0 * (1.0 - new / old)


def _best(t: dict, idx: np.ndarray, col: str = "walk_mean_D", largest: bool = False) -> tuple[int, float]:
    """(row, value) of the lowest (highest) finite `col` among rows idx, or (−1, NaN)."""
    if idx.size == 0:
        return -1, math.nan
    v = t[col][idx]
    ok = np.isfinite(v)
    if not ok.any():
        return -1, math.nan
    j = np.flatnonzero(ok)[np.argmax(v[ok]) if largest else np.argmin(v[ok])]
    return int(idx[j]), float(v[j])


def g3(v) -> str:
    """A number with 3 significant digits, '—' for NaN/None."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "—"
    return f"{v:.3g}"


def pct(v) -> str:
    return "—" if v is None or not math.isfinite(v) else f"{v:.1f} %"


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
    return "—" if not math.isfinite(v) else f"{v:+.2f}"


def _where(t: dict, r: int) -> str:
    """'pc 0.003, lin 10, ang 1.5 (45 nodes, coverage 54 %)' for row r."""
    if r < 0:
        return "no graph"
    parts = [f"{k} {t[k][r]:g}" for k in ("pc", "lin", "ang") if math.isfinite(t[k][r])]
    return f"{', '.join(parts)} ({int(t['nodes'][r])} nodes, coverage {100 * t['coverage'][r]:.0f} %)"


def report_slice(t: dict) -> tuple[float, float]:
    """The (lin, ang) of the report's Figures 9–10: the smallest values of the hybrid grid (10, 1.5 by default)."""
    lin, ang = _axis(t, "hybrid", "lin"), _axis(t, "hybrid", "ang")
    if lin.size == 0 or ang.size == 0:
        return math.nan, math.nan
    return float(lin[0]), float(ang[0])


def hybrid_slices(t: dict) -> list[tuple[float, float]]:
    """(lin, ang) slices drawn against the point-cloud curve: the report's (smallest), the middle and the largest."""
    lin, ang = _axis(t, "hybrid", "lin"), _axis(t, "hybrid", "ang")
    if lin.size == 0 or ang.size == 0:
        return []
    out = []
    for i in (0, (lin.size - 1) // 2, lin.size - 1):
        pair = (float(lin[min(i, lin.size - 1)]), float(ang[min(i * ang.size // lin.size, ang.size - 1)]))
        if pair not in out:
            out.append(pair)
    return out


def _matched_pc(t: dict, rows: np.ndarray) -> np.ndarray:
    """[len(rows)] row of the point-cloud graph with the same pc as each (hybrid) row, −1 if none."""
    pc_rows = _sel(t, "pointcloud")
    out = np.full(rows.shape[0], -1, np.int64)
    if pc_rows.size == 0 or rows.size == 0:
        return out
    pcs = t["pc"][pc_rows]
    for i, r in enumerate(rows):  # ≤ 1,000 rows, a vectorised lookup each
        hit = np.flatnonzero(np.isclose(pcs, t["pc"][r], rtol=1e-9, atol=1e-12))
        if hit.size:
            out[i] = pc_rows[hit[0]]
    return out


def _matched_momentum(t: dict, rows: np.ndarray) -> np.ndarray:
    mom = _sel(t, "momentum")
    out = np.full(rows.shape[0], -1, np.int64)
    if mom.size == 0:
        return out
    for i, r in enumerate(rows):
        hit = np.flatnonzero(np.isclose(t["lin"][mom], t["lin"][r]) & np.isclose(t["ang"][mom], t["ang"][r]))
        if hit.size:
            out[i] = mom[hit[0]]
    return out


# ----------------------------------------------------------------------------------------------------------------
# Claims


def evaluate_claims(t: dict) -> list[Claim]:
    """The report's claims, each with its verdict on table `t` (claims whose modes were not swept are left out)."""
    claims: list[Claim] = []
    have = {m: bool(np.any(t["mode"] == m)) for m in ("pointcloud", "momentum", "hybrid")}
    ok = usable(t)
    if have["pointcloud"]:
        claims += [_claim_pc_distance(t), _claim_pc_density(t)]
    if have["momentum"]:
        claims += [_claim_momentum_trend(t), _claim_momentum_density(t)]
    if have["momentum"] and have["pointcloud"]:
        claims.append(_claim_momentum_worse(t, ok))
    if have["hybrid"] and have["momentum"]:
        claims.append(_claim_hybrid_vs_momentum(t, ok))
    if have["hybrid"] and have["pointcloud"]:
        claims += [_claim_hybrid_vs_pc(t, ok), _claim_hybrid_curve_below(t)]
    if have["hybrid"]:
        claims.append(_claim_hybrid_density_falls(t))
    if have["hybrid"] and have["pointcloud"]:
        claims.append(_claim_hybrid_density_below(t, ok))
    if have["hybrid"] and have["momentum"]:
        claims.append(_claim_hybrid_density_vs_momentum(t, ok))
    return claims


def _claim_pc_distance(t: dict) -> Claim:
    rows = _sel(t, "pointcloud")
    pc, walk, allm = t["pc"][rows], t["walk_mean_D"][rows], t["mean_D"][rows]
    rho, rho_all = spearman(pc, walk), spearman(pc, allm)
    lo, hi = report_range = REPORT["pc_distance_range"]
    fin = np.isfinite(walk)
    first, last = (float(walk[fin][0]), float(walk[fin][-1])) if fin.any() else (math.nan, math.nan)
    verdict = trend_verdict(rho, +1)
    if verdict == HOLDS and not last > first:
        verdict = PARTLY
    drops = int(np.count_nonzero(np.diff(walk[fin]) < 0))
    return Claim(
        "pc_distance_grows", "Point cloud alone: the average distance grows with the threshold "
        f"(report: {g3(lo)} → {g3(hi)} m over pc {g3(pc[0]) if pc.size else '—'}…{g3(pc[-1]) if pc.size else '—'}).",
        verdict,
        f"walk average {g3(first)} → {g3(last)} m² (ρ = {rho_s(rho)}, {drops} of {max(int(fin.sum()) - 1, 0)} steps "
        f"go down); mean D over all transitions ρ = {rho_s(rho_all)}, {g3(allm[0] if allm.size else math.nan)} → "
        f"{g3(allm[-1] if allm.size else math.nan)} m².",
        {"rho_walk": rho, "rho_all": rho_all, "first": first, "last": last, "report": list(report_range)})


def _claim_pc_density(t: dict) -> Claim:
    rows = _sel(t, "pointcloud")
    rows = rows[t["nodes"][rows] >= 2]  # an empty graph's density is 0 by convention, not a measurement
    pc = t["pc"][rows]
    rho = spearman(pc, t["density_report"][rows])
    rho_epn = spearman(pc, t["edges_per_node"][rows])
    rho_cov = spearman(pc, t["coverage"][rows])
    d = t["density_report"][rows]
    return Claim(
        "pc_density_grows", "Point cloud alone: the edge density grows with the threshold (Figure 5).",
        trend_verdict(rho, +1),
        f"density_report {g3(d[0] if d.size else math.nan)} → {g3(d[-1] if d.size else math.nan)} (ρ = {rho_s(rho)}); "
        f"density_directed ρ = {rho_s(spearman(pc, t['density_directed'][rows]))}; edges per node ρ = "
        f"{rho_s(rho_epn)}, coverage ρ = {rho_s(rho_cov)}, nodes "
        f"{int(t['nodes'][rows][0]) if rows.size else 0} → {int(t['nodes'][rows][-1]) if rows.size else 0}.",
        {"rho_density": rho, "rho_edges_per_node": rho_epn, "rho_coverage": rho_cov})


def _claim_momentum_trend(t: dict) -> Claim:
    ang0 = _axis(t, "momentum", "ang")
    a = float(ang0[0]) if ang0.size else math.nan
    rows = _sel(t, "momentum", ang=a)
    rho = spearman(t["lin"][rows], t["walk_mean_D"][rows])
    w = t["walk_mean_D"][rows]
    fin = w[np.isfinite(w)]
    return Claim(
        "momentum_distance_falls", f"Momentum alone (ang fixed at {g3(a)}): the average distance decreases as the "
        "linear threshold grows (Figure 6).",
        trend_verdict(rho, -1),
        f"walk average {g3(fin[0] if fin.size else math.nan)} → {g3(fin[-1] if fin.size else math.nan)} m² over lin "
        f"{g3(t['lin'][rows][0] if rows.size else math.nan)}…{g3(t['lin'][rows][-1] if rows.size else math.nan)} "
        f"(ρ = {rho_s(rho)}).", {"rho": rho, "ang": a})


def _claim_momentum_density(t: dict) -> Claim:
    ang0 = _axis(t, "momentum", "ang")
    a = float(ang0[0]) if ang0.size else math.nan
    rows = _sel(t, "momentum", ang=a)
    rows = rows[t["nodes"][rows] >= 2]
    rho = spearman(t["lin"][rows], t["density_report"][rows])
    rho_epn = spearman(t["lin"][rows], t["edges_per_node"][rows])
    d = t["density_report"][rows]
    return Claim(
        "momentum_density_grows", f"Momentum alone (ang fixed at {g3(a)}): the edge density grows with the linear "
        "threshold (Figure 7).",
        trend_verdict(rho, +1),
        f"density_report {g3(d[0] if d.size else math.nan)} → {g3(d[-1] if d.size else math.nan)} (ρ = {rho_s(rho)}, "
        f"peak {g3(d.max() if d.size else math.nan)}); edges per node ρ = {rho_s(rho_epn)}, nodes "
        f"{_span(t['nodes'][rows])}.", {"rho_density": rho, "rho_edges_per_node": rho_epn, "ang": a})


def _claim_momentum_worse(t: dict, ok: np.ndarray) -> Claim:
    mom, pc = _sel(t, "momentum"), _sel(t, "pointcloud")
    rm, best_m = _best(t, mom[ok[mom]])
    rp, best_p = _best(t, pc[ok[pc]])
    _, worst_p = _best(t, pc[ok[pc]], largest=True)
    ratio = best_m / best_p if math.isfinite(best_m) and math.isfinite(best_p) and best_p > 0 else math.nan
    if not math.isfinite(ratio):
        verdict = UNMEASURABLE
    elif ratio >= 2.0:
        verdict = HOLDS
    elif ratio > 1.0:
        verdict = PARTLY
    else:
        verdict = FAILS
    return Claim(
        "momentum_far_worse", "Pure momentum is far worse: even its lowest average distance is much higher than "
        "point cloud's (here: at least twice the best point-cloud graph's).",
        verdict,
        f"best momentum graph {g3(best_m)} m² at {_where(t, rm)}; best point-cloud graph {g3(best_p)} m² at "
        f"{_where(t, rp)}: {g3(ratio)}× (the worst usable point-cloud graph has {g3(worst_p)} m²).",
        {"best_momentum": best_m, "best_pointcloud": best_p, "worst_pointcloud": worst_p, "ratio": ratio})


def _compare_hybrid(t: dict, ok: np.ndarray, other: str, matcher):
    """Hybrid's average distance against mode `other`: the best usable graph of each (rows and values), the
    reduction best against best among usable graphs and among all graphs, each hybrid graph's matched-threshold
    `other` graph (`matcher`, −1 for none), the mask of pairs usable on both sides, and their reductions."""
    hyb, oth = _sel(t, "hybrid"), _sel(t, other)
    rh, best_h = _best(t, hyb[ok[hyb]])
    ro, best_o = _best(t, oth[ok[oth]])
    red_all = _reduction(_best(t, hyb)[1], _best(t, oth)[1])
    match = matcher(t, hyb)
    both = (match >= 0) & ok[hyb] & ok[np.maximum(match, 0)]
    walk = t["walk_mean_D"]
    per = np.array([_reduction(walk[h], walk[o]) for h, o in zip(hyb[both], match[both])])
    return rh, best_h, ro, best_o, _reduction(best_h, best_o), red_all, match, both, per


def _claim_hybrid_vs_momentum(t: dict, ok: np.ndarray) -> Claim:
    rh, best_h, rm, best_m, red, red_all, _, _, per = _compare_hybrid(t, ok, "momentum", _matched_momentum)
    rep = REPORT["hybrid_vs_momentum_distance_pct"]
    return Claim(
        "hybrid_vs_momentum_distance", f"Hybrid cuts the average distance against pure momentum by up to {rep:g} % "
        "(best case against best case).",
        percent_verdict(red, rep),
        f"best usable hybrid {g3(best_h)} m² ({_where(t, rh)}) vs best usable momentum {g3(best_m)} m² "
        f"({_where(t, rm)}): {lower(red)} (all graphs, usable or not: {lower(red_all)}); at equal lin and ang the "
        f"reduction is {pct(np.median(per) if per.size else math.nan)} in the median and up to "
        f"{pct(per.max() if per.size else math.nan)}.",
        {"reduction_pct": red, "reduction_all_pct": red_all, "matched_median_pct": float(np.median(per)) if per.size
         else math.nan, "matched_max_pct": float(per.max()) if per.size else math.nan, "report_pct": rep})


def _claim_hybrid_vs_pc(t: dict, ok: np.ndarray) -> Claim:
    hyb = _sel(t, "hybrid")
    rh, best_h, rp, best_p, red, red_all, match, both, per = _compare_hybrid(t, ok, "pointcloud", _matched_pc)
    cov = _matched_ratios(t, hyb, match, ok, "coverage")
    nodes = _matched_ratios(t, hyb, match, ok, "nodes")
    rep = REPORT["hybrid_vs_pc_distance_pct"]
    return Claim(
        "hybrid_vs_pc_distance", f"Hybrid cuts the average distance against point cloud by up to {rep:g} % (best case "
        "against best case).",
        percent_verdict(red, rep),
        f"best usable hybrid {g3(best_h)} m² ({_where(t, rh)}) vs best usable point cloud {g3(best_p)} m² "
        f"({_where(t, rp)}): {lower(red)} (all graphs: {lower(red_all)}); at equal pc, over {int(both.sum())} "
        f"usable pairs, the median reduction is {pct(np.median(per) if per.size else math.nan)}, the largest "
        f"{pct(per.max() if per.size else math.nan)}, and hybrid is lower in "
        f"{int(np.count_nonzero(per > 0))}, equal in {int(np.count_nonzero(per == 0))}, higher in "
        f"{int(np.count_nonzero(per < 0))}; the hybrid graphs keep {g3(np.median(nodes) if nodes.size else math.nan)} "
        f"of the nodes and {g3(np.median(cov) if cov.size else math.nan)} of the coverage (medians).",
        {"reduction_pct": red, "reduction_all_pct": red_all,
         "matched_median_pct": float(np.median(per)) if per.size else math.nan,
         "matched_max_pct": float(per.max()) if per.size else math.nan, "report_pct": rep})


def _claim_hybrid_curve_below(t: dict) -> Claim:
    lin, ang = report_slice(t)
    ok = usable(t)

    def compare(rows):
        match = _matched_pc(t, rows)
        both = (match >= 0) & ok[rows] & ok[np.maximum(match, 0)]
        wh, wp = t["walk_mean_D"][rows[both]], t["walk_mean_D"][match[both]]
        return int(np.count_nonzero(wh < wp)), int(np.count_nonzero(wh == wp)), int(both.sum())

    hyb = _sel(t, "hybrid", lin=lin, ang=ang)
    below, equal, n = compare(hyb)
    all_below, all_equal, all_n = compare(_sel(t, "hybrid"))
    where = f"at lin {g3(lin)}, ang {g3(ang)}"
    if n < 3:  # the report's slice has too few usable graphs here: judge every slice instead, and say so
        b, e, m = all_below, all_equal, all_n
        where = "over the whole hybrid grid (the report's slice has fewer than 3 usable graphs)"
    else:
        b, e, m = below, equal, n
    if m == 0:
        verdict = UNMEASURABLE
    elif b == m:
        verdict = HOLDS
    elif b * 2 >= m:
        verdict = PARTLY
    else:
        verdict = FAILS
    return Claim(
        "hybrid_curve_below_pc", f"At lin {g3(lin)}, ang {g3(ang)} the hybrid average-distance curve always stays "
        "under the point-cloud curve (Figure 9).",
        verdict,
        f"judged {where}: hybrid below point cloud in {b}, equal in {e}, above in {m - b - e} of {m} usable pairs at "
        f"equal pc. At lin {g3(lin)}, ang {g3(ang)}: {n} usable of {len(hyb)} graphs (nodes {_span(t['nodes'][hyb])}), "
        f"hybrid below in {below}. Whole grid: below in {all_below}, equal in {all_equal} of {all_n}.",
        {"below": b, "equal": e, "compared": m, "slice_below": below, "slice_compared": n, "lin": lin, "ang": ang})


def _span(v: np.ndarray) -> str:
    return "—" if v.size == 0 else f"{int(v.min())}…{int(v.max())}"


def _claim_hybrid_density_falls(t: dict) -> Claim:
    lin, ang = report_slice(t)
    hyb = _sel(t, "hybrid", lin=lin, ang=ang)
    live = hyb[t["nodes"][hyb] >= 2]
    rho_rep = spearman(t["pc"][live], t["density_report"][live])
    per_axis = {}
    for axis, others in (("pc", ("lin", "ang")), ("lin", ("pc", "ang")), ("ang", ("pc", "lin"))):
        per_axis[axis] = _median_slice_rho(t, axis, others, "density_report")
    verdict = trend_verdict(per_axis["pc"][0], -1)
    parts = [f"{a}: median ρ {rho_s(v[0])} over {v[1]} slices" for a, v in per_axis.items()]
    return Claim(
        "hybrid_density_falls", "The hybrid edge density falls as the thresholds grow (Figure 10; the report could "
        "not explain it).",
        verdict,
        f"at lin {g3(lin)}, ang {g3(ang)}: ρ(pc, density) = {rho_s(rho_rep)} over {live.size} non-empty graphs; over "
        f"every slice of the hybrid grid, density against " + "; ".join(parts) + ". See the density analysis for why.",
        {"rho_report_slice": rho_rep, **{f"median_rho_{a}": v[0] for a, v in per_axis.items()}})


def _median_slice_rho(t: dict, axis: str, others: tuple[str, str], col: str) -> tuple[float, int]:
    """Median over the slices (fixed `others`) of ρ(axis, col) on non-empty hybrid graphs; (median, slices)."""
    hyb = np.flatnonzero((t["mode"] == "hybrid") & (t["nodes"] >= 2))
    if hyb.size == 0:
        return math.nan, 0
    keys = np.stack([t[o][hyb] for o in others], axis=1)
    _, inv = np.unique(keys, axis=0, return_inverse=True)
    inv = np.asarray(inv).reshape(-1)
    rhos = []
    for s in range(int(inv.max()) + 1):  # one slice at a time (≤ 100)
        rows = hyb[inv == s]
        r = spearman(t[axis][rows], t[col][rows])
        if math.isfinite(r):
            rhos.append(r)
    return (float(np.median(rhos)) if rhos else math.nan), len(rhos)


def _matched_ratios(t: dict, rows: np.ndarray, match: np.ndarray, ok: np.ndarray, col: str) -> np.ndarray:
    both = (match >= 0) & ok[rows] & ok[np.maximum(match, 0)]
    return t[col][rows[both]] / t[col][match[both]]


def _claim_hybrid_density_below(t: dict, ok: np.ndarray) -> Claim:
    lin, ang = report_slice(t)
    pc = _sel(t, "pointcloud")
    hyb_all = _sel(t, "hybrid")
    hyb = _sel(t, "hybrid", lin=lin, ang=ang)
    rp, max_p = _best(t, pc[ok[pc]], "density_report", largest=True)
    rh, max_h = _best(t, hyb[ok[hyb]], "density_report", largest=True)
    _, max_h_raw = _best(t, hyb[t["nodes"][hyb] >= 2], "density_report", largest=True)
    _, max_p_raw = _best(t, pc[t["nodes"][pc] >= 2], "density_report", largest=True)
    match = _matched_pc(t, hyb_all)
    ratio = _matched_ratios(t, hyb_all, match, ok, "density_report")
    epn = _matched_ratios(t, hyb_all, match, ok, "edges_per_node")
    nodes = _matched_ratios(t, hyb_all, match, ok, "nodes")
    cov = _matched_ratios(t, hyb_all, match, ok, "coverage")
    med = float(np.median(ratio)) if ratio.size else math.nan
    red = 100.0 * (1.0 - med)
    rep = REPORT["hybrid_vs_pc_density_pct"]

    def m(v):
        return g3(np.median(v) if v.size else math.nan)

    return Claim(
        "hybrid_density_below_pc", f"The hybrid density is about {rep:g} % below point cloud's (mg: hybrid against "
        "point cloud at equal pc, median over the usable hybrid graphs; the report's maximum against maximum at its "
        "slice is given beside).",
        percent_verdict(red, rep),
        f"at equal pc hybrid/point-cloud density_report is {m(ratio)} in the median over {ratio.size} usable pairs "
        f"(hybrid {below(red)}; hybrid denser in {int(np.count_nonzero(ratio > 1))}); the same ratio is "
        f"{m(nodes)} for nodes, {m(epn)} for edges per node and {m(cov)} for coverage. Maximum against maximum: "
        f"hybrid at lin {g3(lin)}, ang {g3(ang)} {g3(max_h)} ({_where(t, rh)}), point cloud {g3(max_p)} "
        f"({_where(t, rp)}): {below(_reduction(max_h, max_p))}; counting graphs of any size "
        f"{g3(max_h_raw)} vs {g3(max_p_raw)}: {below(_reduction(max_h_raw, max_p_raw))}.",
        {"reduction_pct": red, "median_density_ratio": med, "median_nodes_ratio": float(np.median(nodes))
         if nodes.size else math.nan, "median_edges_per_node_ratio": float(np.median(epn)) if epn.size else math.nan,
         "median_coverage_ratio": float(np.median(cov)) if cov.size else math.nan,
         "max_vs_max_pct": _reduction(max_h, max_p), "report_pct": rep})


def _claim_hybrid_density_vs_momentum(t: dict, ok: np.ndarray) -> Claim:
    hyb, mom = _sel(t, "hybrid"), _sel(t, "momentum")
    rh, max_h = _best(t, hyb[ok[hyb]], "density_report", largest=True)
    rm, max_m = _best(t, mom[ok[mom]], "density_report", largest=True)
    match = _matched_momentum(t, hyb)
    ratio = _matched_ratios(t, hyb, match, ok, "density_report")
    epn = _matched_ratios(t, hyb, match, ok, "edges_per_node")
    med = float(np.median(ratio)) if ratio.size else math.nan
    red = 100.0 * (1.0 - med)
    rep = REPORT["hybrid_vs_momentum_density_pct"]
    return Claim(
        "hybrid_density_below_momentum", f"The hybrid density is up to {rep:g} % below pure momentum's (mg: at "
        "equal lin and ang, median over the usable hybrid graphs; maximum against maximum beside).",
        percent_verdict(red, rep),
        f"at equal lin and ang hybrid/momentum density_report is {g3(med)} in the median over {ratio.size} usable "
        f"pairs ({below(red)}), edges per node {g3(np.median(epn) if epn.size else math.nan)}. Maximum against "
        f"maximum: hybrid {g3(max_h)} ({_where(t, rh)}), momentum {g3(max_m)} ({_where(t, rm)}): "
        f"{below(_reduction(max_h, max_m))}.",
        {"reduction_pct": red, "median_density_ratio": med, "max_vs_max_pct": _reduction(max_h, max_m),
         "report_pct": rep})


# ----------------------------------------------------------------------------------------------------------------
# Density analysis


@dataclass
class CurveSplit:
    """Change of log density_report from the first to the last graph of one curve, split into its parts."""

    label: str
    first: int
    last: int
    dlog_density: float
    dlog_edges_per_node: float
    dlog_size: float  # −Δ log(|V| − 1)
    rho_density: float
    rho_before: float  # the same before pruning
    rho_edges_per_node: float
    rho_coverage: float
    pruned_frac: tuple[float, float]  # share of nodes removed by pruning at first and last

    @property
    def size_share(self) -> float:
        """|size part| / (|size part| + |connectivity part|): above 0.5 the |V| term dominates."""
        tot = abs(self.dlog_size) + abs(self.dlog_edges_per_node)
        return abs(self.dlog_size) / tot if tot > 0 else math.nan


def split_curve(t: dict, rows: np.ndarray, x: str, label: str) -> CurveSplit | None:
    rows = rows[t["nodes"][rows] >= 3]
    if rows.size < 2:
        return None
    a, b = int(rows[0]), int(rows[-1])
    v, e = t["nodes"].astype(float), t["edges"].astype(float)
    dl_d = math.log(t["density_report"][b] / t["density_report"][a])
    dl_epn = math.log((e[b] / v[b]) / (e[a] / v[a]))
    dl_size = -math.log((v[b] - 1) / (v[a] - 1))
    bn = t["before_nodes"].astype(float)
    pruned = (float(1 - v[a] / bn[a]) if bn[a] else math.nan, float(1 - v[b] / bn[b]) if bn[b] else math.nan)
    xs = t[x][rows]
    return CurveSplit(label, a, b, dl_d, dl_epn, dl_size, spearman(xs, t["density_report"][rows]),
                      spearman(xs, t["before_density_report"][rows]), spearman(xs, t["edges_per_node"][rows]),
                      spearman(xs, t["coverage"][rows]), pruned)


def density_analysis(t: dict) -> dict:
    """Curves (point cloud, hybrid slices) split into connectivity and size parts, plus the causes' verdicts."""
    curves = []
    pc = _sel(t, "pointcloud")
    if pc.size:
        s = split_curve(t, pc, "pc", "point cloud")
        if s:
            curves.append(s)
    for lin, ang in hybrid_slices(t):
        s = split_curve(t, _sel(t, "hybrid", lin=lin, ang=ang), "pc", f"hybrid along pc, lin {g3(lin)}, ang {g3(ang)}")
        if s:
            curves.append(s)
    pcs, lins, angs = (_axis(t, "hybrid", a) for a in ("pc", "lin", "ang"))
    if pcs.size and lins.size and angs.size:  # the report's Figure 8 walks along lin and ang at the smallest pc
        mid_pc, mid_lin, mid_ang = (float(v[(v.size - 1) // 2]) for v in (pcs, lins, angs))
        for x, fixed in (("lin", {"pc": mid_pc, "ang": mid_ang}), ("ang", {"pc": mid_pc, "lin": mid_lin})):
            label = f"hybrid along {x}, " + ", ".join(f"{k} {g3(v)}" for k, v in fixed.items())
            s = split_curve(t, _sel(t, "hybrid", **fixed), x, label)
            if s:
                curves.append(s)
    falling = [c for c in curves if c.dlog_density < 0]
    out = {"curves": curves, "falling": len(falling), "total": len(curves)}
    if falling:
        out["size_dominates"] = sum(c.size_share > 0.5 for c in falling)
        out["edges_per_node_rises"] = sum(c.dlog_edges_per_node > 0 for c in falling)
        out["before_pruning_falls"] = sum(c.rho_before < 0 for c in falling)
    return out


def density_markdown(t: dict) -> str:
    """The density analysis as Markdown: the split table, the causes, and the side-by-side curves."""
    da = density_analysis(t)
    lines = ["## Why the density falls", ""]
    lines.append("density_report = 2|E|/(|V|(|V|−1)) = 2·(|E|/|V|)/(|V|−1). Along each curve below, from its smallest "
                 "to its largest threshold, Δ log density = Δ log(|E|/|V|) − Δ log(|V|−1) exactly: a connectivity "
                 "part (edges per node) and a size part (the number of nodes). ρ is Spearman's rank correlation with "
                 "the threshold.")
    lines.append("")
    lines.append("| curve | nodes | edges/node | density_report | Δlog density | = Δlog edges/node | + size part "
                 "| ρ density | ρ density before pruning | ρ edges/node | ρ coverage | nodes pruned |")
    lines.append("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for c in da["curves"]:
        a, b = c.first, c.last
        lines.append(
            f"| {c.label} | {int(t['nodes'][a])} → {int(t['nodes'][b])} | {t['edges_per_node'][a]:.2f} → "
            f"{t['edges_per_node'][b]:.2f} | {g3(t['density_report'][a])} → {g3(t['density_report'][b])} | "
            f"{c.dlog_density:+.2f} | {c.dlog_edges_per_node:+.2f} | {c.dlog_size:+.2f} | {rho_s(c.rho_density)} | "
            f"{rho_s(c.rho_before)} | {rho_s(c.rho_edges_per_node)} | {rho_s(c.rho_coverage)} | "
            f"{pct(100 * c.pruned_frac[0])} → {pct(100 * c.pruned_frac[1])} |")
    lines.append("")
    if da["total"] == 0:
        lines.append("No curve has enough non-empty graphs to analyse.")
        return "\n".join(lines) + "\n"
    f = da["falling"]
    lines.append(f"- The density falls along {f} of {da['total']} curves.")
    if f:
        lines.append(f"- In {da['size_dominates']} of those {f}, the size part is the larger one: the fall comes from "
                     "|V| growing in the formula's denominator, not from a graph that gets less connected "
                     f"(edges per node rises along {da['edges_per_node_rises']} of them).")
        lines.append(f"- Pruning: the density *before* SCC pruning falls along {da['before_pruning_falls']} of the "
                     f"{f} falling curves too, so "
                     + ("pruning is not what makes it fall." if da["before_pruning_falls"] == f else
                        "pruning contributes on the curves where it does not."))
    verdict = ("the |V|-dependence of the formula" if f and da["size_dominates"] * 2 > f else
               "a loss of connectivity (edges per node)" if f else "nothing: the density does not fall")
    text = f"- **Cause on this data: {verdict}.**"
    if f and da["size_dominates"] * 2 > f:
        epn = t["edges_per_node"][t["nodes"] >= 3]
        text += (" In mg's graph every transition adds up to two nodes (its departure and its arrival split clip "
                 "segments) but only one transition edge plus the split segments, so edges per node stays small "
                 f"(median {g3(np.median(epn) if epn.size else math.nan)} over all graphs of 3+ nodes) while |V| "
                 "grows, and 2|E|/(|V|(|V|−1)) ≈ 2·(|E|/|V|)/|V| must fall.")
    text += (" density_directed is half of density_report by definition and behaves the same; edges per node and "
             "coverage are the size-free measures of connectivity.")
    lines.append(text)
    lines.append(_matched_split_line(t))
    lines.append("")
    lines.append(_side_by_side(t))
    return "\n".join(lines) + "\n"


def _matched_split_line(t: dict) -> str:
    """Hybrid against point cloud at equal pc: the density ratio split into edges-per-node and size factors."""
    hyb = _sel(t, "hybrid")
    match = _matched_pc(t, hyb)
    ok = (match >= 0) & (t["nodes"][hyb] >= 3)
    ok &= t["nodes"][np.maximum(match, 0)] >= 3
    if not ok.any():
        return "- Hybrid against point cloud at equal pc: no pair of graphs with 3+ nodes to compare."
    h, p = hyb[ok], match[ok]
    dens = np.log(t["density_report"][h] / t["density_report"][p])
    epn = np.log(t["edges_per_node"][h] / t["edges_per_node"][p])
    size = -np.log((t["nodes"][h] - 1.0) / (t["nodes"][p] - 1.0))
    md, me, ms = (float(np.median(v)) for v in (dens, epn, size))
    share = float(np.mean(np.abs(size) > np.abs(epn)))
    return (f"- Hybrid against point cloud at equal pc ({h.size} pairs of graphs with 3+ nodes): density ×"
            f"{math.exp(md):.3g} ≈ edges per node ×{math.exp(me):.3g} · size ×{math.exp(ms):.3g} (medians of each "
            f"factor); the size factor is the larger in {100 * share:.0f} % of the pairs. "
            + _matched_cause(md, share))


def _matched_cause(log_density_ratio: float, size_share: float) -> str:
    denser = log_density_ratio > 0
    if size_share > 0.5:
        return (f"The hybrid graph is {'denser' if denser else 'sparser'} mainly because it has "
                f"{'fewer' if denser else 'more'} nodes, not because of its edges per node.")
    return (f"The hybrid graph is {'denser' if denser else 'sparser'} mainly because it has "
            f"{'more' if denser else 'fewer'} edges per node.")


def _side_by_side(t: dict) -> str:
    """Point cloud and the hybrid slices at each pc: density_report, density_directed, edges/node, coverage."""
    pc = _sel(t, "pointcloud")
    slices = hybrid_slices(t)
    if pc.size == 0:
        return ""
    head = ["pc"]
    cols = [("point cloud", None)] + [(f"hybrid {g3(lin)}/{g3(ang)}", (lin, ang)) for lin, ang in slices]
    for name, _ in cols:
        head.append(f"{name}: nodes · d_report · d_directed · E/V · coverage")
    lines = ["Side by side at each pc (hybrid columns are lin/ang slices):", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in pc:
        row = [g3(t["pc"][r])]
        for _, sl in cols:
            if sl is None:
                q = r
            else:
                hit = _sel(t, "hybrid", pc=t["pc"][r], lin=sl[0], ang=sl[1])
                q = int(hit[0]) if hit.size else -1
            if q < 0:
                row.append("—")
                continue
            row.append(f"{int(t['nodes'][q])} · {g3(t['density_report'][q])} · {g3(t['density_directed'][q])} · "
                       f"{t['edges_per_node'][q]:.2f} · {100 * t['coverage'][q]:.0f} %"
                       if t["nodes"][q] else "empty")
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------------------------------------------
# Tables and summary


def figure8_markdown(t: dict) -> str:
    """The Figure-8 excerpt (hybrid, smallest pc, two smallest lin, every ang) with the report's values beside mg's."""
    pcs, lins = _axis(t, "hybrid", "pc"), _axis(t, "hybrid", "lin")
    lines = ["# Hybrid graphs, Figure-8 excerpt", ""]
    if pcs.size == 0:
        return "\n".join(lines + ["No hybrid graphs in this sweep.", ""])
    ref = {(p, lin, a): (n, d, dist) for p, lin, a, n, d, dist in REPORT_FIGURE8}
    lines += ["mg's numbers on this data; the report's Figure 8 values beside them where the thresholds match. "
              "Walk distance: mean ± standard deviation over the walks' seeds.", "",
              "| pc (m²) | lin (kg·m/s) | ang (kg·m²/s) | nodes | edges | transitions | edge density (report formula) "
              "| density (directed) | coverage | average aligned distance, walk (m²) | mean D, all transitions (m²) "
              "| report: nodes | report: density (as printed) | report: distance |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for lin in lins[:2]:
        for r in _sel(t, "hybrid", pc=pcs[0], lin=lin):
            key = (round(float(t["pc"][r]), 6), round(float(t["lin"][r]), 6), round(float(t["ang"][r]), 6))
            rn, rd, rdist = ref.get(key, (None, None, None))
            walk = (f"{g3(t['walk_mean_D'][r])} ± {g3(t['walk_std_D'][r])}" if math.isfinite(t["walk_mean_D"][r])
                    else "—")
            lines.append(
                f"| {t['pc'][r]:g} | {t['lin'][r]:g} | {t['ang'][r]:g} | {int(t['nodes'][r])} | {int(t['edges'][r])} "
                f"| {int(t['transitions'][r])} | {g3(t['density_report'][r])} | {g3(t['density_directed'][r])} | "
                f"{100 * t['coverage'][r]:.0f} % | {walk} | {g3(t['mean_D'][r])} | {rn if rn is not None else '—'} | "
                f"{g3(rd) if rd is not None else '—'} | {g3(rdist) if rdist is not None else '—'} |")
    return "\n".join(lines) + "\n"


def claims_markdown(claims: list[Claim]) -> str:
    lines = ["| # | the report says | on this data | measured |", "|---|---|---|---|"]
    for i, c in enumerate(claims, 1):
        lines.append(f"| {i} | {c.statement} | **{c.verdict}** | {c.measured} |")
    return "\n".join(lines) + "\n"


def header_markdown(result: SweepResult, title: str) -> str:
    info, tm = result.info, result.timings
    grid = info.get("grid", {})
    graphs = grid.get("graphs", {})
    walk = info.get("walk", {})
    lines = [f"# {title}", ""]
    if info:
        lines.append(f"Data: `{info.get('path', '?')}`, skeleton group {info.get('group')}, "
                     f"{len(info.get('clips', []))} clips ({', '.join(info.get('clips', []))}), "
                     f"{info.get('frames')} frames at {g3(info.get('fps'))} fps, window k = {info.get('window')}; "
                     f"candidates: {info.get('candidates', {}).get('pointcloud')} point-cloud, "
                     f"{info.get('candidates', {}).get('momentum')} momentum.")
        pcc = info.get("pointcloud_candidates") or {}
        if pcc.get("median_lin") is not None:
            lines.append("")
            lines.append(f"Momentum distances of the point-cloud candidates (what the hybrid thresholds cut): median "
                         f"lin {g3(pcc['median_lin'])} kg·m/s, median ang {g3(pcc['median_ang'])} kg·m²/s; "
                         f"{100 * pcc['pass_smallest']:.1f} % pass lin ≤ {pcc['smallest'][0]:g} and ang ≤ "
                         f"{pcc['smallest'][1]:g}, the smallest of the grid (by default the report's Figure 9–10 "
                         "slice).")
        lines.append("")
        lines.append(f"Graphs: {len(result)} ({', '.join(f'{m} {n}' for m, n in graphs.items())}); thresholds pc "
                     f"{_grid_text(grid.get('pc'))} m², lin {_grid_text(grid.get('lin'))} kg·m/s, ang "
                     f"{_grid_text(grid.get('ang'))} kg·m²/s. Walks: {len(walk.get('seeds', []))} seeds "
                     f"({', '.join(str(s) for s in walk.get('seeds', []))}) × {g3(walk.get('seconds'))} s "
                     f"({walk.get('frames')} frames), policy {walk.get('policy')}. "
                     f"Usable graph: coverage ≥ {100 * MIN_COVERAGE:.0f} %.")
        lines.append("")
    if tm:
        lines.append("Time: " + ", ".join(f"{k.removesuffix('_s')} {v:.2f} s" for k, v in tm.items()) + ".")
        lines.append("")
    return "\n".join(lines)


def _grid_text(v) -> str:
    if not v:
        return "—"
    v = list(v)
    if len(v) > 3:
        steps = np.diff(v)
        if np.allclose(steps, steps[0], rtol=1e-6):
            return f"{v[0]:g}…{v[-1]:g} step {steps[0]:.6g}"
    return ", ".join(f"{x:g}" for x in v)


def summary_markdown(result: SweepResult, title: str = "Sweep summary", figures: dict | None = None,
                     report_note: bool = True) -> str:
    t = result.table
    parts = [header_markdown(result, title), "## The report's claims", "", claims_markdown(evaluate_claims(t)), ""]
    parts.append(density_markdown(t))
    if report_note:
        parts.append(report_density_note({"this data": result}).replace("### ", "## ", 1) + "\n")
    if figures:
        parts.append("## Charts\n")
        for key, path in figures.items():
            parts.append(f"![{FIGURES[key][0]}]({path})\n")
    return "\n".join(parts)


# ----------------------------------------------------------------------------------------------------------------
# Charts

# key → (caption, file name)
FIGURES = {
    "fig4": ("Figure 4: average distance against the point-cloud threshold", "fig4_pc_distance.png"),
    "fig5": ("Figure 5: edge density against the point-cloud threshold", "fig5_pc_density.png"),
    "fig6": ("Figure 6: momentum alone, average distance against the linear threshold", "fig6_momentum_distance.png"),
    "fig7": ("Figure 7: momentum alone, edge density against the linear threshold", "fig7_momentum_density.png"),
    "fig9": ("Figure 9: average distance, hybrid against point cloud", "fig9_hybrid_vs_pc_distance.png"),
    "fig10": ("Figure 10: edge density, hybrid against point cloud", "fig10_hybrid_vs_pc_density.png"),
    "density": ("Density explained: nodes, edges per node, both densities and coverage", "density_explained.png"),
    "scatter": ("Edge density against node count, every graph of the sweep", "density_vs_nodes.png"),
}


def write_charts(t: dict, outdir: str | Path, prefix: str = "", title: str = "") -> dict[str, Path]:
    """Write the charts that the table's modes allow into `outdir` (PNG, matplotlib Agg); returns key → path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    outdir = Path(outdir)
    written: dict[str, Path] = {}
    have = {m: bool(np.any(t["mode"] == m)) for m in ("pointcloud", "momentum", "hybrid")}
    sup = f"{title}: " if title else ""

    def save(key, fig):
        path = outdir / f"{prefix}{FIGURES[key][1]}"
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=100, metadata={"Software": None})
        plt.close(fig)
        atomic_write(path, lambda f: f.write(buf.getvalue()), mode="wb")
        written[key] = path

    pc = _sel(t, "pointcloud")
    if have["pointcloud"]:
        fig, ax = plt.subplots(figsize=(6.4, 4.0))
        _walk_curve(ax, t, pc, "pc", "point cloud (walk mean ± sd)", "C0")
        ax.plot(t["pc"][pc], t["mean_D"][pc], "--", color="C0", alpha=0.6,
                label="point cloud, mean D of all transitions")
        lo, hi = REPORT["pc_distance_range"]
        if pc.size:
            ax.plot([t["pc"][pc][0], t["pc"][pc][-1]], [lo, hi], "k^", label="report (end points)")
        _finish(ax, "point-cloud threshold pc (m²)", "average aligned distance (m²)", sup + FIGURES["fig4"][0])
        save("fig4", fig)

        fig, ax = plt.subplots(figsize=(6.4, 4.0))
        ax.plot(t["pc"][pc], _live(t, pc, "density_report"), "o-", color="C0",
                label="density_report 2|E|/(|V|(|V|−1))")
        ax.plot(t["pc"][pc], _live(t, pc, "density_directed"), "s:", color="C0", alpha=0.6, label="density_directed")
        _finish(ax, "point-cloud threshold pc (m²)", "edge density", sup + FIGURES["fig5"][0])
        save("fig5", fig)

    if have["momentum"]:
        angs = _axis(t, "momentum", "ang")
        show = list(dict.fromkeys([angs[0], angs[len(angs) // 2], angs[-1]]))
        for key, col, ylabel in (("fig6", "walk_mean_D", "average aligned distance (m²)"),
                                 ("fig7", "density_report", "edge density (report formula)")):
            fig, ax = plt.subplots(figsize=(6.4, 4.0))
            curves: list[tuple[list[float], np.ndarray]] = []  # identical curves share one line and one label
            for a in show:
                rows = _sel(t, "momentum", ang=a)
                same = [c for c in curves if np.array_equal(t[col][c[1]], t[col][rows], equal_nan=True)]
                if same:
                    same[0][0].append(a)
                else:
                    curves.append(([a], rows))
            for i, (angs_c, rows) in enumerate(curves):
                style = "o-" if i == 0 else ".--"
                label = "momentum, ang " + " = ".join(f"{a:g}" for a in angs_c)
                if col == "walk_mean_D":
                    _walk_curve(ax, t, rows, "lin", label, f"C{i + 1}", style)
                else:
                    ax.plot(t["lin"][rows], _live(t, rows, col), style, color=f"C{i + 1}", label=label)
            _finish(ax, "linear momentum threshold lin (kg·m/s)", ylabel, sup + FIGURES[key][0])
            save(key, fig)

    if have["hybrid"] and have["pointcloud"]:
        slices = hybrid_slices(t)
        for key, col, ylabel in (("fig9", "walk_mean_D", "average aligned distance (m²)"),
                                 ("fig10", "density_report", "edge density (report formula)")):
            fig, ax = plt.subplots(figsize=(6.4, 4.0))
            if col == "walk_mean_D":
                _walk_curve(ax, t, pc, "pc", "point cloud", "C0")
            else:
                ax.plot(t["pc"][pc], _live(t, pc, col), "o-", color="C0", label="point cloud")
            for i, (lin, ang) in enumerate(slices):
                rows = _sel(t, "hybrid", lin=lin, ang=ang)
                nv = t["nodes"][rows]
                size = "no graph" if nv.size == 0 else (f"{nv.min()} nodes" if nv.min() == nv.max()
                                                        else f"{nv.min()}–{nv.max()} nodes")
                label = f"hybrid, lin {lin:g}, ang {ang:g}, {size}" + (" (report's slice)" if i == 0 else "")
                style = "s-" if i == 0 else ".--"
                if col == "walk_mean_D":
                    _walk_curve(ax, t, rows, "pc", label, f"C{i + 1}", style)
                else:
                    ax.plot(t["pc"][rows], _live(t, rows, col), style, color=f"C{i + 1}", label=label)
            if col == "density_report":
                ax.set_yscale("log")
            _finish(ax, "point-cloud threshold pc (m²)", ylabel, sup + FIGURES[key][0])
            save(key, fig)

        fig, axes = plt.subplots(2, 2, figsize=(9.6, 6.4), sharex=True)
        panels = (("nodes", "nodes |V|"), ("edges_per_node", "edges per node |E|/|V|"),
                  ("density_report", "density_report (solid), before pruning (dotted)"), ("coverage", "coverage"))
        for ax, (col, name) in zip(axes.ravel(), panels):
            curves = [("point cloud", pc, "C0")] + [
                (f"hybrid {lin:g}/{ang:g}", _sel(t, "hybrid", lin=lin, ang=ang), f"C{i + 1}")
                for i, (lin, ang) in enumerate(slices)]
            for label, rows, color in curves:
                rows = rows[t["nodes"][rows] >= 2]
                ax.plot(t["pc"][rows], t[col][rows], ".-", color=color, label=label)
                if col == "density_report":
                    ax.plot(t["pc"][rows], t["before_density_report"][rows], ":", color=color)
            if col == "density_report":
                ax.set_yscale("log")
            ax.set_title(name, fontsize=9)
            ax.grid(alpha=0.3)
        axes[0, 0].legend(fontsize=7)
        for ax in axes[1]:
            ax.set_xlabel("point-cloud threshold pc (m²)")
        fig.suptitle(sup + FIGURES["density"][0], fontsize=10)
        fig.tight_layout()
        save("density", fig)

    live = np.flatnonzero(t["nodes"] >= 2)
    if live.size:
        fig, ax = plt.subplots(figsize=(6.4, 4.0))
        for i, mode in ((2, "hybrid"), (1, "momentum"), (0, "pointcloud")):  # point cloud (10 graphs) on top
            rows = live[t["mode"][live] == mode]
            if rows.size:
                ax.scatter(t["nodes"][rows], t["density_report"][rows], s=24 if i == 0 else 8,
                           alpha=0.9 if i == 0 else 0.5, color=f"C{i}", label=mode, zorder=3 - i)
        v = np.geomspace(max(2, t["nodes"][live].min()), t["nodes"][live].max(), 50)
        for epn, style in ((1.0, ":"), (2.0, "--"), (4.0, "-.")):
            ax.plot(v, 2 * epn / (v - 1), style, color="k", lw=0.8, label=f"|E|/|V| = {epn:g}")
        ax.set_xscale("log")
        ax.set_yscale("log")
        _finish(ax, "nodes |V| (pruned graph)", "density_report 2|E|/(|V|(|V|−1))", sup + FIGURES["scatter"][0])
        save("scatter", fig)
    return written


def _live(t, rows, col):
    """`col` of `rows`, NaN where the graph has fewer than 2 nodes (its density is 0 by convention: not plotted)."""
    v = t[col][rows].astype(float)
    v[t["nodes"][rows] < 2] = np.nan
    return v


def _walk_curve(ax, t, rows, x, label, color, style="o-"):
    xs, m, s = t[x][rows], t["walk_mean_D"][rows], t["walk_std_D"][rows]
    ax.errorbar(xs, m, yerr=np.nan_to_num(s), fmt=style, color=color, capsize=2, label=label)
    lo, hi = t["walk_min_D"][rows], t["walk_max_D"][rows]
    ax.fill_between(xs, lo, hi, color=color, alpha=0.12, linewidth=0)


def _finish(ax, xlabel, ylabel, title):
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    import textwrap

    ax.set_title("\n".join(textwrap.wrap(title, 72)), fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    ax.figure.tight_layout()


# ----------------------------------------------------------------------------------------------------------------
# One sweep folder


def write_outputs(result: SweepResult, outdir: str | Path, *, charts: bool = True, title: str = "Sweep summary"
                  ) -> dict[str, Path]:
    """results.csv, table.md, summary.md, info.json and (unless charts=False) the PNG charts, in `outdir`."""
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    files = {"results": outdir / "results.csv", "table": outdir / "table.md", "summary": outdir / "summary.md",
             "info": outdir / "info.json"}
    write_csv(result.table, files["results"])
    figures = write_charts(result.table, outdir) if charts else {}
    atomic_write(files["table"], lambda f: f.write(figure8_markdown(result.table)))
    rel = {k: p.name for k, p in figures.items()}
    atomic_write(files["summary"], lambda f: f.write(summary_markdown(result, title, rel)))
    claims = [c.__dict__ for c in evaluate_claims(result.table)]
    payload = {"info": result.info, "timings": result.timings, "claims": claims}
    atomic_write(files["info"], lambda f: f.write(json.dumps(payload, indent=2, default=_json_num) + "\n"))
    files.update({f"chart_{k}": p for k, p in figures.items()})
    return files


def _json_num(o):
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    raise TypeError(type(o).__name__)


# ----------------------------------------------------------------------------------------------------------------
# docs/experiment.md


REGENERATE = "python -m mgcore.sweep_report --data ../shared/data/bvh --docs docs"


def run_dataset(path: Path, fps: float = 30.0, seconds: float = 60.0, seeds=(0, 1, 2, 3, 4), progress=None
                ) -> SweepResult:
    from mgcore.sweep import REPORT_GRID, prepare, run_sweep

    t0 = time.perf_counter()
    group, db, tm = prepare(path, fps=fps)
    res = run_sweep(db, group, REPORT_GRID, seconds=seconds, seeds=seeds, progress=progress)
    res.info["path"] = str(path)
    res.timings = {**tm, **res.timings, "total_s": time.perf_counter() - t0}
    return res


def experiment_markdown(results: dict[str, SweepResult], figures: dict[str, dict[str, str]]) -> str:
    """docs/experiment.md from the sweeps of each data set (name → result) and their chart paths."""
    infos = [r.info for r in results.values()]
    windows = sorted({i.get("window") for i in infos})
    walk = infos[0].get("walk", {}) if infos else {}
    data_s = ", ".join(f"{n}: {r.info.get('frames')} frames = {r.info.get('frames', 0) / r.info.get('fps', 30):.1f} s "
                       f"in {len(r.info.get('clips', []))} clips" for n, r in results.items())
    lines = ["# The report's experiment, reproduced (`mg sweep`)", "",
             f"Regenerate this page, its charts and the numbers in it with one command from the project root: "
             f"`{REGENERATE}` (well under a minute). Everything below the method is generated from the sweeps; "
             "per-graph numbers are in each sweep's results.csv (`mg sweep DIR --out OUTDIR`, which also writes the "
             "same summary, table and charts for any folder).", "",
             "## Method", "",
             "The report (section 3.2) built one motion graph per threshold combination and measured its node count, "
             "its edge density 2|E|/(|V|(|V|−1)) and the *average aligned distance*: the mean point-cloud distance D "
             "of the transitions taken while the animation ran. mg does the same per data set:", "",
             "- grids as in the report: point cloud alone over pc = 0.003…0.030 m² (10 graphs), momentum alone over "
             "lin = 10…100 kg·m/s × ang = 1.5…15 kg·m²/s (100), hybrid over all three (1,000): 1,110 graphs; the "
             "report printed the units of lin and ang swapped, mg uses kg·m/s for linear and kg·m²/s for angular "
             "momentum;",
             f"- one distance database per data set at {g3(infos[0].get('fps')) if infos else '—'} fps (window k = "
             f"{', '.join(str(w) for w in windows)} frames, uniform joint weights), candidates = strict local minima "
             "(mgcore.distance), graphs pruned to the largest strongly connected component (mgcore.graph);",
             f"- the average aligned distance from {len(walk.get('seeds', []))} seeded random walks of "
             f"{g3(walk.get('seconds'))} s ({walk.get('policy')} choice at each node, the walker of `mg walk`, "
             "replayed without poses), reported as mean ± standard deviation over the seeds; also the mean D over "
             "all transitions of the graph, which needs no walk;",
             f"- best-case comparisons use *usable* graphs, covering at least {100 * MIN_COVERAGE:.0f} % of the "
             "frames (a 2-node graph has one transition and a density of 2); the unfiltered figure is given too.",
             "", f"The report's data (its Figure 2: {len(REPORT_CLIP_SECONDS)} walking clips, "
             f"{sum(REPORT_CLIP_SECONDS):.0f} s) is not available. The shared data sets are smaller and more varied "
             f"({data_s}), so the shapes of the curves and the direction of each effect are the point of "
             "comparison, not the values.", ""]
    names = list(results)
    lines += ["## Verdicts at a glance", "", "| the report says | " + " | ".join(names) + " |",
              "|---|" + "---|" * len(names)]
    per = {n: evaluate_claims(r.table) for n, r in results.items()}
    keys = list(dict.fromkeys(c.key for cs in per.values() for c in cs))
    for k in keys:
        stmt = next(c.statement for cs in per.values() for c in cs if c.key == k)
        cells = [next((c.verdict for c in per[n] if c.key == k), "—") for n in names]
        lines.append(f"| {stmt} | " + " | ".join(f"**{v}**" for v in cells) + " |")
    lines += ["", "## The report's numbers against mg's", "",
              "| quantity | report | " + " | ".join(names) + " |", "|---|---|" + "---|" * len(names)]
    for label, key, reported, fmt in COMPARISON:
        cells = []
        for n in names:
            c = next((c for c in per[n] if c.key == key), None)
            cells.append(fmt(c.numbers) if c is not None else "—")
        lines.append(f"| {label} | {reported} | " + " | ".join(cells) + " |")
    lines += ["", report_density_note(results), ""]
    lines += ["", "Compute time of the whole default sweep, database build included (this machine, 2 shared cores; the "
              "whole `mg sweep` command, charts and start-up included, is timed in benchmarks.md, section Sweep):", "",
              "| data set | graphs | load | momentum | database | graphs | walks | total |",
              "|---|---|---|---|---|---|---|---|"]
    for n, r in results.items():
        tm = r.timings
        lines.append(f"| {n} | {len(r)} | " + " | ".join(f"{tm.get(k, math.nan):.2f} s" for k in
                     ("load_s", "momentum_s", "database_s", "graphs_s", "walks_s", "total_s")) + " |")
    lines.append("")
    for n, r in results.items():
        body = summary_markdown(r, title=f"{n}", figures=None, report_note=False).split("\n")
        body[0] = f"## {n}"
        body = [("#" + ln if ln.startswith("## ") and i > 0 else ln) for i, ln in enumerate(body)]
        lines += body
        lines += ["", "### Figure-8 excerpt", ""]
        lines += figure8_markdown(r.table).split("\n")[2:]
        lines += ["### Charts", ""]
        for key, path in figures.get(n, {}).items():
            lines.append(f"![{n}: {FIGURES[key][0]}]({path})")
            lines.append("")
    return "\n".join(lines).rstrip() + "\n"


# (label, claim key, the report's value, how to print mg's from the claim's numbers)
COMPARISON = [
    ("point cloud: average distance at the smallest → largest pc", "pc_distance_grows",
     f"{g3(REPORT['pc_distance_range'][0])} → {g3(REPORT['pc_distance_range'][1])}",
     lambda n: f"{g3(n['first'])} → {g3(n['last'])} (ρ {rho_s(n['rho_walk'])})"),
    ("point cloud: density against pc", "pc_density_grows", "grows", lambda n: f"ρ {rho_s(n['rho_density'])}"),
    ("momentum: average distance against lin (smallest ang)", "momentum_distance_falls", "falls",
     lambda n: f"ρ {rho_s(n['rho'])}"),
    ("momentum: density against lin (smallest ang)", "momentum_density_grows", "grows",
     lambda n: f"ρ {rho_s(n['rho_density'])}"),
    ("momentum best / point cloud best average distance", "momentum_far_worse", "much higher",
     lambda n: f"{g3(n['ratio'])}×"),
    ("hybrid vs momentum, best average distance", "hybrid_vs_momentum_distance",
     f"−{REPORT['hybrid_vs_momentum_distance_pct']:g} %",
     lambda n: f"{_chg(n['reduction_pct'])} (equal lin, ang: median {_chg(n['matched_median_pct'])})"),
    ("hybrid vs point cloud, best average distance", "hybrid_vs_pc_distance",
     f"−{REPORT['hybrid_vs_pc_distance_pct']:g} %",
     lambda n: f"{_chg(n['reduction_pct'])} (equal pc: median {_chg(n['matched_median_pct'])})"),
    ("hybrid density against pc", "hybrid_density_falls", "falls",
     lambda n: f"median ρ {rho_s(n['median_rho_pc'])}"),
    ("hybrid density vs point cloud", "hybrid_density_below_pc", f"−{REPORT['hybrid_vs_pc_density_pct']:g} %",
     lambda n: f"{_chg(n['reduction_pct'])} (edges per node ×{g3(n['median_edges_per_node_ratio'])}, nodes "
     f"×{g3(n['median_nodes_ratio'])})"),
    ("hybrid density vs momentum", "hybrid_density_below_momentum",
     f"−{REPORT['hybrid_vs_momentum_density_pct']:g} %", lambda n: _chg(n["reduction_pct"])),
]


def _chg(reduction_pct) -> str:
    """A reduction in percent as a signed change: 19 → "−19.0 %", −5 → "+5.0 %"."""
    if reduction_pct is None or not math.isfinite(reduction_pct):
        return "—"
    v = -reduction_pct
    return f"{'+' if v >= 0 else '−'}{abs(v):.1f} %"


def report_implied_edges() -> dict[str, np.ndarray]:
    """|E| implied by each Figure-8 row under both density formulas: "report" (|E| = d·|V|(|V|−1)/2, the formula
    the report prints) and "directed" (|E| = d·|V|(|V|−1)). `[20]` each."""
    v = np.array([r[3] for r in REPORT_FIGURE8], float)
    d = np.array([r[4] for r in REPORT_FIGURE8], float)
    return {"nodes": v, "report": d * v * (v - 1) / 2, "directed": d * v * (v - 1)}


def report_density_note(results: dict[str, SweepResult]) -> str:
    """Which formula the report's Figure-8 densities fit (an edge count must be an integer), its graphs' edges per
    node, and mg's."""
    imp = report_implied_edges()

    def whole(e):
        return bool(np.all(np.abs(e - np.round(e)) < 0.01))

    fits = [k for k in ("report", "directed") if whole(imp[k])]
    lines = ["### The report's density numbers", ""]
    for k, name in (("report", "2|E|/(|V|(|V|−1)) (the formula it prints)"), ("directed", "|E|/(|V|(|V|−1))")):
        e = imp[k]
        bad = int(np.count_nonzero(np.abs(e - np.round(e)) >= 0.01))
        counts = ", ".join(sorted({f"{x:g}" for x in np.round(e, 2)}, key=float))
        fit = "whole numbers in every row" if bad == 0 else f"a fractional edge count in {bad} of {e.size} rows"
        lines.append(f"- Read as {name}, Figure 8's rows need |E| = {counts}: {fit}.")
    if fits == ["directed"]:
        lines.append("- So the report's densities are |E|/(|V|(|V|−1)), the directed density (networkx.density of a "
                     "DiGraph, mg's density_directed), not the formula the report prints: compare its values with "
                     "mg's density_directed.")
    elif fits == ["report"]:
        lines.append("- So the report's densities match the formula it prints.")
    e = imp[fits[0]] if fits else imp["directed"]
    v = imp["nodes"]
    epn = e / v
    d = np.array([r[4] for r in REPORT_FIGURE8], float)
    a, b = int(np.argmin(v)), int(np.argmax(v))
    dl_d, dl_epn, dl_size = math.log(d[b] / d[a]), math.log(epn[b] / epn[a]), -math.log((v[b] - 1) / (v[a] - 1))
    lines.append(f"- Its graphs then have {epn.min():.2f}–{epn.max():.2f} edges per node. From its smallest graph "
                 f"({v[a]:.0f} nodes) to its largest ({v[b]:.0f}) the density changes by Δlog {dl_d:+.2f} = "
                 f"{dl_epn:+.2f} (edges per node) {dl_size:+.2f} (size); ρ(|V|, density) = {rho_s(spearman(v, d))}"
                 + (": the size part dominates." if abs(dl_size) > abs(dl_epn) and dl_d < 0
                    else "."))
    ours = []
    for n, r in results.items():
        t = r.table
        live = t["edges_per_node"][t["nodes"] >= 3]
        if live.size:
            ours.append(f"{n} {g3(float(np.median(live)))} (range {live.min():.2f}–{live.max():.2f})")
    lines.append("- Edges per node in mg's graphs (median over graphs of 3+ nodes): "
                 + ("; ".join(ours) if ours else "—") + ".")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run the default sweep on each data set and (re)write docs/experiment.md and docs/figures/<set>_*.png."""
    p = argparse.ArgumentParser(prog="python -m mgcore.sweep_report", description=main.__doc__)
    p.add_argument("--data", default="../shared/data/bvh", help="folder holding one sub-folder per data set")
    p.add_argument("--sets", default="games105,cmu131", help="comma list of data-set folders (default %(default)s)")
    p.add_argument("--docs", default="docs", help="docs folder to write experiment.md and figures/ into")
    p.add_argument("--keep", default=None, metavar="DIR", help="also keep each sweep's outputs in DIR/<set>/")
    args = p.parse_args(argv)
    data, docs = Path(args.data), Path(args.docs)
    results, figures = {}, {}
    for name in [s.strip() for s in args.sets.split(",") if s.strip()]:
        path = data / name
        if not path.is_dir():
            print(f"{path}: no such folder", file=sys.stderr)
            return 2
        print(f"sweeping {path} …", file=sys.stderr)
        res = run_dataset(path)
        results[name] = res
        written = write_charts(res.table, docs / "figures", prefix=f"{name}_", title=name)
        figures[name] = {k: f"figures/{v.name}" for k, v in written.items()}
        if args.keep:
            write_outputs(res, Path(args.keep) / name, title=f"Sweep summary: {name}")
        print(f"  {len(res)} graphs in {res.timings['total_s']:.2f} s", file=sys.stderr)
    text = experiment_markdown(results, figures)
    atomic_write(docs / "experiment.md", lambda f: f.write(text))
    print(f"wrote {docs / 'experiment.md'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
