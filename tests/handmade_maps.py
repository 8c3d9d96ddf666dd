"""Small hand-made maps shared by the tests (imported by name, like ``blocked_imports``)."""

from __future__ import annotations

import numpy as np

from mapcomplete.grid import Cell


def walled_room(rows: int, cols: int) -> tuple[np.ndarray, np.ndarray]:
    """A walled rectangle: the truth's free interior ((rows-2) x (cols-2) cells, bool) and a
    partial map ([rows, cols] Cell values) that knows all of it."""
    full = np.full((rows, cols), int(Cell.OCCUPIED), np.uint8)
    full[1:-1, 1:-1] = int(Cell.FREE)
    return full == int(Cell.FREE), full.copy()
