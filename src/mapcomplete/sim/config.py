"""Every parameter of the exploration simulator, with units and defaults.

:class:`SimConfig` is a frozen dataclass made of smaller frozen parts (sensor,
mapping, robot and time model, frontiers, baseline). ``to_dict``/``from_dict``
round-trip it through plain JSON types; unknown or invalid keys raise
:class:`~mapcomplete.errors.ConfigError` naming the key.

The defaults follow the reference set-up (ROS Stage + GMapping + explore_lite:
360° laser, 15 m range, 0.6 m minimum frontier) and a robot running a ROS
navigation stack at 0.5 m/s; ``docs/simulator.md`` explains the calibration.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, TypeVar

from mapcomplete.errors import ConfigError

__all__ = [
    "SIM_VERSION",
    "LidarConfig",
    "MappingConfig",
    "MotionConfig",
    "FrontierConfig",
    "BaselineConfig",
    "SimConfig",
]

T = TypeVar("T")

#: version of the simulator's results: bumped whenever the same seed and config give other runs
#: (data sets record it; a build refuses to resume with another one). 2: unreachable frontiers
#: are tried explore_lite's way (``FrontierConfig.attempt_unreachable``). 3: scans are integrated
#: the way GMapping does by default, every 0.5 m or 0.5 rad of motion and never while the robot
#: stands still (``MotionConfig.scan_every_m``, ``scan_when_still``); version 2 scanned every
#: 0.25 m and every second of standing still.
SIM_VERSION = "3"


def _check_range(owner: str, name: str, value: Any, lo: float, hi: float, *,
                 lo_open: bool = False, hi_open: bool = False) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{owner}.{name}: expected a number, got {value!r}")
    v = float(value)
    ok = math.isfinite(v) or (hi == math.inf and v == math.inf)
    ok = ok and (v > lo if lo_open else v >= lo) and (v < hi if hi_open else v <= hi)
    if not ok:
        lb = "(" if lo_open else "["
        rb = ")" if hi_open else "]"
        raise ConfigError(f"{owner}.{name}: expected a value in {lb}{lo}, {hi}{rb}, got {value!r}")


def _check_int(owner: str, name: str, value: Any, lo: int, hi: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or not (lo <= value <= hi):
        raise ConfigError(f"{owner}.{name}: expected an integer in [{lo}, {hi}], got {value!r}")


@dataclass(frozen=True)
class LidarConfig:
    """Planar lidar: beams spread evenly over ``fov_rad`` around the heading."""

    #: number of beams per scan
    n_beams: int = 360
    #: field of view, radians (2π = full circle)
    fov_rad: float = 2.0 * math.pi
    #: maximum range, metres; a beam with no hit closer than this returns nothing
    max_range_m: float = 15.0
    #: standard deviation of the Gaussian range noise, metres
    range_noise_sigma_m: float = 0.01
    #: probability that a beam returns nothing (no map update)
    dropout_prob: float = 0.01
    #: probability that a beam passes through the obstacle it hits (glass, reflections),
    #: leaving a free "streak" behind it; the obstacle cell itself is not cleared
    pass_through_prob: float = 0.0
    #: mark free space along beams that return nothing, up to max range
    #: (GMapping's ``maxUrange`` behaviour)
    clear_on_no_return: bool = True

    def __post_init__(self) -> None:
        o = "LidarConfig"
        _check_int(o, "n_beams", self.n_beams, 1, 100_000)
        _check_range(o, "fov_rad", self.fov_rad, 0.0, 2.0 * math.pi, lo_open=True)
        _check_range(o, "max_range_m", self.max_range_m, 0.0, 1000.0, lo_open=True)
        _check_range(o, "range_noise_sigma_m", self.range_noise_sigma_m, 0.0, 10.0)
        _check_range(o, "dropout_prob", self.dropout_prob, 0.0, 1.0, hi_open=True)
        _check_range(o, "pass_through_prob", self.pass_through_prob, 0.0, 1.0, hi_open=True)
        if not isinstance(self.clear_on_no_return, bool):
            raise ConfigError(f"{o}.clear_on_no_return: expected true or false, got {self.clear_on_no_return!r}")


@dataclass(frozen=True)
class MappingConfig:
    """Log-odds occupancy mapping and the pose error of the mapper.

    A cell is UNKNOWN until a beam first crosses or ends in it; from then on it is
    OCCUPIED while its log-odds exceed ``occupied_threshold`` and FREE otherwise
    (so the known area never shrinks).
    """

    #: log-odds added to a cell a beam passes through (negative)
    logodds_free: float = -0.4
    #: log-odds added to the cell where a beam ends on an obstacle (positive)
    logodds_occupied: float = 0.85
    #: clamping bounds of the log-odds
    logodds_min: float = -2.0
    logodds_max: float = 3.5
    #: a known cell is OCCUPIED when its log-odds exceed this value
    occupied_threshold: float = 0.0
    #: per-scan standard deviation of the random walk of the mapper's position error, metres
    pose_noise_xy_m: float = 0.003
    #: per-scan standard deviation of the random walk of the mapper's heading error, radians
    pose_noise_yaw_rad: float = 0.001
    #: fraction of the pose error kept from one scan to the next (scan matching pulls
    #: the error back); the stationary standard deviation is sigma / sqrt(1 - keep²)
    pose_error_keep: float = 0.98
    #: map the robot's own footprint (its radius and two cells) from the ground truth at the
    #: start, before the first goal is chosen, as a navigation costmap clears the footprint.
    #: Without it a sensor that does not see behind the robot (``LidarConfig.fov_rad`` < 2π)
    #: leaves the cells it stands on unknown, no path leaves the start, the first goal is
    #: blacklisted and the run ends at once on some floors (a front 180° laser: 14 of 52 runs
    #: on the 26 real validation floors). Off by default, so every recorded run keeps its seed's result.
    known_start_footprint: bool = False

    def __post_init__(self) -> None:
        o = "MappingConfig"
        _check_range(o, "logodds_free", self.logodds_free, -100.0, 0.0, hi_open=True)
        _check_range(o, "logodds_occupied", self.logodds_occupied, 0.0, 100.0, lo_open=True)
        _check_range(o, "logodds_min", self.logodds_min, -1000.0, 0.0, hi_open=True)
        _check_range(o, "logodds_max", self.logodds_max, 0.0, 1000.0, lo_open=True)
        _check_range(o, "occupied_threshold", self.occupied_threshold, self.logodds_min, self.logodds_max)
        _check_range(o, "pose_noise_xy_m", self.pose_noise_xy_m, 0.0, 1.0)
        _check_range(o, "pose_noise_yaw_rad", self.pose_noise_yaw_rad, 0.0, 1.0)
        _check_range(o, "pose_error_keep", self.pose_error_keep, 0.0, 1.0, hi_open=True)
        if not isinstance(self.known_start_footprint, bool):
            raise ConfigError(f"{o}.known_start_footprint: expected true or false, got {self.known_start_footprint!r}")


@dataclass(frozen=True)
class MotionConfig:
    """Robot body, motion limits and the time model of a ROS navigation stack."""

    #: radius of the disc robot, metres (free space is inflated by it for planning)
    robot_radius_m: float = 0.2
    #: top linear speed, m/s
    max_speed_m_s: float = 0.5
    #: linear acceleration and deceleration, m/s²
    accel_m_s2: float = 0.5
    #: turning rate (in place and while driving), rad/s
    turn_rate_rad_s: float = 1.0
    #: heading error above which the robot stops and turns in place, radians
    turn_in_place_rad: float = math.pi / 4.0
    #: pause for global planning whenever a new goal is sent, seconds
    plan_pause_s: float = 1.0
    #: frontiers are re-evaluated every this many seconds while driving (explore_lite's
    #: planner period, 1 / planner_frequency)
    replan_period_s: float = 3.0
    #: side of the square blocks the global planner works on, metres (rounded to a whole
    #: number of map cells, at least one)
    plan_resolution_m: float = 0.1
    #: the robot slows down when an obstacle is closer than this to its edge, metres
    slowdown_distance_m: float = 0.3
    #: speed near obstacles, as a fraction of the top speed
    slowdown_speed_fraction: float = 0.5
    #: a goal is reached within this distance, metres
    goal_tolerance_m: float = 0.3
    #: time lost when a goal is blacklisted (progress timeout + recovery behaviour), seconds
    recovery_s: float = 20.0
    #: the recovery starts with one turn in place (move_base's rotate recovery; with the
    #: default rates 6.3 s of the 20), scanning every ``scan_every_rad``
    recovery_turn: bool = True
    #: blacklisted goals exclude frontiers with a cell within this distance, metres
    blacklist_radius_m: float = 0.5
    #: a scan is integrated into the map after the robot has moved this far, metres
    #: (GMapping's ``linearUpdate``: 0.5 m in the TurtleBot navigation set-up, 1.0 m GMapping's
    #: own default)...
    scan_every_m: float = 0.5
    #: ...or turned this much, radians (GMapping's ``angularUpdate``)...
    scan_every_rad: float = 0.5
    #: ...and the simulation advances in steps of at most this much time while the robot stands
    #: still (planning pauses, recoveries, waiting), seconds
    scan_period_s: float = 1.0
    #: also integrate a scan at every such step of a robot standing still (GMapping's
    #: ``temporalUpdate`` > 0); False, GMapping's default (``temporalUpdate = -1``): a robot
    #: that does not move adds nothing to the map
    scan_when_still: bool = False
    #: spacing of the waypoints the robot drives through along a path, metres
    waypoint_spacing_m: float = 0.25

    def __post_init__(self) -> None:
        o = "MotionConfig"
        for name, lo, hi in (
            ("robot_radius_m", 0.0, 10.0),
            ("max_speed_m_s", 0.0, 100.0),
            ("accel_m_s2", 0.0, 100.0),
            ("turn_rate_rad_s", 0.0, 100.0),
            ("turn_in_place_rad", 0.0, math.pi),
            ("replan_period_s", 0.0, 1e6),
            ("plan_resolution_m", 0.0, 10.0),
            ("slowdown_speed_fraction", 0.0, 1.0),
            ("goal_tolerance_m", 0.0, 100.0),
            ("scan_every_m", 0.0, 100.0),
            ("scan_every_rad", 0.0, 2.0 * math.pi),
            ("scan_period_s", 0.0, 1e4),
            ("waypoint_spacing_m", 0.0, 100.0),
        ):
            _check_range(o, name, getattr(self, name), lo, hi, lo_open=True)
        for name in ("plan_pause_s", "slowdown_distance_m", "recovery_s", "blacklist_radius_m"):
            _check_range(o, name, getattr(self, name), 0.0, 1e6)
        for name in ("scan_when_still", "recovery_turn"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"MotionConfig.{name}: expected true or false, got {getattr(self, name)!r}")


@dataclass(frozen=True)
class FrontierConfig:
    """Frontier detection (explore_lite's ``min_frontier_size``) and unreachable frontiers."""

    #: frontiers shorter than this are ignored, metres (cells × resolution)
    min_size_m: float = 0.6
    #: explore_lite does not know which frontiers the robot can reach: it sends the nearest
    #: one (straight-line distance) to move_base, which fails after its planner patience and
    #: recovery behaviours, and only then is the goal blacklisted. When True, once no
    #: reachable frontier is left the robot tries the remaining ones this way, nearest first,
    #: each costing ``motion.recovery_s``, before exploration ends. When False exploration
    #: ends as soon as no frontier is reachable (an idealised explorer).
    attempt_unreachable: bool = True

    def __post_init__(self) -> None:
        _check_range("FrontierConfig", "min_size_m", self.min_size_m, 0.0, 1e6)
        if not isinstance(self.attempt_unreachable, bool):
            raise ConfigError(
                f"FrontierConfig.attempt_unreachable: expected true or false, got {self.attempt_unreachable!r}"
            )


@dataclass(frozen=True)
class BaselineConfig:
    """The reference's baseline stopping time ``T_baseline_s``.

    The map image (0 obstacle, 0.5 unknown, 1 free) is recorded every
    ``check_every_s``; the baseline fires at the first recorded time ``t >= window_s``
    at which ``norm(image(t) - image(t - window_s)) < threshold``. With ``norm="l2"``
    the value is ``resolution_m * ||diff||_2`` (metres: a patch of ``a`` m² turning from
    unknown to free gives ``0.5 * sqrt(a)``); with ``"l1"`` it is
    ``resolution_m² * ||diff||_1`` (m²: the same patch gives ``0.5 * a``).
    """

    window_s: float = 600.0
    check_every_s: float = 30.0
    norm: str = "l2"
    threshold: float = 1.0

    def __post_init__(self) -> None:
        o = "BaselineConfig"
        _check_range(o, "window_s", self.window_s, 0.0, 1e7, lo_open=True)
        _check_range(o, "check_every_s", self.check_every_s, 0.0, 1e7, lo_open=True)
        _check_range(o, "threshold", self.threshold, 0.0, 1e12, lo_open=True)
        if self.norm not in ("l1", "l2"):
            raise ConfigError(f"BaselineConfig.norm: expected 'l1' or 'l2', got {self.norm!r}")
        ratio = self.window_s / self.check_every_s
        if abs(ratio - round(ratio)) > 1e-9:
            raise ConfigError(
                f"BaselineConfig: window_s ({self.window_s}) must be a multiple of "
                f"check_every_s ({self.check_every_s})"
            )


@dataclass(frozen=True)
class SimConfig:
    """All simulator parameters. ``max_time_s`` is the time budget (``truncated``)."""

    lidar: LidarConfig = field(default_factory=LidarConfig)
    mapping: MappingConfig = field(default_factory=MappingConfig)
    motion: MotionConfig = field(default_factory=MotionConfig)
    frontiers: FrontierConfig = field(default_factory=FrontierConfig)
    baseline: BaselineConfig = field(default_factory=BaselineConfig)
    #: simulated time budget, seconds
    max_time_s: float = 6.0 * 3600.0

    def __post_init__(self) -> None:
        for name, cls in _PARTS.items():
            if not isinstance(getattr(self, name), cls):
                raise ConfigError(f"SimConfig.{name}: expected a {cls.__name__}, got {getattr(self, name)!r}")
        _check_range("SimConfig", "max_time_s", self.max_time_s, 0.0, 1e9, lo_open=True)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able nested dict of every parameter."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> SimConfig:
        """Inverse of :meth:`to_dict`; missing keys take their defaults, unknown keys are errors."""
        if not isinstance(data, dict):
            raise ConfigError(f"SimConfig: expected a mapping, got {type(data).__name__}")
        kwargs: dict[str, Any] = {}
        known = set(_PARTS) | {"max_time_s"}
        for key, value in data.items():
            if key not in known:
                raise ConfigError(f"SimConfig: unknown key {key!r}; valid keys: {', '.join(sorted(known))}")
            if key in _PARTS:
                kwargs[key] = _part_from_dict(_PARTS[key], value, key)
            else:
                kwargs[key] = value
        return cls(**kwargs)

    def replace(self, **changes: Any) -> SimConfig:
        """A copy with top-level fields replaced (``dataclasses.replace``)."""
        return dataclasses.replace(self, **changes)


_PARTS: dict[str, type] = {
    "lidar": LidarConfig,
    "mapping": MappingConfig,
    "motion": MotionConfig,
    "frontiers": FrontierConfig,
    "baseline": BaselineConfig,
}


def _part_from_dict(cls: type[T], value: Any, key: str) -> T:
    if isinstance(value, cls):
        return value
    if not isinstance(value, dict):
        raise ConfigError(f"SimConfig.{key}: expected a mapping, got {type(value).__name__}")
    names = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    for k in value:
        if k not in names:
            raise ConfigError(f"SimConfig.{key}: unknown key {k!r}; valid keys: {', '.join(sorted(names))}")
    return cls(**value)
