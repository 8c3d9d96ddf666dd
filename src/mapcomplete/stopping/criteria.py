"""The stopping criteria, registered in :data:`~mapcomplete.stopping.base.CRITERIA`.

========================  ===============================================================
name                      stops at the first snapshot where ...
========================  ===============================================================
``cnn``                   the model's ``p_explored >= theta`` (the reference criterion)
``cnn-conservative``      ``k`` consecutive maps had ``p_explored >= theta``, and/or the
                          area estimate Â_t >= ``area_threshold``
``baseline``              the map image changed by less than ``threshold`` (vector norm of
                          the image difference) over the last ``window_s`` (the reference's
                          baseline that ends every run at T)
``frontiers``             no frontier is left (what frontier explorers do; ``source``: the
                          explorer's count, the map's, or either)
``time-budget``           ``time_s >= budget_s``
``entropy``               the known area (or map entropy) changed by less than ``min_gain``
                          (relative) over the last ``window_s``
``cnn-stall``             ``p_explored >= theta`` while the known area changed by less than
                          ``min_gain`` (relative) over the last ``window_s``
``oracle``                ``time_s >= t̄`` — USES THE GROUND TRUTH, evaluation only
========================  ===============================================================
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any

from mapcomplete._validation import check_fraction, check_int_at_least, check_positive_finite
from mapcomplete.errors import ConfigError, EvaluationError
from mapcomplete.grid import Cell, OccupancyGrid
from mapcomplete.stopping.base import CRITERIA, TIME_TOL_S, Criterion, CriterionInput
from mapcomplete.stopping.mapdiff import (
    count_frontiers,
    known_area_m2,
    map_difference_norm,
    map_entropy_bits,
)

__all__ = [
    "CnnCriterion",
    "ConservativeCnnCriterion",
    "BaselineCriterion",
    "FrontiersCriterion",
    "TimeBudgetCriterion",
    "EntropyCriterion",
    "StallCnnCriterion",
    "OracleCriterion",
]


def _theta(name: str, theta: Any) -> float:
    v = check_fraction(f"criterion {name!r}: theta", theta, exc=ConfigError)
    if v <= 0.0:
        raise ConfigError(f"criterion {name!r}: theta: expected a threshold in (0, 1], got {theta!r}")
    return v


@CRITERIA.register("cnn")
class CnnCriterion(Criterion):
    """Stop at the first map the model classifies explored: ``p_explored >= theta``.

    ``theta`` 0.5 is the reference's setting, 0.8 its conservative one.
    """

    name = "cnn"
    needs_model = True

    def __init__(self, *, theta: float = 0.5, min_time_s: float = 0.0) -> None:
        self.theta = _theta(self.name, theta)
        self._set_min_time(min_time_s)
        super().__init__()

    @property
    def params(self) -> dict[str, Any]:
        return {"theta": self.theta, **self._guard_params()}

    def _observe(self, obs: CriterionInput) -> bool:
        assert obs.p_explored is not None  # checked by Criterion.observe (needs_model)
        return obs.p_explored >= self.theta


@CRITERIA.register("cnn-conservative")
class ConservativeCnnCriterion(Criterion):
    """The reference's suggested conservative variants of ``cnn``.

    ``k`` consecutive observations with ``p_explored >= theta`` and/or (``combine``
    ``"and"``/``"or"``) the area estimate ``Â_t >= area_threshold``. With
    ``area_threshold=None`` only the consecutive-maps rule applies. ``k`` counts
    observations, so its meaning in time depends on the snapshot period; ``hold_s``
    instead asks the explored call to have held for that many seconds (from the first
    observation of the current streak to this one), the same rule at any period.
    With ``hold_s`` set, ``k`` is ignored.
    """

    name = "cnn-conservative"
    needs_model = True

    def __init__(
        self,
        *,
        theta: float = 0.5,
        k: int = 2,
        area_threshold: float | None = None,
        combine: str = "and",
        hold_s: float | None = None,
        min_time_s: float = 0.0,
    ) -> None:
        self.theta = _theta(self.name, theta)
        self._set_min_time(min_time_s)
        self.k = check_int_at_least(f"criterion {self.name!r}: k", k, 1, exc=ConfigError)
        if hold_s is not None and (isinstance(hold_s, bool) or not isinstance(hold_s, (int, float))
                                   or not math.isfinite(hold_s) or hold_s < 0):
            raise ConfigError(f"criterion {self.name!r}: hold_s: expected seconds >= 0 or None, got {hold_s!r}")
        self.hold_s = None if hold_s is None else float(hold_s)
        self.area_threshold = (
            None
            if area_threshold is None
            else check_fraction(f"criterion {self.name!r}: area_threshold", area_threshold, exc=ConfigError)
        )
        if combine not in ("and", "or"):
            raise ConfigError(f"criterion {self.name!r}: combine: expected 'and' or 'or', got {combine!r}")
        self.combine = combine
        super().__init__()

    @property
    def params(self) -> dict[str, Any]:
        out: dict[str, Any] = {"theta": self.theta, "k": self.k, "area_threshold": self.area_threshold,
                               "combine": self.combine}
        if self.hold_s is not None:
            out["hold_s"] = self.hold_s
        return {**out, **self._guard_params()}

    @property
    def needs_area(self) -> bool:
        return self.area_threshold is not None

    def _reset_state(self) -> None:
        self._run = 0
        self._since: float | None = None

    def _observe(self, obs: CriterionInput) -> bool:
        assert obs.p_explored is not None  # checked by Criterion.observe (needs_model)
        explored = obs.p_explored >= self.theta
        self._run = self._run + 1 if explored else 0
        if not explored:
            self._since = None
        elif self._since is None:
            self._since = obs.time_s
        if self.hold_s is None:
            consecutive = self._run >= self.k
        else:
            consecutive = self._since is not None and obs.time_s - self._since >= self.hold_s
        if self.area_threshold is None:
            return consecutive
        if obs.area_estimate is None:
            raise EvaluationError(
                f"criterion {self.name!r} with area_threshold needs the model's area estimate: the input at "
                f"t={obs.time_s:g} s has none (the model has no area regressor?)"
            )
        area_ok = obs.area_estimate >= self.area_threshold
        return (consecutive and area_ok) if self.combine == "and" else (consecutive or area_ok)


class _WindowCriterion(Criterion):
    """Compares each observation with the one ``window_s`` earlier (the latest at or before t − w)."""

    window_s: float

    def _reset_state(self) -> None:
        self._history: deque[tuple[float, Any]] = deque()

    def _reference(self, time_s: float, value: Any) -> Any | None:
        """Push ``value``; return the value observed at or before ``time_s - window_s`` (None if none)."""
        limit = time_s - self.window_s + TIME_TOL_S
        hist = self._history
        # Drop entries that an even later entry also precedes the limit: it is a better reference.
        while len(hist) >= 2 and hist[1][0] <= limit:
            hist.popleft()
        ref = hist[0][1] if hist and hist[0][0] <= limit else None
        hist.append((time_s, value))
        return ref


@CRITERIA.register("baseline")
class BaselineCriterion(_WindowCriterion):
    """The reference baseline: the map image barely changed over the last ``window_s``.

    Stops when ``map_difference_norm(M_t, M_{t-w}, norm=norm) < threshold``, ``M_{t-w}``
    being the latest map observed at least ``window_s`` (default 600 s) earlier. The
    norm and its units are those of the simulator's baseline end T
    (:class:`mapcomplete.sim.BaselineConfig`: ``"l2"`` in metres, ``"l1"`` in m²; the
    default threshold 1.0 m fires once less than about 4 m² became known in the
    window). On 30 s snapshots with the simulator's defaults it reproduces T.
    """

    name = "baseline"

    def __init__(self, *, window_s: float = 600.0, threshold: float = 1.0, norm: str = "l2") -> None:
        self.window_s = check_positive_finite(f"criterion {self.name!r}: window_s", window_s, exc=ConfigError)
        self.threshold = check_positive_finite(f"criterion {self.name!r}: threshold", threshold, exc=ConfigError)
        if norm not in ("l1", "l2"):
            raise ConfigError(f"criterion {self.name!r}: norm: expected 'l1' or 'l2', got {norm!r}")
        self.norm = norm
        super().__init__()

    @property
    def params(self) -> dict[str, Any]:
        return {"window_s": self.window_s, "threshold": self.threshold, "norm": self.norm}

    def _observe(self, obs: CriterionInput) -> bool:
        ref: OccupancyGrid | None = self._reference(obs.time_s, obs.grid)
        if ref is None or not obs.grid.known_mask.any():
            return False
        return map_difference_norm(obs.grid, ref, norm=self.norm) < self.threshold


#: Where ``frontiers`` takes its count from (see :class:`FrontiersCriterion`).
FRONTIER_SOURCES = ("auto", "explorer", "map")


@CRITERIA.register("frontiers")
class FrontiersCriterion(Criterion):
    """Stop when no frontier is left (``n_frontiers <= max_frontiers``).

    ``source`` says whose count decides:

    * ``"auto"`` (default): the explorer's count of reachable frontiers when the input carries
      one (``CriterionInput.n_frontiers``), otherwise the frontiers counted on the map (groups of
      at least ``min_frontier_cells`` free cells next to unknown; reachability not checked);
    * ``"explorer"``: only the explorer's count, i.e. the explorer's own end (explore_lite's
      "no frontiers left"); an input without a count is no stop. This is what a composite such as
      ``cnn:theta=0.8|frontiers:source=explorer`` was measured with in simulation, and what keeps
      it from stopping a robot whose first map is a closed room when no count is available;
    * ``"map"``: always the map's frontiers, even when a count is given.

    A map without any free cell (nothing seen yet) never stops.
    """

    name = "frontiers"

    def __init__(self, *, max_frontiers: int = 0, min_frontier_cells: int = 3, source: str = "auto") -> None:
        self.max_frontiers = check_int_at_least(
            f"criterion {self.name!r}: max_frontiers", max_frontiers, 0, exc=ConfigError
        )
        self.min_frontier_cells = check_int_at_least(
            f"criterion {self.name!r}: min_frontier_cells", min_frontier_cells, 1, exc=ConfigError
        )
        if source not in FRONTIER_SOURCES:
            raise ConfigError(
                f"criterion {self.name!r}: source: expected one of {', '.join(FRONTIER_SOURCES)}, got {source!r}"
            )
        self.source = str(source)
        super().__init__()

    @property
    def params(self) -> dict[str, Any]:
        # ``source`` only when it is not the default, so the labels of plain ``frontiers`` stay as they were
        extra = {} if self.source == "auto" else {"source": self.source}
        return {"max_frontiers": self.max_frontiers, "min_frontier_cells": self.min_frontier_cells, **extra}

    def _observe(self, obs: CriterionInput) -> bool:
        if obs.grid.count(Cell.FREE) == 0:
            return False
        n = None if self.source == "map" else obs.n_frontiers
        if n is None:
            if self.source == "explorer":
                return False
            n = count_frontiers(obs.grid, min_cells=self.min_frontier_cells)
        return n <= self.max_frontiers


@CRITERIA.register("time-budget")
class TimeBudgetCriterion(Criterion):
    """Stop once the exploration has run for ``budget_s`` seconds."""

    name = "time-budget"

    def __init__(self, *, budget_s: float = 1800.0) -> None:
        self.budget_s = check_positive_finite(f"criterion {self.name!r}: budget_s", budget_s, exc=ConfigError)
        super().__init__()

    @property
    def params(self) -> dict[str, Any]:
        return {"budget_s": self.budget_s}

    def _observe(self, obs: CriterionInput) -> bool:
        return obs.time_s >= self.budget_s - TIME_TOL_S


@CRITERIA.register("entropy")
class EntropyCriterion(_WindowCriterion):
    """Stop when the map stopped gaining information over the last ``window_s``.

    ``quantity="known-area"`` watches the free+occupied area (m²),
    ``quantity="entropy"`` the map entropy inside the known extent
    (:func:`map_entropy_bits`). Stops when
    ``|Q_t - Q_{t-w}| / max(Q_t, Q_{t-w}) < min_gain``. A map with no known cell never stops.
    """

    name = "entropy"
    QUANTITIES = ("known-area", "entropy")

    def __init__(self, *, window_s: float = 600.0, min_gain: float = 0.01, quantity: str = "known-area") -> None:
        self.window_s = check_positive_finite(f"criterion {self.name!r}: window_s", window_s, exc=ConfigError)
        self.min_gain = check_positive_finite(f"criterion {self.name!r}: min_gain", min_gain, exc=ConfigError)
        if quantity not in self.QUANTITIES:
            raise ConfigError(
                f"criterion {self.name!r}: quantity: expected one of {', '.join(self.QUANTITIES)}, got {quantity!r}"
            )
        self.quantity = quantity
        super().__init__()

    @property
    def params(self) -> dict[str, Any]:
        return {"window_s": self.window_s, "min_gain": self.min_gain, "quantity": self.quantity}

    def _observe(self, obs: CriterionInput) -> bool:
        if not obs.grid.known_mask.any():
            self._reference(obs.time_s, None)
            return False
        q = known_area_m2(obs.grid) if self.quantity == "known-area" else map_entropy_bits(obs.grid)
        ref = self._reference(obs.time_s, q)
        if ref is None:
            return False
        scale = max(q, ref)
        change = 0.0 if scale == 0.0 else abs(q - ref) / scale
        return change < self.min_gain


@CRITERIA.register("cnn-stall")
class StallCnnCriterion(EntropyCriterion):
    """The model leans explored while the map has stopped growing.

    Stops when ``p_explored >= theta`` and ``entropy``'s known-area rule holds: the known (free +
    occupied) area changed by less than ``min_gain`` (relative, ``|Q_t - Q_{t-w}| / max(Q_t,
    Q_{t-w})``) since the latest map observed at least ``window_s`` earlier. The reference's "map
    unchanged" idea on a shorter window, gated by the model so that a robot pausing in an
    unexplored building does not stop. Meant as the second member of a composite
    (``sprt:threshold=3:p0=0.5|cnn-stall:...``, the first of the two stops). Every map is counted
    (the window needs them all), judged or not.
    """

    name = "cnn-stall"
    needs_model = True

    def __init__(self, *, theta: float = 0.3, window_s: float = 300.0, min_gain: float = 0.005,
                 min_time_s: float = 0.0) -> None:
        self.theta = _theta(self.name, theta)
        self._set_min_time(min_time_s)
        super().__init__(window_s=window_s, min_gain=min_gain, quantity="known-area")

    @property
    def params(self) -> dict[str, Any]:
        return {"theta": self.theta, "window_s": self.window_s, "min_gain": self.min_gain, **self._guard_params()}

    def _observe(self, obs: CriterionInput) -> bool:
        assert obs.p_explored is not None  # checked by Criterion.observe (needs_model)
        still = super()._observe(obs)  # every map goes into the window, whatever p says
        return still and obs.p_explored >= self.theta

    def _observe_unjudgeable(self, obs: CriterionInput) -> None:
        # never a stop, but the map's area goes into the window like any other
        super()._observe(obs)


@CRITERIA.register("oracle")
class OracleCriterion(Criterion):
    """The ideal stop t̄: the first snapshot labelled explored. USES THE GROUND TRUTH.

    Only for evaluation (the upper bound on time saved at no missed room). It is given
    the run's t̄ through ``reset(truth=GroundTruth(t_bar_s))`` and never stops in a
    run without an explored snapshot.
    """

    name = "oracle"
    uses_truth = True

    def __init__(self) -> None:
        super().__init__()

    @property
    def params(self) -> dict[str, Any]:
        return {}

    def _observe(self, obs: CriterionInput) -> bool:
        assert self._truth is not None  # checked by Criterion.observe (uses_truth)
        t_bar = self._truth.t_bar_s
        if t_bar is None or math.isnan(t_bar):
            return False
        return obs.time_s >= t_bar - TIME_TOL_S
