"""Plug a criterion into a running exploration: ``run_exploration(env, observer=CriterionObserver(c))``.

The simulator (or a robot's map callback) hands every snapshot to the observer; the
observer builds the :class:`~mapcomplete.stopping.base.CriterionInput` (asking the
model when the criterion needs it) and returns ``True`` when the criterion says stop.
Duck-typed on the snapshot (``time_s``, ``grid``, optional ``n_frontiers``), so this
module imports neither the simulator nor torch.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from mapcomplete.errors import EvaluationError
from mapcomplete.stopping.base import (
    Criterion,
    CriterionInput,
    GroundTruth,
    Predictor,
    make_input,
    parse_criterion_spec,
)
from mapcomplete.stopping.defaults import DEFAULT_ONLINE_CRITERION

__all__ = ["CriterionObserver", "Decision", "estimator_single_predictor"]


@dataclass(frozen=True)
class Decision:
    """One observation and what the criterion answered."""

    time_s: float
    stop: bool
    p_explored: float | None
    area_estimate: float | None
    n_frontiers: int | None
    p_calibrated: float | None = None


def estimator_single_predictor(estimator: Any) -> Predictor:
    """Adapt an object with ``predict(grid)`` (``CompletenessEstimator``) to a :data:`Predictor`.

    With a calibrated model the predictor also returns the calibrated p: ``(p, Â, p_calibrated)``.
    A map with no known cell is ``(0.0, 0.0)`` without calling the model, and so is a map the
    model cannot judge (its prediction has ``judgeable=False``: below ``min_known_m2``), so
    that no criterion stops on it. A model without an area regressor gives ``Â = None`` (not 0):
    a criterion that needs Â (``sprt:min_area``, ``cnn-conservative:area_threshold``) then says
    so instead of never stopping.
    """
    if not callable(getattr(estimator, "predict", None)):
        raise EvaluationError(f"estimator: expected an object with predict(), got {type(estimator).__name__}")

    def predict(grid: Any) -> tuple[float | None, ...]:
        if not grid.known_mask.any():
            return 0.0, 0.0
        pr = estimator.predict(grid)
        if not getattr(pr, "judgeable", True):
            return 0.0, 0.0
        a = pr.area_fraction
        c = getattr(pr, "p_calibrated", None)
        if c is None:
            return float(pr.p_explored), (None if a is None else float(a))
        return float(pr.p_explored), (None if a is None else float(a)), float(c)

    return predict


class CriterionObserver:
    """A callable ``observer(snapshot) -> bool`` that stops a run when ``criterion`` fires.

    ``criterion`` is a :class:`Criterion`, a ``NAME[:KEY=VALUE...]`` spec, or ``None`` for the
    default online criterion (:data:`~mapcomplete.stopping.defaults.DEFAULT_ONLINE_CRITERION`).
    ``predictor`` is required for criteria that need the model (``cnn``...), and is
    only called for those. ``truth`` is passed to criteria that use it (``oracle``).
    :attr:`decisions` records every observation; :attr:`stop_time_s` is the time of
    the first stop (``None`` while running).
    """

    def __init__(self, criterion: Criterion | str | None = None, *, predictor: Predictor | None = None,
                 truth: GroundTruth | None = None) -> None:
        if criterion is None or isinstance(criterion, str):
            criterion = parse_criterion_spec(DEFAULT_ONLINE_CRITERION if criterion is None else criterion)
        if not isinstance(criterion, Criterion):
            raise EvaluationError(f"criterion: expected a Criterion, got {type(criterion).__name__}")
        if criterion.needs_model and predictor is None:
            raise EvaluationError(f"criterion {criterion.name!r} needs a predictor (the completeness model)")
        self.criterion = criterion
        self.predictor = predictor if criterion.needs_model else None
        self.truth = truth
        self.decisions: list[Decision] = []
        self.stop_time_s: float | None = None
        criterion.reset(truth=truth)

    def __call__(self, snapshot: Any) -> bool:
        n = getattr(snapshot, "n_frontiers", None)
        obs: CriterionInput = make_input(time_s=snapshot.time_s, grid=snapshot.grid,
                                         n_frontiers=None if n is None else int(n), predictor=self.predictor)
        stop = self.criterion.observe(obs)
        self.decisions.append(Decision(time_s=obs.time_s, stop=stop, p_explored=obs.p_explored,
                                       area_estimate=obs.area_estimate, n_frontiers=obs.n_frontiers,
                                       p_calibrated=obs.p_calibrated))
        if stop and self.stop_time_s is None:
            self.stop_time_s = obs.time_s
        return stop
