"""`mg sweep` wall time on one data set: the whole command as a user runs it (issue 14: under 3 minutes on 2 cores).

    python bench/sweep.py [FOLDER] [--runs N]     (default ../shared/data/bvh/cmu-walks, 3 warm runs)

Runs `mg sweep FOLDER --out TMP --no-cache --no-progress` (the report's 1,110 graphs plus the fair comparison's fine
grids and random control, 10 walks of 60 s per graph with their foot skate, bootstrap, fronts, charts) once cold
(a fresh NUMBA_CACHE_DIR: every kernel compiles) and N times warm, and prints each run's wall time and the phase
times the command reports. Report timings with the machine's load (`uptime`).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MG = "import sys; from mgcore.cli import main; sys.exit(main(sys.argv[1:]))"


def run_once(folder: Path, env: dict) -> tuple[float, str]:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        done = subprocess.run([sys.executable, "-c", MG, "sweep", str(folder), "--out", str(Path(tmp) / "out"),
                               "--no-cache", "--no-progress"], cwd=ROOT, env=env, capture_output=True, text=True)
        wall = time.perf_counter() - t0
    if done.returncode != 0:
        raise SystemExit(f"mg sweep failed ({done.returncode}): {done.stderr.strip()[-500:]}")
    phases = next((ln for ln in done.stdout.splitlines() if ln.startswith("time:")), "")
    return wall, phases


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("folder", nargs="?", default=str(ROOT.parent / "shared" / "data" / "bvh" / "cmu-walks"))
    p.add_argument("--runs", type=int, default=3)
    args = p.parse_args()
    folder = Path(args.folder)
    if not folder.is_dir():
        print(f"{folder}: no such folder", file=sys.stderr)
        return 2
    print(f"load: {os.getloadavg()[0]:.2f} (1 min average), cores: {os.cpu_count()}")
    with tempfile.TemporaryDirectory() as cache:
        wall, phases = run_once(folder, {**os.environ, "NUMBA_CACHE_DIR": cache})
        print(f"cold: {wall:.1f} s   {phases}")
    walls = []
    for _ in range(args.runs):
        wall, phases = run_once(folder, dict(os.environ))
        walls.append(wall)
        print(f"warm: {wall:.1f} s   {phases}")
    print(f"best warm wall: {min(walls):.1f} s (target < 180 s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
