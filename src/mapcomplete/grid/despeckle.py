"""Small enclosed unknown regions of a partial map, and the map with them filled.

A SLAM map keeps unknown specks between its free cells (beams that never crossed a cell, glass,
people), and a lidar map from the simulator keeps some between far beams. The reference label
rule can never count such a speck: its clusters are DBSCAN clusters (ε = 1.5 cells) of unknown
ground-truth free cells, and every such cluster lies inside one 8-connected component of unknown
cells; two cells of different components are at least 2 cells apart, so they are never neighbours.
An 8-connected unknown component that does not touch the known box's border (outside the box
every cell is unknown, so a component at the border goes on outside it) and holds at most β of
area therefore never holds a cluster over β, and filling it leaves the rule's cluster test as it
was (only A_t rises, by the free area filled). :func:`fill_enclosed_unknown` fills those
components: FREE when a cell of the component has a FREE 4-neighbour, else OCCUPIED (the inside of
a wall or a pillar).

Pure functions on arrays; no state.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from mapcomplete._validation import check_nonnegative_finite
from mapcomplete.errors import GridError
from mapcomplete.grid.cells import Cell
from mapcomplete.grid.occupancy import OccupancyGrid, known_box_of

__all__ = ["enclosed_unknown", "fill_enclosed_unknown"]

_EIGHT = np.ones((3, 3), np.bool_)


def _enclosed_in_box(grid: OccupancyGrid, max_area_m2: Any
                     ) -> tuple[tuple[slice, slice], NDArray[np.int32], NDArray[np.bool_]] | None:
    """``(box, labels, small)``: the known box, the 8-connected unknown components in it and
    which of them are small and enclosed; ``None`` when there is nothing of the kind."""
    if not isinstance(grid, OccupancyGrid):
        raise GridError(f"grid: expected an OccupancyGrid (its resolution gives the areas), got {type(grid).__name__}")
    limit = check_nonnegative_finite("max_area_m2", max_area_m2)  # m²
    r0, r1, c0, c1 = known_box_of(grid, grid.cells)
    if r1 <= r0 or c1 <= c0:
        return None
    box = (slice(r0, r1), slice(c0, c1))
    unknown = grid.cells[box] == int(Cell.UNKNOWN)
    if not unknown.any():
        return None
    labels, n = ndimage.label(unknown, structure=_EIGHT)
    sizes = np.bincount(labels.ravel(), minlength=n + 1)
    border = np.zeros(n + 1, np.bool_)
    border[np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]])] = True
    # cells per component against the limit in cells (a hair of slack: 9 cells of 0.05 m are 0.0225 m²)
    small = (sizes <= limit / grid.resolution_m ** 2 * (1.0 + 1e-9)) & ~border
    small[0] = False
    if not small.any():
        return None
    return box, labels.astype(np.int32, copy=False), small


def enclosed_unknown(grid: OccupancyGrid, *, max_area_m2: float = 1.0) -> NDArray[np.bool_]:
    """The cells ``[rows, cols]`` of the 8-connected unknown components of ``grid`` that do not
    touch its known box's border and hold at most ``max_area_m2`` (see the module docstring).
    All false for a map without known cells."""
    found = _enclosed_in_box(grid, max_area_m2)  # checks the arguments
    out = np.zeros(grid.cells.shape, np.bool_)
    if found is not None:
        box, labels, small = found
        out[box] = small[labels]
    return out


def fill_enclosed_unknown(grid: OccupancyGrid, *, max_area_m2: float = 1.0) -> OccupancyGrid:
    """``grid`` with every small enclosed unknown component (:func:`enclosed_unknown`) filled:
    FREE where the component has a FREE 4-neighbour, OCCUPIED otherwise. The same object when
    there is nothing to fill."""
    found = _enclosed_in_box(grid, max_area_m2)
    if found is None:
        return grid
    box, labels, small = found
    mask = small[labels]
    free = grid.cells[box] == int(Cell.FREE)
    # a component cell with a FREE 4-neighbour (the box's edge cells of a component do not exist:
    # an enclosed component never reaches the box's border)
    near = np.zeros_like(free)
    near[1:] |= free[:-1]
    near[:-1] |= free[1:]
    near[:, 1:] |= free[:, :-1]
    near[:, :-1] |= free[:, 1:]
    has_free = np.zeros(small.shape[0], np.bool_)
    has_free[np.unique(labels[mask & near])] = True
    out = grid.cells.copy()
    sub = out[box]
    sub[mask & has_free[labels]] = int(Cell.FREE)
    sub[mask & ~has_free[labels]] = int(Cell.OCCUPIED)
    return OccupancyGrid(out, grid.resolution_m, grid.origin)
