"""ROS bags of ``nav_msgs/msg/OccupancyGrid`` messages, and the message conversion itself.

Conversion (:func:`grid_from_msg`, :func:`msg_from_grid`) only reads and sets
attributes, so the same code serves messages deserialised by ``rosbags`` (bag
replay), messages received by ``rclpy`` (the ROS 2 node) and ``rospy``
messages. Field mapping:

* ``info.width`` columns, ``info.height`` rows, ``info.resolution`` metres per cell;
* ``data``: ``int8`` row-major, row 0 at the origin (no flip): ``-1`` unknown,
  ``0..100`` occupancy in percent, thresholded by
  :func:`mapcomplete.grid.ros.cells_from_ros_values` (``>= occupied_pct``
  occupied, ``<= free_pct`` free, in between unknown);
* ``info.origin.position`` ``x, y`` and the yaw of ``info.origin.orientation``
  give :attr:`OccupancyGrid.origin`; an all-zero quaternion (the ROS 1 default)
  means yaw 0; a tilted quaternion (roll or pitch) is an error;
* ``header.stamp`` (``sec``/``nanosec``, or rospy's ``secs``/``nsecs``) is the time stamp.

Reading (:func:`read_occupancy_grids`) takes ROS 1 ``.bag`` files, ROS 2 bag
directories (sqlite3 or mcap storage) and single ``.db3``/``.mcap`` files,
through :class:`rosbags.highlevel.AnyReader`. Bags that carry no message
definitions (ROS 2 before Iron) are decoded with the ROS 2 Humble type store.
:func:`read_counts` reads a ``std_msgs/Int32`` topic recorded beside the maps (an explorer's
number of reachable frontiers) by recording time, for ``replay`` to give each map the count a
node would have held; :func:`write_occupancy_grid_bag` writes such topics too (``counts``).
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from mapcomplete.errors import BagError, GridError
from mapcomplete.grid import OccupancyGrid, Pose2D, to_ros_data
from mapcomplete.grid.ros import DEFAULT_FREE_PCT, DEFAULT_OCCUPIED_PCT, cells_from_ros_values

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

__all__ = [
    "OCCUPANCY_GRID_TYPE",
    "ROS2_STORAGES",
    "TimedMap",
    "SkippedMap",
    "OnBad",
    "grid_from_msg",
    "msg_from_grid",
    "stamp_from_msg",
    "yaw_from_quaternion",
    "is_bag_path",
    "bag_topics",
    "read_occupancy_grids",
    "write_occupancy_grid_bag",
    "INT32_TYPE",
    "TimedCounts",
    "read_counts",
]

#: The ROS type name of an occupancy-grid message, as ``rosbags`` spells it.
OCCUPANCY_GRID_TYPE = "nav_msgs/msg/OccupancyGrid"
#: The ROS type name of the frontier-count messages :func:`read_counts` reads.
INT32_TYPE = "std_msgs/msg/Int32"
#: ROS 2 storage plugins :func:`write_occupancy_grid_bag` can write.
ROS2_STORAGES = ("sqlite3", "mcap")
#: ROS 2 bag format version written (8: Jazzy and later read it; rosbags reads 1..9).
ROS2_BAG_VERSION: Literal[8, 9] = 8
#: Largest roll or pitch (radians) accepted in a map origin; a map is planar.
MAX_TILT_RAD = 1e-3
_BAG_FILE_SUFFIXES = (".bag", ".db3", ".mcap")


@dataclass(frozen=True, eq=False)
class TimedMap:
    """One map snapshot: its time stamp (seconds, ROS time) and the grid.

    ``source`` says where it came from (a file name, or ``topic#index`` in a bag);
    ``bag_time_s`` is the bag's recording time of the message (``None`` outside a bag), the
    clock that messages without a header (an explorer's frontier count) share with the map.
    """

    stamp_s: float
    grid: OccupancyGrid
    source: str = ""
    bag_time_s: float | None = None

    def __post_init__(self) -> None:
        if isinstance(self.stamp_s, bool) or not isinstance(self.stamp_s, (int, float, np.number)):
            raise GridError(f"TimedMap.stamp_s: expected a number of seconds, got {self.stamp_s!r}")
        if not math.isfinite(float(self.stamp_s)):
            raise GridError(f"TimedMap.stamp_s: expected a finite number, got {self.stamp_s!r}")
        object.__setattr__(self, "stamp_s", float(self.stamp_s))
        if self.bag_time_s is not None:
            if isinstance(self.bag_time_s, bool) or not isinstance(self.bag_time_s, (int, float, np.number)) \
                    or not math.isfinite(float(self.bag_time_s)):
                raise GridError(f"TimedMap.bag_time_s: expected a finite number of seconds or None, "
                                f"got {self.bag_time_s!r}")
            object.__setattr__(self, "bag_time_s", float(self.bag_time_s))
        if not isinstance(self.grid, OccupancyGrid):
            raise GridError(f"TimedMap.grid: expected an OccupancyGrid, got {type(self.grid).__name__}")


@dataclass(frozen=True)
class SkippedMap:
    """A map of a recording that could not be read: ``source`` as in :attr:`TimedMap.source`
    (``topic#index`` or a file name), ``reason`` the full error message (naming the file)."""

    source: str
    reason: str

    def to_dict(self) -> dict[str, str]:
        return {"source": self.source, "reason": self.reason}


#: ``on_bad(skipped)``: told of each map a reader skips instead of raising.
OnBad = Callable[[SkippedMap], None]


# --------------------------------------------------------------------------- conversion
def _field(obj: Any, path: str) -> Any:
    cur = obj
    for name in path.split("."):
        try:
            cur = getattr(cur, name)
        except AttributeError:
            raise GridError(
                f"not a nav_msgs/OccupancyGrid message: {type(obj).__name__} has no field {path!r}"
            ) from None
    return cur


def _finite(path: str, value: Any) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise GridError(f"{path}: expected a number, got {value!r}") from None
    if not math.isfinite(v):
        raise GridError(f"{path}: expected a finite number, got {value!r}")
    return v


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """Yaw (radians, in (-pi, pi]) of a quaternion that only turns about +z.

    An all-zero quaternion (ROS 1's default value) counts as the identity. Raises
    :class:`GridError` when the rotation tilts the plane (roll or pitch above
    :data:`MAX_TILT_RAD`): an occupancy grid lies in the x-y plane.
    """
    q = np.array([_finite("quaternion.x", x), _finite("quaternion.y", y),
                  _finite("quaternion.z", z), _finite("quaternion.w", w)])
    norm = float(np.linalg.norm(q))
    if norm < 1e-12:
        return 0.0
    qx, qy, qz, qw = (q / norm).tolist()
    cos_tilt = 1.0 - 2.0 * (qx * qx + qy * qy)  # z component of the rotated z axis
    if cos_tilt < math.cos(MAX_TILT_RAD):
        raise GridError(
            f"origin orientation ({x}, {y}, {z}, {w}) tilts the map plane; only a rotation about z is allowed"
        )
    return math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


def stamp_from_msg(msg: Any) -> float:
    """``header.stamp`` of a message in seconds (``sec``/``nanosec`` or rospy's ``secs``/``nsecs``)."""
    stamp = _field(msg, "header.stamp")
    if hasattr(stamp, "sec"):
        sec, nsec = stamp.sec, getattr(stamp, "nanosec", 0)
    elif hasattr(stamp, "secs"):
        sec, nsec = stamp.secs, getattr(stamp, "nsecs", 0)
    else:
        raise GridError(f"header.stamp: expected sec/nanosec fields, got {stamp!r}")
    return int(sec) + int(nsec) * 1e-9


def _data_array(data: Any, n: int) -> np.ndarray[Any, Any]:
    if isinstance(data, (bytes, bytearray, memoryview)):
        arr = np.frombuffer(data, dtype=np.int8)
    else:
        arr = np.asarray(data)
        if arr.dtype == np.uint8:  # a byte buffer of int8 values
            arr = arr.view(np.int8)
    arr = arr.reshape(-1)
    if arr.size != n:
        raise GridError(f"data: expected info.width * info.height = {n} values, got {arr.size}")
    return arr


def grid_from_msg(
    msg: Any, *, occupied_pct: int = DEFAULT_OCCUPIED_PCT, free_pct: int = DEFAULT_FREE_PCT
) -> tuple[OccupancyGrid, float]:
    """``(grid, stamp_s)`` of a ``nav_msgs/OccupancyGrid`` message (rosbags, rclpy or rospy).

    Values ``>= occupied_pct`` are occupied, ``0..free_pct`` free, ``-1`` and the
    values in between unknown. Raises :class:`GridError` on a malformed message.
    """
    info = _field(msg, "info")
    width, height = _field(info, "width"), _field(info, "height")
    for name, v in (("info.width", width), ("info.height", height)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise GridError(f"{name}: expected an integer >= 1, got {v!r}")
    resolution = _float32_decimal(_finite("info.resolution", _field(info, "resolution")))
    if resolution <= 0.0:
        raise GridError(f"info.resolution: expected a number > 0, got {resolution!r}")
    pos = _field(info, "origin.position")
    q = _field(info, "origin.orientation")
    yaw = yaw_from_quaternion(q.x, q.y, q.z, q.w)
    origin = Pose2D(_finite("info.origin.position.x", pos.x), _finite("info.origin.position.y", pos.y), yaw)
    values = _data_array(_field(msg, "data"), int(width) * int(height))
    cells = cells_from_ros_values(values, occupied_pct=occupied_pct, free_pct=free_pct)
    grid = OccupancyGrid(cells.reshape(int(height), int(width)), resolution, origin)
    return grid, stamp_from_msg(msg)


def _float32_decimal(value: float) -> float:
    """The shortest decimal of a ``float32`` value (``info.resolution`` is float32: 0.05, not 0.0500000007)."""
    v32 = np.float32(value)
    if float(v32) != value:
        return value
    return float(np.format_float_positional(v32, unique=True, trim="0"))


def _split_stamp(stamp_s: float) -> tuple[int, int]:
    v = _finite("stamp_s", stamp_s)
    if v < 0:
        raise GridError(f"stamp_s: expected a time >= 0 s, got {stamp_s!r}")
    ns = round(v * 1e9)
    return ns // 1_000_000_000, ns % 1_000_000_000


def msg_from_grid(grid: OccupancyGrid, *, stamp_s: float, frame_id: str = "map", typestore: Typestore) -> Any:
    """A ``nav_msgs/msg/OccupancyGrid`` of ``typestore`` (ROS 1 or ROS 2) holding ``grid``.

    Free cells become 0, occupied 100, unknown -1; ``map_load_time`` is ``stamp_s``.
    """
    if not isinstance(grid, OccupancyGrid):
        raise GridError(f"grid: expected an OccupancyGrid, got {type(grid).__name__}")
    types = typestore.types
    try:
        header_t = types["std_msgs/msg/Header"]
        time_t = types["builtin_interfaces/msg/Time"]
        meta_t = types["nav_msgs/msg/MapMetaData"]
        pose_t = types["geometry_msgs/msg/Pose"]
        point_t = types["geometry_msgs/msg/Point"]
        quat_t = types["geometry_msgs/msg/Quaternion"]
        grid_t = types[OCCUPANCY_GRID_TYPE]
    except KeyError as exc:
        raise GridError(f"typestore: has no message type {exc.args[0]!r}") from None
    sec, nsec = _split_stamp(stamp_s)
    stamp = time_t(sec=sec, nanosec=nsec)
    is_ros1 = "seq" in getattr(header_t, "__dataclass_fields__", {})
    header = header_t(seq=0, stamp=stamp, frame_id=frame_id) if is_ros1 else header_t(stamp=stamp, frame_id=frame_id)
    o = grid.origin
    pose = pose_t(
        position=point_t(x=o.x, y=o.y, z=0.0),
        orientation=quat_t(x=0.0, y=0.0, z=math.sin(o.yaw / 2.0), w=math.cos(o.yaw / 2.0)),
    )
    info = meta_t(map_load_time=stamp, resolution=grid.resolution_m, width=grid.width,
                  height=grid.height, origin=pose)
    return grid_t(header=header, info=info, data=to_ros_data(grid))


# --------------------------------------------------------------------------- reading
def is_bag_path(path: str | os.PathLike[str]) -> bool:
    """Whether ``path`` looks like a bag: a ``.bag``/``.db3``/``.mcap`` file or a ROS 2 bag directory."""
    p = Path(path)
    if p.is_dir():
        return (p / "metadata.yaml").is_file()
    return p.suffix.lower() in _BAG_FILE_SUFFIXES


def _default_typestore(path: Path) -> Typestore:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS1_NOETIC if path.suffix.lower() == ".bag" else Stores.ROS2_HUMBLE)


class _OpenBag:
    """``AnyReader`` opened on one bag, its errors turned into :class:`BagError`."""

    def __init__(self, path: Path) -> None:
        from rosbags.highlevel import AnyReader

        if not path.exists():
            raise BagError(f"{path}: file not found")
        if path.is_dir() and not (path / "metadata.yaml").is_file():
            raise BagError(f"{path}: not a ROS 2 bag (a bag directory holds metadata.yaml)")
        if path.is_file() and path.suffix.lower() not in _BAG_FILE_SUFFIXES:
            raise BagError(
                f"{path}: not a bag file; expected a ROS 1 .bag, a ROS 2 .db3/.mcap file or bag directory"
            )
        self.path = path
        try:
            self.reader = AnyReader([path], default_typestore=_default_typestore(path))
            self.reader.open()
        except Exception as exc:  # rosbags raises assorted errors for damaged files
            raise BagError(f"{path}: cannot read bag: {exc}") from None

    def close(self) -> None:
        try:
            self.reader.close()
        except Exception:  # noqa: BLE001 - closing a half-open reader must not mask the real error
            pass

    def topics(self) -> dict[str, str]:
        return {name: str(info.msgtype) for name, info in sorted(self.reader.topics.items())}


def bag_topics(bag_path: str | os.PathLike[str]) -> dict[str, str]:
    """``{topic: message type}`` of every topic in a bag."""
    bag = _OpenBag(Path(bag_path))
    try:
        return bag.topics()
    finally:
        bag.close()


def _topic_list(topics: dict[str, str]) -> str:
    return ", ".join(f"{t} ({m})" for t, m in topics.items()) or "(none)"


def read_occupancy_grids(
    bag_path: str | os.PathLike[str],
    *,
    topic: str = "/map",
    clock: Literal["header", "bag"] = "header",
    occupied_pct: int = DEFAULT_OCCUPIED_PCT,
    free_pct: int = DEFAULT_FREE_PCT,
    on_bad: OnBad | None = None,
) -> Iterator[TimedMap]:
    """Every ``nav_msgs/OccupancyGrid`` on ``topic`` of a bag, in recording order.

    ``clock="header"`` stamps each map with its ``header.stamp`` (the bag's
    recording time when that stamp is zero); ``clock="bag"`` with the recording
    time. Raises :class:`BagError` naming the file when it is missing or not a
    bag, when ``topic`` is absent (the message lists the topics there) or
    carries another message type (at the call), or when a message cannot be
    decoded or is not a valid map (while iterating). With ``on_bad``, such a
    message is skipped instead and ``on_bad`` is called with a :class:`SkippedMap`
    (the same message as the error); a bag whose remaining messages cannot be read
    at all (a damaged chunk) ends there, reported the same way.
    """
    path = Path(bag_path)
    if clock not in ("header", "bag"):
        raise BagError(f"clock: expected 'header' or 'bag', got {clock!r}")
    # Check now, so that a bad path or topic fails at the call, not at the first next().
    topics = bag_topics(path)
    if topic not in topics:
        raise BagError(f"{path}: no topic {topic!r}; topics in the bag: {_topic_list(topics)}")
    if topics[topic] != OCCUPANCY_GRID_TYPE:
        raise BagError(f"{path}: topic {topic!r} carries {topics[topic]}, not {OCCUPANCY_GRID_TYPE}")
    return _iter_grids(path, topic=topic, clock=clock, occupied_pct=occupied_pct, free_pct=free_pct,
                       on_bad=on_bad)


def _iter_grids(
    path: Path, *, topic: str, clock: str, occupied_pct: int, free_pct: int, on_bad: OnBad | None
) -> Iterator[TimedMap]:
    bag = _OpenBag(path)
    try:
        reader = bag.reader
        conns = [c for c in reader.connections if c.topic == topic]
        messages = iter(reader.messages(connections=conns))
        index = 0
        while True:
            try:
                item = next(messages, None)
            except Exception as exc:  # noqa: BLE001 - a damaged chunk or index: the rest is unreadable
                problem = f"{path}: {topic} messages from {index} on: cannot read the bag: {exc}"
                if on_bad is None:
                    raise BagError(problem) from None
                on_bad(SkippedMap(f"{topic}#{index}", problem))
                return
            if item is None:
                return
            conn, bag_time_ns, raw = item
            source = f"{topic}#{index}"
            where = f"{path}: {topic} message {index} (bag time {bag_time_ns * 1e-9:.3f} s)"
            index += 1
            try:
                try:
                    msg = reader.deserialize(raw, conn.msgtype)
                except Exception as exc:  # noqa: BLE001 - rosbags' decoding errors vary by format
                    raise BagError(f"{where}: cannot decode: {exc}") from None
                try:
                    grid, header_s = grid_from_msg(msg, occupied_pct=occupied_pct, free_pct=free_pct)
                    stamp_s = header_s if clock == "header" and header_s > 0.0 else bag_time_ns * 1e-9
                    timed = TimedMap(stamp_s, grid, source, bag_time_ns * 1e-9)
                except GridError as exc:
                    raise BagError(f"{where}: {exc}") from None
            except BagError as exc:
                if on_bad is None:
                    raise
                on_bad(SkippedMap(source, str(exc)))
                continue
            yield timed
    finally:
        bag.close()


@dataclass(frozen=True)
class TimedCounts:
    """The ``std_msgs/Int32`` messages of one bag topic: ``times_s`` [n] the recording times (s,
    non-decreasing; the messages have no header) and ``values`` [n] the counts."""

    topic: str
    times_s: np.ndarray[Any, np.dtype[np.float64]]
    values: np.ndarray[Any, np.dtype[np.int64]]

    def __len__(self) -> int:
        return int(self.times_s.shape[0])

    def at(self, t_s: float, *, max_age_s: float) -> int | None:
        """The latest count recorded at or before ``t_s`` and at most ``max_age_s`` before it
        (``None`` when there is none): what a node that kept the last message would hold."""
        i = int(np.searchsorted(self.times_s, float(t_s), side="right")) - 1
        if i < 0 or float(t_s) - float(self.times_s[i]) > max_age_s:
            return None
        return int(self.values[i])


def read_counts(bag_path: str | os.PathLike[str], *, topic: str) -> TimedCounts:
    """Every ``std_msgs/Int32`` message on ``topic`` of a bag (an explorer's frontier count), by
    recording time. Raises :class:`BagError` naming the file when the topic is absent (the
    message lists the topics there), carries another type, or a message cannot be decoded."""
    path = Path(bag_path)
    topics = bag_topics(path)
    if topic not in topics:
        raise BagError(f"{path}: no topic {topic!r}; topics in the bag: {_topic_list(topics)}")
    if topics[topic] != INT32_TYPE:
        raise BagError(f"{path}: topic {topic!r} carries {topics[topic]}, not {INT32_TYPE}")
    bag = _OpenBag(path)
    times: list[float] = []
    values: list[int] = []
    try:
        reader = bag.reader
        conns = [c for c in reader.connections if c.topic == topic]
        try:
            for index, (conn, bag_time_ns, raw) in enumerate(reader.messages(connections=conns)):
                try:
                    msg: Any = reader.deserialize(raw, conn.msgtype)
                    values.append(int(msg.data))
                except Exception as exc:  # noqa: BLE001 - rosbags' decoding errors vary by format
                    raise BagError(f"{path}: {topic} message {index} (bag time {bag_time_ns * 1e-9:.3f} s): "
                                   f"cannot decode: {exc}") from None
                times.append(bag_time_ns * 1e-9)
        except BagError:
            raise
        except Exception as exc:  # noqa: BLE001 - a damaged chunk or index
            raise BagError(f"{path}: {topic} messages from {len(times)} on: cannot read the bag: {exc}") from None
    finally:
        bag.close()
    t = np.asarray(times, np.float64)
    order = np.argsort(t, kind="stable")
    return TimedCounts(topic, t[order], np.asarray(values, np.int64)[order])


# --------------------------------------------------------------------------- writing
def write_occupancy_grid_bag(
    path: str | os.PathLike[str],
    maps: Iterable[TimedMap],
    *,
    topic: str = "/map",
    version: Literal[1, 2] = 2,
    storage: Literal["sqlite3", "mcap"] = "sqlite3",
    frame_id: str = "map",
    counts: Mapping[str, Iterable[tuple[float, int]]] | None = None,
) -> Path:
    """Write ``maps`` as ``nav_msgs/OccupancyGrid`` messages on ``topic`` to a new bag.

    ``counts``: more topics of ``std_msgs/Int32`` messages, ``{topic: [(recording time s,
    value), ...]}`` (an explorer's frontier count), written in time order among the maps.

    ``version=1`` writes a ROS 1 ``.bag`` file (``path`` must end in ``.bag``);
    ``version=2`` a ROS 2 bag directory with ``storage`` ``"sqlite3"`` or ``"mcap"``.
    Each message's header stamp and recording time are its map's ``stamp_s``.
    The bag is written beside ``path`` and moved into place when complete, so a
    failed write leaves nothing behind. Raises :class:`BagError` if ``path`` exists.
    """
    from rosbags.rosbag1 import Writer as Writer1
    from rosbags.rosbag2 import StoragePlugin
    from rosbags.rosbag2 import Writer as Writer2
    from rosbags.typesys import Stores, get_typestore

    target = Path(path)
    if version not in (1, 2):
        raise BagError(f"{target}: version must be 1 (ROS 1) or 2 (ROS 2), got {version!r}")
    if version == 1 and target.suffix.lower() != ".bag":
        raise BagError(f"{target}: a ROS 1 bag file name must end in .bag")
    if version == 2 and storage not in ROS2_STORAGES:
        raise BagError(f"{target}: storage must be one of {', '.join(ROS2_STORAGES)}, got {storage!r}")
    if not topic.startswith("/"):
        raise BagError(f"{target}: topic must start with '/', got {topic!r}")
    if target.exists():
        raise BagError(f"{target}: already exists, not overwriting")
    extra = _count_messages(target, counts or {}, map_topic=topic)
    target.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent))
    tmp = staging / target.name
    try:
        count = 0
        if version == 1:
            ts = get_typestore(Stores.ROS1_NOETIC)
            with Writer1(tmp) as w1:
                conn = w1.add_connection(topic, OCCUPANCY_GRID_TYPE, typestore=ts)
                int_conns = {t: w1.add_connection(t, INT32_TYPE, typestore=ts) for t in sorted({e[1] for e in extra})}
                for m in _merged(maps, extra, w1, int_conns, lambda v: ts.serialize_ros1(_int32(ts, v), INT32_TYPE)):
                    msg = msg_from_grid(_timed(m).grid, stamp_s=m.stamp_s, frame_id=frame_id, typestore=ts)
                    w1.write(conn, _ns(m.stamp_s), ts.serialize_ros1(msg, OCCUPANCY_GRID_TYPE))
                    count += 1
        else:
            ts = get_typestore(Stores.ROS2_HUMBLE)
            plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
            with Writer2(tmp, version=ROS2_BAG_VERSION, storage_plugin=plugin) as w2:
                conn = w2.add_connection(topic, OCCUPANCY_GRID_TYPE, typestore=ts)
                int_conns = {t: w2.add_connection(t, INT32_TYPE, typestore=ts) for t in sorted({e[1] for e in extra})}
                for m in _merged(maps, extra, w2, int_conns, lambda v: ts.serialize_cdr(_int32(ts, v), INT32_TYPE)):
                    msg = msg_from_grid(_timed(m).grid, stamp_s=m.stamp_s, frame_id=frame_id, typestore=ts)
                    w2.write(conn, _ns(m.stamp_s), ts.serialize_cdr(msg, OCCUPANCY_GRID_TYPE))
                    count += 1
        if count == 0:
            raise BagError(f"{target}: no maps to write")
        os.replace(tmp, target)
    except GridError as exc:
        raise BagError(f"{target}: {exc}") from None
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return target


def _count_messages(target: Path, counts: Mapping[str, Iterable[tuple[float, int]]], *,
                    map_topic: str) -> list[tuple[float, str, int]]:
    """``(time s, topic, value)`` of every count message, in time order (checked)."""
    out: list[tuple[float, str, int]] = []
    for t, series in counts.items():
        if not isinstance(t, str) or not t.startswith("/") or t == map_topic:
            raise BagError(f"{target}: count topic must start with '/' and differ from the map topic, got {t!r}")
        for item in series:
            try:
                time_s, value = float(item[0]), int(item[1])
            except (TypeError, ValueError, IndexError):
                raise BagError(f"{target}: {t}: expected (time s, integer) pairs, got {item!r}") from None
            if not math.isfinite(time_s) or time_s < 0.0 or not -(2**31) <= value < 2**31:
                raise BagError(f"{target}: {t}: time {item[0]!r} must be finite and >= 0, value an int32")
            out.append((time_s, t, value))
    return sorted(out, key=lambda e: e[0])


def _int32(ts: Typestore, value: int) -> Any:
    return ts.types[INT32_TYPE](data=np.int32(value))


def _merged(maps: Iterable[TimedMap], extra: list[tuple[float, str, int]], writer: Any, conns: dict[str, Any],
            serialize: Callable[[int], Any]) -> Iterator[TimedMap]:
    """The maps, after writing every count message due before each of them (and the rest at the end)."""
    k = 0
    for m in maps:
        while k < len(extra) and extra[k][0] <= _timed(m).stamp_s:
            writer.write(conns[extra[k][1]], _ns(extra[k][0]), serialize(extra[k][2]))
            k += 1
        yield m
    for time_s, t, value in extra[k:]:
        writer.write(conns[t], _ns(time_s), serialize(value))


def _timed(m: Any) -> TimedMap:
    if not isinstance(m, TimedMap):
        raise GridError(f"maps: expected TimedMap items, got {type(m).__name__}")
    return m


def _ns(stamp_s: float) -> int:
    sec, nsec = _split_stamp(stamp_s)
    return sec * 1_000_000_000 + nsec
