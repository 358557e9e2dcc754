"""Motion-matching speed: the feature database and the exact search at 100k frames, and the matcher per frame.

    python bench/matching.py [--frames 100000] [--queries 3000]

Data: the built-in generator (mgcore.motion.synth) with seeds 1, 2, ... concatenated until --frames (distinct
motion, not copies), at 30 fps; momenta from mgcore.physics.body. Reported, on one core (numba's search is
single-threaded):
- feature database build (mgcore.synthesis.features.build_features + search.build_index), without and with the
  momentum groups (the momenta themselves are the physics layer's and timed apart), best of 3;
Times are CPU time of the thread (time.thread_time: the machine is shared, wall clock counts the others' work too),
the search also by wall clock.
- per query: the block-bound search and brute force over the same queries — the ones a matcher asks while it plays
  a seeded random stick over these frames (every search it made, collected first) — mean, p50, p99, max (ms),
  and whether every answer equals brute force's;
- the matcher's cost per frame (take(1) with a new stick direction every 2–4 s), without and with cleanup.
Targets (issue 26): build about 1 s; search ≤ 1 ms mean, ≤ 3 ms p99 at 100k frames.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mgcore.motion import synth  # noqa: E402
from mgcore.motion.kinematics import forward_kinematics  # noqa: E402
from mgcore.physics.body import build_body, compute_momentum  # noqa: E402
from mgcore.synthesis.features import FeatureWeights, build_features  # noqa: E402
from mgcore.synthesis.matching import Matcher, MatchOptions  # noqa: E402
from mgcore.synthesis.search import brute_force, build_index, search  # noqa: E402


def big_group(n_frames: int, fps: float = 30.0):
    """Built-in clips of seeds 1, 2, ... until n_frames, as one MotionGroup-like namespace."""
    names, parents, offsets, _ = synth.skeleton_arrays()
    skel = synth.build_skeleton()
    roots, quats, ranges, clip_names = [], [], [], []
    at, seed = 0, 1
    while at < n_frames:
        for c in synth.generate_set(seed, fps):
            n = min(c.root_pos_m.shape[0], n_frames - at)
            if n < 30:
                continue
            roots.append(c.root_pos_m[:n])
            quats.append(c.local_quat[:n])
            ranges.append((at, at + n))
            clip_names.append(f"s{seed}/{c.name}")
            at += n
            if at >= n_frames:
                break
        seed += 1
    root = np.concatenate(roots)
    quat = np.concatenate(quats)
    pos, rot = forward_kinematics(np.asarray(parents), np.asarray(offsets), quat, root)
    ranges_a = np.array(ranges, np.int64)
    clip_index = np.repeat(np.arange(len(ranges)), ranges_a[:, 1] - ranges_a[:, 0])
    return SimpleNamespace(root_pos_m=root, local_quat=quat, world_pos_m=pos, world_rot=rot, clip_ranges=ranges_a,
                           clip_index=clip_index, clip_names=clip_names, fps=fps, dt_s=1.0 / fps, skeleton=skel,
                           n_frames=root.shape[0])


def cached_group(path: str, n_frames: int):
    import pickle

    p = Path(path)
    if p.exists():
        g = pickle.loads(p.read_bytes())
        if g.n_frames == n_frames:
            return g
    g = big_group(n_frames)
    p.write_bytes(pickle.dumps(g))
    return g


class Recording(Matcher):
    """A matcher that keeps every query it searches with."""

    def __init__(self, *a, **k):
        super().__init__(*a, **k)
        self.asked: list[tuple] = []

    def _query(self, f, v, h, goal, p):
        q = super()._query(f, v, h, goal, p)
        c = int(self._clip_of[f])
        lo = max(int(self._ranges[c, 0]), f - self._surround)
        hi = min(int(self._ranges[c, 1]), f + self._surround + 1)
        self.asked.append((q, f, lo, hi))
        return q


def stats_ms(x) -> str:
    x = np.asarray(x)
    return (f"mean {x.mean():.3f}  p50 {np.percentile(x, 50):.3f}  p99 {np.percentile(x, 99):.3f}  "
            f"max {x.max():.3f} ms")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=100_000)
    ap.add_argument("--queries", type=int, default=3000)
    ap.add_argument("--data-cache", default=None, metavar="PKL",
                    help="keep the generated frames in this pickle between runs (a bench helper, not an mg cache)")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    g = big_group(args.frames) if args.data_cache is None else cached_group(args.data_cache, args.frames)
    print(f"data: {g.n_frames} frames in {len(g.clip_names)} clips ({time.perf_counter() - t0:.1f} s to generate)")
    t0 = time.perf_counter()
    mom = compute_momentum(g, build_body(g.skeleton))
    print(f"momenta (physics layer): {time.perf_counter() - t0:.2f} s")
    for label, w in (("classic", FeatureWeights()), ("with momentum", FeatureWeights(momentum=1.0))):
        best = np.inf
        for _ in range(3):
            t0 = time.perf_counter()
            db = build_features(g, mom, w)
            idx = build_index(db.features, db.candidate)
            best = min(best, time.perf_counter() - t0)
        print(f"feature database, {label}: {db.n_dims} dims, {best:.3f} s (best of 3)")
        m = Recording(g, seed=0, momentum=mom, options=MatchOptions(weights=w), features=db)
        while len(m.asked) < args.queries:
            m.take(300)
        asked = m.asked[:args.queries]
        search(idx, *asked[0][:2])  # compile / load from numba's cache
        brute_force(idx, *asked[0][:2])
        t_fast, t_brute, w_fast, same = [], [], [], 0
        for q, f, lo, hi in asked:
            w, t = time.perf_counter(), time.thread_time()
            a = search(idx, q, f, lo, hi)
            t_fast.append((time.thread_time() - t) * 1e3)
            w_fast.append((time.perf_counter() - w) * 1e3)
            t = time.thread_time()
            b = brute_force(idx, q, f, lo, hi)
            t_brute.append((time.thread_time() - t) * 1e3)
            same += a == b
        print(f"  search, CPU ({len(asked)} queries of a matcher's walk): {stats_ms(t_fast)}")
        print(f"  search, wall clock:                        {stats_ms(w_fast)}")
        print(f"  brute force, CPU, same queries:            {stats_ms(t_brute)}")
        print(f"  equal to brute force: {same} of {len(asked)}; speed-up {np.mean(t_brute) / np.mean(t_fast):.1f}x")
        for cleanup in (False, True):
            mm = Matcher(g, seed=1, momentum=mom, options=MatchOptions(weights=w), features=db, cleanup=cleanup)
            mm.take(60)
            per = []
            for _ in range(900):
                t = time.thread_time()
                mm.next_frame()
                per.append((time.thread_time() - t) * 1e3)
            print(f"  matcher next_frame(){' + cleanup' if cleanup else ''}: {stats_ms(per)}; "
                  f"{len(mm.transitions) / (mm.frames_emitted / g.fps):.2f} transitions/s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
