"""Ray casting: the Amanatides-Woo grid walk and the lidar beams cast in the full map."""

from __future__ import annotations

import math

import numba

from mapcomplete.sim.kernels._cache import share_source_stamp
from mapcomplete.sim.kernels.common import OCCUPIED, UNKNOWN

__all__ = ["cast_beams"]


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
def cast_beams(truth, u0, v0, yaw, offsets, max_range_cells, pass_through, void_stops, ranges, hits):  # pragma: no cover
    """Ray-cast every beam in the full map (OCCUPIED stops a beam).

    Writes the true range (cell units) into ``ranges`` and whether an obstacle was hit
    within range into ``hits``. A beam flagged in ``pass_through`` goes through the
    first obstacle it meets; its range is then that of the next obstacle. A beam that
    returns nothing gets ``max_range_cells``, or with ``void_stops`` the distance at which it
    enters the first UNKNOWN (void) cell of the full map, if that comes first: there it ends,
    with no return (the space a SLAM map used as the ground truth never saw).
    """
    rows, cols = truth.shape
    for k in range(offsets.shape[0]):
        a = yaw + offsets[k]
        dx = math.cos(a)
        dy = math.sin(a)
        c, r, step_c, step_r, t_c, t_r, t_dc, t_dr = _dda_start(u0, v0, dx, dy)
        passes = 1 if pass_through[k] else 0
        hit = False
        absorbed = False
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
            cell = truth[r, c]
            if void_stops and cell == UNKNOWN:
                absorbed = True
                break
            if cell == OCCUPIED:
                if passes > 0:
                    passes -= 1
                    continue
                hit = True
                break
        if hit:
            ranges[k] = t
            hits[k] = True
        else:
            ranges[k] = t if absorbed else max_range_cells
            hits[k] = False


share_source_stamp(globals())
