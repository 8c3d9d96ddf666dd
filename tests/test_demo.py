"""``mapcomplete demo`` end to end on the built-in environment and the shipped model."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from PIL import Image

from mapcomplete.cli.main import main
from mapcomplete.stopping import DEFAULT_ONLINE_CRITERION, parse_criterion_spec


def test_demo_end_to_end_with_a_short_budget(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "demo"
    assert main(["demo", "--max-time", "240", "--every", "30", "--seed", "1", "--out", str(out), "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["env"] == "demo" and res["seed"] == 1
    assert res["criterion"] == parse_criterion_spec(DEFAULT_ONLINE_CRITERION).label
    assert res["n_maps"] >= 8  # t = 0, 30, ..., 240 s
    assert res["T_s"] > 0
    if res["t_hat_s"] is not None:
        assert 0.0 <= res["t_hat_s"] <= res["T_s"]
        assert res["time_saved_fraction"] == pytest.approx((res["T_s"] - res["t_hat_s"]) / res["T_s"])
        assert 0.0 <= res["area_at_stop_true"] <= 1.0
    with Image.open(out / "demo.png") as img:
        assert img.width > 800 and img.height > 300
    saved = json.loads((out / "demo.json").read_text())
    assert len(saved["series"]["t_s"]) == res["n_maps"]
    assert saved["series"]["t_s"] == sorted(saved["series"]["t_s"])
    assert all(0.0 <= p <= 1.0 for p in saved["series"]["p_explored"])
    assert len(saved["series"]["remaining_true_m2"]) == res["n_maps"]
    assert saved["series"]["remaining_true_m2"][0] > saved["series"]["remaining_true_m2"][-1] >= 0.0
    assert saved["sim_summary"]["seed"] == 1


def test_demo_is_deterministic(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    runs = []
    for k in range(2):
        assert main(["demo", "--max-time", "120", "--seed", "3", "--out", str(tmp_path / f"d{k}"), "--json"]) == 0
        res = json.loads(capsys.readouterr().out)
        res.pop("wall_time_s")
        res.pop("figure")
        runs.append(res)
    assert runs[0] == runs[1]


def test_demo_takes_a_criterion_spec(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["demo", "--max-time", "60", "--criterion", "cnn", "--threshold", "0.8", "--out",
                 str(tmp_path / "d"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["criterion"] == "cnn(theta=0.8)"
    assert main(["demo", "--max-time", "60", "--criterion", "sprt:threshold=4", "--out", str(tmp_path / "e"),
                 "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["criterion"].startswith("sprt(threshold=4,")
    assert main(["demo", "--criterion", "oracle", "--out", str(tmp_path / "f")]) == 2
    assert "uses the ground truth" in capsys.readouterr().err


def test_demo_bad_environment_is_one_error_line(tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "mapcomplete", "demo", "--env", str(tmp_path / "missing.yaml"), "--out", str(tmp_path)],
        capture_output=True, text=True,
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and "missing" in lines[0]


def test_record_demo_replays_criteria_as_the_demo_runs_them() -> None:
    """One recorded exploration, several criteria replayed on it: each stop is the one
    ``run_demo`` reports for that criterion, and t̄ is the first map labelled explored."""
    from mapcomplete.demo import demo_stop, record_demo, run_demo

    rec = record_demo(seed=2, max_time_s=600.0)
    assert len(rec.inputs) == len(rec.area_true) == len(rec.series["t_s"]) >= 20  # a map every 30 s
    assert all(o.n_frontiers is not None for o in rec.inputs)  # the explorer's count, for frontiers
    for spec in ("cnn:theta=0.5", "cnn:theta=0.99", "frontiers:source=explorer", "time-budget:budget_s=300"):
        res = run_demo(seed=2, max_time_s=600.0, criterion=spec, out_dir=None)
        i = demo_stop(rec, spec)
        assert res.t_hat_s == (None if i is None else rec.series["t_s"][i]), spec
        assert res.area_at_stop_true == (None if i is None else rec.area_true[i]), spec
    assert demo_stop(rec, "time-budget:budget_s=300") == next(
        k for k, o in enumerate(rec.inputs) if o.time_s >= 300.0)
    i_bar = rec.ideal_index
    assert i_bar is None or (rec.explored_true[i_bar] and not any(rec.explored_true[:i_bar]))
