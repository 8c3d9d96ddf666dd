"""Generation time per family and size; in particular ~10,000 m² buildings (target < 1 s).

Run: ``python benchmarks/bench_envs.py [--repeats N] [--resolution M]``
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from _common import emit
from mapcomplete.envs import FAMILIES, generate_environment


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--resolution", type=float, default=0.05)
    args = ap.parse_args()
    # warm the numba caches
    generate_environment(family="office", size="small", rng=np.random.default_rng(0), resolution_m=args.resolution)
    rows = []
    for family in FAMILIES.names():
        for size in ("small", "medium", "large"):
            times, areas, rooms, cells, attempts = [], [], [], [], []
            for seed in range(args.repeats):
                t0 = time.perf_counter()
                env = generate_environment(family=family, size=size, rng=np.random.default_rng(seed),
                                           resolution_m=args.resolution)
                times.append(time.perf_counter() - t0)
                areas.append(env.free_area_m2)
                rooms.append(env.metadata["n_rooms"])
                cells.append(env.grid.width * env.grid.height)
                attempts.append(env.metadata["attempt"] + 1)
            rows.append({
                "family": family, "size": size, "median_s": statistics.median(times), "max_s": max(times),
                "median_free_area_m2": statistics.median(areas), "median_rooms": statistics.median(rooms),
                "median_cells": statistics.median(cells), "mean_attempts": statistics.mean(attempts),
                "median_s_per_attempt": statistics.median(t / a for t, a in zip(times, attempts)),
            })
    large = [r for r in rows if r["size"] == "large"]
    emit("envs", {
        "resolution_m": args.resolution,
        "repeats": args.repeats,
        "results": rows,
        "large_median_s_per_attempt": statistics.median(r["median_s_per_attempt"] for r in large),
    })


if __name__ == "__main__":
    main()
