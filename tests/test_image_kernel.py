"""The model image's resize kernel (``grid.image``) against its slow square-padded reference."""

from __future__ import annotations

import numpy as np
import pytest

from mapcomplete.grid import Cell, OccupancyGrid
from mapcomplete.grid.image import map_to_model_image
from reference_image import model_image as reference

F, O, U = int(Cell.FREE), int(Cell.OCCUPIED), int(Cell.UNKNOWN)


def _grid(rng: np.random.Generator, shape: tuple[int, int]) -> np.ndarray:
    """Rooms of free cells with walls, unknown regions and specks, inside an unknown margin."""
    cells = np.full(shape, U, np.uint8)
    h, w = shape
    for _ in range(int(rng.integers(1, 8))):
        r0, c0 = int(rng.integers(0, h)), int(rng.integers(0, w))
        rh, rw = int(rng.integers(1, max(2, h // 2))), int(rng.integers(1, max(2, w // 2)))
        cells[r0:r0 + rh, c0:c0 + rw] = O
        cells[r0 + 1:r0 + rh - 1, c0 + 1:c0 + rw - 1] = F
    specks = rng.random(shape) < rng.uniform(0.0, 0.1)
    cells[specks] = rng.choice(np.array([F, O, U], np.uint8), size=int(specks.sum()))
    if not (cells != U).any():
        cells[h // 2, w // 2] = F
    return cells


@pytest.mark.parametrize("seed", range(10))
def test_resize_equals_the_square_padded_reference(seed):
    rng = np.random.default_rng(seed)
    for _ in range(12):
        shape = (int(rng.integers(1, 300)), int(rng.integers(1, 300)))
        cells = _grid(rng, shape)
        for size in (16, 64, 128):
            for rule in ("obstacle", "open-frontier"):
                got, _ = map_to_model_image(OccupancyGrid(cells, 0.05), size=size, resize=rule)
                np.testing.assert_array_equal(got, reference(cells, size, rule == "open-frontier"))


def test_resize_edge_cases():
    # one known cell; a single row; a box wider than tall (padding above and below); a map whose
    # known cells touch every edge of the grid
    one = np.full((5, 5), U, np.uint8)
    one[2, 3] = F
    row = np.full((1, 400), F, np.uint8)
    row[0, ::7] = O
    wide = np.full((60, 500), U, np.uint8)
    wide[20:40, 10:490] = F
    wide[20, 10:490] = O
    wide[30:40, 200:260] = U
    full = np.full((200, 200), F, np.uint8)
    full[50:150, 50:150] = U
    for cells in (one, row, wide, full):
        for size in (4, 128):
            for rule in ("obstacle", "open-frontier"):
                got, _ = map_to_model_image(OccupancyGrid(cells, 0.1), size=size, resize=rule)
                np.testing.assert_array_equal(got, reference(cells, size, rule == "open-frontier"))
