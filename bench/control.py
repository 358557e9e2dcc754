"""Control cost: planning time per decision and per second of motion, against the walker's cost per frame.

    python bench/control.py [FOLDER ...]     (default: assets/clips and ../shared/data/bvh/games105)

Per data set (30 fps, default hybrid graph, database from the cache): the walker's next_frame() over a 30 s random
walk, without and with footskate cleanup (ms per frame); then a path (the 6 m square), steering (a new direction
every 3 s) and goal reaching (a goal 4 m away, moved every 8 s) over 30 s each, played with next_frame(): the
controller's time per decision (mean, p99, max; the first plan, which compiles the numba search, excluded), per
second of motion, and the whole frame cost with the controller. Target: ≤ 10 ms per decision on average.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mgcore.database.cache import load_or_build  # noqa: E402
from mgcore.motion.dataset import load_motions  # noqa: E402
from mgcore.synthesis import control  # noqa: E402
from mgcore.synthesis.graph import build_graph  # noqa: E402
from mgcore.synthesis.walk import Walker  # noqa: E402

SECONDS = 30.0


class Timed:
    """Wraps a controller and times each choose_edge (the walker's only call into it)."""

    def __init__(self, inner):
        self.inner = inner
        self.ms: list[float] = []

    def choose_edge(self, decision, allowed):
        t = time.perf_counter()
        e = self.inner.choose_edge(decision, allowed)
        self.ms.append((time.perf_counter() - t) * 1e3)
        return e


def per_frame_ms(walker, n: int, on_frame=None) -> float:
    t = time.perf_counter()
    for i in range(n):
        if on_frame is not None:
            on_frame(i)
        walker.next_frame()
    return (time.perf_counter() - t) / n * 1e3


def bench_controller(graph, name: str, ctl, n: int, fps: float, on_frame=None, start=None) -> None:
    w = Walker(graph, seed=0, min_transition_s=0.5 if name == "path" else 1.0)
    if start is not None:
        w.place(*start[1:], node=start[0])
    timed = Timed(ctl)
    w.set_controller(timed)
    frame_ms = per_frame_ms(w, n, on_frame)
    ms = np.asarray(timed.ms[1:]) if len(timed.ms) > 1 else np.zeros(1)
    per_s = ms.sum() / (n / fps)
    print(f"  {name:5s}: {len(timed.ms)} decisions, {ctl.stats()['plans']} plans; per decision mean {ms.mean():.3f} "
          f"ms, p99 {np.percentile(ms, 99):.2f} ms, max {ms.max():.1f} ms; planning {per_s:.1f} ms per second of "
          f"motion; frame with controller {frame_ms:.3f} ms")


def bench(folder: Path) -> None:
    group = load_motions(folder, fps=30).groups[0]
    dbs, _ = load_or_build([group], warn=lambda m: None)
    graph = build_graph(dbs[0], group)
    fps = float(group.fps)
    n = int(SECONDS * fps)
    print(f"{folder.name}: {group.n_frames} frames, graph {graph.n_nodes} nodes / {graph.n_edges} edges")
    t = time.perf_counter()
    tab = control.EdgeTables.from_graph(graph)
    print(f"  edge tables: {(time.perf_counter() - t) * 1e3:.1f} ms ({tab.samp_x.shape[0]} played-frame samples, "
          f"turn radius {tab.turn_radius_m:.2f} m)")
    warm = control.make_controller("path", graph, path_xz=[[0, 0], [5, 0]])
    w0 = Walker(graph, seed=0)
    w0.set_controller(warm)
    w0.take(60)  # compiles the numba search (cached on disk afterwards)
    print(f"  walker next_frame: {per_frame_ms(Walker(graph, seed=0), n):.3f} ms per frame (random walk); "
          f"{per_frame_ms(Walker(graph, seed=0, cleanup=True), n):.3f} ms with footskate cleanup")

    square = np.array([[0, 0], [6, 0], [6, 6], [0, 6], [0, 0]], float)
    ctl = control.make_controller("path", graph, path_xz=square)
    bench_controller(graph, "path", ctl, n, fps, start=control.start_pose(ctl.tables(), square, ctl.speed_m_s))

    steer = control.make_controller("steer", graph, direction_xz=[1.0, 0.0])
    dirs = [[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]]
    bench_controller(graph, "steer", steer, n, fps,
                     on_frame=lambda i: steer.set_steer(dirs[(i // int(3 * fps)) % 4]) if i % int(3 * fps) == 0
                     else None)

    goal = control.make_controller("goal", graph, goal_xz=[4.0, 0.0])
    goals = [[4.0, 0.0], [0.0, 4.0], [-4.0, 0.0]]
    bench_controller(graph, "goal", goal, n, fps,
                     on_frame=lambda i: goal.set_goal(goals[(i // int(8 * fps)) % 3]) if i % int(8 * fps) == 0
                     else None)


def main() -> None:
    folders = [Path(a) for a in sys.argv[1:]] or [ROOT / "assets" / "clips",
                                                  ROOT.parent / "shared" / "data" / "bvh" / "games105"]
    for f in folders:
        if not f.exists():
            sys.exit(f"{f}: not found")
        bench(f)


if __name__ == "__main__":
    main()
