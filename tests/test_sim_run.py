"""Whole simulated explorations: determinism, coverage, map quality, monotonicity, files, CLI."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from mapcomplete.cli.main import main
from mapcomplete.envs import Environment, save_environment
from mapcomplete.errors import SimulationError
from mapcomplete.grid import Cell, OccupancyGrid, Pose2D
from mapcomplete.sim import (
    ExplorationSim,
    LidarConfig,
    SimConfig,
    Snapshot,
    load_run,
    run_exploration,
    save_run,
)

U, F, O = int(Cell.UNKNOWN), int(Cell.FREE), int(Cell.OCCUPIED)


def three_rooms() -> Environment:
    """An 8 m x 5 m building at 0.1 m: a room on the left, two on the right, 1 m doors."""
    cells = np.full((54, 84), U, np.uint8)
    cells[2:52, 2:82] = O
    cells[3:51, 3:81] = F
    cells[3:51, 40] = O  # left | right
    cells[10:20, 40] = F  # door
    cells[27, 41:81] = O  # right room split in two
    cells[27, 60:70] = F  # door
    grid = OccupancyGrid(cells, 0.1, Pose2D(-2.0, 1.0, 0.0))
    return Environment(name="three_rooms", grid=grid, start=Pose2D(-2.0 + 1.0, 1.0 + 1.0, 0.3))


def config(**kw: float) -> SimConfig:
    return SimConfig(lidar=LidarConfig(n_beams=180, max_range_m=8.0), max_time_s=kw.get("max_time_s", 1800.0))


@pytest.fixture(scope="module")
def env() -> Environment:
    return three_rooms()


@pytest.fixture(scope="module")
def run7(env: Environment):  # noqa: ANN201
    return run_exploration(env, config(), seed=7, snapshot_every_s=20.0)


def test_same_seed_same_run_and_different_seeds_differ(env: Environment, run7) -> None:  # noqa: ANN001
    again = run_exploration(env, config(), seed=7, snapshot_every_s=20.0)
    assert np.array_equal(again.trajectory, run7.trajectory)
    assert len(again.snapshots) == len(run7.snapshots)
    assert all(a.grid == b.grid and a.time_s == b.time_s for a, b in zip(again.snapshots, run7.snapshots))
    other = run_exploration(env, config(), seed=8, snapshot_every_s=20.0)
    n = min(len(other.trajectory), len(run7.trajectory))
    assert not np.array_equal(other.trajectory[:n], run7.trajectory[:n])
    assert run7.summary["seed"] == 7 and other.summary["seed"] == 8


def test_small_environment_is_fully_explored_at_T_frontiers(env: Environment, run7) -> None:  # noqa: ANN001
    s = run7.summary
    assert s["end_reason"] == "no_frontiers"
    assert s["T_frontiers_s"] == s["sim_time_s"] == run7.snapshots[-1].time_s
    assert s["final_area_fraction"] >= 0.99
    assert run7.snapshots[-1].area_fraction == s["final_area_fraction"]
    # area_fraction is the known share of the ground-truth free cells
    last = run7.snapshots[-1].grid.cells
    truth = env.free_mask
    assert s["final_area_fraction"] == pytest.approx((last[truth] != U).sum() / truth.sum())
    # the robot must drive through the doors (> 5 m), never faster than its top speed of 0.5 m/s
    assert s["distance_m"] > 5.0
    assert s["distance_m"] / 0.5 < s["sim_time_s"] < 900.0
    budget = s["time_budget"]
    assert sum(budget.values()) == pytest.approx(s["sim_time_s"])
    assert budget["driving_s"] >= s["distance_m"] / 0.5 and budget["paused_s"] > 0
    # the baseline fires a window after the map stopped changing, on the 30 s grid
    assert s["T_baseline_s"] >= s["T_frontiers_s"] and s["T_baseline_s"] % 30.0 == 0.0
    assert s["T_baseline_s"] <= s["T_frontiers_s"] + 600.0 + 30.0
    for key in ("wall_time_s", "snapshots", "config", "baseline", "distance_m"):
        assert key in s


def test_mapped_cells_agree_with_the_ground_truth(env: Environment, run7) -> None:  # noqa: ANN001
    cells = run7.snapshots[-1].grid.cells
    truth = env.grid.cells
    mapped_free = cells == F
    # free where the truth is free, up to noise at wall faces
    assert (truth[mapped_free] == F).mean() > 0.98
    assert ((cells == F) & (truth == F)).sum() / (truth == F).sum() > 0.95
    # every mapped obstacle lies on or next to a true obstacle (noise blurs walls by a cell)
    occ = np.argwhere(cells == O)
    near = np.zeros(truth.shape, bool)
    pad = np.pad(truth == O, 1)
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            near |= pad[1 + dr : 1 + dr + truth.shape[0], 1 + dc : 1 + dc + truth.shape[1]]
    assert near[occ[:, 0], occ[:, 1]].mean() > 0.99


def test_time_distance_and_known_area_never_decrease(env: Environment) -> None:
    sim = ExplorationSim(env, config())
    obs = sim.reset(seed=3)
    assert obs.time_s == 0.0 and obs.distance_m == 0.0 and obs.grid.shape == env.grid.shape
    assert obs.grid.origin == env.grid.origin and 0.0 < obs.area_fraction < 1.0
    prev = obs
    known = int(obs.grid.known_mask.sum())
    for _ in range(400):
        obs, terminated, truncated, info = sim.step()
        assert obs.time_s > prev.time_s
        assert obs.distance_m >= prev.distance_m
        assert obs.area_fraction >= prev.area_fraction
        k = int(obs.grid.known_mask.sum())
        assert k >= known
        known, prev = k, obs
        assert {"goal_rc", "scans"} <= set(info)
        if terminated or truncated:
            break
    assert terminated and not truncated


def test_truncated_at_the_time_budget(env: Environment) -> None:
    sim = ExplorationSim(env, config(max_time_s=15.0))
    sim.reset(seed=1)
    truncated = terminated = False
    while not (terminated or truncated):
        _, terminated, truncated, _ = sim.step()
    assert truncated and not terminated and sim.time_s >= 15.0
    run = run_exploration(env, config(max_time_s=15.0), seed=1, snapshot_every_s=10.0)
    assert run.summary["end_reason"] == "time_budget" and run.summary["T_frontiers_s"] is None


def test_observer_sees_every_snapshot_and_can_stop_the_run(env: Environment) -> None:
    seen: list[Snapshot] = []

    def observer(s: Snapshot) -> bool:
        seen.append(s)
        return s.time_s >= 20.0

    run = run_exploration(env, config(), seed=2, snapshot_every_s=10.0, observer=observer)
    assert run.summary["end_reason"] == "observer"
    assert [s.time_s for s in seen] == [s.time_s for s in run.snapshots]
    assert seen[0].time_s == 0.0 and 20.0 <= seen[-1].time_s < 30.0
    times = run.times_s
    assert np.all(np.diff(times) > 0)
    assert run.summary["T_frontiers_s"] is None


def test_stop_at_baseline_ends_the_same_run_where_the_baseline_fires(env: Environment) -> None:
    from mapcomplete.sim import BaselineConfig

    # a loose threshold: the rule fires at its first check (t = 10 s), well before the end (~20 s)
    cfg = config().replace(baseline=BaselineConfig(window_s=10.0, check_every_s=5.0, threshold=1e6))
    full = run_exploration(env, cfg, seed=4, snapshot_every_s=5.0)
    cut = run_exploration(env, cfg, seed=4, snapshot_every_s=5.0, stop_at_baseline=True)
    assert full.summary["end_reason"] == "no_frontiers" and full.summary["T_baseline_s"] == 10.0
    assert full.summary["sim_time_s"] > 15.0
    assert cut.summary["end_reason"] == "baseline" and cut.summary["T_baseline_s"] == 10.0
    assert cut.summary["T_frontiers_s"] is None
    last = cut.snapshots[-1]
    assert 10.0 <= last.time_s < 11.0 and last.time_s == cut.summary["sim_time_s"]
    # the same run up to there: every snapshot, the last one included, is one of the full run's
    by_time = {s.time_s: s for s in full.snapshots}
    assert [s.time_s for s in cut.snapshots] == [s.time_s for s in full.snapshots[: len(cut.snapshots)]]
    assert all(s.grid == by_time[s.time_s].grid and s.pose == by_time[s.time_s].pose for s in cut.snapshots)
    n = len(cut.trajectory)
    assert np.array_equal(cut.trajectory, full.trajectory[:n]) and n < len(full.trajectory)
    # without a firing baseline the option changes nothing
    plain = run_exploration(env, config(), seed=4, snapshot_every_s=10.0, stop_at_baseline=True)
    ref = run_exploration(env, config(), seed=4, snapshot_every_s=10.0)
    assert plain.summary["end_reason"] == "no_frontiers" and np.array_equal(plain.trajectory, ref.trajectory)


def test_saliency_and_utility_strategies_explore(env: Environment) -> None:
    calls: list[float] = []

    def score_fn(grid: OccupancyGrid) -> np.ndarray:
        calls.append(1.0)
        s = np.zeros(grid.shape, np.float32)
        s[:, grid.width // 2 :] = 1.0  # prefer the right half
        return s

    run = run_exploration(env, config(), seed=4, snapshot_every_s=60.0, strategy="saliency",
                          strategy_kwargs={"score_fn": score_fn, "query_every_s": 30.0})
    assert run.summary["final_area_fraction"] >= 0.99
    assert 1 <= len(calls) <= run.summary["sim_time_s"] / 30.0 + 1
    assert "score_fn" not in run.summary["strategy_kwargs"]
    util = run_exploration(env, config(), seed=4, snapshot_every_s=60.0, strategy="utility")
    assert util.summary["final_area_fraction"] >= 0.99 and util.summary["strategy"] == "utility"


def test_errors_at_the_public_edge(env: Environment) -> None:
    sim = ExplorationSim(env, config())
    with pytest.raises(SimulationError, match="reset"):
        sim.step()
    with pytest.raises(SimulationError, match="Environment"):
        ExplorationSim("env.yaml", config())  # type: ignore[arg-type]
    with pytest.raises(SimulationError, match="snapshot_every_s"):
        run_exploration(env, config(), seed=1, snapshot_every_s=0.0)
    with pytest.raises(SimulationError, match="seed"):
        run_exploration(env, config(), seed=-1)
    bad = Environment(name="bad", grid=env.grid, start=Pose2D(-1.95, 1.05, 0.0))  # on the outer wall
    with pytest.raises(SimulationError, match="not on a free cell"):
        ExplorationSim(bad)


def test_save_and_load_run_round_trip(env: Environment, run7, tmp_path: Path) -> None:  # noqa: ANN001
    out = save_run(run7, tmp_path / "run", env=env)
    with np.load(out / "snapshots.npz") as z:
        assert z["cells"].shape[0] == len(run7.snapshots)
        assert tuple(z["cells"].shape[1:]) == (50, 80)  # cropped to the building's known extent
    back = load_run(out)
    assert all(a.grid == b.grid and a.pose == b.pose for a, b in zip(back.snapshots, run7.snapshots))
    assert np.array_equal(back.trajectory, run7.trajectory)
    assert back.summary["T_baseline_s"] == run7.summary["T_baseline_s"]
    with pytest.raises(SimulationError, match="summary"):
        load_run(tmp_path / "nothing")


def test_cli_simulate_end_to_end_with_render(env: Environment, tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    yaml_path = save_environment(env, tmp_path / "envs")
    cfg = tmp_path / "sim.json"
    cfg.write_text(json.dumps({"lidar": {"n_beams": 180, "max_range_m": 8.0}}))
    out = tmp_path / "run"
    rc = main(["simulate", str(yaml_path), "--seed", "5", "--out", str(out), "--snapshot-every", "30",
               "--config", str(cfg), "--render", "--json"])
    assert rc == 0
    report = json.loads(capsys.readouterr().out)
    assert report["seed"] == 5 and report["final_area_fraction"] >= 0.99
    for name in ("snapshots.npz", "summary.json", "run_strip.png", "run.gif"):
        assert (out / name).stat().st_size > 0
    from PIL import Image

    with Image.open(out / "run.gif") as gif:
        assert gif.n_frames == report["snapshots"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["config"]["lidar"]["n_beams"] == 180
    # user errors: one error line, exit 2
    assert main(["simulate", str(tmp_path / "missing.yaml"), "--seed", "1", "--out", str(out)]) == 2
    assert main(["simulate", str(yaml_path), "--seed", "1", "--out", str(out), "--strategy", "bogus"]) == 2
    assert "valid names" in capsys.readouterr().err


def test_noise_free_maps_are_exact_and_noise_blurs_them(env: Environment) -> None:
    from mapcomplete.sim import MappingConfig

    exact = SimConfig(lidar=LidarConfig(n_beams=180, max_range_m=8.0, range_noise_sigma_m=0.0, dropout_prob=0.0),
                      mapping=MappingConfig(pose_noise_xy_m=0.0, pose_noise_yaw_rad=0.0), max_time_s=1800.0)
    cells = run_exploration(env, exact, seed=1, snapshot_every_s=600.0).snapshots[-1].grid.cells
    truth = env.grid.cells
    known = cells != U
    assert np.array_equal(cells[known], truth[known])  # every known cell is right
    # default noise: a few per cent of the cells inside the building are wrong (blurred
    # wall faces), like a SLAM map; more pose noise blurs more and pushes walls outwards
    inside = truth != U
    wrong, outside = [], []
    for xy_m, yaw_rad in ((0.003, 0.001), (0.02, 0.005)):
        cfg = SimConfig(lidar=LidarConfig(n_beams=180, max_range_m=8.0),
                        mapping=MappingConfig(pose_noise_xy_m=xy_m, pose_noise_yaw_rad=yaw_rad), max_time_s=1800.0)
        cells = run_exploration(env, cfg, seed=1, snapshot_every_s=600.0).snapshots[-1].grid.cells
        known = cells != U
        wrong.append(((cells != truth) & known & inside).sum() / (known & inside).sum())
        outside.append(int((known & ~inside).sum()))
    assert 0.0 < wrong[0] < 0.08 and wrong[1] > wrong[0]
    assert outside[1] > outside[0]


def test_glass_streaks_leave_free_cells_behind_walls_without_holes(env: Environment) -> None:
    glass = SimConfig(lidar=LidarConfig(n_beams=180, max_range_m=8.0, pass_through_prob=0.05), max_time_s=1800.0)
    run = run_exploration(env, glass, seed=2, snapshot_every_s=600.0)
    cells = run.snapshots[-1].grid.cells
    outside = env.grid.cells == U  # the void around the building
    assert (cells[outside] == F).sum() > 0  # streaks through the outer wall
    assert run.summary["final_area_fraction"] >= 0.99


def test_unreachable_frontiers_are_tried_then_blacklisted() -> None:
    """explore_lite's way: with no reachable frontier left, each remaining one is sent as a goal,
    costs ``recovery_s`` and is blacklisted; the idealised explorer stops at once."""
    from mapcomplete.envs import builtin_environment
    from mapcomplete.sim import FrontierConfig, SimConfig

    env = builtin_environment("demo")
    ideal = run_exploration(env, SimConfig(frontiers=FrontierConfig(attempt_unreachable=False)), seed=0,
                            snapshot_every_s=600.0)
    real = run_exploration(env, SimConfig(), seed=0, snapshot_every_s=600.0)
    n = real.summary["counters"]["unreachable_attempts"]
    assert ideal.summary["counters"]["unreachable_attempts"] == 0
    assert n >= 1 and real.summary["counters"]["blacklisted"] >= n
    rec = SimConfig().motion.recovery_s
    # the same exploration up to the idealised end, then n attempts of recovery_s each
    assert real.summary["T_frontiers_s"] == pytest.approx(ideal.summary["T_frontiers_s"] + n * rec, abs=1e-6)
    assert real.summary["final_area_fraction"] == pytest.approx(ideal.summary["final_area_fraction"], abs=1e-3)
    assert real.summary["simulator_version"] == "3"


def _scan_log(env: Environment, cfg: SimConfig, seed: int, steps: int) -> list[tuple[bool, bool, bool]]:
    """Per step: (did the robot move or turn, was it paused, was a scan taken)."""
    sim = ExplorationSim(env, cfg)
    sim.reset(seed=seed)
    out = []
    for _ in range(steps):
        pose, paused, scans = sim.pose, sim._pause_s > 0.0, sim.counters["scans"]
        sim.advance()
        out.append((sim.pose != pose, paused, sim.counters["scans"] > scans))
        if sim.terminated:
            break
    return out


def test_scans_follow_gmapping_updates_none_while_standing_still(env: Environment) -> None:
    from mapcomplete.sim import MotionConfig

    log = _scan_log(env, config(), seed=5, steps=300)
    assert any(paused and not moved for moved, paused, _ in log)  # planning pauses happen
    assert all(scanned == moved for moved, _, scanned in log)
    # scan_when_still (GMapping's temporalUpdate > 0): every step scans, standing or not
    still = config().replace(motion=MotionConfig(scan_when_still=True))
    log = _scan_log(env, still, seed=5, steps=300)
    assert all(scanned for _, _, scanned in log) and any(not moved for moved, _, _ in log)


def test_recovery_turns_in_place_once_and_scans_while_turning() -> None:
    from mapcomplete.envs import builtin_environment
    from mapcomplete.sim import MotionConfig

    env = builtin_environment("demo")
    base = SimConfig()
    sim = ExplorationSim(env, base)
    sim.reset(seed=0)
    while sim.counters["blacklisted"] == 0 and not sim.terminated:
        sim.advance()
    assert sim.counters["blacklisted"] == 1 and sim._pause_s == pytest.approx(base.motion.recovery_s)
    x, y, yaw0 = sim.pose.as_tuple()
    turned, scans, t0 = 0.0, sim.counters["scans"], sim.time_s
    while sim._pause_s > 0.0:
        yaw = sim.pose.yaw
        sim.advance()
        turned += abs(math.remainder(sim.pose.yaw - yaw, 2 * math.pi))
        assert (sim.pose.x, sim.pose.y) == (x, y)
    assert turned == pytest.approx(2 * math.pi)  # one whole turn in place
    n_turn = math.ceil(2 * math.pi / base.motion.scan_every_rad - 1e-9)
    assert sim.counters["scans"] - scans == n_turn
    assert sim.time_s - t0 == pytest.approx(base.motion.recovery_s, abs=1.0)
    # without the turn the robot just stands (and, like GMapping, takes no scan)
    flat = SimConfig(motion=MotionConfig(recovery_turn=False))
    sim = ExplorationSim(env, flat)
    sim.reset(seed=0)
    while sim.counters["blacklisted"] == 0 and not sim.terminated:
        sim.advance()
    scans, pose = sim.counters["scans"], sim.pose
    while sim._pause_s > 0.0:
        sim.advance()
    assert sim.counters["scans"] == scans and sim.pose == pose


def test_newly_known_cells_are_exactly_the_half_level_differences(env: Environment) -> None:
    """What lets the baseline skip comparisons: known cells never turn unknown again."""
    from mapcomplete.sim.kernels.mapdiff import image_difference_counts

    sim = ExplorationSim(env, config())
    sim.reset(seed=2)
    maps = [(sim.cells.copy(), sim.n_known)]
    for _ in range(120):
        sim.advance()
        maps.append((sim.cells.copy(), sim.n_known))
    for i in range(0, len(maps), 7):
        for j in range(i, len(maps), 11):
            (a, ka), (b, kb) = maps[i], maps[j]
            n_half, _ = image_difference_counts(a, b)
            assert n_half == kb - ka and kb == int((b != int(Cell.UNKNOWN)).sum())


def test_attempt_unreachable_must_be_a_bool() -> None:
    from mapcomplete.errors import ConfigError
    from mapcomplete.sim import SimConfig

    with pytest.raises(ConfigError, match="attempt_unreachable"):
        SimConfig.from_dict({"frontiers": {"attempt_unreachable": "yes"}})
    for name in ("scan_when_still", "recovery_turn"):
        with pytest.raises(ConfigError, match=f"MotionConfig.{name}"):
            SimConfig.from_dict({"motion": {name: 1}})
