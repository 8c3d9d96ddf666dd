"""What the robot knows after a step: :class:`Observation`.

Its own module so that the explorer (which makes observations) and the strategies (which
read them) both import it, and neither imports the other.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cached_property

from mapcomplete.errors import SimulationError
from mapcomplete.grid import OccupancyGrid, Pose2D
from mapcomplete.sim.frontiers import Frontier

__all__ = ["Observation"]


class Observation:
    """What the robot knows after a step.

    ``grid`` is the partial map (an :class:`OccupancyGrid` with the shape and frame of
    ``env.grid``); ``pose`` the robot's world pose; ``time_s`` simulated time;
    ``distance_m`` distance driven; ``frontiers`` the frontiers (>= the minimum size,
    not blacklisted) found at the latest goal selection and ``n_frontiers`` their
    number; ``area_fraction`` the known cells inside the ground-truth free space over
    the number of ground-truth free cells.
    """

    def __init__(self, *, grid: OccupancyGrid | Callable[[], OccupancyGrid], pose: Pose2D, time_s: float,
                 distance_m: float, frontiers: list[Frontier] | Callable[[], list[Frontier]],
                 area_fraction: float, n_frontiers: int | None = None) -> None:
        if isinstance(grid, OccupancyGrid):
            self.__dict__["grid"] = grid
        else:
            self._grid_factory = grid
        self.pose = pose
        self.time_s = float(time_s)
        self.distance_m = float(distance_m)
        if callable(frontiers):
            # built on first access (``n_frontiers`` must then be given)
            if n_frontiers is None:
                raise SimulationError("Observation: n_frontiers is required with a frontier factory")
            self._frontier_factory = frontiers
            self.n_frontiers = int(n_frontiers)
        else:
            self.__dict__["frontiers"] = frontiers
            self.n_frontiers = len(frontiers)
        self.area_fraction = float(area_fraction)

    @cached_property
    def grid(self) -> OccupancyGrid:
        return self._grid_factory()

    @cached_property
    def frontiers(self) -> list[Frontier]:
        return self._frontier_factory()

    def __repr__(self) -> str:
        return (f"Observation(time_s={self.time_s:.1f}, pose={self.pose.as_tuple()}, "
                f"distance_m={self.distance_m:.2f}, n_frontiers={self.n_frontiers}, "
                f"area_fraction={self.area_fraction:.4f})")
