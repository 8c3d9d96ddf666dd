"""Map files: ROS map_server YAML + image, plain floor-plan images, ``.npz``."""

from mapcomplete.mapio.load import IMAGE_SUFFIXES, YAML_SUFFIXES, load_map
from mapcomplete.mapio.npz import load_npz, save_npz
from mapcomplete.mapio.ros_map import (
    MODES,
    cells_from_pixels,
    load_image_map,
    load_ros_map,
    save_ros_map,
)

__all__ = [
    "load_map",
    "load_ros_map",
    "save_ros_map",
    "load_image_map",
    "cells_from_pixels",
    "load_npz",
    "save_npz",
    "MODES",
    "IMAGE_SUFFIXES",
    "YAML_SUFFIXES",
]
