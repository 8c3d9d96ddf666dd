"""Grid path planning: one Dijkstra wavefront from the robot, then steepest descent."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mapcomplete._validation import check_2d, check_positive_finite
from mapcomplete.envs import Environment
from mapcomplete.errors import NoPathError, SimulationError
from mapcomplete.grid import Cell, as_cells
from mapcomplete.sim.kernels import planning as _kernels

__all__ = ["distance_field", "extract_path", "traversable_mask", "disc_offsets", "path_length_m"]


def _cell(name: str, rc: Any, shape: tuple[int, int]) -> tuple[int, int]:
    try:
        r, c = (int(v) for v in rc)
    except (TypeError, ValueError):
        raise SimulationError(f"{name}: expected (row, col), got {rc!r}") from None
    if not (0 <= r < shape[0] and 0 <= c < shape[1]):
        raise SimulationError(f"{name}: cell {(r, c)} is outside a grid of shape {shape}")
    return r, c


def disc_offsets(radius_cells: float) -> NDArray[np.int64]:
    """(K, 2) (drow, dcol) offsets of the cells whose centres lie within ``radius_cells``."""
    k = int(np.ceil(radius_cells))
    dr, dc = np.mgrid[-k : k + 1, -k : k + 1]
    keep = dr * dr + dc * dc <= radius_cells * radius_cells + 1e-9
    return np.stack([dr[keep], dc[keep]], axis=1).astype(np.int64)


def traversable_mask(cells: Any, *, resolution_m: float, robot_radius_m: float) -> NDArray[np.bool_]:
    """FREE cells farther than ``robot_radius_m`` from every OCCUPIED cell (centre to centre)."""
    from scipy import ndimage

    arr = as_cells(cells)
    res = check_positive_finite("resolution_m", resolution_m)
    free = arr == int(Cell.FREE)
    occ = arr == int(Cell.OCCUPIED)
    if not occ.any():
        return free
    d_cells = ndimage.distance_transform_edt(~occ)
    return free & (d_cells * res > float(robot_radius_m) + 1e-9)


def distance_field(traversable: Any, start_rc: Any, *, resolution_m: float = 1.0) -> NDArray[np.float64]:
    """Shortest path length from ``start_rc`` to every cell over ``traversable`` cells.

    8-connected moves (``resolution_m`` straight, ``resolution_m * sqrt(2)`` diagonal,
    no cutting of blocked corners). ``resolution_m`` defaults to 1, which gives the
    distance in cells; pass the map resolution to get metres. Unreachable cells are
    ``inf``; the start is 0 even if it is not traversable itself.
    """
    trav = check_2d("traversable", traversable, exc=SimulationError)
    if trav.dtype != np.bool_:
        raise SimulationError(f"traversable: expected a bool array, got dtype {trav.dtype}")
    res = check_positive_finite("resolution_m", resolution_m, exc=SimulationError)
    r, c = _cell("start_rc", start_rc, trav.shape)
    trav = np.ascontiguousarray(trav)
    no_targets = np.zeros(trav.shape, np.bool_)
    return _kernels.dijkstra(trav, trav, r, c, res, 0.0, no_targets, 0, 0.0)


def extract_path(field: Any, goal_rc: Any) -> NDArray[np.int64]:
    """The cells ``(N, 2)`` (row, col) of a shortest path from the field's start to ``goal_rc``.

    ``field`` is a :func:`distance_field`. Raises :class:`~mapcomplete.errors.NoPathError`
    when the goal is unreachable (``inf``); never returns a partial path.
    """
    f = check_2d("field", field, exc=SimulationError).astype(np.float64, copy=False)
    r, c = _cell("goal_rc", goal_rc, f.shape)
    if not np.isfinite(f[r, c]):
        raise NoPathError(f"no path to goal cell {(r, c)}: it is not reachable from the start")
    if f[r, c] < 0:
        raise SimulationError(f"field: negative distance {f[r, c]} at {(r, c)}; not a distance field")
    path = _kernels.descend(np.ascontiguousarray(f), r, c)
    if path.shape[0] == 0:
        raise NoPathError(f"no path to goal cell {(r, c)}: the field has no descent to a start cell")
    return path


def path_length_m(path: NDArray[np.int64], *, resolution_m: float) -> float:
    """Length of a cell path, metres (sum of centre-to-centre steps)."""
    if path.shape[0] < 2:
        return 0.0
    d = np.diff(path.astype(np.float64), axis=0)
    return float(np.sqrt((d * d).sum(axis=1)).sum() * resolution_m)


def truth_blocked(env: Environment, limit_m: float) -> NDArray[np.bool_]:
    """Cells closer than ``limit_m`` to an OCCUPIED cell of the full map (kept with the
    environment object: :meth:`~mapcomplete.envs.Environment.derived`).

    Exactly ``clearance < limit_m`` for the clearance the explorer used before, the Euclidean
    distance transform ``float32(distance_cells * resolution_m)``: that value grows with the
    distance, so the mask is the union of the obstacles shifted by every offset whose own
    value is below ``limit_m`` (a handful of offsets: 5 for the default 6 cm), without the
    distance transform of the whole map (0.6 s and 29 MB for a 13,000 m² building)."""
    return env.derived(("truth_blocked", float(limit_m)), lambda e: _truth_blocked(e, float(limit_m)))


def _truth_blocked(env: Environment, limit_m: float) -> NDArray[np.bool_]:
    res = env.grid.resolution_m
    occ = env.grid.cells == int(Cell.OCCUPIED)
    rows, cols = occ.shape
    blocked = np.zeros(occ.shape, np.bool_)
    reach = int(math.ceil(limit_m / res)) + 1
    for dr in range(-reach, reach + 1):
        for dc in range(-reach, reach + 1):
            # the very comparison the explorer made: a float32 clearance against the Python float
            if not np.float32(math.sqrt(dr * dr + dc * dc) * res) < limit_m:
                continue
            # blocked[r, c] |= occ[r + dr, c + dc]
            r0, r1 = max(0, -dr), min(rows, rows - dr)
            c0, c1 = max(0, -dc), min(cols, cols - dc)
            if r1 > r0 and c1 > c0:
                blocked[r0:r1, c0:c1] |= occ[r0 + dr : r1 + dr, c0 + dc : c1 + dc]
    blocked.setflags(write=False)
    return blocked
