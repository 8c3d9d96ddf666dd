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

``--memory`` measures instead the peak memory of one worker: one run (``build_run`` of one
``RunTask``, what a worker process does) of the largest generated building of the issue-18
measurements (``generate_environments(1, seed=2028, size="large")``: 13,734 m², 2,244 x 3,222
cells; ``--memory-env-seed``), each snapshot period of ``--memory-every`` in a fresh process,
its peak RSS read with ``resource.getrusage`` at the end::

    python benchmarks/bench_dataset.py --memory [--memory-every 600,120,30] [--seed 2026]
"""

from __future__ import annotations

import argparse
import inspect
import multiprocessing
import tempfile
import time
from pathlib import Path
from typing import Any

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
    ap.add_argument("--memory", action="store_true", help="peak RSS of one run of a large building instead")
    ap.add_argument("--memory-every", default="120", help="snapshot periods, s, comma-separated (--memory)")
    ap.add_argument("--memory-env-seed", type=int, default=2028, help="generator seed of the building (--memory)")
    args = ap.parse_args()
    if args.memory:
        memory_main(args)
        return
    with tempfile.TemporaryDirectory() as tmp:
        if args.envs_dir:
            envs_dir = Path(args.envs_dir)
            source = str(envs_dir)
        else:
            envs_dir = Path(tmp) / "envs"
            source = make_envs(envs_dir, count=args.envs, size=args.size, seed=args.seed)
        outcomes: list = []
        t0 = time.perf_counter()
        report = build_dataset(envs_dir, Path(tmp) / "data", runs_per_env=args.runs_per_env,
                               protocol=args.protocol, workers=args.workers, seed=args.seed, progress=False,
                               idle_snapshots=args.idle_snapshots, on_run_done=outcomes.append)
        wall = time.perf_counter() - t0
        sizes_of = _size_classes(envs_dir)
        rows = read_manifest(Path(tmp) / "data")
        sizes = [f.stat().st_size for f in (Path(tmp) / "data" / "runs").rglob("*.npz")]
    snaps_per_s = report.n_snapshots / wall
    runs = {(r.env, r.run): r.T_s for r in rows}
    per_class = _per_class(outcomes, sizes_of)
    cpu_total = sum(o.cpu_time_s for o in outcomes)
    efficiency = cpu_total / (wall * report.workers) if wall > 0 else None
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
            # CPU seconds per kept map by building size class (replacement attempts included),
            # and the projection for other mixes of buildings at the measured parallel efficiency
            "worker_cpu_s": cpu_total,
            "parallel_efficiency": efficiency,
            "per_size_class": per_class,
            "projected_20000_maps_h_by_mix": {
                name: _project(per_class, mix, workers=report.workers, efficiency=efficiency)
                for name, mix in _mixes(per_class).items()
            },
        },
    )


def _size_classes(envs_dir: Path) -> dict[str, str]:
    """Environment name -> size class, from the generator's metadata (``NAME.json``)."""
    import json

    out = {}
    for f in sorted(envs_dir.glob("*.json")):
        try:
            meta = json.loads(f.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        out[str(meta.get("name", f.stem))] = str(meta.get("size", "unknown"))
    return out


def _per_class(outcomes: list, sizes_of: dict[str, str]) -> dict[str, dict[str, float]]:
    per: dict[str, dict[str, float]] = {}
    for o in outcomes:
        c = per.setdefault(sizes_of.get(o.env, "unknown"), {"runs": 0, "maps": 0, "cpu_s": 0.0})
        c["runs"] += 1
        c["maps"] += o.n_snapshots
        c["cpu_s"] += o.cpu_time_s
    for c in per.values():
        c["maps_per_run"] = c["maps"] / c["runs"] if c["runs"] else 0.0
        c["cpu_s_per_map"] = c["cpu_s"] / c["maps"] if c["maps"] else None
    return per


def _mixes(per_class: dict[str, dict[str, float]]) -> dict[str, dict[str, float]]:
    from mapcomplete.envs.families import MIXED_SIZE_WEIGHTS

    measured = {k: v["runs"] for k, v in per_class.items()}
    mixes = {"measured": measured}
    if set(MIXED_SIZE_WEIGHTS) <= set(per_class):
        mixes["generator_default_mixed"] = dict(MIXED_SIZE_WEIGHTS)
    return mixes


def _project(per_class: dict[str, dict[str, float]], mix: dict[str, float], *, workers: int,
             efficiency: float | None) -> float | None:
    """Hours for 20,000 maps when buildings are drawn with weights ``mix`` (per building)."""
    total = sum(mix.values())
    if not total or not efficiency:
        return None
    maps = sum(w / total * per_class[k]["maps_per_run"] for k, w in mix.items())
    cpu = sum(w / total * per_class[k]["cpu_s"] / per_class[k]["runs"] for k, w in mix.items())
    return 20000 * cpu / maps / (workers * efficiency) / 3600 if maps else None


# ------------------------------------------------------------------------- memory
def _one_run_peak(task: Any) -> dict[str, Any]:
    """In a fresh process: build one run; its peak RSS (MiB) and CPU seconds."""
    import resource

    from mapcomplete.dataset.build import build_run

    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    outcome = build_run(task)
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return {"peak_rss_mib": usage.ru_maxrss / 1024, "rss_after_imports_mib": rss0 / 1024,
            "cpu_s": usage.ru_utime + usage.ru_stime, "maps_kept": outcome.n_snapshots,
            "sim_time_s": outcome.sim_time_s}


def memory_main(args: argparse.Namespace) -> None:
    from mapcomplete.dataset.build import RunTask
    from mapcomplete.dataset.labels import LabelRule
    from mapcomplete.envs import generate_environments, load_environment, save_environment  # type: ignore[attr-defined]
    from mapcomplete.sim import SimConfig

    periods = [float(v) for v in args.memory_every.split(",")]
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        env = next(iter(generate_environments(1, seed=args.memory_env_seed, size="large")))
        save_environment(env, Path(tmp) / "envs")
        env_path = next((Path(tmp) / "envs").glob("*.yaml"))
        env = load_environment(env_path)
        ctx = multiprocessing.get_context("spawn")
        for every in periods:
            out = Path(tmp) / f"data_{every:g}"
            out.mkdir()
            task = RunTask(out_dir=str(out), env_path=str(env_path), env_name=env.name, run=0, seed=args.seed,
                           snapshot_every_s=every, sim_config=SimConfig().to_dict(),
                           label_rule=LabelRule().to_dict())
            with ctx.Pool(1, maxtasksperchild=1) as pool:
                results[f"{every:g}"] = pool.apply(_one_run_peak, (task,))
            files = list(out.rglob("*.npz"))
            results[f"{every:g}"]["run_file_mib"] = sum(f.stat().st_size for f in files) / 2**20
    emit("dataset_memory", {
        "env": f"generate_environments(1, seed={args.memory_env_seed}, size='large')",
        "free_area_m2": round(env.free_area_m2, 1), "grid_shape": list(env.grid.shape), "seed": args.seed,
        "target_peak_rss_mib": 2048, "by_snapshot_every_s": results,
    })


if __name__ == "__main__":
    main()
