"""`mg export-sqlite DIR OUT.db`: the distance database in the report's SQLite schema."""

from __future__ import annotations

import argparse
from pathlib import Path

from mgcore.cli.build import cached_databases
from mgcore.cli.common import CLIError, print_json
from mgcore.cli.options import add_command


def register(sub) -> None:
    p = add_command(sub, "export-sqlite", help="write the database in the report's SQLite schema",
                    options=("data", "database"), run=run, description="""
        Write tables animations(id, filename, max_timekey) and transitions(from_anim_id, to_anim_id,
        from_timekey, to_timekey, distance, linearMomentumDistance, angularMomentumDistance, world_rotation,
        translation_x, translation_z). Timekeys are seconds from the clip start. Rows are the transition
        candidates, or every valid pair with --all.""")
    p.add_argument("out", metavar="OUT.db", help="the SQLite file to write (replaced atomically)")
    p.add_argument("--all", action="store_true", help="every valid pair, not only the candidates")
    p.add_argument("--json", action="store_true", help="print JSON (path, animations, transitions, all)")


def run(args: argparse.Namespace) -> int:
    from mgcore.base.validate import check_output_file, sniff_kind
    from mgcore.database.sqlite_export import export_sqlite

    # `mg export-sqlite clip.bvh`: argparse gives the only positional to OUT.db. A BVH is data, never the output.
    out = Path(args.out)
    if args.dir is None and (out.suffix.lower() == ".bvh" or out.is_dir() or sniff_kind(out) == "bvh"):
        raise CLIError(f"{out} is data, not the output: give the data and the database, "
                       f"e.g. mg export-sqlite {out} out.db")
    check_output_file(args.out, "sqlite", force=args.force, option="OUT.db")
    pipe, dbs, _ = cached_databases(args, show_progress=not args.json)
    groups = pipe.groups if args.group is None else [pipe.group(args.group)]  # names and ranges need the clips
    import sqlite3

    try:
        info = export_sqlite(args.out, groups, dbs, all_pairs=args.all)
    except OSError as exc:  # the temp file is gone (atomic_path); the old OUT.db, if any, untouched
        raise CLIError(f"{args.out}: cannot write ({exc.strerror or exc})") from None
    except sqlite3.Error as exc:  # "database or disk is full", "disk I/O error"
        raise CLIError(f"{args.out}: cannot write ({exc})") from None
    except ValueError as exc:
        raise CLIError(f"{args.out}: {exc}") from None
    if args.json:
        print_json(info)
    else:
        print(f"wrote {info['path']}: {info['animations']} animations, {info['transitions']:,} transitions"
              + (" (every pair)" if args.all else " (candidates)"))
    return 0

