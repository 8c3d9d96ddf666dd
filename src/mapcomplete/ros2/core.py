"""What the ROS 2 node and ``mapcomplete replay`` share, without rclpy or torch.

* :func:`evaluate_map_msg` is the node's whole per-map logic: a
  ``nav_msgs/OccupancyGrid`` message (rclpy's or one deserialised by rosbags;
  the conversion, :func:`mapcomplete.mapio.rosbag.grid_from_msg`, only reads
  attributes) to a :class:`CompletenessSample`.
* :class:`RateGate` keeps one map every ``every_s`` seconds of message time.
* :class:`StopMonitor` feeds samples to a stopping criterion
  (:mod:`mapcomplete.stopping`; by default
  :data:`~mapcomplete.stopping.DEFAULT_ONLINE_CRITERION`), remembers when it first said stop,
  and adds the recent coverage rate and the estimated time to completion to each sample.
* :func:`saliency_image` turns a saliency heat map into the pixels of a
  ``sensor_msgs/Image`` (``mono8`` heat or ``rgb8`` heat over the map).
"""

from __future__ import annotations

import importlib
import math
import time
from dataclasses import asdict, dataclass, replace
from types import ModuleType
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from mapcomplete._validation import check_positive_finite
from mapcomplete.errors import ConfigError, GridError, MapCompleteError
from mapcomplete.grid import Cell, OccupancyGrid
from mapcomplete.grid.ros import DEFAULT_FREE_PCT, DEFAULT_OCCUPIED_PCT
from mapcomplete.mapio.rosbag import grid_from_msg
from mapcomplete.model.remaining import DEFAULT_RATE_WINDOW_S, CoverageRate, known_free_m2
from mapcomplete.stopping import (
    DEFAULT_ONLINE_CRITERION,
    Criterion,
    CriterionInput,
    create_criterion,
    parse_criterion_spec,
    require_area_estimate,
)

__all__ = [
    "DEFAULT_FRONTIER_COUNT_MAX_AGE_S",
    "Ros2UnavailableError",
    "require_rclpy",
    "PredictionLike",
    "EstimatorLike",
    "CompletenessSample",
    "evaluate_grid",
    "evaluate_map_msg",
    "RateGate",
    "StopMonitor",
    "make_criterion",
    "IMAGE_ENCODINGS",
    "saliency_image",
    "image_fields",
]

#: How old (s) the explorer's last frontier count may be and still be the criterion's ``n_frontiers``
#: (the node's ``frontier_count_max_age_s``, ``replay``'s ``--frontier-count-max-age-s``).
DEFAULT_FRONTIER_COUNT_MAX_AGE_S = 30.0

RCLPY_MISSING = "rclpy not found: source your ROS 2 setup.bash (e.g. source /opt/ros/humble/setup.bash)"
#: ``sensor_msgs/Image`` encodings :func:`saliency_image` produces.
IMAGE_ENCODINGS = ("mono8", "rgb8")


class Ros2UnavailableError(MapCompleteError, ImportError):
    """rclpy (or a ROS 2 message package) cannot be imported."""


def require_rclpy(module: str = "rclpy") -> ModuleType:
    """Import ``module`` (rclpy or a ROS 2 message package), or raise :class:`Ros2UnavailableError`."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        what = "rclpy" if module.split(".")[0] == "rclpy" else module.split(".")[0]
        msg = RCLPY_MISSING if what == "rclpy" else f"{what} not found ({exc}): source your ROS 2 setup.bash"
        raise Ros2UnavailableError(msg) from None


class PredictionLike(Protocol):
    """What the node and replay read from ``CompletenessEstimator.predict``."""

    @property
    def p_explored(self) -> float: ...
    @property
    def area_fraction(self) -> float | None: ...
    @property
    def explored(self) -> bool: ...
    @property
    def threshold(self) -> float: ...


class EstimatorLike(Protocol):
    """``mapcomplete.model.infer.CompletenessEstimator`` as seen from here."""

    def predict(self, grid: OccupancyGrid) -> Any: ...


@dataclass(frozen=True)
class CompletenessSample:
    """The completeness of one map: what the node publishes and replay writes per row.

    ``stamp_s`` is the map's time stamp (s), ``p_explored`` the model's probability
    of *explored*, ``explored`` whether ``p_explored >= threshold``,
    ``area_fraction`` the estimate Â of the explored-area fraction (``None`` when the
    model has no area head), ``known_m2``
    the map's free + occupied area (m²), ``latency_ms`` the wall time of the
    evaluation (ms), ``source`` where the map came from, ``judgeable`` whether the map is
    large enough for the model to judge (``Prediction.judgeable``; when ``False``,
    ``explored`` is ``False`` and no criterion that uses the model stops on it).

    How much is left (:mod:`mapcomplete.model.remaining`): ``p_calibrated`` (the calibrated
    p_explored, ``None`` without a ``calibration.json``), ``known_free_m2`` (the map's free area),
    ``estimated_total_free_m2`` (known free / Â), ``remaining_free_m2`` and its interval
    ``remaining_free_m2_low`` / ``_high`` (m²; ``None``: unknown or unbounded), and, filled in by
    :class:`StopMonitor`, ``coverage_rate_m2_s`` (free m² gained per s over the last
    ``rate_window_s``) and ``eta_s`` (remaining / rate: the estimated time to completion, s).
    """

    stamp_s: float
    p_explored: float
    area_fraction: float | None
    explored: bool
    threshold: float
    known_m2: float
    latency_ms: float
    source: str = ""
    judgeable: bool = True
    p_calibrated: float | None = None
    known_free_m2: float | None = None
    estimated_total_free_m2: float | None = None
    remaining_free_m2: float | None = None
    remaining_free_m2_low: float | None = None
    remaining_free_m2_high: float | None = None
    coverage_rate_m2_s: float | None = None
    eta_s: float | None = None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def evaluate_grid(
    estimator: EstimatorLike, grid: OccupancyGrid, *, stamp_s: float, source: str = ""
) -> CompletenessSample:
    """Run ``estimator.predict(grid)`` and collect a :class:`CompletenessSample`."""
    if not isinstance(grid, OccupancyGrid):
        raise GridError(f"grid: expected an OccupancyGrid, got {type(grid).__name__}")
    t0 = time.perf_counter()
    pred = estimator.predict(grid)
    latency_ms = (time.perf_counter() - t0) * 1e3
    p = float(pred.p_explored)
    area = None if pred.area_fraction is None else float(pred.area_fraction)
    if not (math.isfinite(p) and (area is None or math.isfinite(area))):
        raise MapCompleteError(f"{source or 'map'}: the model returned non-finite figures ({p}, {area})")

    def opt(name: str) -> float | None:
        v = getattr(pred, name, None)
        return None if v is None or not math.isfinite(float(v)) else float(v)
    return CompletenessSample(
        stamp_s=float(stamp_s),
        p_explored=p,
        area_fraction=area,
        explored=bool(pred.explored),
        threshold=float(pred.threshold),
        known_m2=float(np.count_nonzero(grid.known_mask)) * grid.cell_area_m2,
        latency_ms=float(getattr(pred, "latency_ms", latency_ms) or latency_ms),
        source=source,
        judgeable=bool(getattr(pred, "judgeable", True)),
        p_calibrated=opt("p_calibrated"),
        known_free_m2=known_free_m2(grid),
        estimated_total_free_m2=opt("estimated_total_free_m2"),
        remaining_free_m2=opt("remaining_free_m2"),
        remaining_free_m2_low=opt("remaining_free_m2_low"),
        remaining_free_m2_high=opt("remaining_free_m2_high"),
    )


def evaluate_map_msg(
    estimator: EstimatorLike,
    msg: Any,
    *,
    occupied_pct: int = DEFAULT_OCCUPIED_PCT,
    free_pct: int = DEFAULT_FREE_PCT,
    source: str = "",
) -> tuple[OccupancyGrid, CompletenessSample]:
    """The node's per-map logic: ``nav_msgs/OccupancyGrid`` message -> (grid, sample).

    The same :func:`grid_from_msg` as bag replay, so rclpy and rosbags messages
    are converted by one piece of code.
    """
    grid, stamp_s = grid_from_msg(msg, occupied_pct=occupied_pct, free_pct=free_pct)
    return grid, evaluate_grid(estimator, grid, stamp_s=stamp_s, source=source)


class RateGate:
    """Lets one map through every ``every_s`` seconds of message time (all when ``None``).

    The first map always passes; a later one passes when its stamp is at least
    ``every_s`` after the last one that passed.
    """

    def __init__(self, every_s: float | None = None) -> None:
        self.every_s = None if every_s is None else check_positive_finite("every_s", every_s, exc=ConfigError)
        self._last_s: float | None = None

    def due(self, stamp_s: float) -> bool:
        """Whether the map stamped ``stamp_s`` should be evaluated; records it if so."""
        if self._last_s is not None and self.every_s is not None and stamp_s < self._last_s + self.every_s - 1e-9:
            return False
        self._last_s = float(stamp_s)
        return True


def make_criterion(spec: str | Criterion | None = None, *, threshold: float | None = None,
                   has_area: bool | None = None) -> Criterion:
    """A criterion from ``NAME[:KEY=VALUE...]`` (e.g. ``cnn``, ``cnn-conservative:k=3``) or as given.

    ``None``: the default online criterion (:data:`~mapcomplete.stopping.DEFAULT_ONLINE_CRITERION`).

    A bare ``cnn``/``cnn-conservative`` takes ``theta = threshold`` when a threshold is given.
    Criteria that need the ground truth (``oracle``) are refused: a robot has none.
    ``has_area=False`` (the model has no area regressor) refuses a criterion with an area gate
    (``sprt:min_area``, ``cnn-conservative:area_threshold``) up front, instead of at the first map.
    """
    if spec is None:
        spec = DEFAULT_ONLINE_CRITERION
    if isinstance(spec, Criterion):
        crit = spec
    elif isinstance(spec, str) and ":" not in spec and threshold is not None and spec.strip() in (
        "cnn", "cnn-conservative"
    ):
        crit = create_criterion(spec.strip(), theta=threshold)
    else:
        crit = parse_criterion_spec(spec)
    if crit.uses_truth:
        raise ConfigError(f"criterion {crit.name!r} needs the ground truth, which a recording does not have")
    if has_area is not None:
        require_area_estimate(crit, has_area=has_area)
    return crit


class StopMonitor:
    """Feeds samples to a stopping criterion; ``stop_sample`` is the first one it stopped at.

    Criterion time is the time since the first sample (``stamp_s - first stamp``).
    ``criterion``: a criterion, a spec, or ``None`` for the default online criterion
    (:data:`~mapcomplete.stopping.DEFAULT_ONLINE_CRITERION`). ``last_sample`` is the latest
    sample with ``coverage_rate_m2_s`` and ``eta_s`` filled in (recent coverage rate over
    ``rate_window_s`` seconds, :class:`~mapcomplete.model.remaining.CoverageRate`).
    """

    def __init__(self, criterion: Criterion | str | None = None, *,
                 rate_window_s: float = DEFAULT_RATE_WINDOW_S) -> None:
        self.criterion = criterion if isinstance(criterion, Criterion) else make_criterion(criterion)
        self.criterion.reset()
        self.start_s: float | None = None
        self.stop_sample: CompletenessSample | None = None
        self.stop_index: int | None = None
        self.last_sample: CompletenessSample | None = None
        self.coverage = CoverageRate(rate_window_s)
        self._count = 0

    def observe(self, sample: CompletenessSample, grid: OccupancyGrid, *, n_frontiers: int | None = None) -> bool:
        """Whether the criterion says stop (latched) after ``sample``. ``n_frontiers``: the
        explorer's count of reachable frontiers, when it reports one (``frontiers`` stops on it)."""
        if self.start_s is None:
            self.start_s = sample.stamp_s
        t_rel = sample.stamp_s - self.start_s
        if t_rel < 0.0:
            raise ConfigError(
                f"{sample.source or 'map'}: time stamp {sample.stamp_s:.3f} s is before the first map "
                f"({self.start_s:.3f} s)"
            )
        area = None if sample.area_fraction is None else max(sample.area_fraction, 0.0)
        p_cal = None if sample.p_calibrated is None else min(max(sample.p_calibrated, 0.0), 1.0)
        obs = CriterionInput(time_s=t_rel, grid=grid, p_explored=min(max(sample.p_explored, 0.0), 1.0),
                             area_estimate=area, judgeable=sample.judgeable, p_calibrated=p_cal,
                             n_frontiers=n_frontiers)
        stop = self.criterion.observe(obs)
        free = sample.known_free_m2 if sample.known_free_m2 is not None else known_free_m2(grid)
        rate, eta = self.coverage.update(t_rel, free, sample.remaining_free_m2)
        sample = replace(sample, known_free_m2=free, coverage_rate_m2_s=rate, eta_s=eta)
        self.last_sample = sample
        if stop and self.stop_sample is None:
            self.stop_sample = sample
            self.stop_index = self._count
        self._count += 1
        return stop

    @property
    def stopped(self) -> bool:
        return self.stop_sample is not None


def _map_grey(grid: OccupancyGrid) -> NDArray[np.uint8]:
    lut = np.empty(len(Cell), np.uint8)
    lut[int(Cell.FREE)] = 254
    lut[int(Cell.UNKNOWN)] = 205
    lut[int(Cell.OCCUPIED)] = 0
    return lut[grid.cells]


def saliency_image(grid: OccupancyGrid, heat: Any, *, encoding: str = "rgb8") -> NDArray[np.uint8]:
    """Pixels of a ``sensor_msgs/Image`` showing the saliency ``heat`` ([rows, cols] in [0, 1]).

    The image is drawn as a map picture is (map_saver, RViz's top view): the top
    row is the grid's last row (largest y). ``mono8``: ``[rows, cols]`` heat × 255.
    ``rgb8``: ``[rows, cols, 3]``, the map in grey (free 254, unknown 205, obstacle 0)
    blended towards red by the heat.
    """
    if encoding not in IMAGE_ENCODINGS:
        raise ConfigError(f"encoding: expected one of {', '.join(IMAGE_ENCODINGS)}, got {encoding!r}")
    h = np.asarray(heat, dtype=np.float64)
    if h.shape != grid.shape:
        raise GridError(f"heat: expected shape {grid.shape} (the grid's), got {h.shape}")
    h = np.clip(np.nan_to_num(h, nan=0.0), 0.0, 1.0)
    if encoding == "mono8":
        return np.ascontiguousarray(np.flipud(np.rint(h * 255.0).astype(np.uint8)))
    grey = _map_grey(grid).astype(np.float64)
    rgb = np.empty(grid.shape + (3,), np.float64)
    rgb[..., 0] = grey * (1.0 - h) + 255.0 * h
    rgb[..., 1] = grey * (1.0 - h)
    rgb[..., 2] = grey * (1.0 - h)
    return np.ascontiguousarray(np.flipud(np.rint(rgb).astype(np.uint8)))


def image_fields(pixels: NDArray[np.uint8], *, encoding: str) -> dict[str, Any]:
    """The fields of a ``sensor_msgs/Image`` holding ``pixels`` (from :func:`saliency_image`)."""
    if encoding not in IMAGE_ENCODINGS:
        raise ConfigError(f"encoding: expected one of {', '.join(IMAGE_ENCODINGS)}, got {encoding!r}")
    arr = np.ascontiguousarray(pixels, dtype=np.uint8)
    channels = 1 if encoding == "mono8" else 3
    if (channels == 1 and arr.ndim != 2) or (channels == 3 and (arr.ndim != 3 or arr.shape[2] != 3)):
        raise GridError(f"pixels: shape {arr.shape} does not fit encoding {encoding!r}")
    return {
        "height": int(arr.shape[0]),
        "width": int(arr.shape[1]),
        "encoding": encoding,
        "is_bigendian": 0,
        "step": int(arr.shape[1]) * channels,
        "data": arr.tobytes(),
    }
