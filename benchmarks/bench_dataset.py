"""Data set build throughput: runs/s, snapshots/s, and the projected time of a reference-size build.

Generates ``--envs`` environments (``mapcomplete envs`` generator; ``--size``), builds a batch
protocol data set with ``--runs-per-env`` runs each on ``--workers`` processes, and projects
the wall time of the reference's data set (100 environments, 20,000 batch maps) from the
measured snapshots/s (the simulation dominates; labels and writing are included).

    python benchmarks/bench_dataset.py [--envs 4] [--runs-per-env 2] [--workers 2] [--size medium]
        [--envs-dir DIR] [--idle-snapshots]

``--envs-dir`` builds over existing environments instead (e.g. the shipped model's test
buildings), ``--idle-snapshots`` keeps the maps of the idle wait (``dataset build
--idle-snapshots``; they cost no simulation, so the projection with them is optimistic).
"""

from __future__ import annotations

import argparse
import inspect
import tempfile
import time
from pathlib import Path

import numpy as np

from _common import emit
from mapcomplete.dataset.build import build_dataset
from mapcomplete.dataset.store import read_manifest


def make_envs(out: Path, *, count: int, size: str, seed: int) -> str:
    from mapcomplete.envs import (
        generate_environments,  # type: ignore[attr-defined]
        save_environment,
    )

    kw = {"seed": seed}
    if "size" in inspect.signature(generate_environments).parameters:
        kw["size"] = size  # type: ignore[assignment]
    envs = generate_environments(count, **kw)
    for e in envs:
        save_environment(e, out)
    return f"generate_environments({count}, size={size!r}, seed={seed})"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--envs", type=int, default=4)
    ap.add_argument("--runs-per-env", type=int, default=2)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--size", default="medium")
    ap.add_argument("--protocol", choices=("batch", "online"), default="batch")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--envs-dir", default=None, help="existing environments (instead of generating --envs)")
    ap.add_argument("--idle-snapshots", action="store_true")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        if args.envs_dir:
            envs_dir = Path(args.envs_dir)
            source = str(envs_dir)
        else:
            envs_dir = Path(tmp) / "envs"
            source = make_envs(envs_dir, count=args.envs, size=args.size, seed=args.seed)
        t0 = time.perf_counter()
        report = build_dataset(envs_dir, Path(tmp) / "data", runs_per_env=args.runs_per_env,
                               protocol=args.protocol, workers=args.workers, seed=args.seed, progress=False,
                               idle_snapshots=args.idle_snapshots)
        wall = time.perf_counter() - t0
        rows = read_manifest(Path(tmp) / "data")
        sizes = [f.stat().st_size for f in (Path(tmp) / "data" / "runs").rglob("*.npz")]
    snaps_per_s = report.n_snapshots / wall
    runs = {(r.env, r.run): r.T_s for r in rows}
    emit(
        "dataset",
        {
            "source": source,
            "protocol": args.protocol,
            "idle_snapshots": args.idle_snapshots,
            "workers": report.workers,
            "envs": report.n_envs,
            "runs": report.n_runs,
            "snapshots": report.n_snapshots,
            "explored": report.n_explored,
            "not_explored": report.n_not_explored,
            "discarded_runs": report.n_discarded,
            "wall_time_s": wall,
            "runs_per_s": report.n_runs / wall,
            "snapshots_per_s": snaps_per_s,
            "mean_T_s": float(np.mean(list(runs.values()))) if runs else None,
            "mean_run_file_kib": float(np.mean(sizes) / 1024) if sizes else None,
            "projected_20000_batch_maps_h": 20000 / snaps_per_s / 3600 if snaps_per_s > 0 else None,
            "target_h": 1.0,
        },
    )


if __name__ == "__main__":
    main()
