"""The three states of an occupancy-grid cell."""

from __future__ import annotations

from enum import IntEnum

import numpy as np

__all__ = ["Cell", "CELL_DTYPE", "MODEL_VALUE"]


class Cell(IntEnum):
    """State of one grid cell. Stored as ``uint8`` so that ``np.zeros`` is all unknown."""

    UNKNOWN = 0
    FREE = 1
    OCCUPIED = 2


#: dtype of every ``cells`` array in mapcomplete.
CELL_DTYPE = np.dtype(np.uint8)

#: Pixel value of each cell state in the model image of the reference method.
MODEL_VALUE: dict[Cell, float] = {Cell.OCCUPIED: 0.0, Cell.UNKNOWN: 0.5, Cell.FREE: 1.0}
