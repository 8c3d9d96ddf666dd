"""Frontier cells (FREE next to UNKNOWN): the incremental mask and its tile / row counts, the
grouping with 8-connectivity, the minimum size and blacklist filter, and the goal cells."""

from __future__ import annotations

import numba
import numpy as np

from mapcomplete.sim.kernels._cache import share_source_stamp
from mapcomplete.sim.kernels.common import FREE, FRONTIER_TILE, UNKNOWN

__all__ = ["frontier_mask", "group_frontiers", "group_frontiers_rows", "select_groups", "group_goals"]


@numba.njit(cache=True, nogil=True, inline="always")
def _is_frontier(cells, r, c):  # pragma: no cover
    rows, cols = cells.shape
    if cells[r, c] != FREE:
        return False
    if r > 0 and cells[r - 1, c] == UNKNOWN:
        return True
    if r + 1 < rows and cells[r + 1, c] == UNKNOWN:
        return True
    if c > 0 and cells[r, c - 1] == UNKNOWN:
        return True
    if c + 1 < cols and cells[r, c + 1] == UNKNOWN:
        return True
    return False


@numba.njit(cache=True, nogil=True, inline="always")
def _set_frontier(cells, frontier, ftile, frow, r, c):  # pragma: no cover
    v = _is_frontier(cells, r, c)
    if v != frontier[r, c]:
        frontier[r, c] = v
        d = 1 if v else -1
        ftile[r // FRONTIER_TILE, c // FRONTIER_TILE] += d
        frow[r, c // FRONTIER_TILE] += d


@numba.njit(cache=True, nogil=True)
def _refresh_frontier(cells, frontier, ftile, frow, r, c):  # pragma: no cover
    """Recompute the frontier flag of (r, c) and its 4-neighbours; ``ftile`` counts the
    frontier cells of every ``FRONTIER_TILE`` square tile, ``frow[r, t]`` those of row ``r``
    within tile column ``t``."""
    rows, cols = cells.shape
    _set_frontier(cells, frontier, ftile, frow, r, c)
    if r > 0:
        _set_frontier(cells, frontier, ftile, frow, r - 1, c)
    if r + 1 < rows:
        _set_frontier(cells, frontier, ftile, frow, r + 1, c)
    if c > 0:
        _set_frontier(cells, frontier, ftile, frow, r, c - 1)
    if c + 1 < cols:
        _set_frontier(cells, frontier, ftile, frow, r, c + 1)


@numba.njit(cache=True, nogil=True)
def frontier_mask(cells):  # pragma: no cover
    """Boolean mask of FREE cells with a 4-neighbour that is UNKNOWN (inside the grid)."""
    rows, cols = cells.shape
    out = np.zeros((rows, cols), np.bool_)
    for r in range(rows):
        for c in range(cols):
            out[r, c] = _is_frontier(cells, r, c)
    return out


@numba.njit(cache=True, nogil=True)
def group_frontiers(mask):  # pragma: no cover
    """Group the True cells of ``mask`` with 8-connectivity.

    Returns ``(rows, cols, starts)``: the cells of group ``g`` are
    ``rows[starts[g]:starts[g+1]]``; groups are numbered in raster order of their first
    cell and each group's cells in breadth-first order from it.
    """
    nr, nc = mask.shape
    n = 0
    for r in range(nr):
        for c in range(nc):
            if mask[r, c]:
                n += 1
    out_r = np.empty(n, np.int64)
    out_c = np.empty(n, np.int64)
    starts = np.empty(n + 1, np.int64)
    seen = np.zeros((nr, nc), np.uint8)
    k = 0
    g = 0
    for r in range(nr):
        for c in range(nc):
            if not mask[r, c] or seen[r, c] == 1:
                continue
            starts[g] = k
            g += 1
            k = _grow_group8(mask, seen, 1, 0, nr, 0, nc, out_r, out_c, k, r, c)
    starts[g] = k
    return out_r, out_c, starts[: g + 1].copy()


@numba.njit(cache=True, nogil=True, inline="always")
def _grow_group8(mask, stamp, epoch, r0, r1, c0, c1, out_r, out_c, k, r, c):  # pragma: no cover
    """Append to ``out_r``/``out_c`` (from index ``k``) the 8-connected group of ``mask`` cells in
    ``[r0:r1, c0:c1]`` that contains the unvisited cell ``(r, c)``, breadth-first, marking each
    with ``stamp = epoch``; returns the new ``k``."""
    stamp[r, c] = epoch
    out_r[k] = r
    out_c[k] = c
    head = k
    k += 1
    while head < k:
        cr = out_r[head]
        cc = out_c[head]
        head += 1
        for dr in range(-1, 2):
            for dc in range(-1, 2):
                rr = cr + dr
                c2 = cc + dc
                if r0 <= rr < r1 and c0 <= c2 < c1 and mask[rr, c2] and stamp[rr, c2] != epoch:
                    stamp[rr, c2] = epoch
                    out_r[k] = rr
                    out_c[k] = c2
                    k += 1
    return k


@numba.njit(cache=True, nogil=True)
def group_frontiers_rows(frontier, ftile, frow, r0, r1, c0, c1):  # pragma: no cover
    """:func:`group_frontiers` of ``frontier[r0:r1, c0:c1]`` (the same groups, in the order
    their first cell is met scanning ``FRONTIER_TILE`` tiles in raster order, as the reference
    ``group_frontiers_tiled`` of ``tests/sim_reference.py`` gives them), fast: it marks the cells it
    has visited by clearing them in ``frontier`` and counting them off ``ftile`` and ``frow``
    (the frontier cells of a tile, of a tile's row), so it skips rows and tiles whose
    frontier cells are all visited, and stops scanning a row or a tile once they are; the
    three arrays are restored before it returns."""
    tile = FRONTIER_TILE
    n = 0
    t0r, t1r = r0 // tile, (r1 - 1) // tile + 1
    t0c, t1c = c0 // tile, (c1 - 1) // tile + 1
    for tr in range(t0r, t1r):
        for tc in range(t0c, t1c):
            n += ftile[tr, tc]
    out_r = np.empty(n, np.int64)
    out_c = np.empty(n, np.int64)
    starts = np.empty(n + 1, np.int64)
    k = 0
    g = 0
    for tr in range(t0r, t1r):
        for tc in range(t0c, t1c):
            if ftile[tr, tc] == 0:
                continue
            ca = max(c0, tc * tile)
            cb = min(c1, (tc + 1) * tile)
            for r in range(max(r0, tr * tile), min(r1, (tr + 1) * tile)):
                if frow[r, tc] == 0:
                    continue
                for c in range(ca, cb):
                    if not frontier[r, c]:
                        continue
                    starts[g] = k
                    g += 1
                    frontier[r, c] = False
                    frow[r, tc] -= 1
                    ftile[tr, tc] -= 1
                    out_r[k] = r
                    out_c[k] = c
                    head = k
                    k += 1
                    while head < k:
                        cr = out_r[head]
                        cc = out_c[head]
                        head += 1
                        for dr in range(-1, 2):
                            rr = cr + dr
                            if rr < r0 or rr >= r1:
                                continue
                            for dc in range(-1, 2):
                                c2 = cc + dc
                                if c0 <= c2 < c1 and frontier[rr, c2]:
                                    frontier[rr, c2] = False
                                    frow[rr, c2 // tile] -= 1
                                    ftile[rr // tile, c2 // tile] -= 1
                                    out_r[k] = rr
                                    out_c[k] = c2
                                    k += 1
                    if frow[r, tc] == 0:
                        break
                if ftile[tr, tc] == 0:
                    break
    for i in range(k):
        r = out_r[i]
        c = out_c[i]
        frontier[r, c] = True
        frow[r, c // tile] += 1
        ftile[r // tile, c // tile] += 1
    starts[g] = k
    return out_r[:k], out_c[:k], starts[: g + 1]


@numba.njit(cache=True, nogil=True)
def select_groups(rows, cols, starts, min_cells, exclude):  # pragma: no cover
    """The groups that :func:`~mapcomplete.sim.frontiers.frontiers_from_groups` keeps (at
    least ``min_cells`` cells, none where ``exclude``), compacted: ``(rows, cols, starts,
    goals)`` with ``goals[i]`` the index (into the new ``rows``) of group i's goal cell
    (:func:`group_goals`)."""
    g = starts.shape[0] - 1
    keep = np.zeros(g, np.bool_)
    nk = 0
    ncell = 0
    for i in range(g):
        a = starts[i]
        b = starts[i + 1]
        if b - a >= min_cells:
            ok = True
            for j in range(a, b):
                if exclude[rows[j], cols[j]]:
                    ok = False
                    break
            if ok:
                keep[i] = True
                nk += 1
                ncell += b - a
    f_rows = np.empty(ncell, np.int64)
    f_cols = np.empty(ncell, np.int64)
    f_starts = np.empty(nk + 1, np.int64)
    goals = np.empty(nk, np.int64)
    m = 0
    q = 0
    for i in range(g):
        if not keep[i]:
            continue
        a = starts[i]
        b = starts[i + 1]
        f_starts[q] = m
        mr = 0.0
        mc = 0.0
        for j in range(a, b):
            f_rows[m + j - a] = rows[j]
            f_cols[m + j - a] = cols[j]
            mr += rows[j]
            mc += cols[j]
        mr /= b - a
        mc /= b - a
        best = np.inf
        bj = a
        for j in range(a, b):
            d = (rows[j] - mr) ** 2 + (cols[j] - mc) ** 2
            if d < best:
                best = d
                bj = j
        goals[q] = m + bj - a
        m += b - a
        q += 1
    f_starts[nk] = m
    return f_rows, f_cols, f_starts, goals


@numba.njit(cache=True, nogil=True)
def group_goals(rows, cols, starts):  # pragma: no cover
    """Per group: index (into ``rows``) of the cell closest to the group's centroid."""
    g = starts.shape[0] - 1
    out = np.empty(g, np.int64)
    for i in range(g):
        a = starts[i]
        b = starts[i + 1]
        mr = 0.0
        mc = 0.0
        for k in range(a, b):
            mr += rows[k]
            mc += cols[k]
        mr /= b - a
        mc /= b - a
        best = np.inf
        bk = a
        for k in range(a, b):
            d = (rows[k] - mr) ** 2 + (cols[k] - mc) ** 2
            if d < best:
                best = d
                bk = k
        out[i] = bk
    return out


share_source_stamp(globals())
