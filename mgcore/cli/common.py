"""Options and helpers shared by the `mg` subcommands: data loading, group choice, JSON output, errors."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from mgcore.base import validate
from mgcore.base.resources import default_data_dir
from mgcore.database import tiling

# The built-in synthetic data set (`mg synth` writes it; see assets/README.md), shipped in the wheel as mg_data.
DEFAULT_DATA_DIR = default_data_dir()


# A user-facing error: printed as one line, exit status 2, never a traceback. The same class as the validation
# layer's, so a check in mgcore.base.validate and a command's own `raise CLIError(...)` are one kind of error.
CLIError = validate.ValidationError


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
    parser.add_argument("--trim", choices=("auto", "none"), default="auto",
                        help="auto (default): drop converter artefacts at the clip ends (a T-pose or all-zero frame "
                        "followed by a jump) and repair isolated root teleports; none: keep every frame")
    parser.add_argument("--root-offset", choices=("replace", "add"), default="replace",
                        help="how position channels combine with OFFSET: replace (default; as Blender, PyMO and "
                        "MotionBuilder read them: the root channels are the absolute position) or add (OFFSET + "
                        "channels)")
    parser.add_argument("--group-by", choices=("names", "skeleton"), default="names",
                        help="names (default): one group per joint names and tree, other subjects' bone lengths "
                        "retargeted onto the group skeleton; skeleton: one group per bone-length set")
    if "--force" not in parser._option_string_actions:
        parser.add_argument("--force", action="store_true",
                            help="accept a --scale that makes an implausible person, and overwrite outputs of "
                            "another kind")


def data_dir(args: argparse.Namespace) -> Path:
    """DIR (or the built-in data set), after checking the loading options (every data command comes here first)."""
    check_data_args(args)
    path = Path(args.dir) if args.dir else DEFAULT_DATA_DIR
    if not path.exists():
        if args.dir is None:
            raise CLIError(f"the built-in data set is missing at {path}; run `mg synth {path}` or give a folder")
        raise CLIError(f"{path}: no such file or folder")
    if not (path.is_file() or path.is_dir()):  # /dev/null, a FIFO: exists, but holds no clips
        raise CLIError(f"{path}: not a BVH file or folder (a device or other special file)")
    return path


def load(args: argparse.Namespace, *, quiet: bool = False, allow_empty: bool = False):
    """Load DIR with the shared options. Bad files and loader warnings (trimmed clips, mixed proportions) are
    reported one line each on stderr (`quiet`: the caller reports them). None loadable is an error, after every bad
    file's reason, unless `allow_empty` (the caller reports the empty result, e.g. `mg info --json`)."""
    from mgcore.motion.bvh import BVHError
    from mgcore.motion.dataset import check_scale, load_motions

    path = data_dir(args)
    try:
        result = load_motions(path, fps=args.fps, scale=args.scale, trim=getattr(args, "trim", "auto"),
                              root_offset=getattr(args, "root_offset", "replace"),
                              group_by=getattr(args, "group_by", "names"))
    except (BVHError, ValueError) as exc:
        raise CLIError(str(exc)) from None
    if not quiet:
        for err in result.errors:
            print(f"skipped {err}", file=sys.stderr)
        for warning in result.warnings:
            print(f"warning: {warning}", file=sys.stderr)
    if not result.groups:
        if allow_empty:
            return result
        if quiet:  # the reasons were not printed above: the user must see why nothing loaded
            for err in result.errors:
                print(f"skipped {err}", file=sys.stderr)
        bad = f" ({len(result.errors)} bad files, reasons above)" if result.errors else ""
        raise CLIError(f"{path}: no loadable BVH clip{bad}")
    check_scale(result, args.scale, force=getattr(args, "force", False))
    if getattr(args, "group", None) is not None:
        validate.check_group(result, args.group)  # every command: an unknown id is an error listing the groups
    return result


def check_data_args(args: argparse.Namespace) -> None:
    """The loading options (--fps, --scale, --mass, --group, --window when present), checked before any work."""
    args.fps = validate.check_fps(args.fps)
    args.scale = validate.check_scale_value(args.scale)
    if getattr(args, "mass", None) is not None:
        args.mass = validate.check_mass(args.mass)
    if getattr(args, "group", None) is not None:
        args.group = validate.check_int(args.group, "--group", lo=0)
    if getattr(args, "window", None) is not None:
        args.window = tiling.check_window(args.window)
    if getattr(args, "seed", None) is not None:
        args.seed = validate.check_seed(args.seed)
    if getattr(args, "seconds", None) is not None:
        args.seconds = validate.check_seconds(args.seconds)
    # Graph thresholds given as numbers (mg graph/walk/view/record; mg sweep's are grid specs, checked there)
    thresholds = {k: getattr(args, k) for k in ("pc", "lin", "ang", "grf", "torque")
                  if isinstance(getattr(args, k, None), (int, float))}
    if thresholds and isinstance(getattr(args, "mode", None), str):
        validate.check_thresholds(args.mode, **thresholds)


def choose_group(result, group_id: int | None):
    """The requested group, or the one with the most frames; an unknown id lists the groups there are."""
    return validate.check_group(result, group_id)


def cache_warner(cache_dir=None):
    """The `warn` callback for the cache functions. An unusable cache folder (cannot be created or written) is
    said once, here, and its read/write failures afterwards are silent: the work goes on in memory."""
    import os

    from mgcore.database.cache import cache_root

    root = cache_root(cache_dir)
    problem = None
    try:
        if root.exists() and not root.is_dir():
            raise NotADirectoryError(0, f"{'$MG_CACHE_DIR' if not cache_dir else '--cache'} names a file, "
                                        "not a folder")
        root.mkdir(parents=True, exist_ok=True)
        if not os.access(root, os.W_OK | os.X_OK):
            problem = "permission denied"
    except OSError as exc:
        problem = exc.strerror or str(exc)
    if problem:
        print(f"mg cache: cannot use the cache folder {root} ({problem}); working without the cache "
              "(--cache DIR or $MG_CACHE_DIR chooses another)", file=sys.stderr)
        return lambda msg: None
    return WarnOnce()


class WarnOnce:
    """A `warn(msg)` callback printing each kind of message once (its text before the first ': '): an unwritable
    cache folder fails once per group and once for the folder manifest, and says so once."""

    def __init__(self, prefix: str = "mg cache"):
        self.prefix, self.seen = prefix, set()

    def __call__(self, msg: str) -> None:
        kind = msg.split(": ", 1)[0]
        if kind not in self.seen:
            self.seen.add(kind)
            print(f"{self.prefix}: {msg}", file=sys.stderr)


def console(**kwargs):
    """A rich Console for a command's output whose closed pipe (`mg info DIR | head -1`) raises BrokenPipeError, so
    that mgcore.cli.main stops quietly with exit 0 as for every other output form (rich's own default exits 1)."""
    from rich.console import Console

    class _PipeConsole(Console):
        def on_broken_pipe(self) -> None:
            self.quiet = True
            raise BrokenPipeError

    return _PipeConsole(**kwargs)


def print_json(obj) -> None:
    """`obj` as strict JSON (NaN and ±inf as null, mgcore.base.atomic.json_safe), serialised completely before the
    first byte is printed: never half a document."""
    from mgcore.base.atomic import json_safe

    text = json.dumps(json_safe(obj), indent=2, allow_nan=False, default=_json_default)
    sys.stdout.write(text + "\n")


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
