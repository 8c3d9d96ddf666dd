"""``mapcomplete demo``: one exploration, the online stopping criterion, and what it saved.

The demo explores an environment (the built-in office unless one is given),
asks the completeness model about the map every ``snapshot_every_s`` seconds of
simulated time, and lets a stopping criterion (by default
:data:`mapcomplete.stopping.DEFAULT_ONLINE_CRITERION`; ``cnn`` is the per-map θ rule) decide
when it would have stopped. Each map also gets the estimate of how much free area is left
(with its interval when the model has a ``calibration.json``) and the time to completion at
the recent coverage rate; the figure shows them against the truth. The run itself continues to the end so that the
stop can be compared with the reference baseline's end ``T`` and the ideal stop
``t̄`` (first map labelled explored against the ground truth, which the
criterion never sees).
"""

from __future__ import annotations

import dataclasses
import io
import math
import os
import textwrap
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from mapcomplete._io import atomic_write_bytes, atomic_write_json
from mapcomplete._validation import check_int_at_least
from mapcomplete.dataset.labels import label_snapshot
from mapcomplete.envs import Environment, builtin_environment, load_environment
from mapcomplete.errors import ConfigError
from mapcomplete.grid import Cell, OccupancyGrid
from mapcomplete.model.remaining import CoverageRate
from mapcomplete.sim import SimConfig, Snapshot, run_exploration
from mapcomplete.stopping import (
    DEFAULT_ONLINE_CRITERION,
    create_criterion,
    parse_criterion_spec,
    require_area_estimate,
)
from mapcomplete.stopping.base import Criterion, CriterionInput, first_stop

if TYPE_CHECKING:
    from mapcomplete.model.infer import CompletenessEstimator

__all__ = ["DemoRecord", "DemoResult", "demo_stop", "record_demo", "render_demo_figure", "run_demo"]


@dataclass
class DemoResult:
    """Figures of one demo run; times in seconds of simulated exploration."""

    env: str
    seed: int
    criterion: str
    threshold: float
    t_hat_s: float | None  # when the criterion stops (None: it never fired before T)
    T_s: float  # reference baseline end
    t_bar_s: float | None  # ideal stop (first explored map by the ground truth)
    T_frontiers_s: float
    time_saved_fraction: float | None  # (T - t_hat) / T
    area_at_stop_true: float | None
    area_at_stop_estimated: float | None
    p_explored_at_stop: float | None
    free_area_m2: float
    n_maps: int
    wall_time_s: float
    model: str
    figure: str | None = None
    p_calibrated_at_stop: float | None = None
    remaining_at_stop_m2: float | None = None  # estimated free area still unseen at the stop
    remaining_at_stop_low_m2: float | None = None
    remaining_at_stop_high_m2: float | None = None
    remaining_at_stop_true_m2: float | None = None  # free_area_m2 * (1 - A_t) at the stop
    series: dict[str, list[float]] = field(default_factory=dict)

    def to_dict(self, *, with_series: bool = False) -> dict[str, Any]:
        d = asdict(self)
        if not with_series:
            d.pop("series")
        return d


def _resolve_env(env: str | os.PathLike[str] | Environment | None) -> Environment:
    if env is None:
        return builtin_environment("demo")
    if isinstance(env, Environment):
        return env
    return load_environment(env)


def _make_criterion(criterion: str | Criterion | None, threshold: float) -> Criterion:
    """``None``: the default online criterion; a bare ``cnn`` / ``cnn-conservative`` takes θ = threshold."""
    if isinstance(criterion, Criterion):
        return criterion
    spec = DEFAULT_ONLINE_CRITERION if criterion is None else str(criterion).strip()
    if spec in ("cnn", "cnn-conservative"):
        return create_criterion(spec, theta=threshold)
    crit = parse_criterion_spec(spec)
    if crit.uses_truth:
        raise ConfigError(f"criterion {crit.name!r} uses the ground truth; the demo stops as a robot would")
    return crit


def _nan(v: float | None) -> float:
    return math.nan if v is None else float(v)


@dataclass
class DemoRecord:
    """One demo exploration recorded map by map, before any criterion looks at it.

    ``inputs[i]`` is what a criterion sees at map ``i`` (time, map, the explorer's frontier count,
    the model's p / Â / judgeable / calibrated p); ``area_true`` / ``explored_true`` are the map's
    labels by the ground truth (which no criterion sees); ``T_s`` is the reference baseline's end
    (the run's end when the baseline never fired); ``series`` holds the per-map figures of the
    demo's output (times in s, areas in m²). Replaying several criteria on one record
    (:func:`demo_stop`) gives each the stop it would have had online.
    """

    environment: Environment
    seed: int
    model: str
    threshold: float
    inputs: list[CriterionInput]
    area_true: list[float]
    explored_true: list[bool]
    T_s: float
    summary: dict[str, Any]
    series: dict[str, list[float]]

    @property
    def ideal_index(self) -> int | None:
        """Index of t̄, the first map labelled explored at or before T (``None``: none was)."""
        return next((i for i, (o, e) in enumerate(zip(self.inputs, self.explored_true))
                     if e and o.time_s <= self.T_s), None)


def record_demo(
    *,
    env: str | os.PathLike[str] | Environment | None = None,
    seed: int = 0,
    model: str | os.PathLike[str] | None = None,
    threshold: float = 0.5,
    snapshot_every_s: float = 30.0,
    max_time_s: float | None = None,
    progress: Callable[[float], None] | None = None,
    estimator: CompletenessEstimator | None = None,
) -> DemoRecord:
    """Explore ``env`` (the built-in office by default) with the demo's simulator settings and
    record every map's criterion input and truth (no criterion is run). ``estimator``: an opened
    model (then ``model`` and ``threshold`` are not read); by default ``model`` is opened."""
    from mapcomplete.model.infer import CompletenessEstimator

    seed = check_int_at_least("seed", seed, 0, exc=ConfigError)
    environment = _resolve_env(env)
    if estimator is None:
        estimator = CompletenessEstimator.load(model, threshold=threshold)
    threshold = float(estimator.threshold)
    config = SimConfig() if max_time_s is None else dataclasses.replace(SimConfig(), max_time_s=float(max_time_s))
    inputs: list[CriterionInput] = []
    a_true: list[float] = []
    explored_true: list[bool] = []
    keys = ("t_s", "p_explored", "area_estimate", "area_true", "p_calibrated", "remaining_free_m2",
            "remaining_free_m2_low", "remaining_free_m2_high", "remaining_true_m2", "eta_s")
    series: dict[str, list[float]] = {k: [] for k in keys}
    coverage = CoverageRate()
    truth = environment.free_mask

    def observe(snap: Snapshot) -> None:
        if not (snap.grid.known_mask.any()):
            return
        pred = estimator.predict(snap.grid)
        label = label_snapshot(snap.grid.cells, truth, resolution_m=snap.grid.resolution_m)
        inputs.append(CriterionInput(time_s=snap.time_s, grid=snap.grid, n_frontiers=snap.n_frontiers,
                                     p_explored=pred.p_explored, area_estimate=pred.area_fraction,
                                     judgeable=pred.judgeable, p_calibrated=pred.p_calibrated))
        a_true.append(label.area_fraction)
        explored_true.append(label.explored)
        row = {
            "t_s": snap.time_s, "p_explored": pred.p_explored, "area_estimate": _nan(pred.area_fraction),
            "area_true": label.area_fraction, "p_calibrated": _nan(pred.p_calibrated),
            "remaining_free_m2": _nan(pred.remaining_free_m2),
            "remaining_free_m2_low": _nan(pred.remaining_free_m2_low),
            "remaining_free_m2_high": _nan(pred.remaining_free_m2_high),
            "remaining_true_m2": environment.free_area_m2 * (1.0 - label.area_fraction),
            "eta_s": _nan(coverage.update(snap.time_s, _nan(pred.known_free_m2), pred.remaining_free_m2)[1]),
        }
        for k in keys:
            series[k].append(float(row[k]))

    run = run_exploration(environment, config, seed=seed, snapshot_every_s=snapshot_every_s,
                          observer=observe, progress=progress)
    summary = run.summary
    T_s = summary.get("T_baseline_s")
    if T_s is None:
        T_s = float(summary["sim_time_s"])
    return DemoRecord(environment=environment, seed=seed, model=str(estimator.source), threshold=threshold,
                      inputs=inputs, area_true=a_true, explored_true=explored_true, T_s=float(T_s),
                      summary=summary, series=series)


def demo_stop(record: DemoRecord, criterion: str | Criterion | None = None, *, threshold: float | None = None) -> int | None:
    """Index of the map at which ``criterion`` (a spec, a criterion, or ``None`` for the default)
    stops on ``record``; ``None`` when it does not stop at or before T (the reference compares
    against a run that ends at T: stops after T do not count)."""
    crit = _make_criterion(criterion, record.threshold if threshold is None else threshold)
    i = first_stop(crit, record.inputs)
    return i if i is not None and record.inputs[i].time_s <= record.T_s else None


def run_demo(
    *,
    env: str | os.PathLike[str] | Environment | None = None,
    seed: int = 0,
    model: str | os.PathLike[str] | None = None,
    threshold: float = 0.5,
    criterion: str | Criterion | None = None,
    snapshot_every_s: float = 30.0,
    max_time_s: float | None = None,
    out_dir: str | os.PathLike[str] | None = "demo_out",
    progress: Callable[[float], None] | None = None,
) -> DemoResult:
    """Run the demo; writes ``demo.png`` and ``demo.json`` into ``out_dir`` (unless ``None``).

    ``criterion``: a spec ``NAME[:KEY=VALUE...]`` (a bare ``cnn`` / ``cnn-conservative`` takes
    θ = ``threshold``), a criterion, or ``None`` for the default online criterion.
    """
    from mapcomplete.model.infer import CompletenessEstimator

    wall0 = time.perf_counter()
    crit = _make_criterion(criterion, threshold)  # a bad spec fails before the run
    estimator = CompletenessEstimator.load(model, threshold=threshold)
    require_area_estimate(crit, has_area=estimator.has_area, model=str(estimator.source))
    rec = record_demo(env=env, seed=seed, snapshot_every_s=snapshot_every_s, max_time_s=max_time_s,
                      progress=progress, estimator=estimator)
    environment, T_s, ser = rec.environment, rec.T_s, rec.series
    i_hat = demo_stop(rec, crit)
    i_bar = rec.ideal_index
    t_hat = None if i_hat is None else float(ser["t_s"][i_hat])

    def at_stop(key: str) -> float | None:
        return None if i_hat is None or math.isnan(ser[key][i_hat]) else ser[key][i_hat]

    result = DemoResult(
        env=environment.name,
        seed=rec.seed,
        criterion=crit.label,
        threshold=threshold,
        t_hat_s=t_hat,
        T_s=T_s,
        t_bar_s=None if i_bar is None else float(ser["t_s"][i_bar]),
        T_frontiers_s=(float(rec.summary["T_frontiers_s"]) if rec.summary.get("T_frontiers_s") is not None
                       else math.nan),
        time_saved_fraction=None if t_hat is None or T_s <= 0 else (T_s - t_hat) / T_s,
        area_at_stop_true=None if i_hat is None else rec.area_true[i_hat],
        area_at_stop_estimated=at_stop("area_estimate"),
        p_explored_at_stop=None if i_hat is None else ser["p_explored"][i_hat],
        free_area_m2=environment.free_area_m2,
        n_maps=len(rec.inputs),
        wall_time_s=0.0,
        model=rec.model,
        p_calibrated_at_stop=at_stop("p_calibrated"),
        remaining_at_stop_m2=at_stop("remaining_free_m2"),
        remaining_at_stop_low_m2=at_stop("remaining_free_m2_low"),
        remaining_at_stop_high_m2=at_stop("remaining_free_m2_high"),
        remaining_at_stop_true_m2=None if i_hat is None else environment.free_area_m2 * (1.0 - rec.area_true[i_hat]),
        series=ser,
    )
    if out_dir is not None:
        from mapcomplete.model.saliency import compute_saliency

        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        stop_grid = rec.inputs[i_hat].grid if i_hat is not None else rec.inputs[-1].grid
        sal = compute_saliency(estimator, stop_grid)
        fig_path = render_demo_figure(result, stop_grid, sal.heat, out / "demo.png")
        result.figure = str(fig_path)
    result.wall_time_s = time.perf_counter() - wall0
    if out_dir is not None:
        atomic_write_json(Path(out_dir) / "demo.json", {**result.to_dict(with_series=True),
                                                       "sim_summary": _jsonable(rec.summary)})
    return result


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return obj


def _map_rgb(grid: OccupancyGrid) -> NDArray[np.float32]:
    base = np.empty(grid.shape + (3,), np.float32)
    base[grid.cells == int(Cell.UNKNOWN)] = 0.62
    base[grid.cells == int(Cell.FREE)] = 1.0
    base[grid.cells == int(Cell.OCCUPIED)] = 0.08
    return base


def _remaining_panel(ax: Any, result: DemoResult, t_min: NDArray[np.float64],
                     marks: list[tuple[float | None, str, str]]) -> None:
    """How much free area is left: the estimate (and its interval) against the truth."""
    s = result.series
    est = np.asarray(s.get("remaining_free_m2", []), dtype=np.float64)
    true = np.asarray(s.get("remaining_true_m2", []), dtype=np.float64)
    if true.size == t_min.size:
        ax.plot(t_min, true, color="black", ls=":", label="left, truth (m²)")
    if est.size == t_min.size and np.isfinite(est).any():
        ax.plot(t_min, est, color="tab:purple", label="left, estimated: known free · (1/Â − 1)")
        lo = np.asarray(s.get("remaining_free_m2_low", []), dtype=np.float64)
        hi = np.asarray(s.get("remaining_free_m2_high", []), dtype=np.float64)
        if lo.size == t_min.size and np.isfinite(lo).any():
            top = np.where(np.isfinite(hi), hi, np.nanmax(np.concatenate([est, true, lo])) * 1.5)
            ax.fill_between(t_min, lo, top, color="tab:purple", alpha=0.15, lw=0, label="90 % interval")
    for t, _name, colour in marks:
        if t is not None:
            ax.axvline(t / 60.0, color=colour, ls="--", lw=1.2)
    finite = np.concatenate([true[np.isfinite(true)], est[np.isfinite(est)]])
    top_y = float(np.percentile(finite, 98)) * 1.2 if finite.size else 1.0
    ax.set_ylim(0.0, max(top_y, 1.0))
    ax.set_xlabel("exploration time (min)")
    ax.set_ylabel("free area still unseen (m²)")
    title = "how much is left"
    if result.remaining_at_stop_m2 is not None and result.remaining_at_stop_true_m2 is not None:
        title += (f"\nat the stop: ~{result.remaining_at_stop_m2:.0f} m² estimated, "
                  f"{result.remaining_at_stop_true_m2:.0f} m² true")
    ax.set_title(title, fontsize=10)
    ax.legend(loc="upper right", fontsize=8)
    ax.grid(alpha=0.3)


def render_demo_figure(
    result: DemoResult, grid: OccupancyGrid, heat: NDArray[np.float32], out_png: str | os.PathLike[str]
) -> Path:
    """Two panels: the map at the stop with the saliency over it; p_explored and Â over time."""
    from matplotlib import colormaps
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    box = grid.known_bbox()
    if box is None:
        raise ConfigError("render_demo_figure: the map has no known cell")
    m = 4
    r0, r1 = max(0, box[0] - m), min(grid.height, box[1] + m)
    c0, c1 = max(0, box[2] - m), min(grid.width, box[3] + m)
    g = grid.crop(r0, r1, c0, c1)
    h = np.clip(heat[r0:r1, c0:c1], 0.0, 1.0)
    overlay = colormaps["inferno"](h).astype(np.float32)
    overlay[..., 3] = 0.6 * h
    w_m, h_m = g.extent_m
    extent = (g.origin.x, g.origin.x + w_m, g.origin.y, g.origin.y + h_m)

    fig = Figure(figsize=(18.0, 5.2), dpi=110)
    FigureCanvasAgg(fig)
    ax0 = fig.add_subplot(1, 3, 1)
    ax0.imshow(_map_rgb(g), origin="lower", extent=extent, interpolation="nearest")
    ax0.imshow(overlay, origin="lower", extent=extent, interpolation="nearest")
    when = "stop" if result.t_hat_s is not None else "end (criterion never fired)"
    t_show = result.t_hat_s if result.t_hat_s is not None else result.series["t_s"][-1]
    ax0.set_title(f"{result.env}: map at the {when}, t = {t_show / 60:.1f} min\n"
                  "heat = Grad-CAM of 'not-explored'", fontsize=10)
    ax0.set_xlabel("x (m)")
    ax0.set_ylabel("y (m)")

    ax1 = fig.add_subplot(1, 3, 2)
    t_min = np.asarray(result.series["t_s"]) / 60.0
    ax1.plot(t_min, result.series["p_explored"], color="tab:blue", label="p_explored (model)")
    p_cal = np.asarray(result.series.get("p_calibrated", []), dtype=np.float64)
    raw = np.asarray(result.series["p_explored"], dtype=np.float64)
    if p_cal.size == t_min.size and np.isfinite(p_cal).any() and not np.allclose(p_cal, raw, equal_nan=True):
        ax1.plot(t_min, p_cal, color="tab:cyan", lw=1.0, label="p_explored, calibrated")
    ax1.plot(t_min, result.series["area_estimate"], color="tab:orange", label="Â_t (model)")
    ax1.plot(t_min, result.series["area_true"], color="tab:orange", ls=":", label="A_t (ground truth)")
    ax1.axhline(result.threshold, color="tab:blue", ls=":", lw=0.8)
    marks = [(result.t_hat_s, "t̂ (stop)", "tab:green"), (result.t_bar_s, "t̄ (ideal)", "tab:purple"),
             (result.T_s, "T (baseline)", "tab:red")]
    for t, name, colour in marks:
        if t is not None:
            ax1.axvline(t / 60.0, color=colour, ls="--", lw=1.2, label=f"{name} = {t / 60:.1f} min")
    ax1.set_ylim(-0.02, 1.05)
    ax1.set_xlabel("exploration time (min)")
    saved = "" if result.time_saved_fraction is None else f", {100 * result.time_saved_fraction:.0f} % saved"
    ax1.set_title("\n".join(textwrap.wrap(f"online stopping with {result.criterion}{saved}", 70)), fontsize=10)
    ax1.legend(loc="lower right", fontsize=8)
    ax1.grid(alpha=0.3)
    _remaining_panel(fig.add_subplot(1, 3, 3), result, t_min, marks)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    out = Path(out_png)
    atomic_write_bytes(out, buf.getvalue())
    return out
