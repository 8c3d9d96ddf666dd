"""Lossless ``.npz`` storage of one :class:`OccupancyGrid` (with optional extra arrays)."""

from __future__ import annotations

import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from mapcomplete._io import atomic_save_npz
from mapcomplete.errors import GridError, MapFileError
from mapcomplete.grid import OccupancyGrid, Pose2D

__all__ = ["save_npz", "load_npz", "FORMAT_VERSION"]

FORMAT_VERSION = 1
_RESERVED = {"cells", "resolution_m", "origin", "format_version"}


def save_npz(grid: OccupancyGrid, path: str | os.PathLike[str], **extra: Any) -> Path:
    """Write ``grid`` (and ``extra`` arrays) compressed to ``path`` atomically."""
    target = Path(path)
    clash = _RESERVED & set(extra)
    if clash:
        raise MapFileError(f"{target}: extra array names {sorted(clash)} are reserved")
    atomic_save_npz(
        target,
        cells=grid.cells,
        resolution_m=np.float64(grid.resolution_m),
        origin=np.array(grid.origin.as_tuple(), np.float64),
        format_version=np.int64(FORMAT_VERSION),
        **extra,
    )
    return target


def load_npz(path: str | os.PathLike[str]) -> OccupancyGrid:
    """Read a grid written by :func:`save_npz`."""
    src = Path(path)
    try:
        with np.load(src, allow_pickle=False) as data:
            missing = [k for k in ("cells", "resolution_m", "origin") if k not in data.files]
            if missing:
                raise MapFileError(f"{src}: not a mapcomplete map file (missing arrays {missing})")
            cells = data["cells"]
            resolution = data["resolution_m"]
            origin = data["origin"]
    except MapFileError:
        raise
    except FileNotFoundError:
        raise MapFileError(f"{src}: file not found") from None
    except (OSError, ValueError, zipfile.BadZipFile, EOFError, KeyError) as exc:
        raise MapFileError(f"{src}: cannot read npz: {exc}") from None
    if resolution.shape != () or origin.shape != (3,):
        raise MapFileError(f"{src}: resolution_m must be a scalar and origin 3 numbers")
    try:
        return OccupancyGrid(cells, float(resolution), Pose2D(*(float(v) for v in origin)))
    except GridError as exc:
        raise MapFileError(f"{src}: {exc}") from None
