"""Graph rebuild speed: thresholds → SCC-pruned motion graph + stats, from a built database, vs a naive reference.

    python bench/graph_rebuild.py [FOLDER]     (default: ../shared/data/bvh/cmu131)

For 30 fps and 120 fps: loads the clips, builds the distance database once, then times `build_graph(...)` +
`.stats()` over 100 threshold sets spread over the three modes and the report's grids (pc 0.003–0.030 m²,
lin 10–100 kg·m/s, ang 1.5–15 kg·m²/s). Prints median and p90 against the targets (≤ 20 ms at 30 fps, ≤ 100 ms at
120 fps) and the ratio to the naive reference (every node and edge a Python object in a networkx DiGraph, pruned with
nx.strongly_connected_components) on a subset of the same threshold sets. Also times the walker: next_frame() over a
60 s walk (the viewer calls it once per displayed frame; target ≤ 1 ms).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mgcore.database.distance import build_database  # noqa: E402
from mgcore.motion.dataset import load_motions  # noqa: E402
from mgcore.physics.body import build_body, compute_momentum  # noqa: E402
from mgcore.synthesis.graph import build_graph, naive_reference_graph  # noqa: E402
from mgcore.synthesis.walk import Walker  # noqa: E402

TARGET_MS = {30: 20.0, 120: 100.0}


def threshold_sets(n: int = 100, seed: int = 0) -> list[tuple[str, float, float, float]]:
    rng = np.random.default_rng(seed)
    pcs = np.arange(1, 11) * 0.003
    lins = np.arange(1, 11) * 10.0
    angs = np.arange(1, 11) * 1.5
    modes = ("pointcloud", "momentum", "hybrid")
    return [(modes[i % 3], float(rng.choice(pcs)), float(rng.choice(lins)), float(rng.choice(angs))) for i in range(n)]


def time_ms(fn, repeats: int = 1) -> float:
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best * 1e3


def bench_fps(folder: Path, fps: int) -> None:
    t0 = time.perf_counter()
    group = load_motions(folder, fps=fps).groups[0]
    mom = compute_momentum(group, build_body(group.skeleton))
    db = build_database(group, mom)
    print(f"\n== {folder.name} at {fps} fps: {group.n_frames} frames, window {db.window}, "
          f"candidates pointcloud {len(db.candidates['pointcloud'])}, momentum {len(db.candidates['momentum'])} "
          f"(load + database {time.perf_counter() - t0:.1f} s)")
    sets = threshold_sets()
    for s in sets[:3]:  # warm-up (imports, first-call allocations)
        build_graph(db, group, *s).stats()
    times = np.array([time_ms(lambda s=s: build_graph(db, group, *s).stats(), repeats=3) for s in sets])
    sizes = [build_graph(db, group, *s).stats() for s in sets]
    n_nodes = np.array([z["nodes"] for z in sizes])
    n_tr = np.array([z["transitions"] for z in sizes])
    med, p90 = np.median(times), np.percentile(times, 90)
    target = TARGET_MS[fps]
    print(f"mg build_graph + stats over {len(sets)} threshold sets: median {med:.3f} ms, p90 {p90:.3f} ms, "
          f"max {times.max():.3f} ms (target median <= {target:g} ms: {'PASS' if med <= target else 'FAIL'})")
    print(f"   pruned graphs: nodes {n_nodes.min()}–{n_nodes.max()}, transitions {n_tr.min()}–{n_tr.max()}, "
          f"empty {int(np.sum(n_nodes == 0))}")
    sub = sets[::5]
    ref = np.array([time_ms(lambda s=s: naive_reference_graph(db, group, *s)) for s in sub])
    ours = times[::5]
    print(f"naive networkx reference on {len(sub)} of them: median {np.median(ref):.2f} ms; "
          f"mg is {np.median(ref / ours):.1f}× faster (median ratio)")
    big = int(np.argmax(n_tr))
    g = build_graph(db, group, *sets[big])
    print(f"lazy views on the largest graph ({g.n_nodes} nodes, {g.n_edges} edges): to_networkx "
          f"{time_ms(g.to_networkx):.1f} ms, walker CSR {time_ms(lambda: (g._lazy.clear(), g.out_edges())):.3f} ms")

    g = build_graph(db, group, "hybrid", 0.015, 50.0, 7.5)
    w = Walker(g, 0)
    n = int(60 * fps)
    per = np.empty(n)
    for f in range(n):
        t = time.perf_counter()
        w.next_frame()
        per[f] = time.perf_counter() - t
    per *= 1e3
    print(f"walker next_frame over a 60 s walk ({n} frames, {len(w.transitions)} transitions): mean {per.mean():.3f} "
          f"ms, p99 {np.percentile(per, 99):.3f} ms, max {per.max():.3f} ms (target <= 1 ms per frame)")
    t = time.perf_counter()
    Walker(g, 0).take(n)
    print(f"walker take({n}) in bulk: {(time.perf_counter() - t) * 1e3:.1f} ms")


def main() -> None:
    folder = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT.parent / "shared" / "data" / "bvh" / "cmu131"
    if not folder.exists():
        sys.exit(f"{folder}: not found")
    for fps in (30, 120):
        bench_fps(folder, fps)


if __name__ == "__main__":
    main()
