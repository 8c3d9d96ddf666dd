"""Start poses other than an environment's own: where else a robot could begin its exploration.

An environment carries one start pose (a generated building's chosen start, or the most open
spot of an imported plan). Real robots start wherever they were switched on: in a corridor,
at a docking station, in the middle of a large hall. :func:`sample_start` draws such a pose,
so that a benchmark can cover more than one start per building.
"""

from __future__ import annotations

import math

import numpy as np

from mapcomplete._validation import check_positive_finite
from mapcomplete.envs.environment import Environment
from mapcomplete.envs.reachability import radius_cells, reachable_free_space
from mapcomplete.errors import FloorPlanError
from mapcomplete.grid import Pose2D

__all__ = ["START_MODES", "sample_start"]

#: how a run's start pose is chosen: the environment's own, or drawn by :func:`sample_start`
START_MODES = ("env", "random")


def sample_start(env: Environment, *, rng: np.random.Generator, robot_radius_m: float) -> Pose2D:
    """A start pose drawn uniformly over the valid robot centres reachable from ``env.start``.

    A valid centre is a free cell whose disc of ``robot_radius_m`` lies in the free space; the
    reachable ones are those 4-connected to the environment's start centre (the robot can get
    there, so the explored building is the same). The yaw is uniform in [-pi, pi). Raises
    :class:`~mapcomplete.errors.FloorPlanError` when the environment's own start is no valid
    centre for that radius.
    """
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng: expected a numpy.random.Generator, got {type(rng).__name__}")
    radius_m = check_positive_finite("robot_radius_m", robot_radius_m, exc=FloorPlanError)
    grid = env.grid
    r, c = (int(v) for v in grid.world_to_cell(env.start.x, env.start.y))
    try:
        reach = reachable_free_space(env.free_mask, (r, c), radius_cells(radius_m, grid.resolution_m))
    except FloorPlanError as exc:
        raise FloorPlanError(f"environment {env.name}: {exc}") from None
    cells = np.flatnonzero(reach.centres.ravel())
    i = int(cells[int(rng.integers(cells.size))])
    x, y = grid.cell_to_world(i // grid.shape[1], i % grid.shape[1])
    return Pose2D(float(x), float(y), float(rng.uniform(-math.pi, math.pi)))
