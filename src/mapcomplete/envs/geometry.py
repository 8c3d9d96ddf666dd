"""Planar geometry and vectorised rasterisation used by the floor-plan generator.

Coordinates are metres in the map frame; a raster has cell ``(row, col)`` centred at
``((col + 0.5) * res, (row + 0.5) * res)`` (row 0 at y = 0, rows growing along +y, as
in :class:`mapcomplete.grid.OccupancyGrid` with origin ``(0, 0, 0)``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import njit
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


@njit(cache=True)
def _clip_kernel(poly: NDArray[np.float64], planes: NDArray[np.float64]) -> NDArray[np.float64]:
    # Sutherland–Hodgman on preallocated buffers; each plane adds at most one vertex per edge
    cap = poly.shape[0] * 2 + 2 * planes.shape[0] + 4
    cur = np.empty((cap, 2), np.float64)
    nxt = np.empty((cap, 2), np.float64)
    n = poly.shape[0]
    cur[:n] = poly
    for k in range(planes.shape[0]):
        if n == 0:
            break
        nx, ny, c = planes[k, 0], planes[k, 1], planes[k, 2]
        m = 0
        for i in range(n):
            j = i + 1 if i + 1 < n else 0
            px, py = cur[i, 0], cur[i, 1]
            qx, qy = cur[j, 0], cur[j, 1]
            dp = nx * px + ny * py - c
            dq = nx * qx + ny * qy - c
            if dp <= 0.0:
                nxt[m, 0] = px
                nxt[m, 1] = py
                m += 1
            if (dp <= 0.0) != (dq <= 0.0):
                t = dp / (dp - dq)
                nxt[m, 0] = px + t * (qx - px)
                nxt[m, 1] = py + t * (qy - py)
                m += 1
        cur, nxt = nxt, cur
        n = m
    if n < 3:
        return np.zeros((0, 2), np.float64)
    return cur[:n].copy()


def clip_polygon(poly: Polygon, planes: Sequence[HalfPlane]) -> Polygon:
    """Sutherland–Hodgman: ``poly`` ∩ the half-planes; an empty ``(0, 2)`` array if nothing is left."""
    pts = np.ascontiguousarray(poly, dtype=np.float64).reshape(-1, 2)
    pl = np.asarray(planes, dtype=np.float64).reshape(-1, 3)
    if pts.shape[0] == 0:
        return np.zeros((0, 2), np.float64)
    return _clip_kernel(pts, np.ascontiguousarray(pl))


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
    A numba scan over the polygon's bounding window: each edge toggles, on the rows it
    crosses, the cells left of the crossing. Two polygons sharing an edge never both
    claim a cell and leave no gap between them.
    """
    poly = np.asarray(poly, dtype=np.float64)
    if poly.shape[0] < 3:
        return None
    win = _window(poly, shape, resolution_m)
    if win is None:
        return None
    r0, r1, c0, c1 = win
    return win, _fill_kernel(np.ascontiguousarray(poly), r0, r1, c0, c1, float(resolution_m))


@njit(cache=True)
def _fill_kernel(
    poly: NDArray[np.float64], r0: int, r1: int, c0: int, c1: int, res: float
) -> NDArray[np.bool_]:
    # even-odd rule: every edge crossing a row's centre line toggles the cells left of the crossing
    inside = np.zeros((r1 - r0, c1 - c0), dtype=np.bool_)
    xs = (np.arange(c0, c1).astype(np.float64) + 0.5) * res
    ys = (np.arange(r0, r1).astype(np.float64) + 0.5) * res
    n = poly.shape[0]
    ncol = c1 - c0
    for i in range(n):
        x0, y0 = poly[i, 0], poly[i, 1]
        j = i + 1 if i + 1 < n else 0
        x1, y1 = poly[j, 0], poly[j, 1]
        if y0 == y1:
            continue
        slope = (x1 - x0) / (y1 - y0)
        for r in range(r1 - r0):
            y = ys[r]
            if (y0 > y) != (y1 > y):
                xc = x0 + (y - y0) * slope
                for c in range(ncol):
                    if xs[c] < xc:
                        inside[r, c] = not inside[r, c]
                    else:
                        break
    return inside


def fill_polygon(target: NDArray[np.generic], poly: Polygon, value: int | bool, resolution_m: float) -> None:
    """Set the cells of ``target`` whose centres lie inside ``poly`` to ``value`` (in place)."""
    found = fill_polygon_mask(poly, (int(target.shape[0]), int(target.shape[1])), resolution_m)
    if found is None:
        return
    (r0, r1, c0, c1), inside = found
    target[r0:r1, c0:c1][inside] = value
