"""Build a labelled data set of partial maps from environments and simulated explorations.

``build_dataset(envs_dir, out_dir, runs_per_env=K)`` explores every environment ``K``
times with the nearest-frontier simulator, keeps the snapshots up to the baseline end
``T``, labels them against the environment's full map (:mod:`mapcomplete.dataset.labels`)
and writes one compressed run file per run, ``manifest.csv`` and ``metadata.json``
(layout: :mod:`mapcomplete.dataset.store`).

* **Parallel**: runs are spread over processes (``multiprocessing`` spawn context) or,
  with ``scheduler_address``, over a Dask distributed cluster; the per-run function is
  the same (:func:`build_run`).
* **Deterministic**: the seed of run ``k`` of environment ``E`` (and of its replacement
  attempts) is derived from ``(seed, E, k, attempt)`` only, never from execution order,
  so any schedule gives the same files.
* **Resumable**: every run file is written atomically; a restart with the same
  parameters skips the finished runs; ``build.json`` holds the parameters and a build
  with different ones into the same directory is refused.
* **Discard and replace**: a run whose baseline fired while ``A_T`` < 0.98 is discarded
  and re-run with the next attempt's seed (at most ``max_attempts`` tries); all
  discarded runs are listed in the metadata.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import logging
import math
import multiprocessing
import os
import re
import signal
import sys
import threading
import time
import zlib
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from mapcomplete._io import StreamedArray, atomic_write_json
from mapcomplete._validation import check_int_at_least, check_positive_finite
from mapcomplete._version import __version__
from mapcomplete.dataset.labels import LabelRule
from mapcomplete.dataset.splits import DEFAULT_SPLIT_FRACTIONS, split_counts, split_environments
from mapcomplete.dataset.store import (
    RUN_FORMAT_VERSION,
    RunRecord,
    RunSummary,
    manifest_rows,
    read_run_summary,
    run_path,
    write_manifest,
    write_metadata,
    write_run,
)
from mapcomplete.envs import Environment, list_environments, load_environment
from mapcomplete.errors import DatasetError, MapCompleteError

__all__ = [
    "PROTOCOLS",
    "DEFAULT_SNAPSHOT_EVERY_S",
    "MIN_FINAL_AREA_FRACTION",
    "DEFAULT_MAX_ATTEMPTS",
    "BuildReport",
    "RunTask",
    "RunOutcome",
    "run_seed",
    "crop_window",
    "build_run",
    "build_dataset",
]

log = logging.getLogger(__name__)

Protocol = Literal["batch", "online"]
PROTOCOLS: tuple[str, ...] = ("batch", "online")
#: Seconds between snapshots per protocol (reference: 10 min batch, 30 s online).
DEFAULT_SNAPSHOT_EVERY_S: dict[str, float] = {"batch": 600.0, "online": 30.0}
#: A run whose baseline fired below this A_T is discarded and replaced.
MIN_FINAL_AREA_FRACTION = 0.98
#: Tries per run (the first one and its replacements).
DEFAULT_MAX_ATTEMPTS = 5
DATASET_FORMAT = "mapcomplete-dataset"
_BUILD_FILE = "build.json"
_TIME_TOL_S = 1e-6
#: Keys of the simulator's summary that differ between two identical runs (timings).
_NONDETERMINISTIC_KEYS = re.compile(r"(^|_)wall(_|$)|speedup|elapsed|timestamp|hostname|(^|_)pid$")


# ------------------------------------------------------------------------ helpers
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


def _file_sha256(paths: Iterable[Path]) -> str:
    h = hashlib.sha256()
    for p in paths:
        h.update(p.name.encode("utf-8"))
        h.update(p.read_bytes())
    return h.hexdigest()


def _env_files(yaml_path: Path) -> list[Path]:
    files = [yaml_path, yaml_path.with_suffix(".json")]
    try:
        import yaml

        image = yaml.safe_load(yaml_path.read_text(encoding="utf-8")).get("image")
    except Exception:  # noqa: BLE001 - a broken YAML is reported by load_environment
        image = None
    if isinstance(image, str):
        img = (yaml_path.parent / image).resolve()
        if img.exists():
            files.append(img)
    return files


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


@functools.lru_cache(maxsize=4)
def _load_env(path: str) -> Environment:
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
        run = run_exploration(env, config, seed=seed, snapshot_every_s=every_s, strategy=task.strategy,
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
        }
        record = RunRecord(
            env=task.env_name,
            run=task.run,
            seed=seed,
            resolution_m=res,
            origin=crop_origin,
            # written snapshot by snapshot from the packed snapshots (write_run)
            cells=StreamedArray((len(snaps), r1 - r0, c1 - c0), np.uint8, _window_frames(snaps, (r0, r1, c0, c1))),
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


# -------------------------------------------------------------------- the build
@dataclass
class BuildReport:
    """Figures of one call of :func:`build_dataset`."""

    out_dir: str
    n_envs: int
    n_runs: int
    n_runs_built: int
    n_runs_resumed: int
    n_snapshots: int
    n_explored: int
    n_not_explored: int
    n_discarded: int
    n_rejected: int
    snapshots_per_split: dict[str, int]
    wall_time_s: float
    runs_per_s: float
    snapshots_per_s: float
    workers: int
    executor: str

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _check_protocol(protocol: str) -> str:
    if protocol not in PROTOCOLS:
        raise DatasetError(f"protocol: expected one of {', '.join(PROTOCOLS)}, got {protocol!r}")
    return protocol


def _sim_config_dict(sim_config: Any, max_time_s: float | None) -> dict[str, Any]:
    from mapcomplete.sim import SimConfig

    if sim_config is None:
        cfg = SimConfig()
    elif isinstance(sim_config, SimConfig):
        cfg = sim_config
    elif isinstance(sim_config, dict):
        cfg = SimConfig.from_dict(sim_config)
    else:
        raise DatasetError(f"sim_config: expected a SimConfig, a dict or None, got {type(sim_config).__name__}")
    if max_time_s is not None:
        cfg = cfg.replace(max_time_s=check_positive_finite("max_time_s", max_time_s, exc=DatasetError))
    return _plain(cfg.to_dict())  # type: ignore[no-any-return]


def _versions(envs: Sequence[Environment]) -> dict[str, Any]:
    from importlib import metadata

    import mapcomplete.sim as sim

    libs = {}
    for lib in ("numpy", "scipy", "scikit-learn", "numba"):
        try:
            libs[lib] = metadata.version(lib)
        except metadata.PackageNotFoundError:
            libs[lib] = None
    gen = sorted({str(e.metadata.get("generator_version")) for e in envs if "generator_version" in e.metadata})
    return {
        "mapcomplete": __version__,
        "simulator": str(getattr(sim, "SIM_VERSION", getattr(sim, "__version__", __version__))),
        "generator": gen,
        "run_file_format": RUN_FORMAT_VERSION,
        "libraries": libs,
    }


def _params_diff(old: dict[str, Any], new: dict[str, Any], prefix: str = "") -> list[str]:
    out: list[str] = []
    for k in sorted(set(old) | set(new)):
        a, b = old.get(k, "<missing>"), new.get(k, "<missing>")
        if isinstance(a, dict) and isinstance(b, dict):
            out.extend(_params_diff(a, b, f"{prefix}{k}."))
        elif a != b:
            out.append(f"{prefix}{k}: stored {_short(a)}, requested {_short(b)}")
    return out


def _short(v: Any) -> str:
    s = repr(v)
    return s if len(s) <= 80 else s[:77] + "..."


def _prepare_out_dir(out: Path, params: dict[str, Any]) -> None:
    """Create ``out`` or check that it holds a build with the same parameters."""
    build_file = out / _BUILD_FILE
    if out.exists() and not out.is_dir():
        raise DatasetError(f"{out}: exists and is not a directory")
    if build_file.exists():
        import json

        try:
            stored = json.loads(build_file.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise DatasetError(f"{build_file}: cannot read the stored build parameters: {exc}") from None
        old = stored.get("params") if isinstance(stored, dict) else None
        if not isinstance(old, dict):
            raise DatasetError(f"{build_file}: no 'params' object; not a data set build directory")
        diff = _params_diff(old, params)
        if diff:
            raise DatasetError(
                f"{out}: holds a data set built with other parameters ({'; '.join(diff[:6])}"
                f"{'; ...' if len(diff) > 6 else ''}); use another --out directory or delete this one"
            )
        return
    if out.is_dir() and any(out.iterdir()):
        raise DatasetError(f"{out}: directory is not empty and holds no {_BUILD_FILE}; refusing to build into it")
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(build_file, {"format": DATASET_FORMAT, "params": params})


def _remove_stale_temp_files(out: Path) -> None:
    runs = out / "runs"
    if not runs.is_dir():
        return
    for tmp in runs.glob("*/.run_*.npz.*.tmp"):
        with contextlib.suppress(OSError):
            tmp.unlink()


@contextlib.contextmanager
def _single_threaded_children() -> Iterator[None]:
    """Child processes get one BLAS/numba thread each (the parallelism is over runs)."""
    keys = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")
    saved = {k: os.environ.get(k) for k in keys}
    for k in keys:
        os.environ.setdefault(k, "1")
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


@contextlib.contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """Turn SIGTERM into KeyboardInterrupt while the pool runs, so that ``kill PID`` of the
    build also stops its worker processes instead of orphaning them (``kill -9`` cannot be
    caught; the workers then end when their current run does, and the build resumes)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt(f"signal {signum}")

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _run_local(tasks: Sequence[RunTask], workers: int) -> Iterator[RunOutcome]:
    if workers <= 1 or len(tasks) <= 1:
        for t in tasks:
            yield build_run(t)
        return
    ctx = multiprocessing.get_context("spawn")
    with _single_threaded_children():
        pool = ctx.Pool(processes=min(workers, len(tasks)))
    with _sigterm_as_interrupt():
        try:
            yield from pool.imap_unordered(build_run, tasks, chunksize=1)
            pool.close()
        finally:
            pool.terminate()
            pool.join()


def _task_key(task: RunTask) -> str:
    """The Dask key of a run: readable, and unique to the task (output directory and every
    parameter included). Keys are shared by all clients of a scheduler: with ``ENV-RUN`` alone,
    a second build of the same environments into another directory, submitted while the first
    one's futures were held, got the first build's results and never wrote its own files."""
    import json

    token = hashlib.sha256(json.dumps(asdict(task), sort_keys=True, default=str).encode()).hexdigest()[:16]
    return f"mapcomplete-run-{task.env_name}-{task.run}-{token}"


def _run_dask(tasks: Sequence[RunTask], address: str) -> Iterator[RunOutcome]:
    """Map :func:`build_run` over a Dask cluster, in the order given (the scheduler runs the
    earlier submissions first). A worker lost in the middle of a run (killed, out of memory,
    its machine gone) costs nothing but time: the scheduler gives its runs to other workers
    (``build_run`` is idempotent and writes atomically), each future is yielded once. A run
    whose workers died ``distributed.scheduler.allowed-failures`` times (3) stops the build
    with a :class:`DatasetError` naming it; run the build again to resume."""
    try:
        from dask.distributed import Client, as_completed
        from distributed import KilledWorker
    except ImportError:
        raise DatasetError(
            "scheduler_address: dask.distributed is not installed (pip install 'mapcomplete[dask]')"
        ) from None
    try:
        client = Client(address, timeout="30s")
    except (OSError, TimeoutError) as exc:
        raise DatasetError(f"scheduler_address: cannot connect to the Dask scheduler at {address}: {exc}") from None
    try:
        by_key = {_task_key(t): t for t in tasks}
        futures = client.map(build_run, list(by_key.values()), pure=False, key=list(by_key))
        for fut in as_completed(futures):
            try:
                outcome = fut.result()
            except KilledWorker as exc:
                t = by_key[fut.key]
                raise DatasetError(
                    f"environment {t.env_name} run {t.run}: every Dask worker that took it died ({exc}); "
                    f"out of memory? Run the build again to resume"
                ) from None
            yield outcome
    finally:
        client.close()


def _finalize(
    out: Path,
    params: dict[str, Any],
    envs: Sequence[Environment],
    splits: dict[str, str],
    versions: dict[str, Any],
    envs_dir: str,
) -> dict[str, Any]:
    rows = []
    discarded: list[dict[str, Any]] = []
    rejected: list[dict[str, Any]] = []
    runs_per_env: dict[str, int] = {}
    seeds: dict[str, list[int]] = {}
    for env in envs:
        runs_per_env[env.name] = 0
        seeds[env.name] = []
        for k in range(params["runs_per_env"]):
            summ: RunSummary = read_run_summary(out / run_path(env.name, k))
            for d in summ.extra.get("discarded", []):
                discarded.append({"env": env.name, "run": k, **d})
            if summ.extra.get("rejected", False):
                rejected.append({"env": env.name, "run": k, "seed": summ.seed, "A_T": summ.extra.get("A_T")})
                continue
            runs_per_env[env.name] += 1
            seeds[env.name].append(summ.seed)
            rows.extend(manifest_rows(summ, split=splits[env.name]))
    write_manifest(out, rows)
    per_split: dict[str, dict[str, int]] = {}
    for r in rows:
        c = per_split.setdefault(r.split, {"explored": 0, "not-explored": 0})
        c[r.label] += 1
    metadata: dict[str, Any] = {
        "format": DATASET_FORMAT,
        "params": params,
        "label_rule": params["label_rule"],
        "versions": versions,
        "envs_dir": envs_dir,
        "splits": splits,
        "split_counts": (
            {k: sum(1 for v in splits.values() if v == k) for k in ("train", "val", "test")}
            if "env_splits" in params
            else dict(zip(("train", "val", "test"), split_counts(len(envs), params["split_fractions"])))
        ),
        "counts": {
            "environments": len(envs),
            "runs": sum(runs_per_env.values()),
            "snapshots": len(rows),
            "explored": sum(1 for r in rows if r.explored),
            "not_explored": sum(1 for r in rows if not r.explored),
            "per_split": per_split,
            "discarded_runs": len(discarded) + len(rejected),
            "rejected_runs": len(rejected),
        },
        "runs_per_env": runs_per_env,
        "seeds": {
            "base_seed": params["seed"],
            "derivation": "numpy SeedSequence([seed, crc32(env name), run, attempt]), first 64-bit word >> 1",
            "runs": seeds,
        },
        "discarded_runs": discarded,
        "rejected_runs": rejected,
        "manifest": "manifest.csv",
    }
    write_metadata(out, metadata)
    return metadata


def build_dataset(
    envs_dir: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    *,
    runs_per_env: int,
    protocol: Protocol = "batch",
    snapshot_every_s: float | None = None,
    workers: int | None = None,
    seed: int = 0,
    sim_config: Any = None,
    max_time_s: float | None = None,
    label_rule: LabelRule | None = None,
    split_fractions: Sequence[float] = DEFAULT_SPLIT_FRACTIONS,
    strategy: str = "nearest",
    max_attempts: int = DEFAULT_MAX_ATTEMPTS,
    scheduler_address: str | None = None,
    progress: bool = True,
    on_run_done: Callable[[RunOutcome], None] | None = None,
    idle_snapshots: bool = False,
    env_splits: dict[str, str] | None = None,
) -> BuildReport:
    """Build (or finish building) a data set in ``out_dir`` from the environments in ``envs_dir``.

    Args:
        envs_dir: directory of environments (``NAME.yaml`` + ``NAME.pgm`` + ``NAME.json``).
        out_dir: the data set directory; created, or resumed when it holds a build with the
            same parameters.
        runs_per_env: exploration runs kept per environment.
        protocol: ``"batch"`` (snapshots every 600 s) or ``"online"`` (every 30 s).
        snapshot_every_s: override the protocol's snapshot period, seconds.
        workers: processes (default: all CPUs of this machine); ignored with a scheduler.
        seed: base seed; run seeds derive from ``(seed, env, run, attempt)``.
        sim_config: :class:`mapcomplete.sim.SimConfig` or its dict (default: ``SimConfig()``).
        max_time_s: override ``sim_config.max_time_s``, seconds of simulated time.
        label_rule: labelling parameters (default :class:`LabelRule`).
        split_fractions: train/val/test fractions of the environments.
        strategy: frontier strategy of the simulator.
        max_attempts: tries per run when the baseline fires too early (A_T < 0.98).
        scheduler_address: a Dask scheduler address (``tcp://host:8786``); runs go there.
        progress: tqdm progress bar on stderr.
        on_run_done: called in this process after each run finishes (for tests and tools).
        idle_snapshots: also keep the protocol's snapshots between the end of exploration and
            ``T`` (copies of the final map: the robot is idle while the baseline waits), for
            evaluating criteria that fire there. Recorded in the parameters only when set.
        env_splits: a fixed split (``"train"``, ``"val"`` or ``"test"``) for every environment,
            by name, instead of the seeded random one (e.g. the real-building split by
            building); ``split_fractions`` is then unused. Recorded in the parameters only when set.
    """
    envs_path = Path(envs_dir)
    out = Path(out_dir)
    _check_protocol(protocol)
    n_runs = check_int_at_least("runs_per_env", runs_per_env, 1, exc=DatasetError)
    attempts = check_int_at_least("max_attempts", max_attempts, 1, exc=DatasetError)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise DatasetError(f"seed: expected an integer >= 0, got {seed!r}")
    every_s = (
        DEFAULT_SNAPSHOT_EVERY_S[protocol]
        if snapshot_every_s is None
        else check_positive_finite("snapshot_every_s", snapshot_every_s, exc=DatasetError)
    )
    if workers is None:
        n_workers = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    else:
        n_workers = check_int_at_least("workers", workers, 1, exc=DatasetError)
    rule = label_rule if label_rule is not None else LabelRule()
    if not isinstance(rule, LabelRule):
        raise DatasetError(f"label_rule: expected a LabelRule, got {type(rule).__name__}")
    try:
        cfg = _sim_config_dict(sim_config, max_time_s)
        env_files = list_environments(envs_path)
        envs = [load_environment(p) for p in env_files]
    except DatasetError:
        raise
    except MapCompleteError as exc:
        raise DatasetError(f"{envs_path}: {exc}") from None
    names = [e.name for e in envs]
    if len(set(names)) != len(names):
        raise DatasetError(f"{envs_path}: several environments share a name: {sorted(names)}")
    if env_splits is None:
        splits = split_environments(names, fractions=split_fractions, seed=int(seed))
    else:
        if not isinstance(env_splits, dict):
            raise DatasetError(f"env_splits: expected a mapping of environment name to split, got "
                               f"{type(env_splits).__name__}")
        missing = sorted(set(names) - set(env_splits))
        if missing:
            raise DatasetError(f"env_splits: no split for environment(s) {', '.join(missing[:5])}"
                               f"{', ...' if len(missing) > 5 else ''}")
        bad = sorted({str(v) for v in env_splits.values() if v not in ("train", "val", "test")})
        if bad:
            raise DatasetError(f"env_splits: unknown split(s) {', '.join(bad)}; expected train, val or test")
        splits = {n: str(env_splits[n]) for n in names}
    params: dict[str, Any] = {
        "protocol": protocol,
        "snapshot_every_s": every_s,
        "runs_per_env": n_runs,
        "seed": int(seed),
        "strategy": strategy,
        "sim_config": cfg,
        "label_rule": rule.to_dict(),
        "split_fractions": [float(f) for f in split_fractions],
        "max_attempts": attempts,
        "min_final_area_fraction": MIN_FINAL_AREA_FRACTION,
        **({"idle_snapshots": True} if idle_snapshots else {}),
        **({"env_splits": dict(sorted(splits.items()))} if env_splits is not None else {}),
        "environments": {
            e.name: {"file": p.name, "sha256": _file_sha256(_env_files(p))} for e, p in zip(envs, env_files)
        },
    }
    versions = _versions(envs)
    params["versions"] = {"mapcomplete": versions["mapcomplete"], "simulator": versions["simulator"],
                          "run_file_format": versions["run_file_format"]}
    _prepare_out_dir(out, params)
    _remove_stale_temp_files(out)

    tasks = [
        RunTask(
            out_dir=str(out),
            env_path=str(p),
            env_name=e.name,
            run=k,
            seed=int(seed),
            snapshot_every_s=every_s,
            sim_config=cfg,
            label_rule=rule.to_dict(),
            strategy=strategy,
            max_attempts=attempts,
            idle_snapshots=bool(idle_snapshots),
        )
        for e, p in zip(envs, env_files)
        for k in range(n_runs)
    ]
    t0 = time.perf_counter()
    done = [o for o in (_existing_outcome(t) for t in tasks) if o is not None]
    done_keys = {(o.env, o.run) for o in done}
    # largest buildings first (their runs take longest): the last runs to finish are then short
    # ones and no worker idles for long at the end; the results do not depend on the order
    area = {e.name: e.free_area_m2 for e in envs}
    todo = sorted((t for t in tasks if (t.env_name, t.run) not in done_keys), key=lambda t: -area[t.env_name])
    n_snapshots = sum(o.n_snapshots for o in done)
    n_built = 0
    from tqdm import tqdm

    bar = tqdm(
        total=len(tasks), initial=len(done), unit="run", desc="dataset build", file=sys.stderr,
        disable=not progress, dynamic_ncols=True, smoothing=0.1,
    )
    executor = f"dask:{scheduler_address}" if scheduler_address else ("serial" if n_workers <= 1 else "processes")
    try:
        if todo:
            outcomes = _run_dask(todo, scheduler_address) if scheduler_address else _run_local(todo, n_workers)
            for o in outcomes:
                # every run of ``todo`` was missing when the build started, so it was built now,
                # even when the outcome says "skipped": a Dask worker lost after writing its run
                # file, and the rescheduled task found the file
                n_built += 1
                n_snapshots += o.n_snapshots
                bar.update(1)
                bar.set_postfix(snapshots=n_snapshots, refresh=False)
                if on_run_done is not None:
                    on_run_done(o)
    finally:
        bar.close()
    # the partial file of a run whose worker was lost while writing it (the run itself was
    # written again by the worker it was rescheduled to)
    _remove_stale_temp_files(out)
    meta = _finalize(out, params, envs, splits, versions, str(envs_path))
    wall = time.perf_counter() - t0
    counts = meta["counts"]
    return BuildReport(
        out_dir=str(out),
        n_envs=len(envs),
        n_runs=len(tasks),
        n_runs_built=n_built,
        n_runs_resumed=len(done),
        n_snapshots=int(counts["snapshots"]),
        n_explored=int(counts["explored"]),
        n_not_explored=int(counts["not_explored"]),
        n_discarded=int(counts["discarded_runs"]),
        n_rejected=int(counts["rejected_runs"]),
        snapshots_per_split={s: sum(c.values()) for s, c in counts["per_split"].items()},
        wall_time_s=wall,
        runs_per_s=n_built / wall if wall > 0 else 0.0,
        snapshots_per_s=(n_snapshots - sum(o.n_snapshots for o in done)) / wall if wall > 0 else 0.0,
        workers=1 if scheduler_address else min(n_workers, max(1, len(todo))),
        executor=executor,
    )

