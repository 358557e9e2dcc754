"""mgcore.database.tiling: the one tiling plan covers every pair once, halos are one pair clamped to the matrix, row
chunks are fixed by the block (never by threads), and the memory budget shrinks the tiles."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mgcore.base.validate import ValidationError
from mgcore.database import tiling


@settings(max_examples=60, deadline=None)
@given(n=st.integers(1, 300), tile=st.integers(8, 400), window=st.integers(1, 50))
def test_tiles_cover_every_pair_once_with_clamped_halos(n, tile, window):
    plan = tiling.plan_tiles(n, window, 2e9, tile)
    cover = np.zeros((n, n), np.int64)
    rows, cols = plan.workspace_shape
    for t in plan.tiles:
        (i0, i1), (j0, j1) = t.rows, t.cols
        cover[i0:i1, j0:j1] += 1
        assert t.computed_rows == (max(i0 - 1, 0), min(i1 + 1, n))
        assert t.computed_cols == (max(j0 - 1, 0), min(j1 + 1, n))
        assert t.computed_shape[0] <= rows and t.computed_shape[1] <= cols
    assert np.all(cover == 1)
    assert sum(t.n_pairs for t in plan.tiles) == plan.n_pairs == n * n
    starts = [t.rows[0] * n + t.cols[0] for t in plan.tiles]
    assert starts == sorted(starts)  # row-major: the order every backend feeds the candidate accumulator


@settings(max_examples=60, deadline=None)
@given(n_rows=st.integers(1, 5000), window=st.integers(1, 60))
def test_row_chunks_partition_the_block_independently_of_threads(n_rows, window):
    chunks = tiling.row_chunks(n_rows, window)
    assert chunks[0][0] == 0 and chunks[-1][1] == n_rows
    assert all(a[1] == b[0] and a[0] < a[1] for a, b in zip(chunks, chunks[1:]))
    sizes = [b - a for a, b in chunks]
    assert max(sizes) - min(sizes) <= 1 or len(chunks) == 1 or sizes[-1] < sizes[0]
    assert max(sizes) <= max(16 * window, tiling.MIN_CHUNK_ROWS)
    assert tiling.row_chunks(n_rows, window) == chunks  # a pure function of the block: no thread count in it


def test_budget_shrinks_tiles_and_bounds_the_working_set():
    big = tiling.plan_tiles(50_000, 10, 2e9)
    assert big.tile == tiling.DEFAULT_TILE
    small = tiling.plan_tiles(50_000, 10, 4e7)
    assert small.tile < big.tile and small.workspace_bytes <= 0.25 * 4e7
    tiny = tiling.plan_tiles(5_000, 10, 1e3)
    assert tiny.tile == tiling.MIN_TILE  # never below the minimum, whatever the budget


def test_candidate_slots_bound_the_strict_minima():
    """Strict minima are never adjacent within a clip pair: a checkerboard of every other cell is the worst case."""
    for h, w in ((1, 1), (2, 2), (3, 5), (64, 33)):
        worst = ((h + 1) // 2) * ((w + 1) // 2)
        assert tiling.candidate_buffer_slots(h, w) >= worst
    assert tiling.candidate_buffer_slots(10, 10, 3, 2) >= 3 * 2 * 4  # each clip pair piece on its own


@settings(max_examples=40, deadline=None)
@given(n=st.integers(1, 300), tile=st.integers(8, 200), window=st.integers(1, 40))
def test_symmetric_plan_keeps_every_pair_or_its_mirror(n, tile, window):
    """A symmetric plan (corresponding pairing) leaves out only tiles below the mirror line j − i = k − 1: every
    pair on or above the line is owned by a kept tile, so every pair below it is the mirror of a kept one."""
    full = tiling.plan_tiles(n, window, 2e9, tile)
    sym = tiling.plan_tiles(n, window, 2e9, tile, symmetric=True)
    assert set(sym.tiles) <= set(full.tiles) and sym.symmetric
    owned = np.zeros((n, n), bool)
    for t in sym.tiles:
        owned[t.rows[0]:t.rows[1], t.cols[0]:t.cols[1]] = True
    i, j = np.indices((n, n))
    assert np.all(owned[j - i >= window - 1])
    assert sym.covered(sum(t.n_pairs for t in sym.tiles)) == n * n
    if n >= 4 * tile and tile >= 2 * window:
        assert len(sym.tiles) < len(full.tiles)  # tiles entirely below the line are left out


def test_window_bounds_and_memory():
    assert tiling.check_window(None) is None
    assert tiling.check_window(10, clip_frames=[100, 300]) == 10
    with pytest.raises(ValidationError, match=">= 2"):
        tiling.check_window(1)
    with pytest.raises(ValidationError, match="longest clip"):
        tiling.check_window(301, clip_frames=[100, 300])
    with pytest.raises(ValidationError, match="lower --window") as e:
        tiling.check_window(100000)  # ~224 GiB of Gram matrices: more than any machine this runs on
    assert "GiB" in str(e.value) and "\n" not in str(e.value)
    # The estimate is the kernel's own smallest tile (mgcore.database.tiling), which grows with the window squared.
    plan = tiling.plan_tiles(10_000, 500, max_memory_bytes=1e6)  # a tiny budget: the tile shrinks to its minimum
    assert tiling.window_bytes(500) == tiling.tile_bytes(*plan.workspace_shape, 500)
    assert tiling.window_bytes(2000) > 10 * tiling.window_bytes(500)
