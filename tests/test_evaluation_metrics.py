"""Evaluation metrics on hand-made data with the answers worked out by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mapcomplete.errors import EvaluationError
from mapcomplete.evaluation.metrics import (
    area_error_bins,
    area_error_by_env,
    area_errors,
    confusion,
    false_explored_area_gap,
    run_stop,
    summarize_area_errors,
    summarize_stops,
    summarize_stops_by_env,
)

EXPLORED = [True, True, True, False, False, False, False, True]
P = [0.9, 0.6, 0.3, 0.55, 0.2, 0.85, 0.1, 0.79]


def test_confusion_theta_05() -> None:
    c = confusion(EXPLORED, P, theta=0.5)
    # predicted explored: 0, 1, 3, 5, 7 -> TE {0,1,7}, FE {3,5}, TN {4,6}, FN {2}
    assert (c.te, c.fe, c.tn, c.fn, c.n) == (3, 2, 2, 1, 8)
    assert c.accuracy == pytest.approx(5 / 8)
    assert c.precision == pytest.approx(3 / 5)
    assert c.recall == pytest.approx(3 / 4)
    d = c.as_dict()
    assert d["te_pct"] == pytest.approx(37.5)
    assert d["fe_pct"] == pytest.approx(25.0)
    assert d["tn_pct"] == pytest.approx(25.0)
    assert d["fn_pct"] == pytest.approx(12.5)
    assert d["theta"] == 0.5 and d["n_maps"] == 8


def test_confusion_theta_08() -> None:
    c = confusion(EXPLORED, P, theta=0.8)
    # predicted explored: 0, 5 -> TE {0}, FE {5}, TN {3,4,6}, FN {1,2,7}
    assert (c.te, c.fe, c.tn, c.fn) == (1, 1, 3, 3)
    assert (c.accuracy, c.precision, c.recall) == (0.5, 0.5, 0.25)


def test_confusion_reproduces_the_reference_table_row() -> None:
    # Table I, batch, theta 0.5: TE 1472, FE 53, TN 1324, FN 160 of 3009 maps.
    truth = np.array([True] * 1472 + [False] * 53 + [False] * 1324 + [True] * 160)
    p = np.array([0.9] * 1472 + [0.9] * 53 + [0.1] * 1324 + [0.1] * 160)
    c = confusion(truth, p, theta=0.5)
    assert c.n == 3009
    assert c.accuracy == pytest.approx(0.9292, abs=1e-4)  # the reference's 92.9 %
    assert c.pct(c.fe) == pytest.approx(1.76, abs=0.005)
    assert c.precision == pytest.approx(0.965, abs=1e-3)
    assert c.recall == pytest.approx(0.902, abs=1e-3)


def test_confusion_undefined_ratios_are_none() -> None:
    c = confusion([False, False], [0.1, 0.2], theta=0.5)
    assert (c.te, c.fe, c.tn, c.fn) == (0, 0, 2, 0)
    assert c.precision is None and c.recall is None and c.accuracy == 1.0
    empty = confusion([], [], theta=0.5)
    assert empty.accuracy is None and empty.pct(0) is None


@pytest.mark.parametrize(
    ("explored", "p", "theta", "msg"),
    [
        ([True], [0.5, 0.2], 0.5, "different lengths"),
        ([True], [1.5], 0.5, "probabilities"),
        ([True], [math.nan], 0.5, "NaN"),
        ([True], [0.5], 0.0, "theta"),
        ([[True]], [[0.5]], 0.5, "1-D"),
    ],
)
def test_confusion_bad_inputs(explored: object, p: object, theta: float, msg: str) -> None:
    with pytest.raises(EvaluationError, match=msg):
        confusion(explored, p, theta=theta)  # type: ignore[arg-type]


# ------------------------------------------------------------------ stopping
TIMES = [0.0, 600.0, 1200.0, 1800.0, 2400.0, 3000.0]
AREA = [0.1, 0.5, 0.9, 0.95, 0.98, 1.0]


def test_stop_two_snapshots_after_t_bar() -> None:
    s = run_stop(env="e", run=0, times_s=TIMES, area_fraction=AREA, T_s=3000.0, t_bar_s=1200.0, stop_index=4)
    assert s.fired and s.stop_index == 4 and s.t_hat_s == 2400.0
    assert s.delta_t_hat == pytest.approx(0.2)  # |3000 - 2400| / 3000
    assert s.delta_t_bar == pytest.approx(0.6)  # |3000 - 1200| / 3000
    assert s.err_t == pytest.approx(0.4)  # |1200 - 2400| / 3000
    assert s.area_at_stop == 0.98
    assert s.area_missed == pytest.approx(0.02)
    assert not s.early


def test_stop_too_early() -> None:
    s = run_stop(env="e", run=1, times_s=TIMES, area_fraction=AREA, T_s=3000.0, t_bar_s=1200.0, stop_index=1)
    assert s.delta_t_hat == pytest.approx(0.8)
    assert s.err_t == pytest.approx(0.2)
    assert s.area_missed == pytest.approx(0.5)
    assert s.early


def test_stop_at_t_bar_is_not_early() -> None:
    s = run_stop(env="e", run=1, times_s=TIMES, area_fraction=AREA, T_s=3000.0, t_bar_s=1200.0, stop_index=2)
    assert s.err_t == 0.0 and not s.early and s.delta_t_hat == pytest.approx(s.delta_t_bar)


def test_never_fired_stops_at_T() -> None:
    s = run_stop(env="f", run=2, times_s=TIMES[:5], area_fraction=AREA[:5], T_s=3000.0, t_bar_s=1200.0,
                 stop_index=None)
    assert not s.fired and s.stop_index is None
    assert s.t_hat_s == 3000.0 and s.delta_t_hat == 0.0
    assert s.err_t == pytest.approx(0.6)
    assert s.area_missed == pytest.approx(0.02)  # area of the last snapshot (0.98)


def test_no_explored_snapshot_means_t_bar_is_T() -> None:
    s = run_stop(env="f", run=3, times_s=TIMES, area_fraction=AREA, T_s=3000.0, t_bar_s=math.nan, stop_index=3)
    assert not s.t_bar_known and s.t_bar_s == 3000.0
    assert s.delta_t_bar == 0.0
    assert s.err_t == pytest.approx(0.4)
    assert s.early


@pytest.mark.parametrize(
    ("kwargs", "msg"),
    [
        ({"stop_index": 6}, "not a snapshot index"),
        ({"stop_index": -1}, "not a snapshot index"),
        ({"T_s": 0.0}, "T_s"),
        ({"times_s": TIMES[::-1]}, "must not decrease"),
        ({"times_s": [], "area_fraction": []}, "no snapshot"),
    ],
)
def test_run_stop_bad_inputs(kwargs: dict[str, object], msg: str) -> None:
    args: dict[str, object] = dict(env="e", run=0, times_s=TIMES, area_fraction=AREA, T_s=3000.0,
                                   t_bar_s=1200.0, stop_index=2)
    args.update(kwargs)
    with pytest.raises(EvaluationError, match=msg):
        run_stop(**args)  # type: ignore[arg-type]


def test_summaries() -> None:
    late = run_stop(env="a", run=0, times_s=TIMES, area_fraction=AREA, T_s=3000.0, t_bar_s=1200.0, stop_index=4)
    early = run_stop(env="a", run=1, times_s=TIMES, area_fraction=AREA, T_s=3000.0, t_bar_s=1200.0, stop_index=1)
    never = run_stop(env="b", run=0, times_s=TIMES, area_fraction=AREA, T_s=3000.0, t_bar_s=1200.0,
                     stop_index=None)
    s = summarize_stops([late, early, never])
    assert s.n_runs == 3
    assert s.delta_t_hat == pytest.approx((0.2 + 0.8 + 0.0) / 3)
    assert s.delta_t_bar == pytest.approx(0.6)
    assert s.err_t == pytest.approx((0.4 + 0.2 + 0.6) / 3)
    assert s.area_missed == pytest.approx((0.02 + 0.5 + 0.0) / 3)
    assert s.area_missed_max == pytest.approx(0.5)
    assert (s.n_early, s.n_never_fired, s.n_no_t_bar) == (1, 1, 0)
    assert s.t_hat_s == pytest.approx((2400 + 600 + 3000) / 3)
    by_env = summarize_stops_by_env([never, late, early])
    assert list(by_env) == ["a", "b"]
    assert by_env["a"].delta_t_hat == pytest.approx(0.5)
    assert by_env["a"].delta_t_hat_std == pytest.approx(0.3)
    assert by_env["b"].n_runs == 1
    with pytest.raises(EvaluationError, match="no run"):
        summarize_stops([])


# ------------------------------------------------------------------ area
def test_area_errors_by_env_and_bins() -> None:
    a = [0.05, 0.15, 0.15, 0.95, 1.0]
    est = [0.25, 0.1, 0.3, 0.9, 0.9]
    err = area_errors(a, est)
    np.testing.assert_allclose(err, [0.2, 0.05, 0.15, 0.05, 0.1])
    by_env = area_error_by_env(["x", "y", "x", "y", "y"], a, est)
    assert by_env["x"].n_maps == 2 and by_env["x"].mean == pytest.approx(0.175)
    assert by_env["y"].mean == pytest.approx(0.2 / 3)
    overall = summarize_area_errors(err)
    assert overall.mean == pytest.approx(0.11) and overall.median == pytest.approx(0.1)
    assert overall.max == pytest.approx(0.2)
    bins = area_error_bins(a, est, n_bins=10)
    assert len(bins) == 10
    assert (bins[0].n_maps, bins[0].mean, bins[0].std) == (1, pytest.approx(0.2), 0.0)
    assert bins[1].n_maps == 2 and bins[1].mean == pytest.approx(0.1) and bins[1].std == pytest.approx(0.05)
    assert bins[9].n_maps == 2 and bins[9].mean == pytest.approx(0.075) and bins[9].std == pytest.approx(0.025)
    assert bins[5].n_maps == 0 and bins[5].mean is None and bins[5].std is None
    assert (bins[9].lo, bins[9].hi) == (pytest.approx(0.9), 1.0)


def test_area_bad_inputs() -> None:
    with pytest.raises(EvaluationError, match="different lengths"):
        area_errors([0.1], [0.1, 0.2])
    with pytest.raises(EvaluationError, match="n_bins"):
        area_error_bins([0.1], [0.1], n_bins=0)
    with pytest.raises(EvaluationError, match="expected 1 names"):
        area_error_by_env(["a", "b"], [0.1], [0.2])


def test_false_explored_area_gap() -> None:
    runs = [0, 0, 0, 1, 1]
    a = [0.6, 0.8, 0.9, 0.7, 0.85]
    explored = [False, False, True, False, False]
    p = [0.1, 0.7, 0.9, 0.6, 0.2]
    # FE: map 1 (run 0: first explored has A 0.9 -> 0.1), map 3 (run 1: none -> 1 - 0.7 = 0.3)
    assert false_explored_area_gap(runs, a, explored, p, theta=0.5) == pytest.approx(0.2)
    assert false_explored_area_gap(runs, a, explored, p, theta=0.95) is None


def test_pareto_front() -> None:
    # (time saved, area missed): A (0.4, 0.05), B (0.3, 0.01), C (0.3, 0.05) dominated by A and B,
    # D (0.0, 0.0) on the front (nothing misses less), E (0.4, 0.05) ties A: neither dominates
    ts = [0.4, 0.3, 0.3, 0.0, 0.4]
    am = [0.05, 0.01, 0.05, 0.0, 0.05]
    from mapcomplete.evaluation.metrics import pareto_front

    assert pareto_front(ts, am) == [0, 1, 3, 4]
    assert pareto_front([], []) == []
