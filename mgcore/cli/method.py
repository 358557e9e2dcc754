"""`--method graph|matching` and the motion-matching options shared by `mg walk` and `mg path` (not a subcommand)."""

from __future__ import annotations

import argparse

from mgcore.cli.common import CLIError


def add_method_args(p: argparse.ArgumentParser) -> None:
    from mgcore.synthesis.matching import DEFAULT_MOMENTUM_WEIGHT, METHODS, MatchOptions

    d = MatchOptions()
    g = p.add_argument_group("synthesis method")
    g.add_argument("--method", choices=METHODS, default="graph",
                   help="graph: walk the pruned motion graph (default); matching: motion matching, every frame a "
                   "candidate of a feature search, inertialized jumps (mgcore.synthesis.matching, METHOD.md §13); "
                   "the graph options then do not apply")
    g.add_argument("--momentum-weight", type=float, default=DEFAULT_MOMENTUM_WEIGHT, metavar="W",
                   help="matching: weight of the whole-body momentum features (linear and angular, root frame); "
                   f"0 = classic matching (default {DEFAULT_MOMENTUM_WEIGHT:g}, chosen in docs/matching.md)")
    g.add_argument("--feature-weights", default="", metavar="G=W,...",
                   help="matching: weights of the other feature groups, e.g. traj_dir=2,foot_pos=1 (groups foot_pos, "
                   "foot_vel, root_vel, traj_pos, traj_dir)")
    g.add_argument("--search-interval-s", type=float, default=d.search_interval_s, metavar="S",
                   help=f"matching: seconds between searches (default {d.search_interval_s:g}; also when the request "
                   "changes sharply)")
    g.add_argument("--halflife-s", type=float, default=d.halflife_s, metavar="S",
                   help=f"matching: halflife of the inertialization offset (default {d.halflife_s:g})")


def match_options(args: argparse.Namespace):
    """The MatchOptions the arguments ask for; a one-line error naming the option."""
    from mgcore.base.validate import check_number
    from mgcore.synthesis.features import FeatureWeights
    from mgcore.synthesis.matching import MatchOptions

    check_number(args.momentum_weight, "--momentum-weight", lo=0.0, hi=1e3)
    check_number(args.search_interval_s, "--search-interval-s", lo=0.0, hi=10.0, lo_open=True, unit="s")
    check_number(args.halflife_s, "--halflife-s", lo=0.0, hi=10.0, lo_open=True, unit="s")
    try:
        weights = FeatureWeights.parse(args.feature_weights, momentum=args.momentum_weight)
    except ValueError as exc:
        raise CLIError(f"--feature-weights: {exc}") from None
    return MatchOptions(weights=weights, search_interval_s=args.search_interval_s, halflife_s=args.halflife_s)


def load_group(args: argparse.Namespace):
    """Matching needs no graph: the command's pipeline, its group, the options and the group's momenta (pipe, group,
    options, momentum)."""
    from mgcore.cli.common import open_pipeline, report_load

    opts = match_options(args)
    pipe = open_pipeline(args)
    report_load(args, pipe)
    group = pipe.group(args.group)
    return pipe, group, opts, pipe.momentum(group)


def matching_info(matcher) -> dict:
    """The `matching` block of --json: options and search statistics."""
    o = matcher.options
    return {"momentum_weight": o.weights.momentum, "weights": dict(vars(o.weights)),
            "search_interval_s": o.search_interval_s, "halflife_s": o.halflife_s, "feature_dims": matcher.db.n_dims,
            **matcher.stats()}
