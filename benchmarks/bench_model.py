"""Latency per map on one CPU core, default model vs the reference setup; training speed.

    python benchmarks/bench_model.py [--reps 30]

For the default model (the shipped one in src/mapcomplete/data/model when present, else
configs/default.yaml with random weights: latency does not depend on the weights) and for
the reference setup (EfficientNet-B1 at 500 x 500), through PyTorch (torch.set_num_threads(1))
and ONNX (onnxruntime, intra_op_num_threads=1): median milliseconds of
``CompletenessEstimator.predict`` on a 36 x 32 m partial map at 0.05 m (720 x 640 cells),
preprocessing included. Training images/s (two-head, Adam, 2 threads) for both setups.
Targets: default < 10 ms/map via ONNX, >= 20x faster than the reference.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import emit  # noqa: E402
from bench_backbones import train_speed  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def partial_map() -> Any:
    """A 720 x 640-cell office-like partial map (rooms 4 m, walls, the east third unknown)."""
    from mapcomplete.grid import Cell, OccupancyGrid

    rows, cols, room = 720, 640, 80
    cells = np.full((rows, cols), int(Cell.FREE), np.uint8)
    cells[::room, :] = int(Cell.OCCUPIED)
    cells[:, ::room] = int(Cell.OCCUPIED)
    cells[-1, :] = cells[:, -1] = int(Cell.OCCUPIED)
    for r in range(room // 2, rows, room):  # doors
        cells[r - 8 : r + 8, ::room] = int(Cell.FREE)
    cells[:, 430:] = int(Cell.UNKNOWN)
    return OccupancyGrid(cells, 0.05)


def _median_ms(fn: Any, reps: int) -> float:
    fn()
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(times)


def _model_dir(tmp: Path, name: str, size: int, source: Path | None) -> Path:
    from mapcomplete.model.checkpoint import save_checkpoint
    from mapcomplete.model.export import export_onnx
    from mapcomplete.model.nets import create_model

    out = tmp / f"{name}_{size}"
    if source is not None:
        export_onnx(source, out / "model.onnx")
        (out / "model.pt").write_bytes((source / "model.pt").read_bytes())
        return out
    torch.manual_seed(0)
    save_checkpoint(out / "model.pt", create_model(name, task="two-head", image_size=size).eval())
    export_onnx(out, out / "model.onnx")
    return out


def latency(model_dir: Path, grid: Any, reps: int) -> dict[str, float]:
    from mapcomplete.model.infer import CompletenessEstimator

    res = {}
    for backend in ("onnx", "torch"):
        est = CompletenessEstimator.load(model_dir, backend=backend, num_threads=1)
        res[f"{backend}_ms_per_map_1core"] = round(_median_ms(lambda e=est: e.predict(grid), reps), 2)
    est = CompletenessEstimator.load(model_dir, backend="onnx", num_threads=1)
    res["preprocess_ms"] = round(_median_ms(lambda e=est: e.preprocess(grid), reps), 2)
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--reps", type=int, default=30)
    ap.add_argument("--reference-reps", type=int, default=5)
    args = ap.parse_args()
    from mapcomplete.model.infer import DEFAULT_MODEL_DIR
    from mapcomplete.model.train import load_config

    default = load_config(ROOT / "configs" / "default.yaml")
    reference = load_config(ROOT / "configs" / "reference.yaml")
    shipped = DEFAULT_MODEL_DIR if (DEFAULT_MODEL_DIR / "model.pt").is_file() else None
    grid = partial_map()
    with tempfile.TemporaryDirectory() as tmp:
        d_dir = _model_dir(Path(tmp), default.model, default.image_size, shipped)
        r_dir = _model_dir(Path(tmp), reference.model, reference.image_size, None)
        d_lat = latency(d_dir, grid, args.reps)
        r_lat = latency(r_dir, grid, args.reference_reps)
    d_train = train_speed(default.model, default.image_size, batch=default.batch_size, steps=3, threads=2)
    r_train = train_speed(reference.model, reference.image_size, batch=reference.batch_size, steps=1, threads=2)
    figures = {
        "map_cells": list(grid.shape),
        "default": {"model": default.model, "image_size": default.image_size,
                    "weights": "shipped" if shipped else "random", **d_lat,
                    "train_images_per_s_2threads": round(d_train, 2)},
        "reference": {"model": reference.model, "image_size": reference.image_size, "weights": "random", **r_lat,
                      "train_images_per_s_2threads": round(r_train, 2)},
        "speedup_onnx": round(r_lat["onnx_ms_per_map_1core"] / d_lat["onnx_ms_per_map_1core"], 1),
        "speedup_torch": round(r_lat["torch_ms_per_map_1core"] / d_lat["torch_ms_per_map_1core"], 1),
        "targets": {"default_onnx_below_10ms": d_lat["onnx_ms_per_map_1core"] < 10.0,
                    "speedup_at_least_20x": r_lat["onnx_ms_per_map_1core"] >= 20 * d_lat["onnx_ms_per_map_1core"]},
    }
    emit("bench_model", figures)


if __name__ == "__main__":
    main()
