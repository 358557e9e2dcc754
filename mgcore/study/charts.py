"""The sweep's charts (PNG, matplotlib Agg): the report's Figures 4-7, 9, 10, the density analysis and the fronts."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from mgcore.base.atomic import atomic_write
from mgcore.study.stats import axis_values, hybrid_slices, select
from mgcore.study.verdicts import REPORT, slice_state

FIGURES = {
    "fig4": ("Figure 4: average distance against the point-cloud threshold", "fig4_pc_distance.png"),
    "fig5": ("Figure 5: edge density against the point-cloud threshold", "fig5_pc_density.png"),
    "fig6": ("Figure 6: momentum alone, average distance against the linear threshold", "fig6_momentum_distance.png"),
    "fig7": ("Figure 7: momentum alone, edge density against the linear threshold", "fig7_momentum_density.png"),
    "fig9": ("Figure 9: average distance, hybrid against point cloud", "fig9_hybrid_vs_pc_distance.png"),
    "fig10": ("Figure 10: edge density, hybrid against point cloud", "fig10_hybrid_vs_pc_density.png"),
    "density": ("Density explained: nodes, edges per node, both densities and coverage", "density_explained.png"),
    "scatter": ("Edge density against node count, every graph of the sweep", "density_vs_nodes.png"),
    "fronts": ("Fronts: mean walk transition D and foot skate against coverage and transitions per second (95 % "
               "bootstrap bands)", "fronts.png"),
}
MODE_COLORS = {"pointcloud": "C0", "momentum": "C1", "hybrid": "C2", "force": "C3", "random": "C7"}


def write_charts(t: dict, outdir: str | Path, prefix: str = "", title: str = "", boot=None) -> dict[str, Path]:
    """Write the charts that the table's modes allow into `outdir` (PNG, matplotlib Agg); returns key → path.
    `boot` (mgcore.study.stats.Boot) gives the fronts chart its bands."""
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

    pc = select(t, "pointcloud")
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
        angs = axis_values(t, "momentum", "ang")
        show = list(dict.fromkeys([angs[0], angs[len(angs) // 2], angs[-1]]))
        for key, col, ylabel in (("fig6", "walk_mean_D", "average aligned distance (m²)"),
                                 ("fig7", "density_report", "edge density (report formula)")):
            fig, ax = plt.subplots(figsize=(6.4, 4.0))
            curves: list[tuple[list[float], np.ndarray]] = []  # identical curves share one line and one label
            for a in show:
                rows = select(t, "momentum", ang=a)
                same = [c for c in curves if np.array_equal(t[col][c[1]], t[col][rows], equal_nan=True)]
                if same:
                    same[0][0].append(a)
                else:
                    curves.append(([a], rows))
            for i, (angs_c, rows) in enumerate(curves):
                style = "o-" if i == 0 else ".--"
                label = "momentum, ang " + " = ".join(f"{a:g}" for a in angs_c)
                state = slice_state(t, rows)
                if state:  # a degenerate slice is named in the legend, not drawn as a curve
                    ax.plot([], [], " ", label=f"{label}: not drawn, {state.split(':')[0]}")
                    continue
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
                rows = select(t, "hybrid", lin=lin, ang=ang)
                nv = t["nodes"][rows]
                size = "no graph" if nv.size == 0 else (f"{nv.min()} nodes" if nv.min() == nv.max()
                                                        else f"{nv.min()}–{nv.max()} nodes")
                label = f"hybrid, lin {lin:g}, ang {ang:g}, {size}" + (" (report's slice)" if i == 0 else "")
                state = slice_state(t, rows)
                if state:  # a degenerate slice is named in the legend, not drawn as a curve
                    ax.plot([], [], " ", label=f"{label}: not drawn, {state.split(':')[0]}")
                    continue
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
                (f"hybrid {lin:g}/{ang:g}", select(t, "hybrid", lin=lin, ang=ang), f"C{i + 1}")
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

    if "grid" in t and np.any(t["grid"] == "fine"):
        save("fronts", _fronts_figure(plt, t, boot, sup))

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




def _fronts_figure(plt, t, boot, sup: str):
    """2×2: mean walk D and foot skate (rows) against coverage and transitions per second (columns); one Pareto
    front per mode (every graph of the mode, report and fine grids), as the step function "best value at x or
    beyond", with its 95 % bootstrap band (the front re-selected in each resample)."""
    from mgcore.study.stats import front_at, mode_rows, pareto_front, percentile_ci

    fig, axes = plt.subplots(2, 2, figsize=(10.0, 7.0))
    metrics = (("walk_mean_D", "mean walk transition D (m²)"), ("foot_skate_m_s", "foot skate (m/s)"))
    xs = (("coverage", "coverage (fraction of frames)"), ("transitions_per_s", "transitions per second"))
    for i, (metric, ylabel) in enumerate(metrics):
        for j, (x, xlabel) in enumerate(xs):
            ax = axes[i, j]
            for mode, color in MODE_COLORS.items():
                rows = mode_rows(t, mode)
                if rows.size == 0 or metric not in t or not np.isfinite(t[metric][rows]).any():
                    continue
                rows = rows[np.isfinite(t[metric][rows]) & np.isfinite(t[x][rows])]
                front = rows[pareto_front(t[x][rows], t[metric][rows])]
                if front.size == 0:
                    continue
                ax.plot(t[x][front], t[metric][front], "o", ms=3, color=color)
                grid = np.linspace(np.nanmin(t[x][rows]), np.nanmax(t[x][rows]), 60)
                ax.step(grid, front_at(t[x][rows], t[metric][rows], grid), where="post", color=color,
                        label=f"{mode} ({rows.size} graphs)")
                reps = boot.get(metric) if boot is not None else None
                if reps is not None:
                    lo, hi = percentile_ci(front_at(t[x][rows], reps[rows], grid), axis=1)
                    ax.fill_between(grid, lo, hi, step="post", color=color, alpha=0.15, linewidth=0)
            ax.set_yscale("log")
            ax.set_xlabel(xlabel)
            ax.set_ylabel(ylabel)
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    import textwrap

    fig.suptitle("\n".join(textwrap.wrap(sup + FIGURES["fronts"][0], 100)), fontsize=10)
    fig.tight_layout()
    return fig


def write_answer_chart(studies: dict, path: str | Path, pairs=(("hybrid", "pointcloud"), ("hybrid", "random")),
                       metric: str = "walk_mean_D") -> Path | None:
    """docs/experiment.md's figure: per data set (columns) and comparison (rows), the change of a against b at each
    coverage level with its 95 % interval on the walks (dark) and robust to the graph realization (light), the ±δ
    equivalence band and the injected −20 %. `studies`: name → mgcore.study.power.Study (None: skipped)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mgcore.study.levels import DELTA

    names = [n for n, st in studies.items() if st is not None]
    if not names:
        return None
    fig, axes = plt.subplots(len(pairs), len(names), figsize=(3.2 * len(names), 2.6 * len(pairs)), squeeze=False,
                             sharey=True)
    for j, n in enumerate(names):
        st = studies[n]
        for i, (a, b) in enumerate(pairs):
            ax = axes[i][j]
            ax.axhspan(-100 * DELTA, 100 * DELTA, color="0.9", zorder=0)
            ax.axhline(0, color="0.5", lw=0.8)
            ax.axhline(-20, color="C3", lw=0.8, ls=":")
            for robust, color, width in ((True, "C0", 6), (False, "C1", 2)):
                c = st.get(a, b, metric, robust=robust)
                if c is None or not c.verdicts:
                    continue
                x = c.levels
                eff = np.array([100 * v.effect for v in c.verdicts])
                lo = np.array([100 * v.ci[0] for v in c.verdicts])
                hi = np.array([100 * v.ci[1] for v in c.verdicts])
                ax.vlines(x, np.maximum(lo, -100), np.minimum(hi, 300), color=color, lw=width, alpha=0.35 if robust
                          else 0.9, label="robust 95 % CI" if robust else "walks 95 % CI")
                if not robust:
                    ax.plot(x, eff, "o", color="C1", ms=3)
            ax.set_ylim(-100, 150)
            ax.set_title(f"{n}: {a} vs {b}", fontsize=9)
            if i == len(pairs) - 1:
                ax.set_xlabel("coverage")
            if j == 0:
                ax.set_ylabel("change of mean D (%)")
            ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, metadata={"Software": None})
    plt.close(fig)
    path = Path(path)
    atomic_write(path, lambda f: f.write(buf.getvalue()), mode="wb")
    return path
