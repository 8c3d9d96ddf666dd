"""Compare models on the same labelled data sets (e.g. real-building validation runs): one JSON object.

Each ``--data`` set is evaluated on ``--split`` with every model, criteria included; the figures
are pooled over the data sets (maps and runs summed), so several robot set-ups count together,
and given per data set and per map group of the real-building benchmark (``per_group``: school,
office, kth, slam).

    python benchmarks/bench_model_choice.py --split val \\
        --data REALBENCH_OUT/data/reference REALBENCH_OUT/data/front-180 \\
        --model shipped=src/mapcomplete/data/model A=runs/model-a B=runs/model-b
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from scipy.stats import spearmanr

from _common import Despeckled, machine_info
from mapcomplete.envs.realmaps import load_realmaps_split
from mapcomplete.evaluation.metrics import confusion
from mapcomplete.evaluation.realdata import env_name, group_of
from mapcomplete.evaluation.runner import estimator_predictor, evaluate_dataset
from mapcomplete.model.infer import CompletenessEstimator
from mapcomplete.stopping import DEFAULT_ONLINE_CRITERION

#: the report group of every real map's environment in the real-building split file
GROUP_OF_ENV = {env_name(m): group_of(m.source) for m in load_realmaps_split()}
CRITERIA = ("cnn:theta=0.5", "cnn-conservative:theta=0.8:hold_s=30", DEFAULT_ONLINE_CRITERION, "oracle")


def env_group(env: str) -> str:
    """The report group of a real data set's environment (``slam`` for the robot-made maps, else
    the source, as ``realbench`` reports them); ``other`` for one not in the split file (generated)."""
    return GROUP_OF_ENV.get(env, "other")


def mean_run_spearman(results: list, keep: list) -> float | None:
    """Mean over runs (of at least 3 maps, Â not constant) of Spearman's rho between Â and t: is the
    area estimate rising along a run, as the explored area does."""
    rhos = []
    for r, k in zip(results, keep):
        m = r.maps
        runs: dict = {}
        for i in np.flatnonzero(k):
            runs.setdefault((m.env[i], int(m.run[i])), []).append(i)
        for idx in runs.values():
            est = m.area_estimate[idx]
            if len(idx) >= 3 and np.ptp(est) > 0:
                rhos.append(float(spearmanr(m.t_s[idx], est).statistic))
    return float(np.mean(rhos)) if rhos else None


def pooled(results: list, group: str | None = None) -> dict:
    """The pooled figures of ``results``; with ``group``, of the maps and runs of that group only."""
    keep = [np.array([group is None or env_group(e) == group for e in r.maps.env], bool) for r in results]
    explored = np.concatenate([r.maps.explored[k] for r, k in zip(results, keep)])
    p = np.concatenate([r.maps.p_explored[k] for r, k in zip(results, keep)])
    runs = {(i, e, int(n)) for i, (r, k) in enumerate(zip(results, keep))
            for e, n, x in zip(r.maps.env, r.maps.run, k) if x}
    out: dict = {"n_maps": int(len(p)), "n_runs": len(runs)}
    for th in (0.5, 0.8):
        c = confusion(explored, p, theta=th)
        out[f"theta_{th}"] = {"accuracy": c.accuracy, "fe_pct": c.pct(c.fe), "precision": c.precision,
                              "recall": c.recall}
    if all(r.maps.area_estimate is not None for r in results):
        a = np.concatenate([r.maps.area_fraction[k] for r, k in zip(results, keep)])
        est = np.concatenate([r.maps.area_estimate[k] for r, k in zip(results, keep)])
        out["err_A_mean"] = float(np.mean(np.abs(a - est)))
        out["spearman_A_t_mean"] = mean_run_spearman(results, keep)
    crit = {}
    for label in results[0].stops:
        stops = [s for r in results for s in r.stops[label] if group is None or env_group(s.env) == group]
        crit[label] = {"time_saved_mean": float(np.mean([s.delta_t_hat for s in stops])),
                       "area_missed_mean": float(np.mean([s.area_missed for s in stops])),
                       "area_missed_max": float(np.max([s.area_missed for s in stops])),
                       "early_runs": int(sum(s.early for s in stops)), "runs": len(stops)}
    out["criteria"] = crit
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", nargs="+", required=True, help="data set folders")
    ap.add_argument("--model", nargs="+", required=True, metavar="NAME=PATH")
    ap.add_argument("--split", default="val")
    ap.add_argument("--protocol", default="online", choices=("online", "batch"))
    ap.add_argument("--despeckle-m2", type=float, default=None,
                    help="despeckle every map first (small enclosed unknown components up to this area, m²)")
    args = ap.parse_args(argv)
    report: dict = {"benchmark": "model_choice", "machine": machine_info(), "split": args.split,
                    "protocol": args.protocol, "data": args.data, "criteria": list(CRITERIA),
                    "despeckle_m2": args.despeckle_m2, "models": {}}
    for spec in args.model:
        name, _, path = spec.partition("=")
        t0 = time.perf_counter()
        # the model's calibration.json (when there is one) feeds the criteria that read p_calibrated
        est = CompletenessEstimator.load(path or None, backend="onnx" if Path(path, "model.onnx").is_file() else "auto")
        pred = estimator_predictor(est if args.despeckle_m2 is None else Despeckled(est, args.despeckle_m2),
                                   batch_size=32)
        results = [evaluate_dataset(d, pred, protocol=args.protocol, split=args.split, criteria=CRITERIA)
                   for d in args.data]
        per_set = {Path(d).name: pooled([r]) for d, r in zip(args.data, results)}
        groups = sorted({env_group(e) for r in results for e in r.maps.env} - {"other"})
        per_group = {g: pooled(results, g) for g in groups}
        report["models"][name] = {"path": path, "pooled": pooled(results), "per_data_set": per_set,
                                  "per_group": per_group,
                                  "resize": est.resize, "wall_s": time.perf_counter() - t0}
        print(f"{name}: done in {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    print(json.dumps(report, indent=2, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
