"""numba kernels of the map statistics (:mod:`mapcomplete.grid.stats`).

One raster pass over a map's known box finds the frontier cells, groups them 8-connected and
groups the unknown cells 4-connected, with a union-find over provisional labels in which the
smaller label is always the parent. A component's first cell in row-major order has no
earlier neighbour of its own component, so it makes the component's smallest provisional
label, which is then its root: numbering the roots in increasing order numbers the
components by their first cell in row-major order, as ``scipy.ndimage.label`` does. The
slow reference (``scipy.ndimage.label`` and numpy masks) is ``tests/reference_map_stats.py``;
``tests/test_map_stats_kernel.py`` checks that both give the same labels and values.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

__all__ = ["frozen_c", "sat_sum", "frontier_groups_and_pockets", "open_unknown_blocks", "label4", "door_pairs", "known_box",
           "free_occupied_in_box"]


def frozen_c(a: Any, dtype: Any) -> NDArray[Any]:
    """``a`` as a C-contiguous, read-only array of ``dtype`` (a view when it is one already,
    else a copy). Every array a kernel here is given goes through it, so each kernel has one
    numba type per argument and compiles once: a slice of a grid (non-contiguous), a grid's own
    cells (read-only) and a fresh mask (writable) would each make numba compile another
    version, seconds on a fresh install, at whichever map first brings the new kind."""
    out = np.ascontiguousarray(a, dtype=dtype)
    if out.flags.writeable:
        out = out.view()
        out.setflags(write=False)
    return out


@numba.njit(cache=True, nogil=True, inline="always")
def _root(parent: NDArray[np.int32], x: int) -> int:  # pragma: no cover - numba
    while parent[x] != x:
        parent[x] = parent[parent[x]]  # path halving
        x = parent[x]
    return x


@numba.njit(cache=True, nogil=True, inline="always")
def _union(parent: NDArray[np.int32], a: int, b: int) -> int:  # pragma: no cover - numba
    """Join the sets of ``a`` and ``b``; the smaller root becomes the parent. Returns it."""
    ra = _root(parent, a)
    rb = _root(parent, b)
    if ra < rb:
        parent[rb] = ra
        return ra
    parent[ra] = rb
    return rb


@numba.njit(cache=True, nogil=True)
def _number_roots(parent: NDArray[np.int32], n: int) -> tuple[NDArray[np.int32], int]:  # pragma: no cover
    """``final[label]`` for provisional labels ``1..n``: the roots numbered from 1 in increasing
    order (a root is its component's smallest label, made at its first cell in row-major order),
    every other label its root's number; and the number of components."""
    final = np.zeros(n + 1, np.int32)
    m = 0
    for lab in range(1, n + 1):
        root = _root(parent, lab)
        if root == lab:
            m += 1
            final[lab] = m
        else:
            final[lab] = final[root]
    return final, m


_FREE_BIT = 1  # the cell is FREE
_UNKNOWN_BIT = 2  # the cell is UNKNOWN, or lies beyond an edge the caller says is unknown
_POCKET_BIT = 4  # the cell is an UNKNOWN cell of the box


@numba.njit(cache=True, nogil=True)
def frontier_groups_and_pockets(box: NDArray[np.uint8], free: int, unknown: int, unknown_above: bool,
                                unknown_below: bool, unknown_left: bool, unknown_right: bool
                                ) -> tuple[NDArray[np.int32], NDArray[np.int64], NDArray[np.int64], int, int,
                                           NDArray[np.int64]]:  # pragma: no cover
    """Frontier groups and unknown pockets of a known box ``[rows, cols]`` of cell codes.

    A frontier cell is a ``free`` cell with an ``unknown`` 4-neighbour; beyond the box's top,
    bottom, left and right edges a neighbour counts as unknown when ``unknown_above`` … say so
    (the box is cut from a larger grid whose cells there are unknown). Returns

    * ``labels`` ``int32 [rows, cols]``: the 8-connected frontier groups numbered from 1 by
      their first cell in row-major order (``scipy.ndimage.label`` with a 3 × 3 structure),
      0 elsewhere;
    * ``group_cells`` ``int64 [n + 1]``: cells per group (index 0 unused, 0);
    * ``pockets`` ``int64 [m, 3]``: one row per 4-connected group of unknown cells, in the
      order of their first cells (``scipy.ndimage.label``'s numbering): its cells, 1 if it has
      a cell on the box's border, 1 if one of its cells has a ``free`` 4-neighbour in the box;
    * the numbers of ``free`` and of ``unknown`` cells in the box;
    * ``frontier_cells`` ``int64 [k]``: the frontier cells' flat indices into the box, in
      row-major order (``np.flatnonzero(labels)``), for passes over the frontier alone.
    """
    h, w = box.shape
    # the box's cells as bits, with a frame of one cell: neighbour tests without edge tests
    bits = np.zeros((h + 2, w + 2), np.uint8)
    f8 = np.uint8(free)
    u8 = np.uint8(unknown)
    n_free = 0
    n_unknown = 0
    for r in range(h):
        row = bits[r + 1]
        src = box[r]
        for c in range(w):  # comparisons only, no look-up or branch: the compiler vectorises it
            v = src[c]
            row[c + 1] = np.uint8(v == f8) * np.uint8(_FREE_BIT) | np.uint8(v == u8) * np.uint8(_UNKNOWN_BIT | _POCKET_BIT)
        for c in range(w):
            n_free += row[c + 1] & 1
            n_unknown += row[c + 1] >> 2
    for c in range(w):
        if unknown_above:
            bits[0, c + 1] = _UNKNOWN_BIT
        if unknown_below:
            bits[h + 1, c + 1] = _UNKNOWN_BIT
    for r in range(h):
        if unknown_left:
            bits[r + 1, 0] = _UNKNOWN_BIT
        if unknown_right:
            bits[r + 1, w + 1] = _UNKNOWN_BIT
    labels = np.zeros((h, w), np.int32)
    cap = (h * w) // 2 + 2
    fpar = np.empty(cap, np.int32)
    nf = 0
    n_cells = 0
    cells_at = np.empty(h * w, np.int64)  # the frontier cells, flat, in row-major order
    # unknown groups: labels of the previous and the current row only
    upar = np.empty(cap, np.int32)
    usize = np.empty(cap, np.int64)
    uborder = np.empty(cap, np.bool_)
    ufree = np.empty(cap, np.bool_)
    nu = 0
    prev = np.zeros(w + 1, np.int32)  # index c + 1 for column c; index 0 stays 0
    cur = np.zeros(w + 1, np.int32)
    around = np.empty(w, np.uint8)  # the bits of a cell's four neighbours, or-ed
    work = np.empty(w, np.uint8)
    for r in range(h):
        up = bits[r]
        row = bits[r + 1]
        down = bits[r + 2]
        edge_row = r == 0 or r == h - 1
        # which cells need work (unknown ones, free ones next to unknown): a pass the compiler
        # vectorises, then a loop whose test is mostly the same way (free insides skip)
        for c in range(w):
            v = row[c + 1]
            around[c] = up[c + 1] | down[c + 1] | row[c] | row[c + 2]
            work[c] = (v & _POCKET_BIT) | ((v & _FREE_BIT) & (around[c] >> 1))
        for c in range(w):
            if work[c] == 0:
                cur[c + 1] = 0
                continue
            v = row[c + 1]
            if v & _POCKET_BIT:
                a = cur[c]
                b = prev[c + 1]
                if a == 0 and b == 0:
                    nu += 1
                    lab = nu
                    upar[lab] = lab
                    usize[lab] = 0
                    uborder[lab] = False
                    ufree[lab] = False
                elif a != 0 and b != 0 and a != b:
                    lab = _union(upar, a, b)
                else:
                    lab = a if a != 0 else b
                cur[c + 1] = lab
                usize[lab] += 1
                if edge_row or c == 0 or c == w - 1:
                    uborder[lab] = True
                if around[c] & _FREE_BIT:
                    ufree[lab] = True
                continue
            cur[c + 1] = 0
            # a frontier cell; its earlier 8-neighbours: W, NW, N, NE
            lab = labels[r, c - 1] if c > 0 else 0
            if r > 0:
                for cc in range(max(0, c - 1), min(w, c + 2)):
                    other = labels[r - 1, cc]
                    if other != 0:
                        lab = other if lab == 0 else (_union(fpar, lab, other) if lab != other else lab)
            if lab == 0:
                nf += 1
                lab = nf
                fpar[lab] = lab
            labels[r, c] = lab
            cells_at[n_cells] = r * w + c
            n_cells += 1
        prev, cur = cur, prev
    # frontier groups: number the roots in increasing order, relabel, count
    final, n = _number_roots(fpar, nf)
    group_cells = np.zeros(n + 1, np.int64)
    flat = labels.reshape(-1)
    for i in range(n_cells):
        g = final[flat[cells_at[i]]]
        flat[cells_at[i]] = g
        group_cells[g] += 1
    # unknown groups: fold every provisional label into its root
    m = 0
    for lab in range(1, nu + 1):
        root = _root(upar, lab)
        if root != lab:
            usize[root] += usize[lab]
            uborder[root] = uborder[root] or uborder[lab]
            ufree[root] = ufree[root] or ufree[lab]
        else:
            m += 1
    pockets = np.empty((m, 3), np.int64)
    i = 0
    for lab in range(1, nu + 1):
        if upar[lab] == lab:
            pockets[i, 0] = usize[lab]
            pockets[i, 1] = 1 if uborder[lab] else 0
            pockets[i, 2] = 1 if ufree[lab] else 0
            i += 1
    return labels, group_cells, pockets, n_free, n_unknown, cells_at[:n_cells].copy()


@numba.njit(cache=True, nogil=True, inline="always")
def sat_sum(sat: NDArray[np.int32], r0: int, r1: int, c0: int, c1: int) -> int:  # pragma: no cover
    """The sum of the cells in rows ``[r0, r1)`` and columns ``[c0, c1)``, clipped to the array,
    from its summed-area table ``sat`` ``[rows + 1, cols + 1]`` (``sat[i, j]``: the sum above and
    left of cell ``(i, j)``)."""
    h, w = sat.shape[0] - 1, sat.shape[1] - 1
    r0, r1, c0, c1 = max(r0, 0), min(r1, h), max(c0, 0), min(c1, w)
    if r0 >= r1 or c0 >= c1:
        return 0
    return int(sat[r1, c1] - sat[r0, c1] - sat[r1, c0] + sat[r0, c0])


@numba.njit(cache=True, nogil=True)
def _window_counts(mask: NDArray[np.uint8], rc: int, out: NDArray[np.int32]) -> None:  # pragma: no cover
    """``out[i, j]`` = the cells of ``mask`` (0 / 1) in the square of half-side ``rc`` around
    ``(i, j)``, cut at the array's edge (a summed-area table, then one look-up per cell)."""
    h, w = mask.shape
    sat = np.zeros((h + 1, w + 1), np.int32)
    for i in range(h):
        run = 0
        for j in range(w):
            run += mask[i, j]
            sat[i + 1, j + 1] = sat[i, j + 1] + run
    for i in range(h):
        for j in range(w):
            out[i, j] = sat_sum(sat, i - rc, i + rc + 1, j - rc, j + rc + 1)


@numba.njit(cache=True, nogil=True)
def open_unknown_blocks(cells: NDArray[np.uint8], unknown: int, f: int, pad: int, hh: int, ww: int, rc: int
                        ) -> NDArray[np.bool_]:  # pragma: no cover
    """The open unknown blocks of :class:`mapcomplete.grid.doors.OpenUnknown`, in one kernel.

    ``cells`` ``[rows, cols]`` is the known box (a cell is unknown where it equals ``unknown``:
    a map's cell codes, or a 0 / 1 mask with ``unknown`` = 1), placed at ``(pad, pad)`` in a frame of
    ``hh x ww`` cells (multiples of ``f``) that is unknown everywhere else. A block of ``f x f``
    cells is unknown when all its cells are; the open blocks are the unknown blocks that a
    square of ``2 rc + 1`` unknown blocks covers. Equal to two chessboard distance transforms
    (``scipy.ndimage.distance_transform_cdt``, which ignores what lies beyond the frame): an
    erosion and a dilation by the square, each cut at the frame's edge, with that transform's
    answer for a frame without any eroded block (every unknown block)."""
    h, w = cells.shape
    u8 = np.uint8(unknown)
    bh, bw = hh // f, ww // f
    coarse = np.ones((bh, bw), np.uint8)
    col_block = np.empty(w, np.int64)
    for c in range(w):
        col_block[c] = (c + pad) // f
    for r in range(h):
        row = coarse[(r + pad) // f]
        for c in range(w):
            row[col_block[c]] &= np.uint8(cells[r, c] == u8)  # no branch: map cells come in no order
    counts = np.empty((bh, bw), np.int32)
    known = np.empty((bh, bw), np.uint8)
    for i in range(bh):
        for j in range(bw):
            known[i, j] = 1 - coarse[i, j]
    _window_counts(known, rc, counts)
    eroded = np.empty((bh, bw), np.uint8)
    any_eroded = False
    for i in range(bh):
        for j in range(bw):
            e = counts[i, j] == 0
            eroded[i, j] = e
            any_eroded = any_eroded or e
    opened = np.empty((bh, bw), np.bool_)
    if not any_eroded:
        for i in range(bh):
            for j in range(bw):
                opened[i, j] = coarse[i, j] != 0
        return opened
    _window_counts(eroded, rc, counts)
    for i in range(bh):
        for j in range(bw):
            opened[i, j] = counts[i, j] > 0 and coarse[i, j] != 0
    return opened


@numba.njit(cache=True, nogil=True)
def label4(mask: NDArray[np.bool_]) -> tuple[NDArray[np.int32], int]:  # pragma: no cover
    """4-connected components of ``mask`` numbered from 1 by their first cell in row-major
    order, 0 elsewhere, and their number: ``scipy.ndimage.label(mask)``."""
    h, w = mask.shape
    labels = np.zeros((h, w), np.int32)
    parent = np.empty((h * w) // 2 + 2, np.int32)
    n = 0
    merged = False
    for r in range(h):
        for c in range(w):
            if not mask[r, c]:
                continue
            a = labels[r, c - 1] if c > 0 else 0
            b = labels[r - 1, c] if r > 0 else 0
            if a == 0 and b == 0:
                n += 1
                parent[n] = n
                labels[r, c] = n
            elif a != 0 and b != 0 and a != b:
                labels[r, c] = _union(parent, a, b)
                merged = True
            else:
                labels[r, c] = a if a != 0 else b
    if not merged:
        return labels, n
    final, m = _number_roots(parent, n)
    for r in range(h):
        for c in range(w):
            labels[r, c] = final[labels[r, c]]
    return labels, m


@numba.njit(cache=True, nogil=True)
def door_pairs(frontier_cells: NDArray[np.int64], frontier_labels: NDArray[np.int32], is_door: NDArray[np.bool_],
               f: int, pad: int, k: int, opened: NDArray[np.bool_], comp: NDArray[np.int32]
               ) -> NDArray[np.int64]:  # pragma: no cover
    """``int64 [2, m]``: the (door label, open component) pairs of the doorway statistics.

    ``frontier_labels`` ``[rows, cols]`` of the known box (groups from 1) and ``frontier_cells``
    (its nonzero cells, flat) are placed at ``(pad, pad)`` in the frame of ``opened`` / ``comp``
    (``[bh, bw]`` blocks of ``f x f`` cells; ``comp`` the open blocks' components), which holds no
    label elsewhere; a group is a door where ``is_door[label]``. A block's door is the largest door
    label among its cells, then the largest within the square of half-side ``k`` around it (cut at
    the frame's edge); every open block with a door gives the pair (its door, its component).
    Pairs may repeat. Only the blocks within ``k`` of a door block are visited, so the cost
    follows the frontier, not the map."""
    h, w = frontier_labels.shape
    bh, bw = opened.shape
    flat = frontier_labels.reshape(-1)
    blocks = np.zeros((bh, bw), np.int32)
    listed = np.empty(frontier_cells.shape[0], np.int64)  # the door blocks, each once
    n_listed = 0
    for i in range(frontier_cells.shape[0]):
        idx = frontier_cells[i]
        lab = flat[idx]
        if lab == 0 or not is_door[lab]:
            continue
        r = idx // w
        br = (r + pad) // f
        bc = (idx - r * w + pad) // f
        if blocks[br, bc] == 0:
            listed[n_listed] = br * bw + bc
            n_listed += 1
        if lab > blocks[br, bc]:
            blocks[br, bc] = lab
    grown = np.zeros((bh, bw), np.int32)
    for t in range(n_listed):
        br = listed[t] // bw
        bc = listed[t] - br * bw
        v = blocks[br, bc]
        for ii in range(max(0, br - k), min(bh, br + k + 1)):
            for jj in range(max(0, bc - k), min(bw, bc + k + 1)):
                if v > grown[ii, jj]:
                    grown[ii, jj] = v
    side = 2 * k + 1
    pairs = np.empty((2, max(1, n_listed * side * side)), np.int64)
    m = 0
    for t in range(n_listed):
        br = listed[t] // bw
        bc = listed[t] - br * bw
        for ii in range(max(0, br - k), min(bh, br + k + 1)):
            for jj in range(max(0, bc - k), min(bw, bc + k + 1)):
                if opened[ii, jj]:
                    pairs[0, m] = grown[ii, jj]
                    pairs[1, m] = comp[ii, jj]
                    m += 1
    out: NDArray[np.int64] = pairs[:, :m].copy()
    return out


_CHUNK = 64  # cells read per step when looking for a row's first known cell


@numba.njit(cache=True, nogil=True, inline="always")
def _first_known(row: NDArray[np.uint8], unknown: np.uint8) -> int:  # pragma: no cover
    """The first column of ``row`` that is not ``unknown``, or -1. Whole chunks of cells are
    or-ed without a branch (the compiler vectorises that), so an all-unknown row costs little."""
    w = row.shape[0]
    c = 0
    while c + _CHUNK <= w:
        acc = np.uint8(0)
        for k in range(_CHUNK):
            acc |= row[c + k] ^ unknown
        if acc != 0:
            break
        c += _CHUNK
    for k in range(c, w):
        if row[k] != unknown:
            return k
    return -1


@numba.njit(cache=True, nogil=True, inline="always")
def _last_known(row: NDArray[np.uint8], unknown: np.uint8, stop: int) -> int:  # pragma: no cover
    """The last column of ``row`` after ``stop`` that is not ``unknown``, or ``stop``."""
    c = row.shape[0]
    while c - _CHUNK > stop:
        acc = np.uint8(0)
        for k in range(c - _CHUNK, c):
            acc |= row[k] ^ unknown
        if acc != 0:
            break
        c -= _CHUNK
    for k in range(c - 1, stop, -1):
        if row[k] != unknown:
            return k
    return stop


@numba.njit(cache=True, nogil=True)
def known_box(cells: NDArray[np.uint8], unknown: int) -> tuple[int, int, int, int]:  # pragma: no cover
    """The known box of ``cells`` ``[rows, cols]``: ``r0, r1, c0, c1``, the bounding box of the
    cells that are not ``unknown``, ends exclusive; all 0 when every cell is unknown. A row is
    read from each end up to its first known cell."""
    h, w = cells.shape
    u = np.uint8(unknown)
    r0, r1, c0, c1 = h, 0, w, 0
    for r in range(h):
        row = cells[r]
        first = _first_known(row, u)
        if first < 0:
            continue
        last = _last_known(row, u, first)
        r0 = min(r0, r)
        r1 = r + 1
        c0 = min(c0, first)
        c1 = max(c1, last + 1)
    if r1 == 0:
        return 0, 0, 0, 0
    return r0, r1, c0, c1


@numba.njit(cache=True, nogil=True)
def free_occupied_in_box(cells: NDArray[np.uint8], unknown: int, free: int, occupied: int
                         ) -> tuple[int, int, int, int, int, int]:  # pragma: no cover
    """:func:`known_box` of ``cells`` and the number of ``free`` and ``occupied`` cells, counted
    over the box only (outside it every cell is ``unknown``): ``r0, r1, c0, c1, n_free, n_occ``."""
    r0, r1, c0, c1 = known_box(cells, unknown)
    f8 = np.uint8(free)
    o8 = np.uint8(occupied)
    n_free = 0
    n_occ = 0
    for r in range(r0, r1):
        row = cells[r, c0:c1]
        row_free = 0
        row_occ = 0
        for c in range(row.shape[0]):  # no branch: the compiler vectorises it
            v = row[c]
            row_free += v == f8
            row_occ += v == o8
        n_free += row_free
        n_occ += row_occ
    return r0, r1, c0, c1, n_free, n_occ
