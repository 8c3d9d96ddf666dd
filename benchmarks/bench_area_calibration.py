"""Does the area calibration (isotonic map of Â to A_t) help, and on which buildings: one JSON object.

Predicts the maps of ``--fit-split`` of every ``--fit-data`` set with the model's raw Â (its
calibration file ignored), fits :func:`mapcomplete.model.area_calibration.fit_area_calibration`
on them pooled (folds by environment, as ``mapcomplete calibrate`` does) and reports the mean
absolute error raw / in-sample / cross-validated; with ``--split-file`` (the real-building split,
``configs/realmaps-split.yaml``) also cross-validated by *building* (5 folds and one building left
out), since floors of one building can fall in different environment folds. Then every
``--eval-data`` set's ``--eval-split`` maps through the fit on all fitting maps: raw against
calibrated, per set and pooled.

    python benchmarks/bench_area_calibration.py --fit-data R/data/reference R/data/coarse-utility \\
        R/data/front-180 --split-file configs/realmaps-split.yaml \\
        --eval-data T/data/reference T/data/coarse-utility T/data/front-180 --eval-split test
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
from mapcomplete.cli.calibrate import collect_predictions  # noqa: E402
from mapcomplete.dataset.store import DatasetStore  # noqa: E402
from mapcomplete.evaluation.realdata import buildings_by_env  # noqa: E402
from mapcomplete.model.area_calibration import AreaCalibration, fit_area_calibration  # noqa: E402
from mapcomplete.model.infer import CompletenessEstimator  # noqa: E402


def _collect(paths: list[str], split: str, est: CompletenessEstimator) -> dict[str, dict[str, Any]]:
    out = {}
    for d in paths:
        data = collect_predictions(DatasetStore(d), est, split)
        if data["area_estimate"] is None:
            raise SystemExit(f"error: {d}: the model has no area regressor")
        out[d] = data
    return out


def _mae(at: np.ndarray, ah: np.ndarray, cal: AreaCalibration | None = None) -> float:
    return float(np.mean(np.abs(at - (ah if cal is None else cal.apply(ah)))))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default=None, help="model directory (default: the shipped model)")
    ap.add_argument("--fit-data", nargs="+", required=True, help="data sets to fit on")
    ap.add_argument("--fit-split", default="val")
    ap.add_argument("--split-file", default=None, help="real-building split YAML: also cross-validate by building")
    ap.add_argument("--eval-data", nargs="*", default=[], help="data sets to check the fit on")
    ap.add_argument("--eval-split", default="test")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    est = CompletenessEstimator.load(args.model, calibration=False)
    fit_sets = _collect(args.fit_data, args.fit_split, est)
    at = np.concatenate([v["area_true"] for v in fit_sets.values()])
    ah = np.concatenate([v["area_estimate"] for v in fit_sets.values()])
    envs = [e for v in fit_sets.values() for e in v["env"]]
    cal, fit = fit_area_calibration(at, ah, method="auto", groups=envs)
    iso, _ = fit_area_calibration(at, ah, method="isotonic")
    report: dict[str, Any] = {"model": args.model or "shipped", "fit_split": args.fit_split,
                              "fit_data": args.fit_data, "n_fit_maps": int(at.size),
                              "n_fit_envs": len(set(envs)), "fit": fit}
    if args.split_file:
        b_of = buildings_by_env(args.split_file)
        blds = [b_of.get(e, e) for e in envs]
        n_b = len(set(blds))
        cv = {k: fit_area_calibration(at, ah, groups=blds, n_folds=n)[1]["mean_abs_error_isotonic_cv"]
              for k, n in (("cv_5_folds", 5), ("cv_leave_one_out", n_b))}
        report["by_building"] = {"n_buildings": n_b, "mean_abs_error_raw": fit["mean_abs_error_raw"], **cv}
    per_set = {}
    for d, v in _collect(args.eval_data, args.eval_split, est).items():
        per_set[d] = {"n_maps": int(v["area_true"].size), "raw": _mae(v["area_true"], v["area_estimate"]),
                      "isotonic": _mae(v["area_true"], v["area_estimate"], iso)}
    if per_set:
        n = sum(s["n_maps"] for s in per_set.values())
        report["eval"] = {"split": args.eval_split, "per_set": per_set,
                          "pooled": {"n_maps": n,
                                     "raw": sum(s["raw"] * s["n_maps"] for s in per_set.values()) / n,
                                     "isotonic": sum(s["isotonic"] * s["n_maps"] for s in per_set.values()) / n}}
    report["wall_s"] = time.perf_counter() - t0
    emit("area_calibration", report)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
