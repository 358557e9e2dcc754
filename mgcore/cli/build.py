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
    p.add_argument("--momentum-pairing", choices=("corresponding", "endpoints"), default="corresponding",
                   help="which frames the momentum, force and torque distances compare: corresponding (default: "
                   "RMS over the k frame pairs the blend pairs, after the window's alignment) or endpoints (the "
                   "report's reading: first frame of the A window against the last of the B window)")
    if memory:
        p.add_argument("--max-memory", type=parse_size, default=2e9, metavar="SIZE",
                       help="memory budget of the build: tiles and the candidate tables stay within it "
                       "(past it only the best candidates are kept and the caps tighten; default 2GB)")
    if "--cache" not in p._option_string_actions:
        p.add_argument("--cache", default=None, metavar="DIR",
                       help="cache folder (default: $MG_CACHE_DIR, else the user cache dir)")


def params_from_args(args: argparse.Namespace):
    from mgcore.database.cache import DatabaseParams

    if args.window is not None:
        from mgcore.database.tiling import check_window

        args.window = check_window(args.window)
    if getattr(args, "max_memory", None) is not None:
        from mgcore.base.validate import check_budget

        args.max_memory = check_budget(args.max_memory, "--max-memory")
    load = {name: getattr(args, name) for name in ("trim", "root_offset", "group_by") if hasattr(args, name)}
    return DatabaseParams(fps=args.fps, scale=args.scale, window=args.window, weights=args.weights,
                          body_table=args.body, mass_kg=args.mass,
                          max_memory_bytes=getattr(args, "max_memory", 2e9),
                          momentum_pairing=getattr(args, "momentum_pairing", "corresponding"), load=load)


def cached_databases(args: argparse.Namespace, *, show_progress: bool = True):
    """(load result or None, databases, info) for DIR with the command's options, through the cache."""
    import dataclasses

    from mgcore.cli.common import cache_warner, choose_group, data_dir, load
    from mgcore.database.cache import build_folder, load_or_build
    from mgcore.database.tiling import check_window

    path = data_dir(args)
    params = params_from_args(args)
    check_scale_args(args)  # --device, --scheduler: before the cache lookup, so a warm cache accepts no bad option
    loaded = {}
    warn = cache_warner(args.cache)

    def do_load():
        result = load(args)
        if args.window is not None:
            check_window(args.window, clip_frames=[int(b - a) for g in result.groups for a, b in g.clip_ranges])
        loaded["result"] = result
        return result

    builder = None
    if wants_scale(args):  # --scheduler / --device (mg build only): the Dask or GPU builder, identical results
        def builder(group, momentum, **kwargs):
            return build_with_args(args, group, momentum, **kwargs)

    if getattr(args, "group", None) is not None:
        # One group only (an unknown id is an error listing the groups; never a silent fallback to another group)
        result = do_load()
        result = dataclasses.replace(result, groups=[choose_group(result, args.group)])
        with _progress(show_progress) as cb:
            try:
                dbs, info = load_or_build(result, params, cache_dir=args.cache, progress=cb, warn=warn,
                                          builder=builder)
            except ValueError as exc:
                raise CLIError(str(exc)) from None
        return result, dbs, info
    with _progress(show_progress) as cb:
        try:
            dbs, info = build_folder(path, params, cache_dir=args.cache, progress=cb, load=do_load, builder=builder,
                                     warn=warn)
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
                       "alignment (theta, x0, z0) for every ordered pair of frames in one streaming pass, keep the "
                       "transition candidates (local minima of D and of the momentum distance) with their linear/"
                       "angular momentum, force and torque distances. Results are cached by file contents and "
                       "parameters (candidates and per-frame inputs; dense fields are recomputed on demand).")
    add_data_args(p)
    add_db_args(p)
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
        mode = "" if g["mode"] == "candidates" else f"{g['mode']}, "
        print(f"group {g['id']}: {g['frames']} frames, {g['pairs']:,} pairs, window {g['window']}, {mode}"
              f"candidates: {cand}, {took}")
    rate = f", {info['pairs_per_s']:,.0f} pairs/s" if info["pairs_per_s"] else ""
    print(f"total {info['pairs']:,} pairs in {info['seconds']:.2f} s{rate}; cache {info['cache_path']}"
          + (" (nothing recomputed)" if info["cached"] else ""))
    return 0


# ----------------------------------------------------------------------------------------------------------------
# Scale-out options: --scheduler (Dask, mgcore.database.distributed) and --device (torch, mgcore.database.gpu)

# mgcore.database.distributed.DEFAULT_CONNECT_TIMEOUT_S (not imported: keeps --help fast)
DEFAULT_CONNECT_TIMEOUT_S = 10.0


def add_scale_args(parser: argparse.ArgumentParser) -> None:
    """--scheduler, --scheduler-timeout and --device for `mg build`."""
    parser.add_argument("--scheduler", default=None, metavar="ADDR",
                        help="build on Dask: tcp://HOST:PORT of a running `dask scheduler`, or local:N for a "
                        "LocalCluster of N worker processes (default: this process). Results are identical.")
    parser.add_argument("--scheduler-timeout", type=float, default=DEFAULT_CONNECT_TIMEOUT_S, metavar="S",
                        help=f"seconds to wait for the scheduler to answer (default {DEFAULT_CONNECT_TIMEOUT_S:g})")
    parser.add_argument("--device", default="cpu", metavar="DEV",
                        help="tile kernel device: cpu (numba, the default) or cuda / cuda:N (PyTorch on a CUDA "
                        "GPU); same candidates, fields within 1e-5 relative")


def check_scale_args(args: argparse.Namespace) -> None:
    """--device (a known name, usable here), --scheduler (an address or local:N within the cores) and
    --scheduler-timeout, checked before any work or cache lookup; CLIError naming the option."""
    if not hasattr(args, "device") and not hasattr(args, "scheduler"):
        return
    from mgcore.base.validate import check_number
    from mgcore.database.distributed import SchedulerError, parse_scheduler
    from mgcore.database.gpu import DeviceUnavailableError, resolve_device

    try:
        if str(getattr(args, "device", "cpu")).lower() != "cpu":
            resolve_device(args.device)
        if getattr(args, "scheduler", None) is not None:
            parse_scheduler(args.scheduler)
    except (SchedulerError, DeviceUnavailableError, ValueError) as exc:
        msg = str(exc)
        raise CLIError(msg if msg.startswith("--") else f"--device: {msg}" if "device" in msg else msg) from None
    if getattr(args, "scheduler_timeout", None) is not None:
        args.scheduler_timeout = check_number(args.scheduler_timeout, "--scheduler-timeout", lo=0.0, lo_open=True,
                                              hi=3600.0, unit="s")


def wants_scale(args: argparse.Namespace) -> bool:
    """True when `mg build` must use a scale-out builder (a scheduler or a non-CPU device was asked for)."""
    return getattr(args, "scheduler", None) is not None or str(getattr(args, "device", "cpu")).lower() != "cpu"


def build_with_args(args: argparse.Namespace, group, momentum, **build_kwargs):
    """The database as `mg build` asked for it via `add_scale_args` options; `build_kwargs` are those of
    `distance.build_database`. The GPU kernel reaches Dask workers as a `kernel_factory`, so
    mgcore.database.distributed and mgcore.database.gpu never import each other. Errors become CLIError."""
    import functools

    from mgcore.database.distance import build_database
    from mgcore.database.distributed import SchedulerError, build_database_distributed, parse_scheduler
    from mgcore.database.gpu import (
        DeviceUnavailableError,
        TorchBlockKernel,
        build_database_gpu,
        normalize_device,
        resolve_device,
    )

    scheduler = getattr(args, "scheduler", None)
    try:
        asked = getattr(args, "device", "cpu")
        device = normalize_device(asked)
        if scheduler is None:
            if device == "cpu":
                return build_database(group, momentum, **build_kwargs)
            resolve_device(asked)  # the error names the device as the user wrote it
            return build_database_gpu(group, momentum, device=device, **build_kwargs)
        parse_scheduler(scheduler)  # a bad address fails before anything starts
        options = {}
        if device != "cpu":
            options = {"kernel_factory": functools.partial(TorchBlockKernel, device=device),
                       "worker_check": functools.partial(resolve_device, device)}
        return build_database_distributed(group, momentum, scheduler=scheduler,
                                          timeout_s=getattr(args, "scheduler_timeout", DEFAULT_CONNECT_TIMEOUT_S),
                                          **options, **build_kwargs)
    except (SchedulerError, DeviceUnavailableError, ValueError) as exc:
        raise CLIError(str(exc)) from None
