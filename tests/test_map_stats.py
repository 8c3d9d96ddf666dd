"""Metric map statistics (grid.stats) and the networks that take them as a side input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import onnxruntime as ort
import pytest
import torch

from mapcomplete.errors import GridError, ModelError
from mapcomplete.grid import Cell, OccupancyGrid
from mapcomplete.grid.stats import (
    MAP_STATS_NAMES,
    STATS_INPUTS,
    map_stats,
    map_stats_vector,
    side_input,
)
from mapcomplete.model.checkpoint import save_checkpoint
from mapcomplete.model.export import ExportModule, export_onnx
from mapcomplete.model.infer import CompletenessEstimator
from mapcomplete.model.nets import create_model
from mapcomplete.model.saliency import saliency_heat

F, O, U = int(Cell.FREE), int(Cell.OCCUPIED), int(Cell.UNKNOWN)

# a 3 x 3 room (free) with one unseen cell inside and an open door on its right side
ROOM = np.array(
    [
        [O, O, O, O, O, U, U],
        [O, F, F, F, O, U, U],
        [O, F, U, F, F, U, U],
        [O, F, F, F, O, U, U],
        [O, O, O, O, O, U, U],
    ],
    np.uint8,
)


def test_room_with_a_hole_and_an_open_door() -> None:
    s = map_stats(ROOM, resolution_m=0.5)
    # 9 free cells (the 3 x 3 room minus the hole plus the doorway cell), 0.25 m² each
    assert s.known_free_m2 == pytest.approx(9 * 0.25)
    assert s.occupied_m2 == pytest.approx(15 * 0.25)
    assert s.known_box_m2 == pytest.approx(25 * 0.25)  # columns 5-6 hold no known cell
    assert s.box_unknown_fraction == pytest.approx(1 / 25)
    # the hole's four neighbours and the doorway cell: one 8-connected frontier of 5 cells
    assert s.frontier_length_m == pytest.approx(2.5)
    assert (s.frontiers_over_0_5m, s.frontiers_over_1m, s.frontiers_over_2m) == (1, 1, 1)
    assert (s.longest_frontier_m, s.second_frontier_m) == (pytest.approx(2.5), 0.0)
    assert s.frontier_per_sqrt_free == pytest.approx(2.5 / 1.5)
    assert s.largest_pocket_m2 == s.pockets_m2 == pytest.approx(0.25)
    assert s.largest_pocket_at_frontier_m2 == pytest.approx(0.25)
    assert s.outer_unknown_at_frontier_m2 == 0.0  # the unknown right of the door is outside the known box


def test_closed_room_has_no_frontier() -> None:
    cells = ROOM.copy()
    cells[2, 2] = F
    cells[2, 4] = O
    s = map_stats(cells, resolution_m=0.1)
    assert s.frontier_length_m == 0.0 and s.frontiers_over_0_5m == 0
    assert s.pockets_m2 == 0.0 and s.known_free_m2 == pytest.approx(9 * 0.01)


def test_edge_of_the_grid_is_not_unknown() -> None:
    cells = np.full((4, 6), F, np.uint8)  # all free, touching every edge
    s = map_stats(OccupancyGrid(cells, 0.05))
    assert s.frontier_length_m == 0.0 and s.box_unknown_fraction == 0.0


@pytest.mark.parametrize("fill", [U])
def test_empty_and_all_unknown_maps_give_zeros(fill: int) -> None:
    v = map_stats_vector(np.full((5, 5), fill, np.uint8), resolution_m=0.05)
    assert v.shape == (len(MAP_STATS_NAMES),) and not v.any()
    only_walls = map_stats(np.full((3, 3), O, np.uint8), resolution_m=0.5)
    assert only_walls.occupied_m2 == pytest.approx(9 * 0.25) and only_walls.frontier_length_m == 0.0


def test_the_same_building_at_half_the_resolution_gives_about_the_same_metres() -> None:
    rng = np.random.default_rng(4)
    coarse = np.full((40, 60), F, np.uint8)
    coarse[0, :] = coarse[-1, :] = coarse[:, 0] = coarse[:, -1] = O
    coarse[20, 1:40] = O
    for _ in range(3):
        r, c = rng.integers(2, 30, 2)
        coarse[r : r + 6, c : c + 8] = U
    fine = np.repeat(np.repeat(coarse, 2, axis=0), 2, axis=1)  # 0.05 m cells of the same map
    a, b = map_stats(coarse, resolution_m=0.1), map_stats(fine, resolution_m=0.05)
    for name in ("known_free_m2", "occupied_m2", "known_box_m2", "pockets_m2", "largest_pocket_m2"):
        assert getattr(b, name) == pytest.approx(getattr(a, name), rel=1e-9), name
    assert b.frontier_length_m == pytest.approx(a.frontier_length_m, rel=0.15)


def test_bad_inputs_are_refused() -> None:
    with pytest.raises(GridError, match="resolution_m is required"):
        map_stats(ROOM)
    with pytest.raises(GridError, match="resolution_m: expected a positive number"):
        map_stats(ROOM, resolution_m=0.0)
    with pytest.raises(GridError, match="expected a 2-D array"):
        map_stats(np.zeros((2, 2, 2), np.uint8), resolution_m=0.1)
    with pytest.raises(GridError, match="stats: expected one of none, map-v1"):
        side_input(ROOM, "map-v0", resolution_m=0.1)
    assert side_input(ROOM, "none").shape == (0,)
    assert STATS_INPUTS["map-v1"] == len(MAP_STATS_NAMES)


# ------------------------------------------------------------------ networks with the side input
def _grids(n: int, seed: int) -> list[OccupancyGrid]:
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        cells = np.full((30 + 4 * i, 40), F, np.uint8)
        cells[0, :] = cells[-1, :] = cells[:, 0] = cells[:, -1] = O
        r, c = rng.integers(2, 20, 2)
        cells[r : r + 8, c : c + 6 + 2 * i] = U
        out.append(OccupancyGrid(cells, 0.05 * (1 + i % 2)))
    return out


@pytest.fixture(scope="module")
def stats_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    torch.manual_seed(7)
    net = create_model("tiny", task="two-head", image_size=32, stats="map-v1")
    net.train()
    grids = _grids(6, 0)
    est_x = torch.rand(6, 1, 32, 32).round() * 0.5 + 0.25
    est_s = torch.from_numpy(np.stack([map_stats_vector(g) for g in grids]))
    with torch.no_grad():  # batch-norm statistics away from their defaults
        for _ in range(3):
            net(est_x, est_s)
        net.cls_stats.weight.normal_(0.0, 1.0)  # a side input that changes the answer
        net.reg_stats.weight.normal_(0.0, 0.3)
    net.eval()
    d = tmp_path_factory.mktemp("stats_model")
    save_checkpoint(d / "model.pt", net)
    export_onnx(d, d / "model.onnx")
    return d


def test_side_input_network_needs_its_statistics() -> None:
    net = create_model("tiny", task="classifier", image_size=32, stats="map-v1").eval()
    x = torch.full((2, 1, 32, 32), 0.5)
    with pytest.raises(ModelError, match="takes the 'map-v1' map statistics; none were given"):
        net(x)
    with pytest.raises(ModelError, match=r"stats: expected \[B, 18\]"):
        net(x, torch.zeros(2, 3))
    assert net(x, torch.zeros(2, 18))["logits"].shape == (2, 2)
    assert create_model("tiny", task="classifier", image_size=32).n_stats == 0


def test_onnx_and_torch_agree_and_the_statistics_matter(stats_model: Path) -> None:
    sess = ort.InferenceSession(str(stats_model / "model.onnx"), providers=["CPUExecutionProvider"])
    assert [i.name for i in sess.get_inputs()] == ["image", "stats"]
    meta = sess.get_modelmeta().custom_metadata_map
    assert meta["stats"] == "map-v1"
    grids = _grids(5, 1)
    onnx_est = CompletenessEstimator.load(stats_model, backend="onnx", calibration=False)
    torch_est = CompletenessEstimator.load(stats_model / "model.pt", backend="torch", calibration=False)
    a, b = onnx_est.predict_many(grids, batch_size=2), torch_est.predict_many(grids)
    np.testing.assert_allclose([p.p_explored for p in a], [p.p_explored for p in b], atol=1e-4)
    np.testing.assert_allclose([p.area_fraction for p in a], [p.area_fraction for p in b], atol=1e-4)
    assert abs(onnx_est.predict(grids[3]).p_explored - a[3].p_explored) < 1e-5
    # the same image with other statistics gives another answer: the side input is used
    image = onnx_est.preprocess(grids[0])[None, None]
    s0 = onnx_est.side_input(grids[0])[None]
    p0, _ = onnx_est.run_images(image, s0)
    p1, _ = onnx_est.run_images(image, s0 * 10.0 + 5.0)
    assert abs(float(p0[0]) - float(p1[0])) > 1e-3
    with pytest.raises(ModelError, match="pass an OccupancyGrid"):
        onnx_est.predict(grids[0].cells)
    with pytest.raises(ModelError, match="none were given"):
        onnx_est.run_images(image)


def test_class_maps_plus_the_side_input_term_average_to_the_logits(stats_model: Path) -> None:
    from mapcomplete.model.checkpoint import load_networks

    net = load_networks(stats_model).classifier
    grid = _grids(3, 2)[2]
    est = CompletenessEstimator.load(stats_model, backend="onnx", calibration=False)
    image = est.preprocess(grid)
    maps, p = est.class_maps(image, est.side_input(grid))
    with torch.no_grad():
        shift = net.cls_stats(net.stats_term(torch.from_numpy(est.side_input(grid))[None]))[0].numpy()
    logits = maps.mean(axis=(1, 2)) + net.cls_head.bias.detach().numpy() + shift
    z = np.exp(logits - logits.max())
    assert p == pytest.approx(float(z[1] / z.sum()), abs=1e-5)
    module = ExportModule(net, net).eval()
    with torch.no_grad():
        tp = module(torch.from_numpy(image)[None, None], torch.from_numpy(est.side_input(grid))[None])[0]
    assert p == pytest.approx(float(tp[0]), abs=1e-5)
    # CAM (onnx) and Grad-CAM (torch) give the same heat with the side input too
    cam_heat = saliency_heat(est, grid, method="cam")[0]
    grad_heat = saliency_heat(net, grid, method="grad-cam", image_size=32)[0]
    np.testing.assert_allclose(cam_heat, grad_heat, atol=1e-4)


def test_decision_from_the_statistics_alone_keeps_an_image_classifier_for_saliency(tmp_path: Path) -> None:
    torch.manual_seed(2)
    net = create_model("tiny", task="two-head", image_size=32, stats="map-v1", decision="stats")
    grids = _grids(4, 3)
    x = torch.rand(4, 1, 32, 32).round() * 0.5 + 0.25
    s = torch.from_numpy(np.stack([map_stats_vector(g) for g in grids]))
    net.train()
    with torch.no_grad():
        for _ in range(3):
            net(x, s)
        net.cls_head.weight.normal_(0.0, 1.0)
    net.eval()
    out = net(x, s)
    assert set(out) == {"logits", "image_logits", "area"}
    # p does not depend on the image, only on the statistics
    torch.testing.assert_close(net(torch.zeros_like(x), s)["logits"], out["logits"])
    assert not torch.allclose(net(x, s * 3.0 + 1.0)["logits"], out["logits"])
    save_checkpoint(tmp_path / "model.pt", net)
    export_onnx(tmp_path, tmp_path / "model.onnx")
    est = CompletenessEstimator.load(tmp_path, calibration=False)
    with torch.no_grad():
        expected = torch.softmax(net(torch.from_numpy(np.stack([est.preprocess(g) for g in grids]))[:, None],
                                     s)["logits"], 1)[:, 1].numpy()
    np.testing.assert_allclose([p.p_explored for p in est.predict_many(grids)], expected, atol=1e-5)
    # the heat is the image classifier's (CAM from ONNX = Grad-CAM in torch), not zero
    cam_heat, _, _, p_cam = saliency_heat(est, grids[1], method="cam")
    grad_heat, _, _, p_grad = saliency_heat(net, grids[1], method="grad-cam", image_size=32)
    maps, _ = est.class_maps(est.preprocess(grids[1]), est.side_input(grids[1]))
    assert np.abs(maps).max() > 1e-3  # the image classifier's maps, not the (image-free) decision's
    np.testing.assert_allclose(cam_heat, grad_heat, atol=1e-4)
    assert p_cam == pytest.approx(p_grad, abs=1e-5) == pytest.approx(float(expected[1]), abs=1e-5)
    with pytest.raises(Exception, match="decision 'stats' needs a classifier and a side input"):
        create_model("tiny", task="two-head", image_size=32, decision="stats")
