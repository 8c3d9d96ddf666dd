"""How much is left: the building's total free area and the free area still unseen, from Â.

The model's Â estimates the explored-area fraction ``A_t`` = (ground-truth free area already
known) / (ground-truth free area). The map's known free area ``F_t`` (m², its free cells) is the
numerator, so

* estimated total free area ``F̂ = F_t / Â`` and remaining free area ``R̂ = F̂ − F_t = F_t (1/Â − 1)``;
* an interval from the validation error of Â (``calibration.json``'s ``area_error``: quantiles
  q_lo, q_hi of ``A_t − Â`` in the map's bin of Â): ``A ∈ [Â + q_lo, Â + q_hi]`` (clipped to
  ``(0, 1]``), so ``R ∈ [F_t (1/A_hi − 1), F_t (1/A_lo − 1)]`` (``None`` for the upper end when
  ``A_lo`` <= :data:`MIN_AREA_FRACTION`: unbounded). The interval allows for the bias of Â in
  that bin, so it need not contain the point estimate R̂;
* below Â = :data:`MIN_AREA_FRACTION` (a map that is only a sliver of the building) no figure
  is given: the ratio would explode.

:class:`CoverageRate` turns the recent growth of ``F_t`` (m²/s over the last ``window_s``
seconds) into an estimated time to completion ``R̂ / rate``. Early in a run the rate is high
and the estimate short; late, coverage slows down (small frontiers, failed goals) and so the
time to completion is a rough, usually optimistic guide, not a promise.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import asdict, dataclass
from typing import Any

from mapcomplete._validation import check_positive_finite
from mapcomplete.errors import ConfigError
from mapcomplete.grid import OccupancyGrid

__all__ = [
    "MIN_AREA_FRACTION",
    "RemainingEstimate",
    "estimate_remaining",
    "known_free_m2",
    "CoverageRate",
    "DEFAULT_RATE_WINDOW_S",
]

#: Below this Â there is no estimate of the total (one scan of a large building).
MIN_AREA_FRACTION = 0.05
#: The window of the recent coverage rate, s.
DEFAULT_RATE_WINDOW_S = 300.0


def known_free_m2(grid: OccupancyGrid) -> float:
    """Free area of the map, m²."""
    return grid.free_m2


@dataclass(frozen=True)
class RemainingEstimate:
    """``estimated_total_free_m2`` F̂, ``remaining_free_m2`` R̂ and its interval (m²; None: unknown/unbounded)."""

    known_free_m2: float
    estimated_total_free_m2: float | None
    remaining_free_m2: float | None
    remaining_free_m2_low: float | None
    remaining_free_m2_high: float | None
    interval: float | None  # nominal coverage of [low, high] (0.9 for the 5 %-95 % quantiles)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _remaining(free_m2: float, a: float) -> float:
    return free_m2 * (1.0 / a - 1.0)


def estimate_remaining(known_free: float, area_estimate: float | None, error_model: Any = None) -> RemainingEstimate:
    """F̂, R̂ and (with an :class:`~mapcomplete.model.calibration.AreaErrorModel`) R's interval."""
    free = float(known_free)
    if area_estimate is None or not math.isfinite(float(area_estimate)) or not math.isfinite(free) or free < 0:
        return RemainingEstimate(free, None, None, None, None, None)
    a = min(float(area_estimate), 1.0)
    if a < MIN_AREA_FRACTION:
        return RemainingEstimate(free, None, None, None, None, None)
    total = free / a
    rem = total - free
    low = high = None
    cover = None
    if error_model is not None:
        qs = error_model.quantiles_for(a)
        q_lo, q_hi = float(qs[0]), float(qs[-1])
        a_hi = min(1.0, a + q_hi)
        a_lo = min(1.0, a + q_lo)
        low = _remaining(free, a_hi) if a_hi > MIN_AREA_FRACTION else None
        high = _remaining(free, a_lo) if a_lo > MIN_AREA_FRACTION else None
        if low is not None:
            low = max(0.0, low)
        cover = float(error_model.quantiles[-1] - error_model.quantiles[0])
    return RemainingEstimate(free, total, rem, low, high, cover)


class CoverageRate:
    """Recent coverage rate (m² of free area per s over the last ``window_s``) and time to completion.

    :meth:`update` takes each map's time and known free area in time order and returns
    ``(rate_m2_per_s, eta_s)`` for a given remaining area: the rate is measured against the
    latest observation at least ``window_s`` old (or the first one, while the run is younger),
    needs at least ``min_span_s`` of history, and the time to completion is ``remaining / rate``
    (``None`` when the rate is not positive or the remaining area unknown).
    """

    def __init__(self, window_s: float = DEFAULT_RATE_WINDOW_S, *, min_span_s: float = 30.0) -> None:
        self.window_s = check_positive_finite("window_s", window_s, exc=ConfigError)
        self.min_span_s = check_positive_finite("min_span_s", min_span_s, exc=ConfigError)
        self._hist: deque[tuple[float, float]] = deque()

    def reset(self) -> None:
        self._hist.clear()

    def update(self, time_s: float, free_m2: float, remaining_m2: float | None = None) -> tuple[float | None, float | None]:
        t = float(time_s)
        hist = self._hist
        if hist and t < hist[-1][0]:
            self.reset()
        limit = t - self.window_s
        while len(hist) >= 2 and hist[1][0] <= limit:
            hist.popleft()
        rate: float | None = None
        if hist:
            t0, f0 = hist[0]
            span = t - t0
            if span >= self.min_span_s:
                rate = max(0.0, (float(free_m2) - f0) / span)
        hist.append((t, float(free_m2)))
        eta = None
        if rate is not None and rate > 0.0 and remaining_m2 is not None:
            eta = float(remaining_m2) / rate
        return rate, eta
