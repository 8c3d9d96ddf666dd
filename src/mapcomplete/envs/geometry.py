"""Planar geometry and vectorised rasterisation used by the floor-plan generator.

Coordinates are metres in the map frame; a raster has cell ``(row, col)`` centred at
``((col + 0.5) * res, (row + 0.5) * res)`` (row 0 at y = 0, rows growing along +y, as
in :class:`mapcomplete.grid.OccupancyGrid` with origin ``(0, 0, 0)``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "Frame",
    "rect_polygon",
    "regular_polygon",
    "clip_polygon",
    "clip_segment",
    "polygon_area",
    "fill_polygon",
    "fill_polygon_mask",
    "HalfPlane",
]

Polygon = NDArray[np.float64]  # (n, 2) vertices, metres
HalfPlane = tuple[float, float, float]  # (nx, ny, c): points with nx*x + ny*y <= c are kept


class Frame:
    """A rigid transform from a local (wing) frame to the map frame."""

    def __init__(self, x_m: float = 0.0, y_m: float = 0.0, yaw_rad: float = 0.0) -> None:
        self.x_m = float(x_m)
        self.y_m = float(y_m)
        self.yaw_rad = float(yaw_rad)
        self._c = math.cos(self.yaw_rad)
        self._s = math.sin(self.yaw_rad)

    def points(self, xy: NDArray[np.float64]) -> NDArray[np.float64]:
        """Map local points ``(n, 2)`` to the map frame."""
        p = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        out = np.empty_like(p)
        out[:, 0] = self.x_m + self._c * p[:, 0] - self._s * p[:, 1]
        out[:, 1] = self.y_m + self._s * p[:, 0] + self._c * p[:, 1]
        return out

    def vector(self, ux: float, uy: float) -> tuple[float, float]:
        """Rotate a local direction into the map frame."""
        return (self._c * ux - self._s * uy, self._s * ux + self._c * uy)


def rect_polygon(x0: float, y0: float, x1: float, y1: float) -> Polygon:
    """The counter-clockwise polygon of the axis-aligned rectangle ``[x0, x1] x [y0, y1]``."""
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=np.float64)


def regular_polygon(cx: float, cy: float, radius_m: float, n: int, phase_rad: float = 0.0) -> Polygon:
    """A regular ``n``-gon (a circle for large ``n``) centred at ``(cx, cy)``."""
    t = phase_rad + np.arange(n) * (2.0 * math.pi / n)
    return np.stack([cx + radius_m * np.cos(t), cy + radius_m * np.sin(t)], axis=1)


def polygon_area(poly: Polygon) -> float:
    """Unsigned area of a simple polygon, m²."""
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def clip_polygon(poly: Polygon, planes: Sequence[HalfPlane]) -> Polygon:
    """Sutherland–Hodgman: ``poly`` ∩ the half-planes; an empty ``(0, 2)`` array if nothing is left."""
    pts = [tuple(p) for p in np.asarray(poly, dtype=np.float64)]
    for nx, ny, c in planes:
        if not pts:
            break
        out: list[tuple[float, float]] = []
        n = len(pts)
        for i in range(n):
            p, q = pts[i], pts[(i + 1) % n]
            dp = nx * p[0] + ny * p[1] - c
            dq = nx * q[0] + ny * q[1] - c
            if dp <= 0.0:
                out.append(p)
            if (dp <= 0.0) != (dq <= 0.0):
                t = dp / (dp - dq)
                out.append((p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])))
        pts = out
    if len(pts) < 3:
        return np.zeros((0, 2), np.float64)
    return np.array(pts, dtype=np.float64)


def clip_segment(
    p: tuple[float, float], q: tuple[float, float], planes: Sequence[HalfPlane]
) -> tuple[float, float] | None:
    """Parameter range ``(t0, t1)`` of the segment ``p + t (q - p)``, t in [0, 1], inside the half-planes."""
    t0, t1 = 0.0, 1.0
    dx, dy = q[0] - p[0], q[1] - p[1]
    for nx, ny, c in planes:
        a = nx * dx + ny * dy
        b = c - (nx * p[0] + ny * p[1])
        if abs(a) < 1e-12:
            if b < 0.0:
                return None
            continue
        t = b / a
        if a > 0.0:
            t1 = min(t1, t)
        else:
            t0 = max(t0, t)
        if t0 >= t1:
            return None
    return (t0, t1)


def _window(
    poly: Polygon, shape: tuple[int, int], resolution_m: float
) -> tuple[int, int, int, int] | None:
    lo = poly.min(axis=0) / resolution_m - 0.5
    hi = poly.max(axis=0) / resolution_m - 0.5
    c0 = max(0, int(math.ceil(lo[0])))
    c1 = min(shape[1], int(math.floor(hi[0])) + 1)
    r0 = max(0, int(math.ceil(lo[1])))
    r1 = min(shape[0], int(math.floor(hi[1])) + 1)
    if c0 >= c1 or r0 >= r1:
        return None
    return r0, r1, c0, c1


def fill_polygon_mask(
    poly: Polygon, shape: tuple[int, int], resolution_m: float
) -> tuple[tuple[int, int, int, int], NDArray[np.bool_]] | None:
    """Cells whose centres lie inside ``poly`` (even–odd rule) as ``(window, mask)``, or ``None``.

    ``window`` is ``(r0, r1, c0, c1)`` (half-open) and ``mask`` its ``[r1-r0, c1-c0]`` part.
    Vectorised per edge over the polygon's bounding window, so the cost is
    (number of edges) x (window cells). Two polygons sharing an edge never both
    claim a cell and leave no gap between them.
    """
    poly = np.asarray(poly, dtype=np.float64)
    if poly.shape[0] < 3:
        return None
    win = _window(poly, shape, resolution_m)
    if win is None:
        return None
    r0, r1, c0, c1 = win
    xs = (np.arange(c0, c1, dtype=np.float64) + 0.5) * resolution_m
    ys = (np.arange(r0, r1, dtype=np.float64) + 0.5) * resolution_m
    inside = np.zeros((r1 - r0, c1 - c0), dtype=np.bool_)
    n = poly.shape[0]
    for i in range(n):
        x0, y0 = poly[i]
        x1, y1 = poly[(i + 1) % n]
        if y0 == y1:
            continue
        crosses = (y0 > ys) != (y1 > ys)
        if not crosses.any():
            continue
        rows = np.flatnonzero(crosses)
        xc = x0 + (ys[rows] - y0) * ((x1 - x0) / (y1 - y0))
        inside[rows] ^= xs[None, :] < xc[:, None]
    return win, inside


def fill_polygon(target: NDArray[np.generic], poly: Polygon, value: int | bool, resolution_m: float) -> None:
    """Set the cells of ``target`` whose centres lie inside ``poly`` to ``value`` (in place)."""
    found = fill_polygon_mask(poly, (int(target.shape[0]), int(target.shape[1])), resolution_m)
    if found is None:
        return
    (r0, r1, c0, c1), inside = found
    target[r0:r1, c0:c1][inside] = value
