"""Data set build: labels on disk, resume after kill -9, Dask == local, refusals, discard rule, CLI."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from mapcomplete.cli.main import main
from mapcomplete.dataset.build import build_dataset, run_seed
from mapcomplete.dataset.labels import label_snapshot
from mapcomplete.dataset.store import DatasetStore, read_manifest, read_metadata, read_run
from mapcomplete.envs import Environment, load_environment, save_environment
from mapcomplete.errors import DatasetError
from mapcomplete.grid import Cell, OccupancyGrid, Pose2D
from mapcomplete.sim import SimConfig  # noqa: E402

RES_M = 0.1
MAX_TIME_S = 400.0
EVERY_S = 20.0
RUNS = 2
# A short-sighted robot (2 m lidar) and a short baseline window keep the runs short.
_DEFAULT = SimConfig().to_dict()
SIM_CONFIG = {
    **_DEFAULT,
    "lidar": {**_DEFAULT["lidar"], "max_range_m": 2.0, "n_beams": 120},
    "baseline": {**_DEFAULT["baseline"], "window_s": 40.0, "check_every_s": 10.0, "threshold": 0.3},
}


def _rooms(name: str, n_rooms: int, room_w_m: float, room_h_m: float) -> Environment:
    """A 1 m corridor with ``n_rooms`` rooms above it, each with a 0.8 m door; origin off zero."""
    rw, rh, ch = round(room_w_m / RES_M), round(room_h_m / RES_M), 10
    rows, cols = ch + rh + 3, n_rooms * (rw + 1) + 1
    b = np.full((rows, cols), int(Cell.OCCUPIED), np.uint8)
    b[1 : 1 + ch, 1:-1] = int(Cell.FREE)
    for k in range(n_rooms):
        c0 = 1 + k * (rw + 1)
        b[2 + ch : 2 + ch + rh, c0 : c0 + rw] = int(Cell.FREE)
        b[1 + ch, c0 + rw // 2 - 4 : c0 + rw // 2 + 4] = int(Cell.FREE)
    cells = np.zeros((rows + 4, cols + 4), np.uint8)  # a margin of void around the building
    cells[2:-2, 2:-2] = b
    grid = OccupancyGrid(cells, RES_M, Pose2D(-1.0, 2.0, 0.0))
    x, y = grid.cell_to_world(3 + ch // 2, 7)
    return Environment(name=name, grid=grid, start=Pose2D(float(x), float(y), 0.0), metadata={"family": "test"})


@pytest.fixture(scope="module")
def envs_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("envs")
    save_environment(_rooms("env_a", 5, 2.0, 2.0), d)
    save_environment(_rooms("env_b", 4, 2.5, 1.5), d)
    save_environment(_rooms("env_c", 6, 1.5, 2.5), d)
    return d


def _build(envs: Path, out: Path, **kw: Any) -> Any:
    args: dict[str, Any] = {
        "runs_per_env": RUNS,
        "protocol": "online",
        "snapshot_every_s": EVERY_S,
        "workers": 1,
        "seed": 5,
        "max_time_s": MAX_TIME_S,
        "sim_config": SIM_CONFIG,
        "progress": False,
    }
    args.update(kw)
    return build_dataset(envs, out, **args)


@pytest.fixture(scope="module")
def reference(envs_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("data") / "ref"
    report = _build(envs_dir, out)
    assert report.n_runs == 3 * RUNS
    assert report.n_runs_built == 3 * RUNS
    return out


def _run_files(data: Path) -> list[Path]:
    return sorted((data / "runs").glob("*/run_*.npz"))


def _same_run_files(a: Path, b: Path) -> None:
    fa, fb = _run_files(a), _run_files(b)
    assert [p.relative_to(a) for p in fa] == [p.relative_to(b) for p in fb]
    for pa, pb in zip(fa, fb):
        ra, rb = read_run(pa), read_run(pb)
        for name in ("cells", "times_s", "poses", "distance_m", "n_frontiers", "area_fraction",
                     "largest_cluster_m2", "explored"):
            np.testing.assert_array_equal(getattr(ra, name), getattr(rb, name), err_msg=f"{pa}: {name}")
        assert (ra.seed, ra.T_s, ra.origin) == (rb.seed, rb.T_s, rb.origin)
        assert ra.extra == rb.extra
        assert ra.t_bar_s == rb.t_bar_s or (math.isnan(ra.t_bar_s) and math.isnan(rb.t_bar_s))


def test_stored_labels_match_the_rule(reference: Path, envs_dir: Path) -> None:
    rows = read_manifest(reference)
    meta = read_metadata(reference)
    assert meta["counts"]["snapshots"] == len(rows) > 0
    assert meta["params"]["snapshot_every_s"] == EVERY_S
    assert meta["params"]["sim_config"]["max_time_s"] == MAX_TIME_S
    assert meta["label_rule"]["alpha"] == 0.7 and meta["label_rule"]["beta_m2"] == 1.0
    assert {"mapcomplete", "simulator", "generator"} <= set(meta["versions"])
    store = DatasetStore(reference)
    for env_name in ("env_a", "env_b", "env_c"):
        env = load_environment(envs_dir / f"{env_name}.yaml")
        r0, r1, c0, c1 = env.grid.known_bbox()  # type: ignore[misc]
        truth = env.free_mask[r0:r1, c0:c1]
        for k in range(RUNS):
            rec = store.run(f"runs/{env_name}/run_{k:03d}.npz")
            assert rec.seed == run_seed(5, env_name, k, rec.extra["attempt"])
            assert rec.cells.shape[1:] == (r1 - r0, c1 - c0)  # cropped to the map's extent
            assert rec.origin == env.grid.crop(r0, r1, c0, c1).origin
            assert (rec.times_s <= rec.T_s + 1e-6).all()
            assert np.all(np.diff(rec.times_s) > 0)
            for i in range(rec.n_snapshots):
                lab = label_snapshot(rec.cells[i], truth, resolution_m=RES_M)
                assert (lab.area_fraction, lab.largest_cluster_m2, lab.explored) == (
                    rec.area_fraction[i], rec.largest_cluster_m2[i], rec.explored[i])
            first = np.flatnonzero(rec.explored)
            if first.size:
                assert rec.t_bar_s == rec.times_s[first[0]]
            else:
                assert math.isnan(rec.t_bar_s)
    # splits by environment: every snapshot of an environment in the same, single split
    by_env: dict[str, set[str]] = {}
    for r in rows:
        by_env.setdefault(r.env, set()).add(r.split)
    assert all(len(s) == 1 for s in by_env.values())
    assert {next(iter(s)) for s in by_env.values()} == {"train", "val", "test"}
    assert meta["splits"] == {e: next(iter(s)) for e, s in by_env.items()}


def test_resume_after_kill_gives_the_same_data_set(reference: Path, envs_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "killed"
    sim_config_file = tmp_path / "sim.json"
    sim_config_file.write_text(json.dumps(SIM_CONFIG))
    cmd = [sys.executable, "-m", "mapcomplete", "-q", "dataset", "build", "--envs", str(envs_dir),
           "--runs-per-env", str(RUNS), "--out", str(out), "--protocol", "online", "--snapshot-every",
           str(EVERY_S), "--workers", "1", "--seed", "5", "--max-time", str(MAX_TIME_S),
           "--sim-config", str(sim_config_file)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120.0
    try:
        while not _run_files(out) and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.02)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
    written = _run_files(out)
    assert proc.returncode == -signal.SIGKILL, proc.stderr.read().decode() if proc.stderr else ""
    assert 1 <= len(written) < 3 * RUNS  # killed in the middle of the build
    assert not (out / "manifest.csv").exists()
    report = _build(envs_dir, out)
    assert report.n_runs_resumed == len(written)
    assert report.n_runs_built == 3 * RUNS - len(written)
    assert (out / "manifest.csv").read_bytes() == (reference / "manifest.csv").read_bytes()
    assert read_metadata(out) == read_metadata(reference)
    _same_run_files(out, reference)
    assert not list(out.rglob("*.tmp"))
    # a finished build run again builds nothing and changes nothing
    again = _build(envs_dir, out)
    assert again.n_runs_built == 0
    assert (out / "manifest.csv").read_bytes() == (reference / "manifest.csv").read_bytes()


def test_dask_local_cluster_build_equals_local_build(reference: Path, envs_dir: Path, tmp_path: Path) -> None:
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster:
        report = _build(envs_dir, tmp_path / "dask", scheduler_address=cluster.scheduler_address)
    assert report.executor.startswith("dask:")
    assert (tmp_path / "dask" / "manifest.csv").read_bytes() == (reference / "manifest.csv").read_bytes()
    _same_run_files(tmp_path / "dask", reference)


def test_other_parameters_into_an_existing_build_are_refused(reference: Path, envs_dir: Path) -> None:
    before = (reference / "manifest.csv").read_bytes()
    with pytest.raises(DatasetError, match="runs_per_env: stored 2, requested 3"):
        _build(envs_dir, reference, runs_per_env=3)
    with pytest.raises(DatasetError, match="seed"):
        _build(envs_dir, reference, seed=6)
    with pytest.raises(DatasetError, match="max_time_s"):
        _build(envs_dir, reference, max_time_s=MAX_TIME_S + 1)
    assert (reference / "manifest.csv").read_bytes() == before


def test_refusals_and_bad_arguments(envs_dir: Path, tmp_path: Path) -> None:
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "notes.txt").write_text("mine")
    with pytest.raises(DatasetError, match="not empty"):
        _build(envs_dir, tmp_path / "busy")
    with pytest.raises(DatasetError, match="protocol"):
        _build(envs_dir, tmp_path / "x", protocol="weekly")
    with pytest.raises(DatasetError, match="runs_per_env"):
        _build(envs_dir, tmp_path / "x", runs_per_env=0)
    with pytest.raises(DatasetError, match="no environment"):
        _build(tmp_path / "busy", tmp_path / "x")
    assert not (tmp_path / "x").exists()


def test_runs_stopped_too_early_are_discarded_and_replaced(envs_dir: Path, tmp_path: Path) -> None:
    # A baseline that fires at its first check (any two maps count as "similar"), long
    # before the map is complete: every attempt is discarded.
    cfg = {**SIM_CONFIG, "baseline": {**SIM_CONFIG["baseline"], "window_s": 10.0, "threshold": 1e12}}
    report = _build(envs_dir, tmp_path / "early", sim_config=cfg, runs_per_env=1, max_attempts=2)
    meta = read_metadata(tmp_path / "early")
    assert report.n_rejected == meta["counts"]["rejected_runs"] == 3
    assert report.n_discarded == meta["counts"]["discarded_runs"] == 6  # 2 attempts x 3 runs
    assert [d["attempt"] for d in meta["discarded_runs"]] == [0, 0, 0]
    assert all(d["A_T"] < 0.98 for d in meta["discarded_runs"])
    assert read_manifest(tmp_path / "early") == []  # rejected runs give no rows


def test_dataset_info_end_to_end(reference: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    png = tmp_path / "samples.png"
    assert main(["dataset", "info", str(reference), "--json", "--samples", str(png), "--per-class", "2"]) == 0
    info = json.loads(capsys.readouterr().out)
    rows = read_manifest(reference)
    assert info["n_snapshots"] == len(rows)
    assert info["classes"]["explored"] == sum(r.explored for r in rows)
    assert info["classes"]["not-explored"] == sum(not r.explored for r in rows)
    assert sum(info["area_fraction_histogram"]["counts"]) == len(rows)
    assert info["runs_per_env"] == {"env_a": RUNS, "env_b": RUNS, "env_c": RUNS}
    assert sum(c["snapshots"] for c in info["splits"].values()) == len(rows)
    assert info["discarded_runs"] == read_metadata(reference)["counts"]["discarded_runs"]
    from PIL import Image

    with Image.open(png) as im:
        assert im.format == "PNG" and im.size[0] > 100
    assert main(["dataset", "info", str(reference)]) == 0
    text = capsys.readouterr().out
    assert "A_t histogram" in text and "env_b" in text
    assert main(["dataset", "info", str(tmp_path / "nothing")]) == 2
    assert "error:" in capsys.readouterr().err


def test_process_pool_build_equals_serial_build(reference: Path, envs_dir: Path, tmp_path: Path) -> None:
    report = _build(envs_dir, tmp_path / "pool", workers=2)
    assert report.executor == "processes" and report.workers == 2
    assert (tmp_path / "pool" / "manifest.csv").read_bytes() == (reference / "manifest.csv").read_bytes()
    assert read_metadata(tmp_path / "pool") == read_metadata(reference)
    _same_run_files(tmp_path / "pool", reference)


def test_a_killed_worker_ends_the_build_with_an_error_naming_its_run(
    reference: Path, envs_dir: Path, tmp_path: Path
) -> None:
    """A worker process killed in a run (the OOM killer's SIGKILL; here the run kills its own
    process) used to leave multiprocessing.Pool waiting forever. Now the build stops at once with
    one error line naming the run, keeps every finished run, and a rerun resumes from them."""
    from mapcomplete.dataset.runs import KILL_RUN_ENV

    out = tmp_path / "oom"
    sim_config_file = tmp_path / "sim.json"
    sim_config_file.write_text(json.dumps(SIM_CONFIG))
    cmd = [sys.executable, "-m", "mapcomplete", "-q", "dataset", "build", "--envs", str(envs_dir),
           "--runs-per-env", str(RUNS), "--out", str(out), "--protocol", "online", "--snapshot-every",
           str(EVERY_S), "--workers", "2", "--seed", "5", "--max-time", str(MAX_TIME_S),
           "--sim-config", str(sim_config_file)]
    # env_b is the smallest building: its runs are handed out last, after the others started
    env = {**os.environ, KILL_RUN_ENV: "env_b/1"}
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=240)  # a hang fails here
    assert proc.returncode == 2, proc.stderr
    err = proc.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: environment env_b run 1: the worker process"), err
    assert "SIGKILL" in err[0] and "run the build again to resume" in err[0]
    written = _run_files(out)
    assert out / "runs" / "env_b" / "run_001.npz" not in written
    assert 1 <= len(written) < 3 * RUNS
    assert not (out / "manifest.csv").exists() and not list(out.rglob("*.tmp"))
    for f in written:  # what was finished is complete and right
        ra, rb = read_run(f), read_run(reference / f.relative_to(out))
        np.testing.assert_array_equal(ra.cells, rb.cells)
        assert ra.extra == rb.extra
    report = _build(envs_dir, out, workers=2)
    assert report.n_runs_resumed == len(written) and report.n_runs_built == 3 * RUNS - len(written)
    assert (out / "manifest.csv").read_bytes() == (reference / "manifest.csv").read_bytes()
    assert read_metadata(out) == read_metadata(reference)
    _same_run_files(out, reference)


def test_sigterm_stops_the_worker_processes_too(tmp_path: Path) -> None:
    psutil = pytest.importorskip("psutil")
    from mapcomplete.envs import builtin_environment, save_environment

    envs = tmp_path / "envs"
    save_environment(builtin_environment("demo"), envs)  # a run takes seconds: long enough to catch
    out = tmp_path / "terminated"
    cmd = [sys.executable, "-m", "mapcomplete", "-q", "dataset", "build", "--envs", str(envs),
           "--runs-per-env", "2", "--out", str(out), "--workers", "2", "--seed", "5"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    parent = psutil.Process(proc.pid)
    deadline = time.monotonic() + 120.0
    workers: list[Any] = []
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            workers = [c for c in parent.children(recursive=True) if "spawn_main" in " ".join(c.cmdline())]
            if len(workers) >= 2:
                break
            time.sleep(0.05)
        assert len(workers) >= 2, "the build did not start its worker processes"
        time.sleep(1.0)  # the workers are inside their first run now
        proc.terminate()  # SIGTERM, as `kill PID` or a job scheduler sends it
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    gone, alive = psutil.wait_procs(workers, timeout=2.0)
    for p in alive:
        p.kill()
    assert not alive, f"worker processes outlived the build: {[p.pid for p in alive]}"
    assert proc.returncode != 0
    assert not (out / "manifest.csv").exists()


def test_idle_snapshots_fill_the_wait_between_the_end_of_exploration_and_T(
    reference: Path, envs_dir: Path, tmp_path: Path
) -> None:
    out = tmp_path / "idle"
    _build(envs_dir, out, idle_snapshots=True)
    assert read_metadata(out)["params"]["idle_snapshots"] is True
    assert "idle_snapshots" not in read_metadata(reference)["params"]  # old builds keep their parameters
    n_idle_runs = 0
    for f_idle, f_ref in zip(_run_files(out), _run_files(reference)):
        ri, rr = read_run(f_idle), read_run(f_ref)
        t_end = ri.extra["summary"]["T_frontiers_s"]
        assert ri.T_s == rr.T_s and ri.seed == rr.seed
        # every snapshot of the plain build is there, at the same time, with the same map
        common = [int(np.flatnonzero(ri.times_s == t)[0]) for t in rr.times_s]
        np.testing.assert_array_equal(ri.cells[common], rr.cells)
        extra = sorted(set(range(ri.n_snapshots)) - set(common))
        if t_end is None or t_end >= ri.T_s - EVERY_S:
            assert not extra
            continue
        n_idle_runs += 1
        # the added maps are the protocol ticks of the idle period: copies of the final map
        assert extra, f"{f_idle}: no idle snapshot although exploration ended at {t_end} s < T = {ri.T_s} s"
        ticks = ri.times_s[extra]
        assert np.all(ticks > t_end) and np.all(ticks < ri.T_s)
        np.testing.assert_allclose(ticks / EVERY_S, np.round(ticks / EVERY_S))
        for i in extra:
            np.testing.assert_array_equal(ri.cells[i], ri.cells[-1])
        assert np.all(np.diff(ri.times_s) > 0)
    assert n_idle_runs >= 1


def test_runs_of_the_largest_buildings_are_built_first(envs_dir: Path, tmp_path: Path, reference: Path) -> None:
    from mapcomplete.envs import load_environment

    area = {p.stem: load_environment(p).free_area_m2 for p in sorted(envs_dir.glob("*.yaml"))}
    assert len(set(area.values())) == 3  # three different sizes
    done: list[Any] = []
    _build(envs_dir, tmp_path / "d", on_run_done=done.append)
    order = [o.env for o in done]
    assert order == sorted(order, key=lambda e: -area[e]) and len(order) == 3 * RUNS
    assert all(o.cpu_time_s > 0 and not o.skipped for o in done)
    _same_run_files(reference, tmp_path / "d")  # the order changes nothing
    again: list[Any] = []
    _build(envs_dir, tmp_path / "d", on_run_done=again.append)
    assert again == []  # everything was there: nothing to hand out


def test_stored_runs_equal_the_full_runs_cut_at_T(reference: Path, envs_dir: Path, tmp_path: Path) -> None:
    """Runs are simulated only up to where the baseline fires; the kept maps are those of the
    whole run (snapshots at the baseline's check period) cut at T."""
    from mapcomplete.dataset.build import _select_snapshots
    from mapcomplete.sim import run_exploration

    # the reference build, and one whose baseline fires at its first check, long before the end
    early_cfg = {**SIM_CONFIG, "baseline": {**SIM_CONFIG["baseline"], "window_s": 10.0, "threshold": 1e12}}
    _build(envs_dir, tmp_path / "early", sim_config=early_cfg, runs_per_env=1, max_attempts=1)
    cut = 0
    for data, sim_cfg, runs in ((reference, SIM_CONFIG, RUNS), (tmp_path / "early", early_cfg, 1)):
        cfg = SimConfig.from_dict({**sim_cfg, "max_time_s": MAX_TIME_S})
        store = DatasetStore(data)
        for env_name in ("env_a", "env_b", "env_c"):
            env = load_environment(envs_dir / f"{env_name}.yaml")
            r0, r1, c0, c1 = env.grid.known_bbox()  # type: ignore[misc]
            for k in range(runs):
                rec = store.run(f"runs/{env_name}/run_{k:03d}.npz")
                full = run_exploration(env, cfg, seed=rec.seed, snapshot_every_s=cfg.baseline.check_every_s)
                s = full.summary
                T = s["T_baseline_s"] if s["T_baseline_s"] is not None else s["sim_time_s"]
                cut += int(T < s["sim_time_s"])
                assert rec.T_s == T
                kept = _select_snapshots(full.snapshots, every_s=EVERY_S, T_s=T)
                assert rec.times_s.tolist() == [x.time_s for x in kept]
                assert np.array_equal(rec.cells, np.stack([x.grid.cells[r0:r1, c0:c1] for x in kept]))
    assert cut >= 3  # the early build's runs were cut at T


def test_the_exit_code_of_a_dead_worker_is_read_again_while_another_thread_reaps_it() -> None:
    """The pool's management thread and the error message both wait for the dead worker; the
    loser of that ``waitpid`` race reads ``None`` for a moment (seen in CI: the SIGKILLed worker
    looked alive and the message named the wrong run). The code is read until it shows."""
    from mapcomplete.dataset.backends import _exit_code

    class Reaped:
        def __init__(self, reads_before: int, code: int | None) -> None:
            self.reads, self.reads_before, self.code = 0, reads_before, code

        @property
        def exitcode(self) -> int | None:
            self.reads += 1
            return self.code if self.reads > self.reads_before else None

    late = Reaped(3, -9)
    assert _exit_code(late) == -9 and late.reads == 4
    alive = Reaped(10**9, None)
    assert _exit_code(alive, timeout_s=0.05) is None and alive.reads >= 2


def test_random_starts_are_drawn_per_run_from_its_seed_and_recorded(
    reference: Path, envs_dir: Path, tmp_path: Path
) -> None:
    """``start="random"``: each run starts at a pose drawn from its own seed among the reachable
    robot centres; the pose is in the run file, the mode in the parameters, and the same seed
    draws the same poses (the default build keeps the environments' starts and its parameters)."""
    out = tmp_path / "rand"
    _build(envs_dir, out, start="random")
    assert read_metadata(out)["params"]["start"] == "random"
    assert "start" not in read_metadata(reference)["params"]
    poses = []
    for f in _run_files(out):
        run = read_run(f)
        env = load_environment(envs_dir / f"{run.env}.yaml")
        x, y, _ = run.extra["start"]
        assert run.extra["start_mode"] == "random"
        assert (x, y) != (env.start.x, env.start.y)
        r, c = (int(v) for v in env.grid.world_to_cell(x, y))
        assert env.grid.cells[r, c] == int(Cell.FREE)
        np.testing.assert_allclose(run.poses[0, :2], (x, y), atol=0.5)  # the first map is taken there
        poses.append((x, y))
    assert len(set(poses)) == len(poses)  # one pose per run
    for f in _run_files(reference):
        assert "start" not in read_run(f).extra
    again = tmp_path / "rand2"
    _build(envs_dir, again, start="random")
    _same_run_files(out, again)
    with pytest.raises(DatasetError, match="start: expected one of env, random"):
        _build(envs_dir, tmp_path / "bad", start="anywhere")
