"""Frontiers: FREE cells 4-adjacent to UNKNOWN cells, grouped with 8-connectivity."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mapcomplete._validation import check_positive_finite
from mapcomplete.errors import GridError
from mapcomplete.grid import OccupancyGrid, as_cells
from mapcomplete.sim.kernels import frontiers as _kernels

__all__ = ["Frontier", "find_frontiers", "frontier_mask", "group_frontier_mask", "frontiers_from_groups"]


@dataclass(frozen=True, eq=False)
class Frontier:
    """One frontier.

    ``cells`` is an ``(N, 2)`` int64 array of (row, col); ``goal`` is the frontier cell
    closest to the frontier's centroid; ``size_m`` is ``N * resolution_m`` (the length
    measure of explore_lite).
    """

    cells: NDArray[np.int64]
    goal: tuple[int, int]
    size_m: float

    @property
    def n_cells(self) -> int:
        return int(self.cells.shape[0])

    @property
    def centroid_rc(self) -> tuple[float, float]:
        """Mean (row, col) of the frontier cells (fractional)."""
        m = self.cells.mean(axis=0)
        return (float(m[0]), float(m[1]))


def frontier_mask(cells: Any) -> NDArray[np.bool_]:
    """[rows, cols] bool: FREE cells with an UNKNOWN 4-neighbour (cells outside the grid do not count)."""
    arr = cells.cells if isinstance(cells, OccupancyGrid) else as_cells(cells)
    return _kernels.frontier_mask(arr)


def group_frontier_mask(mask: NDArray[np.bool_], *, resolution_m: float, min_size_m: float,
                        offset_rc: tuple[int, int] = (0, 0),
                        exclude: NDArray[np.bool_] | None = None) -> list[Frontier]:
    """Group a frontier mask into :class:`Frontier` objects of at least ``min_size_m``.

    ``offset_rc`` is added to every cell (for masks cut out of a larger grid). Groups
    with a cell where ``exclude`` (same shape as ``mask``) is True are dropped.
    """
    rows, cols, starts = _kernels.group_frontiers(np.ascontiguousarray(mask, dtype=np.bool_))
    return frontiers_from_groups(rows, cols, starts, resolution_m=resolution_m, min_size_m=min_size_m,
                                 offset_rc=offset_rc, exclude=exclude)


def frontiers_from_groups(rows: NDArray[np.int64], cols: NDArray[np.int64], starts: NDArray[np.int64], *,
                          resolution_m: float, min_size_m: float, offset_rc: tuple[int, int] = (0, 0),
                          exclude: NDArray[np.bool_] | None = None) -> list[Frontier]:
    """:class:`Frontier` objects from grouped cells (``rows[starts[g]:starts[g+1]]`` is group g)."""
    if rows.size == 0:
        return []
    sizes = np.diff(starts)
    keep = sizes >= min_size_m / resolution_m - 1e-9
    if exclude is not None:
        hit = exclude[rows, cols].astype(np.int64)
        keep &= np.add.reduceat(hit, starts[:-1]) == 0
    goals = _kernels.group_goals(rows, cols, starts)
    r_off, c_off = offset_rc
    out: list[Frontier] = []
    for g in np.flatnonzero(keep):
        a, b = int(starts[g]), int(starts[g + 1])
        rc = np.empty((b - a, 2), np.int64)
        rc[:, 0] = rows[a:b] + r_off
        rc[:, 1] = cols[a:b] + c_off
        k = int(goals[g])
        out.append(Frontier(cells=rc, goal=(int(rows[k]) + r_off, int(cols[k]) + c_off),
                            size_m=(b - a) * resolution_m))
    return out


def find_frontiers(cells: Any, *, resolution_m: float, min_size_m: float = 0.6) -> list[Frontier]:
    """Every frontier of a map of :class:`~mapcomplete.grid.Cell` values.

    ``cells`` is an :class:`OccupancyGrid` or a 2-D array of Cell values. A frontier
    cell is a FREE cell with an UNKNOWN 4-neighbour; frontier cells are grouped with
    8-connectivity and groups with fewer than ``min_size_m / resolution_m`` cells are
    dropped. Order: raster order of each frontier's first cell.
    """
    res = check_positive_finite("resolution_m", resolution_m)
    if isinstance(min_size_m, bool) or not isinstance(min_size_m, (int, float)) or not min_size_m >= 0:
        raise GridError(f"min_size_m: expected a number >= 0, got {min_size_m!r}")
    return group_frontier_mask(frontier_mask(cells), resolution_m=res, min_size_m=float(min_size_m))


class _FrontierSet:
    """The frontiers of one goal selection as flat arrays; :class:`Frontier` objects are
    built only when asked for (most goal selections of ``nearest`` need one or two)."""

    def __init__(self, rows: NDArray[np.int64], cols: NDArray[np.int64], starts: NDArray[np.int64],
                 goals: NDArray[np.int64], resolution_m: float, *, boxes: NDArray[np.int64] | None = None) -> None:
        self.rows = rows
        self.cols = cols
        self.starts = starts
        self.goals = goals
        self.resolution_m = resolution_m
        #: [n, 4] row0, row1, col0, col1 (half-open) bounding each frontier's cells, when known
        self.boxes = boxes
        self._made: dict[int, Frontier] = {}
        self._all: list[Frontier] | None = None

    def __len__(self) -> int:
        return int(self.goals.shape[0])

    def get(self, i: int) -> Frontier:
        f = self._made.get(i)
        if f is None:
            a, b = int(self.starts[i]), int(self.starts[i + 1])
            rc = np.empty((b - a, 2), np.int64)
            rc[:, 0] = self.rows[a:b]
            rc[:, 1] = self.cols[a:b]
            g = int(self.goals[i])
            f = Frontier(cells=rc, goal=(int(self.rows[g]), int(self.cols[g])), size_m=(b - a) * self.resolution_m)
            self._made[i] = f
        return f

    def all(self) -> list[Frontier]:
        if self._all is None:
            self._all = [self.get(i) for i in range(len(self))]
        return self._all


_NO_FRONTIERS = _FrontierSet(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(1, np.int64),
                             np.zeros(0, np.int64), 1.0)
