"""Occupancy-grid core: cell states, the grid value type and ROS data conversion."""

from mapcomplete.grid.cells import CELL_DTYPE, MODEL_VALUE, Cell
from mapcomplete.grid.occupancy import OccupancyGrid, Pose2D, as_cells
from mapcomplete.grid.ros import ROS_FREE, ROS_OCCUPIED, ROS_UNKNOWN, from_ros_data, to_ros_data

__all__ = [
    "Cell",
    "CELL_DTYPE",
    "MODEL_VALUE",
    "OccupancyGrid",
    "Pose2D",
    "as_cells",
    "from_ros_data",
    "to_ros_data",
    "ROS_FREE",
    "ROS_OCCUPIED",
    "ROS_UNKNOWN",
]
