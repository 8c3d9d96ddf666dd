"""Robustness to the map frame and resolution: a model on test maps turned by arbitrary angles
or coarsened to a larger cell size.

A SLAM map's frame is the robot's start pose, so a real building rarely appears
axis-aligned, while the simulator builds its maps in the building's own frame. This
benchmark turns each map of a data-set split at full resolution
(:func:`mapcomplete.grid.image.rotate_cells`, nearest cell) by each angle, then runs the
model exactly as ``predict`` does, and reports accuracy, false-explored rate, balanced
accuracy and area MAE per angle (and for one random angle per map). The labels do not
change under rotation, so a model that generalises scores the same at every angle.
``--coarsen K ...`` also scores the unturned maps with cells K times larger (K x K blocks:
occupied if any cell is, else free if at least as many are free as unknown, else unknown —
what a mapper at K times the resolution step would roughly produce; real robot maps come at
0.025–0.1 m). ``--speckle F ...`` scores the unturned maps with SLAM-like speckle: a share ``F`` of
each map's free cells (drawn with the run's generator among the free cells whose 8 neighbours are
all free, on every second row and column so that no two specks touch) turned unknown — isolated
one-cell holes, which the label rule's DBSCAN (a core cell needs 5 unknown free cells in its 3 x 3)
can never make a cluster of, so the label stays; the true A_t drops by the share of known free cells
removed, and is scored so.

Usage::

    python benchmarks/bench_rotation.py --data DATA [--model MODEL ...] [--split test]
        [--angles 0 15 30 45 90] [--coarsen 2 4] [--speckle 0.01 0.02] [--max-maps 500] [--seed 0]

``--model`` may be given several times (default: the shipped model). Prints one JSON object.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import emit  # noqa: E402
from mapcomplete.dataset.store import DatasetStore  # noqa: E402
from mapcomplete.evaluation.metrics import area_errors, confusion  # noqa: E402
from mapcomplete.grid import Cell, OccupancyGrid  # noqa: E402
from mapcomplete.grid.image import rotate_cells  # noqa: E402
from mapcomplete.model.infer import CompletenessEstimator  # noqa: E402


def scores(p: np.ndarray, area: np.ndarray | None, explored: np.ndarray, truth_area: np.ndarray,
           threshold: float) -> dict[str, Any]:
    """Accuracy, false-explored rate (of all maps), balanced accuracy and area MAE, with the
    evaluation's own confusion counts and area errors."""
    c = confusion(explored, p, theta=threshold)
    recall_exp = c.te / (c.te + c.fn) if c.te + c.fn else 1.0
    recall_not = c.tn / (c.tn + c.fe) if c.tn + c.fe else 1.0
    out: dict[str, Any] = {
        "accuracy": c.accuracy,
        "false_explored_rate": c.fe / c.n,
        "balanced_accuracy": 0.5 * (recall_exp + recall_not),
    }
    if area is not None:
        out["area_mae"] = float(np.mean(area_errors(truth_area, np.clip(area, 0.0, 1.0))))
    return out


def coarsen(cells: np.ndarray, k: int) -> np.ndarray:
    """``cells`` on a grid of ``k`` x ``k`` blocks (see the module docstring)."""
    if k < 2:
        raise SystemExit(f"--coarsen: expected factors >= 2, got {k}")
    rows, cols = (cells.shape[0] // k) * k, (cells.shape[1] // k) * k
    blocks = cells[:rows, :cols].reshape(rows // k, k, cols // k, k)
    occ = (blocks == int(Cell.OCCUPIED)).any(axis=(1, 3))
    free = (blocks == int(Cell.FREE)).sum(axis=(1, 3))
    unknown = (blocks == int(Cell.UNKNOWN)).sum(axis=(1, 3))
    out = np.full(occ.shape, int(Cell.UNKNOWN), np.uint8)
    out[free >= unknown] = int(Cell.FREE)
    out[occ] = int(Cell.OCCUPIED)
    return out


def speckle(cells: np.ndarray, share: float, rng: np.random.Generator) -> tuple[np.ndarray, int]:
    """``cells`` with about ``share`` of its free cells turned into isolated unknown specks (see the
    module docstring), and the number of cells turned."""
    if not 0.0 < share < 0.25:
        raise SystemExit(f"--speckle: expected shares in (0, 0.25), got {share}")
    free = cells == int(Cell.FREE)
    pad = np.pad(free, 1)
    inner = np.ones_like(free)
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            inner &= pad[1 + dr:1 + dr + free.shape[0], 1 + dc:1 + dc + free.shape[1]]
    lattice = np.zeros_like(free)
    lattice[::2, ::2] = True
    eligible = np.flatnonzero(inner & lattice)
    want = min(len(eligible), int(round(share * int(free.sum()))))
    out = cells.copy()
    if want:
        out.flat[rng.choice(eligible, want, replace=False)] = int(Cell.UNKNOWN)
    return out, want


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", required=True)
    ap.add_argument("--model", action="append", default=None, help="model directory or file (repeatable)")
    ap.add_argument("--split", default="test")
    ap.add_argument("--angles", type=float, nargs="+", default=[0.0, 15.0, 30.0, 45.0, 90.0],
                    help="degrees")
    ap.add_argument("--coarsen", type=int, nargs="*", default=[], help="cell-size factors (>= 2)")
    ap.add_argument("--speckle", type=float, nargs="*", default=[], help="shares of free cells turned into specks")
    ap.add_argument("--max-maps", type=int, default=500)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threshold", type=float, default=0.5)
    args = ap.parse_args()
    store = DatasetStore(args.data)
    rows = store.rows(None if args.split == "all" else args.split)
    rng = np.random.default_rng(args.seed)
    if len(rows) > args.max_maps:
        pick = np.sort(rng.choice(len(rows), args.max_maps, replace=False))
        rows = [rows[int(i)] for i in pick]
    random_angles = rng.uniform(0.0, 360.0, len(rows))
    explored = np.array([r.explored for r in rows], bool)
    truth_area = np.array([r.area_fraction for r in rows], np.float64)
    models = [CompletenessEstimator.load(m, threshold=args.threshold) for m in (args.model or [None])]
    t0 = time.perf_counter()
    settings: list[tuple[str, Any]] = [(f"{a:g}", a) for a in args.angles] + [("random", None)]
    settings += [(f"coarsen_{k}", ("coarsen", k)) for k in args.coarsen]
    settings += [(f"speckle_{f:g}", ("speckle", f)) for f in args.speckle]
    results: dict[str, dict[str, Any]] = {str(m.source): {} for m in models}
    for key, angle in settings:
        p_all = {str(m.source): [] for m in models}
        a_all: dict[str, list[float]] = {str(m.source): [] for m in models}
        area_truth = truth_area
        if isinstance(angle, tuple) and angle[0] == "speckle":
            area_truth = truth_area.copy()
        for i, row in enumerate(rows):
            grid = store.load_grid(row)
            if isinstance(angle, tuple) and angle[0] == "speckle":
                # one generator per map and share, from the benchmark's seed: the same specks every run
                cells, n = speckle(grid.cells, angle[1], np.random.default_rng([args.seed, i, int(angle[1] * 1e6)]))
                known_free = int((grid.cells == int(Cell.FREE)).sum())
                if known_free:
                    area_truth[i] = truth_area[i] * (1.0 - n / known_free)
            elif isinstance(angle, tuple):
                cells = coarsen(grid.cells, int(angle[1]))
            else:
                deg = random_angles[i] if angle is None else angle
                cells = rotate_cells(grid.cells, math.radians(deg)) if deg % 360.0 else grid.cells
            # a grid with its cell size: the metric statistics of a stats model need metres
            res = grid.resolution_m * (angle[1] if isinstance(angle, tuple) and angle[0] == "coarsen" else 1)
            g = OccupancyGrid(cells, res, grid.origin)
            for m in models:
                pred = m.predict(g)
                p_all[str(m.source)].append(pred.p_explored)
                if pred.area_fraction is not None:
                    a_all[str(m.source)].append(pred.area_fraction)
        for m in models:
            k = str(m.source)
            area = np.array(a_all[k]) if a_all[k] else None
            results[k][key] = scores(np.array(p_all[k]), area, explored, area_truth, args.threshold)
    for per in results.values():
        base = per[settings[0][0]]
        rot = [per[s] for s, a in settings[1:] if not isinstance(a, tuple)]
        per["worst_accuracy_drop"] = float(max(base["accuracy"] - r["accuracy"] for r in rot))
        if "area_mae" in base:
            per["worst_area_mae_rise"] = float(max(r["area_mae"] - base["area_mae"] for r in rot))
    emit("rotation", {
        "data": str(args.data), "split": args.split, "maps": len(rows),
        "explored_fraction": float(explored.mean()), "seed": args.seed, "threshold": args.threshold,
        "angles_deg": args.angles, "speckle_shares": args.speckle, "models": results, "wall_s": time.perf_counter() - t0,
    })


if __name__ == "__main__":
    main()
