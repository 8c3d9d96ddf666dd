"""The simulator's cell-change log (:meth:`ExplorationSim.start_change_log`).

:func:`~mapcomplete.sim.kernels.mapping.scan_update` appends one int64 entry per cell change,
``(row * cols + col) << 2 | old state`` (:func:`log_entry_cell`, :func:`log_entry_old`), from
``stats[ST_LOGGED]`` on, in the order the changes happen.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from mapcomplete.sim.kernels.mapping import ST_LOGGED

__all__ = ["ChangeLog", "log_entry_cell", "log_entry_old"]


class ChangeLog:
    """The array the scans log into, and what they logged since the previous :meth:`take`.

    :func:`~mapcomplete.sim.kernels.mapping.scan_update` checks the room it may need before it
    changes anything and returns False when it is short: then :meth:`grow` and scan again.
    """

    def __init__(self, n_beams: int, max_range_cells: float) -> None:
        # two scans' worth of beams crossing their whole range: rarely grown
        self.buf: NDArray[np.int64] = np.empty(2 * int(n_beams) * (2 * int(math.ceil(max_range_cells)) + 4), np.int64)

    def grow(self, stats: NDArray[np.int64]) -> NDArray[np.int64]:
        """Double the array, keeping the entries logged so far; returns it."""
        used = int(stats[ST_LOGGED])
        grown = np.empty(2 * self.buf.shape[0], np.int64)
        grown[:used] = self.buf[:used]
        self.buf = grown
        return grown

    def take(self, stats: NDArray[np.int64]) -> NDArray[np.int64]:
        """A copy of the entries logged since the previous call; the log is emptied."""
        n = int(stats[ST_LOGGED])
        stats[ST_LOGGED] = 0
        return self.buf[:n].copy()


def log_entry_cell(entries: NDArray[np.int64]) -> NDArray[np.int64]:
    """The flat cell index (``row * cols + col``) of change-log entries."""
    return entries >> 2


def log_entry_old(entries: NDArray[np.int64]) -> NDArray[np.int64]:
    """The state each cell had before the change of its entry (a :class:`~mapcomplete.grid.Cell` value)."""
    return entries & 3
