"""Would averaging the area estimate over a run beat the per-map Â? (a sequential estimate of the
building's free area, measured on real-building runs).

The total free area F of a building is the same for every map of its run, and each map gives an
estimate of it, ``F̂_s = K_s / Â_s`` (``K_s`` the map's known free area, Â_s the model's area
estimate; none below Â = 0.05, :data:`mapcomplete.model.remaining.MIN_AREA_FRACTION`). The
candidates average the logs of the estimates so far,

    F̂_t = max(K_t, exp(Σ_s w_s log F̂_s / Σ_s w_s)),  w_s = K_s^γ · exp(−(t − t_s) / τ),

and give ``Â_t = K_t / F̂_t``: γ ∈ {0, 1, 2} (more weight to the maps that know more), τ ∈ {60,
300, 900, ∞} s (forgetting). Each is compared with the per-map Â by the area error err_A (mean
|Â − A_t| over the maps) and by the mean over runs of Spearman's ρ between Â and t.

Usage::

    python benchmarks/bench_area_sequence.py --data D1 [D2 ...] [--model M] [--split val] [--workers 2]

``--data`` are ``realbench`` (or ``dataset build``) data sets whose maps form runs; prints one JSON
object: per candidate err_A, ρ and err_A per data set.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections import defaultdict
from multiprocessing import Pool
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import spearmanr

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import emit  # noqa: E402

MIN_AREA_FRACTION = 0.05
GAMMAS = (0, 1, 2)
TAUS_S = (60.0, 300.0, 900.0, math.inf)


def _predict(arg: tuple[str, str | None, str]) -> list[dict[str, Any]]:
    """The runs of one data set's ``split``: per run, its maps' t, A_t, K_t, Â_t in time order."""
    path, model, split = arg
    from mapcomplete.dataset.store import DatasetStore
    from mapcomplete.model.infer import CompletenessEstimator

    est = CompletenessEstimator.load(model, num_threads=1)
    store = DatasetStore(path, cache_runs=1)
    by_file: dict[str, list[Any]] = defaultdict(list)
    for row in store.rows(split):
        by_file[row.file].append(row)
    runs = []
    for file, rows in sorted(by_file.items()):
        rows.sort(key=lambda r: r.t_s)
        run = store.run(file)
        grids = [run.grid(r.snapshot) for r in rows]
        preds = est.predict_many(grids)
        runs.append({"data": Path(path).name, "file": file,
                     "t_s": np.array([r.t_s for r in rows]), "A": np.array([r.area_fraction for r in rows]),
                     "K": np.array([g.free_m2 for g in grids]),
                     "Ahat": np.array([np.nan if p.area_fraction is None else p.area_fraction for p in preds])})
    return runs


def sequential(t_s: np.ndarray, known_m2: np.ndarray, a_hat: np.ndarray, *, gamma: float, tau_s: float) -> np.ndarray:
    """``Â_t = K_t / F̂_t`` of the candidate (module docstring); Â_t itself until a first F̂ exists."""
    out = a_hat.copy()
    num = den = 0.0
    last = None
    for j in range(t_s.size):
        if last is not None and math.isfinite(tau_s):
            f = math.exp(-(t_s[j] - last) / tau_s)
            num *= f
            den *= f
        last = t_s[j]
        if a_hat[j] >= MIN_AREA_FRACTION and known_m2[j] > 0:
            w = known_m2[j] ** gamma
            num += w * math.log(known_m2[j] / a_hat[j])
            den += w
        if den > 0:
            out[j] = known_m2[j] / max(known_m2[j], math.exp(num / den))
    return out


def _score(runs: list[dict[str, Any]], estimate: Any) -> dict[str, Any]:
    errs: dict[str, list[np.ndarray]] = defaultdict(list)
    rhos = []
    for run in runs:
        a = estimate(run)
        ok = np.isfinite(a)
        errs[run["data"]].append(np.abs(a[ok] - run["A"][ok]))
        if ok.sum() >= 3:
            rhos.append(float(spearmanr(run["t_s"][ok], a[ok]).statistic) if np.ptp(a[ok]) > 0 else 0.0)
    every = np.concatenate([e for v in errs.values() for e in v])
    return {"err_A": float(every.mean()), "spearman_mean": float(np.mean(rhos)), "maps": int(every.size),
            "per_data_err_A": {k: float(np.concatenate(v).mean()) for k, v in sorted(errs.items())}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--data", nargs="+", required=True)
    ap.add_argument("--model", default=None, help="model directory (default: the shipped model)")
    ap.add_argument("--split", default="val")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    jobs = [(d, args.model, args.split) for d in args.data]
    with Pool(max(1, min(args.workers, len(jobs)))) as pool:
        runs = [r for part in pool.map(_predict, jobs, chunksize=1) for r in part]
    figures: dict[str, Any] = {"split": args.split, "data": args.data, "runs": len(runs),
                               "per_map": _score(runs, lambda r: r["Ahat"])}
    for g in GAMMAS:
        for tau in TAUS_S:
            figures[f"gamma={g},tau_s={tau:g}"] = _score(
                runs, lambda r, g=g, tau=tau: sequential(r["t_s"], r["K"], r["Ahat"], gamma=g, tau_s=tau))
    emit("area_sequence", figures)


if __name__ == "__main__":
    main()
