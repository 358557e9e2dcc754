"""One displayed frame, shared by the viewer and the recorder: the scene, then the ImGui panels on top.

The panels are built (Python and Dear ImGui on the CPU) while the rasteriser draws the scene: the scene's commands are
flushed first, so a software rasteriser (Mesa llvmpipe, on its own threads) works through them meanwhile, and only
then does the frame wait for the scene and draw the panels' triangles over it.
"""

from __future__ import annotations

import ctypes
import functools
import time

from app.camera import OrbitCamera
from app.renderer import SceneRenderer
from app.session import WalkSession
from app.state import AppState


def draw_frame(fbo, size: tuple[int, int], scene: SceneRenderer, camera: OrbitCamera, session: WalkSession | None,
               state: AppState, ui=None, ui_display_size: tuple[float, float] | None = None,
               begin_ui: bool = True, sync: bool = False) -> dict:
    """Render into `fbo` (size in framebuffer pixels). `ui` is an ImGuiRenderer or None (no panels); `begin_ui`
    False when the caller already started the ImGui frame (the viewer reads input in between). `session` may be None
    while data is loading: then only the ground is drawn. Returns the time of each part in ms ("scene": submitting
    it and waiting for it, "ui": building and drawing the panels, "ui_build" the building alone, which overlaps the
    scene's rasterisation); with `sync` the frame waits for the GPU (or llvmpipe's threads) to finish each part, so
    the times add up to the frame's real cost (benchmarks)."""
    t0 = time.perf_counter()
    camera.follow = state.follow
    if session is None:
        scene.render(fbo, size, camera, None, None)
    else:
        scene.render(fbo, size, camera, session.data.model, session.scene_frame())
    _gl_flush()
    t1 = time.perf_counter()
    draw_data = None
    if ui is not None:   # built while the scene is rasterised
        from imgui_bundle import imgui

        from app.ui import draw_ui

        w, h = ui_display_size or size
        if begin_ui:
            imgui.new_frame()
        draw_ui(state, w, h, session.heatmap() if session is not None and state.show_heatmap else None)
        imgui.render()
        draw_data = imgui.get_draw_data()
    t2 = time.perf_counter()
    if sync:
        scene.ctx.finish()
    t3 = time.perf_counter()
    if draw_data is not None:
        ui.render(draw_data, fbo)
        if sync:
            scene.ctx.finish()
    t4 = time.perf_counter()
    return {"scene": (t1 - t0 + t3 - t2) * 1e3, "ui": (t2 - t1 + t4 - t3) * 1e3, "ui_build": (t2 - t1) * 1e3}


@functools.cache
def _flush_function():
    """glFlush of the current context (moderngl has none), through glvnd's libGL; None where it cannot be loaded."""
    try:
        return ctypes.CDLL("libGL.so.1").glFlush
    except OSError:
        return None


def _gl_flush() -> None:
    """Start the rasteriser on the commands queued so far (without it llvmpipe waits for the finish)."""
    flush = _flush_function()
    if flush is not None:
        flush()
