"""The moderngl scene renderer shared by the viewer (glfw window) and the recorder (EGL, offscreen).

Per frame: a shadow-map pass of the character from the light, then the endless ground (checker, lit, shadowed,
fogged) and three instanced draws (cylinders, spheres, cones) that carry the bones, joints and all overlays.
"""

from __future__ import annotations

import numpy as np

from app import meshes
from app.camera import OrbitCamera, gl_bytes, look_at, orthographic
from app.programs import load_program
from app.scene import (
    BLEND_TINT,
    COM_COLOR,
    MARKER_COLOR,
    TRAIL_COLOR,
    CharacterModel,
    SceneFrame,
)

SKY = (0.70, 0.78, 0.86)
LIGHT_DIR = np.array([0.45, 1.0, 0.30]) / np.linalg.norm([0.45, 1.0, 0.30])  # towards the light
INSTANCE_FLOATS = 11   # a (3), b (3), radius (1), colour (4)
GROUND_HALF_SIZE_M = 150.0
TRAIL_RADIUS_M = 0.012
MARKER_RADIUS_M = 0.05


class _InstancedMesh:
    """One unit mesh drawn with an instance buffer; a colour program and a depth-only program share it."""

    def __init__(self, ctx, data: meshes.MeshData, programs, capacity: int = 256):
        self.ctx, self.programs = ctx, programs
        self.vbo = ctx.buffer(data.vertices.tobytes())
        self.ibo = ctx.buffer(data.indices.tobytes())
        self.capacity = 0
        self.count = 0
        self._allocate(capacity)

    def _allocate(self, capacity: int) -> None:
        if self.capacity:
            self.instances.release()
            for vao in self.vaos:
                vao.release()
        self.capacity = capacity
        self.instances = self.ctx.buffer(reserve=capacity * INSTANCE_FLOATS * 4, dynamic=True)
        self.vaos = [
            self.ctx.vertex_array(prog, [(self.vbo, "4f 3f", "in_pos", "in_normal"),
                                         (self.instances, "3f 3f 1f 4f/i", "i_a", "i_b", "i_radius", "i_color")],
                                  index_buffer=self.ibo, index_element_size=4,
                                  skip_errors=True)  # the depth-only program drops normals and colours
            for prog in self.programs
        ]

    def upload(self, instances: np.ndarray) -> None:
        """instances: [N, 11] float32."""
        n = len(instances)
        if n > self.capacity:
            self._allocate(max(n, 2 * self.capacity))
        if n:
            self.instances.write(np.ascontiguousarray(instances, np.float32).tobytes())
        self.count = n

    def draw(self, which: int) -> None:
        if self.count:
            self.vaos[which].render(instances=self.count)

    def release(self) -> None:
        for obj in (*self.vaos, self.instances, self.vbo, self.ibo):
            obj.release()


def _instances(a: np.ndarray, b: np.ndarray, radius, color) -> np.ndarray:
    """Pack per-instance rows; radius and color broadcast over the instances."""
    n = len(a)
    out = np.empty((n, INSTANCE_FLOATS), np.float32)
    out[:, 0:3] = a
    out[:, 3:6] = b
    out[:, 6] = radius
    out[:, 7:11] = color
    return out


def _with_alpha(rgb: np.ndarray) -> np.ndarray:
    return np.concatenate([rgb, np.ones((len(rgb), 1))], axis=1)


class SceneRenderer:
    """Draws a CharacterModel posed by a SceneFrame into a framebuffer."""

    def __init__(self, ctx, shadow_map_size: int = 1024):
        self.ctx = ctx
        color_prog = load_program(ctx, "mesh")
        depth_prog = load_program(ctx, "mesh", defines=("DEPTH_ONLY",))
        self._mesh_programs = (color_prog, depth_prog)
        self.cylinders = _InstancedMesh(ctx, meshes.cylinder(), self._mesh_programs)
        self.spheres = _InstancedMesh(ctx, meshes.sphere(), self._mesh_programs)
        self.cones = _InstancedMesh(ctx, meshes.cone(), self._mesh_programs)
        self.ground_prog = load_program(ctx, "ground")
        self.ground_vbo = ctx.buffer(meshes.ground_quad().tobytes())
        self.ground_vao = ctx.vertex_array(self.ground_prog, [(self.ground_vbo, "2f", "in_xz")])
        self.shadow_tex = ctx.depth_texture((shadow_map_size, shadow_map_size))
        self.shadow_tex.compare_func = "<="
        self.shadow_tex.repeat_x = self.shadow_tex.repeat_y = False
        self.shadow_fbo = ctx.framebuffer(depth_attachment=self.shadow_tex)
        self.ground_prog["u_shadow_map"].value = 0
        self.ground_prog["u_sky"].value = SKY
        self.ground_prog["u_cell"].value = 0.5
        self.ground_prog["u_half_size"].value = GROUND_HALF_SIZE_M

    # -- per-frame instance data ---------------------------------------------------------------------------------
    def _upload(self, model: CharacterModel, frame: SceneFrame) -> None:
        pos = np.asarray(frame.joint_pos_m, float)
        tint = float(np.clip(frame.blend_weight, 0.0, 1.0)) * 0.55
        bone_rgb = model.bone_color * (1 - tint) + BLEND_TINT * tint
        joint_rgb = model.joint_color * (1 - tint) + BLEND_TINT * tint
        cyl = [_instances(pos[model.bone_parent], pos[model.bone_child], model.bone_radius_m, _with_alpha(bone_rgb))]
        sph = [_instances(pos, pos, model.joint_radius_m, _with_alpha(joint_rgb))]
        cone = []
        if frame.com_m is not None:
            com = np.asarray(frame.com_m, float)[None]
            sph.append(_instances(com, com, 0.045, COM_COLOR))
            # A small disc under the COM shows its ground projection.
            ground = com * [1.0, 0.0, 1.0] + [0.0, 0.003, 0.0]
            cyl.append(_instances(ground, ground + [0.0, 0.004, 0.0], 0.06, COM_COLOR))
        if len(frame.arrow_origin_m):
            origin = np.asarray(frame.arrow_origin_m, float)
            vec = np.asarray(frame.arrow_vector_m, float)
            length = np.linalg.norm(vec, axis=1, keepdims=True)
            keep = length[:, 0] > 1e-4
            origin, vec, length, color = origin[keep], vec[keep], length[keep], np.asarray(frame.arrow_color)[keep]
            head = np.minimum(0.12, 0.4 * length)
            shaft_end = origin + vec * (1.0 - head / np.maximum(length, 1e-9))
            cyl.append(_instances(origin, shaft_end, 0.012, color))
            cone.append(_instances(shaft_end, origin + vec, 0.035, color))
        if frame.trail_m is not None and len(frame.trail_m) > 1:
            trail = np.asarray(frame.trail_m, float) * [1.0, 0.0, 1.0] + [0.0, TRAIL_RADIUS_M, 0.0]
            cyl.append(_instances(trail[:-1], trail[1:], TRAIL_RADIUS_M, TRAIL_COLOR))
            sph.append(_instances(trail, trail, TRAIL_RADIUS_M, TRAIL_COLOR))
        if frame.markers_m is not None and len(frame.markers_m):
            mark = np.asarray(frame.markers_m, float) * [1.0, 0.0, 1.0] + [0.0, 0.004, 0.0]
            cyl.append(_instances(mark, mark + [0.0, 0.006, 0.0], MARKER_RADIUS_M, MARKER_COLOR))
        self.cylinders.upload(np.concatenate(cyl))
        self.spheres.upload(np.concatenate(sph))
        self.cones.upload(np.concatenate(cone) if cone else np.zeros((0, INSTANCE_FLOATS), np.float32))
        self._character_instances = (len(cyl[0]), len(sph[0]))

    def _light_view_proj(self, focus: np.ndarray) -> np.ndarray:
        centre = np.array([focus[0], 0.8, focus[2]])
        view = look_at(centre + LIGHT_DIR * 8.0, centre, up=(0.0, 0.0, 1.0))
        return orthographic(2.2, 2.2, 0.1, 20.0) @ view

    # -- drawing -------------------------------------------------------------------------------------------------
    def render(self, fbo, size: tuple[int, int], camera: OrbitCamera, model: CharacterModel,
               frame: SceneFrame) -> None:
        """Draw into `fbo` (ctx.screen or an offscreen framebuffer) over the viewport (0, 0, *size)."""
        ctx = self.ctx
        self._upload(model, frame)
        pos = np.asarray(frame.joint_pos_m, float)
        focus = pos[0]
        light_vp = self._light_view_proj(focus)

        # Shadow pass: only the body (the first instances of each mesh) casts a shadow.
        self.shadow_fbo.use()
        self.shadow_fbo.clear(depth=1.0)
        ctx.enable(ctx.DEPTH_TEST)
        ctx.disable(ctx.BLEND | ctx.CULL_FACE)
        depth_prog = self._mesh_programs[1]
        depth_prog["u_view_proj"].write(gl_bytes(light_vp))
        n_cyl, n_sph = self._character_instances
        for mesh, n in ((self.cylinders, n_cyl), (self.spheres, n_sph)):
            saved, mesh.count = mesh.count, n
            mesh.draw(1)
            mesh.count = saved

        # Main pass.
        fbo.use()
        ctx.viewport = (0, 0, size[0], size[1])
        fbo.clear(*SKY, 1.0, depth=1.0)
        aspect = size[0] / max(size[1], 1)
        view_proj = camera.view_proj(aspect)
        eye = camera.eye()
        g = self.ground_prog
        g["u_view_proj"].write(gl_bytes(view_proj))
        g["u_light_view_proj"].write(gl_bytes(light_vp))
        g["u_light_dir"].value = tuple(LIGHT_DIR)
        g["u_eye"].value = tuple(eye)
        # Snap the quad centre to whole checker periods so its edge, far in the fog, never crawls.
        g["u_center"].value = tuple(np.round(focus[[0, 2]] / 10.0) * 10.0)
        g["u_fog_start"].value = 25.0
        g["u_fog_end"].value = 0.9 * GROUND_HALF_SIZE_M
        self.shadow_tex.use(location=0)
        self.ground_vao.render(ctx.TRIANGLE_STRIP)

        color_prog = self._mesh_programs[0]
        color_prog["u_view_proj"].write(gl_bytes(view_proj))
        color_prog["u_light_dir"].value = tuple(LIGHT_DIR)
        color_prog["u_eye"].value = tuple(eye)
        ctx.enable(ctx.CULL_FACE)
        self.spheres.draw(0)
        self.cones.draw(0)
        ctx.disable(ctx.CULL_FACE)  # open cylinders are seen from inside at their ends
        self.cylinders.draw(0)

    def release(self) -> None:
        for mesh in (self.cylinders, self.spheres, self.cones):
            mesh.release()
        for obj in (self.ground_vao, self.ground_vbo, self.ground_prog, *self._mesh_programs, self.shadow_fbo,
                    self.shadow_tex):
            obj.release()
