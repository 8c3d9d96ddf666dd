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
def _set_frontier(cells, frontier, ftile, r, c):  # pragma: no cover
    v = _is_frontier(cells, r, c)
    if v != frontier[r, c]:
        frontier[r, c] = v
        ftile[r // FRONTIER_TILE, c // FRONTIER_TILE] += 1 if v else -1


@numba.njit(cache=True, nogil=True)
def _refresh_frontier(cells, frontier, ftile, r, c):  # pragma: no cover
    """Recompute the frontier flag of (r, c) and its 4-neighbours; ``ftile`` counts the
    frontier cells of every ``FRONTIER_TILE`` square tile."""
    rows, cols = cells.shape
    _set_frontier(cells, frontier, ftile, r, c)
    if r > 0:
        _set_frontier(cells, frontier, ftile, r - 1, c)
    if r + 1 < rows:
        _set_frontier(cells, frontier, ftile, r + 1, c)
    if c > 0:
        _set_frontier(cells, frontier, ftile, r, c - 1)
    if c + 1 < cols:
        _set_frontier(cells, frontier, ftile, r, c + 1)


@numba.njit(cache=True, nogil=True)
def _stamp(cells, infl, r, c, disc, delta, bad, k):  # pragma: no cover
    """Add ``delta`` (+-1) to ``infl`` over the disc around (r, c); keep the per-block count
    ``bad`` of FREE cells with ``infl > 0`` in step."""
    rows, cols = infl.shape
    for i in range(disc.shape[0]):
        rr = r + disc[i, 0]
        cc = c + disc[i, 1]
        if 0 <= rr < rows and 0 <= cc < cols:
            old = infl[rr, cc]
            infl[rr, cc] = old + delta
            if cells[rr, cc] == FREE:
                if old == 0 and delta > 0:
                    bad[rr // k, cc // k] += 1
                elif old + delta == 0 and delta < 0:
                    bad[rr // k, cc // k] -= 1


@numba.njit(cache=True, nogil=True)
def _on_change(cells, truth, infl, infl_near, frontier, ftile, disc, disc_near, stats, blocks, k, r, c,
               new):  # pragma: no cover
    """Book-keeping when cell (r, c) changes state: counters, known box, inflation, planner
    blocks, frontiers.

    ``blocks[0]`` counts, per ``k x k`` block, the cells that are not FREE or lie within the
    robot radius of an obstacle (a block is traversable at 0); ``blocks[1]`` the same with
    the near disc (escape); ``blocks[2]`` counts FREE cells.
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
        _stamp(cells, infl, r, c, disc, 1, blocks[0], k)
        _stamp(cells, infl_near, r, c, disc_near, 1, blocks[1], k)
    elif old == OCCUPIED:
        _stamp(cells, infl, r, c, disc, -1, blocks[0], k)
        _stamp(cells, infl_near, r, c, disc_near, -1, blocks[1], k)
    _refresh_frontier(cells, frontier, ftile, r, c)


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
        c = int(math.floor(u0))
        r = int(math.floor(v0))
        pr = pass_range[k]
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
        t = 0.0
        while True:
            if r < 0 or r >= rows or c < 0 or c >= cols:
                break
            t_exit = t_c if t_c < t_r else t_r
            if rng < t_exit:
                if hit:
                    lo = min(logodds[r, c] + lo_occ, lo_max)
                    logodds[r, c] = lo
                    new = OCCUPIED if lo > occ_thr else FREE
                    if new != cells[r, c]:
                        _on_change(cells, truth, infl, infl_near, frontier, ftile, disc, disc_near, stats, blocks, bk, r, c,
                                   new)
                break
            if not (pr >= 0.0 and abs(t - pr) <= 1.5):
                lo = max(logodds[r, c] + lo_free, lo_min)
                logodds[r, c] = lo
                new = OCCUPIED if lo > occ_thr else FREE
                if new != cells[r, c]:
                    _on_change(cells, truth, infl, infl_near, frontier, ftile, disc, disc_near, stats, blocks, bk, r, c,
                                   new)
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
    seen = np.zeros((nr, nc), np.bool_)
    k = 0
    g = 0
    for r in range(nr):
        for c in range(nc):
            if not mask[r, c] or seen[r, c]:
                continue
            starts[g] = k
            g += 1
            seen[r, c] = True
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
                        cc2 = cc + dc
                        if 0 <= rr < nr and 0 <= cc2 < nc and mask[rr, cc2] and not seen[rr, cc2]:
                            seen[rr, cc2] = True
                            out_r[k] = rr
                            out_c[k] = cc2
                            k += 1
    starts[g] = k
    return out_r, out_c, starts[: g + 1].copy()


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
                                if (r0 <= rr < r1 and c0 <= c2 < c1 and frontier[rr, c2]
                                        and stamp[rr, c2] != epoch):
                                    stamp[rr, c2] = epoch
                                    out_r[k] = rr
                                    out_c[k] = c2
                                    k += 1
    starts[g] = k
    return out_r[:k].copy(), out_c[:k].copy(), starts[: g + 1].copy()
