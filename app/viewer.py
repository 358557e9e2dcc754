"""`mg view`: the interactive viewer. A glfw window, the shared scene renderer and ImGui panels, the core walker.

Data loads in a background thread while the window shows a progress bar; graph rebuilds run in another thread
(app.session.GraphBuilder) and the walker switches graphs at its next node. All input goes through ImGui's IO
(the imgui-bundle glfw backend feeds it), so the camera only reacts when the cursor is not over a panel.

Test mode: `--frames N --screenshot out.png` renders N frames after the data is ready, advancing the motion by a
fixed 1/fps per frame (reproducible screenshots), saves the last frame and exits.
"""

from __future__ import annotations

import ctypes
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from app.loader import SessionOptions
from app.state import AppState

DISPLAY_HINT = ("no display: the viewer needs a window (set DISPLAY, run it on a desktop or under `xvfb-run mg view`,"
                " or record headless with `mg record`)")
GL_HINT = "install the system OpenGL packages libgl1 libegl1 (Mesa)"
WALK_AHEAD = 2   # walk frames made ahead on a background thread (app.walk_ahead): re-plans and cleanup off the frame


class ViewerError(Exception):
    """A user-facing one-line error."""


@dataclass
class ViewerOptions(SessionOptions):
    size: tuple[int, int] = (1280, 720)
    frames: int | None = None
    screenshot: Path | None = None
    vsync: bool = True
    fps: float = 30.0  # the motion's working rate
    show_ui: bool = True
    stats_out: Path | None = None   # bench: write the frame-time breakdown as JSON
    script: list[dict] = field(default_factory=list)   # timed actions as in `mg record --script`
    figure: str = "body"            # "body" or "stick"
    blend_tint: bool = False


class _Loader(threading.Thread):
    """Loads the data off the render thread, reporting progress into the AppState."""

    def __init__(self, opts: ViewerOptions, state: AppState, group_id: int | None):
        super().__init__(name="loader", daemon=True)
        self.opts, self.state, self.group_id = opts, state, group_id
        self.data = None
        self.error: str | None = None

    def _progress(self, fraction: float, message: str) -> None:
        self.state.load_progress, self.state.load_message = fraction, message

    def run(self) -> None:
        from app.loader import LoadFailure, load_data

        o = self.opts
        try:
            self.data = load_data(o.folder, o.pipeline_options(o.fps), group_id=self.group_id,
                                  progress=self._progress, build_in_child=True)
        except LoadFailure as exc:
            self.error = str(exc)
        except Exception as exc:  # noqa: BLE001 - shown in the window instead of killing it
            self.error = f"{o.folder}: {type(exc).__name__}: {exc}"


def _open_window(size: tuple[int, int], vsync: bool):
    # imgui_bundle first: it points pyGLFW at its own libglfw, so the C++ backend and glfw share one GLFW.
    import imgui_bundle  # noqa: F401, I001
    import glfw

    glfw.ERROR_REPORTING = "ignore"
    if not glfw.init():
        raise ViewerError(DISPLAY_HINT)
    glfw.window_hint(glfw.CONTEXT_VERSION_MAJOR, 3)
    glfw.window_hint(glfw.CONTEXT_VERSION_MINOR, 3)
    glfw.window_hint(glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE)
    glfw.window_hint(glfw.OPENGL_FORWARD_COMPAT, True)
    glfw.window_hint(glfw.SCALE_TO_MONITOR, True)   # HiDPI: window size in screen coordinates scales
    window = glfw.create_window(size[0], size[1], "mg view", None, None)
    if not window:
        glfw.terminate()
        raise ViewerError(f"could not create an OpenGL 3.3 window; {GL_HINT}")
    glfw.make_context_current(window)
    glfw.swap_interval(1 if vsync else 0)
    return glfw, window


def _handle_input(state: AppState, camera, control=None, gamepad_axes=None) -> None:
    """Keys and mouse from ImGui's IO, only when ImGui does not want them itself. `control` (an
    app.control_ui.ControlInput) reads goal clicks, path strokes, steering keys and the gamepad stick first; a left
    drag it uses for a path does not orbit the camera."""
    from imgui_bundle import imgui

    from app import ui

    io = imgui.get_io()
    used_left = control.handle(state, camera, gamepad_axes) if control is not None else False
    steering = state.control_mode == "steer"   # the arrow keys steer instead of stepping frames
    if not io.want_capture_keyboard:
        keys = {imgui.Key.space: "space", imgui.Key.left_arrow: "left", imgui.Key.right_arrow: "right",
                imgui.Key.keypad_add: "+", imgui.Key.equal: "+", imgui.Key.keypad_subtract: "-",
                imgui.Key.minus: "-", imgui.Key.r: "r", imgui.Key.f: "f", imgui.Key.h: "h", imgui.Key.u: "u",
                imgui.Key.escape: "escape"}
        for key, name in keys.items():
            if steering and name in ("left", "right"):
                continue
            if imgui.is_key_pressed(key, repeat=name in ("left", "right")):
                ui.handle_key(state, name)
    if not io.want_capture_mouse:
        dx, dy = io.mouse_delta.x, io.mouse_delta.y
        if imgui.is_mouse_down(0) and (dx or dy) and not used_left:
            camera.orbit(dx, dy)
        if (imgui.is_mouse_down(1) or imgui.is_mouse_down(2)) and (dx or dy):
            camera.pan(dx, dy, io.display_size.y)
            state.follow = False
        if io.mouse_wheel:
            camera.zoom(io.mouse_wheel)


def run_viewer(opts: ViewerOptions, log=print) -> int:
    from app.camera import OrbitCamera
    from app.control_input import read_gamepad
    from app.control_ui import ControlInput
    from app.frame import draw_frame
    from app.session import WalkSession

    glfw, window = _open_window(opts.size, opts.vsync)
    try:
        import moderngl
        from imgui_bundle import imgui, implot

        from app.imgui_renderer import ImGuiRenderer
        from app.renderer import SceneRenderer

        try:
            ctx = moderngl.create_context(require=330)
        except Exception as exc:  # noqa: BLE001
            raise ViewerError(f"no usable OpenGL 3.3 context ({exc}); {GL_HINT}") from None
        imgui.create_context()
        implot.create_context()
        io = imgui.get_io()
        io.set_ini_filename(None)
        imgui.backends.glfw_init_for_opengl(ctypes.cast(window, ctypes.c_void_p).value, True)
        ui = ImGuiRenderer(ctx)
        scene = SceneRenderer(ctx)

        from mgcore.synthesis.graph import DEFAULT_ANG, DEFAULT_LIN, DEFAULT_PC

        state = AppState(mode=opts.mode, pc=DEFAULT_PC if opts.pc is None else opts.pc,
                         lin=DEFAULT_LIN if opts.lin is None else opts.lin,
                         ang=DEFAULT_ANG if opts.ang is None else opts.ang, seed=opts.seed, show_ui=opts.show_ui,
                         loading=True, folder=str(opts.folder), figure=opts.figure,
                         show_blend_tint=opts.blend_tint, min_transition_s=opts.min_transition_s,
                         cleanup=opts.cleanup, method=opts.method, momentum_weight=opts.momentum_weight)
        camera = OrbitCamera()
        control_input = ControlInput()
        loader = _Loader(opts, state, opts.group)
        loader.start()
        session: WalkSession | None = None
        frames_done = 0
        script = ScriptPlayer(opts.script)
        exit_code = 0
        last_t = time.perf_counter()
        timings: dict[str, list[float]] = {"walk": [], "scene": [], "ui": [], "present": [], "frame": [],
                                           "cpu": []}
        ema: dict[str, float] = {}
        loading_ms: list[float] = []   # frame times while the data loads: the window must stay live
        while not glfw.window_should_close(window) and not state.quit_request:
            t0 = time.perf_counter()
            cpu0 = time.process_time()   # all of this process's threads (llvmpipe's included), not the X server
            glfw.poll_events()
            imgui.backends.glfw_new_frame()
            imgui.new_frame()
            fb_w, fb_h = glfw.get_framebuffer_size(window)
            if fb_w == 0 or fb_h == 0:   # minimised
                imgui.end_frame()
                time.sleep(0.05)
                continue
            _handle_input(state, camera, control_input, read_gamepad(glfw))

            if loader is not None and not loader.is_alive():
                if loader.error:
                    state.error_message = loader.error
                    log(f"mg view: error: {loader.error}", file=sys.stderr)
                    exit_code = 2
                else:
                    if session is not None:
                        session.close()
                    state.error_message = ""
                    session = WalkSession(state, loader.data, threaded=True, walk_ahead=WALK_AHEAD)
                    camera.snap_to(session.camera_focus())
                    last_t = time.perf_counter()   # the walk starts now, not when loading started
                state.loading = False
                loader = None
            if state.group_request is not None and loader is None:
                state.loading, state.load_progress = True, 0.0
                loader = _Loader(opts, state, state.group_request)
                state.group_request = None
                loader.start()

            now = time.perf_counter()
            dt = now - last_t
            last_t = now
            if opts.frames is not None and session is not None:
                dt = 1.0 / session.fps   # test mode: a fixed step, reproducible frames
            t1 = time.perf_counter()
            if session is not None and loader is None:
                script.play(state, session.fps)
                session.update(dt)
                camera.update_follow(session.camera_focus(), dt)
            t2 = time.perf_counter()
            # sync: finishing llvmpipe's rasterisation before the swap measured ~40 % more frames/s under Xvfb than
            # letting the swap wait for it (bench/viewer_fps.py), and it makes the frame-time breakdown honest.
            parts = draw_frame(ctx.screen, (fb_w, fb_h), scene, camera, session if loader is None else None, state,
                               ui, tuple(io.display_size), begin_ui=False, sync=True)
            counting = opts.frames is not None and (session is not None or exit_code) and loader is None
            last = counting and frames_done + 1 >= opts.frames
            if last and opts.screenshot is not None:
                _save_screenshot(ctx, fb_w, fb_h, opts.screenshot)
            t3 = time.perf_counter()
            glfw.swap_buffers(window)
            t4 = time.perf_counter()
            gl_error = ctx.error
            if gl_error != "GL_NO_ERROR":
                raise ViewerError(f"OpenGL error: {gl_error}")
            sample = {"walk": (t2 - t1) * 1e3, "scene": parts["scene"], "ui": parts["ui"],
                      "present": (t4 - t3) * 1e3, "frame": (t4 - t0) * 1e3,
                      "cpu": (time.process_time() - cpu0) * 1e3}
            for k, v in sample.items():
                ema[k] = v if k not in ema else 0.9 * ema[k] + 0.1 * v
                if session is not None:   # the breakdown is of walking frames, not of the loading screen
                    timings[k].append(v)
            if loader is not None:
                loading_ms.append(sample["frame"])
                # The loading screen needs no more than 30 frames/s: leave the CPU to the database build.
                time.sleep(max(0.0, 1 / 30 - (time.perf_counter() - t0)))
            state.frame_ms = {k: ema[k] for k in ("walk", "scene", "ui", "present")}
            state.fps_measured = 1e3 / max(ema["frame"], 1e-6)
            if counting:
                frames_done += 1
                if frames_done >= opts.frames:
                    break
        if opts.stats_out is not None:
            _write_stats(opts.stats_out, timings, loading_ms, ctx, (fb_w, fb_h))
        if session is not None:
            session.close()
        ui.release()
        scene.release()
        imgui.backends.glfw_shutdown()
        implot.destroy_context()
        imgui.destroy_context()
        return exit_code
    finally:
        glfw.destroy_window(window)
        glfw.terminate()


class ScriptPlayer:
    """Timed actions of `mg view --script` (the recorder's format and callbacks, app.record.apply_action): an action
    with "frame": N runs before the N-th walking frame (0: the first), "time_s": t at frame round(t * fps)."""

    def __init__(self, actions: list[dict]):
        self.actions, self.frame, self._next = list(actions), 0, 0
        self._at: list[int] | None = None

    def play(self, state: AppState, fps: float) -> None:
        from app.record import apply_action

        if self._at is None:   # the motion's fps is known once the data has loaded
            self._at = [int(a["frame"]) if "frame" in a else int(round(float(a.get("time_s", 0)) * fps))
                        for a in self.actions]
            order = sorted(range(len(self.actions)), key=self._at.__getitem__)
            self.actions, self._at = [self.actions[i] for i in order], [self._at[i] for i in order]
        while self._next < len(self.actions) and self._at[self._next] <= self.frame:
            apply_action(state, self.actions[self._next])
            self._next += 1
        self.frame += 1


def _save_screenshot(ctx, w: int, h: int, path: Path) -> None:
    import imageio.v3 as iio

    # Reading the default framebuffer directly raises GL_INVALID_OPERATION in moderngl (it selects
    # GL_COLOR_ATTACHMENT0 as read buffer); blit it into an offscreen framebuffer and read that instead.
    fbo = ctx.simple_framebuffer((w, h), components=3)
    ctx.copy_framebuffer(fbo, ctx.screen)
    rgb = np.frombuffer(fbo.read(components=3), np.uint8).reshape(h, w, 3)[::-1]
    fbo.release()
    from mgcore.base.atomic import atomic_write

    # Encoded in memory, written through a file mg closes: a full disk is one OSError, never a second one from an
    # imageio plugin's __del__ at exit; the temp file is removed (atomic_write)
    data = iio.imwrite("<bytes>", rgb, extension=".png")
    atomic_write(path, lambda f: f.write(data), mode="wb")


def _write_stats(path: Path, timings: dict, loading_ms: list[float], ctx, size) -> None:
    warm = {k: v[10:] if len(v) > 20 else v for k, v in timings.items()}   # skip start-up frames
    out = {"renderer": ctx.info["GL_RENDERER"], "size": list(size), "frames": len(timings["frame"]),
           "mean_ms": {k: float(np.mean(v)) if v else None for k, v in warm.items()},
           "p95_ms": {k: float(np.percentile(v, 95)) if v else None for k, v in warm.items()}}
    out["fps"] = 1e3 / out["mean_ms"]["frame"] if out["mean_ms"]["frame"] else None
    out["loading"] = {"frames": len(loading_ms), "max_frame_ms": max(loading_ms) if loading_ms else None,
                      "seconds": sum(loading_ms) / 1e3}
    from mgcore.base.atomic import atomic_write_json

    atomic_write_json(path, out)
