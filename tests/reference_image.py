"""Slow reference of the model image's resize (``grid.image``): the square-padded version.

The way ``map_to_model_image`` resized before its kernel worked on the known box itself: the
known box copied into a square padded with unknown, a summed-area table over the whole square,
an integer division per cell. Used by ``tests/test_image_kernel.py`` only (jit-compiled, so the
comparison runs at a usable speed; the logic is the reference's).
"""

from __future__ import annotations

import numba
import numpy as np

from mapcomplete.grid import Cell

_FREE = int(Cell.FREE)
_OCC = int(Cell.OCCUPIED)
_UNK = int(Cell.UNKNOWN)


@numba.njit(cache=False)
def _unknown_around(known_sum: np.ndarray, r: int, c: int, h: int) -> int:
    """Unknown cells in the (2h+1)^2 window at (r, c); cells outside the square count as unknown."""
    n = known_sum.shape[0] - 1
    r0, r1, c0, c1 = max(r - h, 0), min(r + h + 1, n), max(c - h, 0), min(c + h + 1, n)
    known = known_sum[r1, c1] - known_sum[r0, c1] - known_sum[r1, c0] + known_sum[r0, c0]
    return int((2 * h + 1) * (2 * h + 1) - known)


@numba.njit(cache=False)
def _resize_counts(square: np.ndarray, size: int, open_frontier: bool) -> np.ndarray:
    side = square.shape[0]
    out = np.full((size, size), 0.5, np.float32)
    if side <= size:
        for i in range(size):
            r = (i * side) // size
            for j in range(size):
                c = (j * side) // size
                v = square[r, c]
                if v == _OCC:
                    out[i, j] = 0.0
                elif v == _FREE:
                    out[i, j] = 1.0
        return out
    n_occ = np.zeros((size, size), np.int32)
    n_free = np.zeros((size, size), np.int32)
    n_unk = np.zeros((size, size), np.int32)
    n_front = np.zeros((size, size), np.int32)
    h = max(1, side // size // 2)  # half a pixel, in cells
    need = (2 * h + 1) * (2 * h + 1) // 4  # a quarter of the window unknown: a region, not a speck
    known_sum = np.zeros((side + 1, side + 1), np.int32)
    if open_frontier:
        for r in range(side):
            acc = 0
            for c in range(side):
                if square[r, c] != _UNK:
                    acc += 1
                known_sum[r + 1, c + 1] = known_sum[r, c + 1] + acc
    for r in range(side):
        i = (r * size) // side
        for c in range(side):
            j = (c * size) // side
            v = square[r, c]
            if v == _OCC:
                n_occ[i, j] += 1
            elif v == _FREE:
                n_free[i, j] += 1
                if open_frontier:
                    # a frontier cell whose unknown 4-neighbour lies in an unknown region at the
                    # pixel's scale (not a speck); the square's outside counts as unknown
                    for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1)):
                        rr, cc = r + dr, c + dc
                        outside = rr < 0 or cc < 0 or rr >= side or cc >= side
                        if outside or square[rr, cc] == _UNK:
                            if outside or _unknown_around(known_sum, rr, cc, h) >= need:
                                n_front[i, j] += 1
                                break
            else:
                n_unk[i, j] += 1
    for i in range(size):
        for j in range(size):
            if n_front[i, j] > 0:
                out[i, j] = 1.0
            elif n_occ[i, j] > 0:
                out[i, j] = 0.0
            elif n_free[i, j] >= n_unk[i, j]:
                out[i, j] = 1.0
    return out



def model_image(cells: np.ndarray, size: int, open_frontier: bool) -> np.ndarray:
    """The image ``map_to_model_image`` made: crop to the known cells, centre in a square of
    unknown, resize."""
    known = cells != _UNK
    rows = np.flatnonzero(known.any(axis=1))
    cols = np.flatnonzero(known.any(axis=0))
    r0, r1, c0, c1 = int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1
    h, w = r1 - r0, c1 - c0
    side = max(h, w)
    pad_top, pad_left = (side - h) // 2, (side - w) // 2
    square = np.zeros((side, side), np.uint8)
    square[pad_top : pad_top + h, pad_left : pad_left + w] = cells[r0:r1, c0:c1]
    return _resize_counts(square, size, open_frontier)
