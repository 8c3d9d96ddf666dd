"""Stopping criteria on hand-made sequences with the stop index worked out by hand."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from mapcomplete.errors import ConfigError, EvaluationError, RegistryError
from mapcomplete.grid import Cell, OccupancyGrid, Pose2D
from mapcomplete.stopping import (
    CRITERIA,
    CriterionInput,
    GroundTruth,
    count_frontiers,
    create_criterion,
    criterion_params,
    first_stop,
    known_area_m2,
    make_input,
    map_difference_norm,
    map_entropy_bits,
    parse_criterion_spec,
)

U, F, O = int(Cell.UNKNOWN), int(Cell.FREE), int(Cell.OCCUPIED)


def grid_with_known(n_free: int, *, shape: tuple[int, int] = (10, 10), res: float = 0.5) -> OccupancyGrid:
    """A grid whose first ``n_free`` cells (row-major) are free, the rest unknown."""
    cells = np.zeros(shape[0] * shape[1], np.uint8)
    cells[:n_free] = F
    return OccupancyGrid(cells.reshape(shape), res)


def seq(
    times_s: list[float],
    *,
    known: list[int] | None = None,
    p: list[float] | None = None,
    area: list[float] | None = None,
    frontiers: list[int | None] | None = None,
) -> list[CriterionInput]:
    n = len(times_s)
    known = known or [50] * n
    return [
        CriterionInput(
            time_s=times_s[i],
            grid=grid_with_known(known[i]),
            n_frontiers=None if frontiers is None else frontiers[i],
            p_explored=None if p is None else p[i],
            area_estimate=None if area is None else area[i],
        )
        for i in range(n)
    ]


T5 = [0.0, 600.0, 1200.0, 1800.0, 2400.0]


# ------------------------------------------------------------------ registry
def test_registry_names() -> None:
    assert CRITERIA.names() == [
        "baseline", "cnn", "cnn-conservative", "cnn-stall", "entropy", "frontiers", "oracle", "sprt", "time-budget",
    ]


def test_unknown_name_lists_valid_ones() -> None:
    with pytest.raises(RegistryError, match="valid names: baseline, cnn, cnn-conservative"):
        create_criterion("no-such")


def test_unknown_parameter_lists_valid_ones() -> None:
    with pytest.raises(ConfigError, match="unknown parameter.*tau; valid: theta"):
        create_criterion("cnn", tau=0.3)


@pytest.mark.parametrize(
    ("name", "params"),
    [
        ("cnn", {"theta": 0.0}),
        ("cnn", {"theta": 1.5}),
        ("cnn", {"theta": "a"}),
        ("cnn-conservative", {"k": 0}),
        ("cnn-conservative", {"combine": "xor"}),
        ("cnn-conservative", {"area_threshold": 2.0}),
        ("cnn-conservative", {"hold_s": -1.0}),
        ("baseline", {"window_s": -1.0}),
        ("baseline", {"threshold": math.nan}),
        ("baseline", {"norm": "l3"}),
        ("frontiers", {"max_frontiers": -1}),
        ("frontiers", {"source": "planner"}),
        ("time-budget", {"budget_s": 0}),
        ("entropy", {"quantity": "volume"}),
    ],
)
def test_bad_parameters(name: str, params: dict[str, object]) -> None:
    with pytest.raises(ConfigError, match=name):
        create_criterion(name, **params)


def test_parse_spec_and_label() -> None:
    c = parse_criterion_spec("cnn-conservative:k=3:area_threshold=0.9:combine=or")
    assert c.params == {"theta": 0.5, "k": 3, "area_threshold": 0.9, "combine": "or"}
    assert c.label == "cnn-conservative(theta=0.5, k=3, area_threshold=0.9, combine=or)"
    assert c.short_label == "cnn-conservative(k=3, area_threshold=0.9, combine=or)"
    assert parse_criterion_spec("cnn").short_label == "cnn"
    assert parse_criterion_spec("oracle").label == "oracle"
    with pytest.raises(ConfigError, match="expected KEY=VALUE"):
        parse_criterion_spec("cnn:0.8")


def test_criterion_params_defaults() -> None:
    assert criterion_params("baseline") == {"window_s": 600.0, "threshold": 1.0, "norm": "l2"}
    assert criterion_params("cnn") == {"theta": 0.5, "min_time_s": 0.0}


# ------------------------------------------------------------------ inputs
@pytest.mark.parametrize(
    ("kwargs", "msg"),
    [
        ({"time_s": -1.0}, "time_s"),
        ({"time_s": math.inf}, "time_s"),
        ({"p_explored": 1.2}, "p_explored"),
        ({"area_estimate": -0.1}, "area_estimate"),
        ({"n_frontiers": -2}, "n_frontiers"),
        ({"n_frontiers": True}, "n_frontiers"),
    ],
)
def test_bad_inputs(kwargs: dict[str, float], msg: str) -> None:
    base: dict[str, object] = {"time_s": 0.0, "grid": grid_with_known(3)}
    base.update(kwargs)
    with pytest.raises(EvaluationError, match=msg):
        CriterionInput(**base)  # type: ignore[arg-type]


def test_grid_must_be_a_grid() -> None:
    with pytest.raises(EvaluationError, match="OccupancyGrid"):
        CriterionInput(time_s=0.0, grid=np.zeros((2, 2), np.uint8))  # type: ignore[arg-type]


def test_make_input_asks_the_predictor() -> None:
    calls: list[int] = []

    def predictor(g: OccupancyGrid) -> tuple[float, float]:
        calls.append(g.count(Cell.FREE))
        return 0.7, 0.4

    obs = make_input(time_s=30.0, grid=grid_with_known(7), n_frontiers=2, predictor=predictor)
    assert (obs.p_explored, obs.area_estimate, obs.n_frontiers, calls) == (0.7, 0.4, 2, [7])


# ------------------------------------------------------------------ cnn
@pytest.mark.parametrize(("theta", "expected"), [(0.5, 2), (0.8, 3), (0.95, None), (0.6, 2)])
def test_cnn_first_map_at_theta(theta: float, expected: int | None) -> None:
    inputs = seq(T5, p=[0.1, 0.4, 0.6, 0.9, 0.3], area=[0.1] * 5)
    assert first_stop(create_criterion("cnn", theta=theta), inputs) == expected


def test_cnn_threshold_is_inclusive() -> None:
    inputs = seq(T5[:2], p=[0.2, 0.5], area=[0.0, 0.0])
    assert first_stop(create_criterion("cnn"), inputs) == 1


def test_cnn_needs_model_predictions() -> None:
    with pytest.raises(EvaluationError, match="needs model predictions"):
        first_stop(create_criterion("cnn"), seq(T5[:1]))


def test_stop_latches_and_reset_forgets() -> None:
    c = create_criterion("cnn")
    inputs = seq(T5[:3], p=[0.9, 0.1, 0.1], area=[0.0] * 3)
    assert [c.observe(o) for o in inputs] == [True, True, True]
    assert c.stopped
    c.reset()
    assert not c.stopped
    assert c.observe(inputs[1]) is False


def test_time_must_not_go_backwards() -> None:
    c = create_criterion("time-budget", budget_s=5000.0)
    inputs = seq([600.0, 0.0])
    c.observe(inputs[0])
    with pytest.raises(EvaluationError, match="time went backwards"):
        c.observe(inputs[1])


# ------------------------------------------------------------------ conservative
P = [0.6, 0.2, 0.7, 0.7, 0.9]
A = [0.5, 0.6, 0.7, 0.8, 0.95]


@pytest.mark.parametrize(
    ("params", "expected"),
    [
        ({"k": 1}, 0),  # same as cnn
        ({"k": 2}, 3),  # 0.7, 0.7 at indices 2 and 3
        ({"k": 3}, 4),
        ({"k": 2, "area_threshold": 0.9}, 4),  # k met at 3 but Â=0.8 < 0.9
        ({"k": 3, "area_threshold": 0.75, "combine": "or"}, 3),  # Â=0.8 >= 0.75 first
        ({"k": 2, "theta": 0.8}, None),
        ({"hold_s": 0.0}, 0),  # held for 0 s: the first explored map, like cnn
        ({"hold_s": 600.0}, 3),  # the streak starts at index 2 (1200 s); 1800 - 1200 >= 600
        ({"hold_s": 601.0}, 4),
        ({"hold_s": 10.0, "k": 99}, 3),  # k ignored when hold_s is set
        ({"hold_s": 1e6}, None),
    ],
)
def test_conservative(params: dict[str, object], expected: int | None) -> None:
    inputs = seq(T5, p=P, area=A)
    assert first_stop(create_criterion("cnn-conservative", **params), inputs) == expected


# ------------------------------------------------------------------ baseline
def test_map_difference_norm_literals() -> None:
    a = grid_with_known(40)
    b = grid_with_known(60)  # 20 cells unknown -> free, 0.5 m cells
    # l2: 0.5 m * sqrt(20 * 0.5**2); the patch is 5 m2: 0.5 * sqrt(5)
    assert map_difference_norm(a, b) == pytest.approx(0.5 * math.sqrt(5.0))
    # l1: 0.25 m2 * 20 * 0.5 = 2.5 m2 = 0.5 * 5 m2
    assert map_difference_norm(a, b, norm="l1") == pytest.approx(2.5)
    cells = a.cells.copy()
    cells.flat[:4] = O  # 4 cells free -> obstacle: 0.5 * sqrt(4 * 1)
    assert map_difference_norm(a, a.with_cells(cells)) == pytest.approx(1.0)
    assert map_difference_norm(a, a) == 0.0
    with pytest.raises(EvaluationError, match="norm"):
        map_difference_norm(a, b, norm="max")


def test_map_difference_norm_growing_map() -> None:
    a = OccupancyGrid(np.array([[F, F], [O, U]], np.uint8), 0.5, Pose2D(0.0, 0.0, 0.0))
    # b is a one column larger map that starts one cell to the left (-x) of a
    b = OccupancyGrid(np.array([[F, F, F], [U, O, F]], np.uint8), 0.5, Pose2D(-0.5, 0.0, 0.0))
    # in a's frame, b's column 0 is new (F, U: 0.5 + 0 diff), a's cell (1,1) U -> F (0.5)
    assert map_difference_norm(a, b) == pytest.approx(0.5 * math.sqrt(0.25 + 0.25))
    assert map_difference_norm(b, a) == pytest.approx(0.5 * math.sqrt(0.5))
    shifted = OccupancyGrid(b.cells, 0.5, Pose2D(-0.3, 0.0, 0.0))
    with pytest.raises(EvaluationError, match="not aligned"):
        map_difference_norm(a, shifted)
    with pytest.raises(EvaluationError, match="resolutions differ"):
        map_difference_norm(a, OccupancyGrid(b.cells, 0.25))


TIMES_300 = [0.0, 300.0, 600.0, 900.0, 1200.0, 1500.0]


@pytest.mark.parametrize(("threshold", "expected"), [(1.0, 4), (1.5, 3), (20.0, 2)])
def test_baseline_window(threshold: float, expected: int) -> None:
    # known cells 20, 40, 60, 60, 60, 60 (0.5 m cells): at t=600 the map of t=0 differs by 40
    # cells (0.5 * sqrt(10) = 1.58 m); at t=900 the map of t=300 by 20 (0.5 * sqrt(5) = 1.12 m);
    # at t=1200 the map of t=600 is identical (0).
    inputs = seq(TIMES_300, known=[20, 40, 60, 60, 60, 60])
    assert first_stop(create_criterion("baseline", threshold=threshold), inputs) == expected


def test_baseline_compares_with_the_latest_map_a_window_back() -> None:
    # irregular times: at t=700 the reference is t=0 (not t=650), at t=1250 it is t=650
    inputs = seq([0.0, 650.0, 700.0, 1250.0], known=[10, 60, 60, 60])
    assert first_stop(create_criterion("baseline", threshold=1.0), inputs) == 3


def test_baseline_never_stops_on_an_empty_map() -> None:
    assert first_stop(create_criterion("baseline"), seq(TIMES_300, known=[0] * 6)) is None


# ------------------------------------------------------------------ frontiers
def test_frontiers_uses_the_reported_count() -> None:
    inputs = seq(T5, frontiers=[3, 2, 1, 0, 0])
    assert first_stop(create_criterion("frontiers"), inputs) == 3
    assert first_stop(create_criterion("frontiers", max_frontiers=2), inputs) == 1


def test_count_frontiers_literal() -> None:
    cells = np.array(
        [
            [O, O, O, O, O, O, O],
            [O, F, F, F, F, F, O],
            [O, F, F, F, F, F, O],
            [U, F, F, F, F, F, U],
            [U, F, F, F, F, F, O],
            [O, O, O, O, O, O, O],
        ],
        np.uint8,
    )
    g = OccupancyGrid(cells, 0.1)
    # left frontier: cells (3,1),(4,1); right: (3,5) -> groups of 2 and 1
    assert count_frontiers(g, min_cells=1) == 2
    assert count_frontiers(g, min_cells=2) == 1
    assert count_frontiers(g, min_cells=3) == 0
    closed = cells.copy()
    closed[closed == U] = O
    assert count_frontiers(OccupancyGrid(closed, 0.1), min_cells=1) == 0


def test_frontiers_counts_on_the_map_when_not_reported() -> None:
    open_map = grid_with_known(50)  # rows 0-4 free, rows 5-9 unknown: one frontier row of 10 cells
    closed = OccupancyGrid(np.full((4, 4), F, np.uint8), 0.5)
    inputs = [CriterionInput(time_s=0.0, grid=open_map), CriterionInput(time_s=10.0, grid=closed)]
    assert first_stop(create_criterion("frontiers"), inputs) == 1


def test_frontiers_source_explorer_needs_the_explorers_count() -> None:
    # the closed 4 x 4 room has no frontier on the map: "auto" and "map" stop there, "explorer"
    # only where the explorer reports its count (index 3), never on a map without one
    open_map = grid_with_known(50)
    closed = OccupancyGrid(np.full((4, 4), F, np.uint8), 0.5)
    inputs = [
        CriterionInput(time_s=0.0, grid=open_map),
        CriterionInput(time_s=10.0, grid=closed),
        CriterionInput(time_s=20.0, grid=closed, n_frontiers=2),
        CriterionInput(time_s=30.0, grid=closed, n_frontiers=0),
    ]
    assert first_stop(create_criterion("frontiers"), inputs) == 1
    assert first_stop(create_criterion("frontiers", source="map"), inputs) == 1
    assert first_stop(create_criterion("frontiers", source="explorer"), inputs) == 3
    assert first_stop(create_criterion("frontiers", source="explorer"), inputs[:3]) is None


def test_frontiers_source_map_ignores_a_reported_count() -> None:
    open_map = grid_with_known(50)  # one frontier on the map
    inputs = [CriterionInput(time_s=0.0, grid=open_map, n_frontiers=0)]
    assert first_stop(create_criterion("frontiers"), inputs) == 0
    assert first_stop(create_criterion("frontiers", source="explorer"), inputs) == 0
    assert first_stop(create_criterion("frontiers", source="map"), inputs) is None


def test_frontiers_source_in_labels_only_when_not_the_default() -> None:
    assert create_criterion("frontiers").label == "frontiers(max_frontiers=0, min_frontier_cells=3)"
    c = parse_criterion_spec("frontiers:source=explorer")
    assert (c.short_label, c.source) == ("frontiers(source=explorer)", "explorer")


def test_frontiers_not_before_anything_is_seen() -> None:
    inputs = seq([0.0, 1.0], known=[0, 0], frontiers=[0, 0])
    assert first_stop(create_criterion("frontiers"), inputs) is None


# ------------------------------------------------------------------ time budget
@pytest.mark.parametrize(("budget", "expected"), [(1800.0, 3), (1700.0, 3), (600.0, 1), (9000.0, None)])
def test_time_budget(budget: float, expected: int | None) -> None:
    assert first_stop(create_criterion("time-budget", budget_s=budget), seq(T5)) == expected


# ------------------------------------------------------------------ entropy
def test_known_area_and_entropy_literals() -> None:
    g = grid_with_known(13)  # row 0 full (10 cells) + 3 cells of row 1, cells 0.25 m2
    assert known_area_m2(g) == pytest.approx(13 * 0.25)
    # known bbox rows 0-1, cols 0-9: 20 cells, 7 unknown -> 7 bits
    assert map_entropy_bits(g) == 7.0
    assert map_entropy_bits(grid_with_known(0)) == 0.0


@pytest.mark.parametrize(("min_gain", "expected"), [(0.02, 5), (0.01, None), (0.07, 4)])
def test_entropy_known_area_saturates(min_gain: float, expected: int | None) -> None:
    # known 10, 50, 90, 95, 96, 96 cells every 300 s, window 600 s:
    # idx4 vs idx2: 6/96 = 0.0625; idx5 vs idx3: 1/96 = 0.0104
    inputs = seq(TIMES_300, known=[10, 50, 90, 95, 96, 96])
    assert first_stop(create_criterion("entropy", min_gain=min_gain), inputs) == expected


def test_entropy_quantity_differs_from_known_area() -> None:
    # known 12, 15, 25, 35 cells (rows of 10) every 600 s.
    # entropy in the known bbox: 20-12=8, 20-15=5, 30-25=5, 40-35=5 bits
    #   t=600: |5-8|/8 = 0.375; t=1200: |5-5|/5 = 0 -> stop at index 2.
    # known area: 15/12, 25 vs 15 (0.4), 35 vs 25 (0.29) -> never below 0.01.
    inputs = seq([0.0, 600.0, 1200.0, 1800.0], known=[12, 15, 25, 35])
    assert [map_entropy_bits(o.grid) for o in inputs] == [8.0, 5.0, 5.0, 5.0]
    assert first_stop(create_criterion("entropy", quantity="entropy"), inputs) == 2
    assert first_stop(create_criterion("entropy", quantity="known-area"), inputs) is None


def test_entropy_never_stops_on_an_empty_map() -> None:
    assert first_stop(create_criterion("entropy"), seq(TIMES_300, known=[0] * 6)) is None


# ---------------------------------------------------------------- cnn-stall
def test_cnn_stall_needs_a_still_map_and_the_model_leaning_explored() -> None:
    # known 10, 50, 90, 95, 96, 96 cells every 300 s, window 600 s (as the entropy test):
    # the change against 600 s earlier: idx2 80/90, idx3 45/95, idx4 6/96 = 0.0625, idx5 1/96 = 0.0104
    known = [10, 50, 90, 95, 96, 96]
    leaning = seq(TIMES_300, known=known, p=[0.9] * 6)
    assert first_stop(create_criterion("cnn-stall", theta=0.3, window_s=600.0, min_gain=0.05), leaning) == 5
    assert first_stop(create_criterion("cnn-stall", theta=0.3, window_s=600.0, min_gain=0.07), leaning) == 4
    # the same still map while the model says not explored: no stop; p rising past theta at the end: a stop there
    doubting = seq(TIMES_300, known=known, p=[0.9, 0.9, 0.9, 0.9, 0.2, 0.25])
    assert first_stop(create_criterion("cnn-stall", theta=0.3, window_s=600.0, min_gain=0.07), doubting) is None
    rising = seq(TIMES_300, known=known, p=[0.0, 0.0, 0.0, 0.0, 0.2, 0.35])
    assert first_stop(create_criterion("cnn-stall", theta=0.3, window_s=600.0, min_gain=0.07), rising) == 5
    # a composite with the default: the first of the two stops
    c = parse_criterion_spec("cnn:theta=0.99|cnn-stall:theta=0.3:window_s=600:min_gain=0.07")
    assert first_stop(c, leaning) == 4
    assert create_criterion("cnn-stall").needs_model
    with pytest.raises(EvaluationError, match="p_explored"):
        first_stop(create_criterion("cnn-stall"), seq(TIMES_300, known=known))
    for bad in ({"theta": 1.5}, {"window_s": 0.0}, {"min_gain": -0.1}, {"min_time_s": -1.0}):
        with pytest.raises(ConfigError):
            create_criterion("cnn-stall", **bad)


def test_cnn_stall_counts_maps_the_model_cannot_judge() -> None:
    """An unjudgeable map is no stop, but its area is in the window: the stall is measured
    against it, not against an older map."""
    known = [10, 50, 95, 96, 96]
    times = [0.0, 300.0, 600.0, 900.0, 1200.0]
    inputs = [dataclasses.replace(o, judgeable=i != 2) for i, o in enumerate(seq(times, known=known, p=[0.9] * 5))]
    # at idx4 (1200 s) the reference is idx2 (600 s, unjudgeable, 95 cells): 1/96 < 0.02 -> stop
    assert first_stop(create_criterion("cnn-stall", theta=0.5, window_s=600.0, min_gain=0.02), inputs) == 4


# ------------------------------------------------------------------ oracle
def test_oracle_stops_at_t_bar() -> None:
    c = create_criterion("oracle")
    assert c.uses_truth
    assert first_stop(c, seq(T5), truth=GroundTruth(t_bar_s=1200.0)) == 2
    assert first_stop(c, seq(T5), truth=GroundTruth(t_bar_s=1100.0)) == 2
    assert first_stop(c, seq(T5), truth=GroundTruth(t_bar_s=None)) is None


def test_oracle_needs_the_truth() -> None:
    with pytest.raises(EvaluationError, match="ground truth"):
        first_stop(create_criterion("oracle"), seq(T5))


def test_other_criteria_ignore_the_truth() -> None:
    inputs = seq(T5, p=[0.1, 0.4, 0.6, 0.9, 0.3], area=[0.1] * 5)
    c = create_criterion("cnn")
    assert first_stop(c, inputs, truth=GroundTruth(t_bar_s=0.0)) == 2


def test_conservative_area_rule_needs_the_area_estimate() -> None:
    inputs = seq(T5[:2], p=[0.9, 0.9])
    assert first_stop(create_criterion("cnn-conservative", k=2), inputs) == 1
    with pytest.raises(EvaluationError, match="area estimate"):
        first_stop(create_criterion("cnn-conservative", area_threshold=0.9), inputs)


def test_model_criteria_never_stop_on_a_map_the_model_cannot_judge() -> None:
    g = grid_with_known(50)

    def obs(t: float, p: float, judgeable: bool = True) -> CriterionInput:
        return CriterionInput(time_s=t, grid=g, p_explored=p, area_estimate=1.0, judgeable=judgeable)

    assert CriterionInput(time_s=0.0, grid=g).judgeable is True
    assert first_stop(create_criterion("cnn"), [obs(0, 1.0, False), obs(1, 1.0, False), obs(2, 0.9)]) == 2
    # A map that cannot be judged breaks a streak of explored maps.
    cons = create_criterion("cnn-conservative", k=2)
    assert first_stop(cons, [obs(0, 0.9), obs(1, 0.9, False), obs(2, 0.9), obs(3, 0.9)]) == 3
    held = create_criterion("cnn-conservative", hold_s=1.5)
    assert first_stop(held, [obs(0, 0.9), obs(1, 0.9, False), obs(2, 0.9), obs(3, 0.9), obs(4, 0.9)]) == 4
    either = create_criterion("cnn-conservative", area_threshold=0.5, combine="or")
    assert first_stop(either, [obs(0, 0.0, False), obs(1, 0.0)]) == 1
    # A stop already made stays made; criteria that do not use the model judge the map themselves.
    cnn = create_criterion("cnn")
    assert cnn.observe(obs(0, 0.9)) and cnn.observe(obs(1, 0.9, False))
    assert first_stop(create_criterion("time-budget", budget_s=1.0), [obs(0, 1.0, False), obs(1, 1.0, False)]) == 1
    with pytest.raises(EvaluationError, match="judgeable"):
        CriterionInput(time_s=0.0, grid=g, judgeable=1)  # type: ignore[arg-type]


@pytest.mark.parametrize("spec", ["cnn:theta=0.5", "cnn-conservative:theta=0.5:hold_s=30", "sprt:threshold=1"])
def test_run_start_guard_holds_every_model_criterion_back_until_min_time_s(spec: str) -> None:
    """Every map says explored from the first one: without the guard the criterion stops early;
    with ``min_time_s=90`` not before 90 s (its streak or evidence went on meanwhile), and a
    held-back stop is not latched."""
    times = [0.0, 30.0, 60.0, 90.0, 120.0]
    inputs = seq(times, p=[0.999] * 5)
    plain = parse_criterion_spec(spec)
    i_plain = first_stop(plain, inputs)
    assert i_plain is not None and times[i_plain] < 90.0
    guarded = parse_criterion_spec(spec + ":min_time_s=90")
    assert guarded.min_time_s == 90.0 and guarded.params["min_time_s"] == 90.0 and "min_time_s=90" in guarded.label
    assert first_stop(guarded, inputs) == times.index(90.0)
    guarded.reset()
    assert [guarded.observe(x) for x in inputs] == [False, False, False, True, True]
    assert "min_time_s" not in plain.params  # specs without the guard keep their labels


def test_run_start_guard_refuses_negative_or_non_numeric_times() -> None:
    for bad in (-1.0, math.inf, True, "60"):
        with pytest.raises(ConfigError, match="min_time_s: expected seconds >= 0"):
            create_criterion("cnn", min_time_s=bad)
