"""End-to-end evaluation figures on small generated environments (not the reference's scale).

Generates ``--envs`` small environments, builds a batch data set (600 s snapshots) and an
online one (30 s) of them, trains the ``tiny`` network briefly on the batch train split,
and evaluates every criterion on the test split of both. Prints one JSON object with
the headline figures, the timings and the machine.

    python benchmarks/bench_evaluate.py --envs 10 --runs-per-env 3 --work /tmp/bench_eval
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from _common import emit


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--envs", type=int, default=10)
    ap.add_argument("--runs-per-env", type=int, default=3)
    ap.add_argument("--epochs", type=int, default=4)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--work", default="/tmp/bench_evaluate")
    args = ap.parse_args()

    from mapcomplete.dataset.build import build_dataset
    from mapcomplete.envs import generate_environments, save_environment
    from mapcomplete.evaluation import estimator_predictor, evaluate_dataset, write_report
    from mapcomplete.model.infer import CompletenessEstimator
    from mapcomplete.model.train import TrainConfig, train

    work = Path(args.work)
    envs_dir = work / "envs"
    t: dict[str, float] = {}
    t0 = time.perf_counter()
    if not envs_dir.is_dir():
        for env in generate_environments(args.envs, seed=args.seed, size="small", resolution_m=0.1):
            save_environment(env, envs_dir)
    t["generate_s"] = time.perf_counter() - t0
    figures: dict[str, Any] = {"params": vars(args)}
    for proto in ("batch", "online"):
        t0 = time.perf_counter()
        build_dataset(envs_dir, work / f"data_{proto}", runs_per_env=args.runs_per_env, protocol=proto,  # type: ignore[arg-type]
                      seed=args.seed, workers=args.workers, progress=False)
        t[f"build_{proto}_s"] = time.perf_counter() - t0
    model_dir = work / "model"
    t0 = time.perf_counter()
    if not (model_dir / "model.pt").is_file():
        cfg = TrainConfig(model="tiny", image_size=64, epochs=args.epochs, batch_size=16, num_threads=2,
                          patience=0, seed=args.seed)
        train(cfg, data_dir=work / "data_batch", out_dir=model_dir, progress=False)
    t["train_s"] = time.perf_counter() - t0
    est = CompletenessEstimator.load(model_dir, backend="torch", num_threads=2)
    for proto in ("batch", "online"):
        t0 = time.perf_counter()
        res = evaluate_dataset(work / f"data_{proto}", estimator_predictor(est), protocol=proto, split="test")
        m = write_report(res, work / f"report_{proto}", model={"source": str(model_dir), **est.describe()})
        t[f"evaluate_{proto}_s"] = time.perf_counter() - t0
        crit = m["stopping"]["criteria"]
        figures[proto] = {
            "counts": m["counts"],
            "accuracy_0.5": m["classification"]["0.5"]["accuracy"],
            "fe_pct_0.5": m["classification"]["0.5"]["fe_pct"],
            "err_A": None if m["area"] is None else m["area"]["overall"]["mean"],
            "criteria": {k: {f: v["overall"][f] for f in ("delta_t_hat", "delta_t_bar", "err_t", "area_missed",
                                                             "n_early", "n_never_fired")}
                         for k, v in crit.items()},
            "pareto_front": m["stopping"]["pareto_front"],
            "predict_ms_per_map": 1e3 * res.timing_s["predict_s"] / max(1, res.n_predicted),
            "report": str(work / f"report_{proto}" / "report.md"),
        }
    figures["timing_s"] = t
    emit("evaluate", figures)


if __name__ == "__main__":
    main()
