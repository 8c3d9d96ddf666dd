"""The buffer of the simulator's cell-change log (:meth:`ExplorationSim.start_change_log`).

:func:`~mapcomplete.sim.kernels.mapping.scan_update` appends one int64 entry per cell change,
``(row * cols + col) << 2 | old state``, from ``stats[ST_LOGGED]`` on; this keeps the array it
writes into large enough for the next scan and hands out what was logged.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from mapcomplete.sim.kernels.mapping import ST_LOGGED

__all__ = ["ChangeLog", "log_entry_cell", "log_entry_old"]


class ChangeLog:
    """Room for the entries of the scans between two :meth:`take` calls.

    A beam changes at most the cells it crosses: fewer than ``2 * range + 4`` (range in cells)
    and than ``rows + cols + 2``; ``n_beams`` times that is what one scan may add.
    """

    def __init__(self, shape: tuple[int, int], n_beams: int, max_range_cells: float) -> None:
        self._grid_bound = int(shape[0]) + int(shape[1]) + 2
        self._n_beams = int(n_beams)
        self._max_range_cells = float(max_range_cells)
        self._buf: NDArray[np.int64] = np.empty(2 * self.room(0.0), np.int64)

    def room(self, noise_max_cells: float) -> int:
        """Entries one scan may add when no range is longer than max range + ``noise_max_cells``."""
        reach = self._max_range_cells + max(noise_max_cells, 0.0)
        return self._n_beams * min(self._grid_bound, 2 * int(math.ceil(reach)) + 4)

    def for_scan(self, stats: NDArray[np.int64], noise_max_cells: float) -> NDArray[np.int64]:
        """The array the next scan logs into (grown, its entries kept, when it could fill up)."""
        used = int(stats[ST_LOGGED])
        need = used + self.room(noise_max_cells)
        if need > self._buf.shape[0]:
            grown = np.empty(max(2 * self._buf.shape[0], need), np.int64)
            grown[:used] = self._buf[:used]
            self._buf = grown
        return self._buf

    def take(self, stats: NDArray[np.int64]) -> NDArray[np.int64]:
        """A copy of the entries logged since the previous call; the log is emptied."""
        n = int(stats[ST_LOGGED])
        stats[ST_LOGGED] = 0
        return self._buf[:n].copy()


def log_entry_cell(entries: NDArray[np.int64]) -> NDArray[np.int64]:
    """The flat cell index (``row * cols + col``) of change-log entries."""
    return entries >> 2


def log_entry_old(entries: NDArray[np.int64]) -> NDArray[np.int64]:
    """The state each cell had before the change of its entry (a :class:`~mapcomplete.grid.Cell` value)."""
    return entries & 3
