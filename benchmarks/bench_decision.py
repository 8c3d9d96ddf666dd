"""Statistics-decision models on real-building runs, from the map statistics alone (no CNN).

    python benchmarks/bench_decision.py --data R/data/reference R/data/front-180 R/data/random-start \\
        --bench R --split val --model shipped=src/mapcomplete/data/model refit=runs/refit \\
        --stats-cache runs/stats-val.npz [--workers 2] [--criteria SPEC ...] [--out F.json]

For a model with ``decision: stats`` p_explored depends on the map's statistics only (docs/model.md,
"Doorway statistics"), and a refit (``mapcomplete refit-decision``) changes nothing else, so
models that share the base's image network and regressor can be compared on p alone (models of
different statistics versions too: the newest version is computed, and an older one is its first
values): every map's statistics are computed once (in ``--workers`` processes, kept in ``--stats-cache``) and each
model's p comes from :func:`mapcomplete.model.decision.decision_probabilities`. Per model: accuracy
/ FE / precision / recall of explored at θ 0.5 and 0.8, pooled and per data set; the stopping
figures of ``--criteria`` (default: the default online criterion, the per-map rule, ``frontiers``
and the oracle; they must not need Â or a calibration) with the runs of the data sets pooled; and,
with ``--bench`` (a ``mapcomplete realbench`` folder), the room-missing / corners / complete cases
of the split's maps (the same seeds as the benchmark). Prints one JSON object.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import emit, realbench_case_inputs  # noqa: E402
from mapcomplete.dataset.store import DatasetStore  # noqa: E402
from mapcomplete.evaluation import evaluate_dataset  # noqa: E402
from mapcomplete.evaluation.metrics import summarize_stops  # noqa: E402
from mapcomplete.stopping import DEFAULT_ONLINE_CRITERION, parse_criterion_spec  # noqa: E402


def _run_stats(args: tuple[str, str, str]) -> dict[str, Any]:
    from mapcomplete.model.decision import StatsCache

    data, file, stats = args
    rec = DatasetStore(data).run(file)
    cache = StatsCache()
    for i in range(rec.n_snapshots):
        g = rec.grid(i)
        if g.known_mask.any():
            cache.get(g, stats)
    return cache.items()


def fill_cache(cache: Any, data: list[str], split: Any, stats: str, workers: int) -> None:
    from mapcomplete.model.decision import map_key

    t0 = time.perf_counter()
    jobs = []
    for d in data:
        store = DatasetStore(d, cache_runs=1)
        for f in sorted({r.file for r in store.rows(split)}):
            rec = store.run(f)
            grids = (rec.grid(i) for i in range(rec.n_snapshots))
            if any(g.known_mask.any() and not cache.has(map_key(g, stats)) for g in grids):
                jobs.append((d, f, stats))
    if workers <= 1:
        for j in jobs:
            cache.update(_run_stats(j))
    else:
        with ProcessPoolExecutor(workers, mp_context=get_context("spawn")) as pool:
            for k, res in enumerate(pool.map(_run_stats, jobs, chunksize=1)):
                cache.update(res)
                if k % 50 == 49:
                    cache.save()
    cache.save()
    print(f"statistics of {len(jobs)} runs in {time.perf_counter() - t0:.0f} s ({len(cache)} maps cached)",
          file=sys.stderr)


def stats_predictor(net: Any, cache: Any, version: str) -> Any:
    """p from the cached ``version`` statistics, cut to the network's own (an older version's values
    are the first values of every newer one)."""
    from mapcomplete.model.decision import decision_probabilities

    def predict(grids: Any) -> tuple[Any, ...]:
        p = np.zeros(len(grids))
        known = [i for i, g in enumerate(grids) if g.known_mask.any()]
        if known:
            x = np.stack([cache.get(grids[i], version) for i in known])
            p[known] = decision_probabilities(net, x[:, :net.n_stats])
        return p, None

    return predict


def confusion(p: np.ndarray, y: np.ndarray, theta: float) -> dict[str, Any]:
    e = p >= theta
    tp, fp = int((e & y).sum()), int((e & ~y).sum())
    fn = int((~e & y).sum())
    n = len(y)
    return {"accuracy": float((e == y).mean()) if n else None, "fe": fp / n if n else None,
            "precision": tp / (tp + fp) if tp + fp else None, "recall": tp / (tp + fn) if tp + fn else None,
            "n": n}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", required=True, nargs="+", help="online data sets (realbench's OUT/data/SETUP)")
    ap.add_argument("--split", default="val", help="split(s), comma-separated (default val)")
    ap.add_argument("--model", required=True, nargs="+", metavar="NAME=DIR", help="models with decision 'stats'")
    ap.add_argument("--bench", default=None, help="the realbench folder of --data, for the room / corner cases")
    ap.add_argument("--criteria", nargs="*", default=None, help="stopping criteria (default: see the docstring)")
    ap.add_argument("--stats-cache", default=None, help="npz file keeping the maps' statistics")
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--out", default=None, help="also write the JSON here")
    args = ap.parse_args()

    from mapcomplete.model.checkpoint import load_networks
    from mapcomplete.model.decision import StatsCache

    t0 = time.perf_counter()
    split: Any = tuple(args.split.split(",")) if "," in args.split else args.split
    nets = {}
    for spec in args.model:
        name, _, path = spec.partition("=")
        nets[name] = (path, load_networks(path).classifier)
    from mapcomplete.grid.stats import STATS_VERSIONS

    # the newest version the models take: every older version's values are its first values
    version = max({n.config.stats for _, n in nets.values()}, key=STATS_VERSIONS.index)
    cache = StatsCache(args.stats_cache)
    fill_cache(cache, args.data, split, version, args.workers)
    criteria = args.criteria if args.criteria is not None else [
        DEFAULT_ONLINE_CRITERION, "cnn:theta=0.5", "frontiers", "oracle"]
    out: dict[str, Any] = {"command": " ".join(["python", *sys.argv]), "data": args.data, "split": args.split,
                           "stats": version, "criteria": criteria, "models": {}}
    for name, (path, net) in nets.items():
        predictor = stats_predictor(net, cache, version)
        res = [evaluate_dataset(d, predictor, protocol="online", split=split, criteria=criteria) for d in args.data]
        p = np.concatenate([r.maps.p_explored for r in res])
        y = np.concatenate([r.maps.explored for r in res])
        fig: dict[str, Any] = {
            "model": path, "n_maps": int(len(y)), "n_runs": sum(r.n_runs for r in res),
            "theta_0.5": confusion(p, y, 0.5), "theta_0.8": confusion(p, y, 0.8),
            "per_data": {Path(d).name: confusion(r.maps.p_explored, r.maps.explored, 0.5)
                         for d, r in zip(args.data, res)},
            "stopping": {}}
        for c in criteria:
            label = parse_criterion_spec(c).label
            s = summarize_stops([st for r in res for st in r.stops[label]]).as_dict()
            fig["stopping"][c] = {k: s[k] for k in ("delta_t_hat", "area_missed", "area_missed_max", "n_early",
                                                    "n_never_fired", "n_runs")}
        if args.bench:
            fig["cases"] = case_figures(Path(args.bench), args.split, [Path(d).name for d in args.data], predictor)
        out["models"][name] = fig
        cache.save()
    out["wall_s"] = round(time.perf_counter() - t0, 1)
    emit("decision", out, out=args.out)


def case_figures(bench: Path, split: str, setups: list[str], predictor: Any) -> dict[str, Any]:
    from mapcomplete.dataset.labels import LabelRule
    from mapcomplete.evaluation.realbench_cases import case_figures as figures_of_cases
    from mapcomplete.evaluation.realbench_cases import run_case_sets

    inputs = realbench_case_inputs(bench, split, ",".join(setups))
    data = inputs["data"]
    rows, skipped = run_case_sets(data, inputs["stores"], lambda grids: predictor(list(grids)), inputs["seed"],
                                  inputs["options"], LabelRule())
    return {"pooled": figures_of_cases(rows), "skipped": skipped,
            "per_setup": {s.name: figures_of_cases([r for r in rows if r["setup"] == s.name]) for s in data.setups}}


if __name__ == "__main__":
    main()
