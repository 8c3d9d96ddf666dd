"""Calibration of p_explored (temperature, isotonic, ECE, calibration.json), how much is left
(remaining free area and its interval, coverage rate), and ``mapcomplete calibrate``."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from mapcomplete.cli.main import main
from mapcomplete.dataset.store import (
    RunRecord,
    manifest_rows,
    write_manifest,
    write_metadata,
    write_run,
)
from mapcomplete.errors import ModelError
from mapcomplete.grid import Cell, OccupancyGrid, Pose2D
from mapcomplete.model.calibration import (
    AreaErrorModel,
    Calibration,
    expected_calibration_error,
    fit_area_error_model,
    fit_calibration,
    fit_temperature,
    load_calibration,
    model_fingerprint,
    reliability_bins,
    save_calibration,
    smoothed_targets,
)
from mapcomplete.model.remaining import CoverageRate, estimate_remaining, known_free_m2


# ------------------------------------------------------------------------------------ ECE
def test_ece_written_out() -> None:
    # bin [1/15, 2/15): p 0.1, 0.1, explored 1 of 2 -> |0.5 - 0.1| = 0.4, weight 2/4
    # bin [13/15, 14/15): p 0.9, 0.9, explored 2 of 2 -> |1.0 - 0.9| = 0.1, weight 2/4
    assert expected_calibration_error([0.1, 0.1, 0.9, 0.9], [0, 1, 1, 1]) == pytest.approx(0.25)
    assert expected_calibration_error([0.0, 1.0], [0, 1]) == 0.0
    assert expected_calibration_error([], []) is None
    bins = reliability_bins([1.0, 0.0, 0.5], [1, 0, 1])
    assert len(bins) == 15 and bins[-1]["n"] == 1 and bins[0]["n"] == 1 and bins[7]["n"] == 1
    assert bins[-1]["hi"] == 1.0 and bins[3]["n"] == 0 and bins[3]["mean_p"] is None
    with pytest.raises(ModelError, match="in \\[0, 1\\]"):
        expected_calibration_error([1.5], [1])


def synthetic(n: int = 4000, sharpen: float = 3.0, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Labels drawn from sigmoid(z); the 'model' reports sigmoid(sharpen * z): over-confident."""
    rng = np.random.default_rng(seed)
    z = rng.normal(0.0, 1.5, n)
    y = (rng.random(n) < 1.0 / (1.0 + np.exp(-z))).astype(float)
    return 1.0 / (1.0 + np.exp(-sharpen * z)), y


def test_temperature_undoes_over_confidence() -> None:
    p, y = synthetic()
    t = fit_temperature(p, y)
    assert 2.6 < t < 3.4
    cal = fit_calibration(p, y, method="temperature")
    assert cal.method == "temperature" and cal.params["temperature"] == pytest.approx(t)
    assert cal.fit["ece_raw"] > 0.05 and cal.fit["ece_calibrated_in_sample"] < 0.03
    assert cal.apply_one(0.5) == pytest.approx(0.5)


def test_smoothed_targets_keep_a_separable_split_finite() -> None:
    assert smoothed_targets([1, 1, 0]).tolist() == pytest.approx([3 / 4, 3 / 4, 1 / 3])
    p = np.array([0.01, 0.02, 0.97, 0.99, 0.995])
    t = fit_temperature(p, [0, 0, 1, 1, 1])
    assert 0.05 < t < 20.0
    cal = fit_calibration(p, [0, 0, 1, 1, 1], method="isotonic")
    assert 0.0 < cal.apply_one(0.001) < cal.apply_one(0.999) < 1.0


def test_isotonic_and_auto_by_cross_validation() -> None:
    p, y = synthetic(n=3000, seed=1)
    groups = [f"env{i % 6}" for i in range(p.size)]
    iso = fit_calibration(p, y, method="isotonic", groups=groups)
    q = iso.apply(np.linspace(0, 1, 101))
    assert np.all(np.diff(q) >= -1e-12)  # monotone
    assert iso.fit["n_folds"] == 5 and iso.fit["ece_calibrated_cv"] is not None
    auto = fit_calibration(p, y, method="auto", groups=groups)
    cands = auto.fit["candidates"]
    assert auto.method == min(cands, key=lambda m: cands[m]["log_loss_cv"])
    one_group = fit_calibration(p, y, method="auto", groups=["a"] * p.size)
    assert one_group.method == "temperature" and "fewer than 2 groups" in one_group.fit["chosen_because"]


def test_auto_keeps_the_raw_p_when_no_fit_helps() -> None:
    p, y = synthetic(n=3000, sharpen=1.0, seed=2)  # already calibrated
    groups = [f"env{i % 6}" for i in range(p.size)]
    cal = fit_calibration(p, y, method="auto", groups=groups)
    cands = cal.fit["candidates"]
    assert set(cands) == {"temperature", "isotonic", "identity"}
    assert cands["identity"]["log_loss_cv"] == pytest.approx(cands["identity"]["log_loss_in_sample"])
    assert cal.method == min(("identity", "temperature", "isotonic"), key=lambda m: cands[m]["log_loss_cv"])
    if cal.method == "identity":
        assert cal.apply_one(0.37) == pytest.approx(0.37)
    back = Calibration.from_dict(Calibration(method="identity", params={}).to_dict())
    assert back.method == "identity" and back.apply_one(0.2) == pytest.approx(0.2)


def test_identity_asked_for_keeps_the_raw_p_and_fits_the_area_error() -> None:
    p, y = synthetic(n=500)
    area_true = np.linspace(0.2, 1.0, p.size)
    cal = fit_calibration(p, y, method="identity", area_true=area_true, area_estimate=area_true - 0.05)
    assert cal.method == "identity" and cal.apply_one(0.37) == pytest.approx(0.37)
    assert cal.to_dict()["area_error"]  # the error model of the area estimate is there all the same


def test_one_class_is_refused() -> None:
    with pytest.raises(ModelError, match="both classes"):
        fit_calibration([0.2, 0.9], [1, 1])
    with pytest.raises(ModelError, match="method"):
        fit_calibration([0.2, 0.9], [0, 1], method="platt")


def test_calibration_file_round_trip_and_bad_files(tmp_path: Path) -> None:
    p, y = synthetic(n=500)
    area_true = np.clip(np.linspace(0.0, 1.0, 500), 0, 1)
    cal = fit_calibration(p, y, method="isotonic", area_true=area_true, area_estimate=area_true - 0.05)
    path = save_calibration(cal, tmp_path / "calibration.json")
    back = load_calibration(path)
    assert back.method == "isotonic" and back.path == path
    assert np.allclose(back.apply(p), cal.apply(p))
    assert back.area_error is not None and back.area_error.quantiles_for(0.5) == pytest.approx((0.05, 0.05, 0.05))
    bad = tmp_path / "bad.json"
    for text, msg in [("{not json", "not valid JSON"), ("[]", "expected a JSON object"),
                      ('{"format": "x"}', "not a mapcomplete calibration"),
                      ('{"format": "mapcomplete-calibration/1", "method": "temperature", "params": {"temperature": -1}}',
                       "temperature must be"),
                      ('{"format": "mapcomplete-calibration/1", "method": "isotonic", "params": {"x": [0.5, 0.1], "y": [0, 1]}}',
                       "sorted"),
                      ('{"format": "mapcomplete-calibration/1", "method": "magic", "params": {}}', "unknown calibration")]:
        bad.write_text(text)
        with pytest.raises(ModelError, match=msg) as info:
            load_calibration(bad)
        assert str(bad) in str(info.value)
    with pytest.raises(ModelError, match="not found"):
        load_calibration(tmp_path / "missing.json")


# ------------------------------------------------------------------------------ remaining
def error_model(q_lo: float, q_hi: float) -> AreaErrorModel:
    return AreaErrorModel(quantiles=(0.05, 0.5, 0.95), edges=(0.0, 1.0),
                          bins=({"lo": 0.0, "hi": 1.0, "n": 100, "pooled": False, "q": [q_lo, 0.0, q_hi]},),
                          overall={"n": 100, "q": [q_lo, 0.0, q_hi]})


def test_remaining_area_written_out() -> None:
    r = estimate_remaining(100.0, 0.8)
    assert (r.estimated_total_free_m2, r.remaining_free_m2) == pytest.approx((125.0, 25.0))
    assert r.remaining_free_m2_low is None and r.remaining_free_m2_high is None
    r = estimate_remaining(100.0, 0.8, error_model(-0.1, 0.1))  # A in [0.7, 0.9]
    assert r.remaining_free_m2_low == pytest.approx(100 / 0.9 - 100)  # 11.1 m²
    assert r.remaining_free_m2_high == pytest.approx(100 / 0.7 - 100)  # 42.9 m²
    assert r.interval == pytest.approx(0.9)
    r = estimate_remaining(100.0, 0.95, error_model(-0.1, 0.2))  # A in [0.85, 1]: nothing may be left
    assert r.remaining_free_m2_low == 0.0
    r = estimate_remaining(10.0, 0.1, error_model(-0.2, 0.1))  # A could be ~0: no upper bound
    assert r.remaining_free_m2_high is None and r.remaining_free_m2 == pytest.approx(90.0)
    assert estimate_remaining(10.0, 0.01).estimated_total_free_m2 is None  # a sliver: no estimate
    assert estimate_remaining(10.0, None).remaining_free_m2 is None


def test_area_error_model_bins_by_the_estimate() -> None:
    a_hat = np.concatenate([np.full(30, 0.15), np.full(30, 0.85), np.full(5, 0.55)])
    a_true = np.concatenate([np.full(30, 0.25), np.full(30, 0.80), np.full(5, 0.55)])
    m = fit_area_error_model(a_true, a_hat)
    assert m.quantiles_for(0.15) == pytest.approx((0.1, 0.1, 0.1))
    assert m.quantiles_for(0.85) == pytest.approx((-0.05, -0.05, -0.05))
    assert m.bins[5]["pooled"] and m.quantiles_for(0.55) == pytest.approx(tuple(m.overall["q"]))
    assert m.quantiles_for(1.0) == m.quantiles_for(0.95)  # A = 1 in the last bin


def test_coverage_rate_and_time_to_completion() -> None:
    rate = CoverageRate(window_s=120.0)
    assert rate.update(0.0, 0.0, 100.0) == (None, None)  # no history yet
    assert rate.update(60.0, 60.0, 100.0) == pytest.approx((1.0, 100.0))
    assert rate.update(120.0, 120.0, 50.0) == pytest.approx((1.0, 50.0))
    # at 300 s the reference is the latest map at or before 180 s: only t = 120 s qualifies
    assert rate.update(300.0, 150.0, 30.0) == pytest.approx((30.0 / 180.0, 180.0))
    assert rate.update(420.0, 150.0, 30.0) == (0.0, None)  # nothing gained since 300 s: no end in sight


def test_known_free_m2() -> None:
    cells = np.array([[int(Cell.FREE), int(Cell.OCCUPIED)], [int(Cell.UNKNOWN), int(Cell.FREE)]], np.uint8)
    assert known_free_m2(OccupancyGrid(cells, 0.5)) == pytest.approx(0.5)


# ----------------------------------------------------------------- estimator and CLI
@pytest.fixture(scope="module")
def model_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    import torch

    from mapcomplete.model.checkpoint import save_checkpoint
    from mapcomplete.model.nets import create_model

    torch.manual_seed(0)
    net = create_model("tiny", task="two-head", image_size=32)
    d = tmp_path_factory.mktemp("model")
    save_checkpoint(d / "model.pt", net)
    return d


def test_estimator_reads_the_calibration_beside_the_model(model_dir: Path, tmp_path: Path) -> None:
    import shutil

    from mapcomplete.model.infer import CompletenessEstimator

    d = tmp_path / "m"
    shutil.copytree(model_dir, d)
    cells = np.full((40, 40), int(Cell.FREE), np.uint8)
    cells[:, 20:] = int(Cell.UNKNOWN)
    grid = OccupancyGrid(cells, 0.1)
    raw = CompletenessEstimator.load(d, min_known_m2=0.0).predict(grid)
    assert raw.p_calibrated is None and raw.known_free_m2 == pytest.approx(8.0)
    cal = Calibration(method="temperature", params={"temperature": 2.0}, area_error=error_model(-0.1, 0.1))
    save_calibration(cal, d / "calibration.json")
    est = CompletenessEstimator.load(d, min_known_m2=0.0)
    pred = est.predict(grid)
    z = math.log(raw.p_explored / (1 - raw.p_explored))
    assert pred.p_calibrated == pytest.approx(1.0 / (1.0 + math.exp(-z / 2.0)), rel=1e-5)
    assert pred.p_explored == raw.p_explored and pred.explored == raw.explored
    if pred.area_fraction is not None and pred.area_fraction >= 0.05:
        assert pred.estimated_total_free_m2 == pytest.approx(8.0 / pred.area_fraction)
        assert pred.remaining_free_m2 == pytest.approx(8.0 / pred.area_fraction - 8.0)
    many = est.predict_many([grid, grid])
    assert [m.p_calibrated for m in many] == pytest.approx([pred.p_calibrated] * 2)
    assert "p_calibrated" in pred.to_dict() and "remaining_free_m2_high" in pred.to_dict()
    assert CompletenessEstimator.load(d, calibration=False).calibration is None
    # fitted for another model file: ignored, with a warning, until recalibrated
    cal.fit["model_sha256"] = {"model.pt": "0" * 64}
    save_calibration(cal, d / "calibration.json")
    import logging

    with pytest.MonkeyPatch.context() as mp:
        records: list[logging.LogRecord] = []
        mp.setattr(logging.getLogger("mapcomplete.model.infer"), "warning",
                   lambda msg, *a: records.append(logging.makeLogRecord({"msg": msg, "args": a})))
        assert CompletenessEstimator.load(d).calibration is None
    assert records and "fitted for another model.pt" in records[0].getMessage()
    cal.fit["model_sha256"] = model_fingerprint(d)
    save_calibration(cal, d / "calibration.json")
    assert CompletenessEstimator.load(d).calibration is not None
    (d / "calibration.json").write_text("{oops")
    with pytest.raises(ModelError, match="calibration.json: the calibration file is not valid JSON"):
        CompletenessEstimator.load(d)


def write_split_dataset(root: Path, split: str, *, n_envs: int = 2, env_prefix: str = "env_",
                        env_names: list[str] | None = None) -> Path:
    """Runs whose maps reveal a 12 x 12 room row band by row band; the last two maps explored.
    Environments ``env_prefix`` + index, or ``env_names``."""
    rows = []
    names = env_names or [f"{env_prefix}{e}" for e in range(n_envs)]
    for name in names:
        for run in range(2):
            known = [2, 5, 8, 11, 12, 12]
            n = len(known)
            cells = []
            for k in known:
                c = np.full((12, 12), int(Cell.UNKNOWN), np.uint8)
                c[:k] = int(Cell.FREE)
                c[0] = int(Cell.OCCUPIED)
                cells.append(c)
            explored = np.array([False, False, False, False, True, True])
            times = np.arange(n, dtype=np.float64) * 30.0
            rec = RunRecord(env=name, run=run, seed=run, resolution_m=0.5, origin=Pose2D(0.0, 0.0, 0.0),
                            cells=np.stack(cells), times_s=times, poses=np.zeros((n, 3)), distance_m=times,
                            n_frontiers=np.zeros(n, np.int64), area_fraction=np.array(known) / 12.0,
                            largest_cluster_m2=np.zeros(n), explored=explored, T_s=150.0, t_bar_s=120.0)
            write_run(root, rec)
            rows.extend(manifest_rows(rec, split=split))
    write_manifest(root, rows)
    write_metadata(root, {"format": "mapcomplete-dataset",
                          "params": {"protocol": "online", "snapshot_every_s": 30.0, "runs_per_env": 2}})
    return root


def test_cli_calibrate(model_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    data = write_split_dataset(tmp_path / "data", "val")
    out = tmp_path / "cal" / "calibration.json"
    rc = main(["calibrate", "--model", str(model_dir), "--data", str(data), "--method", "temperature",
               "--out", str(out), "--json"])
    assert rc == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["method"] == "temperature" and summary["n_maps"] == 24 and summary["n_explored"] == 8
    assert summary["ece_bins"] == 15 and summary["ece_raw"] is not None
    assert summary["source"]["folds_by"] == "environment"
    assert Path(summary["reliability_png"]).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    cal = load_calibration(out)
    assert cal.area_error is not None and cal.fit["source"]["split"] == "val"
    assert cal.fit["model_sha256"] == model_fingerprint(model_dir)
    assert main(["calibrate", "--model", str(model_dir), "--data", str(data), "--out", str(out)]) == 0
    assert "ECE (15 bins): raw" in capsys.readouterr().out
    # the area map, asked for: stored, applied by the estimator, its figures in the summary
    assert main(["calibrate", "--model", str(model_dir), "--data", str(data), "--out", str(out), "--json",
                 "--area-method", "isotonic"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["area_calibration"]["method"] == "isotonic"
    assert summary["area_calibration"]["mean_abs_error_isotonic_cv"] is not None  # 2 environments: 2 folds
    assert load_calibration(out).area_calibration is not None
    assert main(["calibrate", "--model", str(model_dir), "--data", str(data), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "area estimate: identity (asked for)" in text and "cross-validated" in text
    assert load_calibration(out).area_calibration.method == "identity"  # type: ignore[union-attr]
    # folds by building: the split file makes both floors one building -> no two groups to cross-validate on
    named = write_split_dataset(tmp_path / "named", "val", env_prefix="plans-floor")
    split_file = tmp_path / "split.yaml"
    split_file.write_text("maps:\n" + "".join(
        f"- {{map: plans/floor{e}.xml, source: plans, building: B, split: val}}\n" for e in range(2)))
    assert main(["calibrate", "--model", str(model_dir), "--data", str(named), "--out", str(out), "--json",
                 "--split-file", str(split_file)]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["source"]["folds_by"] == "building" and summary["source"]["n_groups"] == 1
    assert summary["ece_calibrated_cv"] is None and "fewer than 2 groups" in summary["chosen_because"]
    # two KTH floors of one building, folded by floor: a warning says how to fold by building
    kth = write_split_dataset(tmp_path / "kth", "val", env_names=["kth-kth_50052748", "kth-kth_50052749"])
    assert main(["calibrate", "--model", str(model_dir), "--data", str(kth), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "warning: 2 of the 2 environments are floors of 1 real buildings" in err and "--split-file" in err
    assert main(["calibrate", "--model", str(model_dir), "--data", str(data), "--out", str(out)]) == 0
    assert "warning" not in capsys.readouterr().err  # env_0, env_1 are no real floors
    assert main(["calibrate", "--model", str(model_dir), "--data", str(data), "--out", str(out),
                 "--split-file", str(split_file)]) == 2  # env_0, env_1: not in the split file
    assert "names none of the 2 environments" in capsys.readouterr().err
    assert main(["calibrate", "--model", str(model_dir), "--data", str(data), "--out", str(out),
                 "--split-file", str(tmp_path / "missing.yaml")]) == 2
    assert "missing.yaml: real-building split file not found" in capsys.readouterr().err


def test_cli_calibrate_without_a_val_split(model_dir: Path, tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    data = write_split_dataset(tmp_path / "data", "test")
    rc = main(["calibrate", "--model", str(model_dir), "--data", str(data), "--out", str(tmp_path / "c.json")])
    assert rc == 2
    err = capsys.readouterr().err
    assert f"{data}: no map in split 'val'" in err and "splits in the data set: test" in err
    assert not (tmp_path / "c.json").exists()


def test_cli_predict_reports_how_much_is_left(model_dir: Path, tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    import shutil

    from mapcomplete.mapio import save_npz

    d = tmp_path / "m"
    shutil.copytree(model_dir, d)
    save_calibration(Calibration(method="temperature", params={"temperature": 2.0},
                                 area_error=error_model(-0.1, 0.1)), d / "calibration.json")
    cells = np.full((40, 40), int(Cell.FREE), np.uint8)
    cells[:, 20:] = int(Cell.UNKNOWN)
    path = tmp_path / "map.npz"
    save_npz(OccupancyGrid(cells, 0.1), path)
    assert main(["predict", str(path), "--model", str(d), "--min-known-m2", "0", "--json"]) == 0
    rec = json.loads(capsys.readouterr().out)
    assert rec["known_free_m2"] == pytest.approx(8.0) and 0.0 <= rec["p_calibrated"] <= 1.0
    for key in ("estimated_total_free_m2", "remaining_free_m2", "remaining_free_m2_low", "remaining_free_m2_high"):
        assert key in rec
    if rec["area_fraction"] >= 0.05:
        assert rec["remaining_free_m2"] == pytest.approx(8.0 / rec["area_fraction"] - 8.0)
    assert main(["predict", str(path), "--model", str(d), "--min-known-m2", "0"]) == 0
    assert "p_calibrated" in capsys.readouterr().out


def test_evaluation_reports_the_ece_of_raw_and_calibrated_p(tmp_path: Path) -> None:
    from mapcomplete.evaluation import evaluate_dataset, write_report

    data = write_split_dataset(tmp_path / "data", "test")

    def predictor(grids):  # type: ignore[no-untyped-def]
        known = np.array([float(np.count_nonzero(g.known_mask)) / g.cells.size for g in grids])
        return known, known, known ** 4  # raw p = known fraction, calibrated = its 4th power

    res = evaluate_dataset(data, predictor, protocol="online", criteria=["cnn", "sprt:threshold=0.5"])
    assert res.maps.p_calibrated is not None
    assert res.maps.p_calibrated == pytest.approx(res.maps.p_explored ** 4)
    cal = res.calibration
    assert cal is not None and cal["n_bins"] == 15
    assert cal["ece_raw"] == pytest.approx(expected_calibration_error(res.maps.p_explored, res.maps.explored))
    assert cal["ece_calibrated"] == pytest.approx(expected_calibration_error(res.maps.p_calibrated, res.maps.explored))
    m = write_report(res, tmp_path / "rep")
    assert m["calibration"]["ece_calibrated"] == pytest.approx(cal["ece_calibrated"])
    lines = (tmp_path / "rep" / "predictions.csv").read_text().splitlines()
    assert lines[0].endswith(",p_calibrated") and float(lines[2].split(",")[-1]) == pytest.approx((5 / 12) ** 4)
    assert (tmp_path / "rep" / "reliability.png").read_bytes()[:4] == b"\x89PNG"
