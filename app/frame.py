"""One displayed frame, shared by the viewer and the recorder: the scene, then the ImGui panels on top."""

from __future__ import annotations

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
    while data is loading: then only the ground is drawn. Returns the time of each part in ms; with `sync` each part
    waits for the GPU (or llvmpipe's threads) to finish, so the times are the parts' real costs (benchmarks)."""
    t0 = time.perf_counter()
    camera.follow = state.follow
    if session is None:
        scene.render(fbo, size, camera, None, None)
    else:
        scene.render(fbo, size, camera, session.data.model, session.scene_frame())
    if sync:
        scene.ctx.finish()
    t1 = time.perf_counter()
    if ui is not None:
        from imgui_bundle import imgui

        from app.ui import draw_ui

        w, h = ui_display_size or size
        if begin_ui:
            imgui.new_frame()
        draw_ui(state, w, h, session.heatmap() if session is not None and state.show_heatmap else None)
        imgui.render()
        ui.render(imgui.get_draw_data(), fbo)
        if sync:
            scene.ctx.finish()
    t2 = time.perf_counter()
    return {"scene": (t1 - t0) * 1e3, "ui": (t2 - t1) * 1e3}
