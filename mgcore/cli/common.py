"""Options and helpers shared by the `mg` subcommands: data loading, group choice, JSON output, errors."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from mgcore.base import validate
from mgcore.base.resources import default_data_dir

# The built-in synthetic data set (`mg synth` writes it; see assets/README.md), shipped in the wheel as mg_data.
DEFAULT_DATA_DIR = default_data_dir()


# A user-facing error: printed as one line, exit status 2, never a traceback. The same class as the validation
# layer's, so a check in mgcore.base.validate and a command's own `raise CLIError(...)` are one kind of error.
CLIError = validate.ValidationError


def options_from_args(args: argparse.Namespace):
    """The mgcore.pipeline.Options of a command's arguments (the one mapping from CLI names to options)."""
    from mgcore.pipeline import Options

    return Options(fps=args.fps, scale=args.scale, trim=getattr(args, "trim", "auto"),
                   root_offset=getattr(args, "root_offset", "replace"), group_by=getattr(args, "group_by", "names"),
                   filter_hz=getattr(args, "filter_hz", 6.0),
                   body_table=getattr(args, "body", "male"), mass_kg=getattr(args, "mass", 75.0),
                   window=getattr(args, "window", None), weights=getattr(args, "weights", "uniform"),
                   momentum_pairing=getattr(args, "momentum_pairing", "corresponding"),
                   max_memory_bytes=getattr(args, "max_memory", None) or 2e9, cache_dir=getattr(args, "cache", None),
                   use_cache=not getattr(args, "no_cache", False))


def open_pipeline(args: argparse.Namespace):
    """The command's mgcore.pipeline.Pipeline: every option checked before any work (the pipeline's options as a
    whole, then the command's own: seed, seconds, thresholds, group); the clips are read on first use."""
    from mgcore import pipeline

    check_command_args(args)
    pipe = pipeline.open(args.dir, options_from_args(args))
    for name in ("fps", "scale", "window"):   # the normalised values, for the commands that print them
        if hasattr(args, name):
            setattr(args, name, getattr(pipe.options, name))
    return pipe


def data_dir(args: argparse.Namespace) -> Path:
    """DIR (or the built-in data set), after checking every option."""
    return open_pipeline(args).path


def load(args: argparse.Namespace, *, quiet: bool = False, allow_empty: bool = False):
    """The command's pipeline with its clips loaded. Bad files and loader warnings (trimmed clips, mixed
    proportions) are reported one line each on stderr (`quiet`: the caller reports them). None loadable is an
    error, after every bad file's reason, unless `allow_empty` (the caller reports the empty result, e.g.
    `mg info --json`)."""
    pipe = open_pipeline(args)
    report_load(args, pipe, quiet=quiet, allow_empty=allow_empty)
    return pipe


def print_warnings(lines, args: argparse.Namespace) -> None:
    """Warning lines on stderr, one per kind with the first few clips (mgcore.base.messages), every one with
    --verbose."""
    from mgcore.base.messages import summarize_warnings

    for line in summarize_warnings(lines, verbose=getattr(args, "verbose", False)):
        print(f"warning: {line}", file=sys.stderr)


def report_load(args: argparse.Namespace, pipe, *, quiet: bool = False, allow_empty: bool = False) -> None:
    """Read the clips of `pipe` and say what went wrong on the way (see `load`); check --scale and --group."""
    from mgcore.motion.dataset import check_scale

    result = pipe.result
    if not quiet:
        for err in result.errors:
            print(f"skipped {err}", file=sys.stderr)
        print_warnings(result.warnings, args)
    if not result.groups:
        if allow_empty:
            return
        if quiet:  # the reasons were not printed above: the user must see why nothing loaded
            for err in result.errors:
                print(f"skipped {err}", file=sys.stderr)
        bad = f" ({len(result.errors)} bad files, reasons above)" if result.errors else ""
        raise CLIError(f"{pipe.path}: no loadable BVH clip{bad}")
    check_scale(result, pipe.options.scale, force=getattr(args, "force", False))
    if getattr(args, "group", None) is not None:
        validate.check_group(result, args.group)  # every command: an unknown id is an error listing the groups


def check_command_args(args: argparse.Namespace) -> None:
    """The command's own options (--group, --seed, --seconds, numeric thresholds), checked before any work; the
    data options are mgcore.pipeline.Options', checked as a whole when the pipeline opens."""
    if getattr(args, "group", None) is not None:
        args.group = validate.check_int(args.group, "--group", lo=0)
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
