"""What a stopping criterion sees, the :class:`Criterion` base class and the registry.

A criterion observes one exploration run as it goes, one :class:`CriterionInput`
per snapshot in time order, and answers ``True`` from :meth:`Criterion.observe`
when the robot should stop now. It only ever sees what a robot has on board:
the time, its partial map, the number of frontiers and, when a completeness
model runs, the model's ``p_explored`` and area estimate. The one exception is
the ``oracle`` criterion (``uses_truth = True``), which is given the run's
ground truth through :meth:`Criterion.reset` and exists only for evaluation.
"""

from __future__ import annotations

import abc
import inspect
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from mapcomplete._registry import Registry
from mapcomplete.errors import ConfigError, EvaluationError
from mapcomplete.grid import OccupancyGrid

__all__ = [
    "CriterionInput",
    "first_stops",
    "require_area_estimate",
    "GroundTruth",
    "Criterion",
    "AnyOf",
    "CRITERIA",
    "Predictor",
    "create_criterion",
    "parse_criterion_spec",
    "criterion_params",
    "first_stop",
    "make_input",
]

#: Tolerance on times (s) when comparing a snapshot time with a window, a budget or a guard.
TIME_TOL_S = 1e-6

#: ``predictor(grid) -> (p_explored, area_estimate)``: how a criterion's caller
#: plugs in a completeness model without this layer importing torch (``area_estimate`` None for a
#: model without an area regressor). A third value, the calibrated p_explored (or None), may
#: follow: ``(p_explored, area_estimate, p_calibrated)``.
Predictor = Callable[[OccupancyGrid], tuple[float | None, ...]]


@dataclass(frozen=True, eq=False)
class CriterionInput:
    """One observation of a running exploration: only what a robot has online.

    ``time_s`` is the exploration time of the snapshot (s, from the start of the run),
    ``grid`` the partial map, ``n_frontiers`` the number of (reachable) frontiers the
    explorer still knows of (``None`` when the source does not say), and, when a model
    is used, ``p_explored`` (model probability of the class *explored*, in [0, 1]) and
    ``area_estimate`` (the model's estimate Â_t of the explored-area fraction, >= 0).
    ``p_calibrated`` is ``p_explored`` through the model's calibration (``calibration.json``;
    ``None`` without one): criteria that add up evidence (``sprt``) use it, the per-map
    thresholds (``cnn``, ``cnn-conservative``) keep ``p_explored``.
    ``judgeable`` is ``False`` when the model's prediction says the map is too small to judge
    (``Prediction.judgeable``, below ``min_known_m2``): criteria that use the model never stop
    on such a map (:meth:`Criterion.observe`).
    """

    time_s: float
    grid: OccupancyGrid
    n_frontiers: int | None = None
    p_explored: float | None = None
    area_estimate: float | None = None
    judgeable: bool = True
    p_calibrated: float | None = None

    def __post_init__(self) -> None:
        t = _finite("time_s", self.time_s)
        if t < 0.0:
            raise EvaluationError(f"CriterionInput.time_s: expected a time >= 0 s, got {self.time_s!r}")
        object.__setattr__(self, "time_s", t)
        if not isinstance(self.grid, OccupancyGrid):
            raise EvaluationError(
                f"CriterionInput.grid: expected an OccupancyGrid, got {type(self.grid).__name__}"
            )
        if self.n_frontiers is not None:
            n = self.n_frontiers
            if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
                raise EvaluationError(f"CriterionInput.n_frontiers: expected an integer >= 0, got {n!r}")
            object.__setattr__(self, "n_frontiers", int(n))
        if self.p_explored is not None:
            p = _finite("p_explored", self.p_explored)
            if not 0.0 <= p <= 1.0:
                raise EvaluationError(f"CriterionInput.p_explored: expected a probability in [0, 1], got {p!r}")
            object.__setattr__(self, "p_explored", p)
        if self.area_estimate is not None:
            a = _finite("area_estimate", self.area_estimate)
            if a < 0.0:
                raise EvaluationError(f"CriterionInput.area_estimate: expected a fraction >= 0, got {a!r}")
            object.__setattr__(self, "area_estimate", a)
        if self.p_calibrated is not None:
            c = _finite("p_calibrated", self.p_calibrated)
            if not 0.0 <= c <= 1.0:
                raise EvaluationError(f"CriterionInput.p_calibrated: expected a probability in [0, 1], got {c!r}")
            object.__setattr__(self, "p_calibrated", c)
        if not isinstance(self.judgeable, (bool, np.bool_)):
            raise EvaluationError(f"CriterionInput.judgeable: expected True or False, got {self.judgeable!r}")
        object.__setattr__(self, "judgeable", bool(self.judgeable))


def _finite(name: str, value: Any) -> float:
    if isinstance(value, bool):
        raise EvaluationError(f"CriterionInput.{name}: expected a number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise EvaluationError(f"CriterionInput.{name}: expected a number, got {value!r}") from None
    if not math.isfinite(v):
        raise EvaluationError(f"CriterionInput.{name}: expected a finite number, got {value!r}")
    return v


@dataclass(frozen=True)
class GroundTruth:
    """What only the evaluation knows about a run: the ideal stop time t̄ (s).

    ``t_bar_s`` is ``None`` when no snapshot of the run is labelled explored.
    Only criteria with ``uses_truth = True`` (the ``oracle``) receive it.
    """

    t_bar_s: float | None


def make_input(
    *,
    time_s: float,
    grid: OccupancyGrid,
    n_frontiers: int | None = None,
    predictor: Predictor | None = None,
) -> CriterionInput:
    """Build a :class:`CriterionInput`, asking ``predictor`` for the model's figures if given."""
    p: float | None = None
    a: float | None = None
    c: float | None = None
    if predictor is not None:
        out = tuple(predictor(grid))
        if len(out) not in (2, 3):
            raise EvaluationError(f"predictor: expected (p_explored, area_estimate[, p_calibrated]), got {len(out)} values")
        p, a = out[0], out[1]
        c = out[2] if len(out) == 3 else None
    return CriterionInput(time_s=time_s, grid=grid, n_frontiers=n_frontiers, p_explored=p, area_estimate=a,
                          p_calibrated=c)


class Criterion(abc.ABC):
    """Base class of every stopping criterion.

    Subclasses set ``name`` (the registry name), may set ``needs_model`` (inputs must
    carry ``p_explored``) and ``uses_truth`` (only the oracle), and
    implement :meth:`_observe` and :meth:`_reset_state`. :meth:`observe` checks that
    time does not go backwards and latches: once a criterion has stopped it keeps
    answering ``True`` until :meth:`reset`. A criterion that needs the model does not
    stop on an input with ``judgeable=False`` (a map too small for the model to judge):
    :meth:`_observe_unjudgeable` runs instead of :meth:`_observe`.
    """

    name: ClassVar[str] = "criterion"
    needs_model: ClassVar[bool] = False
    uses_truth: ClassVar[bool] = False

    @property
    def needs_area(self) -> bool:
        """Whether the inputs must carry the model's area estimate Â (an area gate is set);
        callers that know their model check it up front (``ros2.make_criterion(has_area=...)``)."""
        return False
    #: no stop before this exploration time (s); the criteria that take ``min_time_s`` set it
    #: (:meth:`_set_min_time`) — they keep observing (a streak or the evidence goes on) but
    #: answer ``False`` until then
    min_time_s: float = 0.0

    def _guard_params(self) -> dict[str, Any]:
        """``{"min_time_s": ...}`` when the run-start guard is on, else nothing: for :attr:`params`
        (labels and specs of criteria without the guard stay as they were)."""
        return {"min_time_s": self.min_time_s} if self.min_time_s > 0 else {}

    def _set_min_time(self, value: Any) -> None:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
            raise ConfigError(f"criterion {self.name!r}: min_time_s: expected seconds >= 0, got {value!r}")
        self.min_time_s = float(value)

    def __init__(self) -> None:
        # Subclasses set their parameters first, then call this (it clears the run state).
        self._last_time_s: float | None = None
        self._stopped = False
        self._truth: GroundTruth | None = None
        self._reset_state()

    # ---------------------------------------------------------------- public
    @property
    @abc.abstractmethod
    def params(self) -> dict[str, Any]:
        """The criterion's parameters (JSON-friendly), as given to :func:`create_criterion`."""

    @property
    def label(self) -> str:
        """A short display name with the parameters, e.g. ``cnn(theta=0.8)``."""
        inner = ", ".join(f"{k}={_fmt_param(v)}" for k, v in self.params.items())
        return f"{self.name}({inner})" if inner else self.name

    @property
    def short_label(self) -> str:
        """Like :attr:`label` but only with the parameters that differ from their defaults."""
        defaults = criterion_params(self.name) if self.name in CRITERIA else {}
        changed = {k: v for k, v in self.params.items() if k not in defaults or defaults[k] != v}
        inner = ", ".join(f"{k}={_fmt_param(v)}" for k, v in changed.items())
        return f"{self.name}({inner})" if inner else self.name

    @property
    def stopped(self) -> bool:
        """Whether :meth:`observe` has answered ``True`` since the last :meth:`reset`."""
        return self._stopped

    def reset(self, *, truth: GroundTruth | None = None) -> None:
        """Forget the previous run. ``truth`` is required by, and only kept for, the oracle."""
        if self.uses_truth:
            if truth is None:
                raise EvaluationError(f"criterion {self.name!r} uses the ground truth: reset(truth=...) is required")
            self._truth = truth
        else:
            self._truth = None
        self._last_time_s = None
        self._stopped = False
        self._reset_state()

    def observe(self, obs: CriterionInput) -> bool:
        """Take the next snapshot of the run; ``True`` means: stop now."""
        self._check_order(obs)
        if self.needs_model and obs.p_explored is None:
            raise EvaluationError(
                f"criterion {self.name!r} needs model predictions: the input at t={obs.time_s:g} s has no "
                "p_explored (pass a predictor)"
            )
        if self.uses_truth and self._truth is None:
            raise EvaluationError(f"criterion {self.name!r} uses the ground truth: call reset(truth=...) first")
        self._last_time_s = obs.time_s
        if self._stopped:
            return True
        if self.needs_model and not obs.judgeable:
            self._observe_unjudgeable(obs)
            return False
        fired = bool(self._observe(obs))
        # the run-start guard: a stop it holds back is not latched, the next map decides again
        self._stopped = fired and obs.time_s + TIME_TOL_S >= self.min_time_s
        return self._stopped

    def _check_order(self, obs: CriterionInput) -> None:
        """EvaluationError unless ``obs`` is a CriterionInput no earlier than the previous one."""
        if not isinstance(obs, CriterionInput):
            raise EvaluationError(f"{self.name}.observe: expected a CriterionInput, got {type(obs).__name__}")
        if self._last_time_s is not None and obs.time_s < self._last_time_s:
            raise EvaluationError(
                f"{self.label}.observe: time went backwards ({obs.time_s:g} s after {self._last_time_s:g} s); "
                "call reset() between runs"
            )

    # ------------------------------------------------------------ subclasses
    @abc.abstractmethod
    def _observe(self, obs: CriterionInput) -> bool:
        """Decide on one observation (already checked)."""

    def _reset_state(self) -> None:  # noqa: B027  (an optional hook, not abstract)
        """Clear the subclass's per-run state (default: none)."""

    def _observe_unjudgeable(self, obs: CriterionInput) -> None:
        """A map the model cannot judge, seen by a criterion that needs the model; never a stop.

        Default: :meth:`_reset_state`, so a streak of explored maps (``cnn-conservative``'s
        ``k`` / ``hold_s``) has to start again after it.
        """
        self._reset_state()

    def __repr__(self) -> str:
        return f"<Criterion {self.label}>"


def _fmt_param(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


#: Registry of criterion classes by name.
CRITERIA: Registry[type[Criterion]] = Registry("stopping criterion")


def criterion_params(name: str) -> dict[str, Any]:
    """The parameters of criterion ``name`` and their defaults."""
    cls = CRITERIA.get(name)
    sig = inspect.signature(cls.__init__)
    return {
        p.name: (None if p.default is inspect.Parameter.empty else p.default)
        for p in sig.parameters.values()
        if p.name != "self" and p.kind is inspect.Parameter.KEYWORD_ONLY
    }


def create_criterion(name: str, **params: Any) -> Criterion:
    """A new criterion ``name`` with ``params``; unknown names or parameters list the valid ones."""
    cls = CRITERIA.get(name)
    valid = criterion_params(name)
    unknown = sorted(set(params) - set(valid))
    if unknown:
        raise ConfigError(
            f"criterion {name!r}: unknown parameter(s) {', '.join(unknown)}; valid: {', '.join(valid) or '(none)'}"
        )
    return cls(**params)


def _parse_value(text: str) -> Any:
    low = text.strip().lower()
    if low in ("true", "yes", "on"):
        return True
    if low in ("false", "no", "off"):
        return False
    if low in ("none", "null"):
        return None
    for cast in (int, float):
        try:
            return cast(text)
        except ValueError:
            pass
    return text.strip()


class AnyOf(Criterion):
    """Stops at the first stop of any of its member criteria (spec ``A|B[|C...]``).

    E.g. ``cnn-conservative:theta=0.5:hold_s=180|frontiers``: the hold rule, or the explorer's own
    end when it has no reachable frontier left, whichever comes first. Every member observes every
    input (a streak or the evidence goes on while another member waits), with its own checks: a
    member that needs the model still needs ``p_explored``, a map the model cannot judge is still
    no stop for it, but it is one for a member that does not need the model. Latches like every
    criterion.
    """

    name = "any"

    def __init__(self, members: Sequence[Criterion]) -> None:
        ms = tuple(members)
        if len(ms) < 2 or not all(isinstance(m, Criterion) for m in ms):
            raise ConfigError(f"criterion 'any': expected two or more criteria, got {len(ms)}")
        self.members = ms
        super().__init__()

    @property
    def needs_model(self) -> bool:  # type: ignore[override]
        return any(m.needs_model for m in self.members)

    @property
    def uses_truth(self) -> bool:  # type: ignore[override]
        return any(m.uses_truth for m in self.members)

    @property
    def needs_area(self) -> bool:
        return any(m.needs_area for m in self.members)

    @property
    def params(self) -> dict[str, Any]:
        return {"of": [m.label for m in self.members]}

    @property
    def label(self) -> str:
        return "|".join(m.label for m in self.members)

    @property
    def short_label(self) -> str:
        return "|".join(m.short_label for m in self.members)

    def reset(self, *, truth: GroundTruth | None = None) -> None:
        if self.uses_truth and truth is None:
            raise EvaluationError(f"criterion {self.label!r} uses the ground truth: reset(truth=...) is required")
        for m in self.members:
            m.reset(truth=truth if m.uses_truth else None)
        self._last_time_s = None
        self._stopped = False

    def observe(self, obs: CriterionInput) -> bool:
        # the members do their own model / truth / judgeable checks: only the order is checked here
        self._check_order(obs)
        self._last_time_s = obs.time_s
        self._stopped = self._observe(obs) or self._stopped
        return self._stopped

    def _observe(self, obs: CriterionInput) -> bool:
        fired = [m.observe(obs) for m in self.members]  # every member sees every input
        return any(fired)


def parse_criterion_spec(spec: str) -> Criterion:
    """A criterion from ``NAME[:KEY=VALUE[:KEY=VALUE...]]``, e.g. ``cnn:theta=0.8``, or a composite
    ``SPEC|SPEC[|SPEC...]`` (:class:`AnyOf`: the first of its members' stops)."""
    if not isinstance(spec, str) or not spec.strip():
        raise ConfigError(f"criterion spec: expected 'NAME[:KEY=VALUE...]', got {spec!r}")
    if "|" in spec:
        parts = [p.strip() for p in spec.split("|")]
        if any(not p for p in parts):
            raise ConfigError(f"criterion spec {spec!r}: expected 'SPEC|SPEC[|SPEC...]' with no empty part")
        return AnyOf([parse_criterion_spec(p) for p in parts])
    name, *parts = (s.strip() for s in spec.strip().split(":"))
    params: dict[str, Any] = {}
    for part in parts:
        key, sep, value = part.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"criterion spec {spec!r}: expected KEY=VALUE, got {part!r}")
        params[key.strip()] = _parse_value(value)
    return create_criterion(name, **params)


def require_area_estimate(criterion: Criterion, *, has_area: bool, model: str = "the model") -> None:
    """Refuse, before a run, a criterion with an area gate for a model without an area regressor
    (``ConfigError``); its first map would otherwise be an error."""
    if criterion.needs_area and not has_area:
        raise ConfigError(f"criterion {criterion.label!r} needs the model's area estimate, and {model} has no area "
                          f"regressor: choose a criterion without an area gate")


def first_stop(
    criterion: Criterion,
    inputs: Iterable[CriterionInput],
    *,
    truth: GroundTruth | None = None,
) -> int | None:
    """Reset ``criterion``, feed it ``inputs`` in order; the index of the first stop, or ``None``."""
    criterion.reset(truth=truth)
    for i, obs in enumerate(inputs):
        if criterion.observe(obs):
            return i
    return None


def first_stops(
    criteria: Sequence[Criterion],
    inputs: Iterable[CriterionInput],
    *,
    truth: GroundTruth | None = None,
) -> list[int | None]:
    """:func:`first_stop` of every criterion in one pass over ``inputs`` (each criterion gets
    ``truth`` if it uses it): an input is built, or read, once for all of them, and the pass
    ends when every criterion has stopped."""
    for c in criteria:
        c.reset(truth=truth if c.uses_truth else None)
    first: list[int | None] = [None] * len(criteria)
    live = list(range(len(criteria)))
    for i, obs in enumerate(inputs):
        if not live:
            break
        still = []
        for j in live:
            if criteria[j].observe(obs):
                first[j] = i
            else:
                still.append(j)
        live = still
    return first

