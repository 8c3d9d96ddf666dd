"""ROS integration: the completeness node and offline replay of recordings.

Nothing here imports rclpy or torch at import time. :class:`CompletenessNode`
imports rclpy when made (``python -m mapcomplete.ros2`` runs it); replay
(:func:`replay`, ``mapcomplete replay``) works from bags and map directories
without ROS installed. Both convert ``nav_msgs/OccupancyGrid`` messages with
:func:`mapcomplete.mapio.rosbag.grid_from_msg` and evaluate them with
:func:`evaluate_map_msg` / :func:`evaluate_grid`.
"""

from mapcomplete.ros2.core import (
    CompletenessSample,
    RateGate,
    Ros2UnavailableError,
    StopMonitor,
    evaluate_grid,
    evaluate_map_msg,
    image_fields,
    make_criterion,
    require_rclpy,
    saliency_image,
)
from mapcomplete.ros2.node import DEFAULT_PARAMETERS, CompletenessNode, NodeSettings
from mapcomplete.ros2.replay import (
    CSV_COLUMNS,
    MapStream,
    ReplayResult,
    open_source,
    replay,
    write_timeseries_csv,
)

__all__ = [
    "CompletenessNode",
    "CompletenessSample",
    "DEFAULT_PARAMETERS",
    "MapStream",
    "NodeSettings",
    "RateGate",
    "ReplayResult",
    "Ros2UnavailableError",
    "StopMonitor",
    "CSV_COLUMNS",
    "evaluate_grid",
    "evaluate_map_msg",
    "image_fields",
    "make_criterion",
    "open_source",
    "replay",
    "require_rclpy",
    "saliency_image",
    "write_timeseries_csv",
]
