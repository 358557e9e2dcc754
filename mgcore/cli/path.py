"""`mg path [DIR] --path "x,z x,z …" | --path-file FILE.json [--out walk.bvh] [--json]`: follow a floor path.

The walk starts at the path's first point facing its first segment (mgcore.synthesis.control.start_pose), a path
controller (mgcore.synthesis.control, METHOD.md §9) chooses the edges, and the walk stops at the end: at the frame
closest to the last point once the root has come within reach of it (or after --max-seconds). Errors are measured on the
exported motion: the distance of the root's floor path to the polyline (nearest point), per frame.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import TYPE_CHECKING

from mgcore.cli.common import CLIError, print_json
from mgcore.cli.graph import build, summary
from mgcore.cli.options import add_command

if TYPE_CHECKING:
    import numpy as np


def register(sub) -> None:
    p = add_command(sub, "path", help="walk along a floor path (x,z points in metres) and write the motion as BVH",
                    options=("data", "graph"), run=run, description="""
        Build the pruned motion graph, start at the path's first point facing its first segment, let the path
        planner (beam search over the graph's edges, replanning over a horizon) choose the transitions, stop at
        the end, clean the feet and write the motion.""")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--path", dest="path_points", metavar='"X,Z X,Z ..."',
                     help='the path\'s points in metres on the floor (x, z; y is up), e.g. "0,0 6,0 6,6"')
    src.add_argument("--path-file", metavar="JSON",
                     help='a JSON file: [[x, z], ...] or {"path": [[x, z], ...]}')
    p.add_argument("--speed", type=float, default=None, metavar="M_S",
                   help="the pace the planner asks for, m/s (default 1.2)")
    p.add_argument("--cost", choices=("nearest", "arc", "time"), default="nearest",
                   help="the planner's error per frame: nearest (distance to the nearest point of the path, progress "
                   "tracked forward; default), arc (Kovar's: the path point at equal arc length), time (a target "
                   "moving along the path at the pace); each plus the lag behind the pace")
    p.add_argument("--seed", type=int, default=0, help="random seed of the walker (default 0)")
    p.add_argument("--min-transition-s", type=float, default=0.5, metavar="S",
                   help="minimum seconds played along a clip between transitions (default 0.5)")
    p.add_argument("--max-seconds", type=float, default=None, metavar="S",
                   help="give up after this long (default: 3 × the path length at the pace, + 10 s; at most 3600 s "
                   "either way: a longer path is refused)")
    p.add_argument("--no-cleanup", action="store_true", help="skip the footskate cleanup (on by default)")
    p.add_argument("--out", default=None, metavar="BVH", help="write the walk to this BVH file")
    from mgcore.cli.method import add_method_args

    add_method_args(p)
    p.add_argument("--json", action="store_true",
                   help="print JSON: method, frames, seconds, path_length_m, walked_length_m, mean_error_m, "
                   "max_error_m, end_distance_m, reached_end, covered_fraction, left_path, followed, transitions, "
                   "planning_ms_mean, planning_ms_max (matching: per search), quality, graph (or matching)")


def parse_points(text: str, where: str = "--path") -> np.ndarray:
    """`"x,z x,z ..."` → `[P, 2]`; a one-line error naming the bad point."""
    import numpy as np

    pts = []
    for k, tok in enumerate(text.replace(";", " ").split()):
        parts = tok.split(",")
        try:
            if len(parts) != 2:
                raise ValueError
            x, z = float(parts[0]), float(parts[1])
        except ValueError:
            raise CLIError(f"{where}: point {k + 1} ({tok!r}) is not x,z") from None
        pts.append((x, z))
    return check_path(np.array(pts, dtype=np.float64).reshape(-1, 2), where)


def read_path_file(path: str) -> np.ndarray:
    import numpy as np

    from mgcore.base.validate import read_text_file

    text = read_text_file(path, "path file")
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise CLIError(f"{path}: not JSON (line {exc.lineno}: {exc.msg})") from None
    if isinstance(data, dict):
        if "path" not in data:
            raise CLIError(f'{path}: a JSON object needs a "path" key ([[x, z], ...])')
        data = data["path"]
    try:
        pts = np.asarray(data, dtype=np.float64)
    except (TypeError, ValueError):
        raise CLIError(f"{path}: the path must be a list of [x, z] numbers") from None
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise CLIError(f"{path}: the path must be a list of [x, z] pairs, got shape {list(pts.shape)}")
    return check_path(pts, path)


def check_path(pts: np.ndarray, where: str) -> np.ndarray:
    import numpy as np

    from mgcore.base.validate import check_floor_points

    pts = check_floor_points(pts, where)
    if pts.shape[0] < 2:
        raise CLIError(f"{where}: a path needs at least 2 points, got {pts.shape[0]}")
    if not np.linalg.norm(np.diff(pts, axis=0), axis=1).sum() > 0:
        raise CLIError(f"{where}: the path has zero length")
    if np.linalg.norm(pts[1] - pts[0]) == 0:
        keep = np.concatenate([[True], np.linalg.norm(np.diff(pts, axis=0), axis=1) > 0])
        pts = pts[keep]
    return pts


def run(args: argparse.Namespace) -> int:
    from mgcore.base.validate import SECONDS_MAX, SPEED_M_S, check_number, check_output_file
    from mgcore.synthesis import control

    pts = parse_points(args.path_points) if args.path_points is not None else read_path_file(args.path_file)
    if args.speed is not None:
        check_number(args.speed, "--speed", lo=SPEED_M_S[0], hi=SPEED_M_S[1], unit="m/s")
    check_number(args.min_transition_s, "--min-transition-s", lo=0.0, hi=60.0, unit="s")
    if args.max_seconds is not None:
        check_number(args.max_seconds, "--max-seconds", lo=0.1, hi=SECONDS_MAX, unit="s")
    if args.max_seconds is None:  # the default budget is capped: refuse a path too long for it before any work
        pace = args.speed if args.speed is not None else control.DEFAULT_SPEED_M_S
        length = float(control.polyline_arclength(pts)[-1])
        if length / pace > SECONDS_MAX:
            raise CLIError(f"the path is {length:.4g} m long: at {pace:g} m/s it needs about {length / pace:.4g} s, "
                           f"more than the {SECONDS_MAX:g} s a walk may last; shorten the path")
    if args.out:
        check_output_file(args.out, "bvh", force=args.force, option="--out", command="path")
    graph = None
    if args.method == "matching":
        from mgcore.cli.method import load_group
        from mgcore.synthesis.matching import follow_path

        pipe, group, opts, momentum = load_group(args)
    else:
        pipe, group, graph = build(args)
        if graph.is_empty:
            raise CLIError("the motion graph is empty, so the walk cannot turn: loosen the thresholds")
    if args.out:
        from mgcore.base.validate import check_not_input

        check_not_input(args.out, group.clip_files, option="--out")
    t0 = time.perf_counter()
    if graph is None:
        try:
            frames, walker, ctl, end = follow_path(group, pts, seed=args.seed, speed_m_s=args.speed,
                                                   max_seconds=args.max_seconds, momentum=momentum, options=opts)
        except ValueError as exc:
            raise CLIError(str(exc)) from None
    else:
        frames, walker, ctl, end = control.follow_path(graph, pts, seed=args.seed,
                                                       min_transition_s=args.min_transition_s,
                                                       speed_m_s=args.speed, max_seconds=args.max_seconds,
                                                       path_cost=args.cost)
    if not args.no_cleanup:
        from mgcore.cli.walk import clean

        frames = clean(frames, group)
    wall_s = time.perf_counter() - t0
    if args.out:
        from mgcore.motion.bvh import write_bvh

        try:
            write_bvh(args.out, group.skeleton, frames.root_pos_m, frames.local_quat, group.dt_s)
        except OSError as exc:
            raise CLIError(f"{args.out}: {exc.strerror or exc}") from None
        from mgcore.base.outputs import remember

        remember(args.out, "path")
    transitions = [t for t in walker.transitions if t.frame < end]
    stats = ctl.stats()
    if graph is None:  # the matcher asks no edge choices: its searches are the decisions
        ms = walker.stats()
        stats = {"planning_ms_mean": ms["search_ms_mean"], "planning_ms_max": ms["search_ms_max"],
                 "decisions": ms["searches"], "plans": ms["searches"]}
    info = {
        "method": args.method,
        "frames": len(frames),
        "seconds": len(frames) * group.dt_s,
        **control.path_metrics(frames, pts, ctl.reach_radius_m,
                               progress_m=ctl.progress_m * control.polyline_arclength(pts)[-1]
                               / max(ctl.path_length_m, 1e-9)),
        "transitions": len(transitions),
        "planning_ms_mean": stats["planning_ms_mean"],
        "planning_ms_max": stats["planning_ms_max"],
        "decisions": stats["decisions"],
        "plans": stats["plans"],
        "wall_s": wall_s,
        "cleanup": not args.no_cleanup,
    }
    if graph is None:
        from mgcore.cli.method import matching_info

        info["matching"] = matching_info(walker)
        window = walker.blend_frames
    else:
        info["graph"] = summary(graph, group)
        window = graph.window
    if not info["followed"]:
        why = (f"it left the path (up to {info['max_error_m']:.2f} m off it): the graph may lack the turns (loosen "
               "the thresholds, or use clips that turn)" if info["left_path"] else
               f"it stopped after {info['seconds']:.1f} s, the time limit (--max-seconds)")
        print(f"warning: the walk did not follow the path: it covered {100 * info['covered_fraction']:.0f} % of it "
              f"and ended {info['end_distance_m']:.2f} m from the last point; {why}", file=sys.stderr)
    if args.json:
        from mgcore.physics import quality

        info["quality"] = quality.measure_walk(frames, group, pipe.body(group), window,
                                               transition_frames=[t.frame for t in transitions])
        print_json(info)
        return 0
    print(f"path: {info['path_length_m']:.2f} m, walked {info['walked_length_m']:.2f} m in {info['frames']} frames "
          f"({info['seconds']:.2f} s at {group.fps:g} fps), {info['transitions']} transitions")
    print(f"error to the path: mean {info['mean_error_m']:.3f} m, max {info['max_error_m']:.3f} m; end "
          f"{info['end_distance_m']:.2f} m from the last point "
          f"({'reached' if info['reached_end'] else 'not reached'}), "
          f"{100 * info['covered_fraction']:.0f} % of the path covered")
    if graph is None:
        print(f"motion matching: {info['decisions']} searches, {info['planning_ms_mean']:.2f} ms mean, "
              f"{info['planning_ms_max']:.1f} ms max")
    else:
        print(f"planning: {info['planning_ms_mean']:.2f} ms mean, {info['planning_ms_max']:.1f} ms max per decision "
              f"({info['decisions']} decisions, {info['plans']} plans)")
    if args.out:
        print(f"wrote {args.out}")
    return 0
