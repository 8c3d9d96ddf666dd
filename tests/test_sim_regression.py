"""Bit-for-bit regression of whole simulated runs against a stored fixture.

Data sets and shipped models are built from the simulator, so a speed-up must not change
a single result: for a fixed seed every snapshot (cells, time, pose, distance, frontier
count, area fraction), the trajectory and the summary's end times, counters and time
budget must stay identical. ``tests/data/sim_regression.json`` holds, per case, the
environment itself (cells zlib+base64, resolution, origin, start: the fixture does not
depend on the environment generator), the run options and a sha256 of the run.

Regenerate the fixture (only for a deliberate change of the simulator's results, which
invalidates data sets built before it)::

    python tests/test_sim_regression.py --regenerate
"""

from __future__ import annotations

import base64
import hashlib
import json
import sys
import zlib
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from mapcomplete.envs import Environment
from mapcomplete.errors import SimulationError
from mapcomplete.grid import Cell, OccupancyGrid, Pose2D
from mapcomplete.sim import (
    BaselineConfig,
    BaselineTracker,
    ExplorationRun,
    SimConfig,
    run_exploration,
)

FIXTURE = Path(__file__).parent / "data" / "sim_regression.json"


def _column_score(grid: OccupancyGrid) -> np.ndarray:
    """A deterministic score map for the saliency strategy: rises from 0 (left) to 1 (right)."""
    cols = grid.shape[1]
    ramp = np.linspace(0.0, 1.0, cols, dtype=np.float32)
    return np.broadcast_to(ramp, grid.shape).copy()


#: name -> (environment recipe, run options); recipes are only used when regenerating
CASES: dict[str, dict[str, Any]] = {
    "demo_nearest_s0": {"env": ("builtin", "demo"), "seed": 0, "snapshot_every_s": 600.0},
    "small0_nearest_s1": {"env": ("generated", 5, "small", 0), "seed": 1, "snapshot_every_s": 30.0},
    "small1_nearest_s2": {"env": ("generated", 5, "small", 1), "seed": 2, "snapshot_every_s": 30.0},
    "small2_nearest_s3": {"env": ("generated", 5, "small", 2), "seed": 3, "snapshot_every_s": 30.0},
    "office_medium_nearest_s0": {"env": ("office_medium", 1), "seed": 0, "snapshot_every_s": 600.0},
    "small0_utility_s4": {"env": ("generated", 5, "small", 0), "seed": 4, "snapshot_every_s": 30.0,
                          "strategy": "utility"},
    "small1_saliency_s5": {"env": ("generated", 5, "small", 1), "seed": 5, "snapshot_every_s": 30.0,
                           "strategy": "saliency",
                           "strategy_kwargs": {"query_every_s": 10.0}},
    "small2_glass_s6": {"env": ("generated", 5, "small", 2), "seed": 6, "snapshot_every_s": 30.0,
                        "config": {"lidar": {"pass_through_prob": 0.2, "dropout_prob": 0.05,
                                             "n_beams": 540, "max_range_m": 8.0}}},
    "small0_noisefree_s7": {"env": ("generated", 5, "small", 0), "seed": 7, "snapshot_every_s": 30.0,
                            "config": {"lidar": {"range_noise_sigma_m": 0.0, "dropout_prob": 0.0,
                                                 "clear_on_no_return": False},
                                       "mapping": {"pose_noise_xy_m": 0.0, "pose_noise_yaw_rad": 0.0},
                                       "motion": {"robot_radius_m": 0.25, "replan_period_s": 2.0}}},
    "hall_large_budget_s9": {"env": ("hall_large", 0), "seed": 9, "snapshot_every_s": 120.0,
                             "config": {"max_time_s": 600.0}},
    "demo_budget_s8": {"env": ("builtin", "demo"), "seed": 8, "snapshot_every_s": 60.0,
                       "config": {"max_time_s": 400.0, "baseline": {"threshold": 3.0}}},
    # the idealised explorer (stops when no frontier is reachable)
    "demo_idealised_s0": {"env": ("builtin", "demo"), "seed": 0, "snapshot_every_s": 600.0,
                          "config": {"frontiers": {"attempt_unreachable": False}}},
    # version 2's scan schedule (every 0.25 m and every second of standing) and still recoveries
    "office_medium_v2_schedule_s0": {"env": ("office_medium", 1), "seed": 0, "snapshot_every_s": 600.0,
                                     "config": {"motion": {"scan_every_m": 0.25, "scan_when_still": True,
                                                           "recovery_turn": False}}},
}


def _hex(v: Any) -> Any:
    """Floats as exact hex strings (bit-for-bit), containers recursively."""
    if isinstance(v, float):
        return v.hex()
    if isinstance(v, dict):
        return {k: _hex(v[k]) for k in sorted(v)}
    if isinstance(v, (list, tuple)):
        return [_hex(x) for x in v]
    return v


def run_digest(run: ExplorationRun) -> dict[str, Any]:
    """sha256 of everything a run produces except wall-clock timings, plus readable figures."""
    h = hashlib.sha256()
    for s in run.snapshots:
        h.update(np.ascontiguousarray(s.grid.cells, np.uint8).tobytes())
        h.update(np.array([s.time_s, *s.pose.as_tuple(), s.distance_m, s.area_fraction], np.float64).tobytes())
        h.update(np.int64(s.n_frontiers).tobytes())
    h.update(np.ascontiguousarray(run.trajectory, np.float64).tobytes())
    sm = run.summary
    keys = ("end_reason", "sim_time_s", "distance_m", "final_area_fraction", "snapshots", "T_frontiers_s",
            "T_baseline_s", "counters", "time_budget")
    summary = {k: sm[k] for k in keys}
    h.update(json.dumps(_hex(summary), sort_keys=True).encode())
    return {"sha256": h.hexdigest(), "n_snapshots": len(run.snapshots), "n_scans": int(run.trajectory.shape[0]),
            "T_frontiers_s": sm["T_frontiers_s"], "T_baseline_s": sm["T_baseline_s"],
            "counters": sm["counters"]}


def _encode_env(env: Environment) -> dict[str, Any]:
    g = env.grid
    return {"name": env.name, "shape": list(g.shape), "resolution_m": g.resolution_m,
            "origin": list(g.origin.as_tuple()), "start": list(env.start.as_tuple()),
            "cells_zlib_b64": base64.b64encode(zlib.compress(np.ascontiguousarray(g.cells).tobytes(), 9)).decode()}


def _decode_env(d: dict[str, Any]) -> Environment:
    cells = np.frombuffer(zlib.decompress(base64.b64decode(d["cells_zlib_b64"])), np.uint8)
    grid = OccupancyGrid(cells.reshape(d["shape"]).copy(), float(d["resolution_m"]), Pose2D(*d["origin"]))
    return Environment(name=d["name"], grid=grid, start=Pose2D(*d["start"]))


def _make_env(recipe: tuple[Any, ...]) -> Environment:
    from mapcomplete.envs.generate import (
        builtin_environment,
        generate_environment,
        generate_environments,
    )

    if recipe[0] == "builtin":
        return builtin_environment(recipe[1])
    if recipe[0] == "generated":
        _, seed, size, i = recipe
        return list(generate_environments(i + 1, seed=seed, size=size))[i]
    if recipe[0] == "office_medium":
        return generate_environment(family="office", size="medium", rng=np.random.default_rng(recipe[1]))
    if recipe[0] == "hall_large":
        return generate_environment(family="hall", size="large", rng=np.random.default_rng(recipe[1]))
    raise ValueError(f"unknown recipe {recipe!r}")


def _run_case(env: Environment, case: dict[str, Any]) -> ExplorationRun:
    kwargs = dict(case.get("strategy_kwargs", {}))
    if case.get("strategy") == "saliency":
        kwargs["score_fn"] = _column_score
    cfg = SimConfig.from_dict(case.get("config", {}))
    return run_exploration(env, cfg, seed=case["seed"], snapshot_every_s=case["snapshot_every_s"],
                           strategy=case.get("strategy", "nearest"), strategy_kwargs=kwargs or None)


def regenerate() -> None:
    envs: dict[str, dict[str, Any]] = {}
    out: dict[str, Any] = {"note": "bit-for-bit run digests; regenerate only for a deliberate change of results "
                                   "(python tests/test_sim_regression.py --regenerate)",
                           "envs": envs, "cases": {}}
    for name, case in CASES.items():
        key = "/".join(str(x) for x in case["env"])
        if key not in envs:
            envs[key] = _encode_env(_make_env(case["env"]))
        env = _decode_env(envs[key])
        spec = {k: v for k, v in case.items() if k != "env"}
        out["cases"][name] = {"env": key, "spec": spec, "digest": run_digest(_run_case(env, case))}
        print(name, out["cases"][name]["digest"])
    FIXTURE.parent.mkdir(parents=True, exist_ok=True)
    FIXTURE.write_text(json.dumps(out, indent=1) + "\n", encoding="utf-8")


def _fixture() -> dict[str, Any]:
    return json.loads(FIXTURE.read_text(encoding="utf-8"))


@pytest.mark.parametrize("name", sorted(CASES))
def test_run_is_bit_for_bit_unchanged(name: str) -> None:
    fx = _fixture()
    stored = fx["cases"][name]
    env = _decode_env(fx["envs"][stored["env"]])
    case = dict(stored["spec"])
    got = run_digest(_run_case(env, case))
    assert got == stored["digest"], f"{name}: the run changed; got {got}, stored {stored['digest']}"


def test_fixture_lists_every_case_and_envs_decode() -> None:
    fx = _fixture()
    assert sorted(fx["cases"]) == sorted(CASES)
    for key, d in fx["envs"].items():
        env = _decode_env(d)
        assert env.grid.shape == tuple(d["shape"]), key
        assert env.free_area_m2 > 10.0, key


def test_digest_sees_a_one_cell_change() -> None:
    fx = _fixture()
    stored = fx["cases"]["small2_nearest_s3"]
    env = _decode_env(fx["envs"][stored["env"]])
    run = _run_case(env, dict(stored["spec"]))
    cells = run.snapshots[-1].grid.cells.copy()
    cells[0, 0] = (int(cells[0, 0]) + 1) % 3
    s = run.snapshots[-1]
    run.snapshots[-1] = type(s)(time_s=s.time_s, grid=OccupancyGrid(cells, s.grid.resolution_m, s.grid.origin),
                                pose=s.pose, distance_m=s.distance_m, n_frontiers=s.n_frontiers,
                                area_fraction=s.area_fraction)
    assert run_digest(run)["sha256"] != stored["digest"]["sha256"]


def test_baseline_known_box_gives_the_same_norms() -> None:
    """The run loop passes the known box to the baseline; the norms must not change."""
    f, o = int(Cell.FREE), int(Cell.OCCUPIED)
    m0 = np.zeros((4, 6), np.uint8)
    m1 = m0.copy()
    m1[1, 1:3] = f
    m2 = m1.copy()
    m2[2, 2] = o
    m3 = m2.copy()
    m3[1, 1] = o
    boxes = [(0, 0, 0, 0), (1, 2, 1, 3), (1, 3, 1, 3), (1, 3, 1, 3)]
    cfg = BaselineConfig(window_s=60.0, check_every_s=30.0, norm="l2", threshold=1e-6)
    full = BaselineTracker(cfg, resolution_m=0.5)
    boxed = BaselineTracker(cfg, resolution_m=0.5)
    for i, (m, box) in enumerate(zip([m0, m1, m2, m3], boxes)):
        full.record(30.0 * i, m)
        boxed.record(30.0 * i, m, known_box=box)
    # t=60: m2 vs m0, three cells unknown -> known; t=90: m3 vs m1, one free -> occupied, one new
    # flat lists: pytest >= 8.4 refuses nested structures in approx()
    assert [t for t, _ in full.norms] == [60.0, 90.0]
    assert [n for _, n in full.norms] == pytest.approx([0.5 * (0.25 * 3) ** 0.5, 0.5 * (0.25 + 1.0) ** 0.5])
    assert boxed.norms == full.norms
    with pytest.raises(SimulationError, match="known_box"):
        boxed.record(120.0, m3, known_box=(0, 5, 0, 6))


if __name__ == "__main__":
    if sys.argv[1:] != ["--regenerate"]:
        raise SystemExit(__doc__)
    regenerate()
