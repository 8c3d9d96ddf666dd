"""The ROS 2 node's path per map: ``predict`` then the saliency heat map of the same map.

The shipped model takes the map statistics as a side input (7-8 ms median on the real val maps,
up to 0.1 s and more on large SLAM maps). The estimator keeps the side input of the latest grid, so the
node computes them once per map; this script measures the path with that reuse ("once") and with
the statistics computed again for the saliency ("twice", what the node did before), best of
``--repeats``, on real maps (map_server YAML + image).

    python benchmarks/bench_predict_saliency.py [--maps '../shared/realmaps/radish_slam/*.yaml']
        [--model DIR] [--repeats 3]
"""

from __future__ import annotations

import argparse
import glob
import time
from pathlib import Path
from typing import Any

import numpy as np

from _common import emit


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--maps", default="../shared/realmaps/radish_slam/*.yaml")
    ap.add_argument("--model", default=None, help="model directory (default: the shipped model)")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    from mapcomplete.mapio import load_map
    from mapcomplete.model.infer import CompletenessEstimator
    from mapcomplete.model.saliency import saliency_heat

    est = CompletenessEstimator.load(args.model) if args.model else CompletenessEstimator.load()
    paths = sorted(glob.glob(args.maps))
    if not paths:
        raise SystemExit(f"error: no map matches {args.maps!r}")
    rows: list[dict[str, Any]] = []
    for path in paths:
        grid = load_map(path)
        est.predict(grid)
        saliency_heat(est, grid)  # warm-up
        once, twice = [], []
        for _ in range(args.repeats):
            est._last_side = None  # noqa: SLF001 - a benchmark of the reuse itself
            t0 = time.perf_counter()
            est.predict(grid)
            saliency_heat(est, grid)
            once.append(time.perf_counter() - t0)
            est._last_side = None  # noqa: SLF001
            t0 = time.perf_counter()
            est.predict(grid)
            est._last_side = None  # noqa: SLF001
            saliency_heat(est, grid)
            twice.append(time.perf_counter() - t0)
        rows.append({"map": Path(path).name, "shape": list(grid.shape), "once_ms": round(1e3 * min(once), 1),
                     "twice_ms": round(1e3 * min(twice), 1)})
    emit("predict_saliency", {
        "model": est.describe(),
        "maps": rows,
        "median_once_ms": float(np.median([r["once_ms"] for r in rows])),
        "median_twice_ms": float(np.median([r["twice_ms"] for r in rows])),
    })


if __name__ == "__main__":
    main()
