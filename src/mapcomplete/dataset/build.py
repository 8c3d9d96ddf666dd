"""Build a labelled data set of partial maps from environments and simulated explorations.

``build_dataset(envs_dir, out_dir, runs_per_env=K)`` explores every environment ``K``
times with the nearest-frontier simulator, keeps the snapshots up to the baseline end
``T``, labels them against the environment's full map (:mod:`mapcomplete.dataset.labels`)
and writes one compressed run file per run, ``manifest.csv`` and ``metadata.json``
(layout: :mod:`mapcomplete.dataset.store`).

* **Parallel**: runs are spread over processes (``concurrent.futures`` process pool, spawn
  context) or, with ``scheduler_address``, over a Dask distributed cluster; the per-run
  function is the same (:func:`build_run`). A local worker that dies (OOM killer) stops the
  build with a :class:`~mapcomplete.errors.DatasetError` naming its run; a rerun resumes.
* **Deterministic**: the seed of run ``k`` of environment ``E`` (and of its replacement
  attempts) is derived from ``(seed, E, k, attempt)`` only, never from execution order,
  so any schedule gives the same files.
* **Resumable**: every run file is written atomically; a restart with the same
  parameters skips the finished runs; ``build.json`` holds the parameters and a build
  with different ones into the same directory is refused.
* **Discard and replace**: a run whose baseline fired while ``A_T`` < 0.98 is discarded
  and re-run with the next attempt's seed (at most ``max_attempts`` tries); all
  discarded runs are listed in the metadata.

The parts live in their own modules: one run (:mod:`mapcomplete.dataset.runs`), the
backends that execute runs (:mod:`mapcomplete.dataset.backends`), the build directory's
parameters, resume and final manifest (:mod:`mapcomplete.dataset.resume`); this module
ties them together and keeps the public names.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Literal

from mapcomplete._validation import check_int_at_least, check_positive_finite
from mapcomplete.dataset.backends import _run_dask, _run_local
from mapcomplete.dataset.labels import LabelRule
from mapcomplete.dataset.resume import (
    DATASET_FORMAT,
    _env_files,
    _file_sha256,
    _finalize,
    _prepare_out_dir,
    _remove_stale_temp_files,
    _versions,
)
from mapcomplete.dataset.runs import (
    DEFAULT_MAX_ATTEMPTS,
    MIN_FINAL_AREA_FRACTION,
    RunOutcome,
    RunTask,
    _existing_outcome,
    _plain,
    _select_snapshots,  # noqa: F401 - importable from here, as before the split
    build_run,
    crop_window,
    run_seed,
)
from mapcomplete.dataset.splits import DEFAULT_SPLIT_FRACTIONS, split_environments
from mapcomplete.envs import START_MODES, list_environments, load_environment
from mapcomplete.errors import DatasetError, MapCompleteError

__all__ = [
    "PROTOCOLS",
    "resolve_workers",
    "DEFAULT_SNAPSHOT_EVERY_S",
    "MIN_FINAL_AREA_FRACTION",
    "DEFAULT_MAX_ATTEMPTS",
    "DATASET_FORMAT",
    "BuildReport",
    "RunTask",
    "RunOutcome",
    "run_seed",
    "crop_window",
    "build_run",
    "build_dataset",
]


Protocol = Literal["batch", "online"]
PROTOCOLS: tuple[str, ...] = ("batch", "online")
#: Seconds between snapshots per protocol (reference: 10 min batch, 30 s online).
DEFAULT_SNAPSHOT_EVERY_S: dict[str, float] = {"batch": 600.0, "online": 30.0}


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


def resolve_workers(workers: int | None, *, exc: type[Exception] = DatasetError) -> int:
    """Worker processes: ``workers`` (an integer >= 1), or with ``None`` the CPUs this process may use."""
    if workers is None:
        return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return check_int_at_least("workers", workers, 1, exc=exc)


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
    start: str = "env",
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
        start: each run's start pose: ``"env"`` the environment's own, ``"random"`` drawn per
            attempt from its seed among the valid robot centres reachable from it
            (:func:`mapcomplete.envs.sample_start`: more than one start per building).
    """
    envs_path = Path(envs_dir)
    out = Path(out_dir)
    _check_protocol(protocol)
    if start not in START_MODES:
        raise DatasetError(f"start: expected one of {', '.join(START_MODES)}, got {start!r}")
    n_runs = check_int_at_least("runs_per_env", runs_per_env, 1, exc=DatasetError)
    attempts = check_int_at_least("max_attempts", max_attempts, 1, exc=DatasetError)
    seed = check_int_at_least("seed", seed, 0, exc=DatasetError)
    every_s = (
        DEFAULT_SNAPSHOT_EVERY_S[protocol]
        if snapshot_every_s is None
        else check_positive_finite("snapshot_every_s", snapshot_every_s, exc=DatasetError)
    )
    n_workers = resolve_workers(workers, exc=DatasetError)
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
        **({"start": start} if start != "env" else {}),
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
            start=start,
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
    outcomes = None
    completed = False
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
        completed = True
    finally:
        bar.close()
        if outcomes is not None:
            outcomes.close()  # a local backend stops (and waits for) its workers now
        if not completed and not scheduler_address:
            # the partial files of the runs whose local workers were stopped or killed mid-write
            # (Dask workers may still be writing theirs: the next build removes those)
            _remove_stale_temp_files(out)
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

