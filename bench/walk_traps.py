"""Random walks on short clips (issue #25): how many times in a row a walk repeats one transition.

Cuts cmu-walks 07_01..07_11 to 2.0 s from 0.8 s in (in a temp folder; the SCC-pruned graph of these has loops that
the default 1 s gap cannot leave), builds the default graph at 30 fps and runs 120 s walks for seeds 0..3, both
policies: the longest run of one transition, the transitions taken, the distinct ones, and the graph's trap edges
(`MotionGraph.gap_view`). Run it with PYTHONPATH pointing at an older checkout to see the walk that ignored the gap.

    python bench/walk_traps.py [--seconds 120] [--seeds 4]
"""

from __future__ import annotations

import argparse
import itertools
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT.parent / "shared" / "data" / "bvh" / "cmu-walks"


def cut_bvh(src: Path, dst: Path, start_s: float, seconds: float) -> None:
    """Frames [start_s, start_s + seconds) of `src` (after the T-pose frame) into `dst`."""
    lines = src.read_text().splitlines()
    i = next(k for k, line in enumerate(lines) if line.startswith("Frames:"))
    dt = float(lines[i + 1].split(":")[1])
    a = 2 + int(round(start_s / dt))
    body = lines[i + 2:][a:a + int(round(seconds / dt))]
    dst.write_text("\n".join(lines[:i] + [f"Frames: {len(body)}", lines[i + 1]] + body) + "\n")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=120.0)
    ap.add_argument("--seeds", type=int, default=4)
    opts = ap.parse_args()
    from mgcore.database.cache import load_or_build
    from mgcore.motion.dataset import load_motions
    from mgcore.synthesis.graph import build_graph
    from mgcore.synthesis.walk import Walker

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "clips"
        folder.mkdir()
        for src in sorted(SRC.glob("07_*.bvh"))[:11]:
            cut_bvh(src, folder / src.name, 0.8, 2.0)
        group = load_motions(folder, fps=30).groups[0]
        dbs, _ = load_or_build([group], cache_dir=Path(tmp) / "cache", warn=lambda msg: None)
    graph = build_graph(dbs[0], group)
    traps = graph.gap_view(30).trap_edges if hasattr(graph, "gap_view") else "n/a (no gap view)"
    print(f"11 clips of 2.0 s (cmu-walks 07_01..07_11 from 0.8 s), {graph.n_nodes} nodes, {graph.n_transitions} "
          f"transitions; edges into loops the 1 s gap cannot leave: {traps}; {opts.seconds:g} s walks")
    for policy in ("uniform", "weighted"):
        for seed in range(opts.seeds):
            t0 = time.perf_counter()
            walker = Walker(graph, seed=seed, policy=policy)
            walker.take(int(opts.seconds * 30))
            log = [(t.from_clip, t.from_frame, t.to_clip, t.to_frame) for t in walker.transitions]
            longest = max((len(list(run)) for _, run in itertools.groupby(log)), default=0)
            print(f"  {policy:8s} seed {seed}: longest repeat {longest:3d}, {len(log)} transitions, "
                  f"{len(set(log))} distinct ({time.perf_counter() - t0:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
