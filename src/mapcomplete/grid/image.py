"""The model image of the reference method, and the way back to map cells.

``map_to_model_image`` crops a grid to its known cells, centres the crop in a
square padded with unknown, and resizes the square to ``size`` × ``size``
pixels with values 0 (obstacle), 0.5 (unknown), 1 (free). Aspect ratio is kept.

Resizing keeps the three values exact. When shrinking, each pixel covers a
block of cells and is an obstacle if any of them is occupied (thin walls
survive heavy downsampling), otherwise free if at least as many cells are free
as unknown, otherwise unknown. When enlarging, each pixel takes its nearest cell.

That rule (``resize="obstacle"``, the reference's look) closes doorways once a pixel is
larger than a door: a 70 m building on 128 pixels has 0.55 m pixels, and the jambs of a
0.9 m door fall into the door's pixels, so a room still unexplored behind an open door
looks sealed. ``resize="open-frontier"`` keeps such openings: a pixel that holds a frontier
cell is drawn free, whatever else it holds. A frontier cell here is a free cell whose unknown
4-neighbour lies in an unknown *region* at the pixel's scale: at least a quarter of the window of
one pixel around it is unknown, so an unknown speck inside a mapped room (a SLAM map's) opens
nothing. Worked out on the known box itself (the padding is unknown by definition and is never
built), one row of pixels at a time: the plain rule's counts first, then the frontier test only in
the pixels that are not drawn free already and hold a free cell, with the rows of a summed-area
table of the known cells that those tests can read (a ring of a pixel's height plus a window);
the slow square-padded reference is ``tests/reference_image.py``.

The same function serves training, evaluation and inference; the
:class:`ImageTransform` it returns maps pixels back to grid cells (saliency).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from mapcomplete._validation import check_int_at_least
from mapcomplete.errors import GridError
from mapcomplete.grid._kernels import frozen_c
from mapcomplete.grid.cells import Cell
from mapcomplete.grid.occupancy import OccupancyGrid, as_cells, known_box_of

__all__ = ["ImageTransform", "RESIZE_RULES", "map_to_model_image", "image_to_grid_cells", "rotate_cells"]

#: how a block of cells becomes one pixel when shrinking (module docstring)
RESIZE_RULES = ("obstacle", "open-frontier")

_FREE = int(Cell.FREE)
_OCC = int(Cell.OCCUPIED)
_UNK = int(Cell.UNKNOWN)


@dataclass(frozen=True)
class ImageTransform:
    """Where the model image sits in the grid.

    The square of ``side_cells`` × ``side_cells`` cells starts at grid cell
    ``(row0, col0)`` (possibly negative: padding) and is drawn on ``size`` pixels.
    Image pixel ``(i, j)`` covers grid rows ``row0 + i * side_cells / size`` onwards.
    """

    row0: int
    col0: int
    side_cells: int
    size: int

    @property
    def cells_per_pixel(self) -> float:
        return self.side_cells / self.size


@numba.njit(cache=True, nogil=True)
def _resize_box(box: np.ndarray, pad_top: int, pad_left: int, side: int, size: int,
                open_frontier: bool) -> np.ndarray:  # pragma: no cover
    """The ``size x size`` image of the square of ``side`` cells that holds the known box ``box``
    at ``(pad_top, pad_left)`` and unknown cells elsewhere (module docstring), from the box alone."""
    bh, bw = box.shape
    out = np.full((size, size), 0.5, np.float32)
    if side <= size:
        for i in range(size):
            r = (i * side) // size - pad_top
            if r < 0 or r >= bh:
                continue
            for j in range(size):
                c = (j * side) // size - pad_left
                if 0 <= c < bw:
                    v = box[r, c]
                    if v == _OCC:
                        out[i, j] = 0.0
                    elif v == _FREE:
                        out[i, j] = 1.0
        return out
    # the pixel of every square row and column, how many of them each pixel covers and where
    # each pixel starts; the pixel of every box column
    pix = np.empty(side, np.int64)
    span = np.zeros(size, np.int64)
    first = np.zeros(size + 1, np.int64)
    for r in range(side):
        pix[r] = (r * size) // side
        span[pix[r]] += 1
    for i in range(size):
        first[i + 1] = first[i] + span[i]
    col_pix = np.empty(bw, np.int64)
    for cb in range(bw):
        col_pix[cb] = pix[cb + pad_left]
    h = max(1, side // size // 2)  # half a pixel, in cells
    window = (2 * h + 1) * (2 * h + 1)
    need = window // 4  # a quarter of the window unknown: a region, not a speck
    # the known cells' summed-area table over the box, kept as a ring of the rows the current
    # pixel row's tests can read (row k: the known cells above box row k, left of each column)
    ring_rows = int(span.max()) + 2 * h + 4
    ring = np.zeros((ring_rows, bw + 1), np.int32)
    next_k = 1  # the next table row to work out (row 0 is all 0)
    n_occ = np.zeros(size, np.int32)
    n_free = np.zeros(size, np.int32)
    for i in range(size):
        b0 = max(first[i] - pad_top, 0)
        b1 = min(first[i + 1] - pad_top, bh)
        if b0 >= b1:
            continue
        # the plain rule: counts of the pixel row's cells
        n_occ[:] = 0
        n_free[:] = 0
        for rb in range(b0, b1):
            for cb in range(bw):
                v = box[rb, cb]
                if v == _OCC:
                    n_occ[col_pix[cb]] += 1
                elif v == _FREE:
                    n_free[col_pix[cb]] += 1
        for j in range(size):
            if n_occ[j] > 0:
                out[i, j] = 0.0
            elif n_free[j] > 0 and 2 * n_free[j] >= span[i] * span[j]:  # free >= unknown: the rest of its cells
                out[i, j] = 1.0
        if not open_frontier:
            continue
        # a frontier cell draws its pixel free; only pixels not free already, with a free cell, ask
        k_max = min(b1 + h + 1, bh)
        while next_k <= k_max:
            src = box[next_k - 1]
            prev = ring[(next_k - 1) % ring_rows]
            cur = ring[next_k % ring_rows]
            acc = 0
            for c in range(bw):
                if src[c] != _UNK:
                    acc += 1
                cur[c + 1] = prev[c + 1] + acc
            next_k += 1
        for j in range(size):
            if out[i, j] == 1.0 or n_free[j] == 0:
                continue
            c_lo = max(first[j] - pad_left, 0)
            c_hi = min(first[j + 1] - pad_left, bw)
            if _has_open_frontier(box, b0, b1, c_lo, c_hi, pad_top, pad_left, side, ring, ring_rows, h,
                                  window, need):
                out[i, j] = 1.0
    return out


@numba.njit(cache=True, nogil=True, inline="always")
def _ring_known(ring: np.ndarray, ring_rows: int, bh: int, bw: int, r0: int, r1: int, c0: int,
                c1: int) -> int:  # pragma: no cover
    """Known cells of the box in rows ``[r0, r1)``, columns ``[c0, c1)`` (clipped to the box),
    from the ring of summed-area rows."""
    r0, r1, c0, c1 = max(r0, 0), min(r1, bh), max(c0, 0), min(c1, bw)
    if r0 >= r1 or c0 >= c1:
        return 0
    lo = ring[r0 % ring_rows]
    hi = ring[r1 % ring_rows]
    return int(hi[c1] - lo[c1] - hi[c0] + lo[c0])


@numba.njit(cache=True, nogil=True)
def _has_open_frontier(box: np.ndarray, b0: int, b1: int, c_lo: int, c_hi: int, pad_top: int, pad_left: int,
                       side: int, ring: np.ndarray, ring_rows: int, h: int, window: int,
                       need: int) -> bool:  # pragma: no cover
    """Whether box rows ``[b0, b1)`` × columns ``[c_lo, c_hi)`` (one pixel's cells) hold a free cell
    whose unknown 4-neighbour lies in an unknown region at the pixel's scale (module docstring);
    the square's outside counts as unknown, and so does every cell of the square outside the box."""
    bh, bw = box.shape
    for rb in range(b0, b1):
        for cb in range(c_lo, c_hi):
            if box[rb, cb] != _FREE:
                continue
            if (0 < rb < bh - 1 and 0 < cb < bw - 1 and box[rb - 1, cb] != _UNK and box[rb + 1, cb] != _UNK
                    and box[rb, cb - 1] != _UNK and box[rb, cb + 1] != _UNK):
                continue  # inside the box, every 4-neighbour known: not a frontier cell
            for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1)):
                nr, nc = rb + dr, cb + dc
                sr, sc = nr + pad_top, nc + pad_left
                if sr < 0 or sc < 0 or sr >= side or sc >= side:
                    return True
                if 0 <= nr < bh and 0 <= nc < bw and box[nr, nc] != _UNK:
                    continue
                if window - _ring_known(ring, ring_rows, bh, bw, nr - h, nr + h + 1, nc - h, nc + h + 1) >= need:
                    return True
    return False


def map_to_model_image(
    grid: OccupancyGrid | Any, *, size: int, resize: str = "obstacle",
) -> tuple[NDArray[np.float32], ImageTransform]:
    """Model image ([size, size] float32 in {0, 0.5, 1}) of ``grid`` and its :class:`ImageTransform`.

    ``grid`` is an :class:`OccupancyGrid` or a 2-D array of :class:`Cell` values; ``resize`` is
    one of :data:`RESIZE_RULES` (module docstring).
    Raises :class:`GridError` if no cell is known (there is nothing to centre on).
    """
    s = check_int_at_least("size", size, 1)
    if resize not in RESIZE_RULES:
        raise GridError(f"resize: expected one of {', '.join(RESIZE_RULES)}, got {str(resize)[:40]!r}")
    cells = frozen_c(grid.cells if isinstance(grid, OccupancyGrid) else as_cells(grid, name="grid"), np.uint8)
    r0, r1, c0, c1 = known_box_of(grid, cells)
    if r1 == 0:
        raise GridError("map_to_model_image: the map has no known cell")
    h, w = r1 - r0, c1 - c0
    side = max(h, w)
    pad_top, pad_left = (side - h) // 2, (side - w) // 2
    image = _resize_box(frozen_c(cells[r0:r1, c0:c1], np.uint8), pad_top, pad_left, side, s, resize == "open-frontier")
    return image, ImageTransform(row0=r0 - pad_top, col0=c0 - pad_left, side_cells=side, size=s)


def image_to_grid_cells(
    values: NDArray[Any], transform: ImageTransform, shape: tuple[int, int], *, fill: float = 0.0
) -> NDArray[np.float32]:
    """Resample a [size, size] per-pixel array (a heat map) onto a grid of ``shape`` [rows, cols].

    Cells outside the model image get ``fill``. Nearest pixel, so values are kept exactly.
    """
    v = np.asarray(values, dtype=np.float32)
    if v.shape != (transform.size, transform.size):
        raise GridError(f"values: expected shape {(transform.size, transform.size)}, got {v.shape}")
    rows, cols = int(shape[0]), int(shape[1])
    out = np.full((rows, cols), fill, np.float32)
    rr = np.arange(rows) - transform.row0
    cc = np.arange(cols) - transform.col0
    rin = (rr >= 0) & (rr < transform.side_cells)
    cin = (cc >= 0) & (cc < transform.side_cells)
    if not rin.any() or not cin.any():
        return out
    pi = (rr[rin] * transform.size) // transform.side_cells
    pj = (cc[cin] * transform.size) // transform.side_cells
    out[np.ix_(rin, cin)] = v[np.ix_(pi, pj)]
    return out


def rotate_cells(cells: NDArray[Any], angle_rad: float) -> NDArray[np.uint8]:
    """``cells`` ([rows, cols] of :class:`Cell` values) rotated by ``angle_rad`` about their centre.

    Counter-clockwise in the map frame (rows grow along +y). The output is the smallest
    square-pixel canvas that holds the whole rotated input; each output cell takes its
    nearest input cell (values stay exact) and cells that come from outside the input are
    UNKNOWN. What a map built in a frame turned by ``angle_rad`` looks like: the map frame
    of a SLAM run is the robot's start pose, so real maps are rarely axis-aligned.
    """
    src = as_cells(cells, name="cells")
    if src.ndim != 2:
        raise GridError(f"cells: expected a 2-D array, got shape {src.shape}")
    a = float(angle_rad)
    if not np.isfinite(a):
        raise GridError(f"angle_rad: expected a finite number, got {angle_rad!r}")
    rows, cols = src.shape
    if rows == 0 or cols == 0:
        empty: NDArray[np.uint8] = src.copy()
        return empty
    c, s = float(np.cos(a)), float(np.sin(a))
    out_rows = int(np.ceil(abs(s) * cols + abs(c) * rows - 1e-9))
    out_cols = int(np.ceil(abs(c) * cols + abs(s) * rows - 1e-9))
    out: NDArray[np.uint8] = _rotate_kernel(np.ascontiguousarray(src), c, s, max(out_rows, 1), max(out_cols, 1))
    return out


@numba.njit(cache=True, nogil=True)
def _rotate_kernel(src: np.ndarray, c: float, s: float, out_rows: int, out_cols: int) -> np.ndarray:  # pragma: no cover
    rows, cols = src.shape
    out = np.zeros((out_rows, out_cols), np.uint8)  # Cell.UNKNOWN == 0
    cy_in, cx_in = rows / 2.0, cols / 2.0
    cy_out, cx_out = out_rows / 2.0, out_cols / 2.0
    for i in range(out_rows):
        y = i + 0.5 - cy_out
        for j in range(out_cols):
            x = j + 0.5 - cx_out
            # inverse rotation: output centre (x, y) -> input centre
            xs = c * x + s * y + cx_in
            ys = -s * x + c * y + cy_in
            ci = int(np.floor(xs))
            ri = int(np.floor(ys))
            if 0 <= ri < rows and 0 <= ci < cols:
                out[i, j] = src[ri, ci]
    return out
