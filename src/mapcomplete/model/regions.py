"""Regions of interest in a saliency heat map, and frontiers ranked by saliency.

Pure numpy/scipy (no torch), so the simulator, the evaluation and the CLI can
use it on any heat map given in a grid's frame (``[rows, cols]``, values >= 0).

* :func:`extract_regions` — connected blobs (8-connectivity) of the cells whose
  heat is at least ``threshold`` times the map's maximum, at least
  ``min_area_m2`` large, each with its centroid and peak in the map frame
  (metres, via :meth:`OccupancyGrid.cell_to_world`), its area (m²) and its
  score (the highest heat inside it), sorted by score, best first.
* :func:`rank_frontiers` — every frontier scored by the highest heat within
  ``radius_m`` of any of its cells (or the mean, ``reduce="mean"``), sorted by
  score, best first.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any, Literal, Protocol

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from mapcomplete._validation import check_fraction, check_positive_finite
from mapcomplete.errors import GridError
from mapcomplete.grid import OccupancyGrid

__all__ = ["Region", "RankedFrontier", "FrontierLike", "extract_regions", "rank_frontiers", "check_heat"]

_EIGHT = np.ones((3, 3), dtype=bool)


class FrontierLike(Protocol):
    """What :func:`rank_frontiers` needs of a frontier (``mapcomplete.sim`` frontiers fit)."""

    @property
    def cells(self) -> Any: ...  # (N, 2) int (row, col)

    @property
    def goal(self) -> Any: ...  # (row, col)

    @property
    def size_m(self) -> float: ...


@dataclass(frozen=True)
class Region:
    """A connected blob of high saliency.

    ``centroid_*`` is the mean position of the blob's cells and ``peak_*`` the
    centre of its hottest cell, both in the map frame (metres). ``score`` is the
    highest heat in the blob, ``mean_heat`` its mean. ``bbox`` is
    ``(row0, row1, col0, col1)``, half-open, in grid cells.
    """

    centroid_x_m: float
    centroid_y_m: float
    peak_x_m: float
    peak_y_m: float
    area_m2: float
    score: float
    mean_heat: float
    n_cells: int
    bbox: tuple[int, int, int, int]

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["bbox"] = list(self.bbox)
        return d


@dataclass(frozen=True)
class RankedFrontier:
    """A frontier with the saliency around it.

    ``index`` is the frontier's position in the list given to :func:`rank_frontiers`;
    ``goal_*`` is its goal cell's centre in the map frame (metres).
    """

    index: int
    goal_x_m: float
    goal_y_m: float
    goal_row: int
    goal_col: int
    size_m: float
    score: float

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def check_heat(heat: Any, grid: OccupancyGrid, *, name: str = "heat") -> NDArray[np.float32]:
    """``heat`` as a float32 [rows, cols] array of the grid's shape with finite values >= 0."""
    if not isinstance(grid, OccupancyGrid):
        raise GridError(f"grid: expected an OccupancyGrid, got {type(grid).__name__}")
    h = np.asarray(heat, dtype=np.float32)
    if h.shape != grid.shape:
        raise GridError(f"{name}: expected shape {grid.shape} (the grid's [rows, cols]), got {h.shape}")
    if not np.all(np.isfinite(h)):
        raise GridError(f"{name}: contains NaN or infinite values")
    if h.size and float(h.min()) < 0.0:
        raise GridError(f"{name}: values must be >= 0, got minimum {float(h.min())}")
    return h


def extract_regions(
    heat: Any,
    grid: OccupancyGrid,
    *,
    threshold: float = 0.5,
    min_area_m2: float = 0.25,
) -> list[Region]:
    """Connected high-saliency blobs of ``heat`` ([rows, cols] in ``grid``'s frame).

    A cell belongs to a blob when its heat is > 0 and at least ``threshold`` × the
    map's maximum heat (``threshold`` in [0, 1]); blobs are 8-connected; blobs
    smaller than ``min_area_m2`` (m², >= 0) are dropped. Sorted by score (peak
    heat), then by area, best first. An all-zero heat map has no region.
    """
    h = check_heat(heat, grid)
    thr = check_fraction("threshold", threshold)
    min_area = check_nonnegative_finite("min_area_m2", min_area_m2)
    top = float(h.max())
    if top <= 0.0:
        return []
    mask = (h > 0.0) & (h >= thr * top)
    labels, n = ndimage.label(mask, structure=_EIGHT)
    if n == 0:
        return []
    idx = np.arange(1, n + 1)
    counts = np.bincount(labels.ravel(), minlength=n + 1)[1:]
    cell_m2 = grid.cell_area_m2
    rr, cc = np.indices(h.shape)
    mean_r = ndimage.mean(rr, labels, idx)
    mean_c = ndimage.mean(cc, labels, idx)
    peak = ndimage.maximum(h, labels, idx)
    mean_h = ndimage.mean(h, labels, idx)
    peak_pos = ndimage.maximum_position(h, labels, idx)
    slices = ndimage.find_objects(labels)
    cx, cy = grid.cell_to_world(np.asarray(mean_r), np.asarray(mean_c))
    px, py = grid.cell_to_world(
        np.array([p[0] for p in peak_pos], float), np.array([p[1] for p in peak_pos], float)
    )
    regions: list[Region] = []
    for k in range(n):
        area = float(counts[k]) * cell_m2
        if area < min_area:
            continue
        sl = slices[k]
        if sl is None:  # cannot happen: labels 1..n all exist
            continue
        regions.append(
            Region(
                centroid_x_m=float(cx[k]),
                centroid_y_m=float(cy[k]),
                peak_x_m=float(px[k]),
                peak_y_m=float(py[k]),
                area_m2=area,
                score=float(peak[k]),
                mean_heat=float(mean_h[k]),
                n_cells=int(counts[k]),
                bbox=(int(sl[0].start), int(sl[0].stop), int(sl[1].start), int(sl[1].stop)),
            )
        )
    regions.sort(key=lambda r: (-r.score, -r.area_m2, r.bbox))
    return regions


def check_nonnegative_finite(name: str, value: Any) -> float:
    """``value`` as a float, raising :class:`GridError` unless it is a finite number >= 0."""
    if isinstance(value, bool):
        raise GridError(f"{name}: expected a finite number >= 0, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise GridError(f"{name}: expected a finite number >= 0, got {value!r}") from None
    if not (math.isfinite(v) and v >= 0.0):
        raise GridError(f"{name}: expected a finite number >= 0, got {value!r}")
    return v


def _disk(radius_cells: int) -> NDArray[np.bool_]:
    r = np.arange(-radius_cells, radius_cells + 1)
    return (r[:, None] ** 2 + r[None, :] ** 2) <= radius_cells * radius_cells


def rank_frontiers(
    heat: Any,
    frontiers: Sequence[FrontierLike],
    grid: OccupancyGrid,
    *,
    radius_m: float = 1.0,
    reduce: Literal["max", "mean"] = "max",
) -> list[RankedFrontier]:
    """Score each frontier by the heat within ``radius_m`` (m) of its cells; best first.

    The neighbourhood of a frontier is every grid cell whose centre lies within
    ``radius_m`` of the centre of one of the frontier's cells (a disk of
    ``round(radius_m / resolution_m)`` cells around each). ``reduce`` picks the
    highest (``"max"``, default) or the mean heat of that neighbourhood. Ties keep
    the input order.
    """
    h = check_heat(heat, grid)
    radius = check_positive_finite("radius_m", radius_m)
    if reduce not in ("max", "mean"):
        raise GridError(f"reduce: expected 'max' or 'mean', got {reduce!r}")
    rad_cells = int(round(radius / grid.resolution_m))
    disk = _disk(rad_cells)
    rows, cols = grid.shape
    ranked: list[RankedFrontier] = []
    for i, f in enumerate(frontiers):
        cells = np.asarray(f.cells, dtype=np.int64).reshape(-1, 2)
        if cells.shape[0] == 0:
            raise GridError(f"frontiers[{i}]: has no cell")
        if not bool(grid.contains(cells[:, 0], cells[:, 1]).all()):
            raise GridError(f"frontiers[{i}]: has cells outside the grid of shape {grid.shape}")
        goal = np.asarray(f.goal, dtype=np.int64).reshape(-1)
        if goal.shape != (2,):
            raise GridError(f"frontiers[{i}].goal: expected (row, col), got {f.goal!r}")
        r0 = max(0, int(cells[:, 0].min()) - rad_cells)
        r1 = min(rows, int(cells[:, 0].max()) + rad_cells + 1)
        c0 = max(0, int(cells[:, 1].min()) - rad_cells)
        c1 = min(cols, int(cells[:, 1].max()) + rad_cells + 1)
        local = np.zeros((r1 - r0, c1 - c0), dtype=bool)
        local[cells[:, 0] - r0, cells[:, 1] - c0] = True
        if rad_cells > 0:
            local = ndimage.binary_dilation(local, structure=disk)
        vals = h[r0:r1, c0:c1][local]
        score = float(vals.max()) if reduce == "max" else float(vals.mean())
        gx, gy = grid.cell_to_world(goal[0], goal[1])
        ranked.append(
            RankedFrontier(
                index=i,
                goal_x_m=float(gx),
                goal_y_m=float(gy),
                goal_row=int(goal[0]),
                goal_col=int(goal[1]),
                size_m=float(f.size_m),
                score=score,
            )
        )
    ranked.sort(key=lambda r: (-r.score, r.index))
    return ranked
