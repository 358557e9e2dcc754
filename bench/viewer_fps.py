"""Viewer speed (issue #6): frames/s of `mg view` at 1280x720 under Xvfb (Mesa llvmpipe), UI and ImPlot visible.

1. Runs `mg view DIR --frames N --no-vsync --stats JSON` in a real glfw window on a private Xvfb server and prints
   its frame-time breakdown (walk, scene, ui, present; with --stats each part waits for llvmpipe to finish, so the
   parts are their real costs) and frames/s, and the time of an empty frame (clear + swap) in the same server.
2. In process: the walker + blending cost per frame (`Walker.next_frame()` over a long walk, blends included) as a
   fraction of the 16.7 ms frame budget, and the latency from a threshold change to new graph stats through the
   background graph builder (the UI must see them within 100 ms).
3. With --steer (issue 15: >= 60 fps while steering): the same window while the character is steered, with a new
   direction every frame (a `mg view --script` of steer actions turning once every 6 s, what held keys under an
   orbiting camera ask), and the walker's cost per frame with the steering controller deciding at each node.

4. With --phases: in process, offscreen through EGL at 1280x720 (the recorder's way, no window), the CPU time per
   frame of each phase — the walk (session.update), the scene frame, the instance upload, the shadow pass, the clear,
   the ground, the shadow patch, the meshes, the UI — each finished on llvmpipe before the next starts, as wall and
   process CPU milliseconds (all threads: llvmpipe's rasterisers included), so that a loaded machine still shows
   where a frame's work goes.

    python bench/viewer_fps.py [DIR] [--frames 600] [--steer] [--phases]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
DEFAULT_DIR = ROOT.parent / "shared" / "data" / "bvh" / "games105"


def _xvfb():
    for n in range(90, 200):
        if not Path(f"/tmp/.X11-unix/X{n}").exists() and not Path(f"/tmp/.X{n}-lock").exists():
            proc = subprocess.Popen(["Xvfb", f":{n}", "-screen", "0", "1280x720x24", "-nolisten", "tcp"],
                                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            for _ in range(200):
                if Path(f"/tmp/.X11-unix/X{n}").exists():
                    return proc, f":{n}"
                time.sleep(0.05)
            proc.kill()
    raise SystemExit("could not start Xvfb")


EMPTY_WINDOW = """
import time, imgui_bundle, glfw, moderngl
glfw.init()
for hint, v in ((glfw.CONTEXT_VERSION_MAJOR, 3), (glfw.CONTEXT_VERSION_MINOR, 3),
                (glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE), (glfw.OPENGL_FORWARD_COMPAT, True)):
    glfw.window_hint(hint, v)
win = glfw.create_window(1280, 720, "empty", None, None)
glfw.make_context_current(win)
glfw.swap_interval(0)
ctx = moderngl.create_context()
for i in range(300):
    if i == 50:
        t0 = time.perf_counter()
    glfw.poll_events()
    ctx.screen.use()
    ctx.clear(0.5, 0.5, 0.5)
    glfw.swap_buffers(win)
print((time.perf_counter() - t0) / 250 * 1e3)
"""


def steer_script(frames: int, fps: float = 30.0, period_s: float = 6.0) -> list[dict]:
    """A steer action every frame, the direction turning once every period_s."""
    a = 2.0 * np.pi * np.arange(frames) / (fps * period_s)
    return [{"frame": int(i), "steer": [float(np.cos(t)), float(np.sin(t))]} for i, t in enumerate(a)]


def window_fps(data_dir: str, frames: int, script: list[dict] | None = None) -> dict:
    if shutil.which("Xvfb") is None:
        raise SystemExit("Xvfb is not installed (apt-get install xvfb)")
    proc, display = _xvfb()
    try:
        with tempfile.TemporaryDirectory() as tmp:
            stats = Path(tmp) / "stats.json"
            env = dict(os.environ, DISPLAY=display, MG_CACHE_DIR=str(Path(tmp) / "cache"))
            extra = []
            if script is not None:
                (Path(tmp) / "script.json").write_text(json.dumps(script))
                extra = ["--script", str(Path(tmp) / "script.json")]
            subprocess.run([sys.executable, "-m", "mgcore.cli", "view", data_dir, "--frames", str(frames),
                            "--no-vsync", "--size", "1280x720", "--stats", str(stats), *extra], check=True, env=env,
                           cwd=ROOT)
            out = json.loads(stats.read_text())
            empty = subprocess.run([sys.executable, "-c", EMPTY_WINDOW], check=True, env=env, cwd=ROOT,
                                   capture_output=True, text=True)
            out["empty_frame_ms"] = float(empty.stdout.strip().splitlines()[-1])
            return out
    finally:
        proc.terminate()
        proc.wait(timeout=5)


def walker_cost(data_dir: str, n: int = 3000, steer: bool = False) -> dict:
    """Walker.next_frame() per frame, footskate cleanup included; with `steer` under the steering controller, given
    a new direction each frame (as the viewer does while keys are held)."""
    from app.loader import load_data
    from mgcore.pipeline import Options
    from mgcore.synthesis.graph import build_graph
    from mgcore.synthesis.walk import Walker

    data = load_data(Path(data_dir), Options(use_cache=False))
    graph = build_graph(data.db, data.group, "hybrid", 0.02, 100.0, 20.0)
    walker = Walker(graph, seed=1, cleanup=True)   # as the viewer walks: footskate cleanup on by default
    directions = np.array([a["steer"] for a in steer_script(n, float(data.group.fps))])
    controller = None
    if steer:
        from mgcore.synthesis.control import make_controller

        controller = make_controller("steer", graph, direction_xz=directions[0], speed_m_s=1.3)
        walker.set_controller(controller)
    t0 = time.perf_counter()
    for i in range(n):
        if controller is not None:
            controller.set_steer(directions[i])
        walker.next_frame()
    per_frame = (time.perf_counter() - t0) / n * 1e3
    return {"walker_ms_per_frame": per_frame, "transitions": len(walker.transitions), "frames": n, "steer": steer}


def phase_profile(data_dir: str, frames: int = 300, steer: bool = True, size=(1280, 720)) -> dict:
    """Mean wall and CPU ms per frame of each phase of a viewer frame (see the module docstring, item 4)."""
    from imgui_bundle import imgui, implot

    from app.camera import OrbitCamera
    from app.imgui_renderer import ImGuiRenderer
    from app.loader import load_data
    from app.record import apply_action, create_egl_context
    from app.renderer import SceneRenderer
    from app.session import WalkSession
    from app.state import AppState
    from app.ui import draw_ui

    ctx = create_egl_context()
    data = load_data(Path(data_dir))
    state = AppState(mode="hybrid", show_ui=True)
    session = WalkSession(state, data, threaded=False)
    scene = SceneRenderer(ctx)
    w, h = size
    fbo = ctx.framebuffer(color_attachments=[ctx.renderbuffer((w, h))], depth_attachment=ctx.depth_renderbuffer((w, h)))
    imgui.create_context()
    implot.create_context()
    io = imgui.get_io()
    io.set_ini_filename(None)
    io.display_size = (w, h)
    io.delta_time = 1.0 / 60
    ui = ImGuiRenderer(ctx)
    camera = OrbitCamera()
    camera.snap_to(session.camera_focus())
    script = steer_script(frames) if steer else []
    wall: dict[str, list[float]] = {}
    cpu: dict[str, list[float]] = {}
    clock = [0.0, 0.0]

    def mark(phase: str) -> None:
        ctx.finish()
        t, c = time.perf_counter(), time.process_time()
        wall.setdefault(phase, []).append((t - clock[0]) * 1e3)
        cpu.setdefault(phase, []).append((c - clock[1]) * 1e3)
        clock[0], clock[1] = t, c

    for i in range(frames):
        if script:
            apply_action(state, script[i])
        clock[0], clock[1] = time.perf_counter(), time.process_time()
        session.update(1.0 / 60)
        camera.update_follow(session.camera_focus(), 1.0 / 60)
        mark("walk")
        frame = session.scene_frame()
        mark("scene frame")
        scene.render(fbo, size, camera, data.model, frame, mark=mark)
        imgui.new_frame()
        draw_ui(state, w, h, None)
        imgui.render()
        ui.render(imgui.get_draw_data(), fbo)
        mark("ui")
    session.close()
    skip = min(30, frames // 4)   # warm-up: first plans, first uploads
    out = {"frames": frames - skip, "steer": steer, "renderer": ctx.info["GL_RENDERER"],
           "wall_ms": {k: float(np.mean(v[skip:])) for k, v in wall.items()},
           "cpu_ms": {k: float(np.mean(v[skip:])) for k, v in cpu.items()}}
    out["wall_ms_total"] = float(sum(out["wall_ms"].values()))
    out["cpu_ms_total"] = float(sum(out["cpu_ms"].values()))
    return out


def rebuild_latency(data_dir: str, trials: int = 20) -> dict:
    from app import ui
    from app.loader import load_data
    from app.session import WalkSession
    from app.state import AppState
    from mgcore.pipeline import Options

    data = load_data(Path(data_dir), Options(use_cache=False))
    state = AppState(mode="hybrid")
    session = WalkSession(state, data, threaded=True)
    lat = []
    for k in range(trials):
        ui.set_threshold(state, "pc", 0.004 + 0.001 * (k % 20))
        t0 = time.perf_counter()
        while state.graph_stats_version != state.graph_params_version:
            session.update(1 / 60)
            time.sleep(0.001)
        lat.append((time.perf_counter() - t0) * 1e3)
    session.close()
    return {"stats_latency_ms_mean": float(np.mean(lat)), "stats_latency_ms_max": float(np.max(lat))}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir", nargs="?", default=str(DEFAULT_DIR))
    ap.add_argument("--frames", type=int, default=600)
    ap.add_argument("--steer", action="store_true", help="steer the character, a new direction every frame")
    ap.add_argument("--phases", action="store_true", help="only the per-phase profile (EGL, offscreen)")
    args = ap.parse_args()
    if args.phases:
        prof = phase_profile(args.dir, args.frames, args.steer)
        print(f"{prof['renderer']}, {os.cpu_count()} CPUs, 1280x720 offscreen, {prof['frames']} frames"
              + (", steering" if args.steer else "") + f", load average {os.getloadavg()[0]:.1f}")
        print(f"  {'phase':14s} {'wall ms':>8s} {'CPU ms':>8s}")
        for k in prof["wall_ms"]:
            print(f"  {k:14s} {prof['wall_ms'][k]:8.2f} {prof['cpu_ms'][k]:8.2f}")
        print(f"  {'frame':14s} {prof['wall_ms_total']:8.2f} {prof['cpu_ms_total']:8.2f}")
        print(json.dumps(prof))
        return 0
    win = window_fps(args.dir, args.frames, steer_script(args.frames) if args.steer else None)
    walk = walker_cost(args.dir, steer=args.steer)
    lat = rebuild_latency(args.dir)
    m = win["mean_ms"]
    print(f"{win['renderer']}, {os.cpu_count()} CPUs, window {win['size'][0]}x{win['size'][1]}, {win['frames']} frames"
          + (", steering (a new direction every frame)" if args.steer else ""))
    print(f"  {win['fps']:.1f} frames/s: frame {m['frame']:.2f} ms = walk {m['walk']:.2f} + scene {m['scene']:.2f} "
          f"+ ui {m['ui']:.2f} + present {m['present']:.2f} (+ events, rest)")
    print(f"  CPU time {m['cpu']:.1f} ms/frame over this process's threads (Xvfb's own work not counted): on 2 idle "
          f"cores at most {2e3 / m['cpu']:.0f} frames/s, at least {1e3 / m['cpu']:.0f} if nothing ran in parallel")
    print(f"  empty window (clear + swap, the floor of a frame under Xvfb) {win['empty_frame_ms']:.2f} ms; "
          f"a viewer frame = {m['frame'] / win['empty_frame_ms']:.1f}x it")
    print(f"  walker + blending{' + steering controller' if args.steer else ''}: "
          f"{walk['walker_ms_per_frame']:.3f} ms per frame "
          f"({walk['walker_ms_per_frame'] / 16.7:.1%} of a 60 Hz frame; {walk['transitions']} transitions "
          f"in {walk['frames']} frames)")
    print(f"  threshold change -> new stats in the UI: mean {lat['stats_latency_ms_mean']:.1f} ms, "
          f"max {lat['stats_latency_ms_max']:.1f} ms")
    print(json.dumps({"window": win, "walker": walk, "rebuild": lat}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
