"""`mg info DIR`: what was loaded — clips, skeleton groups, units, speeds, momenta and the physics body."""

from __future__ import annotations

import argparse
import sys

from mgcore.cli.common import CLIError, load, print_json, print_warnings
from mgcore.cli.options import add_command


def register(sub) -> None:
    p = add_command(sub, "info", help="list clips, skeleton groups, units, speed and momentum, and the body",
                    options=("data",), run=run, description="""
        Load a BVH folder and list, per clip: frames, frame rates, duration, skeleton group, unit scale, height,
        mean root speed and mean |p| and |L|; per group: joints and clips; and the physics body (total mass and
        segments).""")
    p.add_argument("--json", action="store_true", help="print JSON (keys: clips, groups, body, errors, warnings, "
                   "plausibility); exit 2 when no clip loads (clips empty, errors filled)")


def collect(args: argparse.Namespace) -> dict:
    import numpy as np

    from mgcore.physics.body import GRAVITY_M_S2, body_table, build_body, estimate_stature_m
    from mgcore.physics.plausibility import check_clips
    from mgcore.physics.turning import turn_stats

    pipe = load(args, quiet=True, allow_empty=True)
    result = pipe.result
    if not result.groups and not args.json:
        for e in result.errors:
            print(f"skipped {e.message}", file=sys.stderr)
        bad = f" ({len(result.errors)} bad files, reasons above)" if result.errors else ""
        raise CLIError(f"{result.root}: no loadable BVH clip{bad}")
    clips, groups, bodies, findings = [], [], [], []
    for g in result.groups:
        body, mom = pipe.body(g), pipe.momentum(g)
        findings += [{"group": g.id, **f} for f in check_clips(g, mom, body)]
        # Each clip's stature from its own file's bones (clips of another subject are retargeted in the group).
        statures = {}
        for s in np.unique(g.skeleton_set).tolist():
            c0 = int(np.flatnonzero(g.skeleton_set == s)[0])
            own = body if s == g.skeleton_set[0] else build_body(g.clip_skeleton(c0), mass_kg=args.mass,
                                                                 table=args.body)
            statures[s] = estimate_stature_m(own)
        speed = g.mean_root_speed_m_s()
        p_norm = np.linalg.norm(mom.linear, axis=1)
        l_norm = np.linalg.norm(mom.angular, axis=1)
        body_weight_n = body.total_mass_kg * -GRAVITY_M_S2[1]
        turning = turn_stats(g, mom)  # facing rate, speed, lean and momenta while turning; step time
        for c in range(g.n_clips):
            sl = g.clip_slice(c)
            stature = statures[int(g.skeleton_set[c])]
            clips.append({
                "name": g.clip_names[c],
                "file": g.clip_files[c],
                "frames": int(sl.stop - sl.start),
                "native_frames": int(g.native_frames[c]),
                "trimmed_frames": int(g.trimmed_frames[c]),
                "repaired_frames": int(g.repaired_frames[c]),
                "fps": g.fps,
                "native_fps": round(float(g.native_fps[c]), 4),
                "duration_s": round((sl.stop - sl.start - 1) / g.fps, 4),
                "group": g.id,
                "scale_to_m": float(g.scale_to_m[c]),
                # Stature from leg length (Drillis & Contini); the posed joint extent when no legs are recognised.
                "height_m": round(stature if stature is not None else float(g.height_m[c]), 4),
                "joint_extent_m": round(float(g.height_m[c]), 4),
                "skeleton": int(g.skeleton_set[c]),
                # The joint the motion is rooted at; a static top joint of the file above it is folded into it
                "root_joint": g.skeleton.names[0],
                "static_top_joint": g.clip_static_top[c],
                "root_scale": round(float(g.root_scale[c]), 6),
                "mean_speed_m_s": round(float(speed[c]), 4),
                "mean_linear_momentum": round(float(p_norm[sl].mean()), 4),
                "mean_angular_momentum": round(float(l_norm[sl].mean()), 4),
                # METHOD.md §8: F_grf = dp/dt − M g; in walking its vertical part averages M·g, peaks 1.1–1.3 M·g.
                "mean_vertical_grf_n": round(float(mom.grf_n[sl, 1].mean()), 2),
                "peak_vertical_grf_body_weights": round(float(mom.grf_n[sl, 1].max() / body_weight_n), 4),
                "min_vertical_grf_body_weights": round(float(mom.grf_n[sl, 1].min() / body_weight_n), 4),
                "filter_cutoff_hz": round(float(g.filter_cutoff_hz[c]), 4),  # 0: derivatives of the raw capture
                "turning": turning[c],
            })
        joints = [n for n, end in zip(g.skeleton.names, g.skeleton.is_end_site) if not end]
        groups.append({"id": g.id, "joints": joints, "clips": list(g.clip_names), "frames": g.n_frames,
                       "bones": body.n_bones, "skeletons": g.n_skeletons,
                       "max_bone_length_diff": round(g.max_bone_length_diff, 4), "warnings": g.warnings})
        bodies.append(body_table(body, g.skeleton))
    return {
        "root": result.root,
        "clips": clips,
        "groups": groups,
        "body": {"mass_kg": args.mass, "table": args.body,
                 "segments": bodies[0] if len(bodies) == 1 else {str(g["id"]): b for g, b in zip(groups, bodies)}},
        "errors": [{"file": e.path, "message": e.message} for e in result.errors],
        "warnings": [w for g in groups for w in g["warnings"]],  # every clip's line (stderr summarises them)
        "plausibility": findings,  # mgcore.physics.plausibility: {group, clip, frame, kind, value, limit, message}
    }


def plausibility_lines(findings: list[dict], *, verbose: bool = False, first: int = 4) -> list[str]:
    """One line per finding naming clip and frame; more than `first` of a kind become one line naming the first
    few (all of them with `verbose`)."""
    by_kind: dict[str, list[dict]] = {}
    for f in findings:
        by_kind.setdefault(f["kind"], []).append(f)
    out = []
    label = {"grf": "vertical GRF outside 0-3 body weights in a walk", "angular_jump": "|L| jumps beyond 3× the "
             "clip's own p99 step"}
    for kind, items in by_kind.items():
        if verbose or len(items) <= first:
            out += [f"{f['clip']}: {f['message']} (implausible dynamics)" for f in items]
        else:
            names = ", ".join(f"{f['clip']} frame {f['frame']}" for f in items[:first])
            out.append(f"{len(items)} clips: {label.get(kind, kind)}: {names}, ... (+{len(items) - first} more; "
                       "--verbose lists every clip)")
    return out


def run(args: argparse.Namespace) -> int:
    info = collect(args)
    # Loader warnings (trimmed clips, mixed proportions) and implausible dynamics: stderr, one line per kind (every
    # clip with --verbose; the JSON has them all).
    print_warnings(info["warnings"], args)
    for line in plausibility_lines(info["plausibility"], verbose=getattr(args, "verbose", False)):
        print(f"warning: {line}", file=sys.stderr)
    if args.json:
        print_json(info)
        return 0 if info["clips"] else 2
    from rich.table import Table

    from mgcore.cli.common import console as console_

    console = console_()
    if not console.is_terminal:
        console = console_(width=200)  # piped output: don't truncate columns to 80 characters
    t = Table(title=f"clips in {info['root']}", title_justify="left")
    for col in ("clip", "group", "frames", "trimmed", "fps (native)", "s", "m/unit", "height m", "speed m/s",
                "|p| kg·m/s", "|L| kg·m²/s"):
        t.add_column(col, justify="left" if col == "clip" else "right")
    for c in info["clips"]:
        t.add_row(c["name"], str(c["group"]), str(c["frames"]), str(c["trimmed_frames"]),
                  f"{c['fps']:g} ({c['native_fps']:g})",
                  f"{c['duration_s']:.2f}", f"{c['scale_to_m']:g}", f"{c['height_m']:.2f}",
                  f"{c['mean_speed_m_s']:.2f}", f"{c['mean_linear_momentum']:.1f}", f"{c['mean_angular_momentum']:.2f}")
    console.print(t)
    for g in info["groups"]:
        console.print(f"group {g['id']}: {len(g['clips'])} clips, {g['frames']} frames, {len(g['joints'])} joints, "
                      f"{g['bones']} bones: {', '.join(g['joints'])}")
        if g["skeletons"] > 1:
            console.print(f"  {g['skeletons']} bone-length sets (bones differ by up to "
                          f"{100 * g['max_bone_length_diff']:.1f} %), retargeted onto one group skeleton")
    console.print(f"body: {info['body']['mass_kg']:g} kg, Plagenhoef 1983 {info['body']['table']} table")
    # The body is short: always list each bone's segment, mass, length and radius.
    segs = info["body"]["segments"]
    for gid, rows in (segs.items() if isinstance(segs, dict) else [("", segs)]):
        bt = Table(title=f"body segments {('group ' + gid) if gid else ''}", title_justify="left")
        for col in rows[0] if rows else ():
            bt.add_column(str(col))
        for r in rows:
            bt.add_row(*[f"{v:.4f}" if isinstance(v, float) else str(v) for v in r.values()])
        console.print(bt)
    for e in info["errors"]:
        console.print(f"skipped {e['message']}", markup=False, style="red")
    return 0
