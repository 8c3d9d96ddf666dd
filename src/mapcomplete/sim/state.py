"""Read-only views of an exploration run's state, shared by :class:`~mapcomplete.sim.explorer.ExplorationSim`.

A mixin: the attributes it reads are the simulator's own (set by its ``__init__`` and ``reset``);
nothing here changes them.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from mapcomplete.sim.frontiers import Frontier
from mapcomplete.sim.kernels.mapping import (
    ST_C0,
    ST_C1,
    ST_KNOWN,
    ST_KNOWN_TRUTH_FREE,
    ST_R0,
    ST_R1,
)

__all__ = ["SimState"]


class SimState:
    """Time, distance, coverage, frontiers, counters and the known box of a run (the pose, which
    needs the simulator's frame, is :class:`~mapcomplete.sim.explorer.ExplorationSim`'s own)."""

    _time_s: float
    _distance_m: float
    _stats: NDArray[np.int64]
    _n_truth_free: int
    _terminated: bool
    _fset: Any
    _cells: NDArray[np.uint8]
    _timing: dict[str, float]
    _time_budget: dict[str, float]
    _counters: dict[str, int]

    @property
    def time_s(self) -> float:
        return self._time_s

    @property
    def distance_m(self) -> float:
        return self._distance_m

    @property
    def area_fraction(self) -> float:
        return float(self._stats[ST_KNOWN_TRUTH_FREE]) / self._n_truth_free

    @property
    def terminated(self) -> bool:
        return self._terminated

    @property
    def frontiers(self) -> list[Frontier]:
        return self._fset.all()

    @property
    def n_frontiers(self) -> int:
        """Number of frontiers found at the latest goal selection (``len(frontiers)``)."""
        return len(self._fset)

    @property
    def cells(self) -> NDArray[np.uint8]:
        """The live partial-map cells (read-only view; it changes with every step)."""
        v: NDArray[np.uint8] = self._cells.view()
        v.setflags(write=False)
        return v

    @property
    def timing(self) -> dict[str, float]:
        """Wall seconds spent so far in scans (ray casting + map update), goal selections
        (frontiers + planning + strategy) and, within those, frontier extraction."""
        return dict(self._timing)

    @property
    def time_budget(self) -> dict[str, float]:
        """Simulated seconds spent driving, turning in place, paused (planning, recovery)
        and waiting at a reached goal for the next goal selection."""
        return dict(self._time_budget)

    @property
    def counters(self) -> dict[str, int]:
        """Numbers of scans, goal selections, blacklisted goals and collisions so far."""
        return dict(self._counters)

    @property
    def n_known(self) -> int:
        """Number of known (FREE or OCCUPIED) cells of the partial map; it never decreases."""
        return int(self._stats[ST_KNOWN])

    def known_box(self) -> tuple[int, int, int, int] | None:
        """(row0, row1, col0, col1), half-open: the bounding box of the known cells (every cell
        outside it is UNKNOWN), or None before any cell is known."""
        st = self._stats
        r0, r1, c0, c1 = int(st[ST_R0]), int(st[ST_R1]), int(st[ST_C0]), int(st[ST_C1])
        if r1 <= r0 or c1 <= c0:
            return None
        return (r0, r1, c0, c1)
