"""Recording speed (issue #7): render + readback at 1280x720 with the UI on Mesa llvmpipe through EGL.

Runs the recorder's own pieces (WalkSession, SceneRenderer, ImGuiRenderer, the UI panels) for N frames and prints the
per-frame breakdown (walk, scene, ui, readback), frames/s with and without the UI, the ratio to an empty frame
(clear + readback: the floor any renderer pays on this machine, measured in the same run), the process CPU time
per frame (all threads, so it does not depend on what else runs on a shared machine), and the encode cost per frame
of PNG and MP4 (imageio-ffmpeg), which comes on top.

    python bench/record_fps.py [DIR] [--frames 300] [--size 1280x720]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
DEFAULT_DIR = ROOT.parent / "shared" / "data" / "bvh" / "games105"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir", nargs="?", default=str(DEFAULT_DIR))
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--size", default="1280x720")
    ap.add_argument("--encode-frames", type=int, default=60)
    args = ap.parse_args()
    w, h = (int(v) for v in args.size.split("x"))

    import moderngl
    from imgui_bundle import imgui, implot

    from app.camera import OrbitCamera
    from app.frame import draw_frame
    from app.imgui_renderer import ImGuiRenderer
    from app.loader import load_data
    from app.renderer import SceneRenderer
    from app.session import WalkSession
    from app.state import AppState
    from mgcore.pipeline import Options

    ctx = moderngl.create_standalone_context(backend="egl")
    data = load_data(Path(args.dir), Options(use_cache=False))
    imgui.create_context()
    implot.create_context()
    io = imgui.get_io()
    io.set_ini_filename(None)
    io.display_size = (w, h)
    io.delta_time = 1 / 30
    ui = ImGuiRenderer(ctx)
    scene = SceneRenderer(ctx)
    fbo = ctx.framebuffer(color_attachments=[ctx.renderbuffer((w, h))], depth_attachment=ctx.depth_renderbuffer((w, h)))

    def run(with_ui: bool, n: int) -> dict:
        state = AppState(show_ui=True)
        session = WalkSession(state, data, threaded=False, smooth=False)
        camera = OrbitCamera()
        camera.snap_to(session.camera_focus())
        parts = {"walk": [], "scene": [], "ui": [], "readback": [], "frame": []}
        cpu0 = None
        for i in range(n + 20):
            if i == 20:
                cpu0 = time.process_time()
            t0 = time.perf_counter()
            session.update(1 / 30)
            camera.update_follow(session.camera_focus(), 1 / 30)
            t1 = time.perf_counter()
            ms = draw_frame(fbo, (w, h), scene, camera, session, state, ui if with_ui else None, sync=True)
            t2 = time.perf_counter()
            fbo.read(components=3)
            t3 = time.perf_counter()
            if i >= 20:   # skip warm-up (shader compile, font atlas)
                parts["walk"].append((t1 - t0) * 1e3)
                parts["scene"].append(ms["scene"])
                parts["ui"].append(ms["ui"])
                parts["readback"].append((t3 - t2) * 1e3 + (t2 - t1) * 1e3 - ms["scene"] - ms["ui"])
                parts["frame"].append((t3 - t0) * 1e3)
        cpu_ms = (time.process_time() - cpu0) * 1e3 / n   # all threads of this process (llvmpipe's included)
        session.close()
        return {**{k: float(np.mean(v)) for k, v in parts.items()}, "cpu": cpu_ms}

    def empty_frame(n: int) -> float:
        ts = []
        for _ in range(n):
            t0 = time.perf_counter()
            fbo.use()
            fbo.clear(0.5, 0.5, 0.5, 1.0, depth=1.0)
            fbo.read(components=3)
            ts.append(time.perf_counter() - t0)
        return float(np.mean(ts)) * 1e3

    floor_ms = empty_frame(100)
    with_ui = run(True, args.frames)
    without = run(False, args.frames)

    # Encoding, on top of rendering: the last frame's pixels, written repeatedly.
    import tempfile

    import imageio.v3 as iio
    import imageio_ffmpeg

    rgb = np.frombuffer(fbo.read(components=3), np.uint8).reshape(h, w, 3)[::-1].copy()
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        for i in range(args.encode_frames // 3):
            iio.imwrite(Path(tmp) / f"f{i}.png", rgb, compress_level=1)   # as app/record.py writes them
        png_ms = (time.perf_counter() - t0) * 1e3 / max(args.encode_frames // 3, 1)
        writer = imageio_ffmpeg.write_frames(str(Path(tmp) / "a.mp4"), (w, h), fps=30, codec="libx264",
                                             quality=7, macro_block_size=2, ffmpeg_log_level="error")
        writer.send(None)
        t0 = time.perf_counter()
        for _ in range(args.encode_frames):
            writer.send(rgb.tobytes())
        writer.close()
        mp4_ms = (time.perf_counter() - t0) * 1e3 / args.encode_frames

    result = {
        "renderer": ctx.info["GL_RENDERER"], "cpus": os.cpu_count(), "size": [w, h], "frames": args.frames,
        "with_ui_ms": with_ui, "no_ui_ms": without,
        "fps_with_ui": 1e3 / with_ui["frame"], "fps_no_ui": 1e3 / without["frame"],
        "empty_frame_ms": floor_ms, "ratio_to_empty_frame": with_ui["frame"] / floor_ms,
        "encode_png_ms": png_ms, "encode_mp4_ms": mp4_ms,
    }
    print(f"{result['renderer']}, {os.cpu_count()} CPUs, {w}x{h}, {args.frames} frames")
    for name, r in (("with UI", with_ui), ("no UI", without)):
        print(f"  {name:8s} {1e3 / r['frame']:6.1f} frames/s  ({r['frame']:.2f} ms: walk {r['walk']:.2f}, "
              f"scene {r['scene']:.2f}, ui {r['ui']:.2f}, readback {r['readback']:.2f})")
    for name, r in (("with UI", with_ui), ("no UI", without)):
        print(f"  {name:8s} CPU time {r['cpu']:.1f} ms/frame over all threads: on 2 idle cores at most "
              f"{2e3 / r['cpu']:.0f} frames/s, at least {1e3 / r['cpu']:.0f} if nothing ran in parallel")
    print(f"  empty frame (clear + readback) {floor_ms:.2f} ms; with UI = {result['ratio_to_empty_frame']:.1f}x it")
    print(f"  encode on top: PNG {png_ms:.1f} ms/frame, MP4 (libx264) {mp4_ms:.1f} ms/frame")
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
