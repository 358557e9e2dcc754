"""`mg sweep DIR --out OUTDIR`: the report's threshold experiment (section 3.2) and a fair comparison of its metrics.

Builds every graph of the grids (default: the report's 10 point-cloud, 100 momentum and 1,000 hybrid graphs, plus
the fair comparison's fine grids per metric and the random control of equal strength), measures each (stats of
`mg graph --json`, edges per node, the average aligned distance and foot skate of seeded walks) and writes
OUTDIR/results.csv, OUTDIR/fronts.csv, the charts (PNG), OUTDIR/table.md (Figure-8 style), OUTDIR/summary.md (the
fair comparison at equal coverage and the report's claims with verdicts computed from the results) and
OUTDIR/info.json. OUTDIR is written whole into a temp folder and moved into place when complete.
"""

from __future__ import annotations

import argparse
import sys

from mgcore.cli.common import CLIError, load
from mgcore.cli.options import add_command

SWEEP_OUTPUTS = ("results.csv", "fronts.csv", "table.md", "summary.md", "info.json", "*.png")


def register(sub) -> None:
    p = add_command(sub, "sweep", help="reproduce the report's threshold sweep and compare its metrics fairly: CSV, "
                    "fronts, charts, table and verdicts",
                    options=("data", "database-inputs"), run=run, description="""
        Sweep the point-cloud, momentum and hybrid thresholds (default: the report's grids, 1,110 graphs) and
        the fair comparison's fine grids per metric (point cloud, momentum, hybrid, force) with a random filter
        of equal strength as the control; measure every graph and its walks (transition distance, transitions
        per second, foot skate); write results.csv, fronts.csv, PNG charts (the report's Figures 4-7, 9, 10, the
        density analysis, the fronts), table.md and summary.md (which metric is better at equal coverage, with
        95 % bootstrap intervals, and the report's claims judged on its own statistics).""")
    p.add_argument("--out", required=True, metavar="OUTDIR", help="folder for results.csv, charts, table.md, "
                   "summary.md and info.json (created if missing)")
    p.add_argument("--seconds", type=float, default=60.0, help="length of each walk in seconds (default 60)")
    p.add_argument("--seed", type=int, default=0, help="first walk seed; walks use SEED..SEED+WALKS-1 (default 0)")
    p.add_argument("--walks", type=int, default=10, help="walks (seeds) per graph (default 10; the bootstrap "
                   "resamples them)")
    p.add_argument("--min-transition", type=float, default=1.0, metavar="S",
                   help="minimum seconds between transitions in the walks, as `mg walk` (default 1.0)")
    p.add_argument("--candidates", choices=("minima", "threshold"), default="minima",
                   help="transition candidates: Kovar's local minima (default) or every pair below the threshold "
                   "(the rule that may explain the report's Figure 8; hundreds of thousands of candidates per graph, "
                   "so minutes with the full grids: pair it with --no-fair and a small grid)")
    p.add_argument("--no-fair", action="store_true",
                   help="the report's grids only: no fine grids, random control, fronts or fronts.csv")
    p.add_argument("--fine", default="40,20,8,20", metavar="PC,JPC,J,MOM",
                   help="fine grids of the fair comparison, as counts of quantiles of each metric's candidate values: "
                   "point cloud alone, pc of the combined modes, each other axis of hybrid/force, each axis of "
                   "momentum (default %(default)s)")
    p.add_argument("--no-skate", action="store_true", help="do not measure the walks' foot skate")
    p.add_argument("--control-seed", type=int, default=0, help="seed of the random control filter (default 0)")
    p.add_argument("--policy", choices=("uniform", "weighted"), default="uniform",
                   help="walk choice at each node, as `mg walk` (default uniform)")
    p.add_argument("--modes", default=None, help="comma list of pointcloud, momentum, hybrid (default: all three)")
    p.add_argument("--pc", default=None, metavar="SPEC",
                   help="point-cloud thresholds in m²: start:stop:step (inclusive) or a,b,c "
                   "(default 0.003:0.030:0.003)")
    p.add_argument("--lin", default=None, metavar="SPEC",
                   help="linear momentum thresholds in kg·m/s (default 10:100:10)")
    p.add_argument("--ang", default=None, metavar="SPEC",
                   help="angular momentum thresholds in kg·m²/s (default 1.5:15:1.5)")
    p.add_argument("--grid", default=None, metavar="FILE",
                   help="TOML or JSON file with keys modes, pc, lin, ang (lists, \"start:stop:step\" strings or "
                   "{start, stop, step} tables); flags override it")
    p.add_argument("--no-charts", action="store_true", help="skip the PNG charts")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-cache", action="store_true",
                   help="build the distance database here instead of using the cache (for timing the whole sweep)")


def grid_from_args(args: argparse.Namespace):
    from mgcore.study.sweep import REPORT_GRID, GridError, load_grid_file, make_grid, parse_modes, parse_values

    try:
        axes = load_grid_file(args.grid) if args.grid else {}
        if args.modes is not None:
            axes["modes"] = parse_modes(args.modes)
        for name in ("pc", "lin", "ang"):
            spec = getattr(args, name)
            if spec is not None:
                axes[name] = parse_values(spec, f"--{name}")
        return make_grid(REPORT_GRID, **axes)
    except GridError as exc:
        raise CLIError(str(exc)) from None


def run(args: argparse.Namespace) -> int:
    import time
    from pathlib import Path

    from mgcore.study.sweep import run_sweep, timed_stages
    from mgcore.study.writeup import analyse, write_outputs

    t_start = time.perf_counter()
    grid = grid_from_args(args)
    from mgcore.study.sweep import FineGrids

    try:
        counts = [int(v) for v in args.fine.split(",")]
        if len(counts) != 4 or min(counts) < 1:
            raise ValueError
    except ValueError:
        raise CLIError(f"--fine: expected four counts >= 1 like 40,20,8,20, got {args.fine!r}") from None
    fine = None if args.no_fair else FineGrids(*counts)
    if not args.seconds > 0:
        raise CLIError(f"--seconds must be > 0, got {args.seconds}")
    if args.walks < 1:
        raise CLIError(f"--walks must be >= 1, got {args.walks}")
    if not (args.min_transition >= 0 and args.min_transition < float("inf")):
        raise CLIError(f"--min-transition must be a finite number >= 0, got {args.min_transition}")
    from mgcore.base.validate import check_output_dir

    # What a previous sweep leaves in OUTDIR; anything else there is refused (the folder is replaced as a whole)
    out = check_output_dir(args.out, SWEEP_OUTPUTS, force=args.force, option="--out")

    t0 = time.perf_counter()
    pipe = load(args)
    load_s = time.perf_counter() - t0
    group, db, stage_s = timed_stages(pipe, args.group)
    stage_s["load_s"] += load_s

    seeds = list(range(args.seed, args.seed + args.walks))
    progress, finish = _progress(len(grid), quiet=args.no_progress)
    try:
        res = run_sweep(db, group, grid, seconds=args.seconds, seeds=seeds, policy=args.policy, progress=progress,
                        min_transition_s=args.min_transition, fine=fine, skate=not args.no_skate,
                        control_seed=args.control_seed, candidates=args.candidates)
    except ValueError as exc:
        raise CLIError(str(exc)) from None
    finally:
        finish()
    res.info["path"] = str(Path(args.dir).resolve()) if args.dir else "built-in data set"
    res.timings = {**stage_s, **res.timings}
    t4 = time.perf_counter()
    an = analyse(res)
    res.timings["statistics_s"] = time.perf_counter() - t4
    res.timings["total_s"] = time.perf_counter() - t_start
    t5 = time.perf_counter()
    try:
        files = write_outputs(res, out, charts=not args.no_charts, title=f"Sweep summary: {Path(args.dir or '.').name}",
                              analysis=an)
    except OSError as exc:
        raise CLIError(f"{out}: {exc.strerror or exc}") from None
    t_out = time.perf_counter() - t5

    plural = "s" if len(res) != 1 else ""
    fine_n = int((res.table["grid"] != "report").sum())
    print(f"{len(res)} graph{plural} ({', '.join(f'{m} {grid.count(m)}' for m in grid.modes)}"
          + (f", fair comparison {fine_n}" if fine_n else "") + f") on group {group.id}, {group.n_frames} frames; "
          f"{len(seeds)} walks of {args.seconds:g} s each")
    tm = res.timings
    print("time: " + ", ".join(f"{k.removesuffix('_s')} {v:.2f} s" for k, v in tm.items())
          + f"; writing outputs {t_out:.2f} s")
    for c in an.claims:
        print(f"  [{c.verdict}] {c.statement}")
    for c in an.fair:
        print(f"  [fair: {c.verdict()}] {c.a} vs {c.b}, {c.metric} at equal coverage "
              f"(median {c.median_change():+.1f} %)")
    for key in ("results", "fronts", "table", "summary"):
        print(f"wrote {files[key]}")
    n_charts = sum(1 for k in files if k.startswith("chart_"))
    if n_charts:
        print(f"wrote {n_charts} charts in {out}")
    return 0


def _progress(total: int, quiet: bool):
    """(callback(done, total), finish()) driving a rich progress bar on stderr, or no-ops."""
    if quiet or not sys.stderr.isatty():
        return None, lambda: None
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    bar = Progress(TextColumn("graphs"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                   console=Console(stderr=True), transient=True)
    task = bar.add_task("sweep", total=total)
    bar.start()

    def update(done: int, _total: int) -> None:
        bar.update(task, completed=done)

    return update, bar.stop
