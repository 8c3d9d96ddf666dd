"""mapcomplete: how complete is a robot's occupancy-grid map, and when should exploration stop?

The light core (grid, map files) is imported eagerly; the model API is loaded
on first use so that ``import mapcomplete`` does not import torch::

    from mapcomplete import CompletenessEstimator, load_map

    estimator = CompletenessEstimator.load()          # the shipped model
    prediction = estimator.predict(load_map("map.yaml"))
    print(prediction.p_explored, prediction.explored, prediction.area_fraction)
"""

from __future__ import annotations

from typing import Any

from mapcomplete._version import __version__
from mapcomplete.errors import MapCompleteError
from mapcomplete.grid import Cell, OccupancyGrid, Pose2D
from mapcomplete.mapio import load_map, save_ros_map

__all__ = [
    "__version__",
    "Cell",
    "OccupancyGrid",
    "Pose2D",
    "MapCompleteError",
    "load_map",
    "save_ros_map",
    "CompletenessEstimator",
    "Prediction",
    "compute_saliency",
]

_LAZY = {
    "CompletenessEstimator": "mapcomplete.model.infer",
    "Prediction": "mapcomplete.model.infer",
    "compute_saliency": "mapcomplete.model.saliency",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'mapcomplete' has no attribute {name!r}")
