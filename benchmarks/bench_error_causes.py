"""Where a model's per-map errors on explored runs come from, by what the ground truth says of each map.

    python benchmarks/bench_error_causes.py --data R/data/reference R/data/front-180 --envs R/envs \\
        [--split val] [--model M] [--theta 0.5] [--workers 2] [--out F]

``--data``: data sets of explored runs (``mapcomplete realbench`` ``R/data/SETUP`` folders, or
``dataset build`` outputs), ``--envs``: their environments (a folder, or a realbench ``R/envs``
with ``res-0.05`` / ``res-0.1`` sub-folders). Every map of ``--split`` is predicted by the model
and classified by :mod:`mapcomplete.evaluation.errorcauses` (false explored: ``far``, ``visible
pocket``, ``hidden pocket``; false not-explored: ``door pocket``, ``other``; the nearly complete
not-explored maps binned by their largest unexplored cluster's area and width). Prints one JSON
object: pooled, per data set and per source (the environment name's prefix: ``kth``,
``school``, ``office``, ``radish``, ``strands`` ...). Diagnostic only: no target.
"""

from __future__ import annotations

import argparse
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import emit  # noqa: E402


def _env_path(envs: Path, name: str, resolution_m: float) -> Path:
    sub = envs / f"res-{resolution_m:g}"
    return (sub if sub.is_dir() else envs) / f"{name}.yaml"


def _run_facts(job: tuple[str, str, str, str]) -> tuple[str, list[Any]]:
    """``(environment, [MapFacts per snapshot])`` of one run file."""
    data_dir, file, envs, model = job
    from mapcomplete.dataset.labels import LabelRule
    from mapcomplete.dataset.store import DatasetStore
    from mapcomplete.envs import load_environment
    from mapcomplete.evaluation.errorcauses import MapFacts, largest_pocket
    from mapcomplete.grid.stats import MAP_V2_NAMES, map_stats_vector
    from mapcomplete.model.infer import CompletenessEstimator

    est = CompletenessEstimator.load(model or None)
    rule = LabelRule()
    rec = DatasetStore(data_dir, cache_runs=1).run(file)
    env = load_environment(_env_path(Path(envs), rec.env, rec.resolution_m))
    r0, r1, c0, c1 = (int(v) for v in rec.extra["crop"])
    truth = env.free_mask[r0:r1, c0:c1]
    j_pocket = list(MAP_V2_NAMES).index("largest_door_pocket_m2")
    grids = [rec.grid(i) for i in range(rec.n_snapshots)]
    known = [i for i, g in enumerate(grids) if g.known_mask.any()]
    preds = dict(zip(known, est.predict_many([grids[i] for i in known], batch_size=16)))
    facts = []
    for i, g in enumerate(grids):
        explored = bool(rec.explored[i])
        a_t = float(rec.area_fraction[i])
        pocket = None
        if not explored and a_t >= rule.alpha:
            pocket = largest_pocket(g.cells, truth, resolution_m=rec.resolution_m, rule=rule)
        # the door pocket classifies finished maps only (the model computes the statistics too,
        # but does not return them)
        door = float(map_stats_vector(g, version="map-v2")[j_pocket]) if explored and i in preds else 0.0
        facts.append(MapFacts(p=float(preds[i].p_explored) if i in preds else 0.0, explored=explored,
                              area_fraction=a_t, pocket=pocket, door_pocket_m2=door))
    return rec.env, facts


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", nargs="+", required=True, help="data sets of explored runs")
    ap.add_argument("--envs", required=True, help="their environments (or a realbench R/envs)")
    ap.add_argument("--split", default="val")
    ap.add_argument("--model", default="", help="model file or directory (default: the shipped model)")
    ap.add_argument("--theta", type=float, default=0.5)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    from mapcomplete.dataset.store import DatasetStore
    from mapcomplete.evaluation.errorcauses import summarize_error_causes

    t0 = time.perf_counter()
    jobs = [(d, f, args.envs, args.model) for d in args.data
            for f in sorted({r.file for r in DatasetStore(d, cache_runs=1).rows(args.split)})]
    with ProcessPoolExecutor(args.workers, mp_context=get_context("spawn")) as pool:
        results = list(pool.map(_run_facts, jobs, chunksize=1))
    by_data: dict[str, list[Any]] = {}
    by_source: dict[str, list[Any]] = {}
    for (d, _f, _e, _m), (env, facts) in zip(jobs, results):
        by_data.setdefault(d, []).extend(facts)
        by_source.setdefault(env.split("-")[0], []).extend(facts)

    def summary(facts: list[Any]) -> dict[str, Any]:
        return summarize_error_causes(facts, theta=args.theta)

    figures = {
        "command": " ".join(["python", *sys.argv]),
        "split": args.split,
        "theta": args.theta,
        "model": args.model or "shipped",
        "runs": len(jobs),
        "pooled": summary([f for _env, facts in results for f in facts]),
        "per_data": {d: summary(v) for d, v in by_data.items()},
        "per_source": {s: summary(v) for s, v in sorted(by_source.items())},
        "wall_s": round(time.perf_counter() - t0, 1),
    }
    emit("error_causes", figures, out=args.out)


if __name__ == "__main__":
    main()
