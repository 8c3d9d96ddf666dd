"""The written rule that picks the default criterion, on figures written out by hand."""

from __future__ import annotations

import pytest

from mapcomplete.errors import EvaluationError
from mapcomplete.evaluation.selection import candidate_specs, family_of, select_by_rule
from mapcomplete.stopping import parse_criterion_spec


def fig(saved: float, missed: float, worst: float) -> dict[str, float]:
    return {"delta_t_hat": saved, "area_missed": missed, "area_missed_max": worst}


def test_the_rule() -> None:
    figures = {
        "cnn": fig(0.60, 0.020, 0.10),  # saves most, misses too much
        "hold": fig(0.50, 0.004, 0.031),  # worst run over 3 %
        "sprt_a": fig(0.45, 0.005, 0.030),  # admissible, at both limits
        "sprt_b": fig(0.45, 0.003, 0.020),  # admissible, same time saved, misses less: the pick
        "slow": fig(0.10, 0.001, 0.005),
    }
    sel = select_by_rule(figures)
    assert sel.pick == "sprt_b"
    assert sel.admissible == ["sprt_a", "sprt_b", "slow"]
    assert [r["admissible"] for r in sel.table] == [False, False, True, True, True]
    assert select_by_rule(figures, ["sprt_a", "slow"]).pick == "sprt_a"
    assert select_by_rule(figures, ["cnn", "hold"]).pick is None  # none admissible: no pick
    assert select_by_rule(figures, ["cnn", "hold"], max_mean_missed=0.03, max_worst_missed=0.2).pick == "cnn"
    with pytest.raises(EvaluationError, match="no figures for nope"):
        select_by_rule(figures, ["nope"])


def test_ranked_is_the_rule_applied_again_to_the_rest() -> None:
    figures = {
        "cnn": fig(0.60, 0.020, 0.10),  # not admissible
        "a": fig(0.30, 0.004, 0.02),
        "b": fig(0.45, 0.003, 0.02),
        "c": fig(0.30, 0.002, 0.02),  # ties with a on time saved, misses less: before a
        "d": fig(0.30 + 5e-10, 0.004, 0.02),  # within 1e-9: a tie; after c (misses more), after a (later)
    }
    sel = select_by_rule(figures)
    assert sel.ranked == ["b", "c", "a", "d"]
    assert sel.ranked[0] == sel.pick
    assert select_by_rule(figures, ["cnn"]).ranked == []


def test_candidates_parse_and_are_unique() -> None:
    specs = candidate_specs()
    labels = [parse_criterion_spec(s).label for s in specs]
    assert len(specs) == 86 and len(set(labels)) == len(labels)
    assert [family_of(s) for s in specs[:1]] == ["cnn"] and family_of(labels[-1]) == "sprt"
    assert "cnn-conservative:theta=0.8:hold_s=30" in specs and "sprt:threshold=3:p0=0.5" in specs
    guarded = candidate_specs(guards_s=(0, 300))
    assert len(guarded) == 172 and guarded[:2] == ["cnn:theta=0.5", "cnn:theta=0.5:min_time_s=300"]
    assert guarded[::2] == specs
    assert parse_criterion_spec(guarded[-1]).min_time_s == 300.0
    with pytest.raises(EvaluationError, match="guards_s"):
        candidate_specs(guards_s=(0, -5))


def test_gated_candidates_follow_their_ungated_twins() -> None:
    specs = candidate_specs()
    gated = candidate_specs(area_gate=0.7, guards_s=(0, 60))
    assert len(gated) == 4 * 86
    assert gated[:4] == ["cnn:theta=0.5", "cnn:theta=0.5:min_time_s=60",
                         "cnn-conservative:theta=0.5:k=1:area_threshold=0.7",
                         "cnn-conservative:theta=0.5:k=1:area_threshold=0.7:min_time_s=60"]
    assert gated[::4] == specs
    assert "cnn-conservative:theta=0.8:hold_s=30:area_threshold=0.7" in gated
    assert "sprt:threshold=3:p0=0.5:min_area=0.7:min_time_s=60" in gated
    crits = [parse_criterion_spec(s) for s in gated]
    assert len({c.label for c in crits}) == len(gated)
    assert crits[2].params["area_threshold"] == 0.7 and crits[2].params["k"] == 1
    for bad in (0.0, 1.5, True):
        with pytest.raises(EvaluationError, match="area_gate"):
            candidate_specs(area_gate=bad)
