"""Goal mode: does the walk get to the goal and stay there? (issue 15: "a scripted recording with a goal action ends
with the root within 1 m of the goal").

    python bench/goal_hold.py [FOLDER] [--seconds S] [--min-transition-s S]

Like `mg record --script` with a {"goal": start + offset} action at frame 0 (default hybrid graph, Walker with
footskate cleanup, walker min_transition_s 1.0 as the viewer defaults to, which the goal controller lowers to its own
0.5 s, 30 fps): seeds 0..5 × offsets [3,-3] [-3,3] [4,1]
m. Per run: the distance (m) of the returned root to the goal at the end, the first second within 1 m, and the
largest distance after that. Target: every run that comes within 1 m in time ends within 1 m.
"""

from __future__ import annotations

import argparse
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

SEEDS = range(6)
OFFSETS = ([3.0, -3.0], [-3.0, 3.0], [4.0, 1.0])


def goal_run(graph, seed: int, offset, seconds: float, walker_gap_s: float, **kw) -> tuple[np.ndarray, dict]:
    """The returned root's distance to the goal per frame `[n]` (m) and the controller's stats."""
    fps = float(graph.group.fps)
    n = int(round(seconds * fps))
    w = Walker(graph, seed=seed, min_transition_s=walker_gap_s, cleanup=True)
    first = w.next_frame()
    goal = first.root_pos_m[[0, 2]] + np.asarray(offset)
    c = control.make_controller("goal", graph, goal_xz=goal, **kw)
    w.set_controller(c)
    rest = w.take(n - 1)
    xz = np.concatenate([first.root_pos_m[None, [0, 2]], rest.root_pos_m[:, [0, 2]]])
    return np.linalg.norm(xz - goal, axis=1), c.stats()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("folder", nargs="?", default=str(ROOT.parent / "shared" / "data" / "bvh" / "games105"))
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--min-transition-s", type=float, default=1.0)
    ap.add_argument("--seeds", type=int, nargs=2, default=[0, 6], metavar=("FIRST", "STOP"))
    ap.add_argument("--controller-gap-s", type=float, default=None,
                    help="the controller's min_transition_s (default: its own, 0.5 s; -1: None, the walker's)")
    ap.add_argument("--horizon-s", type=float, default=None)
    ap.add_argument("--beam", type=int, default=None)
    a = ap.parse_args()
    kw = {k: v for k, v in (("horizon_s", a.horizon_s), ("beam", a.beam)) if v is not None}
    if a.controller_gap_s is not None:
        kw["min_transition_s"] = None if a.controller_gap_s < 0 else a.controller_gap_s
    group = load_motions(Path(a.folder), fps=30).groups[0]
    dbs, _ = load_or_build([group], warn=lambda m: None)
    graph = build_graph(dbs[0], group)
    fps = float(group.fps)
    gap = control.make_controller("goal", graph, goal_xz=[0, 0], **kw).transition_gap_s(a.min_transition_s)
    print(f"{Path(a.folder).name}: graph {graph.n_nodes} nodes, {a.seconds:g} s, walker min gap "
          f"{a.min_transition_s:g} s, applied in goal mode {gap:g} s, {kw or 'controller defaults'}")
    ends, ok, late, ms = [], 0, 0, []
    t0 = time.perf_counter()
    for seed in range(*a.seeds):
        row = []
        for off in OFFSETS:
            d, st = goal_run(graph, seed, off, a.seconds, a.min_transition_s, **kw)
            ms.append(st["planning_ms_mean"])
            inside = np.flatnonzero(d <= 1.0)
            t_in = inside[0] / fps if inside.size else float("nan")
            after = float(d[inside[0]:].max()) if inside.size else float("nan")
            ends.append(d[-1])
            if inside.size:
                ok += d[-1] <= 1.0
            else:
                late += 1
            row.append(f"{d[-1]:.2f} (in {t_in:4.1f} s, max after {after:.2f})")
        print(f"  seed {seed}: " + " | ".join(row))
    e = np.asarray(ends)
    print(f"  end distance: mean {e.mean():.2f} m, max {e.max():.2f} m; {int((e > 1.0).sum())} of {e.size} end > 1 m; "
          f"{ok} of {e.size - late} runs that got within 1 m end within 1 m ({late} never got within 1 m); "
          f"planning {np.mean(ms):.2f} ms per decision; {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
