"""The `mg` console command: a thin argparse layer over the mgcore (and app) library.

Each subcommand is one module in this package exposing `register(subparsers)`. Modules import their heavy
dependencies inside the function they register, so `mg --help` stays fast and `import mgcore` never imports GL.
"""

from __future__ import annotations

import argparse
import importlib
import sys

# Order is the order of `mg --help`.
COMMANDS = ("info", "build", "distance", "export_sqlite", "graph", "walk", "synth", "sweep", "view", "record")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mg",
        description="Motion graphs from BVH folders: load, measure momentum, build the distance database, "
        "build and walk graphs, view, record and reproduce the report's experiment.",
    )
    sub = parser.add_subparsers(dest="command", metavar="<command>")
    sub.required = True
    for name in COMMANDS:
        importlib.import_module(f"mgcore.cli.{name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    from mgcore.cli.common import CLIError

    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except CLIError as exc:
        print(f"mg {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"mg {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
