"""Pointing game: does the not-explored saliency point at what is really left to explore?

For every not-explored map of a data set split (default ``test``), the ground-truth
unexplored clusters are the DBSCAN clusters (the data set's own label rule: eps,
min_samples) of the environment's free cells that are still unknown in the map;
those larger than ``beta_m2`` (default: the label rule's) are the targets. A point
*hits* when it lies on a target cell or within ``--tolerance-m`` (default 1 m) of one.

Points scored, per map:

* ``saliency_peak``: the cell of maximum Grad-CAM heat (a map with no heat misses);
* ``top_region_centroid`` / ``top_region_peak``: centroid and hottest cell of the best region;
* ``top_frontier``: the goal of the frontier ranked first by saliency;
* the harder variant ``largest_cluster_hit_rate``: the point must lie within the
  tolerance of the *largest* unexplored cluster (the one the label rule looks at);
* baselines: ``random_frontier_cell`` (one frontier cell drawn with the seeded
  generator), ``random_frontier_cell_expected`` (the exact hit probability of that draw:
  the fraction of frontier cells that hit) and ``random_frontier_goal`` (one frontier's
  goal drawn uniformly).

Usage::

    python benchmarks/bench_pointing.py --data DATA --model MODEL_DIR [--envs ENVS_DIR]
        [--split test] [--max-maps 500] [--seed 0] [--tolerance-m 1.0] [--target class_logit]

Prints one JSON object (benchmarks/_common.py emit).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import emit  # noqa: E402
from mapcomplete.dataset.labels import LabelRule, dbscan_grid_labels  # noqa: E402
from mapcomplete.dataset.store import DatasetStore  # noqa: E402
from mapcomplete.envs import Environment, load_environment  # noqa: E402
from mapcomplete.errors import DatasetError, EvaluationError  # noqa: E402
from mapcomplete.grid import Cell, OccupancyGrid  # noqa: E402

POINTS = (
    "saliency_peak",
    "top_region_centroid",
    "top_region_peak",
    "top_frontier",
    "random_frontier_cell",
    "random_frontier_goal",
)


def truth_free_in_frame(env: Environment, grid: OccupancyGrid) -> NDArray[np.bool_]:
    """The environment's ground-truth free mask in ``grid``'s cells (same resolution and yaw)."""
    eg = env.grid
    if not math.isclose(eg.resolution_m, grid.resolution_m, rel_tol=1e-9) or not math.isclose(
        eg.origin.yaw, grid.origin.yaw, abs_tol=1e-9
    ):
        raise EvaluationError(f"env {env.name}: resolution/yaw differ from the snapshot's")
    if eg.shape == grid.shape and eg.origin == grid.origin:
        return env.free_mask
    r_off, c_off = eg.world_to_cell(*grid.cell_to_world(0, 0))
    out = np.zeros(grid.shape, bool)
    r0, c0 = int(r_off), int(c_off)
    rs0, cs0 = max(0, -r0), max(0, -c0)
    rs1, cs1 = min(grid.shape[0], eg.shape[0] - r0), min(grid.shape[1], eg.shape[1] - c0)
    if rs1 > rs0 and cs1 > cs0:
        out[rs0:rs1, cs0:cs1] = env.free_mask[r0 + rs0 : r0 + rs1, c0 + cs0 : c0 + cs1]
    return out


def target_masks(
    grid: OccupancyGrid, truth_free: NDArray[np.bool_], rule: LabelRule, beta_m2: float
) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """Cells of the unexplored DBSCAN clusters larger than ``beta_m2``, and of the largest one."""
    res = grid.resolution_m
    none = np.zeros(grid.shape, bool)
    unknown_free = truth_free & (grid.cells == int(Cell.UNKNOWN))
    if not unknown_free.any():
        return none, none
    labels = dbscan_grid_labels(unknown_free, eps_cells=rule.eps_for(res) / res, min_samples=rule.min_samples)
    n = int(labels.max()) + 1
    if n <= 0:
        return none, none
    sizes = np.bincount(labels[labels >= 0], minlength=n) * res * res
    big = np.flatnonzero(sizes > beta_m2)
    if big.size == 0:
        return none, none
    return np.isin(labels, big), labels == int(np.argmax(sizes))


def _hit(dist_m: NDArray[np.float64], grid: OccupancyGrid, x_m: float | None, y_m: float | None,
         tol_m: float) -> bool:
    if x_m is None or y_m is None:
        return False
    r, c = grid.world_to_cell(x_m, y_m)
    if not bool(grid.contains(r, c)):
        return False
    return bool(dist_m[int(r), int(c)] <= tol_m + 1e-9)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--data", required=True, help="data set directory")
    ap.add_argument("--model", required=True, help="model directory or file (needs model.pt for Grad-CAM)")
    ap.add_argument("--envs", default=None, help="environments directory (default: the data set's envs_dir)")
    ap.add_argument("--split", default="test")
    ap.add_argument("--max-maps", type=int, default=500, help="at most this many maps (drawn with --seed)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tolerance-m", type=float, default=1.0)
    ap.add_argument("--beta-m2", type=float, default=None, help="default: the data set's label rule")
    ap.add_argument("--target", default="class_logit", choices=["class_logit", "log_odds"])
    ap.add_argument("--frontier-min-size-m", type=float, default=None,
                    help="default: the data set's simulator setting")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args(argv)

    import torch

    from mapcomplete.model.infer import CompletenessEstimator
    from mapcomplete.model.saliency import compute_saliency
    from mapcomplete.sim.frontiers import find_frontiers

    torch.set_num_threads(args.threads)
    store = DatasetStore(args.data)
    rule = LabelRule.from_dict(store.metadata.get("label_rule", {}))
    beta = rule.beta_m2 if args.beta_m2 is None else float(args.beta_m2)
    envs_dir = Path(args.envs or store.metadata.get("envs_dir", ""))
    if not envs_dir.is_dir():
        raise DatasetError(f"{envs_dir}: environments directory not found; pass --envs")
    rows = [r for r in store.rows(None if args.split == "all" else args.split) if not r.explored]
    if not rows:
        raise DatasetError(f"{args.data}: no not-explored map in split {args.split!r}")
    rng = np.random.default_rng(args.seed)
    if len(rows) > args.max_maps:
        pick = np.sort(rng.choice(len(rows), size=args.max_maps, replace=False))
        rows = [rows[i] for i in pick]
    est = CompletenessEstimator.load(args.model, backend="torch", num_threads=args.threads)
    min_frontier_m = args.frontier_min_size_m
    if min_frontier_m is None:  # the data set's simulator setting, else the simulator default
        from mapcomplete.sim.config import SimConfig

        sim_cfg = store.metadata.get("params", {}).get("sim_config")
        min_frontier_m = (SimConfig.from_dict(sim_cfg) if isinstance(sim_cfg, dict) else SimConfig()).frontiers.min_size_m

    envs: dict[str, Environment] = {}
    hits = dict.fromkeys(POINTS, 0)
    hits_largest = dict.fromkeys(("saliency_peak", "top_frontier", "random_frontier_cell"), 0)
    expected_sum = expected_largest_sum = 0.0
    n_used = n_no_target = n_no_frontier = n_no_heat = 0
    dist_peak: list[float] = []
    t0 = time.perf_counter()
    for row in rows:
        if row.env not in envs:
            envs[row.env] = load_environment(envs_dir / f"{row.env}.yaml")
        grid = store.load_grid(row)
        targets, largest = target_masks(grid, truth_free_in_frame(envs[row.env], grid), rule, beta)
        if not targets.any():
            n_no_target += 1
            continue
        frontiers = find_frontiers(grid.cells, resolution_m=grid.resolution_m, min_size_m=min_frontier_m)
        if not frontiers:
            n_no_frontier += 1
            continue
        n_used += 1
        dist = ndimage.distance_transform_edt(~targets) * grid.resolution_m
        dist_largest = ndimage.distance_transform_edt(~largest) * grid.resolution_m
        res = compute_saliency(est, grid, target=args.target, frontiers=frontiers)
        if res.peak_x_m is None:
            n_no_heat += 1
        top = res.regions[0] if res.regions else None
        best = res.frontier_ranking[0] if res.frontier_ranking else None
        all_cells = np.concatenate([f.cells for f in frontiers])
        cell = all_cells[int(rng.integers(all_cells.shape[0]))]
        cx, cy = grid.cell_to_world(cell[0], cell[1])
        goal = frontiers[int(rng.integers(len(frontiers)))].goal
        gx, gy = grid.cell_to_world(goal[0], goal[1])
        tol = args.tolerance_m
        point_hits = {
            "saliency_peak": _hit(dist, grid, res.peak_x_m, res.peak_y_m, tol),
            "top_region_centroid": top is not None and _hit(dist, grid, top.centroid_x_m, top.centroid_y_m, tol),
            "top_region_peak": top is not None and _hit(dist, grid, top.peak_x_m, top.peak_y_m, tol),
            "top_frontier": best is not None and _hit(dist, grid, best.goal_x_m, best.goal_y_m, tol),
            "random_frontier_cell": _hit(dist, grid, float(cx), float(cy), tol),
            "random_frontier_goal": _hit(dist, grid, float(gx), float(gy), tol),
        }
        largest_hits = {
            "saliency_peak": _hit(dist_largest, grid, res.peak_x_m, res.peak_y_m, tol),
            "top_frontier": best is not None and _hit(dist_largest, grid, best.goal_x_m, best.goal_y_m, tol),
            "random_frontier_cell": _hit(dist_largest, grid, float(cx), float(cy), tol),
        }
        for k, v in point_hits.items():
            hits[k] += int(v)
        for k, v in largest_hits.items():
            hits_largest[k] += int(v)
        expected_sum += float((dist[all_cells[:, 0], all_cells[:, 1]] <= tol + 1e-9).mean())
        expected_largest_sum += float((dist_largest[all_cells[:, 0], all_cells[:, 1]] <= tol + 1e-9).mean())
        if res.peak_x_m is not None:
            r, c = grid.world_to_cell(res.peak_x_m, res.peak_y_m)
            dist_peak.append(float(dist[int(r), int(c)]))
    elapsed = time.perf_counter() - t0
    if n_used == 0:
        raise EvaluationError("no map had both a ground-truth cluster > beta and a frontier")
    figures: dict[str, Any] = {
        "hit_rate": {k: hits[k] / n_used for k in POINTS},
        "hits": hits,
        "random_frontier_cell_expected": expected_sum / n_used,
        "largest_cluster_hit_rate": {k: v / n_used for k, v in hits_largest.items()},
        "largest_cluster_random_frontier_cell_expected": expected_largest_sum / n_used,
        "n_maps_scored": n_used,
        "n_not_explored_maps_drawn": len(rows),
        "n_skipped_no_target_cluster": n_no_target,
        "n_skipped_no_frontier": n_no_frontier,
        "n_no_heat": n_no_heat,
        "median_peak_distance_m": float(np.median(dist_peak)) if dist_peak else None,
        "seconds_per_map": elapsed / max(1, n_used + n_no_target + n_no_frontier),
        "settings": {
            "data": str(args.data), "model": str(args.model), "envs": str(envs_dir), "split": args.split,
            "max_maps": args.max_maps, "seed": args.seed, "tolerance_m": args.tolerance_m,
            "beta_m2": beta, "label_rule": rule.to_dict(), "target": args.target,
            "frontier_min_size_m": min_frontier_m, "image_size": est.image_size,
        },
    }
    emit("pointing", figures)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
