"""Models on the "one whole room missing vs scattered corners" cases of one real-building split.

    python benchmarks/bench_room_cases.py --bench REALBENCH_OUT --split val \\
        [--setups reference,coarse-utility,front-180] --model shipped=src/mapcomplete/data/model B=runs/model-b \\
        [--room-walls kept|seen-from-outside]

Reads an existing ``mapcomplete realbench`` output folder (its imported environments and its
explorations, nothing is explored again), builds the case set of every map of ``--split`` that
has rooms (:mod:`mapcomplete.evaluation.realcases`, the same seeds as the benchmark) and predicts
it with each model. ``realbench`` itself reports the cases of every split it was run on; this
script keeps model choices to the validation split. Prints one JSON object: per model and
set-up, the share of room-missing maps called not-explored, of corner maps and complete maps
called explored (θ = 0.5), and pooled over the set-ups.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import Despeckled, emit, realbench_case_inputs  # noqa: E402
from mapcomplete.dataset.labels import LabelRule  # noqa: E402
from mapcomplete.evaluation.realbench_cases import case_figures, run_case_sets  # noqa: E402
from mapcomplete.evaluation.realcases import ROOM_WALLS  # noqa: E402
from mapcomplete.evaluation.runner import estimator_predictor  # noqa: E402
from mapcomplete.model.infer import CompletenessEstimator  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bench", required=True, help="a mapcomplete realbench output folder")
    ap.add_argument("--split", default="val")
    ap.add_argument("--setups", default="reference,coarse-utility,front-180")
    ap.add_argument("--model", nargs="+", required=True, metavar="NAME=PATH")
    ap.add_argument("--despeckle-m2", type=float, default=None,
                    help="despeckle every case map first (small enclosed unknown components up to this area, m²)")
    ap.add_argument("--room-walls", choices=ROOM_WALLS, default=None,
                    help="what a blanked room keeps of its walls (default: the benchmark's own case options)")
    args = ap.parse_args()
    bench = Path(args.bench)
    inputs = realbench_case_inputs(bench, args.split, args.setups)
    data, stores, seed, options = inputs["data"], inputs["stores"], inputs["seed"], inputs["options"]
    if args.room_walls is not None:
        options = dataclasses.replace(options, room_walls=args.room_walls)
    setups = data.setups
    out: dict[str, Any] = {"bench": str(bench), "split": args.split, "setups": [s.name for s in setups], "seed": seed,
                           "case_options": options.to_dict(), "despeckle_m2": args.despeckle_m2, "models": {}}
    for spec in args.model:
        name, _, path = spec.partition("=")
        t0 = time.perf_counter()
        est = CompletenessEstimator.load(path)
        predictor = estimator_predictor(est if args.despeckle_m2 is None else Despeckled(est, args.despeckle_m2))
        rows, skipped = run_case_sets(data, stores, predictor, seed, options, LabelRule())
        out["models"][name] = {
            "path": path, "pooled": case_figures(rows),
            "by_setup": {s.name: case_figures([r for r in rows if r["setup"] == s.name]) for s in setups},
            "skipped": skipped, "wall_s": time.perf_counter() - t0}
    emit("room_cases", out)


if __name__ == "__main__":
    main()
