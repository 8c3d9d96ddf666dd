"""Free space a disc robot can reach: disc erosion/dilation and connected components.

The robot is a disc of radius ``r`` metres. On a grid of resolution ``res`` its
footprint is the *discrete disc* ``{(di, dj): di² + dj² <= (r / res)²}``.

* A cell is a valid robot centre when the footprint centred on it lies in the
  free space (binary erosion by the disc).
* The robot reaches the centres 4-connected to the start centre.
* The cells it can sweep are those centres dilated by the disc; these are the
  ground-truth free cells of an environment.

Erosion and dilation are decomposed into a few separable rectangle filters
(``scipy.ndimage.minimum_filter1d``/``maximum_filter1d``), which is exact for the
discrete disc and far faster than a 2-D footprint or a distance transform.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage as ndi

from mapcomplete.errors import FloorPlanError

__all__ = [
    "disc_offsets",
    "disc_rectangles",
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
    return np.floor(np.sqrt(np.maximum(radius * radius - dy * dy, 0.0)) + 1e-9).astype(np.int64)


def disc_structure(radius: float) -> NDArray[np.bool_]:
    """The discrete disc as a ``[2R+1, 2R+1]`` boolean footprint (for tests and small maps)."""
    rmax = int(np.floor(radius + 1e-9))
    d = np.arange(-rmax, rmax + 1)
    return (d[:, None] ** 2 + d[None, :] ** 2) <= radius * radius + 1e-9


def disc_rectangles(radius: float) -> list[tuple[int, int]]:
    """The disc as a union of centred rectangles ``(half_height, half_width)``."""
    w = disc_offsets(radius)
    rects: list[tuple[int, int]] = []
    for width in sorted(set(w.tolist()), reverse=True):
        half_height = int(np.max(np.flatnonzero(w >= width)))
        rects.append((half_height, int(width)))
    return rects


def _rect_filter(mask: NDArray[np.uint8], hh: int, hw: int, *, erode: bool) -> NDArray[np.uint8]:
    f = ndi.minimum_filter1d if erode else ndi.maximum_filter1d
    out = mask
    if hw > 0:
        out = f(out, 2 * hw + 1, axis=1, mode="constant", cval=0)
    if hh > 0:
        out = f(out, 2 * hh + 1, axis=0, mode="constant", cval=0)
    return out


def disc_erode(mask: NDArray[np.bool_], radius: float) -> NDArray[np.bool_]:
    """Cells whose disc of ``radius`` cells lies in ``mask`` (outside the array counts as not in it)."""
    m = np.ascontiguousarray(mask, dtype=np.uint8)
    rects = disc_rectangles(radius)
    out = _rect_filter(m, *rects[0], erode=True)
    for hh, hw in rects[1:]:
        np.minimum(out, _rect_filter(m, hh, hw, erode=True), out=out)
    return out.astype(bool)


def disc_dilate(mask: NDArray[np.bool_], radius: float) -> NDArray[np.bool_]:
    """Cells within the disc of ``radius`` cells of some cell of ``mask``."""
    m = np.ascontiguousarray(mask, dtype=np.uint8)
    rects = disc_rectangles(radius)
    out = _rect_filter(m, *rects[0], erode=False)
    for hh, hw in rects[1:]:
        np.maximum(out, _rect_filter(m, hh, hw, erode=False), out=out)
    return out.astype(bool)


@dataclass(frozen=True)
class Reachability:
    """Result of :func:`reachable_free_space`."""

    free: NDArray[np.bool_]
    """Cells the robot can sweep from the start (ground-truth free space)."""
    centres: NDArray[np.bool_]
    """Valid robot centres reachable from the start."""
    pocket_count: int
    """Connected pockets of free cells the robot cannot sweep."""
    pocket_cells: int
    """Number of free cells in those pockets."""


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
    labels, _ = ndi.label(valid, structure=_FOUR)
    centres = labels == labels[r, c]
    swept = disc_dilate(centres, radius) & free
    rest = free & ~swept
    if rest.any():
        _, count = ndi.label(rest, structure=np.ones((3, 3), bool))
        pockets = int(count)
    else:
        pockets = 0
    return Reachability(swept, centres, pockets, int(np.count_nonzero(rest)))
