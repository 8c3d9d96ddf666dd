"""The light install (requirements/main.lock: no torch, torchvision, timm or onnx) runs the model.

Each test runs Python in a subprocess in which the ``train`` extra's modules cannot be imported
(a meta-path hook, :mod:`blocked_imports`), as in a venv made from main.lock: ``predict`` (with
saliency: CAM from the ONNX model), ``replay``, ``demo``'s estimator path, ``info``, the ROS 2
node's module, and the commands that need torch (``train``, ``export``), which say so in one
``error:`` line and exit 2.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from blocked_imports import run_without
from mapcomplete.grid import Cell, OccupancyGrid
from mapcomplete.mapio import save_npz

TRAIN_EXTRA = ("torch", "torchvision", "timm", "onnx")
NO_TORCH = "assert not {'torch', 'timm', 'onnx', 'torchvision'} & set(sys.modules), sorted(sys.modules)\n"


def _room(path: Path, *, open_side: bool = True) -> Path:
    cells = np.full((100, 120), int(Cell.FREE), np.uint8)
    cells[0, :] = cells[-1, :] = cells[:, 0] = cells[:, -1] = int(Cell.OCCUPIED)
    if open_side:
        cells[30:70, 80:] = int(Cell.UNKNOWN)
    save_npz(OccupancyGrid(cells, 0.05), path)
    return path


def test_estimator_saliency_replay_and_node_module_without_torch(tmp_path: Path) -> None:
    maps = tmp_path / "maps"
    maps.mkdir()
    for i in range(3):
        _room(maps / f"map_{i}.npz", open_side=i < 2)
    code = f"""
import sys
from mapcomplete import CompletenessEstimator, compute_saliency, load_map
from mapcomplete.ros2 import CompletenessNode, StopMonitor, evaluate_grid, open_source, replay
est = CompletenessEstimator.load()
assert est.backend == "onnx" and est.has_class_maps
grid = load_map({str(maps / "map_0.npz")!r})
pred = est.predict(grid)
sal = compute_saliency(est, grid)
assert sal.settings["method"] == "cam" and sal.heat.shape == grid.shape
_, stream = open_source({str(maps)!r}, period_s=30.0)
result = replay(stream, est, criterion="cnn")
assert len(result.samples) == 3
try:
    est.torch_model
except Exception as exc:
    print("torch_model:", type(exc).__name__, exc)
{NO_TORCH}print("ok", pred.p_explored, len(sal.regions))
"""
    proc = run_without(TRAIN_EXTRA, code)
    assert proc.returncode == 0, proc.stderr
    assert "ok " in proc.stdout
    assert "torch_model: TrainExtraMissingError" in proc.stdout and "mapcomplete[train]" in proc.stdout


def test_cli_predict_info_replay_demo_without_torch(tmp_path: Path) -> None:
    room = _room(tmp_path / "room.npz")
    out = tmp_path / "demo_out"
    code = f"""
import contextlib, io, json, sys
from mapcomplete.cli.main import main
def run(*argv):
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(list(argv))
    return rc, buf.getvalue()
rc, text = run("predict", {str(room)!r}, "--json", "--saliency", {str(tmp_path / "s.png")!r})
assert rc == 0, rc
record = json.loads(text.splitlines()[0])
rc_info, _ = run("info", {str(room)!r}, "--json")
rc_replay, rows = run("replay", {str(tmp_path)!r}, "--json", "--period-s", "30")
rc_demo, demo = run("demo", "--max-time", "240", "--every", "60", "--out", {str(out)!r}, "--json")
{NO_TORCH}print(json.dumps({{"predict": record, "info": rc_info, "replay": rc_replay, "demo": rc_demo}}))
"""
    proc = run_without(TRAIN_EXTRA, code, timeout_s=600)
    assert proc.returncode == 0, proc.stderr
    res = json.loads(proc.stdout.strip().splitlines()[-1])
    assert (res["info"], res["replay"], res["demo"]) == (0, 0, 0)
    pred = res["predict"]
    assert 0.0 <= pred["p_explored"] <= 1.0 and "regions" in json.dumps(pred)
    assert (tmp_path / "s_room.png").is_file() or (tmp_path / "s.png").is_file()
    assert (out / "demo.json").is_file() and (out / "demo.png").is_file()


def test_torch_commands_say_install_the_train_extra(tmp_path: Path) -> None:
    code = f"""
import sys
from mapcomplete.cli.main import main
codes = [main(["train", "--config", "c.yaml", "--data", "d", "--out", {str(tmp_path / "m")!r}]),
         main(["export", {str(tmp_path)!r}, "--out", {str(tmp_path / "x.onnx")!r}]),
         main(["predict", {str(_room(tmp_path / "r.npz"))!r}, "--backend", "torch"]),
         main(["refit-decision", "--data", "d", "--out", {str(tmp_path / "n")!r}])]
print(codes)
"""
    proc = run_without(TRAIN_EXTRA, code)
    assert proc.stdout.strip() == "[2, 2, 2, 2]", proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert lines[3].startswith("error: mapcomplete refit-decision needs torch") and not (tmp_path / "n").exists()
    lines = lines[:3]
    assert len(lines) == 3 and all(line.startswith("error: ") and "pip install 'mapcomplete[train]'" in line
                                   for line in lines), proc.stderr
    assert lines[0].startswith("error: mapcomplete train needs torch")
    assert lines[1].startswith("error: mapcomplete export needs torch")
    assert not (tmp_path / "m").exists()


#: The modules that need the train extra at import time (each imports torch at its top level).
TRAIN_ONLY_MODULES = {"checkpoint", "data", "decision", "export", "nets", "side_input", "train"}


def test_only_train_modules_import_torch_at_their_top_level() -> None:
    """Everything else (infer, saliency, calibration, files, ...) imports torch, if at all, inside
    the function that needs it, so the light install can import it."""
    import ast

    src = Path(__file__).resolve().parents[1] / "src" / "mapcomplete"
    offenders = []
    for path in sorted(src.rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in tree.body:  # module level only (TYPE_CHECKING blocks are not executed)
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""] if isinstance(node, ast.ImportFrom) and node.level == 0 else [])
            if any(n.split(".")[0] in TRAIN_EXTRA for n in names):
                rel = path.relative_to(src)
                if not (rel.parts[0] == "model" and rel.stem in TRAIN_ONLY_MODULES):
                    offenders.append(str(rel))
    assert offenders == []
