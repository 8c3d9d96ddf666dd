"""The :class:`OccupancyGrid` value type.

Conventions (the same as ROS ``nav_msgs/OccupancyGrid``):

* ``cells`` is a ``uint8`` array indexed ``[row, col]``; row 0 is the row at the
  map origin and rows grow along the map's +y axis, columns along +x. Image files
  store the top row first, so :mod:`mapcomplete.mapio` flips rows on read/write.
* ``origin`` is the pose ``(x, y, yaw)`` of the corner of cell ``(0, 0)`` in the
  world frame, metres and radians.
* ``resolution_m`` is the side of one square cell, metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mapcomplete._validation import check_2d, check_int_at_least, check_positive_finite
from mapcomplete.errors import GridError
from mapcomplete.grid.cells import CELL_DTYPE, MODEL_VALUE, Cell

__all__ = ["Pose2D", "OccupancyGrid", "as_cells", "known_box_of"]

_VALID = np.array([int(c) for c in Cell], dtype=np.int64)
_MAX_VALID = int(_VALID.max())


@dataclass(frozen=True)
class Pose2D:
    """A planar pose: position in metres, heading ``yaw`` in radians."""

    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0

    def __post_init__(self) -> None:
        for name in ("x", "y", "yaw"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
                raise GridError(f"Pose2D.{name}: expected a number, got {v!r}")
            if not math.isfinite(float(v)):
                raise GridError(f"Pose2D.{name}: expected a finite number, got {v!r}")
            object.__setattr__(self, name, float(v))

    def as_tuple(self) -> tuple[float, float, float]:
        return (self.x, self.y, self.yaw)


def as_cells(cells: Any, *, name: str = "cells") -> NDArray[np.uint8]:
    """Check that ``cells`` is a 2-D array of :class:`Cell` values and return it as ``uint8``."""
    arr = check_2d(name, cells)
    if arr.dtype == CELL_DTYPE:
        if int(arr.max()) <= _MAX_VALID:  # one reduction: the common, valid case stays cheap
            return np.ascontiguousarray(arr)
        bad = arr > _MAX_VALID
    elif np.issubdtype(arr.dtype, np.integer) or arr.dtype == np.bool_:
        bad = ~np.isin(arr, _VALID)
    else:
        raise GridError(f"{name}: expected an integer array of Cell values, got dtype {arr.dtype}")
    if bad.any():
        vals = np.unique(arr[bad])[:5].tolist()
        raise GridError(f"{name}: values {vals} are not Cell values {[int(c) for c in Cell]}")
    return np.ascontiguousarray(arr, dtype=CELL_DTYPE)


@dataclass(frozen=True, eq=False)
class OccupancyGrid:
    """An immutable 2-D occupancy grid with its geometry.

    ``cells`` ([rows, cols], ``uint8`` :class:`Cell` values) is copied and made
    read-only, so a grid can be shared between threads safely.
    """

    cells: NDArray[np.uint8]
    resolution_m: float
    origin: Pose2D = field(default_factory=Pose2D)

    def __post_init__(self) -> None:
        cells = as_cells(self.cells).copy()
        cells.setflags(write=False)
        object.__setattr__(self, "cells", cells)
        object.__setattr__(self, "resolution_m", check_positive_finite("resolution_m", self.resolution_m))
        if not isinstance(self.origin, Pose2D):
            try:
                origin = Pose2D(*self.origin)
            except TypeError:
                raise GridError(f"origin: expected Pose2D or (x, y, yaw), got {self.origin!r}") from None
            object.__setattr__(self, "origin", origin)

    @classmethod
    def _trusted(cls, cells: NDArray[np.uint8], resolution_m: float, origin: Pose2D) -> OccupancyGrid:
        """A grid holding a read-only copy of ``cells`` without checking it (internal: for
        producers such as the simulator whose cells are valid by construction)."""
        obj = object.__new__(cls)
        copy = np.array(cells, dtype=CELL_DTYPE, order="C", copy=True)
        copy.setflags(write=False)
        object.__setattr__(obj, "cells", copy)
        object.__setattr__(obj, "resolution_m", float(resolution_m))
        object.__setattr__(obj, "origin", origin)
        return obj

    # ------------------------------------------------------------------ basics
    @classmethod
    def unknown(cls, shape: tuple[int, int], resolution_m: float, origin: Pose2D | None = None) -> OccupancyGrid:
        """An all-unknown grid of ``shape`` [rows, cols]."""
        rows = check_int_at_least("rows", shape[0], 1)
        cols = check_int_at_least("cols", shape[1], 1)
        return cls(np.zeros((rows, cols), CELL_DTYPE), resolution_m, origin or Pose2D())

    @property
    def shape(self) -> tuple[int, int]:
        """[rows, cols]."""
        return (int(self.cells.shape[0]), int(self.cells.shape[1]))

    @property
    def height(self) -> int:
        """Number of rows (cells along +y)."""
        return self.shape[0]

    @property
    def width(self) -> int:
        """Number of columns (cells along +x)."""
        return self.shape[1]

    @property
    def cell_area_m2(self) -> float:
        return self.resolution_m * self.resolution_m

    @property
    def extent_m(self) -> tuple[float, float]:
        """(width, height) of the grid in metres."""
        return (self.width * self.resolution_m, self.height * self.resolution_m)

    def mask(self, state: Cell) -> NDArray[np.bool_]:
        """Boolean [rows, cols] mask of the cells in ``state``."""
        out: NDArray[np.bool_] = self.cells == int(state)
        return out

    @property
    def known_mask(self) -> NDArray[np.bool_]:
        out: NDArray[np.bool_] = self.cells != int(Cell.UNKNOWN)
        return out

    def _summary(self) -> tuple[tuple[int, int, int, int] | None, int, int]:
        """``(known box or None, free cells, occupied cells)``, worked out once per grid (the
        cells are read-only, so it stays true; two threads racing compute the same value). One
        numba pass: the box from each row's ends, the counts over the box only (every cell
        outside it is unknown)."""
        summary: tuple[tuple[int, int, int, int] | None, int, int] | None = self.__dict__.get("_summary_cache")
        if summary is None:
            from mapcomplete.grid._kernels import free_occupied_in_box  # numba: loaded at first use

            r0, r1, c0, c1, n_free, n_occ = free_occupied_in_box(
                self.cells, int(Cell.UNKNOWN), int(Cell.FREE), int(Cell.OCCUPIED))
            summary = ((r0, r1, c0, c1) if r1 > 0 else None, n_free, n_occ)
            object.__setattr__(self, "_summary_cache", summary)
        return summary

    def count(self, state: Cell) -> int:
        """Number of cells in ``state``."""
        _, n_free, n_occ = self._summary()
        st = Cell(state)
        if st == Cell.FREE:
            return n_free
        if st == Cell.OCCUPIED:
            return n_occ
        return int(self.cells.size) - n_free - n_occ

    def area_m2(self, state: Cell) -> float:
        """Area covered by the cells in ``state``, m²."""
        return self.count(state) * self.cell_area_m2

    @property
    def free_m2(self) -> float:
        return self.area_m2(Cell.FREE)

    @property
    def occupied_m2(self) -> float:
        return self.area_m2(Cell.OCCUPIED)

    @property
    def unknown_m2(self) -> float:
        return self.area_m2(Cell.UNKNOWN)

    def with_cells(self, cells: Any) -> OccupancyGrid:
        """A grid with the same geometry and new ``cells`` of the same shape."""
        arr = as_cells(cells)
        if arr.shape != self.cells.shape:
            raise GridError(f"cells: expected shape {self.cells.shape}, got {arr.shape}")
        return OccupancyGrid(arr, self.resolution_m, self.origin)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, OccupancyGrid):
            return NotImplemented
        return (
            self.cells.shape == other.cells.shape
            and bool(np.array_equal(self.cells, other.cells))
            and self.resolution_m == other.resolution_m
            and self.origin == other.origin
        )

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return (
            f"OccupancyGrid(shape={self.shape}, resolution_m={self.resolution_m}, "
            f"origin={self.origin.as_tuple()}, free_m2={self.free_m2:.2f}, "
            f"occupied_m2={self.occupied_m2:.2f}, unknown_m2={self.unknown_m2:.2f})"
        )

    # ------------------------------------------------------------ coordinates
    def cell_to_world(self, rows: Any, cols: Any) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """World coordinates (x, y) in metres of the centres of cells ``(rows, cols)``."""
        r = np.asarray(rows, dtype=np.float64)
        c = np.asarray(cols, dtype=np.float64)
        lx = (c + 0.5) * self.resolution_m
        ly = (r + 0.5) * self.resolution_m
        cy, sy = math.cos(self.origin.yaw), math.sin(self.origin.yaw)
        return (self.origin.x + cy * lx - sy * ly, self.origin.y + sy * lx + cy * ly)

    def world_to_cell(self, x: Any, y: Any) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """Indices (rows, cols) of the cells holding world points (x, y); may lie outside the grid."""
        dx = np.asarray(x, dtype=np.float64) - self.origin.x
        dy = np.asarray(y, dtype=np.float64) - self.origin.y
        cy, sy = math.cos(self.origin.yaw), math.sin(self.origin.yaw)
        lx = cy * dx + sy * dy
        ly = -sy * dx + cy * dy
        return (
            np.floor(ly / self.resolution_m).astype(np.int64),
            np.floor(lx / self.resolution_m).astype(np.int64),
        )

    def contains(self, rows: Any, cols: Any) -> NDArray[np.bool_]:
        r = np.asarray(rows)
        c = np.asarray(cols)
        return (r >= 0) & (r < self.height) & (c >= 0) & (c < self.width)

    # --------------------------------------------------------------- cropping
    def known_bbox(self) -> tuple[int, int, int, int] | None:
        """``(row0, row1, col0, col1)`` (half-open) of the known cells, or ``None`` if none is known."""
        return self._summary()[0]

    def crop(self, row0: int, row1: int, col0: int, col1: int) -> OccupancyGrid:
        """The sub-grid ``cells[row0:row1, col0:col1]`` with its origin moved accordingly."""
        if not (0 <= row0 < row1 <= self.height and 0 <= col0 < col1 <= self.width):
            raise GridError(
                f"crop: window rows [{row0}, {row1}) cols [{col0}, {col1}) is empty or outside "
                f"a grid of shape {self.shape}"
            )
        cy, sy = math.cos(self.origin.yaw), math.sin(self.origin.yaw)
        lx, ly = col0 * self.resolution_m, row0 * self.resolution_m
        origin = Pose2D(self.origin.x + cy * lx - sy * ly, self.origin.y + sy * lx + cy * ly, self.origin.yaw)
        return OccupancyGrid(self.cells[row0:row1, col0:col1], self.resolution_m, origin)

    def crop_to_known(self, *, margin_cells: int = 0) -> OccupancyGrid:
        """Crop to the bounding box of the known cells plus ``margin_cells`` (clipped to the grid).

        Raises :class:`GridError` when no cell is known.
        """
        margin = check_int_at_least("margin_cells", margin_cells, 0)
        box = self.known_bbox()
        if box is None:
            raise GridError("crop_to_known: the grid has no known cell")
        r0, r1, c0, c1 = box
        return self.crop(
            max(0, r0 - margin), min(self.height, r1 + margin), max(0, c0 - margin), min(self.width, c1 + margin)
        )

    # ------------------------------------------------------------ conversions
    def to_model_image(self) -> NDArray[np.float32]:
        """[rows, cols] float32 image: 0 obstacle, 0.5 unknown, 1 free (no crop or resize)."""
        lut = np.zeros(len(Cell), np.float32)
        for state, value in MODEL_VALUE.items():
            lut[int(state)] = value
        return lut[self.cells]


def known_box_of(grid: Any, cells: NDArray[np.uint8]) -> tuple[int, int, int, int]:
    """``(row0, row1, col0, col1)`` (half-open) of the known cells of ``grid``, all 0 when none is
    known: an :class:`OccupancyGrid`'s kept box (worked out once per grid, so the model image and
    the map statistics share it), else the kernel's on ``cells``, ``grid`` checked as cells."""
    if isinstance(grid, OccupancyGrid):
        found = grid.known_bbox()
        return found if found is not None else (0, 0, 0, 0)
    from mapcomplete.grid._kernels import frozen_c, known_box  # numba: loaded at first use

    r0, r1, c0, c1 = known_box(frozen_c(cells, np.uint8), int(Cell.UNKNOWN))
    return int(r0), int(r1), int(c0), int(c1)
