"""The area calibration (isotonic map of Â to A_t): written-out fits, the auto choice by
cross-validation over buildings, the calibration file, and the estimator applying it."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from mapcomplete.errors import ModelError
from mapcomplete.grid import Cell, OccupancyGrid
from mapcomplete.model.area_calibration import AreaCalibration, fit_area_calibration, group_folds
from mapcomplete.model.calibration import (
    Calibration,
    fit_calibration,
    load_calibration,
    save_calibration,
)


def test_isotonic_area_map_written_out() -> None:
    # pool-adjacent-violators: (0.2, 0.1) violate the order and pool to 0.15
    cal, fit = fit_area_calibration([0.2, 0.1, 0.5, 0.6], [0.1, 0.2, 0.3, 0.4], method="isotonic")
    assert cal.method == "isotonic"
    assert cal.apply([0.1, 0.2, 0.3, 0.4]) == pytest.approx([0.15, 0.15, 0.5, 0.6])
    assert cal.apply_one(0.35) == pytest.approx(0.55)  # linear between knots
    assert cal.apply([0.0, 1.0, 1.5]) == pytest.approx([0.15, 0.6, 0.6])  # clipped outside the knots
    assert fit["mean_abs_error_raw"] == pytest.approx(np.mean([0.1, 0.1, 0.2, 0.2]))
    assert fit["mean_abs_error_isotonic_in_sample"] == pytest.approx(np.mean([0.05, 0.05, 0.0, 0.0]))
    assert fit["mean_abs_error_isotonic_cv"] is None  # no groups


def test_group_folds_keep_each_building_on_one_side() -> None:
    groups = ["b", "a", "c", "a", "b", "d"]
    folds = group_folds(groups, 6, k=2)
    assert folds is not None and len(folds) == 2
    # sorted names a, b, c, d dealt round-robin: a, c -> fold 0; b, d -> fold 1
    assert folds[0].tolist() == [False, True, True, True, False, False]
    assert group_folds(["a"] * 3, 3) is None and group_folds(None, 3) is None
    with pytest.raises(ModelError, match="2 group names for 3 maps"):
        group_folds(["a", "b"], 3)


def test_auto_takes_isotonic_only_where_it_helps_on_held_out_buildings() -> None:
    rng = np.random.default_rng(0)
    n = 3000
    groups = [f"env_{i % 12}" for i in range(n)]
    a_true = rng.uniform(0.3, 0.9, n)
    biased = np.clip(a_true - 0.1 * (1.0 - a_true) + rng.normal(0.0, 0.02, n), 0.0, 1.0)  # under-estimates
    cal, fit = fit_area_calibration(a_true, biased, groups=groups)
    assert cal.method == "isotonic" and fit["n_folds"] == 5
    assert fit["mean_abs_error_isotonic_cv"] < fit["mean_abs_error_raw"] - 0.02
    assert fit_area_calibration(a_true, biased, groups=groups, n_folds=12)[1]["n_folds"] == 12  # one per group
    # E[A_t | Â] = Â (noise on the truth given the estimate, within (0, 1)): nothing to correct
    # (noise on Â given the truth would not do: regressing A_t on it shrinks towards the mean)
    a_hat = rng.uniform(0.3, 0.9, n)
    cal, fit = fit_area_calibration(a_hat + rng.normal(0.0, 0.05, n), a_hat, groups=groups)
    assert cal.method == "identity" and "not below" in fit["chosen_because"]
    assert fit["mean_abs_error_isotonic_cv"] >= fit["mean_abs_error_raw"]
    cal, fit = fit_area_calibration(a_true, biased)  # no groups: no evidence, Â kept
    assert cal.method == "identity" and "fewer than 2 groups" in fit["chosen_because"]
    assert cal.apply([0.3, 1.2]) == pytest.approx([0.3, 1.0])


def test_area_calibration_bad_input() -> None:
    with pytest.raises(ModelError, match="as many A_t as Â values"):
        fit_area_calibration([0.5, 0.6], [0.5])
    with pytest.raises(ModelError, match="finite"):
        fit_area_calibration([0.5, np.nan], [0.5, 0.6])
    with pytest.raises(ModelError, match="expected one of auto, isotonic, identity"):
        fit_area_calibration([0.5], [0.5], method="linear")
    with pytest.raises(ModelError, match="area calibration method"):
        fit_calibration([0.2, 0.9], [0, 1], area_true=[0.5, 0.9], area_estimate=[0.5, 0.9], area_method="linear")


def test_calibration_file_keeps_the_area_map_and_reads_old_files(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    a_true = rng.uniform(0.2, 1.0, 600)
    a_hat = np.clip(a_true - 0.15 * a_true * (1 - a_true), 0, 1)
    p = np.clip(a_true, 0.01, 0.99)
    y = (a_true > 0.7).astype(float)
    groups = [f"env_{i % 6}" for i in range(600)]
    default = fit_calibration(p, y, method="temperature", groups=groups, area_true=a_true, area_estimate=a_hat)
    assert default.area_calibration == AreaCalibration(method="identity")  # opt-in: Â kept unless asked
    cal = fit_calibration(p, y, method="temperature", groups=groups, area_true=a_true, area_estimate=a_hat,
                          area_method="auto")
    assert cal.area_calibration is not None and cal.area_calibration.method == "isotonic"
    assert cal.fit["area_calibration"]["method"] == "isotonic"
    # the error model describes the calibrated Â: its median error is near 0 in every bin
    assert cal.area_error is not None
    assert max(abs(b["q"][1]) for b in cal.area_error.bins if not b["pooled"]) < 0.01
    path = save_calibration(cal, tmp_path / "calibration.json")
    back = load_calibration(path)
    assert back.area_calibration == cal.area_calibration
    assert back.apply_area(0.5) == pytest.approx(cal.area_calibration.apply_one(0.5))
    assert json.loads(path.read_text())["format"] == "mapcomplete-calibration/2"
    # a /1 file (before the area map existed) still loads, Â unchanged
    old = {k: v for k, v in cal.to_dict().items() if k != "area_calibration"} | {"format": "mapcomplete-calibration/1"}
    path.write_text(json.dumps(old))
    back = load_calibration(path)
    assert back.area_calibration is None and back.apply_area(0.42) == 0.42 and back.apply_area(1.3) == 1.0
    for area_cal, msg in [({"method": "spline"}, "unknown area calibration method 'spline'"),
                          ({"method": "isotonic", "x": [0.5, 0.1], "y": [0.1, 0.2]}, "sorted"),
                          ({"method": "isotonic", "x": [0.1]}, "lists 'x' and 'y'"),
                          ([0.1], "must be an object")]:
        path.write_text(json.dumps(cal.to_dict() | {"area_calibration": area_cal}))
        with pytest.raises(ModelError, match=msg) as info:
            load_calibration(path)
        assert str(path) in str(info.value)


def test_estimator_reports_the_calibrated_and_the_raw_area(tmp_path: Path) -> None:
    import torch

    from mapcomplete.model.checkpoint import save_checkpoint
    from mapcomplete.model.infer import CompletenessEstimator
    from mapcomplete.model.nets import create_model

    torch.manual_seed(0)
    d = tmp_path / "m"
    d.mkdir()
    save_checkpoint(d / "model.pt", create_model("tiny", task="two-head", image_size=32))
    cells = np.full((40, 40), int(Cell.FREE), np.uint8)
    cells[:, 20:] = int(Cell.UNKNOWN)
    grid = OccupancyGrid(cells, 0.1)
    raw = CompletenessEstimator.load(d, min_known_m2=0.0).predict(grid)
    assert raw.area_fraction is not None and raw.area_fraction_raw == raw.area_fraction
    # a map that sends every Â to 0.25 .. 0.75, linear in between
    area_map = AreaCalibration(method="isotonic", x=(0.0, 1.0), y=(0.25, 0.75))
    save_calibration(Calibration(method="identity", params={}, area_calibration=area_map), d / "calibration.json")
    est = CompletenessEstimator.load(d, min_known_m2=0.0)
    pred = est.predict(grid)
    assert pred.area_fraction_raw == pytest.approx(raw.area_fraction)
    assert pred.area_fraction == pytest.approx(0.25 + 0.5 * raw.area_fraction)
    assert pred.estimated_total_free_m2 == pytest.approx(8.0 / pred.area_fraction)
    assert pred.p_explored == raw.p_explored
    (many,) = est.predict_many([grid])
    assert many.area_fraction == pytest.approx(pred.area_fraction)
    bare = est.predict(cells)  # a bare cell array: no metres, the same Â map
    assert bare.area_fraction == pytest.approx(0.25 + 0.5 * bare.area_fraction_raw)
    shutil.rmtree(d)
