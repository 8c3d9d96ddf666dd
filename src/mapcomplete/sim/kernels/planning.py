"""Planning on the block grid: the wavefront (:func:`plan_field`; :func:`dijkstra` is the plain
one behind :func:`mapcomplete.sim.planning.distance_field`), frontier distances, steepest descent,
line-of-sight shortcuts and waypoints; and the motion model's two queries (leg lengths, the
nearest known obstacle)."""

from __future__ import annotations

import heapq
import math

import numba
import numpy as np

from mapcomplete.sim.kernels._cache import share_source_stamp
from mapcomplete.sim.kernels.common import BF_ESCAPE, BF_TARGET, BF_TRAV, OCCUPIED

__all__ = ["dijkstra", "plan_field", "targets_unreachable", "frontier_distances_boxed", "descend", "shortcut_path_usable",
           "path_waypoints", "leg_lengths", "nearest_occupied_cells"]

_SQRT2 = math.sqrt(2.0)


@numba.njit(cache=True, nogil=True, inline="always")
def _block_shift(k):  # pragma: no cover
    """``s`` when the block side ``k`` is ``2**s`` (then a cell's block is ``index >> s``), else -1."""
    s = 0
    while (1 << s) < k:
        s += 1
    return s if (1 << s) == k else -1


@numba.njit(cache=True, nogil=True, inline="always")
def _to_block(x, k, shift):  # pragma: no cover
    """``x // k`` for a cell index ``x >= 0``; a shift when ``k`` is a power of two (the passes
    over every frontier cell of a goal selection spent much of their time dividing)."""
    return x >> shift if shift >= 0 else x // k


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
def plan_field(bflags, escape_bit, start_r, start_c, resolution_m, escape_m, f_rows, f_cols, k, nearest_only,
               stop_slack_m, dist, touched, state, q_dist, q_idx, settled=None, tcount=None):  # pragma: no cover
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
    distances and the smaller head is the next block. ``q_dist``, ``q_idx`` ``(2, cap)`` (entries
    ``(row << 32) | col``)
    (``cap`` a power of two) hold the queues as rings; returns False, with everything
    reset, when they overflow (the caller grows them and calls again). ``settled`` (int64, at
    least one more than the frontier cells), when given, receives the targets the search
    settled: their number in ``settled[0]``, their flat block indices after it (for
    :func:`frontier_distances_boxed`).

    ``tcount`` (uint16, block grid), when given, replaces the marking: a block is a target when
    it is ``BF_TRAV`` and ``tcount`` > 0 there (the selected frontier cells it holds, kept up to
    date between searches by :func:`~mapcomplete.sim.kernels.frontiers.update_target_counts`),
    and ``f_rows, f_cols`` are not read. Marking them cost a pass over every frontier cell per
    search (tens of thousands in a large building, most of a short search's time). Only with
    ``nearest_only`` (a search to every target needs their number); the settled targets are
    listed in the order they settle, the same set.
    """
    inf = np.inf
    nbr, nbc = dist.shape
    # flat views for the passes over listed blocks, and queue entries (row << 32) | col: no
    # division by the row length per block (it cost a sixth of the search)
    dflat = dist.reshape(-1)
    fflat = bflags.reshape(-1)
    for i in range(state[0]):
        dflat[touched[i]] = inf
    state[0] = 0
    nt = 0
    n_settled = 0
    if tcount is None:
        tlist = np.empty(f_rows.shape[0], np.int64)
        shift = _block_shift(k)
        for j in range(f_rows.shape[0]):
            br = _to_block(f_rows[j], k, shift)
            bc = _to_block(f_cols[j], k, shift)
            fl = bflags[br, bc]
            if (fl & BF_TRAV) and not (fl & BF_TARGET):
                bflags[br, bc] = fl | BF_TARGET
                tlist[nt] = br * nbc + bc
                nt += 1
    else:
        if not nearest_only:
            raise ValueError("plan_field: tcount needs nearest_only")
        tlist = np.empty(0, np.int64)
        tflat = tcount.reshape(-1)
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
    q_idx[0, 0] = (start_r << 32) | start_c
    settled_targets = 0
    stop_dist = inf
    overflow = False
    trav_bit = np.uint8(BF_TRAV)
    esc_bit = np.uint8(escape_bit)
    row = np.int64(1) << 32  # one row down, in a queue entry
    qd0 = q_dist[0]
    qd1 = q_dist[1]
    qi0 = q_idx[0]
    qi1 = q_idx[1]
    while h0 < t0 or h1 < t1:
        if h1 >= t1 or (h0 < t0 and qd0[h0 & mask] <= qd1[h1 & mask]):
            d = qd0[h0 & mask]
            e = qi0[h0 & mask]
            h0 += 1
        else:
            d = qd1[h1 & mask]
            e = qi1[h1 & mask]
            h1 += 1
        r = e >> 32
        c = e & 0xFFFFFFFF
        i = r * nbc + c
        if d != dflat[i]:
            continue  # superseded by a shorter entry, already settled
        if d > stop_dist:
            break
        if tcount is None:
            is_target = (fflat[i] & BF_TARGET) != 0
        else:
            is_target = tflat[i] != 0 and (fflat[i] & trav_bit) != 0
            if is_target and settled is not None:
                n_settled += 1
                settled[n_settled] = i
        if is_target:
            settled_targets += 1
            if stop_after > 0 and settled_targets == stop_after:
                stop_dist = d + stop_slack_m
        # a block pushes at most four entries on each queue: grow them (search again) first
        if t0 - h0 > cap - 4 or t1 - h1 > cap - 4:
            overflow = True
            break
        m = trav_bit | esc_bit if d < escape_m else trav_bit
        # the four side blocks: in the grid and enterable; a diagonal move needs both of its sides
        e_n = r > 0 and (fflat[i - nbc] & m) != 0
        e_s = r < nbr - 1 and (fflat[i + nbc] & m) != 0
        e_w = c > 0 and (fflat[i - 1] & m) != 0
        e_e = c < nbc - 1 and (fflat[i + 1] & m) != 0
        # settled blocks have dist <= d < nd: the test skips them too
        nd = d + step
        for j, ok, entry in ((i - nbc, e_n, e - row), (i + nbc, e_s, e + row), (i - 1, e_w, e - 1),
                             (i + 1, e_e, e + 1)):
            if ok and nd < dflat[j]:
                if dflat[j] == inf:
                    touched[n_touched] = j
                    n_touched += 1
                dflat[j] = nd
                qd0[t0 & mask] = nd
                qi0[t0 & mask] = entry
                t0 += 1
        nd = d + diag
        for j, ok, entry in ((i - nbc - 1, e_n and e_w, e - row - 1), (i - nbc + 1, e_n and e_e, e - row + 1),
                             (i + nbc - 1, e_s and e_w, e + row - 1), (i + nbc + 1, e_s and e_e, e + row + 1)):
            if ok and (fflat[j] & m) != 0 and nd < dflat[j]:
                if dflat[j] == inf:
                    touched[n_touched] = j
                    n_touched += 1
                dflat[j] = nd
                qd1[t1 & mask] = nd
                qi1[t1 & mask] = entry
                t1 += 1
    # only settled blocks (D <= stop_dist) are exact: clear the rest when the search stopped early
    for i in range(n_touched):
        j = touched[i]
        if overflow or (stop_after > 0 and dflat[j] > stop_dist):
            dflat[j] = inf
    if overflow:
        n_settled = 0
    for i in range(nt):
        j = tlist[i]
        fflat[j] &= ~np.uint8(BF_TARGET)
        if settled is not None and dflat[j] < inf:
            n_settled += 1
            settled[n_settled] = j
    if settled is not None:
        settled[0] = n_settled
    state[0] = 0 if overflow else n_touched
    return not overflow


@numba.njit(cache=True, nogil=True)
def targets_unreachable(bflags, f_rows, f_cols, k, start_r, start_c, radius_blocks, max_visits, stamp,
                        queue):  # pragma: no cover
    """True when no target of :func:`plan_field` (the traversable blocks of the frontier cells
    ``f_rows, f_cols``) can be reached from the start block, proven cheaply from the targets' side;
    False when that proof fails (then run :func:`plan_field`, which decides).

    A breadth-first search from every target through ``BF_TRAV`` blocks (diagonal moves with
    both side blocks ``BF_TRAV``, as the wavefront's moves away from the start) visits the blocks
    from which a target can be reached without the escape rule. A path of the wavefront to a
    target leaves the blocks nearer to the start than ``escape_m`` for the last time at a block
    ``u``; two moves later it is on such a block, which is within Chebyshev distance
    ``escape_m / step + 2`` blocks of the start. So when the search exhausts the targets'
    components without coming within ``radius_blocks`` (at least that) of the start, no target is
    reachable, whatever the wavefront's escape rule: the wavefront would flood the robot's whole
    component to find that out, the search only the (usually small) components of the unreachable
    targets. It gives up (False) after ``max_visits`` blocks. ``stamp`` (uint8, block grid) and
    ``queue`` (int64, at least ``max_visits + 8``) are scratch; ``stamp`` is left all zero.
    """
    nbr, nbc = bflags.shape
    trav = np.uint8(BF_TRAV)
    n = 0
    proven = True
    shift = _block_shift(k)
    for j in range(f_rows.shape[0]):
        br = _to_block(f_rows[j], k, shift)
        bc = _to_block(f_cols[j], k, shift)
        if (bflags[br, bc] & trav) and stamp[br, bc] == 0:
            if n >= max_visits or (abs(br - start_r) <= radius_blocks and abs(bc - start_c) <= radius_blocks):
                proven = False
                break
            stamp[br, bc] = 1
            queue[n] = br * nbc + bc
            n += 1
    head = 0
    while proven and head < n:
        idx = queue[head]
        head += 1
        r = idx // nbc
        c = idx - r * nbc
        for dr in range(-1, 2):
            rr = r + dr
            if rr < 0 or rr >= nbr:
                continue
            for dc in range(-1, 2):
                cc = c + dc
                if cc < 0 or cc >= nbc or stamp[rr, cc] != 0 or not (bflags[rr, cc] & trav):
                    continue
                if dr != 0 and dc != 0 and not ((bflags[r + dr, c] & trav) and (bflags[r, c + dc] & trav)):
                    continue
                if n >= max_visits or (abs(rr - start_r) <= radius_blocks and abs(cc - start_c) <= radius_blocks):
                    proven = False
                    break
                stamp[rr, cc] = 1
                queue[n] = rr * nbc + cc
                n += 1
            if not proven:
                break
    for i in range(n):
        idx = queue[i]
        r = idx // nbc
        stamp[r, idx - r * nbc] = 0
    return proven


#: settled targets up to which frontier_distances_boxed checks group boxes against them
_BOX_CHECK_MAX_TARGETS = 64


@numba.njit(cache=True, nogil=True)
def frontier_distances_boxed(dist, bflags, rows, cols, starts, k, boxes, settled):  # pragma: no cover
    """Per frontier group after :func:`plan_field`: the smallest ``dist`` value over its cells'
    traversable (``BF_TRAV``) blocks of ``k x k`` cells (inf if none) and the index (into
    ``rows``) of the cell that has it (the reference ``frontier_distances`` of
    ``tests/sim_reference.py`` over the whole block grid), reading only the groups that can meet
    the field: ``boxes`` [g, 4] bound each group's cells (row0, row1, col0, col1
    half-open) and ``settled`` is ``plan_field``'s list of the targets it settled (count first).
    A group cell's block with a finite distance is a settled target (every traversable block of
    a frontier cell is a target, and only settled blocks keep a finite distance), so a group
    whose box holds no settled target gets inf and its first cell, as the reference gives it,
    without a look at its cells. A nearest-frontier search settles a handful of targets: most
    groups are not read at all (with more than ``_BOX_CHECK_MAX_TARGETS``, e.g. a search to every
    frontier, every group is read)."""
    nbr, nbc = dist.shape
    n_settled = settled[0]
    shift = _block_shift(k)
    g = starts.shape[0] - 1
    out = np.full(g, np.inf)
    arg = np.empty(g, np.int64)
    # with many settled targets (a search to every frontier, as the utility strategy's) checking
    # each box against them costs more than reading the cells
    check_boxes = n_settled <= _BOX_CHECK_MAX_TARGETS
    for i in range(g):
        arg[i] = starts[i]
        if n_settled == 0:
            continue
        if check_boxes:
            b_r0 = _to_block(boxes[i, 0], k, shift)
            b_r1 = _to_block(boxes[i, 1] - 1, k, shift)
            b_c0 = _to_block(boxes[i, 2], k, shift)
            b_c1 = _to_block(boxes[i, 3] - 1, k, shift)
            meets = False
            for t in range(1, n_settled + 1):
                br = settled[t] // nbc
                bc = settled[t] - br * nbc
                if b_r0 <= br <= b_r1 and b_c0 <= bc <= b_c1:
                    meets = True
                    break
            if not meets:
                continue
        for j in range(starts[i], starts[i + 1]):
            br = _to_block(rows[j], k, shift)
            bc = _to_block(cols[j], k, shift)
            if (bflags[br, bc] & BF_TRAV) and dist[br, bc] < out[i]:
                out[i] = dist[br, bc]
                arg[i] = j
    return out, arg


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


@numba.njit(cache=True, nogil=True, inline="always")
def _usable(bflags, field, thr, r, c):  # pragma: no cover
    f = bflags[r, c]
    return (f & BF_TRAV) != 0 or ((f & BF_ESCAPE) != 0 and field[r, c] < thr)


@numba.njit(cache=True, nogil=True)
def _line_clear_usable(bflags, field, thr, r0, c0, r1, c1):  # pragma: no cover
    """True when every block on the supercover line from (r0, c0) to (r1, c1) is usable
    (:func:`_usable`: ``BF_TRAV | (BF_ESCAPE & field < thr)``); a diagonal step needs both
    side blocks usable as well (no corner cutting)."""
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
    """Indices of the path points kept by greedy line-of-sight shortcutting over the blocks
    usable near the start (``BF_TRAV | (BF_ESCAPE & field < thr)``), without building that mask.

    From each kept point, the farthest later point (at most ``max_lookahead`` ahead)
    whose straight line stays usable is kept next; the first and last points are always
    kept: what a global planner plus a smoothing local planner make of a grid path, straight
    runs between corners. The reference ``shortcut_path`` of ``tests/sim_reference.py`` does
    the same over an explicit mask."""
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


share_source_stamp(globals())
