"""Constants the kernels share: cell states and the bits of the planner's per-block flags.

numba compiles module globals into the kernels as constants, and its cache does not see
changes in other files: :mod:`~mapcomplete.sim.kernels._cache` keys every kernel's cache on
all the files of this package, so a change here recompiles them all.
"""

from __future__ import annotations

from mapcomplete.grid import Cell

__all__ = ["UNKNOWN", "FREE", "OCCUPIED", "FRONTIER_TILE", "BF_TRAV", "BF_ESCAPE", "BF_FREE", "BF_TARGET"]

UNKNOWN = int(Cell.UNKNOWN)
FREE = int(Cell.FREE)
OCCUPIED = int(Cell.OCCUPIED)

#: side of the tiles in which frontier cells are counted (grouping visits only tiles with some)
FRONTIER_TILE = 32

#: bits of the per-block flags kept next to the planner's block counts
BF_TRAV = 1  # blocks[0] == 0: traversable
BF_ESCAPE = 2  # blocks[1] == 0: usable near the start
BF_FREE = 4  # blocks[2] > 0: some FREE cell (recovery)
BF_TARGET = 8  # set only while a search runs: a frontier's traversable block
