"""The write-up of a sweep: summary.md, table.md, info.json, fronts.csv and docs/experiment.md."""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mgcore.base.atomic import atomic_write, atomic_write_json
from mgcore.study.charts import FIGURES, write_charts
from mgcore.study.stats import (
    BOOTSTRAP_RESAMPLES,
    COVERAGE_LEVELS,
    Boot,
    FrontComparison,
    axis_values,
    bootstrap,
    density_analysis,
    front_at,
    front_pick,
    front_table,
    g3,
    hybrid_slices,
    in_grid,
    matched_pc,
    mode_rows,
    select,
    spearman,
)
from mgcore.study.sweep import SWEEP_MODES, SweepResult, write_csv
from mgcore.study.verdicts import (
    FAIR_PAIRS,
    METRICS,
    REPORT,
    REPORT_CLIP_SECONDS,
    REPORT_FIGURE8,
    Claim,
    evaluate_claims,
    fair_comparisons,
    p_s,
    pct,
    rho_s,
)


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
    hyb = select(t, "hybrid")
    match = matched_pc(t, hyb)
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
    pc = select(t, "pointcloud")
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
                hit = select(t, "hybrid", pc=t["pc"][r], lin=sl[0], ang=sl[1])
                q = int(hit[0]) if hit.size else -1
            if q < 0:
                row.append("—")
                continue
            row.append(f"{int(t['nodes'][q])} · {g3(t['density_report'][q])} · {g3(t['density_directed'][q])} · "
                       f"{t['edges_per_node'][q]:.2f} · {100 * t['coverage'][q]:.0f} %"
                       if t["nodes"][q] else "empty")
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"




def figure8_markdown(t: dict) -> str:
    """The Figure-8 excerpt (hybrid, smallest pc, two smallest lin, every ang) with the report's values beside mg's."""
    pcs, lins = axis_values(t, "hybrid", "pc"), axis_values(t, "hybrid", "lin")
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
        for r in select(t, "hybrid", pc=pcs[0], lin=lin):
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
    lines = ["| # | the report says | on this data (the report's statistic) | measured | fair comparison |",
             "|---|---|---|---|---|"]
    for i, c in enumerate(claims, 1):
        lines.append(f"| {i} | {c.statement} | **{c.verdict}** | {c.measured} | {c.fair or '—'} |")
    return "\n".join(lines) + "\n"


@dataclass
class Analysis:
    """Everything the write-up says about one sweep, computed once: bootstrap replicates, claims, fair comparisons
    at equal coverage and at equal transitions per second."""

    result: SweepResult
    boot: Boot | None
    claims: list[Claim]
    fair: list[FrontComparison]
    fair_tps: list[FrontComparison]
    power: object = None  # mgcore.study.power.Study: the verdicts with power and the calibration


def analyse(result: SweepResult, resamples: int = BOOTSTRAP_RESAMPLES) -> Analysis:
    from mgcore.study.power import study

    boot = bootstrap(result, resamples)
    t = result.table
    st = study(result.evaluation) if result.evaluation is not None else None
    return Analysis(result, boot, evaluate_claims(t, boot), fair_comparisons(t, boot, "coverage"),
                    fair_comparisons(t, boot, "transitions_per_s"), st)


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
                     f"candidates ({info.get('candidate_rule', 'minima')} rule): "
                     f"{info.get('candidates', {}).get('pointcloud')} point-cloud, "
                     f"{info.get('candidates', {}).get('momentum')} momentum; momentum pairing "
                     f"{info.get('momentum_pairing', 'endpoints')}.")
        pcc = info.get("pointcloud_candidates") or {}
        if pcc.get("median_lin") is not None:
            lines.append("")
            lines.append(f"Momentum distances of the point-cloud candidates (what the hybrid thresholds cut): median "
                         f"lin {g3(pcc['median_lin'])} kg·m/s, median ang {g3(pcc['median_ang'])} kg·m²/s; "
                         f"{100 * pcc['pass_smallest']:.1f} % pass lin ≤ {pcc['smallest'][0]:g} and ang ≤ "
                         f"{pcc['smallest'][1]:g}, the smallest of the grid (by default the report's Figure 9–10 "
                         "slice).")
        lines.append("")
        fine = info.get("fine") or {}
        fine_txt = (", fair comparison: " + ", ".join(f"{m} {n}" for m, n in fine.get("graphs", {}).items() if n)
                    if fine else "")
        lines.append(f"Graphs: {len(result)} (report's grids: {', '.join(f'{m} {n}' for m, n in graphs.items())}"
                     f"{fine_txt}); report's thresholds pc {_grid_text(grid.get('pc'))} m², lin "
                     f"{_grid_text(grid.get('lin'))} kg·m/s, ang {_grid_text(grid.get('ang'))} kg·m²/s. Walks: "
                     f"{len(walk.get('seeds', []))} seeds ({_seeds_text(walk.get('seeds', []))}) × "
                     f"{g3(walk.get('seconds'))} s ({walk.get('frames')} frames), policy {walk.get('policy')}, at "
                     f"least {g3(walk.get('min_transition_s', 0.0))} s between transitions.")
        sk = info.get("skate") or {}
        if sk:
            lines.append("")
            cf = sk.get("source_contact_fraction")
            lines.append(f"Foot skate (MANN, METHOD.md §7) of the source clips themselves: "
                         f"{g3(sk.get('source_foot_skate_m_s'))} m/s (floor per clip, {g3(min(sk['floor_m']))}…"
                         f"{g3(max(sk['floor_m']))} m; toes in contact in "
                         f"{'—' if cf is None else f'{100 * cf:.0f}'} % of toe-frames). A walk is measured as "
                         "`mg walk --json` measures it (mgcore.physics.quality): every frame on the floor of the "
                         "source clip it came from, blends interpolated, on the raw blends (no footskate cleanup).")
        lines.append("")
    if tm:
        lines.append("Time: " + ", ".join(f"{k.removesuffix('_s')} {v:.2f} s" for k, v in tm.items()) + ".")
        lines.append("")
    return "\n".join(lines)


def _seeds_text(seeds) -> str:
    seeds = list(seeds)
    if len(seeds) > 3 and seeds == list(range(seeds[0], seeds[0] + len(seeds))):
        return f"{seeds[0]}…{seeds[-1]}"
    return ", ".join(str(s) for s in seeds)


def _grid_text(v) -> str:
    if not v:
        return "—"
    v = list(v)
    if len(v) > 3:
        steps = np.diff(v)
        if np.allclose(steps, steps[0], rtol=1e-6):
            return f"{v[0]:g}…{v[-1]:g} step {steps[0]:.6g}"
    return ", ".join(f"{x:g}" for x in v)


SHOW_LEVELS = (0.25, 0.5, 0.75)  # coverage levels printed in the tables (the verdicts use every level)


def _at(c: FrontComparison, level: float) -> str:
    hit = np.flatnonzero(np.isclose(c.levels, level))
    if hit.size == 0:
        return "—"
    i = int(hit[0])
    lo, hi = c.lo_pct[i], c.hi_pct[i]
    ci = f" [{lo:+.1f}, {hi:+.1f}]" if math.isfinite(lo) and math.isfinite(hi) else ""
    return f"{c.change_pct[i]:+.1f} %{ci}"


def fair_table(comparisons: list[FrontComparison], levels=SHOW_LEVELS) -> list[str]:
    head = "".join(f" change at {'coverage' if not comparisons or comparisons[0].x == 'coverage' else 'x'} "
                   f"{lv:g} [95 % CI] |" for lv in levels)
    lines = [f"| metric | a vs b | verdict | significantly lower / higher / levels | median change |{head}",
             "|---|---|---|---|---|" + "---|" * len(levels)]
    for c in comparisons:
        cells = "".join(f" {_at(c, lv)} |" for lv in levels)
        lines.append(f"| {METRICS.get(c.metric, c.metric)} | {c.a} vs {c.b} | **{c.verdict()}** | {c.lower} / "
                     f"{c.higher} / {c.n} | {c.median_change():+.1f} % |{cells}")
    return lines


def fair_markdown(an: Analysis, heading: str = "##") -> str:
    """The fair comparison (METHOD.md §10): fronts at equal coverage and at equal transitions per second."""
    if not an.fair:
        return ""
    b = an.boot
    lines = [f"{heading} The fair comparison: fronts at equal coverage", "",
             "Each metric's graphs (the report's grid and a fine grid at quantiles of the metric's own candidate "
             "values) give a Pareto front: the lowest mean walk transition D (or foot skate) reachable at a coverage "
             "or beyond. Fronts are compared at each coverage level 0.05…0.95 where both exist; the change is a "
             "against b (negative: a is lower, better), with a 95 % bootstrap interval over walk seeds and source "
             f"clips ({b.n if b else 0} resamples, seed {b.seed if b else '—'}) in which both fronts are re-selected. "
             "Each front's graph at a level is picked on half of the walk seeds and valued on the other half: a "
             "metric swept over more graphs gains nothing from picking its luckiest walks. "
             "*random* is the control: for each fine hybrid graph, a graph keeping the same number of point-cloud "
             "candidates (D ≤ the same pc) chosen at random; if hybrid does not beat random, its momentum thresholds "
             "help only by filtering harder.", ""]
    lines += fair_table(an.fair)
    lines += ["", "At equal transitions per second (levels 0.05/s apart; how often the walk changes clip):", ""]
    lines += fair_table(an.fair_tps, levels=())
    lines.append("")
    lines.append(fair_statement(an))
    lines.append("")
    return "\n".join(lines)


def lowest_fronts(t: dict, boot: Boot | None, metric: str, modes=("pointcloud", "momentum", "hybrid", "force"),
                  levels=COVERAGE_LEVELS) -> dict[str, int]:
    """How many coverage levels each mode's front is the lowest at (held-out values; levels where every mode of
    `modes` that was swept has a front)."""
    vals = {}
    for mode in modes:
        rows = mode_rows(t, mode)
        rows = rows[np.isfinite(t[metric][rows])] if metric in t else rows[:0]
        if rows.size == 0:
            continue
        held = boot.held.get(metric) if boot is not None else None
        if held is None:
            vals[mode] = front_at(t["coverage"][rows], t[metric][rows], np.asarray(levels))
        else:
            vals[mode] = front_pick(t["coverage"][rows], held.select[rows], held.value[rows], np.asarray(levels))
    if not vals:
        return {}
    m = np.stack(list(vals.values()))  # [modes, L]
    ok = np.all(np.isfinite(m), axis=0)
    wins = np.argmin(np.where(np.isfinite(m), m, np.inf)[:, ok], axis=0)
    return {mode: int(np.count_nonzero(wins == i)) for i, mode in enumerate(vals)}


def fair_statement(an: Analysis) -> str:
    """Per metric: at equal coverage, which of point cloud, momentum, hybrid and force has the lowest front, and
    each against point cloud and against the random control, with the interval at coverage 0.5."""
    out = []
    t = an.result.table
    for metric, name in METRICS.items():
        cs = [c for c in an.fair if c.metric == metric and c.b in ("pointcloud", "random")]
        if not cs:
            continue
        wins = lowest_fronts(t, an.boot, metric)
        total = sum(wins.values())
        lead = (f"lowest front at the {total} coverage levels where all four exist: "
                + ", ".join(f"{m} {k}" for m, k in sorted(wins.items(), key=lambda kv: -kv[1])) + ". ") if total else ""
        parts = []
        for c in cs:
            parts.append(f"{c.a} vs {c.b}: {c.verdict()} (median {c.median_change():+.1f} %; at coverage 0.5 "
                         f"{_at(c, 0.5)}; significantly lower at {c.lower}, higher at {c.higher} of {c.n} levels)")
        out.append(f"**{name[0].upper() + name[1:]}, at equal coverage:** {lead}" + "; ".join(parts) + ".")
    return "\n\n".join(out)


def graph_model_markdown(result: SweepResult, heading: str = "##") -> str:
    """Nodes and edges per node of the graphs at the report's Figure-8 thresholds, beside the report's."""
    t = result.table
    imp = report_implied_edges()
    v = imp["nodes"]
    epn = imp["directed"] / v
    rows = []
    for p_, lin, ang, *_ in REPORT_FIGURE8:
        hit = select(t, "hybrid", pc=p_, lin=lin, ang=ang)
        if hit.size:
            rows.append(int(hit[0]))
    lines = [f"{heading} Graph model: the report's Figure 8 against mg's graphs", ""]
    rule = result.info.get("candidate_rule", "minima")
    if not rows:
        return "\n".join(lines + ["The sweep has no graph at Figure 8's thresholds.", ""])
    r = np.asarray(rows)
    lines.append(f"At Figure 8's 20 threshold combinations the report's graphs have {int(v.min())}–{int(v.max())} "
                 f"nodes and {epn.min():.2f}–{epn.max():.2f} edges per node; mg's ({rule} candidate rule) have "
                 f"{_span(t['nodes'][r])} nodes and {np.nanmin(t['edges_per_node'][r]):.2f}–"
                 f"{np.nanmax(t['edges_per_node'][r]):.2f} edges per node (before SCC pruning: "
                 f"{_span(t['before_nodes'][r])} nodes).")
    lines.append("")
    return "\n".join(lines)


def _span(v) -> str:
    v = np.asarray(v)
    return "—" if v.size == 0 else f"{int(v.min())}–{int(v.max())}"


def summary_markdown(result: SweepResult, title: str = "Sweep summary", figures: dict | None = None,
                     report_note: bool = True, analysis: Analysis | None = None) -> str:
    an = analysis or analyse(result)
    t = result.table
    from mgcore.study.answer import power_markdown

    parts = [header_markdown(result, title)]
    if an.power is not None:
        parts.append(power_markdown(an.power))
    if an.fair:
        parts.append(fair_markdown(an).replace("## The fair comparison: fronts at equal coverage",
                                               "## Fronts with bootstrap intervals (selection and clip variance)", 1))
    parts += ["## The report's claims", "", "Verdicts on the report's own statistics (rules in "
              "mgcore/study/verdicts.py: a trend needs p < 0.05; intervals are 95 % bootstrap intervals).", "",
              claims_markdown(an.claims), ""]
    parts.append(graph_model_markdown(result))
    parts.append(density_markdown(t))
    if report_note:
        parts.append(report_density_note({"this data": result}).replace("### ", "## ", 1) + "\n")
    if figures:
        parts.append("## Charts\n")
        for key, path in figures.items():
            parts.append(f"![{FIGURES[key][0]}]({path})\n")
    return "\n".join(parts)


FRONT_COLUMNS = ("mode", "metric", "x", "x_value", "value", "lo", "hi", "row", "grid", "pc", "lin", "ang", "grf",
                 "torque", "nodes")


def _csv_cell(v):
    if isinstance(v, (float, np.floating)):
        return repr(float(v)) if math.isfinite(v) else ""  # shortest round-trip text
    return int(v) if isinstance(v, np.integer) else v


def write_fronts_csv(rows: list[dict], path: Path) -> None:
    """fronts.csv: one line per graph on a front (mode, metric, x), its x, metric value and 95 % interval."""
    import csv

    def write(f):
        w = csv.writer(f, lineterminator="\n")
        w.writerow(FRONT_COLUMNS)
        for r in rows:
            w.writerow([_csv_cell(r[c]) for c in FRONT_COLUMNS])

    atomic_write(path, write)


def write_outputs(result: SweepResult, outdir: str | Path, *, charts: bool = True, title: str = "Sweep summary",
                  analysis: Analysis | None = None) -> dict[str, Path]:
    """results.csv, fronts.csv, table.md, summary.md, info.json and (unless charts=False) the PNG charts: written
    into a temp folder that replaces `outdir` as a whole when complete (an interrupted run leaves the old output)."""
    from mgcore.base.atomic import atomic_dir

    outdir = Path(outdir)
    an = analysis or analyse(result)
    names = {"results": "results.csv", "fronts": "fronts.csv", "table": "table.md", "summary": "summary.md",
             "info": "info.json"}
    with atomic_dir(outdir) as tmp:
        tmp = Path(tmp)
        write_csv(result.table, tmp / names["results"])
        write_fronts_csv(front_table(result.table, an.boot, SWEEP_MODES), tmp / names["fronts"])
        figures = write_charts(result.table, tmp, boot=an.boot) if charts else {}
        atomic_write(tmp / names["table"], lambda f: f.write(figure8_markdown(result.table)))
        rel = {k: p.name for k, p in figures.items()}
        atomic_write(tmp / names["summary"], lambda f: f.write(summary_markdown(result, title, rel, analysis=an)))
        payload = {"info": result.info, "timings": result.timings, "claims": [c.__dict__ for c in an.claims],
                   "fair": [_comparison_json(c) for c in an.fair + an.fair_tps],
                   "power": _power_json(an.power)}
        atomic_write_json(tmp / names["info"], payload, indent=2)
    files = {k: outdir / v for k, v in names.items()}
    files.update({f"chart_{k}": outdir / p.name for k, p in figures.items()})
    return files


def _power_json(st) -> dict | None:
    if st is None:
        return None
    cal = st.calibration
    ho = st.evaluation.held_out
    return {"held_out_clips": None if ho is None else {"graphs": ho.graphs, **{
                f"{m}{'_robust' if rob else ''}": c.to_dict() for rob, d in ((False, ho.comparisons), (True, ho.robust))
                for m, c in d.items()}},
            "comparisons": [c.to_dict() for c in st.comparisons], "robust": [c.to_dict() for c in st.robust],
            "calibration": {"aa": cal.aa, "injected": cal.injected, "aa_random": cal.aa_random, "mde": cal.mde,
                            "mde_robust": cal.mde_robust, "realization_sd": cal.realization_sd}}


def _comparison_json(c: FrontComparison) -> dict:
    return {"a": c.a, "b": c.b, "metric": c.metric, "x": c.x, "verdict": c.verdict(), "lower": c.lower,
            "higher": c.higher, "levels": c.levels.tolist(), "change_pct": c.change_pct.tolist(),
            "lo_pct": c.lo_pct.tolist(), "hi_pct": c.hi_pct.tolist()}


# ----------------------------------------------------------------------------------------------------------------
# docs/experiment.md


REGENERATE = "python -m mgcore.study.report --data ../shared/data/bvh --docs docs"
DATA_SETS = "cmu-walks,games105,cmu131,builtin"  # cmu-walks first: the report's setting (one person, ten walks)
NEAR_IDENTICAL_D = 1e-6  # m²: a candidate this close is two (nearly) identical windows


def run_dataset(path: Path, fps: float = 30.0, seconds: float = 60.0, seeds=tuple(range(10)), progress=None,
                fine=True, candidates: str = "minima", grid=None, momentum_pairing: str = "corresponding",
                min_transition_s: float = 1.0, eval_walks: int | None = None) -> SweepResult:
    """The default sweep of `mg sweep` on one data set (database built here, so the time includes it);
    `eval_walks` as run_sweep's (None: the default power design, 0: none)."""
    from mgcore.study.sweep import REPORT_GRID, FineGrids, prepare, run_sweep

    t0 = time.perf_counter()
    group, db, tm = prepare(path, fps=fps, momentum_pairing=momentum_pairing)
    res = run_sweep(db, group, grid or REPORT_GRID, seconds=seconds, seeds=seeds, progress=progress,
                    fine=FineGrids() if fine else None, candidates=candidates, min_transition_s=min_transition_s,
                    eval_walks=eval_walks)
    try:
        res.info["path"] = os.path.relpath(path)  # docs name paths from the project root, not this machine's
    except ValueError:  # another drive (Windows)
        res.info["path"] = str(path)
    res.timings = {**tm, **res.timings, "total_s": time.perf_counter() - t0}
    return res


def figure8_grid():
    """The thresholds of the report's Figure 8 (pc 0.003, lin 10 and 20, every ang), hybrid and point cloud."""
    from mgcore.study.sweep import REPORT_GRID, make_grid

    return make_grid(modes=("pointcloud", "hybrid"), pc=(0.003,), lin=(10.0, 20.0), ang=REPORT_GRID.ang)


def _verdict_cell(cs: list[FrontComparison], a: str, b: str, metric: str) -> str:
    c = next((c for c in cs if c.a == a and c.b == b and c.metric == metric), None)
    if c is None:
        return "—"
    if c.n == 0:
        return "not measurable"
    return f"**{c.verdict()}** ({c.median_change():+.1f} %; {c.lower}↓ {c.higher}↑ of {c.n})"


def experiment_markdown(analyses: dict[str, Analysis], figures: dict[str, dict[str, str]],
                        graph_models: dict[str, dict[str, SweepResult]] | None = None, landed: str = "",
                        variants: dict[str, Analysis] | None = None) -> str:
    """docs/experiment.md from the analysed sweeps of each data set (name → Analysis), their chart paths, the
    threshold-rule sweeps for the graph model (name → {rule: result}), a note on which parts had landed, and
    variants of a data set's sweep (name → Analysis: another momentum pairing, no minimum time between
    transitions), shown as extra columns of the answer."""
    variants = variants or {}
    results = {n: a.result for n, a in analyses.items()}
    infos = [r.info for r in results.values()]
    walk = infos[0].get("walk", {}) if infos else {}
    names = list(results)
    lines = ["# The report's experiment in detail (`mg sweep`)", "",
             "The answer with power and its calibration open [experiment.md](experiment.md); this page keeps the "
             "report-by-report claims, the fronts with bootstrap intervals and the per-grid detail.", "",
             f"Regenerate this page, its charts and every number in it from the project root: `{REGENERATE}`. "
             "Everything below is generated from the sweeps; per-graph numbers are in each sweep's results.csv and "
             "fronts.csv (`mg sweep DIR --out OUTDIR` writes the same summary, tables and charts for any folder).", ""]
    if landed:
        lines += [landed, ""]
    lines += ["## Method", "",
              "- **The report's sweep** (section 3.2): its grids (point cloud pc = 0.003…0.030 m², 10 graphs; momentum "
              "lin = 10…100 kg·m/s × ang = 1.5…15 kg·m²/s, 100; hybrid, all three, 1,000), one motion graph per "
              "threshold combination (Kovar local-minima candidates, pruned to the largest strongly connected "
              "component), and the report's *average aligned distance*: the mean D of the transitions a random walk "
              f"takes ({len(walk.get('seeds', []))} seeded walks of {g3(walk.get('seconds'))} s per graph, "
              f"{walk.get('policy')} choice, at least {g3(walk.get('min_transition_s', 0))} s between transitions, "
              "replayed exactly as `mg walk` plays them without making poses).",
              "- **Its claims** are judged on its own statistics (best against best, maximum against maximum, its "
              "slice lin 10, ang 1.5), with a trend needing p < 0.05 and 95 % bootstrap intervals over walk seeds "
              "and source clips (1,000 resamples, the best graph re-selected in each). A slice where every graph is "
              "empty, tiny or the same is *not measurable*, never replaced by another slice.",
              "- **The fair comparison** (METHOD.md §10): a stronger filter lowers the mean transition distance "
              "whatever it filters on, so metrics are compared as Pareto fronts — best mean walk D, and best foot "
              "skate of the walks, at equal coverage (the share of frames a walk can play) — on fine grids at "
              "quantiles of each metric's own candidates, with a **random filter of equal strength** as the control "
              "(the same number of candidates as each hybrid graph, chosen at random).",
              "- **The motion**: foot skate (MANN, METHOD.md §7: toe speed weighted by 2 − 2^{h/H} below H = 2.5 cm "
              "above the floor of the source clip each frame came from, as `mg walk --json` measures a walk) "
              "of every walk of every graph, on the raw blends, exact without synthesizing a pose "
              "(mgcore/study/replay_quality.py; equal to mgcore.physics.quality.measure_walk on the synthesized walk "
              "within 1 %).",
              ""]
    rows = []
    for n, r in results.items():
        i = r.info
        secs = i.get("frames", 0) / i.get("fps", 30)
        rows.append(f"| {n} | {len(i.get('clips', []))} | {i.get('frames')} | {secs:.1f} s | "
                    f"{i.get('candidates', {}).get('pointcloud')} / {i.get('candidates', {}).get('momentum')} | "
                    f"{g3((i.get('skate') or {}).get('source_foot_skate_m_s'))} m/s | {len(r)} |")
    lines += ["| data set | clips | frames (30 fps) | length | candidates (point cloud / momentum) | source foot "
              "skate | graphs |", "|---|---|---|---|---|---|---|", *rows, "",
              f"The report used {len(REPORT_CLIP_SECONDS)} walks of one person at different speeds "
              f"({sum(REPORT_CLIP_SECONDS):.0f} s); cmu-walks (CMU subject 07) is that setting.", ""]

    lines += ["## The answer: does momentum make better motion?", "",
              "At equal coverage, front against front (cells: verdict, median change of the first against the second, "
              "coverage levels where it is significantly lower ↓ / higher ↑ of those compared; negative is better):",
              "", "| comparison | metric | " + " | ".join(names + list(variants)) + " |",
              "|---|---|" + "---|" * (len(names) + len(variants))]
    every = {**analyses, **variants}
    pairs = [(a_, b_) for a_, b_ in FAIR_PAIRS if any(c.a == a_ and c.b == b_ for an in every.values()
                                                     for c in an.fair)]
    for a_, b_ in pairs:
        for metric, mname in METRICS.items():
            cells = [_verdict_cell(every[n].fair, a_, b_, metric) for n in every]
            lines.append(f"| {a_} vs {b_} | {mname} | " + " | ".join(cells) + " |")
    if names:
        first = names[0]
        lines += ["", f"In detail on {first}" + (" (the report's setting)" if first == "cmu-walks" else "")
                  + ", with the 95 % interval at coverage 0.5:", "", fair_statement(analyses[first])]
    lines += ["", *_depends_on(analyses, variants), ""]

    lines += ["## The report's claims at a glance", "",
              "Verdict on the report's own statistic; after the slash, the fair comparison where the claim compares "
              "metrics.", "", "| the report says | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    per = {n: analyses[n].claims for n in names}
    keys = list(dict.fromkeys(c.key for cs in per.values() for c in cs))
    for k in keys:
        stmt = next(c.statement for cs in per.values() for c in cs if c.key == k)
        cells = []
        for n in names:
            c = next((c for c in per[n] if c.key == k), None)
            if c is None:
                cells.append("—")
                continue
            fair = ""
            if c.fair:
                fc = next((x for x in analyses[n].fair if x.metric == "walk_mean_D" and f"{x.a} vs {x.b}" in c.fair),
                          None)
                fair = f" / fair: {fc.verdict()}" if fc is not None else ""
            cells.append(f"**{c.verdict}**{fair}")
        lines.append(f"| {stmt} | " + " | ".join(cells) + " |")
    lines += ["", "## The report's numbers against mg's", "",
              "| quantity | report | " + " | ".join(names) + " |", "|---|---|" + "---|" * len(names)]
    for label, key, reported, fmt in COMPARISON:
        cells = []
        for n in names:
            c = next((c for c in per[n] if c.key == key), None)
            cells.append(fmt(c.numbers) if c is not None else "—")
        lines.append(f"| {label} | {reported} | " + " | ".join(cells) + " |")
    lines += ["", "## Graph model: which candidate rule gives the report's Figure 8?", ""]
    lines += _graph_model_lines(results, graph_models or {})
    lines += ["", report_density_note(results), ""]
    lines += ["", "Compute time of each data set's whole sweep, database build included (2 shared cores, under load; "
              "the `mg sweep` command is timed in benchmarks.md):", "",
              "| data set | graphs | load | momentum | database | prepare (skate and outcome tables) | graphs | walks "
              "| power (evaluation walks) | held-out clips | total |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    for n, r in results.items():
        tm = r.timings
        lines.append(f"| {n} | {len(r)} | " + " | ".join(f"{tm.get(k, math.nan):.2f} s" for k in
                     ("load_s", "momentum_s", "database_s", "prepare_s", "graphs_s", "walks_s", "power_s",
                      "held_out_s", "total_s")) + " |")
    lines.append("")
    for n, an in analyses.items():
        r = an.result
        body = summary_markdown(r, title=f"{n}", figures=None, report_note=False, analysis=an).split("\n")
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


def _fair_verdict(an: Analysis, a: str, b: str, metric: str) -> str | None:
    c = next((c for c in an.fair if c.a == a and c.b == b and c.metric == metric), None)
    return None if c is None or c.n == 0 else c.verdict()


def _depends_on(analyses: dict[str, Analysis], variants: dict[str, Analysis] | None = None) -> list[str]:
    """What the answer depends on, read off the verdicts: the data set, the control, the pairing, the walk."""
    variants = variants or {}
    out = ["What the answer depends on (read off the verdicts above):", ""]
    for metric, mname in METRICS.items():
        for a_, b_ in (("hybrid", "pointcloud"), ("hybrid", "random"), ("momentum", "pointcloud"),
                       ("force", "pointcloud")):
            got = {n: _fair_verdict(an, a_, b_, metric) for n, an in analyses.items()}
            got = {n: v for n, v in got.items() if v is not None}
            if not got:
                continue
            verdicts = set(got.values())
            out.append(f"- {a_} vs {b_}, {mname}: " + (f"the same on every data set ({verdicts.pop()})"
                       if len(verdicts) == 1 else "**depends on the data set**: "
                       + ", ".join(f"{n} {v}" for n, v in got.items())) + ".")
    better = {"lower", "lower in part"}
    hyb_pc = {n for n, an in analyses.items() if _fair_verdict(an, "hybrid", "pointcloud", "walk_mean_D") in better}
    hyb_rand = {n for n, an in analyses.items() if _fair_verdict(an, "hybrid", "random", "walk_mean_D") in better}
    rand_pc = {n for n, an in analyses.items() if _fair_verdict(an, "random", "pointcloud", "walk_mean_D") in better}
    if hyb_pc:
        only_strength = sorted(hyb_pc - hyb_rand)
        if only_strength:
            out.append(f"- The control: where hybrid's front is below point cloud's at some levels "
                       f"({', '.join(sorted(hyb_pc))}), it is not significantly below a random filter of the same "
                       f"strength on {', '.join(only_strength)}"
                       + (f" (the random filter itself is below point cloud at some levels on "
                          f"{', '.join(sorted(rand_pc))})" if rand_pc else "")
                       + ": there the gain is filter strength, not momentum.")
        if hyb_pc & hyb_rand:
            out.append(f"- Beyond filter strength: hybrid beats the random control on "
                       f"{', '.join(sorted(hyb_pc & hyb_rand))}.")
    base = next(iter(analyses), None)
    for vname, van in variants.items():
        if base is None:
            continue
        src = next((n for n in analyses if vname.startswith(n)), base)
        diffs = []
        for a_, b_ in (("hybrid", "pointcloud"), ("hybrid", "random"), ("momentum", "pointcloud")):
            for metric, mname in METRICS.items():
                v0, v1 = _fair_verdict(analyses[src], a_, b_, metric), _fair_verdict(van, a_, b_, metric)
                if v0 is not None and v1 is not None and v0 != v1:
                    diffs.append(f"{a_} vs {b_} on {mname}: {v0} → {v1}")
        out.append(f"- {vname} against {src}: " + ("; ".join(diffs) if diffs else "no verdict changes") + ".")
    dup = {n: (an.result.info.get("pointcloud_candidates") or {}).get("min_D") for n, an in analyses.items()}
    dup = {n: d for n, d in dup.items() if d is not None and d < NEAR_IDENTICAL_D}
    if dup:
        out.append("- Near-identical windows: " + ", ".join(f"{n} (lowest candidate D {d:.2g} m²)" for n, d in
                   dup.items()) + " hold transitions between almost identical windows; a walk that "
                   "loops through them has an average distance near 0, so percentage changes between fronts there "
                   "swing widely and only their intervals mean something.")
    contact = {n: (an.result.info.get("skate") or {}).get("source_contact_fraction") for n, an in analyses.items()}
    contact = {n: c for n, c in contact.items() if c is not None}
    if contact:
        out.append("- Foot skate counts only toe-frames within 2.5 cm of the floor (each source clip's own floor, "
                   "carried into the walks, METHOD.md §7); the share of source toe-frames in contact is " + ", ".join(
                       f"{n} {100 * c:.0f} %" for n, c in contact.items()) + ", so where it is low the skate "
                   "numbers rest on few frames and the floor's definition (mgcore.physics.quality's `floor_window_s` "
                   "offers a local one) matters more than the metric.")
    out.append("- Always: uniform random walks (see Method); the intervals are over walk seeds and source clips of "
               "one data set, not over capture sessions or people, and the clips are not held out from the "
               "thresholds (the held-out part is the walk seeds).")
    return out


def _graph_model_lines(results: dict[str, SweepResult], graph_models: dict[str, dict[str, SweepResult]]) -> list[str]:
    imp = report_implied_edges()
    v = imp["nodes"]
    epn = imp["directed"] / v
    lines = [f"The report's Figure 8 graphs (pc 0.003, lin 10 and 20, every ang): {int(v.min())}–{int(v.max())} nodes, "
             f"{epn.min():.2f}–{epn.max():.2f} edges per node (its densities read as |E|/(|V|(|V|−1)), see below). "
             "mg's graphs at the same thresholds under each candidate rule (minima: Kovar's local minima of each "
             "pair of clips; threshold: every pair below the threshold):", "",
             "| data set | rule | nodes | edges per node | before pruning: nodes |", "|---|---|---|---|---|"]
    fits = []
    for n, rules in graph_models.items():
        for rule, r in rules.items():
            t = r.table
            rows = []
            for p_, lin, ang, *_ in REPORT_FIGURE8:
                hit = select(t, "hybrid", pc=p_, lin=lin, ang=ang)
                if hit.size:
                    rows.append(int(hit[0]))
            if not rows:
                continue
            rr = np.asarray(rows)
            epn_m = t["edges_per_node"][rr]
            lines.append(f"| {n} | {rule} | {_span(t['nodes'][rr])} | "
                         f"{np.nanmin(epn_m):.2f}–{np.nanmax(epn_m):.2f} | {_span(t['before_nodes'][rr])} |")
            fits.append((n, rule, float(np.nanmin(epn_m)), float(np.nanmax(epn_m)), int(t["nodes"][rr].min()),
                         int(t["nodes"][rr].max())))
    lines.append("")
    lo, hi = float(epn.min()), float(epn.max())
    for n, rule, a, b, na, nb in fits:
        where = ("within" if a >= lo - 0.5 and b <= hi + 0.5 else "below" if b < lo else "above" if a > hi
                 else "across")
        size = ("as many nodes as" if na >= v.min() * 0.8 and nb <= v.max() * 1.25 else
                f"{na / v.max():.1f}–{nb / v.min():.1f}× the nodes of")
        lines.append(f"- {n}, {rule} rule: edges per node {where} Figure 8's range; {size} Figure 8's graphs.")
    if fits:
        lines.append("")
    return lines


# (label, claim key, the report's value, how to print mg's from the claim's numbers)
COMPARISON = [
    ("point cloud: average distance at the smallest → largest pc", "pc_distance_grows",
     f"{g3(REPORT['pc_distance_range'][0])} → {g3(REPORT['pc_distance_range'][1])}",
     lambda n: f"{g3(n['first'])} → {g3(n['last'])} (ρ {rho_s(n['rho_walk'])}, p {p_s(n['p_walk'])})"),
    ("point cloud: density against pc", "pc_density_grows", "grows",
     lambda n: f"ρ {rho_s(n['rho_density'])}, p {p_s(n['p_density'])}"),
    ("momentum: average distance against lin (smallest ang)", "momentum_distance_falls", "falls",
     lambda n: f"ρ {rho_s(n['rho'])}, p {p_s(n['p'])}"),
    ("momentum: density against lin (smallest ang)", "momentum_density_grows", "grows",
     lambda n: f"ρ {rho_s(n['rho_density'])}, p {p_s(n['p_density'])}"),
    ("momentum best / point cloud best average distance", "momentum_far_worse", "much higher",
     lambda n: f"{g3(n['ratio'])}× [{g3(n['ratio_lo'])}, {g3(n['ratio_hi'])}]"),
    ("hybrid vs momentum, best average distance", "hybrid_vs_momentum_distance",
     f"−{REPORT['hybrid_vs_momentum_distance_pct']:g} %",
     lambda n: f"{_chg(n['reduction_pct'])} [{_chg(n['hi_pct'])}, {_chg(n['lo_pct'])}]"),
    ("hybrid vs point cloud, best average distance", "hybrid_vs_pc_distance",
     f"−{REPORT['hybrid_vs_pc_distance_pct']:g} %",
     lambda n: f"{_chg(n['reduction_pct'])} [{_chg(n['hi_pct'])}, {_chg(n['lo_pct'])}] (equal pc: median "
     f"{_chg(n['matched_median_pct'])})"),
    ("hybrid density against pc (report's slice)", "hybrid_density_falls", "falls",
     lambda n: "degenerate slice" if n.get("degenerate") else
     f"ρ {rho_s(n['rho_report_slice'])}, p {p_s(n['p_report_slice'])}"),
    ("hybrid density vs point cloud, max vs max", "hybrid_density_below_pc",
     f"−{REPORT['hybrid_vs_pc_density_pct']:g} %",
     lambda n: "degenerate slice" if n.get("degenerate") else _chg(n["reduction_pct"])),
    ("hybrid density vs momentum, max vs max", "hybrid_density_below_momentum",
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
        live = t["edges_per_node"][(t["nodes"] >= 3) & in_grid(t)]
        if live.size:
            ours.append(f"{n} {g3(float(np.median(live)))} (range {live.min():.2f}–{live.max():.2f})")
    lines.append("- Edges per node in mg's graphs (median over graphs of 3+ nodes): "
                 + ("; ".join(ours) if ours else "—") + ".")
    return "\n".join(lines)


DETAILS = "experiment-details.md"


def cleanup_numbers(path: Path, seeds=range(5), seconds: float = 60.0) -> dict:
    """Foot skate (m/s, fixed floor) of the source clips raw and cleaned, and of `seeds` walks of the default graph
    raw and cleaned (means over the walks)."""
    from mgcore import pipeline
    from mgcore.physics import footskate, quality
    from mgcore.synthesis.graph import build_graph
    from mgcore.synthesis.walk import Walker

    pipe = pipeline.open(path, fps=30.0, use_cache=False)
    g = pipe.group()
    body, mom = pipe.body(g), pipe.momentum(g)
    graph = build_graph(pipe.database(g), g)
    ref = quality.source_reference(g, body, momentum=mom)
    floors = np.asarray(ref.clip_floor_m)
    fq = quality.frame_quality(footskate.clean_clips(g), g.skeleton, g.dt_s, g.clip_ranges, floor_m=floors)
    raw, clean = [], []
    for seed in seeds:
        w = Walker(graph, seed=seed)
        frames = w.take_seconds(seconds)
        starts = [t.frame for t in w.transitions]
        cl = footskate.clean_frames(frames, g, window=graph.window)
        for out, f in ((raw, frames), (clean, cl)):
            out.append(quality.measure_walk(f, g, body, graph.window, reference=ref, transition_frames=starts,
                                            momentum=False)["foot_skate_m_s"])
    return {"source": ref.foot_skate_m_s, "source_clean": float(fq.skate_m_s.mean()), "raw": float(np.mean(raw)),
            "clean": float(np.mean(clean))}


def _cleanup_numbers(data: Path, names: list[str]) -> dict:
    out = {}
    for n in names:
        if n == "builtin":
            from mgcore.base.resources import default_data_dir

            path = default_data_dir()
        else:
            path = data / n
        try:
            out[n] = cleanup_numbers(path)
        except ValueError:  # a skeleton without legs to clean
            continue
    return out


def answer_page(analyses: dict[str, Analysis], figure: str | None, cleanup: dict | None = None,
                minutes: float | None = None) -> str:
    """docs/experiment.md: the answer per data set first (three-way verdicts with their MDE), the calibration, the
    figure; the report-by-report claims and per-grid detail live in DETAILS."""
    from mgcore.study.answer import (
        METHOD_LINES,
        answer_lines,
        calibration_lines,
        compact_lines,
        headline,
        held_out_lines,
    )

    studies = {n: an.power for n, an in analyses.items()}
    took = f" ({minutes:.0f} min on this machine's 2 shared cores)" if minutes else ""
    lines = ["# Does a momentum-aware metric make better motion?", "",
             f"Regenerate this page, [{DETAILS}]({DETAILS}) and the figures from the project root{took}: "
             f"`{REGENERATE}`.", "",
             "## The answer, per data set", ""]
    lines += [headline(n, st) for n, st in studies.items()]
    lines += ["", "Hybrid (point cloud + momentum caps) against point cloud, fronts at equal coverage, per outcome "
              "(cell: on these graphs · robust to the graph realization; a verdict holds at more than half the "
              "coverage levels, after Holm; −: lower, better):", "", *compact_lines(studies, "hybrid", "pointcloud"),
              "", "Hybrid against the random control (a random filter keeping as many point-cloud candidates):", "",
              *compact_lines(studies, "hybrid", "random"), ""]
    ho = held_out_lines(studies)
    if len(ho) > 2:
        lines += ["Held-out clips: hybrid against point cloud with each front's thresholds chosen on the graphs of "
                  "half of the clips (even ones) and scored on the graphs of the other half (same thresholds, odd "
                  "clips, common evaluation walks):", "", *ho, ""]
    if figure:
        lines += [f"![hybrid against point cloud and against the random control, per coverage level]({figure})", "",
                  "Change of the mean transition distance per coverage level, 95 % intervals on the walks (orange) "
                  "and robust to the graph realization (blue); grey: the ±10 % equivalence band; dotted red: the "
                  "report's claimed −19…−20 %.", ""]
    lines += ["## The study's calibration", "", *calibration_lines(studies), "", *METHOD_LINES, ""]
    times = []
    for n, an in analyses.items():
        tm = an.result.timings
        power_s = tm.get("power_s", 0.0) + tm.get("held_out_s", 0.0)
        times.append(f"{n} {tm.get('total_s', math.nan):.0f} s (of which the power design — the random control's "
                     f"two extra seeds' graphs aside — {power_s:.0f} s)")
    lines += ["Each data set's whole sweep, database build included, on the shared 2-core machine under load: "
              + "; ".join(times) + ". The extra control seeds add 2 × 1,280 graphs to the sweep's loop.", ""]
    lines += ["## Every comparison", "", "Cells: verdict at the coverage levels compared, median change of the first "
              "against the second (negative: lower, better) and the median minimum detectable effect.", "",
              *answer_lines(studies), ""]
    if cleanup:
        lines += ["## Foot skate on a fixed floor", "",
                  "Every number scores each frame against the floor of the source clip it came from (METHOD.md §7), "
                  "for raw walks, cleaned walks and the source clips alike; the sweep's walks are raw (a cleanup would "
                  "hide what the metrics chose). Source clips and footskate cleanup on this floor (5 walks of 60 s per "
                  "data set, default graph; `python bench/cleanup_floor.py`):", "",
                  "| data set | source clips | source clips cleaned | walks raw | walks cleaned |",
                  "|---|---|---|---|---|"]
        for n, c in cleanup.items():
            lines.append(f"| {n} | {c['source']:.4f} m/s | {c['source_clean']:.4f} m/s | {c['raw']:.4f} m/s | "
                         f"{c['clean']:.4f} m/s |")
        lines.append("")
    lines += ["## More", "", f"- [{DETAILS}]({DETAILS}): the report's claims judged on its own statistics, the fronts "
              "with bootstrap intervals over walk seeds and source clips, the graph model, the density analysis and "
              "every data set's charts.", "- Per sweep: `mg sweep DIR --out OUTDIR` writes the same verdicts, "
              "calibration and charts (summary.md, info.json) for any folder.", ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run the default sweep (report's grids, fair comparison, foot skate) on each data set and (re)write
    docs/experiment.md and docs/figures/<set>_*.png; also the threshold candidate rule at Figure 8's thresholds
    and, for cmu-walks, the endpoints pairing and no minimum time between transitions."""
    p = argparse.ArgumentParser(prog="python -m mgcore.study.report", description=main.__doc__)
    p.add_argument("--data", default="../shared/data/bvh", help="folder holding one sub-folder per data set")
    p.add_argument("--sets", default=DATA_SETS, help="comma list of data-set folders; 'builtin' is the built-in set "
                   "(default %(default)s)")
    p.add_argument("--docs", default="docs", help="docs folder to write experiment.md and figures/ into")
    p.add_argument("--keep", default=None, metavar="DIR", help="also keep each sweep's outputs in DIR/<set>/")
    p.add_argument("--threshold-sets", default=DATA_SETS, help="data sets also swept under the threshold candidate "
                   "rule at Figure 8's thresholds, for the graph model (default %(default)s; '' for none)")
    p.add_argument("--variant-sets", default="cmu-walks", help="data sets also swept with the report's endpoints "
                   "pairing and with no minimum time between transitions (default %(default)s; '' for none)")
    args = p.parse_args(argv)
    t_start = time.perf_counter()
    data, docs = Path(args.data), Path(args.docs)
    analyses, figures, models = {}, {}, {}
    thr = {s.strip() for s in args.threshold_sets.split(",") if s.strip()}
    for name in [s.strip() for s in args.sets.split(",") if s.strip()]:
        if name == "builtin":
            from mgcore.base.resources import default_data_dir

            path = default_data_dir()
        else:
            path = data / name
        if not path.is_dir():
            print(f"{path}: no such folder", file=sys.stderr)
            return 2
        print(f"sweeping {path} …", file=sys.stderr)
        res = run_dataset(path)
        an = analyse(res)
        analyses[name] = an
        written = write_charts(res.table, docs / "figures", prefix=f"{name}_", title=name, boot=an.boot)
        figures[name] = {k: f"figures/{v.name}" for k, v in written.items()}
        models[name] = {"minima": res}
        if name in thr:
            models[name]["threshold"] = run_dataset(path, fine=False, candidates="threshold", grid=figure8_grid())
        if args.keep:
            write_outputs(res, Path(args.keep) / name, title=f"Sweep summary: {name}", analysis=an)
        print(f"  {len(res)} graphs in {res.timings['total_s']:.2f} s", file=sys.stderr)
    variants = {}
    for name in [s.strip() for s in args.variant_sets.split(",") if s.strip()]:
        path = data / name
        if not path.is_dir():
            continue
        print(f"sweeping {path}: endpoints pairing, no minimum time between transitions …", file=sys.stderr)
        variants[f"{name}, endpoints pairing"] = analyse(run_dataset(path, momentum_pairing="endpoints",
                                                                     eval_walks=0))
        variants[f"{name}, no minimum time"] = analyse(run_dataset(path, min_transition_s=0.0, eval_walks=0))
    text = experiment_markdown(analyses, figures, models, "", variants)
    atomic_write(docs / DETAILS, lambda f: f.write(text))
    from mgcore.study.charts import write_answer_chart

    fig = write_answer_chart({n: an.power for n, an in analyses.items()}, docs / "figures" / "answer.png")
    cleanup = _cleanup_numbers(data, list(analyses))
    page = answer_page(analyses, "figures/answer.png" if fig else None, cleanup,
                       (time.perf_counter() - t_start) / 60.0)
    atomic_write(docs / "experiment.md", lambda f: f.write(page))
    print(f"wrote {docs / 'experiment.md'} and {docs / DETAILS}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
