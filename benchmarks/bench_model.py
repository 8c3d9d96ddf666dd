"""Latency per map on one CPU core, default model vs the reference setup; training speed.

    python benchmarks/bench_model.py [--reps 30] [--also NAME@SIZE ...] [--skip-reference]

For the default model (the shipped one in src/mapcomplete/data/model when present, else
configs/default.yaml with random weights: latency does not depend on the weights) and for
the reference setup (EfficientNet-B1 at 500 x 500), through PyTorch (torch.set_num_threads(1))
and ONNX (onnxruntime, intra_op_num_threads=1): median milliseconds of
``CompletenessEstimator.predict`` on a 36 x 32 m partial map at 0.05 m (720 x 640 cells),
preprocessing included. Training images/s (two-head, Adam, 2 threads) for both setups.
Targets: default < 10 ms/map via ONNX, >= 20x faster than the reference.
``onnx_cpu_ms_per_map_1core`` is the CPU time of the same call (``time.process_time``): on a
machine shared with other jobs it is what an unshared core would give.
``--also efficientnet_lite0@128`` times further backbones the same way (random weights,
two-head; training images/s at batch 32 on 2 threads and images per CPU second on 1 thread,
with ``--also-freeze-blocks`` frozen as a fine-tuning config would).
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
from bench_backbones import train_cpu_rate, train_speed  # noqa: E402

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


def _median_ms(fn: Any, reps: int, clock: Any = time.perf_counter) -> float:
    fn()
    times = []
    for _ in range(reps):
        t0 = clock()
        fn()
        times.append(clock() - t0)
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
    # CPU time of the one-thread ONNX call: what an unshared core gives, on a busy machine too
    res["onnx_cpu_ms_per_map_1core"] = round(_median_ms(lambda e=est: e.predict(grid), reps, time.process_time), 2)
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--reps", type=int, default=30)
    ap.add_argument("--reference-reps", type=int, default=5)
    ap.add_argument("--also", nargs="*", default=[], metavar="NAME@SIZE",
                    help="further backbones to time like the default, e.g. efficientnet_lite0@128")
    ap.add_argument("--also-freeze-blocks", type=int, default=0, help="frozen blocks for the --also training speed")
    ap.add_argument("--skip-reference", action="store_true", help="do not time the (slow) reference setup")
    ap.add_argument("--train-steps", type=int, default=3, help="timed training steps of each 128 px setup")
    args = ap.parse_args()
    also = []
    for spec in args.also:
        name, _, size = spec.partition("@")
        also.append((name, int(size or 128)))
    from mapcomplete.model.infer import DEFAULT_MODEL_DIR
    from mapcomplete.model.train import load_config

    default = load_config(ROOT / "configs" / "default.yaml")
    reference = load_config(ROOT / "configs" / "reference.yaml")
    shipped = DEFAULT_MODEL_DIR if (DEFAULT_MODEL_DIR / "model.pt").is_file() else None
    grid = partial_map()
    extra: list[dict[str, Any]] = []
    r_lat: dict[str, float] | None = None
    with tempfile.TemporaryDirectory() as tmp:
        d_dir = _model_dir(Path(tmp), default.model, default.image_size, shipped)
        d_lat = latency(d_dir, grid, args.reps)
        if not args.skip_reference:
            r_dir = _model_dir(Path(tmp), reference.model, reference.image_size, None)
            r_lat = latency(r_dir, grid, args.reference_reps)
        for name, size in also:
            lat = latency(_model_dir(Path(tmp), name, size, None), grid, args.reps)
            ips = train_speed(name, size, batch=32, steps=args.train_steps, threads=2,
                              freeze_blocks=args.also_freeze_blocks)
            cpu_rate = train_cpu_rate(name, size, batch=32, steps=args.train_steps,
                                      freeze_blocks=args.also_freeze_blocks)
            extra.append({"model": name, "image_size": size, "weights": "random", **lat,
                          "train_images_per_s_2threads": round(ips, 2),
                          "train_images_per_cpu_s_1thread": round(cpu_rate, 2),
                          "freeze_blocks": args.also_freeze_blocks,
                          "onnx_below_10ms": lat["onnx_ms_per_map_1core"] < 10.0,
                          "onnx_cpu_below_10ms": lat["onnx_cpu_ms_per_map_1core"] < 10.0})
    d_train = train_speed(default.model, default.image_size, batch=default.batch_size, steps=args.train_steps,
                          threads=2)
    d_cpu = train_cpu_rate(default.model, default.image_size, batch=default.batch_size, steps=args.train_steps)
    figures: dict[str, Any] = {
        "map_cells": list(grid.shape),
        "default": {"model": default.model, "image_size": default.image_size,
                    "weights": "shipped" if shipped else "random", **d_lat,
                    "train_images_per_s_2threads": round(d_train, 2),
                    "train_images_per_cpu_s_1thread": round(d_cpu, 2)},
        "targets": {"default_onnx_below_10ms": d_lat["onnx_ms_per_map_1core"] < 10.0},
    }
    if r_lat is not None:
        r_train = train_speed(reference.model, reference.image_size, batch=reference.batch_size, steps=1, threads=2)
        figures["reference"] = {"model": reference.model, "image_size": reference.image_size, "weights": "random",
                                **r_lat, "train_images_per_s_2threads": round(r_train, 2)}
        figures["speedup_onnx"] = round(r_lat["onnx_ms_per_map_1core"] / d_lat["onnx_ms_per_map_1core"], 1)
        figures["speedup_torch"] = round(r_lat["torch_ms_per_map_1core"] / d_lat["torch_ms_per_map_1core"], 1)
        figures["targets"]["speedup_at_least_20x"] = \
            r_lat["onnx_ms_per_map_1core"] >= 20 * d_lat["onnx_ms_per_map_1core"]
    if extra:
        figures["also"] = extra
    emit("bench_model", figures)


if __name__ == "__main__":
    main()
