"""Snapshots of a run, kept compactly: the known box of the map only, two bits a cell.

A large building's run used to keep every snapshot as a full copy of the map (a byte a
cell, 7.2 MB for a 13,700 m² building, 123 of them at a snapshot every 120 s). Every cell
outside the known box of a simulator map is UNKNOWN, and a cell state fits in two bits, so
:class:`PackedCells` keeps the box alone, four cells a byte: at most a quarter of the full
copy, less early in a run. :attr:`Snapshot.grid` rebuilds the full
:class:`~mapcomplete.grid.OccupancyGrid` when asked (a few milliseconds for 7 million
cells; a grid still referenced elsewhere is returned again rather than rebuilt), and
:meth:`Snapshot.cells_window` writes any window of the map into a caller's buffer
without building the full map (what the data set build does).
"""

from __future__ import annotations

import weakref
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mapcomplete.errors import SimulationError
from mapcomplete.grid import OccupancyGrid, Pose2D
from mapcomplete.sim.kernels.packing import pack_box, unpack_window

__all__ = ["PackedCells", "Snapshot"]

#: (row0, row1, col0, col1), half-open
Box = tuple[int, int, int, int]


class PackedCells:
    """The cells of a map of ``shape``, two bits a cell, kept only inside ``box`` (every cell
    outside it is UNKNOWN). Immutable."""

    __slots__ = ("shape", "box", "data")

    shape: tuple[int, int]
    box: Box
    data: NDArray[np.uint8]

    def __init__(self, cells: NDArray[np.uint8], box: Box | None = None) -> None:
        """Pack ``cells`` (``[rows, cols]`` uint8 Cell values); ``box`` promises that every cell
        outside it is UNKNOWN (default: the whole map)."""
        arr = np.ascontiguousarray(cells, np.uint8)
        if arr.ndim != 2:
            raise SimulationError(f"PackedCells: expected [rows, cols] cells, got shape {arr.shape}")
        rows, cols = arr.shape
        r0, r1, c0, c1 = (0, rows, 0, cols) if box is None else (int(v) for v in box)
        if not (0 <= r0 <= r1 <= rows and 0 <= c0 <= c1 <= cols):
            raise SimulationError(f"PackedCells: box {box!r} is not inside the map {arr.shape}")
        self._init((int(rows), int(cols)), (r0, r1, c0, c1), pack_box(arr, r0, r1, c0, c1))

    @classmethod
    def from_part(cls, part: NDArray[np.uint8], r0: int, c0: int, shape: tuple[int, int]) -> PackedCells:
        """Pack ``part``, the cells of a map of ``shape`` from row ``r0``, column ``c0`` on (every
        cell outside it UNKNOWN)."""
        arr = np.ascontiguousarray(part, np.uint8)
        rows, cols = int(shape[0]), int(shape[1])
        if arr.ndim != 2 or not (0 <= r0 and 0 <= c0 and r0 + arr.shape[0] <= rows and c0 + arr.shape[1] <= cols):
            raise SimulationError(f"PackedCells.from_part: cells of shape {arr.shape} at ({r0}, {c0}) do not fit "
                                  f"a map of shape {(rows, cols)}")
        obj = object.__new__(cls)
        h, w = arr.shape
        obj._init((rows, cols), (int(r0), int(r0) + h, int(c0), int(c0) + w), pack_box(arr, 0, h, 0, w))
        return obj

    def _init(self, shape: tuple[int, int], box: Box, data: NDArray[np.uint8]) -> None:
        data.setflags(write=False)
        object.__setattr__(self, "shape", shape)
        object.__setattr__(self, "box", box)
        object.__setattr__(self, "data", data)

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"PackedCells is immutable (cannot set {name!r})")

    def __reduce__(self) -> tuple[Any, ...]:  # pickle / copy
        return (_packed_from_state, (self.shape, self.box, np.array(self.data)))

    @property
    def nbytes(self) -> int:
        return int(self.data.nbytes)

    def window(self, r0: int, r1: int, c0: int, c1: int, out: NDArray[np.uint8] | None = None) -> NDArray[np.uint8]:
        """The cells of rows ``r0:r1``, columns ``c0:c1`` (written into ``out`` when given: a
        C-contiguous uint8 array of that shape). The window may reach outside the map: those
        cells are UNKNOWN."""
        shape = (int(r1) - int(r0), int(c1) - int(c0))
        if shape[0] < 0 or shape[1] < 0:
            raise SimulationError(f"PackedCells.window: empty or inverted window {(r0, r1, c0, c1)}")
        if out is None:
            out = np.empty(shape, np.uint8)
        elif out.shape != shape or out.dtype != np.uint8 or not out.flags.c_contiguous or not out.flags.writeable:
            raise SimulationError(f"PackedCells.window: out must be a writable C-contiguous uint8 array of shape "
                                  f"{shape}, got {out.dtype} {out.shape}")
        b_r0, _, b_c0, b_c1 = self.box
        unpack_window(self.data, b_r0, b_c0, b_c1 - b_c0, int(r0), int(c0), out)
        return out

    def unpack(self) -> NDArray[np.uint8]:
        """The full ``[rows, cols]`` cells (a new array)."""
        return self.window(0, self.shape[0], 0, self.shape[1])


class Snapshot:
    """The state of a run at one moment (``grid`` in the frame of ``env.grid``). Immutable.

    ``Snapshot(time_s=, grid=, pose=, distance_m=, n_frontiers=, area_fraction=)`` keeps the
    grid given; :meth:`from_packed` (what the simulator's runs use) keeps packed cells and
    builds :attr:`grid` on demand.
    """

    __slots__ = ("time_s", "pose", "distance_m", "n_frontiers", "area_fraction", "_grid", "_packed",
                 "_resolution_m", "_origin", "_grid_ref")

    time_s: float
    pose: Pose2D
    distance_m: float
    n_frontiers: int
    area_fraction: float

    def __init__(self, time_s: float, grid: OccupancyGrid, pose: Pose2D, distance_m: float, n_frontiers: int,
                 area_fraction: float) -> None:
        if not isinstance(grid, OccupancyGrid):
            raise SimulationError(f"Snapshot: grid must be an OccupancyGrid, got {type(grid).__name__}")
        self._set(time_s, pose, distance_m, n_frontiers, area_fraction)
        object.__setattr__(self, "_grid", grid)
        object.__setattr__(self, "_packed", None)
        object.__setattr__(self, "_resolution_m", grid.resolution_m)
        object.__setattr__(self, "_origin", grid.origin)
        object.__setattr__(self, "_grid_ref", None)

    @classmethod
    def from_packed(cls, *, time_s: float, cells: PackedCells, resolution_m: float, origin: Pose2D, pose: Pose2D,
                    distance_m: float, n_frontiers: int, area_fraction: float) -> Snapshot:
        """A snapshot holding ``cells`` packed (its grid has ``resolution_m`` and ``origin``)."""
        obj = object.__new__(cls)
        obj._set(time_s, pose, distance_m, n_frontiers, area_fraction)
        object.__setattr__(obj, "_grid", None)
        object.__setattr__(obj, "_packed", cells)
        object.__setattr__(obj, "_resolution_m", float(resolution_m))
        object.__setattr__(obj, "_origin", origin)
        object.__setattr__(obj, "_grid_ref", None)
        return obj

    def _set(self, time_s: float, pose: Pose2D, distance_m: float, n_frontiers: int, area_fraction: float) -> None:
        object.__setattr__(self, "time_s", time_s)
        object.__setattr__(self, "pose", pose)
        object.__setattr__(self, "distance_m", distance_m)
        object.__setattr__(self, "n_frontiers", n_frontiers)
        object.__setattr__(self, "area_fraction", area_fraction)

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"Snapshot is immutable (cannot set {name!r}); use replace()")

    def __reduce__(self) -> tuple[Any, ...]:  # pickle / copy (the grid rebuilt on demand is not kept)
        fields = (self.time_s, self.pose, self.distance_m, self.n_frontiers, self.area_fraction)
        if self._packed is None:
            return (_snapshot_from_grid, (*fields, self._grid))
        return (_snapshot_from_packed, (*fields, self._packed, self._resolution_m, self._origin))

    def __repr__(self) -> str:
        return (f"Snapshot(time_s={self.time_s!r}, shape={self.shape}, pose={self.pose!r}, "
                f"distance_m={self.distance_m!r}, n_frontiers={self.n_frontiers!r}, "
                f"area_fraction={self.area_fraction!r})")

    # ------------------------------------------------------------------ the map
    @property
    def shape(self) -> tuple[int, int]:
        """[rows, cols] of the map."""
        return self._packed.shape if self._packed is not None else self._grid.shape

    @property
    def resolution_m(self) -> float:
        """Cell side of the map, metres."""
        return self._resolution_m  # type: ignore[no-any-return]

    @property
    def origin(self) -> Pose2D:
        """World pose of the corner of cell (0, 0) of the map."""
        return self._origin  # type: ignore[no-any-return]

    @property
    def grid(self) -> OccupancyGrid:
        """The partial map (built from the packed cells on demand; not kept by the snapshot)."""
        if self._grid is not None:
            return self._grid  # type: ignore[no-any-return]
        ref = self._grid_ref
        grid = ref() if ref is not None else None
        if grid is None:
            grid = OccupancyGrid._trusted(self._packed.unpack(), self._resolution_m, self._origin)
            object.__setattr__(self, "_grid_ref", weakref.ref(grid))
        return grid

    @property
    def packed(self) -> PackedCells | None:
        """The packed cells, or None for a snapshot made from a grid."""
        return self._packed  # type: ignore[no-any-return]

    @property
    def known_box(self) -> Box | None:
        """A box outside which every cell is UNKNOWN (the packed box; for a grid, its known
        bounding box), or None when no cell is known."""
        if self._packed is not None:
            r0, r1, c0, c1 = self._packed.box
            return None if r1 <= r0 or c1 <= c0 else (r0, r1, c0, c1)
        return self._grid.known_bbox()  # type: ignore[no-any-return]

    def cells_window(self, r0: int, r1: int, c0: int, c1: int,
                     out: NDArray[np.uint8] | None = None) -> NDArray[np.uint8]:
        """The cells of rows ``r0:r1``, columns ``c0:c1`` of the map (into ``out`` when given),
        without building the full grid."""
        if self._packed is not None:
            return self._packed.window(r0, r1, c0, c1, out)  # type: ignore[no-any-return]
        rows, cols = self._grid.shape
        if not (0 <= r0 <= r1 <= rows and 0 <= c0 <= c1 <= cols):
            raise SimulationError(f"Snapshot.cells_window: {(r0, r1, c0, c1)} is not inside the map {(rows, cols)}")
        part = self._grid.cells[r0:r1, c0:c1]
        if out is None:
            return np.array(part, np.uint8)
        out[...] = part
        return out

    @property
    def nbytes(self) -> int:
        """Bytes of map this snapshot holds."""
        return self._packed.nbytes if self._packed is not None else int(self._grid.cells.nbytes)

    def replace(self, **changes: Any) -> Snapshot:
        """A copy with some of ``time_s, pose, distance_m, n_frontiers, area_fraction`` (or
        ``grid``) changed; the map is shared, not copied."""
        allowed = {"time_s", "pose", "distance_m", "n_frontiers", "area_fraction", "grid"}
        bad = sorted(set(changes) - allowed)
        if bad:
            raise SimulationError(f"Snapshot.replace: unknown field(s) {', '.join(bad)}")
        values = {k: changes.get(k, getattr(self, k)) for k in ("time_s", "pose", "distance_m", "n_frontiers",
                                                                 "area_fraction")}
        if "grid" in changes or self._packed is None:
            return Snapshot(grid=changes.get("grid", self._grid), **values)
        return Snapshot.from_packed(cells=self._packed, resolution_m=self._resolution_m, origin=self._origin,
                                    **values)


def _packed_from_state(shape: tuple[int, int], box: Box, data: NDArray[np.uint8]) -> PackedCells:
    obj = object.__new__(PackedCells)
    obj._init(tuple(shape), tuple(box), np.ascontiguousarray(data, np.uint8))  # type: ignore[arg-type]
    return obj


def _snapshot_from_grid(time_s: float, pose: Pose2D, distance_m: float, n_frontiers: int, area_fraction: float,
                        grid: OccupancyGrid) -> Snapshot:
    return Snapshot(time_s=time_s, grid=grid, pose=pose, distance_m=distance_m, n_frontiers=n_frontiers,
                    area_fraction=area_fraction)


def _snapshot_from_packed(time_s: float, pose: Pose2D, distance_m: float, n_frontiers: int, area_fraction: float,
                          cells: PackedCells, resolution_m: float, origin: Pose2D) -> Snapshot:
    return Snapshot.from_packed(time_s=time_s, cells=cells, resolution_m=resolution_m, origin=origin, pose=pose,
                                distance_m=distance_m, n_frontiers=n_frontiers, area_fraction=area_fraction)
