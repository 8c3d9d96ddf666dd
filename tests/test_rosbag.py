"""OccupancyGrid message conversion and real ROS 1 / ROS 2 bags written with rosbags."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_typestore

from mapcomplete.errors import BagError, GridError
from mapcomplete.grid import Cell, OccupancyGrid, Pose2D
from mapcomplete.mapio.rosbag import (
    OCCUPANCY_GRID_TYPE,
    SkippedMap,
    TimedMap,
    bag_topics,
    grid_from_msg,
    is_bag_path,
    msg_from_grid,
    read_occupancy_grids,
    write_occupancy_grid_bag,
    yaw_from_quaternion,
)

U, F, O = int(Cell.UNKNOWN), int(Cell.FREE), int(Cell.OCCUPIED)
ROS1 = get_typestore(Stores.ROS1_NOETIC)
ROS2 = get_typestore(Stores.ROS2_HUMBLE)


def _msg(ts, *, data, width, height, resolution=0.05, x=0.0, y=0.0, q=(0.0, 0.0, 0.0, 1.0),
         sec=0, nanosec=0):
    t = ts.types
    stamp = t["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)
    header_t = t["std_msgs/msg/Header"]
    header = header_t(seq=7, stamp=stamp, frame_id="map") if ts is ROS1 else header_t(stamp=stamp, frame_id="map")
    pose = t["geometry_msgs/msg/Pose"](
        position=t["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
        orientation=t["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3]),
    )
    info = t["nav_msgs/msg/MapMetaData"](map_load_time=stamp, resolution=resolution, width=width,
                                         height=height, origin=pose)
    return t[OCCUPANCY_GRID_TYPE](header=header, info=info, data=np.asarray(data, np.int8))


# ---------------------------------------------------------------- conversion
@pytest.mark.parametrize("ts", [ROS1, ROS2], ids=["ros1", "ros2"])
def test_grid_from_msg_rows_values_and_origin(ts) -> None:
    half = math.sqrt(0.5)
    msg = _msg(ts, data=[-1, 0, 100, 50, 25, 65], width=3, height=2, resolution=0.1, x=1.5, y=-2.0,
               q=(0.0, 0.0, half, half), sec=12, nanosec=250_000_000)
    grid, stamp_s = grid_from_msg(msg)
    # data is row-major with row 0 at the origin: the first 3 values are row 0.
    np.testing.assert_array_equal(grid.cells, [[U, F, O], [U, F, O]])
    assert grid.shape == (2, 3)
    assert grid.resolution_m == pytest.approx(0.1)
    assert grid.origin.x == 1.5 and grid.origin.y == -2.0
    assert grid.origin.yaw == pytest.approx(math.pi / 2)
    assert stamp_s == pytest.approx(12.25)
    # Cell (row 0, col 2) centre: local (0.25, 0.05) m, turned by +90 deg about the origin.
    wx, wy = grid.cell_to_world(0, 2)
    assert float(wx) == pytest.approx(1.5 - 0.05) and float(wy) == pytest.approx(-2.0 + 0.25)


def test_grid_from_msg_thresholds() -> None:
    msg = _msg(ROS2, data=[-1, 0, 10, 30, 50, 70, 100, 25], width=8, height=1)
    default, _ = grid_from_msg(msg)
    np.testing.assert_array_equal(default.cells, [[U, F, F, U, U, O, O, F]])
    loose, _ = grid_from_msg(msg, occupied_pct=50, free_pct=30)
    np.testing.assert_array_equal(loose.cells, [[U, F, F, F, O, O, O, F]])


def test_grid_from_msg_rejects_bad_messages() -> None:
    with pytest.raises(GridError, match="expected info.width \\* info.height = 6 values, got 5"):
        grid_from_msg(_msg(ROS2, data=[0] * 5, width=3, height=2))
    with pytest.raises(GridError, match="-1..100"):
        grid_from_msg(_msg(ROS2, data=[0, -5], width=2, height=1))
    with pytest.raises(GridError, match="info.resolution"):
        grid_from_msg(_msg(ROS2, data=[0], width=1, height=1, resolution=0.0))
    with pytest.raises(GridError, match="info.width"):
        grid_from_msg(_msg(ROS2, data=[], width=0, height=1))
    with pytest.raises(GridError, match="tilts the map plane"):
        s = math.sin(0.1)
        grid_from_msg(_msg(ROS2, data=[0], width=1, height=1, q=(s, 0.0, 0.0, math.cos(0.1))))
    with pytest.raises(GridError, match="has no field 'info'"):
        grid_from_msg(ROS2.types["std_msgs/msg/Float32"](data=1.0))


def test_yaw_from_quaternion() -> None:
    assert yaw_from_quaternion(0.0, 0.0, 0.0, 0.0) == 0.0  # ROS 1 default quaternion
    assert yaw_from_quaternion(0.0, 0.0, 0.0, 1.0) == 0.0
    assert yaw_from_quaternion(0.0, 0.0, 1.0, 0.0) == pytest.approx(math.pi)
    assert yaw_from_quaternion(0.0, 0.0, -math.sin(0.3), math.cos(0.3)) == pytest.approx(-0.6)
    assert yaw_from_quaternion(0.0, 0.0, 2 * math.sin(0.3), 2 * math.cos(0.3)) == pytest.approx(0.6)


@pytest.mark.parametrize("ts", [ROS1, ROS2], ids=["ros1", "ros2"])
def test_msg_from_grid_round_trip(ts) -> None:
    cells = np.array([[U, F, O, F], [O, O, U, F], [F, F, F, U]], np.uint8)
    grid = OccupancyGrid(cells, 0.05, Pose2D(-3.0, 4.5, -0.75))
    msg = msg_from_grid(grid, stamp_s=100.5, frame_id="odom", typestore=ts)
    np.testing.assert_array_equal(msg.data, [-1, 0, 100, 0, 100, 100, -1, 0, 0, 0, 0, -1])
    assert (msg.info.width, msg.info.height) == (4, 3)
    assert msg.header.frame_id == "odom"
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (100, 500_000_000)
    back, stamp = grid_from_msg(msg)
    assert stamp == pytest.approx(100.5)
    np.testing.assert_array_equal(back.cells, cells)
    assert back.origin.yaw == pytest.approx(-0.75)
    assert (back.origin.x, back.origin.y) == (-3.0, 4.5)
    # Through real serialisation too.
    raw = ts.serialize_ros1(msg, OCCUPANCY_GRID_TYPE) if ts is ROS1 else ts.serialize_cdr(msg, OCCUPANCY_GRID_TYPE)
    again = ts.deserialize_ros1(raw, OCCUPANCY_GRID_TYPE) if ts is ROS1 else ts.deserialize_cdr(raw, OCCUPANCY_GRID_TYPE)
    np.testing.assert_array_equal(grid_from_msg(again)[0].cells, cells)


# ---------------------------------------------------------------- bags
def _maps() -> list[TimedMap]:
    a = np.array([[U, U, U], [U, F, U]], np.uint8)
    b = np.array([[U, F, U], [O, F, F]], np.uint8)
    c = np.array([[F, F, O], [O, F, F]], np.uint8)
    return [TimedMap(10.0 + 30.0 * i, OccupancyGrid(x, 0.1, Pose2D(1.0, 2.0, 0.5)))
            for i, x in enumerate((a, b, c))]


@pytest.mark.parametrize(("version", "storage", "name"), [
    (1, "sqlite3", "run.bag"), (2, "sqlite3", "run_sqlite"), (2, "mcap", "run_mcap"),
])
def test_write_and_read_bag(tmp_path: Path, version: int, storage: str, name: str) -> None:
    maps = _maps()
    path = write_occupancy_grid_bag(tmp_path / name, maps, topic="/map", version=version, storage=storage)
    assert is_bag_path(path)
    assert bag_topics(path) == {"/map": OCCUPANCY_GRID_TYPE}
    got = list(read_occupancy_grids(path, topic="/map"))
    assert [m.stamp_s for m in got] == pytest.approx([10.0, 40.0, 70.0])
    assert [m.source for m in got] == ["/map#0", "/map#1", "/map#2"]
    for want, have in zip(maps, got):
        assert have.grid == OccupancyGrid(want.grid.cells, 0.1, Pose2D(1.0, 2.0, have.grid.origin.yaw))
        assert have.grid.origin.yaw == pytest.approx(0.5)
    # No staging leftovers beside the bag.
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]


def test_read_single_storage_files(tmp_path: Path) -> None:
    maps = _maps()
    sq = write_occupancy_grid_bag(tmp_path / "sq", maps, version=2, storage="sqlite3")
    mc = write_occupancy_grid_bag(tmp_path / "mc", maps, version=2, storage="mcap")
    for f in (sq / "sq.db3", mc / "mc.mcap"):
        assert is_bag_path(f)
        got = list(read_occupancy_grids(f))
        assert len(got) == 3
        np.testing.assert_array_equal(got[2].grid.cells, maps[2].grid.cells)


def test_clock_bag_and_zero_header_stamp(tmp_path: Path) -> None:
    """A zero header stamp falls back to the recording time; clock='bag' always uses it."""
    path = tmp_path / "zero"
    grid = _maps()[0].grid
    with Writer2(path, version=8, storage_plugin=StoragePlugin.SQLITE3) as w:
        conn = w.add_connection("/map", OCCUPANCY_GRID_TYPE, typestore=ROS2)
        for i, header_s in enumerate((0.0, 50.0)):
            msg = msg_from_grid(grid, stamp_s=header_s, typestore=ROS2)
            w.write(conn, (5 + i) * 10**9, ROS2.serialize_cdr(msg, OCCUPANCY_GRID_TYPE))
    assert [m.stamp_s for m in read_occupancy_grids(path)] == [5.0, 50.0]
    assert [m.stamp_s for m in read_occupancy_grids(path, clock="bag")] == [5.0, 6.0]


def test_bag_errors(tmp_path: Path) -> None:
    with pytest.raises(BagError, match="missing.bag: file not found"):
        read_occupancy_grids(tmp_path / "missing.bag")
    junk = tmp_path / "junk.bag"
    junk.write_bytes(b"this is not a bag\n")
    with pytest.raises(BagError, match="junk.bag: cannot read bag"):
        read_occupancy_grids(junk)
    text = tmp_path / "notes.txt"
    text.write_text("hello")
    with pytest.raises(BagError, match="notes.txt: not a bag file"):
        read_occupancy_grids(text)
    with pytest.raises(BagError, match="not a ROS 2 bag"):
        read_occupancy_grids(tmp_path)

    path = write_occupancy_grid_bag(tmp_path / "b.bag", _maps(), topic="/slam/map", version=1)
    with pytest.raises(BagError, match=r"no topic '/map'; topics in the bag: /slam/map \(nav_msgs/msg/OccupancyGrid\)"):
        read_occupancy_grids(path, topic="/map")

    other = tmp_path / "other"
    with Writer2(other, version=8, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection("/map", "std_msgs/msg/Float32", typestore=ROS2)
        w.write(conn, 1, ROS2.serialize_cdr(ROS2.types["std_msgs/msg/Float32"](data=1.0), "std_msgs/msg/Float32"))
    with pytest.raises(BagError, match="topic '/map' carries std_msgs/msg/Float32, not nav_msgs/msg/OccupancyGrid"):
        read_occupancy_grids(other)


def test_write_errors(tmp_path: Path) -> None:
    with pytest.raises(BagError, match="must end in .bag"):
        write_occupancy_grid_bag(tmp_path / "x.db3", _maps(), version=1)
    with pytest.raises(BagError, match="storage must be one of sqlite3, mcap"):
        write_occupancy_grid_bag(tmp_path / "x", _maps(), version=2, storage="zip")  # type: ignore[arg-type]
    with pytest.raises(BagError, match="no maps to write"):
        write_occupancy_grid_bag(tmp_path / "empty", [], version=2)
    assert list(tmp_path.iterdir()) == []  # a failed write leaves nothing behind
    write_occupancy_grid_bag(tmp_path / "y.bag", _maps(), version=1)
    with pytest.raises(BagError, match="already exists"):
        write_occupancy_grid_bag(tmp_path / "y.bag", _maps(), version=1)
    with pytest.raises(BagError, match="expected TimedMap"):
        write_occupancy_grid_bag(tmp_path / "z", [_maps()[0].grid], version=2)  # type: ignore[list-item]


def test_bad_message_in_a_bag_names_it(tmp_path: Path) -> None:
    path = tmp_path / "bad"
    good = msg_from_grid(_maps()[0].grid, stamp_s=1.0, typestore=ROS2)
    bad = _msg(ROS2, data=[0, 101], width=2, height=1, sec=2)
    with Writer2(path, version=8, storage_plugin=StoragePlugin.SQLITE3) as w:
        conn = w.add_connection("/map", OCCUPANCY_GRID_TYPE, typestore=ROS2)
        for i, m in enumerate((good, bad)):
            w.write(conn, (1 + i) * 10**9, ROS2.serialize_cdr(m, OCCUPANCY_GRID_TYPE))
    it = read_occupancy_grids(path)
    assert next(it).stamp_s == 1.0
    with pytest.raises(BagError, match=r"bad: /map message 1 \(bag time 2.000 s\): data: occupancy values must lie in -1..100"):
        next(it)


def test_rclpy_and_rospy_style_data_fields() -> None:
    """rclpy gives ``data`` as ``array.array('b')`` and float fields as Python floats; rospy a tuple."""
    import array

    msg = _msg(ROS2, data=[0], width=3, height=1, resolution=0.05000000074505806)  # float32(0.05)
    msg.data = array.array("b", [-1, 0, 100])
    grid, _ = grid_from_msg(msg)
    np.testing.assert_array_equal(grid.cells, [[U, F, O]])
    assert grid.resolution_m == 0.05
    msg.data = (100, -1, 0)
    np.testing.assert_array_equal(grid_from_msg(msg)[0].cells, [[O, U, F]])
    msg.data = np.array([255, 0, 100], np.uint8)  # a byte buffer: 255 is -1 as int8
    np.testing.assert_array_equal(grid_from_msg(msg)[0].cells, [[U, F, O]])


def test_bad_messages_are_skipped_and_reported_when_asked(tmp_path: Path) -> None:
    path = tmp_path / "bad"
    maps = _maps()
    undecodable = b"\x00\x01\x00\x00 not a message"
    out_of_range = ROS2.serialize_cdr(_msg(ROS2, data=[0, 101], width=2, height=1, sec=3), OCCUPANCY_GRID_TYPE)
    with Writer2(path, version=8, storage_plugin=StoragePlugin.SQLITE3) as w:
        conn = w.add_connection("/map", OCCUPANCY_GRID_TYPE, typestore=ROS2)
        raws = [ROS2.serialize_cdr(msg_from_grid(maps[0].grid, stamp_s=1.0, typestore=ROS2), OCCUPANCY_GRID_TYPE),
                undecodable, out_of_range,
                ROS2.serialize_cdr(msg_from_grid(maps[1].grid, stamp_s=4.0, typestore=ROS2), OCCUPANCY_GRID_TYPE)]
        for i, raw in enumerate(raws):
            w.write(conn, (1 + i) * 10**9, raw)
    skipped: list[SkippedMap] = []
    got = list(read_occupancy_grids(path, on_bad=skipped.append))
    assert [(m.source, m.stamp_s) for m in got] == [("/map#0", 1.0), ("/map#3", 4.0)]
    np.testing.assert_array_equal(got[1].grid.cells, maps[1].grid.cells)
    assert [s.source for s in skipped] == ["/map#1", "/map#2"]
    assert skipped[0].reason.startswith(f"{path}: /map message 1 (bag time 2.000 s): cannot decode")
    assert skipped[1].reason.endswith("data: occupancy values must lie in -1..100")
    with pytest.raises(BagError, match="message 1"):  # without on_bad: the first bad message is an error
        list(read_occupancy_grids(path))
