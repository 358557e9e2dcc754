"""`mg build DIR`: build (or load from the cache) the distance database of every skeleton group."""

from __future__ import annotations

import argparse
import sys

from mgcore.cli.common import CLIError, print_json
from mgcore.cli.options import DEFAULT_CONNECT_TIMEOUT_S, add_command


def cached_databases(args: argparse.Namespace, *, show_progress: bool = True):
    """(pipeline, databases, info) for DIR with the command's options, through the cache (an unchanged folder
    loads without parsing BVH; then `pipeline.loaded` is False)."""
    from mgcore.cli.common import cache_warner, open_pipeline, report_load

    pipe = open_pipeline(args)
    check_scale_args(args)  # --device, --scheduler: before the cache lookup, so a warm cache accepts no bad option
    builder = None
    if wants_scale(args):  # --scheduler / --device (mg build only): the Dask or GPU builder, identical results
        def builder(group, momentum, **kwargs):
            return build_with_args(args, group, momentum, **kwargs)

    if getattr(args, "group", None) is not None:
        report_load(args, pipe)  # one group only: an unknown id is an error listing the groups
    with _progress(show_progress) as cb:
        dbs, info = pipe.databases(args.group, progress=cb, warn=cache_warner(args.cache), builder=builder,
                                   loaded=lambda: report_load(args, pipe))
    return pipe, dbs, info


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
    p = add_command(sub, "build", help="build the distance database (cached)",
                    options=("data", "database", "scale"), run=run, description="""
        For each skeleton group, compute Kovar's windowed point-cloud distance with its alignment (theta, x0,
        z0) for every ordered pair of frames in one streaming pass, keep the transition candidates (local minima
        of D and of the momentum distance) with their linear/angular momentum, force and torque distances.
        Results are cached by file contents and parameters (candidates and per-frame inputs; dense fields are
        recomputed on demand).""")
    p.add_argument("--json", action="store_true",
                   help="print JSON: groups (frames, pairs, seconds), pairs, seconds, pairs_per_s, cache_path, cached")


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
