"""The sequential criterion ``sprt`` on literal prediction sequences, with the stop times written out.

Evidence of one map: ℓ = logit(p) − logit(p0); logit(0.9) = 2.1972, logit(0.95) = 2.9444,
logit(0.4) = −0.4055. Weight: min(Δt, corr_s) / corr_s. S = max(0, S · decay + w · ℓ).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mapcomplete.errors import ConfigError, EvaluationError
from mapcomplete.grid import Cell, OccupancyGrid
from mapcomplete.stopping import (
    CRITERIA,
    DEFAULT_ONLINE_CRITERION,
    CriterionInput,
    CriterionObserver,
    SprtCriterion,
    create_criterion,
    first_stop,
    map_evidence,
    parse_criterion_spec,
)

L09 = math.log(9.0)  # logit(0.9) = 2.1972
L095 = math.log(19.0)  # logit(0.95) = 2.9444


def grid_known(m2: int) -> OccupancyGrid:
    """A 10 x 10 map of 1 m cells with ``m2`` known (free) cells."""
    cells = np.full((10, 10), int(Cell.UNKNOWN), np.uint8)
    cells.flat[:m2] = int(Cell.FREE)
    return OccupancyGrid(cells, 1.0)


GRID = grid_known(50)


def inputs(times: list[float], ps: list[float], *, grids: list[OccupancyGrid] | None = None,
           p_cal: list[float | None] | None = None, judgeable: list[bool] | None = None,
           areas: list[float | None] | None = None) -> list[CriterionInput]:
    n = len(times)
    return [CriterionInput(time_s=times[i], grid=(grids[i] if grids else GRID), p_explored=ps[i],
                           area_estimate=0.5 if areas is None else areas[i], p_calibrated=None if p_cal is None else p_cal[i],
                           judgeable=True if judgeable is None else judgeable[i]) for i in range(n)]


def llrs(crit: SprtCriterion, obs: list[CriterionInput]) -> list[float]:
    crit.reset()
    out = []
    for o in obs:
        crit.observe(o)
        out.append(crit.llr)
    return out


def test_registered_with_its_defaults() -> None:
    assert "sprt" in CRITERIA
    c = parse_criterion_spec("sprt")
    assert c.params == {"threshold": 3.0, "p0": 0.5, "corr_s": 60.0, "decay_growth": None, "p_clip": 0.99}
    assert c.needs_model and not c.uses_truth
    assert parse_criterion_spec("sprt:threshold=4.5:p0=0.8:decay_growth=0.02").params["decay_growth"] == 0.02


def test_map_evidence() -> None:
    assert map_evidence(0.9) == pytest.approx(L09)
    assert map_evidence(0.5) == 0.0
    assert map_evidence(0.9, p0=0.9) == pytest.approx(0.0)
    assert map_evidence(1.0) == pytest.approx(math.log(99.0))  # clipped at p_clip = 0.99
    assert map_evidence(0.0) == pytest.approx(-math.log(99.0))


def test_30_s_maps_stop_after_a_minute_and_a_half_of_p_09() -> None:
    # t = 0 (weight 0), then maps at p = 0.9 every 30 s: half a look each, +1.0986 nats
    obs = inputs([0, 30, 60, 90, 120], [0.2, 0.9, 0.9, 0.9, 0.9])
    crit = create_criterion("sprt", threshold=3.0)
    assert llrs(crit, obs) == pytest.approx([0.0, L09 / 2, L09, 1.5 * L09, 1.5 * L09])  # latched after the stop
    assert first_stop(crit, obs) == 3  # t = 90 s: 3.2958 >= 3


def test_10_min_maps_are_one_look_each() -> None:
    obs = inputs([0, 600, 1200], [0.2, 0.9, 0.9])
    crit = create_criterion("sprt", threshold=3.0)
    assert llrs(crit, obs) == pytest.approx([0.0, L09, 2 * L09])
    assert first_stop(crit, obs) == 2  # t = 1200 s: 4.394 >= 3 (2.197 at 600 s is not)


def test_one_doubtful_map_does_not_restart_the_count() -> None:
    obs = inputs([30, 60, 90, 120, 150], [0.95, 0.95, 0.4, 0.95, 0.95])
    crit = create_criterion("sprt", threshold=4.0)
    l04 = math.log(0.4 / 0.6)
    assert llrs(crit, obs)[:4] == pytest.approx([L095 / 2, L095, L095 + l04 / 2, 1.5 * L095 + l04 / 2])
    assert first_stop(crit, obs) == 3  # t = 120 s: 4.2138 >= 4
    # the hold rule restarts its streak at the doubtful map: 30-60 s, then 120-150 s, never 60 s held
    assert first_stop(create_criterion("cnn-conservative", theta=0.8, hold_s=60.0), obs) is None


def test_evidence_against_floors_at_zero() -> None:
    obs = inputs([0, 60, 120, 180, 240, 300], [0.1, 0.1, 0.1, 0.9, 0.9, 0.9])
    crit = create_criterion("sprt", threshold=4.0)
    assert llrs(crit, obs)[:5] == pytest.approx([0.0, 0.0, 0.0, L09, 2 * L09])
    assert first_stop(crit, obs) == 4  # t = 240 s, two looks after the map turned explored


def test_growth_of_the_map_decays_the_evidence() -> None:
    # known area 50, 50, 55 (+10 %), 55 m²; maps 60 s apart (one look each), p = 0.9
    grids = [grid_known(50), grid_known(50), grid_known(55), grid_known(55)]
    obs = inputs([60, 120, 180, 240], [0.9] * 4, grids=grids)
    decayed = create_criterion("sprt", threshold=5.0, decay_growth=0.1)
    assert llrs(decayed, obs) == pytest.approx([L09, 2 * L09, 2 * L09 * math.exp(-1.0) + L09,
                                                2 * L09 * math.exp(-1.0) + 2 * L09])
    assert first_stop(decayed, obs) == 3  # t = 240 s: 5.01 >= 5 (3.81 at 180 s)
    assert first_stop(create_criterion("sprt", threshold=5.0), obs) == 2  # no decay: 6.59 at 180 s


def test_calibrated_p_is_used_when_given() -> None:
    obs = inputs([60, 120, 180], [0.99, 0.99, 0.99], p_cal=[0.5, 0.5, 0.5])
    assert first_stop(create_criterion("sprt", threshold=1.0), obs) is None  # calibrated 0.5: no evidence
    obs = inputs([60, 120], [0.2, 0.2], p_cal=[0.9, 0.9])
    assert first_stop(create_criterion("sprt", threshold=4.0), obs) == 1


def test_a_map_the_model_cannot_judge_resets_the_evidence() -> None:
    obs = inputs([60, 120, 180, 240], [0.9] * 4, judgeable=[True, False, True, True])
    crit = create_criterion("sprt", threshold=4.0)
    assert llrs(crit, obs) == pytest.approx([L09, 0.0, L09, 2 * L09])
    assert first_stop(crit, obs) == 3


def test_the_area_gate_keeps_maps_with_a_low_area_estimate_from_counting_for_explored() -> None:
    # the kth-50015848 `coarse` test run's first looks, rounded: p 0.95, 0.86, 0.85 at 30, 60, 90 s
    # with Â 0.63, 0.59, 0.59; then Â 0.72 and 0.75 at p 0.9
    times, ps, areas = [30, 60, 90, 120, 150], [0.95, 0.86, 0.85, 0.9, 0.9], [0.63, 0.59, 0.59, 0.72, 0.75]
    obs = inputs(times, ps, areas=areas)
    l086, l085 = math.log(0.86 / 0.14), math.log(0.85 / 0.15)
    plain = create_criterion("sprt", threshold=3.0)
    assert llrs(plain, obs)[:3] == pytest.approx([L095 / 2, (L095 + l086) / 2, (L095 + l086 + l085) / 2])
    assert first_stop(plain, obs) == 2  # t = 90 s: 3.27 >= 3 (the first-map stop)
    gated = parse_criterion_spec("sprt:threshold=3:p0=0.5:min_area=0.7")
    assert gated.params["min_area"] == 0.7
    assert llrs(gated, obs) == pytest.approx([0.0, 0.0, 0.0, L09 / 2, L09])
    assert first_stop(gated, obs) is None  # 2.197 at 150 s
    # evidence against still counts below the gate: 1 look at p 0.9 (Â 0.8), then p 0.4 at Â 0.5
    obs = inputs([60, 120], [0.9, 0.4], areas=[0.8, 0.5])
    assert llrs(gated, obs) == pytest.approx([L09, L09 + math.log(0.4 / 0.6)])
    # Â exactly at the gate counts
    assert llrs(gated, inputs([60], [0.9], areas=[0.7])) == pytest.approx([L09])


def test_the_area_gate_needs_an_area_estimate() -> None:
    gated = create_criterion("sprt", min_area=0.7)
    with pytest.raises(EvaluationError, match="min_area needs the model's area estimate"):
        first_stop(gated, inputs([60], [0.9], areas=[None]))
    assert "min_area" not in create_criterion("sprt").params  # no gate: the label of every earlier result


def test_bad_parameters() -> None:
    for bad in ({"threshold": 0.0}, {"p0": 1.0}, {"p0": 0.0}, {"corr_s": -1.0}, {"decay_growth": 0.0},
                {"p_clip": 0.4}, {"p0": 0.9, "p_clip": 0.8}, {"p0": True}, {"min_area": 1.5},
                {"min_area": -0.1}):
        with pytest.raises(ConfigError, match="sprt"):
            create_criterion("sprt", **bad)


def test_default_online_criterion_is_used_by_the_observer_and_the_monitor() -> None:
    from mapcomplete.ros2.core import StopMonitor, make_criterion

    label = parse_criterion_spec(DEFAULT_ONLINE_CRITERION).label
    assert StopMonitor().criterion.label == label
    assert make_criterion(None).label == label
    assert CriterionObserver(predictor=lambda g: (0.5, 0.5)).criterion.label == label
    assert CriterionObserver("cnn:theta=0.8", predictor=lambda g: (0.5, 0.5)).criterion.label == "cnn(theta=0.8)"


def test_a_model_without_an_area_regressor_gives_no_area_estimate_online() -> None:
    """``estimator_single_predictor`` passes Â = None (not 0) for predictions without an area: the
    gated criterion then says so, where an Â of 0 would have kept it from ever stopping."""
    from types import SimpleNamespace

    from mapcomplete.stopping import estimator_single_predictor

    class ClassifierOnly:  # what CompletenessEstimator.predict gives for a classifier-only model
        def predict(self, grid: OccupancyGrid) -> SimpleNamespace:
            return SimpleNamespace(p_explored=0.9, area_fraction=None, p_calibrated=None, judgeable=True)

    obs = CriterionObserver("sprt:threshold=3:p0=0.5", predictor=estimator_single_predictor(ClassifierOnly()))
    snap = SimpleNamespace(time_s=60.0, grid=GRID, n_frontiers=None)
    assert obs(snap) is False and obs.decisions[0].area_estimate is None
    gated = CriterionObserver("sprt:threshold=3:p0=0.5:min_area=0.7",
                              predictor=estimator_single_predictor(ClassifierOnly()))
    with pytest.raises(EvaluationError, match="min_area needs the model's area estimate"):
        gated(snap)


def test_criteria_with_an_area_gate_say_so_and_are_refused_up_front_for_a_model_without_one() -> None:
    from mapcomplete.ros2.core import make_criterion

    assert parse_criterion_spec("sprt:min_area=0.7").needs_area
    assert not parse_criterion_spec("sprt").needs_area and not parse_criterion_spec("cnn").needs_area
    assert parse_criterion_spec("cnn-conservative:area_threshold=0.9").needs_area
    assert parse_criterion_spec("frontiers|sprt:min_area=0.7").needs_area
    assert not parse_criterion_spec("frontiers|sprt").needs_area
    with pytest.raises(ConfigError, match="needs the model's area estimate, and the model has no area regressor"):
        make_criterion("sprt:min_area=0.7", has_area=False)
    assert make_criterion("sprt:min_area=0.7", has_area=True).needs_area
    assert make_criterion("sprt", has_area=False).name == "sprt"


def test_first_stops_equals_first_stop_of_each_criterion() -> None:
    from mapcomplete.stopping import GroundTruth, first_stops

    obs = inputs([30, 60, 90, 120, 150], [0.95, 0.95, 0.4, 0.95, 0.95])
    specs = ["sprt:threshold=4", "cnn:theta=0.9", "cnn-conservative:theta=0.8:hold_s=60", "oracle"]
    crits = [parse_criterion_spec(s) for s in specs]
    truth = GroundTruth(t_bar_s=100.0)
    want = [first_stop(parse_criterion_spec(s), obs, truth=truth if s == "oracle" else None) for s in specs]
    assert want == [3, 0, None, 3]
    assert first_stops(crits, iter(obs), truth=truth) == want
