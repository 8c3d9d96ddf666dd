"""The data-set build on a real Dask cluster: a scheduler and two workers as separate processes
talking TCP on 127.0.0.1, the build started with ``mapcomplete dataset build --scheduler``.

It must give the files of a local build (sha256 of every array, the manifest and the
metadata), also when a worker is killed (SIGKILL) in the middle of a run: the scheduler gives
the lost runs to the other worker, and nothing is lost, duplicated or left behind.
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from mapcomplete.dataset.build import build_dataset
from mapcomplete.dataset.store import read_metadata, read_run
from mapcomplete.envs import builtin_environment, save_environment
from test_dataset_build import EVERY_S, SIM_CONFIG, _rooms

distributed = pytest.importorskip("distributed")

RUNS = 4
MAX_TIME_S = 400.0  # a run of the demo building then takes about half a second
SEED = 5
START_TIMEOUT_S = 120.0  # a worker's first run may compile the simulator's kernels (cold cache)
BUILD_TIMEOUT_S = 240.0


@pytest.fixture(scope="module")
def envs_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("dask_envs")
    save_environment(builtin_environment("demo"), d)  # runs long enough to be caught in the middle
    save_environment(_rooms("env_a", 5, 2.0, 2.0), d)
    return d


@pytest.fixture(scope="module")
def local_build(envs_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("dask_ref") / "local"
    report = build_dataset(envs_dir, out, runs_per_env=RUNS, protocol="online", snapshot_every_s=EVERY_S,
                           workers=1, seed=SEED, max_time_s=MAX_TIME_S, sim_config=SIM_CONFIG, progress=False)
    assert report.n_runs == report.n_runs_built == 2 * RUNS
    return out


def digests(data: Path) -> dict[str, str]:
    """sha256 of the manifest, the metadata and every array (and the rest) of every run file."""
    out = {"manifest.csv": hashlib.sha256((data / "manifest.csv").read_bytes()).hexdigest(),
           "metadata.json": hashlib.sha256(json.dumps(read_metadata(data), sort_keys=True).encode()).hexdigest()}
    for path in sorted((data / "runs").glob("*/run_*.npz")):
        run = read_run(path)
        rel = path.relative_to(data).as_posix()
        for name in ("cells", "times_s", "poses", "distance_m", "n_frontiers", "area_fraction",
                     "largest_cluster_m2", "explored"):
            a = np.ascontiguousarray(getattr(run, name))
            out[f"{rel}:{name}"] = hashlib.sha256(f"{a.dtype}{a.shape}".encode() + a.tobytes()).hexdigest()
        rest = {"seed": run.seed, "T_s": run.T_s, "t_bar_s": repr(run.t_bar_s), "origin": repr(run.origin),
                "extra": run.extra}
        out[f"{rel}:rest"] = hashlib.sha256(json.dumps(rest, sort_keys=True).encode()).hexdigest()
    return out


class Cluster:
    """A scheduler and workers, each its own process (``python -m distributed.cli.*``), TCP on
    127.0.0.1, random ports; every process is ended by :meth:`close`."""

    def __init__(self, tmp: Path) -> None:
        self.tmp = tmp
        self.procs: list[subprocess.Popen[bytes]] = []
        self.logs: list[Path] = []
        self.address = ""
        self.client: Any = None

    def _spawn(self, name: str, args: list[str]) -> subprocess.Popen[bytes]:
        log = self.tmp / f"{name}.log"
        self.logs.append(log)
        with open(log, "wb") as fh:
            proc = subprocess.Popen([sys.executable, "-m", *args], stdout=fh, stderr=subprocess.STDOUT,
                                    cwd=self.tmp)
        self.procs.append(proc)
        return proc

    def start(self, n_workers: int) -> None:
        sched_file = self.tmp / "scheduler.json"
        # --idle-timeout: a scheduler orphaned by a killed test run goes away on its own
        self._spawn("scheduler", ["distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", "0",
                                  "--no-dashboard", "--scheduler-file", str(sched_file), "--idle-timeout", "300s"])
        deadline = time.monotonic() + START_TIMEOUT_S
        while time.monotonic() < deadline:
            if sched_file.exists():
                try:
                    self.address = json.loads(sched_file.read_text())["address"]
                    break
                except (ValueError, KeyError):
                    pass
            assert self.procs[0].poll() is None, self.log_tails()
            time.sleep(0.05)
        assert self.address.startswith("tcp://127.0.0.1:"), self.log_tails()
        for i in range(n_workers):
            # no nanny: the process started here is the worker, and killing it loses the worker
            self._spawn(f"worker{i}", ["distributed.cli.dask_worker", "--scheduler-file", str(sched_file),
                                       "--host", "127.0.0.1", "--nworkers", "1", "--nthreads", "1", "--no-nanny",
                                       "--no-dashboard", "--death-timeout", "60",
                                       "--local-directory", str(self.tmp / f"scratch{i}")])
        self.client = distributed.Client(self.address, timeout="30s")
        self.client.wait_for_workers(n_workers, timeout=START_TIMEOUT_S)

    def workers(self) -> set[str]:
        """The addresses of the workers the scheduler knows."""
        return set(self.client.scheduler_info(n_workers=-1)["workers"])

    def worker_pids(self) -> dict[str, int]:
        """Worker address -> process id (each worker asked)."""
        pids: dict[str, int] = self.client.run(os.getpid)
        assert set(pids.values()) <= {p.pid for p in self.procs}
        return pids

    def log_tails(self) -> str:
        return "\n".join(f"--- {p.name}\n{p.read_text(errors='replace')[-3000:]}" for p in self.logs if p.exists())

    def close(self) -> None:
        if self.client is not None:
            try:
                self.client.shutdown()  # scheduler and workers end themselves
            except Exception:  # noqa: BLE001 - whatever happened, the processes are ended below
                self.client.close()
        for p in self.procs:
            try:
                p.wait(timeout=5)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


@pytest.fixture
def cluster(tmp_path: Path) -> Iterator[Cluster]:
    c = Cluster(tmp_path)
    try:
        c.start(n_workers=2)
        yield c
    finally:
        c.close()


def _start_build(envs: Path, out: Path, address: str, tmp: Path) -> tuple[subprocess.Popen[bytes], Path]:
    sim_config = tmp / "sim.json"
    sim_config.write_text(json.dumps(SIM_CONFIG))
    cmd = [sys.executable, "-m", "mapcomplete", "-q", "dataset", "build", "--envs", str(envs),
           "--runs-per-env", str(RUNS), "--out", str(out), "--protocol", "online", "--snapshot-every", str(EVERY_S),
           "--seed", str(SEED), "--max-time", str(MAX_TIME_S), "--sim-config", str(sim_config),
           "--scheduler", address, "--json"]
    log = tmp / "build.stderr"
    with open(log, "wb") as err:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=err)
    return proc, log


def _finish_build(proc: subprocess.Popen[bytes], log: Path, cluster: Cluster) -> dict[str, Any]:
    try:
        stdout, _ = proc.communicate(timeout=BUILD_TIMEOUT_S)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, log.read_text(errors="replace") + cluster.log_tails()
    report: dict[str, Any] = json.loads(stdout)
    return report


def test_a_build_on_a_tcp_cluster_of_two_worker_processes_equals_the_local_build(
        envs_dir: Path, local_build: Path, cluster: Cluster, tmp_path: Path) -> None:
    out = tmp_path / "dask"
    proc, log = _start_build(envs_dir, out, cluster.address, tmp_path)
    busy: set[str] = set()  # workers seen with runs assigned
    try:
        while proc.poll() is None:
            busy.update(a for a, keys in cluster.client.processing().items() if keys)
            time.sleep(0.02)
    finally:
        report = _finish_build(proc, log, cluster)
    assert report["executor"] == f"dask:{cluster.address}"
    assert report["n_runs"] == report["n_runs_built"] == 2 * RUNS
    assert busy == cluster.workers() and len(busy) == 2, "both workers should have taken runs"
    assert digests(out) == digests(local_build)
    assert not list(out.rglob("*.tmp"))


def test_a_worker_killed_in_the_middle_of_a_run_loses_nothing(
        envs_dir: Path, local_build: Path, cluster: Cluster, tmp_path: Path) -> None:
    out = tmp_path / "dask_killed"
    pids = cluster.worker_pids()
    proc, log = _start_build(envs_dir, out, cluster.address, tmp_path)
    victim: tuple[str, str] | None = None
    try:
        deadline = time.monotonic() + BUILD_TIMEOUT_S
        # wait until some run is written (the build is under way) and a worker is in the middle
        # of a demo run whose file does not exist yet, then kill that worker
        while victim is None and proc.poll() is None and time.monotonic() < deadline:
            if list((out / "runs").glob("*/run_*.npz")):
                for addr, keys in cluster.client.processing().items():
                    for key in keys:
                        # keys: mapcomplete-run-ENV-RUN-TOKEN
                        env, run = str(key).split("-")[2], int(str(key).split("-")[3])
                        if env == "demo" and not (out / "runs" / env / f"run_{run:03d}.npz").exists():
                            victim = (addr, str(key))
                            break
                    if victim:
                        break
            if victim is None:
                time.sleep(0.01)
        assert victim is not None, "the build ended before a worker could be caught in the middle of a run"
        os.kill(pids[victim[0]], signal.SIGKILL)
    finally:
        report = _finish_build(proc, log, cluster)
    assert cluster.workers() == set(pids) - {victim[0]}  # the scheduler lost that worker
    assert report["n_runs"] == report["n_runs_built"] == 2 * RUNS
    assert digests(out) == digests(local_build)
    assert not list(out.rglob("*.tmp"))


def test_two_builds_of_the_same_environments_on_one_cluster_keep_their_own_runs(
        envs_dir: Path, local_build: Path, tmp_path: Path) -> None:
    """Dask keys are shared by every client of a scheduler: a second build of the same
    environments (into another directory) submitted while the first one holds its futures
    must run its own tasks, not receive the first build's results."""
    second: dict[str, Any] = {}
    kw: dict[str, Any] = {"runs_per_env": RUNS, "protocol": "online", "snapshot_every_s": EVERY_S, "seed": SEED,
                          "max_time_s": MAX_TIME_S, "sim_config": SIM_CONFIG, "progress": False}
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as lc:

        def start_the_second_build(outcome: Any) -> None:
            if not second:  # the first build's futures are all held now
                second["report"] = build_dataset(envs_dir, tmp_path / "second", scheduler_address=lc.scheduler_address,
                                                 **kw)

        first = build_dataset(envs_dir, tmp_path / "first", scheduler_address=lc.scheduler_address,
                              on_run_done=start_the_second_build, **kw)
    assert first.n_runs_built == second["report"].n_runs_built == 2 * RUNS
    assert digests(tmp_path / "first") == digests(local_build) == digests(tmp_path / "second")
