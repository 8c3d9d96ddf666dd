"""Free space a disc robot can reach: disc erosion/dilation and connected components.

The robot is a disc of radius ``r`` metres. On a grid of resolution ``res`` its
footprint is the *discrete disc* ``{(di, dj): di² + dj² <= (r / res)²}``.

* A cell is a valid robot centre when the footprint centred on it lies in the
  free space (binary erosion by the disc).
* The robot reaches the centres 4-connected to the start centre.
* The cells it can sweep are those centres dilated by the disc; these are the
  ground-truth free cells of an environment.

Erosion and dilation are exact for the discrete disc and run in numba: a
per-row distance to the nearest blocking cell, then ``2R + 1`` contiguous row
comparisons per row — much faster than a 2-D footprint filter or a distance transform.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray
from scipy import ndimage as ndi

from mapcomplete.errors import FloorPlanError

__all__ = [
    "disc_offsets",
    "disc_erode",
    "disc_dilate",
    "disc_structure",
    "Reachability",
    "reachable_free_space",
    "radius_cells",
]

_FOUR = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], dtype=bool)


def radius_cells(radius_m: float, resolution_m: float) -> float:
    """The robot radius in cells (a float; the disc is ``di² + dj² <= value²``)."""
    return float(radius_m) / float(resolution_m)


def disc_offsets(radius: float) -> NDArray[np.int64]:
    """Half-widths ``w[dy]`` of the discrete disc for ``dy = 0 .. floor(radius)``."""
    rmax = int(np.floor(radius + 1e-9))
    dy = np.arange(rmax + 1)
    half: NDArray[np.int64] = np.floor(np.sqrt(np.maximum(radius * radius - dy * dy, 0.0)) + 1e-9).astype(np.int64)
    return half


def disc_structure(radius: float) -> NDArray[np.bool_]:
    """The discrete disc as a ``[2R+1, 2R+1]`` boolean footprint (for tests and small maps)."""
    rmax = int(np.floor(radius + 1e-9))
    d = np.arange(-rmax, rmax + 1)
    return (d[:, None] ** 2 + d[None, :] ** 2) <= radius * radius + 1e-9


@njit(cache=True)
def _row_distance(mask: NDArray[np.bool_], target: bool) -> NDArray[np.int32]:
    """Per row, the distance in columns to the nearest cell equal to ``target`` (large if none).

    For ``target`` False, the columns just outside the array count as such cells.
    """
    rows, cols = mask.shape
    big = np.int32(1 << 29)
    out = np.empty((rows, cols), np.int32)
    for r in range(rows):
        last = -1 if not target else -big
        for c in range(cols):
            if mask[r, c] == target:
                last = c
            out[r, c] = c - last
        last = cols if not target else cols + big
        for c in range(cols - 1, -1, -1):
            if mask[r, c] == target:
                last = c
            d = last - c
            if d < out[r, c]:
                out[r, c] = d
    return out


@njit(cache=True)
def _disc_erode(mask: NDArray[np.bool_], half_widths: NDArray[np.int64]) -> NDArray[np.bool_]:
    # row by row, AND over the disc's rows; the inner loop runs along a contiguous row
    rows, cols = mask.shape
    reach = half_widths.shape[0] - 1
    dist = _row_distance(mask, False)
    out = np.zeros((rows, cols), np.bool_)
    for r in range(reach, rows - reach):
        for c in range(cols):
            out[r, c] = True
        for dy in range(-reach, reach + 1):
            h = half_widths[abs(dy)]
            for c in range(cols):
                out[r, c] &= dist[r + dy, c] > h
    return out


@njit(cache=True)
def _disc_dilate(mask: NDArray[np.bool_], half_widths: NDArray[np.int64]) -> NDArray[np.bool_]:
    rows, cols = mask.shape
    reach = half_widths.shape[0] - 1
    dist = _row_distance(mask, True)
    out = np.zeros((rows, cols), np.bool_)
    for r in range(rows):
        for dy in range(-reach, reach + 1):
            rr = r + dy
            if rr < 0 or rr >= rows:
                continue
            h = half_widths[abs(dy)]
            for c in range(cols):
                out[r, c] |= dist[rr, c] <= h
    return out


def disc_erode(mask: NDArray[np.bool_], radius: float) -> NDArray[np.bool_]:
    """Cells whose disc of ``radius`` cells lies in ``mask`` (outside the array counts as not in it)."""
    m = np.ascontiguousarray(mask, dtype=np.bool_)
    return _disc_erode(m, disc_offsets(radius))


def disc_dilate(mask: NDArray[np.bool_], radius: float) -> NDArray[np.bool_]:
    """Cells within the disc of ``radius`` cells of some cell of ``mask``."""
    m = np.ascontiguousarray(mask, dtype=np.bool_)
    return _disc_dilate(m, disc_offsets(radius))


@dataclass(frozen=True)
class Reachability:
    """Result of :func:`reachable_free_space`."""

    free: NDArray[np.bool_]
    """Cells the robot can sweep from the start (ground-truth free space)."""
    centres: NDArray[np.bool_]
    """Valid robot centres reachable from the start."""
    pocket_count: int
    """Unreachable pockets: regions where the robot fits but that it cannot reach from the start."""
    pocket_cells: int
    """Free cells the robot cannot sweep (pockets, and corners and gaps too narrow for it)."""


def reachable_free_space(
    free: NDArray[np.bool_],
    start_rc: tuple[int, int],
    radius: float,
    *,
    valid_centres: NDArray[np.bool_] | None = None,
) -> Reachability:
    """Free space swept from ``start_rc`` by a disc of ``radius`` cells.

    Raises :class:`FloorPlanError` when the start cell is no valid robot centre
    (outside the array, or closer than ``radius`` cells to a non-free cell).
    ``valid_centres`` may pass ``disc_erode(free, radius)`` when it is already known.
    """
    valid = disc_erode(free, radius) if valid_centres is None else valid_centres
    r, c = start_rc
    if not (0 <= r < free.shape[0] and 0 <= c < free.shape[1]) or not valid[r, c]:
        raise FloorPlanError(
            f"start cell (row {r}, col {c}) is not a valid robot centre: the robot's disc of "
            f"{radius:g} cells does not fit in the free space there"
        )
    labels, count = ndi.label(valid, structure=_FOUR)
    centres = labels == labels[r, c]
    swept = disc_dilate(centres, radius) & free
    rest = free & ~swept
    return Reachability(swept, centres, int(count) - 1, int(np.count_nonzero(rest)))
