"""Unit meshes in the segment frame of shaders/mesh.glsl.

Each vertex is 7 float32: `x, y, zr, s, nx, ny, nz`. `x, y, zr` are offsets in radius units along the segment frame
(u, v, w), `s` is the fraction along the segment a -> b, and `n` is the normal in the (u, v, w) frame. One shader then
draws cylinders (bones, trail), cones (arrow heads) and spheres (joints, markers) from per-instance (a, b, radius).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class MeshData:
    vertices: np.ndarray  # [V, 7] float32: x, y, zr, s, nx, ny, nz
    indices: np.ndarray   # [T*3] uint32


def cylinder(segments: int = 16) -> MeshData:
    """Open cylinder of radius 1 from s = 0 to s = 1 (the joint spheres cover the ends)."""
    angle = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    c, s = np.cos(angle), np.sin(angle)
    verts = np.zeros((2 * segments, 7), np.float32)
    for ring, frac in enumerate((0.0, 1.0)):
        v = verts[ring * segments:(ring + 1) * segments]
        v[:, 0], v[:, 1], v[:, 3] = c, s, frac
        v[:, 4], v[:, 5] = c, s
    i = np.arange(segments)
    j = (i + 1) % segments
    tris = np.stack([i, j, i + segments, j, j + segments, i + segments], axis=1).reshape(-1, 3)
    return MeshData(verts, tris.astype(np.uint32).ravel())


def cone(segments: int = 16) -> MeshData:
    """Cone of base radius 1 at s = 0 with its tip at s = 1, with a base disc."""
    angle = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    c, s = np.cos(angle), np.sin(angle)
    # The normal of a cone side leans towards the tip; lengths are in radius units so use a 1:1 slope.
    side = np.zeros((2 * segments, 7), np.float32)
    side[:segments, 0], side[:segments, 1] = c, s
    side[segments:, 3] = 1.0
    n = np.stack([c, s, np.full_like(c, 0.5)], axis=1) / np.sqrt(1.25)
    side[:segments, 4:7] = n
    side[segments:, 4:7] = n
    base = np.zeros((segments + 1, 7), np.float32)
    base[:segments, 0], base[:segments, 1] = c, s
    base[:, 6] = -1.0
    verts = np.concatenate([side, base])
    i = np.arange(segments)
    j = (i + 1) % segments
    side_tris = np.stack([i, j, i + segments], axis=1)
    centre = 2 * segments + segments
    base_tris = np.stack([2 * segments + j, 2 * segments + i, np.full_like(i, centre)], axis=1)
    return MeshData(verts, np.concatenate([side_tris, base_tris]).astype(np.uint32).ravel())


def sphere(rings: int = 8, segments: int = 12) -> MeshData:
    """Unit sphere around the segment start (s = 0)."""
    theta = np.linspace(0.0, np.pi, rings + 1)          # polar angle from +w
    phi = np.linspace(0.0, 2.0 * np.pi, segments + 1)   # duplicated seam keeps indexing simple
    t, p = np.meshgrid(theta, phi, indexing="ij")
    x, y, z = np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)
    verts = np.zeros((t.size, 7), np.float32)
    verts[:, 0], verts[:, 1], verts[:, 2] = x.ravel(), y.ravel(), z.ravel()
    verts[:, 4], verts[:, 5], verts[:, 6] = x.ravel(), y.ravel(), z.ravel()
    r, s = np.meshgrid(np.arange(rings), np.arange(segments), indexing="ij")
    a = r * (segments + 1) + s
    b = a + segments + 1
    tris = np.stack([a, b, a + 1, a + 1, b, b + 1], axis=-1).reshape(-1, 3)
    return MeshData(verts, tris.astype(np.uint32).ravel())


def ground_quad() -> np.ndarray:
    """[4, 2] float32 corners of the unit ground quad, as a triangle strip."""
    return np.array([[-1, -1], [1, -1], [-1, 1], [1, 1]], np.float32)


def capsule(rings: int = 4, segments: int = 16) -> MeshData:
    """Capsule of radius 1 around the segment s = 0..1: a hemisphere at each end joined by the cylinder side.

    The same lattice as `sphere`, from the +w pole down: the top cap sits at s = 1, the bottom cap at s = 0, and the
    band between the two equator rows is the cylinder.
    """
    theta = np.concatenate([np.linspace(0.0, np.pi / 2, rings + 1), np.linspace(np.pi / 2, np.pi, rings + 1)])
    frac = np.concatenate([np.ones(rings + 1), np.zeros(rings + 1)])
    phi = np.linspace(0.0, 2.0 * np.pi, segments + 1)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    x, y, z = np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)
    verts = np.zeros((t.size, 7), np.float32)
    verts[:, 0], verts[:, 1], verts[:, 2] = x.ravel(), y.ravel(), z.ravel()
    verts[:, 3] = np.repeat(frac, segments + 1)
    verts[:, 4], verts[:, 5], verts[:, 6] = x.ravel(), y.ravel(), z.ravel()
    n_rows = len(theta) - 1
    r, s = np.meshgrid(np.arange(n_rows), np.arange(segments), indexing="ij")
    a = r * (segments + 1) + s
    b = a + segments + 1
    tris = np.stack([a, b, a + 1, a + 1, b, b + 1], axis=-1).reshape(-1, 3)
    return MeshData(verts, tris.astype(np.uint32).ravel())
