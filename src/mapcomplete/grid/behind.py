"""What lies behind the frontiers of a partial map: the open unknown space within reach of them.

The pocket statistics of :mod:`mapcomplete.grid.stats` and the doorway statistics of
:mod:`mapcomplete.grid.doors` look at whole unknown components. On real floors those are often
joined, through the unseen walls, to the building's outside, or they are the unseen inside of a
thick wall: the size of a component says little about whether a room is still missing. These
statistics look only a short way behind every frontier:

* a **frontier** is an 8-connected group of frontier cells (the explorer's definition) at least
  ``min_frontier_m`` = 0.3 m long (shorter than the explorer's own 0.6 m minimum: a narrow gap
  the explorer ignores may still hide a room);
* the **open unknown** is the unknown space with strips thinner than 0.6 m removed, exactly as
  :mod:`mapcomplete.grid.doors` works it out (a morphological opening on blocks of about 0.1 m);
* the space **behind** the frontiers is the open unknown within ``reach_m`` = 1.5 m of a frontier,
  measured inside the open unknown (a geodesic distance, in 8-connected block steps: it never goes
  through a known cell or an unseen wall), starting from the open blocks within 0.2 m of a
  frontier; it falls into connected **spaces**, and a space is **outer** when it touches the
  known box's border (the building's outside may lie there), **inner** otherwise;
* the **far** space is the same within three times ``reach_m``.

A missing room shows as an inner space of a few m² behind a doorway; a wall the lidar grazed
leaves no open space behind its frontier (the unseen wall is thinner than the opening); the outside
behind a gap shows as an outer space. Every value is in metres or square metres or a count, the
same for the same building mapped at 0.05 m or 0.1 m (within a block's rounding). These nine values
extend ``map-v2`` into the side input ``map-v3`` (:data:`mapcomplete.grid.stats.STATS_INPUTS`).
"""

from __future__ import annotations

from dataclasses import astuple, dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from mapcomplete.grid.doors import OpenUnknown, blocks_max

__all__ = ["BehindStats", "BEHIND_STATS_NAMES", "NOTHING_BEHIND", "MIN_FRONTIER_M", "REACH_M", "NARROW_M",
           "behind_stats_of_open"]

#: Shortest frontier whose open space is measured, m.
MIN_FRONTIER_M = 0.3
#: How far behind a frontier the open unknown is counted, m (geodesic, in the open unknown).
REACH_M = 1.5
#: Reach of the ``far`` value, in multiples of :data:`REACH_M`.
FAR_FACTOR = 3
#: Distance from a frontier's cells within which an open block starts its space, m.
START_M = 0.2
#: A frontier shorter than this is narrow (the explorer's minimum frontier), m.
NARROW_M = 0.6
#: A space at least this large counts in the ``*_over_1m2`` values, m² (the label rule's β).
BIG_M2 = 1.0

_EIGHT = np.ones((3, 3), dtype=bool)


@dataclass(frozen=True)
class BehindStats:
    """The open unknown space behind the frontiers of one partial map (module docstring)."""

    behind_largest_m2: float
    """Largest space behind the frontiers."""
    behind_inner_largest_m2: float
    """Largest inner space (not touching the known box's border)."""
    behind_total_m2: float
    """All the space behind the frontiers."""
    behind_over_1m2: int
    """Number of spaces of at least 1 m²."""
    behind_inner_over_1m2: int
    """Number of inner spaces of at least 1 m²."""
    behind_depth_m: float
    """The largest space's area per metre of the frontiers that open onto it (how deep it is)."""
    narrow_onto_1m2: int
    """Narrow frontiers (0.3–0.6 m) that open onto a space of at least 1 m²."""
    behind_outer_largest_m2: float
    """Largest outer space (touching the known box's border)."""
    far_m2: float
    """Open unknown within three times the reach of a frontier."""

    def as_vector(self) -> NDArray[np.float32]:
        return np.asarray(astuple(self), dtype=np.float32)

    def to_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


#: Names of the statistics, in vector order.
BEHIND_STATS_NAMES: tuple[str, ...] = tuple(f.name for f in fields(BehindStats))

#: The statistics of a map with no open unknown behind a frontier (every value 0).
NOTHING_BEHIND = BehindStats(0.0, 0.0, 0.0, 0, 0, 0.0, 0, 0.0, 0.0)


def behind_stats_of_open(space: OpenUnknown, frontier_labels: NDArray[np.int32],
                         lengths_m: NDArray[np.float64]) -> BehindStats:
    """The statistics of one known box.

    ``space`` is the box's open unknown (:meth:`mapcomplete.grid.doors.OpenUnknown.of_box`),
    ``frontier_labels`` ``[rows, cols]`` of the box (frontier groups numbered from 1, 0 elsewhere),
    ``lengths_m[i]`` the length of group ``i + 1``. Called by
    :func:`mapcomplete.grid.stats.map_stats_vector` for ``map-v3``.
    """
    kept = np.flatnonzero(lengths_m >= MIN_FRONTIER_M) + 1
    if kept.size == 0:
        return NOTHING_BEHIND
    bm = space.block_m
    labels = space.padded(np.where(np.isin(frontier_labels, kept), frontier_labels, 0).astype(np.int32))
    k = max(1, int(round(START_M / bm)))
    near = ndimage.grey_dilation(blocks_max(labels, space.factor), size=(2 * k + 1, 2 * k + 1))
    seeds = (near > 0) & space.opened
    if not seeds.any():
        return NOTHING_BEHIND
    reach = max(1, int(round(REACH_M / bm)))
    band = ndimage.binary_dilation(seeds, structure=_EIGHT, iterations=reach, mask=space.opened)
    far = ndimage.binary_dilation(band, structure=_EIGHT, iterations=(FAR_FACTOR - 1) * reach, mask=space.opened)
    comp, n = ndimage.label(band, structure=_EIGHT)
    area = np.bincount(comp.ravel(), minlength=n + 1).astype(np.float64) * bm * bm
    area[0] = 0.0
    outer = space.touches_border(comp, n)
    inner = ~outer
    inner[0] = False
    # which frontier starts which space: (group, space) pairs of the seed blocks
    pairs = np.unique(np.stack([near[seeds], comp[seeds]]), axis=1)
    opening_m = np.zeros(n + 1)
    np.add.at(opening_m, pairs[1], lengths_m[pairs[0] - 1])
    big = int(np.argmax(area))
    narrow = lengths_m[pairs[0] - 1] < NARROW_M
    return BehindStats(
        behind_largest_m2=float(area[big]),
        behind_inner_largest_m2=float(area[inner].max()) if inner.any() else 0.0,
        behind_total_m2=float(area.sum()),
        behind_over_1m2=int(np.count_nonzero(area >= BIG_M2)),
        behind_inner_over_1m2=int(np.count_nonzero(area[inner] >= BIG_M2)),
        behind_depth_m=float(area[big] / max(opening_m[big], space.resolution_m)),
        narrow_onto_1m2=int(np.count_nonzero(narrow & (area[pairs[1]] >= BIG_M2))),
        behind_outer_largest_m2=float(area[outer].max()) if outer[1:].any() else 0.0,
        far_m2=float(np.count_nonzero(far)) * bm * bm,
    )
