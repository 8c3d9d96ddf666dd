"""Exception hierarchy shared by every layer of mapcomplete.

Every error that a user can cause (a bad file, a bad argument, an impossible
request) is a :class:`MapCompleteError`. The CLI prints such errors as one
``error:`` line and exits with status 2; anything else is a bug.
"""

from __future__ import annotations

__all__ = [
    "MapCompleteError",
    "GridError",
    "MapFileError",
    "BagError",
    "EnvironmentFileError",
    "FloorPlanError",
    "SimulationError",
    "NoPathError",
    "DatasetError",
    "ModelError",
    "ConfigError",
    "RegistryError",
    "EvaluationError",
    "OutputError",
]


class MapCompleteError(Exception):
    """Base class of every error raised on purpose by mapcomplete."""


class GridError(MapCompleteError, ValueError):
    """An occupancy grid or an argument about one is invalid."""


class MapFileError(MapCompleteError):
    """A map file (ROS YAML, image, npz) cannot be read or written."""


class BagError(MapCompleteError):
    """A rosbag or a directory of saved maps cannot be read."""


class EnvironmentFileError(MapCompleteError):
    """An environment directory or its metadata is missing or invalid."""


class FloorPlanError(MapCompleteError):
    """A floor plan cannot be turned into an environment."""


class SimulationError(MapCompleteError):
    """The exploration simulator was given an impossible set-up."""


class NoPathError(SimulationError):
    """No collision-free path exists between two cells."""


class DatasetError(MapCompleteError):
    """A data set directory is missing, incomplete or inconsistent."""


class ModelError(MapCompleteError):
    """A model file, checkpoint or model input is invalid."""


class ConfigError(MapCompleteError, ValueError):
    """A configuration file or value is invalid."""


class RegistryError(MapCompleteError, KeyError):
    """A name was looked up in a registry that does not hold it."""

    def __str__(self) -> str:  # KeyError quotes its message; we do not want that.
        return str(self.args[0]) if self.args else ""


class EvaluationError(MapCompleteError):
    """An evaluation was asked for on data that cannot support it."""


class OutputError(MapCompleteError):
    """An output file or folder cannot be written (a file in the way, no permission, ...)."""
