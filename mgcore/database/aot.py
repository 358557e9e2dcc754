"""Numba kernels compiled ahead of time: a fresh install's first run without numba's compile (issues #16, #25).

Numba compiles a kernel the first time a machine runs it, in seconds of CPU, almost all of it in its own front end
(type inference and lowering): the streaming candidate pass (`distance._candidate_rows`, 4–5 s), the planner's beam
search (`control._beam_search`, ~3.7 s), the sweep's walk and foot skate (`sweep._walk_kernel`,
`replay_quality._walk_skate`, ~3.4 s). This module turns such a kernel into machine code once, at `pip install`
(`mgcore._install`) or else the first time a process needs it, and saves it; a later process loads it in
milliseconds through llvmlite's MCJIT, with no numba compile and no numba dispatcher.

One mechanism for every kernel: a module registers its kernel as a `Kernel` (a name, the @njit function and its
argument signature, `"ptr order: i8[1]; n: i8; scale: f8 -> i8 i8"`: arrays with their dtype and ndim, scalars,
and the dtype of each value it returns) and calls the `Kernel` instead of the function. `mgcore._install` finds
every `Kernel` of the modules in `KERNEL_MODULES` and compiles it into `INSTALLED`. A changed kernel needs only its
signature updated; one whose signature no longer fits runs under numba's JIT, with a warning.

Same code, same floats. The kernel is wrapped in a C-ABI `numba.cfunc` (each array a typed pointer, all shapes in
one int64 array, the returned values written to one more array; `Arg`), and the saved object is numba's own machine
code for it: the optimised LLVM module numba builds, emitted by numba's JIT target machine (this CPU's name and
features, numba's optimisation level), which is what numba's JIT would run. The kernels handed here must not raise
(error_model="numpy", no raise statements): the error branch of the cfunc wrapper is dead code, and the helpers it
names (numba's and CPython's) are defined in the object as traps. A kernel may allocate (np.empty, argsort): numba's
runtime allocator (NRT_MemInfo_alloc_aligned, ...) is resolved at load from numba's own runtime library
(`numba.core.runtime._nrt_python.c_helpers`, the functions numba's JIT links), and libc/libm symbols from this
process (`compile_object` checks it has them). ctypes releases the GIL during the call, so the tile pass's worker
threads run the distance kernel in parallel.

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

FORMAT = 2  # 2: returned values, numba's runtime allocator
SUFFIX = ".mgk"
INSTALLED = os.path.join(os.path.dirname(os.path.abspath(__file__)), "_aot")  # written by `pip install`
# The modules whose `Kernel`s `pip install` compiles (mgcore._install); the lowest layer cannot import them.
KERNEL_MODULES = ("mgcore.database.distance", "mgcore.synthesis.control", "mgcore.study.sweep",
                  "mgcore.study.replay_quality")
# Names the cfunc wrapper's error branch refers to: dead code here (see the module docstring), defined as traps.
_TRAPPED_PREFIXES = ("numba_", "NRT_", "Py", "_Py")
_CTYPES = {"f8": ctypes.c_double, "f4": ctypes.c_float, "i8": ctypes.c_int64, "u8": ctypes.c_uint64,
           "i4": ctypes.c_int32, "i1": ctypes.c_int8, "?": ctypes.c_bool}
_PYTHON = {"f8": float, "f4": float, "i8": int, "u8": int, "i4": int, "i1": int, "?": bool}


@dataclass(frozen=True)
class Arg:
    """One parameter of a kernel: a scalar (ndim 0) or a C-contiguous array of `dtype` (a numpy code of `_CTYPES`)."""

    name: str
    dtype: str
    ndim: int = 0


def signature(text: str) -> tuple[Arg, ...]:
    """Parameters from `"a b: f8[2]; k: i8; ..."` (names sharing a type; `[n]` an n-d array), in order; dtypes are
    numpy codes: f8 f4 i8 u8 i4 i1 ? (bool)."""
    args = []
    for group in text.split(";"):
        names, kind = group.split(":")
        dtype, _, dims = kind.strip().partition("[")
        if dtype not in _CTYPES:
            raise ValueError(f"unknown kernel dtype {dtype!r} in {group!r}")
        ndim = int(dims.rstrip("]")) if dims else 0
        args.extend(Arg(n, dtype, ndim) for n in names.split())
    return tuple(args)


def returns_of(text: str) -> tuple[str, ...]:
    """The dtypes of a kernel's returned values, `"i8 i8"` (all alike: they come back in one array), or () for none."""
    codes = tuple(text.split())
    if any(c not in _CTYPES for c in codes) or len(set(codes)) > 1:
        raise ValueError(f"kernel return types must be one of {sorted(_CTYPES)}, all alike: got {text!r}")
    return codes


class NativeKernel:
    """A loaded kernel: call it with the kernel's own arguments (numpy arrays and scalars); it returns what the
    kernel returns (a scalar, a tuple of scalars, or None)."""

    def __init__(self, name: str, args: tuple[Arg, ...], engine, address: int, returns: tuple[str, ...] = ()):
        self.name = name
        self.args = args
        self.returns = returns
        self._engine = engine  # owns the code's memory: keep it alive as long as the function
        extra = [ctypes.c_void_p] if returns else []
        proto = ctypes.CFUNCTYPE(None, *[ctypes.c_void_p if a.ndim else _CTYPES[a.dtype] for a in args],
                                 ctypes.c_void_p, *extra)
        self._fn = proto(address)
        self._dtypes = [np.dtype(a.dtype) for a in args]
        self._scalar = [_PYTHON[a.dtype] for a in args]

    def __call__(self, *values):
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
        if not self.returns:
            self._fn(*cargs, shape_arr.ctypes.data)
            return None
        ret = np.zeros(len(self.returns), self.returns[0])
        self._fn(*cargs, shape_arr.ctypes.data, ret.ctypes.data)
        conv = _PYTHON[self.returns[0]]
        return conv(ret[0]) if len(self.returns) == 1 else tuple(conv(r) for r in ret)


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


def _entry_source(args: tuple[Arg, ...], n_returns: int = 0) -> str:
    """The cfunc's Python source: rebuild each array from its pointer and shape, call the kernel, store what it
    returns in `ret`."""
    calls, d = [], 0
    for a in args:
        if a.ndim:
            shape = ", ".join(f"shapes[{d + i}]" for i in range(a.ndim))
            calls.append(f"carray({a.name}, ({shape},))")
            d += a.ndim
        else:
            calls.append(a.name)
    params = ", ".join(a.name for a in args)
    call = f"kernel({', '.join(calls)})"
    if not n_returns:
        return f"def entry({params}, shapes):\n    {call}\n"
    store = ("    out[0] = r\n" if n_returns == 1
             else "".join(f"    out[{i}] = r[{i}]\n" for i in range(n_returns)))
    return (f"def entry({params}, shapes, ret):\n    r = {call}\n    out = carray(ret, ({n_returns},))\n"
            + store)


def _runtime_helpers() -> dict[str, int]:
    """numba's runtime (NRT) C functions by symbol name and address: what numba's JIT links a kernel that allocates
    against. Importing the module initialises the runtime's allocator."""
    from numba.core.runtime import _nrt_python

    return {(k if k.startswith("_") else "NRT_" + k): v for k, v in _nrt_python.c_helpers.items()}


def _trap_stubs(module) -> tuple[str, list[str], list[str]]:
    """LLVM IR defining every trapped helper `module` declares as a trap; the numba runtime functions it needs; and
    the other external names it needs."""
    lines, externals, runtime = [f'target triple = "{module.triple}"', f'target datalayout = "{module.data_layout}"',
                                 "declare void @llvm.trap()"], [], []
    helpers = _runtime_helpers()
    for fn in module.functions:
        if not fn.is_declaration or fn.name.startswith("llvm."):
            continue
        if fn.name in helpers:
            runtime.append(fn.name)
            continue
        if not fn.name.startswith(_TRAPPED_PREFIXES):
            externals.append(fn.name)
            continue
        ftype = str(fn.global_value_type)  # e.g. "ptr (ptr, i64)"
        ret, _, params = ftype.partition(" (")
        params = [p.strip() for p in params.rstrip(")").split(",") if p.strip()]
        named = ", ".join(p if p == "..." else f"{p} %a{i}" for i, p in enumerate(params))
        lines.append(f'define {ret} @"{fn.name}"({named}) {{\n  call void @llvm.trap()\n  unreachable\n}}')
    return "\n".join(lines) + "\n", sorted(runtime), sorted(externals)


def compile_object(kernel, args: tuple[Arg, ...], returns: tuple[str, ...] = ()
                   ) -> tuple[bytes, str, list[str], list[str]]:
    """Compile `kernel` (an @njit function whose parameters are `args`, returning values of dtypes `returns`) to an
    object file for this machine: (object bytes, entry symbol, numba runtime functions it needs, external names it
    needs). Takes numba's full compile time (seconds)."""
    import inspect

    import llvmlite.binding as llvm
    import numba
    from numba import types

    params = list(inspect.signature(kernel.py_func).parameters)
    if params != [a.name for a in args]:
        raise ValueError(f"kernel parameters {params} do not match the signature {[a.name for a in args]}")
    scalar = {"f8": types.float64, "f4": types.float32, "i8": types.int64, "u8": types.uint64, "i4": types.int32,
              "i1": types.int8, "?": types.boolean}
    extra = [types.CPointer(scalar[returns[0]])] if returns else []
    sig = types.void(*[types.CPointer(scalar[a.dtype]) if a.ndim else scalar[a.dtype] for a in args],
                     types.CPointer(types.int64), *extra)
    namespace = {"carray": numba.carray, "kernel": kernel}
    exec(_entry_source(args, len(returns)), namespace)  # noqa: S102 (generated from `args` alone)
    cf = numba.cfunc(sig, error_model="numpy")(namespace["entry"])
    library = cf._library
    module = llvm.parse_assembly(str(library._final_module))  # a copy: numba's module stays as it is
    stubs, runtime, externals = _trap_stubs(module)
    module.link_in(llvm.parse_assembly(stubs))
    process = ctypes.CDLL(None)
    missing = [name for name in externals if not hasattr(process, name)]
    if missing:
        raise RuntimeError(f"the compiled kernel needs symbols this process lacks: {', '.join(missing)}")
    return library.codegen._tm.emit_object(module), cf.native_name, runtime, externals


def kernel_path(folder: str, name: str) -> str:
    """Where kernel `name` is saved in `folder`."""
    return os.path.join(folder, name + SUFFIX)


def compile_kernel(kernel, args: tuple[Arg, ...], fp: dict, returns: tuple[str, ...] = ()) -> tuple[dict, bytes]:
    """`compile_object`, with the file header for fingerprint `fp`: (header, object), what `save` writes and `load`
    links."""
    obj, symbol, runtime, externals = compile_object(kernel, args, returns)
    head = {**fp, "symbol": symbol, "runtime": runtime, "externals": externals, "returns": list(returns),
            "object_sha256": hashlib.sha256(obj).hexdigest(), "object_bytes": len(obj)}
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
    if head.get("runtime"):
        helpers = _runtime_helpers()
        for sym in head["runtime"]:  # numba's allocator: the addresses of this process's numba runtime
            llvm.add_symbol(sym, helpers[sym])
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
    return NativeKernel(name, args, engine, address, tuple(head.get("returns", ())))


def native_kernel(name: str, kernel, args: tuple[Arg, ...], sources: tuple[str, ...], installed: str,
                  cache: str, returns: tuple[str, ...] = ()) -> NativeKernel:
    """Kernel `name` as machine code: the installed file (folder `installed`) if it fits this process, else the one
    in folder `cache`, else compiled now (numba, seconds) and saved to `cache` for the next process."""
    fp = {**fingerprint(sources), "returns": list(returns)}
    for folder in (installed, cache):
        found = read(kernel_path(folder, name), fp)
        if found is not None:
            return load(name, args, *found)
    head, obj = compile_kernel(kernel, args, fp, returns)
    try:
        save(kernel_path(cache, name), head, obj)
    except OSError:
        pass  # a read-only cache: the kernel still runs, the next process compiles it again
    return load(name, args, head, obj)


def cache_dir() -> str:
    """Where a process that had to compile a kernel saves it for the next: beside numba's cache ($NUMBA_CACHE_DIR,
    which mgcore.database.distance sets to the user cache folder when the user did not)."""
    folder = os.environ.get("NUMBA_CACHE_DIR")
    if not folder:
        import platformdirs

        folder = os.path.join(platformdirs.user_cache_dir("mg", appauthor=False), "numba")
    return os.path.join(folder, "mg-aot")


class Kernel:
    """A numba kernel served as machine code: `Kernel(name, function, "args -> returns")` registers it (see the module
    docstring for the signature); calling it runs the installed file, or the one a previous process saved, or
    compiles and saves it now; numba's JIT dispatcher only if that fails (with a warning). One load per process.

    `sources`: more files whose edits must recompile it (the function's own file and this module always count)."""

    def __init__(self, name: str, function, signature_text: str, sources: tuple[str, ...] = ()):
        import inspect

        arg_text, _, ret_text = signature_text.partition("->")
        self.name = name
        self.function = function
        self.args = signature(arg_text)
        self.returns = returns_of(ret_text)
        self.sources = (os.path.abspath(inspect.getsourcefile(function.py_func)), os.path.abspath(__file__),
                        *(os.path.abspath(p) for p in sources))
        self._resolved = None

    def fingerprint(self) -> dict:
        return {**fingerprint(self.sources), "returns": list(self.returns)}

    def compile_to(self, folder: str) -> str:
        """Compile the kernel ahead of time into `folder` (what `pip install` runs); returns the file's path."""
        path = kernel_path(folder, self.name)
        save(path, *compile_kernel(self.function, self.args, self.fingerprint(), self.returns))
        return path

    def installed_path(self, folder: str | None = None) -> str | None:
        """The path of the kernel file in `folder` (default `INSTALLED`) if it fits this process and is whole, else
        None."""
        path = kernel_path(folder or INSTALLED, self.name)
        return path if read(path, self.fingerprint()) is not None else None

    def native(self, installed: str | None = None, cache: str | None = None) -> NativeKernel:
        """The kernel as machine code (`native_kernel`; folders default to `INSTALLED` and `cache_dir()`), without
        the JIT fallback."""
        return native_kernel(self.name, self.function, self.args, self.sources, installed or INSTALLED,
                             cache if cache is not None else cache_dir(), self.returns)

    def resolve(self, installed: str | None = None):
        """What a call runs: the native kernel, or numba's JIT dispatcher (with a warning) if it cannot be had."""
        if self._resolved is None:
            try:
                self._resolved = self.native(installed)
            except Exception as exc:  # noqa: BLE001 (numba internals moved, a changed signature, ...): the JIT works
                import warnings

                warnings.warn(f"mg: the ahead-of-time kernel {self.name} is unavailable ({exc}); using numba's JIT",
                              RuntimeWarning, stacklevel=3)
                self._resolved = self.function
        return self._resolved

    def reset(self) -> None:
        """Forget the loaded kernel (the next call resolves it again)."""
        self._resolved = None

    def __call__(self, *values):
        return self.resolve()(*values)
