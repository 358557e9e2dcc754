"""mg's build backend: setuptools', which also compiles mg's numba kernels ahead of time (issues #16, #25).

`pip install` (editable or not) then ships `mgcore/database/_aot/*.mgk` (`mgcore.database.aot`): the streaming
distance kernel, the planner's beam search, the sweep's walk and foot skate — every `aot.Kernel` of the modules in
`aot.KERNEL_MODULES` — so a fresh install's first `mg build`, `mg path` and `mg sweep` run without numba's compile.
The compile runs in the isolated build environment (numba, numpy and platformdirs are build requirements,
pyproject.toml) with a throwaway numba cache. A kernel that fails to compile is left out (the install goes on) and
the first process that needs it compiles it instead (and saves it for the next).
"""

from __future__ import annotations

import importlib
import os
import sys
import tempfile
import time

from setuptools import build_meta as _setuptools
from setuptools.build_meta import *  # noqa: F403 (every other PEP 517 hook is setuptools')


def registered_kernels() -> list:
    """Every `aot.Kernel` of the modules in `aot.KERNEL_MODULES` (a module that fails to import is reported and
    skipped)."""
    from mgcore.database import aot

    kernels = []
    for name in aot.KERNEL_MODULES:
        try:
            module = importlib.import_module(name)
        except Exception as exc:  # noqa: BLE001 (never fail the install for this: the JIT fallback still works)
            print(f"mg: could not import {name} to compile its kernels ({exc})", file=sys.stderr)
            continue
        kernels.extend(k for k in vars(module).values() if isinstance(k, aot.Kernel))
    return kernels


def compile_kernels(folder: str | None = None) -> list[str]:
    """Compile every registered kernel into `folder` (default: the installed folder); returns the files written."""
    from mgcore.database import aot

    folder = folder or aot.INSTALLED
    written = []
    for kernel in registered_kernels():
        t0 = time.perf_counter()
        try:
            path = kernel.compile_to(folder)
        except Exception as exc:  # noqa: BLE001
            print(f"mg: could not compile the kernel {kernel.name} ahead of time ({exc}); the first run compiles "
                  "it instead", file=sys.stderr)
            continue
        written.append(path)
        print(f"mg: compiled the kernel {kernel.name} ahead of time in {time.perf_counter() - t0:.1f} s: {path}",
              file=sys.stderr)
    return written


def _compile_kernels() -> None:
    with tempfile.TemporaryDirectory(prefix="mg-build-numba-") as numba_cache:
        os.environ["NUMBA_CACHE_DIR"] = numba_cache  # the build writes nothing to the user's cache
        compile_kernels()


def build_wheel(wheel_directory, config_settings=None, metadata_directory=None):
    _compile_kernels()
    return _setuptools.build_wheel(wheel_directory, config_settings, metadata_directory)


def build_editable(wheel_directory, config_settings=None, metadata_directory=None):
    _compile_kernels()
    return _setuptools.build_editable(wheel_directory, config_settings, metadata_directory)
