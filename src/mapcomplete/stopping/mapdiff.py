"""Map quantities the model-free criteria watch: image difference, known area, entropy.

Pure functions of :class:`~mapcomplete.grid.OccupancyGrid` values, vectorised numpy.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from mapcomplete.errors import EvaluationError
from mapcomplete.grid import MODEL_VALUE, Cell, OccupancyGrid
from mapcomplete.sim.frontiers import frontier_mask

__all__ = [
    "map_difference_norm",
    "known_area_m2",
    "map_entropy_bits",
    "count_frontiers",
]

_LUT = np.zeros(len(Cell), np.float64)
for _state, _value in MODEL_VALUE.items():
    _LUT[int(_state)] = _value


def _offset_cells(a: OccupancyGrid, b: OccupancyGrid) -> tuple[int, int]:
    """(rows, cols) offset of ``b``'s cell (0, 0) in ``a``'s cell frame."""
    if not math.isclose(a.resolution_m, b.resolution_m, rel_tol=1e-9):
        raise EvaluationError(
            f"map difference: resolutions differ ({a.resolution_m:g} m vs {b.resolution_m:g} m)"
        )
    if not math.isclose(a.origin.yaw, b.origin.yaw, abs_tol=1e-9):
        raise EvaluationError(
            f"map difference: map frames are rotated against each other "
            f"(yaw {a.origin.yaw:g} rad vs {b.origin.yaw:g} rad)"
        )
    cy, sy = math.cos(a.origin.yaw), math.sin(a.origin.yaw)
    dx, dy = b.origin.x - a.origin.x, b.origin.y - a.origin.y
    lx, ly = cy * dx + sy * dy, -sy * dx + cy * dy
    dr, dc = ly / a.resolution_m, lx / a.resolution_m
    r, c = round(dr), round(dc)
    if abs(dr - r) > 1e-3 or abs(dc - c) > 1e-3:
        raise EvaluationError("map difference: the two maps' cells are not aligned (origins differ by a fraction of a cell)")
    return int(r), int(c)


def map_difference_norm(a: OccupancyGrid, b: OccupancyGrid, *, norm: str = "l2") -> float:
    """How much the map changed between ``b`` and ``a``: the norm of their image difference.

    Images have 0 obstacle, 0.5 unknown, 1 free (the reference's map image). As the
    simulator's baseline (:class:`mapcomplete.sim.BaselineConfig`) defines it, ``"l2"``
    gives ``resolution_m * ||diff||_2`` (metres: a patch of ``a`` m² turning from unknown
    to free gives ``0.5 * sqrt(a)``) and ``"l1"`` gives ``resolution_m² * ||diff||_1``
    (m²: the same patch gives ``0.5 * a``).

    The maps may have different extents (a growing ROS map): both are placed in the
    frame of ``a`` by their origins and cells outside a map count as unknown.
    """
    if norm not in ("l1", "l2"):
        raise EvaluationError(f"map difference: norm must be 'l1' or 'l2', got {norm!r}")
    if a.shape == b.shape and a.origin == b.origin and a.resolution_m == b.resolution_m:
        d = _LUT[a.cells] - _LUT[b.cells]
    else:
        r, c = _offset_cells(a, b)
        r0, c0 = min(0, r), min(0, c)
        r1, c1 = max(a.height, r + b.height), max(a.width, c + b.width)
        unknown = MODEL_VALUE[Cell.UNKNOWN]
        ia = np.full((r1 - r0, c1 - c0), unknown)
        ib = np.full_like(ia, unknown)
        ia[-r0 : -r0 + a.height, -c0 : -c0 + a.width] = _LUT[a.cells]
        ib[r - r0 : r - r0 + b.height, c - c0 : c - c0 + b.width] = _LUT[b.cells]
        d = ia - ib
    res = a.resolution_m
    if norm == "l1":
        return float(res * res * np.abs(d).sum())
    return float(res * np.sqrt(np.einsum("ij,ij->", d, d)))


def known_area_m2(grid: OccupancyGrid) -> float:
    """Area of the free and occupied cells, m² (from the grid's counts, worked out once per grid:
    every criterion observing the same map shares them)."""
    return float(grid.count(Cell.FREE) + grid.count(Cell.OCCUPIED)) * grid.cell_area_m2


def map_entropy_bits(grid: OccupancyGrid) -> float:
    """Shannon entropy of the map inside the bounding box of its known cells, bits.

    A trinary map holds one bit per unknown cell (p(occupied) = 0.5) and none per
    known cell, so this is the number of unknown cells within the explored extent;
    0 when no cell is known. Unlike the known area it grows when the robot discovers
    that the building is larger than it looked.
    """
    box = grid.known_bbox()
    if box is None:
        return 0.0
    r0, r1, c0, c1 = box
    window = grid.cells[r0:r1, c0:c1]
    return float(np.count_nonzero(window == int(Cell.UNKNOWN)))


def count_frontiers(grid: OccupancyGrid, *, min_cells: int = 3) -> int:
    """Number of frontiers: 8-connected groups of >= ``min_cells`` free cells next to unknown.

    A free cell is a frontier cell when one of its 4 neighbours is unknown; cells
    outside the grid do not count as unknown. Used when the map source does not
    report frontiers; it does not check reachability.
    """
    frontier = frontier_mask(grid)  # the explorer's own definition of a frontier cell
    if not frontier.any():
        return 0
    labels, n = ndimage.label(frontier, structure=np.ones((3, 3), bool))
    if n == 0:
        return 0
    sizes = np.bincount(labels.ravel())[1:]
    return int(np.count_nonzero(sizes >= min_cells))
