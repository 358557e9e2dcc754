"""`mg synth OUTDIR`: write mg's built-in procedural locomotion set (walks, jog, run, curves, start-stop, idle)."""

from __future__ import annotations

import argparse

from mgcore.cli.common import CLIError, print_json
from mgcore.cli.options import add_command


def register(sub) -> None:
    p = add_command(sub, "synth", help="generate the built-in synthetic locomotion clips as BVH",
                    options=(), run=run, description="""
        Generate mg's procedural data set: 11 clips of a 27-bone humanoid at 60 fps (walks at 0.6-1.8 m/s, a
        jog, a run, left and right curved walks, a start-walk-stop and an idle), feet planted by leg IK. The
        same seed writes byte-identical files. This data is synthetic; for real motion, point mg at a folder of
        BVH files (e.g. the CMU database).""")
    p.add_argument("outdir", metavar="OUTDIR", help="folder to write the .bvh files into (created if needed)")
    p.add_argument("--seed", type=int, default=None, help="per-clip variation seed (default: the built-in set's)")
    p.add_argument("--fps", type=float, default=None, help="frame rate of the written clips (default 60)")
    p.add_argument("--json", action="store_true", help="print JSON (keys: outdir, seed, fps, clips)")


def run(args: argparse.Namespace) -> int:
    import hashlib
    from pathlib import Path

    from mgcore.base.outputs import remember
    from mgcore.base.validate import check_own_folder, check_seed
    from mgcore.motion import synth

    seed = synth.DEFAULT_SEED if args.seed is None else args.seed
    fps = synth.DEFAULT_FPS if args.fps is None else args.fps
    seed = check_seed(seed)
    if not 10.0 <= fps <= 480.0:
        raise CLIError(f"--fps must be between 10 and 480, got {fps}")
    out = Path(args.outdir)
    if out.exists() and not out.is_dir():
        raise CLIError(f"{out}: exists and is not a folder")
    clips = synth.generate_set(seed=seed, fps=fps)
    texts = synth.format_clips(clips)
    new = {name: hashlib.sha256(text.encode("utf-8")).hexdigest() for name, text in texts.items()}
    check_own_folder(out, "synth", new_files=new, option="OUTDIR")
    try:
        paths = synth.write_clips(clips, out, texts)
    except OSError as exc:
        raise CLIError(f"{out}: cannot write: {exc.strerror or exc}") from None
    remember(paths, "synth")
    rows = [{"file": str(path), "name": c.name, "gait": c.spec.gait, "speed_m_s": c.spec.speed_m_s,
             "turn_rate_rad_s": c.spec.turn_rate_rad_s, "frames": c.n_frames, "duration_s": c.n_frames / c.fps}
            for c, path in zip(clips, paths)]
    if args.json:
        print_json({"outdir": str(out), "seed": seed, "fps": fps, "clips": rows})
        return 0
    for r in rows:
        print(f"wrote {r['file']}  ({r['gait']}, {r['speed_m_s']:.1f} m/s, {r['frames']} frames, "
              f"{r['duration_s']:.1f} s)")
    print(f"{len(rows)} synthetic clips (seed {seed}, {fps:g} fps) in {out}")
    return 0
