"""`mg build DIR`: build (or load from the cache) the distance database of every skeleton group."""

from __future__ import annotations

import argparse
import re
import sys

from mgcore.cli.common import CLIError, add_data_args, print_json

_SIZE = re.compile(r"^\s*([0-9]*\.?[0-9]+(?:e[0-9]+)?)\s*([kmgt]?i?b?)\s*$", re.IGNORECASE)
_UNITS = {"": 1, "b": 1, "k": 1e3, "kb": 1e3, "kib": 1024, "m": 1e6, "mb": 1e6, "mib": 1024**2,
          "g": 1e9, "gb": 1e9, "gib": 1024**3, "t": 1e12, "tb": 1e12, "tib": 1024**4}


def parse_size(text: str) -> float:
    """'2GB', '500 MiB', '1e9' → bytes."""
    m = _SIZE.match(str(text))
    if not m or m.group(2).lower() not in _UNITS:
        raise argparse.ArgumentTypeError(f"not a memory size: {text!r} (e.g. 2GB, 512MiB)")
    value = float(m.group(1)) * _UNITS[m.group(2).lower()]
    if not value > 0:
        raise argparse.ArgumentTypeError(f"memory size must be > 0: {text!r}")
    return value


def add_db_args(p: argparse.ArgumentParser, *, memory: bool = True) -> None:
    """The options that change a distance database (shared by build, distance, export-sqlite)."""
    p.add_argument("--window", type=int, default=None,
                   help="window k in frames (default: the frame count nearest 1/3 s at the working fps)")
    p.add_argument("--weights", choices=("uniform", "mass"), default="uniform",
                   help="point-cloud joint weights: uniform, or the body segment masses (default uniform)")
    if memory:
        p.add_argument("--max-memory", type=parse_size, default=2e9, metavar="SIZE",
                       help="keep dense all-pairs matrices while they fit this budget, else candidates only "
                       "(default 2GB)")
    if "--cache" not in p._option_string_actions:
        p.add_argument("--cache", default=None, metavar="DIR",
                       help="cache folder (default: $MG_CACHE_DIR, else the user cache dir)")


def params_from_args(args: argparse.Namespace):
    from mgcore.cache import DatabaseParams

    if args.window is not None and args.window < 1:
        raise CLIError(f"--window must be >= 1, got {args.window}")
    return DatabaseParams(fps=args.fps, scale=args.scale, window=args.window, weights=args.weights,
                          body_table=args.body, mass_kg=args.mass,
                          max_memory_bytes=getattr(args, "max_memory", 2e9))


def cached_databases(args: argparse.Namespace, *, show_progress: bool = True):
    """(load result or None, databases, info) for DIR with the command's options, through the cache."""
    from mgcore.cache import build_folder
    from mgcore.cli.common import data_dir, load

    path = data_dir(args)
    if args.fps < 0:
        raise CLIError(f"--fps must be >= 0, got {args.fps}")
    params = params_from_args(args)
    loaded = {}

    def do_load():
        loaded["result"] = load(args)
        return loaded["result"]

    from mgcore.distributed import build_with_args, wants_scale

    builder = None
    if wants_scale(args):  # --scheduler / --device (mg build only): the Dask or GPU builder, identical results
        def builder(group, momentum, **kwargs):
            return build_with_args(args, group, momentum, **kwargs)

    with _progress(show_progress) as cb:
        try:
            dbs, info = build_folder(path, params, cache_dir=args.cache, progress=cb, load=do_load, builder=builder)
        except ValueError as exc:
            raise CLIError(str(exc)) from None
    return loaded.get("result"), dbs, info


class _progress:
    """A rich progress bar with ETA on stderr (pairs done per group), or nothing."""

    def __init__(self, enabled: bool):
        self.enabled = enabled
        self.bar = None
        self.tasks = {}

    def __enter__(self):
        if not self.enabled:
            return None
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

        self.bar = Progress(TextColumn("group {task.fields[group]}"), BarColumn(), MofNCompleteColumn(),
                            TextColumn("pairs"), TimeRemainingColumn(), console=Console(stderr=True),
                            transient=not sys.stderr.isatty())
        self.bar.start()
        return self

    def __call__(self, group_index: int, done: int, total: int) -> None:
        if group_index not in self.tasks:
            self.tasks[group_index] = self.bar.add_task("build", total=total, group=group_index)
        self.bar.update(self.tasks[group_index], completed=done)

    def __exit__(self, *exc):
        if self.bar is not None:
            self.bar.stop()
        return False


def register(sub) -> None:
    p = sub.add_parser("build", help="build the distance database (cached)",
                       description="For each skeleton group, compute Kovar's windowed point-cloud distance with its "
                       "alignment (theta, x0, z0) and the linear/angular momentum distances for every ordered pair "
                       "of frames, keep dense matrices while they fit --max-memory, and extract the transition "
                       "candidates (local minima). Results are cached by file contents and parameters.")
    add_data_args(p)
    add_db_args(p)
    from mgcore.distributed import add_scale_args  # stdlib-only import: keeps `mg --help` fast

    add_scale_args(p)
    p.add_argument("--json", action="store_true",
                   help="print JSON: groups (frames, pairs, seconds), pairs, seconds, pairs_per_s, cache_path, cached")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    _, dbs, info = cached_databases(args, show_progress=True)
    info = {k: v for k, v in info.items() if k != "keys"}
    if args.json:
        print_json(info)
        return 0
    for g in info["groups"]:
        cand = ", ".join(f"{k} {v}" for k, v in g["candidates"].items())
        took = "cached" if g["cached"] else f"{g['seconds']:.2f} s"
        print(f"group {g['id']}: {g['frames']} frames, {g['pairs']:,} pairs, window {g['window']}, {g['mode']}, "
              f"candidates: {cand}, {took}")
    rate = f", {info['pairs_per_s']:,.0f} pairs/s" if info["pairs_per_s"] else ""
    print(f"total {info['pairs']:,} pairs in {info['seconds']:.2f} s{rate}; cache {info['cache_path']}"
          + (" (nothing recomputed)" if info["cached"] else ""))
    return 0
