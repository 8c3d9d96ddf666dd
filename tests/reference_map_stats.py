"""Slow reference of the map statistics' frontier groups and pockets (``grid._kernels``).

The numpy / ``scipy.ndimage`` way ``grid.stats`` computed them before the numba kernel:
frontier cells by shifted masks, ``ndimage.label`` with a 3 × 3 structure for the groups, and
``ndimage.label`` (4-connected) for the unknown pockets, each pocket at a frontier when one of
its cells is a 4-neighbour of a frontier cell; and the doorway statistics' door blocks as a block
maximum and a grey dilation of the whole frame. Used by ``tests/test_map_stats_kernel.py`` only.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from mapcomplete.grid import Cell


def four_neighbour_of(mask: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """Cells with a 4-neighbour in ``mask`` (outside the array counts as not in it)."""
    out = np.zeros_like(mask)
    out[1:, :] |= mask[:-1, :]
    out[:-1, :] |= mask[1:, :]
    out[:, 1:] |= mask[:, :-1]
    out[:, :-1] |= mask[:, 1:]
    return out


def frontier_groups_and_pockets(box: NDArray[np.uint8], above: bool, below: bool, left: bool, right: bool
                                ) -> tuple[NDArray[np.int32], NDArray[np.int64], NDArray[np.int64], int, int,
                                           NDArray[np.int64]]:
    """What ``grid._kernels.frontier_groups_and_pockets`` returns, pockets in label order."""
    unk = box == int(Cell.UNKNOWN)
    free = box == int(Cell.FREE)
    outside = np.zeros((box.shape[0] + 2, box.shape[1] + 2), dtype=bool)
    outside[1:-1, 1:-1] = unk
    outside[0, 1:-1] = above
    outside[-1, 1:-1] = below
    outside[1:-1, 0] = left
    outside[1:-1, -1] = right
    frontier = free & four_neighbour_of(outside)[1:-1, 1:-1]
    labels, n = ndimage.label(frontier, structure=np.ones((3, 3), dtype=bool))
    group_cells = np.bincount(labels.ravel(), minlength=n + 1).astype(np.int64)
    group_cells[0] = 0
    pockets, m = ndimage.label(unk)
    sizes = np.bincount(pockets.ravel(), minlength=m + 1)
    on_border = np.zeros(m + 1, dtype=bool)
    for edge in (pockets[0], pockets[-1], pockets[:, 0], pockets[:, -1]):
        on_border[edge] = True
    at_frontier = np.zeros(m + 1, dtype=bool)
    at_frontier[pockets[four_neighbour_of(frontier) & unk]] = True
    table = np.stack([sizes, on_border, at_frontier], axis=1).astype(np.int64)[1:]
    return (labels.astype(np.int32), group_cells, table, int(free.sum()), int(unk.sum()),
            np.flatnonzero(labels).astype(np.int64))


def open_unknown_blocks(unknown: NDArray[np.bool_], f: int, pad: int, hh: int, ww: int, rc: int
                        ) -> NDArray[np.bool_]:
    """What ``grid._kernels.open_unknown_blocks`` returns: the box placed in an unknown frame,
    blocks unknown where all their cells are, then two chessboard distance transforms."""
    h, w = unknown.shape
    unk = np.ones((hh, ww), dtype=bool)
    unk[pad:pad + h, pad:pad + w] = unknown
    coarse = unk[0::f, 0::f].copy()
    for i in range(f):
        for j in range(f):
            if i or j:
                coarse &= unk[i::f, j::f]
    eroded = ndimage.distance_transform_cdt(coarse, metric="chessboard") > rc
    return (ndimage.distance_transform_cdt(~eroded, metric="chessboard") <= rc) & coarse


def known_box(cells: NDArray[np.uint8]) -> tuple[int, int, int, int]:
    """What ``grid._kernels.known_box`` returns, by numpy."""
    unknown = cells == int(Cell.UNKNOWN)
    rows = np.flatnonzero(~unknown.all(axis=1))
    if rows.size == 0:
        return 0, 0, 0, 0
    cols = np.flatnonzero(~unknown.all(axis=0))
    return int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1


def door_pairs(frontier_labels: NDArray[np.int32], is_door: NDArray[np.bool_], f: int, pad: int, k: int,
               opened: NDArray[np.bool_], comp: NDArray[np.int32]) -> set[tuple[int, int]]:
    """What ``grid._kernels.door_pairs`` returns, as a set: the door labels placed in the frame,
    the largest per block, grown by a (2k+1)-block square cut at the frame's edge (scipy's grey
    dilation with a constant 0 outside), and the (door, component) pairs of the open blocks."""
    bh, bw = opened.shape
    h, w = frontier_labels.shape
    framed = np.zeros((bh * f, bw * f), np.int32)
    framed[pad:pad + h, pad:pad + w] = np.where(is_door[frontier_labels], frontier_labels, 0)
    blocks = framed.reshape(bh, f, bw, f).max(axis=(1, 3))
    grown = ndimage.grey_dilation(blocks, size=(2 * k + 1, 2 * k + 1), mode="constant", cval=0)
    touch = (grown > 0) & opened
    return set(zip(grown[touch].tolist(), comp[touch].tolist()))
