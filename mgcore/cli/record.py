"""`mg record [DIR]`: record a walk session headless (EGL) to PNG frames or an MP4, plus session.json."""

from __future__ import annotations

import argparse
from pathlib import Path

from mgcore.cli.common import CLIError, data_dir
from mgcore.cli.options import add_command


def register(sub) -> None:
    p = add_command(sub, "record", help="record a walk session headless (PNG frames or MP4, plus session.json)",
                    options=("data", "thresholds", "session"), run=run, description="""
        Walk the pruned motion graph and render it offscreen through EGL (Mesa llvmpipe works), with the same
        renderer and UI as `mg view`. Writes OUTDIR/frame_00000.png ... (or --mp4 FILE) and OUTDIR/session.json:
        data set, parameters, graph stats, transitions taken with frame indices, the live average transition
        distance per frame, the root's floor trajectory ([x, z] per frame), the control requests (goal, path,
        path error per frame), the walk's quality (mgcore.physics.quality: foot skate, continuity) and, under
        "timings", the render and encode time per frame. The same command gives the same session. OUTDIR is
        written into a temporary folder and moved into place when complete (Ctrl-C leaves the old one intact);
        it must be new, empty or an earlier recording. --fps is both the working frame rate of the motion and
        the frame rate of the recording (0: the clips' own).""")
    p.add_argument("--seconds", type=float, default=10.0, help="length of the recording (default 10)")
    p.add_argument("--size", default="1280x720", help="frame size WxH (default 1280x720)")
    p.add_argument("--no-ui", action="store_true", help="leave out the ImGui panels")
    p.add_argument("--out", required=True, help="output folder (frames and session.json)")
    p.add_argument("--mp4", default=None, metavar="FILE", help="write one MP4 (bundled ffmpeg) instead of PNGs")
    p.add_argument("--script", default=None, metavar="FILE.json",
                   help='timed actions, e.g. [{"frame": 60, "pc": 0.02}, {"frame": 90, "mode": "hybrid"}]; '
                   'actions: pc, lin, ang, mode, key, speed, restart, show, figure; control: goal [x, z], path '
                   '[[x, z], ...], steer [dx, dz] (or {"direction": [dx, dz], "speed_m_s": v}), control '
                   '(random|path|goal|steer), min_transition_s, cleanup, method (graph|matching), momentum_weight')


def check_control_args(args) -> None:
    from app.state import MIN_TRANSITION_RANGE
    from mgcore.base.validate import check_number

    check_number(args.min_transition, "--min-transition-s", lo=0.0, hi=MIN_TRANSITION_RANGE[1], unit="s")
    from app.state import MOMENTUM_WEIGHT_RANGE

    check_number(args.momentum_weight, "--momentum-weight", lo=0.0, hi=MOMENTUM_WEIGHT_RANGE[1])


def session_fields(args: argparse.Namespace) -> dict:
    """The app.loader.SessionOptions fields of a `mg view` / `mg record` command line (the "data", "thresholds" and
    "session" option groups), every option checked first."""
    check_control_args(args)
    return {"folder": data_dir(args), "seed": args.seed, "mode": args.mode, "pc": args.pc, "lin": args.lin,
            "ang": args.ang, "scale": args.scale, "group": args.group, "body": args.body, "mass": args.mass,
            "use_cache": not args.no_cache, "cache_dir": args.cache, "window": args.window, "weights": args.weights,
            "figure": args.figure, "blend_tint": args.blend_tint, "min_transition_s": args.min_transition,
            "cleanup": not args.no_cleanup, "trim": args.trim, "root_offset": args.root_offset,
            "group_by": args.group_by, "filter_hz": args.filter_hz, "method": args.method,
            "momentum_weight": args.momentum_weight}


def run(args: argparse.Namespace) -> int:
    from app.record import RecordError, RecordOptions, check_outputs, load_script, parse_size, record

    try:
        opts = RecordOptions(
            **session_fields(args), seconds=args.seconds, size=parse_size(args.size), fps=args.fps,
            ui=not args.no_ui, out=Path(args.out), mp4=Path(args.mp4) if args.mp4 else None,
            script=load_script(args.script) if args.script else [], script_path=args.script, data_fps=args.fps)
        check_outputs(opts.out, opts.mp4, force=getattr(args, "force", False))   # before any work
        result = record(opts)
    except RecordError as exc:
        raise CLIError(str(exc)) from None
    t = result["timings"]
    where = opts.mp4 if opts.mp4 else opts.out / "frame_*.png"
    print(f"recorded {result['frames']} frames to {where}: render {t['mean_render_ms']:.1f} ms/frame "
          f"({t['render_fps']:.0f} fps), encode {t['mean_encode_ms']:.1f} ms/frame, "
          f"{len(result['transitions'])} transitions; {opts.out / 'session.json'}")
    return 0
