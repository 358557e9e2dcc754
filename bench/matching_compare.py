"""Graph vs motion matching vs matching + momentum, on the same data, seeds and measures; writes docs/matching.md.

    python bench/matching_compare.py [--quick] [--out docs]

Data sets (30 fps): the built-in clips (assets/clips), games105 + turns (one group: they share a skeleton) and
cmu-walks, from ../shared/data/bvh. Arms: the motion-graph walker on the default hybrid graph (database from the
cache) with mgcore.synthesis.control's planners; the matcher (mgcore.synthesis.matching) with momentum weight 0; the
matcher with the momentum weight chosen here. Per seed, three scripted scenarios, the same for every arm:
- path: from the origin, three straight legs of U(3, 5) m with turns of ±U(45°, 120°), followed to the end
  (`follow_path` of each method) — the path error is the mean distance of the root to the polyline (m);
- steer: the stick first along the character's facing, then four new directions, ±U(60°, 180°) from the last, every
  3 s — responsiveness is the mean time until the facing is within 20° of the new direction (s; 3 s when it is not
  within 3 s);
- goal: a goal 4 m away in a direction U(−180°, 180°) from the facing at the start — the time until the root is within
  0.5 m (s; 12 s when never).
Per seed over the three scenarios (footskate cleanup on, as `mg walk`): foot skate on the source's fixed floor (m/s,
mgcore.physics.quality), momentum continuity across transitions (per transition the largest |Δp| and |ΔL| between
frames over its 2k frames, k the database window, as a ratio of the source clips' p99), transitions per second, and
CPU per frame (thread CPU time of making the frames, planners and searches included, cleanup and measures excluded).

The momentum weight is chosen on seeds 0–5 (selection: the weight among 0.25, 0.5, 1, 2 that lowers the mean momentum
ratio most against weight 0 over the data sets, keeping the path error and the turn time within +10 %; none: 0) and
the arms are scored on seeds 100–115 (held out). Verdicts: mgcore.study.paired (paired t over seeds, Holm over the
metrics of a comparison, equivalence ±10 %, MDE), with the A/A and injected-effect calibration per data set.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mgcore.database.cache import load_or_build  # noqa: E402
from mgcore.motion.dataset import load_motions  # noqa: E402
from mgcore.physics import quality  # noqa: E402
from mgcore.physics.body import build_body, compute_momentum  # noqa: E402
from mgcore.physics.footskate import Cleaner, clean_frames  # noqa: E402
from mgcore.study.paired import calibrate, verdicts  # noqa: E402
from mgcore.synthesis import control  # noqa: E402
from mgcore.synthesis import matching as mm  # noqa: E402
from mgcore.synthesis.features import FeatureWeights, build_features  # noqa: E402
from mgcore.synthesis.graph import build_graph  # noqa: E402
from mgcore.synthesis.walk import Walker, WalkFrames, root_heading  # noqa: E402

SHARED = ROOT.parent / "shared" / "data" / "bvh"
FPS = 30.0
SELECT_SEEDS = tuple(range(6))
HELD_OUT = tuple(range(100, 116))
WEIGHTS = (0.25, 0.5, 1.0, 2.0)
STEER_EVERY_S = 3.0
GOAL_LIMIT_S = 12.0
METRICS = {  # name: (label, unit)
    "path_error_m": ("path error", "m"),
    "turn_time_s": ("time to face a new stick direction", "s"),
    "goal_time_s": ("time to reach a goal 4 m away", "s"),
    "foot_skate_m_s": ("foot skate (cleaned, fixed floor)", "m/s"),
    "lin_jump_ratio": ("|Δp| across transitions / source p99", ""),
    "ang_jump_ratio": ("|ΔL| across transitions / source p99", ""),
    "transitions_per_s": ("transitions per second", "1/s"),
    "cpu_ms_per_frame": ("CPU per frame", "ms"),
}


def datasets(quick: bool) -> dict[str, Path]:
    out = {"built-in": ROOT / "assets" / "clips"}
    if (SHARED / "games105").is_dir() and (SHARED / "turns").is_dir():
        tmp = Path(tempfile.mkdtemp(prefix="mg-g105t-"))
        for name in ("games105", "turns"):
            (tmp / name).mkdir()
            for f in (SHARED / name).glob("*.bvh"):
                (tmp / name / f.name).symlink_to(f)
        out["games105 + turns"] = tmp
    if (SHARED / "cmu-walks").is_dir() and not quick:
        out["cmu-walks"] = SHARED / "cmu-walks"
    return out


class Data:
    """One data set: group, body, momenta, source quality reference, graph, facing offset, feature databases."""

    def __init__(self, path: Path):
        self.group = load_motions(path, fps=FPS).groups[0]
        self.body = build_body(self.group.skeleton)
        self.momentum = compute_momentum(self.group, self.body)
        self.ref = quality.source_reference(self.group, self.body, self.momentum)
        dbs, _ = load_or_build([self.group], warn=lambda msg: None)
        self.window = int(dbs[0].window)
        self.graph = build_graph(dbs[0], self.group)
        self.facing = control.facing_offset(self.group)
        self.cleaner = Cleaner(self.group)
        self._features: dict = {}

    def features(self, w: float):
        if w not in self._features:
            self._features[w] = build_features(self.group, self.momentum, FeatureWeights(momentum=w))
        return self._features[w]


def _cat(parts) -> WalkFrames:
    return WalkFrames(*(np.concatenate(c) for c in zip(*[(p.root_pos_m, p.local_quat, p.world_pos_m, p.blending,
                                                          p.clip, p.frame) for p in parts], strict=True)))


def _make(d: Data, arm, seed: int):
    """A fresh synthesizer of the arm (None: the graph walker; a weight: the matcher)."""
    if arm is None:
        return Walker(d.graph, seed=seed, min_transition_s=1.0)
    return mm.Matcher(d.group, seed=seed, momentum=d.momentum, options=mm.MatchOptions(
        weights=FeatureWeights(momentum=arm)), features=d.features(arm))


def _facing(d: Data, frames) -> np.ndarray:
    return root_heading(frames.local_quat[:, 0]) + d.facing


def _timed_take(syn, n: int, cpu: list) -> WalkFrames:
    t = time.thread_time()
    fr = syn.take(n)
    cpu[0] += time.thread_time() - t
    return fr


def run_path(d: Data, arm, seed: int, cpu: list):
    rng = np.random.default_rng(10_000 + seed)
    h = float(rng.uniform(-np.pi, np.pi))
    pts = [np.zeros(2)]
    for _ in range(3):
        L = float(rng.uniform(3.0, 5.0))
        pts.append(pts[-1] + L * np.array([np.sin(h), np.cos(h)]))
        h += float(rng.choice([-1.0, 1.0]) * np.radians(rng.uniform(45.0, 120.0)))
    path = np.array(pts)
    t = time.thread_time()
    if arm is None:
        frames, syn, ctl, end = control.follow_path(d.graph, path, seed=seed)
    else:
        frames, syn, ctl, end = mm.follow_path(d.group, path, seed=seed, momentum=d.momentum,
                                               options=mm.MatchOptions(weights=FeatureWeights(momentum=arm)),
                                               features=d.features(arm))
    cpu[0] += time.thread_time() - t
    err = control.path_metrics(frames, path, ctl.reach_radius_m)["mean_error_m"]
    return frames, [r.frame for r in syn.transitions if r.frame < end], {"path_error_m": err}


def run_steer(d: Data, arm, seed: int, cpu: list):
    rng = np.random.default_rng(20_000 + seed)
    syn = _make(d, arm, seed)
    first = _timed_take(syn, 1, cpu)
    phi = float(_facing(d, first)[0])
    ctl = control.make_controller("steer", d.graph, direction_xz=[np.sin(phi), np.cos(phi)], speed_m_s=1.2)
    syn.set_controller(ctl)
    parts = [first, _timed_take(syn, int(STEER_EVERY_S * FPS) - 1, cpu)]
    times = []
    for _ in range(4):
        phi += float(rng.choice([-1.0, 1.0]) * np.radians(rng.uniform(60.0, 180.0)))
        ctl.set_steer([np.sin(phi), np.cos(phi)])
        fr = _timed_take(syn, int(STEER_EVERY_S * FPS), cpu)
        parts.append(fr)
        err = np.abs(np.remainder(_facing(d, fr) - phi + np.pi, 2 * np.pi) - np.pi)
        ok = np.flatnonzero(err < np.radians(20.0))
        times.append(ok[0] / FPS if len(ok) else STEER_EVERY_S)
    return _cat(parts), [r.frame for r in syn.transitions], {"turn_time_s": float(np.mean(times))}


def run_goal(d: Data, arm, seed: int, cpu: list):
    rng = np.random.default_rng(30_000 + seed)
    syn = _make(d, arm, seed)
    first = _timed_take(syn, 1, cpu)
    phi = float(_facing(d, first)[0]) + float(rng.uniform(-np.pi, np.pi))
    goal = first.root_pos_m[0, [0, 2]] + 4.0 * np.array([np.sin(phi), np.cos(phi)])
    syn.set_controller(control.make_controller("goal", d.graph, goal_xz=goal))
    fr = _timed_take(syn, int(GOAL_LIMIT_S * FPS), cpu)
    dist = np.linalg.norm(fr.root_pos_m[:, [0, 2]] - goal, axis=1)
    ok = np.flatnonzero(dist < 0.5)
    return _cat([first, fr]), [r.frame for r in syn.transitions], {
        "goal_time_s": float((ok[0] + 1) / FPS) if len(ok) else GOAL_LIMIT_S}


def run_seed(d: Data, arm, seed: int) -> dict:
    """All metrics of one arm and seed (module docstring)."""
    out: dict = {}
    skate, lin, ang = [], [], []
    n_frames = n_trans = 0
    cpu = [0.0]
    for scenario in (run_path, run_steer, run_goal):
        frames, trans, m = scenario(d, arm, seed, cpu)
        out.update(m)
        cleaned = clean_frames(frames, d.group, cleaner=d.cleaner)
        q = quality.measure_walk(cleaned, d.group, d.body, d.window, reference=d.ref, transition_frames=trans)
        skate.append(q["foot_skate_m_s"])
        lin.append(q.get("lin_jump_transition_ratio") or math.nan)
        ang.append(q.get("ang_jump_transition_ratio") or math.nan)
        n_frames += len(frames)
        n_trans += len(trans)
    out["foot_skate_m_s"] = float(np.mean(skate))
    out["lin_jump_ratio"] = float(np.nanmean(lin)) if np.isfinite(lin).any() else math.nan
    out["ang_jump_ratio"] = float(np.nanmean(ang)) if np.isfinite(ang).any() else math.nan
    out["transitions_per_s"] = n_trans / (n_frames / FPS)
    out["cpu_ms_per_frame"] = 1e3 * cpu[0] / n_frames
    return out


def run_arm(d: Data, arm, seeds, log) -> dict[str, np.ndarray]:
    rows = []
    for s in seeds:
        rows.append(run_seed(d, arm, s))
    log(f"    {'graph' if arm is None else f'matching w={arm:g}'}: {len(rows)} seeds")
    return {k: np.array([r[k] for r in rows]) for k in rows[0]}


def choose_weight(data: dict[str, Data], seeds, log) -> tuple[float, list]:
    """The selection of the module docstring; returns (weight, table rows)."""
    table = []
    rel = {w: [] for w in WEIGHTS}
    ok = {w: True for w in WEIGHTS}
    for name, d in data.items():
        base = run_arm(d, 0.0, seeds, log)
        b_mom = np.nanmean(base["lin_jump_ratio"] + base["ang_jump_ratio"])
        for w in WEIGHTS:
            r = run_arm(d, w, seeds, log)
            mom = np.nanmean(r["lin_jump_ratio"] + r["ang_jump_ratio"]) / b_mom - 1.0
            path = r["path_error_m"].mean() / base["path_error_m"].mean() - 1.0
            turn = r["turn_time_s"].mean() / base["turn_time_s"].mean() - 1.0
            rel[w].append(mom)
            ok[w] &= bool(path <= 0.10 and turn <= 0.10)
            table.append((name, w, 100 * mom, 100 * path, 100 * turn))
    score = {w: float(np.mean(rel[w])) for w in WEIGHTS if ok[w] and np.mean(rel[w]) < 0}
    return (min(score, key=score.get) if score else 0.0), table


def fmt(v: float, unit: str) -> str:
    if not np.isfinite(v):
        return "—"
    return f"{v:.3g}" + (f" {unit}" if unit else "")


def write_figure(results: dict, weight: float, out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    show = ["path_error_m", "turn_time_s", "foot_skate_m_s", "lin_jump_ratio"]
    arms = ["graph", "matching", "matching + momentum"]
    colors = ["#4c72b0", "#dd8452", "#55a868"]
    fig, axes = plt.subplots(1, len(show), figsize=(15, 3.6))
    names = list(results)
    x = np.arange(len(names))
    for ax, m in zip(axes, show, strict=True):
        for k, arm in enumerate(arms):
            vals = [results[n][arm][m] for n in names]
            mean = np.array([np.nanmean(v) for v in vals])
            se = np.array([np.nanstd(v, ddof=1) / math.sqrt(np.isfinite(v).sum()) for v in vals])
            ax.bar(x + (k - 1) * 0.27, mean, 0.27, yerr=1.96 * se, color=colors[k], capsize=3,
                   label=arm if arm != "matching + momentum" else f"matching + momentum (w={weight:g})")
        label, unit = METRICS[m]
        ax.set_title(label, fontsize=9)
        ax.set_ylabel(unit or "ratio")
        ax.set_xticks(x, names, fontsize=8)
    axes[0].legend(fontsize=7, loc="upper left")
    fig.suptitle(f"graph vs motion matching, {len(HELD_OUT)} held-out seeds (mean, 95 % interval)", fontsize=10)
    fig.tight_layout()
    out.mkdir(parents=True, exist_ok=True)
    path = out / "matching_comparison.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _summary(name: str, vm: dict, vp: dict) -> str:
    """One generated line per data set: what the verdicts say, metric by metric."""
    def words(v, skip=()):
        by = {"lower": [], "higher": [], "equivalent": []}
        for k, (_, _, w) in v.items():
            if k in skip:
                continue
            key = "equivalent" if w.startswith("equivalent") else w
            if key in by:
                by[key].append(METRICS[k][0])
        parts = []
        if by["lower"]:
            parts.append("lower " + ", ".join(by["lower"]))
        if by["higher"]:
            parts.append("higher " + ", ".join(by["higher"]))
        if by["equivalent"]:
            parts.append("equivalent (±10 %) " + ", ".join(by["equivalent"]))
        return "; ".join(parts) if parts else "no difference the design could detect"
    tr = vm["transitions_per_s"][0]
    return (f"- **{name}**: matching against the graph — {words(vm, ('transitions_per_s',))} "
            f"(and {tr.arm_mean / tr.base_mean:.1f}× the transitions per second). Momentum features against "
            f"classic matching — {words(vp)}; every other metric inconclusive.")


def markdown(results: dict, checks: dict, weight: float, w_arm: float, select_rows: list, fig: Path,
             seconds: float, seeds) -> str:
    chosen = (f"**{weight:g}**" if weight > 0 else
              "**0** (classic matching): no weight lowered the momentum ratio over the data sets while keeping the "
              f"path error and the turn time within +10 % on every data set. The + momentum arm below uses weight "
              f"{w_arm:g} to show what momentum features do")
    L = ["# Motion graph vs motion matching (issue 26)", "",
         "Generated by `python bench/matching_compare.py` (" + f"{seconds / 60:.0f} min on the shared 2-core machine); "
         "do not edit by hand. The method is in bench/matching_compare.py's docstring and METHOD.md §13; the "
         "matcher in mgcore/synthesis/matching.py; the per-seed values in docs/matching_runs.json.", "",
         f"Arms: **graph** (the walker on the default hybrid graph, the planners of mgcore.synthesis.control), "
         f"**matching** (momentum weight 0) and **matching + momentum** (weight {w_arm:g}); the weight is chosen on "
         f"seeds {SELECT_SEEDS[0]}–{SELECT_SEEDS[-1]}, the arms scored on {len(seeds)} held-out seeds "
         f"{seeds[0]}–{seeds[-1]}. Verdicts from paired differences over seeds (mgcore.study.paired: paired t, Holm "
         "over the metrics of a comparison, equivalence within ±10 %, minimum detectable effect at 80 % power); "
         "\"lower\" is better for every metric but transitions per second, which only describes the motion.", "",
         f"![graph vs matching]({fig.as_posix()})", "", "## What the verdicts say", ""]
    tables = []
    for name, res in results.items():
        vm = verdicts({k: res["matching"][k] for k in METRICS}, {k: res["graph"][k] for k in METRICS})
        vp = verdicts({k: res["matching + momentum"][k] for k in METRICS}, {k: res["matching"][k] for k in METRICS})
        L.append(_summary(name, vm, vp))
        tables.append((name, res, vm, vp))
    L += ["", f"The default momentum weight (`--momentum-weight`, mgcore.synthesis.matching.DEFAULT_MOMENTUM_WEIGHT) "
          f"is the selection's: {chosen}.", "",
          "## Choosing the momentum weight (selection seeds)", "",
          "| data set | weight | momentum ratio change | path error change | turn time change |",
          "|---|---|---|---|---|"]
    for name, w, mom, path, turn in select_rows:
        L.append(f"| {name} | {w:g} | {mom:+.1f} % | {path:+.1f} % | {turn:+.1f} % |")
    L += ["", "The momentum ratio is the mean of the |Δp| and |ΔL| ratios below; changes against weight 0 on the same "
          "selection seeds.", ""]
    for name, res, vm, vp in tables:
        L += [f"## {name}", "",
              "| metric | graph | matching | matching + momentum | matching vs graph | + momentum vs matching |",
              "|---|---|---|---|---|---|"]
        for k, (label, unit) in METRICS.items():
            cells = [fmt(float(np.nanmean(res[a][k])), unit) for a in ("graph", "matching", "matching + momentum")]
            c1, _, w1 = vm[k]
            c2, _, w2 = vp[k]
            L.append(f"| {label} | {' | '.join(cells)} | {w1} ({c1.pct(c1.diff):+.0f} %) | "
                     f"{w2} ({c2.pct(c2.diff):+.0f} %) |")
        cal = checks[name]
        aa = [k for k, v in cal["aa"].items() if v[2] in ("lower", "higher")]
        inj = sum(v[2] == "lower" for v in cal["injected"].values())
        L += ["", f"Calibration on the matching arm's held-out seeds, first half against second half (other paths, "
              f"sticks and goals, so unpaired): A/A — {len(aa)} of {len(METRICS)} metrics say lower/higher "
              f"(expected ≈ 0{': ' + ', '.join(aa) if aa else ''}); an injected −20 % on the first half — {inj} of "
              f"{len(METRICS)} say lower; the rest are inconclusive with the MDE of an unpaired half-split (" +
              ", ".join(f"{k} {v[0].pct(v[0].mde):.0f} %" for k, v in cal["injected"].items() if v[2] != "lower") +
              "). The paired verdicts above have the smaller MDEs they print.", ""]
    return "\n".join(L) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="two data sets, 4 held-out seeds (a smoke run)")
    ap.add_argument("--out", default=str(ROOT / "docs"), help="where matching.md, figures/ and the raw JSON go")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    seeds = HELD_OUT[:4] if args.quick else HELD_OUT
    select = SELECT_SEEDS[:2] if args.quick else SELECT_SEEDS
    log = lambda msg: print(msg, flush=True)  # noqa: E731
    data = {}
    for name, path in datasets(args.quick).items():
        log(f"loading {name}")
        data[name] = Data(path)
    log("choosing the momentum weight")
    weight, select_rows = choose_weight(data, select, log)
    w_arm = weight if weight > 0 else 1.0  # the + momentum arm needs a weight: 1 when none was chosen
    results, checks = {}, {}
    for name, d in data.items():
        log(f"scoring {name}")
        results[name] = {"graph": run_arm(d, None, seeds, log), "matching": run_arm(d, 0.0, seeds, log),
                         "matching + momentum": run_arm(d, w_arm, seeds, log)}
        checks[name] = calibrate({k: results[name]["matching"][k] for k in METRICS})
    out = Path(args.out)
    fig = write_figure(results, w_arm, out / "figures")
    log(f"momentum weight chosen: {weight:g}")
    md = markdown(results, checks, weight, w_arm, select_rows, fig.relative_to(out), time.perf_counter() - t0,
                  seeds)
    (out / "matching.md").write_text(md)
    raw = {n: {a: {k: v.tolist() for k, v in r.items()} for a, r in res.items()} for n, res in results.items()}
    (out / "matching_runs.json").write_text(json.dumps({"weight": weight, "arm_weight": w_arm, "seeds": list(seeds),
                                                        "selection": select_rows, "runs": raw}, indent=1))
    log(f"wrote {out / 'matching.md'} in {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
