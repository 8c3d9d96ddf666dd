"""Saliency-guided exploration: the score function that the simulator's ``saliency`` strategy calls.

The simulator (:class:`mapcomplete.sim.strategies.SaliencyFrontier`) never imports
torch; it takes a ``score_fn(grid) -> [rows, cols] float32 in [0, 1]`` and scores
each frontier by the mean of that map over the frontier's cells, choosing the
frontier that minimises ``distance_m / (1 + weight * score)``.

Frontier cells are free cells at the edge of the known map, while Grad-CAM heat
for the not-explored class tends to sit on the unknown side of them. So
:class:`SaliencyScoreFn` spreads the heat: each cell gets the highest heat within
``spread_m`` of it along each axis (a square max filter, separable and fast on large
maps). A frontier then scores the saliency *next to* it, as in
:func:`mapcomplete.model.regions.rank_frontiers`. With ``spread_m=0`` the raw heat
is returned.

Typical use::

    from mapcomplete.model.guided import guided_strategy_kwargs
    from mapcomplete.sim import run_exploration
    run = run_exploration(env, config, seed=0, strategy="saliency",
                          strategy_kwargs=guided_strategy_kwargs(estimator, query_every_s=30.0))
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from mapcomplete.errors import ConfigError, GridError
from mapcomplete.grid import OccupancyGrid
from mapcomplete.model.regions import check_nonnegative_finite
from mapcomplete.model.saliency import SALIENCY_TARGETS, SaliencyTarget, saliency_heat

__all__ = ["SaliencyScoreFn", "saliency_score_fn", "guided_strategy_kwargs"]


@dataclass
class SaliencyScoreFn:
    """Callable ``grid -> [rows, cols] float32 in [0, 1]``: spread Grad-CAM heat of the not-explored class.

    Counts its calls and the wall time they took (``n_calls``, ``total_time_s``) and keeps
    the last ``p_explored`` the classifier gave, for reports.
    """

    model: Any
    image_size: int | None = None
    target: SaliencyTarget = "class_logit"
    mask_obstacles: bool = True
    spread_m: float = 1.0
    n_calls: int = field(default=0, init=False)
    total_time_s: float = field(default=0.0, init=False)
    last_p_explored: float | None = field(default=None, init=False)
    _lock: threading.Lock = field(default_factory=threading.Lock, init=False, repr=False)

    def __post_init__(self) -> None:
        if self.target not in SALIENCY_TARGETS:
            raise ConfigError(f"target: expected one of {list(SALIENCY_TARGETS)}, got {self.target!r}")
        try:
            self.spread_m = check_nonnegative_finite("spread_m", self.spread_m)
        except GridError as exc:
            raise ConfigError(str(exc)) from None

    def __call__(self, grid: OccupancyGrid) -> NDArray[np.float32]:
        t0 = time.perf_counter()
        heat, _, _, p = saliency_heat(
            self.model, grid, image_size=self.image_size, target=self.target,
            mask_obstacles=self.mask_obstacles,
        )
        k = int(round(self.spread_m / grid.resolution_m))
        if k > 0:
            heat = ndimage.maximum_filter(heat, size=2 * k + 1, mode="constant", cval=0.0)
        out = np.clip(heat, 0.0, 1.0).astype(np.float32, copy=False)
        with self._lock:
            self.n_calls += 1
            self.total_time_s += time.perf_counter() - t0
            self.last_p_explored = p
        return out

    def stats(self) -> dict[str, Any]:
        """JSON-able call statistics."""
        with self._lock:
            return {
                "n_calls": self.n_calls,
                "total_time_s": self.total_time_s,
                "mean_time_s": self.total_time_s / self.n_calls if self.n_calls else None,
            }


def saliency_score_fn(
    model: Any,
    *,
    image_size: int | None = None,
    target: SaliencyTarget = "class_logit",
    mask_obstacles: bool = True,
    spread_m: float = 1.0,
) -> SaliencyScoreFn:
    """The score function for the simulator's ``saliency`` strategy.

    ``model``: a ``CompletenessEstimator`` or a classifier/two-head network in eval mode
    (see :func:`mapcomplete.model.saliency.compute_saliency`); ``spread_m`` (m, >= 0):
    half-side of the square max filter applied to the heat (0: raw heat).
    """
    return SaliencyScoreFn(
        model=model, image_size=image_size, target=target, mask_obstacles=mask_obstacles,
        spread_m=spread_m,
    )


def guided_strategy_kwargs(
    model: Any,
    *,
    query_every_s: float = 30.0,
    weight: float = 4.0,
    image_size: int | None = None,
    target: SaliencyTarget = "class_logit",
    spread_m: float = 1.0,
) -> dict[str, Any]:
    """``strategy_kwargs`` for ``run_exploration(..., strategy="saliency")``.

    ``query_every_s``: simulated seconds between model queries; ``weight``: a frontier with
    score 1 counts as ``1 + weight`` times closer.
    """
    return {
        "score_fn": saliency_score_fn(model, image_size=image_size, target=target, spread_m=spread_m),
        "query_every_s": query_every_s,
        "weight": weight,
    }
