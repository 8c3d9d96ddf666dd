"""The ROS 2 node end to end with real rclpy: ``python -m mapcomplete.ros2`` in a subprocess,
real ``nav_msgs/OccupancyGrid`` maps published on ``/map`` from this process, and what the node
publishes (``~/p_explored``, ``~/completeness``, ``~/stop``, ``~/status``, ``~/saliency`` and
explore_lite's ``explore/resume``).

Each test runs on its own ``ROS_DOMAIN_ID`` (from the xdist worker and a counter), discovery
limited to this host, so parallel workers do not hear each other.
"""

from __future__ import annotations

import itertools
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from blocked_imports import prelude

rclpy = pytest.importorskip("rclpy")
from nav_msgs.msg import OccupancyGrid as OccupancyGridMsg  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import Image  # noqa: E402
from std_msgs.msg import Bool, Float32, Int32, String  # noqa: E402

from mapcomplete.ros2 import make_criterion  # noqa: E402
from mapcomplete.stopping import DEFAULT_ONLINE_CRITERION  # noqa: E402

_COUNTER = itertools.count()
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
VOLATILE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
START_TIMEOUT_S = 25.0


def _domain_id() -> int:
    """A domain of its own for each test: 10 per xdist worker (gw0 -> 120.., gw1 -> 130..)."""
    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
    index = int(worker[2:]) if worker[2:].isdigit() else 0
    return 120 + 10 * (index % 10) + next(_COUNTER) % 10


def _room_msg(size: int, *, stamp_s: float, resolution_m: float = 0.05) -> Any:
    """A closed square room of ``size`` x ``size`` cells: walls (100) around free cells (0)."""
    data = np.zeros((size, size), np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = 100
    msg = OccupancyGridMsg()
    msg.header.frame_id = "map"
    msg.header.stamp.sec = int(stamp_s)
    msg.header.stamp.nanosec = int(round((stamp_s - int(stamp_s)) * 1e9))
    msg.info.resolution = resolution_m
    msg.info.width = size
    msg.info.height = size
    msg.info.origin.orientation.w = 1.0
    msg.data = data.ravel().tolist()
    return msg


class Ros:
    """This process's side: a context on the test's domain, a node, subscriptions that collect."""

    def __init__(self, domain_id: int) -> None:
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node("mapcomplete_test", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.got: dict[str, list[Any]] = {}

    def listen(self, msg_type: Any, topic: str, qos: QoSProfile = VOLATILE) -> None:
        self.got[topic] = []
        self.node.create_subscription(msg_type, topic, self.got[topic].append, qos)

    def spin_until(self, done: Callable[[], bool], timeout_s: float, proc: subprocess.Popen[str]) -> bool:
        t_end = time.monotonic() + timeout_s
        while time.monotonic() < t_end:
            if done():
                return True
            if proc.poll() is not None:
                return done()
            self.executor.spin_once(timeout_sec=0.05)
        return done()

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


@pytest.fixture
def ros_env(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[tuple[Ros, dict[str, str]]]:
    domain = _domain_id()
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
           "ROS_LOCALHOST_ONLY": "1", "ROS_LOG_DIR": str(tmp_path / "roslog"), "PYTHONUNBUFFERED": "1"}
    for key in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_LOCALHOST_ONLY", "ROS_LOG_DIR"):
        monkeypatch.setenv(key, env[key])
    ros = Ros(domain)
    try:
        yield ros, env
    finally:
        ros.close()


def _start_node(env: dict[str, str], *params: str, without_torch: bool = False,
                before: str = "") -> subprocess.Popen[str]:
    """``python -m mapcomplete.ros2 --ros-args -p ...``; ``without_torch``: with the train extra
    (torch, timm, onnx) made unimportable, as in the light install; ``before``: Python code run in
    the node's process before the node's module."""
    args = [sys.executable, "-m", "mapcomplete.ros2", "--ros-args"]
    if without_torch or before:
        code = (prelude(("torch", "torchvision", "timm", "onnx")) if without_torch else "") + before + (
            "import runpy\nrunpy.run_module('mapcomplete.ros2', run_name='__main__', alter_sys=True)\n")
        args = [sys.executable, "-c", code, "--ros-args"]
    for p in params:
        args += ["-p", p]
    return subprocess.Popen(args, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _stop_node(proc: subprocess.Popen[str], sig: int = signal.SIGINT) -> tuple[int, str]:
    if proc.poll() is None:
        proc.send_signal(sig)
    try:
        out, _ = proc.communicate(timeout=15)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
        pytest.fail(f"the node did not exit within 15 s of signal {sig}:\n{out}")
    return proc.returncode, out


def _publish_map(ros: Ros, msg: Any) -> Any:
    """Publish ``msg`` on /map as map_server and slam_toolbox do (reliable, transient local)."""
    pub = ros.node.create_publisher(OccupancyGridMsg, "/map", LATCHED)
    pub.publish(msg)
    return pub


def test_node_stops_and_pauses_explore_lite(ros_env: tuple[Ros, dict[str, str]]) -> None:
    """A complete 5 m x 5 m room and ``cnn`` at theta 0.001: the criterion fires on the first map;
    the node says so on every topic and publishes ``false`` on ``explore/resume`` once. The node
    runs without torch (the light install): its saliency image is CAM from the ONNX model."""
    ros, env = ros_env
    for topic, kind, qos in (("/mapcomplete/p_explored", Float32, VOLATILE),
                             ("/mapcomplete/completeness", Float32, VOLATILE),
                             ("/mapcomplete/area_fraction", Float32, VOLATILE),
                             ("/mapcomplete/explored", Bool, VOLATILE),
                             ("/mapcomplete/stop", Bool, LATCHED),
                             ("/mapcomplete/status", String, VOLATILE),
                             ("/mapcomplete/saliency", Image, VOLATILE),
                             ("/explore/resume", Bool, VOLATILE)):  # as m-explore-ros2 subscribes
        ros.listen(kind, topic, qos)
    _publish_map(ros, _room_msg(100, stamp_s=100.0))  # published before the node starts: latched
    proc = _start_node(env, "criterion:=cnn", "threshold:=0.001", "rate_hz:=20.0", "publish_resume:=true",
                       without_torch=True)
    try:
        got = ros.got
        ok = ros.spin_until(lambda: all(got[t] for t in got), START_TIMEOUT_S, proc)
        assert ok, f"missing: {[t for t in got if not got[t]]}; node output:\n{_stop_node(proc)[1]}"
        p = got["/mapcomplete/p_explored"][0].data
        area = got["/mapcomplete/completeness"][0].data
        assert 0.0 <= p <= 1.0 and 0.0 <= area <= 1.0
        assert got["/mapcomplete/area_fraction"][0].data == pytest.approx(area)
        assert got["/mapcomplete/explored"][0].data is True
        assert got["/mapcomplete/stop"][-1].data is True
        status = json.loads(got["/mapcomplete/status"][0].data)
        assert status["stop"] is True and status["criterion"] == "cnn(theta=0.001)"
        assert status["p_explored"] == pytest.approx(p, abs=1e-6)
        assert status["area_fraction"] == pytest.approx(area, abs=1e-6)
        assert status["stamp_s"] == pytest.approx(100.0) and status["judgeable"] is True
        assert status["known_m2"] == pytest.approx(25.0)
        for key in ("p_calibrated", "known_free_m2", "estimated_total_free_m2", "remaining_free_m2",
                    "remaining_free_m2_low", "remaining_free_m2_high", "coverage_rate_m2_s", "eta_s"):
            assert key in status
        assert [m.data for m in got["/explore/resume"]] == [False]
        image = got["/mapcomplete/saliency"][0]
        assert (image.height, image.width, image.encoding) == (100, 100, "rgb8")
        assert len(image.data) == 100 * 100 * 3 and image.header.stamp.sec == 100

        # a second, newer map: evaluated again; stop stays latched, explore/resume is not repeated
        _publish_map(ros, _room_msg(100, stamp_s=101.0))
        assert ros.spin_until(lambda: len(got["/mapcomplete/status"]) >= 2, 10.0, proc)
        assert json.loads(got["/mapcomplete/status"][-1].data)["stamp_s"] == pytest.approx(101.0)
        ros.spin_until(lambda: False, 0.3, proc)
        assert [m.data for m in got["/explore/resume"]] == [False]
    finally:
        rc, out = _stop_node(proc, signal.SIGINT)
    assert rc == 0, out
    assert "Traceback" not in out, out


def test_node_default_criterion_does_not_stop_on_a_tiny_map(ros_env: tuple[Ros, dict[str, str]]) -> None:
    """The default online criterion on a 1 m² map (below min_known_m2: not judged) does not fire:
    ``~/stop`` false, nothing on ``explore/resume``; SIGTERM ends the node cleanly too."""
    ros, env = ros_env
    for topic, kind, qos in (("/mapcomplete/p_explored", Float32, VOLATILE),
                             ("/mapcomplete/stop", Bool, LATCHED),
                             ("/mapcomplete/status", String, VOLATILE),
                             ("/explore/resume", Bool, VOLATILE)):
        ros.listen(kind, topic, qos)
    proc = _start_node(env, "rate_hz:=20.0", "publish_resume:=true", "saliency:=false")
    got = ros.got
    try:
        # a volatile listener needs the node to be up before it publishes: wait for the match
        pub = _publish_map(ros, _room_msg(20, stamp_s=5.0))
        assert ros.spin_until(lambda: pub.get_subscription_count() > 0, START_TIMEOUT_S, proc)
        ok = ros.spin_until(lambda: bool(got["/mapcomplete/status"] and got["/mapcomplete/stop"]), 10.0, proc)
        assert ok, _stop_node(proc)[1]
        status = json.loads(got["/mapcomplete/status"][0].data)
        assert status["criterion"] == make_criterion(DEFAULT_ONLINE_CRITERION).label
        assert status["judgeable"] is False and status["stop"] is False and status["explored"] is False
        assert [m.data for m in got["/mapcomplete/stop"]] == [False]
        ros.spin_until(lambda: False, 0.5, proc)
        assert got["/explore/resume"] == []
    finally:
        rc, out = _stop_node(proc, signal.SIGTERM)
    assert rc == 0, out


def test_node_explorer_frontier_count_feeds_the_criterion(ros_env: tuple[Ros, dict[str, str]]) -> None:
    """``frontiers:source=explorer`` in a composite, with the explorer's count on an Int32 topic: a
    closed 1 m² room is no stop while no count came (the model cannot judge so small a map) or
    while the explorer reports frontiers; it stops once the explorer reports 0, and ``~/status``
    says which count it saw."""
    ros, env = ros_env
    ros.listen(String, "/mapcomplete/status", VOLATILE)
    ros.listen(Bool, "/explore/resume", VOLATILE)
    spec = DEFAULT_ONLINE_CRITERION  # the default carries the explorer's end
    assert spec.endswith("|frontiers:source=explorer")
    proc = _start_node(env, f"criterion:={spec}", "rate_hz:=20.0", "publish_resume:=true", "saliency:=false",
                       "frontier_count_topic:=/explore/frontier_count")
    got = ros.got
    count_pub = ros.node.create_publisher(Int32, "/explore/frontier_count", VOLATILE)
    try:
        pub = _publish_map(ros, _room_msg(20, stamp_s=5.0))
        assert ros.spin_until(lambda: pub.get_subscription_count() > 0, START_TIMEOUT_S, proc)
        assert ros.spin_until(lambda: bool(got["/mapcomplete/status"]), 10.0, proc), _stop_node(proc)[1]
        first = json.loads(got["/mapcomplete/status"][0].data)
        assert (first["n_frontiers"], first["stop"], first["judgeable"]) == (None, False, False)
        assert first["criterion"] == make_criterion(spec).label
        assert ros.spin_until(lambda: count_pub.get_subscription_count() > 0, 10.0, proc)

        def statuses() -> list[dict[str, Any]]:
            return [json.loads(m.data) for m in got["/mapcomplete/status"]]

        def judged_with(count: int) -> bool:
            return any(x["n_frontiers"] == count for x in statuses())

        stamp = 6.0
        for count in (3, 0):
            # the count and the map travel on separate topics, and a volatile topic's first message can
            # be lost while discovery settles: send the count with every map (an explorer publishes it
            # periodically too) until a map is judged with it
            for _ in range(40):
                count_pub.publish(Int32(data=count))
                pub.publish(_room_msg(20, stamp_s=stamp))
                stamp += 1.0
                if ros.spin_until(lambda c=count: judged_with(c), 0.25, proc):
                    break
            assert judged_with(count), _stop_node(proc)[1]
        seen = statuses()
        assert all(x["stop"] is False for x in seen if x["n_frontiers"] != 0)  # no count, or 3: no stop
        assert [x["stop"] for x in seen if x["n_frontiers"] == 0][0] is True
        assert ros.spin_until(lambda: bool(got["/explore/resume"]), 5.0, proc)
        assert [m.data for m in got["/explore/resume"]] == [False]
    finally:
        rc, out = _stop_node(proc, signal.SIGTERM)
    assert rc == 0, out
    assert "Traceback" not in out, out


def test_node_bad_parameter_is_one_error_line(ros_env: tuple[Ros, dict[str, str]]) -> None:
    _, env = ros_env
    proc = _start_node(env, "criterion:=oracle")
    out, _ = proc.communicate(timeout=60)
    rc = proc.returncode
    assert rc == 2, out
    errors = [line for line in out.splitlines() if line.startswith("error:")]
    assert errors == ["error: parameter criterion: criterion 'oracle' needs the ground truth, which a "
                      "recording does not have"], out
    assert "Traceback" not in out


def _start_node_with_spin(env: dict[str, str], spin_code: str) -> subprocess.Popen[str]:
    """The node with ``rclpy.spin`` replaced by ``spin_code`` (a function body of ``node``)."""
    return _start_node(env, "saliency:=false", before=("import rclpy\n"
                                                       f"def _spin(node, *args, **kwargs):\n{spin_code}\n"
                                                       "rclpy.spin = _spin\n"))


def test_node_context_shut_down_under_the_executor_is_a_clean_end(ros_env: tuple[Ros, dict[str, str]]) -> None:
    """rclpy's signal handler shuts the context down asynchronously; an executor building its wait
    set at that moment raises RCLError ("the given context is not valid"). The race is made
    certain here: a spin that shuts the context down and raises what the executor raises. With
    the context down that is the node's normal end (exit 0, no traceback); the same error with
    the context still up is a failure (a traceback, a non-zero exit)."""
    _, env = ros_env
    raise_it = "    raise RuntimeError('failed to initialize wait set: the given context is not valid')"
    proc = _start_node_with_spin(env, "    rclpy.shutdown()\n" + raise_it)
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 0, out
    assert "Traceback" not in out, out
    proc = _start_node_with_spin(env, raise_it)
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode != 0, out
    assert "failed to initialize wait set" in out, out
