"""The ROS 2 node: subscribe to ``/map``, publish how complete the map is.

rclpy is imported when a :class:`CompletenessNode` is made, not when this module
is imported; without it a :class:`~mapcomplete.ros2.core.Ros2UnavailableError`
says to source the ROS 2 set-up. Run it with ``python -m mapcomplete.ros2``
(see ``docs/ros.md``).

Parameters (``--ros-args -p NAME:=VALUE``):

=====================  ==========  ==========================================================
``model_path``         ``""``      model file or directory; empty: the shipped model
``threshold``          ``0.5``     theta: ``explored`` is ``p_explored >= threshold``
``rate_hz``            ``1.0``     evaluations per second at most (the newest map each time)
``map_topic``          ``/map``    ``nav_msgs/OccupancyGrid`` input
``map_durability``     t. local    ``transient_local`` (map_server, slam_toolbox: latched maps)
                                   or ``volatile`` (publishers that offer only volatile)
``criterion``          (default)   stopping criterion spec (default: ``DEFAULT_ONLINE_CRITERION``
                                   of :mod:`mapcomplete.stopping`), e.g. ``cnn``
``occupied_pct``       ``65``      map values >= this are obstacles
``free_pct``           ``25``      map values 0..this are free
``saliency``           ``true``    publish the saliency image (only while someone listens)
``saliency_encoding``  ``rgb8``    ``rgb8`` (heat over the map) or ``mono8`` (heat only)
``publish_resume``     ``false``   publish ``false`` on ``resume_topic`` when the criterion fires
``resume_topic``       see right   ``explore/resume`` (m-explore-ros2's pause / resume topic)
=====================  ==========  ==========================================================

``frontier_count_topic`` (default ``""``: none): a ``std_msgs/Int32`` topic on which the explorer
publishes its number of reachable frontiers; the latest count, when it is at most
``frontier_count_max_age_s`` (``30.0``, node clock) old, is the criterion's ``n_frontiers``, which
``frontiers`` stops on (``frontiers:source=explorer`` only on it: without a count it never fires).

Published topics (relative to the node, default ``/mapcomplete/...``):
``~/p_explored``, ``~/completeness`` (Â) and ``~/area_fraction`` (the same Â, replay's
name) (``std_msgs/Float32``), ``~/explored`` and ``~/stop`` (``std_msgs/Bool``; ``stop``
latches once the criterion says stop), ``~/status`` (``std_msgs/String``, one JSON object
with every figure: p_explored, p_calibrated, Â, how much is left -- ``estimated_total_free_m2``,
``remaining_free_m2`` and its interval, ``coverage_rate_m2_s``, ``eta_s`` -- and the stop),
``~/saliency`` (``sensor_msgs/Image``) and, with ``publish_resume``, ``false`` on
``resume_topic`` (``std_msgs/Bool``) once, when the criterion first says stop: explore_lite
(m-explore-ros2) then stops sending goals.
"""

from __future__ import annotations

import array
import json
import math
from typing import Any

from mapcomplete.errors import ConfigError, GridError, MapCompleteError
from mapcomplete.grid import OccupancyGrid
from mapcomplete.ros2.core import (
    DEFAULT_FRONTIER_COUNT_MAX_AGE_S,
    IMAGE_ENCODINGS,
    CompletenessSample,
    EstimatorLike,
    StopMonitor,
    evaluate_map_msg,
    image_fields,
    make_criterion,
    require_rclpy,
    saliency_image,
)
from mapcomplete.stopping import DEFAULT_ONLINE_CRITERION

__all__ = ["CompletenessNode", "DEFAULT_PARAMETERS", "NodeSettings"]

#: The node's parameters and their defaults.
DEFAULT_PARAMETERS: dict[str, Any] = {
    "model_path": "",
    "threshold": 0.5,
    "rate_hz": 1.0,
    "map_topic": "/map",
    "map_durability": "transient_local",
    "criterion": DEFAULT_ONLINE_CRITERION,
    "occupied_pct": 65,
    "free_pct": 25,
    "saliency": True,
    "saliency_encoding": "rgb8",
    "publish_resume": False,
    "resume_topic": "explore/resume",
    "frontier_count_topic": "",
    "frontier_count_max_age_s": DEFAULT_FRONTIER_COUNT_MAX_AGE_S,
}


#: Parameters every rclpy node has (not typos of ours).
_ROS_OWN_PARAMETERS = frozenset({"use_sim_time", "start_type_description_service", "start_parameter_services"})


def _number(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(f"parameter {name}: expected a number, got {value!r}")
    return float(value)


def _boolean(name: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise ConfigError(f"parameter {name}: expected true or false, got {value!r}")
    return value


def _integer(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(f"parameter {name}: expected an integer, got {value!r}")
    return value


class NodeSettings:
    """The node's parameters, checked (pure Python: tested without rclpy)."""

    def __init__(self, values: dict[str, Any]) -> None:
        unknown = sorted(set(values) - set(DEFAULT_PARAMETERS))
        if unknown:
            raise ConfigError(f"unknown node parameter(s) {', '.join(unknown)}; valid: {', '.join(DEFAULT_PARAMETERS)}")
        v = {**DEFAULT_PARAMETERS, **values}
        self.model_path = str(v["model_path"])
        self.threshold = _number("threshold", v["threshold"])
        if not 0.0 < self.threshold <= 1.0:
            raise ConfigError(f"parameter threshold: expected a value in (0, 1], got {v['threshold']!r}")
        self.rate_hz = _number("rate_hz", v["rate_hz"])
        if not self.rate_hz > 0.0:
            raise ConfigError(f"parameter rate_hz: expected a rate > 0 Hz, got {v['rate_hz']!r}")
        self.map_topic = str(v["map_topic"])
        self.map_durability = str(v["map_durability"])
        if self.map_durability not in ("volatile", "transient_local"):
            raise ConfigError(
                f"parameter map_durability: expected 'volatile' or 'transient_local', got {self.map_durability!r}"
            )
        self.criterion = str(v["criterion"])
        try:
            make_criterion(self.criterion, threshold=self.threshold)  # fail early on a bad spec
        except MapCompleteError as exc:
            raise ConfigError(f"parameter criterion: {exc}") from None
        self.occupied_pct = _integer("occupied_pct", v["occupied_pct"])
        self.free_pct = _integer("free_pct", v["free_pct"])
        if not 0 <= self.free_pct < self.occupied_pct <= 100:
            raise ConfigError(
                f"parameters free_pct/occupied_pct: need 0 <= free_pct < occupied_pct <= 100, "
                f"got {self.free_pct}, {self.occupied_pct}"
            )
        self.saliency = _boolean("saliency", v["saliency"])
        self.saliency_encoding = str(v["saliency_encoding"])
        if self.saliency_encoding not in IMAGE_ENCODINGS:
            raise ConfigError(
                f"parameter saliency_encoding: expected one of {', '.join(IMAGE_ENCODINGS)}, "
                f"got {self.saliency_encoding!r}"
            )
        self.publish_resume = _boolean("publish_resume", v["publish_resume"])
        self.resume_topic = str(v["resume_topic"]).strip()
        if not self.resume_topic:
            raise ConfigError("parameter resume_topic: expected a topic name, got an empty string")
        self.frontier_count_topic = str(v["frontier_count_topic"]).strip()
        self.frontier_count_max_age_s = _number("frontier_count_max_age_s", v["frontier_count_max_age_s"])
        if not self.frontier_count_max_age_s > 0.0:
            raise ConfigError(f"parameter frontier_count_max_age_s: expected seconds > 0, "
                              f"got {v['frontier_count_max_age_s']!r}")


def completeness_json(sample: CompletenessSample, *, stop: bool, criterion: str,
                      n_frontiers: int | None = None) -> str:
    """The ``~/status`` message text: every figure of ``sample``, the stop flag, and the explorer's
    frontier count the criterion saw (``null`` when none)."""
    return json.dumps({**sample.to_dict(), "stop": bool(stop), "criterion": criterion, "n_frontiers": n_frontiers},
                      sort_keys=True)


class CompletenessNode:
    """A ROS 2 node (held in :attr:`node`) that evaluates ``/map`` with a completeness model.

    ``parameters`` override :data:`DEFAULT_PARAMETERS` (ROS parameters given on
    the command line override both); ``estimator`` replaces loading
    ``model_path`` (anything with ``predict(grid)``). ``rclpy.init()`` must
    have been called. Raises ``Ros2UnavailableError`` when rclpy is missing.
    """

    def __init__(
        self,
        *,
        node_name: str = "mapcomplete",
        parameters: dict[str, Any] | None = None,
        estimator: EstimatorLike | None = None,
    ) -> None:
        rclpy = require_rclpy("rclpy")
        qos = require_rclpy("rclpy.qos")
        self._std = require_rclpy("std_msgs.msg")
        self._sensor = require_rclpy("sensor_msgs.msg")
        nav = require_rclpy("nav_msgs.msg")
        self.node: Any = rclpy.create_node(node_name)
        try:
            self.settings = self._declare(parameters or {})
            s = self.settings
            if estimator is None:
                from mapcomplete.model.infer import CompletenessEstimator

                estimator = CompletenessEstimator.load(s.model_path or None, threshold=s.threshold)
        except BaseException:
            self.node.destroy_node()
            raise
        self.estimator: EstimatorLike = estimator
        self._saliency_failed = False
        try:
            criterion = make_criterion(s.criterion, threshold=s.threshold,
                                       has_area=getattr(estimator, "has_area", None))
        except ConfigError as exc:
            self.node.destroy_node()
            raise ConfigError(f"parameter criterion: {exc}") from None
        self.monitor = StopMonitor(criterion)
        durability = (
            qos.DurabilityPolicy.TRANSIENT_LOCAL if s.map_durability == "transient_local"
            else qos.DurabilityPolicy.VOLATILE
        )
        # map_server and slam_toolbox publish /map reliable + transient local (latched): depth 1
        # keeps only the newest map; a transient-local subscription also gets the last map
        # published before the node started
        map_qos = qos.QoSProfile(depth=1, reliability=qos.ReliabilityPolicy.RELIABLE, durability=durability)
        latched = qos.QoSProfile(depth=1, reliability=qos.ReliabilityPolicy.RELIABLE,
                                 durability=qos.DurabilityPolicy.TRANSIENT_LOCAL)
        self.pub_p = self.node.create_publisher(self._std.Float32, "~/p_explored", 10)
        self.pub_completeness = self.node.create_publisher(self._std.Float32, "~/completeness", 10)
        self.pub_area = self.node.create_publisher(self._std.Float32, "~/area_fraction", 10)
        self.pub_explored = self.node.create_publisher(self._std.Bool, "~/explored", 10)
        self.pub_stop = self.node.create_publisher(self._std.Bool, "~/stop", latched)
        self.pub_status = self.node.create_publisher(self._std.String, "~/status", 10)
        self.pub_saliency = self.node.create_publisher(self._sensor.Image, "~/saliency", 1)
        # explore_lite (m-explore-ros2) subscribes to explore/resume (reliable, volatile, depth 10);
        # a transient-local publisher matches it and also serves late transient-local listeners
        self.pub_resume = (self.node.create_publisher(self._std.Bool, s.resume_topic, latched)
                           if s.publish_resume else None)
        self.resume_sent = False
        self._latest: Any = None
        self._fresh = False
        self.last_sample: CompletenessSample | None = None
        self._count: tuple[int, float] | None = None  # the explorer's frontier count, node time received (s)
        self.node.create_subscription(nav.OccupancyGrid, s.map_topic, self._on_map, map_qos)
        if s.frontier_count_topic:
            self.node.create_subscription(self._std.Int32, s.frontier_count_topic, self._on_count, 10)
        self.node.create_timer(1.0 / s.rate_hz, self._on_timer)
        extra = (f"; on stop: false on {self.pub_resume.topic_name}" if self.pub_resume is not None else "")
        if s.frontier_count_topic:
            extra += f"; frontier count from {s.frontier_count_topic}"
        self.node.get_logger().info(
            f"mapcomplete: listening on {s.map_topic} ({s.map_durability}), evaluating at most "
            f"{s.rate_hz:g} Hz, criterion {self.monitor.criterion.label}{extra}"
        )

    def _declare(self, parameters: dict[str, Any]) -> NodeSettings:
        """Declare the parameters (any type: :class:`NodeSettings` checks them) and read them back."""
        from rcl_interfaces.msg import ParameterDescriptor

        base = {**DEFAULT_PARAMETERS, **parameters}
        for name, default in base.items():
            self.node.declare_parameter(name, default, ParameterDescriptor(dynamic_typing=True))
        given = set(getattr(self.node, "_parameter_overrides", {}) or {})  # --ros-args -p NAME:=...
        unknown = sorted(n for n in given - set(base) if n not in _ROS_OWN_PARAMETERS and "." not in n)
        if unknown:
            self.node.get_logger().warning(
                f"mapcomplete: unknown parameter(s) {', '.join(unknown)} ignored; valid: {', '.join(base)}")
        return NodeSettings({k: self.node.get_parameter(k).value for k in base})

    # ------------------------------------------------------------ callbacks
    def _on_map(self, msg: Any) -> None:
        self._latest = msg
        self._fresh = True

    def _on_count(self, msg: Any) -> None:
        if msg.data < 0:
            self.node.get_logger().warning(f"mapcomplete: frontier count {msg.data} < 0 ignored")
            return
        self._count = (int(msg.data), self._now_s())

    def _now_s(self) -> float:
        return float(self.node.get_clock().now().nanoseconds) * 1e-9

    def frontier_count(self) -> int | None:
        """The explorer's latest frontier count, ``None`` when none came or it is older than
        ``frontier_count_max_age_s``."""
        if self._count is None or self._now_s() - self._count[1] > self.settings.frontier_count_max_age_s:
            return None
        return self._count[0]

    def _on_timer(self) -> None:
        if not self._fresh:
            return
        self._fresh = False
        try:
            self.process(self._latest)
        except MapCompleteError as exc:
            self.node.get_logger().warning(f"mapcomplete: map skipped: {exc}")

    def process(self, msg: Any) -> CompletenessSample:
        """Evaluate one ``nav_msgs/OccupancyGrid`` message and publish the results."""
        s = self.settings
        grid, sample = evaluate_map_msg(self.estimator, msg, occupied_pct=s.occupied_pct, free_pct=s.free_pct,
                                        source=s.map_topic)
        n_frontiers = self.frontier_count()
        try:
            stop = self.monitor.observe(sample, grid, n_frontiers=n_frontiers)
        except ConfigError:  # time went backwards (a bag restarted, sim time reset): start over
            self.node.get_logger().warning("mapcomplete: map time went backwards; restarting the criterion")
            self.monitor = StopMonitor(make_criterion(s.criterion, threshold=s.threshold))
            self.resume_sent = False  # a new run: its stop pauses explore_lite again
            stop = self.monitor.observe(sample, grid, n_frontiers=n_frontiers)
        sample = self.monitor.last_sample or sample  # with the coverage rate and the time to completion
        self.pub_p.publish(self._std.Float32(data=sample.p_explored))
        if sample.area_fraction is not None:  # a model without an area head publishes no Â
            self.pub_completeness.publish(self._std.Float32(data=sample.area_fraction))
            self.pub_area.publish(self._std.Float32(data=sample.area_fraction))
        self.pub_explored.publish(self._std.Bool(data=sample.explored))
        self.pub_stop.publish(self._std.Bool(data=bool(stop)))
        self.pub_status.publish(self._std.String(
            data=completeness_json(sample, stop=stop, criterion=self.monitor.criterion.label,
                                   n_frontiers=n_frontiers)))
        if stop and self.pub_resume is not None and not self.resume_sent:
            self.pub_resume.publish(self._std.Bool(data=False))  # explore_lite: pause exploring
            self.resume_sent = True
            self.node.get_logger().info(
                f"mapcomplete: the criterion says stop (p_explored {sample.p_explored:.3f}); "
                f"published false on {self.pub_resume.topic_name}")
        if s.saliency and self.pub_saliency.get_subscription_count() > 0:
            self._publish_saliency(msg, grid)
        self.last_sample = sample
        return sample

    def _publish_saliency(self, msg: Any, grid: OccupancyGrid) -> None:
        from mapcomplete.model.saliency import saliency_heat

        if self._saliency_failed:
            return
        try:
            heat = saliency_heat(self.estimator, grid)[0]
        except GridError as exc:  # e.g. a map with no known cell yet
            self.node.get_logger().debug(f"mapcomplete: no saliency: {exc}")
            return
        except MapCompleteError as exc:  # the model cannot give one (no CAM output and no torch)
            self._saliency_failed = True
            self.node.get_logger().warning(f"mapcomplete: ~/saliency disabled: {exc}")
            return
        pixels = saliency_image(grid, heat, encoding=self.settings.saliency_encoding)
        fields = image_fields(pixels, encoding=self.settings.saliency_encoding)
        # rclpy checks a bytes value element by element; an array('B') is taken as it is.
        fields["data"] = array.array("B", fields["data"])
        image = self._sensor.Image(**fields)
        image.header = msg.header
        self.pub_saliency.publish(image)

    def destroy(self) -> None:
        self.node.destroy_node()


def main(argv: list[str] | None = None) -> int:
    """``python -m mapcomplete.ros2 [--ros-args ...]``: run the node until SIGINT / SIGTERM.

    Exit 0 after Ctrl-C (SIGINT) or SIGTERM (the node's normal end: ``ros2 launch`` reports it
    as finished cleanly), 2 on a user error (one ``error:`` line: no rclpy, a bad parameter,
    no model).
    """
    import sys

    try:
        rclpy = require_rclpy("rclpy")
        executors = require_rclpy("rclpy.executors")
    except MapCompleteError as exc:
        sys.stderr.write(f"error: {exc}\n")
        return 2
    try:
        rclpy.init(args=argv if argv is not None else sys.argv)
    except Exception as exc:  # rclpy's own errors, e.g. malformed --ros-args
        sys.stderr.write(f"error: cannot start ROS 2: {str(exc).splitlines()[0] if str(exc) else exc!r}\n")
        return 2
    node: CompletenessNode | None = None
    try:
        node = CompletenessNode()
        rclpy.spin(node.node)
    except MapCompleteError as exc:
        sys.stderr.write(f"error: {exc}\n")
        return 2
    except (KeyboardInterrupt, executors.ExternalShutdownException):
        pass  # Ctrl-C / SIGTERM: rclpy's signal handler shut the context down
    except RuntimeError:
        # rclpy's signal handler shuts the context down asynchronously: an executor building its
        # wait set at that moment raises RCLError (a RuntimeError), "the given context is not
        # valid" (ros2/rclpy#398, ros2/ros2cli#854). With the context down that is the same normal
        # end; any other RuntimeError is a real failure.
        if rclpy.ok():
            raise
    finally:
        if node is not None:
            node.destroy()
        if rclpy.ok():
            rclpy.shutdown()
    return 0
