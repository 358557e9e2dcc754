"""Physics across frame rates and under capture noise (issue 22, METHOD.md §8 and §11).

Sections (all on ../shared/data/bvh):
- `rates`: every cmu-walks, games105 and cmu131 clip at 30, 60 and its native fps: mean |p|, mean |L|, peak and
  minimum vertical GRF (body weights), mean vertical GRF / M·g; the spread across rates against the targets (|p|, |L|
  within 5 %, GRF peak within 10 %; cmu-walks peaks within 1.0-1.7 M·g, no walking frame below zero).
- `shift`: how much the filter moves the 30 fps momenta (mean |p|, |L| against --filter-hz 0).
- `runs`: games105 run_forward (a run) with the filter off, at the default and at other cutoffs.
- `jitter`: ±0.3° uniform jitter on every rotation channel (copies in a temp folder), cmu-walks at 120 fps: |L| and
  GRF peak against the clean clip; momentum candidates of four clips (07_01-07_04) against the clean ones.
- `cache`: the 21,840-frame set (cmu-walks, five jittered copies of each clip, native rate) against five exact
  copies: cache size, candidates, build seconds per pair.

Usage: python bench/physics.py [--filter-hz 6] [--sections rates shift runs jitter cache]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from mgcore.motion.dataset import load_motions  # noqa: E402
from mgcore.motion.jitter import write_jittered  # noqa: E402
from mgcore.physics.body import GRAVITY_M_S2, build_body, compute_momentum  # noqa: E402

SHARED = Path(os.environ.get("MG_SHARED_BVH") or Path(__file__).resolve().parents[2] / "shared" / "data" / "bvh")
SETS = ("cmu-walks", "games105", "cmu131")
WALKS = "cmu-walks"


def clip_stats(path: Path, fps: float, filter_hz) -> dict:
    """Momentum and GRF numbers of one clip loaded alone at `fps` (0: native)."""
    g = load_motions(path, fps=fps, filter_hz=filter_hz).groups[0]
    body = build_body(g.skeleton)
    m = compute_momentum(g, body)
    bw = body.total_mass_kg * -GRAVITY_M_S2[1]
    grf = m.grf_n[:, 1] / bw
    return {"fps": g.fps, "p": float(np.linalg.norm(m.linear, axis=1).mean()),
            "L": float(np.linalg.norm(m.angular, axis=1).mean()), "peak": float(grf.max()), "min": float(grf.min()),
            "below0": float((grf < 0).mean()), "mean_bw": float(grf.mean()), "frames": g.n_frames,
            "cutoff_hz": float(g.filter_cutoff_hz[0])}


def spread(values) -> float:
    """(max − min) / min over rates, as a fraction."""
    v = np.asarray(values, dtype=float)
    return float((v.max() - v.min()) / max(v.min(), 1e-12))


def section_rates(filter_hz) -> dict:
    out = {}
    print(f"## rates (--filter-hz {filter_hz})")
    print(f"{'clip':32s} {'fps':>5s} {'|p|':>7s} {'|L|':>6s} {'peak':>5s} {'min':>6s} {'<0 %':>5s} {'meanF/Mg':>8s}")
    for s in SETS:
        for f in sorted((SHARED / s).glob("*.bvh")):
            rows = [clip_stats(f, fps, filter_hz) for fps in (30.0, 60.0, 0.0)]
            name = f"{s}/{f.stem}"
            for r in rows:
                print(f"{name:32s} {r['fps']:5.0f} {r['p']:7.2f} {r['L']:6.3f} {r['peak']:5.2f} {r['min']:6.2f} "
                      f"{100 * r['below0']:5.1f} {r['mean_bw']:8.4f}")
            sp = {k: spread([r[k] for r in rows]) for k in ("p", "L", "peak")}
            print(f"{'':32s} spread |p| {100 * sp['p']:.1f} %, |L| {100 * sp['L']:.1f} %, "
                  f"peak {100 * sp['peak']:.1f} %")
            out[name] = {"rows": rows, "spread": sp}
    worst = {k: max(v["spread"][k] for v in out.values()) for k in ("p", "L", "peak")}
    out["worst_spread"] = worst
    walks = [r for n, v in out.items() if n.startswith(WALKS + "/") for r in v["rows"]]
    print(f"worst spread: |p| {100 * worst['p']:.1f} % (target 5), |L| {100 * worst['L']:.1f} % (5), "
          f"GRF peak {100 * worst['peak']:.1f} % (10)")
    print(f"cmu-walks peaks {min(r['peak'] for r in walks):.2f}-{max(r['peak'] for r in walks):.2f} M·g (1.0-1.7), "
          f"lowest frame {min(r['min'] for r in walks):.2f} M·g (>= 0)")
    # Mean vertical GRF over all frames of a set (per clip it is M·g + Δp_y / T: a short clip may start falling and
    # end rising, which no filter changes).
    for s in SETS:
        means = []
        for k in range(3):  # 30, 60, native
            rows = [v["rows"][k] for n, v in out.items() if n.startswith(s + "/")]
            means.append(sum(r["mean_bw"] * r["frames"] for r in rows) / sum(r["frames"] for r in rows))
        out[f"mean_grf/{s}"] = means
        print(f"{s}: mean vertical GRF / M·g over all frames at 30/60/native fps: "
              + " / ".join(f"{m:.4f}" for m in means) + " (within 0.99-1.01)")
    return out


def section_shift(filter_hz) -> dict:
    """The filter's effect on the 30 fps momenta, clip by clip (the report's thresholds live at 30 fps)."""
    print(f"## shift of the 30 fps momenta, --filter-hz {filter_hz} against 0")
    out = {}
    for s in SETS:
        for f in sorted((SHARED / s).glob("*.bvh")):
            on, off = clip_stats(f, 30.0, filter_hz), clip_stats(f, 30.0, 0)
            out[f"{s}/{f.stem}"] = {k: on[k] / off[k] - 1.0 for k in ("p", "L", "peak")}
    for k, label in (("p", "mean |p|"), ("L", "mean |L|"), ("peak", "GRF peak")):
        v = np.array([d[k] for d in out.values()])
        print(f"{label}: {100 * v.min():+.1f} % to {100 * v.max():+.1f} % (median {100 * np.median(v):+.1f} %)")
    for s in SETS:  # the momentum candidates the report's thresholds choose from, at 30 fps
        (on, _), (off, _) = momentum_candidates(SHARED / s, filter_hz, 30), momentum_candidates(SHARED / s, 0, 30)
        out[f"candidates/{s}"] = {"on": on, "off": off}
        print(f"{s} at 30 fps: {off:,} momentum candidates unfiltered, {on:,} filtered ({on / max(off, 1) - 1:+.1%})")
    return out


def section_runs(filter_hz) -> dict:
    """A run (games105 run_forward, 60 fps) and a walk with the filter off, at the default and at other cutoffs."""
    print("## a run and a walk across cutoffs (30 fps | native)")
    out = {}
    for name in ("games105/run_forward", "cmu-walks/07_01"):
        for fh in ("0", "4", "6", "8", "10", "12", "auto"):
            rows = [clip_stats(SHARED / f"{name}.bvh", fps, fh) for fps in (30.0, 0.0)]
            out[f"{name}@{fh}"] = rows
            print(f"{name:22s} {fh:>4s} Hz " + " | ".join(
                f"{r['fps']:.0f} fps: |p| {r['p']:.1f} |L| {r['L']:.3f} peak {r['peak']:.2f} min {r['min']:.2f} "
                f"<0 {100 * r['below0']:.1f} % (cutoff {r['cutoff_hz']:.1f})" for r in rows))
    return out


def jittered_folder(dst: Path, sources: list[Path], copies: int, amplitude_deg: float) -> Path:
    """`copies` copies of each source in `dst`: jittered by ±amplitude_deg (seeded per copy), or exact when 0."""
    dst.mkdir(parents=True, exist_ok=True)
    for f in sources:
        for k in range(copies):
            out = dst / f"{f.stem}_{k}.bvh"
            if amplitude_deg > 0:
                write_jittered(f, out, amplitude_deg, seed=1000 * k + int(f.stem.replace("_", "")))
            else:
                shutil.copyfile(f, out)
    return dst


def momentum_candidates(folder: Path, filter_hz, fps: float = 0.0) -> tuple[int, float]:
    """(momentum candidates, build seconds) of the folder's database (its largest group) at `fps` (0: native)."""
    from mgcore.database.distance import build_database

    g = load_motions(folder, fps=fps, filter_hz=filter_hz).select_group(None)
    m = compute_momentum(g, build_body(g.skeleton))
    t0 = time.perf_counter()
    db = build_database(g, m)
    return len(db.candidates["momentum"]), time.perf_counter() - t0


def section_jitter(filter_hz, amplitude_deg: float = 0.3) -> dict:
    print(f"## ±{amplitude_deg}° jitter on every rotation channel, cmu-walks at 120 fps (--filter-hz {filter_hz})")
    out = {"clips": {}}
    walks = sorted((SHARED / WALKS).glob("*.bvh"))
    with tempfile.TemporaryDirectory() as tmp:
        noisy = jittered_folder(Path(tmp) / "noisy", walks, 1, amplitude_deg)
        for f in walks:
            clean, jit = clip_stats(f, 0.0, filter_hz), clip_stats(noisy / f"{f.stem}_0.bvh", 0.0, filter_hz)
            d = {k: jit[k] / clean[k] - 1.0 for k in ("L", "peak")}
            out["clips"][f.stem] = {"clean": clean, "jittered": jit, "change": d}
            print(f"{f.stem}: |L| {clean['L']:.3f} -> {jit['L']:.3f} ({100 * d['L']:+.1f} %), GRF peak "
                  f"{clean['peak']:.2f} -> {jit['peak']:.2f} ({100 * d['peak']:+.1f} %)")
        four = Path(tmp) / "four-clean"
        four.mkdir()
        for f in walks[:4]:
            shutil.copyfile(f, four / f.name)
        n_clean, _ = momentum_candidates(four, filter_hz)
        four_noisy = Path(tmp) / "four-noisy"
        four_noisy.mkdir()
        for f in walks[:4]:
            shutil.copyfile(noisy / f"{f.stem}_0.bvh", four_noisy / f.name)
        n_noisy, _ = momentum_candidates(four_noisy, filter_hz)
    worst = {k: max(abs(v["change"][k]) for v in out["clips"].values()) for k in ("L", "peak")}
    out.update({"candidates_clean": n_clean, "candidates_jittered": n_noisy, "worst": worst})
    print(f"worst |L| change {100 * worst['L']:.1f} % (target 5), GRF peak {100 * worst['peak']:.1f} % (10); "
          f"momentum candidates of 07_01-07_04: {n_clean:,} clean -> {n_noisy:,} jittered "
          f"({n_noisy / max(n_clean, 1):.2f}×, target <= 1.5×)")
    return out


def section_cache(filter_hz, amplitude_deg: float = 0.3, copies: int = 5, repeats: int = 3) -> dict:
    """The jittered 21,840-frame set against exact copies through mg's cache (load_or_build, a fresh temp cache
    each time), alternately `repeats` times; CPU seconds (all threads) per pair, as the machine is shared."""
    from mgcore.database.cache import DatabaseParams, load_or_build

    print(f"## cmu-walks ×{copies} at 120 fps, jittered ±{amplitude_deg}° against exact copies "
          f"(--filter-hz {filter_hz}), {repeats} alternating builds each")
    walks = sorted((SHARED / WALKS).glob("*.bvh"))
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        loaded = {}
        for label, amp in (("exact", 0.0), ("jittered", amplitude_deg)):
            folder = jittered_folder(Path(tmp) / label, walks, copies, amp)
            loaded[label] = load_motions(folder, fps=0, filter_hz=filter_hz)
            out[label] = {"cpu_s": [], "wall_s": []}
        for rep in range(repeats):
            for label, result in loaded.items():
                cache = Path(tmp) / f"cache-{label}-{rep}"
                params = DatabaseParams(fps=0, load={"filter_hz": filter_hz})
                c0, t0 = time.process_time(), time.perf_counter()
                dbs, _ = load_or_build(result, params, cache_dir=cache, warn=lambda msg: None)
                out[label]["cpu_s"].append(time.process_time() - c0)
                out[label]["wall_s"].append(time.perf_counter() - t0)
                size = sum(p.stat().st_size for p in cache.rglob("*") if p.is_file())
                g, db = result.groups[0], dbs[0]
                out[label].update({"frames": g.n_frames, "cache_mb": size / 1e6,
                                   "momentum": len(db.candidates["momentum"]),
                                   "pointcloud": len(db.candidates["pointcloud"])})
                shutil.rmtree(cache)
    for label, r in out.items():
        pairs = float(r["frames"]) ** 2
        r["cpu_ns_per_pair"] = 1e9 * float(np.median(r["cpu_s"])) / pairs
        print(f"{label:8s}: {r['frames']:,} frames, cache {r['cache_mb']:.1f} MB, build CPU "
              f"{', '.join(f'{x:.2f}' for x in r['cpu_s'])} s (median {r['cpu_ns_per_pair']:.2f} ns/pair), wall "
              f"{', '.join(f'{x:.2f}' for x in r['wall_s'])} s, candidates {r['momentum']:,} momentum / "
              f"{r['pointcloud']:,} point cloud")
    ratio = out["jittered"]["cpu_ns_per_pair"] / out["exact"]["cpu_ns_per_pair"]
    out["ratio"] = ratio
    print(f"jittered cache {out['jittered']['cache_mb']:.1f} MB (target <= 100); build CPU per pair {ratio:.2f}× "
          "the exact copies' (target <= 1)")
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--filter-hz", default="6")
    ap.add_argument("--sections", nargs="+", default=["rates", "shift", "runs", "jitter", "cache"])
    ap.add_argument("--json", default=None, help="write every number to this file")
    a = ap.parse_args()
    from mgcore.motion.filtering import check_filter_hz

    a.filter_hz = check_filter_hz(a.filter_hz)
    if not SHARED.is_dir():
        print(f"shared data not found at {SHARED}", file=sys.stderr)
        return 2
    results = {}
    for s in a.sections:
        results[s] = globals()[f"section_{s}"](a.filter_hz)
    if a.json:
        Path(a.json).write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
