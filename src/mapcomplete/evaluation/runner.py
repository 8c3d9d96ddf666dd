"""Run an evaluation: predict every map once, let every criterion observe every run.

Protocols (the reference's two settings):

* ``batch`` — the test split of a data set built with snapshots every 600 s;
* ``online`` — a data set built with snapshots every 30 s. Each criterion observes
  each run's snapshots in time order, one :class:`~mapcomplete.stopping.CriterionInput`
  at a time. Criteria are causal (a decision at t uses only observations up to t), so
  this gives the same stop as a criterion observing the running simulation, at the
  snapshot period's resolution.

Both work on any data set (generated or imported environments);
:func:`simulate_dataset` builds one from a directory of environments first.
The model is plugged in as a :data:`BatchPredictor`; :func:`estimator_predictor`
adapts a :class:`mapcomplete.model.infer.CompletenessEstimator` (duck-typed, so this
module does not import torch). A predictor may also return the calibrated p_explored
(a calibrated model's ``Prediction.p_calibrated``); the criteria then see it as
``CriterionInput.p_calibrated`` and the result holds the ECE of the raw and the calibrated
probabilities (:func:`mapcomplete.model.calibration.expected_calibration_error`).
"""

from __future__ import annotations

import logging
import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mapcomplete.dataset.store import DatasetStore, RunRecord
from mapcomplete.errors import ConfigError, EvaluationError
from mapcomplete.evaluation.metrics import (
    AreaBin,
    AreaErrorSummary,
    Confusion,
    RunStop,
    area_error_bins,
    area_error_by_env,
    area_errors,
    confusion,
    false_explored_area_gap,
    run_stop,
    summarize_area_errors,
)
from mapcomplete.grid import OccupancyGrid
from mapcomplete.model.calibration import ECE_BINS, expected_calibration_error, reliability_bins
from mapcomplete.stopping import (
    DEFAULT_ONLINE_CRITERION,
    Criterion,
    CriterionInput,
    GroundTruth,
    first_stops,
    parse_criterion_spec,
)

__all__ = [
    "PROTOCOLS",
    "PROTOCOL_SNAPSHOT_EVERY_S",
    "DEFAULT_CRITERIA",
    "DEFAULT_THETAS",
    "BatchPredictor",
    "estimator_predictor",
    "MapTable",
    "EvaluationResult",
    "evaluate_dataset",
    "simulate_dataset",
    "make_criteria",
    "calibration_summary",
]

log = logging.getLogger(__name__)

PROTOCOLS: tuple[str, ...] = ("batch", "online")
#: The snapshot period each protocol expects, s (reference: 10 min and 30 s).
PROTOCOL_SNAPSHOT_EVERY_S: dict[str, float] = {"batch": 600.0, "online": 30.0}
def _unique_specs(specs: Sequence[str]) -> tuple[str, ...]:
    out: dict[str, str] = {}
    for spec in specs:
        out.setdefault(parse_criterion_spec(spec).label, spec)
    return tuple(out.values())


#: The criteria compared by default (``NAME[:KEY=VALUE...]`` specs): the per-map rule at θ = 0.5
#: and 0.8, two in a row, the hold rule, the sequential test, the default online criterion
#: (:data:`mapcomplete.stopping.DEFAULT_ONLINE_CRITERION`, if not one of those) and the
#: model-free ones.
DEFAULT_CRITERIA: tuple[str, ...] = _unique_specs((
    "cnn",
    "cnn:theta=0.8",
    "cnn-conservative",
    "cnn-conservative:theta=0.8:hold_s=30",
    "sprt",
    DEFAULT_ONLINE_CRITERION,
    "baseline",
    "frontiers",
    "entropy",
    "time-budget",
    "oracle",
))
#: Classification thresholds of Table I.
DEFAULT_THETAS: tuple[float, ...] = (0.5, 0.8)

#: ``predict(grids) -> (p_explored [n], area_estimate [n] or None)``, optionally with a third
#: item, the calibrated p_explored ``[n]`` (or None): ``(p, a, p_calibrated)``.
BatchPredictor = Callable[[Sequence[OccupancyGrid]], tuple[Any, ...]]

#: Cells of a run's maps built for one predictor call (an ordinary run: all its maps in one call)
#: and the smallest number of maps per call (a multiple of the usual batch size).
_PREDICT_CHUNK_BYTES = 512 << 20
_PREDICT_CHUNK_MIN = 32


def estimator_predictor(estimator: Any, *, batch_size: int = 16) -> BatchPredictor:
    """Adapt an object with ``predict_many(grids, batch_size=...)`` (``CompletenessEstimator``).

    A map without any known cell cannot be shown to the model; it is predicted
    ``p_explored = 0`` (not explored) and ``Â = 0`` (nothing mapped) without calling it.
    With a calibrated estimator (predictions with ``p_calibrated``) it returns
    ``(p, a, p_calibrated)``; an empty map's calibrated p is 0 too.
    """
    if not callable(getattr(estimator, "predict_many", None)):
        raise EvaluationError(f"estimator: expected an object with predict_many(), got {type(estimator).__name__}")

    def predict(grids: Sequence[OccupancyGrid]) -> tuple[Any, ...]:
        n = len(grids)
        p = np.zeros(n, np.float64)
        a = np.zeros(n, np.float64)
        c = np.zeros(n, np.float64)
        has_area = True
        has_cal = False
        known = [i for i, g in enumerate(grids) if g.known_mask.any()]
        if known:
            preds = estimator.predict_many([grids[i] for i in known], batch_size=batch_size)
            for i, pr in zip(known, preds):
                p[i] = float(pr.p_explored)
                pc = getattr(pr, "p_calibrated", None)
                if pc is not None:
                    has_cal = True
                    c[i] = float(pc)
                if pr.area_fraction is None:
                    has_area = False
                else:
                    a[i] = float(pr.area_fraction)
        if has_cal:
            return p, (a if has_area else None), c
        return p, (a if has_area else None)

    return predict


def make_criteria(specs: Sequence[str | Criterion]) -> list[Criterion]:
    """Criteria from ``NAME[:KEY=VALUE...]`` specs (or ready objects); labels must be unique."""
    out = [s if isinstance(s, Criterion) else parse_criterion_spec(s) for s in specs]
    if not out:
        raise ConfigError("criteria: at least one criterion is required")
    labels = [c.label for c in out]
    dup = sorted({x for x in labels if labels.count(x) > 1})
    if dup:
        raise ConfigError(f"criteria: the same criterion is listed twice: {', '.join(dup)}")
    return out


@dataclass
class MapTable:
    """One row per evaluated map, in data set order (env, run, snapshot)."""

    env: list[str]
    run: NDArray[np.int64]
    snapshot: NDArray[np.int64]
    t_s: NDArray[np.float64]
    area_fraction: NDArray[np.float64]
    explored: NDArray[np.bool_]
    p_explored: NDArray[np.float64]
    area_estimate: NDArray[np.float64] | None  # None when the model has no area regressor
    p_calibrated: NDArray[np.float64] | None = None  # None when the predictor gives no calibrated p

    def __len__(self) -> int:
        return len(self.env)

    def run_keys(self) -> NDArray[np.int64]:
        """An integer id per (env, run) pair, for grouping."""
        keys = {k: i for i, k in enumerate(dict.fromkeys(zip(self.env, self.run.tolist())))}
        return np.array([keys[k] for k in zip(self.env, self.run.tolist())], np.int64)


@dataclass
class EvaluationResult:
    """Every figure of one evaluation (turned into report.md / metrics.json by :mod:`.report`)."""

    protocol: str
    source: dict[str, Any]
    maps: MapTable
    thetas: tuple[float, ...]
    classification: dict[float, Confusion]
    fe_area_gap: dict[float, float | None]
    criteria: list[dict[str, Any]]
    stops: dict[str, list[RunStop]]
    primary: str | None  # label of the criterion shown in the Table II layout
    area_overall: AreaErrorSummary | None
    area_by_env: dict[str, AreaErrorSummary]
    area_bins: list[AreaBin]
    notes: list[str] = field(default_factory=list)
    timing_s: dict[str, float] = field(default_factory=dict)
    n_predicted: int = 0
    calibration: dict[str, Any] | None = None  # ECE and reliability bins (:func:`calibration_summary`)

    @property
    def envs(self) -> list[str]:
        return sorted(set(self.maps.env))

    @property
    def n_runs(self) -> int:
        return len(set(zip(self.maps.env, self.maps.run.tolist())))


def _group_rows(store: DatasetStore, split: str | None) -> dict[str, list[int]]:
    groups = store.snapshots_by_file(split)
    if not groups:
        have = ", ".join(store.splits()) or "(none)"
        raise EvaluationError(f"{store.path}: no snapshot in split {split!r}; splits in the data set: {have}")
    return groups


def _check_protocol(protocol: str, store: DatasetStore, notes: list[str]) -> float | None:
    if protocol not in PROTOCOLS:
        raise EvaluationError(f"protocol: expected one of {', '.join(PROTOCOLS)}, got {protocol!r}")
    params = store.metadata.get("params", {}) if isinstance(store.metadata.get("params"), dict) else {}
    every = params.get("snapshot_every_s")
    try:
        every_s = float(every) if every is not None else None
    except (TypeError, ValueError):
        every_s = None
    expected = PROTOCOL_SNAPSHOT_EVERY_S[protocol]
    if every_s is None:
        notes.append(f"The data set does not record its snapshot period; the {protocol} protocol expects "
                     f"{expected:g} s.")
    elif not math.isclose(every_s, expected, rel_tol=1e-6):
        msg = (f"The data set's snapshots are {every_s:g} s apart, the {protocol} protocol expects {expected:g} s: "
               "stop times are quantised to the data set's period.")
        notes.append(msg)
        log.warning("%s", msg)
    return every_s


def _grid_of(rec: RunRecord, idx: Sequence[int], grids: Sequence[OccupancyGrid] | None, k: int) -> OccupancyGrid:
    """Map ``k`` of the evaluated snapshots ``idx``: built once (``grids``) or from the run file."""
    return grids[k] if grids is not None else rec.grid(idx[k])


def _reachable_frontiers(rec: Any, idx: Sequence[int]) -> list[int]:
    """Frontier counts as the explorer knows them online.

    A run file stores the frontiers found at each snapshot, unreachable ones included (goals
    behind inflated walls that the planner cannot reach); the explorer itself stops at
    ``T_frontiers_s`` when none of them is reachable, which is what the ``frontiers`` criterion
    (explore_lite's stop) must see. From that time on the count is 0.
    """
    summary = rec.extra.get("summary") if isinstance(rec.extra, dict) else None
    t_front = summary.get("T_frontiers_s") if isinstance(summary, dict) else None
    out = []
    for i in idx:
        n = int(rec.n_frontiers[i])
        if t_front is not None and float(rec.times_s[i]) >= float(t_front):
            n = 0
        out.append(n)
    return out


def evaluate_dataset(
    data: DatasetStore | str | os.PathLike[str],
    predictor: BatchPredictor,
    *,
    protocol: str = "batch",
    split: str | None = "test",
    criteria: Sequence[str | Criterion] = DEFAULT_CRITERIA,
    thetas: Sequence[float] = DEFAULT_THETAS,
    n_bins: int = 10,
    progress: bool = False,
    extra: Sequence[DatasetStore | str | os.PathLike[str]] = (),
) -> EvaluationResult:
    """Evaluate ``predictor`` and ``criteria`` on the runs of ``split`` (``None``: all runs).

    ``extra`` data sets (e.g. simulated from ``--envs`` environments) are evaluated with
    all their runs and pooled with ``data``'s; environment names must not repeat across
    data sets. Every map is predicted exactly once; every criterion observes every run.
    """
    store = data if isinstance(data, DatasetStore) else DatasetStore(data)
    extras = [e if isinstance(e, DatasetStore) else DatasetStore(e) for e in extra]
    notes: list[str] = []
    every_s = _check_protocol(protocol, store, notes)
    for e in extras:
        _check_protocol(protocol, e, notes)
    crits = make_criteria(criteria)
    jobs: list[tuple[DatasetStore, str, list[int]]] = [
        (store, f, s) for f, s in _group_rows(store, split).items()
    ]
    seen_envs = {store.run(f).env for _, f, _ in jobs}
    for e in extras:
        e_jobs = [(e, f, s) for f, s in _group_rows(e, None).items()]
        e_envs = {e.run(f).env for _, f, _ in e_jobs}
        clash = sorted(seen_envs & e_envs)
        if clash:
            raise EvaluationError(f"{e.path}: environment(s) {', '.join(clash)} also in another evaluated data set")
        seen_envs |= e_envs
        jobs.extend(e_jobs)
    for th in thetas:
        if isinstance(th, bool) or not isinstance(th, (int, float)) or not 0.0 < float(th) <= 1.0:
            raise EvaluationError(f"thetas: expected thresholds in (0, 1], got {th!r}")

    env_l: list[str] = []
    run_l: list[int] = []
    snap_l: list[int] = []
    t_l: list[float] = []
    a_l: list[float] = []
    ex_l: list[bool] = []
    p_l: list[float] = []
    est_l: list[float] = []
    has_area = True
    stops: dict[str, list[RunStop]] = {c.label: [] for c in crits}
    t_predict = t_crit = 0.0
    n_predicted = 0
    cache: dict[tuple[str, str, int], tuple[float, float | None, float | None]] = {}
    cal_l: list[float] = []
    has_cal = True

    from tqdm import tqdm

    bar = tqdm(jobs, total=len(jobs), unit="run", desc=f"evaluate ({protocol})",
               file=sys.stderr, disable=not progress, dynamic_ncols=True)
    for st, file, snaps in bar:
        rec: RunRecord = st.run(file)
        idx = [i for i in snaps if 0 <= i < rec.n_snapshots]
        if len(idx) != len(snaps):
            raise EvaluationError(f"{st.path / file}: manifest lists snapshots the run file does not hold")
        where = str(st.path)
        todo = [k for k, i in enumerate(idx) if (where, file, i) not in cache]
        # a run of up to _PREDICT_CHUNK_BYTES of cells: its maps built once, predicted in one call
        # and observed by the criteria; a larger one (a large building's: 722 maps of 22 M cells)
        # is built from its file a chunk at a time for the model and a map at a time for the
        # criteria, so that it never holds all its maps in memory
        cells_per_map = max(1, int(rec.cells.shape[1]) * int(rec.cells.shape[2]))
        grids = [rec.grid(i) for i in idx] if len(idx) * cells_per_map <= _PREDICT_CHUNK_BYTES else None
        chunk = max(_PREDICT_CHUNK_MIN, _PREDICT_CHUNK_BYTES // cells_per_map)
        if chunk < len(todo):
            chunk -= chunk % _PREDICT_CHUNK_MIN  # whole batches of the predictor's usual size
        for c0 in range(0, len(todo), chunk):
            part = todo[c0:c0 + chunk]
            t0 = time.perf_counter()
            out = tuple(predictor([_grid_of(rec, idx, grids, k) for k in part]))
            t_predict += time.perf_counter() - t0
            if len(out) not in (2, 3):
                raise EvaluationError(f"predictor: expected (p, area[, p_calibrated]), got {len(out)} values")
            p, a = np.asarray(out[0], np.float64), out[1]
            pc = None if len(out) == 2 or out[2] is None else np.asarray(out[2], np.float64)
            if (p.shape != (len(part),) or (a is not None and np.asarray(a).shape != (len(part),))
                    or (pc is not None and pc.shape != (len(part),))):
                raise EvaluationError(f"predictor: expected {len(part)} predictions, got shape {p.shape}")
            n_predicted += len(part)
            for j, k in enumerate(part):
                cache[(where, file, idx[k])] = (float(p[j]), None if a is None else float(np.asarray(a)[j]),
                                                None if pc is None else float(min(max(pc[j], 0.0), 1.0)))
        preds = [cache[(where, file, i)] for i in idx]
        if any(pa[1] is None for pa in preds):
            has_area = False
        if any(pa[2] is None for pa in preds):
            has_cal = False
        times = rec.times_s[idx]
        areas = rec.area_fraction[idx]
        n_frontiers = _reachable_frontiers(rec, idx)
        t_bar = None if math.isnan(rec.t_bar_s) else float(rec.t_bar_s)
        t0 = time.perf_counter()
        # every criterion sees the maps in one pass, in time order, each map built when it is needed
        inputs = (CriterionInput(time_s=float(times[k]), grid=_grid_of(rec, idx, grids, k), n_frontiers=n_frontiers[k],
                                 p_explored=preds[k][0], area_estimate=preds[k][1], p_calibrated=preds[k][2])
                  for k in range(len(idx)))
        for c, stop in zip(crits, first_stops(crits, inputs, truth=GroundTruth(t_bar_s=t_bar)), strict=True):
            stops[c.label].append(
                run_stop(env=rec.env, run=rec.run, times_s=times, area_fraction=areas, T_s=rec.T_s,
                         t_bar_s=t_bar, stop_index=stop)
            )
        t_crit += time.perf_counter() - t0
        for k, i in enumerate(idx):
            env_l.append(rec.env)
            run_l.append(rec.run)
            snap_l.append(i)
            t_l.append(float(times[k]))
            a_l.append(float(areas[k]))
            ex_l.append(bool(rec.explored[i]))
            p_l.append(preds[k][0])
            cal_l.append(math.nan if preds[k][2] is None else float(preds[k][2]))  # type: ignore[arg-type]
            est_l.append(math.nan if preds[k][1] is None else float(preds[k][1]))  # type: ignore[arg-type]
    bar.close()

    maps = MapTable(
        env=env_l,
        run=np.array(run_l, np.int64),
        snapshot=np.array(snap_l, np.int64),
        t_s=np.array(t_l, np.float64),
        area_fraction=np.array(a_l, np.float64),
        explored=np.array(ex_l, np.bool_),
        p_explored=np.array(p_l, np.float64),
        area_estimate=np.array(est_l, np.float64) if has_area else None,
        p_calibrated=np.array(cal_l, np.float64) if has_cal and cal_l else None,
    )
    ths = tuple(float(t) for t in thetas)
    classification = {th: confusion(maps.explored, maps.p_explored, theta=th) for th in ths}
    keys = maps.run_keys()
    gap = {th: false_explored_area_gap(keys, maps.area_fraction, maps.explored, maps.p_explored, theta=th)
           for th in ths}
    if maps.area_estimate is not None:
        area_overall: AreaErrorSummary | None = summarize_area_errors(area_errors(maps.area_fraction,
                                                                                  maps.area_estimate))
        by_env = area_error_by_env(maps.env, maps.area_fraction, maps.area_estimate)
        bins = area_error_bins(maps.area_fraction, maps.area_estimate, n_bins=n_bins)
    else:
        area_overall, by_env, bins = None, {}, []
        notes.append("The model has no area regressor: no area-estimation figures.")
    n_never = {label: sum(not s.fired for s in ss) for label, ss in stops.items()}
    if any(n_never.values()):
        notes.append("A criterion that never fires within a run is taken to stop at the run's end T "
                     "(t̂ = T, time saved 0, area of the last snapshot): "
                     + ", ".join(f"{k} in {v} run(s)" for k, v in n_never.items() if v) + ".")
    n_no_bar = sum(1 for s in next(iter(stops.values())) if not s.t_bar_known)
    if n_no_bar:
        notes.append(f"{n_no_bar} run(s) have no snapshot labelled explored: their ideal stop is t̄ = T.")
    primary = next((c.label for c in crits if c.name == "cnn" and c.params.get("theta") == 0.5), None)
    if primary is None:
        primary = next((c.label for c in crits if c.needs_model), None)
    source = {
        "data": str(store.path),
        "split": split,
        "extra_data": [str(e.path) for e in extras],
        "snapshot_every_s": every_s,
        "dataset_params": {k: store.metadata.get("params", {}).get(k)
                           for k in ("protocol", "snapshot_every_s", "runs_per_env", "seed", "strategy")},
        "dataset_seeds": store.metadata.get("seeds"),
    }
    return EvaluationResult(
        protocol=protocol,
        source=source,
        maps=maps,
        thetas=ths,
        classification=classification,
        fe_area_gap=gap,
        criteria=[{"label": c.label, "short_label": c.short_label, "name": c.name, "params": c.params, "uses_truth": c.uses_truth,
                   "needs_model": c.needs_model} for c in crits],
        stops=stops,
        primary=primary,
        area_overall=area_overall,
        area_by_env=by_env,
        area_bins=bins,
        notes=notes,
        timing_s={"predict_s": t_predict, "criteria_s": t_crit},
        n_predicted=n_predicted,
        calibration=calibration_summary(maps),
    )


def calibration_summary(maps: MapTable, *, n_bins: int = ECE_BINS) -> dict[str, Any] | None:
    """ECE (15 equal-width bins) and reliability bins of the raw and, if any, the calibrated p_explored."""
    if len(maps) == 0:
        return None
    y = maps.explored.astype(np.float64)
    out: dict[str, Any] = {
        "n_bins": n_bins,
        "n_maps": len(maps),
        "ece_raw": expected_calibration_error(maps.p_explored, y, n_bins=n_bins),
        "reliability_raw": reliability_bins(maps.p_explored, y, n_bins=n_bins),
        "ece_calibrated": None,
        "reliability_calibrated": None,
    }
    if maps.p_calibrated is not None:
        out["ece_calibrated"] = expected_calibration_error(maps.p_calibrated, y, n_bins=n_bins)
        out["reliability_calibrated"] = reliability_bins(maps.p_calibrated, y, n_bins=n_bins)
    return out


def simulate_dataset(
    envs_dir: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    *,
    protocol: str,
    runs_per_env: int,
    seed: int = 0,
    workers: int | None = None,
    progress: bool = False,
) -> DatasetStore:
    """Simulate ``runs_per_env`` explorations of every environment in ``envs_dir`` into ``out_dir``.

    Uses the data set builder (same simulator, labels, baseline end T, deterministic
    seeds, resumable), with the protocol's snapshot period. Evaluate the result with
    ``split=None``: none of these environments is expected to be in the model's training set.
    """
    if protocol not in PROTOCOLS:
        raise EvaluationError(f"protocol: expected one of {', '.join(PROTOCOLS)}, got {protocol!r}")
    from mapcomplete.dataset.build import build_dataset

    build_dataset(envs_dir, out_dir, runs_per_env=runs_per_env, protocol=protocol,  # type: ignore[arg-type]
                  seed=seed, workers=workers, progress=progress)
    return DatasetStore(Path(out_dir))
