"""`mg graph DIR --mode M --pc X --lin Y --ang Z`: build the SCC-pruned motion graph and print its stats.

Default thresholds (DEFAULT_PC/LIN/ANG in mgcore.synthesis.graph) are the middle of the report's grids (pc 0.003–0.030
m², lin 10–100 kg·m/s, ang 1.5–15 kg·m²/s); on the shared data at 30 fps they give a graph that covers ~90 % of the
frames with a mean transition D well under the threshold.
"""

from __future__ import annotations

import argparse
import sys

from mgcore.cli.common import CLIError, open_pipeline, print_json, report_load
from mgcore.cli.options import add_command


def register(sub) -> None:
    p = add_command(sub, "graph", help="build the pruned motion graph for thresholds and print its stats",
                    options=("data", "graph"), run=run, description="""
        Build the distance database of a skeleton group (or load it from the cache), keep the candidate
        transitions that pass the thresholds, prune to the largest strongly connected component and print nodes,
        edges, transitions, densities, coverage and the mean and maximum transition distance, before and after
        pruning.""")
    p.add_argument("--json", action="store_true",
                   help="print JSON: nodes, edges, transitions, density_report, density_directed, coverage, mean_D, "
                   "max_D, before_pruning, message, mode, thresholds, group")
    p.add_argument("--graphml", default=None, metavar="OUT", help="also write the graph as GraphML (Gephi, yEd)")


def build(args: argparse.Namespace):
    """The command's pipeline, its group and the graph for the command's mode and thresholds: (pipe, group,
    graph). Every option is checked before the clips are read."""
    from mgcore.cli.common import cache_warner

    grf, torque = getattr(args, "grf", None), getattr(args, "torque", None)
    pipe = open_pipeline(args)
    # The thresholds against each other (e.g. --grf outside hybrid mode), before any work
    from mgcore.synthesis.graph import check_thresholds

    try:
        check_thresholds(args.mode, args.pc, args.lin, args.ang, grf, torque)
    except ValueError as exc:
        raise CLIError(str(exc)) from None
    report_load(args, pipe)
    group = pipe.group(args.group)
    graph = pipe.graph(group, args.mode, args.pc, args.lin, args.ang, grf, torque, warn=cache_warner(args.cache))
    if graph.message:
        print(f"mg {args.command}: {graph.message}", file=sys.stderr)
    return pipe, group, graph


def summary(graph, group) -> dict:
    return {**graph.stats(), "mode": graph.mode, "thresholds": graph.thresholds, "group": int(group.id)}


def run(args: argparse.Namespace) -> int:
    if args.graphml:
        from mgcore.base.validate import check_output_file

        check_output_file(args.graphml, "graphml", force=args.force, option="--graphml")
    _, group, graph = build(args)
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
