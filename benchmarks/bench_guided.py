"""Saliency-guided exploration against nearest-frontier, same environments, same seeds.

For each environment and seed, both strategies explore until no frontier is left
(or the time budget ends). Recorded per run (simulated seconds and metres):

* ``t_90_s`` / ``t_95_s``: first time the explored-area fraction A_t reaches 0.9 / 0.95;
* ``t_bar_s``: first time the map is labelled explored by the label rule (checked every
  ``--label-every-s`` simulated seconds, like the data set's online snapshots);
* ``t_end_s``: time the run ended; ``distance_m`` total distance driven, and the distance
  at ``t_95_s`` and at ``t_bar_s``;
* ``model_queries`` and their wall time (the guided runs).

A time that is never reached is ``null`` in the runs and counts as the run's end time
(``t_end_s``) in the means, which are reported with the number of runs that reached it.
The summary pairs the two strategies run by run (same env, same seed): the mean
difference guided - nearest (negative = guided is faster), how many runs guided won and
lost, and a two-sided sign test p-value (ties left out).

Usage::

    python benchmarks/bench_guided.py --model MODEL_DIR --envs ENVS_DIR [--data DATA --split test]
        [--seeds 0 1 2] [--max-envs 10] [--query-every-s 30] [--weight 4] [--spread-m 1]
        [--markdown OUT.md]

Prints one JSON object (benchmarks/_common.py emit) that includes the markdown table.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import binomtest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import emit  # noqa: E402
from mapcomplete._io import atomic_write_text  # noqa: E402
from mapcomplete.dataset.labels import LabelRule  # noqa: E402
from mapcomplete.dataset.store import read_metadata  # noqa: E402
from mapcomplete.envs import Environment, list_environments, load_environment  # noqa: E402
from mapcomplete.errors import EvaluationError  # noqa: E402
from mapcomplete.sim.config import SimConfig  # noqa: E402
from mapcomplete.sim.explorer import ExplorationSim  # noqa: E402

METRICS = ("t_90_s", "t_95_s", "t_bar_s", "t_end_s", "distance_m", "distance_at_t95_m", "distance_at_t_bar_m")


def explore(env: Environment, config: SimConfig, *, strategy: str, strategy_kwargs: dict[str, Any] | None,
            seed: int, rule: LabelRule, label_every_s: float) -> dict[str, Any]:
    """One run; the figures listed in the module docstring."""
    sim = ExplorationSim(env, config, strategy=strategy, strategy_kwargs=strategy_kwargs)
    obs = sim.reset(seed=seed)
    truth = env.free_mask
    res = env.grid.resolution_m
    out: dict[str, Any] = {"env": env.name, "seed": seed, "strategy": strategy,
                           "t_90_s": None, "t_95_s": None, "t_bar_s": None,
                           "distance_at_t95_m": None, "distance_at_t_bar_m": None}
    next_label_s = 0.0
    terminated = truncated = False
    t0 = time.perf_counter()
    while True:
        a = obs.area_fraction
        if out["t_90_s"] is None and a >= 0.9:
            out["t_90_s"] = obs.time_s
        if out["t_95_s"] is None and a >= 0.95:
            out["t_95_s"] = obs.time_s
            out["distance_at_t95_m"] = obs.distance_m
        if out["t_bar_s"] is None and (obs.time_s >= next_label_s or terminated or truncated):
            next_label_s = obs.time_s + label_every_s
            if a >= rule.alpha and rule.label(obs.grid.cells, truth, resolution_m=res).explored:
                out["t_bar_s"] = obs.time_s
                out["distance_at_t_bar_m"] = obs.distance_m
        if terminated or truncated:
            break
        obs, terminated, truncated, _ = sim.step()
    out.update(t_end_s=obs.time_s, distance_m=obs.distance_m, final_area_fraction=obs.area_fraction,
               terminated=bool(terminated), wall_s=time.perf_counter() - t0)
    return out


def _mean(values: list[float]) -> float | None:
    return float(np.mean(values)) if values else None


def summarise(runs: list[dict[str, Any]]) -> dict[str, Any]:
    by = {s: {(r["env"], r["seed"]): r for r in runs if r["strategy"] == s} for s in ("nearest", "saliency")}
    keys = sorted(set(by["nearest"]) & set(by["saliency"]))
    summary: dict[str, Any] = {"n_pairs": len(keys)}
    for s in ("nearest", "saliency"):
        rs = [by[s][k] for k in keys]
        summary[s] = {}
        for m in METRICS:
            vals = [r[m] if r[m] is not None else (r["t_end_s"] if m.startswith("t_") else r["distance_m"])
                    for r in rs]
            summary[s][m] = _mean([float(v) for v in vals])
            summary[s][f"{m}_reached"] = sum(1 for r in rs if r[m] is not None)
    paired: dict[str, Any] = {}
    for m in METRICS:
        d = []
        for k in keys:
            a, b = by["saliency"][k][m], by["nearest"][k][m]
            if a is not None and b is not None:
                d.append(float(a) - float(b))
        better, worse = sum(1 for x in d if x < 0), sum(1 for x in d if x > 0)
        paired[m] = {
            "sign_test_p": float(binomtest(better, better + worse).pvalue) if better + worse else None,
            "mean_diff": _mean(d),
            "median_diff": float(np.median(d)) if d else None,
            "guided_better": sum(1 for x in d if x < 0),
            "guided_worse": sum(1 for x in d if x > 0),
            "n": len(d),
        }
    summary["guided_minus_nearest"] = paired
    return summary


def markdown(summary: dict[str, Any]) -> str:
    def f(v: Any, unit: str) -> str:
        return "–" if v is None else (f"{v:.0f} s" if unit == "s" else f"{v:.1f} m")

    lines = [
        f"| metric (mean over {summary['n_pairs']} runs) | nearest frontier | saliency-guided | "
        "guided − nearest (mean, paired) | guided better / worse | sign test p |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    names = {"t_90_s": "time to A_t = 0.9", "t_95_s": "time to A_t = 0.95", "t_bar_s": "t̄ (labelled explored)",
             "t_end_s": "end of exploration", "distance_m": "distance travelled",
             "distance_at_t95_m": "distance at A_t = 0.95", "distance_at_t_bar_m": "distance at t̄"}
    for m in METRICS:
        unit = "s" if m.endswith("_s") else "m"
        p = summary["guided_minus_nearest"][m]
        diff = "–" if p["mean_diff"] is None else (
            f"{p['mean_diff']:+.0f} s" if unit == "s" else f"{p['mean_diff']:+.1f} m")
        lines.append(
            f"| {names[m]} | {f(summary['nearest'][m], unit)} | {f(summary['saliency'][m], unit)} | {diff} | "
            f"{p['guided_better']} / {p['guided_worse']} of {p['n']} | "
            f"{'–' if p['sign_test_p'] is None else format(p['sign_test_p'], '.2f')} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--model", required=True, help="model directory or file (needs model.pt for Grad-CAM)")
    ap.add_argument("--envs", default=None, help="environments directory (default: the data set's envs_dir)")
    ap.add_argument("--data", default=None, help="data set: take its --split environments and its settings")
    ap.add_argument("--split", default="test")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--max-envs", type=int, default=10)
    ap.add_argument("--query-every-s", type=float, default=30.0)
    ap.add_argument("--weight", type=float, default=4.0)
    ap.add_argument("--spread-m", type=float, default=1.0)
    ap.add_argument("--target", default="class_logit", choices=["class_logit", "log_odds"])
    ap.add_argument("--label-every-s", type=float, default=30.0)
    ap.add_argument("--max-time-s", type=float, default=None, help="default: the simulator's (or data set's)")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--markdown", default=None, help="also write the table to this file")
    args = ap.parse_args(argv)

    import torch

    from mapcomplete.model.guided import guided_strategy_kwargs
    from mapcomplete.model.infer import CompletenessEstimator

    torch.set_num_threads(args.threads)
    meta: dict[str, Any] = read_metadata(args.data) if args.data else {}
    params = meta.get("params", {}) if isinstance(meta.get("params"), dict) else {}
    rule = LabelRule.from_dict(meta.get("label_rule", {}))
    sim_dict = params.get("sim_config")
    config = SimConfig.from_dict(sim_dict) if isinstance(sim_dict, dict) else SimConfig()
    if args.max_time_s is not None:
        config = SimConfig.from_dict({**config.to_dict(), "max_time_s": float(args.max_time_s)})
    envs_dir = Path(args.envs or meta.get("envs_dir", ""))
    paths = list_environments(envs_dir)
    if args.data:
        splits = meta.get("splits", {})
        paths = [p for p in paths if splits.get(p.stem) == args.split]
        if not paths:
            raise EvaluationError(f"{args.data}: no environment of split {args.split!r} in {envs_dir}")
    paths = paths[: args.max_envs]
    est = CompletenessEstimator.load(args.model, backend="torch", num_threads=args.threads)

    runs: list[dict[str, Any]] = []
    query_stats: list[dict[str, Any]] = []
    for p in paths:
        env = load_environment(p)
        for seed in args.seeds:
            runs.append(explore(env, config, strategy="nearest", strategy_kwargs=None, seed=seed, rule=rule,
                                label_every_s=args.label_every_s))
            kw = guided_strategy_kwargs(est, query_every_s=args.query_every_s, weight=args.weight,
                                        target=args.target, spread_m=args.spread_m)
            r = explore(env, config, strategy="saliency", strategy_kwargs=kw, seed=seed, rule=rule,
                        label_every_s=args.label_every_s)
            r["model_queries"] = kw["score_fn"].stats()
            query_stats.append(r["model_queries"])
            runs.append(r)
            print(f"{env.name} seed {seed}: nearest t95={runs[-2]['t_95_s']} guided t95={r['t_95_s']}",
                  file=sys.stderr)
    summary = summarise(runs)
    table = markdown(summary)
    if args.markdown:
        atomic_write_text(args.markdown, table)
    total_q = sum(q["n_calls"] for q in query_stats)
    emit("guided", {
        "summary": summary,
        "markdown": table,
        "runs": runs,
        "model_query_mean_s": (sum(q["total_time_s"] for q in query_stats) / total_q) if total_q else None,
        "settings": {
            "model": str(args.model), "envs": str(envs_dir), "data": args.data, "split": args.split,
            "environments": [p.stem for p in paths], "seeds": args.seeds, "query_every_s": args.query_every_s,
            "weight": args.weight, "spread_m": args.spread_m, "target": args.target,
            "label_every_s": args.label_every_s, "label_rule": rule.to_dict(),
            "max_time_s": config.max_time_s, "image_size": est.image_size,
            "nan_policy": "unreached times count as t_end_s in the means",
        },
    })
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
