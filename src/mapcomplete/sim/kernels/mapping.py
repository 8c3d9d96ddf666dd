"""The log-odds map update of one scan and the book-keeping it keeps in step: cell states, the
known box and counters (``stats``), the inflation counts, the planner's block counts and flags,
and the frontier mask (:mod:`~mapcomplete.sim.kernels.frontiers`)."""

from __future__ import annotations

import math

import numba
import numpy as np

from mapcomplete.sim.kernels._cache import share_source_stamp
from mapcomplete.sim.kernels.common import BF_ESCAPE, BF_FREE, BF_TRAV, FREE, OCCUPIED, UNKNOWN
from mapcomplete.sim.kernels.frontiers import update_frontiers
from mapcomplete.sim.kernels.raycast import _dda_start, cast_beams

__all__ = ["ST_KNOWN_TRUTH_FREE", "ST_KNOWN", "ST_R0", "ST_R1", "ST_C0", "ST_C1", "ST_CHANGED", "ST_LOGGED",
           "N_STATS", "scan_update"]

# indices into the ``stats`` int64 array kept by the mapper
ST_KNOWN_TRUTH_FREE = 0  # known cells that are free in the ground truth
ST_KNOWN = 1  # known cells
ST_R0 = 2  # bounding box of known cells, half-open
ST_R1 = 3
ST_C0 = 4
ST_C1 = 5
ST_CHANGED = 6  # cells whose state changed during the last scan
ST_LOGGED = 7  # entries written to the change log (when one is passed) since the caller last reset it
N_STATS = 8


#: rows of the buffer of cell changes that a scan fills before their book-keeping runs
_CHANGE_BUFFER = 2048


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
def _apply_changes(cells, truth, infl, infl_near, disc, disc_near, stats, blocks, bflags, k, chg, n, log):  # pragma: no cover
    """Book-keeping of the cell changes ``chg[:n]`` (row, col, old state, new state, in the order
    they happened; ``cells`` already holds the new states): counters, known box, inflation,
    planner blocks; and, when ``log`` is not None, the change log (:func:`scan_update`).

    The changes are undone and made again one by one, so that every step sees the map as it
    was at that change (the inflation stamps test the cells' states). ``blocks[0]`` counts, per
    ``k x k`` block, the cells that are not FREE or lie within the robot radius of an obstacle
    (a block is traversable at 0); ``blocks[1]`` the same with the near disc (escape);
    ``blocks[2]`` counts FREE cells. ``bflags`` holds the ``BF_*`` bits of every block.

    Written out without helpers that take arrays (but for the rare inflation stamps): numba
    counts references to the arrays passed to a helper, even an inlined one, and that cost more
    than the book-keeping itself."""
    if log is not None:
        pos = stats[ST_LOGGED]
        if pos + n > log.shape[0]:
            raise ValueError("scan_update: the change log is full (internal error: _integrate checks its room first)")
        ncol = cells.shape[1]
        for j in range(n):
            log[pos + j] = ((chg[j, 0] * ncol + chg[j, 1]) << 2) | chg[j, 2]
        stats[ST_LOGGED] = pos + n
    for j in range(n - 1, -1, -1):
        cells[chg[j, 0], chg[j, 1]] = chg[j, 2]
    for j in range(n):
        r = chg[j, 0]
        c = chg[j, 1]
        old = chg[j, 2]
        new = chg[j, 3]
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
        f = 0
        if blocks[0, br, bc] == 0:
            f |= BF_TRAV
        if blocks[1, br, bc] == 0:
            f |= BF_ESCAPE
        if blocks[2, br, bc] > 0:
            f |= BF_FREE
        bflags[br, bc] = f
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
    stats[ST_CHANGED] += n


@numba.njit(cache=True, nogil=True)
def _integrate(cells, logodds, sat, skip_saturated, truth, infl, infl_near, frontier, ftile, frow, fdirty, disc, disc_near,
               stats, blocks, bflags, bk, u0, v0, yaw, offsets, ranges, hits, valid, pass_range, max_range_cells, clear_on_no_return,
               void_stops, lo_free, lo_occ, lo_min, lo_max, occ_thr, chg, log=None):  # pragma: no cover
    """Log-odds update of every valid beam, measured from the (estimated) pose ``u0, v0, yaw``.

    Cells crossed before the end point get ``lo_free``; the end cell of a beam that hit
    an obstacle gets ``lo_occ``; a beam with no return clears up to max range when
    ``clear_on_no_return`` (with ``void_stops``, up to its ``ranges`` entry instead: where
    :func:`cast_beams` let it end, at the void or at max range). Cells within one cell of ``pass_range[k]`` (>= 0 for beams
    that went through glass) are left alone. Keeps ``cells``, the inflation counts
    ``infl`` / ``infl_near`` (OCCUPIED cells within the ``disc`` / ``disc_near``
    offsets), the planner ``blocks`` counts of ``bk x bk`` blocks and their flags ``bflags``
    (see :func:`_apply_changes`), the ``frontier`` mask with its tile and per-row counts ``ftile`` /
    ``frow``, ``stats`` and ``sat`` (True where the last update left the log-odds exactly at
    ``lo_min``) in step with the log-odds. With ``skip_saturated`` (the caller checks ``lo_free <= 0`` and that
    ``lo_min`` is a float32), a free update of such a cell is skipped: it would store
    ``max(lo_min + lo_free, lo_min) = lo_min`` again and leave the state as it is, so the
    result is the same without touching the log-odds (most updates of a scan are these).

    The walks record the cells that change state in ``chg`` ([cap, 4] int64 scratch, any
    ``cap >= 1``); the book-keeping runs on them when it is full and at the end. It reads
    nothing the walks write but the cell states, which it replays in order, so the result is
    that of doing it at every change."""
    rows, cols = cells.shape
    if log is not None:
        # room for the log: a beam changes at most the cells it crosses, fewer than 2 x its
        # range + 4 and than rows + cols + 2; when short, nothing is done (the caller grows it)
        need = 0
        for k in range(offsets.shape[0]):
            if valid[k] and (hits[k] or clear_on_no_return):
                reach = (ranges[k] if hits[k] or void_stops else max_range_cells) + 1e-6
                need += min(rows + cols + 2, 2 * int(math.ceil(reach)) + 4)
        if stats[ST_LOGGED] + need > log.shape[0]:
            return False
    stats[ST_CHANGED] = 0
    cap = chg.shape[0]
    n = 0
    for k in range(offsets.shape[0]):
        if not valid[k]:
            continue
        hit = hits[k]
        if not hit and not clear_on_no_return:
            continue
        # the end point lies in the cell with entry <= rng < exit; the tiny bias puts an end
        # point exactly on a cell face (a noise-free hit) into the obstacle cell behind it
        rng = (ranges[k] if hit or void_stops else max_range_cells) + 1e-6
        a = yaw + offsets[k]
        dx = math.cos(a)
        dy = math.sin(a)
        pr = pass_range[k]
        c, r, step_c, step_r, t_c, t_r, t_dc, t_dr = _dda_start(u0, v0, dx, dy)
        t = 0.0
        while True:
            if r < 0 or r >= rows or c < 0 or c >= cols:
                break
            if n == cap:
                _apply_changes(cells, truth, infl, infl_near, disc, disc_near, stats, blocks, bflags, bk, chg, n, log)
                update_frontiers(cells, frontier, ftile, frow, fdirty, chg, n)
                n = 0
            t_exit = t_c if t_c < t_r else t_r
            end = rng < t_exit
            if end and not hit:
                break
            if end or not ((pr >= 0.0 and abs(t - pr) <= 1.5) or (skip_saturated and sat[r, c])):
                if end:
                    lo = min(logodds[r, c] + lo_occ, lo_max)
                else:
                    lo = max(logodds[r, c] + lo_free, lo_min)
                logodds[r, c] = lo
                sat[r, c] = lo == lo_min
                new = OCCUPIED if lo > occ_thr else FREE
                old = cells[r, c]
                if new != old:
                    chg[n, 0] = r
                    chg[n, 1] = c
                    chg[n, 2] = old
                    chg[n, 3] = new
                    cells[r, c] = new
                    n += 1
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
    _apply_changes(cells, truth, infl, infl_near, disc, disc_near, stats, blocks, bflags, bk, chg, n, log)
    update_frontiers(cells, frontier, ftile, frow, fdirty, chg, n)
    return True


@numba.njit(cache=True, nogil=True)
def scan_update(truth, cells, logodds, sat, skip_saturated, infl, infl_near, frontier, ftile, frow, fdirty, disc, disc_near,
                stats, blocks, bflags, bk,
                u_true, v_true, yaw_true, u_est, v_est, yaw_est, offsets, max_range_cells, passes, noise, valid,
                clear_on_no_return, void_stops, lo_free, lo_occ, lo_min, lo_max, occ_thr, log=None):  # pragma: no cover
    """One whole scan: :func:`cast_beams` from the true pose (``passes`` flags glass beams),
    Gaussian range ``noise`` (cell units; empty for none) clipped at 0 on the beams that hit
    something, then the log-odds update of :func:`_integrate` from the estimated pose.
    ``void_stops``: beams end at the full map's UNKNOWN (void) cells (:func:`cast_beams`).

    ``log`` (int64), when given, receives one entry per cell change, in the order they happen,
    from ``stats[ST_LOGGED]`` on (which counts them): ``(row * cols + col) << 2 | old state``
    (:mod:`mapcomplete.sim.changelog`). With it, what a map looked like at any
    earlier time is the current map with the logged changes since then undone: what the
    baseline rule compares (:class:`~mapcomplete.sim.run.BaselineTracker`) without keeping a
    copy of the map at every check. Returns False, with nothing changed, when the log has
    less room left than the scan could need (the caller grows it and scans again)."""
    n = offsets.shape[0]
    ranges = np.empty(n)
    hits = np.empty(n, np.bool_)
    cast_beams(truth, u_true, v_true, yaw_true, offsets, max_range_cells, passes, void_stops, ranges, hits)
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
        cast_beams(truth, u_true, v_true, yaw_true, offsets, max_range_cells, no_pass, void_stops, first, first_hit)
        for i in range(n):
            if passes[i] and first_hit[i]:
                pass_range[i] = first[i]
    if noise.shape[0] > 0:
        for i in range(n):
            if hits[i]:  # a beam with no return has no range to be noisy (the void's edge is exact)
                x = ranges[i] + noise[i]
                ranges[i] = x if x >= 0.0 else 0.0  # np.maximum(x, 0.0)
    return _integrate(cells, logodds, sat, skip_saturated, truth, infl, infl_near, frontier, ftile, frow, fdirty, disc, disc_near,
               stats, blocks, bflags, bk, u_est, v_est, yaw_est, offsets, ranges, hits, valid, pass_range, max_range_cells, clear_on_no_return,
               void_stops, lo_free, lo_occ, lo_min, lo_max, occ_thr, np.empty((_CHANGE_BUFFER, 4), np.int64), log)


share_source_stamp(globals())
