"""Conversion to and from the ROS ``nav_msgs/OccupancyGrid`` data convention.

``data`` is a flat, row-major ``int8`` sequence of ``width * height`` values:
``-1`` unknown, ``0..100`` occupancy probability in percent. Row 0 is at the
origin, exactly as in :class:`OccupancyGrid`, so no flip is involved.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from mapcomplete._validation import check_int_at_least
from mapcomplete.errors import GridError
from mapcomplete.grid.cells import CELL_DTYPE, Cell
from mapcomplete.grid.occupancy import OccupancyGrid, Pose2D

__all__ = ["ROS_UNKNOWN", "ROS_FREE", "ROS_OCCUPIED", "to_ros_data", "from_ros_data", "cells_from_ros_values"]

ROS_UNKNOWN = -1
ROS_FREE = 0
ROS_OCCUPIED = 100

#: Default thresholds in percent, the same as map_saver's (occupied >= 65, free <= 25).
DEFAULT_OCCUPIED_PCT = 65
DEFAULT_FREE_PCT = 25


def to_ros_data(grid: OccupancyGrid) -> NDArray[np.int8]:
    """Flat row-major ``int8`` data: -1 unknown, 0 free, 100 occupied."""
    lut = np.empty(len(Cell), np.int8)
    lut[int(Cell.UNKNOWN)] = ROS_UNKNOWN
    lut[int(Cell.FREE)] = ROS_FREE
    lut[int(Cell.OCCUPIED)] = ROS_OCCUPIED
    return lut[grid.cells].reshape(-1)


def cells_from_ros_values(
    values: Any, *, occupied_pct: int = DEFAULT_OCCUPIED_PCT, free_pct: int = DEFAULT_FREE_PCT
) -> NDArray[np.uint8]:
    """Cell states of ROS occupancy values (any shape): < 0 unknown, >= occupied_pct occupied,
    <= free_pct free, in between unknown. Values above 100 are an error."""
    v = np.asarray(values)
    if not np.issubdtype(v.dtype, np.integer):
        raise GridError(f"data: expected integer occupancy values, got dtype {v.dtype}")
    if not (0 <= free_pct < occupied_pct <= 100):
        raise GridError(f"thresholds: need 0 <= free_pct < occupied_pct <= 100, got {free_pct}, {occupied_pct}")
    v = v.astype(np.int16)
    if v.size and (v.max() > 100 or v.min() < -1):
        raise GridError("data: occupancy values must lie in -1..100")
    out = np.full(v.shape, int(Cell.UNKNOWN), CELL_DTYPE)
    out[(v >= 0) & (v <= free_pct)] = int(Cell.FREE)
    out[v >= occupied_pct] = int(Cell.OCCUPIED)
    return out


def from_ros_data(
    data: Any,
    *,
    width: int,
    height: int,
    resolution_m: float,
    origin: Pose2D | tuple[float, float, float] = (0.0, 0.0, 0.0),
    occupied_pct: int = DEFAULT_OCCUPIED_PCT,
    free_pct: int = DEFAULT_FREE_PCT,
) -> OccupancyGrid:
    """Build an :class:`OccupancyGrid` from ``nav_msgs/OccupancyGrid`` fields."""
    w = check_int_at_least("width", width, 1)
    h = check_int_at_least("height", height, 1)
    flat = np.asarray(data).reshape(-1)
    if flat.size != w * h:
        raise GridError(f"data: expected width*height = {w * h} values, got {flat.size}")
    cells = cells_from_ros_values(flat, occupied_pct=occupied_pct, free_pct=free_pct).reshape(h, w)
    pose = origin if isinstance(origin, Pose2D) else Pose2D(*origin)
    return OccupancyGrid(cells, resolution_m, pose)
