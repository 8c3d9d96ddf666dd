"""Where a large building's goal selections spend their time: the wavefront call by call.

Runs one nearest-frontier exploration per environment (to the baseline, as a data set build
does) with the explorer's wavefront (``ExplorationSim._plan_field``) timed call by call, and the
cells the scans changed between two calls counted. Prints one JSON object per run: the
simulation's CPU seconds, the time in scans / goal selections / frontier regrouping, the
wavefront's calls and seconds, the share of its time in its most expensive 1 / 5 / 10 % of
calls, the calls that flood more than 200 k or 20–200 k blocks, and how many calls came after no
cell change at all (where the previous field could be reused as it is).

    python benchmarks/bench_wavefront.py ENV.yaml [ENV.yaml ...] [--seed 2026]

(e.g. the largest generated buildings: ``envs generate --count 12 --seed 2028 --size large``).
Timing by wrapping a private method: a profile, not an interface.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import numpy as np

from _common import emit


def profile_run(path: Path, *, seed: int) -> dict[str, Any]:
    import mapcomplete.sim.explorer as explorer
    from mapcomplete.envs import load_environment
    from mapcomplete.sim import SimConfig, run_exploration
    from mapcomplete.sim.kernels.mapping import ST_CHANGED

    calls: list[tuple[float, float, int, int]] = []
    changed = [0]
    scan, plan = explorer.ExplorationSim._scan, explorer.ExplorationSim._plan_field

    def timed_scan(self: Any) -> None:
        scan(self)
        changed[0] += int(self._stats[ST_CHANGED])

    def timed_plan(self: Any, *args: Any, **kwargs: Any) -> None:
        t0 = time.perf_counter()
        plan(self, *args, **kwargs)
        calls.append((self._time_s, time.perf_counter() - t0, int(self._plan_state[0]), changed[0]))
        changed[0] = 0

    env = load_environment(path)
    explorer.ExplorationSim._scan, explorer.ExplorationSim._plan_field = timed_scan, timed_plan  # type: ignore[method-assign]
    try:
        c0 = time.process_time()
        run = run_exploration(env, SimConfig(), seed=seed, stop_at_baseline=True)
        cpu = time.process_time() - c0
    finally:
        explorer.ExplorationSim._scan, explorer.ExplorationSim._plan_field = scan, plan  # type: ignore[method-assign]
    r = np.array(calls, np.float64).reshape(-1, 4)
    dt, blocks, chg = r[:, 1], r[:, 2], r[:, 3]
    top = np.sort(dt)[::-1]
    share = {f"top_{q}pct": float(top[: max(1, int(len(dt) * q / 100))].sum() / dt.sum()) if dt.sum() else None
             for q in (1, 5, 10)}
    big, mid = blocks > 200_000, (blocks > 20_000) & (blocks <= 200_000)
    s = run.summary
    return {"env": env.name, "free_area_m2": round(env.free_area_m2, 1), "sim_time_s": s["sim_time_s"],
            "end_reason": s["end_reason"], "cpu_s": cpu, "scan_s": s["scan_wall_s"], "replan_s": s["replan_wall_s"],
            "frontier_s": s["frontier_wall_s"], "wavefront_calls": len(dt), "wavefront_s": float(dt.sum()),
            "wavefront_time_share": share,
            "over_200k_blocks": {"calls": int(big.sum()), "s": float(dt[big].sum())},
            "from_20k_to_200k_blocks": {"calls": int(mid.sum()), "s": float(dt[mid].sum())},
            "blocks_median": float(np.median(blocks)) if len(blocks) else None,
            "calls_after_no_cell_change": int((chg == 0).sum())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("envs", nargs="+", help="environment YAML files")
    ap.add_argument("--seed", type=int, default=2026, help="run seed")
    args = ap.parse_args()
    from mapcomplete.envs.generate import generate_environment
    from mapcomplete.sim import run_exploration

    # compile the kernels on a small building first, so the first run's figures are not numba's
    run_exploration(generate_environment(family="office", size="small", rng=np.random.default_rng(2)),
                    seed=0, stop_at_baseline=True)
    emit("wavefront", {"seed": args.seed, "runs": [profile_run(Path(p), seed=args.seed) for p in args.envs]})


if __name__ == "__main__":
    main()
