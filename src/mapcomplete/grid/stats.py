"""Metric statistics of a partial map: frontier lengths and unknown pockets in metres.

The model image is resized to a fixed number of pixels, so on a large building a doorway
into an unexplored room, or the 1 m² that the label rule counts, is smaller than a pixel.
These statistics keep the scale: every value is in metres or square metres (or a count of
frontiers longer than a length), computed on the map's own cells, and they are meant to be
the same for the same building mapped at 0.05 m or 0.1 m (no value counts cells).

Definitions (the explorer's, :func:`mapcomplete.sim.frontiers.frontier_mask`):

* a **frontier cell** is a FREE cell with an UNKNOWN 4-neighbour (outside the grid does not
  count); a **frontier** is an 8-connected group of frontier cells, its length is its number
  of cells times the resolution;
* the **known box** is the bounding box of the known (FREE or OCCUPIED) cells;
* an **enclosed pocket** is a 4-connected group of UNKNOWN cells inside the known box that
  does not touch the box's border (a hole in the map: an unseen room between seen ones, or
  an unseen wall's inside); a pocket is **at a frontier** when one of its cells is a
  4-neighbour of a frontier cell (the robot could still look into it).

:data:`MAP_STATS_NAMES` is version ``map-v1``; ``map-v2`` appends the doorway statistics of
:mod:`mapcomplete.grid.doors` (:data:`MAP_V2_NAMES`); ``map-v3`` appends to those the open
unknown space behind the frontiers of :mod:`mapcomplete.grid.behind` (:data:`MAP_V3_NAMES`). A model
trained on these statistics records the version, so a change of definition is a new version, never a silent change.
"""

from __future__ import annotations

import math
from dataclasses import astuple, dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mapcomplete.errors import GridError
from mapcomplete.grid._kernels import frontier_groups_and_pockets, frozen_c
from mapcomplete.grid.behind import (
    BEHIND_STATS_NAMES,
    MIN_FRONTIER_M,
    NOTHING_BEHIND,
    BehindStats,
    behind_stats_of_open,
)
from mapcomplete.grid.cells import Cell
from mapcomplete.grid.doors import (
    DOOR_MIN_M,
    DOOR_STATS_NAMES,
    NO_DOORS,
    DoorStats,
    OpenUnknown,
    door_stats_of_open,
)
from mapcomplete.grid.occupancy import OccupancyGrid, as_cells, known_box_of

__all__ = ["MAP_STATS_VERSION", "MAP_STATS_NAMES", "MAP_V2", "MAP_V2_NAMES", "MAP_V3", "MAP_V3_NAMES",
           "STATS_VERSIONS", "STATS_INPUTS",
           "MapStats", "map_stats", "map_stats_vector", "side_input"]

MAP_STATS_VERSION = "map-v1"

#: Number of longest frontiers reported one by one.
N_LONGEST = 4


@dataclass(frozen=True)
class MapStats:
    """Scale-aware statistics of one partial map (version :data:`MAP_STATS_VERSION`)."""

    known_free_m2: float
    occupied_m2: float
    known_box_m2: float
    box_unknown_fraction: float
    """Share of the known box that is unknown, in [0, 1]."""
    frontier_length_m: float
    """Total length of all frontiers."""
    frontiers_over_0_5m: int
    frontiers_over_1m: int
    frontiers_over_2m: int
    longest_frontier_m: float
    second_frontier_m: float
    third_frontier_m: float
    fourth_frontier_m: float
    frontier_per_sqrt_free: float
    """``frontier_length_m / sqrt(known_free_m2)`` (dimensionless; 0 without free cells)."""
    largest_pocket_m2: float
    pockets_m2: float
    largest_pocket_at_frontier_m2: float
    pockets_at_frontier_m2: float
    outer_unknown_at_frontier_m2: float
    """Unknown area inside the known box that touches the box's border and a frontier (the
    open side of the map; unknown outside the box is not counted)."""

    def as_vector(self) -> NDArray[np.float32]:
        """The values in :data:`MAP_STATS_NAMES` order, ``float32 [len(MAP_STATS_NAMES)]``."""
        return np.asarray(astuple(self), dtype=np.float32)

    def to_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


#: Names of the statistics, in vector order.
MAP_STATS_NAMES: tuple[str, ...] = tuple(f.name for f in fields(MapStats))

#: The statistics with the doorway statistics after them (side input ``map-v2``).
MAP_V2 = "map-v2"
MAP_V2_NAMES: tuple[str, ...] = MAP_STATS_NAMES + DOOR_STATS_NAMES
#: ``map-v2`` with the open unknown behind the frontiers after it (side input ``map-v3``).
MAP_V3 = "map-v3"
MAP_V3_NAMES: tuple[str, ...] = MAP_V2_NAMES + BEHIND_STATS_NAMES
#: Versions of the statistics vector, oldest first.
STATS_VERSIONS: tuple[str, ...] = (MAP_STATS_VERSION, MAP_V2, MAP_V3)

#: Side inputs a model can take beside its image: name -> number of values (``"none"``: image only).
STATS_INPUTS: dict[str, int] = {"none": 0, MAP_STATS_VERSION: len(MAP_STATS_NAMES), MAP_V2: len(MAP_V2_NAMES),
                                 MAP_V3: len(MAP_V3_NAMES)}


def _empty(known_free_m2: float = 0.0, occupied_m2: float = 0.0, box_m2: float = 0.0,
           box_unknown: float = 0.0) -> MapStats:
    return MapStats(known_free_m2, occupied_m2, box_m2, box_unknown, 0.0, 0, 0, 0, 0.0, 0.0, 0.0, 0.0, 0.0,
                    0.0, 0.0, 0.0, 0.0, 0.0)


def map_stats(grid: OccupancyGrid | NDArray[np.uint8], *, resolution_m: float | None = None) -> MapStats:
    """Statistics of ``grid`` (an :class:`OccupancyGrid`, or cells ``[rows, cols]`` with ``resolution_m``).

    A map without a known cell gives all zeros. Cost: one pass of a numba kernel over the known
    box (:mod:`mapcomplete.grid._kernels`: frontier groups and unknown pockets together), a few
    milliseconds per million cells on one core.
    """
    return _map_stats(grid, resolution_m=resolution_m, version=MAP_STATS_VERSION)[0]


_Extras = tuple[DoorStats, BehindStats | None] | None


def _map_stats(grid: OccupancyGrid | NDArray[np.uint8], *, resolution_m: float | None,
               version: str) -> tuple[MapStats, _Extras]:
    """:func:`map_stats`, and for ``map-v2`` / ``map-v3`` the doorway statistics
    (:mod:`mapcomplete.grid.doors`) and for ``map-v3`` the space behind the frontiers
    (:mod:`mapcomplete.grid.behind`), all worked out on the same known box and frontier groups."""
    behind = version == MAP_V3
    empty_extras: _Extras = (NO_DOORS, NOTHING_BEHIND if behind else None) if version != MAP_STATS_VERSION else None
    if isinstance(grid, OccupancyGrid):
        cells = grid.cells
        res = grid.resolution_m if resolution_m is None else resolution_m
    else:
        cells = as_cells(grid)
        if resolution_m is None:
            raise GridError("map_stats: resolution_m is required when cells are given as an array")
        res = resolution_m
    if isinstance(res, bool) or not isinstance(res, (int, float)) or not math.isfinite(res) or res <= 0:
        raise GridError(f"resolution_m: expected a positive number of metres, got {res!r}")
    res = float(res)
    cell_m2 = res * res
    r0, r1, c0, c1 = known_box_of(grid, cells)
    if r1 == 0:
        return _empty(), empty_extras
    box = cells[r0:r1, c0:c1]
    # frontier cells: FREE with an UNKNOWN 4-neighbour; the box holds every known cell, and the
    # cells just outside it are unknown, so a free cell on the box edge next to the outside is
    # a frontier exactly when it is one in the whole grid. One pass gives the frontier groups,
    # the unknown pockets and the cell counts (grid._kernels)
    labels, group_cells, pockets, n_free, n_unk, frontier_cells = frontier_groups_and_pockets(
        frozen_c(box, np.uint8), int(Cell.FREE), int(Cell.UNKNOWN),
        r0 > 0, r1 < cells.shape[0], c0 > 0, c1 < cells.shape[1])
    n_occ = box.size - n_free - n_unk
    free_m2 = n_free * cell_m2
    box_m2 = box.size * cell_m2
    base = _empty(free_m2, n_occ * cell_m2, box_m2, n_unk / box.size)
    n = group_cells.size - 1
    if n_free == 0 or n_unk == 0 or n == 0:
        return base, empty_extras
    group_m = group_cells[1:].astype(np.float64) * res
    extras: _Extras = None
    if empty_extras is not None:
        if np.any(group_m >= (MIN_FRONTIER_M if behind else DOOR_MIN_M)):
            space = OpenUnknown.of_cells(box, res)
            extras = (door_stats_of_open(space, labels, group_m, frontier_cells=frontier_cells),
                      behind_stats_of_open(space, labels, group_m) if behind else None)
        else:
            extras = empty_extras
    lengths = np.sort(group_m)[::-1]
    longest = np.zeros(N_LONGEST)
    longest[: min(N_LONGEST, lengths.size)] = lengths[:N_LONGEST]
    total_m = float(lengths.sum())
    # unknown pockets inside the known box, in the order of their first cell; a pocket is at a
    # frontier when one of its cells has a FREE 4-neighbour (that neighbour is a frontier cell)
    sizes = pockets[:, 0].astype(np.float64) * cell_m2
    on_border = pockets[:, 1] == 1
    at_frontier = pockets[:, 2] == 1
    inner = ~on_border
    inner_at = inner & at_frontier
    outer_at = on_border & at_frontier
    return MapStats(
        known_free_m2=free_m2,
        occupied_m2=base.occupied_m2,
        known_box_m2=box_m2,
        box_unknown_fraction=base.box_unknown_fraction,
        frontier_length_m=total_m,
        frontiers_over_0_5m=int(np.count_nonzero(lengths >= 0.5)),
        frontiers_over_1m=int(np.count_nonzero(lengths >= 1.0)),
        frontiers_over_2m=int(np.count_nonzero(lengths >= 2.0)),
        longest_frontier_m=float(longest[0]),
        second_frontier_m=float(longest[1]),
        third_frontier_m=float(longest[2]),
        fourth_frontier_m=float(longest[3]),
        frontier_per_sqrt_free=total_m / math.sqrt(free_m2),
        largest_pocket_m2=float(sizes[inner].max()) if inner.any() else 0.0,
        pockets_m2=float(sizes[inner].sum()),
        largest_pocket_at_frontier_m2=float(sizes[inner_at].max()) if inner_at.any() else 0.0,
        pockets_at_frontier_m2=float(sizes[inner_at].sum()),
        outer_unknown_at_frontier_m2=float(sizes[outer_at].sum()),
    ), extras


def map_stats_vector(grid: OccupancyGrid | NDArray[np.uint8], *, resolution_m: float | None = None,
                     version: str = MAP_STATS_VERSION) -> NDArray[np.float32]:
    """The statistics of side input ``version`` as ``float32 [STATS_INPUTS[version]]``:
    ``map-v1`` is :func:`map_stats` (:data:`MAP_STATS_NAMES`), ``map-v2`` the same followed by
    the doorway statistics (:data:`MAP_V2_NAMES`, :mod:`mapcomplete.grid.doors`), ``map-v3`` those
    followed by the space behind the frontiers (:data:`MAP_V3_NAMES`, :mod:`mapcomplete.grid.behind`)."""
    if version not in STATS_VERSIONS:
        raise GridError(f"version: expected one of {', '.join(STATS_VERSIONS)}, got {str(version)[:40]!r}")
    st, extras = _map_stats(grid, resolution_m=resolution_m, version=version)
    if extras is None:
        return st.as_vector()
    door, behind = extras
    parts = [st.as_vector(), door.as_vector()] + ([behind.as_vector()] if behind is not None else [])
    return np.concatenate(parts)


def side_input(grid: OccupancyGrid | NDArray[np.uint8], stats: str, *, resolution_m: float | None = None
               ) -> NDArray[np.float32]:
    """The side input ``stats`` (:data:`STATS_INPUTS`) of ``grid``: ``float32 [K]`` (``[0]`` for ``"none"``)."""
    if stats not in STATS_INPUTS:
        raise GridError(f"stats: expected one of {', '.join(STATS_INPUTS)}, got {str(stats)[:40]!r}")
    if stats == "none":
        return np.zeros(0, np.float32)
    return map_stats_vector(grid, resolution_m=resolution_m, version=stats)
