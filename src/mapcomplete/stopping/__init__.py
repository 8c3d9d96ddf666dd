"""Stopping criteria: when can the robot stop exploring?

Each criterion observes a run's snapshots in time order (:class:`CriterionInput`:
time, partial map, frontier count and, with a model, ``p_explored`` and Â_t) and
answers ``True`` when the robot should stop. Only the ``oracle`` sees the truth.
"""

from mapcomplete.stopping import criteria as _criteria  # noqa: F401  (registers the criteria)
from mapcomplete.stopping import sequential as _sequential  # noqa: F401  (registers sprt)
from mapcomplete.stopping.base import (
    CRITERIA,
    AnyOf,
    Criterion,
    CriterionInput,
    GroundTruth,
    Predictor,
    create_criterion,
    criterion_params,
    first_stop,
    first_stops,
    make_input,
    parse_criterion_spec,
    require_area_estimate,
)
from mapcomplete.stopping.criteria import (
    BaselineCriterion,
    CnnCriterion,
    ConservativeCnnCriterion,
    EntropyCriterion,
    FrontiersCriterion,
    OracleCriterion,
    TimeBudgetCriterion,
)
from mapcomplete.stopping.defaults import DEFAULT_CRITERION_SELECTION, DEFAULT_ONLINE_CRITERION
from mapcomplete.stopping.mapdiff import (
    count_frontiers,
    known_area_m2,
    map_difference_norm,
    map_entropy_bits,
)
from mapcomplete.stopping.observer import CriterionObserver, Decision, estimator_single_predictor
from mapcomplete.stopping.sequential import SprtCriterion, map_evidence

__all__ = [
    "AnyOf",
    "CRITERIA",
    "Criterion",
    "CriterionInput",
    "GroundTruth",
    "Predictor",
    "create_criterion",
    "criterion_params",
    "first_stop",
    "first_stops",
    "require_area_estimate",
    "make_input",
    "parse_criterion_spec",
    "BaselineCriterion",
    "CnnCriterion",
    "ConservativeCnnCriterion",
    "EntropyCriterion",
    "FrontiersCriterion",
    "OracleCriterion",
    "TimeBudgetCriterion",
    "SprtCriterion",
    "map_evidence",
    "DEFAULT_ONLINE_CRITERION",
    "DEFAULT_CRITERION_SELECTION",
    "CriterionObserver",
    "Decision",
    "estimator_single_predictor",
    "count_frontiers",
    "known_area_m2",
    "map_difference_norm",
    "map_entropy_bits",
]
