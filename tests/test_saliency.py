"""Grad-CAM saliency: shape, alignment in the grid frame, thread safety, rendering, JSON."""

from __future__ import annotations

import json
import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import torch
from PIL import Image
from torch import nn

from mapcomplete.errors import GridError, ModelError
from mapcomplete.grid import Cell, OccupancyGrid, Pose2D
from mapcomplete.model.saliency import compute_saliency, render_saliency, saliency_heat

F, O, U = int(Cell.FREE), int(Cell.OCCUPIED), int(Cell.UNKNOWN)


class UnknownDetectorNet(nn.Module):
    """Hand-built net of the CompletenessNet shape whose not-explored logit grows with unknown pixels.

    Backbone: 1x1 conv + ReLU gives [relu(2x - 0.5), relu(2x - 1.5)], a 1x1 conv + ReLU
    combines them into relu(a - 3b): 0.5 on unknown pixels (0.5), 0 on free (1) and
    obstacle (0) pixels; an average pool of ``stride`` shrinks the feature map.
    Head: global mean, Linear -> logits (8 z, -8 z + 0.1): class 0 = not-explored.
    """

    def __init__(self, *, stride: int = 1) -> None:
        super().__init__()
        conv1 = nn.Conv2d(1, 2, kernel_size=1)
        conv2 = nn.Conv2d(2, 1, kernel_size=1)
        with torch.no_grad():
            conv1.weight.copy_(torch.tensor([2.0, 2.0]).view(2, 1, 1, 1))
            conv1.bias.copy_(torch.tensor([-0.5, -1.5]))
            conv2.weight.copy_(torch.tensor([1.0, -3.0]).view(1, 2, 1, 1))
            conv2.bias.zero_()
        layers: list[nn.Module] = [conv1, nn.ReLU(), conv2, nn.ReLU()]
        if stride > 1:
            layers.append(nn.AvgPool2d(stride))
        self.backbone = nn.Sequential(*layers)
        self.pool = nn.AdaptiveAvgPool2d(1)
        self.cls_head = nn.Linear(1, 2)
        self.reg_head = nn.Linear(1, 1)
        with torch.no_grad():
            self.cls_head.weight.copy_(torch.tensor([[8.0], [-8.0]]))
            self.cls_head.bias.copy_(torch.tensor([0.0, 0.1]))
        self.eval()

    def forward(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        z = self.pool(self.backbone(x)).flatten(1)
        return {"logits": self.cls_head(z), "area": torch.relu(self.reg_head(z)).squeeze(1)}


@dataclass(frozen=True)
class _Estimator:
    """The two attributes compute_saliency reads from a CompletenessEstimator."""

    torch_model: nn.Module
    image_size: int


def room_map(*, missing: str, rows: int = 40, cols: int = 40) -> OccupancyGrid:
    """A walled building, all free and known except one room (8 x 8 cells) left unknown."""
    cells = np.full((rows, cols), F, np.uint8)
    cells[0, :] = cells[-1, :] = O
    cells[:, 0] = cells[:, -1] = O
    r0 = rows // 2 - 4
    c0 = 3 if missing == "left" else cols - 11
    cells[r0 : r0 + 8, c0 : c0 + 8] = U
    return OccupancyGrid(cells, 0.1, Pose2D(-2.0, 1.0, 0.0))


@pytest.mark.parametrize("stride", [1, 4])
@pytest.mark.parametrize("side", ["left", "right"])
def test_maximum_lies_on_the_missing_room(side: str, stride: int) -> None:
    grid = room_map(missing=side)
    res = compute_saliency(UnknownDetectorNet(stride=stride), grid, image_size=32, frontiers=[])
    assert res.heat.shape == grid.shape and res.heat.dtype == np.float32
    assert res.image_heat.shape == (32, 32)
    assert float(res.heat.max()) == pytest.approx(1.0) and float(res.heat.min()) >= 0.0
    r, c = np.unravel_index(int(np.argmax(res.heat)), res.heat.shape)
    assert 16 <= r < 24
    assert (c < 20) if side == "left" else (c >= 20)
    left, right = res.heat[:, :20].sum(), res.heat[:, 20:].sum()
    assert (left > 5 * right) if side == "left" else (right > 5 * left)
    # the best region is the missing room: centroid near its centre in metres
    top = res.regions[0]
    cx = -2.0 + 0.1 * (7.0 if side == "left" else 33.0)  # room cols 3..10 or 29..36, centre col 6.5/32.5
    assert top.centroid_x_m == pytest.approx(cx, abs=0.25)
    assert top.centroid_y_m == pytest.approx(1.0 + 0.1 * 20.0, abs=0.25)
    assert res.peak_x_m is not None and (res.peak_x_m < -0.0) == (side == "left")
    assert 0.0 < res.p_explored < 0.5  # unknown pixels push towards not-explored


def test_heat_is_mapped_back_through_crop_pad_and_resize() -> None:
    # 20 x 40 grid; known window rows 5..13 (h 8) x cols 10..26 (w 16) -> square side 16 from
    # row 1 (4 rows of padding above), col 10; size 8 -> 2 x 2 cells per pixel.
    cells = np.zeros((20, 40), np.uint8)
    cells[5:13, 10:26] = F
    cells[5, 10:26] = O
    cells[7:9, 20:24] = U  # pocket aligned with the 2 x 2 pixel blocks
    grid = OccupancyGrid(cells, 0.05, Pose2D(3.0, 4.0, 0.0))
    heat, image_heat, tf, _ = saliency_heat(UnknownDetectorNet(stride=1), grid, image_size=8)
    assert (tf.row0, tf.col0, tf.side_cells, tf.size) == (1, 10, 16, 8)
    expected = np.zeros((20, 40), np.float32)
    expected[1:5, 10:26] = 1.0  # padding above the known window (unknown pixels)
    expected[13:17, 10:26] = 1.0  # padding below
    expected[7:9, 20:24] = 1.0  # the pocket
    np.testing.assert_array_equal(heat, expected)
    # in the image: rows 0-1 and 6-7 are padding, the pocket is pixel row 3, cols 5-6
    exp_img = np.zeros((8, 8), np.float32)
    exp_img[0:2, :] = exp_img[6:8, :] = 1.0
    exp_img[3, 5:7] = 1.0
    np.testing.assert_array_equal(image_heat, exp_img)


def test_fully_known_map_has_no_heat_and_no_region(tmp_path: Path) -> None:
    cells = np.full((12, 12), F, np.uint8)
    cells[0, :] = O
    grid = OccupancyGrid(cells, 0.1)
    res = compute_saliency(UnknownDetectorNet(), grid, image_size=16, frontiers=[])
    assert float(res.heat.max()) == 0.0 and res.regions == [] and res.peak_x_m is None
    assert res.p_explored == pytest.approx(float(torch.softmax(torch.tensor([0.0, 0.1]), 0)[1]))
    render_saliency(grid, res, tmp_path / "blank.png")  # renders without heat


def test_estimator_like_object_and_log_odds_target() -> None:
    grid = room_map(missing="left")
    net = UnknownDetectorNet(stride=4)
    a = compute_saliency(_Estimator(net, 32), grid, frontiers=[])
    b = compute_saliency(net, grid, image_size=32, target="log_odds", frontiers=[])
    # with a linear head on a mean pool both targets give the same map up to scale
    np.testing.assert_allclose(a.heat, b.heat, atol=1e-6)
    assert a.target == "class_logit" and b.target == "log_odds"


def test_frontiers_are_ranked_by_the_heat_next_to_them() -> None:
    @dataclass(frozen=True)
    class Fr:
        cells: np.ndarray
        goal: tuple[int, int]
        size_m: float

    grid = room_map(missing="left")  # room rows 16..23, cols 3..10; free cells around it
    by_room = Fr(np.array([[16, 11], [17, 11]]), (16, 11), 0.2)
    elsewhere = Fr(np.array([[5, 30]]), (5, 30), 0.1)
    res = compute_saliency(UnknownDetectorNet(), grid, image_size=40, frontiers=[elsewhere, by_room])
    assert [f.index for f in res.frontier_ranking] == [1, 0]
    assert res.frontier_ranking[0].score > 0.5 and res.frontier_ranking[1].score == 0.0
    d = json.loads(json.dumps(res.to_dict()))
    assert d["frontiers"][0]["goal_x_m"] == pytest.approx(-2.0 + 1.15)
    assert d["regions"][0]["area_m2"] > 0.3 and d["target_class"] == "not-explored"
    assert d["p_explored"] + d["p_not_explored"] == pytest.approx(1.0)


def test_hooks_are_removed_and_threads_do_not_mix() -> None:
    net = UnknownDetectorNet(stride=4)
    grids = [room_map(missing="left"), room_map(missing="right")] * 4
    serial = [compute_saliency(net, g, image_size=32, frontiers=[]).heat for g in grids]
    out: dict[int, np.ndarray] = {}

    def work(i: int) -> None:
        out[i] = compute_saliency(net, grids[i], image_size=32, frontiers=[]).heat

    threads = [threading.Thread(target=work, args=(i,)) for i in range(len(grids))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for i, h in enumerate(serial):
        np.testing.assert_array_equal(out[i], h)
    assert len(net.backbone._forward_hooks) == 0
    assert all(p.grad is None for p in net.parameters())


def test_render_writes_a_png_with_the_overlay(tmp_path: Path) -> None:
    grid = room_map(missing="right", rows=30, cols=50)
    res = compute_saliency(UnknownDetectorNet(stride=2), grid, image_size=32, frontiers=[])
    out = render_saliency(grid, res, tmp_path / "sub" / "sal.png", title="room")
    assert out.exists() and list((tmp_path / "sub").iterdir()) == [out]  # no temp file left
    with Image.open(out) as im:
        assert im.format == "PNG" and im.size[0] > 200
        arr = np.asarray(im.convert("RGB"), np.int32)
    # the heat colour (inferno: red/orange/yellow) is present: pixels with R much above B
    assert int(((arr[..., 0] - arr[..., 2]) > 80).sum()) > 50
    with pytest.raises(GridError, match=".png"):
        render_saliency(grid, res, tmp_path / "sal.jpg")


def test_bad_inputs_raise_project_errors() -> None:
    net = UnknownDetectorNet()
    grid = room_map(missing="left")
    with pytest.raises(ModelError, match="image_size"):
        compute_saliency(net, grid, frontiers=[])
    with pytest.raises(ModelError, match="training mode"):
        compute_saliency(UnknownDetectorNet().train(), grid, image_size=16, frontiers=[])
    with pytest.raises(ModelError, match="backbone"):
        compute_saliency(nn.Linear(2, 2).eval(), grid, image_size=16, frontiers=[])
    with pytest.raises(ModelError, match="target"):
        compute_saliency(net, grid, image_size=16, target="nope", frontiers=[])  # type: ignore[arg-type]
    with pytest.raises(GridError, match="no known cell"):
        compute_saliency(net, OccupancyGrid.unknown((5, 5), 0.1), image_size=16, frontiers=[])
    with pytest.raises(GridError, match="OccupancyGrid"):
        compute_saliency(net, np.zeros((5, 5)), image_size=16, frontiers=[])  # type: ignore[arg-type]


def _trained_tiny_net() -> nn.Module:
    """The registered "tiny" CompletenessNet, trained for 80 steps (~1 s) to call a map with an
    unknown 8 x 8 room anywhere not-explored and the same map fully known explored."""
    from mapcomplete.grid.image import map_to_model_image
    from mapcomplete.model.nets import create_model

    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    images, labels = [], []
    for i in range(128):
        missing = i % 2 == 0
        g = _walled(48, room=(int(rng.integers(2, 38)), int(rng.integers(2, 38))) if missing else None)
        images.append(map_to_model_image(g, size=64)[0])
        labels.append(0 if missing else 1)
    x = torch.tensor(np.stack(images))[:, None]
    y = torch.tensor(labels)
    net = create_model("tiny", task="classifier", image_size=64)
    opt = torch.optim.Adam(net.parameters(), lr=3e-3)
    for _ in range(80):
        idx = torch.randint(0, len(labels), (32,))
        loss = nn.functional.cross_entropy(net(x[idx])["logits"], y[idx])
        opt.zero_grad()
        loss.backward()
        opt.step()
    return net.eval()


def _walled(n: int, *, room: tuple[int, int] | None) -> OccupancyGrid:
    cells = np.full((n, n), F, np.uint8)
    cells[0, :] = cells[-1, :] = O
    cells[:, 0] = cells[:, -1] = O
    if room is not None:
        r0, c0 = room
        cells[r0 : r0 + 8, c0 : c0 + 8] = U
    return OccupancyGrid(cells, 0.1)


def test_trained_tiny_model_points_at_the_missing_room() -> None:
    net = _trained_tiny_net()
    for c0, side in ((3, "left"), (37, "right")):
        for r0 in (4, 20, 36):
            res = compute_saliency(net, _walled(48, room=(r0, c0)), frontiers=[])  # image size 64
            assert res.image_heat.shape == (64, 64) and res.p_explored < 0.5
            _, c = np.unravel_index(int(np.argmax(res.heat)), res.heat.shape)
            assert (c < 24) == (side == "left"), (r0, c0, c)
    assert compute_saliency(net, _walled(48, room=None), frontiers=[]).p_explored > 0.5
