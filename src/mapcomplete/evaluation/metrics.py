"""Evaluation metrics as pure functions of arrays (no I/O, no plotting).

Notation of the reference: ``T`` is the time the baseline criterion ends a run,
``t̄`` the ideal stop (the first snapshot labelled explored), ``t̂`` the stop a
criterion chooses, ``A_t`` the explored-area fraction of the map at time t and
``Â_t`` the model's estimate of it.

* classification at threshold θ (a map is predicted explored when ``p_explored >= θ``):
  TE/FE/TN/FN counts and % of maps, accuracy, precision TE/(TE+FE), recall TE/(TE+FN);
* per run: ``Δt̂ = |T − t̂| / T`` (time saved), ``Δt̄ = |T − t̄| / T`` (ideal time
  saved), ``err_t = |t̄ − t̂| / T``, area missed ``1 − A_t̂``, stopped too early ``t̂ < t̄``;
* area estimation: ``err_A = |A_t − Â_t|`` per map, by environment, binned against A_t.

Conventions (reported with every table): when a criterion never fires in a run,
``t̂ := T`` (the run goes on to the baseline's end) and ``A_t̂`` is the area of the
run's last snapshot; when no snapshot of a run is labelled explored, ``t̄ := T``.
A figure that is undefined (precision with no map predicted explored, an empty
bin) is ``None``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mapcomplete.errors import EvaluationError

__all__ = [
    "Confusion",
    "confusion",
    "RunStop",
    "run_stop",
    "StopSummary",
    "summarize_stops",
    "summarize_stops_by_env",
    "AreaErrorSummary",
    "area_errors",
    "summarize_area_errors",
    "area_error_by_env",
    "AreaBin",
    "area_error_bins",
    "false_explored_area_gap",
    "pareto_front",
]

_TIME_TOL_S = 1e-6


def _ratio(num: float, den: float) -> float | None:
    return None if den == 0 else num / den


def _vector(name: str, values: ArrayLike, *, dtype: Any = np.float64) -> NDArray[Any]:
    arr = np.asarray(values)
    if arr.ndim != 1:
        raise EvaluationError(f"{name}: expected a 1-D array, got shape {arr.shape}")
    try:
        out = arr.astype(dtype, copy=False)
    except (TypeError, ValueError):
        raise EvaluationError(f"{name}: expected numbers, got dtype {arr.dtype}") from None
    if out.dtype.kind == "f" and not np.isfinite(out).all():
        raise EvaluationError(f"{name}: contains NaN or infinite values")
    return out


def _same_length(**arrays: NDArray[Any]) -> int:
    lengths = {k: int(v.shape[0]) for k, v in arrays.items()}
    if len(set(lengths.values())) > 1:
        raise EvaluationError(f"arrays of different lengths: {lengths}")
    return next(iter(lengths.values()))


# ---------------------------------------------------------------- classification
@dataclass(frozen=True)
class Confusion:
    """Confusion counts of the explored/not-explored classification at ``theta``."""

    theta: float
    te: int  # true explored: label explored, predicted explored
    fe: int  # false explored: label not-explored, predicted explored (the harmful error)
    tn: int  # true not-explored
    fn: int  # false not-explored: label explored, predicted not-explored

    @property
    def n(self) -> int:
        return self.te + self.fe + self.tn + self.fn

    def pct(self, count: int) -> float | None:
        """``count`` as a percentage of all maps."""
        r = _ratio(100.0 * count, self.n)
        return r

    @property
    def accuracy(self) -> float | None:
        return _ratio(self.te + self.tn, self.n)

    @property
    def precision(self) -> float | None:
        return _ratio(self.te, self.te + self.fe)

    @property
    def recall(self) -> float | None:
        return _ratio(self.te, self.te + self.fn)

    def as_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = asdict(self)
        d.update(
            n_maps=self.n,
            te_pct=self.pct(self.te),
            fe_pct=self.pct(self.fe),
            tn_pct=self.pct(self.tn),
            fn_pct=self.pct(self.fn),
            accuracy=self.accuracy,
            precision=self.precision,
            recall=self.recall,
        )
        return d


def confusion(explored: ArrayLike, p_explored: ArrayLike, *, theta: float) -> Confusion:
    """Confusion counts: label ``explored`` (bool per map) against ``p_explored >= theta``."""
    if isinstance(theta, bool) or not isinstance(theta, (int, float)) or not 0.0 < float(theta) <= 1.0:
        raise EvaluationError(f"theta: expected a threshold in (0, 1], got {theta!r}")
    truth = _vector("explored", explored, dtype=np.bool_)
    p = _vector("p_explored", p_explored)
    _same_length(explored=truth, p_explored=p)
    if ((p < 0.0) | (p > 1.0)).any():
        raise EvaluationError("p_explored: values must be probabilities in [0, 1]")
    pred = p >= float(theta)
    return Confusion(
        theta=float(theta),
        te=int(np.count_nonzero(truth & pred)),
        fe=int(np.count_nonzero(~truth & pred)),
        tn=int(np.count_nonzero(~truth & ~pred)),
        fn=int(np.count_nonzero(truth & ~pred)),
    )


def false_explored_area_gap(
    run_ids: ArrayLike, area_fraction: ArrayLike, explored: ArrayLike, p_explored: ArrayLike, *, theta: float
) -> float | None:
    """Mean of ``A(first truly explored map of the run) − A(FE map)`` over the FE maps.

    The reference's measure of how much an FE costs (2.51 % there). FE maps of runs
    without any explored snapshot are compared with ``A = 1``. ``None`` without FE.
    Maps must be given in time order within each run.
    """
    ids = np.asarray(run_ids)
    a = _vector("area_fraction", area_fraction)
    truth = _vector("explored", explored, dtype=np.bool_)
    p = _vector("p_explored", p_explored)
    if ids.ndim != 1:
        raise EvaluationError(f"run_ids: expected a 1-D array, got shape {ids.shape}")
    _same_length(run_ids=ids, area_fraction=a, explored=truth, p_explored=p)
    fe = ~truth & (p >= theta)
    if not fe.any():
        return None
    gaps = []
    for rid in np.unique(ids[fe]):
        in_run = ids == rid
        first = a[in_run & truth]
        ref = float(first[0]) if first.size else 1.0
        gaps.extend(ref - a[in_run & fe])
    return float(np.mean(gaps))


# ---------------------------------------------------------------- stopping
@dataclass(frozen=True)
class RunStop:
    """Where one criterion stopped one run, and what that stop saved and cost."""

    env: str
    run: int
    T_s: float  # baseline end of the run
    t_bar_s: float  # ideal stop used for the figures (T when no snapshot is explored)
    t_bar_known: bool  # False when no snapshot of the run is labelled explored
    t_hat_s: float  # the criterion's stop (T when it never fired)
    fired: bool
    stop_index: int | None
    area_at_stop: float  # A_t̂
    delta_t_hat: float  # |T - t̂| / T
    delta_t_bar: float  # |T - t̄| / T
    err_t: float  # |t̄ - t̂| / T
    area_missed: float  # 1 - A_t̂
    early: bool  # t̂ < t̄

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def run_stop(
    *,
    env: str,
    run: int,
    times_s: ArrayLike,
    area_fraction: ArrayLike,
    T_s: float,
    t_bar_s: float | None,
    stop_index: int | None,
) -> RunStop:
    """The stopping figures of one run stopped at snapshot ``stop_index`` (``None``: never)."""
    times = _vector("times_s", times_s)
    area = _vector("area_fraction", area_fraction)
    n = _same_length(times_s=times, area_fraction=area)
    if n == 0:
        raise EvaluationError(f"run {env}/{run}: no snapshot")
    if (np.diff(times) < 0).any():
        raise EvaluationError(f"run {env}/{run}: times_s must not decrease")
    if isinstance(T_s, bool) or not math.isfinite(float(T_s)) or float(T_s) <= 0.0:
        raise EvaluationError(f"run {env}/{run}: T_s must be a finite time > 0 s, got {T_s!r}")
    T = float(T_s)
    known = t_bar_s is not None and math.isfinite(float(t_bar_s))
    t_bar = float(t_bar_s) if known and t_bar_s is not None else T
    if stop_index is None:
        fired, t_hat, a_hat = False, T, float(area[-1])
    else:
        if isinstance(stop_index, bool) or not isinstance(stop_index, (int, np.integer)) or not 0 <= stop_index < n:
            raise EvaluationError(f"run {env}/{run}: stop_index {stop_index!r} is not a snapshot index in [0, {n})")
        fired, t_hat, a_hat = True, float(times[stop_index]), float(area[stop_index])
    return RunStop(
        env=env,
        run=int(run),
        T_s=T,
        t_bar_s=t_bar,
        t_bar_known=known,
        t_hat_s=t_hat,
        fired=fired,
        stop_index=None if stop_index is None else int(stop_index),
        area_at_stop=a_hat,
        delta_t_hat=abs(T - t_hat) / T,
        delta_t_bar=abs(T - t_bar) / T,
        err_t=abs(t_bar - t_hat) / T,
        area_missed=1.0 - a_hat,
        early=t_hat < t_bar - _TIME_TOL_S,
    )


@dataclass(frozen=True)
class StopSummary:
    """Means over runs of the per-run stopping figures (fractions, not %)."""

    n_runs: int
    delta_t_hat: float
    delta_t_hat_std: float
    delta_t_bar: float
    err_t: float
    area_missed: float
    area_missed_max: float
    n_early: int
    n_never_fired: int
    n_no_t_bar: int
    t_hat_s: float  # mean stop time, s

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def summarize_stops(stops: Sequence[RunStop]) -> StopSummary:
    """Mean figures over ``stops`` (every run weighs the same)."""
    if not stops:
        raise EvaluationError("summarize_stops: no run to summarise")
    dth = np.array([s.delta_t_hat for s in stops])
    missed = np.array([s.area_missed for s in stops])
    return StopSummary(
        n_runs=len(stops),
        delta_t_hat=float(dth.mean()),
        delta_t_hat_std=float(dth.std()),
        delta_t_bar=float(np.mean([s.delta_t_bar for s in stops])),
        err_t=float(np.mean([s.err_t for s in stops])),
        area_missed=float(missed.mean()),
        area_missed_max=float(missed.max()),
        n_early=sum(s.early for s in stops),
        n_never_fired=sum(not s.fired for s in stops),
        n_no_t_bar=sum(not s.t_bar_known for s in stops),
        t_hat_s=float(np.mean([s.t_hat_s for s in stops])),
    )


def summarize_stops_by_env(stops: Sequence[RunStop]) -> dict[str, StopSummary]:
    """:func:`summarize_stops` of each environment, environments in name order."""
    envs = sorted({s.env for s in stops})
    return {e: summarize_stops([s for s in stops if s.env == e]) for e in envs}


# ---------------------------------------------------------------- area estimation
def area_errors(area_true: ArrayLike, area_estimate: ArrayLike) -> NDArray[np.float64]:
    """``err_A = |A_t − Â_t|`` of each map."""
    a = _vector("area_true", area_true)
    e = _vector("area_estimate", area_estimate)
    _same_length(area_true=a, area_estimate=e)
    out: NDArray[np.float64] = np.abs(a - e)
    return out


@dataclass(frozen=True)
class AreaErrorSummary:
    n_maps: int
    mean: float
    std: float
    median: float
    max: float

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def summarize_area_errors(errors: ArrayLike) -> AreaErrorSummary:
    err = _vector("errors", errors)
    if err.size == 0:
        raise EvaluationError("summarize_area_errors: no map")
    return AreaErrorSummary(
        n_maps=int(err.size),
        mean=float(err.mean()),
        std=float(err.std()),
        median=float(np.median(err)),
        max=float(err.max()),
    )


def area_error_by_env(
    envs: Sequence[str], area_true: ArrayLike, area_estimate: ArrayLike
) -> dict[str, AreaErrorSummary]:
    """err_A summarised per environment (name order); the mean over maps of each."""
    err = area_errors(area_true, area_estimate)
    names = np.asarray(list(envs), dtype=object)
    if names.shape != err.shape:
        raise EvaluationError(f"envs: expected {err.shape[0]} names, got {names.shape[0]}")
    return {e: summarize_area_errors(err[names == e]) for e in sorted(set(names.tolist()))}


@dataclass(frozen=True)
class AreaBin:
    """err_A of the maps whose A_t lies in ``[lo, hi)`` (the last bin includes 1)."""

    lo: float
    hi: float
    n_maps: int
    mean: float | None
    std: float | None

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def area_error_bins(area_true: ArrayLike, area_estimate: ArrayLike, *, n_bins: int = 10) -> list[AreaBin]:
    """err_A against A_t: ``n_bins`` equal bins over [0, 1], mean and standard deviation each."""
    if isinstance(n_bins, bool) or not isinstance(n_bins, (int, np.integer)) or n_bins < 1:
        raise EvaluationError(f"n_bins: expected an integer >= 1, got {n_bins!r}")
    a = _vector("area_true", area_true)
    err = area_errors(a, area_estimate)
    edges = np.linspace(0.0, 1.0, int(n_bins) + 1)
    idx = np.clip(np.searchsorted(edges, a, side="right") - 1, 0, n_bins - 1)
    out = []
    for b in range(int(n_bins)):
        sel = err[idx == b]
        out.append(
            AreaBin(
                lo=float(edges[b]),
                hi=float(edges[b + 1]),
                n_maps=int(sel.size),
                mean=float(sel.mean()) if sel.size else None,
                std=float(sel.std()) if sel.size else None,
            )
        )
    return out


# ---------------------------------------------------------------- comparison
def pareto_front(time_saved: ArrayLike, area_missed: ArrayLike) -> list[int]:
    """Indices of the points no other point beats: more (or equal) time saved with less
    (or equal) area missed, one of the two strictly. In input order."""
    ts = _vector("time_saved", time_saved)
    am = _vector("area_missed", area_missed)
    _same_length(time_saved=ts, area_missed=am)
    front = []
    for i in range(ts.size):
        dominated = (ts >= ts[i]) & (am <= am[i]) & ((ts > ts[i]) | (am < am[i]))
        if not dominated.any():
            front.append(i)
    return front
