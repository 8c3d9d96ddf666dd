"""mapcomplete: how complete is a robot's occupancy-grid map, and when should exploration stop?"""

from mapcomplete._version import __version__
from mapcomplete.errors import MapCompleteError
from mapcomplete.grid import Cell, OccupancyGrid, Pose2D

__all__ = ["__version__", "Cell", "OccupancyGrid", "Pose2D", "MapCompleteError"]
