"""Cost of the metric side input (``mapcomplete.grid.stats.map_stats``) per map, one core.

    python benchmarks/bench_map_stats.py [--data DATA [DATA ...]] [--split val] [--max-maps 300] [--reps 5]
                                         [--version map-v1|map-v2|map-v3]

Times the side input ``--version`` (``map-v1``: ``map_stats``; ``map-v2``: with the doorway
statistics of ``grid.doors``; ``map-v3``: and the space behind the frontiers of ``grid.behind``; CPU seconds, ``time.process_time``, so a shared machine reads like an
unshared core) on the 720 x 640-cell partial map of ``bench_model.py`` and, with ``--data``, on
up to ``--max-maps`` maps of the data sets' split (evenly spread over the manifest: early,
middle and final maps of every size), next to the model image preprocessing of the same maps
(``map_to_model_image`` at 128 px, ``open-frontier``) for scale. Prints one JSON object: median
and 90th percentile ms, and ms per million cells of the known box. With ``--model M``, also a whole prediction of model M
(``CompletenessEstimator.predict``, one thread: statistics, image and network) per map, and the
share of maps predicted within 10 ms.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import emit  # noqa: E402
from bench_model import partial_map  # noqa: E402
from mapcomplete.dataset.store import DatasetStore  # noqa: E402
from mapcomplete.grid import OccupancyGrid  # noqa: E402
from mapcomplete.grid.image import map_to_model_image  # noqa: E402
from mapcomplete.grid.stats import STATS_VERSIONS, map_stats_vector  # noqa: E402


def cpu_ms(fn: Any, reps: int) -> float:
    fn()
    out = []
    for _ in range(reps):
        t0 = time.process_time()
        fn()
        out.append(time.process_time() - t0)
    return 1e3 * float(np.median(out))


def box_cells(grid: Any) -> int:
    box = grid.known_bbox()
    return 0 if box is None else (box[1] - box[0]) * (box[3] - box[2])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", nargs="*", default=[])
    ap.add_argument("--split", default="val")
    ap.add_argument("--max-maps", type=int, default=300)
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--version", default="map-v1", choices=STATS_VERSIONS)
    ap.add_argument("--model", default=None, metavar="M",
                    help="also time a whole prediction of model M (dir or file; 'shipped' for the shipped one), "
                         "one thread: statistics, image and network")
    args = ap.parse_args()

    def map_stats(grid: Any) -> Any:
        return map_stats_vector(grid, version=args.version)

    g = partial_map()
    out: dict[str, Any] = {
        "version": args.version,
        "partial_map_720x640": {"map_stats_cpu_ms": cpu_ms(lambda: map_stats(g), args.reps),
                                "preprocess_cpu_ms": cpu_ms(lambda: map_to_model_image(g, size=128,
                                                                                       resize="open-frontier"),
                                                            args.reps)},
    }
    if args.data:
        rows = [(d, r) for d in args.data for r in DatasetStore(d).rows(args.split)]
        pick = np.linspace(0, len(rows) - 1, min(args.max_maps, len(rows))).round().astype(int)
        stores = {d: DatasetStore(d, cache_runs=2) for d in args.data}
        est = None
        if args.model:
            from mapcomplete.model.infer import CompletenessEstimator

            est = CompletenessEstimator.load(None if args.model == "shipped" else args.model, num_threads=1)
        stats_ms, prep_ms, mcells, pred_ms = [], [], [], []
        for i in pick:
            d, r = rows[int(i)]
            grid = stores[d].load_grid(r)
            if not grid.known_mask.any():
                continue
            stats_ms.append(cpu_ms(lambda grid=grid: map_stats(grid), args.reps))
            prep_ms.append(cpu_ms(lambda grid=grid: map_to_model_image(grid, size=128, resize="open-frontier"),
                                  args.reps))
            mcells.append(box_cells(grid) / 1e6)
            if est is not None:
                # a new grid object for every call: the estimator keeps the statistics of the latest one
                copies = iter([OccupancyGrid(grid.cells, grid.resolution_m, grid.origin) for _ in range(args.reps + 1)])
                pred_ms.append(cpu_ms(lambda copies=copies: est.predict(next(copies)), args.reps))
        s, p, m = np.array(stats_ms), np.array(prep_ms), np.array(mcells)
        out["data"] = {
            "sets": args.data, "split": args.split, "n_maps": int(len(s)),
            "known_box_mcells_median": float(np.median(m)), "known_box_mcells_max": float(m.max()),
            "map_stats_cpu_ms_median": float(np.median(s)), "map_stats_cpu_ms_p90": float(np.percentile(s, 90)),
            "map_stats_cpu_ms_max": float(s.max()),
            "map_stats_ms_per_mcell_median": float(np.median(s / np.maximum(m, 1e-9))),
            "preprocess_cpu_ms_median": float(np.median(p)), "preprocess_cpu_ms_p90": float(np.percentile(p, 90)),
        }
        if pred_ms:
            q = np.array(pred_ms)
            out["data"].update({"model": args.model, "predict_cpu_ms_median": float(np.median(q)),
                                "predict_cpu_ms_p90": float(np.percentile(q, 90)), "predict_cpu_ms_max": float(q.max()),
                                "predict_within_10ms": float(np.mean(q <= 10.0))})
    emit("map_stats", out)


if __name__ == "__main__":
    main()
