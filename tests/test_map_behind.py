"""The open unknown space behind the frontiers (grid.behind) and the map-v3 side input that carries it.

The floor is the one of ``test_map_doors``: a corridor, a wall with a 1 m doorway, an unseen
3.8 m x 4.1 m room behind it (rows 21-58, columns 30-70 of the building, 0.1 m cells).
"""

from __future__ import annotations

import numpy as np
import pytest

from mapcomplete.grid import OccupancyGrid
from mapcomplete.grid.behind import BEHIND_STATS_NAMES, BehindStats
from mapcomplete.grid.cells import Cell
from mapcomplete.grid.stats import (
    MAP_V2_NAMES,
    MAP_V3_NAMES,
    STATS_INPUTS,
    map_stats_vector,
    side_input,
)
from test_map_doors import RES, M, U, building

F = int(Cell.FREE)


def behind_values(cells: np.ndarray, res: float = RES) -> dict[str, float]:
    v = map_stats_vector(cells, resolution_m=res, version="map-v3")
    return dict(zip(BEHIND_STATS_NAMES, v[len(MAP_V2_NAMES):].tolist(), strict=True))


def test_the_unseen_room_behind_a_doorway_is_an_inner_space_reach_deep() -> None:
    """Seeds: the room's blocks within 0.2 m of the doorway (rows 21-22, columns 43-56); 1.5 m of
    8-connected steps from them inside the room: rows 21-37 (17) x columns 30-70 (41), 6.97 m²;
    4.5 m reach the whole room, 38 x 41 = 15.58 m²."""
    b = behind_values(building())
    assert b["behind_largest_m2"] == pytest.approx(17 * 41 * RES * RES)
    assert b["behind_inner_largest_m2"] == pytest.approx(6.97)
    assert b["behind_total_m2"] == pytest.approx(6.97)
    assert b["behind_over_1m2"] == 1 and b["behind_inner_over_1m2"] == 1
    assert b["behind_depth_m"] == pytest.approx(6.97 / 1.0, rel=1e-5)  # per metre of the 1 m doorway
    assert b["narrow_onto_1m2"] == 0
    assert b["behind_outer_largest_m2"] == 0.0
    assert b["far_m2"] == pytest.approx(38 * 41 * RES * RES)


def test_a_narrow_gap_the_explorer_ignores_still_counts() -> None:
    """A 0.5 m doorway: no door for map-v2 (under 0.6 m), a narrow frontier onto 6.29 m² here
    (columns 30-66: the seeds end at column 51)."""
    b = behind_values(building(door=(45, 50)))
    assert b["narrow_onto_1m2"] == 1
    assert b["behind_inner_largest_m2"] == pytest.approx(17 * 37 * RES * RES)
    v = map_stats_vector(building(door=(45, 50)), resolution_m=RES, version="map-v3")
    np.testing.assert_array_equal(v[len(MAP_V2_NAMES) - 5:len(MAP_V2_NAMES)], 0.0)  # no door


def test_the_room_seen_leaves_nothing_behind() -> None:
    assert behind_values(building(room_seen=True)) == dict.fromkeys(BEHIND_STATS_NAMES, 0.0)


def test_a_grazed_outer_wall_opens_onto_the_outside_not_onto_a_room() -> None:
    """A 1 m stretch of the bottom wall unseen, the room behind the doorway seen: its frontier
    opens onto the outside, an outer space; no inner space."""
    cells = building(room_seen=True)
    cells[M + 59, M + 40:M + 50] = U
    b = behind_values(cells)
    assert b["behind_outer_largest_m2"] > 1.0
    assert b["behind_largest_m2"] == b["behind_outer_largest_m2"]
    assert b["behind_inner_largest_m2"] == 0.0 and b["behind_inner_over_1m2"] == 0


def test_a_thin_unseen_wall_hides_no_space() -> None:
    """A 0.2 m gap in the seen room's wall (thinner than the opening) behind which lies a seen
    room: nothing behind its frontier."""
    cells = building(room_seen=True)
    cells[M + 30:M + 40, M + 29] = U  # the wall between the left and the middle room, 1 m of it unseen
    assert behind_values(cells) == dict.fromkeys(BEHIND_STATS_NAMES, 0.0)


def test_behind_statistics_do_not_depend_on_the_cell_size() -> None:
    cells = building(gap=(50, 52))
    fine = np.repeat(np.repeat(cells, 2, axis=0), 2, axis=1)
    coarse, fine_b = behind_values(cells), behind_values(fine, RES / 2)
    for name in BEHIND_STATS_NAMES:
        assert fine_b[name] == pytest.approx(coarse[name], rel=0.1), name


def test_a_map_cropped_to_its_known_cells_gives_the_same_values() -> None:
    cells = building(open_bottom=True)
    assert behind_values(cells[M:-M, M:-M]) == behind_values(cells)


def test_map_v3_is_map_v2_followed_by_the_behind_values() -> None:
    cells = building()
    v2 = map_stats_vector(cells, resolution_m=RES, version="map-v2")
    v3 = side_input(OccupancyGrid(cells, RES), "map-v3")
    assert v3.dtype == np.float32
    assert v3.shape == (STATS_INPUTS["map-v3"],) == (len(MAP_V3_NAMES),) == (len(MAP_V2_NAMES) + 9,)
    np.testing.assert_array_equal(v3[:v2.size], v2)
    assert MAP_V3_NAMES[:len(MAP_V2_NAMES)] == MAP_V2_NAMES
    assert BehindStats(*v3[v2.size:].tolist()).to_dict() == behind_values(cells)


@pytest.mark.parametrize("fill", [U, F, int(Cell.OCCUPIED)])
def test_maps_without_a_frontier_give_zeros(fill: int) -> None:
    v = map_stats_vector(np.full((8, 9), fill, np.uint8), resolution_m=0.05, version="map-v3")
    assert v.shape == (32,)
    np.testing.assert_array_equal(v[len(MAP_V2_NAMES):], 0.0)


def test_a_frontier_shorter_than_0_3_m_is_not_followed() -> None:
    """A 0.2 m doorway onto the unseen room: shorter than MIN_FRONTIER_M."""
    assert behind_values(building(door=(45, 47))) == dict.fromkeys(BEHIND_STATS_NAMES, 0.0)
