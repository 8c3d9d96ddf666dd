"""Test-time augmentation of the area estimate: Â averaged over flipped model images.

For every judgeable map of ``--split`` of each ``--data`` set, the model's Â of its model image
and of the image flipped left-right, up-down and both (a 180° turn; the metric statistics are the
same for all four), raw Â (the calibration file is ignored). Prints one JSON object: err_A (mean
|A_t − Â|) for the single image, two views (identity + 180°) and four views, per data set and
pooled, and the maps counted.

    python benchmarks/bench_tta.py --data R/data/reference R/data/coarse-utility R/data/front-180 --split val
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import emit  # noqa: E402
from mapcomplete.dataset.store import DatasetStore  # noqa: E402
from mapcomplete.grid import Cell  # noqa: E402
from mapcomplete.model.infer import DEFAULT_MIN_KNOWN_M2, CompletenessEstimator  # noqa: E402

VIEWS = {"1_view": [0], "2_views": [0, 3], "4_views": [0, 1, 2, 3]}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", nargs="+", required=True)
    ap.add_argument("--split", default="val")
    ap.add_argument("--model", default=None, help="model directory (default: the shipped model)")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    est = CompletenessEstimator.load(args.model, calibration=False)
    per_set: dict[str, dict[str, float]] = {}
    errs: dict[str, list[float]] = {k: [] for k in VIEWS}
    for d in args.data:
        store = DatasetStore(d)
        e_set: dict[str, list[float]] = {k: [] for k in VIEWS}
        for file, snaps in store.snapshots_by_file(args.split).items():
            rec = store.run(file)
            for i in snaps:
                g = rec.grid(i)
                known_m2 = (g.count(Cell.FREE) + g.count(Cell.OCCUPIED)) * g.cell_area_m2
                if known_m2 < DEFAULT_MIN_KNOWN_M2:  # not judgeable, as in evaluation
                    continue
                im = est.preprocess(g)
                views = np.stack([im, im[:, ::-1], im[::-1, :], im[::-1, ::-1]])[:, None]
                stats = np.repeat(est.side_input(g)[None], 4, 0) if est.n_stats else None
                _, a = est.run_images(np.ascontiguousarray(views), stats)
                if a is None:
                    raise SystemExit(f"error: {args.model or 'the shipped model'} has no area regressor")
                a = np.clip(a, 0.0, 1.0)
                for k, idx in VIEWS.items():
                    e_set[k].append(abs(float(rec.area_fraction[i]) - float(a[idx].mean())))
        per_set[d] = {"n_maps": len(e_set["1_view"]), **{k: float(np.mean(v)) for k, v in e_set.items()}}
        for k in VIEWS:
            errs[k].extend(e_set[k])
    emit("tta", {"split": args.split, "model": args.model or "shipped", "per_set": per_set,
                 "pooled": {"n_maps": len(errs["1_view"]), **{k: float(np.mean(v)) for k, v in errs.items()}},
                 "wall_s": time.perf_counter() - t0})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
