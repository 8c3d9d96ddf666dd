"""Where a model's per-map errors on explored runs come from, by what the ground truth says of each map.

    python benchmarks/bench_error_causes.py --data R/data/reference R/data/front-180 --envs R/envs \\
        [--split val] [--model M] [--theta 0.5] [--workers 2] [--out F]

``--data``: data sets of explored runs (``mapcomplete realbench`` ``R/data/SETUP`` folders, or
``dataset build`` outputs), ``--envs``: their environments (a folder, or a realbench ``R/envs``
with ``res-0.05`` / ``res-0.1`` sub-folders). For every map of ``--split`` the model's
``p_explored`` is compared with the reference label (α = 0.7, DBSCAN ε = 1.5 cells, β = 1 m²) and
each error is put in one class:

* **false explored** (p ≥ θ, truth not-explored): ``far`` — ``A_t < α``; ``visible pocket`` —
  ``A_t ≥ α`` and the largest unknown cluster of ground-truth free space touches a known free
  cell (8-neighbour: the map shows a frontier into it); ``hidden pocket`` — ``A_t ≥ α`` and it
  does not (nothing in the map leads to it: behind a wall, an unreachable corner);
  Those maps (``A_t ≥ α``, not explored) are also binned by their largest cluster's area, and
  the ones of at most 5 m² by its width (twice the largest distance inside it to its edge: a
  thin strip of sensor shadow along a wall against a corner), with the share called explored;
* **false not-explored** (p < θ, truth explored): ``door pocket`` — the map has a doorway
  statistic ``largest_door_pocket_m2`` ≥ 1 m² (an enclosed unknown region behind a door-sized
  frontier: a courtyard, a shaft, a SLAM map's own unmapped part), or ``other``.

The same classes are counted over all maps too, so each error class can be read against its
base rate. Prints one JSON object: pooled and per source (the environment name's prefix:
``kth``, ``school``, ``office``, ``radish``, ``strands`` ...). Diagnostic only: no target.
"""

from __future__ import annotations

import argparse
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import emit  # noqa: E402

CLASSES_FE = ("far", "visible pocket", "hidden pocket")
CLASSES_FN = ("door pocket", "other")
#: Bins of the largest unknown truth-free cluster (m²) of the not-explored maps with A_t ≥ α.
CLUSTER_BINS_M2 = (1.0, 2.0, 5.0, 20.0, 100.0, float("inf"))
#: Bins of that cluster's width (m), for the clusters of at most ``SMALL_CLUSTER_M2``.
WIDTH_BINS_M = (0.0, 0.2, 0.4, 0.8, 1.6, float("inf"))
SMALL_CLUSTER_M2 = 5.0


def _env_path(envs: Path, name: str, resolution_m: float) -> Path:
    sub = envs / f"res-{resolution_m:g}"
    return (sub if sub.is_dir() else envs) / f"{name}.yaml"


def _largest_cluster(partial: Any, truth: Any, eps_cells: float, min_samples: int
                     ) -> tuple[bool | None, float | None]:
    """Of the largest DBSCAN cluster of unknown truth-free cells: whether it has a known free
    8-neighbour, and its width in cells (twice the largest distance from a cluster cell to the
    nearest cell outside it); ``(None, None)`` when there is no cluster."""
    from scipy import ndimage

    from mapcomplete.dataset.labels import dbscan_grid_labels
    from mapcomplete.grid import Cell

    mask = truth & (partial == int(Cell.UNKNOWN))
    if not mask.any():
        return None, None
    lab = dbscan_grid_labels(mask, eps_cells=eps_cells, min_samples=min_samples)
    if (lab < 0).all():
        return None, None
    cluster = lab == int(np.bincount(lab[lab >= 0]).argmax())
    ring = ndimage.binary_dilation(cluster, structure=np.ones((3, 3), bool))
    width = 2.0 * float(ndimage.distance_transform_edt(np.pad(cluster, 1)).max())
    return bool((ring & (partial == int(Cell.FREE))).any()), width


def _run_rows(job: tuple[str, str, str, str, float]) -> list[dict[str, Any]]:
    data_dir, file, envs, model, theta = job
    from mapcomplete.dataset.labels import DEFAULT_EPS_CELLS, DEFAULT_MIN_SAMPLES, LabelRule
    from mapcomplete.dataset.store import DatasetStore
    from mapcomplete.envs import load_environment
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
    rows = []
    for i, g in enumerate(grids):
        p = float(preds[i].p_explored) if i in preds else 0.0
        explored = bool(rec.explored[i])
        a_t = float(rec.area_fraction[i])
        visible, width = None, None
        if not explored and a_t >= rule.alpha:
            visible, width = _largest_cluster(g.cells, truth, DEFAULT_EPS_CELLS, DEFAULT_MIN_SAMPLES)
        # the door pocket classifies finished maps only (the model computes the statistics too, but
        # does not return them)
        pocket = float(map_stats_vector(g, version="map-v2")[j_pocket]) if explored and i in preds else 0.0
        rows.append({"env": rec.env, "p": p, "explored": explored, "A_t": a_t, "visible": visible,
                     "door_pocket_m2": pocket, "cluster_m2": float(rec.largest_cluster_m2[i]),
                     "cluster_width_m": None if width is None else width * rec.resolution_m})
    return rows


def _class_of(r: dict[str, Any], theta: float) -> str | None:
    said = r["p"] >= theta
    if said and not r["explored"]:
        if r["A_t"] < 0.7:
            return "far"
        return "visible pocket" if r["visible"] else "hidden pocket"
    if not said and r["explored"]:
        return "door pocket" if r["door_pocket_m2"] >= 1.0 else "other"
    return None


def _base_class(r: dict[str, Any]) -> str:
    if not r["explored"]:
        if r["A_t"] < 0.7:
            return "far"
        return "visible pocket" if r["visible"] else "hidden pocket"
    return "door pocket" if r["door_pocket_m2"] >= 1.0 else "other"


def _called_explored_by(rows: list[dict[str, Any]], key: str, edges: tuple[float, ...], theta: float,
                        unit: str) -> dict[str, Any]:
    """Per bin ``(lo, hi]`` of ``row[key]``: the maps and how many of them were called explored."""
    out = {}
    for lo, hi in zip(edges[:-1], edges[1:]):
        inside = [r for r in rows if lo < r[key] <= hi]
        called = sum(1 for r in inside if r["p"] >= theta)
        out[f"({lo:g}, {hi:g}] {unit}"] = {"maps": len(inside), "called_explored": called,
                                          "share_called_explored": round(called / len(inside), 3) if inside else None}
    return out


def summarize(rows: list[dict[str, Any]], theta: float) -> dict[str, Any]:
    n = len(rows)
    errors = [_class_of(r, theta) for r in rows]
    not_explored = [r for r in rows if not r["explored"]]
    explored = [r for r in rows if r["explored"]]
    fe = {c: sum(1 for e in errors if e == c) for c in CLASSES_FE}
    fn = {c: sum(1 for e in errors if e == c) for c in CLASSES_FN}
    base_ne = {c: sum(1 for r in not_explored if _base_class(r) == c) for c in CLASSES_FE}
    base_e = {c: sum(1 for r in explored if _base_class(r) == c) for c in CLASSES_FN}
    pockets = [r for r in not_explored if r["A_t"] >= 0.7]
    small = [r for r in pockets if r["cluster_m2"] <= SMALL_CLUSTER_M2 and r["cluster_width_m"] is not None]
    by_size = _called_explored_by(pockets, "cluster_m2", CLUSTER_BINS_M2, theta, "m2")
    by_width = _called_explored_by(small, "cluster_width_m", WIDTH_BINS_M, theta, "m")
    return {
        "maps": n,
        "not_explored_with_A_over_alpha_by_cluster_m2": by_size,
        "clusters_up_to_5m2_by_width_m": by_width,
        "accuracy": round(1.0 - (sum(fe.values()) + sum(fn.values())) / n, 4) if n else None,
        "false_explored": {c: {"maps": fe[c], "share_of_maps": round(fe[c] / n, 4) if n else None,
                               "of_this_kind_called_explored": round(fe[c] / base_ne[c], 3) if base_ne[c] else None}
                           for c in CLASSES_FE},
        "false_not_explored": {c: {"maps": fn[c], "share_of_maps": round(fn[c] / n, 4) if n else None,
                                   "of_this_kind_called_not_explored": round(fn[c] / base_e[c], 3) if base_e[c] else None}
                               for c in CLASSES_FN},
        "not_explored_maps_by_kind": base_ne,
        "explored_maps_by_kind": base_e,
    }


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

    t0 = time.perf_counter()
    jobs = []
    per_data: dict[str, list[int]] = {}
    for d in args.data:
        files = sorted({r.file for r in DatasetStore(d, cache_runs=1).rows(args.split)})
        per_data[d] = [len(jobs), len(jobs) + len(files)]
        jobs += [(d, f, args.envs, args.model, args.theta) for f in files]
    with ProcessPoolExecutor(args.workers, mp_context=get_context("spawn")) as pool:
        results = list(pool.map(_run_rows, jobs, chunksize=1))
    rows = [r for res in results for r in res]
    by_source: dict[str, list[dict[str, Any]]] = {}
    for r in rows:
        by_source.setdefault(r["env"].split("-")[0], []).append(r)
    figures = {
        "command": " ".join(["python", *sys.argv]),
        "split": args.split,
        "theta": args.theta,
        "model": args.model or "shipped",
        "runs": len(jobs),
        "pooled": summarize(rows, args.theta),
        "per_data": {d: summarize([r for res in results[a:b] for r in res], args.theta)
                     for d, (a, b) in per_data.items()},
        "per_source": {s: summarize(v, args.theta) for s, v in sorted(by_source.items())},
        "wall_s": round(time.perf_counter() - t0, 1),
    }
    emit("error_causes", figures, out=args.out)


if __name__ == "__main__":
    main()
