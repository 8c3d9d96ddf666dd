"""CAM from the ONNX ``class_maps`` output equals PyTorch Grad-CAM (global pool + linear head)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from mapcomplete.errors import ModelError
from mapcomplete.grid import Cell, OccupancyGrid
from mapcomplete.model.calibration import fingerprint_mismatch, load_calibration
from mapcomplete.model.checkpoint import save_checkpoint
from mapcomplete.model.export import export_onnx
from mapcomplete.model.infer import DEFAULT_MODEL_DIR, CompletenessEstimator
from mapcomplete.model.nets import create_model
from mapcomplete.model.saliency import (
    class_activation_map,
    compute_saliency,
    saliency_heat,
    upsample_bilinear,
)

F, O, U = int(Cell.FREE), int(Cell.OCCUPIED), int(Cell.UNKNOWN)


def _maps(n: int, seed: int, size: int = 48) -> list[OccupancyGrid]:
    """Walled buildings with random unknown blocks (some maps fully known)."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        cells = np.full((size, size + 8 * (i % 3)), F, np.uint8)
        cells[0, :] = cells[-1, :] = cells[:, 0] = cells[:, -1] = O
        cells[size // 2, 5:-5] = O
        for _ in range(i % 4):
            r, c = rng.integers(1, size - 12, 2)
            cells[r : r + 10, c : c + 10] = U
        out.append(OccupancyGrid(cells, 0.1))
    return out


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 'tiny' two-head model with moved batch-norm statistics, as model.pt + model.onnx."""
    torch.manual_seed(3)
    net = create_model("tiny", task="two-head", image_size=64)
    net.train()
    with torch.no_grad():
        for _ in range(3):
            net(torch.rand(8, 1, 64, 64).round() * 0.5 + 0.25)
    net.eval()
    with torch.no_grad():  # head weights of both signs: heat on some cells, none on others
        net.cls_head.weight.normal_(0.0, 1.0)
    d = tmp_path_factory.mktemp("cam_model")
    save_checkpoint(d / "model.pt", net)
    export_onnx(d, d / "model.onnx")
    return d


@pytest.mark.parametrize(("h", "w", "size"), [(4, 4, 128), (2, 2, 64), (3, 5, 40), (8, 8, 8), (1, 1, 16)])
def test_upsample_bilinear_is_torch_interpolate(h: int, w: int, size: int) -> None:
    a = np.random.default_rng(h * w + size).normal(size=(h, w)).astype(np.float32)
    ref = torch.nn.functional.interpolate(torch.from_numpy(a)[None, None], size=(size, size), mode="bilinear",
                                          align_corners=False)[0, 0].numpy()
    np.testing.assert_allclose(upsample_bilinear(a, size), ref, atol=1e-6, rtol=0)


def test_class_maps_are_the_head_at_every_cell(model_dir: Path) -> None:
    """Their spatial mean plus the head's bias is the two logits: log(p / (1 - p)) = z_1 - z_0."""
    est = CompletenessEstimator.load(model_dir, backend="onnx")
    assert est.has_class_maps
    net = est.torch_model
    bias = net.cls_head.bias.detach().numpy()
    for g in _maps(6, 1):
        image = est.preprocess(g)
        maps, p = est.class_maps(image)
        with torch.no_grad():
            logits = net(torch.from_numpy(image)[None, None])["logits"][0].numpy()
        np.testing.assert_allclose(maps.mean(axis=(1, 2)) + bias, logits, atol=1e-4)
        assert p == pytest.approx(float(est.run_images(image[None, None])[0][0]), abs=1e-7)
        assert np.log(p / (1 - p)) == pytest.approx(logits[1] - logits[0], abs=1e-3)


@pytest.mark.parametrize("target", ["class_logit", "log_odds"])
def test_cam_equals_grad_cam(model_dir: Path, target: str) -> None:
    est = CompletenessEstimator.load(model_dir, backend="onnx")
    n_heat = 0
    for g in _maps(8, 2):
        hc, ic, tc, pc = saliency_heat(est, g, target=target, method="cam")  # type: ignore[arg-type]
        hg, ig, tg, pg = saliency_heat(est, g, target=target, method="grad-cam")  # type: ignore[arg-type]
        assert tc == tg and ic.shape == ig.shape == (64, 64) and hc.shape == g.shape
        assert np.abs(ic - ig).max() <= 1e-5 and np.abs(hc - hg).max() <= 1e-5
        assert pc == pytest.approx(pg, abs=1e-5)
        n_heat += int(ic.max() > 0)
    assert n_heat >= 2  # not only all-zero heat maps


def test_auto_takes_cam_when_the_onnx_model_has_class_maps(model_dir: Path) -> None:
    est = CompletenessEstimator.load(model_dir, backend="onnx")
    g = _maps(4, 3)[3]
    assert compute_saliency(est, g, frontiers=[]).settings["method"] == "cam"
    assert compute_saliency(est, g, frontiers=[], method="grad-cam").settings["method"] == "grad-cam"
    torch_est = CompletenessEstimator.load(model_dir, backend="torch")
    assert not torch_est.has_class_maps
    assert compute_saliency(torch_est, g, frontiers=[]).settings["method"] == "grad-cam"
    with pytest.raises(ModelError, match="class_maps output"):
        saliency_heat(torch_est, g, method="cam")
    with pytest.raises(ModelError, match="method"):
        saliency_heat(est, g, method="gradcam")  # type: ignore[arg-type]


def test_class_activation_map_checks() -> None:
    m = np.array([[[1.0, -2.0]], [[0.5, -4.0]]], np.float32)  # [2, 1, 2]
    np.testing.assert_array_equal(class_activation_map(m), [[1.0, 0.0]])
    np.testing.assert_array_equal(class_activation_map(m, target="log_odds"), [[0.5, 2.0]])
    with pytest.raises(ModelError, match=r"\[2, h, w\]"):
        class_activation_map(np.zeros((3, 2, 2)))


def test_shipped_model_has_class_maps_and_its_calibration() -> None:
    """The shipped ONNX was re-exported with class_maps from the shipped model.pt; its
    calibration.json still applies (its fingerprint names the new model.onnx)."""
    est = CompletenessEstimator.load()
    assert est.has_class_maps and est.calibration is not None
    # the shipped calibration keeps the network's Â (an area map fitted on real val floors did not
    # carry to the test floors: docs/evaluation.md)
    assert est.calibration.area_calibration is not None and est.calibration.area_calibration.method == "identity"
    assert fingerprint_mismatch(load_calibration(DEFAULT_MODEL_DIR / "calibration.json"), DEFAULT_MODEL_DIR) is None
    for g in _maps(3, 4, size=120):
        hc, ic, _, pc = saliency_heat(est, g, method="cam")
        hg, ig, _, pg = saliency_heat(est, g, method="grad-cam")
        assert np.abs(ic - ig).max() <= 1e-5 and pc == pytest.approx(pg, abs=1e-5)
