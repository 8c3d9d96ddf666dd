"""``mapcomplete replay`` end to end on real ROS 1 / ROS 2 bags and map directories, with a tiny model."""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from rosbags.typesys import Stores, get_typestore

from mapcomplete.cli.main import main
from mapcomplete.errors import BagError, ConfigError
from mapcomplete.grid import Cell, OccupancyGrid, Pose2D
from mapcomplete.mapio import save_npz, save_ros_map
from mapcomplete.mapio.rosbag import (
    OCCUPANCY_GRID_TYPE,
    TimedMap,
    msg_from_grid,
    write_occupancy_grid_bag,
)
from mapcomplete.ros2.replay import CSV_COLUMNS, open_source, replay, write_timeseries_csv

pytest.importorskip("torch")
ROS2 = get_typestore(Stores.ROS2_HUMBLE)

F, O = int(Cell.FREE), int(Cell.OCCUPIED)
T0_S = 1_000.0
PERIOD_S = 30.0


def _exploration() -> list[TimedMap]:
    """Six snapshots of a 20 x 24 room being explored from its left side, 30 s apart."""
    maps = []
    for i in range(6):
        cells = np.zeros((20, 24), np.uint8)
        right = 4 + 4 * i  # known columns grow
        cells[1:19, 1:right] = F
        cells[0, :right] = O
        cells[19, :right] = O
        cells[:, 0] = O
        if i == 5:
            cells[:, 23] = O
        maps.append(TimedMap(T0_S + PERIOD_S * i, OccupancyGrid(cells, 0.05, Pose2D(-0.6, -0.5, 0.0))))
    return maps


@pytest.fixture(scope="module")
def sources(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("sources")
    maps = _exploration()
    out = {
        "ros1": write_occupancy_grid_bag(root / "run.bag", maps, version=1),
        "ros2_sqlite3": write_occupancy_grid_bag(root / "run_sqlite", maps, version=2, storage="sqlite3"),
        "ros2_mcap": write_occupancy_grid_bag(root / "run_mcap", maps, version=2, storage="mcap"),
    }
    seq = root / "maps"
    for i, m in enumerate(maps):
        stamp = int(m.stamp_s) + 1_718_000_000  # map_saver_cli -f map_$(date +%s)
        if i % 2:
            save_npz(m.grid, seq / f"map_{stamp}.npz")
        else:
            save_ros_map(m.grid, seq / f"map_{stamp}.yaml")
    out["directory"] = seq
    return out


def _first_at_or_above(values: list[float], theta: float) -> int | None:
    return next((i for i, v in enumerate(values) if v >= theta), None)


@pytest.mark.parametrize("kind", ["ros1", "ros2_sqlite3", "ros2_mcap", "directory"])
def test_replay_every_source_gives_the_direct_predictions(kind: str, sources, tiny_estimator) -> None:
    direct = [tiny_estimator.predict(m.grid) for m in _exploration()]
    p = [d.p_explored for d in direct]
    theta = max(p)  # the first map at the maximum stops it
    _, maps = open_source(sources[kind])
    result = replay(maps, tiny_estimator, criterion=f"cnn:theta={theta!r}")
    assert result.n_maps == 6 and len(result.samples) == 6
    t_rel = [s.stamp_s - result.start_s for s in result.samples]
    assert t_rel == pytest.approx([0.0, 30.0, 60.0, 90.0, 120.0, 150.0])
    assert [s.p_explored for s in result.samples] == pytest.approx(p, abs=1e-6)
    assert [s.area_fraction for s in result.samples] == pytest.approx([d.area_fraction for d in direct], abs=1e-6)
    assert [s.known_m2 for s in result.samples] == pytest.approx(
        [m.grid.count(Cell.FREE) * 0.0025 + m.grid.count(Cell.OCCUPIED) * 0.0025 for m in _exploration()])
    want = _first_at_or_above(p, theta)
    assert want == int(np.argmax(p))
    assert result.stop_index == want
    assert result.stop_t_rel_s == pytest.approx(PERIOD_S * want)
    # Model-independent criteria on the same source: the room is closed (no frontier) only
    # in the last map; a 90 s budget is used up at the fourth map.
    _, maps = open_source(sources[kind])
    assert replay(maps, tiny_estimator, criterion="frontiers").stop_index == 5
    _, maps = open_source(sources[kind])
    assert replay(maps, tiny_estimator, criterion="time-budget:budget_s=90").stop_t_rel_s == pytest.approx(90.0)


def test_every_s_and_the_stop_rules(sources, tiny_estimator) -> None:
    _, maps = open_source(sources["ros1"])
    result = replay(maps, tiny_estimator, criterion="cnn", threshold=0.01, every_s=60.0)
    # Stamps 0, 30, ..., 150 s: one every 60 s keeps 0, 60 and 120.
    assert [s.stamp_s - T0_S for s in result.samples] == pytest.approx([0.0, 60.0, 120.0])
    assert result.n_maps == 6
    assert result.stop_index == 0  # theta 0.01: the first map already counts as explored
    assert result.criterion == "cnn(theta=0.01)"
    _, maps = open_source(sources["ros1"])
    result = replay(maps, tiny_estimator, criterion="cnn-conservative:k=3:theta=0.01")
    assert result.stop_index == 2  # three consecutive maps above theta
    _, maps = open_source(sources["ros1"])
    assert replay(maps, tiny_estimator, criterion="cnn:theta=1.0").stop_index is None
    with pytest.raises(ConfigError, match="ground truth"):
        replay(_exploration(), tiny_estimator, criterion="oracle")


def test_empty_and_out_of_order_maps(tiny_estimator) -> None:
    empty = TimedMap(0.0, OccupancyGrid.unknown((4, 4), 0.05))
    full = _exploration()
    result = replay([empty, *full[:2]], tiny_estimator)
    assert (result.n_maps, result.n_empty, len(result.samples)) == (3, 1, 2)
    with pytest.raises(BagError, match="all 1 maps are empty"):
        replay([empty], tiny_estimator)
    with pytest.raises(BagError, match="before the previous map"):
        replay([full[1], full[0]], tiny_estimator)


def test_csv_written(tmp_path: Path, tiny_estimator) -> None:
    result = replay(_exploration()[:3], tiny_estimator)
    path = write_timeseries_csv(result, tmp_path / "t.csv")
    with path.open() as fh:
        rows = list(csv.DictReader(fh))
    assert tuple(rows[0]) == CSV_COLUMNS
    assert [float(r["t_rel_s"]) for r in rows] == [0.0, 30.0, 60.0]
    assert [float(r["stamp_s"]) for r in rows] == [1000.0, 1030.0, 1060.0]
    assert [r["explored"] for r in rows] == [str(int(s.explored)) for s in result.samples]
    assert float(rows[1]["p_explored"]) == pytest.approx(result.samples[1].p_explored, abs=1e-6)


def test_cli_replay_bag(tmp_path: Path, sources, tiny_model_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    rc = main(["replay", str(sources["ros2_mcap"]), "--model", str(tiny_model_dir), "--threshold", "0.01",
               "--criterion", "cnn", "--min-known-m2", "0", "--out", str(out), "--json"])
    assert rc == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["source_kind"] == "bag" and summary["topic"] == "/map"
    assert summary["n_maps"] == 6 and summary["n_evaluated"] == 6
    assert summary["stopped"] is True and summary["stop_index"] == 0 and summary["stop_t_rel_s"] == 0.0
    assert summary["criterion"] == "cnn(theta=0.01)" and summary["threshold"] == 0.01
    assert json.loads((out / "replay.json").read_text())["stop_stamp_s"] == pytest.approx(T0_S)
    with Image.open(out / "timeseries.png") as img:
        assert img.format == "PNG" and img.width > 400
    rows = (out / "timeseries.csv").read_text().splitlines()
    assert len(rows) == 7 and rows[0].startswith("stamp_s,t_rel_s,p_explored,area_fraction,explored,known_m2")


def test_cli_replay_directory_text(tmp_path: Path, sources, tiny_model_dir: Path,
                                   capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["replay", str(sources["directory"]), "--model", str(tiny_model_dir), "--criterion", "cnn:theta=1.0",
               "--every-s", "90", "--out", str(tmp_path / "o")])
    assert rc == 0
    text = capsys.readouterr().out
    assert "6 maps, 2 evaluated" in text and "never stopped" in text


def test_cli_replay_errors(tmp_path: Path, sources, tiny_model_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = str(tmp_path / "o")
    assert main(["replay", str(tmp_path / "none.bag"), "--model", str(tiny_model_dir), "--out", out]) == 2
    assert "none.bag: file not found" in capsys.readouterr().err
    assert main(["replay", str(sources["ros1"]), "--topic", "/scan", "--model", str(tiny_model_dir), "--out", out]) == 2
    assert "no topic '/scan'; topics in the bag: /map (nav_msgs/msg/OccupancyGrid)" in capsys.readouterr().err
    assert main(["replay", str(sources["ros1"]), "--period-s", "5", "--model", str(tiny_model_dir), "--out", out]) == 2
    assert "--period-s" in capsys.readouterr().err
    assert main(["replay", str(sources["ros1"]), "--criterion", "nope", "--model", str(tiny_model_dir), "--out", out]) == 2
    assert "unknown stopping criterion 'nope'" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert main(["replay", str(tmp_path / "empty"), "--model", str(tiny_model_dir), "--out", out]) == 2
    assert "no saved maps here" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


# ------------------------------------------------------------------ issue 17
def _write_raw_bag(path: Path, raws: list[tuple[int, bytes]]) -> Path:
    """A ROS 2 bag whose /map messages are the given serialised bytes (possibly not a message)."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    with Writer(path, version=8, storage_plugin=StoragePlugin.SQLITE3) as w:
        conn = w.add_connection("/map", OCCUPANCY_GRID_TYPE, typestore=ROS2)
        for ns, raw in raws:
            w.write(conn, ns, raw)
    return path


def _cdr(m: TimedMap) -> bytes:
    return ROS2.serialize_cdr(msg_from_grid(m.grid, stamp_s=m.stamp_s, typestore=ROS2), OCCUPANCY_GRID_TYPE)


CORRUPT = b"\x00\x01\x00\x00 corrupt"


def test_cli_replay_skips_a_corrupt_message(tmp_path: Path, tiny_model_dir: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    maps = _exploration()
    raws = [_cdr(m) for m in maps]
    raws[2] = CORRUPT
    bag = _write_raw_bag(tmp_path / "bag", [(int(m.stamp_s * 1e9), r) for m, r in zip(maps, raws)])
    out = tmp_path / "o"
    rc = main(["replay", str(bag), "--model", str(tiny_model_dir), "--min-known-m2", "0", "--out", str(out), "--json"])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    summary = json.loads(captured.out)
    assert (summary["n_maps"], summary["n_evaluated"], summary["n_bad"]) == (6, 5, 1)
    assert summary["bad"][0]["source"] == "/map#2"
    assert "message 2 (bag time 1060.000 s): cannot decode" in summary["bad"][0]["reason"]
    assert "warning: skipped 1 of 6 maps that cannot be read" in captured.err
    assert "/map message 2" in captured.err
    assert len((out / "timeseries.csv").read_text().splitlines()) == 1 + 5
    assert json.loads((out / "replay.json").read_text())["n_bad"] == 1


def test_replay_with_every_message_bad_is_an_error(tmp_path: Path, tiny_model_dir: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    bag = _write_raw_bag(tmp_path / "bag", [(10**9, CORRUPT), (2 * 10**9, b"")])
    rc = main(["replay", str(bag), "--model", str(tiny_model_dir), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1
    assert err[0].startswith("error: no maps to replay: all 2 maps cannot be read (first: ")
    assert "message 0" in err[0]
    assert not (tmp_path / "o").exists()


def test_replay_skips_a_broken_map_file(tmp_path: Path, sources, tiny_estimator,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    d = tmp_path / "maps"
    shutil.copytree(sources["directory"], d)
    broken = sorted(d.glob("*.npz"))[0]
    broken.write_bytes(b"not a zip file")
    _, maps = open_source(d)
    result = replay(maps, tiny_estimator)
    assert (result.n_maps, len(result.samples), result.n_bad) == (6, 5, 1)
    assert result.bad[0].source == broken.name and broken.name in result.bad[0].reason
    assert result.summary()["bad"] == [{"source": broken.name, "reason": result.bad[0].reason}]
    with pytest.raises(BagError, match="all 1 maps cannot be read"):
        replay(open_source(_only(tmp_path / "one", broken))[1], tiny_estimator)


def _only(d: Path, broken: Path) -> Path:
    d.mkdir()
    shutil.copy(broken, d / broken.name)
    return d


def test_cli_replay_rows_on_stdout_without_out(tmp_path: Path, sources, tiny_model_dir: Path,
                                               capsys: pytest.CaptureFixture[str],
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    rc = main(["replay", str(sources["ros1"]), "--model", str(tiny_model_dir), "--min-known-m2", "0",
               "--criterion", "cnn-conservative:k=3:theta=0.01", "--json"])
    assert rc == 0
    lines = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert [r["type"] for r in lines] == ["map"] * 6 + ["summary"]
    assert set(lines[0]) == {"type", "index", "stamp_s", "t_rel_s", "p_explored", "area_fraction", "explored", "threshold",
                             "judgeable", "known_m2", "latency_ms", "source", "stop",
                             "p_calibrated", "known_free_m2", "estimated_total_free_m2", "remaining_free_m2",
                             "remaining_free_m2_low", "remaining_free_m2_high", "coverage_rate_m2_s", "eta_s",
                             "n_frontiers"}
    assert [r["index"] for r in lines[:6]] == list(range(6))
    assert [r["t_rel_s"] for r in lines[:6]] == pytest.approx([0.0, 30.0, 60.0, 90.0, 120.0, 150.0])
    assert [r["stop"] for r in lines[:6]] == [False, False, True, True, True, True]
    summary = lines[-1]
    assert summary["stop_index"] == 2 and summary["n_maps"] == 6 and "files" not in summary
    assert list(tmp_path.iterdir()) == []  # no files without --out
    rc = main(["replay", str(sources["ros1"]), "--model", str(tiny_model_dir), "--min-known-m2", "0",
               "--criterion", "cnn-conservative:k=3:theta=0.01"])
    text = capsys.readouterr().out.splitlines()
    assert rc == 0
    assert text[0].split() == ["index", "t_rel_s", "p_explored", "area_fraction", "explored", "known_m2",
                               "latency_ms", "source"]
    assert len(text[1:7]) == 6 and text[3].rstrip().endswith("<- stop")
    assert text[1].split()[:2] == ["0", "0.0"] and text[1].split()[-1] == "/map#0"
    assert any("stop at t = 60.0 s" in line for line in text[7:])
    assert not any("wrote" in line for line in text)


def test_cli_replay_checks_arguments_and_output_before_the_work(tmp_path: Path, sources,
                                                                capsys: pytest.CaptureFixture[str]) -> None:
    no_model = str(tmp_path / "no_model")
    assert main(["replay", str(sources["ros1"]), "--criterion", "nope", "--model", no_model]) == 2
    assert "unknown stopping criterion 'nope'" in capsys.readouterr().err
    assert main(["replay", str(sources["ros1"]), "--every-s", "-1", "--model", no_model]) == 2
    assert "every_s" in capsys.readouterr().err
    existing = tmp_path / "out.txt"
    existing.write_text("keep me")
    assert main(["replay", str(sources["ros1"]), "--model", no_model, "--out", str(existing)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"error: {existing}: exists and is not a folder; give a folder for the output files"]
    assert existing.read_text() == "keep me"


def test_replay_does_not_stop_on_a_tiny_first_map(tiny_model_dir: Path) -> None:
    from mapcomplete.model.infer import CompletenessEstimator

    est = CompletenessEstimator.load(tiny_model_dir, threshold=0.01)  # default min_known_m2
    tiny = TimedMap(0.0, OccupancyGrid(np.full((1, 1), F, np.uint8), 0.05))
    room = TimedMap(30.0, OccupancyGrid(_exploration()[5].grid.cells, 0.25))  # 30 m2 known
    result = replay([tiny, room], est, criterion="cnn", threshold=0.01)  # theta 0.01: the tiny map alone would stop it
    assert [s.judgeable for s in result.samples] == [False, True]
    assert [s.explored for s in result.samples] == [False, True]
    assert result.stop_index == 1
    assert result.summary()["n_unjudgeable"] == 1
