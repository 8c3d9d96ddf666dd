"""Small enclosed unknown components and filling them (mapcomplete.grid.despeckle)."""

from __future__ import annotations

import numpy as np
import pytest

from mapcomplete.dataset.labels import label_snapshot
from mapcomplete.errors import GridError
from mapcomplete.grid import Cell, OccupancyGrid
from mapcomplete.grid.despeckle import enclosed_unknown, fill_enclosed_unknown

F, O, U = int(Cell.FREE), int(Cell.OCCUPIED), int(Cell.UNKNOWN)


def _grid(rows: list[list[int]], res: float = 0.1) -> OccupancyGrid:
    return OccupancyGrid(np.array(rows, np.uint8), res)


def test_a_speck_in_free_space_becomes_free_and_one_inside_a_wall_occupied() -> None:
    g = _grid([[O, O, O, O, O, O],
               [O, F, F, F, F, O],
               [O, F, U, F, F, O],
               [O, F, F, F, O, O],
               [O, O, O, O, U, O],
               [O, O, O, O, O, O]])
    assert enclosed_unknown(g).astype(int).tolist() == [[0, 0, 0, 0, 0, 0],
                                                        [0, 0, 0, 0, 0, 0],
                                                        [0, 0, 1, 0, 0, 0],
                                                        [0, 0, 0, 0, 0, 0],
                                                        [0, 0, 0, 0, 1, 0],
                                                        [0, 0, 0, 0, 0, 0]]
    out = fill_enclosed_unknown(g).cells
    assert out[2, 2] == F and out[4, 4] == O
    assert (out == U).sum() == 0


def test_unknown_at_the_known_box_border_is_never_filled() -> None:
    # the unknown column on the right is the box's edge: it goes on outside the map
    g = _grid([[F, F, F, U],
               [F, U, F, U],
               [F, F, F, U]])
    assert enclosed_unknown(g).astype(int).tolist() == [[0, 0, 0, 0], [0, 1, 0, 0], [0, 0, 0, 0]]
    # an unknown row inside the box that reaches its left and right edges
    h = _grid([[O, O, O],
               [U, U, U],
               [O, F, O]])
    assert not enclosed_unknown(h).any()
    assert fill_enclosed_unknown(h) is h


def test_diagonal_neighbours_join_a_component() -> None:
    # two diagonal cells are one 8-connected component of 2 cells (0.02 m² at 0.1 m)
    g = _grid([[F, F, F, F],
               [F, U, F, F],
               [F, F, U, F],
               [F, F, F, F]])
    assert enclosed_unknown(g, max_area_m2=0.02).sum() == 2
    assert enclosed_unknown(g, max_area_m2=0.019).sum() == 0  # the whole component or nothing


def test_the_area_limit_is_inclusive_and_in_square_metres() -> None:
    rows = [[F] * 5 for _ in range(5)]
    for r in (1, 2, 3):
        for c in (1, 2, 3):
            rows[r][c] = U
    g05 = _grid(rows, res=0.05)  # 9 cells of 0.0025 m² = 0.0225 m²
    assert enclosed_unknown(g05, max_area_m2=0.0225).sum() == 9
    assert enclosed_unknown(g05, max_area_m2=0.0224).sum() == 0
    g1 = _grid(rows, res=1.0)  # the same cells are 9 m² at 1 m
    assert enclosed_unknown(g1, max_area_m2=1.0).sum() == 0


def test_empty_all_unknown_and_nothing_to_fill() -> None:
    empty = OccupancyGrid(np.full((4, 4), U, np.uint8), 0.05)
    assert not enclosed_unknown(empty).any()
    assert fill_enclosed_unknown(empty) is empty
    known = OccupancyGrid(np.full((3, 3), F, np.uint8), 0.05)
    assert fill_enclosed_unknown(known) is known


@pytest.mark.parametrize("bad", [-1.0, float("nan"), float("inf"), True, "1"])
def test_bad_area_is_a_grid_error(bad: object) -> None:
    with pytest.raises(GridError, match="max_area_m2"):
        enclosed_unknown(_grid([[F]]), max_area_m2=bad)  # type: ignore[arg-type]


def test_a_bare_array_is_refused() -> None:
    with pytest.raises(GridError, match="OccupancyGrid"):
        fill_enclosed_unknown(np.zeros((3, 3), np.uint8))  # type: ignore[arg-type]


@pytest.mark.parametrize("seed", range(6))
def test_filling_never_changes_the_label_rules_cluster_test(seed: int) -> None:
    """Random partial maps of a random truth: the largest DBSCAN cluster over β (1 m²) is the same
    before and after filling, and A_t never falls."""
    rng = np.random.default_rng(seed)
    res = 0.1
    truth = rng.random((60, 60)) < 0.8
    cells = np.where(truth, F, O).astype(np.uint8)
    # unknown blobs of every size: specks, sub-m² pockets, larger holes, and an unknown border strip
    for _ in range(40):
        r, c = rng.integers(0, 60, 2)
        h, w = rng.integers(1, 14, 2)
        cells[r:r + h, c:c + w] = U
    cells[:, :3] = U
    cells[rng.random((60, 60)) < 0.03] = U
    before = label_snapshot(cells, truth, resolution_m=res)
    filled = fill_enclosed_unknown(OccupancyGrid(cells, res)).cells
    after = label_snapshot(filled, truth, resolution_m=res)
    assert (before.largest_cluster_m2 > 1.0) == (after.largest_cluster_m2 > 1.0)
    if before.largest_cluster_m2 > 1.0:
        assert after.largest_cluster_m2 == pytest.approx(before.largest_cluster_m2)
    assert after.area_fraction >= before.area_fraction
