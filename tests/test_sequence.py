"""Directories of saved maps read in time order."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from mapcomplete.errors import BagError, MapFileError
from mapcomplete.grid import Cell, OccupancyGrid, Pose2D
from mapcomplete.mapio import save_npz, save_ros_map
from mapcomplete.mapio.rosbag import SkippedMap
from mapcomplete.mapio.sequence import natural_key, read_map_sequence, unix_time_from_name

U, F, O = int(Cell.UNKNOWN), int(Cell.FREE), int(Cell.OCCUPIED)


def _grid(n_free: int) -> OccupancyGrid:
    cells = np.zeros((2, 4), np.uint8)
    cells.reshape(-1)[:n_free] = F
    cells[1, 3] = O
    return OccupancyGrid(cells, 0.05, Pose2D(-1.0, 0.5, 0.0))


def _touch(path: Path, mtime: float) -> None:
    os.utime(path, (mtime, mtime))


def test_natural_order_with_mtime_stamps(tmp_path: Path) -> None:
    # Saved in the order 2, 9, 10 (mtimes 100, 200, 300); plain sorting would put 10 first.
    for n, mtime in ((10, 300.0), (2, 100.0), (9, 200.0)):
        save_ros_map(_grid(n % 7), tmp_path / f"map_{n}.yaml")
        _touch(tmp_path / f"map_{n}.yaml", mtime)
    (tmp_path / "notes.txt").write_text("ignored")
    seq = read_map_sequence(tmp_path)
    assert [m.source for m in seq] == ["map_2.yaml", "map_9.yaml", "map_10.yaml"]
    assert [m.stamp_s for m in seq] == [100.0, 200.0, 300.0]
    assert seq[0].grid == _grid(2) and seq[2].grid == _grid(3)


def test_unix_time_names_and_npz(tmp_path: Path) -> None:
    save_npz(_grid(1), tmp_path / "map_1718000030.npz")
    save_ros_map(_grid(2), tmp_path / "map_1718000000.yaml")
    for p in tmp_path.iterdir():
        _touch(p, 5.0)  # copied files: mtimes say nothing
    seq = read_map_sequence(tmp_path)
    assert [m.source for m in seq] == ["map_1718000000.yaml", "map_1718000030.npz"]
    assert [m.stamp_s for m in seq] == [1718000000.0, 1718000030.0]


def test_period_and_mtime_order(tmp_path: Path) -> None:
    # No numbers in the names: order by modification time.
    for name, mtime in (("first", 50.0), ("second", 60.0), ("third", 55.0)):
        save_npz(_grid(1), tmp_path / f"{name}.npz")
        _touch(tmp_path / f"{name}.npz", mtime)
    seq = read_map_sequence(tmp_path)
    assert [m.source for m in seq] == ["first.npz", "third.npz", "second.npz"]
    assert [m.stamp_s for m in seq] == [50.0, 55.0, 60.0]
    seq = read_map_sequence(tmp_path, period_s=30)
    assert [m.stamp_s for m in seq] == [0.0, 30.0, 60.0]


def test_decreasing_stamps_need_a_period(tmp_path: Path) -> None:
    for n, mtime in ((1, 200.0), (2, 100.0)):
        save_npz(_grid(n), tmp_path / f"snap{n}.npz")
        _touch(tmp_path / f"snap{n}.npz", mtime)
    with pytest.raises(BagError, match="stamps decrease from snap1.npz to snap2.npz.*--period-s"):
        read_map_sequence(tmp_path)
    assert [m.stamp_s for m in read_map_sequence(tmp_path, period_s=10.0)] == [0.0, 10.0]


def test_sequence_errors(tmp_path: Path) -> None:
    with pytest.raises(BagError, match="directory not found"):
        read_map_sequence(tmp_path / "nope")
    (tmp_path / "readme.txt").write_text("x")
    with pytest.raises(BagError, match="no saved maps here"):
        read_map_sequence(tmp_path)
    with pytest.raises(BagError, match="not a directory"):
        read_map_sequence(tmp_path / "readme.txt")
    save_npz(_grid(1), tmp_path / "m1.npz")
    save_ros_map(_grid(1), tmp_path / "m1.yaml")
    with pytest.raises(BagError, match="map 'm1' is saved twice"):
        read_map_sequence(tmp_path)
    (tmp_path / "m1.npz").unlink()
    (tmp_path / "m2.yaml").write_text("just: a mapping\n")
    with pytest.raises(MapFileError, match="m2.yaml: missing required key 'image'"):
        read_map_sequence(tmp_path)
    (tmp_path / "m2.yaml").unlink()
    with pytest.raises(BagError, match="period_s"):
        read_map_sequence(tmp_path, period_s=0.0)


def test_name_rules() -> None:
    names = ["map_10.yaml", "map_9.yaml", "Map_1.5.yaml", "map_1.yaml"]
    assert sorted(names, key=natural_key) == ["map_1.yaml", "Map_1.5.yaml", "map_9.yaml", "map_10.yaml"]
    assert unix_time_from_name("map_1718000000.yaml") == 1718000000.0
    assert unix_time_from_name("map_1718000000500.npz") == pytest.approx(1718000000.5)
    assert unix_time_from_name("map_1718000000500000000.npz") == pytest.approx(1718000000.5)
    assert unix_time_from_name("map_0042.yaml") is None
    assert unix_time_from_name("map.yaml") is None


def test_broken_map_files_are_skipped_and_reported_when_asked(tmp_path: Path) -> None:
    save_npz(_grid(1), tmp_path / "m1.npz")
    (tmp_path / "m2.yaml").write_text("just: a mapping\n")
    (tmp_path / "m3.npz").write_bytes(b"not a zip file")
    save_ros_map(_grid(3), tmp_path / "m4.yaml")
    skipped: list[SkippedMap] = []
    maps = read_map_sequence(tmp_path, period_s=10.0, on_bad=skipped.append)
    assert [(m.source, m.stamp_s) for m in maps] == [("m1.npz", 0.0), ("m4.yaml", 30.0)]
    assert [s.source for s in skipped] == ["m2.yaml", "m3.npz"]
    assert "m2.yaml: missing required key 'image'" in skipped[0].reason
    assert "m3.npz" in skipped[1].reason
    with pytest.raises(MapFileError, match="m2.yaml"):
        read_map_sequence(tmp_path, period_s=10.0)
