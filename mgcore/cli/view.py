"""`mg view [DIR]`: the interactive viewer (glfw window, ImGui panels) walking the motion graph."""

from __future__ import annotations

import argparse
from pathlib import Path

from mgcore.cli.build import add_db_args
from mgcore.cli.common import CLIError, add_data_args, data_dir
from mgcore.cli.record import add_control_args, check_control_args, load_options


def register(sub) -> None:
    p = sub.add_parser("view", help="watch a character walk the motion graph; drag the thresholds live",
                       description="Open a window where a character walks the pruned motion graph of DIR (default: "
                       "the built-in data set) in real time. Keys: space pause, Left/Right step, +/- speed, R restart "
                       "with a new seed, F follow/free camera, H help, U panels, Esc quit. Mouse: left drag orbit, "
                       "right or middle drag pan, wheel zoom. Control panel: goal mode click the ground, path mode "
                       "drag a path (Ctrl+drag orbits), W A S D / arrows (steer mode) / a gamepad's left stick steer "
                       "relative to the camera. Needs a display (or Xvfb); see `mg record` headless.")
    add_data_args(p)
    add_db_args(p, memory=False)   # --window, --weights, --cache: the database the graph is built from
    p.add_argument("--mode", choices=("pointcloud", "momentum", "hybrid"), default="hybrid",
                   help="transition metric at start (default hybrid)")
    p.add_argument("--pc", type=float, default=None, help="point-cloud threshold at start, m²")
    p.add_argument("--lin", type=float, default=None, help="linear momentum threshold at start, kg·m/s")
    p.add_argument("--ang", type=float, default=None, help="angular momentum threshold at start, kg·m²/s")
    p.add_argument("--seed", type=int, default=0, help="random walk seed (default 0)")
    p.add_argument("--size", default="1280x720", help="window size WxH (default 1280x720)")
    p.add_argument("--no-ui", action="store_true", help="start with the panels hidden (U shows them)")
    p.add_argument("--no-cache", action="store_true", help="build the distance database in memory, not cached")
    p.add_argument("--figure", choices=("body", "stick"), default="body",
                   help="draw the body's capsules (default) or a stick figure: bones as lines, joints as dots")
    p.add_argument("--blend-tint", action="store_true", help="tint the character while a transition blend plays")
    p.add_argument("--frames", type=int, default=None, metavar="N",
                   help="test mode: render N frames (motion advances 1/fps per frame), then exit")
    p.add_argument("--screenshot", default=None, metavar="PNG", help="with --frames: save the last frame")
    p.add_argument("--no-vsync", action="store_true", help="do not wait for vertical sync (benchmarks)")
    p.add_argument("--stats", default=None, metavar="JSON", help="write the frame-time breakdown on exit")
    p.add_argument("--script", default=None, metavar="FILE.json",
                   help="timed actions as in `mg record --script` (frame: walking frames from the start), e.g. "
                   '[{"frame": 0, "goal": [3, 2]}]')
    add_control_args(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from app.record import RecordError, load_script, parse_size
    from app.viewer import ViewerError, ViewerOptions, run_viewer

    check_control_args(args)
    if args.frames is not None and args.frames < 1:
        raise CLIError("--frames must be >= 1")
    if args.screenshot and args.frames is None:
        raise CLIError("--screenshot needs --frames N")
    from mgcore.base.validate import check_output_file

    force = getattr(args, "force", False)
    if args.screenshot:   # refused before the window opens: a folder, another kind of file, an unwritable place
        check_output_file(args.screenshot, "png", force=force, option="--screenshot")
    if args.stats:
        check_output_file(args.stats, "json", force=force, option="--stats")
    try:
        opts = ViewerOptions(
            folder=data_dir(args), size=parse_size(args.size), frames=args.frames,
            screenshot=Path(args.screenshot) if args.screenshot else None, vsync=not args.no_vsync, seed=args.seed,
            mode=args.mode, pc=args.pc, lin=args.lin, ang=args.ang, fps=args.fps, scale=args.scale,
            group=args.group, body=args.body, mass=args.mass, use_cache=not args.no_cache, show_ui=not args.no_ui,
            stats_out=Path(args.stats) if args.stats else None, cache_dir=args.cache, window=args.window,
            weights=args.weights, figure=args.figure, blend_tint=args.blend_tint,
            script=load_script(args.script) if args.script else [], min_transition_s=args.min_transition,
            cleanup=not args.no_cleanup, method=args.method, momentum_weight=args.momentum_weight,
            **load_options(args))
        return run_viewer(opts)
    except (ViewerError, RecordError) as exc:
        raise CLIError(str(exc)) from None
