"""BVH parsing throughput: mg's parser vs the PyPI `bvh` package, on the same files, in one run.

    python bench/bvh_parse.py [FOLDER ...]     (default: ../shared/data/bvh)

Prints MB/s for each parser and the ratio. mg's target is >= 50 MB/s. The PyPI parser's time includes turning its
frames into a float array, the form mg returns.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mgcore.motion.bvh import find_bvh_files, read_bvh  # noqa: E402


def best_of(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    folders = [Path(a) for a in sys.argv[1:]] or [ROOT.parent / "shared" / "data" / "bvh"]
    files = [f for d in folders for f in find_bvh_files(d)]
    if not files:
        sys.exit(f"no BVH files under {folders}")
    total_mb = sum(f.stat().st_size for f in files) / 1e6
    for f in files:  # warm the page cache so both parsers read from memory
        f.read_bytes()

    t_mg = best_of(lambda: [read_bvh(f) for f in files], 5)
    print(f"files: {len(files)}, {total_mb:.2f} MB")
    print(f"mg   read_bvh:        {t_mg * 1000:8.1f} ms  {total_mb / t_mg:8.1f} MB/s  (target >= 50 MB/s)")
    try:
        from bvh import Bvh
    except ImportError:
        print("PyPI 'bvh' not installed (pip install bvh): no baseline")
        return

    def pypi():
        for f in files:
            mocap = Bvh(f.read_text())
            np.array(mocap.frames, dtype=np.float64)

    t_ref = best_of(pypi, 2)
    print(f"PyPI bvh 0.3 + array: {t_ref * 1000:8.1f} ms  {total_mb / t_ref:8.1f} MB/s")
    print(f"ratio mg / PyPI bvh:  {t_ref / t_mg:8.1f}x")


if __name__ == "__main__":
    main()
