"""Scale benchmark (issues #9, #16): the candidates-first database build on synthetic data at 20 k / 50 k / 100 k
frames, single process vs a dask LocalCluster (`local:2`), optionally vs the torch kernel on a GPU; pairs/s, CPU ns
per pair (process CPU time / pairs, all processes of the build: meaningful on a loaded machine), the share of the
Gram GEMM floor, peak RSS per process, the fitted exponent of time against frames, and a projection to 1 M frames.

Synthetic data: the shared games105 clips at 30 fps, tiled until the frame count is reached. Every copy gets its
own random yaw and ground offset (which the alignment removes), a constant 1 cm Gaussian offset per joint and a 2 %
momentum scale (which it does not): copies differ, yet each stays as smooth in time as the recorded motion, so the
density of local minima (the candidate tables) stays that of real data.

Each measurement runs in a fresh subprocess so peak RSS is its own; a sampling thread reads the RSS of the process
(and of every dask worker) every 50 ms.

    python bench/scale.py                        # 20k, 50k, 100k × single, local:2
    python bench/scale.py --frames 10000 20000 --modes single local:2 cuda
    python bench/scale.py --modes single cuda       # when a GPU is lent
    python bench/scale.py --json out.json
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
SHARED = ROOT.parent / "shared" / "data" / "bvh" / "games105"
MB = 1024.0 * 1024.0
# --caps report: the top of the report's threshold grids (pc 0.03 m², lin 100 kg·m/s, ang 15 kg·m²/s) instead of
# mgcore.database.distance.DEFAULT_CAPS; --caps tight: the low end of those grids. Fewer candidates, the same kernel
# work: at 100 k frames the default caps keep ~1.2e8 candidates (~8 GB, ~3× that while merging), more than this machine
# has.
CAPS = {"default": None, "report": {"D": 0.03, "lin": 100.0, "ang": 15.0},
        "tight": {"D": 0.005, "lin": 20.0, "ang": 3.0}}


def synthetic(n_frames: int, seed: int = 0):
    """(positions [N, P, 3] m, weights [P], clip_ranges [C, 2], window, linear [N, 3], angular [N, 3]) and the
    keyword arguments force, torque [N, 3] (rotated and scaled with their copy like the momenta)."""
    from mgcore.database.distance import default_window
    from mgcore.motion.dataset import load_motions
    from mgcore.physics.body import build_body, compute_momentum

    group = load_motions(SHARED, fps=30).groups[0]
    momentum = compute_momentum(group, build_body(group.skeleton))
    base = group.world_pos_m[:, group.joint_mask]
    f = base.shape[0]
    copies = -(-n_frames // f)
    rng = np.random.default_rng(seed)
    yaw = rng.uniform(-np.pi, np.pi, copies)
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.zeros((copies, 3, 3))
    rot[:, 0, 0], rot[:, 0, 2], rot[:, 1, 1], rot[:, 2, 0], rot[:, 2, 2] = c, s, 1.0, -s, c
    shift = np.zeros((copies, 3))
    shift[:, [0, 2]] = rng.uniform(-5.0, 5.0, (copies, 2))
    pos = np.einsum("cij,fpj->cfpi", rot, base) + shift[:, None, None, :]
    pos += rng.normal(0.0, 0.01, (copies, 1, base.shape[1], 3))  # per copy and joint: another actor's proportions

    def momenta(v):  # rotated with the copy, scaled by the copy's mass ratio
        return np.einsum("cij,fj->cfi", rot, v) * rng.normal(1.0, 0.02, (copies, 1, 1))

    lin, ang = momenta(momentum.linear), momenta(momentum.angular)
    force, torque = momenta(momentum.grf_n), momenta(momentum.torque_n_m)
    ranges = (group.clip_ranges[None, :, :] + f * np.arange(copies)[:, None, None]).reshape(-1, 2)
    ranges = ranges[ranges[:, 0] < n_frames]
    ranges[-1, 1] = n_frames
    return ((pos.reshape(-1, base.shape[1], 3)[:n_frames], np.ones(base.shape[1]), ranges,
             default_window(group.fps), lin.reshape(-1, 3)[:n_frames], ang.reshape(-1, 3)[:n_frames]),
            {"force": force.reshape(-1, 3)[:n_frames], "torque": torque.reshape(-1, 3)[:n_frames]})


def cpu_seconds(pids: list[int]) -> float:
    """User + system CPU seconds so far of the processes `pids` (this one and any Dask workers)."""
    import psutil

    total = 0.0
    for pid in pids:
        t = psutil.Process(pid).cpu_times()
        total += t.user + t.system
    return total


def gram_share(arrays, kwargs) -> dict:
    """CPU time of one full tile's Gram GEMMs (the floor of this design: 2·(5P+5) float64 flops per pair), computed
    as the build computes them (per row chunk, on the workspace's threads, single-threaded BLAS), against the whole
    tile's streaming candidate pass, in this process."""
    from mgcore.database import distance, tiling

    inp = distance.prepare_kernel(*arrays, **kwargs)
    plan = tiling.plan_tiles(inp.n_frames, inp.window)
    tile = plan.tiles[min(1, len(plan.tiles) - 1)]
    ws = distance.Workspace(inp.window)
    k = inp.window
    distance.block_candidates(inp, tile.rows, tile.cols, workspace=ws)
    c0 = time.process_time()
    distance.block_candidates(inp, tile.rows, tile.cols, workspace=ws)
    c1 = time.process_time()
    (h0, h1), (g0, g1) = tile.computed_rows, tile.computed_cols
    lo, hi = tile.rows[0] - h0, tile.rows[1] - h0
    jobs = [(h0 + max(max(a0, lo) - 1, 0), h0 + min(min(a1, hi) + 1, h1 - h0))
            for a0, a1 in tiling.row_chunks(h1 - h0, k) if max(a0, lo) < min(a1, hi)]

    def run(job):
        r0, r1 = job
        grams = ws.thread_grams(r1 - r0 + k - 1, g1 - g0 + k - 1)
        ar, bc = slice(r0, r1 + k - 1), slice(g0, g1 + k - 1)
        np.matmul(inp.a_xz[ar], inp.b_xz[bc].T, out=grams[0])
        np.matmul(inp.a_xz[ar], inp.b_zx[bc].T, out=grams[1])
        np.matmul(inp.a_y[ar], inp.b_y[bc].T, out=grams[2])

    c2 = time.process_time()
    ws.map(run, jobs)
    c3 = time.process_time()
    ws.close()
    return {"tile_pairs": tile.n_pairs, "tile_cpu_ns_per_pair": (c1 - c0) / tile.n_pairs * 1e9,
            "gram_cpu_ns_per_pair": (c3 - c2) / tile.n_pairs * 1e9, "gram_share": (c3 - c2) / max(c1 - c0, 1e-9)}


class PeakRSS:
    """Samples the resident set size of some processes every `period_s`; `.peak_mb` per pid."""

    def __init__(self, pids: list[int], period_s: float = 0.05):
        import psutil

        self.procs = {pid: psutil.Process(pid) for pid in pids}
        self.peak = dict.fromkeys(pids, 0)
        self.period_s = period_s
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        while not self._stop.is_set():
            for pid, proc in self.procs.items():
                try:
                    self.peak[pid] = max(self.peak[pid], proc.memory_info().rss)
                except Exception:  # a worker restarting: skip the sample
                    pass
            self._stop.wait(self.period_s)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()

    @property
    def peak_mb(self) -> dict[int, float]:
        return {pid: v / MB for pid, v in self.peak.items()}


def measure(n_frames: int, mode: str, worker_threads: str, caps_name: str = "default") -> dict:
    """One build in this process: mode "single", "local:N" or a torch device ("cuda", "torch-cpu")."""
    import numba as nb

    from mgcore.database import distance

    arrays, extra = synthetic(n_frames)
    warm, warm_extra = synthetic(2000, seed=1)
    caps = CAPS[caps_name]
    result = {"frames": n_frames, "mode": mode, "pairs": n_frames * n_frames, "numba_threads": nb.get_num_threads(),
              "caps": caps_name, "load_avg": os.getloadavg()}
    pids = [os.getpid()]
    if mode == "single":
        distance.build_from_arrays(*warm, **warm_extra)  # compile and fault in outside the timing
        with PeakRSS([os.getpid()]) as rss:
            c0 = cpu_seconds(pids)
            t0 = time.perf_counter()
            db = distance.build_from_arrays(*arrays, caps=caps, **extra)
            seconds = time.perf_counter() - t0
            cpu = cpu_seconds(pids) - c0
        result["peak_rss_mb"] = {"client": rss.peak_mb[os.getpid()]}
        result.update(gram_share(arrays, extra))
    elif mode.startswith("local:"):
        from mgcore.database.distributed import build_from_arrays_distributed, dask_client

        threads = (worker_threads if worker_threads in ("client", "auto") else
                   None if worker_threads == "worker" else int(worker_threads))
        result["worker_threads"] = worker_threads
        with dask_client(mode) as client:
            build_from_arrays_distributed(*warm, client=client, threads=threads, **warm_extra)
            workers = list(client.run(os.getpid).values())
            pids = [os.getpid(), *workers]
            with PeakRSS(pids) as rss:
                c0 = cpu_seconds(pids)
                t0 = time.perf_counter()
                db = build_from_arrays_distributed(*arrays, client=client, threads=threads, caps=caps, **extra)
                seconds = time.perf_counter() - t0
                cpu = cpu_seconds(pids) - c0
        peaks = rss.peak_mb
        result["peak_rss_mb"] = {"client": peaks[os.getpid()],
                                 **{f"worker{i}": peaks[p] for i, p in enumerate(workers)}}
    else:
        from mgcore.database.gpu import build_from_arrays_torch, resolve_device

        device = resolve_device(mode)
        import torch

        build_from_arrays_torch(*warm, device=device, **warm_extra)
        if device.startswith("cuda"):
            torch.cuda.synchronize()
            torch.cuda.reset_peak_memory_stats()
        with PeakRSS([os.getpid()]) as rss:
            c0 = cpu_seconds(pids)
            t0 = time.perf_counter()
            db = build_from_arrays_torch(*arrays, device=device, caps=caps, **extra)
            seconds = time.perf_counter() - t0
            cpu = cpu_seconds(pids) - c0
        result["peak_rss_mb"] = {"client": rss.peak_mb[os.getpid()]}
        if device.startswith("cuda"):
            result["peak_gpu_mb"] = torch.cuda.max_memory_allocated() / MB
            result["gpu"] = torch.cuda.get_device_name()
    result.update(seconds=seconds, pairs_per_s=n_frames * n_frames / seconds, cpu_s=cpu,
                  cpu_ns_per_pair=cpu / (n_frames * n_frames) * 1e9,
                  candidates={k: len(v) for k, v in db.candidates.items()})
    return result


def fit_exponent(frames, seconds) -> float:
    """Least-squares slope of log(seconds) against log(frames)."""
    if len(frames) < 2:
        return float("nan")
    return float(np.polyfit(np.log(frames), np.log(seconds), 1)[0])


def report(rows: list[dict], target: float = 1e6) -> str:
    lines = ["| frames | mode | caps | time (s) | pairs/s | CPU ns/pair | Gram share | peak RSS per process (MB) "
             "| candidates (pc / mom) | load avg |",
             "|---:|---|---|---:|---:|---:|---:|---|---:|---:|"]
    for r in rows:
        rss = ", ".join(f"{k} {v:.0f}" for k, v in r["peak_rss_mb"].items())
        if "peak_gpu_mb" in r:
            rss += f", GPU {r['peak_gpu_mb']:.0f}"
        c = r["candidates"]
        share = f"{r['gram_share']:.0%}" if "gram_share" in r else "–"
        lines.append(f"| {r['frames']:,} | {r['mode']} | {r['caps']} | {r['seconds']:.1f} | "
                     f"{r['pairs_per_s'] / 1e6:.1f} M | {r['cpu_ns_per_pair']:.1f} | {share} | {rss} | "
                     f"{c['pointcloud']:,} / {c['momentum']:,} | {r['load_avg'][0]:.1f} |")
    lines.append("")
    by_mode: dict[tuple[str, str], list[dict]] = {}
    for r in rows:
        by_mode.setdefault((r["mode"], r["caps"]), []).append(r)
    for (mode, _), rs in by_mode.items():
        rs = sorted(rs, key=lambda r: r["frames"])
        p = fit_exponent([r["frames"] for r in rs], [r["seconds"] for r in rs])
        last = rs[-1]
        proj = last["seconds"] * (target / last["frames"]) ** 2
        sizes = ", ".join(f"{r['frames']:,}" for r in rs)
        lines.append(f"- {mode}, caps {rs[0]['caps']}: time ∝ frames^{p:.2f} over {sizes} frames; "
                     f"at {target:,.0f} frames (N², from {last['frames']:,}): {proj / 3600:.1f} h on this machine "
                     f"({last['pairs_per_s'] / 1e6:.1f} M pairs/s)")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--frames", type=int, nargs="+", default=[20_000, 50_000, 100_000])
    ap.add_argument("--modes", nargs="+", default=["single", "local:2"],
                    help="single, local:N, cuda, torch-cpu (each size × each mode)")
    ap.add_argument("--worker-threads", default="auto",
                    help="numba threads per dask task: auto (default: a host's cores over its worker threads), client, "
                         "worker, or a number (results are bit-identical for every choice)")
    ap.add_argument("--caps", choices=sorted(CAPS), default="default",
                    help="candidate caps: default (distance.DEFAULT_CAPS), report (the grid tops), tight (see CAPS)")
    ap.add_argument("--json", default=None, help="also write the raw results here")
    ap.add_argument("--one", nargs=2, metavar=("FRAMES", "MODE"), help=argparse.SUPPRESS)  # the subprocess entry
    ap.add_argument("--timeout", type=float, default=3600.0, help="seconds per measurement before it is dropped")
    args = ap.parse_args(argv)
    if args.one:
        print("RESULT " + json.dumps(measure(int(args.one[0]), args.one[1], args.worker_threads, args.caps)))
        return 0
    rows = []
    for n in args.frames:
        for mode in args.modes:
            cmd = [sys.executable, __file__, "--one", str(n), mode, "--worker-threads", args.worker_threads,
                   "--caps", args.caps]
            try:
                proc = subprocess.run(cmd, capture_output=True, text=True, timeout=args.timeout, cwd=ROOT)
            except subprocess.TimeoutExpired:
                print(f"{n} frames, {mode}: over {args.timeout:.0f} s, dropped", flush=True)
                continue
            found = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")]
            if proc.returncode or not found:
                print(f"{n} frames, {mode}: failed\n{proc.stderr[-2000:]}", flush=True)
                continue
            row = json.loads(found[-1][len("RESULT "):])
            rows.append(row)
            print(f"{n:>8,} frames  {mode:<8} {row['seconds']:8.1f} s  {row['pairs_per_s'] / 1e6:7.1f} M pairs/s  "
                  f"{row['cpu_ns_per_pair']:6.1f} ns CPU/pair  peak RSS {row['peak_rss_mb']}", flush=True)
    print()
    print(report(rows))
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2))
    return 0 if rows else 1


if __name__ == "__main__":
    sys.exit(main())
