"""`mg record [DIR]`: record a walk session headless (EGL) to PNG frames or an MP4, plus session.json."""

from __future__ import annotations

import argparse
from pathlib import Path

from mgcore.cli.build import add_db_args
from mgcore.cli.common import CLIError, add_data_args, data_dir


def register(sub) -> None:
    p = sub.add_parser("record", help="record a walk session headless (PNG frames or MP4, plus session.json)",
                       description="Walk the pruned motion graph and render it offscreen through EGL (Mesa llvmpipe "
                       "works), with the same renderer and UI as `mg view`. Writes OUTDIR/frame_00000.png ... (or "
                       "--mp4 FILE) and OUTDIR/session.json: data set, parameters, graph stats, transitions taken "
                       "with frame indices, the live average transition distance per frame, the root's floor "
                       "trajectory ([x, z] per frame), the control requests (goal, path, path error per frame), "
                       "the walk's quality (mgcore.physics.quality: foot skate, continuity) and, under \"timings\", "
                       "the render and encode time per frame. The same command gives the same session. OUTDIR is "
                       "written into a temporary folder and moved into place when complete (Ctrl-C leaves the old "
                       "one intact); it must be new, empty or an earlier recording. --fps is "
                       "both the working frame rate of the motion and the frame rate of the recording (0: the "
                       "clips' own).")
    add_data_args(p)
    add_db_args(p, memory=False)   # --window, --weights, --cache: the database the graph is built from
    p.add_argument("--seconds", type=float, default=10.0, help="length of the recording (default 10)")
    p.add_argument("--seed", type=int, default=0, help="random walk seed (default 0)")
    p.add_argument("--mode", choices=("pointcloud", "momentum", "hybrid"), default="hybrid",
                   help="transition metric (default hybrid)")
    p.add_argument("--pc", type=float, default=None,
                   help="point-cloud threshold, m² (default: mgcore.synthesis.graph's)")
    p.add_argument("--lin", type=float, default=None, help="linear momentum threshold, kg·m/s")
    p.add_argument("--ang", type=float, default=None, help="angular momentum threshold, kg·m²/s")
    p.add_argument("--size", default="1280x720", help="frame size WxH (default 1280x720)")
    p.add_argument("--no-ui", action="store_true", help="leave out the ImGui panels")
    p.add_argument("--out", required=True, help="output folder (frames and session.json)")
    p.add_argument("--mp4", default=None, metavar="FILE", help="write one MP4 (bundled ffmpeg) instead of PNGs")
    p.add_argument("--script", default=None, metavar="FILE.json",
                   help='timed actions, e.g. [{"frame": 60, "pc": 0.02}, {"frame": 90, "mode": "hybrid"}]; '
                   'actions: pc, lin, ang, mode, key, speed, restart, show, figure; control: goal [x, z], path '
                   '[[x, z], ...], steer [dx, dz] (or {"direction": [dx, dz], "speed_m_s": v}), control '
                   '(random|path|goal|steer), min_transition_s, cleanup')
    p.add_argument("--no-cache", action="store_true", help="build the distance database in memory, not cached")
    p.add_argument("--figure", choices=("body", "stick"), default="body",
                   help="draw the body's capsules (default) or a stick figure: bones as lines, joints as dots")
    p.add_argument("--blend-tint", action="store_true", help="tint the character while a transition blend plays")
    add_control_args(p)
    p.set_defaults(func=run)


def add_control_args(p) -> None:
    """--min-transition-s and --no-cleanup: the walker's options, shared by `mg record` and `mg view` (as `mg walk`
    names them; --min-transition, the sweep's name, works too)."""
    p.add_argument("--min-transition-s", "--min-transition", dest="min_transition", type=float, default=1.0,
                   metavar="S",
                   help="minimum time between transitions, s (default 1.0; 0: a transition at any node)")
    p.add_argument("--no-cleanup", action="store_true", help="turn the footskate cleanup off (to compare)")
    p.add_argument("--method", choices=("graph", "matching"), default="graph",
                   help="what makes the frames: graph (the motion-graph walker, default) or matching (motion "
                   "matching, mgcore.synthesis.matching); switchable in the Control panel and by a script's "
                   "{\"method\": ...} action")
    p.add_argument("--momentum-weight", type=float, default=0.0, metavar="W",
                   help="matching: weight of the momentum features (default 0: classic matching)")


def check_control_args(args) -> None:
    from app.state import MIN_TRANSITION_RANGE
    from mgcore.base.validate import check_number

    check_number(args.min_transition, "--min-transition-s", lo=0.0, hi=MIN_TRANSITION_RANGE[1], unit="s")
    from app.state import MOMENTUM_WEIGHT_RANGE

    check_number(args.momentum_weight, "--momentum-weight", lo=0.0, hi=MOMENTUM_WEIGHT_RANGE[1])


def load_options(args: argparse.Namespace) -> dict:
    """The loading options of add_data_args that a session passes to mgcore.motion.dataset.load_motions."""
    return {"trim": getattr(args, "trim", "auto"), "root_offset": getattr(args, "root_offset", "replace"),
            "group_by": getattr(args, "group_by", "names")}


def run(args: argparse.Namespace) -> int:
    from app.record import RecordError, RecordOptions, check_outputs, load_script, parse_size, record

    check_control_args(args)

    try:
        opts = RecordOptions(
            folder=data_dir(args), seconds=args.seconds, seed=args.seed, mode=args.mode, pc=args.pc, lin=args.lin,
            ang=args.ang, size=parse_size(args.size), fps=args.fps, ui=not args.no_ui, out=Path(args.out),
            mp4=Path(args.mp4) if args.mp4 else None, script=load_script(args.script) if args.script else [],
            script_path=args.script, data_fps=args.fps, scale=args.scale, group=args.group, body=args.body,
            mass=args.mass, use_cache=not args.no_cache,
            cache_dir=args.cache, window=args.window, weights=args.weights, figure=args.figure,
            blend_tint=args.blend_tint, min_transition_s=args.min_transition, cleanup=not args.no_cleanup,
            method=args.method, momentum_weight=args.momentum_weight, **load_options(args))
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
