"""evaluate end to end: a tiny data set written with mapcomplete.dataset.store from hand-made
grids, a stand-in predictor with answers worked out by hand, and a tiny trained model
through the CLI producing every table and plot.

The data set: two environments, two runs each, 12 x 12 cells at 0.5 m. In every run the
robot uncovers the map band of rows by band, one band per snapshot; labels are written
out here by hand (not computed).
"""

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
from mapcomplete.errors import ConfigError, EvaluationError
from mapcomplete.evaluation import DEFAULT_CRITERIA, evaluate_dataset, make_criteria, write_report
from mapcomplete.grid import Cell, OccupancyGrid, Pose2D

SHAPE = (12, 12)
RES_M = 0.5


def revealed(rows_known: int) -> np.ndarray:
    """Cells with the first ``rows_known`` rows free (row 0 a wall), the rest unknown."""
    cells = np.full(SHAPE, int(Cell.UNKNOWN), np.uint8)
    cells[:rows_known] = int(Cell.FREE)
    if rows_known:
        cells[0] = int(Cell.OCCUPIED)
    return cells


#: (env, run): (rows known per snapshot, explored labels, T_s)
RUNS: dict[tuple[str, int], tuple[list[int], list[bool], float]] = {
    ("env_a", 0): ([2, 5, 8, 11, 12, 12], [False, False, False, True, True, True], 3000.0),
    ("env_a", 1): ([3, 6, 9, 12, 12], [False, False, False, True, True], 2400.0),
    ("env_b", 0): ([1, 4, 7, 10, 12], [False, False, False, False, True], 2400.0),
    ("env_b", 1): ([4, 8, 12, 12], [False, False, False, False], 1800.0),
}


def write_tiny_dataset(root: Path, *, every_s: float = 600.0, protocol: str = "batch") -> Path:
    rows = []
    for (env, run), (known, explored, T_s) in RUNS.items():
        n = len(known)
        times = np.arange(n, dtype=np.float64) * every_s
        area = np.array([k / 12.0 for k in known])
        first = [i for i, e in enumerate(explored) if e]
        rec = RunRecord(
            env=env,
            run=run,
            seed=100 + run,
            resolution_m=RES_M,
            origin=Pose2D(0.0, 0.0, 0.0),
            cells=np.stack([revealed(k) for k in known]),
            times_s=times,
            poses=np.zeros((n, 3)),
            distance_m=times * 0.3,
            n_frontiers=np.array([0 if k == 12 else 1 for k in known], np.int64),
            area_fraction=area,
            largest_cluster_m2=np.array([(12 - k) * 12 * RES_M**2 for k in known]),
            explored=np.array(explored),
            T_s=T_s,
            t_bar_s=float(times[first[0]]) if first else math.nan,
        )
        write_run(root, rec)
        rows.extend(manifest_rows(rec, split="test"))
    write_manifest(root, rows)
    write_metadata(root, {"format": "mapcomplete-dataset",
                          "params": {"protocol": protocol, "snapshot_every_s": every_s, "runs_per_env": 2,
                                     "seed": 7, "strategy": "nearest"},
                          "seeds": {"base_seed": 7}})
    return root


def fraction_known(grid: OccupancyGrid) -> float:
    return float(np.count_nonzero(grid.known_mask)) / grid.cells.size


def known_fraction_predictor(grids):  # type: ignore[no-untyped-def]
    """p_explored = Â = known fraction of the map: a stand-in 'model' without torch."""
    v = np.array([fraction_known(g) for g in grids])
    return v, v


# ------------------------------------------------------------------ library, stand-in predictor
@pytest.fixture(scope="module")
def batch_data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_tiny_dataset(tmp_path_factory.mktemp("batch"))


def test_cnn_stops_by_hand(batch_data: Path) -> None:
    res = evaluate_dataset(batch_data, known_fraction_predictor, protocol="batch", criteria=["cnn", "oracle"])
    assert res.n_predicted == 20 and len(res.maps) == 20 and res.n_runs == 4
    cnn = {(s.env, s.run): s for s in res.stops["cnn(theta=0.5)"]}
    # env_a run 0: p = 2/12, 5/12, 8/12 -> stops at index 2 (t=1200); T=3000, t_bar=1800
    a0 = cnn[("env_a", 0)]
    assert (a0.stop_index, a0.t_hat_s, a0.t_bar_s) == (2, 1200.0, 1800.0)
    assert a0.delta_t_hat == pytest.approx(0.6)
    assert a0.delta_t_bar == pytest.approx(0.4)
    assert a0.err_t == pytest.approx(0.2)
    assert a0.area_missed == pytest.approx(1 / 3)
    assert a0.early
    # env_a run 1: p = 3/12, 6/12 -> index 1 (p = 0.5 >= theta); T=2400
    a1 = cnn[("env_a", 1)]
    assert (a1.stop_index, a1.delta_t_hat, a1.err_t) == (1, pytest.approx(0.75), pytest.approx(0.5))
    oracle = {(s.env, s.run): s for s in res.stops["oracle"]}
    # the oracle stops at t_bar: time saved = ideal, err_t = 0; env_b run 1 has no explored map
    assert oracle[("env_a", 0)].delta_t_hat == pytest.approx(0.4)
    assert oracle[("env_a", 0)].area_missed == pytest.approx(1 / 12)
    assert oracle[("env_b", 0)].delta_t_hat == 0.0
    b1 = oracle[("env_b", 1)]
    assert not b1.fired and not b1.t_bar_known and b1.t_hat_s == 1800.0 and b1.err_t == 0.0
    assert all(s.err_t == 0.0 for s in oracle.values())
    # classification: p = known fraction; explored maps have p >= 11/12
    c = res.classification[0.5]
    assert (c.te, c.fe, c.tn, c.fn) == (6, 8, 6, 0)
    assert res.area_overall is not None and res.area_overall.mean == 0.0
    assert any("never fires" in n for n in res.notes)
    assert res.primary == "cnn(theta=0.5)"


def test_report_files_and_metrics_keys(batch_data: Path, tmp_path: Path) -> None:
    res = evaluate_dataset(batch_data, known_fraction_predictor, protocol="batch")
    m = write_report(res, tmp_path / "rep")
    names = sorted(p.name for p in (tmp_path / "rep").iterdir())
    assert names == ["area_error.png", "confusion.png", "metrics.json", "pareto.png", "predictions.csv",
                     "reliability.png", "report.md"]
    for png in ("area_error.png", "confusion.png", "pareto.png", "reliability.png"):
        assert (tmp_path / "rep" / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    on_disk = json.loads((tmp_path / "rep" / "metrics.json").read_text())
    assert on_disk["format"] == "mapcomplete-evaluation/1"
    assert set(on_disk) >= {"protocol", "source", "model", "counts", "classification", "stopping", "area",
                            "reference", "notes", "timing_s", "plots"}
    crit = on_disk["stopping"]["criteria"]
    assert on_disk["stopping"]["order"] == [c.label for c in make_criteria(DEFAULT_CRITERIA)]
    assert set(crit) == set(on_disk["stopping"]["order"])
    assert crit["oracle"]["uses_truth"] is True
    assert crit["oracle"]["overall"]["delta_t_hat"] == pytest.approx(0.1625)  # (0.4 + 0.25 + 0 + 0) / 4
    assert on_disk["reference"]["classification"]["0.5"]["accuracy"] == pytest.approx(0.9292, abs=1e-4)
    assert on_disk["area"]["bins"][0]["n_maps"] == 1
    assert on_disk == json.loads(json.dumps(m))
    md = (tmp_path / "rep" / "report.md").read_text()
    for heading in ("Table I layout", "Table II layout", "## Area estimation", "Every criterion on the same runs",
                    "Reference figures next to ours", "![pareto](pareto.png)"):
        assert heading in md
    assert "| B (reference) | 0.5 | 1472 (48.92) | 53 (1.76)" in md
    lines = (tmp_path / "rep" / "predictions.csv").read_text().splitlines()
    assert lines[0] == "env,run,snapshot,t_s,area_fraction,explored,p_explored,area_estimate,p_calibrated"
    assert len(lines) == 21 and lines[1].endswith(",")  # no calibrated p from this predictor
    assert on_disk["calibration"]["n_bins"] == 15 and on_disk["calibration"]["ece_calibrated"] is None
    assert "## Calibration of p_explored" in md


def test_online_protocol_and_period_check(tmp_path: Path) -> None:
    data = write_tiny_dataset(tmp_path / "online", every_s=30.0, protocol="online")
    res = evaluate_dataset(data, known_fraction_predictor, protocol="online", criteria=["cnn", "time-budget:budget_s=60"])
    assert not any("protocol expects" in n for n in res.notes)
    tb = res.stops["time-budget(budget_s=60)"]
    assert [s.stop_index for s in tb] == [2, 2, 2, 2]
    wrong = evaluate_dataset(data, known_fraction_predictor, protocol="batch", criteria=["cnn"])
    assert any("30 s apart, the batch protocol expects 600 s" in n for n in wrong.notes)


def test_every_map_is_predicted_once(batch_data: Path) -> None:
    seen: list[int] = []

    def counting(grids):  # type: ignore[no-untyped-def]
        seen.append(len(grids))
        return known_fraction_predictor(grids)

    evaluate_dataset(batch_data, counting, criteria=list(DEFAULT_CRITERIA))
    assert sum(seen) == 20 and len(seen) == 4  # one call per run, each map once


def test_errors(batch_data: Path) -> None:
    with pytest.raises(EvaluationError, match="no snapshot in split 'train'"):
        evaluate_dataset(batch_data, known_fraction_predictor, split="train")
    with pytest.raises(EvaluationError, match="protocol"):
        evaluate_dataset(batch_data, known_fraction_predictor, protocol="live")
    with pytest.raises(ConfigError, match="listed twice"):
        evaluate_dataset(batch_data, known_fraction_predictor, criteria=["cnn", "cnn:theta=0.5"])
    with pytest.raises(EvaluationError, match="also in another"):
        evaluate_dataset(batch_data, known_fraction_predictor, extra=[batch_data])

    def short(grids):  # type: ignore[no-untyped-def]
        return np.zeros(1), None

    with pytest.raises(EvaluationError, match="predictions"):
        evaluate_dataset(batch_data, short)


def test_a_composite_stops_each_run_at_its_first_members_stop(batch_data: Path) -> None:
    res = evaluate_dataset(batch_data, known_fraction_predictor, protocol="batch",
                           criteria=["cnn:theta=0.8", "oracle", "cnn:theta=0.8|oracle"])
    a = {(s.env, s.run): s for s in res.stops["cnn(theta=0.8)"]}
    b = {(s.env, s.run): s for s in res.stops["oracle"]}
    both = {(s.env, s.run): s for s in res.stops["cnn(theta=0.8)|oracle"]}
    assert set(both) == set(a) and len(both) == 4
    for k, s in both.items():
        first = [x.stop_index for x in (a[k], b[k]) if x.stop_index is not None]
        assert s.stop_index == (min(first) if first else None), k
    assert any(a[k].stop_index != b[k].stop_index for k in a)  # the two members differ somewhere


def test_no_area_regressor(batch_data: Path, tmp_path: Path) -> None:
    def classifier_only(grids):  # type: ignore[no-untyped-def]
        return known_fraction_predictor(grids)[0], None

    res = evaluate_dataset(batch_data, classifier_only, criteria=["cnn", "frontiers"])
    assert res.maps.area_estimate is None and res.area_overall is None
    m = write_report(res, tmp_path / "r")
    assert m["area"] is None
    assert "The model has no area regressor." in (tmp_path / "r" / "report.md").read_text()


# ------------------------------------------------------------------ CLI with a tiny trained model
@pytest.fixture(scope="module")
def tiny_model(batch_data: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    from mapcomplete.model.train import TrainConfig, train

    out = tmp_path_factory.mktemp("model") / "m"
    cfg = TrainConfig(model="tiny", image_size=32, batch_size=8, epochs=1, num_threads=1, patience=0,
                      augment=False, train_split="test", val_split="test", test_split=None)
    train(cfg, data_dir=batch_data, out_dir=out, progress=False)
    return out


def test_cli_evaluate_end_to_end(batch_data: Path, tiny_model: Path, tmp_path: Path,
                                 capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "report"
    rc = main(["evaluate", "--model", str(tiny_model), "--data", str(batch_data), "--protocol", "batch",
               "--out", str(out), "--json"])
    assert rc == 0
    head = json.loads(capsys.readouterr().out)
    assert head["counts"]["n_maps"] == 20 and head["counts"]["n_predicted"] == 20
    assert head["files"] == ["area_error.png", "confusion.png", "metrics.json", "pareto.png", "predictions.csv",
                             "reliability.png", "report.md"]
    assert set(head["stopping"]) == {c.label for c in make_criteria(DEFAULT_CRITERIA)}
    assert 0.0 <= head["err_A"] <= 1.0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["model"]["backend"] in ("torch", "onnx")
    md = (out / "report.md").read_text()
    assert "Table I layout" in md and "Table II layout" in md and "err_A against A_t" in md


def test_cli_errors(batch_data: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["evaluate", "--out", str(tmp_path / "x")]) == 2
    assert "give --data DATA and/or --envs DIR" in capsys.readouterr().err
    rc = main(["evaluate", "--data", str(batch_data), "--criteria", "cnn,bogus", "--out", str(tmp_path / "x")])
    assert rc == 2
    assert "unknown stopping criterion 'bogus'; valid names: baseline" in capsys.readouterr().err


def test_cli_evaluate_with_simulated_envs(batch_data: Path, tiny_model: Path, tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    """--envs: environments outside the data set are explored by the real simulator and pooled."""
    from mapcomplete.envs import save_environment
    from test_stopping_observer import two_rooms

    envs = tmp_path / "envs"
    save_environment(two_rooms(), envs)
    out = tmp_path / "report"
    rc = main(["evaluate", "--model", str(tiny_model), "--data", str(batch_data), "--envs", str(envs),
               "--runs-per-env", "2", "--workers", "1", "--seed", "4", "--protocol", "batch",
               "--criteria", "cnn,baseline,frontiers,oracle", "--out", str(out), "--json"])
    assert rc == 0
    head = json.loads(capsys.readouterr().out)
    assert head["counts"]["envs"] == ["env_a", "env_b", "two_rooms"]
    assert head["counts"]["n_runs"] == 6
    metrics = json.loads((out / "metrics.json").read_text())
    runs = metrics["stopping"]["criteria"]["oracle"]["runs"]
    sim_runs = [r for r in runs if r["env"] == "two_rooms"]
    assert len(sim_runs) == 2 and all(r["T_s"] > 0 for r in sim_runs)
    assert (out / "simulated_data" / "manifest.csv").is_file()
    assert metrics["source"]["extra_data"] == [str(out / "simulated_data")]


def test_frontier_counts_are_zero_once_the_explorer_has_no_reachable_frontier() -> None:
    import numpy as np

    from mapcomplete.dataset.store import RunRecord
    from mapcomplete.evaluation.runner import _reachable_frontiers
    from mapcomplete.grid import Pose2D

    n = 4
    rec = RunRecord(
        env="e", run=0, seed=1, resolution_m=0.1, origin=Pose2D(), cells=np.zeros((n, 2, 2), np.uint8),
        times_s=np.array([0.0, 30.0, 60.0, 660.0]), poses=np.zeros((n, 3)), distance_m=np.zeros(n),
        n_frontiers=np.array([5, 3, 2, 2]), area_fraction=np.zeros(n), largest_cluster_m2=np.zeros(n),
        explored=np.zeros(n, bool), T_s=660.0, t_bar_s=float("nan"),
        extra={"summary": {"T_frontiers_s": 45.0}},
    )
    # the two unreachable frontiers left at 60 s and 660 s do not count: the explorer stopped at 45 s
    assert _reachable_frontiers(rec, [0, 1, 2, 3]) == [5, 3, 0, 0]
    assert _reachable_frontiers(rec, [1, 3]) == [3, 0]
    rec.extra = {}
    assert _reachable_frontiers(rec, [0, 1, 2, 3]) == [5, 3, 2, 2]
