"""The open-frontier resize rule: doorways into unknown rooms survive shrinking; plumbing to the model."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mapcomplete.errors import ConfigError, GridError
from mapcomplete.grid import OccupancyGrid, Pose2D
from mapcomplete.grid.image import map_to_model_image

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
    c[48, 40:60] = U  # a speck beside the wall
    g2 = OccupancyGrid(c, 0.05, Pose2D(0.0, 0.0, 0.0))
    a, _ = map_to_model_image(g2, size=8)
    b, _ = map_to_model_image(g2, size=8, resize="open-frontier")
    assert np.array_equal(a, b)  # the pixels around the speck are known: no opening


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


def test_small_literal_open_frontier() -> None:
    """8 x 8 cells on 4 x 4 pixels (2 x 2 cells each), written out."""
    c = np.array([[F, F, F, F, F, F, F, F],
                  [F, F, F, F, F, F, F, F],
                  [O, O, F, O, O, O, O, O],  # a wall with a gap (column 2) ...
                  [U, U, U, U, O, O, O, O],  # ... into an unknown region (rows 3-7, columns 0-3)
                  [U, U, U, U, O, F, F, O],
                  [U, U, U, U, O, F, U, O],  # an unknown speck in a closed room
                  [U, U, U, U, O, F, F, O],
                  [U, U, U, U, O, O, O, O]], np.uint8)
    plain, _ = map_to_model_image(c, size=4)
    kept, _ = map_to_model_image(c, size=4, resize="open-frontier")
    assert (plain * 2).astype(int).tolist() == [[2, 2, 2, 2],
                                                [0, 0, 0, 0],
                                                [1, 1, 0, 0],
                                                [1, 1, 0, 0]]
    # pixel (1, 1) holds the gap's frontier cell (2, 2) and has the unknown pixel (2, 1) below:
    # open. Pixel (1, 0) holds frontier cell (2, 0)? No: (2, 0) is a wall; its free cells (rows
    # 0-1) are known above and beside. Pixel (2, 3) holds the speck's frontier cells but every
    # pixel around it is known: closed.
    assert (kept * 2).astype(int).tolist() == [[2, 2, 2, 2],
                                               [0, 2, 0, 0],
                                               [1, 1, 0, 0],
                                               [1, 1, 0, 0]]
