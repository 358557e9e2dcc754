"""Checks shared by the tests of mg's ahead-of-time kernels (mgcore.database.aot.Kernel): record the calls a real run
makes, replay them on the machine code and on numba's JIT, and compare every output bit for bit."""

from __future__ import annotations

import copy

import numpy as np

from mgcore.database import aot


def record_calls(monkeypatch, kernel: aot.Kernel) -> list[tuple]:
    """Calls of `kernel` from now on are run as usual and their arguments (copied before the call) recorded."""
    calls: list[tuple] = []
    real = kernel.resolve()

    def recording(*values):
        calls.append(copy.deepcopy(values))
        return real(*values)

    monkeypatch.setattr(kernel, "resolve", lambda *a: recording)
    return calls


def assert_native_equals_jit(kernel: aot.Kernel, calls: list[tuple]) -> None:
    """The loaded machine code (installed, saved or compiled now) and numba's JIT dispatcher give the same returned
    values and leave every array argument with the same bytes, on each recorded call."""
    native = kernel.native()
    assert isinstance(native, aot.NativeKernel)
    assert calls, "the run made no call to compare"
    for values in calls:
        a, b = copy.deepcopy(values), copy.deepcopy(values)
        assert native(*a) == kernel.function(*b)
        for x, y in zip(a, b, strict=True):
            if isinstance(x, np.ndarray):
                assert x.tobytes() == y.tobytes()
