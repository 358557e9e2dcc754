"""The one tiling plan of the all-pairs distance database: tiles, halos, row chunks and the memory budget.

Every backend (single process `mgcore.database.distance`, Dask `mgcore.database.distributed`, torch
`mgcore.database.gpu`) takes its work from here, so they cut the frame×frame matrix the same way and their results agree
bit for bit (CPU backends) or to float64 summation order (torch).

- A *tile* owns the pairs rows[0] ≤ i < rows[1], cols[0] ≤ j < cols[1]; tiles cover the matrix without overlap in
  row-major order, so per-tile candidate tables merge by concatenation.
- Its *halo* is one pair on every side, clamped to the matrix: the strict 8-neighbour local-minimum test of an owned
  pair needs all its neighbours. `Tile.computed_rows` / `computed_cols` are the ranges a backend evaluates.
- A tile's computed rows are cut into *row chunks* of fixed length (`chunk_rows`): each chunk restarts its diagonal
  sliding sums with a direct k-long sum, so chunk boundaries decide float64 rounding. They depend only on the tile
  and the window, never on the thread count, which is why results do not depend on the number of threads.
- The *memory budget*: a tile's working set (three float64 Gram blocks with the k−1 window overhang, plus the
  candidate output buffers) stays within a quarter of `max_memory_bytes`; the tile side halves until it does.

Pure Python, no numpy import: cheap to import from the CLI.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from mgcore.base import validate

DEFAULT_TILE = 2048  # pairs per tile side: big enough for efficient Gram GEMMs, small enough to bound memory
MIN_TILE = 64
HALO = 1  # the 8-neighbour minimum test looks one pair away
MIN_CHUNK_ROWS = 128
# Bytes per stored candidate in a tile's output buffer (int64 index + 8 float64 values) and the most candidates a
# region can hold: strict 8-neighbour minima are never adjacent, so at most one in every 2×2 cells.
CANDIDATE_SLOT_BYTES = 8 + 8 * 8
DENSE_BLOCK_BYTES = 64e6  # Gram workspace of an on-demand dense block (row strips)


@dataclass(frozen=True)
class Tile:
    """Owned pair ranges (global frame indices, stop exclusive) and the halo'd ranges a backend computes."""

    rows: tuple[int, int]
    cols: tuple[int, int]
    computed_rows: tuple[int, int]
    computed_cols: tuple[int, int]

    @property
    def n_pairs(self) -> int:
        return (self.rows[1] - self.rows[0]) * (self.cols[1] - self.cols[0])

    @property
    def computed_shape(self) -> tuple[int, int]:
        return (self.computed_rows[1] - self.computed_rows[0], self.computed_cols[1] - self.computed_cols[0])


@dataclass(frozen=True)
class TilingPlan:
    """The tiles of one build, in the order every backend feeds them to the candidate accumulator."""

    n_frames: int
    window: int
    tile: int
    tiles: tuple[Tile, ...]
    max_memory_bytes: float
    symmetric: bool = False

    @property
    def workspace_shape(self) -> tuple[int, int]:
        """The largest computed block of any tile (buffers of this size serve every tile)."""
        side = min(self.tile + 2 * HALO, self.n_frames)
        return side, side

    @property
    def workspace_bytes(self) -> int:
        return tile_bytes(*self.workspace_shape, self.window)

    @property
    def n_pairs(self) -> int:
        return self.n_frames * self.n_frames

    def covered(self, pairs_done: int) -> int:
        """Pairs of the matrix accounted for once tiles with `pairs_done` own pairs are done (for progress): the
        same in a full plan; in a symmetric plan the left-out mirrors count in proportion, reaching n² at the end."""
        if not self.symmetric:
            return int(pairs_done)
        own = sum(t.n_pairs for t in self.tiles)
        return self.n_pairs if pairs_done >= own else int(pairs_done * self.n_pairs // max(own, 1))


def with_halo(rows: tuple[int, int], cols: tuple[int, int], n_frames: int) -> Tile:
    """The tile owning rows × cols with its one-pair halo clamped to the n_frames × n_frames matrix."""
    r0, r1 = int(rows[0]), int(rows[1])
    c0, c1 = int(cols[0]), int(cols[1])
    if not (0 <= r0 <= r1 <= n_frames and 0 <= c0 <= c1 <= n_frames):
        raise ValueError(f"tile rows {rows} cols {cols} outside 0..{n_frames}")
    return Tile((r0, r1), (c0, c1), (max(r0 - HALO, 0), min(r1 + HALO, n_frames)),
                (max(c0 - HALO, 0), min(c1 + HALO, n_frames)))


def gram_bytes(rows: int, cols: int, window: int) -> int:
    """Three float64 Gram blocks of a computed block rows × cols (each overhangs by k−1 frames)."""
    return 3 * 8 * (rows + window - 1) * (cols + window - 1)


def candidate_buffer_slots(rows: int, cols: int, row_clips: int = 1, col_clips: int = 1) -> int:
    """Candidate slots per kind for owned cells rows × cols spanning `row_clips` × `col_clips` clip pairs: within a
    clip pair two adjacent cells cannot both be strict minima (the smaller or equal one blocks the other), so a
    piece of h × w cells holds at most ceil(h/2)·ceil(w/2) ≤ (h/2 + 1)(w/2 + 1); summed over the pieces."""
    return (rows // 2 + row_clips) * (cols // 2 + col_clips)


def tile_bytes(rows: int, cols: int, window: int) -> int:
    """Working set of one computed block: its Grams and both kinds' candidate buffers (virtual memory for the
    buffers: only the slots a tile fills are ever touched)."""
    return gram_bytes(rows, cols, window) + 2 * CANDIDATE_SLOT_BYTES * candidate_buffer_slots(rows, cols)


def plan_tiles(n_frames: int, window: int, max_memory_bytes: float = 2e9, tile: int | None = None,
               symmetric: bool = False) -> TilingPlan:
    """Square tiles of side `tile` (default DEFAULT_TILE, halved while a tile's working set exceeds a quarter of
    the budget, never below MIN_TILE) covering the matrix in row-major order. `symmetric`: the database is
    symmetric under (i, j) → (j − k + 1, i + k − 1) (`distance.is_symmetric`), so the tiles whose pairs all lie
    below the mirror line j − i = k − 1 are left out (their candidates are the mirrors of the others')."""
    n = int(n_frames)
    k = int(window)
    side = max(1, min(DEFAULT_TILE if tile is None else int(tile), max(n, 1)))
    while side > MIN_TILE and tile_bytes(side + 2 * HALO, side + 2 * HALO, k) > 0.25 * max_memory_bytes:
        side //= 2
    starts = range(0, n, side)
    tiles = tuple(with_halo((i0, min(i0 + side, n)), (j0, min(j0 + side, n)), n) for i0 in starts for j0 in starts
                  if not symmetric or min(j0 + side, n) - 1 - i0 >= k - 1)
    return TilingPlan(n_frames=n, window=k, tile=side, tiles=tiles, max_memory_bytes=float(max_memory_bytes),
                      symmetric=bool(symmetric))


def chunk_rows(n_rows: int, window: int) -> int:
    """Rows per chunk of a computed block: about 16·k or more, cut evenly, independent of threads (bit-identical
    results). Each chunk pays a direct k-long restart sum and computes its own Gram rows with a k−1 overhang and a
    one-row halo, so both overheads stay ≤ ~1/16 of its work."""
    target = max(16 * int(window), MIN_CHUNK_ROWS)
    pieces = max(1, -(-int(n_rows) // target))
    return max(1, -(-int(n_rows) // pieces))


def row_chunks(n_rows: int, window: int) -> list[tuple[int, int]]:
    """The [start, stop) row chunks of a computed block of n_rows rows (local indices)."""
    step = chunk_rows(n_rows, window)
    return [(r, min(r + step, n_rows)) for r in range(0, int(n_rows), step)]


def dense_row_blocks(rows: tuple[int, int], cols: tuple[int, int], window: int,
                     gram_budget_bytes: float = DENSE_BLOCK_BYTES) -> list[tuple[int, int]]:
    """Row strips of an on-demand dense block rows × cols whose Grams fit `gram_budget_bytes`."""
    n_c = int(cols[1]) - int(cols[0])
    per_row = 24 * (n_c + window)
    step = max(1, int(gram_budget_bytes // max(per_row, 1)))
    return [(r, min(r + step, int(rows[1]))) for r in range(int(rows[0]), int(rows[1]), step)]


def window_bytes(window: int) -> int:
    """Working memory of the distance kernel's smallest tile for `window` (mgcore.database.tiling, the plan every
    backend uses): the three float64 Gram blocks overhang by k−1 frames, so the window alone can make them huge."""
    side = MIN_TILE + 2 * HALO
    return tile_bytes(side, side, int(window))


def check_window(window, *, clip_frames: Sequence[int] | None = None, option: str = "--window",
                 available: float | None = None) -> int | None:
    """A database window k in frames: an integer >= 2, no longer than the longest clip (else no pair is valid),
    and small enough that the kernel's working set fits in memory. None (the default window) passes through."""
    if window is None:
        return None
    k = validate.check_int(window, option, lo=validate.WINDOW_MIN)
    if clip_frames is not None and len(clip_frames):
        longest = int(max(clip_frames))
        if k > longest:
            shorter = max(validate.WINDOW_MIN, longest // 4)
            raise validate.ValidationError(f"{option} {k} is longer than the longest clip ({longest} frames at the "
                                           f"working fps): no pair of windows fits; use {option} {shorter} or less")
    validate.check_memory(window_bytes(k), f"the distance kernel for {option} {k}", f"lower {option}",
                          available=available)
    return k
