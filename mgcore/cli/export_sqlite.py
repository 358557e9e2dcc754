"""`mg export-sqlite DIR OUT.db`: the distance database in the report's SQLite schema."""

from __future__ import annotations

import argparse

from mgcore.cli.build import add_db_args, cached_databases
from mgcore.cli.common import CLIError, add_data_args, load, print_json


def register(sub) -> None:
    p = sub.add_parser("export-sqlite", help="write the database in the report's SQLite schema",
                       description="Write tables animations(id, filename, max_timekey) and transitions(from_anim_id, "
                       "to_anim_id, from_timekey, to_timekey, distance, linearMomentumDistance, "
                       "angularMomentumDistance, world_rotation, translation_x, translation_z). Timekeys are seconds "
                       "from the clip start. Rows are the transition candidates, or every valid pair with --all.")
    add_data_args(p)
    p.add_argument("out", metavar="OUT.db", help="the SQLite file to write (replaced atomically)")
    add_db_args(p)
    p.add_argument("--all", action="store_true", help="every valid pair, not only the candidates")
    p.add_argument("--json", action="store_true", help="print JSON (path, animations, transitions, all)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from mgcore.sqlite_export import export_sqlite

    result, dbs, _ = cached_databases(args, show_progress=not args.json)
    if result is None:  # the databases came from the cache; the clips' names and ranges still need the files
        result = load(args, quiet=True)
    block_fields = None
    if args.all and any(db.dense is None for db in dbs):
        block_fields = [_recompute_rows(args, g, db) for g, db in zip(result.groups, dbs)]
    try:
        info = export_sqlite(args.out, result.groups, dbs, all_pairs=args.all, block_fields=block_fields)
    except (OSError, ValueError) as exc:
        raise CLIError(f"{args.out}: {exc}") from None
    if args.json:
        print_json(info)
    else:
        print(f"wrote {info['path']}: {info['animations']} animations, {info['transitions']:,} transitions"
              + (" (every pair)" if args.all else " (candidates)"))
    return 0


def _recompute_rows(args, group, db):
    """Rows i0..i1 of a candidates-only database, recomputed block by block (bounded memory)."""
    from mgcore.body import build_body, compute_momentum
    from mgcore.distance import compute_block, point_cloud_weights, prepare_kernel

    body = build_body(group.skeleton, mass_kg=args.mass, table=args.body)
    mom = compute_momentum(group, body)
    inp = prepare_kernel(group.world_pos_m[:, group.joint_mask], point_cloud_weights(group, args.weights, body),
                         group.clip_ranges, db.window, mom.linear, mom.angular)
    return lambda i0, i1: compute_block(inp, (i0, i1), (0, inp.n_frames))
