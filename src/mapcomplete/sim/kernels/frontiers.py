"""Frontier cells (FREE next to UNKNOWN): the incremental mask and its tile / row counts, the
grouping with 8-connectivity, the minimum size and blacklist filter, and the goal cells."""

from __future__ import annotations

import numba
import numpy as np

from mapcomplete.sim.kernels._cache import share_source_stamp
from mapcomplete.sim.kernels.common import FREE, FRONTIER_TILE, UNKNOWN

__all__ = ["frontier_mask", "group_frontiers", "group_frontiers_rows", "regroup_frontiers", "select_groups", "update_frontiers",
           "group_goals", "update_target_counts"]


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


@numba.njit(cache=True, nogil=True)
def update_frontiers(cells, frontier, ftile, frow, fdirty, chg, n):  # pragma: no cover
    """Bring the frontier mask up to date with the cell changes ``chg[:n]`` (row, col, old
    state, ...; ``cells`` holds the states after them). ``ftile`` counts the frontier cells of
    every ``FRONTIER_TILE`` square tile, ``frow[r, t]`` those of row ``r`` within tile column
    ``t``; ``fdirty`` (per tile) is set where a flag changed (for :func:`regroup_frontiers`,
    which clears it).

    A flag (FREE with an UNKNOWN 4-neighbour) depends on the cell and its 4-neighbours only.
    Every changed cell's flag is recomputed. A cell that did not change can only lose its flag,
    when a neighbour stopped being UNKNOWN (cells never turn UNKNOWN): so only the flagged
    neighbours of those changes are rechecked. That gives the mask of the final states (as
    recomputing all five cells at every change would) at a fraction of the reads. The code is
    written out: numba counts references to the arrays passed to a helper, even an inlined
    one, and at one call per change that cost more than the work."""
    rows, cols = cells.shape
    tile = FRONTIER_TILE
    for j in range(n):
        r = chg[j, 0]
        c = chg[j, 1]
        from_unknown = chg[j, 2] == UNKNOWN
        for q in range(5):
            rr = r
            cc = c
            if q > 0:
                if not from_unknown:
                    break
                if q == 1:
                    rr = r - 1
                elif q == 2:
                    rr = r + 1
                elif q == 3:
                    cc = c - 1
                else:
                    cc = c + 1
                if rr < 0 or rr >= rows or cc < 0 or cc >= cols or not frontier[rr, cc]:
                    continue
            v = cells[rr, cc] == FREE and (
                (rr > 0 and cells[rr - 1, cc] == UNKNOWN) or (rr + 1 < rows and cells[rr + 1, cc] == UNKNOWN)
                or (cc > 0 and cells[rr, cc - 1] == UNKNOWN) or (cc + 1 < cols and cells[rr, cc + 1] == UNKNOWN))
            if v != frontier[rr, cc]:
                frontier[rr, cc] = v
                d = 1 if v else -1
                ftile[rr // tile, cc // tile] += d
                frow[rr, cc // tile] += d
                fdirty[rr // tile, cc // tile] = 1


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
                    k = _take_group(frontier, ftile, frow, r0, r1, c0, c1, out_r, out_c, k, r, c)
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


@numba.njit(cache=True, nogil=True, inline="always")
def _scan_key(r, c, ntc):  # pragma: no cover
    """Position of cell (r, c) in the order :func:`group_frontiers_rows` scans cells: tiles in
    raster order, then rows and columns within a tile."""
    t = FRONTIER_TILE
    return ((r // t) * ntc + c // t) * (t * t) + (r % t) * t + (c % t)


@numba.njit(cache=True, nogil=True)
def _take_group(frontier, ftile, frow, r0, r1, c0, c1, out_r, out_c, k, r, c):  # pragma: no cover
    """The breadth-first growth of :func:`group_frontiers_rows` from the frontier cell (r, c):
    appends the group to ``out_r``/``out_c`` from index ``k``, clearing its cells in ``frontier``
    and counting them off ``ftile``/``frow``; returns the new ``k``."""
    tile = FRONTIER_TILE
    frontier[r, c] = False
    frow[r, c // tile] -= 1
    ftile[r // tile, c // tile] -= 1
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
    return k


@numba.njit(cache=True, nogil=True)
def _put_back(frontier, ftile, frow, rows, cols, a, b):  # pragma: no cover
    tile = FRONTIER_TILE
    for i in range(a, b):
        r = rows[i]
        c = cols[i]
        frontier[r, c] = True
        frow[r, c // tile] += 1
        ftile[r // tile, c // tile] += 1


@numba.njit(cache=True, nogil=True)
def _regroup_from(frontier, ftile, frow, r0, r1, c0, c1, r, c, tmp_r, tmp_c, new_r, new_c, k, ntc):  # pragma: no cover
    """The group of (r, c), as :func:`group_frontiers_rows` would list it (grown from its first
    cell in scan order), appended to ``new_r``/``new_c`` from ``k`` and left cleared; returns
    ``(new k, key of its first cell)``."""
    m = _take_group(frontier, ftile, frow, r0, r1, c0, c1, tmp_r, tmp_c, 0, r, c)
    best = _scan_key(tmp_r[0], tmp_c[0], ntc)
    bi = 0
    for i in range(1, m):
        key = _scan_key(tmp_r[i], tmp_c[i], ntc)
        if key < best:
            best = key
            bi = i
    _put_back(frontier, ftile, frow, tmp_r, tmp_c, 0, m)
    k2 = _take_group(frontier, ftile, frow, r0, r1, c0, c1, new_r, new_c, k, tmp_r[bi], tmp_c[bi])
    return k2, best


@numba.njit(cache=True, nogil=True)
def regroup_frontiers(frontier, ftile, frow, fdirty, r0, r1, c0, c1, p_rows, p_cols, p_starts,
                      p_box):  # pragma: no cover
    """:func:`group_frontiers_rows`, incrementally: the same groups in the same order, from the
    previous call's groups (``p_rows, p_cols, p_starts`` and their bounding boxes ``p_box`` [g, 4]
    row0, row1, col0, col1 half-open) and ``fdirty``, the tiles where a frontier flag changed
    since then (set by the map update; cleared here). Returns ``(rows, cols, starts, boxes)``.

    A previous group none of whose cells or 8-neighbours changed is still a whole group (it can
    only change by losing a cell or by a new frontier cell next to it), with the same first
    cell in scan order and the same breadth-first order from it: it is kept as it is when no
    tile its bounding box reaches (one cell around) is dirty. Every other group of the mask
    has a cell in a dirty tile or in a previous group that was not kept; those cells seed the
    regrouping: each group found is grown once to find its first cell in scan order, then again
    from there as :func:`group_frontiers_rows` grows it. Kept and new groups are merged by the
    scan position of their first cells, the order of :func:`group_frontiers_rows`. Touches the
    changed groups only, besides copying the kept ones into the result. The fifth result, ``src``
    [g], is the index of the previous group a group was kept from, -1 for a regrouped one."""
    tile = FRONTIER_TILE
    rows, cols = frontier.shape
    ntc = ftile.shape[1]
    n_prev = p_starts.shape[0] - 1
    keep = np.zeros(n_prev, np.bool_)
    n_kept_cells = 0
    n_kept = 0
    for g in range(n_prev):
        a0 = max(p_box[g, 0] - 1, 0) // tile
        a1 = min(p_box[g, 1], rows - 1) // tile
        b0 = max(p_box[g, 2] - 1, 0) // tile
        b1 = min(p_box[g, 3], cols - 1) // tile
        ok = True
        for tr in range(a0, a1 + 1):
            for tc in range(b0, b1 + 1):
                if fdirty[tr, tc]:
                    ok = False
                    break
            if not ok:
                break
        keep[g] = ok
        if ok:
            n_kept += 1
            n_kept_cells += p_starts[g + 1] - p_starts[g]
    t0r, t1r = r0 // tile, (r1 - 1) // tile + 1
    t0c, t1c = c0 // tile, (c1 - 1) // tile + 1
    n = 0
    for tr in range(t0r, t1r):
        for tc in range(t0c, t1c):
            n += ftile[tr, tc]
    n_new_max = max(n - n_kept_cells, 0)
    new_r = np.empty(n_new_max, np.int64)
    new_c = np.empty(n_new_max, np.int64)
    tmp_r = np.empty(n_new_max, np.int64)
    tmp_c = np.empty(n_new_max, np.int64)
    new_starts = np.empty(n_new_max + 1, np.int64)
    new_key = np.empty(n_new_max, np.int64)
    k = 0
    g = 0
    # seeds in the dirty tiles (kept groups have no cell there)
    for tr in range(t0r, t1r):
        for tc in range(t0c, t1c):
            if fdirty[tr, tc] == 0 or ftile[tr, tc] == 0:
                continue
            for r in range(max(r0, tr * tile), min(r1, (tr + 1) * tile)):
                if frow[r, tc] == 0:
                    continue
                for c in range(max(c0, tc * tile), min(c1, (tc + 1) * tile)):
                    if frontier[r, c]:
                        new_starts[g] = k
                        k, new_key[g] = _regroup_from(frontier, ftile, frow, r0, r1, c0, c1, r, c, tmp_r, tmp_c,
                                                      new_r, new_c, k, ntc)
                        g += 1
                        if frow[r, tc] == 0:
                            break
                if ftile[tr, tc] == 0:
                    break
    # seeds in the previous groups not kept
    for gp in range(n_prev):
        if keep[gp]:
            continue
        for j in range(p_starts[gp], p_starts[gp + 1]):
            r = p_rows[j]
            c = p_cols[j]
            if r0 <= r < r1 and c0 <= c < c1 and frontier[r, c]:
                new_starts[g] = k
                k, new_key[g] = _regroup_from(frontier, ftile, frow, r0, r1, c0, c1, r, c, tmp_r, tmp_c,
                                              new_r, new_c, k, ntc)
                g += 1
    new_starts[g] = k
    _put_back(frontier, ftile, frow, new_r, new_c, 0, k)
    fdirty[:, :] = 0
    # merge kept (in their order) and new groups (sorted) by the scan position of their first cell
    order = np.argsort(new_key[:g])
    n_out = n_kept + g
    total = n_kept_cells + k
    out_r = np.empty(total, np.int64)
    out_c = np.empty(total, np.int64)
    out_starts = np.empty(n_out + 1, np.int64)
    out_box = np.empty((n_out, 4), np.int64)
    out_src = np.empty(n_out, np.int64)
    m = 0
    q = 0
    gp = 0
    i = 0
    while q < n_out:
        while gp < n_prev and not keep[gp]:
            gp += 1
        take_prev = False
        if gp < n_prev:
            if i >= g:
                take_prev = True
            else:
                a = p_starts[gp]
                take_prev = _scan_key(p_rows[a], p_cols[a], ntc) < new_key[order[i]]
        out_starts[q] = m
        if take_prev:
            a = p_starts[gp]
            b = p_starts[gp + 1]
            for j in range(a, b):
                out_r[m] = p_rows[j]
                out_c[m] = p_cols[j]
                m += 1
            for t in range(4):
                out_box[q, t] = p_box[gp, t]
            out_src[q] = gp
            gp += 1
        else:
            gi = order[i]
            a = new_starts[gi]
            b = new_starts[gi + 1]
            br0 = rows
            br1 = 0
            bc0 = cols
            bc1 = 0
            for j in range(a, b):
                rr = new_r[j]
                cc = new_c[j]
                out_r[m] = rr
                out_c[m] = cc
                m += 1
                br0 = min(br0, rr)
                br1 = max(br1, rr + 1)
                bc0 = min(bc0, cc)
                bc1 = max(bc1, cc + 1)
            out_box[q, 0] = br0
            out_box[q, 1] = br1
            out_box[q, 2] = bc0
            out_box[q, 3] = bc1
            out_src[q] = -1
            i += 1
        q += 1
    out_starts[n_out] = m
    return out_r, out_c, out_starts, out_box, out_src


@numba.njit(cache=True, nogil=True)
def select_groups(rows, cols, starts, min_cells, exclude, src, p_goal, reuse):  # pragma: no cover
    """The groups that :func:`~mapcomplete.sim.frontiers.frontiers_from_groups` keeps (at
    least ``min_cells`` cells, none where ``exclude``), compacted: ``(rows, cols, starts,
    goals, picked, goal_in_group)`` with ``goals[i]`` the index (into the new ``rows``) of
    selected group i's goal cell (:func:`group_goals`), ``picked[i]`` its index among the input
    groups, and ``goal_in_group`` [input groups] the offset of each input group's goal cell
    within it, -1 for a group not selected.

    With ``reuse``, a group kept unchanged from the previous grouping (``src[i] >= 0``, see
    :func:`regroup_frontiers`) takes its verdict and goal from the previous call's
    ``goal_in_group`` (``p_goal[src[i]]``) instead of reading its cells again: the same cells in
    the same order give the same goal, and the same verdict while ``exclude`` is unchanged
    (pass ``reuse`` False after it changed)."""
    g = starts.shape[0] - 1
    goal_in = np.empty(g, np.int64)
    nk = 0
    ncell = 0
    for i in range(g):
        a = starts[i]
        b = starts[i + 1]
        if reuse and src[i] >= 0:
            goal_in[i] = p_goal[src[i]]
        elif b - a < min_cells:
            goal_in[i] = -1
        else:
            ok = True
            for j in range(a, b):
                if exclude[rows[j], cols[j]]:
                    ok = False
                    break
            if ok:
                bj = _goal_index(rows, cols, a, b)
                goal_in[i] = bj - a
            else:
                goal_in[i] = -1
        if goal_in[i] >= 0:
            nk += 1
            ncell += b - a
    f_rows = np.empty(ncell, np.int64)
    f_cols = np.empty(ncell, np.int64)
    f_starts = np.empty(nk + 1, np.int64)
    goals = np.empty(nk, np.int64)
    picked = np.empty(nk, np.int64)
    m = 0
    q = 0
    for i in range(g):
        if goal_in[i] < 0:
            continue
        a = starts[i]
        b = starts[i + 1]
        f_starts[q] = m
        f_rows[m:m + b - a] = rows[a:b]
        f_cols[m:m + b - a] = cols[a:b]
        goals[q] = m + goal_in[i]
        picked[q] = i
        m += b - a
        q += 1
    f_starts[nk] = m
    return f_rows, f_cols, f_starts, goals, picked, goal_in


@numba.njit(cache=True, nogil=True, inline="always")
def _goal_index(rows, cols, a, b):  # pragma: no cover
    """Index in ``a:b`` of the first cell closest to the cells' centroid (the frontier's goal)."""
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
    return bk


@numba.njit(cache=True, nogil=True)
def group_goals(rows, cols, starts):  # pragma: no cover
    """Per group: index (into ``rows``) of the cell closest to the group's centroid."""
    g = starts.shape[0] - 1
    out = np.empty(g, np.int64)
    for i in range(g):
        out[i] = _goal_index(rows, cols, starts[i], starts[i + 1])
    return out


@numba.njit(cache=True, nogil=True)
def update_target_counts(tcount, k, p_rows, p_cols, p_starts, p_goal, rows, cols, starts, goal_in, src):  # pragma: no cover
    """Keep ``tcount`` (block grid of ``k x k`` cells) equal to the number of cells of the
    selected groups in each block, from one grouping to the next: the previous groups
    ``p_rows, p_cols, p_starts`` with their selection ``p_goal`` (:func:`select_groups`'
    ``goal_in_group``: -1 for a group not selected), the new ones ``rows, cols, starts`` with
    ``goal_in`` and ``src`` (:func:`regroup_frontiers`: the previous group a new one was kept
    from unchanged, -1 for a regrouped one). Touches only the cells of groups that appeared,
    went or changed their selection; a group kept and selected both times costs nothing."""
    n_prev = p_starts.shape[0] - 1
    g = starts.shape[0] - 1
    kept = np.zeros(n_prev, np.bool_)
    for i in range(g):
        s = src[i]
        was = False
        if s >= 0:
            kept[s] = True
            was = p_goal[s] >= 0
        now = goal_in[i] >= 0
        if now != was:
            delta = 1 if now else -1
            for j in range(starts[i], starts[i + 1]):
                tcount[rows[j] // k, cols[j] // k] += delta
    for gp in range(n_prev):
        if not kept[gp] and p_goal[gp] >= 0:
            for j in range(p_starts[gp], p_starts[gp + 1]):
                tcount[p_rows[j] // k, p_cols[j] // k] -= 1


share_source_stamp(globals())
