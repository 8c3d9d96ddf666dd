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
from mapcomplete.mapio._limits import MAX_CELLS, short_repr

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


def _member_header(zf: zipfile.ZipFile, name: str) -> tuple[tuple[int, ...], np.dtype[Any]] | None:
    """``(shape, dtype)`` from the ``.npy`` header of member ``name`` (``None`` when absent), no data read."""
    member = f"{name}.npy"
    if member not in zf.namelist():
        return None
    with zf.open(member) as fh:
        version = np.lib.format.read_magic(fh)
        if version == (1, 0):
            shape, _, dtype = np.lib.format.read_array_header_1_0(fh)
        elif version == (2, 0):
            shape, _, dtype = np.lib.format.read_array_header_2_0(fh)
        else:
            raise ValueError(f"array {name!r}: unsupported .npy format version {version}")
    return tuple(int(n) for n in shape), dtype


def _check_headers(src: Path) -> None:
    """Refuse arrays too large to load, from their headers alone (a small zip can inflate to gigabytes)."""
    with zipfile.ZipFile(src) as zf:
        cells = _member_header(zf, "cells")
        if cells is not None:
            shape, dtype = cells
            n = int(np.prod(shape, dtype=object))
            if n > MAX_CELLS or dtype.itemsize > 8:
                dims = " x ".join(str(d) for d in shape)
                raise MapFileError(
                    f"{src}: cells array of {dims} ({dtype}) is too large (the limit is {MAX_CELLS} cells)"
                )
        for name, expected in (("resolution_m", ()), ("origin", (3,))):
            header = _member_header(zf, name)
            if header is not None and header[0] != expected:
                raise MapFileError(f"{src}: {name} must have shape {expected}, got shape {short_repr(header[0])}")


def _real(dtype: np.dtype[Any]) -> bool:
    return dtype.kind in "iuf"


def load_npz(path: str | os.PathLike[str]) -> OccupancyGrid:
    """Read a grid written by :func:`save_npz`.

    Array sizes are checked from the ``.npy`` headers before anything is
    decompressed: ``cells`` may hold at most :data:`MAX_CELLS` cells,
    ``resolution_m`` must be a scalar and ``origin`` 3 numbers, all real.
    """
    src = Path(path)
    try:
        _check_headers(src)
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
    except (RuntimeError, NotImplementedError) as exc:  # zipfile: an encrypted member, an unknown compression
        raise MapFileError(f"{src}: cannot read npz: {exc}") from None
    if resolution.shape != () or origin.shape != (3,):
        raise MapFileError(f"{src}: resolution_m must be a scalar and origin 3 numbers")
    if not _real(resolution.dtype):
        raise MapFileError(f"{src}: resolution_m must be a real number, got dtype {resolution.dtype}")
    if not _real(origin.dtype):
        raise MapFileError(f"{src}: origin must be 3 real numbers, got dtype {origin.dtype}")
    try:
        return OccupancyGrid(cells, float(resolution), Pose2D(*(float(v) for v in origin)))
    except GridError as exc:
        raise MapFileError(f"{src}: {exc}") from None
