"""`mg walk DIR --seconds S --seed N [--out walk.bvh]`: a seeded random walk over the motion graph, as BVH.

The walk is played back with Kovar's alignment and blend (mgcore.synthesis.walk) at the working fps and written on the
group's skeleton (metres, ZXY rotation channels), loadable by mg, PyPI `bvh` and Blender.
"""

from __future__ import annotations

import argparse

from mgcore.cli.common import CLIError, print_json
from mgcore.cli.graph import build, summary
from mgcore.cli.options import add_command


def register(sub) -> None:
    p = add_command(sub, "walk", help="synthesize a random walk over the motion graph and write it as BVH",
                    options=("data", "graph"), run=run, description="""
        Build the pruned motion graph for the thresholds, walk it at random from a seed (the same seed gives the
        same walk), blend each transition over the database window and write the motion as BVH on the group's
        skeleton.""")
    p.add_argument("--seconds", type=float, default=60.0, help="length of the walk in seconds (default 60)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--policy", choices=("uniform", "weighted"), default="uniform",
                   help="uniform: every out-edge alike; weighted: P ∝ exp(−D/σ), σ the graph's mean transition D, "
                   "so low-D transitions are favoured (default uniform)")
    p.add_argument("--min-transition-s", type=float, default=1.0, metavar="S",
                   help="minimum seconds of motion played along a clip between two transitions (after the previous "
                   "blend ends); before that the walk plays on, unless the clip ends (default 1.0; 0: a transition "
                   "may follow at every node)")
    p.add_argument("--no-cleanup", action="store_true",
                   help="skip the footskate cleanup (mgcore.physics.footskate: planted toes locked, two-bone leg IK), "
                   "on by default, to compare")
    p.add_argument("--out", default=None, metavar="BVH", help="write the walk to this BVH file")
    from mgcore.cli.method import add_method_args

    add_method_args(p)
    p.add_argument("--json", action="store_true",
                   help="print JSON: method, frames, seconds, transitions (frame, from, to, D, lin, ang; matching: D "
                   "is the match cost), matching (options, searches), mean_transition_distance, repeats "
                   "(longest_repeat, forced_repeats, trap_edges: Walker.repeat_stats; graph only), graph (the `mg "
                   "graph` stats), quality "
                   "(mgcore.physics.quality.measure_walk: "
                   "foot_skate_m_s, foot_skate_blend_m_s, source_foot_skate_m_s, continuity ratios)")


def run(args: argparse.Namespace) -> int:
    from mgcore.base.validate import check_frames, check_output_file

    if args.out:
        check_output_file(args.out, "bvh", force=args.force, option="--out", command="walk")
    graph = matcher = None
    if args.method == "matching":
        from mgcore.cli.method import load_group

        pipe, group, opts, momentum = load_group(args)
    else:
        pipe, group, graph = build(args)
    if args.out:
        from mgcore.base.validate import check_not_input

        check_not_input(args.out, group.clip_files, option="--out")
    n_joints = group.skeleton.n_joints
    # root [3] + local quaternions [J, 4] in float64, and the BVH text (~12 characters per channel)
    check_frames(args.seconds * group.fps, 8 * (3 + 4 * n_joints) + 12 * (3 + 3 * n_joints),
                 f"a {args.seconds:g} s walk at {group.fps:g} fps", "lower --seconds or --fps")
    if args.method == "matching":
        from mgcore.synthesis.matching import Matcher

        try:
            walker = matcher = Matcher(group, seed=args.seed, momentum=momentum, options=opts)
        except ValueError as exc:
            raise CLIError(str(exc)) from None
    else:
        try:
            walker = pipe.walker(graph, seed=args.seed, policy=args.policy, min_transition_s=args.min_transition_s)
        except ValueError as exc:
            raise CLIError(f"--min-transition-s: {exc}") from None
    frames = walker.take_seconds(args.seconds)
    if not args.no_cleanup:
        frames = clean(frames, group)
    if args.out:
        from mgcore.motion.bvh import write_bvh

        try:
            write_bvh(args.out, group.skeleton, frames.root_pos_m, frames.local_quat, group.dt_s)
        except OSError as exc:
            raise CLIError(f"{args.out}: {exc.strerror or exc}") from None
        from mgcore.base.outputs import remember

        remember(args.out, "walk")
    info = {
        "method": args.method,
        "frames": len(frames),
        "seconds": len(frames) * group.dt_s,
        "transitions": [t.to_dict() for t in walker.transitions],
        "mean_transition_distance": walker.mean_transition_distance,
        "cleanup": not args.no_cleanup,
    }
    if matcher is not None:
        from mgcore.cli.method import matching_info

        info["matching"] = matching_info(matcher)
        window = matcher.blend_frames
    else:
        info["repeats"] = walker.repeat_stats()
        info["graph"] = summary(graph, group)
        window = graph.window
    if args.json:
        from mgcore.physics import quality

        info["quality"] = quality.measure_walk(frames, group, pipe.body(group), window,
                                               transition_frames=[t.frame for t in walker.transitions])
        print_json(info)
        return 0
    mean = info["mean_transition_distance"]
    if matcher is not None:
        m = info["matching"]
        print(f"walk (motion matching): {info['frames']} frames ({info['seconds']:.2f} s at {group.fps:g} fps), "
              f"{len(info['transitions'])} transitions, {m['searches']} searches "
              f"({m['search_ms_mean']:.2f} ms mean), momentum weight {m['momentum_weight']:g}")
    else:
        print(f"walk: {info['frames']} frames ({info['seconds']:.2f} s at {group.fps:g} fps), "
              f"{len(info['transitions'])} transitions, mean transition D "
              + (f"{mean:.6g} m²" if mean is not None else "— (none taken)"))
        g = info["graph"]
        print(f"graph: {g['nodes']} nodes, {g['edges']} edges, {g['transitions']} transitions, "
              f"coverage {g['coverage']:.3f} ({graph.mode})")
        r = info["repeats"]
        if r["trap_edges"] or r["forced_repeats"]:
            print(f"gap: {r['trap_edges']} edges lead into loops the {args.min_transition_s:g} s gap cannot leave "
                  f"(not taken); longest repeat of one transition {r['longest_repeat']}, forced repeats "
                  f"{r['forced_repeats']}")
    if args.out:
        print(f"wrote {args.out}")
    return 0


def clean(frames, group):
    """Footskate cleanup of a finished walk; a skeleton without legs to solve is a one-line error."""
    from mgcore.physics.footskate import clean_frames

    try:
        return clean_frames(frames, group)
    except ValueError as exc:
        raise CLIError(f"footskate cleanup: {exc} (use --no-cleanup)") from None
