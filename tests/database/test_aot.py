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
    obj, symbol, runtime, externals = aot.compile_object(toy_kernel, ARGS)
    assert set(externals) <= {"atan2", "sqrt"} and set(runtime) <= {"NRT_MemInfo_call_dtor"}  # no allocator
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


@nb.njit(error_model="numpy")
def allocating_kernel(x, k, out):  # pragma: no cover
    """Allocates (np.empty, argsort) and returns two values, as the planner's and the sweep's kernels do."""
    t = np.empty(x.shape[0])
    for i in range(x.shape[0]):
        t[i] = math.sin(x[i]) * k
    order = np.argsort(t)
    for i in range(out.shape[0]):
        out[i] = t[order[i]]
    return order[0], order.shape[0]


ALLOC_SIGNATURE = "x: f8[1]; k: f8; out: f8[1] -> i8 i8"


def test_registered_kernel_allocates_returns_and_equals_the_jit(source, tmp_path):
    kernel = aot.Kernel("alloc", allocating_kernel, ALLOC_SIGNATURE, sources=(source,))
    native = kernel.native(installed=str(tmp_path / "none"), cache=str(tmp_path))
    head = json.loads((tmp_path / ("alloc" + aot.SUFFIX)).read_bytes().split(b"\n", 1)[0])
    assert "NRT_MemInfo_alloc_aligned" in head["runtime"] and head["returns"] == ["i8", "i8"]
    for seed in range(3):
        x = np.random.default_rng(seed).normal(size=200)
        got, want = np.zeros(50), np.zeros(50)
        assert native(x, 1.5, got) == allocating_kernel(x, 1.5, want)
        assert got.tobytes() == want.tobytes()
    assert kernel(x, 1.5, got) == allocating_kernel(x, 1.5, want)  # a call resolves it once


def test_registered_kernel_installed_file_stale_file_and_changed_signature(source, tmp_path, monkeypatch):
    installed = tmp_path / "installed"
    kernel = aot.Kernel("alloc", allocating_kernel, ALLOC_SIGNATURE, sources=(source,))
    path = kernel.compile_to(str(installed))
    assert kernel.installed_path(str(installed)) == path
    monkeypatch.setattr(aot, "compile_object", lambda *a: pytest.fail("compiled although the installed file fits"))
    kernel.native(installed=str(installed), cache=str(tmp_path / "cache"))
    monkeypatch.undo()
    with open(source, "a") as f:  # an edit to the kernel's source: the installed file no longer fits
        f.write("version 2\n")
    assert kernel.installed_path(str(installed)) is None
    compiled = []
    real = aot.compile_object
    monkeypatch.setattr(aot, "compile_object", lambda *a: compiled.append(1) or real(*a))
    kernel.native(installed=str(installed), cache=str(tmp_path / "cache"))
    assert compiled == [1] and list((tmp_path / "cache").glob("alloc" + aot.SUFFIX))
    # A signature that no longer fits the function (its parameters changed): numba's JIT, with a warning.
    changed = aot.Kernel("alloc2", allocating_kernel, "x: f8[1]; out: f8[1] -> i8 i8", sources=(source,))
    with pytest.warns(RuntimeWarning, match="do not match"):
        assert changed.resolve() is allocating_kernel
    x, got, want = np.arange(5.0), np.zeros(5), np.zeros(5)
    assert changed(x, 2.0, got) == allocating_kernel(x, 2.0, want)


def test_signature_returns_must_be_known_and_alike():
    assert aot.returns_of(" i8 i8 ") == ("i8", "i8") and aot.returns_of("") == ()
    for bad in ("i8 f8", "f2"):
        with pytest.raises(ValueError, match="return types"):
            aot.returns_of(bad)


def test_install_backend_compiles_every_registered_kernel(tmp_path, monkeypatch):
    """mgcore._install finds the `Kernel`s of aot.KERNEL_MODULES (the distance, planner, walk and skate kernels)."""
    from mgcore import _install

    names = []
    monkeypatch.setattr(aot.Kernel, "compile_to", lambda self, folder: names.append(self.name) or folder)
    assert _install.compile_kernels(str(tmp_path)) == [str(tmp_path)] * 4
    assert sorted(names) == ["beam_search", "candidate_rows", "walk_kernel", "walk_skate"]
