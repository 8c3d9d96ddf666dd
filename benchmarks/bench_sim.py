"""Simulator speed: simulated seconds per wall second, ms per scan, ms per frontier update.

One full nearest-frontier exploration (default configuration, one core) of a generated
building of about 100 m² (office), 1,000 m² (office) and 10,000 m² (hall). Prints one
JSON object.

    python benchmarks/bench_sim.py [--sizes small,medium,large] [--seed S]

``--envs-dir DIR [--glob PATTERN]`` times instead one exploration of every environment saved
in DIR (e.g. the 12 large buildings of ``envs generate --count 12 --seed 2028 --size large``):
CPU seconds per run and where they went. On a shared machine compare two versions by running
this from each in turn, building by building, not by comparing two distant runs.
"""

from __future__ import annotations

import argparse
import os
import time
from typing import Any

import numpy as np

from _common import emit

# (family, size class, generator seed, target area m²): generated buildings near the target area
ENVS: dict[str, tuple[str, str, int, float]] = {
    "small": ("office", "small", 2, 100.0),
    "medium": ("office", "medium", 1, 1_000.0),
    "large": ("hall", "large", 0, 10_000.0),
}


def bench_one(name: str, *, seed: int) -> dict[str, Any]:
    from mapcomplete.envs.generate import generate_environment
    from mapcomplete.sim import run_exploration

    family, size, env_seed, target = ENVS[name]
    env = generate_environment(family=family, size=size, rng=np.random.default_rng(env_seed))
    c0 = time.process_time()
    t0 = time.perf_counter()
    run = run_exploration(env, seed=seed, snapshot_every_s=600.0)
    wall = time.perf_counter() - t0
    cpu = time.process_time() - c0
    s = run.summary
    c = s["counters"]
    return {
        "env": f"{family}/{size}/rng{env_seed}",
        "target_area_m2": target,
        "free_area_m2": round(env.free_area_m2, 1),
        "grid_cells": int(env.grid.cells.size),
        "sim_time_s": round(s["sim_time_s"], 1),
        "T_frontiers_s": s["T_frontiers_s"],
        "T_baseline_s": s["T_baseline_s"],
        "distance_m": round(s["distance_m"], 1),
        "final_area_fraction": round(s["final_area_fraction"], 4),
        "wall_time_s": round(wall, 3),
        "sim_s_per_wall_s": round(s["sim_time_s"] / wall, 1),
        # CPU seconds of this process: less sensitive than wall time to other jobs on the core
        "cpu_time_s": round(cpu, 3),
        "sim_s_per_cpu_s": round(s["sim_time_s"] / cpu, 1),
        "scans": c["scans"],
        "ms_per_scan": round(1000 * s["scan_wall_s"] / c["scans"], 4),
        "goal_selections": c["goal_selections"],
        "ms_per_frontier_update": round(1000 * s["frontier_wall_s"] / c["goal_selections"], 4),
        "ms_per_goal_selection": round(1000 * s["replan_wall_s"] / c["goal_selections"], 4),
        "snapshots_600s": s["snapshots"],
    }


def bench_saved(path: str, *, seed: int) -> dict[str, Any]:
    """One exploration of a saved environment: CPU seconds and the simulator's own split."""
    from mapcomplete.envs import load_environment
    from mapcomplete.sim import run_exploration

    env = load_environment(path)
    c0 = time.process_time()
    run = run_exploration(env, seed=seed, snapshot_every_s=600.0)
    cpu = time.process_time() - c0
    s = run.summary
    return {"env": env.name, "free_area_m2": round(env.free_area_m2, 1), "sim_time_s": round(s["sim_time_s"], 3),
            "cpu_time_s": round(cpu, 3), "scan_s": round(s["scan_wall_s"], 3),
            "goal_selection_s": round(s["replan_wall_s"], 3), "frontier_s": round(s["frontier_wall_s"], 3),
            "goal_selections": s["counters"]["goal_selections"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="small,medium,large")
    ap.add_argument("--seed", type=int, default=0, help="run seed")
    ap.add_argument("--envs-dir", default=None, help="time every saved environment of this folder instead")
    ap.add_argument("--glob", default="*.yaml", help="with --envs-dir: which environment files (default *.yaml)")
    args = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})  # one core
    # compile (or load cached) kernels outside the timings: a short run of another small
    # building goes through the code paths of a real run (first calls load the kernels)
    from mapcomplete.envs.generate import generate_environment
    from mapcomplete.sim import SimConfig, run_exploration

    warm = generate_environment(family="house", size="small", rng=np.random.default_rng(0))
    run_exploration(warm, SimConfig(max_time_s=120.0), seed=0)
    if args.envs_dir is not None:
        from pathlib import Path

        files = sorted(Path(args.envs_dir).glob(args.glob))
        runs = [bench_saved(str(f), seed=args.seed) for f in files]
        emit("sim_saved_envs", {"seed": args.seed, "one_core": True, "envs_dir": args.envs_dir, "glob": args.glob,
                                "cpu_time_s_total": round(sum(r["cpu_time_s"] for r in runs), 3), "runs": runs})
        return
    results = {name: bench_one(name, seed=args.seed) for name in args.sizes.split(",")}
    emit("sim", {"seed": args.seed, "one_core": True, "results": results})


if __name__ == "__main__":
    main()
