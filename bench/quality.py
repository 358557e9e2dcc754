"""Speed of mgcore.physics.quality on walks: what `mg walk --json`, the sweep and the viewer's Live panel pay per walk.

    python bench/quality.py [FOLDER] [--seconds S]     (default: the built-in set, 60 s walks at 30 fps)

Builds the default graph, takes a seeded 60 s walk, then times (median of 20 runs): `source_reference(group, body)`
(once per group), `measure_walk(..., momentum=False)` (foot contact, skate, root/COM continuity) and
`measure_walk(..., momentum=True)` (plus forward kinematics and momenta for the momentum jumps), and
`measure_frames` on the last 900 frames (the viewer's call). Target: a 60 s walk measured in a few ms without
momenta.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mgcore.cli import build_parser  # noqa: E402
from mgcore.cli.graph import build  # noqa: E402
from mgcore.physics import quality  # noqa: E402
from mgcore.physics.body import build_body  # noqa: E402
from mgcore.synthesis.walk import Walker  # noqa: E402


def median_ms(fn, runs: int = 20) -> float:
    times = []
    for _ in range(runs):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return float(np.median(times) * 1e3)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("folder", nargs="?", default=None)
    ap.add_argument("--seconds", type=float, default=60.0)
    a = ap.parse_args()
    _, group, graph = build(build_parser().parse_args(["walk"] + ([a.folder] if a.folder else [])))
    body = build_body(group.skeleton)
    walker = Walker(graph, seed=0)
    frames = walker.take_seconds(a.seconds)
    starts = [t.frame for t in walker.transitions]
    ref = quality.source_reference(group, body)
    k = graph.window
    print(f"{len(frames)} frames ({a.seconds:g} s at {group.fps:g} fps), {len(starts)} transitions, "
          f"source {group.n_frames} frames")
    print(f"source_reference:             {median_ms(lambda: quality.source_reference(group, body), 5):8.2f} ms")
    print(f"measure_walk, no momenta:     "
          f"{median_ms(lambda: quality.measure_walk(frames, group, body, k, reference=ref, momentum=False)):8.2f} ms")
    print(f"measure_walk, with momenta:   "
          f"{median_ms(lambda: quality.measure_walk(frames, group, body, k, reference=ref)):8.2f} ms")
    tail = slice(max(0, len(frames) - 900), len(frames))
    print(f"measure_frames, last 900:     {median_ms(lambda: quality.measure_frames(frames.world_pos_m[tail], frames.blending[tail], group.skeleton, group.dt_s, k, reference=ref, body=body)):8.2f} ms")  # noqa: E501
    return 0


if __name__ == "__main__":
    sys.exit(main())
