"""Control: how well paths and goals are followed (issue 25's targets), and the planning cost.

    python bench/control.py [--seed N] [--targets-only] [FOLDER ...]
        (default folders: assets/clips, and ../shared/data/bvh/games105 + turns loaded as one group)

Targets, per data set (30 fps, default hybrid graph, footskate cleanup as `mg path`): a fixed set of polylines
(corners up to 135°, legs >= 2 m) and random ones (seeded) followed by `control.follow_path`: mean and max error,
end reached; goals 2-8 m away in every direction (straight behind included) and random ones, from walking forward
at 1.2 m/s, by `control.follow_goal`: reached within 0.5 m, and the time it took against the budget (straight-line
distance / 1.2 m/s + 4 s). For all walks: planning ms per decision (mean, p99), foot skate on the fixed floor
(`mgcore.physics.quality.measure_walk`, m/s, after cleanup) and transitions per second. Targets: path mean
<= 0.35 m, max <= 1.0 m, end reached; goals reached within budget; planning <= 10 ms mean, <= 30 ms p99.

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

import argparse  # noqa: E402
import tempfile  # noqa: E402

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


# ---- targets (issue 25) ----------------------------------------------------------------------------------------

WALK_SPEED_M_S = 1.2
GOAL_SLACK_S = 4.0


def polyline(legs_m, turns_deg, heading_deg: float = 90.0) -> np.ndarray:
    """Points of a polyline from the origin: leg lengths and the turn (deg, > 0 left) at each corner."""
    pts, h = [np.zeros(2)], np.radians(heading_deg)
    for i, ln in enumerate(legs_m):
        if i:
            h += np.radians(turns_deg[i - 1])
        pts.append(pts[-1] + ln * np.array([np.sin(h), np.cos(h)]))
    return np.array(pts)


def fixed_paths() -> dict[str, np.ndarray]:
    return {
        "square 4 m": np.array([[0, 0], [4, 0], [4, 4], [0, 4]], float),
        "zigzag 90° 4.2 m": np.array([[0, 0], [4.2, 0], [4.2, 4.2], [8.4, 4.2], [8.4, 0]], float),
        "zigzag 135° 2.5 m": polyline([2.5] * 5, [135, -135, 135, -135]),
        "zigzag 120° 3 m": polyline([3.0] * 4, [-120, 120, -120]),
        "hairpins 135° 2 m": polyline([3.0, 2.0, 3.0, 2.0], [135, 135, -135]),
    }


def random_paths(seed: int, n: int = 6) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    out = {}
    for i in range(n):
        k = int(rng.integers(3, 6))
        out[f"random path {seed}.{i}"] = polyline(rng.uniform(2.0, 4.5, k), rng.uniform(-135, 135, k - 1),
                                                  heading_deg=float(rng.uniform(-180, 180)))
    return out


def fixed_goals() -> dict[str, np.ndarray]:
    """From the origin facing +z (its left is +x): 2, 4 and 8 m away at 0-180° either side."""
    out = {}
    for d in (2.0, 4.0, 8.0):
        for a in (0, 45, 90, 135, 180, -45, -90, -135):
            r = np.radians(a)
            out[f"goal {d:g} m at {a:+d}°"] = d * np.array([np.sin(r), np.cos(r)])
    return out


def random_goals(seed: int, n: int = 12) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed + 1000)
    out = {}
    for i in range(n):
        d, a = rng.uniform(1.0, 8.0), rng.uniform(-np.pi, np.pi)
        out[f"random goal {seed}.{i}"] = d * np.array([np.sin(a), np.cos(a)])
    return out


def _quality(frames, walker, group, body, window, ref, end) -> tuple[float, float]:
    from mgcore.physics import quality
    from mgcore.physics.footskate import clean_frames

    cleaned = clean_frames(frames, group)
    tr = [t.frame for t in walker.transitions if t.frame < end]
    q = quality.measure_walk(cleaned, group, body, window, reference=ref, transition_frames=tr, momentum=False)
    return float(q["foot_skate_m_s"]), len(tr) / max(len(frames) * group.dt_s, 1e-9)


def targets(graph, group, seed: int) -> dict:
    from mgcore.physics import quality
    from mgcore.physics.body import build_body

    body = build_body(group.skeleton)
    ref = quality.source_reference(group, body)
    ms_all, cpu_all, skate, tps = [], [], [], []
    rows = []
    paths = {**fixed_paths(), **random_paths(seed)}
    for name, pts in paths.items():
        frames, walker, ctl, end = control.follow_path(graph, pts, seed=seed)
        m = control.path_metrics(frames, pts, ctl.reach_radius_m)
        ms_all += ctl._ms
        cpu_all += ctl._cpu_ms
        sk, tr = _quality(frames, walker, group, body, graph.window, ref, end)
        skate.append(sk)
        tps.append(tr)
        ok = m["mean_error_m"] <= 0.35 and m["max_error_m"] <= 1.0 and m["reached_end"]
        rows.append(ok)
        print(f"    {name:22s} mean {m['mean_error_m']:.2f} m, max {m['max_error_m']:.2f} m, end "
              f"{m['end_distance_m']:.2f} m {'reached' if m['reached_end'] else 'NOT reached'}, "
              f"{len(frames) * group.dt_s:.1f} s, skate {sk:.3f} m/s, {tr:.2f} transitions/s{'' if ok else ' <- miss'}")
    n_path_ok = sum(rows)
    goals = {**fixed_goals(), **random_goals(seed)}
    tab = control.EdgeTables.from_graph(graph)
    start = control.standing_or_walking_start(tab, speed_m_s=WALK_SPEED_M_S)
    n_goal_ok, late = 0, []
    for name, g in goals.items():
        d = float(np.linalg.norm(g))
        budget = d / WALK_SPEED_M_S + GOAL_SLACK_S
        frames, walker, ctl, hit = control.follow_goal(graph, g, start=start, seed=seed, max_seconds=budget + 6.0)
        ms_all += ctl._ms
        cpu_all += ctl._cpu_ms
        end = len(frames)
        sk, tr = _quality(frames, walker, group, body, graph.window, ref, end)
        skate.append(sk)
        tps.append(tr)
        t_hit = None if hit is None else hit * group.dt_s
        ok = t_hit is not None and t_hit <= budget
        n_goal_ok += ok
        if not ok:
            late.append(name)
        print(f"    {name:22s} {d:.1f} m: " + (f"reached in {t_hit:.1f} s" if t_hit is not None else "NOT reached")
              + f" (budget {budget:.1f} s), skate {sk:.3f} m/s, {tr:.2f} transitions/s{'' if ok else ' <- miss'}")
    ms, cpu = np.asarray(ms_all), np.asarray(cpu_all)
    summary = {"paths_ok": f"{n_path_ok}/{len(paths)}", "goals_ok": f"{n_goal_ok}/{len(goals)}",
               "planning_ms_mean": float(ms.mean()), "planning_ms_p99": float(np.percentile(ms, 99)),
               "planning_cpu_ms_mean": float(cpu.mean()), "planning_cpu_ms_p99": float(np.percentile(cpu, 99)),
               "decisions": int(ms.shape[0]), "foot_skate_m_s": float(np.mean(skate)),
               "transitions_per_s": float(np.mean(tps)), "goals_missed": late}
    print(f"  targets: paths {summary['paths_ok']} within limits, goals {summary['goals_ok']} within budget; "
          f"planning {summary['planning_ms_mean']:.2f} ms mean, {summary['planning_ms_p99']:.2f} ms p99 wall "
          f"({summary['planning_cpu_ms_mean']:.2f} / {summary['planning_cpu_ms_p99']:.2f} ms CPU) over "
          f"{summary['decisions']} decisions; foot skate {summary['foot_skate_m_s']:.3f} m/s (fixed floor, cleaned), "
          f"{summary['transitions_per_s']:.2f} transitions/s")
    return summary


def load_graph(folder: Path):
    group = load_motions(folder, fps=30).groups[0]
    dbs, _ = load_or_build([group], warn=lambda m: None)
    return group, build_graph(dbs[0], group)


def games105_and_turns() -> Path:
    """A temporary folder linking ../shared/data/bvh/games105/*.bvh and turns/*.bvh side by side (one group)."""
    shared = ROOT.parent / "shared" / "data" / "bvh"
    if not shared.exists():
        shared = Path("/work/shared/data/bvh")
    tmp = Path(tempfile.mkdtemp(prefix="mg-g105-turns-"))
    for sub in ("games105", "turns"):
        for f in sorted((shared / sub).glob("*.bvh")):
            (tmp / f.name).symlink_to(f)
    return tmp


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folders", nargs="*", type=Path)
    ap.add_argument("--seed", type=int, default=0, help="seed of the random paths and goals (and the walker)")
    ap.add_argument("--targets-only", action="store_true", help="skip the per-frame cost part")
    args = ap.parse_args()
    folders = args.folders or [ROOT / "assets" / "clips", games105_and_turns()]
    for f in folders:
        if not f.exists():
            sys.exit(f"{f}: not found")
        if not args.targets_only:
            bench(f)
        group, graph = load_graph(f)
        print(f"{f.name}: {group.n_clips} clips ({', '.join(group.clip_names)}) in one group, {group.n_frames} "
              f"frames; graph {graph.n_nodes} nodes / {graph.n_edges} edges")
        targets(graph, group, args.seed)


if __name__ == "__main__":
    main()
