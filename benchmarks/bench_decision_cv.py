"""Do new statistics or another decision carry across buildings? Grouped cross-validation by building.

    python benchmarks/bench_decision_cv.py --model src/mapcomplete/data/model \\
        --data R_TRAIN/data/reference R_TRAIN/data/front-180 R_TRAIN/data/random-start --split train --every 4 \\
        --extra GEN/data --stats map-v3 --l2 1e-3 1e-2 1e-1 --folds 5 --seed 2026 \\
        --stats-cache runs/stats-cv.npz [--hgb] [--workers 2] [--out F.json]

The maps of ``--data`` (every ``--every``-th map of each run of ``--split``) are split into
``--folds`` groups of whole buildings (the building of each real floor from the real-building
split file, ``--split-file``; the buildings shuffled with ``numpy.random.default_rng(--seed)``).
For each fold the decision is fitted on the other folds' maps, with every map of the ``--extra``
data sets (any split; e.g. generated buildings) added when asked, and judged on the fold's maps;
the figures are the means over the folds (and each fold's accuracy), and per source (the real
maps' sources, every map judged by the fit of the fold that holds it). Fits, per ``--l2``:

* ``shipped``: the model's own decision, not fitted (the reference);
* ``lin-BASE``: :func:`mapcomplete.model.decision.refit_decision` of the model's decision on its
  own statistics;
* ``lin-STATS``: the side input first widened to ``--stats``
  (:func:`mapcomplete.model.decision.extend_side_input`), then refitted;
* with ``--hgb``, for information: scikit-learn's ``HistGradientBoostingClassifier`` on ``log1p``
  of either statistics (a nonlinear decision, not something a model can ship today).

Each fit is made twice, with and without ``--extra``. Only the training floors are read: this is
the development check of a new decision, the validation floors stay for the candidates' one
reading. Prints one JSON object.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import emit  # noqa: E402
from bench_decision import fill_cache  # noqa: E402
from mapcomplete.dataset.store import DatasetStore  # noqa: E402


def load_maps(dirs: list[str], split: Any, every: int, stats: str, cache: Any) -> dict[str, Any]:
    from mapcomplete.model.decision import collect_stats

    xs, ys, envs = [], [], []
    for d in dirs:
        t = collect_stats(DatasetStore(d, cache_runs=1), split, stats=stats, every=every, cache=cache)
        xs.append(t.stats)
        ys.append(t.explored)
        envs += list(t.env)
    return {"x": np.concatenate(xs), "y": np.concatenate(ys), "env": np.array(envs)}


def building_of(split_file: str | None) -> dict[str, str]:
    from mapcomplete.envs.realmaps import load_realmaps_split
    from mapcomplete.evaluation.realdata import env_name

    return {env_name(m): f"{m.source}/{m.building}" for m in load_realmaps_split(split_file)}


def hgb_probabilities(x_fit: np.ndarray, y_fit: np.ndarray, x: np.ndarray, seed: int) -> np.ndarray:
    from sklearn.ensemble import HistGradientBoostingClassifier

    h = HistGradientBoostingClassifier(max_iter=150, learning_rate=0.05, max_leaf_nodes=15, l2_regularization=1.0,
                                       random_state=seed)
    h.fit(np.log1p(np.clip(x_fit, 0, None)), y_fit)
    p: np.ndarray = h.predict_proba(np.log1p(np.clip(x, 0, None)))[:, 1]
    return p


def per_source(p: np.ndarray, y: np.ndarray, sources: np.ndarray) -> dict[str, dict[str, float]]:
    out = {}
    for s in sorted(set(sources)):
        m = sources == s
        e = p[m] >= 0.5
        out[s] = {"accuracy": round(float((e == y[m]).mean()), 4), "fe": round(float((e & ~y[m]).mean()), 4),
                  "n": int(m.sum()), "explored_share": round(float(y[m].mean()), 4)}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", required=True, help="a model with decision 'stats'")
    ap.add_argument("--data", required=True, nargs="+", help="data sets of real floors (realbench's OUT/data/SETUP)")
    ap.add_argument("--split", default="train")
    ap.add_argument("--every", type=int, default=4, help="every K-th map of each run of --data (default 4)")
    ap.add_argument("--extra", nargs="*", default=[], help="data sets added to every fit (every map, any split)")
    ap.add_argument("--stats", default="map-v3", help="the newer statistics version to widen to (default map-v3)")
    ap.add_argument("--l2", type=float, nargs="+", default=[1e-3, 1e-2, 1e-1])
    ap.add_argument("--folds", type=int, default=5)
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--split-file", default=None, help="the real-building split file (default configs/realmaps-split.yaml)")
    ap.add_argument("--hgb", action="store_true", help="also a gradient-boosted decision, for information")
    ap.add_argument("--stats-cache", default=None)
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--out", default=None)
    args = ap.parse_args()

    from mapcomplete.grid.stats import STATS_INPUTS
    from mapcomplete.model.checkpoint import load_networks
    from mapcomplete.model.decision import (
        StatsCache,
        decision_probabilities,
        extend_side_input,
        refit_decision,
    )

    t0 = time.perf_counter()
    net = load_networks(args.model).classifier
    base = net.config.stats
    k_base = STATS_INPUTS[base]
    cache = StatsCache(args.stats_cache)
    fill_cache(cache, args.data, args.split, args.stats, args.workers)
    fill_cache(cache, args.extra, None, args.stats, args.workers)
    real = load_maps(args.data, args.split, args.every, args.stats, cache)
    extra = load_maps(args.extra, None, 1, args.stats, cache) if args.extra else None
    bld = building_of(args.split_file)
    missing = sorted({e for e in real["env"] if e not in bld})
    if missing:
        raise SystemExit(f"error: {len(missing)} environments are not in the split file, e.g. {missing[0]}")
    groups = np.array([bld[e] for e in real["env"]])
    sources = np.array([g.split("/")[0] for g in groups])
    buildings = np.array(sorted(set(groups)))
    np.random.default_rng(args.seed).shuffle(buildings)
    folds = np.array_split(buildings, args.folds)
    lin_base, lin_new = f"lin-{base}", f"lin-{args.stats}"
    out: dict[str, Any] = {"command": " ".join(["python", *sys.argv]), "base_stats": base, "stats": args.stats,
                           "n_maps": int(len(real["y"])), "n_explored": int(real["y"].sum()),
                           "n_buildings": int(len(buildings)), "n_extra_maps": 0 if extra is None else int(len(extra["y"])),
                           "folds": [sorted(f.tolist()) for f in folds], "fits": {}}
    for with_extra in ([True, False] if extra is not None else [False]):
        for l2 in args.l2:
            names = ["shipped", lin_base, lin_new] + ([f"hgb-{base}", f"hgb-{args.stats}"] if args.hgb else [])
            acc: dict[str, list[float]] = {n: [] for n in names}
            fe: dict[str, list[float]] = {n: [] for n in names}
            held_p = {n: np.zeros(len(real["y"])) for n in names}  # every map's p from the fold holding it
            for fold in folds:
                held = np.isin(groups, fold)
                x_fit, y_fit = real["x"][~held], real["y"][~held]
                if with_extra and extra is not None:
                    x_fit, y_fit = np.concatenate([x_fit, extra["x"]]), np.concatenate([y_fit, extra["y"]])
                x_new, y = real["x"][held], real["y"][held]
                x_base = x_new[:, :k_base]
                p = {"shipped": decision_probabilities(net, x_base),
                     lin_base: decision_probabilities(refit_decision(net, x_fit[:, :k_base], y_fit, l2=l2)[0], x_base),
                     lin_new: decision_probabilities(refit_decision(extend_side_input(net, args.stats, x_fit), x_fit,
                                                                    y_fit, l2=l2)[0], x_new)}
                if args.hgb:
                    p[f"hgb-{base}"] = hgb_probabilities(x_fit[:, :k_base], y_fit, x_base, args.seed)
                    p[f"hgb-{args.stats}"] = hgb_probabilities(x_fit, y_fit, x_new, args.seed)
                for n in names:
                    held_p[n][held] = p[n]
                    e = p[n] >= 0.5
                    acc[n].append(float((e == y).mean()))
                    fe[n].append(float((e & ~y).mean()))
            key = f"{'with' if with_extra else 'without'}_extra l2={l2:g}"
            out["fits"][key] = {n: {"accuracy": round(float(np.mean(acc[n])), 4), "fe": round(float(np.mean(fe[n])), 4),
                                    "fold_accuracy": [round(a, 3) for a in acc[n]],
                                    "per_source": per_source(held_p[n], real["y"], sources)} for n in names}
            print(key, {n: out["fits"][key][n]["accuracy"] for n in names}, file=sys.stderr, flush=True)
    out["wall_s"] = round(time.perf_counter() - t0, 1)
    emit("decision_cv", out, out=args.out)


if __name__ == "__main__":
    main()
