"""One entry point that reads any supported map file by its extension."""

from __future__ import annotations

import os
from pathlib import Path

from mapcomplete.errors import GridError, MapFileError
from mapcomplete.grid import OccupancyGrid
from mapcomplete.mapio.npz import load_npz
from mapcomplete.mapio.ros_map import load_image_map, load_ros_map

__all__ = ["load_map", "IMAGE_SUFFIXES", "YAML_SUFFIXES"]

IMAGE_SUFFIXES = (".png", ".pgm", ".ppm", ".pnm", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".gif")
YAML_SUFFIXES = (".yaml", ".yml")


def load_map(
    path: str | os.PathLike[str],
    *,
    resolution_m: float | None = None,
    threshold: float | None = None,
    negate: bool = False,
) -> OccupancyGrid:
    """Read a ROS map YAML, a ``.npz`` written by mapcomplete, or an image (``resolution_m`` required)."""
    p = Path(path)
    if not p.exists():
        raise MapFileError(f"{p}: file not found")
    if p.is_dir():
        raise MapFileError(f"{p}: is a directory, not a map file")
    suffix = p.suffix.lower()
    try:
        if suffix in YAML_SUFFIXES:
            return load_ros_map(p)
        if suffix == ".npz":
            return load_npz(p)
        if suffix in IMAGE_SUFFIXES:
            if resolution_m is None:
                raise MapFileError(f"{p}: an image map needs a resolution (--resolution, metres per pixel)")
            return load_image_map(p, resolution_m=resolution_m, threshold=threshold, negate=negate)
    except GridError as exc:
        raise MapFileError(f"{p}: {exc}") from None
    raise MapFileError(
        f"{p}: unsupported map file type {suffix or '(none)'!r}; expected .yaml, .npz or an image "
        f"({', '.join(IMAGE_SUFFIXES)})"
    )
