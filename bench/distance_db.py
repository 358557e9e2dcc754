"""Benchmark of the distance database (issues #3, #16). One run prints, on ../shared/data/bvh/cmu131 at its native
120 fps (every pair evaluated; candidates kept, dense fields on demand):

1. mg's cold build: wall time, pairs/s and CPU ns per pair (process CPU time / pairs: meaningful on a loaded
   machine), default window 40 frames, corresponding-frame momentum; build + save to an empty cache, cached load,
   and the cache entry's size;
2. a naive per-pair reference (Python loop calling the per-pair numpy distance) on a random sample, extrapolated,
   and the ratio;
3. this machine's limits measured in the same run (float64 matmul GFLOP/s, copy bandwidth) and each floor's share of
   the build: the Gram GEMMs (2·(5P+5) float64 flops per pair with the k−1 overhang) at the measured matmul rate,
   their memory traffic (written by BLAS, read by the kernel) at copy bandwidth, and the Gram GEMMs as timed in the
   build's own tiles;
4. peak RSS of the cmu131 build (its own subprocess) and of a synthetic ≥ 50,000-frame build (clips concatenated,
   2 GB budget);
5. mg's time on the 6 GAMES-105 clips at 30 fps (fairmotion's motion graph: 11–20 s on them);
6. first-run latency: `mg build` of the built-in data set in a fresh process with an empty numba cache and an empty
   database cache, with the streaming kernel that `pip install` compiled (what a new user or a fresh CI machine
   pays), and without it (compiled by the first build, loaded by the next), with numba's compile events; and the
   seconds `pip install` spends compiling the kernel.

    python bench/distance_db.py [--data DIR] [--synthetic-frames 50000] [--skip-synthetic] [--skip-first-run] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
DEFAULT_DATA = ROOT.parent / "shared" / "data" / "bvh"


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # KiB on Linux


def load_group(path, fps):
    from mgcore.motion.dataset import load_motions
    from mgcore.physics.body import build_body, compute_momentum

    t0 = time.perf_counter()
    g = load_motions(path, fps=fps).groups[0]
    t1 = time.perf_counter()
    mom = compute_momentum(g, build_body(g.skeleton))
    return g, mom, t1 - t0, time.perf_counter() - t1


def warm_kernel():
    """Load the build's streaming kernel (the installed one, or compiled and saved the first time:
    mgcore.database.aot)."""
    from mgcore.database.distance import build_from_arrays

    t0 = time.perf_counter()
    rng = np.random.default_rng(0)
    pos = rng.normal(size=(64, 4, 3))
    build_from_arrays(pos, np.ones(4), [[0, 64]], 4, pos[:, 0], pos[:, 1], block=16)
    return time.perf_counter() - t0


def gram_seconds(g, mom, db) -> float:
    """CPU seconds of the build's own Gram GEMMs, timed alone: every tile's row chunks, each with its k−1 overhang
    and one-row halo, on the workspace's worker threads with single-threaded BLAS, as `distance.block_candidates`
    computes them."""
    from mgcore.database import distance, tiling

    inp = db.kernel_inputs()
    plan = tiling.plan_tiles(inp.n_frames, inp.window)
    ws = distance.Workspace(inp.window)
    k = inp.window
    jobs = []
    for tile in plan.tiles:
        (h0, h1), (g0, g1) = tile.computed_rows, tile.computed_cols
        lo, hi = tile.rows[0] - h0, tile.rows[1] - h0
        for a0, a1 in tiling.row_chunks(h1 - h0, k):
            c0, c1 = max(a0, lo), min(a1, hi)
            if c0 < c1:
                jobs.append((h0 + max(c0 - 1, 0), h0 + min(c1 + 1, h1 - h0), g0, g1))

    def run(job):
        r0, r1, g0, g1 = job
        grams = ws.thread_grams(r1 - r0 + k - 1, g1 - g0 + k - 1)
        ar, bc = slice(r0, r1 + k - 1), slice(g0, g1 + k - 1)
        np.matmul(inp.a_xz[ar], inp.b_xz[bc].T, out=grams[0])
        np.matmul(inp.a_xz[ar], inp.b_zx[bc].T, out=grams[1])
        np.matmul(inp.a_y[ar], inp.b_y[bc].T, out=grams[2])

    ws.map(run, jobs[:1])  # threads and buffers, outside the timing
    c0 = time.process_time()
    ws.map(run, jobs)
    seconds = time.process_time() - c0
    ws.close()
    return seconds


# ----------------------------------------------------------------------------------------------------------------
# Cases run in their own process (clean peak RSS)


def case_cmu131(data: Path) -> dict:
    from mgcore.database.cache import load_or_build
    from mgcore.database.distance import build_database

    g, mom, load_s, mom_s = load_group(data / "cmu131", 0)
    kernel_load_s = warm_kernel()
    rss_before = peak_rss_mb()
    times, cpu = [], []
    db = None
    for _ in range(3):  # cold each time: a fresh database, nothing cached; best of 3 on a shared machine
        db = None
        c0, t0 = time.process_time(), time.perf_counter()
        db = build_database(g, mom)
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        _, info = load_or_build([g], cache_dir=tmp, momenta=[mom])
        cold_cached_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        _, info2 = load_or_build([g], cache_dir=tmp)
        warm_s = time.perf_counter() - t0
        cache_bytes = sum(p.stat().st_size for p in Path(tmp).iterdir())
    best = int(np.argmin(times))
    return {"frames": g.n_frames, "fps": g.fps, "window": db.window, "pairs": db.n_pairs, "mode": db.mode,
            "momentum_pairing": db.momentum_pairing,
            "build_s": times[best], "build_s_all": times, "build_cpu_s": cpu[best],
            "pairs_per_s": db.n_pairs / times[best], "cpu_ns_per_pair": cpu[best] / db.n_pairs * 1e9,
            "gram_cpu_s": gram_seconds(g, mom, db), "points": int(g.joint_mask.sum()),
            "candidates": {k: len(t) for k, t in db.candidates.items()},
            "load_s": load_s, "momentum_s": mom_s, "kernel_load_s": kernel_load_s,
            "build_and_save_s": cold_cached_s, "cached_load_s": warm_s, "cached": info2["cached"],
            "cache_bytes": cache_bytes, "load_avg": os.getloadavg(),
            "rss_before_build_mb": rss_before, "peak_rss_mb": peak_rss_mb()}


def case_synthetic(data: Path, frames: int) -> dict:
    from mgcore.database import tiling
    from mgcore.database.distance import build_from_arrays, default_window

    g, mom, _, _ = load_group(data / "cmu131", 30)
    reps = -(-frames // g.n_frames)
    pos = g.world_pos_m[:, g.joint_mask]
    n = reps * g.n_frames
    big_pos = np.concatenate([pos] * reps)
    lengths = np.tile(g.clip_ranges[:, 1] - g.clip_ranges[:, 0], reps)
    stops = np.cumsum(lengths)
    ranges = np.stack([stops - lengths, stops], axis=1)
    k = default_window(g.fps)
    budget = 2e9
    block = tiling.plan_tiles(n, k, budget).tile
    warm_kernel()
    c0, t0 = time.process_time(), time.perf_counter()
    db = build_from_arrays(big_pos, np.ones(pos.shape[1]), ranges, k, np.concatenate([mom.linear] * reps),
                           np.concatenate([mom.angular] * reps), force=np.concatenate([mom.grf_n] * reps),
                           torque=np.concatenate([mom.torque_n_m] * reps), max_memory_bytes=budget)
    seconds = time.perf_counter() - t0
    cpu = time.process_time() - c0
    return {"frames": n, "clips": int(len(lengths)), "fps": g.fps, "window": k, "pairs": n * n, "mode": db.mode,
            "block": block, "budget_bytes": budget, "seconds": seconds, "pairs_per_s": n * n / seconds,
            "cpu_ns_per_pair": cpu / (n * n) * 1e9,
            "candidates": {kk: len(t) for kk, t in db.candidates.items()}, "peak_rss_mb": peak_rss_mb()}


# `mg build` with numba's compile events recorded: {function: CPU seconds of its compile (its thread), nested
# compiles included} written as JSON to argv[1]; argv[2] the folder of the installed kernel ("" = the package's,
# `mgcore.database.distance.AOT_INSTALLED`); the rest of argv goes to mg.
_COMPILE_PROBE = """
import json, sys, time
from numba.core import event
times, stack = {}, []
class Probe(event.Listener):
    def on_start(self, e):
        stack.append(time.thread_time())
    def on_end(self, e):
        name = e.data["dispatcher"].py_func.__module__ + "." + e.data["dispatcher"].py_func.__qualname__
        times[name] = times.get(name, 0.0) + time.thread_time() - stack.pop()
event.register("numba:compile", Probe())
from mgcore.database import distance
from mgcore.cli import main
log = sys.argv[1]
distance.AOT_INSTALLED = sys.argv[2] or distance.AOT_INSTALLED
rc = main(sys.argv[3:])
open(log, "w").write(json.dumps(times))
sys.exit(rc)
"""


def first_run() -> dict:
    """`mg build` of the built-in data set in fresh processes, each with an empty database cache:
    - `installed_kernel_s`: a fresh install (the streaming kernel `pip install` compiled, mgcore/database/_aot/) with an
    empty
      numba cache: what a new user or a fresh CI machine pays;
    - `no_installed_kernel_s`: the same without the installed kernel (an install that could not compile it): the
      first build compiles it (`compile_cpu_s`: CPU seconds of each mgcore kernel's numba compile, nested compiles
      included) and saves it beside numba's cache; `saved_kernel_s`: the next build, which loads the saved one;
    - `install_compile_s`: what `pip install` spends compiling the kernel (`distance.compile_stream_kernel`, a fresh
      process)."""
    from mgcore.database import distance

    out = {"installed_kernel_current": distance.installed_stream_kernel() is not None}
    with tempfile.TemporaryDirectory() as empty, tempfile.TemporaryDirectory() as numba_dir:
        cases = (("installed_kernel_s", "", empty), ("no_installed_kernel_s", empty, numba_dir),
                 ("saved_kernel_s", empty, numba_dir))
        for name, folder, numba_cache in cases:
            with tempfile.TemporaryDirectory() as cache_dir, tempfile.TemporaryDirectory() as fresh_numba:
                env = {**os.environ, "NUMBA_CACHE_DIR": fresh_numba if name == "installed_kernel_s" else numba_cache,
                       "MG_CACHE_DIR": cache_dir}
                log = Path(cache_dir) / "compile.json"
                t0 = time.perf_counter()
                proc = subprocess.run([sys.executable, "-c", _COMPILE_PROBE, str(log), folder, "build", "--json"],
                                      env=env, cwd=ROOT, capture_output=True, text=True, check=True)
                out[name] = time.perf_counter() - t0
                info = json.loads(proc.stdout)
                out["pairs"] = info["pairs"]
                out[name.replace("_s", "_build_s")] = info["seconds"]
                times = json.loads(log.read_text())
                out[name.replace("_s", "_compile_cpu_s")] = {k.split(".")[-1]: round(v, 3)
                                                             for k, v in times.items() if k.startswith("mgcore.")}
        with tempfile.TemporaryDirectory() as folder, tempfile.TemporaryDirectory() as numba_cache:
            code = "import sys; from mgcore.database import distance; distance.compile_stream_kernel(sys.argv[1])"
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-c", code, folder], env={**os.environ, "NUMBA_CACHE_DIR": numba_cache},
                           cwd=ROOT, check=True)
            out["install_compile_s"] = time.perf_counter() - t0
    out["load_avg"] = os.getloadavg()
    return out


def run_case(args_list: list[str]) -> dict:
    out = subprocess.run([sys.executable, __file__, *args_list], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


# ----------------------------------------------------------------------------------------------------------------
# Naive reference and machine limits (in the parent process)


def naive_per_pair(data: Path, sample: int) -> dict:
    """A Python loop over pairs calling the per-pair numpy distance (mgcore.database.distance.pair_distance)."""
    from mgcore.database.distance import default_window, pair_distance

    g, mom, _, _ = load_group(data / "cmu131", 0)
    pos = g.world_pos_m[:, g.joint_mask]
    w = np.ones(pos.shape[1])
    k = default_window(g.fps)
    rng = np.random.default_rng(0)
    pairs = rng.integers(0, g.n_frames, size=(sample, 2))
    t0 = time.perf_counter()
    n_valid = 0
    for i, j in pairs:
        n_valid += pair_distance(pos, w, g.clip_ranges, k, mom.linear, mom.angular, int(i), int(j)) is not None
    per_pair = (time.perf_counter() - t0) / sample
    return {"sample": sample, "valid_in_sample": n_valid, "s_per_pair": per_pair,
            "extrapolated_s": per_pair * g.n_frames ** 2, "pairs": g.n_frames ** 2}


def machine_limits() -> dict:
    def best(f, n=3):
        ts = []
        for _ in range(n):
            t0 = time.perf_counter()
            f()
            ts.append(time.perf_counter() - t0)
        return min(ts)

    m = 2048
    a = np.random.default_rng(0).random((m, m), dtype=np.float32)
    b = np.random.default_rng(1).random((m, m), dtype=np.float32)
    c = a @ b
    t32 = best(lambda: np.matmul(a, b, out=c))
    a64, b64 = a.astype(np.float64), b.astype(np.float64)
    c64 = a64 @ b64
    t64 = best(lambda: np.matmul(a64, b64, out=c64))
    nbytes = 512 * 2**20
    src = np.ones(nbytes // 8)
    dst = np.zeros_like(src)  # pre-touched
    tcopy = best(lambda: np.copyto(dst, src))
    dst = None

    def fresh():
        x = np.empty(nbytes // 2 // 4, np.float32)  # 256 MiB never touched
        x.fill(1.0)

    tfresh = best(fresh)
    # The same in a brand-new process: pages the VM never handed out before are much slower to fault in.
    code = ("import numpy as np, time; t = time.perf_counter(); x = np.empty(2**26, np.float32); x.fill(1.0); "
            "print(time.perf_counter() - t)")
    tnew = min(float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                    check=True).stdout) for _ in range(3))
    return {"threads": os.cpu_count(), "load_avg": os.getloadavg(),
            "matmul_f32_gflops": 2 * m**3 / t32 / 1e9, "matmul_f64_gflops": 2 * m**3 / t64 / 1e9,
            "copy_gb_s": 2 * nbytes / tcopy / 1e9, "first_touch_write_gb_s": (nbytes // 2) / tfresh / 1e9,
            "new_process_first_touch_gb_s": 2**28 / tnew / 1e9}


def games105(data: Path) -> dict:
    from mgcore.database.distance import build_database

    warm_kernel()
    t0 = time.perf_counter()
    g, mom, load_s, mom_s = load_group(data / "games105", 30)
    t1 = time.perf_counter()
    db = build_database(g, mom)
    t2 = time.perf_counter()
    return {"clips": g.n_clips, "frames": g.n_frames, "fps": g.fps, "pairs": db.n_pairs, "load_s": load_s,
            "momentum_s": mom_s, "build_s": t2 - t1, "total_s": t2 - t0,
            "candidates": {k: len(t) for k, t in db.candidates.items()}}


def analyse(cmu: dict, lim: dict) -> dict:
    """Each floor of the candidates-first build against the build: the work it must do, at the machine's rates."""
    from mgcore.database import tiling

    n, k, p = cmu["frames"], cmu["window"], cmu["points"]
    pairs = cmu["pairs"]
    plan = tiling.plan_tiles(n, k)
    # Three float64 Gram products per tile: K = 2P+2, 2P+2, P+1, over the computed block with its k−1 overhang.
    cells = sum((t.computed_shape[0] + k - 1) * (t.computed_shape[1] + k - 1) for t in plan.tiles)
    gemm_flops = 2.0 * cells * (2 * (2 * p + 2) + (p + 1))
    gram_bytes = 2 * 24.0 * cells  # written by BLAS, read once by the streaming kernel (float64 ×3)
    t = cmu["build_s"]
    t_flops = gemm_flops / (lim["matmul_f64_gflops"] * 1e9)
    t_copy = gram_bytes / (lim["copy_gb_s"] * 1e9)
    cpu = cmu["build_cpu_s"]
    return {"gemm_gflop": gemm_flops / 1e9, "min_s_at_f64_matmul": t_flops, "min_s_copy_bandwidth": t_copy,
            "share_gemm_at_peak": t_flops / t, "share_gram_traffic": t_copy / t,
            "share_gram_as_built": cmu["gram_cpu_s"] / cpu, "cpu_per_pair_ns": cpu / pairs * 1e9,
            "gram_cpu_per_pair_ns": cmu["gram_cpu_s"] / pairs * 1e9,
            "stream_cpu_per_pair_ns": (cpu - cmu["gram_cpu_s"]) / pairs * 1e9,
            "achieved_gflops": gemm_flops / t / 1e9}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA)
    ap.add_argument("--synthetic-frames", type=int, default=50_000)
    ap.add_argument("--skip-synthetic", action="store_true")
    ap.add_argument("--skip-first-run", action="store_true")
    ap.add_argument("--naive-sample", type=int, default=1000)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--case", choices=("cmu131", "synthetic"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.case == "cmu131":
        print(json.dumps(case_cmu131(args.data)))
        return 0
    if args.case == "synthetic":
        print(json.dumps(case_synthetic(args.data, args.synthetic_frames)))
        return 0
    if not (args.data / "cmu131").is_dir():
        print(f"no data at {args.data}", file=sys.stderr)
        return 2
    res = {"cmu131": run_case(["--case", "cmu131", "--data", str(args.data)])}
    res["naive"] = naive_per_pair(args.data, args.naive_sample)
    res["limits"] = machine_limits()
    res["analysis"] = analyse(res["cmu131"], res["limits"])
    res["games105"] = games105(args.data)
    if not args.skip_synthetic:
        res["synthetic"] = run_case(["--case", "synthetic", "--data", str(args.data),
                                     "--synthetic-frames", str(args.synthetic_frames)])
    if not args.skip_first_run:
        res["first_run"] = first_run()
    if args.json:
        print(json.dumps(res, indent=1))
        return 0
    c, nv, lim, an, gm = res["cmu131"], res["naive"], res["limits"], res["analysis"], res["games105"]
    print(f"machine: {lim['threads']} cores, load average {', '.join(f'{x:.1f}' for x in lim['load_avg'])}"
          + (" (LOADED: timings are not idle-machine numbers)" if lim["load_avg"][0] > 1.0 else ""))
    runs = [round(x, 3) for x in c["build_s_all"]]
    print(f"1. cmu131 at {c['fps']:.0f} fps: {c['frames']} frames, {c['pairs']:,} ordered pairs, window {c['window']}, "
          f"{c['momentum_pairing']} momentum: cold build {c['build_s']:.3f} s (of {runs}), "
          f"{c['pairs_per_s'] / 1e6:.1f} M pairs/s, {c['cpu_ns_per_pair']:.1f} ns CPU/pair; "
          f"candidates {c['candidates']}")
    print(f"   (not in the build: load {c['load_s']:.2f} s, momentum {c['momentum_s']:.2f} s, kernel load "
          f"{c['kernel_load_s']:.2f} s; build + save to an empty cache {c['build_and_save_s']:.2f} s, then a cached "
          f"load {c['cached_load_s']:.2f} s; cache entry {c['cache_bytes'] / 1e6:.1f} MB)")
    ratio = nv["extrapolated_s"] / c["build_s"]
    print(f"2. naive per-pair loop: {nv['s_per_pair'] * 1e6:.1f} us/pair on {nv['sample']} random pairs → "
          f"{nv['extrapolated_s']:.0f} s for all pairs; mg is {ratio:,.0f}x faster")
    print(f"3. limits: float64 matmul {lim['matmul_f64_gflops']:.1f} GFLOP/s (float32 {lim['matmul_f32_gflops']:.1f}), "
          f"copy {lim['copy_gb_s']:.2f} GB/s")
    print(f"   floors: Gram GEMMs {an['gemm_gflop']:.1f} GFLOP → {an['min_s_at_f64_matmul']:.3f} s at peak matmul "
          f"({an['share_gemm_at_peak']:.0%} of the build); Gram traffic {an['min_s_copy_bandwidth']:.3f} s "
          f"({an['share_gram_traffic']:.0%}); the build's own Grams: {an['gram_cpu_per_pair_ns']:.1f} ns CPU/pair "
          f"({an['share_gram_as_built']:.0%} of its CPU), the streaming pass {an['stream_cpu_per_pair_ns']:.1f} ns")
    print(f"4. peak RSS, cmu131 build: {c['peak_rss_mb']:.0f} MB (before the build: {c['rss_before_build_mb']:.0f} MB)")
    if "synthetic" in res:
        s = res["synthetic"]
        print(f"   synthetic: {s['frames']:,} frames ({s['clips']} clips at {s['fps']:.0f} fps), {s['pairs']:,} pairs, "
              f"budget {s['budget_bytes'] / 1e9:.1f} GB: {s['seconds']:.1f} s ({s['pairs_per_s'] / 1e6:.1f} M pairs/s, "
              f"{s['cpu_ns_per_pair']:.1f} ns CPU/pair), peak RSS {s['peak_rss_mb']:.0f} MB, "
              f"candidates {s['candidates']}")
    print(f"5. GAMES-105, {gm['clips']} clips, {gm['frames']} frames at {gm['fps']:.0f} fps: "
          f"build {gm['build_s']:.3f} s, with load and momentum {gm['total_s']:.2f} s "
          "(fairmotion's motion graph: 11-20 s)")
    if "first_run" in res:
        f = res["first_run"]
        print(f"6. first run, `mg build` of the built-in set ({f['pairs']:,} pairs) in a fresh process, empty numba "
              f"and database caches: fresh install {f['installed_kernel_s']:.2f} s (installed kernel current: "
              f"{f['installed_kernel_current']}, numba compiles {f['installed_kernel_compile_cpu_s']}); without the "
              f"installed kernel {f['no_installed_kernel_s']:.2f} s (numba compile CPU s per kernel "
              f"{f['no_installed_kernel_compile_cpu_s']}), the next build with the kernel it saved "
              f"{f['saved_kernel_s']:.2f} s; `pip install` compiles the kernel in {f['install_compile_s']:.1f} s "
              f"(load average {f['load_avg'][0]:.1f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
