"""app/renderer.py and its pieces (meshes, camera, character model): geometry checks and pixel checks on small
offscreen EGL images of a synthetic stick figure."""

from __future__ import annotations

import numpy as np
import pytest
from gl_helpers import character_mask, gl_ctx_fixture, grey_mask, offscreen, read_rgb, release_fbo  # noqa: F401

from app import meshes
from app.camera import OrbitCamera, look_at, perspective
from app.scene import CENTRE, LEFT, RIGHT, CharacterModel, SceneFrame, joint_sides

W, H = 320, 180
NAMES = ["Hips", "Spine", "Head", "LeftUpLeg", "LeftLeg", "RightUpLeg", "RightLeg", "LeftArm", "RightArm"]
PARENTS = [-1, 0, 1, 0, 3, 0, 5, 1, 1]
POSE_M = np.array([[0, 0.95, 0], [0, 1.35, 0], [0, 1.7, 0], [0.1, 0.9, 0], [0.12, 0.05, 0.05], [-0.1, 0.9, 0],
                   [-0.12, 0.05, -0.05], [0.45, 1.3, 0], [-0.45, 1.3, 0]], float)


# -- geometry ------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("mesh", [meshes.cylinder(), meshes.cone(), meshes.sphere(), meshes.capsule()],
                         ids=["cylinder", "cone", "sphere", "capsule"])
def test_meshes_are_well_formed(mesh):
    v, idx = mesh.vertices, mesh.indices
    assert v.dtype == np.float32 and v.shape[1] == 7
    assert idx.dtype == np.uint32 and idx.size % 3 == 0 and idx.max() < len(v)
    np.testing.assert_allclose(np.linalg.norm(v[:, 4:7], axis=1), 1.0, atol=1e-5)
    assert v[:, 3].min() >= 0.0 and v[:, 3].max() <= 1.0


def test_capsule_caps_sit_at_the_segment_ends():
    v = meshes.capsule().vertices
    top, bottom = v[v[:, 3] == 1.0], v[v[:, 3] == 0.0]
    assert (top[:, 2] >= -1e-6).all() and (bottom[:, 2] <= 1e-6).all()   # zr: outward from each end


def test_look_at_puts_the_target_on_the_minus_z_axis():
    eye, target = np.array([3.0, 2.0, 4.0]), np.array([0.5, 1.0, -1.0])
    view = look_at(eye, target)
    p = view @ np.r_[target, 1.0]
    np.testing.assert_allclose(p[:2], 0.0, atol=1e-12)
    assert p[2] < 0
    np.testing.assert_allclose(view[:3, :3] @ view[:3, :3].T, np.eye(3), atol=1e-12)


def test_perspective_maps_near_and_far_to_the_clip_range():
    proj = perspective(np.radians(60), 16 / 9, 0.1, 100.0)
    for z, ndc in ((-0.1, -1.0), (-100.0, 1.0)):
        q = proj @ np.array([0.0, 0.0, z, 1.0])
        assert q[2] / q[3] == pytest.approx(ndc)


def test_orbit_camera_clamps_pitch_and_zoom_and_follows():
    cam = OrbitCamera()
    cam.orbit(0, 1e6)
    assert cam.pitch_rad <= np.radians(88) + 1e-12
    cam.zoom(1e3)
    assert cam.distance_m >= 0.5
    cam.snap_to(np.zeros(3))
    cam.update_follow(np.array([10.0, 1.0, 0.0]), dt_s=10.0)   # long step: arrives
    np.testing.assert_allclose(cam.target, [10.0, 1.0, 0.0], atol=1e-6)
    cam.pan(50, 0, 500)
    assert not cam.follow


def test_joint_sides_read_common_naming_schemes():
    names = ["Hips", "LeftArm", "RightUpLeg", "lShldr", "rThigh", "L_Hip", "R_Knee", "hand.L", "Spine", "lowerback"]
    assert joint_sides(names).tolist() == [CENTRE, LEFT, RIGHT, LEFT, RIGHT, LEFT, RIGHT, LEFT, CENTRE, CENTRE]


def test_character_model_joint_spheres_cover_the_thinnest_bone():
    model = CharacterModel.from_arrays(PARENTS, [0, 1], [1, 2], [0.1, 0.05], [0] * 3 + [0] * 6)
    assert model.joint_radius_m[1] == pytest.approx(0.05 * 1.15)
    assert model.joint_radius_m[0] == pytest.approx(0.1 * 1.15)
    assert model.joint_radius_m[5] == pytest.approx(0.03)   # not on a bone


# -- pixels ----------------------------------------------------------------------------------------------------------
@pytest.fixture
def scene(gl_ctx):
    from app.renderer import SceneRenderer

    renderer = SceneRenderer(gl_ctx, shadow_map_size=512)
    fbo = offscreen(gl_ctx, W, H)
    yield renderer, fbo
    renderer.release()
    release_fbo(gl_ctx, fbo)


def _camera(target=(0.0, 0.9, 0.0)) -> OrbitCamera:
    cam = OrbitCamera(distance_m=3.5)
    cam.snap_to(np.array(target))
    return cam


def _draw(scene, frame: SceneFrame | None, cam: OrbitCamera | None = None, model=None) -> np.ndarray:
    renderer, fbo = scene
    model = model or CharacterModel.from_skeleton(NAMES, PARENTS, radius_m=0.06)
    renderer.render(fbo, (W, H), cam or _camera(), model if frame is not None else None, frame)
    return read_rgb(fbo, W, H)


def test_character_ground_and_sky_are_drawn(scene):
    img = _draw(scene, SceneFrame(POSE_M))
    body = character_mask(img)
    assert body.sum() > 300, "the left (blue) and right (orange) limbs are visible"
    ys, xs = np.nonzero(body)
    assert abs(xs.mean() - W / 2) < W * 0.15 and abs(ys.mean() - H / 2) < H * 0.3   # centred by the camera
    assert grey_mask(img[H // 2:]).mean() > 0.6, "the checker ground fills the lower half"
    top = img[:5].reshape(-1, 3).astype(int)
    assert (top[:, 2] > top[:, 0]).all(), "sky above the horizon"
    ground = img[H - 20:, :40].reshape(-1, 3).mean(axis=1)
    assert ground.max() - ground.min() > 20, "two checker shades"


def test_left_and_right_sides_have_their_own_colours(scene):
    img = _draw(scene, SceneFrame(POSE_M)).astype(int)
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    assert ((b > r + 60) & (b > g + 25)).sum() > 50   # left: blue
    assert ((r > b + 70) & (r > g + 30)).sum() > 50   # right: orange


def test_the_character_casts_a_shadow_on_the_ground(scene):
    with_char = _draw(scene, SceneFrame(POSE_M)).astype(int)
    ground_only = _draw(scene, None).astype(int)
    darker = (with_char.sum(-1) < ground_only.sum(-1) - 40) & grey_mask(with_char.astype(np.uint8))
    assert darker[H // 2:].sum() > 100, "grey ground pixels darkened by the shadow"


def test_blend_tint_changes_the_body_colour(scene):
    plain = _draw(scene, SceneFrame(POSE_M))
    tinted = _draw(scene, SceneFrame(POSE_M, blend_weight=1.0))
    body = character_mask(plain)
    diff = np.abs(plain.astype(int) - tinted.astype(int)).sum(-1)
    assert (diff[body] > 30).mean() > 0.5
    # The tint pulls towards yellow: more red+green on average over the body.
    assert tinted[body][:, :2].astype(int).sum() > plain[body][:, :2].astype(int).sum()


def test_overlays_appear_only_when_given(scene):
    base = _draw(scene, SceneFrame(POSE_M))
    com = np.array([0.0, 1.0, 0.0])
    for extra in (dict(com_m=com),
                  dict(arrow_origin_m=com[None], arrow_vector_m=np.array([[0.8, 0.0, 0.3]]),
                       arrow_color=np.array([[0.1, 0.9, 0.3, 1.0]])),
                  dict(trail_m=np.array([[0.0, 0.9, -2.0], [0.3, 0.9, -1.0], [0.0, 0.9, 0.0]])),
                  dict(markers_m=np.array([[0.6, 0.9, 0.4], [-0.6, 0.9, -0.4]]))):
        img = _draw(scene, SceneFrame(POSE_M, **extra))
        changed = (np.abs(img.astype(int) - base.astype(int)).sum(-1) > 30).sum()
        assert changed > 10, f"overlay {list(extra)} drew nothing"


def test_ground_never_runs_out_far_from_the_origin(scene):
    far = np.array([5000.0, 0.0, -3000.0])
    img = _draw(scene, SceneFrame(POSE_M + far), _camera(far + [0.0, 0.9, 0.0]))
    assert grey_mask(img[H // 2:]).mean() > 0.6
    assert character_mask(img).sum() > 300


def test_instance_buffers_grow_for_long_trails(scene):
    trail = np.stack([np.linspace(-3, 3, 2000), np.full(2000, 0.9), np.zeros(2000)], axis=1)
    img = _draw(scene, SceneFrame(POSE_M, trail_m=trail))
    assert character_mask(img).sum() > 300


def test_stick_figure_and_body_draw_differently(scene):
    body = _draw(scene, SceneFrame(POSE_M, figure="body"))
    stick = _draw(scene, SceneFrame(POSE_M, figure="stick"))
    body_px, stick_px = character_mask(body).sum(), character_mask(stick).sum()
    assert stick_px > 30, "the stick figure's coloured lines are visible"
    assert stick_px < 0.5 * body_px, "lines and dots cover much less than the body's capsules"
    ys_b, xs_b = np.nonzero(character_mask(body))
    ys_s, xs_s = np.nonzero(character_mask(stick))
    assert abs(xs_s.mean() - xs_b.mean()) < 15 and abs(ys_s.mean() - ys_b.mean()) < 15, "the same pose, same place"
    diff = np.abs(body.astype(int) - stick.astype(int)).sum(-1) > 30
    assert diff.sum() > 0.5 * body_px


def test_no_tint_without_a_blend_weight(scene):
    plain = _draw(scene, SceneFrame(POSE_M))
    zero = _draw(scene, SceneFrame(POSE_M, blend_weight=0.0))
    np.testing.assert_array_equal(plain, zero)
