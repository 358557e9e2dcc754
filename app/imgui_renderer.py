"""A small moderngl renderer for Dear ImGui draw data (imgui-bundle >= 1.92 texture protocol).

imgui-bundle ships no moderngl backend, and moderngl-window's still uses the removed font-atlas API, so we draw
`imgui.get_draw_data()` ourselves: one vertex/index buffer pair refilled per frame (32-bit indices), textures created
and updated from `platform_io.textures` as ImGui asks, and one scissored draw per command.
"""

from __future__ import annotations

import ctypes

import numpy as np
from imgui_bundle import imgui

from app.camera import gl_bytes
from app.programs import load_program


class ImGuiRenderer:
    def __init__(self, ctx):
        self.ctx = ctx
        if imgui.VERTEX_SIZE != 20:
            raise RuntimeError(f"unexpected ImGui vertex size {imgui.VERTEX_SIZE}")
        self._index_size = imgui.INDEX_SIZE
        self.prog = load_program(ctx, "imgui")
        self.prog["u_texture"].value = 0
        self.vbo = ctx.buffer(reserve=1 << 16, dynamic=True)
        self.ibo = ctx.buffer(reserve=1 << 16, dynamic=True)
        self._make_vao()
        self.textures: dict[int, object] = {}   # GL name -> moderngl.Texture
        # At framebuffer scale 1 ImGui's glyphs land on whole pixels: nearest sampling looks the same and costs
        # llvmpipe a quarter of the texel fetches (the panels are the largest blended area of a frame).
        self._filter = ctx.NEAREST
        io = imgui.get_io()
        io.backend_flags |= imgui.BackendFlags_.renderer_has_textures
        # No renderer_has_vtx_offset: moderngl has no base-vertex draw, and with 32-bit indices ImGui never needs
        # to split a draw list, so every command's vtx_offset stays 0.
        pio = imgui.get_platform_io()
        pio.renderer_texture_max_width = 8192
        pio.renderer_texture_max_height = 8192

    def _make_vao(self) -> None:
        self.vao = self.ctx.vertex_array(self.prog, [(self.vbo, "2f 2f 4f1", "in_pos", "in_uv", "in_color")],
                                         index_buffer=self.ibo, index_element_size=self._index_size)

    # -- textures (ImGui 1.92: the renderer owns them, ImGui tells it what to do) --------------------------------
    def _update_textures(self) -> None:
        for tex in imgui.get_platform_io().textures:
            status = tex.status
            if status == imgui.ImTextureStatus.want_create:
                gl_tex = self.ctx.texture((tex.width, tex.height), 4, self._pixels(tex))
                gl_tex.filter = (self._filter, self._filter)
                gl_tex.repeat_x = gl_tex.repeat_y = False
                self.textures[gl_tex.glo] = gl_tex
                tex.set_tex_id(gl_tex.glo)
                tex.status = imgui.ImTextureStatus.ok
            elif status == imgui.ImTextureStatus.want_updates:
                gl_tex = self.textures[int(tex.get_tex_id())]
                # Re-uploading the whole atlas is simpler than per-rectangle sub-uploads and only happens
                # when glyphs are added (rarely after start-up).
                if gl_tex.size != (tex.width, tex.height):
                    gl_tex.release()
                    gl_tex = self.ctx.texture((tex.width, tex.height), 4)
                    gl_tex.filter = (self._filter, self._filter)
                    self.textures[gl_tex.glo] = gl_tex
                    tex.set_tex_id(gl_tex.glo)
                gl_tex.write(self._pixels(tex))
                tex.status = imgui.ImTextureStatus.ok
            elif status == imgui.ImTextureStatus.want_destroy and tex.unused_frames > 0:
                gl_tex = self.textures.pop(int(tex.get_tex_id()), None)
                if gl_tex is not None:
                    gl_tex.release()
                tex.set_tex_id(0)
                tex.status = imgui.ImTextureStatus.destroyed

    @staticmethod
    def _pixels(tex) -> bytes:
        pixels = np.asarray(tex.get_pixels_array(), np.uint8)
        if pixels.size != tex.width * tex.height * 4:
            raise RuntimeError(f"ImGui texture format {tex.format} is not RGBA32")
        return pixels.tobytes()

    # -- drawing -------------------------------------------------------------------------------------------------
    def render(self, draw_data, fbo) -> None:
        """Draw `imgui.get_draw_data()` into `fbo`, whose size in pixels is display_size * framebuffer_scale."""
        self._update_textures()
        ctx = self.ctx
        dw, dh = draw_data.display_size
        sx, sy = draw_data.framebuffer_scale
        fb_w, fb_h = int(dw * sx), int(dh * sy)
        if fb_w <= 0 or fb_h <= 0:
            return
        want = ctx.NEAREST if (sx, sy) == (1.0, 1.0) else ctx.LINEAR
        if want != self._filter:
            self._filter = want
            for tex in self.textures.values():
                tex.filter = (want, want)
        x0, y0 = draw_data.display_pos
        proj = np.array([[2.0 / dw, 0, 0, -(2 * x0 + dw) / dw],
                         [0, -2.0 / dh, 0, (2 * y0 + dh) / dh],
                         [0, 0, -1.0, 0],
                         [0, 0, 0, 1.0]])
        self.prog["u_proj"].write(gl_bytes(proj))
        fbo.use()
        ctx.viewport = (0, 0, fb_w, fb_h)
        ctx.disable(ctx.DEPTH_TEST | ctx.CULL_FACE)
        ctx.enable(ctx.BLEND)
        ctx.blend_func = ctx.SRC_ALPHA, ctx.ONE_MINUS_SRC_ALPHA, ctx.ONE, ctx.ONE_MINUS_SRC_ALPHA
        ctx.blend_equation = ctx.FUNC_ADD
        for cl in draw_data.cmd_lists:
            vtx_bytes = cl.vtx_buffer.size() * imgui.VERTEX_SIZE
            idx_bytes = cl.idx_buffer.size() * self._index_size
            if vtx_bytes > self.vbo.size or idx_bytes > self.ibo.size:
                self.vao.release()
                if vtx_bytes > self.vbo.size:
                    self.vbo.orphan(max(vtx_bytes, 2 * self.vbo.size))
                if idx_bytes > self.ibo.size:
                    self.ibo.orphan(max(idx_bytes, 2 * self.ibo.size))
                self._make_vao()
            self.vbo.write(ctypes.string_at(cl.vtx_buffer.data_address(), vtx_bytes))
            self.ibo.write(ctypes.string_at(cl.idx_buffer.data_address(), idx_bytes))
            for cmd in cl.cmd_buffer:
                cx0, cy0, cx1, cy1 = cmd.clip_rect
                cx0, cy0 = (cx0 - x0) * sx, (cy0 - y0) * sy
                cx1, cy1 = (cx1 - x0) * sx, (cy1 - y0) * sy
                if cx1 <= cx0 or cy1 <= cy0:
                    continue
                tex = self.textures.get(int(cmd.get_tex_id()))
                if tex is not None:
                    tex.use(location=0)
                ctx.scissor = (int(cx0), int(fb_h - cy1), int(cx1 - cx0), int(cy1 - cy0))
                self.vao.render(vertices=cmd.elem_count, first=cmd.idx_offset)
        ctx.scissor = None
        ctx.disable(ctx.BLEND)

    def release(self) -> None:
        for tex in self.textures.values():
            tex.release()
        self.textures.clear()
        for obj in (self.vao, self.vbo, self.ibo, self.prog):
            obj.release()
