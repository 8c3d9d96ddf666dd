"""One run of a data set build: simulate, select the protocol's snapshots, label, write.

:func:`build_run` is what every worker executes (a local process, a Dask worker, or the
building process itself): given a :class:`RunTask` of plain values it explores the environment
with the run's seed (and replacement seeds while the baseline fires too early), labels the
snapshots against the full map and writes the run file atomically. It is idempotent: a run
whose file exists is not built again, which is what makes a build resumable and a lost worker
harmless. The schedulers are in :mod:`mapcomplete.dataset.backends`, the build directory's
book-keeping in :mod:`mapcomplete.dataset.resume`, the whole build in
:mod:`mapcomplete.dataset.build`.
"""

from __future__ import annotations

import dataclasses
import functools
import logging
import math
import os
import re
import signal
import time
import zlib
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mapcomplete._io import StreamedArray
from mapcomplete.dataset.labels import LabelRule
from mapcomplete.dataset.store import RunRecord, read_run_summary, run_path, write_run
from mapcomplete.envs import Environment, load_environment, sample_start
from mapcomplete.errors import DatasetError

__all__ = [
    "MIN_FINAL_AREA_FRACTION",
    "DEFAULT_MAX_ATTEMPTS",
    "KILL_RUN_ENV",
    "RunTask",
    "RunOutcome",
    "run_seed",
    "crop_window",
    "build_run",
]

log = logging.getLogger(__name__)

#: A run whose baseline fired below this A_T is discarded and replaced.
MIN_FINAL_AREA_FRACTION = 0.98
#: Tries per run (the first one and its replacements).
DEFAULT_MAX_ATTEMPTS = 5
#: Fault injection for tests: a worker whose :func:`build_run` gets the run ``ENV/RUN`` named
#: in this environment variable kills its own process (SIGKILL, as the OOM killer would).
KILL_RUN_ENV = "MAPCOMPLETE_TEST_KILL_RUN"
_TIME_TOL_S = 1e-6
#: second entry of the seed sequence that draws a ``start="random"`` attempt's start pose
_START_STREAM = 0x57A127
#: Keys of the simulator's summary that differ between two identical runs (timings).
_NONDETERMINISTIC_KEYS = re.compile(r"(^|_)wall(_|$)|speedup|elapsed|timestamp|hostname|(^|_)pid$")


def run_seed(seed: int, env_name: str, run: int, attempt: int = 0) -> int:
    """The simulator seed of ``attempt`` of run ``run`` of ``env_name`` (a 63-bit int)."""
    ss = np.random.SeedSequence([int(seed), zlib.crc32(env_name.encode("utf-8")), int(run), int(attempt)])
    return int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))


def crop_window(env: Environment) -> tuple[int, int, int, int]:
    """``(row0, row1, col0, col1)`` half-open: the extent (known cells) of the environment's map."""
    box = env.grid.known_bbox()
    if box is None:  # load_environment refuses such maps; an in-memory one may not
        raise DatasetError(f"environment {env.name}: the map has no known cell")
    return box


def _clean_summary(summary: dict[str, Any]) -> dict[str, Any]:
    """The simulator summary without timings that would make two identical builds differ."""
    out: dict[str, Any] = {}
    for k, v in summary.items():
        if _NONDETERMINISTIC_KEYS.search(str(k)):
            continue
        out[str(k)] = _plain(v)
    return out


def _plain(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, float) and not math.isfinite(v):
        return None if math.isnan(v) else ("inf" if v > 0 else "-inf")
    if isinstance(v, (str, int, float, bool)) or v is None:
        return v
    to_dict = getattr(v, "to_dict", None)
    if callable(to_dict):
        return _plain(to_dict())
    return str(v)


def _finite_or_none(v: Any) -> float | None:
    if v is None:
        return None
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def _select_snapshots(
    snaps: Sequence[Any], *, every_s: float, T_s: float, idle: bool = False
) -> list[Any]:
    """The protocol's snapshots up to ``T_s``, then the map at ``T_s`` (its time set to ``T_s``).

    The protocol's snapshot ``m`` is the first simulator snapshot at or after ``m * every_s``
    (what the simulator gives with ``snapshot_every_s=every_s``). The map at ``T`` is the
    first snapshot at or after ``T`` (the step at which the baseline recorded the map it
    fired on: a run stopped at the baseline ends there) or, when exploration ended before
    ``T``, the final map (it no longer changes).

    With ``idle``, when exploration ended before ``T`` the protocol's snapshots of the idle
    period are kept too: copies of the final map at every ``m * every_s`` up to ``T`` (the maps a
    robot standing still would save), so criteria that fire there (``frontiers``) are seen firing.
    """
    kept: list[int] = []
    next_m = 0
    for i, s in enumerate(snaps):
        if s.time_s > T_s + _TIME_TOL_S:
            break
        if s.time_s >= next_m * every_s - _TIME_TOL_S:
            kept.append(i)
            next_m = int(math.floor(s.time_s / every_s + 1e-9)) + 1
    if T_s >= snaps[-1].time_s - _TIME_TOL_S:
        at_T = len(snaps) - 1
    else:
        at_T = next(i for i, s in enumerate(snaps) if s.time_s >= T_s - _TIME_TOL_S)
    out = [snaps[i] for i in kept if i != at_T]
    if idle and at_T == len(snaps) - 1:
        final = snaps[-1]
        if kept and kept[-1] == at_T:
            out.append(final)  # the final map was a protocol snapshot: keep it at its own time
        m = next_m
        while m * every_s < T_s - _TIME_TOL_S:
            if m * every_s > final.time_s + _TIME_TOL_S:
                out.append(final.replace(time_s=float(m * every_s)))
            m += 1
    out.append(snaps[at_T].replace(time_s=float(T_s)))
    return out


def _window_frames(snaps: Sequence[Any], box: tuple[int, int, int, int]) -> Callable[[], Iterator[Any]]:
    """The cells of ``snaps`` in the window ``box``, one snapshot at a time (for :class:`StreamedArray`)."""
    r0, r1, c0, c1 = box

    def frames() -> Iterator[Any]:
        buf = np.empty((r1 - r0, c1 - c0), np.uint8)
        for s in snaps:
            yield s.cells_window(r0, r1, c0, c1, out=buf)

    return frames


# ------------------------------------------------------------------------ per run
@dataclass(frozen=True)
class RunTask:
    """Everything a worker needs to build one run (picklable, plain values)."""

    out_dir: str
    env_path: str
    env_name: str
    run: int
    seed: int
    snapshot_every_s: float
    sim_config: dict[str, Any]
    label_rule: dict[str, Any]
    strategy: str = "nearest"
    max_attempts: int = DEFAULT_MAX_ATTEMPTS
    min_final_area_fraction: float = MIN_FINAL_AREA_FRACTION
    idle_snapshots: bool = False
    #: the start pose of every attempt: the environment's (``"env"``) or drawn from the
    #: attempt's seed (``"random"``, :func:`mapcomplete.envs.sample_start`)
    start: str = "env"

    @property
    def rel_path(self) -> str:
        return run_path(self.env_name, self.run)


@dataclass(frozen=True)
class RunOutcome:
    """What a worker reports back about one run."""

    env: str
    run: int
    n_snapshots: int
    n_discarded: int
    rejected: bool
    skipped: bool  # the run file existed already
    sim_time_s: float = 0.0
    #: CPU seconds the worker spent on the run, replacement attempts included (0 when skipped;
    #: for throughput figures, never written to the data set)
    cpu_time_s: float = 0.0


def _load_env(path: str) -> Environment:
    """The environment file ``path``, read once per worker process while the file is unchanged
    (keyed by its modification time and size, so a rebuilt environment of the same name is read
    again by a long-lived worker)."""
    try:
        st = os.stat(path)
    except OSError:
        return load_environment(path)  # names the file in its error
    return _load_env_version(path, st.st_mtime_ns, st.st_size)


@functools.lru_cache(maxsize=4)
def _load_env_version(path: str, mtime_ns: int, size: int) -> Environment:
    return load_environment(path)


def _existing_outcome(task: RunTask) -> RunOutcome | None:
    path = Path(task.out_dir) / task.rel_path
    if not path.exists():
        return None
    try:
        summ = read_run_summary(path)
    except DatasetError:
        log.warning("%s: unreadable run file, building it again", path)
        return None
    return RunOutcome(
        env=task.env_name,
        run=task.run,
        n_snapshots=summ.n_snapshots,
        n_discarded=len(summ.extra.get("discarded", [])),
        rejected=bool(summ.extra.get("rejected", False)),
        skipped=True,
    )


def build_run(task: RunTask) -> RunOutcome:
    """Simulate, label and write one run (with its replacement attempts); idempotent.

    If the run file exists already it is not rebuilt. Runs in any process or Dask worker
    that can import mapcomplete and reach ``task.out_dir``.
    """
    done = _existing_outcome(task)
    if done is not None:
        return done
    if os.environ.get(KILL_RUN_ENV) == f"{task.env_name}/{task.run}":
        os.kill(os.getpid(), signal.SIGKILL)  # a test's stand-in for the OOM killer
    cpu0 = time.process_time()
    from mapcomplete.sim import SimConfig, run_exploration

    env = _load_env(task.env_path)
    if env.name != task.env_name:
        raise DatasetError(f"{task.env_path}: environment is named {env.name!r}, expected {task.env_name!r}")
    config = SimConfig.from_dict(task.sim_config)
    rule = LabelRule.from_dict(task.label_rule)
    truth = env.free_mask
    r0, r1, c0, c1 = crop_window(env)
    crop_origin = env.grid.crop(r0, r1, c0, c1).origin
    res = env.resolution_m
    discarded: list[dict[str, Any]] = []
    record: RunRecord | None = None
    sim_time_total = 0.0
    # The run stops where the baseline fires, so its last snapshot is the exact map at T and
    # the simulator only has to snapshot at the protocol's period (nothing after T is kept).
    every_s = float(task.snapshot_every_s)
    # every ground-truth free cell lies in the crop window (free cells are known cells), so the
    # labels of the window are those of the whole map
    truth_w = np.ascontiguousarray(truth[r0:r1, c0:c1])
    buf = np.empty((r1 - r0, c1 - c0), np.uint8)
    for attempt in range(task.max_attempts):
        record = None  # a replaced attempt's snapshots are not kept while the next one runs
        seed = run_seed(task.seed, task.env_name, task.run, attempt)
        run_env = env
        if task.start == "random":
            # its own stream of the attempt's seed: the simulator's draws stay those of the seed
            pose = sample_start(env, rng=np.random.default_rng([seed, _START_STREAM]),
                                robot_radius_m=config.motion.robot_radius_m)
            run_env = dataclasses.replace(env, start=pose)
        run = run_exploration(run_env, config, seed=seed, snapshot_every_s=every_s, strategy=task.strategy,
                              stop_at_baseline=True)
        summary = dict(run.summary)
        if not run.snapshots:
            raise DatasetError(f"environment {task.env_name} run {task.run} (seed {seed}): no snapshot returned")
        sim_time_s = float(summary.get("sim_time_s", run.snapshots[-1].time_s))
        sim_time_total += sim_time_s
        t_baseline = _finite_or_none(summary.get("T_baseline_s"))
        fired = t_baseline is not None
        T_s = t_baseline if fired else sim_time_s
        snaps = _select_snapshots(run.snapshots, every_s=every_s, T_s=T_s, idle=task.idle_snapshots)
        del run
        a_t = np.empty(len(snaps), np.float64)
        cluster = np.empty(len(snaps), np.float64)
        explored = np.empty(len(snaps), np.bool_)
        for i, s in enumerate(snaps):
            if s.shape != env.grid.shape:
                raise DatasetError(
                    f"environment {task.env_name}: snapshot grid shape {s.shape} differs from the "
                    f"environment map {env.grid.shape}; the simulator must map in the environment's frame"
                )
            lab = rule.label(s.cells_window(r0, r1, c0, c1, out=buf), truth_w, resolution_m=res)
            a_t[i] = lab.area_fraction
            cluster[i] = lab.largest_cluster_m2
            explored[i] = lab.explored
        a_T = float(a_t[-1])
        first = np.flatnonzero(explored)
        t_bar_s = float(snaps[int(first[0])].time_s) if first.size else math.nan
        extra: dict[str, Any] = {
            "attempt": attempt,
            "baseline_fired": fired,
            "A_T": a_T,
            "A_T_exact": True,  # kept in the run file's format; always exact since the runs stop at T
            "sim_snapshot_every_s": every_s,
            "crop": [r0, r1, c0, c1],
            "protocol_snapshot_every_s": task.snapshot_every_s,
            "summary": _clean_summary(summary),
            "discarded": list(discarded),
            "rejected": False,
            **({"start": list(run_env.start.as_tuple()), "start_mode": task.start} if task.start != "env" else {}),
        }
        record = RunRecord(
            env=task.env_name,
            run=task.run,
            seed=seed,
            resolution_m=res,
            origin=crop_origin,
            # written snapshot by snapshot from the packed snapshots (write_run)
            cells=StreamedArray((len(snaps), r1 - r0, c1 - c0), np.uint8, _window_frames(snaps, (r0, r1, c0, c1)),
                                run_length=True),
            times_s=np.array([s.time_s for s in snaps], np.float64),
            poses=np.array([s.pose.as_tuple() for s in snaps], np.float64).reshape(len(snaps), 3),
            distance_m=np.array([s.distance_m for s in snaps], np.float64),
            n_frontiers=np.array([s.n_frontiers for s in snaps], np.int64),
            area_fraction=a_t,
            largest_cluster_m2=cluster,
            explored=explored,
            T_s=float(T_s),
            t_bar_s=t_bar_s,
            extra=extra,
        )
        if fired and a_T < task.min_final_area_fraction:
            discarded.append({"attempt": attempt, "seed": seed, "T_s": float(T_s), "A_T": a_T})
            log.info("%s run %d attempt %d: baseline fired at A_T=%.3f < %.2f, replaced",
                     task.env_name, task.run, attempt, a_T, task.min_final_area_fraction)
            continue
        break
    if record is None:  # max_attempts >= 1 is checked by build_dataset
        raise DatasetError("max_attempts: expected an integer >= 1")
    if discarded and len(discarded) == task.max_attempts:
        # Every attempt stopped too early: keep the last one on disk (so a resumed build
        # does not retry forever) but flag it; it gets no manifest rows.
        record.extra["discarded"] = discarded[:-1]
        record.extra["rejected"] = True
        log.warning("%s run %d: all %d attempts stopped early (A_T < %.2f); run rejected",
                    task.env_name, task.run, task.max_attempts, task.min_final_area_fraction)
    write_run(task.out_dir, record)
    return RunOutcome(
        env=task.env_name,
        run=task.run,
        n_snapshots=record.n_snapshots,
        n_discarded=len(record.extra["discarded"]) + (1 if record.extra["rejected"] else 0),
        rejected=bool(record.extra["rejected"]),
        skipped=False,
        sim_time_s=sim_time_total,
        cpu_time_s=time.process_time() - cpu0,
    )
