"""First run of a fresh install against a warm one (issue #25): `mg path`, `mg walk` and `mg sweep` with an empty numba
cache, with and without the kernels `pip install` compiles ahead of time (mgcore.database.aot, mgcore._install).

For each command: a throwaway run first builds mg's own database cache (so that only numba's compile differs), then,
with a new empty NUMBA_CACHE_DIR, the first run and a second (warm) run, each in a fresh process; wall time and the
process's CPU time (user + sys, less sensitive to other load on the machine). Two setups:
- `installed`: the kernel files in `mgcore/database/_aot/` (compiled here first if stale, as `pip install` does;
  the time it takes is printed), so the first run loads machine code;
- `no kernel files`: an install whose kernel files are missing (`aot.INSTALLED` pointed at an empty folder): the first
  run compiles with numba (what every fresh install did before) and saves the kernels for the next.

    python bench/first_run.py [--repeat 2]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

COMMANDS = {
    "path": ["path", "--path", "0,0 4,0 4,4", "--seed", "1"],
    "walk": ["walk", "--seconds", "10", "--seed", "1"],
    "sweep": ["sweep", "--modes", "pointcloud", "--pc", "0.01,0.02", "--no-fair", "--no-charts", "--no-progress",
              "--walks", "2", "--seconds", "20"],
}
# Runs mg with the installed kernel folder replaced (argv[1], "" keeps it), the rest of argv going to mg.
RUNNER = (
    "import sys\n"
    "from mgcore.database import aot, distance\n"
    "if sys.argv[1]:\n"
    "    aot.INSTALLED = distance.AOT_INSTALLED = sys.argv[1]\n"
    "from mgcore.cli import main\n"
    "sys.exit(main(sys.argv[2:]))\n")


def run(args: list[str], installed: str, numba_cache: str, mg_cache: str, out_dir: str) -> tuple[float, float]:
    """(wall s, CPU s) of one mg process."""
    env = {**os.environ, "NUMBA_CACHE_DIR": numba_cache, "MG_CACHE_DIR": mg_cache, "MPLBACKEND": "Agg",
           "PYTHONPATH": str(ROOT)}
    if args[0] == "sweep":
        args = [*args, "--out", out_dir]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", RUNNER, installed, *args], env=env, check=True, cwd=ROOT,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=2)
    opts = ap.parse_args()
    from mgcore import _install

    t0 = time.perf_counter()
    stale = [k.name for k in _install.registered_kernels() if k.installed_path() is None]
    compile_s = None
    if stale or os.environ.get("MG_BENCH_RECOMPILE"):
        with tempfile.TemporaryDirectory() as numba_cache:
            os.environ["NUMBA_CACHE_DIR"] = numba_cache
            _install.compile_kernels()
        compile_s = time.perf_counter() - t0
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        mg_cache = str(Path(tmp) / "mg")
        empty = str(Path(tmp) / "no-kernels")
        os.makedirs(empty)
        for name, args in COMMANDS.items():
            run(args, "", str(Path(tmp) / "numba-prime"), mg_cache, str(Path(tmp) / "out"))  # mg's database cache
            for setup, installed in (("installed", ""), ("no kernel files", empty)):
                rows = []
                for r in range(opts.repeat):
                    numba_cache = str(Path(tmp) / f"numba-{name}-{setup}-{r}")
                    first = run(args, installed, numba_cache, mg_cache, str(Path(tmp) / "out"))
                    warm = run(args, installed, numba_cache, mg_cache, str(Path(tmp) / "out"))
                    rows.append({"first_s": first[0], "warm_s": warm[0], "first_cpu_s": first[1],
                                 "warm_cpu_s": warm[1]})
                results[f"{name} / {setup}"] = rows
    print(f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}"
          + (f"; compiled the kernels as pip install does in {compile_s:.1f} s" if compile_s else ""))
    for key, rows in results.items():
        cells = "; ".join(f"first {r['first_s']:.2f} s / warm {r['warm_s']:.2f} s "
                          f"(+{r['first_s'] - r['warm_s']:.2f} s), CPU {r['first_cpu_s']:.2f} / {r['warm_cpu_s']:.2f} s"
                          for r in rows)
        print(f"  {key:24s} {cells}")
    print(json.dumps({"compile_s": compile_s, "results": results}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
