"""`mg record`: play a walk session headless through EGL and write frames (PNG or MP4) plus session.json.

Same renderer, scene, session and UI code as the viewer; only the framebuffer (offscreen) and the clock differ:
the recorder advances by exactly 1/fps per frame, so a session is deterministic (timings aside, under "timings").
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from app.loader import SessionOptions
from app.state import MODES, AppState
from mgcore.atomic import atomic_write_text

EGL_PACKAGES = "libegl1 libgl1"
SCRIPT_ACTIONS = ("pc", "lin", "ang", "mode", "key", "speed", "restart", "show")


class RecordError(Exception):
    """A user-facing one-line error."""


@dataclass
class RecordOptions(SessionOptions):
    seconds: float = 10.0
    size: tuple[int, int] = (1280, 720)
    fps: float = 30.0  # recording rate
    ui: bool = True
    out: Path = Path("record")
    mp4: Path | None = None
    script: list[dict] = field(default_factory=list)
    script_path: str | None = None
    data_fps: float = 30.0  # the motion's working rate


def parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise RecordError(f"--size must look like 1280x720, got {text!r}") from None
    if not (16 <= w <= 8192 and 16 <= h <= 8192):
        raise RecordError(f"--size must be between 16x16 and 8192x8192, got {text!r}")
    return w, h


def load_script(path: str) -> list[dict]:
    """A JSON list of timed actions, each {"frame": N, <action>: value} (or "time_s" instead of "frame")."""
    try:
        actions = json.loads(Path(path).read_text())
    except OSError as exc:
        raise RecordError(f"{path}: {exc.strerror or exc}") from None
    except json.JSONDecodeError as exc:
        raise RecordError(f"{path}:{exc.lineno}: not valid JSON ({exc.msg})") from None
    if not isinstance(actions, list):
        raise RecordError(f"{path}: a script is a JSON list of actions")
    for n, act in enumerate(actions):
        where = f"{path}: action {n}"
        if not isinstance(act, dict) or not ("frame" in act or "time_s" in act):
            raise RecordError(f"{where}: needs \"frame\" (or \"time_s\") and one of {', '.join(SCRIPT_ACTIONS)}")
        kinds = [k for k in act if k not in ("frame", "time_s")]
        if len(kinds) != 1 or kinds[0] not in SCRIPT_ACTIONS:
            raise RecordError(f"{where}: exactly one of {', '.join(SCRIPT_ACTIONS)} expected, got {kinds}")
        if kinds[0] == "mode" and act["mode"] not in MODES:
            raise RecordError(f"{where}: mode must be one of {', '.join(MODES)}")
    return actions


def apply_action(state: AppState, action: dict) -> None:
    """Apply one scripted action through the UI's own callbacks (app.ui), as a user's click or key would."""
    from app import ui

    if "pc" in action or "lin" in action or "ang" in action:
        name = next(k for k in ("pc", "lin", "ang") if k in action)
        ui.set_threshold(state, name, float(action[name]))
    elif "mode" in action:
        ui.set_mode(state, action["mode"])
    elif "key" in action:
        ui.handle_key(state, str(action["key"]).lower())
    elif "speed" in action:
        ui.set_speed(state, float(action["speed"]))
    elif "restart" in action:
        ui.restart(state, action["restart"])
    elif "show" in action:
        for name, value in dict(action["show"]).items():
            if not hasattr(state, f"show_{name}"):
                raise RecordError(f"script: unknown overlay {name!r}")
            setattr(state, f"show_{name}", bool(value))


def create_egl_context():
    """A headless moderngl context on EGL, or a RecordError naming the packages to install."""
    try:
        import moderngl
    except ImportError as exc:
        raise RecordError(f"moderngl is not installed ({exc}); pip install moderngl") from None
    try:
        ctx = moderngl.create_standalone_context(backend="egl", require=330)
    except Exception as exc:  # glcontext raises plain Exceptions with the EGL error text
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise RecordError(f"no headless OpenGL through EGL ({msg}); install the system packages {EGL_PACKAGES} "
                          "(Debian/Ubuntu: apt-get install libegl1 libgl1)") from None
    return ctx


def _clean(obj):
    """JSON-safe: NaN/inf become None, numpy scalars become Python numbers."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _clean(obj.tolist())
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, Path):
        return str(obj)
    return obj


def _write_json_atomic(path: Path, obj) -> None:
    atomic_write_text(path, json.dumps(_clean(obj), indent=1, allow_nan=False) + "\n")


class _FrameSink:
    """PNG frames (encoded by a background thread: zlib releases the GIL, so encoding overlaps the next frame's
    rendering) or one MP4 (imageio-ffmpeg's bundled ffmpeg, its own process). `encode_ms[i]` is frame i's cost."""

    def __init__(self, out: Path, mp4: Path | None, size: tuple[int, int], fps: float, n_frames: int):
        self.out, self.mp4, self.size = out, mp4, size
        self.encode_ms = [0.0] * n_frames
        self._writer = None
        self._queue = None
        self._error: BaseException | None = None
        if mp4 is not None:
            import imageio_ffmpeg

            mp4.parent.mkdir(parents=True, exist_ok=True)
            self._writer = imageio_ffmpeg.write_frames(str(mp4), size, fps=fps, codec="libx264", pix_fmt_in="rgb24",
                                                       quality=7, macro_block_size=2, ffmpeg_log_level="error")
            self._writer.send(None)
        else:
            import queue
            import threading

            self._queue = queue.Queue(maxsize=4)
            self._thread = threading.Thread(target=self._encode_pngs, name="png-writer", daemon=True)
            self._thread.start()

    def _encode_pngs(self) -> None:
        import imageio.v3 as iio

        while True:
            item = self._queue.get()
            if item is None:
                return
            index, rgb = item
            t0 = time.perf_counter()
            try:
                iio.imwrite(self.out / f"frame_{index:05d}.png", rgb, compress_level=1)
            except BaseException as exc:  # noqa: BLE001 - re-raised in the recording thread
                self._error = exc
            self.encode_ms[index] = (time.perf_counter() - t0) * 1e3

    def write(self, index: int, rgb: np.ndarray) -> None:
        if self._error is not None:
            raise RecordError(f"cannot write frame {index}: {self._error}")
        if self._writer is not None:
            t0 = time.perf_counter()
            self._writer.send(np.ascontiguousarray(rgb).tobytes())
            self.encode_ms[index] = (time.perf_counter() - t0) * 1e3
        else:
            self._queue.put((index, rgb))

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
        else:
            self._queue.put(None)
            self._thread.join()
        if self._error is not None:
            raise RecordError(f"cannot write the frames: {self._error}")


def record(opts: RecordOptions, log=print) -> dict:
    """Run a recording session; returns the session dict that is written to OUTDIR/session.json."""
    from app.camera import OrbitCamera
    from app.frame import draw_frame
    from app.loader import LoadFailure, load_data
    from app.renderer import SceneRenderer
    from app.session import WalkSession

    if opts.seconds <= 0 or opts.fps < 0:
        raise RecordError("--seconds must be > 0 and --fps >= 0")
    if opts.mode not in MODES:
        raise RecordError(f"--mode must be one of {', '.join(MODES)}")
    ctx = create_egl_context()   # before loading: a missing EGL fails fast
    try:
        data = load_data(opts.folder, fps=opts.data_fps, scale=opts.scale, group_id=opts.group,
                         body_table=opts.body, mass_kg=opts.mass, window=opts.window, weights=opts.weights,
                         use_cache=opts.use_cache,
                         cache_dir=opts.cache_dir)
    except LoadFailure as exc:
        raise RecordError(str(exc)) from None
    from mgcore.graph import DEFAULT_ANG, DEFAULT_LIN, DEFAULT_PC

    state = AppState(mode=opts.mode, pc=DEFAULT_PC if opts.pc is None else opts.pc,
                     lin=DEFAULT_LIN if opts.lin is None else opts.lin,
                     ang=DEFAULT_ANG if opts.ang is None else opts.ang, seed=opts.seed, show_ui=opts.ui)
    motion_fps = float(data.group.fps)
    if opts.fps == 0:   # the clips' own rate
        opts.fps = motion_fps
    n_frames = int(round(opts.seconds * opts.fps))
    session = WalkSession(state, data, threaded=False, smooth=abs(motion_fps - opts.fps) > 1e-9)
    w, h = opts.size
    scene = SceneRenderer(ctx)
    fbo = ctx.framebuffer(color_attachments=[ctx.renderbuffer((w, h))], depth_attachment=ctx.depth_renderbuffer((w, h)))
    ui = None
    if opts.ui:
        from imgui_bundle import imgui, implot

        from app.imgui_renderer import ImGuiRenderer

        imgui.create_context()
        implot.create_context()
        io = imgui.get_io()
        io.set_ini_filename(None)
        # Lay the panels out on a virtual display at least 720 px high, scaled to the frame: small test frames show
        # the same layout as a 1280x720 one.
        ui_scale = min(1.0, h / 720.0)
        io.display_size = (w / ui_scale, h / ui_scale)
        io.display_framebuffer_scale = (ui_scale, ui_scale)
        io.delta_time = 1.0 / opts.fps
        ui = ImGuiRenderer(ctx)
    camera = OrbitCamera()
    camera.snap_to(session.camera_focus())
    opts.out.mkdir(parents=True, exist_ok=True)
    sink = _FrameSink(opts.out, opts.mp4, opts.size, opts.fps, n_frames)

    actions = sorted(opts.script, key=lambda a: a.get("frame", round(a.get("time_s", 0) * opts.fps)))
    script_log, graph_changes, live_avg, shown_walk_frame = [], [], [], []
    render_ms, walk_ms = [], []
    stats_version = state.graph_stats_version
    graph_changes.append({"frame": 0, "params": _params(state), "stats": state.graph_stats})
    transitions: list[dict] = []
    log_id, n_logged = None, 0   # the walker's transition log (a scripted restart brings a new one)
    a = 0
    t_start = time.perf_counter()
    try:
        for i in range(n_frames):
            applied = []
            while a < len(actions) and actions[a].get("frame", round(actions[a].get("time_s", 0) * opts.fps)) <= i:
                apply_action(state, actions[a])
                applied.append({"frame": i, "action": actions[a]})
                a += 1
            t0 = time.perf_counter()
            session.update(0.0 if i == 0 else 1.0 / opts.fps)
            walk_ms.append((time.perf_counter() - t0) * 1e3)
            for entry in applied:   # the effect, as the UI shows it after this frame's update
                script_log.append({**entry, "graph_stats_after": state.graph_stats,
                                   "params_after": _params(state), "paused": state.paused, "speed": state.speed})
            if state.graph_stats_version != stats_version:
                stats_version = state.graph_stats_version
                graph_changes.append({"frame": i, "params": _params(state), "stats": state.graph_stats})
            log = session.walker.transitions
            if id(log) != log_id:
                log_id, n_logged = id(log), 0
            for rec in log[n_logged:]:   # first recorded frame that shows the transition's blend
                d = rec.to_dict()
                d["walk_frame"] = d.pop("frame")
                transitions.append({**d, "record_frame": i})
            n_logged = len(log)
            camera.update_follow(session.camera_focus(), 1.0 / opts.fps)
            t1 = time.perf_counter()
            draw_frame(fbo, opts.size, scene, camera, session, state, ui,
                       (w / ui_scale, h / ui_scale) if ui is not None else None, sync=True)
            rgb = np.frombuffer(fbo.read(components=3), np.uint8).reshape(h, w, 3)[::-1]
            t2 = time.perf_counter()
            sink.write(i, rgb)
            render_ms.append((t2 - t1) * 1e3)
            live_avg.append(state.avg_distance)
            shown_walk_frame.append(session.frame_index)
            gl_error = ctx.error
            if gl_error != "GL_NO_ERROR":
                raise RecordError(f"OpenGL error at frame {i}: {gl_error}")
    finally:
        session.close()
        sink.close()
    encode_ms = sink.encode_ms
    total_s = time.perf_counter() - t_start
    g = data.group
    start = graph_changes[0]["params"]
    result = {
        "dataset": {"folder": str(opts.folder), "group": int(g.id), "clips": list(g.clip_names),
                    "frames": int(g.n_frames), "fps": motion_fps, "unit_scale_m": [float(s) for s in g.scale_to_m],
                    "body_mass_kg": float(data.body.total_mass_kg),
                    "load_errors": [str(e) for e in data.result.errors]},
        "parameters": {"seconds": opts.seconds, "seed": opts.seed, **start, "size": list(opts.size), "fps": opts.fps,
                       "ui": opts.ui, "mp4": str(opts.mp4) if opts.mp4 else None, "script": opts.script_path,
                       "window": int(data.db.window)},
        "frames": n_frames,
        "graph_stats": graph_changes[0]["stats"],
        "graph_changes": graph_changes,
        "final_graph_stats": state.graph_stats,
        "script": script_log,
        "transitions": transitions,
        "avg_transition_distance": live_avg,
        "walk_frame": shown_walk_frame,
        "timings": {
            "render_ms": [round(v, 3) for v in render_ms],
            "encode_ms": [round(v, 3) for v in encode_ms],
            "walk_ms": [round(v, 3) for v in walk_ms],
            "mean_render_ms": float(np.mean(render_ms)), "mean_encode_ms": float(np.mean(encode_ms)),
            "mean_walk_ms": float(np.mean(walk_ms)), "total_s": total_s,
            "render_fps": 1e3 / max(float(np.mean(render_ms)), 1e-9), "renderer": ctx.info["GL_RENDERER"],
        },
    }
    _write_json_atomic(opts.out / "session.json", result)
    scene.release()
    if ui is not None:
        ui.release()
        from imgui_bundle import imgui, implot

        implot.destroy_context()
        imgui.destroy_context()
    ctx.release()
    return result


def _params(state: AppState) -> dict:
    return {"mode": state.mode, "pc": state.pc, "lin": state.lin, "ang": state.ang}
