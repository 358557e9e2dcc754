"""The `mg` console command: a thin argparse layer over the mgcore (and app) library.

Each subcommand is one module in this package exposing `register(subparsers)`. Modules import their heavy
dependencies inside the function they register, so `mg --help` stays fast and `import mgcore` never imports GL.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

# Order is the order of `mg --help`.
COMMANDS = ("info", "build", "distance", "export_sqlite", "graph", "walk", "path", "quality", "synth", "sweep", "view",
            "record", "cache")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mg",
        description="Motion graphs from BVH folders: load, measure momentum, build the distance database, "
        "build and walk graphs, view, record and reproduce the report's experiment.",
    )
    from mgcore import __version__

    parser.add_argument("--version", action="version", version=f"mg {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="<command>")
    sub.required = True
    for name in COMMANDS:
        importlib.import_module(f"mgcore.cli.{name}").register(sub)
    parser.subcommands = sub.choices  # name → its parser, for errors that name the subcommand
    return parser


def _parse(parser: argparse.ArgumentParser, argv: list[str] | None) -> argparse.Namespace:
    """parse_args, except that unknown options are reported by the subcommand's parser (`mg walk: error:
    unrecognized arguments: --bogus`, with its usage), not by the top-level `mg`."""
    args, extra = parser.parse_known_args(argv)
    if extra:
        sub = getattr(parser, "subcommands", {}).get(getattr(args, "command", None))
        (sub or parser).error(f"unrecognized arguments: {' '.join(extra)}")
    return args


def main(argv: list[str] | None = None) -> int:
    from mgcore.base.validate import ValidationError
    from mgcore.cli.common import CLIError

    parser = build_parser()
    args = _parse(parser, argv)
    try:
        code = int(args.func(args) or 0)
        sys.stdout.flush()  # a closed pipe shows here, inside the handler, not at interpreter exit
        return code
    except (CLIError, ValidationError) as exc:
        return _error(args, str(exc))
    except KeyboardInterrupt:
        print(f"mg {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # `mg distance --json | head -1`: the reader stopped reading; stop quietly. Point stdout at /dev/null so
        # the interpreter's final flush does not report the broken pipe again.
        try:
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        except (OSError, ValueError):
            pass
        return 0
    except MemoryError:
        return _error(args, "out of memory; lower the size of the work (--window, --seconds, --fps, fewer files)")
    except OSError as exc:  # a file the command could not read or write: one line, naming it
        where = f"{exc.filename}: " if exc.filename else ""
        return _error(args, f"{where}{exc.strerror or exc}")


def _error(args: argparse.Namespace, message: str) -> int:
    print(f"mg {args.command}: error: {message}", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
