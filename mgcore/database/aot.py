"""Numba kernels compiled ahead of time: a fresh install's first build without numba's compile (issue #16).

Numba compiles the streaming candidate pass (`distance._candidate_rows`) in 4–5 s of CPU, almost all of it in its own
front end (type inference and lowering), the first time on every machine. This module turns such a kernel into
machine code once, at `pip install` (`mgcore._install`) or else the first time a process needs it, and saves it; a
later process loads it in milliseconds through llvmlite's MCJIT, with no numba compile and no numba dispatcher.

Same code, same floats. The kernel is wrapped in a C-ABI `numba.cfunc` (each array a typed pointer, all shapes in
one int64 array; `Arg`), and the saved object is numba's own machine code for it: the optimised LLVM module numba
builds, emitted by numba's JIT target machine (this CPU's name and features, numba's optimisation level), which is
what numba's JIT would run. The kernels handed here cannot raise (error_model="numpy", no raise statements, every
buffer passed in, nothing allocated), so the error branch of the cfunc wrapper is dead code; the helpers it names
(numba's and CPython's) are defined in the object as traps, and the object needs nothing but libc/libm symbols, which
`compile_object` checks this process has. ctypes releases the GIL during the call, so the tile pass's worker
threads run the kernel in parallel.

A saved kernel is one file: a JSON line (the fingerprint, the entry symbol, the object's sha256), then the object.
It is loaded only when its fingerprint equals this process's (`fingerprint`: the kernel's source files, numba and
llvmlite versions, target triple, CPU name and features) and the object's sha256 checks out, so an edited source, a
different CPU or numba, or a truncated file is compiled again instead of run. Files are written atomically (temp file
+ rename). Arguments are checked (dtype, ndim, C order) before every call, so no array is misread as raw memory.
"""

from __future__ import annotations

import ctypes
import hashlib
import json
import os
import tempfile
from dataclasses import dataclass

import numpy as np

FORMAT = 1
SUFFIX = ".mgk"
# Names the cfunc wrapper's error branch refers to: dead code here (see the module docstring), defined as traps.
_TRAPPED_PREFIXES = ("numba_", "NRT_", "Py", "_Py")
_CTYPES = {"f8": ctypes.c_double, "f4": ctypes.c_float, "i8": ctypes.c_int64, "?": ctypes.c_bool}


@dataclass(frozen=True)
class Arg:
    """One parameter of a kernel: a scalar (ndim 0) or a C-contiguous array of `dtype` (numpy code f8, f4, i8, ?)."""

    name: str
    dtype: str
    ndim: int = 0


def signature(text: str) -> tuple[Arg, ...]:
    """Parameters from `"a b: f8[2]; k: i8; ..."` (names sharing a type; `[n]` an n-d array), in order."""
    args = []
    for group in text.split(";"):
        names, kind = group.split(":")
        dtype, _, dims = kind.strip().partition("[")
        if dtype not in _CTYPES:
            raise ValueError(f"unknown kernel dtype {dtype!r} in {group!r}")
        ndim = int(dims.rstrip("]")) if dims else 0
        args.extend(Arg(n, dtype, ndim) for n in names.split())
    return tuple(args)


class NativeKernel:
    """A loaded kernel: call it with the kernel's own arguments (numpy arrays and scalars)."""

    def __init__(self, name: str, args: tuple[Arg, ...], engine, address: int):
        self.name = name
        self.args = args
        self._engine = engine  # owns the code's memory: keep it alive as long as the function
        proto = ctypes.CFUNCTYPE(None, *[ctypes.c_void_p if a.ndim else _CTYPES[a.dtype] for a in args],
                                 ctypes.c_void_p)
        self._fn = proto(address)
        self._dtypes = [np.dtype(a.dtype) for a in args]
        self._scalar = [{"f8": float, "f4": float, "i8": int, "?": bool}[a.dtype] for a in args]

    def __call__(self, *values) -> None:
        if len(values) != len(self.args):
            raise TypeError(f"{self.name} takes {len(self.args)} arguments, got {len(values)}")
        cargs, shapes = [], []
        for a, dt, conv, v in zip(self.args, self._dtypes, self._scalar, values):
            if not a.ndim:
                cargs.append(conv(v))
                continue
            if not (isinstance(v, np.ndarray) and v.dtype == dt and v.ndim == a.ndim and v.flags.c_contiguous):
                got = f"{v.ndim}-d {v.dtype}, C order {v.flags.c_contiguous}" if isinstance(v, np.ndarray) else type(v)
                raise TypeError(f"{self.name}: {a.name} must be a C-contiguous {a.ndim}-d {dt} array, got {got}")
            cargs.append(v.ctypes.data)
            shapes.extend(v.shape)
        shape_arr = np.array(shapes, np.int64)
        self._fn(*cargs, shape_arr.ctypes.data)


def fingerprint(sources: tuple[str, ...]) -> dict:
    """What a saved kernel must match to run here: its sources, the compiler's versions, this machine's target."""
    import llvmlite
    import llvmlite.binding as llvm
    import numba
    from numba.core.codegen import get_host_cpu_features

    h = hashlib.sha256()
    for path in sources:
        with open(path, "rb") as f:
            h.update(f.read())
    return {"format": FORMAT, "sources_sha256": h.hexdigest(), "numba": numba.__version__,
            "llvmlite": llvmlite.__version__, "triple": llvm.get_process_triple(),
            "cpu": numba.config.CPU_NAME or llvm.get_host_cpu_name(), "features": get_host_cpu_features()}


def _entry_source(args: tuple[Arg, ...]) -> str:
    """The cfunc's Python source: rebuild each array from its pointer and shape, then call the kernel."""
    calls, d = [], 0
    for a in args:
        if a.ndim:
            shape = ", ".join(f"shapes[{d + i}]" for i in range(a.ndim))
            calls.append(f"carray({a.name}, ({shape},))")
            d += a.ndim
        else:
            calls.append(a.name)
    return f"def entry({', '.join(a.name for a in args)}, shapes):\n    kernel({', '.join(calls)})\n"


def _trap_stubs(module) -> tuple[str, list[str]]:
    """LLVM IR defining every trapped helper `module` declares as a trap, and the other external names it needs."""
    lines, externals = [f'target triple = "{module.triple}"', f'target datalayout = "{module.data_layout}"',
                       "declare void @llvm.trap()"], []
    for fn in module.functions:
        if not fn.is_declaration or fn.name.startswith("llvm."):
            continue
        if not fn.name.startswith(_TRAPPED_PREFIXES):
            externals.append(fn.name)
            continue
        ftype = str(fn.global_value_type)  # e.g. "ptr (ptr, i64)"
        ret, _, params = ftype.partition(" (")
        params = [p.strip() for p in params.rstrip(")").split(",") if p.strip()]
        named = ", ".join(p if p == "..." else f"{p} %a{i}" for i, p in enumerate(params))
        lines.append(f'define {ret} @"{fn.name}"({named}) {{\n  call void @llvm.trap()\n  unreachable\n}}')
    return "\n".join(lines) + "\n", sorted(externals)


def compile_object(kernel, args: tuple[Arg, ...]) -> tuple[bytes, str, list[str]]:
    """Compile `kernel` (an @njit function whose parameters are `args`) to an object file for this machine:
    (object bytes, entry symbol, external names it needs). Takes numba's full compile time (seconds)."""
    import inspect

    import llvmlite.binding as llvm
    import numba
    from numba import types

    params = list(inspect.signature(kernel.py_func).parameters)
    if params != [a.name for a in args]:
        raise ValueError(f"kernel parameters {params} do not match the signature {[a.name for a in args]}")
    scalar = {"f8": types.float64, "f4": types.float32, "i8": types.int64, "?": types.boolean}
    sig = types.void(*[types.CPointer(scalar[a.dtype]) if a.ndim else scalar[a.dtype] for a in args],
                     types.CPointer(types.int64))
    namespace = {"carray": numba.carray, "kernel": kernel}
    exec(_entry_source(args), namespace)  # noqa: S102 (generated from `args` alone)
    cf = numba.cfunc(sig, error_model="numpy")(namespace["entry"])
    library = cf._library
    module = llvm.parse_assembly(str(library._final_module))  # a copy: numba's module stays as it is
    stubs, externals = _trap_stubs(module)
    module.link_in(llvm.parse_assembly(stubs))
    process = ctypes.CDLL(None)
    missing = [name for name in externals if not hasattr(process, name)]
    if missing:
        raise RuntimeError(f"the compiled kernel needs symbols this process lacks: {', '.join(missing)}")
    return library.codegen._tm.emit_object(module), cf.native_name, externals


def kernel_path(folder: str, name: str) -> str:
    """Where kernel `name` is saved in `folder`."""
    return os.path.join(folder, name + SUFFIX)


def compile_kernel(kernel, args: tuple[Arg, ...], fp: dict) -> tuple[dict, bytes]:
    """`compile_object`, with the file header for fingerprint `fp`: (header, object), what `save` writes and `load`
    links."""
    obj, symbol, externals = compile_object(kernel, args)
    head = {**fp, "symbol": symbol, "externals": externals, "object_sha256": hashlib.sha256(obj).hexdigest(),
            "object_bytes": len(obj)}
    return head, obj


def save(path: str, head: dict, obj: bytes) -> None:
    """Write a kernel file atomically (temp file + rename): the JSON header line, then the object."""
    folder = os.path.dirname(path) or "."
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".kernel-", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(json.dumps(head, sort_keys=True).encode() + b"\n")
            f.write(obj)
        os.chmod(tmp, 0o644)  # mkstemp's 0600 would hide an installed kernel from other users
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


def read(path: str, fp: dict) -> tuple[dict, bytes] | None:
    """(header, object) of the kernel file at `path` if it is whole and its fingerprint is `fp`, else None."""
    try:
        with open(path, "rb") as f:
            head = json.loads(f.readline())
            obj = f.read()
    except (OSError, ValueError):
        return None
    if not isinstance(head, dict) or any(head.get(key) != value for key, value in fp.items()):
        return None
    if len(obj) != head.get("object_bytes") or hashlib.sha256(obj).hexdigest() != head.get("object_sha256"):
        return None
    return head, obj


def load(name: str, args: tuple[Arg, ...], head: dict, obj: bytes) -> NativeKernel:
    """Link a kernel object into an MCJIT engine of its own and wrap its entry."""
    import llvmlite.binding as llvm

    llvm.initialize_native_target()
    llvm.initialize_native_asmprinter()
    process = ctypes.CDLL(None)
    for ext in head["externals"]:  # libc/libm, which MCJIT may not find by itself
        if not llvm.address_of_symbol(ext):
            llvm.add_symbol(ext, ctypes.cast(getattr(process, ext), ctypes.c_void_p).value)
    target = llvm.Target.from_triple(head["triple"])
    tm = target.create_target_machine(cpu=head["cpu"], features=head["features"], opt=3)
    engine = llvm.create_mcjit_compiler(llvm.parse_assembly(""), tm)
    engine.add_object_file(llvm.ObjectFileRef.from_data(obj))
    engine.finalize_object()
    address = engine.get_function_address(head["symbol"])
    if not address:
        raise RuntimeError(f"kernel {name}: entry {head['symbol']} not found in its object")
    return NativeKernel(name, args, engine, address)


def native_kernel(name: str, kernel, args: tuple[Arg, ...], sources: tuple[str, ...], installed: str,
                  cache: str) -> NativeKernel:
    """Kernel `name` as machine code: the installed file (folder `installed`) if it fits this process, else the one
    in folder `cache`, else compiled now (numba, seconds) and saved to `cache` for the next process."""
    fp = fingerprint(sources)
    for folder in (installed, cache):
        found = read(kernel_path(folder, name), fp)
        if found is not None:
            return load(name, args, *found)
    head, obj = compile_kernel(kernel, args, fp)
    try:
        save(kernel_path(cache, name), head, obj)
    except OSError:
        pass  # a read-only cache: the kernel still runs, the next process compiles it again
    return load(name, args, head, obj)
