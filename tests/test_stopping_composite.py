"""Composite stopping criteria ``A|B`` (stopping.base.AnyOf): the first of the members' stops."""

from __future__ import annotations

import dataclasses

import pytest

from mapcomplete.errors import ConfigError, EvaluationError, RegistryError
from mapcomplete.evaluation.runner import make_criteria
from mapcomplete.evaluation.selection import candidate_specs
from mapcomplete.stopping import AnyOf, GroundTruth, first_stop, parse_criterion_spec
from test_stopping import T5, seq

P = [0.1, 0.4, 0.6, 0.9, 0.3]
FRONTIERS = [3, 2, 1, 0, 0]


@pytest.mark.parametrize(("spec", "expected"), [
    ("cnn:theta=0.5|frontiers", 2),  # the model first
    ("cnn:theta=0.95|frontiers", 3),  # the model never: the explorer's end
    ("cnn:theta=0.8|frontiers:max_frontiers=2", 1),  # the explorer's (looser) end first
    ("frontiers|cnn:theta=0.5", 2),  # the order of the members does not matter
    ("cnn:theta=0.95|frontiers:max_frontiers=0|time-budget:budget_s=1200", 2),  # three members
])
def test_the_first_stop_of_any_member(spec: str, expected: int) -> None:
    c = parse_criterion_spec(spec)
    assert isinstance(c, AnyOf)
    assert first_stop(c, seq(T5, p=P, area=[0.5] * 5, frontiers=FRONTIERS)) == expected


def test_every_member_sees_every_input() -> None:
    """The hold rule's streak goes on while the other member is asked too: k = 3 maps of
    p >= 0.5 from the first map stop at the third map, alone or in the composite."""
    inputs = seq(T5, p=[0.6] * 5, area=[0.5] * 5, frontiers=[5] * 5)
    alone = first_stop(parse_criterion_spec("cnn-conservative:theta=0.5:k=3"), inputs)
    both = first_stop(parse_criterion_spec("cnn-conservative:theta=0.5:k=3|frontiers"), inputs)
    assert alone == both == 2


def test_labels_params_and_needs() -> None:
    c = parse_criterion_spec("cnn-conservative:theta=0.5:hold_s=180 | frontiers")
    assert c.label == ("cnn-conservative(theta=0.5, k=2, area_threshold=None, combine=and, hold_s=180)"
                       "|frontiers(max_frontiers=0, min_frontier_cells=3)")
    assert c.short_label == "cnn-conservative(hold_s=180)|frontiers"
    assert c.params == {"of": c.label.split("|")}
    assert c.needs_model and not c.uses_truth
    plain = parse_criterion_spec("frontiers|time-budget:budget_s=1200")
    assert not plain.needs_model
    assert first_stop(plain, seq(T5, frontiers=[3, 3, 3, 3, 3])) == 2  # no model, no p needed
    # a composite is a criterion of its own beside its members (distinct labels)
    crits = make_criteria(["cnn", "cnn|frontiers", "frontiers"])
    assert [x.label for x in crits] == ["cnn(theta=0.5)", "cnn(theta=0.5)|frontiers(max_frontiers=0, min_frontier_cells=3)",
                                        "frontiers(max_frontiers=0, min_frontier_cells=3)"]


def test_a_member_that_needs_the_model_still_needs_it() -> None:
    with pytest.raises(EvaluationError, match="needs model predictions"):
        first_stop(parse_criterion_spec("cnn|frontiers"), seq(T5, frontiers=FRONTIERS))


def test_an_unjudgeable_map_stops_only_the_members_without_the_model() -> None:
    inputs = [dataclasses.replace(o, judgeable=False) for o in seq(T5, p=[0.9] * 5, area=[0.5] * 5,
                                                                   frontiers=FRONTIERS)]
    assert first_stop(parse_criterion_spec("cnn"), inputs) is None
    assert first_stop(parse_criterion_spec("cnn|frontiers"), inputs) == 3


def test_latches_resets_and_keeps_time_order() -> None:
    c = parse_criterion_spec("cnn:theta=0.5|frontiers")
    inputs = seq(T5, p=P, area=[0.5] * 5, frontiers=FRONTIERS)
    assert [c.observe(o) for o in inputs] == [False, False, True, True, True]
    assert c.stopped
    c.reset()
    assert not c.stopped and c.observe(inputs[0]) is False
    c.observe(inputs[3])
    with pytest.raises(EvaluationError, match="time went backwards"):
        c.observe(inputs[1])


def test_a_member_that_uses_the_truth_needs_it_at_reset() -> None:
    c = parse_criterion_spec("oracle|frontiers")
    assert c.uses_truth
    with pytest.raises(EvaluationError, match="uses the ground truth"):
        c.reset()
    c.reset(truth=GroundTruth(t_bar_s=1200.0))
    assert first_stop(c, seq(T5, frontiers=[3] * 5), truth=GroundTruth(t_bar_s=1200.0)) == 2


@pytest.mark.parametrize(("spec", "exc", "msg"), [
    ("cnn||frontiers", ConfigError, "no empty part"),
    ("cnn|", ConfigError, "no empty part"),
    ("cnn|nope", RegistryError, "frontiers"),  # the registry lists the valid names
    ("cnn|frontiers:max_frontiers=-1", ConfigError, "max_frontiers"),
])
def test_bad_composites_are_named(spec: str, exc: type[Exception], msg: str) -> None:
    with pytest.raises(exc, match=msg):
        parse_criterion_spec(spec)


def test_candidates_with_composites() -> None:
    plain = candidate_specs()
    both = candidate_specs(either=["frontiers"])
    assert len(both) == 2 * len(plain) == 172
    assert both[0::2] == plain and all(b == f"{p}|frontiers" for p, b in zip(plain, both[1::2], strict=True))
    assert len({parse_criterion_spec(s).label for s in both}) == 172
    with pytest.raises(EvaluationError, match="either: expected distinct plain criterion specs"):
        candidate_specs(either=["frontiers", "frontiers"])
    with pytest.raises(EvaluationError, match="either"):
        candidate_specs(either=["cnn|frontiers"])


SPRT_GATED = "sprt:threshold=3:p0=0.5:decay_growth=0.03:min_area=0.7"


@pytest.mark.parametrize("p", [
    [0.2, 0.99, 0.99, 0.99, 0.99],  # the model says explored from the second map
    [0.99, 0.99, 0.99, 0.99, 0.99],
    [0.1, 0.2, 0.3, 0.2, 0.1],  # never
])
def test_the_explorers_end_changes_nothing_without_a_count(p: list[float]) -> None:
    """``SPRT|frontiers:source=explorer`` makes exactly the sprt's stops where no explorer count is
    given (a node without a count topic, a bag or a map folder without one), and with a count it
    stops at the explorer's end at the latest."""
    area = [0.6, 0.8, 0.9, 0.95, 0.97]
    alone = first_stop(parse_criterion_spec(SPRT_GATED), seq(T5, p=p, area=area))
    both = first_stop(parse_criterion_spec(SPRT_GATED + "|frontiers:source=explorer"), seq(T5, p=p, area=area))
    assert both == alone
    counted = seq(T5, p=p, area=area, frontiers=[4, 2, 0, 0, 0])
    with_count = first_stop(parse_criterion_spec(SPRT_GATED + "|frontiers:source=explorer"), counted)
    assert with_count is not None and with_count <= 2
    assert alone is None or with_count == min(alone, 2)
