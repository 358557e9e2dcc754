"""`mg quality PATH [--source DIR] [--json]`: foot contact, foot skate, root/COM continuity and momentum jumps.

The numbers of METHOD.md §7 (mgcore.physics.quality) per clip and overall, for a BVH file, a folder, or a walk written
by `mg walk --out`. Jumps are compared with a reference's p99: the source clips given with `--source`, else the loaded
clips themselves (so a clip whose max stands far above the folder's p99 has a glitch).
"""

from __future__ import annotations

import argparse

from mgcore.cli.common import CLIError, load, print_json
from mgcore.cli.options import add_command


def register(sub) -> None:
    p = add_command(sub, "quality", help="measure foot skate, contact and continuity of BVH motion (METHOD.md §7)",
                    options=("data-required",), run=run, description="""
        Load a BVH file or folder (a walk from `mg walk --out` too) and measure, per clip and overall: foot
        contact (toe below 2.5 cm above the clip's floor), MANN foot skate, root and COM velocity jumps and
        momentum jumps, each against the p99 of a reference (--source, else the loaded clips).""")
    p.add_argument("--source", default=None, metavar="DIR",
                   help="source clips to compare with (their foot skate and continuity p99), loaded with the same "
                   "options; default: the loaded clips themselves")
    p.add_argument("--floor-window", type=float, default=None, metavar="S",
                   help="local floor: the 5th percentile of the toe heights within ±S/2 seconds instead of one "
                   "floor per clip (METHOD.md §7), for captures whose floor is not level (cmu-walks rises ~2 cm per "
                   "step); default: one floor per clip")
    p.add_argument("--json", action="store_true",
                   help="print JSON: clips (name, file, group, frames, foot_skate_m_s, contact_fraction, continuity "
                   "numbers), overall, reference, errors")


def _rounded(d: dict) -> dict:
    return {k: (round(v, 6) if isinstance(v, float) else v) for k, v in d.items()}


def collect(args: argparse.Namespace) -> dict:
    import numpy as np

    from mgcore.base.validate import check_positive
    from mgcore.physics import quality

    floor_w = check_positive(args.floor_window, "--floor-window", unit="s", allow_none=True)
    pipe = load(args, quiet=True)
    result = pipe.result
    per_group = []
    for g in pipe.groups:
        body, mom = pipe.body(g), pipe.momentum(g)
        try:
            fq = quality.frame_quality(g.world_pos_m, g.skeleton, g.dt_s, g.clip_ranges, body=body,
                                       linear=mom.linear, angular=mom.angular, floor_window_s=floor_w,
                                       velocity_pos_m=g.derivative_pos_m)
        except ValueError as exc:
            raise CLIError(f"{g.clip_files[0]}: {exc}") from None
        per_group.append((g, fq))
    pooled = quality.concat_frame_quality([fq for _, fq in per_group])

    source = args.dir
    if args.source is not None:
        src_args = argparse.Namespace(**{**vars(args), "dir": args.source})
        src_pipe = load(src_args, quiet=True)
        src = src_pipe.group()
        src_body = src_pipe.body(src)
        try:
            reference = quality.source_reference(src, src_body, floor_window_s=floor_w)
        except ValueError as exc:
            raise CLIError(f"{args.source}: {exc}") from None
        source = args.source
    else:
        reference = quality.reference_from(pooled)

    clips = []
    for g, fq in per_group:
        feet = [g.skeleton.names[j] for j in fq.feet]
        for c, row in enumerate(quality.clip_summaries(fq, g.clip_names, reference)):
            row = {k: v for k, v in row.items() if not k.startswith("source_")}
            clips.append(_rounded({"name": row.pop("name"), "file": g.clip_files[c], "group": g.id,
                                   "seconds": row["frames"] * g.dt_s, "feet": feet, "floor_m": float(fq.floor_m[c]),
                                   **row}))
    overall = {k: v for k, v in quality.summarize(pooled, reference=reference).items() if not k.startswith("source_")}
    overall["clips"] = len(clips)
    return {
        "root": result.root,
        "fps": float(np.unique([g.fps for g in result.groups])[0]) if len({g.fps for g in result.groups}) == 1
        else None,
        "clips": clips,
        "overall": _rounded(overall),
        "floor_window_s": floor_w,
        "reference": {"source": str(source), **_rounded(reference.to_dict())},
        "errors": [{"file": e.path, "message": e.message} for e in result.errors],
    }


def run(args: argparse.Namespace) -> int:
    info = collect(args)
    if args.json:
        print_json(info)
        return 0
    from rich.table import Table

    from mgcore.cli.common import console as console_

    console = console_()
    if not console.is_terminal:
        console = console_(width=200)

    def f(v, fmt):
        return "—" if v is None else format(v, fmt)

    t = Table(title=f"quality of {info['root']}", title_justify="left")
    for col in ("clip", "frames", "skate m/s", "contact", "root |Δv| max", "COM |Δv| max", "|Δp| max",
                "|ΔL| max", "root max/p99"):
        t.add_column(col, justify="left" if col == "clip" else "right")
    for c in [*info["clips"], {"name": "overall", **info["overall"]}]:
        t.add_row(c["name"], str(c["frames"]), f(c["foot_skate_m_s"], ".4f"), f(c["contact_fraction"], ".2f"),
                  f(c.get("root_dv_max_m_s"), ".3f"), f(c.get("com_dv_max_m_s"), ".3f"),
                  f(c.get("lin_jump_max_kg_m_s"), ".1f"), f(c.get("ang_jump_max_kg_m2_s"), ".2f"),
                  f(c.get("root_dv_max_ratio"), ".2f"))
    console.print(t)
    r = info["reference"]
    console.print(f"reference ({r['source']}): foot skate {f(r['source_foot_skate_m_s'], '.4f')} m/s, p99 root "
                  f"|Δv| {f(r['source_root_dv_p99_m_s'], '.3f')} m/s, COM |Δv| {f(r['source_com_dv_p99_m_s'], '.3f')} "
                  f"m/s, |Δp| {f(r['source_lin_jump_p99_kg_m_s'], '.1f')} kg·m/s, |ΔL| "
                  f"{f(r['source_ang_jump_p99_kg_m2_s'], '.2f')} kg·m²/s (per frame)", markup=False)
    console.print("units: skate m/s (MANN, toe below 2.5 cm), |Δv| m/s per frame, |Δp| kg·m/s, |ΔL| kg·m²/s",
                  markup=False)
    for e in info["errors"]:
        console.print(f"skipped {e['message']}", markup=False, style="red")
    return 0
