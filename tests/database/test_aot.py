"""mgcore.database.aot: a numba kernel compiled to an object file, saved, loaded through MCJIT and called through ctypes
gives the JIT's results bit for bit; stale, foreign or corrupt kernel files are compiled again, never run; wrong
arguments are refused before the call."""

from __future__ import annotations

import json
import math

import numba as nb
import numpy as np
import pytest

from mgcore.database import aot

ARGS = aot.signature("x y: f8[1]; flags: ?[2]; scale: f8; n: i8; out: f4[2]; hits: i8[1]; on: ?")


@nb.njit(nogil=True, error_model="numpy")
def toy_kernel(x, y, flags, scale, n, out, hits, on):  # pragma: no cover
    """Touches what the streaming kernel does: libm (atan2, sqrt), float32 stores, bool arrays, array swaps."""
    a = out[0]
    b = out[1]
    count = 0
    for i in range(min(n, x.shape[0])):
        r = math.sqrt(x[i] * x[i] + y[i] * y[i]) * scale
        a[i] = np.float32(math.atan2(y[i], x[i]) + r)
        b[i] = np.float32(r / (1.0 + abs(x[i])))
        if flags[0, i] and on:
            count += 1
        a, b = b, a
    hits[0] = count


def toy_inputs(n=37, seed=0):
    rng = np.random.default_rng(seed)
    return (rng.normal(size=n), rng.normal(size=n), rng.random((2, n)) > 0.5, 1.7, n, np.zeros((2, n), np.float32),
            np.zeros(1, np.int64), True)


@pytest.fixture
def source(tmp_path):
    path = tmp_path / "kernel_source.py"
    path.write_text("version 1\n")
    return str(path)


def native(source, folder, installed=None):
    return aot.native_kernel("toy", toy_kernel, ARGS, (source,), str(installed or folder / "none"), str(folder))


def test_signature_reads_groups_in_order():
    assert [(a.name, a.dtype, a.ndim) for a in ARGS] == [
        ("x", "f8", 1), ("y", "f8", 1), ("flags", "?", 2), ("scale", "f8", 0), ("n", "i8", 0), ("out", "f4", 2),
        ("hits", "i8", 1), ("on", "?", 0)]
    with pytest.raises(ValueError, match="unknown kernel dtype"):
        aot.signature("a: f2[1]")


def test_native_kernel_equals_the_jit_bit_for_bit(source, tmp_path):
    kernel = native(source, tmp_path)
    assert isinstance(kernel, aot.NativeKernel)
    for seed in range(3):
        got, want = toy_inputs(seed=seed), toy_inputs(seed=seed)
        kernel(*got)
        toy_kernel(*want)
        assert np.array_equal(got[5], want[5]) and got[6][0] == want[6][0] > 0


def test_object_needs_only_libm_and_traps_numbas_error_helpers():
    obj, symbol, externals = aot.compile_object(toy_kernel, ARGS)
    assert set(externals) <= {"atan2", "sqrt"}
    assert symbol.startswith("cfunc.") and obj[:4] == b"\x7fELF"
    with pytest.raises(ValueError, match="do not match"):
        aot.compile_object(toy_kernel, ARGS[:-1])


def test_saved_kernel_is_loaded_without_compiling(source, tmp_path, monkeypatch):
    native(source, tmp_path)
    (path,) = tmp_path.glob("*" + aot.SUFFIX)
    assert path.stat().st_mode & 0o044 == 0o044  # readable by others: an installed kernel serves every user
    monkeypatch.setattr(aot, "compile_object", lambda *a: pytest.fail("compiled although a current kernel exists"))
    got, want = toy_inputs(), toy_inputs()
    native(source, tmp_path)(*got)
    toy_kernel(*want)
    assert np.array_equal(got[5], want[5])
    # An installed kernel comes first; the cache folder is then not even needed.
    installed = tmp_path / "installed"
    installed.mkdir()
    path.rename(installed / path.name)
    native(source, tmp_path / "empty", installed=installed)(*toy_inputs())


@pytest.mark.parametrize("damage", ["source edited", "other cpu", "other numba", "truncated", "flipped byte",
                                    "no header"])
def test_stale_or_corrupt_kernel_files_are_compiled_again(damage, source, tmp_path, monkeypatch):
    native(source, tmp_path)
    (path,) = tmp_path.glob("*" + aot.SUFFIX)
    head_line, obj = path.read_bytes().split(b"\n", 1)
    head = json.loads(head_line)
    if damage == "source edited":
        with open(source, "a") as f:
            f.write("version 2\n")
    elif damage in ("other cpu", "other numba"):
        head["cpu" if damage == "other cpu" else "numba"] = "something-else"
        path.write_bytes(json.dumps(head).encode() + b"\n" + obj)
    elif damage == "truncated":
        path.write_bytes(head_line + b"\n" + obj[: len(obj) // 2])
    elif damage == "flipped byte":
        path.write_bytes(head_line + b"\n" + obj[:100] + bytes([obj[100] ^ 1]) + obj[101:])
    else:
        path.write_bytes(obj)
    fp = aot.fingerprint((source,))
    assert aot.read(str(path), fp) is None
    compiled = []
    real = aot.compile_object
    monkeypatch.setattr(aot, "compile_object", lambda *a: compiled.append(1) or real(*a))
    got, want = toy_inputs(), toy_inputs()
    native(source, tmp_path)(*got)
    toy_kernel(*want)
    assert compiled == [1] and np.array_equal(got[5], want[5])
    assert aot.read(str(path), fp) is not None  # rewritten whole
    assert [p.name for p in tmp_path.iterdir() if p.name.endswith(".tmp")] == []


def test_unwritable_cache_still_runs_the_kernel(source, tmp_path, monkeypatch):
    def refuse(*a):
        raise PermissionError("read-only")

    monkeypatch.setattr(aot, "save", refuse)
    got, want = toy_inputs(), toy_inputs()
    native(source, tmp_path)(*got)
    toy_kernel(*want)
    assert np.array_equal(got[5], want[5]) and list(tmp_path.glob("*" + aot.SUFFIX)) == []


@pytest.mark.parametrize("bad", ["dtype", "ndim", "order", "not an array", "count"])
def test_wrong_arguments_are_refused_before_the_call(bad, source, tmp_path):
    kernel = native(source, tmp_path)
    args = list(toy_inputs())
    if bad == "dtype":
        args[0] = args[0].astype(np.float32)
    elif bad == "ndim":
        args[0] = args[0][None]
    elif bad == "order":
        args[5] = np.zeros((args[5].shape[1], 2), np.float32).T
    elif bad == "not an array":
        args[1] = list(args[1])
    else:
        args = args[:-1]
    with pytest.raises(TypeError, match="takes 8 arguments" if bad == "count" else "must be a C-contiguous"):
        kernel(*args)
