"""mgcore.database.gpu: the torch tile kernel equals the numba CPU kernel within 1e-5 relative, for both momentum
pairings and with force and torque (on the CPU through device "torch-cpu" when torch is installed, on CUDA when a GPU is
present), gives the same candidates over the same `mgcore.database.tiling` plan, and devices fail with clear errors."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mgcore.database import distance, gpu
from mgcore.database.gpu import DeviceUnavailableError, normalize_device, resolve_device

# Per-field absolute floor of the comparison: float64 cancellation noise near zero (D is a difference of sums of
# squares ~1 m²; θ, x0, z0 come from atan2 and ratios of such sums), far below any threshold mg uses.
# The vector distances with corresponding pairing are square roots of such cancellations near 0 (~1e-6 of |v|).
ATOL = {"D": 1e-10, "theta": 1e-7, "x0": 1e-7, "z0": 1e-7, "lin": 1e-4, "ang": 1e-5, "force": 1e-3, "torque": 1e-4}
RTOL = 1e-5


def _torch():
    return pytest.importorskip("torch", reason="PyTorch is optional (the gpu extra); its kernel tests need it")


def _devices():
    """torch-cpu always (when torch is there); cuda when a CUDA GPU is present."""
    out = [pytest.param("torch-cpu", id="torch-cpu")]
    try:
        import torch

        has_cuda = torch.cuda.is_available()
    except ImportError:
        has_cuda = False
    out.append(pytest.param("cuda", id="cuda", marks=pytest.mark.skipif(not has_cuda, reason="no CUDA GPU")))
    return out


@pytest.fixture(scope="module")
def arrays(games105_30fps):
    from mgcore.physics.body import build_body, compute_momentum

    group = games105_30fps
    momentum = compute_momentum(group, build_body(group.skeleton))
    positions = group.world_pos_m[:, group.joint_mask]
    return (positions, np.ones(positions.shape[1]), group.clip_ranges, distance.default_window(group.fps),
            momentum.linear, momentum.angular)


@pytest.fixture(scope="module")
def forces(games105_30fps):
    from mgcore.physics.body import build_body, compute_momentum

    momentum = compute_momentum(games105_30fps, build_body(games105_30fps.skeleton))
    return {"force": momentum.grf_n, "torque": momentum.torque_n_m}


def assert_fields_close(ref: dict, got: dict):
    for name in distance.FIELDS:
        a, b = np.asarray(ref[name], np.float64), np.asarray(got[name], np.float64)
        assert np.array_equal(np.isnan(a), np.isnan(b)), f"{name}: validity differs"
        ok = ~np.isnan(a)
        err = np.abs(a[ok] - b[ok])
        bound = RTOL * np.abs(a[ok]) + ATOL[name]
        assert np.all(err <= bound), f"{name}: worst excess {np.max(err - bound):.3g}"


@pytest.mark.parametrize("device", _devices())
@pytest.mark.parametrize("pairing", ["corresponding", "endpoints"])
@pytest.mark.parametrize("rows,cols", [((0, 469), (0, 469)), ((90, 230), (300, 469)), ((5, 6), (0, 40))])
def test_block_fields_match_cpu_kernel(arrays, forces, device, pairing, rows, cols):
    _torch()
    inp = distance.prepare_kernel(*arrays, pairing=pairing, **forces)
    ref = distance.compute_block(inp, rows, cols)
    got = gpu.TorchBlockKernel(inp, device).compute_block(rows, cols)
    assert_fields_close(ref, got)


@pytest.mark.parametrize("device", _devices())
@pytest.mark.parametrize("pairing", ["corresponding", "endpoints"])
def test_build_matches_cpu_build(arrays, forces, device, pairing):
    _torch()
    ref = distance.build_from_arrays(*arrays, block=128, momentum_pairing=pairing, **forces)
    got = gpu.build_from_arrays_torch(*arrays, device=device, block=100, momentum_pairing=pairing, **forces)
    assert got.mode == "candidates" and got.momentum_pairing == pairing
    for kind in distance.CANDIDATE_KINDS:
        a, b = ref.candidates[kind], got.candidates[kind]
        assert len(a) > 0
        # The float32 fields agree to the last bit almost everywhere, so the minima are the same pairs.
        assert np.array_equal(a.a, b.a) and np.array_equal(a.b, b.b), kind
        assert_fields_close({f: getattr(a, f) for f in distance.FIELDS}, {f: getattr(b, f) for f in distance.FIELDS})


@pytest.mark.parametrize("device", _devices())
def test_candidate_budget_cuts_like_cpu(arrays, device):
    _torch()
    # A tiny budget: ~1,000 candidates per kind, fewer than the endpoint pairing's momentum minima: a cut.
    ref = distance.build_from_arrays(*arrays, max_memory_bytes=1e6, momentum_pairing="endpoints")
    got = gpu.build_from_arrays_torch(*arrays, device=device, max_memory_bytes=1e6, momentum_pairing="endpoints")
    assert "m" in ref.caps and got.caps == ref.caps
    for kind in distance.CANDIDATE_KINDS:
        assert np.array_equal(ref.candidates[kind].a, got.candidates[kind].a)
        assert np.array_equal(ref.candidates[kind].b, got.candidates[kind].b)


def test_build_database_gpu_on_torch_cpu(games105_30fps):
    _torch()
    from mgcore.physics.body import build_body, compute_momentum

    group = games105_30fps
    momentum = compute_momentum(group, build_body(group.skeleton))
    ref = distance.build_database(group, momentum)
    got = gpu.build_database_gpu(group, momentum, device="torch-cpu")
    assert got.mode == ref.mode and got.group_id == group.id and got.window == ref.window
    assert np.array_equal(ref.candidates["pointcloud"].a, got.candidates["pointcloud"].a)


def test_device_names():
    assert normalize_device("CPU") == "cpu"
    assert normalize_device("cuda") == "cuda:0"
    assert normalize_device("cuda:1") == "cuda:1"
    for bad in ("gpu", "cuda:", "cuda:x", "tpu"):
        with pytest.raises(ValueError, match="unknown device"):
            normalize_device(bad)
    assert resolve_device("cpu") == "cpu"


def test_cuda_without_gpu_is_a_clear_error():
    try:
        import torch

        if torch.cuda.is_available():
            pytest.skip("a CUDA GPU is present")
        match = "no CUDA GPU is available"
    except ImportError:
        match = "needs PyTorch with CUDA, which is not installed"
    with pytest.raises(DeviceUnavailableError, match=match):
        resolve_device("cuda")


def test_missing_torch_is_a_clear_error(monkeypatch):
    monkeypatch.setattr(gpu, "_import_torch", lambda: None)
    with pytest.raises(DeviceUnavailableError, match=r"pip install 'mg\[gpu\]'"):
        resolve_device("cuda:0")
    with pytest.raises(DeviceUnavailableError, match="needs PyTorch"):
        resolve_device("torch-cpu")


def test_cli_device_cuda_without_gpu(games105_30fps):
    import argparse

    from mgcore.cli.build import build_with_args
    from mgcore.cli.common import CLIError
    from mgcore.cli.options import add_scale_args

    try:
        import torch

        if torch.cuda.is_available():
            pytest.skip("a CUDA GPU is present")
    except ImportError:
        pass
    parser = argparse.ArgumentParser()
    add_scale_args(parser)
    with pytest.raises(CLIError, match="cuda"):
        build_with_args(parser.parse_args(["--device", "cuda"]), games105_30fps, None)


def test_importing_mgcore_never_imports_torch():
    code = ("import sys, mgcore.database.gpu, mgcore.database.distributed; "
            "assert 'torch' not in sys.modules, 'torch imported'")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=Path(__file__).resolve().parents[2])
