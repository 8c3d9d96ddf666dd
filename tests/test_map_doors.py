"""Doorway statistics (grid.doors) and the map-v2 side input that carries them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from mapcomplete.errors import GridError
from mapcomplete.grid import Cell, OccupancyGrid
from mapcomplete.grid.doors import DOOR_STATS_NAMES
from mapcomplete.grid.stats import (
    MAP_STATS_NAMES,
    MAP_V2_NAMES,
    STATS_INPUTS,
    map_stats,
    map_stats_vector,
    side_input,
)
from mapcomplete.model.checkpoint import save_checkpoint
from mapcomplete.model.export import export_onnx
from mapcomplete.model.infer import CompletenessEstimator
from mapcomplete.model.nets import create_model

F, O, U = int(Cell.FREE), int(Cell.OCCUPIED), int(Cell.UNKNOWN)
RES = 0.1
M = 10  # unknown margin around the building, cells


def building(*, door: tuple[int, int] = (45, 55), room_seen: bool = False, gap: tuple[int, int] | None = None,
             open_bottom: bool = False) -> np.ndarray:
    """A 6 m x 10 m floor at 0.1 m cells inside an unknown margin: a corridor (rows 1-19), a wall
    at row 20 with a doorway (columns ``door``, free cells), below it an unseen room (rows 21-58,
    columns 30-70: 3.8 m x 4.1 m = 15.58 m²) between two seen rooms. ``gap``: columns of the
    bottom wall left unseen (unknown), joining the room to the outside; ``open_bottom``: the
    whole bottom wall of the room unseen."""
    c = np.full((60 + 2 * M, 100 + 2 * M), U, np.uint8)
    b = c[M:M + 60, M:M + 100]
    b[:, :] = O
    b[1:20, 1:99] = F  # corridor
    b[21:59, 1:29] = F  # seen room, left
    b[21:59, 72:99] = F  # seen room, right
    b[21:59, 30:71] = F if room_seen else U  # the room behind the door
    b[20, door[0]:door[1]] = F
    if gap is not None:
        b[59, gap[0]:gap[1]] = U
    if open_bottom:
        b[59, 30:71] = U
    return c


def door_values(cells: np.ndarray, res: float = RES) -> dict[str, float]:
    v = map_stats_vector(cells, resolution_m=res, version="map-v2")
    return dict(zip(MAP_V2_NAMES[len(MAP_STATS_NAMES):], v[len(MAP_STATS_NAMES):].tolist(), strict=True))


def test_an_unseen_room_behind_a_doorway_is_a_door_pocket() -> None:
    d = door_values(building())
    assert d["open_door_m"] == pytest.approx(1.0)  # the doorway's 10 free cells are the one frontier
    assert d["open_doors"] == 1 and d["longest_open_door_m"] == pytest.approx(1.0)
    assert d["largest_door_pocket_m2"] == pytest.approx(38 * 41 * RES * RES)
    assert d["door_pockets_over_1m2"] == 1


def test_the_same_room_seen_gives_no_door() -> None:
    assert door_values(building(room_seen=True)) == dict.fromkeys(DOOR_STATS_NAMES, 0.0)


def test_a_doorway_under_0_6_m_is_no_door() -> None:
    d = door_values(building(door=(45, 50)))  # 0.5 m
    assert d == dict.fromkeys(DOOR_STATS_NAMES, 0.0)
    # map-v1 still sees the pocket at its (short) frontier
    assert map_stats(building(door=(45, 50)), resolution_m=RES).largest_pocket_at_frontier_m2 > 15


def test_an_unseen_wall_stretch_does_not_join_the_room_to_the_outside() -> None:
    """A 0.2 m stretch of the room's outer wall the lidar never saw joins the room's unknown to
    the outside: map-v1's pockets lose the room, the opened unknown of map-v2 keeps it."""
    cells = building(gap=(50, 52))
    assert map_stats(cells, resolution_m=RES).largest_pocket_at_frontier_m2 == 0.0
    d = door_values(cells)
    assert d["largest_door_pocket_m2"] == pytest.approx(38 * 41 * RES * RES)
    assert d["door_pockets_over_1m2"] == 1


def test_a_doorway_onto_the_outside_opens_but_is_no_pocket() -> None:
    d = door_values(building(open_bottom=True))
    assert d["open_doors"] == 1 and d["open_door_m"] == pytest.approx(1.0)
    assert d["largest_door_pocket_m2"] == 0.0 and d["door_pockets_over_1m2"] == 0


def test_door_statistics_do_not_depend_on_the_cell_size() -> None:
    cells = building(gap=(50, 52))
    fine = np.repeat(np.repeat(cells, 2, axis=0), 2, axis=1)
    coarse, fine_d = door_values(cells), door_values(fine, RES / 2)
    for name in DOOR_STATS_NAMES:
        assert fine_d[name] == pytest.approx(coarse[name], rel=0.1), name


def test_a_map_cropped_to_its_known_cells_gives_the_same_door_values() -> None:
    """Outside the known box counts as unknown space, the grid's edge too."""
    cells = building(open_bottom=True)
    assert door_values(cells[M:-M, M:-M]) == door_values(cells)


def test_map_v2_is_map_v1_followed_by_the_door_values() -> None:
    cells = building()
    v1 = map_stats_vector(cells, resolution_m=RES)
    v2 = side_input(OccupancyGrid(cells, RES), "map-v2")
    assert v1.dtype == v2.dtype == np.float32
    assert v2.shape == (STATS_INPUTS["map-v2"],) == (len(MAP_STATS_NAMES) + len(DOOR_STATS_NAMES),)
    np.testing.assert_array_equal(v2[: v1.size], v1)


@pytest.mark.parametrize("fill", [U, F, O])
def test_maps_without_a_frontier_give_zeros(fill: int) -> None:
    v = map_stats_vector(np.full((8, 9), fill, np.uint8), resolution_m=0.05, version="map-v2")
    assert v.shape == (23,)
    np.testing.assert_array_equal(v[len(MAP_STATS_NAMES):], 0.0)


def test_an_unknown_version_is_named() -> None:
    with pytest.raises(GridError, match="version: expected one of map-v1, map-v2, map-v3, got 'map-v9'"):
        map_stats_vector(building(), resolution_m=RES, version="map-v9")
    with pytest.raises(GridError, match="stats: expected one of none, map-v1, map-v2, map-v3"):
        side_input(OccupancyGrid(building(), RES), "map-v9")


def test_a_map_v2_network_exports_and_its_estimator_computes_the_23_values(tmp_path: Path) -> None:
    torch.manual_seed(3)
    net = create_model("tiny", task="two-head", image_size=32, stats="map-v2", decision="stats").eval()
    assert net.n_stats == 23
    save_checkpoint(tmp_path / "model.pt", net)
    export_onnx(tmp_path, tmp_path / "model.onnx")
    onnx_est = CompletenessEstimator.load(tmp_path, backend="onnx", calibration=False)
    torch_est = CompletenessEstimator.load(tmp_path / "model.pt", backend="torch", calibration=False)
    assert onnx_est.stats == torch_est.stats == "map-v2"
    grids = [OccupancyGrid(building(), RES), OccupancyGrid(building(room_seen=True), RES)]
    np.testing.assert_array_equal(onnx_est.side_input(grids[0]), side_input(grids[0], "map-v2"))
    a, b = onnx_est.predict_many(grids), torch_est.predict_many(grids)
    np.testing.assert_allclose([p.p_explored for p in a], [p.p_explored for p in b], atol=1e-4)


def test_predict_and_saliency_of_one_map_compute_its_statistics_once(tmp_path: Path,
                                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    """The estimator keeps the side input of the latest grid (grids are immutable): the node's
    predict + saliency on one map computes the map statistics once; another grid object, even
    with the same cells, is computed again."""
    import mapcomplete.model.infer as infer
    from mapcomplete.model.saliency import saliency_heat

    torch.manual_seed(4)
    net = create_model("tiny", task="two-head", image_size=32, stats="map-v2", decision="stats").eval()
    save_checkpoint(tmp_path / "model.pt", net)
    export_onnx(tmp_path, tmp_path / "model.onnx")
    est = CompletenessEstimator.load(tmp_path, backend="onnx", calibration=False)
    calls: list[int] = []
    real = infer.side_input

    def counted(grid, stats):  # type: ignore[no-untyped-def]
        calls.append(1)
        return real(grid, stats)

    monkeypatch.setattr(infer, "side_input", counted)
    grid = OccupancyGrid(building(), RES)
    first = est.predict(grid)
    heat = saliency_heat(est, grid)
    assert len(calls) == 1 and heat[0].shape == grid.shape
    assert est.predict(grid).p_explored == first.p_explored
    assert len(calls) == 1
    vec = est.side_input(grid)
    vec[:] = -1.0  # a caller's copy: the kept values stay
    np.testing.assert_array_equal(est.side_input(grid), side_input(grid, "map-v2"))
    est.predict(OccupancyGrid(building(), RES))
    assert len(calls) == 2


def test_door_statistics_with_and_without_the_frontier_cells_agree_and_bad_cells_are_named() -> None:
    from mapcomplete.grid._kernels import frontier_groups_and_pockets, frozen_c
    from mapcomplete.grid.doors import OpenUnknown, door_stats_of_open

    box = frozen_c(building()[M:M + 60, M:M + 100], np.uint8)
    labels, groups, _, _, _, cells = frontier_groups_and_pockets(box, F, U, True, True, True, True)
    lengths = groups[1:].astype(np.float64) * RES
    space = OpenUnknown.of_cells(box, RES)
    given = door_stats_of_open(space, labels, lengths, frontier_cells=cells)
    assert given == door_stats_of_open(space, labels, lengths)
    assert given.open_doors == 1 and given.largest_door_pocket_m2 > 10.0
    with pytest.raises(GridError, match=r"frontier_cells: flat indices must lie in \[0, 6000\)"):
        door_stats_of_open(space, labels, lengths, frontier_cells=np.array([0, 6000]))
    with pytest.raises(GridError, match="expected a 1-D integer array"):
        door_stats_of_open(space, labels, lengths, frontier_cells=cells.astype(np.float64))
