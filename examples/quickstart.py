"""mg as a library: open a folder as a pipeline, build a graph, walk it, write BVH, measure it.

    python examples/quickstart.py [DIR] [--out walk.bvh] [--seconds 10]

DIR defaults to the built-in synthetic clips. Prints one JSON object (the graph's stats, the walk and its
quality). See docs/api.md for the names used here.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import mgcore


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dir", nargs="?", default=None, help="BVH file or folder (default: the built-in clips)")
    parser.add_argument("--out", default=None, help="where to write the walk (default: a temporary folder)")
    parser.add_argument("--seconds", type=float, default=10.0)
    args = parser.parse_args(argv)

    # 1. The pipeline: every clip resampled to 30 fps, grouped by skeleton (bad files are listed, not fatal); the
    #    options are checked here, the stages run when first asked for, each once.
    pipe = mgcore.open(args.dir, fps=30, mass_kg=75.0)   # None: the built-in clips
    group = pipe.group()  # the group with the most frames

    # 2. The SCC-pruned motion graph for thresholds on the point-cloud and momentum distances; on the way the body,
    #    the momenta and the all-pairs distance database (from the cache when it was built before, as `mg build`).
    graph = pipe.graph(group, "hybrid", pc=0.015, lin=50.0, ang=7.5)
    if graph.message:
        raise SystemExit(f"no usable graph: {graph.message}")

    # 3. A seeded random walk with Kovar's aligned, blended transitions; written as BVH.
    walker = pipe.walker(graph, seed=0)
    frames = walker.take_seconds(args.seconds)
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="mg-quickstart-")) / "walk.bvh"
    mgcore.write_bvh(out, group.skeleton, frames.root_pos_m, frames.local_quat, group.dt_s)

    # 4. The walk's quality: foot skate and the jumps at transitions, against the source clips.
    quality = mgcore.measure_walk(frames, group, pipe.body(group), graph.window,
                                  transition_frames=[t.frame for t in walker.transitions])
    report = {
        "clips": len(group.clip_names), "frames_loaded": int(group.n_frames),
        "graph": {k: graph.stats()[k] for k in ("nodes", "edges", "transitions", "coverage")},
        "walk": {"frames": len(frames), "seconds": len(frames) * group.dt_s,
                 "transitions": len(walker.transitions), "bvh": str(out)},
        "quality": {k: quality[k] for k in ("foot_skate_m_s", "foot_skate_ratio") if k in quality},
    }
    print(json.dumps(report, indent=2, default=float))
    return report


if __name__ == "__main__":
    main()
