"""The distance database built on a Dask cluster (issue #9): `mg build DIR --scheduler tcp://HOST:PORT | local:N`.

The work is the single-process build's own tiling plan (`mgcore.database.tiling.plan_tiles`), cut into tasks of a few
tiles each. The client prepares the small per-frame `KernelInputs` once and broadcasts it to every worker; each task
runs the single-process tile code (`distance.block_candidates`: the streaming candidate pass with a one-pair halo) and
returns candidate tables; the client feeds them, in plan order, to the same `distance.CandidateAccumulator`. Same
tiles, same code, and row chunks fixed by the plan (never by the thread count) → results are bit-identical to
`distance.build_database`.

Failures are dask's business: every task is submitted with `retries`, and a task on a worker that dies is
rescheduled by the scheduler, so a lost worker costs time, not results. The one loss dask cannot repair, the
scattered inputs dying with every worker that held them (a worker that joined after the scatter holds none), is
repaired here by scattering them again and resubmitting. There is no home-made scheduler here.
Another tile kernel (e.g. `mgcore.database.gpu.TorchBlockKernel` for `--device cuda`) is passed in as `kernel_factory`:
this module never imports the GPU module (nor it this one).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

# Heavy imports (numba, numpy, dask, mgcore.database.distance, torch) happen inside the functions: `mg build` registers
# `add_scale_args` at start-up, and `mg --help` must stay fast.

DEFAULT_CONNECT_TIMEOUT_S = 10.0
DEFAULT_RETRIES = 2
# Pairs per task (~1.5 s on 2 cores): enough to amortise the task round trip (~ms) and the workspace allocation,
# small enough that a retry repeats little work and that even 20 k frames give a dozen tasks to share.
TARGET_TASK_PAIRS = 8 * 2048 * 2048

def _quiet_dask() -> None:
    """Silence dask's and asyncio's loggers for the rest of the process, and its atexit hook (a cluster torn down by
    Ctrl-C while its workers start logs tracebacks about workers that never finished starting)."""
    import atexit
    import logging

    for name in ("distributed", "asyncio", "tornado"):
        logging.getLogger(name).setLevel(logging.CRITICAL + 1)
    try:  # a cluster interrupted while it started cannot be closed at exit either: dask's atexit hook would raise
        from distributed.deploy.spec import close_clusters

        atexit.unregister(close_clusters)
    except ImportError:
        pass


class SchedulerError(RuntimeError):
    """The Dask scheduler given by the user cannot be used (bad address, unreachable, no workers)."""


def parse_scheduler(spec: str) -> tuple[str, int | str]:
    """("local", N) for "local:N" (N ≥ 1), else ("address", spec) for a Dask address such as tcp://HOST:8786."""
    text = str(spec).strip()
    if text.startswith("local"):
        _, _, count = text.partition(":")
        cores = os.cpu_count() or 1
        if not count.isdigit() or not 1 <= int(count) <= cores:
            # More single-threaded workers than cores only oversubscribe them, and 1000 processes never start
            got = f" (this machine has {cores} cores)" if count.isdigit() and int(count) > cores else ""
            raise SchedulerError(f"--scheduler {spec!r}: use local:N with 1 <= N <= {cores} worker processes{got}, "
                                 f"e.g. local:{min(2, cores)}")
        return "local", int(count)
    if "://" not in text:
        raise SchedulerError(f"--scheduler {spec!r}: give a Dask scheduler address such as tcp://HOST:8786, or local:N")
    return "address", text


@contextmanager
def dask_client(scheduler: str, *, timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S) -> Iterator:
    """A `distributed.Client` for `scheduler` (see `parse_scheduler`), closed on exit.

    "local:N" starts a LocalCluster of N single-threaded worker processes (each task runs `threads_per_task`
    numba threads, so N workers share the cores without oversubscribing them) and shuts it down afterwards; an
    address connects to an existing scheduler, or raises SchedulerError naming it when it does not answer within
    `timeout_s`.
    """
    from distributed import Client, LocalCluster

    kind, value = parse_scheduler(scheduler)
    if kind == "local":
        try:
            cluster = LocalCluster(n_workers=int(value), threads_per_worker=1, processes=True,
                                   dashboard_address=":0")  # any free port: never clash with a running cluster
            with cluster, Client(cluster) as client:
                yield client
        except KeyboardInterrupt:
            _quiet_dask()  # Ctrl-C: mg says "interrupted"; the cluster's complaints while it shuts down are noise
            raise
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


def group_tasks(tiles: list, task_pairs: int = TARGET_TASK_PAIRS) -> list[list]:
    """Consecutive tiles (plan order) grouped into tasks of about `task_pairs` pairs, at least one tile each."""
    tasks, current, pairs = [], [], 0
    for tile in tiles:
        current.append(tile)
        pairs += tile.n_pairs
        if pairs >= task_pairs:
            tasks.append(current)
            current, pairs = [], 0
    if current:
        tasks.append(current)
    return tasks


def usable_cpus() -> int:
    """The CPUs this process may run on (its affinity mask where the OS has one)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def threads_per_task(workers: dict, cpus: dict) -> dict[str, int]:
    """Numba threads for a task on each worker: the cores of its host shared by all worker threads on that host
    (`workers`: the scheduler's {address: {"host", "nthreads"}}, `cpus`: {address: `usable_cpus()`}), at least 1.
    `local:2` on 2 cores gives 1 per task (2 tasks in flight, 2 threads); one `dask worker --nthreads 1` per 16-core
    host gives 16."""
    per_host: dict[str, int] = {}
    for info in workers.values():
        per_host[info["host"]] = per_host.get(info["host"], 0) + int(info.get("nthreads", 1) or 1)
    return {addr: max(1, int(cpus.get(addr) or 1) // max(1, per_host[info["host"]])) for addr, info in workers.items()}


def task_threads(threads) -> int | None:
    """The numba thread count of a task: an int, None (the worker's own), or this worker's entry of a
    `threads_per_task` map."""
    if not isinstance(threads, dict):
        return threads
    from distributed import get_worker

    try:
        return threads.get(get_worker().address, 1)
    except ValueError:  # not on a worker (called directly)
        return 1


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


def run_tiles(inp, tiles: list, *, caps: dict[str, float], threads: int | None,
              kernel_factory: Callable | None = None, before_tile: Callable | None = None) -> list[dict]:
    """One task: each tile's candidate tables (a list, in the tiles' order).

    This is the function that runs on the workers: the single-process tile code (`distance.block_candidates`) with a
    workspace (buffers and threads), or `kernel_factory(inp).block_candidates(rows, cols, caps)` for another kernel
    (e.g. `functools.partial(mgcore.database.gpu.TorchBlockKernel, device="cuda")`). `before_tile(tile)` is called
    before each tile (instrumentation and fault-injection tests). `inp` is the `distance.KernelInputs` of the whole
    frame axis; `tiles` are `tiling.Tile`s.
    """
    from mgcore.database.distance import Workspace, block_candidates

    with _numba_threads(task_threads(threads)):
        if kernel_factory is None:
            workspace = Workspace(inp.window)  # one set of buffers and threads per task, as in build_from_arrays

            def candidates(r, c):
                return block_candidates(inp, r, c, caps, workspace=workspace)
        else:
            kernel = kernel_factory(inp)

            def candidates(r, c):
                return kernel.block_candidates(r, c, caps)

        out = []
        try:
            for tile in tiles:  # a handful of tiles per task, never a loop over pairs
                if before_tile is not None:
                    before_tile(tile)
                out.append(candidates(tile.rows, tile.cols))
        finally:
            if kernel_factory is None:
                workspace.close()
    return out


def prepare_worker(check: Callable | None = None):
    """Runs on every worker before any data arrives: imports mgcore.database.distance (numba) so that unpickling the
    inputs does not stall the worker's event loop, then runs `check()` (e.g. that the worker can use a GPU) and returns
    its result."""
    import mgcore.database.distance  # noqa: F401

    return None if check is None else check()


def prepare_workers(client, check: Callable | None = None) -> None:
    """`prepare_worker` on every worker; a worker whose check fails fails the build before any work."""
    try:
        client.run(prepare_worker, check)
    except (RuntimeError, ValueError) as exc:  # DeviceUnavailableError is a RuntimeError
        raise SchedulerError(f"a Dask worker cannot run the build: {exc}") from None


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
                                  force=None, torque=None, momentum_pairing: str = "corresponding",
                                  max_memory_bytes: float = 2e9, caps: dict[str, float] | None = None,
                                  progress: Callable[[int, int], None] | None = None, block: int | None = None,
                                  kernel_factory: Callable | None = None, worker_check: Callable | None = None,
                                  retries: int = DEFAULT_RETRIES, task_pairs: int = TARGET_TASK_PAIRS,
                                  threads: int | str | dict | None = "auto", before_tile: Callable | None = None):
    """`distance.build_from_arrays` with the tiles computed on the workers of the dask `client`.

    The tiles come from `tiling.plan_tiles` with the same `max_memory_bytes` and `block`, and their candidates go
    through the same `distance.CandidateAccumulator` in plan order, so every float and every budget cut equals the
    single-process build's. `threads` is the numba thread count each task runs with: "auto" (default,
    `threads_per_task`: a host's cores shared by its worker threads, so `local:N` on N cores runs one thread per task
    instead of N × numba's count), an int, "client" this process's count, None the workers' own; results do not
    depend on it (the row chunks are fixed by the plan).
    `kernel_factory` / `worker_check`: another tile kernel and a per-worker check (see `run_tiles`,
    `prepare_worker`). `retries` is passed to every `client.submit`. `progress(pairs_done, pairs_total)` is called
    as tasks are merged, in order.
    """
    from concurrent.futures import CancelledError

    import numba as nb
    from distributed import as_completed

    from mgcore.database import tiling
    from mgcore.database.distance import (
        DEFAULT_CAPS,
        CandidateAccumulator,
        finish_database,
        is_symmetric,
        prepare_kernel,
    )

    t0 = time.perf_counter()
    caps = {**DEFAULT_CAPS, **(caps or {})}
    workers = client.scheduler_info().get("workers")
    if not workers:
        raise SchedulerError(f"the Dask scheduler at {client.scheduler.address} has no workers")
    prepare_workers(client, worker_check)
    inp = prepare_kernel(positions_m, weights, clip_ranges, window, linear, angular, force=force, torque=torque,
                         pairing=momentum_pairing)
    n = inp.n_frames
    plan = tiling.plan_tiles(n, inp.window, max_memory_bytes, block, symmetric=is_symmetric(inp))
    if threads == "client":
        threads = nb.get_num_threads()
    elif threads == "auto":
        threads = threads_per_task(workers, client.run(usable_cpus))
    acc = CandidateAccumulator.for_plan(inp, caps, plan)
    tasks = group_tasks(list(plan.tiles), task_pairs)
    task_pairs_done = [sum(t.n_pairs for t in task) for task in tasks]
    # A few per-frame arrays, sent once to every worker. hash=False: a fresh key per build, because re-scattering
    # identical inputs under the key a previous build is still releasing races ("lost dependencies").
    shared = [client.scatter(inp, broadcast=True, hash=False)]  # [the inputs' future], re-sent if lost
    # A window of tasks in flight, each submitted with the caps as they stand: results are taken in plan order
    # (the accumulator's cuts depend on it), so the window also bounds what waits on the client.
    window_tasks = max(4, 2 * len(workers))
    running, finished = {}, {}
    pending = as_completed()
    next_submit = next_take = done = 0

    def submit(i):
        fut = client.submit(run_tiles, shared[-1], tasks[i], caps=dict(acc.caps),
                            threads=threads, kernel_factory=kernel_factory, before_tile=before_tile,
                            retries=retries, pure=False)
        running[fut] = (i, len(shared))
        pending.add(fut)

    while next_submit < min(window_tasks, len(tasks)):
        submit(next_submit)
        next_submit += 1
    for fut in pending:
        i, sent = running.pop(fut)
        try:
            finished[i] = _task_result(fut, client)
        except CancelledError:
            # The inputs were lost with the workers that held them (a worker that joined after the scatter holds
            # none): send them once more and resubmit; the other tasks of the lost scatter arrive here in turn.
            fut.release()
            if sent == len(shared):
                if len(shared) > retries:
                    raise SchedulerError("the Dask workers keep losing the build's inputs") from None
                shared.append(client.scatter(inp, broadcast=True, hash=False))
            submit(i)
            continue
        fut.release()
        while next_take in finished:
            for tables in finished.pop(next_take):
                acc.add(tables)  # restricted to the caps as they stand now, exactly as the single process
            done += task_pairs_done[next_take]
            next_take += 1
            if progress is not None:
                progress(plan.covered(done), n * n)
        while next_submit < len(tasks) and len(running) < window_tasks and next_submit - next_take < 2 * window_tasks:
            submit(next_submit)
            next_submit += 1
    return finish_database(inp, acc, t0, positions_m, weights)


def build_database_distributed(group, momentum, *, scheduler: str | None = None, client=None,
                               window: int | None = None, weights: str = "uniform", body=None,
                               max_memory_bytes: float = 2e9, progress: Callable[[int, int], None] | None = None,
                               caps: dict[str, float] | None = None, momentum_pairing: str = "corresponding",
                               timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S, **options):
    """`distance.build_database` on Dask: same arguments and result, plus `scheduler` ("tcp://HOST:PORT" or
    "local:N") or an open `client`. `options` go to `build_from_arrays_distributed` (kernel_factory, worker_check,
    retries, task_pairs, threads, block, before_tile)."""
    from mgcore.database.distance import default_window, point_cloud_weights

    if (scheduler is None) == (client is None):
        raise ValueError("give exactly one of scheduler= or client=")
    k = default_window(group.fps) if window is None else int(window)
    w = point_cloud_weights(group, weights, body)
    positions = group.world_pos_m[:, group.joint_mask]
    args = (positions, w, group.clip_ranges, k, momentum.linear, momentum.angular)
    kwargs = dict(force=getattr(momentum, "grf_n", None), torque=getattr(momentum, "torque_n_m", None),
                  momentum_pairing=momentum_pairing, max_memory_bytes=max_memory_bytes, caps=caps, progress=progress,
                  **options)
    if client is not None:
        db = build_from_arrays_distributed(*args, client=client, **kwargs)
    else:
        with dask_client(scheduler, timeout_s=timeout_s) as own:
            db = build_from_arrays_distributed(*args, client=own, **kwargs)
    db.weights = weights
    db.group_id = int(group.id)
    return db
