"""The moderngl scene renderer shared by the viewer (glfw window) and the recorder (EGL, offscreen).

Per frame: a shadow-map pass of the character from the light, then the endless ground (checker, lit, shadowed,
fogged) and instanced draws of a few unit meshes: capsules (bones: the body's cylinder radius, or thin lines for the
stick figure), spheres (joints, marker balls), cylinders (trail, ground discs, marker poles) and, on top of
everything, the COM sphere and the momentum arrows (cylinder shafts, cone heads).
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
    STICK_BONE_RADIUS_M,
    STICK_JOINT_RADIUS_M,
    TRAIL_COLOR,
    CharacterModel,
    SceneFrame,
)

SKY = (0.70, 0.78, 0.86)
# Towards the light: from the left of the default camera, so the shadow falls where the camera sees it.
LIGHT_DIR = np.array([-0.65, 0.9, 0.25]) / np.linalg.norm([-0.65, 0.9, 0.25])
INSTANCE_FLOATS = 11   # a (3), b (3), radius (1), colour (4)
GROUND_HALF_SIZE_M = 150.0
GROUND_DARK, GROUND_LIGHT = (0.46, 0.48, 0.50), (0.62, 0.64, 0.66)   # checker colours before lighting
SHADOW_RADIUS_M = 1.6   # half-size of the light's view and of the ground patch that receives the shadow
SHADOW_STRENGTH = 0.55  # a full shadow darkens the ground by this fraction
TRAIL_RADIUS_M = 0.012
MARKER_RADIUS_M = 0.07
MARKER_HEIGHT_M = 0.15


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


_EMPTY = np.zeros((0, INSTANCE_FLOATS), np.float32)


def _on_floor(points, height_m: float) -> np.ndarray:
    """[N, 2] (x, z) or [N, 3] points as [N, 3] at height_m above the floor."""
    p = np.asarray(points, float)
    p = p.reshape(-1, p.shape[-1])
    out = np.full((len(p), 3), float(height_m))
    out[:, 0], out[:, 2] = p[:, 0], p[:, -1]
    return out


def _ground_overlays(lines, flags) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Instance rows for app.scene.GroundLine polylines (cylinder segments), and the discs + poles (cylinders) and
    balls (spheres) of app.scene.GroundFlag flags."""
    segs, discs, balls = [_EMPTY], [_EMPTY], [_EMPTY]
    for line in lines:
        p = _on_floor(line.points_m, line.radius_m + line.lift_m)
        if len(p) > 1:
            segs.append(_instances(p[:-1], p[1:], line.radius_m, line.color))
    for flag in flags:
        base = _on_floor(flag.pos_m, 0.005)
        top = base + [0.0, flag.height_m, 0.0]
        discs.append(_instances(base, base + [0.0, 0.006, 0.0], flag.radius_m, flag.color))
        discs.append(_instances(base, top, 0.015, flag.color))
        balls.append(_instances(top, top, 0.05, flag.color))
    return np.concatenate(segs), np.concatenate(discs), np.concatenate(balls)


def _set(prog, name: str, value) -> None:
    """Set a uniform (bytes are written raw). The GLSL compiler drops unused uniforms, so a missing one is skipped."""
    member = prog.get(name, None)
    if member is None:
        return
    if isinstance(value, bytes):
        member.write(value)
    else:
        member.value = value


def _with_alpha(rgb: np.ndarray) -> np.ndarray:
    return np.concatenate([rgb, np.ones((len(rgb), 1))], axis=1)


class SceneRenderer:
    """Draws a CharacterModel posed by a SceneFrame into a framebuffer."""

    def __init__(self, ctx, shadow_map_size: int = 512):
        self.ctx = ctx
        color_prog = load_program(ctx, "mesh")
        depth_prog = load_program(ctx, "mesh", defines=("DEPTH_ONLY",))
        self._mesh_programs = (color_prog, depth_prog)
        self.cylinders = _InstancedMesh(ctx, meshes.cylinder(), self._mesh_programs)
        self.spheres = _InstancedMesh(ctx, meshes.sphere(rings=6, segments=10), self._mesh_programs)
        self.cones = _InstancedMesh(ctx, meshes.cone(), self._mesh_programs)
        # Few triangles: llvmpipe transforms vertices on one thread, and the body is small on screen.
        self.capsules = _InstancedMesh(ctx, meshes.capsule(rings=3, segments=12), self._mesh_programs)
        self.trail = _InstancedMesh(ctx, meshes.cylinder(segments=6), self._mesh_programs, capacity=1024)
        self.top_spheres = _InstancedMesh(ctx, meshes.sphere(), self._mesh_programs, capacity=8)
        self.top_cylinders = _InstancedMesh(ctx, meshes.cylinder(), self._mesh_programs, capacity=8)
        self.top_cones = _InstancedMesh(ctx, meshes.cone(), self._mesh_programs, capacity=8)
        self._meshes = (self.capsules, self.cylinders, self.spheres, self.cones, self.trail, self.top_spheres,
                        self.top_cylinders, self.top_cones)
        self.ground_prog = load_program(ctx, "ground")
        self.ground_vbo = ctx.buffer(meshes.ground_quad().tobytes())
        self.ground_vao = ctx.vertex_array(self.ground_prog, [(self.ground_vbo, "2f", "in_xz")])
        self.shadow_prog = load_program(ctx, "shadow")
        self.shadow_vao = ctx.vertex_array(self.shadow_prog, [(self.ground_vbo, "2f", "in_xz")])
        self.shadow_tex = ctx.depth_texture((shadow_map_size, shadow_map_size))
        self.shadow_tex.compare_func = "<="
        self.shadow_tex.filter = (ctx.LINEAR, ctx.LINEAR)   # hardware 2x2 PCF in one lookup
        self.shadow_tex.repeat_x = self.shadow_tex.repeat_y = False
        self.shadow_fbo = ctx.framebuffer(depth_attachment=self.shadow_tex)
        _set(self.shadow_prog, "u_shadow_map", 0)
        _set(self.shadow_prog, "u_strength", SHADOW_STRENGTH)
        _set(self.shadow_prog, "u_half_size", SHADOW_RADIUS_M)
        _set(self.ground_prog, "u_sky", SKY)
        _set(self.ground_prog, "u_cell", 0.5)
        lit = 0.45 + 0.55 * max(LIGHT_DIR[1], 0.0)   # ambient + diffuse of the flat ground
        _set(self.ground_prog, "u_color_a", tuple(np.array(GROUND_DARK) * lit))
        _set(self.ground_prog, "u_color_b", tuple(np.array(GROUND_LIGHT) * lit))
        _set(self.ground_prog, "u_half_size", GROUND_HALF_SIZE_M)

    # -- per-frame instance data ---------------------------------------------------------------------------------
    def _upload(self, model: CharacterModel, frame: SceneFrame) -> None:
        pos = np.asarray(frame.joint_pos_m, float)
        tint = float(np.clip(frame.blend_weight, 0.0, 1.0)) * 0.55
        bone_rgb = model.bone_color * (1 - tint) + BLEND_TINT * tint
        joint_rgb = model.joint_color * (1 - tint) + BLEND_TINT * tint
        stick = frame.figure == "stick"
        bone_r = STICK_BONE_RADIUS_M if stick else model.bone_radius_m
        joint_r = STICK_JOINT_RADIUS_M if stick else model.joint_radius_m
        bones = _instances(pos[model.bone_parent], pos[model.bone_child], bone_r, _with_alpha(bone_rgb))
        sph = [_instances(pos, pos, joint_r, _with_alpha(joint_rgb))]
        cyl = [_EMPTY]
        trail_rows = _EMPTY
        # The COM and the momentum arrows start inside the body: they are drawn on top, without the depth test.
        top_sph, top_cyl, top_cone = [_EMPTY], [_EMPTY], [_EMPTY]
        if frame.com_m is not None:
            com = np.asarray(frame.com_m, float)[None]
            top_sph.append(_instances(com, com, 0.045, COM_COLOR))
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
            top_cyl.append(_instances(origin, shaft_end, 0.012, color))
            top_cone.append(_instances(shaft_end, origin + vec, 0.035, color))
        if frame.trail_m is not None and len(frame.trail_m) > 1:
            trail = np.asarray(frame.trail_m, float) * [1.0, 0.0, 1.0] + [0.0, TRAIL_RADIUS_M, 0.0]
            trail_rows = _instances(trail[:-1], trail[1:], TRAIL_RADIUS_M, TRAIL_COLOR)
        if frame.markers_m is not None and len(frame.markers_m):
            # A flag: a disc on the ground, a short pole and a ball, visible from any side.
            mark = np.asarray(frame.markers_m, float) * [1.0, 0.0, 1.0] + [0.0, 0.004, 0.0]
            top = mark + [0.0, MARKER_HEIGHT_M, 0.0]
            cyl.append(_instances(mark, mark + [0.0, 0.006, 0.0], MARKER_RADIUS_M, MARKER_COLOR))
            cyl.append(_instances(mark, top, 0.012, MARKER_COLOR))
            sph.append(_instances(top, top, 0.035, MARKER_COLOR))
        if frame.ground_lines or frame.ground_flags:
            lines, discs, balls = _ground_overlays(frame.ground_lines, frame.ground_flags)
            trail_rows = np.concatenate([trail_rows, lines])
            cyl.append(discs)
            sph.append(balls)
        self.capsules.upload(bones)
        self.trail.upload(trail_rows)
        self.cylinders.upload(np.concatenate(cyl))
        self.spheres.upload(np.concatenate(sph))
        self.top_spheres.upload(np.concatenate(top_sph))
        self.top_cylinders.upload(np.concatenate(top_cyl))
        self.top_cones.upload(np.concatenate(top_cone))
        self._joint_instances = len(sph[0])

    @staticmethod
    def _shadow_centre(focus: np.ndarray) -> np.ndarray:
        """Where the light ray through the character's middle (0.8 m up) meets the ground."""
        return np.array([focus[0], 0.0, focus[2]]) - LIGHT_DIR * (0.8 / LIGHT_DIR[1]) * [1.0, 0.0, 1.0]

    def _light_view_proj(self, focus: np.ndarray) -> np.ndarray:
        centre = self._shadow_centre(focus)
        view = look_at(centre + LIGHT_DIR * 8.0, centre, up=(0.0, 0.0, 1.0))
        return orthographic(SHADOW_RADIUS_M, SHADOW_RADIUS_M, 0.1, 20.0) @ view

    # -- drawing -------------------------------------------------------------------------------------------------
    def render(self, fbo, size: tuple[int, int], camera: OrbitCamera, model: CharacterModel | None,
               frame: SceneFrame | None, mark=None) -> None:
        """Draw into `fbo` (ctx.screen or an offscreen framebuffer) over the viewport (0, 0, *size).
        Without a model (data still loading) only the ground is drawn. `mark(phase)`, if given, is called after each
        phase ("upload", "shadow", "clear", "ground", "shadow patch", "meshes"; bench/viewer_fps.py --phases)."""
        ctx = self.ctx
        mark = mark or (lambda phase: None)
        if model is None or frame is None:
            for mesh in self._meshes:
                mesh.count = 0
            self._joint_instances = 0
            focus = camera.target
        else:
            self._upload(model, frame)
            focus = np.asarray(frame.joint_pos_m, float)[0]
        light_vp = self._light_view_proj(focus)
        mark("upload")

        # Shadow pass: only the body casts a shadow, and its capsules alone give the silhouette (the joint spheres
        # sit inside them).
        self.shadow_fbo.use()
        self.shadow_fbo.clear(depth=1.0)
        ctx.enable(ctx.DEPTH_TEST)
        ctx.disable(ctx.BLEND | ctx.CULL_FACE)
        depth_prog = self._mesh_programs[1]
        _set(depth_prog, "u_view_proj", gl_bytes(light_vp))
        self.capsules.draw(1)
        # Wait for the shadow map now, while it is the only work queued: sampling it later would make a software
        # rasteriser (Mesa llvmpipe) flush and wait in the middle of the main pass, rasterising the ground on its
        # own and then reloading the colour and depth tiles for the rest (0.5-1 ms a frame at 1280x720).
        ctx.finish()
        mark("shadow")

        # Main pass.
        fbo.use()
        ctx.viewport = (0, 0, size[0], size[1])
        fbo.clear(*SKY, 1.0, depth=1.0)
        mark("clear")
        aspect = size[0] / max(size[1], 1)
        view_proj = camera.view_proj(aspect)
        eye = camera.eye()
        g = self.ground_prog
        _set(g, "u_view_proj", gl_bytes(view_proj))
        _set(g, "u_eye", tuple(eye))
        # Snap the quad centre to whole checker periods so its edge, far in the fog, never crawls.
        _set(g, "u_center", tuple(np.round(focus[[0, 2]] / 10.0) * 10.0))
        _set(g, "u_fog_start", 25.0)
        _set(g, "u_fog_end", 0.9 * GROUND_HALF_SIZE_M)
        # The ground, nearly the whole screen, skips the depth test and writes no depth (a fifth of its cost on
        # llvmpipe): nothing is behind it, and the meshes hide their own parts below the floor (mesh.glsl), which
        # is what the ground's depth did for a camera above it.
        ctx.disable(ctx.DEPTH_TEST)
        self.ground_vao.render(ctx.TRIANGLE_STRIP)
        ctx.enable(ctx.DEPTH_TEST)
        mark("ground")
        if self._joint_instances:
            sp = self.shadow_prog
            _set(sp, "u_view_proj", gl_bytes(view_proj))
            _set(sp, "u_light_view_proj", gl_bytes(light_vp))
            _set(sp, "u_center", tuple(self._shadow_centre(focus)[[0, 2]]))
            self.shadow_tex.use(location=0)
            ctx.enable(ctx.BLEND)
            ctx.blend_func = ctx.SRC_ALPHA, ctx.ONE_MINUS_SRC_ALPHA
            self.shadow_vao.render(ctx.TRIANGLE_STRIP)
            ctx.disable(ctx.BLEND)
        mark("shadow patch")

        color_prog = self._mesh_programs[0]
        _set(color_prog, "u_view_proj", gl_bytes(view_proj))
        _set(color_prog, "u_light_dir", tuple(LIGHT_DIR))
        _set(color_prog, "u_eye", tuple(eye))
        _set(color_prog, "u_below_floor_hidden", True)
        ctx.enable(ctx.CULL_FACE)
        self.capsules.draw(0)
        self.spheres.draw(0)
        self.cones.draw(0)
        ctx.disable(ctx.CULL_FACE)  # open cylinders are seen from inside at their ends
        self.cylinders.draw(0)
        self.trail.draw(0)
        # Overlays on top: convex shapes with back faces culled need no depth test (nor the floor's).
        ctx.disable(ctx.DEPTH_TEST)
        _set(color_prog, "u_below_floor_hidden", False)
        ctx.enable(ctx.CULL_FACE)
        self.top_cylinders.draw(0)
        self.top_cones.draw(0)
        self.top_spheres.draw(0)
        ctx.disable(ctx.CULL_FACE)
        mark("meshes")

    def release(self) -> None:
        for mesh in self._meshes:
            mesh.release()
        for obj in (self.shadow_vao, self.shadow_prog, self.ground_vao, self.ground_vbo, self.ground_prog,
                    *self._mesh_programs, self.shadow_fbo, self.shadow_tex):
            obj.release()
