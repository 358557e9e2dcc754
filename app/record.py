"""`mg record`: play a walk session headless through EGL and write frames (PNG or MP4) plus session.json.

Same renderer, scene, session and UI code as the viewer; only the framebuffer (offscreen) and the clock differ:
the recorder advances by exactly 1/fps per frame, so a session is deterministic (timings aside, under "timings").
"""

from __future__ import annotations

import contextlib
import json
import math
import sys
import time
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from app.control_actions import SCRIPT_CHECKS as CONTROL_CHECKS
from app.live_quality import MAX_RING
from app.loader import SessionOptions
from app.state import MODES, SPEED_RANGE, AppState
from mgcore.base.atomic import atomic_write_json

CONTROL_ACTIONS = tuple(CONTROL_CHECKS)

EGL_PACKAGES = "libegl1 libgl1"
SCRIPT_ACTIONS = ("pc", "lin", "ang", "mode", "key", "speed", "restart", "show", "figure",
                  *CONTROL_ACTIONS)   # goal, path, steer, control, min_transition_s, cleanup, method, momentum_weight
                                      # (app/control_actions.py)
# Panels are laid out on a virtual 720-px-high display scaled to the frame, but never below this scale: the 13 px
# font stays legible (>= 10 px) on small frames such as 640x360, where the panels then take more of the frame.
MIN_UI_SCALE = 0.8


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
    figure: str = "body"    # "body" or "stick"
    blend_tint: bool = False


def parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise RecordError(f"--size must look like 1280x720, got {text!r}") from None
    if not (16 <= w <= 8192 and 16 <= h <= 8192):
        raise RecordError(f"--size must be between 16x16 and 8192x8192, got {text!r}")
    return w, h


def ui_scale_for_height(h: int) -> float:
    """Frame pixels per ImGui unit: the panels are laid out on a virtual display 720 units high scaled to the frame
    (the 1280x720 layout on any frame size), but never below MIN_UI_SCALE, so the text stays legible."""
    return max(h / 720.0, MIN_UI_SCALE)


def load_script(path: str) -> list[dict]:
    """A JSON list of timed actions, each {"frame": N, <action>: value} (or "time_s" instead of "frame")."""
    from mgcore.base.validate import ValidationError, read_text_file

    try:
        actions = json.loads(read_text_file(path, "script"))
    except ValidationError as exc:
        raise RecordError(str(exc)) from None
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
        when = act.get("frame", act.get("time_s"))
        if "frame" in act and "time_s" in act:
            raise RecordError(f"{where}: give \"frame\" or \"time_s\", not both")
        if isinstance(when, bool) or not isinstance(when, (int, float)) or not math.isfinite(when) or when < 0 \
                or ("frame" in act and not float(when).is_integer()):
            what = "\"frame\" must be a whole number" if "frame" in act else "\"time_s\" must be a number"
            raise RecordError(f"{where}: {what} >= 0, got {when!r}")
        if (problem := _check_core_action(kinds[0], act[kinds[0]])) is not None:
            raise RecordError(f"{where} ({kinds[0]}): {problem}")
        if kinds[0] in CONTROL_CHECKS and (problem := CONTROL_CHECKS[kinds[0]](act[kinds[0]])) is not None:
            raise RecordError(f"{where}: {kinds[0]}: {problem}")
    return actions


def _number_problem(value, lo: float, hi: float | None = None) -> str | None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        return f"must be a finite number, got {value!r}"
    if hi is not None and not lo <= value <= hi:
        return f"must be from {lo:g} to {hi:g}, got {value!r}"
    if value < lo:
        return f"must be >= {lo:g}, got {value!r}"
    return None


def _check_core_action(kind: str, value) -> str | None:
    """Why the value of a pc/lin/ang/mode/key/speed/restart/show/figure action is wrong, or None."""
    from app import ui
    from app.state import FIGURES, SPEED_RANGE

    if kind in ("pc", "lin", "ang"):
        return _number_problem(value, 0.0)
    if kind == "speed":
        return _number_problem(value, *SPEED_RANGE)
    if kind == "mode" and value not in MODES:
        return f"must be one of {', '.join(MODES)}, got {value!r}"
    if kind == "figure" and value not in FIGURES:
        return f"must be one of {', '.join(FIGURES)}, got {value!r}"
    if kind == "key" and (not isinstance(value, str) or value.lower() not in ui.KEY_NAMES):
        return f"must be one of {', '.join(ui.KEY_NAMES)}, got {value!r}"
    if kind == "restart" and value is not None and (isinstance(value, bool) or not isinstance(value, int)
                                                    or not 0 <= value < 2**63):
        return f"is a seed (a whole number >= 0) or null for the next seed, got {value!r}"
    if kind == "show":
        if not isinstance(value, dict) or not value:
            return f"must be an object of overlay names and true/false, got {value!r}"
        names = sorted(f.name[5:] for f in fields(AppState) if f.name.startswith("show_"))
        for name, on in value.items():
            if name not in names:
                return f"unknown overlay {name!r}; overlays are {', '.join(names)}"
            if not isinstance(on, bool):
                return f"overlay {name!r} must be true or false, got {on!r}"
    return None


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
    elif "figure" in action:
        ui.set_figure(state, action["figure"])
    elif any(k in action for k in CONTROL_ACTIONS):
        from app.control_actions import apply_script_action

        kind = next(k for k in CONTROL_ACTIONS if k in action)
        apply_script_action(state, kind, action[kind])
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


class _FrameSink:
    """PNG frames (encoded by a background thread: zlib releases the GIL, so encoding overlaps the next frame's
    rendering) or one MP4 (imageio-ffmpeg's bundled ffmpeg, its own process). `encode_ms[i]` is frame i's cost."""

    def __init__(self, out: Path, mp4: Path | None, size: tuple[int, int], fps: float, n_frames: int,
                 names: tuple[Path, Path | None] | None = None):
        self.out, self.mp4, self.size = out, mp4, size
        self._names = names or (out, mp4)  # the outputs' own names for messages (out and mp4 are temp places)
        self.encode_ms = [0.0] * n_frames
        self._writer = None
        self._queue = None
        self._error: BaseException | None = None
        if mp4 is not None:
            import imageio_ffmpeg

            mp4.parent.mkdir(parents=True, exist_ok=True)
            self._writer = imageio_ffmpeg.write_frames(str(mp4), size, fps=fps, codec="libx264", pix_fmt_in="rgb24",
                                                       quality=7, macro_block_size=2, ffmpeg_log_level="quiet",
                                                       output_params=["-f", "mp4"])   # the temp name ends in .tmp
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
            if self._error is not None:
                continue  # after the first failure (a full disk) nothing more is written: the folder is dropped
            t0 = time.perf_counter()
            try:
                # Encoded in memory, written through a file object closed here: a failing write (ENOSPC) raises
                # once, in this thread, never again from an imageio plugin's __del__ at exit.
                _write_bytes(self.out / f"frame_{index:05d}.png",
                             iio.imwrite("<bytes>", rgb, extension=".png", compress_level=1))
            except BaseException as exc:  # noqa: BLE001 - re-raised in the recording thread
                self._error = exc
            self.encode_ms[index] = (time.perf_counter() - t0) * 1e3

    def write(self, index: int, rgb: np.ndarray) -> None:
        if self._error is not None:
            raise RecordError(f"{self._names[0]}: cannot write frame {index} ({_reason(self._error)})")
        if self._writer is not None:
            t0 = time.perf_counter()
            try:
                self._writer.send(np.ascontiguousarray(rgb).tobytes())
            except (OSError, RuntimeError) as exc:   # ffmpeg quit (BrokenPipeError, or imageio-ffmpeg's report)
                raise RecordError(f"{self._names[1]}: cannot write frame {index}: ffmpeg stopped "
                                  f"({_reason(exc)})") from None
            self.encode_ms[index] = (time.perf_counter() - t0) * 1e3
        else:
            self._queue.put((index, rgb))

    def close(self) -> None:
        if self._writer is not None:
            try:
                self._writer.close()  # ffmpeg writes the MP4's index now: a full disk fails here
            except (OSError, RuntimeError) as exc:
                raise RecordError(f"{self._names[1]}: cannot write the video ({_disk_reason(exc)})") from None
        else:
            self._queue.put(None)
            self._thread.join()
        if self._error is not None:
            raise RecordError(f"{self._names[0]}: cannot write the frames ({_reason(self._error)})")

    def abort(self) -> None:
        """Stop after an error or Ctrl-C: ffmpeg is killed rather than left to finish a file that is thrown away."""
        if self._writer is not None:
            try:
                self._writer.throw(KeyboardInterrupt())   # imageio-ffmpeg kills ffmpeg on KeyboardInterrupt
            except BaseException:  # noqa: BLE001 - the writer re-raises it; nothing more to stop
                pass
        else:
            self._queue.put(None)
            self._thread.join()


def _write_bytes(path: Path, data: bytes) -> None:
    with open(path, "wb") as f:
        f.write(data)


def _reason(exc: BaseException) -> str:
    """An OS error's reason in a few words ("No space left on device"), else the error's first line."""
    if isinstance(exc, OSError) and exc.strerror:
        return exc.strerror
    return (str(exc).strip().splitlines() or [type(exc).__name__])[0]


def _disk_reason(exc: BaseException) -> str:
    """ffmpeg reports a full disk inside a long log: say it in three words when it is there."""
    text = str(exc)
    return "No space left on device" if "No space left" in text else _reason(exc)


def check_outputs(out: Path, mp4: Path | None, force: bool = False) -> None:
    """--out (a folder replaced as a whole) and --mp4 (a file), refused in one line before any work: a file given as
    the folder, a folder as the MP4, foreign files in the folder, an unwritable place (mgcore.base.validate)."""
    from mgcore.base.validate import ValidationError, check_output_dir, check_output_file

    patterns = ["frame_*.png", "session.json"]
    if (out / "session.json").is_file():   # an earlier recording: its MP4 (README: --mp4 OUTDIR/walk.mp4) goes too
        patterns.append("*.mp4")
    try:
        if mp4 is not None:
            check_output_file(mp4, "mp4", force=force, option="--mp4")
            if _inside(mp4, out):
                patterns.append(str(mp4.resolve().relative_to(out.resolve()).parts[0]))
        check_output_dir(out, patterns, force=force, option="--out")
    except ValidationError as exc:
        raise RecordError(str(exc)) from None


def _inside(path: Path, folder: Path) -> bool:
    return path.resolve().is_relative_to(folder.resolve())


def _open_outputs(stack, out: Path, mp4: Path | None) -> tuple[Path, Path | None]:
    """Temp places for the outputs, moved into place when `stack` closes without an error (an interrupted recording
    leaves the old output intact, or nothing): OUTDIR as a whole (mgcore.base.atomic.atomic_dir; an MP4 inside it goes
    with it) and an MP4 elsewhere as one file (atomic_path). Returns (temp OUTDIR, temp MP4 or None)."""
    from mgcore.base.atomic import atomic_dir, atomic_path

    tmp_out = stack.enter_context(atomic_dir(out))
    if mp4 is None:
        return tmp_out, None
    if _inside(mp4, out):
        return tmp_out, tmp_out / mp4.resolve().relative_to(out.resolve())
    return tmp_out, stack.enter_context(atomic_path(mp4))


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
        data = load_data(opts.folder, opts.pipeline_options(opts.data_fps), group_id=opts.group)
    except LoadFailure as exc:
        raise RecordError(str(exc)) from None
    from mgcore.synthesis.graph import DEFAULT_ANG, DEFAULT_LIN, DEFAULT_PC

    state = AppState(mode=opts.mode, pc=DEFAULT_PC if opts.pc is None else opts.pc,
                     lin=DEFAULT_LIN if opts.lin is None else opts.lin,
                     ang=DEFAULT_ANG if opts.ang is None else opts.ang, seed=opts.seed, show_ui=opts.ui,
                     figure=opts.figure, show_blend_tint=opts.blend_tint,
                     min_transition_s=opts.min_transition_s, cleanup=opts.cleanup, method=opts.method,
                     momentum_weight=opts.momentum_weight)
    motion_fps = float(data.group.fps)
    if opts.fps == 0:   # the clips' own rate
        opts.fps = motion_fps
    n_frames = int(round(opts.seconds * opts.fps))
    # Keep every walk frame (up to MAX_RING) for the walk's quality numbers in session.json; x4: the top speed.
    ring = min(MAX_RING, int(math.ceil(opts.seconds * motion_fps * SPEED_RANGE[1])) + 16)
    session = WalkSession(state, data, threaded=False, smooth=abs(motion_fps - opts.fps) > 1e-9, quality_frames=ring,
                          live_quality=opts.ui)   # without the panels only the final numbers are needed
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
        ui_scale = ui_scale_for_height(h)
        io.display_size = (w / ui_scale, h / ui_scale)
        io.display_framebuffer_scale = (ui_scale, ui_scale)
        io.delta_time = 1.0 / opts.fps
        ui = ImGuiRenderer(ctx)
    try:
        camera = OrbitCamera()
        camera.snap_to(session.camera_focus())
        outputs = contextlib.ExitStack()
        tmp_out, tmp_mp4 = _open_outputs(outputs, opts.out, opts.mp4)
        try:
            sink = _FrameSink(tmp_out, tmp_mp4, opts.size, opts.fps, n_frames, names=(opts.out, opts.mp4))
        except BaseException:
            outputs.__exit__(*sys.exc_info())
            raise

        actions = sorted(opts.script, key=lambda a: a.get("frame", round(a.get("time_s", 0) * opts.fps)))
        script_log, graph_changes, live_avg, shown_walk_frame = [], [], [], []
        trajectory, path_error = [], []   # the shown root's [x, z] (m) and the path error (m, path mode) per frame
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
                # The first recorded frame that shows the transition's blend (footskate cleanup makes the walk, and
                # its log, run up to ~0.8 s ahead of the frames shown).
                while n_logged < len(log) and log[n_logged].frame <= session.frame_index:
                    d = log[n_logged].to_dict()
                    d["walk_frame"] = d.pop("frame")
                    transitions.append({**d, "record_frame": i})
                    n_logged += 1
                camera.update_follow(session.camera_focus(), 1.0 / opts.fps)
                if i == 0 and ui is not None:
                    _lay_out_panels(state, session, (w / ui_scale, h / ui_scale))
                t1 = time.perf_counter()
                draw_frame(fbo, opts.size, scene, camera, session, state, ui,
                           (w / ui_scale, h / ui_scale) if ui is not None else None, sync=True)
                rgb = np.frombuffer(fbo.read(components=3), np.uint8).reshape(h, w, 3)[::-1]
                t2 = time.perf_counter()
                sink.write(i, rgb)
                render_ms.append((t2 - t1) * 1e3)
                live_avg.append(state.avg_distance)
                shown_walk_frame.append(session.frame_index)
                trajectory.append(session.root_m[[0, 2]].tolist())
                path_error.append(state.path_error_m)
                gl_error = ctx.error
                if gl_error != "GL_NO_ERROR":
                    raise RecordError(f"OpenGL error at frame {i}: {gl_error}")
            quality = session.quality.measure(None)   # the whole walk shown (since the last restart)
        except BaseException:   # an error or Ctrl-C: the temp outputs are removed, the old ones stay
            session.close()
            sink.abort()
            outputs.__exit__(*sys.exc_info())
            raise
        session.close()
        try:
            sink.close()
        except BaseException:
            outputs.__exit__(*sys.exc_info())
            raise
        encode_ms = sink.encode_ms
        total_s = time.perf_counter() - t_start
        g = data.group
        start = graph_changes[0]["params"]
        result = {
            "dataset": {"folder": str(opts.folder), "group": int(g.id), "clips": list(g.clip_names),
                        "frames": int(g.n_frames), "fps": motion_fps, "unit_scale_m": [float(s) for s in g.scale_to_m],
                        "body_mass_kg": float(data.body.total_mass_kg),
                        "load_errors": [str(e) for e in data.result.errors]},
            "parameters": {"seconds": opts.seconds, "seed": opts.seed, **start, "size": list(opts.size),
                           "fps": opts.fps, "ui": opts.ui, "mp4": str(opts.mp4) if opts.mp4 else None,
                           "script": opts.script_path,
                           "window": int(data.db.window), "figure": opts.figure, "blend_tint": opts.blend_tint},
            "frames": n_frames,
            "graph_stats": graph_changes[0]["stats"],
            "graph_changes": graph_changes,
            "final_graph_stats": state.graph_stats,
            "script": script_log,
            "transitions": transitions,
            "avg_transition_distance": live_avg,
            "walk_frame": shown_walk_frame,
            "trajectory": trajectory,
            "quality": quality,
            "control": {"mode": state.control_mode, "goal_xz": state.goal_xz, "path_xz": state.path_xz,
                        "steer_xz": state.steer_xz if state.control_mode == "steer" else None,
                        "reached": state.control_reached,
                        "path_error_m": path_error if any(np.isfinite(e) for e in path_error) else None,
                        "min_transition_s": state.min_transition_s, "cleanup": state.cleanup,
                        "method": state.method, "momentum_weight": state.momentum_weight,
                        "message": state.control_message},
            "timings": {
                "render_ms": [round(v, 3) for v in render_ms],
                "encode_ms": [round(v, 3) for v in encode_ms],
                "walk_ms": [round(v, 3) for v in walk_ms],
                "mean_render_ms": float(np.mean(render_ms)), "mean_encode_ms": float(np.mean(encode_ms)),
                "mean_walk_ms": float(np.mean(walk_ms)), "total_s": total_s,
                "render_fps": 1e3 / max(float(np.mean(render_ms)), 1e-9), "renderer": ctx.info["GL_RENDERER"],
            },
        }
        _commit(outputs, tmp_out / "session.json", result, opts.out)
    finally:   # also after an error: an in-process caller (tests, notebooks) keeps no GL or ImGui state of ours
        scene.release()
        if ui is not None:
            ui.release()
            from imgui_bundle import imgui, implot

            implot.destroy_context()
            imgui.destroy_context()
        ctx.release()
    return result


def _commit(outputs: contextlib.ExitStack, session_json: Path, result: dict, out: Path | None = None) -> None:
    """Write session.json beside the frames, then move the outputs into place (or remove them on an error)."""
    try:
        atomic_write_json(session_json, result)
    except BaseException as exc:
        outputs.__exit__(*sys.exc_info())
        if isinstance(exc, OSError):
            raise RecordError(f"{out or session_json.parent}: cannot write session.json ({_reason(exc)})") from None
        raise
    try:
        outputs.close()
    except OSError as exc:
        raise RecordError(f"{out or session_json.parent}: cannot move the recording into place "
                          f"({_reason(exc)})") from None


def _lay_out_panels(state: AppState, session, display_size: tuple[float, float]) -> None:
    """One ImGui frame that is not drawn: ImGui sizes a window to its content one frame after it first appears
    (and hides it until then), so without this frame 0 of every recording would have no panels."""
    from imgui_bundle import imgui

    from app.ui import draw_ui

    imgui.new_frame()
    draw_ui(state, *display_size, session.heatmap() if state.show_heatmap else None)
    imgui.render()


def _params(state: AppState) -> dict:
    return {"mode": state.mode, "pc": state.pc, "lin": state.lin, "ang": state.ang}
