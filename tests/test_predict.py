"""CompletenessEstimator and ``mapcomplete predict`` on good and bad map files."""

from __future__ import annotations

import json
import threading
from pathlib import Path

import numpy as np
import pytest
import torch
from PIL import Image

import mapcomplete.model.infer as infer
from mapcomplete.cli.main import main
from mapcomplete.errors import ModelError
from mapcomplete.grid import OccupancyGrid
from mapcomplete.mapio import save_npz, save_ros_map
from mapcomplete.model.checkpoint import save_checkpoint
from mapcomplete.model.export import export_onnx
from mapcomplete.model.infer import CompletenessEstimator, Prediction
from mapcomplete.model.nets import CompletenessNet, create_model
from test_model_store import four_rooms, reveal


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("model")
    torch.manual_seed(2)
    net = create_model("tiny", task="two-head", image_size=32).eval()
    save_checkpoint(root / "model.pt", net)
    export_onnx(root, root / "model.onnx")
    return root


def _grids() -> list[OccupancyGrid]:
    """Four maps of a 6 m x 6 m four-room flat, 1 to 4 rooms known (10 to 36 m2: judgeable)."""
    full = four_rooms(30)
    return [OccupancyGrid(reveal(full, k), 0.2) for k in (1, 2, 3, 4)]


def test_onnx_and_torch_backends_agree(model_dir: Path) -> None:
    onnx_est = CompletenessEstimator.load(model_dir, backend="onnx")
    torch_est = CompletenessEstimator.load(model_dir, backend="torch")
    assert CompletenessEstimator.load(model_dir).backend == "onnx"  # auto prefers ONNX
    assert onnx_est.image_size == torch_est.image_size == 32
    for g in _grids():
        a, b = onnx_est.predict(g), torch_est.predict(g)
        assert isinstance(a, Prediction)
        assert abs(a.p_explored - b.p_explored) <= 1e-4
        assert a.area_fraction is not None and b.area_fraction is not None
        assert abs(a.area_fraction - b.area_fraction) <= 1e-4
        assert 0.0 <= a.area_fraction <= 1.0 and a.latency_ms > 0
        assert a.explored == (a.p_explored >= 0.5) and a.threshold == 0.5


def test_threshold_decides_explored(model_dir: Path) -> None:
    g = _grids()[2]
    assert CompletenessEstimator.load(model_dir, threshold=0.0).predict(g).explored
    assert not CompletenessEstimator.load(model_dir, threshold=1.0).predict(g).explored
    with pytest.raises(ModelError, match="threshold"):
        CompletenessEstimator.load(model_dir, threshold=1.5)


def test_predict_many_equals_predict(model_dir: Path) -> None:
    est = CompletenessEstimator.load(model_dir)
    grids = _grids()
    many = est.predict_many(grids, batch_size=3)
    for g, m in zip(grids, many):
        one = est.predict(g)
        assert m.p_explored == pytest.approx(one.p_explored, abs=1e-5)
        assert m.area_fraction == pytest.approx(one.area_fraction, abs=1e-5)


def test_thread_safe_calls_give_the_serial_answers(model_dir: Path) -> None:
    for backend in ("onnx", "torch"):
        est = CompletenessEstimator.load(model_dir, backend=backend)
        grids = _grids() * 4
        serial = [est.predict(g).p_explored for g in grids]
        out: list[float | None] = [None] * len(grids)

        def work(i: int, e: CompletenessEstimator = est, gs: list[OccupancyGrid] = grids,
                 res: list[float | None] = out) -> None:
            res[i] = e.predict(gs[i]).p_explored

        threads = [threading.Thread(target=work, args=(i,)) for i in range(len(grids))]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        assert out == pytest.approx(serial, abs=1e-6)


def test_torch_model_for_saliency(model_dir: Path) -> None:
    est = CompletenessEstimator.load(model_dir / "model.onnx")
    net = est.torch_model
    assert isinstance(net, CompletenessNet) and not net.training and net.image_size == est.image_size


def test_map_without_known_cells_is_a_model_error(model_dir: Path) -> None:
    est = CompletenessEstimator.load(model_dir)
    with pytest.raises(ModelError, match="no known cell"):
        est.predict(OccupancyGrid.unknown((10, 10), 0.1))
    with pytest.raises(ModelError, match="map 1: has no known cell"):
        est.predict_many([_grids()[0], OccupancyGrid.unknown((4, 4), 0.1)])


def test_load_errors(model_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(infer, "DEFAULT_MODEL_DIR", tmp_path / "empty")
    with pytest.raises(ModelError, match="mapcomplete train"):
        CompletenessEstimator.load()
    with pytest.raises(ModelError, match="not found"):
        CompletenessEstimator.load(tmp_path / "nothing")
    (tmp_path / "torch_only").mkdir()
    save_checkpoint(tmp_path / "torch_only" / "model.pt", create_model("tiny", task="two-head", image_size=32))
    assert CompletenessEstimator.load(tmp_path / "torch_only").backend == "torch"
    with pytest.raises(ModelError, match="mapcomplete export"):
        CompletenessEstimator.load(tmp_path / "torch_only", backend="onnx")
    with pytest.raises(ModelError, match="backend"):
        CompletenessEstimator.load(model_dir, backend="tensorrt")


def _map_files(tmp_path: Path) -> dict[str, Path]:
    g = _grids()[1]
    files = {"npz": save_npz(g, tmp_path / "m.npz"), "yaml": save_ros_map(g, tmp_path / "m.yaml")}
    png = np.full(g.shape, 205, np.uint8)
    png[g.cells == 1] = 254
    png[g.cells == 2] = 0
    Image.fromarray(png[::-1]).save(tmp_path / "m.png")
    files["png"] = tmp_path / "m.png"
    return files


def test_cli_predict_json_lines(model_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    files = _map_files(tmp_path)
    rc = main(["predict", str(files["npz"]), str(files["yaml"]), str(files["png"]), "--resolution", "0.2",
               "--model", str(model_dir), "--threshold", "0.8", "--json"])
    assert rc == 0
    lines = capsys.readouterr().out.strip().splitlines()
    objs = [json.loads(line) for line in lines]
    assert [o["file"] for o in objs] == [str(files["npz"]), str(files["yaml"]), str(files["png"])]
    for o in objs:
        assert set(o) >= {"file", "p_explored", "explored", "area_fraction", "threshold", "model", "latency_ms",
                          "judgeable", "known_m2", "min_known_m2"}
        assert o["judgeable"] is True and o["known_m2"] == pytest.approx(480 * 0.04)  # two rooms known
        assert o["threshold"] == 0.8 and o["explored"] == (o["p_explored"] >= 0.8)
        assert o["model"].endswith("model.onnx")
    assert objs[0]["p_explored"] == pytest.approx(objs[1]["p_explored"], abs=1e-6)  # same map, two formats
    assert objs[0]["p_explored"] == pytest.approx(objs[2]["p_explored"], abs=1e-6)


def test_cli_predict_bad_files(model_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = tmp_path / "notes.yaml"
    text.write_text("just: [a, text, file\n")
    empty = save_npz(OccupancyGrid.unknown((6, 6), 0.1), tmp_path / "empty.npz")
    good = _map_files(tmp_path)["npz"]
    cases = [
        ([str(text)], ""),
        ([str(good), str(empty)], "no known cell"),
        ([str(tmp_path / "missing.npz")], "not found"),
        ([str(good), "--threshold", "2"], "threshold"),
        ([str(tmp_path / "m.png")], "resolution"),
    ]
    for argv, message in cases:
        capsys.readouterr()
        assert main(["predict", *argv, "--model", str(model_dir)]) == 2, argv
        captured = capsys.readouterr()
        err_lines = captured.err.strip().splitlines()
        assert len(err_lines) == 1 and err_lines[0].startswith("error:"), captured.err
        assert message in err_lines[0]
        assert captured.out == ""


def test_cli_predict_saliency_png(model_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    npz = _map_files(tmp_path)["npz"]
    out = tmp_path / "sal.png"
    assert main(["predict", str(npz), "--model", str(model_dir), "--saliency", str(out)]) == 0
    assert out.is_file() and out.stat().st_size > 1000
    assert "saliency" in capsys.readouterr().out


# ------------------------------------------------------------------ issue 17
def test_cli_predict_saliency_checks_the_output_before_predicting(
    model_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    npz = _map_files(tmp_path)["npz"]
    blocker = tmp_path / "file.txt"
    blocker.write_text("x")
    for out, message in ((blocker / "sub" / "s.png", "cannot create the folder"),
                         (tmp_path, "is a folder, not a file"),
                         (tmp_path / "s.jpg", "expected a .png file")):
        assert main(["predict", str(npz), "--model", str(model_dir), "--saliency", str(out)]) == 2
        captured = capsys.readouterr()
        lines = captured.err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"error: {out}: {message}"), captured.err
        assert captured.out == ""  # no prediction printed, then lost


def test_cli_predict_saliency_names_never_collide(model_dir: Path, tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    g = _grids()[1]
    a = save_npz(g, tmp_path / "A" / "map.npz")
    b = save_npz(_grids()[2], tmp_path / "B" / "map.npz")
    c = save_npz(g, tmp_path / "other.npz")
    out = tmp_path / "sal" / "s.png"
    assert main(["predict", str(a), str(b), str(c), str(a), "--model", str(model_dir),
                 "--saliency", str(out), "--json"]) == 0
    recs = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    paths = [Path(r["saliency"]) for r in recs]
    assert len(set(paths)) == 4, paths
    assert [p.name for p in paths] == ["s_A_map_1.png", "s_B_map.png", "s_other.png", "s_A_map_4.png"]
    assert all(p.is_file() and p.parent == out.parent for p in paths)
    assert paths[0].read_bytes() != paths[1].read_bytes()  # two maps, two images


def test_cli_predict_saliency_json_has_regions_and_frontiers(model_dir: Path, tmp_path: Path,
                                                            capsys: pytest.CaptureFixture[str]) -> None:
    cells = np.zeros((30, 30), np.uint8)
    cells[:, :15] = 1  # the left half is known free space, open to the unknown right half
    cells[0, :15] = cells[-1, :15] = cells[:, 0] = 2
    npz = save_npz(OccupancyGrid(cells, 0.2), tmp_path / "half.npz")
    out = tmp_path / "s.png"
    assert main(["predict", str(npz), "--model", str(model_dir), "--saliency", str(out), "--json"]) == 0
    rec = json.loads(capsys.readouterr().out)
    from mapcomplete.mapio import load_npz
    from mapcomplete.model.saliency import compute_saliency

    est = CompletenessEstimator.load(model_dir)
    want = compute_saliency(est, load_npz(npz)).to_dict()
    assert rec["saliency"] == str(out)
    for key in ("regions", "frontiers"):
        assert len(rec[key]) == len(want[key])
        for got, exp in zip(rec[key], want[key]):
            assert got.keys() == exp.keys()
            for k, v in exp.items():
                assert got[k] == (v if isinstance(v, list) else pytest.approx(v)), (key, k)
    assert rec["frontiers"], "the half-known map has frontiers"
    for r in rec["regions"]:
        assert {"centroid_x_m", "centroid_y_m", "area_m2", "score"} <= set(r)
    scores = [r["score"] for r in rec["regions"]]
    assert scores == sorted(scores, reverse=True)
    assert [f["score"] for f in rec["frontiers"]] == sorted((f["score"] for f in rec["frontiers"]), reverse=True)


def test_tiny_map_is_not_judgeable(model_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    one = OccupancyGrid(np.full((1, 1), 1, np.uint8), 0.05)
    est = CompletenessEstimator.load(model_dir, threshold=0.0)  # every judgeable map is explored
    assert est.min_known_m2 == infer.DEFAULT_MIN_KNOWN_M2 == 5.0
    pred = est.predict(one)
    assert pred.judgeable is False and pred.explored is False
    assert pred.known_m2 == pytest.approx(0.0025) and pred.min_known_m2 == 5.0
    big = _grids()[3]
    assert big.known_mask.sum() * big.cell_area_m2 >= 5.0
    ok = est.predict(big)
    assert ok.judgeable is True and ok.explored is True
    assert [p.judgeable for p in est.predict_many([one, big])] == [False, True]
    assert CompletenessEstimator.load(model_dir, threshold=0.0, min_known_m2=0.0).predict(one).explored is True
    with pytest.raises(ModelError, match="min_known_m2"):
        CompletenessEstimator.load(model_dir, min_known_m2=-1.0)
    # The CLI shows it.
    f = save_npz(one, tmp_path / "one.npz")
    assert main(["predict", str(f), "--model", str(model_dir), "--threshold", "0", "--json"]) == 0
    rec = json.loads(capsys.readouterr().out)
    assert rec["judgeable"] is False and rec["explored"] is False and rec["min_known_m2"] == 5.0
    assert main(["predict", str(f), "--model", str(model_dir), "--threshold", "0"]) == 0
    text = capsys.readouterr().out
    assert "not-judgeable" in text and "0.00 m2 known < min_known_m2 5 m2" in text
    assert main(["predict", str(f), "--model", str(model_dir), "--threshold", "0", "--min-known-m2", "0",
                 "--json"]) == 0
    rec = json.loads(capsys.readouterr().out)
    assert rec["judgeable"] is True and rec["explored"] is True
