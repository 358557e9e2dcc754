"""mg's build backend: setuptools', which also compiles the streaming kernel ahead of time (issue #16).

`pip install` (editable or not) then ships `mgcore/database/_aot/candidate_rows.mgk` (`mgcore.database.aot`), so a fresh
install's first `mg build` runs without numba's 4–5 s compile. The compile runs in the isolated build environment
(numba, numpy and platformdirs are build requirements, pyproject.toml) with a throwaway numba cache. If it fails, the
install goes on without the file and the first build compiles the kernel instead (and saves it for the next).
"""

from __future__ import annotations

import os
import sys
import tempfile
import time

from setuptools import build_meta as _setuptools
from setuptools.build_meta import *  # noqa: F403 (every other PEP 517 hook is setuptools')


def _compile_kernel() -> None:
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="mg-build-numba-") as numba_cache:
        os.environ["NUMBA_CACHE_DIR"] = numba_cache  # the build writes nothing to the user's cache
        try:
            from mgcore.database import distance

            path = distance.compile_stream_kernel(distance.AOT_INSTALLED)
        except Exception as exc:  # noqa: BLE001 (the JIT fallback still works: never fail the install for this)
            print(f"mg: could not compile the streaming kernel ahead of time ({exc}); the first build compiles "
                  "it instead", file=sys.stderr)
            return
    print(f"mg: compiled the streaming kernel ahead of time in {time.perf_counter() - t0:.1f} s: {path}",
          file=sys.stderr)


def build_wheel(wheel_directory, config_settings=None, metadata_directory=None):
    _compile_kernel()
    return _setuptools.build_wheel(wheel_directory, config_settings, metadata_directory)


def build_editable(wheel_directory, config_settings=None, metadata_directory=None):
    _compile_kernel()
    return _setuptools.build_editable(wheel_directory, config_settings, metadata_directory)
