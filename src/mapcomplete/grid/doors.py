"""Doorway statistics of a partial map: frontiers that open onto a wide unknown space.

A room the robot has not seen shows in its map as a doorway-sized frontier with a wide unknown
space behind it. The frontier statistics of :mod:`mapcomplete.grid.stats` cannot tell that from
the specks a lidar leaves along a wall it grazed (unseen wall cells: a thin unknown strip, the
unknown outside of the building behind it), and the unknown pockets of ``map-v1`` are often
joined to the outside through such gaps. These statistics look behind each frontier instead:

* a **door** is a frontier (an 8-connected group of frontier cells, the explorer's definition)
  at least ``door_min_m`` = 0.6 m long;
* the **open unknown** is the morphological opening of the unknown cells by a square of
  half-side ``open_r_m`` = 0.3 m, worked out on blocks of about 0.1 m (a block is unknown when
  all its cells are): unknown strips thinner than 0.6 m (unseen walls, gaps between wall
  specks) drop out, rooms and the outside stay;
* a door **opens onto** a component of the open unknown of at least 1 m² (the label rule's
  β) that comes within ``reach_m`` = 0.1 m of one of its cells' unknown neighbours (plus one
  block);
* a **door pocket** is such a component that does not touch the known box's border (the
  building's outside does): an unseen room, in the commonest case.

Every value is in metres or square metres or a count of frontiers or pockets, the same for
the same building mapped at 0.05 m or 0.1 m (tested on a map and its 2× upsampled copy, within
a block's rounding). These five values extend ``map-v1`` into the side input ``map-v2``
(:data:`mapcomplete.grid.stats.STATS_INPUTS`).
"""

from __future__ import annotations

from dataclasses import astuple, dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mapcomplete.errors import GridError
from mapcomplete.grid._kernels import door_pairs, frozen_c, label4, open_unknown_blocks
from mapcomplete.grid.cells import Cell

__all__ = ["DoorStats", "DOOR_STATS_NAMES", "NO_DOORS", "DOOR_MIN_M", "OPEN_R_M", "REACH_M", "OpenUnknown",
           "blocks_max", "door_stats_of_box", "door_stats_of_open"]

#: Shortest frontier counted as a door, m.
DOOR_MIN_M = 0.6
#: Half-side of the square that opens the unknown space, m (strips thinner than twice this drop out).
OPEN_R_M = 0.3
#: How far behind a door's unknown neighbours an open component may start, m.
REACH_M = 0.1
#: Block side the opening is worked out on, m (the map's cells are merged to about this).
BLOCK_M = 0.1
#: Smallest open component a door may open onto, m² (the label rule's β).
MIN_OPEN_M2 = 1.0


@dataclass(frozen=True)
class DoorStats:
    """Doorway statistics of one partial map (see the module docstring)."""

    open_door_m: float
    """Total length of the doors that open onto a wide unknown space."""
    open_doors: int
    """Number of such doors."""
    longest_open_door_m: float
    largest_door_pocket_m2: float
    """Largest wide unknown space behind a door that does not touch the known box's border."""
    door_pockets_over_1m2: int
    """Number of such spaces of at least 1 m²."""

    def as_vector(self) -> NDArray[np.float32]:
        return np.asarray(astuple(self), dtype=np.float32)

    def to_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


#: Names of the doorway statistics, in vector order.
DOOR_STATS_NAMES: tuple[str, ...] = tuple(f.name for f in fields(DoorStats))

#: The doorway statistics of a map without a door (every value 0).
NO_DOORS = DoorStats(0.0, 0, 0.0, 0.0, 0)


def blocks_max(labels: NDArray[np.int32], f: int) -> NDArray[np.int32]:
    """``[H/f, W/f]``: the largest label in each f × f block."""
    out: NDArray[np.int32] = labels[0::f, 0::f].copy()
    for i in range(f):
        for j in range(f):
            if i or j:
                np.maximum(out, labels[i::f, j::f], out=out)
    return out


@dataclass(frozen=True, eq=False)
class OpenUnknown:
    """The open unknown space of one known box, on blocks (module docstring), with the frame it
    is worked out in: the box with a margin of unknown space around it, cut to whole blocks.

    Shared by the doorway statistics and :mod:`mapcomplete.grid.behind`, so a map's opening is
    worked out once. Build it with :meth:`of_box`.
    """

    opened: NDArray[np.bool_]  # [H/f, W/f] bool: open unknown blocks
    factor: int  # cells per block side
    block_m: float  # block side, m
    pad: int  # cells of unknown margin around the box
    box_shape: tuple[int, int]
    padded_shape: tuple[int, int]
    resolution_m: float

    @classmethod
    def of_box(cls, unknown: NDArray[np.bool_], resolution_m: float) -> OpenUnknown:
        """``unknown`` ``[rows, cols]`` of the known box; everything outside it counts as unknown
        (the grid's edge too), so a map cropped to its known cells and the same map with an
        unknown margin give the same space."""
        return cls._of(frozen_c(unknown, np.bool_).view(np.uint8), 1, resolution_m)

    @classmethod
    def of_cells(cls, box: NDArray[np.uint8], resolution_m: float) -> OpenUnknown:
        """:meth:`of_box` of the known box's cells ``[rows, cols]`` (:class:`~mapcomplete.grid.cells.Cell`
        codes), without building the unknown mask first."""
        return cls._of(frozen_c(box, np.uint8), int(Cell.UNKNOWN), resolution_m)

    @classmethod
    def _of(cls, cells: NDArray[np.uint8], unknown: int, resolution_m: float) -> OpenUnknown:
        res = float(resolution_m)
        f = max(1, int(round(BLOCK_M / res)))
        block_m = res * f
        rc = max(1, int(round(OPEN_R_M / block_m)))
        pad = f * (rc + 3)
        h, w = cells.shape
        hh, ww = h + 2 * pad, w + 2 * pad
        hh += (-hh) % f
        ww += (-ww) % f
        opened = open_unknown_blocks(cells, unknown, f, pad, hh, ww, rc)
        return cls(opened, f, block_m, pad, (h, w), (hh, ww), res)

    def padded(self, box_values: NDArray[np.int32]) -> NDArray[np.int32]:
        """``box_values`` ``[rows, cols]`` of the box placed in the padded frame (0 in the margin)."""
        out = np.zeros(self.padded_shape, dtype=np.int32)
        h, w = self.box_shape
        out[self.pad:self.pad + h, self.pad:self.pad + w] = box_values
        return out

    def touches_border(self, comp: NDArray[np.int32], n: int) -> NDArray[np.bool_]:
        """``[n + 1]``: True for the components of ``comp`` (labels of block-grid components,
        0 background) on the box's edge blocks or beyond them (the outside); False for 0."""
        f, pad = self.factor, self.pad
        h, w = self.box_shape
        first, last_r, last_c = pad // f, (pad + h - 1) // f, (pad + w - 1) // f
        outer = np.zeros(n + 1, dtype=bool)
        for edge in (comp[:first + 1], comp[last_r:], comp[:, :first + 1], comp[:, last_c:]):
            outer[edge.ravel()] = True
        outer[0] = False
        return outer


def door_stats_of_box(unknown: NDArray[np.bool_], frontier_labels: NDArray[np.int32],
                      lengths_m: NDArray[np.float64], resolution_m: float) -> DoorStats:
    """The doorway statistics of one known box.

    ``unknown`` and ``frontier_labels`` are ``[rows, cols]`` of the known box (frontier groups
    numbered from 1, 0 elsewhere), ``lengths_m[i]`` the length of group ``i + 1``. Everything
    outside the box counts as unknown space here, the grid's edge too: a map cropped to its
    known cells and the same map with an unknown margin give the same values.
    """
    if not np.any(lengths_m >= DOOR_MIN_M):
        return NO_DOORS
    return door_stats_of_open(OpenUnknown.of_box(unknown, resolution_m), frontier_labels, lengths_m)


def door_stats_of_open(space: OpenUnknown, frontier_labels: NDArray[np.int32],
                       lengths_m: NDArray[np.float64], *,
                       frontier_cells: NDArray[np.int64] | None = None) -> DoorStats:
    """:func:`door_stats_of_box` on the box's already worked-out open unknown ``space``. Called by
    :func:`mapcomplete.grid.stats.map_stats_vector`, which passes ``frontier_cells`` (the
    frontier cells' flat indices into the box, ``np.flatnonzero(frontier_labels)``) from its
    frontier pass; without them they are found here."""
    doors = np.flatnonzero(lengths_m >= DOOR_MIN_M) + 1
    if doors.size == 0:
        return NO_DOORS
    opened, f, block_m = space.opened, space.factor, space.block_m
    comp, n = label4(frozen_c(opened, np.bool_))
    if n == 0:
        return NO_DOORS
    sizes = np.bincount(comp.ravel(), minlength=n + 1).astype(np.float64) * block_m * block_m
    outer = space.touches_border(comp, n)
    k = 1 + max(0, int(round(REACH_M / block_m)))
    is_door = np.zeros(lengths_m.size + 1, dtype=bool)
    is_door[doors] = True
    # the frame's margin (rc + 3 >= 4 blocks, k <= 2 at any resolution) holds no label, so what
    # lies beyond the frame's edge never reaches a block: no edge rule to choose
    if frontier_cells is None:
        cells = np.flatnonzero(frontier_labels)
    else:
        cells = np.asarray(frontier_cells)
        if cells.ndim != 1 or not np.issubdtype(cells.dtype, np.integer):
            raise GridError(f"frontier_cells: expected a 1-D integer array, got shape {cells.shape}, dtype {cells.dtype}")
        if cells.size and (int(cells.min()) < 0 or int(cells.max()) >= frontier_labels.size):
            raise GridError(f"frontier_cells: flat indices must lie in [0, {frontier_labels.size}) of the "
                            f"{frontier_labels.shape} labels, got [{int(cells.min())}, {int(cells.max())}]")
    pairs = door_pairs(frozen_c(cells, np.int64), frozen_c(frontier_labels, np.int32), frozen_c(is_door, np.bool_),
                       f, space.pad, k, frozen_c(opened, np.bool_), frozen_c(comp, np.int32))
    if pairs.shape[1] == 0:
        return NO_DOORS
    # the (door, component) pairs that touch, kept where the component is wide; doors and
    # pockets as flags over their labels, so both come out in increasing label order
    door_of, comp_of = pairs[0], pairs[1]
    wide = sizes[comp_of] >= MIN_OPEN_M2
    if not wide.any():
        return NO_DOORS
    door_of, comp_of = door_of[wide], comp_of[wide]
    flags = np.zeros(lengths_m.size + 1, dtype=bool)
    flags[door_of] = True
    open_doors = np.flatnonzero(flags)
    door_len = lengths_m[open_doors - 1]
    flags = np.zeros(n + 1, dtype=bool)
    flags[comp_of[~outer[comp_of]]] = True
    pocket_m2 = sizes[np.flatnonzero(flags)]
    return DoorStats(
        open_door_m=float(door_len.sum()),
        open_doors=int(open_doors.size),
        longest_open_door_m=float(door_len.max()),
        largest_door_pocket_m2=float(pocket_m2.max()) if pocket_m2.size else 0.0,
        door_pockets_over_1m2=int(np.count_nonzero(pocket_m2 >= MIN_OPEN_M2)),
    )
