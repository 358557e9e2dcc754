"""Copies of BVH clips with capture-like noise: uniform jitter on every rotation channel (METHOD.md §11 experiments).

The header and every non-rotation channel are kept verbatim; each rotation channel value (degrees) gets an
independent uniform draw in [−amplitude, +amplitude], seeded, so a test or bench can make its noisy copies in a
temporary folder and compare them with the clean file.
"""

from __future__ import annotations

import io
import os

import numpy as np

from mgcore.base.atomic import atomic_write_text
from mgcore.motion.bvh import read_bvh


def rotation_columns(bvh) -> np.ndarray:
    """Indices into `bvh.motion` of every rotation channel (all joints)."""
    cols = [col for chans, cc in zip(bvh.channels, bvh.channel_columns(), strict=True)
            for c, col in zip(chans, cc, strict=True) if c.lower().endswith("rotation")]
    return np.asarray(cols, dtype=np.int64)


def write_jittered(src: str | os.PathLike, dst: str | os.PathLike, amplitude_deg: float = 0.3,
                   seed: int = 0) -> None:
    """Write `src` to `dst` (atomically) with uniform ±`amplitude_deg` noise on every rotation channel."""
    bvh = read_bvh(src)
    text = open(src, encoding="utf-8", errors="replace").read()
    lines = text.splitlines()
    motion_at = next(i for i, line in enumerate(lines) if line.strip().upper() == "MOTION")
    motion = bvh.motion.copy()
    cols = rotation_columns(bvh)
    rng = np.random.default_rng(seed)
    motion[:, cols] += rng.uniform(-amplitude_deg, amplitude_deg, size=(motion.shape[0], len(cols)))
    buf = io.StringIO()
    np.savetxt(buf, motion, fmt="%.6f", delimiter=" ")
    head = lines[: motion_at + 1] + [f"Frames: {motion.shape[0]}", f"Frame Time: {bvh.frame_time_s:.8f}"]
    atomic_write_text(dst, "\n".join(head) + "\n" + buf.getvalue())
