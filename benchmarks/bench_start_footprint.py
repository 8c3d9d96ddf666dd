"""Does a robot whose sensor does not see behind it leave its start? With and without the footprint.

    python benchmarks/bench_start_footprint.py --envs R/envs/res-0.05 [--fov-deg 180] [--beams 180]
        [--range-m 15] [--seeds 0 1] [--max-time-s 14400] [--workers 2] [--out F]

Every environment of ``--envs`` (e.g. the real floors a ``mapcomplete realbench`` imported) is
explored to its end (``terminated``: no reachable frontier left, or ``truncated`` at
``--max-time-s``) by the lidar given, once with the default mapping and once with
``MappingConfig.known_start_footprint`` (the robot's own footprint mapped at the start), for each
seed. Prints one JSON object: per variant the runs that end within 60 s of simulated time with
less than 20 % of the free area known ("stuck at the start"), the mean and worst final coverage,
and per environment the figures of both. Diagnostic of the simulator; no target.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import emit  # noqa: E402


def _run(job: tuple[str, int, bool, float, int, float, float]) -> dict[str, Any]:
    path, seed, footprint, fov_deg, beams, range_m, max_time_s = job
    from mapcomplete.envs import load_environment
    from mapcomplete.grid import Cell
    from mapcomplete.sim import SimConfig
    from mapcomplete.sim.explorer import ExplorationSim

    env = load_environment(path)
    cfg = SimConfig.from_dict({"lidar": {"n_beams": beams, "fov_rad": math.radians(fov_deg), "max_range_m": range_m},
                               "mapping": {"known_start_footprint": footprint}, "max_time_s": max_time_s})
    sim = ExplorationSim(env, cfg)
    sim.reset(seed=seed)
    terminated = truncated = False
    while not (terminated or truncated):
        _obs, terminated, truncated, _info = sim.step()
    known = (sim.cells == int(Cell.FREE)) & env.free_mask
    coverage = float(known.sum() / max(1, env.free_mask.sum()))
    return {"env": env.name, "seed": seed, "footprint": footprint, "end_s": round(sim.time_s, 1),
            "coverage": round(coverage, 4), "terminated": bool(terminated),
            "blacklisted": sim.counters["blacklisted"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", required=True, help="a folder of environments (ENV.yaml)")
    ap.add_argument("--fov-deg", type=float, default=180.0)
    ap.add_argument("--beams", type=int, default=180)
    ap.add_argument("--range-m", type=float, default=15.0)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--max-time-s", type=float, default=14400.0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    paths = sorted(str(p) for p in Path(args.envs).glob("*.yaml"))
    if not paths:
        raise SystemExit(f"--envs {args.envs}: no environment (*.yaml) found")
    jobs = [(p, s, fp, args.fov_deg, args.beams, args.range_m, args.max_time_s)
            for p in paths for s in args.seeds for fp in (False, True)]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(args.workers, mp_context=get_context("spawn")) as pool:
        rows = list(pool.map(_run, jobs, chunksize=1))

    def summary(footprint: bool) -> dict[str, Any]:
        sel = [r for r in rows if r["footprint"] == footprint]
        cov = np.array([r["coverage"] for r in sel])
        stuck = [r for r in sel if r["end_s"] <= 60.0 and r["coverage"] < 0.2]
        return {"runs": len(sel), "stuck_at_start": len(stuck), "stuck_envs": sorted({r["env"] for r in stuck}),
                "coverage_mean": round(float(cov.mean()), 4), "coverage_min": round(float(cov.min()), 4),
                "coverage_under_0.98": int((cov < 0.98).sum())}

    emit("start_footprint", {
        "command": " ".join(["python", *sys.argv]), "envs": args.envs, "lidar": {
            "fov_deg": args.fov_deg, "beams": args.beams, "range_m": args.range_m}, "seeds": args.seeds,
        "max_time_s": args.max_time_s, "default": summary(False), "known_start_footprint": summary(True),
        "runs": rows, "wall_s": round(time.perf_counter() - t0, 1)}, out=args.out)


if __name__ == "__main__":
    main()
