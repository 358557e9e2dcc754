"""The distance database built on a Dask cluster (issue #9): `mg build DIR --scheduler tcp://HOST:PORT | local:N`.

The work is the single-process build's own tiling (`distance.plan_blocks`), cut into tasks of a few tiles each. The
client prepares the small per-frame `KernelInputs` once and broadcasts it to every worker; each task runs the
single-process block code on its tiles (`distance.block_candidates`, which evaluates minima with a one-pair halo,
or `distance.compute_block` when the dense matrices fit the client's budget) and returns candidate tables (or field
blocks); the client merges them with `distance.merge_candidates`. Same tiles, same code, same numba thread count
(pinned per task to the client's, because the kernel's row chunks depend on it) → results are bit-identical to
`distance.build_database`.

Failures are dask's business: every task is submitted with `retries`, and a task on a worker that dies is
rescheduled by the scheduler, so a lost worker costs time, not results. There is no home-made scheduler here.
`--device cuda` runs the tiles through `mgcore.gpu.TorchBlockKernel` instead (on the workers, when distributed).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

# Heavy imports (numba, numpy, dask, mgcore.distance, torch) happen inside the functions: `mg build` registers
# `add_scale_args` at start-up, and `mg --help` must stay fast.

DEFAULT_CONNECT_TIMEOUT_S = 10.0
DEVICES_HELP = "cpu (numba, the default) or cuda / cuda:N (PyTorch on a CUDA GPU)"
DEFAULT_RETRIES = 2
# Pairs per task (~1.5 s on 2 cores): enough to amortise the task round trip (~ms) and the workspace allocation,
# small enough that a retry repeats little work and that even 20 k frames give a dozen tasks to share.
TARGET_TASK_PAIRS = 8 * 2048 * 2048

Tile = tuple[tuple[int, int], tuple[int, int]]


class SchedulerError(RuntimeError):
    """The Dask scheduler given by the user cannot be used (bad address, unreachable, no workers)."""


def parse_scheduler(spec: str) -> tuple[str, int | str]:
    """("local", N) for "local:N" (N ≥ 1), else ("address", spec) for a Dask address such as tcp://HOST:8786."""
    text = str(spec).strip()
    if text.startswith("local"):
        _, _, count = text.partition(":")
        if not count.isdigit() or int(count) < 1:
            raise SchedulerError(f"--scheduler {spec!r}: use local:N with N >= 1 worker processes, e.g. local:2")
        return "local", int(count)
    if "://" not in text:
        raise SchedulerError(f"--scheduler {spec!r}: give a Dask scheduler address such as tcp://HOST:8786, or local:N")
    return "address", text


@contextmanager
def dask_client(scheduler: str, *, timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S) -> Iterator:
    """A `distributed.Client` for `scheduler` (see `parse_scheduler`), closed on exit.

    "local:N" starts a LocalCluster of N single-threaded worker processes (numba parallelises inside each task) and
    shuts it down afterwards; an address connects to an existing scheduler, or raises SchedulerError naming it when
    it does not answer within `timeout_s`.
    """
    from distributed import Client, LocalCluster

    kind, value = parse_scheduler(scheduler)
    if kind == "local":
        cluster = LocalCluster(n_workers=int(value), threads_per_worker=1, processes=True,
                               dashboard_address=":0")  # any free port: never clash with a running cluster
        with cluster, Client(cluster) as client:
            yield client
        return
    try:
        client = Client(value, timeout=timeout_s)
    except (OSError, TimeoutError, ValueError) as exc:
        raise SchedulerError(f"could not connect to the Dask scheduler at {value} within {timeout_s:g} s: {exc}"
                             ) from None
    try:
        yield client
    finally:
        client.close()


def single_process_plan(n_frames: int, window: int, max_memory_bytes: float, block: int | None = None,
                        dense: bool | None = None) -> tuple[bool, list[Tile], tuple[int, int], int]:
    """(dense?, blocks, workspace shape, tile side) exactly as `distance.build_from_arrays` plans them: dense builds
    fill row blocks of whole rows (C-contiguous slices of the matrices), candidate builds tile the matrix with
    `plan_blocks`' square blocks (`block` defaults to distance.DEFAULT_BLOCK) in row-major order. Same blocks and
    buffers → same floats, bit for bit."""
    from mgcore.distance import DEFAULT_BLOCK, DENSE_GRAM_BYTES, plan_blocks

    n = int(n_frames)
    block = DEFAULT_BLOCK if block is None else block
    dense_ok, b = plan_blocks(n, window, max_memory_bytes, block)
    if dense is not None:
        dense_ok = bool(dense)
    if dense_ok:
        rows = max(1, min(n, int(DENSE_GRAM_BYTES // (24 * (n + window)))))
        return True, [((i0, min(i0 + rows, n)), (0, n)) for i0 in range(0, n, rows)], (rows, n), b
    starts = range(0, n, b)
    side = min(b + 2, n)
    return False, [((i0, min(i0 + b, n)), (j0, min(j0 + b, n))) for i0 in starts for j0 in starts], (side, side), b


def candidate_accumulator(inp, caps: dict[str, float], max_memory_bytes: float, tile: int):
    """The single-process build's candidate accumulator with its budget (what is left of `max_memory_bytes` after
    one tile's working set and the kernel inputs): past it, a kind keeps its smallest values and its cap tightens.
    Fed the same tiles in the same order, it makes the same cuts."""
    from mgcore.distance import CANDIDATE_BYTES, CANDIDATE_KINDS, _CandidateAccumulator, _inputs_bytes, block_bytes

    spare = max_memory_bytes - block_bytes(tile, tile, inp.window) - _inputs_bytes(inp)
    return _CandidateAccumulator(caps, spare / CANDIDATE_BYTES / len(CANDIDATE_KINDS))


def restrict_to_caps(tables: dict, caps: dict[str, float]) -> dict:
    """The candidates of `tables` (found with caps at least as loose as `caps`) that pass `caps`, compared exactly
    as the minima kernel compares them: float32 fields against float64 caps, m = lin/10 + ang/1.5 in float32. The
    local-minimum test does not depend on the caps, so this equals extracting with `caps` in the first place."""
    import numpy as np

    from mgcore.distance import FIELDS, CandidateTable, momentum_distance

    out = {}
    for kind, t in tables.items():
        if kind == "pointcloud":
            keep = t.D <= caps["D"]
        else:
            m = momentum_distance(t.lin.astype(np.float32), t.ang.astype(np.float32)).astype(np.float64)
            keep = (t.lin <= caps["lin"]) & (t.ang <= caps["ang"]) & (m <= caps.get("m", np.inf))
        out[kind] = t if keep.all() else CandidateTable(t.a[keep], t.b[keep], *(getattr(t, f)[keep] for f in FIELDS))
    return out


def group_tasks(blocks: list[Tile], task_pairs: int = TARGET_TASK_PAIRS) -> list[list[Tile]]:
    """Consecutive blocks (row-major) grouped into tasks of about `task_pairs` pairs, at least one block each."""
    tasks, current, pairs = [], [], 0
    for tile in blocks:
        current.append(tile)
        pairs += (tile[0][1] - tile[0][0]) * (tile[1][1] - tile[1][0])
        if pairs >= task_pairs:
            tasks.append(current)
            current, pairs = [], 0
    if current:
        tasks.append(current)
    return tasks


@contextmanager
def _numba_threads(threads: int | None):
    """Run with `threads` numba threads (clamped to what this process allows), restoring the previous count."""
    if threads is None:
        yield
        return
    import numba as nb

    before = nb.get_num_threads()
    nb.set_num_threads(max(1, min(int(threads), nb.config.NUMBA_NUM_THREADS)))
    try:
        yield
    finally:
        nb.set_num_threads(before)


def run_tiles(inp, tiles: list[Tile], *, workspace_shape: tuple[int, int], dense: bool,
              caps: dict[str, float], threads: int | None, device: str = "cpu",
              before_tile: Callable[[Tile], None] | None = None):
    """One task: a list of each tile's candidate tables, or (dense) of (tile, fields) pairs.

    This is the function that runs on the workers: the single-process build's own block code with a workspace of
    the same shape (`single_process_plan`). `before_tile(tile)` is called before each tile (instrumentation and
    fault-injection tests). `inp` is the `distance.KernelInputs` of the whole frame axis.
    """
    from mgcore.distance import Workspace, block_candidates, compute_block

    with _numba_threads(threads):
        if device == "cpu":
            workspace = Workspace(*workspace_shape, inp.window)  # one allocation per task, as in build_from_arrays

            def candidates(r, c):
                return block_candidates(inp, r, c, caps, workspace=workspace)

            def fields(r, c):  # fresh C-contiguous arrays, like the client's row slices; they leave the task
                return compute_block(inp, r, c, workspace=workspace)
        else:
            from mgcore.gpu import TorchBlockKernel

            kernel = TorchBlockKernel(inp, device)

            def candidates(r, c):
                return kernel.block_candidates(r, c, caps)

            def fields(r, c):
                return kernel.compute_block(r, c)

        out = []
        for tile in tiles:  # a handful of tiles per task, never a loop over pairs
            if before_tile is not None:
                before_tile(tile)
            out.append((tile, fields(*tile)) if dense else candidates(*tile))
    return out


def prepare_worker(device: str = "cpu") -> str:
    """Runs on every worker before any data arrives: imports this module (numba, mgcore.distance) so that
    unpickling the inputs does not stall the worker's event loop, and checks `device` (DeviceUnavailableError)."""
    import mgcore.distance  # noqa: F401
    from mgcore.gpu import resolve_device

    return resolve_device(device)


def prepare_workers(client, device: str) -> None:
    """`prepare_worker` on every worker; a worker that cannot use `device` fails the build before any work."""
    from mgcore.gpu import DeviceUnavailableError

    try:
        client.run(prepare_worker, device)
    except (DeviceUnavailableError, ValueError) as exc:
        raise DeviceUnavailableError(f"a Dask worker cannot use {device}: {exc}") from None


def _task_result(fut, client):
    """The result of a finished task; a task that kept killing workers, or a lost scheduler, is a SchedulerError."""
    from distributed import KilledWorker

    try:
        return fut.result()
    except KilledWorker as exc:
        raise SchedulerError(f"a build task kept killing Dask workers (out of memory?): {exc}") from None
    except OSError as exc:  # CommClosedError and friends
        raise SchedulerError(f"lost the Dask scheduler at {client.scheduler.address}: {exc}") from None


def build_from_arrays_distributed(positions_m, weights, clip_ranges, window: int, linear, angular, *, client,
                                  max_memory_bytes: float = 2e9, caps: dict[str, float] | None = None,
                                  progress: Callable[[int, int], None] | None = None, block: int | None = None,
                                  dense: bool | None = None, device: str = "cpu", retries: int = DEFAULT_RETRIES,
                                  task_pairs: int = TARGET_TASK_PAIRS, threads: int | str | None = "client",
                                  before_tile: Callable[[Tile], None] | None = None):
    """`distance.build_from_arrays` with the tiles computed on the workers of the dask `client`.

    Dense-or-not, the blocks and their buffers come from `single_process_plan` with the same `max_memory_bytes`,
    `block` and `dense`, so every float equals the single-process build's. `threads` is the numba thread count each
    task runs with: "client" (default) pins it to this process's count (bit-identical results); None lets workers
    use their own (faster on big workers; fields then differ by float64 rounding, ~1e-13 m² absolute). `retries` is
    passed to every `client.submit`. `progress(pairs_done, pairs_total)` is called as tiles are merged, in order.
    Candidates are kept within `max_memory_bytes` exactly as the single-process build keeps them.
    """
    import numba as nb
    import numpy as np
    from distributed import as_completed

    from mgcore.distance import DEFAULT_CAPS, FIELDS, finish_database, prepare_kernel
    from mgcore.gpu import normalize_device

    t0 = time.perf_counter()
    caps = {**DEFAULT_CAPS, **(caps or {})}
    device = normalize_device(device)
    workers = client.scheduler_info().get("workers")
    if not workers:
        raise SchedulerError(f"the Dask scheduler at {client.scheduler.address} has no workers")
    prepare_workers(client, device)
    inp = prepare_kernel(positions_m, weights, clip_ranges, window, linear, angular)
    n = inp.n_frames
    dense_ok, blocks, ws_shape, tile = single_process_plan(n, inp.window, max_memory_bytes, block, dense)
    if threads == "client":
        threads = nb.get_num_threads()
    mats = {f: np.empty((n, n), np.float32) for f in FIELDS} if dense_ok else None
    acc = None if dense_ok else candidate_accumulator(inp, caps, max_memory_bytes, tile)
    tasks = group_tasks(blocks, task_pairs)
    task_pairs_done = [sum((r[1] - r[0]) * (c[1] - c[0]) for r, c in task) for task in tasks]
    # A few per-frame arrays, sent once to every worker. hash=False: a fresh key per build, because re-scattering
    # identical inputs under the key a previous build is still releasing races ("lost dependencies").
    shared = client.scatter(inp, broadcast=True, hash=False)
    # A window of tasks in flight, each submitted with the caps as they stand: results are taken in tile order
    # (the accumulator's cuts depend on it), so the window also bounds what waits on the client.
    window_tasks = max(4, 2 * len(workers))
    running, finished = {}, {}
    pending = as_completed()
    next_submit = next_take = done = 0

    def submit(i):
        fut = client.submit(run_tiles, shared, tasks[i], workspace_shape=ws_shape, dense=dense_ok,
                            caps=dict(acc.caps) if acc is not None else caps, threads=threads, device=device,
                            before_tile=before_tile, retries=retries, pure=False)
        running[fut] = i
        pending.add(fut)

    while next_submit < min(window_tasks, len(tasks)):
        submit(next_submit)
        next_submit += 1
    for fut in pending:
        i = running.pop(fut)
        finished[i] = _task_result(fut, client)
        fut.release()
        while next_take in finished:
            for item in finished.pop(next_take):
                if mats is not None:
                    (i0, i1), (j0, j1) = item[0]
                    for f in FIELDS:
                        mats[f][i0:i1, j0:j1] = item[1][f]
                else:
                    acc.add(restrict_to_caps(item, acc.caps))
            done += task_pairs_done[next_take]
            next_take += 1
            if progress is not None:
                progress(done, n * n)
        while next_submit < len(tasks) and len(running) < window_tasks and next_submit - next_take < 2 * window_tasks:
            submit(next_submit)
            next_submit += 1
    return finish_database(inp, n, mats, acc, caps, t0)


def build_database_distributed(group, momentum, *, scheduler: str | None = None, client=None,
                               window: int | None = None, weights: str = "uniform", body=None,
                               max_memory_bytes: float = 2e9, progress: Callable[[int, int], None] | None = None,
                               caps: dict[str, float] | None = None, device: str = "cpu",
                               timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S, **options):
    """`distance.build_database` on Dask: same arguments and result, plus `scheduler` ("tcp://HOST:PORT" or
    "local:N") or an open `client`, and `device` for the workers. `options` go to `build_from_arrays_distributed`."""
    from mgcore.distance import default_window, point_cloud_weights

    if (scheduler is None) == (client is None):
        raise ValueError("give exactly one of scheduler= or client=")
    k = default_window(group.fps) if window is None else int(window)
    w = point_cloud_weights(group, weights, body)
    positions = group.world_pos_m[:, group.joint_mask]
    args = (positions, w, group.clip_ranges, k, momentum.linear, momentum.angular)
    kwargs = dict(max_memory_bytes=max_memory_bytes, caps=caps, progress=progress, device=device, **options)
    if client is not None:
        db = build_from_arrays_distributed(*args, client=client, **kwargs)
    else:
        with dask_client(scheduler, timeout_s=timeout_s) as own:
            db = build_from_arrays_distributed(*args, client=own, **kwargs)
    db.weights = weights
    db.group_id = int(group.id)
    return db


# ----------------------------------------------------------------------------------------------------------------
# CLI glue for `mg build` (mgcore/cli/build.py calls these)


def add_scale_args(parser: argparse.ArgumentParser) -> None:
    """--scheduler, --scheduler-timeout and --device for `mg build`."""
    parser.add_argument("--scheduler", default=None, metavar="ADDR",
                        help="build on Dask: tcp://HOST:PORT of a running `dask scheduler`, or local:N for a "
                        "LocalCluster of N worker processes (default: this process). Results are identical.")
    parser.add_argument("--scheduler-timeout", type=float, default=DEFAULT_CONNECT_TIMEOUT_S, metavar="S",
                        help=f"seconds to wait for the scheduler to answer (default {DEFAULT_CONNECT_TIMEOUT_S:g})")
    parser.add_argument("--device", default="cpu", metavar="DEV",
                        help=f"block kernel device: {DEVICES_HELP}; same results within 1e-5 relative")


def wants_scale(args: argparse.Namespace) -> bool:
    """True when `mg build` must use this module (a scheduler or a non-CPU device was asked for)."""
    return getattr(args, "scheduler", None) is not None or str(getattr(args, "device", "cpu")).lower() != "cpu"


def build_with_args(args: argparse.Namespace, group, momentum, **build_kwargs):
    """The database as `mg build` asked for it via `add_scale_args` options; `build_kwargs` are those of
    `distance.build_database` (window, weights, body, max_memory_bytes, progress, caps). Errors become CLIError."""
    from mgcore.cli.common import CLIError
    from mgcore.distance import build_database
    from mgcore.gpu import DeviceUnavailableError, build_database_gpu, normalize_device, resolve_device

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
        return build_database_distributed(group, momentum, scheduler=scheduler, device=device,
                                          timeout_s=getattr(args, "scheduler_timeout", DEFAULT_CONNECT_TIMEOUT_S),
                                          **build_kwargs)
    except (SchedulerError, DeviceUnavailableError, ValueError) as exc:
        raise CLIError(str(exc)) from None
