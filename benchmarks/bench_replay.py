"""Bag replay speed: writing, reading + converting, and evaluating OccupancyGrid messages.

A synthetic exploration (a ``--size-m`` square building of 5 m rooms at 0.05 m/cell, the
known part growing map by map) is written as a ROS 1 bag and ROS 2 sqlite3 / mcap bags;
each is read back through ``read_occupancy_grids`` (deserialise + ``grid_from_msg``), and
one is replayed with a tiny untrained model (``--model`` for a trained one).

    python benchmarks/bench_replay.py [--maps 60] [--size-m 30] [--model DIR]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from _common import emit
from mapcomplete.grid import Cell, OccupancyGrid, Pose2D
from mapcomplete.mapio.rosbag import TimedMap, read_occupancy_grids, write_occupancy_grid_bag


def exploration(n_maps: int, size_m: float, resolution_m: float = 0.05) -> list[TimedMap]:
    n = round(size_m / resolution_m)
    full = np.full((n, n), int(Cell.FREE), np.uint8)
    step = round(5.0 / resolution_m)
    full[::step, :] = int(Cell.OCCUPIED)
    full[:, ::step] = int(Cell.OCCUPIED)
    full[step // 2 :: step, :] = int(Cell.FREE)  # doors
    full[[0, -1], :] = int(Cell.OCCUPIED)
    full[:, [0, -1]] = int(Cell.OCCUPIED)
    rr, cc = np.mgrid[0:n, 0:n]
    dist = np.hypot(rr - n / 2, cc - n / 2)
    out = []
    for i in range(n_maps):
        radius = (i + 1) / n_maps * n * 0.75
        cells = np.where(dist <= radius, full, int(Cell.UNKNOWN)).astype(np.uint8)
        out.append(TimedMap(30.0 * i, OccupancyGrid(cells, resolution_m, Pose2D(-size_m / 2, -size_m / 2, 0.0))))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--maps", type=int, default=60)
    ap.add_argument("--size-m", type=float, default=30.0)
    ap.add_argument("--model", default=None, help="model directory (default: a tiny untrained model)")
    args = ap.parse_args()
    maps = exploration(args.maps, args.size_m)
    cells = maps[0].grid.width * maps[0].grid.height
    figures: dict[str, object] = {"maps": args.maps, "cells_per_map": cells, "size_m": args.size_m}
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        bags = {"ros1": (root / "a.bag", 1, "sqlite3"), "ros2_sqlite3": (root / "b", 2, "sqlite3"),
                "ros2_mcap": (root / "c", 2, "mcap")}
        for name, (path, version, storage) in bags.items():
            t0 = time.perf_counter()
            write_occupancy_grid_bag(path, maps, version=version, storage=storage)  # type: ignore[arg-type]
            t1 = time.perf_counter()
            n = sum(1 for _ in read_occupancy_grids(path))
            t2 = time.perf_counter()
            assert n == args.maps
            figures[f"{name}_write_ms_per_map"] = round((t1 - t0) / n * 1e3, 2)
            figures[f"{name}_read_ms_per_map"] = round((t2 - t1) / n * 1e3, 2)
        from mapcomplete.model.infer import CompletenessEstimator
        from mapcomplete.ros2.replay import open_source, replay

        model = args.model
        if model is None:
            import torch

            from mapcomplete.model.checkpoint import save_checkpoint
            from mapcomplete.model.nets import create_model

            torch.manual_seed(0)
            save_checkpoint(root / "model" / "model.pt", create_model("tiny", task="two-head", image_size=64))
            model = str(root / "model")
        est = CompletenessEstimator.load(model)
        est.predict(maps[-1].grid)  # warm-up
        _, stream = open_source(bags["ros2_mcap"][0])
        t0 = time.perf_counter()
        result = replay(stream, est)
        t1 = time.perf_counter()
        figures["model"] = "tiny(untrained, 64 px)" if args.model is None else args.model
        figures["replay_ms_per_map"] = round((t1 - t0) / len(result.samples) * 1e3, 2)
        figures["model_latency_ms_mean"] = round(sum(s.latency_ms for s in result.samples) / len(result.samples), 2)
    emit("replay", figures)


if __name__ == "__main__":
    main()
