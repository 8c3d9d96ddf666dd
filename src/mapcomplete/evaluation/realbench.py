"""The real-building benchmark: the model on real floor plans and real SLAM maps.

``run_real_benchmark(model, realmaps_dir, setups, out_dir, seed)``

1. imports the maps of the chosen splits of ``configs/realmaps-split.yaml`` from the real-map
   folder (``mapcomplete.envs.realmaps``; XML plans rasterised at the set-up's cell size, ROS
   maps at their own and coarsened, :func:`coarsen_environment`), cached under
   ``OUT/envs/res-R/``;
2. explores every map with every robot set-up of :data:`SETUPS` (sensor range, field of view,
   cell size, exploration strategy) with the data-set builder
   (:func:`mapcomplete.dataset.build.build_dataset`: the same simulator, labels by the reference
   rule α = 0.7 / DBSCAN β = 1 m², baseline end T, seeds and resume) into ``OUT/data/SETUP/``
   — :func:`build_real_data` does this step alone, for training data (steps 1 and 2, the robot
   set-ups and the criteria live in :mod:`.realdata`);
3. evaluates each set-up with :func:`mapcomplete.evaluation.evaluate_dataset` (every map
   predicted once, every criterion on every run; the evaluation's own report goes to
   ``OUT/reports/SETUP/``) and pools the figures per source group (``school``, ``office``,
   ``kth``, ``slam``), per set-up and overall: accuracy, FE (% of maps), precision / recall,
   err_A, the stopping figures of every criterion of :data:`BENCH_CRITERIA` (``cnn`` θ = 0.5,
   the default online criterion :data:`ONLINE_SETTING`, the older hold rule
   :data:`HOLD_SETTING`); plus a *batch view* (the 600 s snapshots of the same runs);
4. builds the room-missing / scattered-corners case set of :mod:`.realcases` from the final map
   of each XML plan's first run, and reports how many of each kind the model calls right;
5. measures the monotonicity of Â over time (Spearman's ρ of Â against t within each run), and
   on real map sequences (rosbags, saved-map folders) if the real-map folder holds any.

Everything is seeded (run seeds from the builder's derivation of ``seed``; case seeds
``SeedSequence([seed, crc32(env), crc32(setup)])``); the resolved configuration is written to
``OUT/config.json`` before any work, the figures to ``OUT/results.json`` and ``OUT/report.md``
(:func:`render_realbench_markdown`, :mod:`.realreport`).
A rerun into the same ``OUT`` resumes (imports and runs already there are kept); one with
another selection of maps, seed or runs is refused.

This module pools the figures, measures monotonicity, reads the real sequences, builds the case
set and runs the whole; it re-exports the names of :mod:`.realdata` and :mod:`.realreport`
listed in ``__all__``.
"""

from __future__ import annotations

import logging
import math
import os
import signal
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mapcomplete._io import atomic_write_json, atomic_write_text
from mapcomplete._validation import check_int_at_least
from mapcomplete._version import __version__
from mapcomplete.dataset.build import resolve_workers
from mapcomplete.dataset.labels import LabelRule
from mapcomplete.dataset.store import DatasetStore
from mapcomplete.envs.realmaps import RealMap
from mapcomplete.errors import ConfigError, EvaluationError, MapCompleteError
from mapcomplete.evaluation.metrics import (
    RunStop,
    area_errors,
    confusion,
    run_stop,
    summarize_stops,
)
from mapcomplete.evaluation.realbench_cases import case_figures, cases_csv, run_case_sets
from mapcomplete.evaluation.realcases import CaseOptions
from mapcomplete.evaluation.realdata import (
    BENCH_CRITERIA,
    DEFAULT_SETUPS,
    GROUPS,
    HOLD_SETTING,
    ONLINE_SETTING,
    SETUPS,
    RealData,
    RobotSetup,
    _select,
    build_real_data,
    coarsen_cells,
    coarsen_environment,
    env_name,
    get_setups,
    group_of,
    import_real_environments,
    import_real_map,
)
from mapcomplete.evaluation.realreport import render_realbench_markdown
from mapcomplete.evaluation.runner import (
    BatchPredictor,
    EvaluationResult,
    estimator_predictor,
    evaluate_dataset,
)

__all__ = [
    "GROUPS",
    "group_of",
    "RobotSetup",
    "SETUPS",
    "DEFAULT_SETUPS",
    "BENCH_CRITERIA",
    "ONLINE_SETTING",
    "HOLD_SETTING",
    "get_setups",
    "env_name",
    "coarsen_cells",
    "coarsen_environment",
    "import_real_map",
    "import_real_environments",
    "RealData",
    "build_real_data",
    "find_real_sequences",
    "run_monotonicity",
    "run_real_benchmark",
    "render_realbench_markdown",
]

log = logging.getLogger(__name__)

RESULTS_FORMAT = "mapcomplete-realbench/1"
CONFIG_FILE = "config.json"
RESULTS_FILE = "results.json"
#: set-up name whose evaluation process kills itself (tests: a stand-in for the OOM killer)
KILL_EVAL_ENV = "MAPCOMPLETE_TEST_KILL_EVAL"

_BATCH_EVERY_S = 600.0


# ------------------------------------------------------------------------------ figures
@dataclass
class _Pool:
    """Map-level arrays of one or more evaluations (env names made unique per set-up)."""

    key: list[str]  # "SETUP/ENV"
    group: list[str]
    run: NDArray[np.int64]
    t_s: NDArray[np.float64]
    area: NDArray[np.float64]
    explored: NDArray[np.bool_]
    p: NDArray[np.float64]
    est: NDArray[np.float64] | None
    batch: NDArray[np.bool_]
    stops: dict[str, list[tuple[str, str, RunStop]]]  # label -> (key, group, stop)
    T_s: dict[tuple[str, int], float]
    t_bar_known: dict[tuple[str, int], bool]  # the run has a map labelled explored
    key_split: dict[str, str]  # "SETUP/ENV" -> the map's real-building split

    def where(self, groups: Sequence[str] | None, split: str | None = None) -> NDArray[np.bool_]:
        sel = np.ones(len(self.key), np.bool_)
        if groups is not None:
            sel &= np.isin(np.asarray(self.group, dtype=object), list(groups))
        if split is not None:
            sel &= np.array([self.key_split.get(k) == split for k in self.key], np.bool_)
        return sel


def _batch_view(times: NDArray[np.float64], every_s: float) -> NDArray[np.bool_]:
    """The snapshots a batch build (``every_s``) keeps of one run's online snapshots (time order):
    the first at or after each multiple of ``every_s``, and the last (the map at T)."""
    keep = np.zeros(times.shape[0], np.bool_)
    next_m = 0
    for i, t in enumerate(times):
        if t >= next_m * every_s - 1e-6:
            keep[i] = True
            next_m = int(math.floor(t / every_s + 1e-9)) + 1
    if keep.size:
        keep[-1] = True
    return keep


def _pool(results: dict[str, EvaluationResult], groups: dict[str, str], every_s: float | None,
          splits: dict[str, str] | None = None) -> _Pool:
    key: list[str] = []
    grp: list[str] = []
    run: list[NDArray[np.int64]] = []
    t: list[NDArray[np.float64]] = []
    a: list[NDArray[np.float64]] = []
    ex: list[NDArray[np.bool_]] = []
    p: list[NDArray[np.float64]] = []
    est: list[NDArray[np.float64]] = []
    batch: list[NDArray[np.bool_]] = []
    has_est = True
    stops: dict[str, list[tuple[str, str, RunStop]]] = {}
    T_s: dict[tuple[str, int], float] = {}
    t_bar_known: dict[tuple[str, int], bool] = {}
    key_split: dict[str, str] = {}
    for setup, res in results.items():
        m = res.maps
        keys = [f"{setup}/{e}" for e in m.env]
        key.extend(keys)
        for e in set(m.env):
            key_split[f"{setup}/{e}"] = (splits or {}).get(e, "")
        grp.extend(groups.get(e, "other") for e in m.env)
        run.append(m.run)
        t.append(m.t_s)
        a.append(m.area_fraction)
        ex.append(m.explored)
        p.append(m.p_explored)
        if m.area_estimate is None:
            has_est = False
        else:
            est.append(m.area_estimate)
        b = np.zeros(len(m), np.bool_)
        rk = m.run_keys()
        for r in np.unique(rk):
            idx = np.flatnonzero(rk == r)
            b[idx] = _batch_view(m.t_s[idx], _BATCH_EVERY_S) if every_s is not None and every_s < _BATCH_EVERY_S \
                else True
        batch.append(b)
        for label, ss in res.stops.items():
            lst = stops.setdefault(label, [])
            for s in ss:
                k = f"{setup}/{s.env}"
                lst.append((k, groups.get(s.env, "other"), s))
                T_s[(k, s.run)] = s.T_s
                t_bar_known[(k, s.run)] = s.t_bar_known
    def cat(xs: Sequence[NDArray[Any]], dt: Any) -> NDArray[Any]:
        return np.concatenate(xs).astype(dt) if xs else np.zeros(0, dt)

    return _Pool(key, grp, cat(run, np.int64), cat(t, np.float64), cat(a, np.float64), cat(ex, np.bool_),
                 cat(p, np.float64), cat(est, np.float64) if has_est else None, cat(batch, np.bool_), stops, T_s,
                 t_bar_known, key_split)


def _classification(explored: NDArray[np.bool_], p: NDArray[np.float64], theta: float) -> dict[str, Any] | None:
    if explored.size == 0:
        return None
    c = confusion(explored, p, theta=theta)
    return {"n_maps": c.n, "te": c.te, "fe": c.fe, "tn": c.tn, "fn": c.fn, "accuracy": c.accuracy,
            "fe_pct": c.pct(c.fe), "precision": c.precision, "recall": c.recall,
            "explored_pct": c.pct(c.te + c.fn)}


def _stop_summary(stops: Sequence[RunStop]) -> dict[str, Any] | None:
    if not stops:
        return None
    s = summarize_stops(stops).as_dict()
    out = {k: s[k] for k in ("n_runs", "delta_t_hat", "delta_t_bar", "err_t", "area_missed", "area_missed_max",
                             "n_early", "n_never_fired", "n_no_t_bar", "t_hat_s")}
    out["n_stop_first_map"] = sum(1 for x in stops if x.stop_index == 0)
    early = [x.area_missed for x in stops if x.early]
    out["area_missed_early_mean"] = float(np.mean(early)) if early else None
    return out


def _spearman(t: NDArray[np.float64], v: NDArray[np.float64]) -> float | None:
    from scipy.stats import spearmanr

    if t.size < 3 or np.ptp(v) == 0 or np.ptp(t) == 0:
        return None
    rho = float(spearmanr(t, v).statistic)
    return rho if math.isfinite(rho) else None


def run_monotonicity(run_ids: Sequence[Any], t_s: NDArray[np.float64], area_estimate: NDArray[np.float64]
                     ) -> dict[str, Any]:
    """Spearman's ρ of Â against t within each run; mean, median and min over the runs where it
    is defined (at least 3 maps, Â not constant). Maps must be in time order within a run."""
    ids = np.asarray(run_ids, dtype=object)
    rhos: list[float] = []
    n_runs = 0
    for r in dict.fromkeys(ids.tolist()):
        idx = np.flatnonzero(ids == r)
        n_runs += 1
        rho = _spearman(t_s[idx], area_estimate[idx])
        if rho is not None:
            rhos.append(rho)
    arr = np.array(rhos)
    return {"n_runs": n_runs, "n_defined": len(rhos),
            "mean": float(arr.mean()) if rhos else None, "median": float(np.median(arr)) if rhos else None,
            "min": float(arr.min()) if rhos else None,
            "frac_at_least_0.9": float(np.mean(arr >= 0.9)) if rhos else None}


def _figures(pool: _Pool, groups: Sequence[str] | None, thetas: Sequence[float],
             split: str | None = None) -> dict[str, Any]:
    sel = pool.where(groups, split)
    ex, p = pool.explored[sel], pool.p[sel]
    keys = np.asarray(pool.key, dtype=object)[sel]
    runs = pool.run[sel]
    run_ids = [f"{k}#{r}" for k, r in zip(keys.tolist(), runs.tolist())]
    gset = None if groups is None else set(groups)
    out: dict[str, Any] = {
        "n_envs": len(set(keys.tolist())),
        "n_runs": len(set(run_ids)),
        "n_maps": int(sel.sum()),
        "classification": {f"{th:g}": _classification(ex, p, th) for th in thetas},
        "err_A": None,
        "stopping": {},
        "monotonicity": None,
        "batch_view": None,
    }
    if pool.est is not None and sel.any():
        err = area_errors(pool.area[sel], pool.est[sel])
        out["err_A"] = float(err.mean())
        out["err_A_median"] = float(np.median(err))
        out["monotonicity"] = run_monotonicity(run_ids, pool.t_s[sel], pool.est[sel])
    # the same on the runs that reach a map labelled explored (a run whose robot left a strip of
    # more than beta unseen, e.g. seen only at a grazing angle, has every map not-explored)
    reach = np.array([pool.t_bar_known.get((k, int(r)), False) for k, r in zip(keys.tolist(), runs.tolist())],
                     np.bool_)
    out["runs_reaching_explored"] = {
        "n_runs": len({rid for rid, ok in zip(run_ids, reach.tolist()) if ok}),
        "n_maps": int(reach.sum()),
        "classification": {f"{th:g}": _classification(ex[reach], p[reach], th) for th in thetas},
    }
    for label, lst in pool.stops.items():
        out["stopping"][label] = _stop_summary([s for k, g, s in lst if (gset is None or g in gset)
                                                and (split is None or pool.key_split.get(k) == split)])
    # batch view: the 600 s snapshots of the same runs, and the cnn θ = 0.5 stop on them
    bsel = sel & pool.batch
    if bsel.any():
        bv: dict[str, Any] = {"n_maps": int(bsel.sum()),
                              "classification": {f"{th:g}": _classification(pool.explored[bsel], pool.p[bsel], th)
                                                 for th in thetas}}
        if pool.est is not None:
            bv["err_A"] = float(area_errors(pool.area[bsel], pool.est[bsel]).mean())
        bkeys = np.asarray(pool.key, dtype=object)[bsel]
        bruns = pool.run[bsel]
        bt, ba, bex, bp = pool.t_s[bsel], pool.area[bsel], pool.explored[bsel], pool.p[bsel]
        ids = np.array([f"{k}#{r}" for k, r in zip(bkeys.tolist(), bruns.tolist())], dtype=object)
        stops = []
        for rid in dict.fromkeys(ids.tolist()):
            idx = np.flatnonzero(ids == rid)
            k, r = str(bkeys[idx[0]]), int(bruns[idx[0]])
            first_ex = np.flatnonzero(bex[idx])
            fired = np.flatnonzero(bp[idx] >= 0.5)
            stops.append(run_stop(env=k, run=r, times_s=bt[idx], area_fraction=ba[idx], T_s=pool.T_s[(k, r)],
                                  t_bar_s=float(bt[idx][first_ex[0]]) if first_ex.size else None,
                                  stop_index=int(fired[0]) if fired.size else None))
        bv["cnn_theta_0.5"] = _stop_summary(stops)
        out["batch_view"] = bv
    return out


# ------------------------------------------------------------------------------ sequences
_BAG_SUFFIXES = (".bag", ".mcap", ".db3")


def find_real_sequences(realmaps_dir: str | os.PathLike[str]) -> list[Path]:
    """Real map sequences in the folder: rosbags anywhere in it, and the folders of saved maps
    under its ``sequences/`` folder. (Its other folders hold one map per building, not sequences.)"""
    root = Path(realmaps_dir)
    found = sorted(p for p in root.rglob("*") if p.is_file() and p.suffix.lower() in _BAG_SUFFIXES)
    seq = root / "sequences"
    if seq.is_dir():
        found.extend(sorted(p for p in seq.iterdir() if p.is_dir()))
    return found


def _sequence_monotonicity(paths: Sequence[Path], predictor: BatchPredictor) -> list[dict[str, Any]]:
    from mapcomplete.mapio.rosbag import read_occupancy_grids
    from mapcomplete.mapio.sequence import read_map_sequence

    out = []
    for path in paths:
        try:
            maps = list(read_occupancy_grids(path)) if path.is_file() else read_map_sequence(path)
            grids = [m.grid for m in maps]
            est = predictor(grids)[1]
            t = np.array([m.stamp_s for m in maps], np.float64)
            rho = None if est is None else _spearman(t, np.asarray(est, np.float64))
            out.append({"path": str(path), "n_maps": len(grids), "spearman": rho})
        except MapCompleteError as exc:
            out.append({"path": str(path), "error": " ".join(str(exc).split())})
    return out


# ------------------------------------------------------------------------------ the benchmark
def _resolve_model(model: Any, batch_size: int) -> tuple[BatchPredictor, dict[str, Any]]:
    if model is None or isinstance(model, (str, os.PathLike)):
        from mapcomplete.model.infer import CompletenessEstimator

        model = CompletenessEstimator.load(model)
    if callable(getattr(model, "predict_many", None)):
        info: dict[str, Any] = {"source": str(getattr(model, "source", "")),
                                "name": getattr(model, "model_name", None),
                                "backend": getattr(model, "backend", None)}
        describe = getattr(model, "describe", None)
        if callable(describe):
            info.update({k: v for k, v in describe().items() if isinstance(v, (str, int, float, bool))})
        return estimator_predictor(model, batch_size=batch_size), info
    if callable(model):
        return model, {"source": "callable", "name": getattr(model, "__name__", type(model).__name__)}
    raise EvaluationError(f"model: expected a model path, an estimator or a predictor, got {type(model).__name__}")


def _check_config(path: Path, selection: dict[str, Any]) -> None:
    import json

    if not path.is_file():
        return
    try:
        old = json.loads(path.read_text(encoding="utf-8")).get("selection")
    except (OSError, ValueError, AttributeError) as exc:
        raise EvaluationError(f"{path}: cannot read the stored benchmark configuration: {exc}") from None
    if old != json.loads(json.dumps(selection)):
        diff = [k for k in sorted(set(old or {}) | set(selection))
                if (old or {}).get(k) != json.loads(json.dumps(selection)).get(k)]
        raise EvaluationError(f"{path.parent}: holds a real-building benchmark of another selection "
                              f"({', '.join(diff)} differ); use another output folder")


@dataclass(frozen=True)
class _SetupTask:
    """The evaluation of one set-up's runs (picklable: it may run in another process)."""

    name: str
    data_dir: str
    report_dir: str
    protocol: str
    criteria: tuple[str, ...]
    thetas: tuple[float, ...]
    model_info: dict[str, Any]
    plots: bool
    progress: bool = False


def _setup_store(data_dir: str) -> DatasetStore:
    # each run is read once per stage: a small cache keeps six set-ups from holding GiBs
    return DatasetStore(data_dir, cache_runs=2, cache_bytes=128 << 20)


def _evaluate_setup(args: tuple[_SetupTask, Any, int]) -> EvaluationResult | None:
    """Evaluate one set-up and write its report; ``None`` when every run was rejected. The model is
    a predictor, or (in a worker process) a model path that is loaded here."""
    from mapcomplete.evaluation.report import write_report

    task, model, batch_size = args
    if os.environ.get(KILL_EVAL_ENV) == task.name:
        os.kill(os.getpid(), signal.SIGKILL)  # a test's stand-in for the OOM killer
    predictor = model if callable(model) and not isinstance(model, (str, os.PathLike)) else \
        _resolve_model(model, batch_size)[0]
    store = _setup_store(task.data_dir)
    if not store.rows(None):
        return None
    res = evaluate_dataset(store, predictor, protocol=task.protocol, split=None, criteria=list(task.criteria),
                           thetas=task.thetas, progress=task.progress)
    write_report(res, Path(task.report_dir), model=task.model_info, plots=task.plots)
    return res


def run_real_benchmark(
    model: Any,
    realmaps_dir: str | os.PathLike[str],
    setups: Sequence[str | RobotSetup] | str | None = None,
    out_dir: str | os.PathLike[str] = "realbench_out",
    seed: int = 0,
    *,
    splits: Sequence[str] | str = ("test",),
    maps: Sequence[RealMap] | None = None,
    split_file: str | os.PathLike[str] | None = None,
    runs_per_env: int = 2,
    workers: int | None = None,
    protocol: str = "online",
    criteria: Sequence[str] = BENCH_CRITERIA,
    thetas: Sequence[float] = (0.5, 0.8),
    case_options: CaseOptions | None = None,
    robot_radius_m: float = 0.2,
    batch_size: int = 16,
    plots: bool = False,
    progress: bool = False,
    on_stage: Callable[[str], None] | None = None,
    slam_void: str = "unseen",
) -> dict[str, Any]:
    """Run the whole benchmark (module docstring) and return its figures (also ``OUT/results.json``).

    ``model`` is a model path (``None``: the shipped model), a
    :class:`~mapcomplete.model.infer.CompletenessEstimator` or any
    :data:`~mapcomplete.evaluation.runner.BatchPredictor`. ``maps`` overrides the selection by
    ``splits``. ``slam_void="unseen"`` (the default since 2026-12-24; ``"outside"`` before) explores
    the SLAM maps with beams that end at their unknown
    (:func:`~mapcomplete.evaluation.realdata.build_real_data`). Raises
    :class:`~mapcomplete.errors.MapCompleteError` subclasses naming the path for a missing real-map
    folder or split file.
    """
    import json

    seed = check_int_at_least("seed", seed, 0, exc=ConfigError)
    runs_per_env = check_int_at_least("runs_per_env", runs_per_env, 1, exc=ConfigError)
    sets = get_setups(setups)
    chosen = _select(realmaps_dir, splits, split_file, maps)
    opts = case_options if case_options is not None else CaseOptions()
    rule = LabelRule()
    from mapcomplete.evaluation.runner import PROTOCOL_SNAPSHOT_EVERY_S, make_criteria

    if protocol not in PROTOCOL_SNAPSHOT_EVERY_S:
        raise ConfigError(f"protocol: expected one of {', '.join(PROTOCOL_SNAPSHOT_EVERY_S)}, got {protocol!r}")
    make_criteria(list(criteria))
    stage = on_stage if on_stage is not None else (lambda msg: log.info("%s", msg))
    t_start = time.perf_counter()
    predictor, model_info = _resolve_model(model, batch_size)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    selection = {
        "maps": [{"map": m.map, "source": m.source, "building": m.building, "split": m.split, "env": env_name(m)}
                 for m in chosen],
        "seed": int(seed), "runs_per_env": int(runs_per_env), "protocol": protocol,
        "robot_radius_m": float(robot_radius_m),
    }
    if slam_void != "outside":  # not recorded for 'outside', what every folder before the option holds
        selection["slam_void"] = slam_void
    _check_config(out / CONFIG_FILE, selection)
    config = {
        "format": "mapcomplete-realbench-config/1",
        "mapcomplete_version": __version__,
        "realmaps": str(realmaps_dir),
        "split_file": str(split_file) if split_file is not None else "configs/realmaps-split.yaml",
        "splits": None if maps is not None else ([splits] if isinstance(splits, str) else list(splits)),
        "selection": selection,
        "setups": [s.to_dict() for s in sets],
        "snapshot_every_s": PROTOCOL_SNAPSHOT_EVERY_S[protocol],
        "idle_snapshots": True,
        "batch_view_every_s": _BATCH_EVERY_S,
        "criteria": list(criteria),
        "thetas": [float(t) for t in thetas],
        "label_rule": rule.to_dict(),
        "case_options": opts.to_dict(),
        "model": model_info,
        "seeds": {
            "base_seed": int(seed),
            "runs": "mapcomplete.dataset.build.run_seed: SeedSequence([seed, crc32(env), run, attempt]), "
                    "the same in every set-up",
            "cases": "numpy default_rng(SeedSequence([seed, crc32(env), crc32(setup)]))",
        },
    }
    atomic_write_json(out / CONFIG_FILE, config)
    stage(f"importing {len(chosen)} maps and exploring them with {len(sets)} set-up(s) x {runs_per_env} run(s)")
    data = build_real_data(realmaps_dir, out, maps=chosen, setups=sets, runs_per_env=runs_per_env, seed=seed,
                           workers=workers, protocol=protocol, robot_radius_m=robot_radius_m, progress=progress,
                           slam_void=slam_void)
    groups = {env_name(m): group_of(m.source) for m in chosen}
    results: dict[str, EvaluationResult] = {}
    stores: dict[str, DatasetStore] = {}
    notes: list[str] = []
    t_eval = time.perf_counter()
    tasks = [_SetupTask(s.name, str(data.data_dirs[s.name]), str(out / "reports" / s.name), protocol, tuple(criteria),
                        tuple(thetas), model_info, plots) for s in sets]
    n_proc = min(len(tasks), resolve_workers(workers, exc=ConfigError))
    if n_proc > 1 and (model is None or isinstance(model, (str, os.PathLike))):
        # one process per set-up at a time, each loading the model from its file
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor
        from concurrent.futures.process import BrokenProcessPool

        stage(f"evaluating {len(tasks)} set-ups on {n_proc} processes")
        # an executor, not multiprocessing.Pool: a process killed by the OS (out of memory) breaks
        # the executor and is reported, where a pool would wait for its result for ever
        with ProcessPoolExecutor(n_proc, mp_context=multiprocessing.get_context("spawn")) as ex:
            futures = [ex.submit(_evaluate_setup, (t, model, batch_size)) for t in tasks]
            try:
                done = [f.result() for f in futures]
            except BrokenProcessPool:
                lost = [t.name for t, f in zip(tasks, futures) if not f.done() or f.exception() is not None]
                raise EvaluationError(
                    f"realbench: an evaluation process died (killed by the OS, out of memory?); set-up(s) "
                    f"not evaluated: {', '.join(lost)}; the runs are kept in {out / 'data'}: run the "
                    f"command again (it resumes), with --workers 1 for less memory") from None
    else:
        done = []
        for t in tasks:
            stage(f"evaluating set-up {t.name}")
            done.append(_evaluate_setup((replace(t, progress=progress), predictor, batch_size)))
    for t, res in zip(tasks, done):
        if res is None:
            notes.append(f"set-up {t.name}: every run was rejected (A_T < 0.98 in all attempts); no figures")
            continue
        stores[t.name] = _setup_store(t.data_dir)
        results[t.name] = res
        notes.extend(f"set-up {t.name}: {n}" for n in res.notes)
    eval_s = time.perf_counter() - t_eval
    every_s = PROTOCOL_SNAPSHOT_EVERY_S[protocol]
    present = [g for g in GROUPS if g in set(groups.values())] + sorted(set(groups.values()) - set(GROUPS))
    per_setup: dict[str, Any] = {}
    for s in sets:
        entry: dict[str, Any] = {"setup": s.to_dict(), "build": data.builds.get(s.name),
                                 "data": str(data.data_dirs[s.name]), "report": str(out / "reports" / s.name)}
        if s.name in results:
            pool = _pool({s.name: results[s.name]}, groups, every_s, {env_name(m): m.split for m in chosen})
            entry["overall"] = _figures(pool, None, thetas)
            entry["by_group"] = {g: _figures(pool, [g], thetas) for g in present}
        per_setup[s.name] = entry
    map_splits = {env_name(m): m.split for m in chosen}
    pooled = _pool(results, groups, every_s, map_splits)
    stage("building and predicting the room-missing / corners case set")
    t_cases = time.perf_counter()
    case_rows, case_skipped = run_case_sets(data, stores, predictor, seed, opts, rule)
    atomic_write_text(out / "cases.csv", cases_csv(case_rows))
    case_groups = [g for g in present if any(r["group"] == g for r in case_rows)]
    cases = {
        "overall": case_figures(case_rows),
        "by_group": {g: case_figures([r for r in case_rows if r["group"] == g]) for g in case_groups},
        "by_setup": {s.name: case_figures([r for r in case_rows if r["setup"] == s.name]) for s in sets},
        "skipped": case_skipped,
        "theta": 0.5,
        "file": "cases.csv",
    }
    cases_s = time.perf_counter() - t_cases
    seqs = find_real_sequences(realmaps_dir)
    real_seq: dict[str, Any] = {"sequences": _sequence_monotonicity(seqs, predictor)}
    if not seqs:
        real_seq["note"] = (f"{realmaps_dir} holds no real map sequence (no rosbag .bag/.mcap/.db3, no folder of "
                            "saved maps under sequences/): Â monotonicity is measured on the simulated runs only")
    overall = _figures(pooled, None, thetas) if len(pooled.key) else None
    by_group = {g: _figures(pooled, [g], thetas) for g in present} if len(pooled.key) else {}
    by_split: dict[str, Any] = {}
    for sp in dict.fromkeys(m.split for m in chosen):
        if len(pooled.key) and pooled.where(None, sp).any():
            by_split[sp] = {"overall": _figures(pooled, None, thetas, sp),
                            "by_group": {g: _figures(pooled, [g], thetas, sp) for g in present
                                         if pooled.where([g], sp).any()}}
    build_cpu = sum(float(b.get("cpu_time_s", 0.0)) for b in data.builds.values() if b)
    result: dict[str, Any] = {
        "format": RESULTS_FORMAT,
        "config": config,
        "groups": present,
        "by_group": by_group,
        "overall": overall,
        "by_split": by_split,
        "setups": per_setup,
        "cases": cases,
        "monotonicity": {
            "simulated": {g: by_group[g]["monotonicity"] for g in by_group} | (
                {"overall": overall["monotonicity"]} if overall else {}),
            "real_sequences": real_seq,
        },
        "notes": notes,
        "timing_s": {**data.timing_s, "evaluate_s": eval_s, "cases_s": cases_s,
                     "build_worker_cpu_s": build_cpu, "wall_s": time.perf_counter() - t_start},
    }
    result = json.loads(json.dumps(result, default=_json_default))
    atomic_write_json(out / RESULTS_FILE, result)
    atomic_write_text(out / "report.md", render_realbench_markdown(result))
    return result


def _json_default(v: Any) -> Any:
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, Path):
        return str(v)
    raise TypeError(f"not JSON serialisable: {type(v).__name__}")
