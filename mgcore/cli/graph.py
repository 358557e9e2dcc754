"""`mg graph DIR --mode M --pc X --lin Y --ang Z`: build the SCC-pruned motion graph and print its stats.

Default thresholds (DEFAULT_PC/LIN/ANG in mgcore.synthesis.graph) are the middle of the report's grids (pc 0.003–0.030
m², lin 10–100 kg·m/s, ang 1.5–15 kg·m²/s); on the shared data at 30 fps they give a graph that covers ~90 % of the
frames with a mean transition D well under the threshold.
"""

from __future__ import annotations

import argparse
import sys

from mgcore.cli.common import CLIError, add_data_args, choose_group, load, print_json


def add_graph_args(p: argparse.ArgumentParser) -> None:
    """Mode and thresholds, shared with `mg walk`."""
    from mgcore.synthesis.graph import DEFAULT_ANG, DEFAULT_LIN, DEFAULT_PC, MODES

    p.add_argument("--mode", choices=MODES, default="hybrid",
                   help="pointcloud: D ≤ pc; momentum: lin ≤ lin and ang ≤ ang (momentum candidates, the local "
                   "minima of lin/10 + ang/1.5); hybrid: all three on the pointcloud candidates (default)")
    p.add_argument("--pc", type=float, default=DEFAULT_PC,
                   help=f"point-cloud distance threshold D in m² (default {DEFAULT_PC})")
    p.add_argument("--lin", type=float, default=DEFAULT_LIN,
                   help=f"linear momentum distance threshold in kg·m/s (default {DEFAULT_LIN})")
    p.add_argument("--ang", type=float, default=DEFAULT_ANG,
                   help=f"angular momentum distance threshold in kg·m²/s (default {DEFAULT_ANG})")
    p.add_argument("--grf", type=float, default=None, metavar="N",
                   help="hybrid mode: also keep only transitions whose ground-reaction-force distance is ≤ N newtons "
                   "(default: no force filter)")
    p.add_argument("--torque", type=float, default=None, metavar="NM",
                   help="hybrid mode: also keep only transitions whose torque distance (about the COM) is ≤ NM N·m "
                   "(default: no torque filter)")
    from mgcore.cli.build import add_db_args

    add_db_args(p, memory=False)  # --window, --weights, --cache: the database the graph is built from


def register(sub) -> None:
    p = sub.add_parser("graph", help="build the pruned motion graph for thresholds and print its stats",
                       description="Build the distance database of a skeleton group (or load it from the cache), "
                       "keep the candidate transitions that pass the thresholds, prune to the largest strongly "
                       "connected component and print nodes, edges, transitions, densities, coverage and the mean "
                       "and maximum transition distance, before and after pruning.")
    add_data_args(p)
    add_graph_args(p)
    p.add_argument("--json", action="store_true",
                   help="print JSON: nodes, edges, transitions, density_report, density_directed, coverage, mean_D, "
                   "max_D, before_pruning, message, mode, thresholds, group")
    p.add_argument("--graphml", default=None, metavar="OUT", help="also write the graph as GraphML (Gephi, yEd)")
    p.set_defaults(func=run)


def database(args: argparse.Namespace, group):
    """The group's distance database, from the cache (mgcore.database.cache) when a valid entry exists."""
    from mgcore.cli.build import params_from_args
    from mgcore.cli.common import cache_warner
    from mgcore.database.cache import load_or_build

    try:
        dbs, _ = load_or_build([group], params_from_args(args), cache_dir=args.cache,
                               warn=cache_warner(args.cache))
    except ValueError as exc:
        raise CLIError(str(exc)) from None
    return dbs[0]


def build(args: argparse.Namespace):
    """Load, choose the group, get its database and build the graph. Returns (group, graph)."""
    from mgcore.base.validate import check_thresholds as validate_thresholds
    from mgcore.synthesis.graph import build_graph, check_thresholds

    extra = {k: getattr(args, k) for k in ("grf", "torque") if getattr(args, k, None) is not None}
    validate_thresholds(args.mode, pc=args.pc, lin=args.lin, ang=args.ang, **extra)
    grf, torque = getattr(args, "grf", None), getattr(args, "torque", None)
    try:
        check_thresholds(args.mode, args.pc, args.lin, args.ang, grf, torque)
    except ValueError as exc:
        raise CLIError(str(exc)) from None
    result = load(args)
    group = choose_group(result, args.group)
    if args.window is not None:
        from mgcore.database.tiling import check_window

        check_window(args.window, clip_frames=[int(b - a) for a, b in group.clip_ranges])
    db = database(args, group)
    try:
        graph = build_graph(db, group, args.mode, args.pc, args.lin, args.ang, grf, torque)
    except ValueError as exc:
        raise CLIError(str(exc)) from None
    if graph.message:
        print(f"mg {args.command}: {graph.message}", file=sys.stderr)
    return group, graph


def summary(graph, group) -> dict:
    return {**graph.stats(), "mode": graph.mode, "thresholds": graph.thresholds, "group": int(group.id)}


def run(args: argparse.Namespace) -> int:
    if args.graphml:
        from mgcore.base.validate import check_output_file

        check_output_file(args.graphml, "graphml", force=args.force, option="--graphml")
    group, graph = build(args)
    if args.graphml:
        try:
            graph.write_graphml(args.graphml)
        except OSError as exc:
            raise CLIError(f"{args.graphml}: {exc.strerror or exc}") from None
    info = summary(graph, group)
    if args.json:
        print_json(info)
        return 0
    print_stats(info)
    if args.graphml:
        print(f"wrote {args.graphml}")
    return 0


def print_stats(info: dict) -> None:
    from rich.table import Table

    from mgcore.cli.common import console as console_

    def fmt(v):
        if v is None:
            return "—"
        if isinstance(v, float):
            return f"{v:.6g}"
        return str(v)

    th = ", ".join(f"{k} ≤ {v:g}" for k, v in info["thresholds"].items() if v is not None)
    t = Table(title=f"motion graph, group {info['group']}, {info['mode']} ({th})", title_justify="left")
    t.add_column("")
    t.add_column("pruned (largest SCC)", justify="right")
    t.add_column("before pruning", justify="right")
    for key in ("nodes", "edges", "transitions", "density_report", "density_directed", "coverage", "mean_D", "max_D"):
        t.add_row(key, fmt(info[key]), fmt(info["before_pruning"][key]))
    console = console_()
    if not console.is_terminal:
        console = console_(width=200)  # piped output: don't wrap the table to 80 characters
    console.print(t)
