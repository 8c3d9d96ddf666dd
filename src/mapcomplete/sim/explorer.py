"""The exploration simulator: a disc robot with a lidar explores an :class:`Environment`.

Gymnasium-style: :meth:`ExplorationSim.reset` then :meth:`ExplorationSim.step`
until ``terminated`` (no reachable frontier is left) or ``truncated`` (the time
budget ``config.max_time_s`` is spent). One step is one motion chunk (a drive of
``scan_every_m``, a turn of ``scan_every_rad`` or a pause of ``scan_period_s``)
followed by one lidar scan and, when due, a new goal selection. Stopping criteria
are not part of the simulator; they observe it (see :func:`run_exploration`).

Frames: the partial map has the shape and origin of ``env.grid``. Internally the
robot lives in the grid's local frame (metres from the corner of cell (0, 0));
poses reported to callers are in the world frame of the map. The mapper integrates
each scan at an *estimated* pose (the true pose plus a small, mean-reverting random
walk) so that maps are slightly inconsistent like SLAM maps; reported poses are
the true ones.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mapcomplete.envs import Environment
from mapcomplete.errors import ConfigError, SimulationError
from mapcomplete.grid import Cell, OccupancyGrid, Pose2D
from mapcomplete.sim.changelog import ChangeLog
from mapcomplete.sim.config import SimConfig
from mapcomplete.sim.frontiers import _NO_FRONTIERS, _FrontierSet
from mapcomplete.sim.kernels.common import BF_ESCAPE, BF_FREE, FRONTIER_TILE
from mapcomplete.sim.kernels.frontiers import regroup_frontiers, select_groups, update_target_counts
from mapcomplete.sim.kernels.mapping import (
    N_STATS,
    ST_C0,
    ST_C1,
    ST_LOGGED,
    ST_R0,
    ST_R1,
    scan_update,
)
from mapcomplete.sim.kernels.planning import (
    descend,
    frontier_distances_boxed,
    leg_lengths,
    nearest_occupied_cells,
    path_waypoints,
    plan_field,
    shortcut_path_usable,
    targets_unreachable,
)
from mapcomplete.sim.observation import Observation
from mapcomplete.sim.planning import disc_offsets, truth_blocked
from mapcomplete.sim.snapshot import PackedCells
from mapcomplete.sim.state import SimState
from mapcomplete.sim.strategies import Strategy, make_strategy

__all__ = ["Observation", "ExplorationSim"]

#: near the start the planner may pass this fraction of the robot radius from known obstacles
#: (a robot that ended up too close to a wall can leave); closer than
#: _COLLISION_CLEARANCE x radius to a true obstacle the robot is blocked
_ESCAPE_CLEARANCE = 0.5
_COLLISION_CLEARANCE = 0.3
#: longest straight shortcut tried along a planned path, planner blocks
_SHORTCUT_LOOKAHEAD = 80
#: blocks the targets' side search of :func:`targets_unreachable` may visit before giving up
_PROOF_MAX_VISITS = 250_000

def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class ExplorationSim(SimState):
    """Frontier-based exploration of ``env`` (see the module docstring).

    ``strategy`` is a name in :data:`~mapcomplete.sim.strategies.STRATEGIES` (built
    with ``strategy_kwargs``) or a strategy object.
    """

    def __init__(self, env: Environment, config: SimConfig | None = None, *,
                 strategy: str | Strategy = "nearest", strategy_kwargs: dict[str, Any] | None = None) -> None:
        if not isinstance(env, Environment):
            raise SimulationError(f"env: expected an Environment, got {type(env).__name__}")
        if config is None:
            config = SimConfig()
        if not isinstance(config, SimConfig):
            raise ConfigError(f"config: expected a SimConfig, got {type(config).__name__}")
        self.env = env
        self.config = config
        self.strategy = make_strategy(strategy, strategy_kwargs)
        self.strategy_name = strategy if isinstance(strategy, str) else type(strategy).__name__
        g = env.grid
        self._res = g.resolution_m
        self._truth = np.ascontiguousarray(g.cells)
        self._n_truth_free = int(np.count_nonzero(self._truth == int(Cell.FREE)))
        if self._n_truth_free == 0:
            raise SimulationError(f"environment {env.name!r}: the map has no free cell")
        sr, sc = g.world_to_cell(env.start.x, env.start.y)
        if not (bool(g.contains(sr, sc)) and self._truth[int(sr), int(sc)] == int(Cell.FREE)):
            raise SimulationError(f"environment {env.name!r}: start pose {env.start.as_tuple()} is not on a free cell")
        lid = config.lidar
        n = lid.n_beams
        if lid.fov_rad >= 2.0 * math.pi - 1e-12:
            self._offsets = np.arange(n, dtype=np.float64) * (2.0 * math.pi / n)
        else:
            self._offsets = np.linspace(-lid.fov_rad / 2.0, lid.fov_rad / 2.0, n)
        self._max_range_cells = lid.max_range_m / self._res
        # what the full map's void is: outside the walls (beams pass through it) or, in a SLAM map,
        # space its robot never saw (beams end at it: Environment.void)
        self._void_stops = env.void == "unseen"
        mot = config.motion
        self._disc = disc_offsets(mot.robot_radius_m / self._res)
        self._disc_near = disc_offsets(_ESCAPE_CLEARANCE * mot.robot_radius_m / self._res)
        self._bl_disc = disc_offsets(mot.blacklist_radius_m / self._res)
        self._k = max(1, int(round(mot.plan_resolution_m / self._res)))
        self._slow_window = int(math.ceil((mot.robot_radius_m + mot.slowdown_distance_m) / self._res))
        self._blocked = truth_blocked(env, _COLLISION_CLEARANCE * mot.robot_radius_m)
        mp = config.mapping
        self._pose_sigma = np.array([mp.pose_noise_xy_m, mp.pose_noise_xy_m, mp.pose_noise_yaw_rad])
        self._min_cells = config.frontiers.min_size_m / self._res - 1e-9
        # free updates of cells already at logodds_min change nothing and may be skipped
        self._skip_saturated = bool(mp.logodds_free <= 0.0 and float(np.float32(mp.logodds_min)) == mp.logodds_min)
        o = g.origin
        self._origin_cs = (math.cos(o.yaw), math.sin(o.yaw))
        self._no_pass = np.zeros(n, np.bool_)
        self._no_noise = np.zeros(0)
        self._rng: np.random.Generator | None = None
        self.seed: int | None = None

    # ------------------------------------------------------------------ frames
    def _to_local(self, x: float, y: float, yaw: float) -> tuple[float, float, float]:
        o = self.env.grid.origin
        dx, dy = x - o.x, y - o.y
        cy, sy = math.cos(o.yaw), math.sin(o.yaw)
        return (cy * dx + sy * dy, -sy * dx + cy * dy, _wrap(yaw - o.yaw))

    def _to_world(self, x: float, y: float, yaw: float) -> Pose2D:
        o = self.env.grid.origin
        cy, sy = self._origin_cs
        return Pose2D(o.x + cy * x - sy * y, o.y + sy * x + cy * y, _wrap(yaw + o.yaw))

    def _world_xy(self) -> tuple[float, float]:
        """The robot's world position (the x, y of :attr:`pose`, without building a Pose2D)."""
        o = self.env.grid.origin
        cy, sy = self._origin_cs
        x, y = self._x, self._y
        return float(o.x + cy * x - sy * y), float(o.y + sy * x + cy * y)

    @property
    def pose(self) -> Pose2D:
        return self._to_world(self._x, self._y, self._yaw)

    def grid(self) -> OccupancyGrid:
        """A snapshot of the partial map as an :class:`OccupancyGrid` (a copy)."""
        # the simulator's cells are valid Cell values by construction: copy without re-checking
        return OccupancyGrid._trusted(self._cells, self._res, self.env.grid.origin)

    def packed_cells(self) -> PackedCells:
        """A snapshot of the partial map's known box, two bits a cell (see
        :mod:`mapcomplete.sim.snapshot`): at most a quarter of :meth:`grid`'s bytes."""
        return PackedCells(self._cells, self.known_box() or (0, 0, 0, 0))

    def start_change_log(self) -> None:
        """Log every cell change from now on (until the next reset), for :meth:`take_changes`."""
        self._require_reset()
        self._change_log = ChangeLog(self._offsets.shape[0], self._max_range_cells)
        self._stats[ST_LOGGED] = 0

    def take_changes(self) -> NDArray[np.int64]:
        """The cell changes since :meth:`start_change_log` or the previous call, in order (entries of
        :mod:`mapcomplete.sim.changelog`); the log is emptied."""
        if self._change_log is None:
            raise SimulationError("ExplorationSim.take_changes: call start_change_log() first")
        return self._change_log.take(self._stats)

    def observation(self) -> Observation:
        return Observation(grid=self.grid(), pose=self.pose, time_s=self._time_s, distance_m=self._distance_m,
                           frontiers=list(self._fset.all()), area_fraction=self.area_fraction)

    # ------------------------------------------------------------------- reset
    def reset(self, *, seed: int | None) -> Observation:
        """Start a new run from ``env.start`` with an empty map; ``seed`` fixes every random choice.

        With ``seed=None`` a fresh seed is drawn and recorded in :attr:`seed`.
        """
        if seed is None:
            seed = int(np.random.SeedSequence().generate_state(1)[0])
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise SimulationError(f"seed: expected an integer >= 0 or None, got {seed!r}")
        self.seed = int(seed)
        self._rng = np.random.default_rng(self.seed)
        self.strategy.reset(np.random.default_rng([self.seed, 1]))
        shape = self._truth.shape
        self._cells: NDArray[np.uint8] = np.zeros(shape, np.uint8)
        self._logodds = np.zeros(shape, np.float32)
        self._sat = np.zeros(shape, np.bool_)
        self._infl = np.zeros(shape, np.int32)
        self._infl_near = np.zeros(shape, np.int32)
        k = self._k
        nb = ((shape[0] + k - 1) // k, (shape[1] + k - 1) // k)
        # per planner block: [0] cells blocking traversal, [1] cells blocking escape, [2] free cells;
        # every cell starts unknown (blocking); missing cells of edge blocks block forever
        self._blocks = np.zeros((3, nb[0], nb[1]), np.int32)
        self._blocks[:2] = k * k
        self._front = np.zeros(shape, np.bool_)
        tile = FRONTIER_TILE
        self._ftile = np.zeros(((shape[0] + tile - 1) // tile, (shape[1] + tile - 1) // tile), np.int32)
        self._frow = np.zeros((shape[0], self._ftile.shape[1]), np.int32)
        # tiles whose frontier flags changed since the latest grouping, and its groups with boxes
        self._fdirty = np.zeros(self._ftile.shape, np.uint8)
        self._groups = (np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(1, np.int64),
                        np.zeros((0, 4), np.int64))
        # per group: its goal cell's offset in the group, -1 when not selected (select_groups)
        self._goal_in: NDArray[np.int64] = np.zeros(0, np.int64)
        self._bl_changed = False
        # planner, over the whole block grid: flags, the distance field, the search's scratch
        self._bflags = np.zeros(nb, np.uint8)  # BF_* bits of every block, kept with the counts
        # cells of the selected frontier groups per block: the nearest-frontier search's targets
        self._tcount = np.zeros(nb, np.uint16)
        self._dist = np.full(nb, np.inf)
        self._queue_dist = np.empty((2, 1 << 14))
        self._queue_idx = np.empty((2, 1 << 14), np.int64)
        self._touched = np.empty(nb[0] * nb[1], np.int64)
        self._plan_state = np.zeros(1, np.int64)
        # the targets the latest wavefront settled (count first), for the frontier distances
        self._settled = np.zeros(1, np.int64)
        self._proof_stamp = np.zeros(nb, np.uint8)
        self._proof_queue = np.empty(_PROOF_MAX_VISITS + 8, np.int64)
        # the latest goal selection reached no frontier: the next one first tries to prove it
        self._probe_unreachable = False
        self._stats = np.zeros(N_STATS, np.int64)
        self._stats[ST_R0] = shape[0]
        self._change_log: ChangeLog | None = None  # start_change_log()
        self._stats[ST_C0] = shape[1]
        s = self.env.start
        self._x, self._y, self._yaw = self._to_local(s.x, s.y, s.yaw)
        self._err = np.zeros(3)
        self._time_s = 0.0
        self._distance_m = 0.0
        self._speed = 0.0
        self._set_waypoints(np.zeros((0, 2)))
        self._goal_rc: tuple[int, int] | None = None
        self._goal_reached = False
        self._pause_s = 0.0
        self._recovery_turn_rad = 0.0
        self._since_replan_s = 0.0
        self._blacklist: list[tuple[int, int]] = []
        self._bl_mask: NDArray[np.bool_] = np.zeros(shape, np.bool_)
        self._fset = _NO_FRONTIERS
        # where the last recovery started while its escape path is not yet planned over (else None)
        self._escape_from: tuple[float, float] | None = None
        self._terminated = False
        self._counters = {"scans": 0, "goal_selections": 0, "new_goals": 0, "blacklisted": 0, "collisions": 0,
                          "recoveries": 0, "unreachable_attempts": 0}
        self._timing = {"scan_s": 0.0, "replan_s": 0.0, "frontier_s": 0.0}
        self._time_budget = {"driving_s": 0.0, "turning_s": 0.0, "paused_s": 0.0, "waiting_s": 0.0}
        self._scan()
        if self.config.mapping.known_start_footprint:
            self._map_footprint()
        self._replan()
        return self.observation()

    # -------------------------------------------------------------------- step
    def step(self) -> tuple[Observation, bool, bool, dict[str, Any]]:
        """Advance one motion chunk and scan (when the robot moved or turned, or with
        ``scan_when_still``); returns ``(observation, terminated, truncated, info)``."""
        self.advance()
        obs = self.observation()
        truncated = (not self._terminated) and self._time_s >= self.config.max_time_s
        return obs, self._terminated, truncated, self.info()

    def info(self) -> dict[str, Any]:
        return {
            "goal_rc": self._goal_rc,
            "speed_m_s": self._speed,
            "pose_error": self._err.tolist(),
            **self._counters,
        }

    def _require_reset(self) -> None:
        if self._rng is None:
            raise SimulationError("ExplorationSim: call reset(seed=...) before step()")

    def advance(self) -> None:
        """:meth:`step` without building an observation (for callers that read the state)."""
        self._require_reset()
        mot = self.config.motion
        if self._terminated:
            self._time_s += mot.scan_period_s  # idle: the map no longer changes
            return
        dt = 0.0
        if self._pause_s > 0.0:
            if self._recovery_turn_rad > 0.0:
                turn = min(self._recovery_turn_rad, mot.scan_every_rad)
                self._recovery_turn_rad -= turn
                self._yaw = _wrap(self._yaw + turn)
                self._speed = 0.0
                dt = min(self._pause_s, turn / mot.turn_rate_rad_s)
            else:
                dt = min(self._pause_s, mot.scan_period_s)
            self._pause_s -= dt
            self._time_budget["paused_s"] += dt
        elif self._wp < self._n_wp:
            dt = self._drive()
        else:
            dt = mot.scan_period_s
            self._goal_reached = True
            self._time_budget["waiting_s"] += dt
        self._time_s += dt
        self._since_replan_s += dt
        if mot.scan_when_still or (self._x, self._y, self._yaw) != self._scan_pose:
            self._scan()
        due = self._goal_rc is None or self._goal_reached or self._since_replan_s >= mot.replan_period_s
        # after a recovery the robot first leaves along its escape path: planning again from the
        # same stuck pose (with the same map) would only start the same recovery again
        escaping = self._wp < self._n_wp and (self._x, self._y) == self._escape_from
        if due and self._pause_s <= 0.0 and not escaping:
            self._replan()

    def _drive(self) -> float:
        """Drive (or turn in place) toward the next waypoints; returns the time taken."""
        mot = self.config.motion
        tx, ty = self._wp_list[self._wp]
        dx, dy = tx - self._x, ty - self._y
        seg = math.hypot(dx, dy)
        if seg < 1e-9:
            self._wp += 1
            return 1e-3
        heading = math.atan2(dy, dx)
        err = _wrap(heading - self._yaw)
        if abs(err) > mot.turn_in_place_rad:
            # stop, then turn in place by at most scan_every_rad
            t_stop = self._speed / mot.accel_m_s2
            self._speed = 0.0
            turn = max(-mot.scan_every_rad, min(mot.scan_every_rad, err))
            self._yaw = _wrap(self._yaw + turn)
            self._time_budget["turning_s"] += t_stop + abs(turn) / mot.turn_rate_rad_s
            return t_stop + abs(turn) / mot.turn_rate_rad_s
        # drive up to scan_every_m along the waypoints
        budget = mot.scan_every_m
        t_total = 0.0
        remaining_path = self._remaining_path_m()
        while budget > 1e-9 and self._wp < self._n_wp:
            tx, ty = self._wp_list[self._wp]
            dx, dy = tx - self._x, ty - self._y
            seg = math.hypot(dx, dy)
            if seg < 1e-9:
                self._wp += 1
                continue
            heading = math.atan2(dy, dx)
            err = _wrap(heading - self._yaw)
            if abs(err) > mot.turn_in_place_rad:
                break
            ds = min(seg, budget)
            v_target = mot.max_speed_m_s * self._slowdown_factor()
            v_brake = math.sqrt(2.0 * mot.accel_m_s2 * max(remaining_path - ds, 0.0))
            v_acc = math.sqrt(self._speed * self._speed + 2.0 * mot.accel_m_s2 * ds)
            v_dec = math.sqrt(max(self._speed * self._speed - 2.0 * mot.accel_m_s2 * ds, 0.0))
            v_next = max(min(v_target, v_acc, v_brake), v_dec, 0.05 * mot.max_speed_m_s)
            dt = 2.0 * ds / (self._speed + v_next)
            dt = max(dt, abs(err) / mot.turn_rate_rad_s)
            nx = self._x + dx / seg * ds
            ny = self._y + dy / seg * ds
            if self._path_blocked(nx, ny):
                # the map was wrong here: the robot is blocked, gives up the goal and recovers
                self._counters["collisions"] += 1
                self._speed = 0.0
                self._blacklist_goal()
                break
            self._x, self._y, self._yaw = nx, ny, heading
            self._speed = v_next
            self._distance_m += ds
            remaining_path -= ds
            budget -= ds
            t_total += dt
            if ds >= seg - 1e-9:
                self._wp += 1
        if self._wp >= self._n_wp:
            self._goal_reached = True
            self._speed = 0.0
        self._time_budget["driving_s"] += max(t_total, 1e-3)
        return max(t_total, 1e-3)

    def _path_blocked(self, nx: float, ny: float) -> bool:
        """Does the straight move from the robot to (nx, ny) come too close to a true obstacle?"""
        n = max(1, int(math.ceil(math.hypot(nx - self._x, ny - self._y) / self._res)))
        for i in range(1, n + 1):
            a = i / n
            x = self._x + (nx - self._x) * a
            y = self._y + (ny - self._y) * a
            if self._blocked[int(y / self._res), int(x / self._res)]:
                return True
        return False

    def _remaining_path_m(self) -> float:
        wp, n = self._wp, self._n_wp
        if wp >= n:
            return 0.0
        tx, ty = self._wp_list[wp]
        first = math.hypot(tx - self._x, ty - self._y)
        if n - wp == 1:
            return first
        # the legs' lengths are those of np.diff of the remaining waypoints (computed once per path)
        return first + float(self._seglen[wp:].sum())

    def _set_waypoints(self, waypoints: NDArray[np.float64]) -> None:
        """Set the path to follow (local metres, ``(N, 2)`` x, y) from its first point."""
        self._waypoints = waypoints
        self._wp_list: list[list[float]] = waypoints.tolist()
        self._n_wp = len(self._wp_list)
        self._seglen = leg_lengths(waypoints)
        self._wp = 0

    def _slowdown_factor(self) -> float:
        mot = self.config.motion
        if mot.slowdown_distance_m <= 0.0:
            return 1.0
        r, c = int(self._y / self._res), int(self._x / self._res)
        d_cells = nearest_occupied_cells(self._cells, r, c, self._slow_window)
        edge_m = d_cells * self._res - mot.robot_radius_m
        if edge_m >= mot.slowdown_distance_m:
            return 1.0
        f = mot.slowdown_speed_fraction
        return float(f + (1.0 - f) * max(edge_m, 0.0) / mot.slowdown_distance_m)

    # -------------------------------------------------------------------- scan
    def _scan(self) -> None:
        t0 = time.perf_counter()
        lid, mp = self.config.lidar, self.config.mapping
        rng = self._rng
        if rng is None:
            raise SimulationError("ExplorationSim: call reset(seed=...) first")
        n = self._offsets.shape[0]
        u0, v0 = self._x / self._res, self._y / self._res
        # random draws in the reference order: glass, range noise, dropout, pose error
        passes = rng.random(n) < lid.pass_through_prob if lid.pass_through_prob > 0 else self._no_pass
        noise: NDArray[np.float64]
        if lid.range_noise_sigma_m > 0:
            noise = np.asarray(rng.normal(0.0, lid.range_noise_sigma_m / self._res, n), np.float64)
        else:
            noise = self._no_noise
        valid = rng.random(n) >= lid.dropout_prob
        # pose error of the mapper: a mean-reverting random walk per scan
        if mp.pose_noise_xy_m > 0 or mp.pose_noise_yaw_rad > 0:
            self._err = mp.pose_error_keep * self._err + rng.normal(0.0, 1.0, 3) * self._pose_sigma
        ex, ey, eyaw = self._err
        log = None if self._change_log is None else self._change_log.buf
        while not scan_update(
            self._truth, self._cells, self._logodds, self._sat, self._skip_saturated, self._infl, self._infl_near,
            self._front, self._ftile, self._frow, self._fdirty, self._disc, self._disc_near, self._stats, self._blocks, self._bflags, self._k,
            u0, v0, self._yaw, u0 + ex / self._res, v0 + ey / self._res, self._yaw + eyaw, self._offsets,
            self._max_range_cells, passes, noise, valid, lid.clear_on_no_return, self._void_stops, mp.logodds_free,
            mp.logodds_occupied, mp.logodds_min, mp.logodds_max, mp.occupied_threshold, log,
        ):
            log = self._change_log.grow(self._stats)  # type: ignore[union-attr]  # only with a log
        self._counters["scans"] += 1
        self._scan_pose = (self._x, self._y, self._yaw)
        self._timing["scan_s"] += time.perf_counter() - t0

    def _map_footprint(self) -> None:
        """``MappingConfig.known_start_footprint``: 64 noise-free beams of the robot's radius plus
        two cells, through the scan kernel (so every map structure stays in step), no draw from
        the run's generator."""
        mp = self.config.mapping
        n = 64
        u0, v0 = self._x / self._res, self._y / self._res
        reach = (self.config.motion.robot_radius_m + 2.0 * self._res) / self._res
        done = scan_update(
            self._truth, self._cells, self._logodds, self._sat, self._skip_saturated, self._infl, self._infl_near,
            self._front, self._ftile, self._frow, self._fdirty, self._disc, self._disc_near, self._stats, self._blocks,
            self._bflags, self._k, u0, v0, self._yaw, u0, v0, self._yaw,
            np.arange(n, dtype=np.float64) * (2.0 * math.pi / n), reach, np.zeros(n, np.bool_), np.zeros(n),
            np.ones(n, np.bool_), True, self._void_stops, mp.logodds_free, mp.logodds_occupied,
            mp.logodds_min, mp.logodds_max, mp.occupied_threshold, None)
        if not done:  # pragma: no cover - only a change log can run out of room, and none is kept here
            raise SimulationError("footprint scan: the scan kernel asked for a change log")

    # ---------------------------------------------------------------- planning
    def _robot_rc(self) -> tuple[int, int]:
        return int(self._y / self._res), int(self._x / self._res)

    def _blacklist_goal(self) -> None:
        if self._goal_rc is not None:
            self._blacklist.append(self._goal_rc)
            self._counters["blacklisted"] += 1
            disc: NDArray[np.int64] = self._bl_disc + np.array(self._goal_rc)
            inside = ((disc[:, 0] >= 0) & (disc[:, 0] < self._bl_mask.shape[0]) & (disc[:, 1] >= 0)
                      & (disc[:, 1] < self._bl_mask.shape[1]))
            self._bl_mask[disc[inside, 0], disc[inside, 1]] = True
            self._bl_changed = True
        self._goal_rc = None
        self._set_waypoints(np.zeros((0, 2)))
        self._start_recovery()

    def _start_recovery(self) -> None:
        """move_base's recovery behaviours: ``recovery_s`` of standing, the first part of it
        spent turning in place once around (its rotate recovery, at ``turn_rate_rad_s``), so
        a scan is taken every ``scan_every_rad`` of the turn."""
        mot = self.config.motion
        self._pause_s += mot.recovery_s
        if mot.recovery_turn:
            self._recovery_turn_rad = 2.0 * math.pi

    def _replan(self) -> None:
        """Find frontiers, plan to all of them from the robot, let the strategy choose, set the path.

        Planning runs on blocks of ``k x k`` cells (``k = round(plan_resolution_m /
        resolution_m)``); a block is traversable when all its cells are free and clear of
        known obstacles by the robot radius.
        """
        t0 = time.perf_counter()
        try:
            self._replan_inner()
        finally:
            self._timing["replan_s"] += time.perf_counter() - t0

    def _replan_inner(self) -> None:
        mot = self.config.motion
        k = self._k
        self._counters["goal_selections"] += 1
        self._since_replan_s = 0.0
        self._escape_from = None
        # a goal reached while its frontier is still there cannot be observed: blacklist it
        if self._goal_reached and self._goal_rc is not None and self._front[self._goal_rc]:
            self._blacklist_goal()
        self._goal_reached = False
        st = self._stats
        rows, cols = self._cells.shape
        r0 = (max(0, int(st[ST_R0]) - 1) // k) * k
        c0 = (max(0, int(st[ST_C0]) - 1) // k) * k
        r1, c1 = min(rows, int(st[ST_R1]) + 1), min(cols, int(st[ST_C1]) + 1)
        t0 = time.perf_counter()
        p_rows, p_cols, p_starts, _ = self._groups
        p_goal = self._goal_in
        g_rows, g_cols, g_starts, g_box, g_src = regroup_frontiers(self._front, self._ftile, self._frow, self._fdirty,
                                                                   r0, r1, c0, c1, *self._groups)
        self._groups = (g_rows, g_cols, g_starts, g_box)
        f_rows, f_cols, f_starts, f_goals, picked, self._goal_in = select_groups(
            g_rows, g_cols, g_starts, self._min_cells, self._bl_mask, g_src, self._goal_in, not self._bl_changed)
        self._bl_changed = False
        nearest_only = bool(getattr(self.strategy, "nearest_only", False))
        if nearest_only:  # only the nearest-frontier wavefront reads the counts
            update_target_counts(self._tcount, k, p_rows, p_cols, p_starts, p_goal, g_rows, g_cols, g_starts,
                                 self._goal_in, g_src)
        fset = _FrontierSet(f_rows, f_cols, f_starts, f_goals, self._res, boxes=g_box[picked])
        self._fset = fset
        self._timing["frontier_s"] += time.perf_counter() - t0
        if len(fset) == 0:
            self._finish()
            return
        # one wavefront over the planner blocks (the whole block grid: blocks outside the known
        # box are never enterable, so the field is that of the known box); a frontier is reached
        # through its traversable blocks
        rr, rc = self._robot_rc()
        sb_r, sb_c = rr // k, rc // k
        slack = float(getattr(self.strategy, "tie_tolerance_m", 0.0)) if nearest_only else 0.0
        step_m = self._res * k
        escape_m = mot.robot_radius_m + 2.0 * self._res * k
        dists, arg = self._frontier_field(BF_ESCAPE, sb_r, sb_c, step_m, escape_m, fset, nearest_only, slack,
                                          probe=self._probe_unreachable)
        reachable = np.flatnonzero(np.isfinite(dists))
        self._probe_unreachable = reachable.size == 0
        if reachable.size == 0:
            # stuck next to an obstacle (or boxed in by map noise): recovery behaviour, then leave
            # through any free block within a metre
            dists, arg = self._frontier_field(BF_FREE, sb_r, sb_c, step_m, 1.0, fset, nearest_only, slack, probe=True)
            reachable = np.flatnonzero(np.isfinite(dists))
            if reachable.size == 0:
                if self.config.frontiers.attempt_unreachable:
                    self._attempt_unreachable(fset, rr, rc)
                else:
                    self._finish()
                return
            self._counters["recoveries"] += 1
            self._start_recovery()
            self._escape_from = (self._x, self._y)
        cand = [fset.get(int(i)) for i in reachable]
        obs = Observation(grid=self.grid, pose=self.pose, time_s=self._time_s, distance_m=self._distance_m,
                          frontiers=fset.all, n_frontiers=len(fset), area_fraction=self.area_fraction)
        choice = self.strategy.select(cand, dists[reachable], obs)
        if not (isinstance(choice, (int, np.integer)) and 0 <= int(choice) < len(cand)):
            raise SimulationError(f"strategy {self.strategy_name!r} returned {choice!r}, not an index "
                                  f"into {len(cand)} frontiers")
        idx = int(reachable[int(choice)])
        j = int(arg[idx])
        goal = (int(f_rows[j]), int(f_cols[j]))
        path_b = descend(self._dist, goal[0] // k, goal[1] // k)
        if path_b.shape[0] == 0:
            raise SimulationError("planner: no descent along a finite distance field (internal error)")
        old = self._goal_rc
        if old is None or math.hypot(goal[0] - old[0], goal[1] - old[1]) * self._res > 1.0:
            self._pause_s += mot.plan_pause_s
            self._counters["new_goals"] += 1
        self._goal_rc = goal
        # straighten the grid path over blocks the robot may use (as a smoothing local planner):
        # traversable ones, and escape ones near the start
        keep = shortcut_path_usable(path_b, self._bflags, self._dist, escape_m, _SHORTCUT_LOOKAHEAD)
        self._set_path(path_b[keep])

    def _attempt_unreachable(self, fset: _FrontierSet, robot_r: int, robot_c: int) -> None:
        """explore_lite's way with a frontier it cannot reach: send the nearest one (straight
        line to its goal cell), wait for move_base to give up (``recovery_s``), blacklist it."""
        g = fset.goals
        d2 = (fset.rows[g] - robot_r) ** 2 + (fset.cols[g] - robot_c) ** 2
        i = int(np.argmin(d2))
        self._goal_rc = (int(fset.rows[g[i]]), int(fset.cols[g[i]]))
        self._counters["unreachable_attempts"] += 1
        self._blacklist_goal()

    def _frontier_field(self, escape_bit: int, start_r: int, start_c: int, step_m: float, escape_m: float,
                        fset: _FrontierSet, nearest_only: bool, slack_m: float, *,
                        probe: bool) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """The wavefront from the start block and every frontier's distance and closest cell.

        With ``probe`` (the latest search reached no frontier), first try to prove from the
        frontiers' side that none is reachable (:func:`targets_unreachable`; then every distance
        is inf, as the wavefront would find after flooding all the robot can reach)."""
        k = self._k
        if probe:
            radius = int(math.floor(escape_m / step_m)) + 3
            if targets_unreachable(self._bflags, fset.rows, fset.cols, k, start_r, start_c, radius,
                                   _PROOF_MAX_VISITS, self._proof_stamp, self._proof_queue):
                n = int(self._plan_state[0])
                self._dist.reshape(-1)[self._touched[:n]] = np.inf
                self._plan_state[0] = 0
                return np.full(len(fset), np.inf), fset.starts[:-1].copy()
        self._plan_field(escape_bit, start_r, start_c, step_m, escape_m, fset.rows, fset.cols, nearest_only, slack_m)
        return frontier_distances_boxed(self._dist, self._bflags, fset.rows, fset.cols, fset.starts, k,  # type: ignore[no-any-return]
                                        fset.boxes, self._settled)

    def _plan_field(self, escape_bit: int, start_r: int, start_c: int, step_m: float, escape_m: float,
                    f_rows: NDArray[np.int64], f_cols: NDArray[np.int64], nearest_only: bool, slack_m: float) -> None:
        """Fill ``self._dist`` and ``self._settled`` (see :func:`~mapcomplete.sim.kernels.planning.plan_field`),
        growing the queues when they overflow."""
        if self._settled.shape[0] < f_rows.shape[0] + 1:
            self._settled = np.empty(2 * f_rows.shape[0] + 1, np.int64)
        tcount = self._tcount if nearest_only else None
        while not plan_field(self._bflags, escape_bit, start_r, start_c, step_m, escape_m, f_rows, f_cols, self._k,
                               nearest_only, slack_m, self._dist, self._touched, self._plan_state,
                               self._queue_dist, self._queue_idx, self._settled, tcount):
            cap = 2 * self._queue_dist.shape[1]
            self._queue_dist = np.empty((2, cap))
            self._queue_idx = np.empty((2, cap), np.int64)

    def _set_path(self, path_b: NDArray[np.int64]) -> None:
        """Waypoints (local metres) at the centres of the path's corner blocks (whole block grid),
        split into legs of at most ``waypoint_spacing_m``."""
        self._set_waypoints(path_waypoints(path_b, self._k, self._res, self.config.motion.waypoint_spacing_m))
        if path_b.shape[0] <= 1:
            self._set_waypoints(np.zeros((0, 2)))
            self._goal_reached = True

    def _finish(self) -> None:
        self._terminated = True
        self._goal_rc = None
        self._set_waypoints(np.zeros((0, 2)))
        self._speed = 0.0
        self._pause_s = 0.0
        self._recovery_turn_rad = 0.0
