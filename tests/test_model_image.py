"""The model image (crop to known, centre, pad with unknown, resize) on literal maps."""

from __future__ import annotations

import numpy as np
import pytest

from mapcomplete.errors import GridError
from mapcomplete.grid import OccupancyGrid
from mapcomplete.grid.image import map_to_model_image

U, F, O = 0, 1, 2  # Cell.UNKNOWN, FREE, OCCUPIED
H = 0.5


def test_crop_to_known_and_pad_the_short_side_with_unknown() -> None:
    cells = np.array([
        [U, U, U, U, U, U, U, U],
        [U, U, F, F, F, O, U, U],
        [U, U, F, O, F, F, U, U],
        [U, U, U, U, U, U, U, U],
        [U, U, U, U, U, U, U, U],
    ], np.uint8)
    image, tf = map_to_model_image(OccupancyGrid(cells, 0.05), size=4)
    # known box 2 x 4 -> square 4 x 4, one unknown row above and below (centred)
    np.testing.assert_array_equal(image, np.array([
        [H, H, H, H],
        [1, 1, 1, 0],
        [1, 0, 1, 1],
        [H, H, H, H],
    ], np.float32))
    assert (tf.row0, tf.col0, tf.side_cells, tf.size) == (0, 2, 4, 4)
    assert image.dtype == np.float32


def test_aspect_kept_when_enlarging_a_tall_map() -> None:
    cells = np.array([[F], [O]], np.uint8)  # 2 rows x 1 col: pad one unknown column on the right
    image, _ = map_to_model_image(cells, size=4)
    np.testing.assert_array_equal(image, np.array([
        [1, 1, H, H],
        [1, 1, H, H],
        [0, 0, H, H],
        [0, 0, H, H],
    ], np.float32))


def test_shrinking_keeps_three_values_and_thin_walls() -> None:
    cells = np.full((8, 8), F, np.uint8)
    cells[:, 3] = O  # a one-cell wall
    cells[6:, 6:] = U
    image, _ = map_to_model_image(cells, size=4)
    assert set(np.unique(image).tolist()) <= {0.0, 0.5, 1.0}
    np.testing.assert_array_equal(image[:, 1], np.zeros(4, np.float32))  # wall survives x2 shrink
    assert image[3, 3] == H and image[0, 0] == 1.0


def test_image_does_not_depend_on_where_the_map_sits_in_its_grid() -> None:
    rng = np.random.default_rng(3)
    patch = rng.integers(0, 3, (5, 7)).astype(np.uint8)
    patch[0, 0] = patch[-1, -1] = F
    a = np.zeros((20, 20), np.uint8)
    b = np.zeros((12, 30), np.uint8)
    a[2:7, 3:10] = patch
    b[6:11, 20:27] = patch
    np.testing.assert_array_equal(map_to_model_image(a, size=16)[0], map_to_model_image(b, size=16)[0])


def test_map_without_known_cell_is_an_error() -> None:
    with pytest.raises(GridError, match="no known cell"):
        map_to_model_image(OccupancyGrid.unknown((4, 4), 0.1), size=8)


def test_rotate_cells_quarter_and_half_turns_written_out() -> None:
    from mapcomplete.grid.image import rotate_cells

    a = np.array([[1, 1, 2], [0, 1, 0]], np.uint8)
    # counter-clockwise in the map frame (rows grow along +y): a clockwise turn on screen
    np.testing.assert_array_equal(rotate_cells(a, np.pi / 2), [[0, 1], [1, 1], [0, 2]])
    np.testing.assert_array_equal(rotate_cells(a, np.pi), [[0, 1, 0], [2, 1, 1]])
    np.testing.assert_array_equal(rotate_cells(a, 0.0), a)
    np.testing.assert_array_equal(rotate_cells(a, 2 * np.pi), a)


def test_rotate_cells_45_degrees_keeps_values_and_area() -> None:
    from mapcomplete.grid.image import rotate_cells

    sq = np.full((20, 20), 1, np.uint8)
    sq[0, :] = sq[-1, :] = sq[:, 0] = sq[:, -1] = 2  # walls around a free room
    r = rotate_cells(sq, np.pi / 4)
    assert r.shape == (29, 29)  # ceil(20 * sqrt 2)
    assert set(np.unique(r)) == {0, 1, 2}
    assert r[0, 0] == 0 and r[-1, -1] == 0  # the canvas corners come from outside: unknown
    assert abs(int(np.count_nonzero(r)) - 400) <= 4 * 20  # nearest cell: area kept up to the rim
    assert r[14, 14] == 1  # the middle stays free


def test_rotate_cells_bad_input() -> None:
    from mapcomplete.grid.image import rotate_cells

    with pytest.raises(GridError, match="finite"):
        rotate_cells(np.ones((3, 3), np.uint8), float("nan"))
    with pytest.raises(GridError):
        rotate_cells(np.ones((2, 3, 4), np.uint8), 0.1)
