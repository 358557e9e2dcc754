"""Shared GL test helpers: one EGL context for the whole test session, and pixel classifiers for scene images.

Tests skip (with the reason) only when EGL cannot be created; on the project's machines and in CI it can.
Test modules import `gl_ctx_fixture`, which pytest then offers as the fixture `gl_ctx`.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest


@functools.lru_cache(maxsize=1)
def _egl_context():
    import moderngl

    try:
        return moderngl.create_standalone_context(backend="egl", require=330), None
    except Exception as exc:  # noqa: BLE001 - glcontext raises bare Exceptions
        return None, f"no EGL context ({exc}); install libegl1 libgl1"


def require_egl() -> None:
    """Skip, with the reason, where no EGL context can be created (tests that create their own, like mg record)."""
    ctx, reason = _egl_context()
    if ctx is None:
        pytest.skip(reason)


@pytest.fixture(name="gl_ctx")
def gl_ctx_fixture():
    """The session's EGL context; fails the test if it leaves a GL error behind (moderngl's own pattern)."""
    ctx, reason = _egl_context()
    if ctx is None:
        pytest.skip(reason)
    # Current for the test: an in-process `mg record` (tests/app/test_record.py) makes and releases a context of its
    # own, after which GL calls on this one fail (GL_INVALID_OPERATION) until it is made current again.
    with ctx:
        assert ctx.error == "GL_NO_ERROR"
        yield ctx
        assert ctx.error == "GL_NO_ERROR"


def offscreen(ctx, w: int, h: int):
    return ctx.framebuffer(color_attachments=[ctx.renderbuffer((w, h))],
                           depth_attachment=ctx.depth_renderbuffer((w, h)))


@functools.lru_cache(maxsize=1)
def _anchor(ctx):
    return ctx.simple_framebuffer((1, 1))


def release_fbo(ctx, fbo) -> None:
    """Release a framebuffer without leaving it bound: moderngl re-binds the current framebuffer after creating
    another one, which is an error if that one was deleted (a standalone context has no screen to fall back to)."""
    _anchor(ctx).use()
    fbo.release()


def read_rgb(fbo, w: int, h: int) -> np.ndarray:
    """[H, W, 3] uint8, top row first."""
    return np.frombuffer(fbo.read(components=3), np.uint8).reshape(h, w, 3)[::-1].copy()


def character_mask(img: np.ndarray) -> np.ndarray:
    """Pixels of the body's side colours: saturated blue (left) or orange (right); ground, sky and UI are not."""
    rgb = img.astype(np.int32)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    blue = (b > r + 60) & (b > g + 25)
    orange = (r > b + 70) & (r > g + 30)
    return blue | orange


def grey_mask(img: np.ndarray) -> np.ndarray:
    """Neutral grey pixels (the checker ground)."""
    rgb = img.astype(np.int32)
    spread = rgb.max(axis=-1) - rgb.min(axis=-1)
    level = rgb.mean(axis=-1)
    return (spread < 16) & (level > 40) & (level < 200)
