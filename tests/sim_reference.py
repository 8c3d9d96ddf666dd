"""Plain versions of simulator kernels, for tests only.

The explorer runs the faster kernels of :mod:`mapcomplete.sim.kernels`; these are the
straightforward versions they were checked against (whole-grid passes, per-call
allocations), kept here so that tests can keep checking them (``tests/test_sim.py``,
``tests/test_sim_reference.py``):

* :func:`integrate_scan` — the map update of :func:`~mapcomplete.sim.kernels.mapping.scan_update`
  written plainly: all book-keeping at every change, frontier flags recomputed from scratch, no
  saturated-cell skip, no block flags;
* :func:`group_frontiers_tiled` — frontier grouping with a visit stamp array instead of
  :func:`~mapcomplete.sim.kernels.frontiers.group_frontiers_rows`'s in-place marking;
* :func:`block_all` / :func:`block_any` — the planner's block masks computed from scratch
  instead of the incremental block counts;
* :func:`frontier_distances`, :func:`shortcut_path` — over explicit masks of the known box
  instead of the block flags (``frontier_distances_boxed``, ``shortcut_path_usable``).
"""

from __future__ import annotations

import math
from pathlib import Path

import numba
import numpy as np

from mapcomplete.sim.kernels._cache import KERNEL_SOURCES, share_source_stamp
from mapcomplete.sim.kernels.common import FREE, FRONTIER_TILE, OCCUPIED, UNKNOWN
from mapcomplete.sim.kernels.frontiers import _grow_group8
from mapcomplete.sim.kernels.mapping import (
    ST_C0,
    ST_C1,
    ST_CHANGED,
    ST_KNOWN,
    ST_KNOWN_TRUTH_FREE,
    ST_R0,
    ST_R1,
)
from mapcomplete.sim.kernels.raycast import _dda_start


@numba.njit(cache=True, nogil=True)
def _plain_is_frontier(cells, r, c):  # pragma: no cover
    rows, cols = cells.shape
    if cells[r, c] != FREE:
        return False
    for rr, cc in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
        if 0 <= rr < rows and 0 <= cc < cols and cells[rr, cc] == UNKNOWN:
            return True
    return False


@numba.njit(cache=True, nogil=True)
def _plain_stamp(cells, infl, r, c, disc, delta, blocks, layer, k):  # pragma: no cover
    rows, cols = infl.shape
    for i in range(disc.shape[0]):
        rr = r + disc[i, 0]
        cc = c + disc[i, 1]
        if 0 <= rr < rows and 0 <= cc < cols:
            old = infl[rr, cc]
            infl[rr, cc] = old + delta
            if cells[rr, cc] == FREE:
                if old == 0 and delta > 0:
                    blocks[layer, rr // k, cc // k] += 1
                elif old + delta == 0 and delta < 0:
                    blocks[layer, rr // k, cc // k] -= 1


@numba.njit(cache=True, nogil=True)
def _plain_on_change(cells, truth, infl, infl_near, frontier, ftile, frow, disc, disc_near, stats, blocks, k, r, c,
                     new):  # pragma: no cover
    """Every piece of book-keeping of one cell change, at once; the frontier flags of the cell
    and its four neighbours recomputed from scratch."""
    old = cells[r, c]
    br, bc = r // k, c // k
    if old == FREE:
        blocks[2, br, bc] -= 1
        blocks[0, br, bc] += 1 if infl[r, c] == 0 else 0
        blocks[1, br, bc] += 1 if infl_near[r, c] == 0 else 0
    cells[r, c] = new
    if new == FREE:
        blocks[2, br, bc] += 1
        blocks[0, br, bc] -= 1 if infl[r, c] == 0 else 0
        blocks[1, br, bc] -= 1 if infl_near[r, c] == 0 else 0
    stats[ST_CHANGED] += 1
    if old == UNKNOWN:
        stats[ST_KNOWN] += 1
        stats[ST_KNOWN_TRUTH_FREE] += 1 if truth[r, c] == FREE else 0
        stats[ST_R0] = min(stats[ST_R0], r)
        stats[ST_R1] = max(stats[ST_R1], r + 1)
        stats[ST_C0] = min(stats[ST_C0], c)
        stats[ST_C1] = max(stats[ST_C1], c + 1)
    if new == OCCUPIED or old == OCCUPIED:
        d = 1 if new == OCCUPIED else -1
        _plain_stamp(cells, infl, r, c, disc, d, blocks, 0, k)
        _plain_stamp(cells, infl_near, r, c, disc_near, d, blocks, 1, k)
    rows, cols = cells.shape
    for rr, cc in ((r, c), (r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
        if 0 <= rr < rows and 0 <= cc < cols:
            v = _plain_is_frontier(cells, rr, cc)
            if v != frontier[rr, cc]:
                frontier[rr, cc] = v
                d = 1 if v else -1
                ftile[rr // FRONTIER_TILE, cc // FRONTIER_TILE] += d
                frow[rr, cc // FRONTIER_TILE] += d


@numba.njit(cache=True, nogil=True)
def integrate_scan(cells, logodds, truth, infl, infl_near, frontier, ftile, frow, disc, disc_near, stats, blocks, bk,
                   u0, v0, yaw, offsets, ranges,
                   hits, valid, pass_range, max_range_cells, clear_on_no_return, void_stops, lo_free, lo_occ,
                   lo_min, lo_max, occ_thr):  # pragma: no cover
    """The log-odds map update of :func:`~mapcomplete.sim.kernels.mapping.scan_update` after the
    cast, written plainly: every cell's update in beam order, all book-keeping of a change at
    once (counters, known box, inflation, block counts), the frontier flags of the changed cell
    and its four neighbours recomputed from scratch, and every free update made (no skip of
    saturated cells); no block flags, no dirty tiles."""
    rows, cols = cells.shape
    stats[ST_CHANGED] = 0
    for k in range(offsets.shape[0]):
        if not valid[k] or (not hits[k] and not clear_on_no_return):
            continue
        rng = (ranges[k] if hits[k] or void_stops else max_range_cells) + 1e-6
        a = yaw + offsets[k]
        c, r, step_c, step_r, t_c, t_r, t_dc, t_dr = _dda_start(u0, v0, math.cos(a), math.sin(a))
        t = 0.0
        while 0 <= r < rows and 0 <= c < cols:
            end = rng < min(t_c, t_r)
            if end and not hits[k]:
                break
            glass = not end and pass_range[k] >= 0.0 and abs(t - pass_range[k]) <= 1.5
            if not glass:
                if end:
                    lo = min(logodds[r, c] + lo_occ, lo_max)
                else:
                    lo = max(logodds[r, c] + lo_free, lo_min)
                logodds[r, c] = lo
                new = OCCUPIED if lo > occ_thr else FREE
                if new != cells[r, c]:
                    _plain_on_change(cells, truth, infl, infl_near, frontier, ftile, frow, disc, disc_near, stats,
                                     blocks, bk, r, c, new)
            if end:
                break
            if t_c < t_r:
                t = t_c
                t_c += t_dc
                c += step_c
            else:
                t = t_r
                t_r += t_dr
                r += step_r


@numba.njit(cache=True, nogil=True)
def group_frontiers_tiled(frontier, ftile, stamp, epoch, r0, r1, c0, c1):  # pragma: no cover
    """:func:`group_frontiers` of ``frontier[r0:r1, c0:c1]`` visiting only tiles with frontier cells.

    ``stamp`` (int64, grid shape) marks visited cells with ``epoch`` (no clearing between
    calls). Cells come back in grid coordinates; groups in the order their first cell is
    met scanning tiles in raster order.
    """
    rows, cols = frontier.shape
    n = 0
    t0r, t1r = r0 // FRONTIER_TILE, (r1 - 1) // FRONTIER_TILE + 1
    t0c, t1c = c0 // FRONTIER_TILE, (c1 - 1) // FRONTIER_TILE + 1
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
            for r in range(max(r0, tr * FRONTIER_TILE), min(r1, (tr + 1) * FRONTIER_TILE)):
                for c in range(max(c0, tc * FRONTIER_TILE), min(c1, (tc + 1) * FRONTIER_TILE)):
                    if not frontier[r, c] or stamp[r, c] == epoch:
                        continue
                    starts[g] = k
                    g += 1
                    k = _grow_group8(frontier, stamp, epoch, r0, r1, c0, c1, out_r, out_c, k, r, c)
    starts[g] = k
    return out_r[:k].copy(), out_c[:k].copy(), starts[: g + 1].copy()


@numba.njit(cache=True, nogil=True)
def block_all(mask, k):  # pragma: no cover
    """[ceil(rows/k), ceil(cols/k)]: True where every cell of the k x k block is True."""
    nr = (mask.shape[0] + k - 1) // k
    nc = (mask.shape[1] + k - 1) // k
    out = np.ones((nr, nc), np.bool_)
    for r in range(mask.shape[0]):
        for c in range(mask.shape[1]):
            if not mask[r, c]:
                out[r // k, c // k] = False
    # blocks cut by the grid edge are not fully inside: block them
    if mask.shape[0] % k != 0:
        out[nr - 1, :] = False
    if mask.shape[1] % k != 0:
        out[:, nc - 1] = False
    return out


@numba.njit(cache=True, nogil=True)
def block_any(mask, k):  # pragma: no cover
    """[ceil(rows/k), ceil(cols/k)]: True where some cell of the k x k block is True."""
    nr = (mask.shape[0] + k - 1) // k
    nc = (mask.shape[1] + k - 1) // k
    out = np.zeros((nr, nc), np.bool_)
    for r in range(mask.shape[0]):
        for c in range(mask.shape[1]):
            if mask[r, c]:
                out[r // k, c // k] = True
    return out


@numba.njit(cache=True, nogil=True)
def frontier_distances(field, trav, rows, cols, starts, r0, c0, k):  # pragma: no cover
    """Per frontier group: the smallest ``field`` value over its cells' traversable blocks
    (inf if none) and the index (into ``rows``) of the cell that has it."""
    g = starts.shape[0] - 1
    dist = np.full(g, np.inf)
    arg = np.empty(g, np.int64)
    for i in range(g):
        arg[i] = starts[i]
        for j in range(starts[i], starts[i + 1]):
            br = (rows[j] - r0) // k
            bc = (cols[j] - c0) // k
            if trav[br, bc] and field[br, bc] < dist[i]:
                dist[i] = field[br, bc]
                arg[i] = j
    return dist, arg


@numba.njit(cache=True, nogil=True)
def _line_clear(mask, r0, c0, r1, c1):  # pragma: no cover
    """True when every block on the supercover line from (r0, c0) to (r1, c1) is in ``mask``."""
    dr = abs(r1 - r0)
    dc = abs(c1 - c0)
    sr = 1 if r1 > r0 else -1
    sc = 1 if c1 > c0 else -1
    r = r0
    c = c0
    err = dc - dr
    n = dr + dc
    for _ in range(n):
        e2 = 2 * err
        if e2 > -dr and e2 < dc:
            # a diagonal step: both side blocks must be free as well (no corner cutting)
            if not (mask[r, c + sc] and mask[r + sr, c]):
                return False
            err += dc - dr
            r += sr
            c += sc
            n -= 1
        elif e2 > -dr:
            err -= dr
            c += sc
        else:
            err += dc
            r += sr
        if not mask[r, c]:
            return False
    return True


@numba.njit(cache=True, nogil=True)
def shortcut_path(path, mask, max_lookahead):  # pragma: no cover
    """Indices of the path points kept by greedy line-of-sight shortcutting over ``mask``.

    From each kept point, the farthest later point (at most ``max_lookahead`` ahead)
    whose straight line stays inside ``mask`` is kept next; the first and last points
    are always kept. The result is what a global planner plus a smoothing local planner
    make of a grid path: straight runs between corners.
    """
    n = path.shape[0]
    keep = [0]
    i = 0
    while i < n - 1:
        best = i + 1
        hi = min(n - 1, i + max_lookahead)
        for j in range(i + 2, hi + 1):
            if _line_clear(mask, path[i, 0], path[i, 1], path[j, 0], path[j, 1]):
                best = j
        keep.append(best)
        i = best
    out = np.empty(len(keep), np.int64)
    for k in range(len(keep)):
        out[k] = keep[k]
    return out


share_source_stamp(globals(), (*KERNEL_SOURCES, Path(__file__).resolve()))
