"""mgcore.database.distributed: the database built on a dask LocalCluster of 2 worker processes equals the
single-process build bit for bit (the same `mgcore.database.tiling` plan), survives a failing task and a dying worker,
and reports bad schedulers clearly; mgcore.database.distributed and mgcore.database.gpu do not import each other."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mgcore.cli.build import build_with_args, wants_scale
from mgcore.cli.options import add_scale_args
from mgcore.database import distance, tiling
from mgcore.database.distributed import (
    SchedulerError,
    build_database_distributed,
    build_from_arrays_distributed,
    dask_client,
    group_tasks,
    parse_scheduler,
    task_threads,
    threads_per_task,
    usable_cpus,
)

distributed = pytest.importorskip("distributed")
cloudpickle = pytest.importorskip("cloudpickle")
# The fault-injection hooks below are defined here; workers cannot import this test module, so ship it by value.
cloudpickle.register_pickle_by_value(sys.modules[__name__])

BLOCK = 128  # small tiles: 4 × 4 of them on games105's 469 frames, with edges inside and across clips


@pytest.fixture(scope="module")
def client():
    with dask_client("local:2") as c:
        yield c


@pytest.fixture(scope="module")
def inputs(games105_30fps):
    from mgcore.physics.body import build_body, compute_momentum

    group = games105_30fps
    momentum = compute_momentum(group, build_body(group.skeleton))
    positions = group.world_pos_m[:, group.joint_mask]
    arrays = (positions, np.ones(positions.shape[1]), group.clip_ranges, distance.default_window(group.fps),
              momentum.linear, momentum.angular)
    return group, momentum, arrays


@pytest.fixture(scope="module")
def forces(inputs):
    _, momentum, _ = inputs
    return {"force": momentum.grf_n, "torque": momentum.torque_n_m}


@pytest.fixture(scope="module")
def reference(inputs, forces):
    """The single-process candidate build with the same tiles."""
    return distance.build_from_arrays(*inputs[2], block=BLOCK, **forces)


def assert_same_candidates(ref, got):
    for kind in distance.CANDIDATE_KINDS:
        a, b = ref.candidates[kind].arrays(), got.candidates[kind].arrays()
        assert len(a["a"]) > 0
        for name in a:
            assert np.array_equal(a[name], b[name], equal_nan=True), f"{kind}.{name} differs"


class FailOnce:
    """Raises on the first tile of the first attempt; a flag file remembers it across tasks and processes."""

    def __init__(self, flag: Path, kill: bool = False):
        self.flag = str(flag)
        self.kill = kill

    def __call__(self, tile):
        try:
            fd = os.open(self.flag, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            return
        os.close(fd)
        if self.kill:
            os._exit(1)  # the worker process dies mid-task, as a crashed or pre-empted node would
        raise RuntimeError(f"injected failure in tile {tile}")


def test_candidates_bit_identical_to_single_process(client, inputs, forces, reference):
    progress = []
    got = build_from_arrays_distributed(*inputs[2], client=client, block=BLOCK, task_pairs=2 * BLOCK * BLOCK,
                                        progress=lambda d, t: progress.append((d, t)), threads=1, **forces)
    assert_same_candidates(reference, got)  # with 1 numba thread per task: the plan, not threads, fixes the floats
    assert got.dense is None and got.window == reference.window and got.n_frames == reference.n_frames
    n = reference.n_frames
    tasks = group_tasks(list(tiling.plan_tiles(n, reference.window, 2e9, BLOCK, symmetric=True).tiles),
                        2 * BLOCK * BLOCK)
    assert len(tasks) > 3 and len(progress) == len(tasks) and progress[-1] == (n * n, n * n)
    assert [d for d, _ in progress] == sorted(d for d, _ in progress)


@pytest.mark.parametrize("pairing", ["corresponding", "endpoints"])
def test_build_database_through_scheduler_address_identical(client, inputs, pairing):
    group, momentum, _ = inputs
    ref = distance.build_database(group, momentum, momentum_pairing=pairing)
    # A second client connecting to the running cluster's address: the `--scheduler tcp://HOST:PORT` path.
    got = build_database_distributed(group, momentum, scheduler=client.scheduler.address, momentum_pairing=pairing)
    assert ref.mode == got.mode == "candidates" and got.momentum_pairing == pairing
    assert_same_candidates(ref, got)
    assert got.group_id == group.id and got.weights == "uniform"


def test_failed_task_is_retried_and_result_identical(client, inputs, forces, reference, tmp_path):
    hook = FailOnce(tmp_path / "failed")
    got = build_from_arrays_distributed(*inputs[2], client=client, block=BLOCK, task_pairs=4 * BLOCK * BLOCK,
                                        before_tile=hook, **forces)
    assert (tmp_path / "failed").exists()  # it really failed once
    assert_same_candidates(reference, got)


def test_without_retries_the_failure_surfaces(client, inputs, tmp_path):
    with pytest.raises(RuntimeError, match="injected failure"):
        build_from_arrays_distributed(*inputs[2], client=client, block=BLOCK, retries=0,
                                      before_tile=FailOnce(tmp_path / "failed"))


def test_worker_dying_mid_task_loses_nothing(client, inputs, forces, reference, tmp_path):
    hook = FailOnce(tmp_path / "killed", kill=True)
    got = build_from_arrays_distributed(*inputs[2], client=client, block=BLOCK, task_pairs=4 * BLOCK * BLOCK,
                                        before_tile=hook, **forces)
    assert (tmp_path / "killed").exists()
    assert_same_candidates(reference, got)


@settings(max_examples=40, deadline=None)
@given(n=st.integers(1, 300), block=st.integers(1, 400), per_task=st.integers(1, 50_000),
       budget=st.sampled_from([1e5, 1e6, 2e9]))
def test_plan_covers_every_pair_once(n, block, per_task, budget):
    plan = tiling.plan_tiles(n, 10, budget, block)
    tiles = list(plan.tiles)
    tasks = group_tasks(tiles, per_task)
    assert [t for task in tasks for t in task] == tiles and all(tasks)
    cover = np.zeros((n, n), np.int64)
    ws = plan.workspace_shape
    for t in tiles:
        (i0, i1), (j0, j1) = t.rows, t.cols
        (h0, h1), (g0, g1) = t.computed_rows, t.computed_cols
        assert h1 - h0 <= ws[0] and g1 - g0 <= ws[1]
        assert h0 == max(i0 - 1, 0) and h1 == min(i1 + 1, n) and g0 == max(j0 - 1, 0) and g1 == min(j1 + 1, n)
        cover[i0:i1, j0:j1] += 1
    assert np.all(cover == 1)
    chunks = tiling.row_chunks(ws[0], 10)
    assert chunks[0][0] == 0 and chunks[-1][1] == ws[0]
    assert all(a[1] == b[0] for a, b in zip(chunks, chunks[1:]))


def test_distributed_and_gpu_do_not_import_each_other():
    import ast

    root = Path(__file__).resolve().parents[2] / "mgcore" / "database"
    for name, other in (("distributed.py", "mgcore.database.gpu"), ("gpu.py", "mgcore.database.distributed")):
        tree = ast.parse((root / name).read_text())
        imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
        imported |= {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
        assert other not in imported, (name, other)
        private = [a.name for n in ast.walk(tree)
                   if isinstance(n, ast.ImportFrom) and n.module == "mgcore.database.distance"
                   for a in n.names if a.name.startswith("_")]
        assert not private, (name, private)


def test_threads_per_task_share_a_hosts_cores(client):
    workers = {"a": {"host": "h1", "nthreads": 1}, "b": {"host": "h1", "nthreads": 1},
               "c": {"host": "h2", "nthreads": 2}, "d": {"host": "h3", "nthreads": 4}}
    assert threads_per_task(workers, {"a": 2, "b": 2, "c": 16, "d": 2}) == {"a": 1, "b": 1, "c": 8, "d": 1}
    live = client.scheduler_info()["workers"]
    got = threads_per_task(live, client.run(usable_cpus))
    assert set(got) == set(live) and all(v >= 1 for v in got.values())
    addr = next(iter(live))  # a task finds its own worker's entry
    assert client.submit(task_threads, {addr: 7}, workers=[addr], pure=False).result() == 7
    assert task_threads({addr: 7}) == 1 and task_threads(3) == 3  # off a worker / a plain count


def test_parse_scheduler():
    import os

    cores = os.cpu_count() or 1
    assert parse_scheduler(f"local:{cores}") == ("local", cores)
    assert parse_scheduler("tcp://10.0.0.5:8786") == ("address", "tcp://10.0.0.5:8786")
    with pytest.raises(SchedulerError, match=rf"1 <= N <= {cores} .*this machine has {cores} cores"):
        parse_scheduler("local:1000")  # issue 24: bounded by the cores, not 1000 processes
    for bad in ("local", "local:0", "local:x", "10.0.0.5:8786"):
        with pytest.raises(SchedulerError, match="--scheduler"):
            parse_scheduler(bad)


def test_unreachable_scheduler_names_the_address():
    with pytest.raises(SchedulerError, match=r"tcp://127\.0\.0\.1:9 within 1 s"):
        with dask_client("tcp://127.0.0.1:9", timeout_s=1):
            pass


def test_cli_build_with_scheduler(client, inputs):
    group, momentum, _ = inputs
    parser = argparse.ArgumentParser()
    add_scale_args(parser)
    # A tiny budget: small tiles, and (with the endpoint pairing's 2.5k momentum minima) a candidate cut.
    got = build_with_args(parser.parse_args(["--scheduler", client.scheduler.address]), group, momentum,
                          max_memory_bytes=1e6, momentum_pairing="endpoints")
    ref = distance.build_database(group, momentum, max_memory_bytes=1e6, momentum_pairing="endpoints")
    assert got.mode == ref.mode == "candidates"
    # The budget also caps the candidates (1,000 per kind here): the momentum cut must fall where it falls in the
    # single-process build, which depends on taking the tiles in the same order.
    assert "m" in ref.caps and got.caps == ref.caps
    assert_same_candidates(ref, got)


def test_cli_args_and_errors(inputs):
    from mgcore.cli.common import CLIError

    parser = argparse.ArgumentParser()
    add_scale_args(parser)
    args = parser.parse_args([])
    assert args.scheduler is None and args.device == "cpu" and not wants_scale(args)
    assert wants_scale(parser.parse_args(["--scheduler", "local:2"]))
    assert wants_scale(parser.parse_args(["--device", "cuda"]))
    group, momentum, _ = inputs
    with pytest.raises(CLIError, match="local:N"):
        build_with_args(parser.parse_args(["--scheduler", "local:zero"]), group, momentum)
    with pytest.raises(CLIError, match="unknown device"):
        build_with_args(parser.parse_args(["--device", "tpu"]), group, momentum)
    with pytest.raises(CLIError, match="127.0.0.1:9"):
        build_with_args(parser.parse_args(["--scheduler", "tcp://127.0.0.1:9", "--scheduler-timeout", "1"]),
                        group, momentum)


def test_workers_without_the_device_fail_before_any_work(client, inputs):
    from mgcore.database.gpu import DeviceUnavailableError

    try:
        import torch

        if torch.cuda.is_available():
            pytest.skip("a CUDA GPU is present")
    except ImportError:
        pass
    import functools

    from mgcore.database.gpu import TorchBlockKernel, resolve_device

    with pytest.raises(SchedulerError, match="a Dask worker cannot run the build: device 'cuda:0'"):
        build_from_arrays_distributed(*inputs[2], client=client,
                                      kernel_factory=functools.partial(TorchBlockKernel, device="cuda:0"),
                                      worker_check=functools.partial(resolve_device, "cuda:0"))
    assert issubclass(DeviceUnavailableError, RuntimeError)


def test_torch_kernel_on_workers_gives_the_same_candidates(client, inputs):
    pytest.importorskip("torch", reason="PyTorch is optional (the gpu extra)")
    import functools

    from mgcore.database.gpu import TorchBlockKernel

    ref = distance.build_from_arrays(*inputs[2], max_memory_bytes=1e6)  # with a budget cut
    got = build_from_arrays_distributed(*inputs[2], client=client, max_memory_bytes=1e6,
                                        kernel_factory=functools.partial(TorchBlockKernel, device="torch-cpu"))
    assert got.caps == ref.caps
    for kind in distance.CANDIDATE_KINDS:
        assert np.array_equal(ref.candidates[kind].a, got.candidates[kind].a)
        assert np.array_equal(ref.candidates[kind].b, got.candidates[kind].b)


def test_mg_build_scheduler_writes_the_same_cache_entry(shared_bvh, tmp_path, capsys):
    """`mg build --scheduler local:2` end to end: the cache entry it writes equals the single-process one."""
    import json

    from mgcore.cli import main
    from mgcore.database.cache import load_database

    entries = {}
    for name, extra in (("single", []), ("dask", ["--scheduler", "local:2"])):
        cache = tmp_path / name
        assert main(["build", str(shared_bvh / "games105"), "--cache", str(cache), "--json", *extra]) == 0
        info = json.loads(capsys.readouterr().out)
        assert info["cached"] is False
        (manifest,) = cache.glob("db-*.json")
        entries[name] = load_database(cache, manifest.stem[3:])
    assert_same_candidates(entries["single"], entries["dask"])


def test_lost_inputs_are_sent_again(client, inputs, forces, reference, monkeypatch):
    """When the scattered inputs are lost (their workers died; here: cancelled), the tasks that needed them are
    resubmitted with a fresh scatter, and the result is unchanged."""
    scatter = client.scatter
    calls = []

    def losing_scatter(*args, **kwargs):
        fut = scatter(*args, **kwargs)
        calls.append(fut)
        if len(calls) == 1:
            client.cancel(fut)
        return fut

    monkeypatch.setattr(client, "scatter", losing_scatter)
    got = build_from_arrays_distributed(*inputs[2], client=client, block=BLOCK, task_pairs=4 * BLOCK * BLOCK,
                                        **forces)
    assert len(calls) == 2
    assert_same_candidates(reference, got)


def test_ctrl_c_stops_a_local_cluster_build_promptly_with_its_workers(shared_bvh, tmp_path):
    """Issue 24: Ctrl-C (SIGINT to the terminal's process group) during `mg build --scheduler local:2` ends it and
    its worker processes within seconds, leaving no half-written cache entry."""
    import signal
    import subprocess
    import sys
    import time

    cmd = [sys.executable, "-m", "mgcore.cli", "build", str(shared_bvh / "cmu131"), "--fps", "0", "--window", "10",
           "--scheduler", "local:2", "--cache", str(tmp_path / "cache")]
    proc = subprocess.Popen(cmd, start_new_session=True, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    time.sleep(10.0)  # the cluster is up and the tiles are running (the whole build takes ~25 s on 2 cores)
    os.killpg(proc.pid, signal.SIGINT)
    t0 = time.perf_counter()
    try:
        proc.wait(timeout=20)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        pytest.fail("mg build was still running 20 s after Ctrl-C")
    stopped_s = time.perf_counter() - t0
    err = proc.stderr.read()
    if proc.returncode == 0:
        pytest.skip("the build finished before the interrupt (a fast machine)")
    # The client says one line; a worker process caught by the terminal's Ctrl-C while it imports may print
    # Python's own KeyboardInterrupt traceback beside it (its stderr is its own)
    assert proc.returncode == 130 and "mg build: interrupted" in err.splitlines(), err
    assert stopped_s < 10.0
    import shutil

    if shutil.which("pgrep"):  # the workers notice their client is gone and exit; within seconds, never lingering
        for _ in range(40):
            left = subprocess.run(["pgrep", "-g", str(proc.pid)], capture_output=True, text=True).stdout.split()
            if not left:
                break
            time.sleep(0.25)
        assert left == [], f"worker processes still running 10 s after the client stopped: {left}"
    assert not list((tmp_path / "cache").glob("db-*.json"))
