"""ONNX export: onnxruntime and PyTorch agree; layouts with one or two networks."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
import pytest
import torch

from mapcomplete.cli.main import main
from mapcomplete.errors import ModelError
from mapcomplete.model.checkpoint import save_checkpoint
from mapcomplete.model.export import ExportModule, export_onnx
from mapcomplete.model.nets import create_model


def _images(n: int, size: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return (rng.integers(0, 3, (n, 1, size, size)) * 0.5).astype(np.float32)


def _run(path: Path, x: np.ndarray) -> list[np.ndarray]:
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    return sess.run(None, {"image": x})


@pytest.mark.parametrize("name,size", [("tiny", 32), ("mobilenetv3_small_050", 64)])
def test_onnx_matches_pytorch(name: str, size: int, tmp_path: Path) -> None:
    torch.manual_seed(5)
    net = create_model(name, task="two-head", image_size=size)
    net.train()
    with torch.no_grad():  # move the batch-norm statistics away from their defaults
        for _ in range(3):
            net(torch.from_numpy(_images(8, size, 1)))
    net.eval()
    save_checkpoint(tmp_path / "model.pt", net)
    onnx_path = export_onnx(tmp_path, tmp_path / "model.onnx")
    ref = ExportModule(net, net).eval()
    for batch in (1, 5):  # dynamic batch
        x = _images(batch, size, batch)
        p, a, maps = _run(onnx_path, x)
        with torch.no_grad():
            tp, ta = ref(torch.from_numpy(x))
        assert p.shape == a.shape == (batch,) and maps.shape[:2] == (batch, 2)
        assert np.abs(p - tp.numpy()).max() <= 1e-4
        assert np.abs(a - ta.numpy()).max() <= 1e-4
        assert ((p >= 0) & (p <= 1)).all() and ((a >= 0) & (a <= 1)).all()
    meta = {m.key: m.value for m in onnx.load(str(onnx_path)).metadata_props}
    assert meta["format"] == "mapcomplete-onnx" and meta["image_size"] == str(size)


def test_separate_classifier_and_regressor_become_one_graph(tmp_path: Path) -> None:
    torch.manual_seed(0)
    c = create_model("tiny", task="classifier", image_size=32).eval()
    r = create_model("tiny", task="regressor", image_size=32).eval()
    save_checkpoint(tmp_path / "m" / "classifier" / "model.pt", c)
    save_checkpoint(tmp_path / "m" / "regressor" / "model.pt", r)
    out = export_onnx(tmp_path / "m", tmp_path / "both.onnx")
    x = _images(3, 32, 0)
    p, a, _ = _run(out, x)
    with torch.no_grad():
        tx = torch.from_numpy(x)
        np.testing.assert_allclose(p, torch.softmax(c(tx)["logits"], 1)[:, 1].numpy(), atol=1e-4)
        np.testing.assert_allclose(a, r(tx)["area"].clamp(0, 1).numpy(), atol=1e-4)


def test_classifier_only_model_has_no_area_fraction(tmp_path: Path) -> None:
    save_checkpoint(tmp_path / "model.pt", create_model("tiny", task="classifier", image_size=32).eval())
    out = export_onnx(tmp_path / "model.pt", tmp_path / "c.onnx")
    sess = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    assert [o.name for o in sess.get_outputs()] == ["p_explored", "class_maps"]


def test_export_errors(tmp_path: Path) -> None:
    with pytest.raises(ModelError, match="no model.pt"):
        export_onnx(tmp_path, tmp_path / "x.onnx")
    bad = tmp_path / "bad.pt"
    torch.save({"weights": torch.zeros(2)}, bad)
    with pytest.raises(ModelError, match="not a mapcomplete model checkpoint"):
        export_onnx(bad, tmp_path / "x.onnx")
    save_checkpoint(tmp_path / "r" / "model.pt", create_model("tiny", task="regressor", image_size=32))
    with pytest.raises(ModelError, match="no classifier"):
        export_onnx(tmp_path / "r", tmp_path / "x.onnx")
    assert not (tmp_path / "x.onnx").exists()


def test_cli_export(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    save_checkpoint(tmp_path / "model.pt", create_model("tiny", task="two-head", image_size=32).eval())
    assert main(["export", str(tmp_path)]) == 0
    assert (tmp_path / "model.onnx").is_file()
    assert capsys.readouterr().out.strip() == str(tmp_path / "model.onnx")
