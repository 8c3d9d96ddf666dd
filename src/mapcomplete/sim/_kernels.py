"""Compiled inner loops of the simulator (numba, ``cache=True``).

Conventions: positions are in *cell units* of the grid frame (``u = x_local /
resolution`` along columns, ``v = y_local / resolution`` along rows), so cell
``(row, col)`` covers ``[col, col+1) x [row, row+1)``. Cell state values are the
:class:`~mapcomplete.grid.Cell` integers, passed in as the module constants below.
"""

from __future__ import annotations

import heapq
import math

import numba
import numpy as np

from mapcomplete.grid import Cell

UNKNOWN = int(Cell.UNKNOWN)
FREE = int(Cell.FREE)
OCCUPIED = int(Cell.OCCUPIED)

# indices into the ``stats`` int64 array kept by the mapper
ST_KNOWN_TRUTH_FREE = 0  # known cells that are free in the ground truth
ST_KNOWN = 1  # known cells
ST_R0 = 2  # bounding box of known cells, half-open
ST_R1 = 3
ST_C0 = 4
ST_C1 = 5
ST_CHANGED = 6  # cells whose state changed during the last scan
N_STATS = 7

#: side of the tiles in which frontier cells are counted (grouping visits only tiles with some)
FRONTIER_TILE = 32

_SQRT2 = math.sqrt(2.0)


@numba.njit(cache=True, nogil=True, inline="always")
def _dda_start(u0, v0, dx, dy):  # pragma: no cover
    """Start of a grid walk (Amanatides-Woo) from (u0, v0) cells along (dx, dy):
    the start cell, the steps, the ray parameters of the first column/row faces and their spacing."""
    c = int(math.floor(u0))
    r = int(math.floor(v0))
    step_c = 1 if dx > 0 else -1
    step_r = 1 if dy > 0 else -1
    if dx != 0.0:
        t_dc = abs(1.0 / dx)
        nb = (c + 1 - u0) if dx > 0 else (u0 - c)
        t_c = nb * t_dc
    else:
        t_dc = math.inf
        t_c = math.inf
    if dy != 0.0:
        t_dr = abs(1.0 / dy)
        nb = (r + 1 - v0) if dy > 0 else (v0 - r)
        t_r = nb * t_dr
    else:
        t_dr = math.inf
        t_r = math.inf
    return c, r, step_c, step_r, t_c, t_r, t_dc, t_dr


@numba.njit(cache=True, nogil=True)
def cast_beams(truth, u0, v0, yaw, offsets, max_range_cells, pass_through, ranges, hits):  # pragma: no cover
    """Ray-cast every beam in the full map (OCCUPIED stops a beam).

    Writes the true range (cell units) into ``ranges`` and whether an obstacle was hit
    within range into ``hits``. A beam flagged in ``pass_through`` goes through the
    first obstacle it meets; its range is then that of the next obstacle.
    """
    rows, cols = truth.shape
    for k in range(offsets.shape[0]):
        a = yaw + offsets[k]
        dx = math.cos(a)
        dy = math.sin(a)
        c, r, step_c, step_r, t_c, t_r, t_dc, t_dr = _dda_start(u0, v0, dx, dy)
        passes = 1 if pass_through[k] else 0
        hit = False
        t = 0.0
        while True:
            if t_c < t_r:
                t = t_c
                t_c += t_dc
                c += step_c
            else:
                t = t_r
                t_r += t_dr
                r += step_r
            if t > max_range_cells:
                break
            if r < 0 or r >= rows or c < 0 or c >= cols:
                break
            if truth[r, c] == OCCUPIED:
                if passes > 0:
                    passes -= 1
                    continue
                hit = True
                break
        if hit:
            ranges[k] = t
            hits[k] = True
        else:
            ranges[k] = max_range_cells
            hits[k] = False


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


#: bits of the per-block flags kept next to the planner's block counts
BF_TRAV = 1  # blocks[0] == 0: traversable
BF_ESCAPE = 2  # blocks[1] == 0: usable near the start
BF_FREE = 4  # blocks[2] > 0: some FREE cell (recovery)
BF_TARGET = 8  # set only while a search runs: a frontier's traversable block


@numba.njit(cache=True, nogil=True, inline="always")
def _refresh_block(blocks, bflags, br, bc):  # pragma: no cover
    f = 0
    if blocks[0, br, bc] == 0:
        f |= BF_TRAV
    if blocks[1, br, bc] == 0:
        f |= BF_ESCAPE
    if blocks[2, br, bc] > 0:
        f |= BF_FREE
    bflags[br, bc] = f


@numba.njit(cache=True, nogil=True)
def _stamp(cells, infl, r, c, disc, delta, blocks, layer, bflags, k):  # pragma: no cover
    """Add ``delta`` (+-1) to ``infl`` over the disc around (r, c); keep the per-block count
    ``blocks[layer]`` of FREE cells with ``infl > 0`` (and ``bflags``) in step."""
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
                    _refresh_block(blocks, bflags, rr // k, cc // k)
                elif old + delta == 0 and delta < 0:
                    blocks[layer, rr // k, cc // k] -= 1
                    _refresh_block(blocks, bflags, rr // k, cc // k)


@numba.njit(cache=True, nogil=True)
def _on_change(cells, truth, infl, infl_near, frontier, ftile, frow, disc, disc_near, stats, blocks, bflags, k, r,
               c, new):  # pragma: no cover
    """Book-keeping when cell (r, c) changes state: counters, known box, inflation, planner
    blocks, frontiers.

    ``blocks[0]`` counts, per ``k x k`` block, the cells that are not FREE or lie within the
    robot radius of an obstacle (a block is traversable at 0); ``blocks[1]`` the same with
    the near disc (escape); ``blocks[2]`` counts FREE cells. ``bflags`` holds the
    ``BF_*`` bits of every block.
    """
    old = cells[r, c]
    br = r // k
    bc = c // k
    if old == FREE:
        blocks[2, br, bc] -= 1
        if infl[r, c] == 0:
            blocks[0, br, bc] += 1
        if infl_near[r, c] == 0:
            blocks[1, br, bc] += 1
    cells[r, c] = new
    if new == FREE:
        blocks[2, br, bc] += 1
        if infl[r, c] == 0:
            blocks[0, br, bc] -= 1
        if infl_near[r, c] == 0:
            blocks[1, br, bc] -= 1
    _refresh_block(blocks, bflags, br, bc)
    stats[ST_CHANGED] += 1
    if old == UNKNOWN:
        stats[ST_KNOWN] += 1
        if truth[r, c] == FREE:
            stats[ST_KNOWN_TRUTH_FREE] += 1
        if r < stats[ST_R0]:
            stats[ST_R0] = r
        if r + 1 > stats[ST_R1]:
            stats[ST_R1] = r + 1
        if c < stats[ST_C0]:
            stats[ST_C0] = c
        if c + 1 > stats[ST_C1]:
            stats[ST_C1] = c + 1
    if new == OCCUPIED:
        _stamp(cells, infl, r, c, disc, 1, blocks, 0, bflags, k)
        _stamp(cells, infl_near, r, c, disc_near, 1, blocks, 1, bflags, k)
    elif old == OCCUPIED:
        _stamp(cells, infl, r, c, disc, -1, blocks, 0, bflags, k)
        _stamp(cells, infl_near, r, c, disc_near, -1, blocks, 1, bflags, k)
    _refresh_frontier(cells, frontier, ftile, frow, r, c)


@numba.njit(cache=True, nogil=True)
def integrate_scan(cells, logodds, truth, infl, infl_near, frontier, ftile, disc, disc_near, stats, blocks, bk,
                   u0, v0, yaw, offsets, ranges,
                   hits, valid, pass_range, max_range_cells, clear_on_no_return, lo_free, lo_occ,
                   lo_min, lo_max, occ_thr):  # pragma: no cover
    """Log-odds update of every valid beam, measured from the (estimated) pose ``u0, v0, yaw``.

    Cells crossed before the end point get ``lo_free``; the end cell of a beam that hit
    an obstacle gets ``lo_occ``; a beam with no return clears up to max range when
    ``clear_on_no_return``. Cells within one cell of ``pass_range[k]`` (>= 0 for beams
    that went through glass) are left alone. Keeps ``cells``, the inflation counts
    ``infl`` / ``infl_near`` (OCCUPIED cells within the ``disc`` / ``disc_near``
    offsets), the planner ``blocks`` counts of ``bk x bk`` blocks (see ``_on_change``), the
    ``frontier`` mask and
    ``stats`` in step with the log-odds.
    """
    rows, cols = cells.shape
    # per-row tile counts are not kept by this (reference) entry point
    frow = np.zeros((rows, (cols + FRONTIER_TILE - 1) // FRONTIER_TILE), np.int32)
    bflags = np.zeros((blocks.shape[1], blocks.shape[2]), np.uint8)
    sat = np.zeros((rows, cols), np.bool_)
    _integrate(cells, logodds, sat, False, truth, infl, infl_near, frontier, ftile, frow, disc, disc_near, stats,
               blocks, bflags, bk, u0, v0, yaw, offsets, ranges, hits, valid, pass_range, max_range_cells,
               clear_on_no_return, lo_free, lo_occ, lo_min, lo_max, occ_thr)


@numba.njit(cache=True, nogil=True)
def _integrate(cells, logodds, sat, skip_saturated, truth, infl, infl_near, frontier, ftile, frow, disc, disc_near,
               stats, blocks, bflags, bk, u0, v0, yaw, offsets, ranges, hits, valid, pass_range, max_range_cells, clear_on_no_return, lo_free,
               lo_occ, lo_min, lo_max, occ_thr):  # pragma: no cover
    """:func:`integrate_scan` that also keeps the per-row frontier counts ``frow``, the block
    flags ``bflags`` and ``sat``: True where the last update left the log-odds exactly at
    ``lo_min``. With ``skip_saturated`` (the caller checks ``lo_free <= 0`` and that
    ``lo_min`` is a float32), a free update of such a cell is skipped: it would store
    ``max(lo_min + lo_free, lo_min) = lo_min`` again and leave the state as it is, so the
    result is the same without touching the log-odds (most updates of a scan are these)."""
    rows, cols = cells.shape
    stats[ST_CHANGED] = 0
    for k in range(offsets.shape[0]):
        if not valid[k]:
            continue
        hit = hits[k]
        if not hit and not clear_on_no_return:
            continue
        # the end point lies in the cell with entry <= rng < exit; the tiny bias puts an end
        # point exactly on a cell face (a noise-free hit) into the obstacle cell behind it
        rng = (ranges[k] if hit else max_range_cells) + 1e-6
        a = yaw + offsets[k]
        dx = math.cos(a)
        dy = math.sin(a)
        pr = pass_range[k]
        c, r, step_c, step_r, t_c, t_r, t_dc, t_dr = _dda_start(u0, v0, dx, dy)
        t = 0.0
        while True:
            if r < 0 or r >= rows or c < 0 or c >= cols:
                break
            t_exit = t_c if t_c < t_r else t_r
            if rng < t_exit:
                if hit:
                    lo = min(logodds[r, c] + lo_occ, lo_max)
                    logodds[r, c] = lo
                    sat[r, c] = lo == lo_min
                    new = OCCUPIED if lo > occ_thr else FREE
                    if new != cells[r, c]:
                        _on_change(cells, truth, infl, infl_near, frontier, ftile, frow, disc, disc_near, stats, blocks,
                                   bflags, bk, r, c, new)
                break
            if not (pr >= 0.0 and abs(t - pr) <= 1.5) and not (skip_saturated and sat[r, c]):
                lo = max(logodds[r, c] + lo_free, lo_min)
                logodds[r, c] = lo
                sat[r, c] = lo == lo_min
                new = OCCUPIED if lo > occ_thr else FREE
                if new != cells[r, c]:
                    _on_change(cells, truth, infl, infl_near, frontier, ftile, frow, disc, disc_near, stats, blocks,
                               bflags, bk, r, c, new)
            if t_c < t_r:
                t = t_c
                t_c += t_dc
                c += step_c
            else:
                t = t_r
                t_r += t_dr
                r += step_r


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
def dijkstra(trav, escape, start_r, start_c, resolution_m, escape_m, targets, stop_after,
             stop_slack_m):  # pragma: no cover
    """Shortest 8-connected path lengths (metres) from ``(start_r, start_c)``.

    A cell may be entered when ``trav`` is True, or when ``escape`` is True and the
    current cell is closer than ``escape_m`` to the start (so a robot that finds
    itself too close to a wall can still leave). Diagonal moves need both orthogonal
    neighbours enterable (no corner cutting). Once ``stop_after`` cells with ``targets``
    True are settled (``stop_after <= 0``: never), the search goes on only to distances
    up to ``stop_slack_m`` beyond the last of them, then stops; cells not settled by
    then are ``inf`` like unreachable ones.
    """
    nr, nc = trav.shape
    dist = np.full((nr, nc), np.inf)
    done = np.zeros((nr, nc), np.bool_)
    dist[start_r, start_c] = 0.0
    heap = [(0.0, start_r * nc + start_c)]
    settled_targets = 0
    stop_dist = np.inf
    step = resolution_m
    diag = resolution_m * _SQRT2
    while len(heap) > 0:
        d, idx = heapq.heappop(heap)
        r = idx // nc
        c = idx - r * nc
        if done[r, c]:
            continue
        if d > stop_dist:
            break
        done[r, c] = True
        if targets[r, c]:
            settled_targets += 1
            if stop_after > 0 and settled_targets == stop_after:
                stop_dist = d + stop_slack_m
        can_escape = d < escape_m
        for dr in range(-1, 2):
            for dc in range(-1, 2):
                if dr == 0 and dc == 0:
                    continue
                rr = r + dr
                cc = c + dc
                if rr < 0 or rr >= nr or cc < 0 or cc >= nc or done[rr, cc]:
                    continue
                if not (trav[rr, cc] or (can_escape and escape[rr, cc])):
                    continue
                if dr != 0 and dc != 0:
                    ok1 = trav[r + dr, c] or (can_escape and escape[r + dr, c])
                    ok2 = trav[r, c + dc] or (can_escape and escape[r, c + dc])
                    if not (ok1 and ok2):
                        continue
                    nd = d + diag
                else:
                    nd = d + step
                if nd < dist[rr, cc]:
                    dist[rr, cc] = nd
                    heapq.heappush(heap, (nd, rr * nc + cc))
    # cells pushed but not settled hold tentative (upper-bound) values; only settled
    # cells are exact, so clear the rest when the search stopped early
    if stop_after > 0:
        for r in range(nr):
            for c in range(nc):
                if not done[r, c]:
                    dist[r, c] = np.inf
    return dist


@numba.njit(cache=True, nogil=True)
def descend(field, goal_r, goal_c):  # pragma: no cover
    """Steepest descent on ``field`` from the goal to the cell where it is 0.

    Returns the cells from the start to the goal, or an empty array when the
    descent gets stuck (the caller turns that into an error).
    """
    nr, nc = field.shape
    path_r = [goal_r]
    path_c = [goal_c]
    r = goal_r
    c = goal_c
    limit = nr * nc
    while field[r, c] > 0.0:
        best = field[r, c]
        br = -1
        bc = -1
        for dr in range(-1, 2):
            for dc in range(-1, 2):
                if dr == 0 and dc == 0:
                    continue
                rr = r + dr
                cc = c + dc
                if 0 <= rr < nr and 0 <= cc < nc and field[rr, cc] < best:
                    best = field[rr, cc]
                    br = rr
                    bc = cc
        if br < 0 or len(path_r) > limit:
            return np.empty((0, 2), np.int64)
        r = br
        c = bc
        path_r.append(r)
        path_c.append(c)
    n = len(path_r)
    out = np.empty((n, 2), np.int64)
    for i in range(n):
        out[i, 0] = path_r[n - 1 - i]
        out[i, 1] = path_c[n - 1 - i]
    return out


@numba.njit(cache=True, nogil=True)
def nearest_occupied_cells(cells, r, c, radius_cells):  # pragma: no cover
    """Distance (cells) from ``(r, c)`` to the nearest OCCUPIED cell within the window, else inf."""
    nr, nc = cells.shape
    best = np.inf
    for dr in range(-radius_cells, radius_cells + 1):
        rr = r + dr
        if rr < 0 or rr >= nr:
            continue
        for dc in range(-radius_cells, radius_cells + 1):
            cc = c + dc
            if cc < 0 or cc >= nc:
                continue
            if cells[rr, cc] == OCCUPIED:
                d = math.sqrt(dr * dr + dc * dc)
                if d < best:
                    best = d
    return best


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


@numba.njit(cache=True, nogil=True)
def image_difference_counts(a, b):  # pragma: no cover
    """``(n_half, n_full)``: cells whose model-image values differ by 0.5 and by 1 (FREE vs OCCUPIED)."""
    n_half = 0
    n_full = 0
    for r in range(a.shape[0]):
        for c in range(a.shape[1]):
            x = a[r, c]
            y = b[r, c]
            if x != y:
                if x != UNKNOWN and y != UNKNOWN:
                    n_full += 1
                else:
                    n_half += 1
    return n_half, n_full


@numba.njit(cache=True, nogil=True)
def boxed_difference_counts(a, a_r0, a_c0, b, b_r0, b_c0):  # pragma: no cover
    """:func:`image_difference_counts` of two maps given as boxes (``a`` is the part of one map
    from row ``a_r0``, column ``a_c0``; every cell outside a box is UNKNOWN)."""
    r0 = min(a_r0, b_r0)
    c0 = min(a_c0, b_c0)
    r1 = max(a_r0 + a.shape[0], b_r0 + b.shape[0])
    c1 = max(a_c0 + a.shape[1], b_c0 + b.shape[1])
    n_half = 0
    n_full = 0
    for r in range(r0, r1):
        ia = r - a_r0
        ib = r - b_r0
        for c in range(c0, c1):
            ja = c - a_c0
            jb = c - b_c0
            x = a[ia, ja] if 0 <= ia < a.shape[0] and 0 <= ja < a.shape[1] else UNKNOWN
            y = b[ib, jb] if 0 <= ib < b.shape[0] and 0 <= jb < b.shape[1] else UNKNOWN
            if x != y:
                if x != UNKNOWN and y != UNKNOWN:
                    n_full += 1
                else:
                    n_half += 1
    return n_half, n_full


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


# ----------------------------------------------------------------------------------------
# Kernels of the explorer's hot path. Each reproduces, bit for bit, what the reference
# kernels above compute (the regression fixture tests/data/sim_regression.json checks
# whole runs), with less work: no full-map passes, no per-call full-size allocations.


@numba.njit(cache=True, nogil=True)
def scan_update(truth, cells, logodds, sat, skip_saturated, infl, infl_near, frontier, ftile, frow, disc, disc_near,
                stats, blocks, bflags, bk,
                u_true, v_true, yaw_true, u_est, v_est, yaw_est, offsets, max_range_cells, passes, noise, valid,
                clear_on_no_return, lo_free, lo_occ, lo_min, lo_max, occ_thr):  # pragma: no cover
    """One whole scan: :func:`cast_beams` from the true pose (``passes`` flags glass beams),
    Gaussian range ``noise`` (cell units; empty for none) clipped at 0, then the log-odds
    update of :func:`integrate_scan` from the estimated pose, keeping ``frow`` as well."""
    n = offsets.shape[0]
    ranges = np.empty(n)
    hits = np.empty(n, np.bool_)
    cast_beams(truth, u_true, v_true, yaw_true, offsets, max_range_cells, passes, ranges, hits)
    pass_range = np.full(n, -1.0)
    any_pass = False
    for i in range(n):
        if passes[i]:
            any_pass = True
            break
    if any_pass:
        no_pass = np.zeros(n, np.bool_)
        first = np.empty(n)
        first_hit = np.empty(n, np.bool_)
        cast_beams(truth, u_true, v_true, yaw_true, offsets, max_range_cells, no_pass, first, first_hit)
        for i in range(n):
            if passes[i] and first_hit[i]:
                pass_range[i] = first[i]
    if noise.shape[0] > 0:
        for i in range(n):
            x = ranges[i] + noise[i]
            ranges[i] = x if x >= 0.0 else 0.0  # np.maximum(x, 0.0)
    _integrate(cells, logodds, sat, skip_saturated, truth, infl, infl_near, frontier, ftile, frow, disc, disc_near,
               stats, blocks, bflags, bk, u_est, v_est, yaw_est, offsets, ranges, hits, valid, pass_range, max_range_cells, clear_on_no_return,
               lo_free, lo_occ, lo_min, lo_max, occ_thr)


@numba.njit(cache=True, nogil=True)
def group_frontiers_rows(frontier, ftile, frow, r0, r1, c0, c1):  # pragma: no cover
    """:func:`group_frontiers_tiled` (same groups, same order), faster: it marks the cells it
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
def plan_field(bflags, escape_bit, start_r, start_c, resolution_m, escape_m, f_rows, f_cols, k, nearest_only,
               stop_slack_m, dist, touched, state, q_dist, q_idx):  # pragma: no cover
    """:func:`dijkstra` over the whole block grid, in place, touching only what it reaches.

    A block may be entered when it has ``BF_TRAV`` in ``bflags``, or ``escape_bit`` from a
    block closer than ``escape_m`` to the start (diagonal moves need both side blocks
    enterable). Targets are the traversable blocks of the frontier cells ``f_rows, f_cols``
    (``k`` cells per block side, marked ``BF_TARGET`` during the search); the search stops
    as :func:`dijkstra` does with ``stop_after`` = 1 (``nearest_only``) or the number of
    targets. ``dist`` (block grid) holds the field on return until the next call, which
    first resets the blocks listed in ``touched[:state[0]]``. Blocks outside the known box
    are never enterable, so the field equals the reference's over the box.

    The field is the reference's bit for bit: a Dijkstra field is the unique fixed point
    ``D(v) = min_u fl(D(u) + w(u, v))`` whatever order blocks of equal distance are settled
    in, and the early stop keeps exactly the blocks with ``D <= stop_dist``. With only two
    step lengths, two FIFO queues replace the heap (Dijkstra with one queue per edge
    weight): blocks settle in nondecreasing distance, so each queue receives nondecreasing
    distances and the smaller head is the next block. ``q_dist``, ``q_idx`` ``(2, cap)``
    (``cap`` a power of two) hold the queues as rings; returns False, with everything
    reset, when they overflow (the caller grows them and calls again).
    """
    inf = np.inf
    nbr, nbc = dist.shape
    for i in range(state[0]):
        j = touched[i]
        r = j // nbc
        dist[r, j - r * nbc] = inf
    state[0] = 0
    nt = 0
    tlist = np.empty(f_rows.shape[0], np.int64)
    for j in range(f_rows.shape[0]):
        br = f_rows[j] // k
        bc = f_cols[j] // k
        fl = bflags[br, bc]
        if (fl & BF_TRAV) and not (fl & BF_TARGET):
            bflags[br, bc] = fl | BF_TARGET
            tlist[nt] = br * nbc + bc
            nt += 1
    stop_after = 1 if nearest_only else nt
    step = resolution_m
    diag = resolution_m * _SQRT2
    cap = q_dist.shape[1]
    mask = cap - 1
    s = start_r * nbc + start_c
    dist[start_r, start_c] = 0.0
    touched[0] = s
    n_touched = 1
    # queue 0: straight moves, queue 1: diagonal moves; head / tail counters (ring indices & mask)
    h0 = 0
    t0 = 1
    h1 = 0
    t1 = 0
    q_dist[0, 0] = 0.0
    q_idx[0, 0] = s
    settled_targets = 0
    stop_dist = inf
    overflow = False
    trav_bit = np.uint8(BF_TRAV)
    esc_bit = np.uint8(escape_bit)
    while h0 < t0 or h1 < t1:
        if h1 >= t1 or (h0 < t0 and q_dist[0, h0 & mask] <= q_dist[1, h1 & mask]):
            d = q_dist[0, h0 & mask]
            idx = q_idx[0, h0 & mask]
            h0 += 1
        else:
            d = q_dist[1, h1 & mask]
            idx = q_idx[1, h1 & mask]
            h1 += 1
        r = idx // nbc
        c = idx - r * nbc
        if d != dist[r, c]:
            continue  # superseded by a shorter entry, already settled
        if d > stop_dist:
            break
        if bflags[r, c] & BF_TARGET:
            settled_targets += 1
            if stop_after > 0 and settled_targets == stop_after:
                stop_dist = d + stop_slack_m
        m = trav_bit | esc_bit if d < escape_m else trav_bit
        for dr in range(-1, 2):
            for dc in range(-1, 2):
                if dr == 0 and dc == 0:
                    continue
                rr = r + dr
                cc = c + dc
                if rr < 0 or rr >= nbr or cc < 0 or cc >= nbc:
                    continue
                if not (bflags[rr, cc] & m):
                    continue
                if dr != 0 and dc != 0:
                    if not ((bflags[r + dr, c] & m) and (bflags[r, c + dc] & m)):
                        continue
                    nd = d + diag
                else:
                    nd = d + step
                # settled blocks have dist <= d < nd: this skips them too
                if nd < dist[rr, cc]:
                    if dist[rr, cc] == inf:
                        touched[n_touched] = rr * nbc + cc
                        n_touched += 1
                    dist[rr, cc] = nd
                    if dr != 0 and dc != 0:
                        if t1 - h1 == cap:
                            overflow = True
                            break
                        q_dist[1, t1 & mask] = nd
                        q_idx[1, t1 & mask] = rr * nbc + cc
                        t1 += 1
                    else:
                        if t0 - h0 == cap:
                            overflow = True
                            break
                        q_dist[0, t0 & mask] = nd
                        q_idx[0, t0 & mask] = rr * nbc + cc
                        t0 += 1
            if overflow:
                break
        if overflow:
            break
    # only settled blocks (D <= stop_dist) are exact: clear the rest when the search stopped early
    for i in range(n_touched):
        j = touched[i]
        r = j // nbc
        c = j - r * nbc
        if overflow or (stop_after > 0 and dist[r, c] > stop_dist):
            dist[r, c] = inf
    for i in range(nt):
        j = tlist[i]
        r = j // nbc
        c = j - r * nbc
        bflags[r, c] &= ~np.uint8(BF_TARGET)
    state[0] = 0 if overflow else n_touched
    return not overflow


@numba.njit(cache=True, nogil=True)
def frontier_distances_blocks(dist, bflags, rows, cols, starts, k):  # pragma: no cover
    """:func:`frontier_distances` over the whole block grid (traversable: ``BF_TRAV``)."""
    g = starts.shape[0] - 1
    out = np.full(g, np.inf)
    arg = np.empty(g, np.int64)
    for i in range(g):
        arg[i] = starts[i]
        for j in range(starts[i], starts[i + 1]):
            br = rows[j] // k
            bc = cols[j] // k
            if (bflags[br, bc] & BF_TRAV) and dist[br, bc] < out[i]:
                out[i] = dist[br, bc]
                arg[i] = j
    return out, arg


@numba.njit(cache=True, nogil=True, inline="always")
def _usable(bflags, field, thr, r, c):  # pragma: no cover
    f = bflags[r, c]
    return (f & BF_TRAV) != 0 or ((f & BF_ESCAPE) != 0 and field[r, c] < thr)


@numba.njit(cache=True, nogil=True)
def _line_clear_usable(bflags, field, thr, r0, c0, r1, c1):  # pragma: no cover
    """:func:`_line_clear` over the mask ``BF_TRAV | (BF_ESCAPE & field < thr)``."""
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
            if not (_usable(bflags, field, thr, r, c + sc) and _usable(bflags, field, thr, r + sr, c)):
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
        if not _usable(bflags, field, thr, r, c):
            return False
    return True


@numba.njit(cache=True, nogil=True)
def shortcut_path_usable(path, bflags, field, thr, max_lookahead):  # pragma: no cover
    """:func:`shortcut_path` over the mask ``BF_TRAV | (BF_ESCAPE & field < thr)`` (the
    reference's ``trav | (escape & (field < thr))``), without building it."""
    n = path.shape[0]
    keep = [0]
    i = 0
    while i < n - 1:
        best = i + 1
        hi = min(n - 1, i + max_lookahead)
        for j in range(i + 2, hi + 1):
            if _line_clear_usable(bflags, field, thr, path[i, 0], path[i, 1], path[j, 0], path[j, 1]):
                best = j
        keep.append(best)
        i = best
    out = np.empty(len(keep), np.int64)
    for q in range(len(keep)):
        out[q] = keep[q]
    return out


@numba.njit(cache=True, nogil=True)
def path_waypoints(path_b, k, resolution_m, spacing_m):  # pragma: no cover
    """Waypoints (local metres, ``(N, 2)`` x, y) at the centres of the blocks of ``path_b``,
    legs split into pieces of at most ``spacing_m``; the first point is left out.

    Same arithmetic, in the same order, as the reference's numpy loop (``a + (b - a) *
    (j / n)`` from the previous point, ``hypot`` from the C library as ``np.hypot``)."""
    n = path_b.shape[0]
    xs = np.empty(n)
    ys = np.empty(n)
    for i in range(n):
        ys[i] = (path_b[i, 0] * k + 0.5 * k) * resolution_m
        xs[i] = (path_b[i, 1] * k + 0.5 * k) * resolution_m
    ax = xs[0] if n > 0 else 0.0
    ay = ys[0] if n > 0 else 0.0
    out_x = [0.0]
    out_y = [0.0]
    for i in range(1, n):
        bx = xs[i]
        by = ys[i]
        m = max(1, int(math.ceil(math.hypot(bx - ax, by - ay) / spacing_m)))
        ex = ax
        ey = ay
        for j in range(1, m + 1):
            f = j / m
            ex = ax + (bx - ax) * f
            ey = ay + (by - ay) * f
            out_x.append(ex)
            out_y.append(ey)
        ax = ex
        ay = ey
    total = len(out_x) - 1
    out = np.empty((total, 2))
    for i in range(total):
        out[i, 0] = out_x[i + 1]
        out[i, 1] = out_y[i + 1]
    return out


@numba.njit(cache=True, nogil=True)
def leg_lengths(points):  # pragma: no cover
    """``np.sqrt((d * d).sum(axis=1))`` with ``d = np.diff(points, axis=0)`` for ``(N, 2)``
    points: the same operations, element by element."""
    n = max(points.shape[0] - 1, 0)
    out = np.empty(n)
    for i in range(n):
        dx = points[i + 1, 0] - points[i, 0]
        dy = points[i + 1, 1] - points[i, 1]
        out[i] = math.sqrt(dx * dx + dy * dy)
    return out
