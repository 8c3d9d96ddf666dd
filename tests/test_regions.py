"""Region extraction and frontier ranking on literal heat maps (numpy/scipy only)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from mapcomplete.errors import GridError
from mapcomplete.grid import OccupancyGrid, Pose2D
from mapcomplete.model.regions import extract_regions, rank_frontiers


@dataclass(frozen=True)
class _Frontier:
    """A literal frontier: the fields mapcomplete.sim's frontiers carry."""

    cells: np.ndarray
    goal: tuple[int, int]
    size_m: float


def _grid(rows: int, cols: int, *, res: float = 0.5, origin: Pose2D | None = None) -> OccupancyGrid:
    return OccupancyGrid(np.ones((rows, cols), np.uint8), res, origin or Pose2D(10.0, -2.0, 0.0))


HEAT = np.array(
    [
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 0.9, 1.0, 0.0, 0.0, 0.0],
        [0.0, 0.8, 0.6, 0.0, 0.0, 0.7],
        [0.0, 0.0, 0.0, 0.0, 0.6, 0.6],
        [0.3, 0.0, 0.0, 0.0, 0.0, 0.0],
    ],
    np.float32,
)


def test_regions_literal_centroids_areas_scores() -> None:
    grid = _grid(5, 6)  # 0.5 m cells, origin (10, -2): cell (r, c) centre = (10.25 + 0.5c, -1.75 + 0.5r)
    regions = extract_regions(HEAT, grid, threshold=0.5, min_area_m2=0.0)
    assert len(regions) == 2
    a, b = regions
    # blob A: (1,1) (1,2) (2,1) (2,2): centroid row 1.5, col 1.5; peak (1,2)
    assert a.n_cells == 4 and a.area_m2 == pytest.approx(1.0)
    assert (a.centroid_x_m, a.centroid_y_m) == pytest.approx((11.0, -1.0))
    assert (a.peak_x_m, a.peak_y_m) == pytest.approx((11.25, -1.25))
    assert a.score == pytest.approx(1.0) and a.mean_heat == pytest.approx(0.825)
    assert a.bbox == (1, 3, 1, 3)
    # blob B: (2,5) (3,4) (3,5), 8-connected; centroid row 8/3, col 14/3
    assert b.n_cells == 3 and b.area_m2 == pytest.approx(0.75)
    assert b.centroid_x_m == pytest.approx(10.25 + 0.5 * 14 / 3)
    assert b.centroid_y_m == pytest.approx(-1.75 + 0.5 * 8 / 3)
    assert b.score == pytest.approx(0.7) and b.mean_heat == pytest.approx(1.9 / 3)
    assert b.bbox == (2, 4, 4, 6)
    d = a.to_dict()
    assert d["bbox"] == [1, 3, 1, 3] and d["area_m2"] == pytest.approx(1.0)


def test_regions_threshold_and_min_area() -> None:
    grid = _grid(5, 6)
    # min area 0.8 m^2 drops blob B (0.75 m^2)
    assert [r.n_cells for r in extract_regions(HEAT, grid, threshold=0.5, min_area_m2=0.8)] == [4]
    # threshold 0.25 of max: the 0.3 cell at (4,0) is its own blob
    regs = extract_regions(HEAT, grid, threshold=0.25, min_area_m2=0.0)
    assert [r.n_cells for r in regs] == [4, 3, 1]
    # threshold 0.95: only the 1.0 cell
    regs = extract_regions(HEAT, grid, threshold=0.95, min_area_m2=0.0)
    assert [(r.n_cells, r.bbox) for r in regs] == [(1, (1, 2, 2, 3))]


def test_regions_rotated_origin_uses_cell_to_world() -> None:
    grid = _grid(5, 6, res=1.0, origin=Pose2D(0.0, 0.0, np.pi / 2))
    regions = extract_regions(HEAT, grid, threshold=0.95, min_area_m2=0.0)
    # cell (1, 2): local (2.5, 1.5) -> rotated by 90 deg: (-1.5, 2.5)
    assert (regions[0].centroid_x_m, regions[0].centroid_y_m) == pytest.approx((-1.5, 2.5))


def test_regions_empty_and_bad_input() -> None:
    grid = _grid(5, 6)
    assert extract_regions(np.zeros((5, 6)), grid) == []
    with pytest.raises(GridError, match="shape"):
        extract_regions(np.zeros((6, 5)), grid)
    with pytest.raises(GridError, match=">= 0"):
        extract_regions(-HEAT, grid)
    with pytest.raises(GridError, match="NaN"):
        extract_regions(np.full((5, 6), np.nan), grid)
    with pytest.raises(GridError, match="threshold"):
        extract_regions(HEAT, grid, threshold=1.5)
    with pytest.raises(GridError, match="min_area_m2"):
        extract_regions(HEAT, grid, min_area_m2=-1.0)


def test_rank_frontiers_literal() -> None:
    grid = _grid(5, 6)  # 0.5 m cells
    heat = np.zeros((5, 6), np.float32)
    heat[0, 0] = 0.9
    heat[4, 5] = 0.4
    heat[2, 3] = 0.2
    far = _Frontier(cells=np.array([[4, 0], [4, 1]]), goal=(4, 1), size_m=1.0)
    near_hot = _Frontier(cells=np.array([[1, 1]]), goal=(1, 1), size_m=0.5)
    right = _Frontier(cells=np.array([[4, 4]]), goal=(4, 4), size_m=0.5)
    # radius 0.5 m = 1 cell, a 4-neighbour disk around each frontier cell
    ranked = rank_frontiers(heat, [far, near_hot, right], grid, radius_m=0.5)
    # far: neighbourhood {(3,0),(4,0),(3,1),(4,1),(4,2)} -> 0; near_hot: (0,1),(1,0),(1,1),(1,2),(2,1)
    # -> 0 (the 0.9 is diagonal); right: (3,4),(4,3),(4,4),(4,5) -> 0.4
    assert [(r.index, r.score) for r in ranked] == [(2, pytest.approx(0.4)), (0, 0.0), (1, 0.0)]
    # radius 1 m = 2 cells: near_hot now reaches (0,0) (distance sqrt 2 cells) and (2,3)
    ranked = rank_frontiers(heat, [far, near_hot, right], grid, radius_m=1.0)
    assert [r.index for r in ranked] == [1, 2, 0]
    assert ranked[0].score == pytest.approx(0.9)
    assert (ranked[0].goal_x_m, ranked[0].goal_y_m) == pytest.approx((10.75, -1.25))
    assert ranked[0].size_m == 0.5 and (ranked[0].goal_row, ranked[0].goal_col) == (1, 1)
    means = rank_frontiers(heat, [right], grid, radius_m=0.5, reduce="mean")
    assert means[0].score == pytest.approx(0.1)


def test_rank_frontiers_bad_input() -> None:
    grid = _grid(5, 6)
    heat = np.zeros((5, 6), np.float32)
    outside = _Frontier(cells=np.array([[9, 9]]), goal=(9, 9), size_m=0.5)
    with pytest.raises(GridError, match="outside"):
        rank_frontiers(heat, [outside], grid)
    with pytest.raises(GridError, match="no cell"):
        rank_frontiers(heat, [_Frontier(np.zeros((0, 2), int), (0, 0), 0.0)], grid)
    with pytest.raises(GridError, match="radius_m"):
        rank_frontiers(heat, [], grid, radius_m=0.0)
    assert rank_frontiers(heat, [], grid) == []
