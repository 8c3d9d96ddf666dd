"""``replay`` with an explorer's frontier count recorded beside the maps (std_msgs/Int32 in a real bag)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from mapcomplete.cli.main import main
from mapcomplete.errors import BagError, ConfigError
from mapcomplete.grid import Cell, OccupancyGrid, Pose2D
from mapcomplete.mapio import save_ros_map
from mapcomplete.mapio.rosbag import (
    TimedCounts,
    TimedMap,
    read_counts,
    read_occupancy_grids,
    write_occupancy_grid_bag,
)
from mapcomplete.ros2.replay import open_source, replay, write_timeseries_csv

pytest.importorskip("torch")

F, O = int(Cell.FREE), int(Cell.OCCUPIED)
T0_S = 1_000.0
COUNT_TOPIC = "/explore/frontier_count"
# the explorer's count: 4 frontiers at the start, 2 at 40 s, none from 65 s on (its end)
COUNTS = [(T0_S + 0.0, 4), (T0_S + 40.0, 2), (T0_S + 65.0, 0)]


def _maps() -> list[TimedMap]:
    """Six maps of a 20 x 24 room being explored from its left side, 30 s apart."""
    out = []
    for i in range(6):
        cells = np.zeros((20, 24), np.uint8)
        right = 3 + 4 * i  # column 23 stays unknown: the map always has a frontier
        cells[1:19, 1:right] = F
        cells[0, :right] = O
        cells[19, :right] = O
        cells[:, 0] = O
        out.append(TimedMap(T0_S + 30.0 * i, OccupancyGrid(cells, 0.05, Pose2D(-0.6, -0.5, 0.0))))
    return out


@pytest.fixture(scope="module")
def bags(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("bags")
    maps = _maps()
    return {
        "ros1": write_occupancy_grid_bag(root / "run.bag", maps, version=1, counts={COUNT_TOPIC: COUNTS}),
        "ros2_sqlite3": write_occupancy_grid_bag(root / "run_sqlite", maps, storage="sqlite3",
                                                 counts={COUNT_TOPIC: COUNTS}),
        "ros2_mcap": write_occupancy_grid_bag(root / "run_mcap", maps, storage="mcap", counts={COUNT_TOPIC: COUNTS}),
        "no_counts": write_occupancy_grid_bag(root / "plain", maps),
    }


def test_timed_counts_at_by_hand() -> None:
    c = TimedCounts("/c", np.array([10.0, 20.0, 40.0]), np.array([5, 0, 2], np.int64))
    assert c.at(5.0, max_age_s=30.0) is None  # nothing recorded yet
    assert c.at(10.0, max_age_s=30.0) == 5  # recorded at that very time
    assert c.at(25.0, max_age_s=30.0) == 0
    assert c.at(25.0, max_age_s=4.0) is None  # 5 s old
    assert c.at(69.0, max_age_s=30.0) == 2
    assert c.at(71.0, max_age_s=30.0) is None  # 31 s old
    assert len(c) == 3


@pytest.mark.parametrize("kind", ["ros1", "ros2_sqlite3", "ros2_mcap"])
def test_counts_round_trip_through_a_bag(kind: str, bags: dict[str, Path]) -> None:
    counts = read_counts(bags[kind], topic=COUNT_TOPIC)
    assert counts.topic == COUNT_TOPIC
    np.testing.assert_allclose(counts.times_s, [t for t, _ in COUNTS], atol=1e-9)
    np.testing.assert_array_equal(counts.values, [v for _, v in COUNTS])
    maps = list(read_occupancy_grids(bags[kind]))
    assert [m.bag_time_s for m in maps] == pytest.approx([T0_S + 30.0 * i for i in range(6)])


def test_read_counts_errors_name_the_file_and_topic(bags: dict[str, Path]) -> None:
    with pytest.raises(BagError, match=r"plain: no topic '/explore/frontier_count'; topics in the bag: /map "):
        read_counts(bags["no_counts"], topic=COUNT_TOPIC)
    with pytest.raises(BagError, match=r"topic '/map' carries nav_msgs/msg/OccupancyGrid, not std_msgs/msg/Int32"):
        read_counts(bags["ros2_sqlite3"], topic="/map")


def test_writer_refuses_bad_counts(tmp_path: Path) -> None:
    with pytest.raises(BagError, match="differ from the map topic"):
        write_occupancy_grid_bag(tmp_path / "a", _maps(), counts={"/map": COUNTS})
    with pytest.raises(BagError, match="an int32"):
        write_occupancy_grid_bag(tmp_path / "b", _maps(), counts={COUNT_TOPIC: [(T0_S, 2**31)]})
    with pytest.raises(BagError, match=r"expected \(time s, integer\) pairs"):
        write_occupancy_grid_bag(tmp_path / "c", _maps(), counts={COUNT_TOPIC: [(T0_S,)]})
    assert sorted(p.name for p in tmp_path.iterdir()) == []


@pytest.mark.parametrize("kind", ["ros1", "ros2_mcap"])
def test_explorer_count_decides_frontiers_source_explorer(kind: str, bags: dict[str, Path], tiny_estimator) -> None:
    crit = "frontiers:source=explorer"
    counts = read_counts(bags[kind], topic=COUNT_TOPIC)
    # maps at 0, 30, ..., 150 s get counts 4 (0 s old), 4 (30 s), 2 (20 s), 0 (25 s), none (55, 85 s)
    res = replay(open_source(bags[kind])[1], tiny_estimator, criterion=crit, frontier_counts=counts)
    assert res.n_frontiers == [4, 4, 2, 0, None, None]
    assert res.stop_index == 3 and res.stop_t_rel_s == pytest.approx(90.0)
    assert res.summary()["frontier_count_topic"] == COUNT_TOPIC
    assert res.summary()["maps_with_frontier_count"] == 4
    # counts older than 20 s are not used: no map sees the 0 recorded at 65 s -> never stops
    res = replay(open_source(bags[kind])[1], tiny_estimator, criterion=crit, frontier_counts=counts,
                 frontier_count_max_age_s=20.0)
    assert res.n_frontiers == [4, None, 2, None, None, None]
    assert res.stop_index is None
    # without counts the explorer's end never comes (the map alone cannot tell it)
    res = replay(open_source(bags[kind])[1], tiny_estimator, criterion=crit)
    assert res.n_frontiers == [None] * 6 and res.stop_index is None
    assert "frontier_count_topic" not in res.summary()


def test_plain_frontiers_uses_a_fresh_count_else_the_map(bags: dict[str, Path], tiny_estimator) -> None:
    counts = read_counts(bags["ros2_sqlite3"], topic=COUNT_TOPIC)
    # the map of this room always has frontiers (its right side is open): only the count can stop it
    res = replay(open_source(bags["ros2_sqlite3"])[1], tiny_estimator, criterion="frontiers")
    assert res.stop_index is None
    res = replay(open_source(bags["ros2_sqlite3"])[1], tiny_estimator, criterion="frontiers", frontier_counts=counts)
    assert res.stop_index == 3


def test_bad_max_age_is_refused(bags: dict[str, Path], tiny_estimator) -> None:
    counts = read_counts(bags["ros2_sqlite3"], topic=COUNT_TOPIC)
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ConfigError, match="frontier_count_max_age_s: expected a finite number of seconds > 0"):
            replay(open_source(bags["ros2_sqlite3"])[1], tiny_estimator, frontier_counts=counts,
                   frontier_count_max_age_s=bad)


def test_csv_has_the_count_column(tmp_path: Path, bags: dict[str, Path], tiny_estimator) -> None:
    counts = read_counts(bags["ros2_sqlite3"], topic=COUNT_TOPIC)
    res = replay(open_source(bags["ros2_sqlite3"])[1], tiny_estimator, frontier_counts=counts,
                 frontier_count_max_age_s=20.0)
    rows = list(csv.DictReader(write_timeseries_csv(res, tmp_path / "t.csv").open()))
    assert [r["n_frontiers"] for r in rows] == ["4", "", "2", "", "", ""]


def test_cli_replay_with_a_frontier_count_topic(bags: dict[str, Path], tiny_model_dir: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["replay", str(bags["ros1"]), "--model", str(tiny_model_dir), "--min-known-m2", "0", "--json",
               "--criterion", "frontiers:source=explorer", "--frontier-count-topic", COUNT_TOPIC])
    assert rc == 0
    lines = [json.loads(x) for x in capsys.readouterr().out.splitlines()]
    assert [r["n_frontiers"] for r in lines if r["type"] == "map"] == [4, 4, 2, 0, None, None]
    summary = lines[-1]
    assert summary["stopped"] and summary["stop_index"] == 3
    assert summary["frontier_count_topic"] == COUNT_TOPIC and summary["frontier_count_max_age_s"] == 30.0


def test_cli_replay_frontier_count_errors(tmp_path: Path, bags: dict[str, Path],
                                          capsys: pytest.CaptureFixture[str]) -> None:
    out = str(tmp_path / "o")
    # checked before any model is loaded: the model path need not exist
    model = str(tmp_path / "no-model")
    assert main(["replay", str(bags["no_counts"]), "--model", model, "--out", out,
                 "--frontier-count-topic", COUNT_TOPIC]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "no topic '/explore/frontier_count'" in err and err.count("\n") == 1
    assert main(["replay", str(bags["ros1"]), "--model", model, "--frontier-count-max-age-s", "10"]) == 2
    assert "--frontier-count-max-age-s applies only with --frontier-count-topic" in capsys.readouterr().err
    assert main(["replay", str(bags["ros1"]), "--model", model, "--frontier-count-topic", COUNT_TOPIC,
                 "--frontier-count-max-age-s", "-3"]) == 2
    assert "frontier_count_max_age_s: expected a finite number of seconds > 0" in capsys.readouterr().err
    maps = tmp_path / "maps"
    save_ros_map(_maps()[0].grid, maps / "map_1.yaml")
    assert main(["replay", str(maps), "--model", model, "--frontier-count-topic", COUNT_TOPIC]) == 2
    assert "--frontier-count-topic applies to bags, not to directories of maps" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
