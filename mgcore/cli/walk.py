"""`mg walk DIR --seconds S --seed N [--out walk.bvh]`: a seeded random walk over the motion graph, as BVH.

The walk is played back with Kovar's alignment and blend (mgcore.walk) at the working fps and written on the group's
skeleton (metres, ZXY rotation channels), loadable by mg, PyPI `bvh` and Blender.
"""

from __future__ import annotations

import argparse

from mgcore.cli.common import CLIError, add_data_args, print_json
from mgcore.cli.graph import add_graph_args, build, summary


def register(sub) -> None:
    p = sub.add_parser("walk", help="synthesize a random walk over the motion graph and write it as BVH",
                       description="Build the pruned motion graph for the thresholds, walk it at random from a "
                       "seed (the same seed gives the same walk), blend each transition over the database window "
                       "and write the motion as BVH on the group's skeleton.")
    add_data_args(p)
    add_graph_args(p)
    p.add_argument("--seconds", type=float, default=60.0, help="length of the walk in seconds (default 60)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--policy", choices=("uniform", "weighted"), default="uniform",
                   help="uniform: every out-edge alike; weighted: P ∝ exp(−D/σ), σ the graph's mean transition D, "
                   "so low-D transitions are favoured (default uniform)")
    p.add_argument("--out", default=None, metavar="BVH", help="write the walk to this BVH file")
    p.add_argument("--json", action="store_true",
                   help="print JSON: frames, seconds, transitions (frame, from, to, D, lin, ang), "
                   "mean_transition_distance, graph (the `mg graph` stats)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if not args.seconds > 0:
        raise CLIError(f"--seconds must be > 0, got {args.seconds}")
    group, graph = build(args)
    walker = graph.walker(seed=args.seed, policy=args.policy)
    frames = walker.take_seconds(args.seconds)
    if args.out:
        from mgcore.bvh import write_bvh

        try:
            write_bvh(args.out, group.skeleton, frames.root_pos_m, frames.local_quat, group.dt_s)
        except OSError as exc:
            raise CLIError(f"{args.out}: {exc.strerror or exc}") from None
    info = {
        "frames": len(frames),
        "seconds": len(frames) * group.dt_s,
        "transitions": [t.to_dict() for t in walker.transitions],
        "mean_transition_distance": walker.mean_transition_distance,
        "graph": summary(graph, group),
    }
    if args.json:
        print_json(info)
        return 0
    mean = info["mean_transition_distance"]
    print(f"walk: {info['frames']} frames ({info['seconds']:.2f} s at {group.fps:g} fps), "
          f"{len(info['transitions'])} transitions, mean transition D "
          + (f"{mean:.6g} m²" if mean is not None else "— (none taken)"))
    g = info["graph"]
    print(f"graph: {g['nodes']} nodes, {g['edges']} edges, {g['transitions']} transitions, "
          f"coverage {g['coverage']:.3f} ({graph.mode})")
    if args.out:
        print(f"wrote {args.out}")
    return 0
