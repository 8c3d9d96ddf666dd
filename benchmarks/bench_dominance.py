"""Does criterion A dominate criterion B on every run? Per-run stops of two criteria on the same runs.

A dominates B on a run when it stops no later (``t̂_A <= t̂_B``) and misses no more of the area
(``area_missed_A <= area_missed_B``, within ``--tol``). The runs are those of ``--data`` (labelled
online data sets: ``realbench`` or ``dataset build`` folders) in ``--split``; the explorer's count of
reachable frontiers is read from the run records, as in ``mapcomplete evaluate``, so
``frontiers:source=explorer`` members fire where the explorer ended. Prints one JSON object: per
data set and pooled, the number of runs, the runs where A is not dominant (each with both stops),
and the two criteria's stopping figures.

Usage::

    python benchmarks/bench_dominance.py --data D1 [D2 ...] --split val --a SPEC_A --b SPEC_B [--model M]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import emit  # noqa: E402
from mapcomplete.evaluation import estimator_predictor, evaluate_dataset  # noqa: E402
from mapcomplete.evaluation.metrics import RunStop, summarize_stops  # noqa: E402
from mapcomplete.model.infer import CompletenessEstimator  # noqa: E402
from mapcomplete.stopping import parse_criterion_spec  # noqa: E402


def compare(stops_a: list[RunStop], stops_b: list[RunStop], tol: float) -> dict[str, Any]:
    """Runs of one data set paired by (env, run); those where A stops later or misses more than B."""
    by_b = {(s.env, s.run): s for s in stops_b}
    bad, earlier, same = [], 0, 0
    for a in stops_a:
        b = by_b[(a.env, a.run)]
        if a.t_hat_s > b.t_hat_s + 1e-6 or a.area_missed > b.area_missed + tol:
            bad.append({"env": a.env, "run": a.run, "t_hat_a_s": a.t_hat_s, "t_hat_b_s": b.t_hat_s,
                        "area_missed_a": a.area_missed, "area_missed_b": b.area_missed})
        elif a.t_hat_s < b.t_hat_s - 1e-6:
            earlier += 1
        else:
            same += 1
    return {"n_runs": len(stops_a), "n_not_dominant": len(bad), "n_earlier": earlier, "n_same_stop": same,
            "not_dominant": bad}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", nargs="+", required=True)
    ap.add_argument("--split", default="val")
    ap.add_argument("--a", required=True, help="the criterion that should dominate")
    ap.add_argument("--b", required=True, help="the criterion it is compared with")
    ap.add_argument("--model", default=None)
    ap.add_argument("--tol", type=float, default=1e-9, help="area-missed tolerance (fraction)")
    args = ap.parse_args()

    t0 = time.perf_counter()
    est = CompletenessEstimator.load(args.model)
    predictor = estimator_predictor(est)
    label_a, label_b = parse_criterion_spec(args.a).label, parse_criterion_spec(args.b).label
    per_set, all_a, all_b = {}, [], []
    for d in args.data:
        res = evaluate_dataset(d, predictor, protocol="online", split=args.split, criteria=[args.a, args.b])
        sa, sb = res.stops[label_a], res.stops[label_b]
        all_a += sa
        all_b += sb
        per_set[d] = {**compare(sa, sb, args.tol), "a": summarize_stops(sa).as_dict(), "b": summarize_stops(sb).as_dict()}
    # pooled by summing the data sets: the same floor can be in several sets (one per robot set-up)
    pooled: dict[str, Any] = {k: sum(v[k] for v in per_set.values())
                              for k in ("n_runs", "n_not_dominant", "n_earlier", "n_same_stop")}
    pooled["not_dominant"] = [{"data": d, **r} for d, v in per_set.items() for r in v["not_dominant"]]
    emit("dominance", {
        "data": args.data, "split": args.split, "model": est.model_name, "a": args.a, "b": args.b,
        "pooled": {**pooled, "a": summarize_stops(all_a).as_dict(), "b": summarize_stops(all_b).as_dict()},
        "per_data_set": per_set, "wall_s": time.perf_counter() - t0,
    })


if __name__ == "__main__":
    main()
