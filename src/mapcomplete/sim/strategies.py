"""Exploration strategies: which frontier the robot drives to next.

A strategy is built from the :data:`STRATEGIES` registry by name with keyword
options, gets ``reset(rng)`` at the start of a run and ``select(frontiers,
distances_m, observation) -> int`` at every goal selection. ``distances_m[i]`` is
the path length from the robot to the closest reachable cell of frontier ``i``
(metres). Frontiers the robot cannot reach are never passed in. A strategy with
``nearest_only = True`` receives the exact distance of the nearest frontier and
``inf`` for the others (the planner stops its search early).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from mapcomplete._registry import Registry
from mapcomplete.errors import ConfigError, SimulationError
from mapcomplete.grid import Cell, OccupancyGrid
from mapcomplete.sim.frontiers import Frontier
from mapcomplete.sim.observation import Observation

__all__ = [
    "Strategy",
    "STRATEGIES",
    "NearestFrontier",
    "UtilityFrontier",
    "SaliencyFrontier",
    "ScoreFn",
    "make_strategy",
]

#: a function from the partial map to a [rows, cols] float32 score in [0, 1]
ScoreFn = Callable[[OccupancyGrid], NDArray[np.float32]]


class Strategy(Protocol):
    nearest_only: bool

    def reset(self, rng: np.random.Generator) -> None: ...

    def select(self, frontiers: Sequence[Frontier], distances_m: NDArray[np.float64],
               observation: Observation) -> int: ...


STRATEGIES: Registry[Callable[..., Strategy]] = Registry("exploration strategy")


def _check_nonneg(owner: str, name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (value >= 0) \
            or not np.isfinite(value):
        raise ConfigError(f"{owner}: {name} must be a finite number >= 0, got {value!r}")
    return float(value)


def _pick_min(cost: NDArray[np.float64], tie_m: float, rng: np.random.Generator | None) -> int:
    best = float(np.min(cost))
    ties = np.flatnonzero(cost <= best + tie_m)
    if ties.size == 1 or rng is None:
        return int(ties[0])
    return int(ties[rng.integers(ties.size)])


class NearestFrontier:
    """Yamauchi's nearest frontier (explore_lite with gain scale 0): the shortest path wins.

    Frontiers within ``tie_tolerance_m`` of the best distance are ties, broken at random
    with the run's generator.
    """

    nearest_only = True

    def __init__(self, *, tie_tolerance_m: float = 0.05) -> None:
        self.tie_tolerance_m = _check_nonneg("nearest", "tie_tolerance_m", tie_tolerance_m)
        self._rng: np.random.Generator | None = None

    def reset(self, rng: np.random.Generator) -> None:
        self._rng = rng

    def select(self, frontiers: Sequence[Frontier], distances_m: NDArray[np.float64],
               observation: Observation) -> int:
        if len(frontiers) == 0:
            raise SimulationError("nearest: no frontier to choose from")
        return _pick_min(np.asarray(distances_m, np.float64), self.tie_tolerance_m, self._rng)


class UtilityFrontier:
    """Information gain over distance: maximise ``gain_m2 / (distance_m + distance_offset_m)``.

    ``gain_m2`` is the unknown area within ``gain_radius_m`` of the frontier's goal cell.
    """

    nearest_only = False

    def __init__(self, *, gain_radius_m: float = 3.0, distance_offset_m: float = 1.0) -> None:
        self.gain_radius_m = _check_nonneg("utility", "gain_radius_m", gain_radius_m)
        self.distance_offset_m = _check_nonneg("utility", "distance_offset_m", distance_offset_m)
        if self.distance_offset_m == 0:
            raise ConfigError("utility: distance_offset_m must be > 0")

    def reset(self, rng: np.random.Generator) -> None:
        self._rng = rng

    def select(self, frontiers: Sequence[Frontier], distances_m: NDArray[np.float64],
               observation: Observation) -> int:
        if len(frontiers) == 0:
            raise SimulationError("utility: no frontier to choose from")
        grid = observation.grid
        unknown = (grid.cells == int(Cell.UNKNOWN)).astype(np.int64)
        sat = np.zeros((unknown.shape[0] + 1, unknown.shape[1] + 1), np.int64)
        sat[1:, 1:] = unknown.cumsum(0).cumsum(1)
        k = int(round(self.gain_radius_m / grid.resolution_m))
        gains = np.empty(len(frontiers))
        for i, f in enumerate(frontiers):
            r, c = f.goal
            r0, r1 = max(0, r - k), min(unknown.shape[0], r + k + 1)
            c0, c1 = max(0, c - k), min(unknown.shape[1], c + k + 1)
            gains[i] = (sat[r1, c1] - sat[r0, c1] - sat[r1, c0] + sat[r0, c0]) * grid.cell_area_m2
        d = np.asarray(distances_m, np.float64)
        utility = gains / (d + self.distance_offset_m)
        utility[~np.isfinite(d)] = -np.inf
        return int(np.argmax(utility))


class SaliencyFrontier:
    """Distance weighted by a score map (e.g. Grad-CAM saliency from a completeness model).

    ``score_fn(grid)`` returns a [rows, cols] float32 array in [0, 1] for the partial map;
    it is called at most once every ``query_every_s`` simulated seconds (the last map is
    reused in between). Each frontier scores the mean of the map over its cells; the
    chosen frontier minimises ``distance_m / (1 + weight * score)`` (with ``weight = 4``
    a fully salient frontier counts as five times closer). The simulator itself never
    imports torch: the model layer passes the function in.
    """

    nearest_only = False

    def __init__(self, *, score_fn: ScoreFn, query_every_s: float = 30.0, weight: float = 4.0,
                 tie_tolerance_m: float = 0.05) -> None:
        if not callable(score_fn):
            raise ConfigError(f"saliency: score_fn must be callable, got {score_fn!r}")
        self.score_fn = score_fn
        self.query_every_s = _check_nonneg("saliency", "query_every_s", query_every_s)
        self.weight = _check_nonneg("saliency", "weight", weight)
        self.tie_tolerance_m = _check_nonneg("saliency", "tie_tolerance_m", tie_tolerance_m)
        self._scores: NDArray[np.float32] | None = None
        self._last_query_s = -np.inf
        self._rng: np.random.Generator | None = None
        self.n_queries = 0

    def reset(self, rng: np.random.Generator) -> None:
        self._rng = rng
        self._scores = None
        self._last_query_s = -np.inf
        self.n_queries = 0

    def _score_map(self, observation: Observation) -> NDArray[np.float32]:
        if self._scores is None or observation.time_s - self._last_query_s >= self.query_every_s:
            grid = observation.grid
            scores = np.asarray(self.score_fn(grid), dtype=np.float32)
            if scores.shape != grid.shape:
                raise SimulationError(
                    f"saliency: score_fn returned shape {scores.shape}, expected the map's {grid.shape}"
                )
            if not np.all(np.isfinite(scores)) or scores.min() < 0 or scores.max() > 1:
                raise SimulationError("saliency: score_fn must return finite values in [0, 1]")
            self._scores = scores
            self._last_query_s = observation.time_s
            self.n_queries += 1
        return self._scores

    def select(self, frontiers: Sequence[Frontier], distances_m: NDArray[np.float64],
               observation: Observation) -> int:
        if len(frontiers) == 0:
            raise SimulationError("saliency: no frontier to choose from")
        scores = self._score_map(observation)
        s = np.array([float(scores[f.cells[:, 0], f.cells[:, 1]].mean()) for f in frontiers])
        cost = np.asarray(distances_m, np.float64) / (1.0 + self.weight * s)
        return _pick_min(cost, self.tie_tolerance_m, self._rng)


STRATEGIES.add("nearest", NearestFrontier)
STRATEGIES.add("utility", UtilityFrontier)
STRATEGIES.add("saliency", SaliencyFrontier)


def make_strategy(strategy: str | Strategy, strategy_kwargs: dict[str, Any] | None = None) -> Strategy:
    """A strategy object from a registry name (with options) or an object passed through."""
    if isinstance(strategy, str):
        factory = STRATEGIES.get(strategy)
        try:
            return factory(**(strategy_kwargs or {}))
        except TypeError as exc:
            raise ConfigError(f"strategy {strategy!r}: bad options {strategy_kwargs!r}: {exc}") from None
    if strategy_kwargs:
        raise ConfigError("strategy_kwargs are only used with a strategy name")
    if not (hasattr(strategy, "select") and hasattr(strategy, "reset")):
        raise ConfigError(f"strategy: expected a registry name or an object with reset/select, got {strategy!r}")
    return strategy
