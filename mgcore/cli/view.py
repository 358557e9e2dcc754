"""`mg view [DIR]`: the interactive viewer (glfw window, ImGui panels) walking the motion graph."""

from __future__ import annotations

import argparse
from pathlib import Path

from mgcore.cli.common import CLIError
from mgcore.cli.options import add_command
from mgcore.cli.record import session_fields


def register(sub) -> None:
    p = add_command(sub, "view", help="watch a character walk the motion graph; drag the thresholds live",
                    options=("data", "thresholds", "session"), run=run, description="""
        Open a window where a character walks the pruned motion graph of DIR (default: the built-in data set) in
        real time. Keys: space pause, Left/Right step, +/- speed, R restart with a new seed, F follow/free
        camera, H help, U panels, Esc quit. Mouse: left drag orbit, right or middle drag pan, wheel zoom.
        Control panel: goal mode click the ground, path mode drag a path (Ctrl+drag orbits), W A S D / arrows
        (steer mode) / a gamepad's left stick steer relative to the camera. Needs a display (or Xvfb); see `mg
        record` headless.""")
    p.add_argument("--size", default="1280x720", help="window size WxH (default 1280x720)")
    p.add_argument("--no-ui", action="store_true", help="start with the panels hidden (U shows them)")
    p.add_argument("--frames", type=int, default=None, metavar="N",
                   help="test mode: render N frames (motion advances 1/fps per frame), then exit")
    p.add_argument("--screenshot", default=None, metavar="PNG", help="with --frames: save the last frame")
    p.add_argument("--no-vsync", action="store_true", help="do not wait for vertical sync (benchmarks)")
    p.add_argument("--stats", default=None, metavar="JSON", help="write the frame-time breakdown on exit")
    p.add_argument("--script", default=None, metavar="FILE.json",
                   help="timed actions as in `mg record --script` (frame: walking frames from the start), e.g. "
                   '[{"frame": 0, "goal": [3, 2]}]')


def run(args: argparse.Namespace) -> int:
    from app.record import RecordError, load_script, parse_size
    from app.viewer import ViewerError, ViewerOptions, run_viewer

    if args.frames is not None:  # a test run's length is a time budget too: at most an hour at 60 frames/s
        from mgcore.base.validate import SECONDS_MAX, check_int

        args.frames = check_int(args.frames, "--frames", lo=1, hi=int(SECONDS_MAX * 60) + 1)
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
            **session_fields(args), size=parse_size(args.size), frames=args.frames,
            screenshot=Path(args.screenshot) if args.screenshot else None, vsync=not args.no_vsync, fps=args.fps,
            show_ui=not args.no_ui, stats_out=Path(args.stats) if args.stats else None,
            script=load_script(args.script) if args.script else [])
        return run_viewer(opts)
    except (ViewerError, RecordError) as exc:
        raise CLIError(str(exc)) from None
