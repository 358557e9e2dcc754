"""Options and helpers shared by the `mg` subcommands: data loading, group choice, JSON output, errors."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

# The built-in synthetic data set (`mg synth` writes it; see assets/README.md).
DEFAULT_DATA_DIR = Path(__file__).resolve().parents[2] / "assets" / "clips"


class CLIError(Exception):
    """A user-facing error: printed as one line, exit status 2, never a traceback."""


def add_data_args(parser: argparse.ArgumentParser, *, optional_dir: bool = True) -> None:
    """DIR plus the loading options every data-reading subcommand shares."""
    if optional_dir:
        parser.add_argument("dir", nargs="?", default=None, metavar="DIR",
                            help="BVH file or folder (searched recursively); default: the built-in data set")
    else:
        parser.add_argument("dir", metavar="DIR", help="BVH file or folder (searched recursively)")
    parser.add_argument("--fps", type=float, default=30.0,
                        help="working frame rate; every clip is resampled to it (0 keeps native rates "
                        "when they all agree; default 30, as in the report)")
    parser.add_argument("--scale", type=float, default=None,
                        help="metres per file unit, overriding the detection from rest-pose height")
    parser.add_argument("--group", type=int, default=None,
                        help="skeleton group id (default: the group with the most frames)")
    parser.add_argument("--body", choices=("male", "female", "average"), default="male", nargs="?", const="male",
                        help="Plagenhoef 1983 segment table (default male)")
    parser.add_argument("--mass", type=float, default=75.0, help="total body mass in kg (default 75)")


def data_dir(args: argparse.Namespace) -> Path:
    path = Path(args.dir) if args.dir else DEFAULT_DATA_DIR
    if not path.exists():
        if args.dir is None:
            raise CLIError(f"the built-in data set is missing at {path}; run `mg synth {path}` or give a folder")
        raise CLIError(f"{path}: no such file or folder")
    return path


def load(args: argparse.Namespace, *, quiet: bool = False):
    """Load DIR with the shared options. Bad files are reported one line each on stderr; none loadable is an error."""
    from mgcore.bvh import BVHError
    from mgcore.dataset import load_motions

    path = data_dir(args)
    if args.fps < 0:
        raise CLIError(f"--fps must be >= 0, got {args.fps}")
    if args.scale is not None and not args.scale > 0:
        raise CLIError(f"--scale must be > 0, got {args.scale}")
    try:
        result = load_motions(path, fps=args.fps, scale=args.scale)
    except (BVHError, ValueError) as exc:
        raise CLIError(str(exc)) from None
    if not quiet:
        for err in result.errors:
            print(f"skipped {err}", file=sys.stderr)
    if not result.groups:
        bad = f" ({len(result.errors)} bad files)" if result.errors else ""
        raise CLIError(f"{path}: no loadable BVH clip{bad}")
    return result


def choose_group(result, group_id: int | None):
    """The requested group, or the one with the most frames."""
    try:
        return result.select_group(group_id)
    except ValueError as exc:
        raise CLIError(str(exc)) from None


def print_json(obj) -> None:
    json.dump(obj, sys.stdout, indent=2, allow_nan=False, default=_json_default)
    sys.stdout.write("\n")


def _json_default(obj):
    import numpy as np

    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return float(obj)
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")
