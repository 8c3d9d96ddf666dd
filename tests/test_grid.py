from __future__ import annotations

import math

import numpy as np
import pytest

from mapcomplete.errors import GridError
from mapcomplete.grid import Cell, OccupancyGrid, Pose2D, from_ros_data, to_ros_data
from mapcomplete.grid.image import image_to_grid_cells, map_to_model_image

U, F, O = int(Cell.UNKNOWN), int(Cell.FREE), int(Cell.OCCUPIED)


def small() -> OccupancyGrid:
    cells = np.array(
        [
            [U, U, U, U],
            [U, O, O, U],
            [U, F, F, U],
        ],
        np.uint8,
    )
    return OccupancyGrid(cells, 0.5, Pose2D(1.0, 2.0, 0.0))


def test_areas_and_extent() -> None:
    g = small()
    assert g.shape == (3, 4)
    assert (g.width, g.height) == (4, 3)
    assert g.extent_m == (2.0, 1.5)
    assert g.free_m2 == pytest.approx(0.5)
    assert g.occupied_m2 == pytest.approx(0.5)
    assert g.unknown_m2 == pytest.approx(2.0)


def test_known_box_and_counts_written_out() -> None:
    g = small()
    assert g.known_bbox() == (1, 3, 1, 3)
    assert (g.count(Cell.FREE), g.count(Cell.OCCUPIED), g.count(Cell.UNKNOWN)) == (2, 2, 8)
    assert g.known_bbox() == (1, 3, 1, 3)  # the second call reads the kept summary
    one = OccupancyGrid(np.array([[U, U, U], [U, U, O]], np.uint8), 0.1)
    assert one.known_bbox() == (1, 2, 2, 3)
    assert (one.count(Cell.FREE), one.count(Cell.OCCUPIED), one.count(Cell.UNKNOWN)) == (0, 1, 5)
    none = OccupancyGrid.unknown((4, 5), 0.1)
    assert none.known_bbox() is None
    assert (none.count(Cell.FREE), none.count(Cell.OCCUPIED), none.count(Cell.UNKNOWN)) == (0, 0, 20)
    full = OccupancyGrid(np.full((2, 3), F, np.uint8), 0.1)
    assert full.known_bbox() == (0, 2, 0, 3) and full.count(Cell.FREE) == 6


def test_known_box_and_counts_match_numpy() -> None:
    import pickle

    rng = np.random.default_rng(11)
    for _ in range(60):
        h, w = (int(v) for v in rng.integers(1, 40, 2))
        cells = rng.choice(np.array([U, F, O], np.uint8), size=(h, w), p=rng.dirichlet([4, 1, 1]))
        if rng.random() < 0.3:
            cells[:, : int(rng.integers(0, w + 1))] = U
        g = OccupancyGrid(cells, 0.05)
        known = cells != U
        rows, cols = np.flatnonzero(known.any(axis=1)), np.flatnonzero(known.any(axis=0))
        want = None if rows.size == 0 else (int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1)
        copy = pickle.loads(pickle.dumps(g))  # the kept summary travels with the grid, and stays true
        trusted = OccupancyGrid._trusted(cells, 0.05, Pose2D())
        for grid in (g, copy, trusted):
            assert grid.known_bbox() == want
            for state in Cell:
                assert grid.count(state) == int(np.count_nonzero(cells == int(state)))


def test_cells_are_read_only_copy() -> None:
    cells = np.zeros((2, 2), np.uint8)
    g = OccupancyGrid(cells, 0.1)
    cells[0, 0] = F
    assert g.cells[0, 0] == U
    with pytest.raises(ValueError):
        g.cells[0, 0] = F


@pytest.mark.parametrize(
    ("cells", "msg"),
    [
        (np.zeros((2, 2, 2), np.uint8), "expected a 2-D array, got shape (2, 2, 2)"),
        (np.zeros((0, 3), np.uint8), "non-empty"),
        (np.full((2, 2), 7, np.uint8), "not Cell values"),
        (np.zeros((2, 2), np.float32), "dtype float32"),
    ],
)
def test_bad_cells(cells: np.ndarray, msg: str) -> None:
    with pytest.raises(GridError, match=msg.replace("(", r"\(").replace(")", r"\)")):
        OccupancyGrid(cells, 0.05)


@pytest.mark.parametrize("res", [0.0, -1.0, math.nan, math.inf, "a", True])
def test_bad_resolution(res: object) -> None:
    with pytest.raises(GridError, match="resolution_m"):
        OccupancyGrid(np.zeros((2, 2), np.uint8), res)  # type: ignore[arg-type]


def test_cell_world_round_trip_with_yaw() -> None:
    g = OccupancyGrid(np.zeros((10, 20), np.uint8), 0.1, Pose2D(3.0, -1.0, math.pi / 2))
    x, y = g.cell_to_world(0, 0)
    # yaw 90 deg: +col goes along world +y, +row along world -x
    assert (float(x), float(y)) == pytest.approx((3.0 - 0.05, -1.0 + 0.05))
    rows, cols = np.array([0, 3, 9]), np.array([0, 7, 19])
    xs, ys = g.cell_to_world(rows, cols)
    r2, c2 = g.world_to_cell(xs, ys)
    assert r2.tolist() == rows.tolist() and c2.tolist() == cols.tolist()


def test_crop_to_known_moves_origin() -> None:
    g = small().crop_to_known()
    assert g.shape == (2, 2)
    assert g.origin == Pose2D(1.5, 2.5, 0.0)
    assert g.cells.tolist() == [[O, O], [F, F]]
    assert small().crop_to_known(margin_cells=5).shape == (3, 4)


def test_crop_all_unknown_raises() -> None:
    with pytest.raises(GridError, match="no known cell"):
        OccupancyGrid.unknown((3, 3), 0.1).crop_to_known()


def test_model_image_values() -> None:
    assert small().to_model_image().tolist() == [
        [0.5, 0.5, 0.5, 0.5],
        [0.5, 0.0, 0.0, 0.5],
        [0.5, 1.0, 1.0, 0.5],
    ]


def test_ros_data_round_trip() -> None:
    g = small()
    data = to_ros_data(g)
    assert data.dtype == np.int8
    assert data.tolist() == [-1, -1, -1, -1, -1, 100, 100, -1, -1, 0, 0, -1]
    back = from_ros_data(data, width=4, height=3, resolution_m=0.5, origin=(1.0, 2.0, 0.0))
    assert back == g


def test_ros_thresholds() -> None:
    g = from_ros_data([0, 25, 26, 64, 65, 100, -1, 10], width=4, height=2, resolution_m=1.0)
    assert g.cells.tolist() == [[F, F, U, U], [O, O, U, F]]
    with pytest.raises(GridError, match="-1..100"):
        from_ros_data([101], width=1, height=1, resolution_m=1.0)
    with pytest.raises(GridError, match="expected width"):
        from_ros_data([0, 0, 0], width=2, height=2, resolution_m=1.0)


def test_map_to_model_image_crop_pad_aspect() -> None:
    cells = np.zeros((6, 8), np.uint8)
    cells[1:3, 2:6] = F  # 2 x 4 known block
    cells[1, 2] = O
    image, t = map_to_model_image(cells, size=4)
    # square side 4 cells, block centred vertically: one unknown row above and below
    assert (t.row0, t.col0, t.side_cells, t.size) == (0, 2, 4, 4)
    assert image.tolist() == [
        [0.5, 0.5, 0.5, 0.5],
        [0.0, 1.0, 1.0, 1.0],
        [1.0, 1.0, 1.0, 1.0],
        [0.5, 0.5, 0.5, 0.5],
    ]


def test_map_to_model_image_downsample_keeps_walls() -> None:
    cells = np.full((8, 8), F, np.uint8)
    cells[:, 3] = O  # a one-cell wall survives a 4x downsample
    image, _ = map_to_model_image(cells, size=2)
    assert image.tolist() == [[0.0, 1.0], [0.0, 1.0]]
    assert set(np.unique(map_to_model_image(np.random.default_rng(0).integers(0, 3, (37, 23)), size=16)[0])) <= {
        0.0,
        0.5,
        1.0,
    }


def test_map_to_model_image_all_unknown() -> None:
    with pytest.raises(GridError, match="no known cell"):
        map_to_model_image(np.zeros((4, 4), np.uint8), size=8)


def test_image_to_grid_cells_undoes_transform() -> None:
    cells = np.zeros((6, 10), np.uint8)
    cells[2:4, 3:7] = F
    image, t = map_to_model_image(cells, size=8)
    heat = np.zeros((8, 8), np.float32)
    heat[:, :4] = 1.0  # left half of the image
    back = image_to_grid_cells(heat, t, cells.shape)
    assert back.shape == (6, 10)
    assert back[3, 3] == 1.0 and back[3, 4] == 1.0 and back[3, 5] == 0.0 and back[3, 6] == 0.0
    assert back[0, 0] == 0.0  # outside the model image
