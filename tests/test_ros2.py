"""The ROS 2 node's logic without rclpy: settings, message evaluation, rate, stop rule, images."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from blocked_imports import run_without
from mapcomplete.errors import ConfigError, GridError
from mapcomplete.grid import Cell, OccupancyGrid, Pose2D
from mapcomplete.mapio.rosbag import TimedMap, write_occupancy_grid_bag
from mapcomplete.ros2 import (
    CompletenessNode,
    CompletenessSample,
    NodeSettings,
    RateGate,
    Ros2UnavailableError,
    StopMonitor,
    evaluate_map_msg,
    image_fields,
    make_criterion,
    saliency_image,
)
from mapcomplete.ros2.node import completeness_json
from mapcomplete.stopping import DEFAULT_ONLINE_CRITERION

U, F, O = int(Cell.UNKNOWN), int(Cell.FREE), int(Cell.OCCUPIED)
HAVE_RCLPY = importlib.util.find_spec("rclpy") is not None


def _sample(stamp_s: float, p: float, area: float | None = 0.5) -> CompletenessSample:
    return CompletenessSample(stamp_s=stamp_s, p_explored=p, area_fraction=area, explored=p >= 0.5,
                              threshold=0.5, known_m2=1.0, latency_ms=1.0, source="test")


GRID = OccupancyGrid(np.array([[F, O], [U, F]], np.uint8), 0.05)


# ------------------------------------------------------------------ without rclpy
@pytest.mark.skipif(HAVE_RCLPY, reason="rclpy is installed here")
def test_missing_rclpy_is_a_clear_error() -> None:
    with pytest.raises(Ros2UnavailableError, match="rclpy not found: source your ROS 2 setup.bash"):
        CompletenessNode()
    proc = subprocess.run([sys.executable, "-m", "mapcomplete.ros2"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert proc.stderr.strip().startswith("error: rclpy not found: source your ROS 2 setup.bash")


def test_missing_rclpy_is_a_clear_error_with_rclpy_blocked() -> None:
    """The same where rclpy is installed (CI): made unimportable in a subprocess."""
    code = ("import sys\n"
            "from mapcomplete.ros2 import CompletenessNode, Ros2UnavailableError\n"
            "try:\n    CompletenessNode()\nexcept Ros2UnavailableError as exc:\n    print('raised:', exc)\n"
            "from mapcomplete.ros2.node import main\nsys.exit(main([]))\n")
    proc = run_without(("rclpy",), code, timeout_s=60)
    assert proc.returncode == 2, proc.stderr
    assert proc.stdout.startswith("raised: rclpy not found: source your ROS 2 setup.bash")
    assert proc.stderr.strip().startswith("error: rclpy not found: source your ROS 2 setup.bash")


def test_importing_the_package_needs_neither_rclpy_nor_torch() -> None:
    code = ("import sys, mapcomplete.ros2; "
            "print(sorted(m for m in ('rclpy', 'torch') if m in sys.modules))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"


# ------------------------------------------------------------------ settings
def test_node_settings_defaults_and_errors() -> None:
    s = NodeSettings({})
    assert (s.model_path, s.threshold, s.rate_hz, s.map_topic, s.criterion) == ("", 0.5, 1.0, "/map",
                                                                                DEFAULT_ONLINE_CRITERION)
    assert (s.occupied_pct, s.free_pct, s.saliency, s.saliency_encoding) == (65, 25, True, "rgb8")
    assert NodeSettings({"threshold": 0.8, "rate_hz": 0.2}).threshold == 0.8
    # map_server / slam_toolbox latch /map; explore_lite is not told anything unless asked
    assert (s.map_durability, s.publish_resume, s.resume_topic) == ("transient_local", False, "explore/resume")
    assert NodeSettings({"publish_resume": True, "resume_topic": "/robot1/explore/resume"}).publish_resume
    assert (s.frontier_count_topic, s.frontier_count_max_age_s) == ("", 30.0)  # no explorer count by default
    assert NodeSettings({"frontier_count_topic": " explore/frontier_count "}).frontier_count_topic == \
        "explore/frontier_count"
    for bad, msg in (
        ({"frontier_count_max_age_s": 0.0}, "parameter frontier_count_max_age_s: expected seconds > 0"),
        ({"frontier_count_max_age_s": "old"}, "parameter frontier_count_max_age_s: expected a number"),
        ({"threshold": 0.0}, "threshold"),
        ({"rate_hz": 0}, "rate_hz"),
        ({"map_durability": "latched"}, "map_durability"),
        ({"criterion": "oracle"}, "ground truth"),
        ({"criterion": "nope"}, "unknown stopping criterion 'nope'"),
        ({"free_pct": 70}, "free_pct"),
        ({"saliency_encoding": "bgr8"}, "saliency_encoding"),
        ({"rate": 1.0}, "unknown node parameter"),
        ({"rate_hz": "fast"}, "parameter rate_hz: expected a number"),
        ({"occupied_pct": 65.5}, "parameter occupied_pct: expected an integer"),
        ({"publish_resume": "yes"}, "parameter publish_resume: expected true or false"),
        ({"saliency": 1}, "parameter saliency: expected true or false"),
        ({"resume_topic": " "}, "parameter resume_topic: expected a topic name"),
    ):
        with pytest.raises(ConfigError, match=msg):
            NodeSettings(bad)


# ------------------------------------------------------------------ rate and stop rule
def test_rate_gate() -> None:
    gate = RateGate(60.0)
    assert [gate.due(t) for t in (0.0, 30.0, 60.0, 100.0, 120.5, 180.4)] == [True, False, True, False, True, False]
    every = RateGate(None)
    assert all(every.due(t) for t in (5.0, 5.0, 6.0))
    with pytest.raises(ConfigError, match="every_s"):
        RateGate(0.0)


def test_stop_monitor_consecutive_rule() -> None:
    mon = StopMonitor(make_criterion("cnn-conservative:k=2:theta=0.8"))
    answers = [mon.observe(_sample(100.0 + 10 * i, p), GRID) for i, p in enumerate((0.9, 0.2, 0.85, 0.95, 0.1))]
    assert answers == [False, False, False, True, True]  # latched after the stop
    assert mon.stop_index == 3 and mon.stop_sample is not None and mon.stop_sample.stamp_s == 130.0
    with pytest.raises(ConfigError, match="before the first map"):
        mon.observe(_sample(50.0, 0.5), GRID)


def test_make_criterion() -> None:
    assert make_criterion("cnn", threshold=0.8).label == "cnn(theta=0.8)"
    assert make_criterion("cnn").label == "cnn(theta=0.5)"
    assert make_criterion("cnn:theta=0.7", threshold=0.8).label == "cnn(theta=0.7)"  # explicit wins
    assert make_criterion("frontiers", threshold=0.8).name == "frontiers"
    with pytest.raises(ConfigError, match="ground truth"):
        make_criterion("oracle")


def test_area_less_samples_reach_criteria_as_none() -> None:
    mon = StopMonitor(make_criterion("cnn"))
    assert mon.observe(_sample(0.0, 0.7, area=None), GRID) is True


# ------------------------------------------------------------------ images
def test_saliency_image_mono8_and_rgb8() -> None:
    heat = np.array([[0.0, 1.0], [0.5, 0.0]])
    # Top image row is the grid's last row (largest y).
    np.testing.assert_array_equal(saliency_image(GRID, heat, encoding="mono8"), [[128, 0], [0, 255]])
    rgb = saliency_image(GRID, heat, encoding="rgb8")
    assert rgb.shape == (2, 2, 3) and rgb.dtype == np.uint8
    # grid row 1: unknown (205) at heat 0.5 -> (230, 102, 102); free (254) at heat 0
    np.testing.assert_array_equal(rgb[0], [[230, 102, 102], [254, 254, 254]])
    # grid row 0: free (254) at heat 0; obstacle (0) at heat 1 -> pure red
    np.testing.assert_array_equal(rgb[1], [[254, 254, 254], [255, 0, 0]])
    with pytest.raises(GridError, match="expected shape"):
        saliency_image(GRID, np.zeros((3, 2)))
    with pytest.raises(ConfigError, match="encoding"):
        saliency_image(GRID, heat, encoding="bgr8")


def test_image_fields() -> None:
    px = saliency_image(GRID, np.zeros((2, 2)), encoding="rgb8")
    f = image_fields(px, encoding="rgb8")
    assert (f["height"], f["width"], f["step"], f["is_bigendian"], f["encoding"]) == (2, 2, 6, 0, "rgb8")
    assert f["data"] == px.tobytes() and len(f["data"]) == 12
    # The fields build a real sensor_msgs/Image.
    image = get_typestore(Stores.ROS2_HUMBLE).types["sensor_msgs/msg/Image"]
    ts = get_typestore(Stores.ROS2_HUMBLE)
    hdr = ts.types["std_msgs/msg/Header"](stamp=ts.types["builtin_interfaces/msg/Time"](sec=1, nanosec=0),
                                          frame_id="map")
    msg = image(header=hdr, **{**f, "data": np.frombuffer(f["data"], np.uint8)})
    back = ts.deserialize_cdr(ts.serialize_cdr(msg, "sensor_msgs/msg/Image"), "sensor_msgs/msg/Image")
    assert bytes(back.data) == f["data"]
    with pytest.raises(GridError, match="does not fit"):
        image_fields(px, encoding="mono8")


# ------------------------------------------------------------------ with a tiny model
@pytest.fixture(scope="module")
def estimator(tmp_path_factory: pytest.TempPathFactory):
    torch = pytest.importorskip("torch")
    from mapcomplete.model.checkpoint import save_checkpoint
    from mapcomplete.model.infer import CompletenessEstimator
    from mapcomplete.model.nets import create_model

    torch.manual_seed(1)
    d = tmp_path_factory.mktemp("model")
    save_checkpoint(d / "model.pt", create_model("tiny", task="two-head", image_size=32))
    return CompletenessEstimator.load(d, threshold=0.5)


def test_callback_logic_on_bag_messages(tmp_path: Path, estimator) -> None:
    """What the node does per map, on messages rosbags deserialised from a real bag."""
    cells = np.zeros((12, 10), np.uint8)
    cells[2:10, 2:8] = F
    cells[1, 1:9] = O
    grid = OccupancyGrid(cells, 0.05, Pose2D(2.0, -1.0, 0.25))
    bag = write_occupancy_grid_bag(tmp_path / "b", [TimedMap(7.5, grid)], version=2, storage="mcap")
    with AnyReader([bag]) as reader:
        (conn, _, raw), = list(reader.messages())
        msg = reader.deserialize(raw, conn.msgtype)
    got_grid, sample = evaluate_map_msg(estimator, msg, source="/map")
    np.testing.assert_array_equal(got_grid.cells, cells)
    assert got_grid.origin.yaw == pytest.approx(0.25)
    want = estimator.predict(grid)
    assert sample.stamp_s == 7.5 and sample.source == "/map"
    assert sample.p_explored == pytest.approx(want.p_explored, abs=1e-6)
    assert sample.area_fraction == pytest.approx(want.area_fraction, abs=1e-6)
    assert sample.explored == want.explored and sample.threshold == 0.5
    assert sample.known_m2 == pytest.approx((48 + 8) * 0.0025)
    payload = json.loads(completeness_json(sample, stop=False, criterion="cnn(theta=0.5)"))
    assert payload["p_explored"] == pytest.approx(sample.p_explored) and payload["stop"] is False
    # The saliency image the node publishes for this map.
    from mapcomplete.model.saliency import saliency_heat

    heat = saliency_heat(estimator, got_grid)[0]
    px = saliency_image(got_grid, heat, encoding="rgb8")
    assert px.shape == (12, 10, 3)
    np.testing.assert_array_equal(px[-2, 1:9], np.zeros((8, 3), np.uint8))  # grid row 1 walls stay black
