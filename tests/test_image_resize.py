"""The open-frontier resize rule: doorways into unknown rooms survive shrinking; plumbing to the model."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mapcomplete.errors import ConfigError, GridError
from mapcomplete.grid import OccupancyGrid, Pose2D
from mapcomplete.grid.image import frontier_cells, map_to_model_image

U, F, O = 0, 1, 2


def room_behind_door() -> OccupancyGrid:
    """100 x 100 cells of 0.05 m: a known room (rows 1-49) under a wall (row 50) with a 0.9 m
    door (columns 41-58) into an unknown room (rows 51-98); outer walls all round."""
    c = np.zeros((100, 100), np.uint8)
    c[:50, :] = F
    c[50, :] = O
    c[50, 41:59] = F
    c[:, 0] = c[:, 99] = c[0, :] = O
    c[51:, 1:99] = U
    c[99, :] = O
    return OccupancyGrid(c, 0.05, Pose2D(0.0, 0.0, 0.0))


def test_frontier_cells_small_literal() -> None:
    cells = np.array([[O, O, O, O, O],
                      [O, F, F, F, O],
                      [O, F, U, F, O],
                      [O, F, F, F, U],
                      [O, O, O, O, O]], np.uint8)
    # every unknown region counts: the speck in the middle and the cell on the right edge
    assert frontier_cells(cells).astype(int).tolist() == [[0, 0, 0, 0, 0],
                                                          [0, 0, 1, 0, 0],
                                                          [0, 1, 0, 1, 0],
                                                          [0, 0, 1, 1, 0],
                                                          [0, 0, 0, 0, 0]]
    # regions of at least 2 cells: the speck (1 cell) is ignored; the edge cell joins the
    # outside of the array, which always counts
    assert frontier_cells(cells, min_region_cells=2).astype(int).tolist() == [[0, 0, 0, 0, 0],
                                                                              [0, 0, 0, 0, 0],
                                                                              [0, 0, 0, 0, 0],
                                                                              [0, 0, 0, 1, 0],
                                                                              [0, 0, 0, 0, 0]]
    cells[3, 4] = F  # a free cell on the array's edge borders the outside
    assert frontier_cells(cells, min_region_cells=2)[3, 4]


def test_open_frontier_keeps_the_door_open() -> None:
    g = room_behind_door()
    plain, _ = map_to_model_image(g, size=8)
    kept, _ = map_to_model_image(g, size=8, resize="open-frontier")
    codes_plain = (plain * 2).astype(int)
    codes_kept = (kept * 2).astype(int)
    wall_row = 4  # row 50 of 100 cells on 8 pixels
    assert (codes_plain[wall_row] == 0).all()  # the plain rule seals the doorway
    assert codes_kept[wall_row].tolist() == [0, 0, 0, 2, 2, 0, 0, 0]  # the door's pixels are free
    # nothing else changes
    others = np.ones(8, bool)
    others[wall_row] = False
    assert np.array_equal(codes_plain[others], codes_kept[others])


def test_speck_does_not_open_a_wall() -> None:
    g = room_behind_door()
    c = g.cells.copy()
    c[51:99, 1:99] = F  # the far room known too ...
    c[50, 41:59] = O  # ... behind a closed wall, with an unknown speck of 2 cells beside it
    c[49, 10:12] = U
    g2 = OccupancyGrid(c, 0.05, Pose2D(0.0, 0.0, 0.0))
    a, _ = map_to_model_image(g2, size=8)
    b, _ = map_to_model_image(g2, size=8, resize="open-frontier")
    assert np.array_equal(a, b)  # 2 cells = 0.005 m2 < 1 m2: not a frontier


def test_resize_rule_checked() -> None:
    with pytest.raises(GridError, match="resize"):
        map_to_model_image(room_behind_door(), size=8, resize="nearest")


def test_model_config_carries_the_rule(tmp_path: Path) -> None:
    from mapcomplete.model.checkpoint import load_networks, save_checkpoint
    from mapcomplete.model.nets import ModelConfig, create_model
    from mapcomplete.model.train import TrainConfig

    net = create_model("tiny", task="two-head", image_size=32, resize="open-frontier")
    assert net.config.resize == "open-frontier"
    assert ModelConfig.from_dict({"name": "tiny", "task": "two-head", "image_size": 32}).resize == "obstacle"
    save_checkpoint(tmp_path / "model.pt", net.eval())
    assert load_networks(tmp_path / "model.pt").resize == "open-frontier"
    with pytest.raises(ConfigError, match="resize"):
        create_model("tiny", task="two-head", image_size=32, resize="bogus")
    with pytest.raises(ConfigError, match="resize"):
        TrainConfig(resize="bogus")


def test_estimator_preprocesses_with_the_models_rule(tmp_path: Path) -> None:
    from mapcomplete.model.checkpoint import save_checkpoint
    from mapcomplete.model.export import export_onnx
    from mapcomplete.model.infer import CompletenessEstimator
    from mapcomplete.model.nets import create_model

    net = create_model("tiny", task="two-head", image_size=16, resize="open-frontier").eval()
    save_checkpoint(tmp_path / "model.pt", net)
    export_onnx(tmp_path, tmp_path / "model.onnx")
    g = room_behind_door()
    want, _ = map_to_model_image(g, size=16, resize="open-frontier")
    for backend in ("onnx", "torch"):
        est = CompletenessEstimator.load(tmp_path, backend=backend)
        assert est.resize == "open-frontier"
        assert np.array_equal(est.preprocess(g), want)
