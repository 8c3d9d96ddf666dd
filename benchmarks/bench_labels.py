"""Labelling speed: ms per snapshot on a ~1,000 m² environment at 0.05 m/cell.

Uses the generated medium building closest to 1,000 m² of free space (``--synthetic``: a
40 x 25 m grid of 5 m rooms). Partial maps go from 5 % to 100 % of the building known around
the start, with unknown blobs (rooms and corners) cut out.

    python benchmarks/bench_labels.py [--repeats 50] [--method grid|sklearn] [--synthetic]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from _common import emit
from mapcomplete.dataset.labels import LabelRule
from mapcomplete.grid import Cell


def synthetic_floor_plan(*, width_m: float, height_m: float, resolution_m: float, room_m: float = 5.0) -> np.ndarray:
    rows, cols = round(height_m / resolution_m), round(width_m / resolution_m)
    cells = np.full((rows + 2, cols + 2), int(Cell.OCCUPIED), np.uint8)
    cells[1:-1, 1:-1] = int(Cell.FREE)
    step = round(room_m / resolution_m)
    door = round(1.0 / resolution_m)
    for r in range(step, rows, step):
        cells[r, :] = int(Cell.OCCUPIED)
        for c in range(step // 2, cols, step):
            cells[r, c : c + door] = int(Cell.FREE)
    for c in range(step, cols, step):
        cells[:, c] = int(Cell.OCCUPIED)
        for r in range(step // 2, rows, step):
            cells[r : r + door, c] = int(Cell.FREE)
    return cells


def partial_maps(full: np.ndarray, start_rc: tuple[int, int], rng: np.random.Generator, n: int) -> list[np.ndarray]:
    """Maps of a run in progress: everything farther than a growing radius from the start is
    unknown (early maps: most of the building unknown, the labelling's worst case), plus
    random unknown blobs (rooms and corners) as late in a run."""
    out = []
    rows, cols = full.shape
    rr, cc = np.mgrid[0:rows, 0:cols]
    dist = np.hypot(rr - start_rc[0], cc - start_rc[1])
    radii = np.quantile(dist[full == int(Cell.FREE)], np.linspace(0.05, 1.0, n))
    for radius in radii:
        p = full.copy()
        p[dist > radius] = int(Cell.UNKNOWN)
        for _ in range(int(rng.integers(5, 40))):
            h, w = rng.integers(2, 120, size=2)
            r0, c0 = rng.integers(0, max(1, rows - h)), rng.integers(0, max(1, cols - w))
            p[r0 : r0 + h, c0 : c0 + w] = int(Cell.UNKNOWN)
        out.append(p)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=50)
    ap.add_argument("--method", choices=("grid", "sklearn"), default="grid")
    ap.add_argument("--synthetic", action="store_true", help="use a synthetic floor plan, not the generator")
    args = ap.parse_args()
    res = 0.05
    source = "synthetic 40 x 25 m floor plan"
    start_rc = (10, 10)
    if not args.synthetic:
        from mapcomplete.envs import generate_environment

        best = None
        for s in range(40):  # the generated medium building closest to 1,000 m² of free space
            env = generate_environment(family="mixed", size="medium", rng=np.random.default_rng(s))
            if best is None or abs(env.free_area_m2 - 1000.0) < abs(best[1].free_area_m2 - 1000.0):
                best = (s, env)
        seed, env = best
        full = env.grid.cells.copy()
        res = env.resolution_m
        r, c = env.grid.world_to_cell(env.start.x, env.start.y)
        start_rc = (int(r), int(c))
        source = f"generate_environment(family='mixed', size='medium', rng=default_rng({seed})): {env.name}"
    else:
        full = synthetic_floor_plan(width_m=40.0, height_m=25.0, resolution_m=res)
    truth = full == int(Cell.FREE)
    rng = np.random.default_rng(1)
    maps = partial_maps(full, start_rc, rng, args.repeats)
    rule = LabelRule()
    rule.label(maps[0], truth, resolution_m=res, method=args.method)  # numba compile / cache load
    times = []
    for p in maps:
        t0 = time.perf_counter()
        rule.label(p, truth, resolution_m=res, method=args.method)
        times.append(time.perf_counter() - t0)
    ms = np.array(times) * 1e3
    emit(
        "labels",
        {
            "source": source,
            "method": args.method,
            "resolution_m": res,
            "grid_shape": list(full.shape),
            "truth_free_m2": float(truth.sum() * res * res),
            "snapshots": len(maps),
            "ms_per_snapshot_mean": float(ms.mean()),
            "ms_per_snapshot_median": float(np.median(ms)),
            "ms_per_snapshot_p95": float(np.percentile(ms, 95)),
            "ms_per_snapshot_max": float(ms.max()),
            "target_ms": 20.0,
        },
    )


if __name__ == "__main__":
    main()
