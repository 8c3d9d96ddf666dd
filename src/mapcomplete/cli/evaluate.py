"""``mapcomplete evaluate``: the reference's tables for a model, next to every peer criterion.

Writes ``report.md`` (Table I and II layouts, area error, criteria comparison, the
reference's figures beside ours), ``metrics.json`` (every figure; keys in
docs/evaluation.md), ``predictions.csv`` and PNG plots into ``--out``.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from mapcomplete.cli.common import check_count, ensure_output_dir, print_json, progress_enabled
from mapcomplete.errors import ConfigError

ORDER = 60


def register(sub: Any) -> None:
    p = sub.add_parser(
        "evaluate",
        help="evaluate a model and stopping criteria on a data set (reference tables, plots)",
        description="Predict every map of a data set once, let every stopping criterion observe every run, "
                    "and write report.md, metrics.json, predictions.csv and PNG plots.",
    )
    p.add_argument("--model", metavar="M", default=None,
                   help="model file (.onnx/.pt) or directory (default: the shipped model)")
    p.add_argument("--data", metavar="DATA", default=None, help="data set directory ('mapcomplete dataset build')")
    p.add_argument("--protocol", choices=("batch", "online"), default="batch",
                   help="batch: 600 s snapshots of the test split; online: 30 s snapshots (default: batch)")
    p.add_argument("--envs", metavar="DIR", default=None,
                   help="also simulate runs of the environments in DIR (e.g. imported real ones) and evaluate them")
    p.add_argument("--runs-per-env", type=int, default=5, metavar="K", help="runs per --envs environment (default 5)")
    p.add_argument("--seed", type=int, default=0, help="base seed of the --envs simulations (default 0)")
    p.add_argument("--workers", type=int, default=None, help="processes for the --envs simulations")
    p.add_argument("--split", default="test", help="split of --data to evaluate, or 'all' (default: test)")
    p.add_argument("--criteria", default=None, metavar="A,B,...",
                   help="criteria as NAME[:KEY=VALUE...] separated by commas "
                        "(default: mapcomplete.evaluation.DEFAULT_CRITERIA: cnn, cnn:theta=0.8, cnn-conservative, "
                        "the hold rule cnn-conservative:theta=0.8:hold_s=30, sprt, the default online criterion, "
                        "baseline, frontiers, entropy, time-budget, oracle)")
    p.add_argument("--backend", choices=("auto", "onnx", "torch"), default="auto", help="inference backend")
    p.add_argument("--batch-size", type=int, default=16, help="maps per inference batch (default 16)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--out", metavar="REPORT_DIR", required=True, help="directory for the report files")
    p.add_argument("--json", action="store_true", help="print the headline figures as one JSON object")
    p.set_defaults(func=run)


def _headline(metrics: dict[str, Any], out: Path) -> dict[str, Any]:
    crit = metrics["stopping"]["criteria"]
    return {
        "out": str(out),
        "protocol": metrics["protocol"],
        "counts": metrics["counts"],
        "classification": {th: {k: c[k] for k in ("te", "fe", "tn", "fn", "accuracy", "precision", "recall",
                                                   "fe_pct")}
                           for th, c in metrics["classification"].items()},
        "stopping": {label: {k: c["overall"][k] for k in ("delta_t_hat", "delta_t_bar", "err_t", "area_missed",
                                                           "n_early", "n_never_fired")}
                     for label, c in crit.items()},
        "pareto_front": metrics["stopping"]["pareto_front"],
        "err_A": None if metrics["area"] is None else metrics["area"]["overall"]["mean"],
        "ece_raw": (metrics.get("calibration") or {}).get("ece_raw"),
        "ece_calibrated": (metrics.get("calibration") or {}).get("ece_calibrated"),
        "files": sorted(["report.md", "metrics.json", "predictions.csv", *metrics["plots"].values()]),
    }


def run(args: argparse.Namespace) -> int:
    from mapcomplete.evaluation import (
        DEFAULT_CRITERIA,
        estimator_predictor,
        evaluate_dataset,
        make_criteria,
        simulate_dataset,
        write_report,
    )

    if args.data is None and args.envs is None:
        raise ConfigError("evaluate: give --data DATA and/or --envs DIR")
    ensure_output_dir(args.out)
    specs = DEFAULT_CRITERIA if args.criteria is None else [s for s in args.criteria.split(",") if s.strip()]
    make_criteria(specs)  # fail on a bad criterion before loading anything heavy
    check_count("--batch-size", args.batch_size)
    from mapcomplete.model.infer import CompletenessEstimator

    estimator = CompletenessEstimator.load(args.model, backend=args.backend)
    predictor = estimator_predictor(estimator, batch_size=args.batch_size)
    out = Path(args.out)
    progress = progress_enabled(args)
    extra = []
    if args.envs is not None:
        extra.append(simulate_dataset(args.envs, out / "simulated_data", protocol=args.protocol,
                                      runs_per_env=args.runs_per_env, seed=args.seed, workers=args.workers,
                                      progress=progress))
    split = None if args.split == "all" else args.split
    if args.data is not None:
        main, rest = args.data, extra
    else:
        main, rest, split = extra[0], [], None
    result = evaluate_dataset(main, predictor, protocol=args.protocol, split=split, criteria=specs,
                              progress=progress, extra=rest)
    model_info = {"source": str(estimator.source), "name": estimator.model_name, "backend": estimator.backend,
                  **{k: v for k, v in estimator.describe().items() if isinstance(v, (str, int, float, bool))},
                  "calibration": None if estimator.calibration is None else
                  {"method": estimator.calibration.method, "file": str(estimator.calibration.path)}}
    metrics = write_report(result, out, model=model_info, plots=not args.no_plots)
    if args.json:
        print_json(_headline(metrics, out))
        return 0
    p = metrics["stopping"]["primary"]
    print(f"{out / 'report.md'}: {metrics['counts']['n_runs']} runs, {metrics['counts']['n_maps']} maps")
    for th, c in metrics["classification"].items():
        acc = "n/a" if c["accuracy"] is None else f"{100 * c['accuracy']:.1f}%"
        fe = "n/a" if c["fe_pct"] is None else f"{c['fe_pct']:.2f}%"
        print(f"  theta {th}: accuracy {acc}, FE {fe}")
    if p is not None:
        o = metrics["stopping"]["criteria"][p]["overall"]
        print(f"  {p}: time saved {100 * o['delta_t_hat']:.1f}% (ideal {100 * o['delta_t_bar']:.1f}%), "
              f"err_t {100 * o['err_t']:.1f}%, area missed {100 * o['area_missed']:.2f}%")
    if metrics["area"] is not None:
        print(f"  err_A {100 * metrics['area']['overall']['mean']:.2f}%")
    cal = metrics.get("calibration")
    if cal and cal.get("ece_raw") is not None:
        after = "" if cal.get("ece_calibrated") is None else f", calibrated {100 * cal['ece_calibrated']:.2f}%"
        print(f"  ECE ({cal['n_bins']} bins) raw {100 * cal['ece_raw']:.2f}%{after}; reliability.png")
    return 0
