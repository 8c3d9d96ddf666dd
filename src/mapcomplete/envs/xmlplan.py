"""Vector floor plans in the XML format of the annotated school / office plan sets.

A plan is ``building > scale, floor > spaces > space*``; each space (room, corridor,
hall, ...) has a label, a bounding polygon and line segments of class ``WALL``,
``PORTAL`` (a door, given as a single point on the wall) or ``HORIZONTAL`` (an open
boundary between two spaces, no wall). Coordinates are image pixels, y downwards; the
``scale`` block says how many pixels a real distance in cm spans (one door, 90 cm).

:func:`load_xml_plan` rasterises a plan at any cell size:

* every space's polygon is filled FREE;
* every WALL segment is drawn OCCUPIED, ``wall_thickness_m`` thick;
* every PORTAL opens a door ``door_width_m`` wide (default: the scale block's door) along the
  wall it lies on, inside the building only (an entrance to the outside stays closed);
* the building's outline (free cells next to the outside) is closed with a wall, so no
  beam leaks into the void around the building;
* the rest is UNKNOWN (outside).

The spaces' polygons come back in the map frame (metres, y up) as :class:`Room` values, so a
benchmark can say which room a partial map misses (:func:`room_mask`).
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from PIL import Image, ImageDraw
from scipy import ndimage as ndi

from mapcomplete.errors import FloorPlanError
from mapcomplete.grid import CELL_DTYPE, Cell, OccupancyGrid, Pose2D
from mapcomplete.mapio._limits import MAX_CELLS as _LOADER_MAX_CELLS

__all__ = ["Room", "RasterPlan", "XmlPlan", "parse_xml_plan", "load_xml_plan", "room_mask", "XML_SUFFIXES"]

XML_SUFFIXES = (".xml",)

#: largest plan accepted, cells: half the map loaders' limit, since rasterising holds about six
#: full-size boolean layers (fill, wall lines, walls, door cuts, outside, outline) at once
MAX_CELLS = _LOADER_MAX_CELLS // 2


@dataclass(frozen=True)
class Room:
    """One space of a plan: id, label (``CLASSROOM``, ``CORRIDOR``, ...) and polygon [m]."""

    id: str
    label: str
    polygon_m: tuple[tuple[float, float], ...]
    """Vertices (x, y) in metres in the map frame (y up), not repeated at the end."""

    @property
    def area_m2(self) -> float:
        """Shoelace area of the polygon, m²."""
        p = np.asarray(self.polygon_m, dtype=np.float64)
        x, y = p[:, 0], p[:, 1]
        return float(abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))) / 2.0)

    def as_dict(self) -> dict[str, Any]:
        return {"id": self.id, "label": self.label, "area_m2": self.area_m2,
                "polygon_m": [list(v) for v in self.polygon_m]}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Room:
        return cls(str(d["id"]), str(d["label"]), tuple((float(x), float(y)) for x, y in d["polygon_m"]))


@dataclass(frozen=True)
class _Space:
    id: str
    label: str
    polygon_px: NDArray[np.float64]  # [n, 2] x, y (image pixels, y down)
    walls_px: NDArray[np.float64]  # [m, 2, 2] segments
    portals_px: NDArray[np.float64]  # [k, 2] door points


@dataclass(frozen=True)
class XmlPlan:
    """A parsed plan: pixel size, the door the scale block describes, and the spaces."""

    source: str
    metres_per_px: float
    door_width_m: float
    spaces: tuple[_Space, ...]
    skipped_spaces: int = 0
    """Spaces whose polygon has fewer than 3 distinct vertices (nothing to fill)."""


@dataclass(frozen=True)
class RasterPlan:
    """What :func:`load_xml_plan` made of a plan."""

    grid: OccupancyGrid
    rooms: tuple[Room, ...]
    skipped_spaces: int
    door_width_m: float
    metres_per_px: float
    """Pixel size of the source drawing, m."""


def _point(el: ET.Element, where: str) -> tuple[float, float]:
    try:
        x, y = float(el.attrib["x"]), float(el.attrib["y"])
    except (KeyError, ValueError):
        raise FloorPlanError(f"{where}: a <point> needs numeric x and y attributes") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise FloorPlanError(f"{where}: a <point> has a non-finite coordinate")
    return x, y


def _number(root: ET.Element, path: str, where: str) -> float:
    el = root.find(path)
    if el is None or el.text is None:
        raise FloorPlanError(f"{where}: missing <{path.replace('/', '> <')}> (the plan's scale)")
    try:
        v = float(el.text.strip())
    except ValueError:
        raise FloorPlanError(f"{where}: <{path}> is not a number: {el.text.strip()[:40]!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise FloorPlanError(f"{where}: <{path}> must be a finite number > 0, got {v}")
    return v


def parse_xml_plan(path: str | os.PathLike[str]) -> XmlPlan:
    """Read a plan's scale and spaces; raises :class:`FloorPlanError` naming the file."""
    p = Path(path)
    where = str(p)
    try:
        size = p.stat().st_size
    except OSError as exc:
        raise FloorPlanError(f"{where}: cannot read the floor plan: {exc.strerror or exc}") from None
    if size > 200_000_000:
        raise FloorPlanError(f"{where}: {size} bytes is too large for a floor plan (limit 200 MB)")
    try:
        root = ET.parse(p).getroot()
    except ET.ParseError as exc:
        raise FloorPlanError(f"{where}: not a well-formed XML floor plan: {exc}") from None
    except OSError as exc:
        raise FloorPlanError(f"{where}: cannot read the floor plan: {exc.strerror or exc}") from None
    if root.tag != "building":
        raise FloorPlanError(f"{where}: expected a <building> root element, got <{root.tag[:40]}>")
    rep_px = _number(root, "scale/represented_distance/value", where)
    real_cm = _number(root, "scale/real_distance/value", where)
    mpp = real_cm / 100.0 / rep_px
    spaces = []
    skipped = 0
    for i, sp in enumerate(root.findall("floor/spaces/space")):
        sid = sp.attrib.get("id", f"space{i}")
        label_el = sp.find("labels/label")
        label = (label_el.text or "").strip() if label_el is not None else ""
        poly = [_point(q, where) for q in sp.findall("bounding_polygon/point")]
        if len(poly) and poly[0] == poly[-1]:
            poly = poly[:-1]
        if len(set(poly)) < 3:  # a degenerate space (a line or a point) holds no floor: skipped
            skipped += 1
            continue
        walls, portals = [], []
        for seg in sp.findall("space_representation/linesegment"):
            pts = [_point(q, where) for q in seg.findall("point")]
            cls_el = seg.find("class")
            kind = (cls_el.text or "").strip() if cls_el is not None else ""
            if len(pts) != 2:
                raise FloorPlanError(f"{where}: a line segment of space {sid[:40]} has {len(pts)} points, not 2")
            if kind == "WALL":
                walls.append(pts)
            elif kind == "PORTAL":
                portals.append(((pts[0][0] + pts[1][0]) / 2, (pts[0][1] + pts[1][1]) / 2))
        spaces.append(_Space(sid, label, np.asarray(poly, np.float64),
                             np.asarray(walls, np.float64).reshape(-1, 2, 2),
                             np.asarray(portals, np.float64).reshape(-1, 2)))
    if not spaces:
        raise FloorPlanError(f"{where}: the floor plan has no <space>")
    return XmlPlan(where, mpp, real_cm / 100.0, tuple(spaces), skipped)


def _disc(radius: int) -> NDArray[np.bool_]:
    yy, xx = np.mgrid[-radius:radius + 1, -radius:radius + 1]
    return np.asarray(xx * xx + yy * yy <= radius * radius + radius)


def _door_direction(space: _Space, q: NDArray[np.float64]) -> NDArray[np.float64] | None:
    """Unit direction (pixels) of the space's wall nearest to the door point ``q``."""
    if len(space.walls_px) == 0:
        return None
    a, b = space.walls_px[:, 0], space.walls_px[:, 1]
    ab = b - a
    ll = np.einsum("ij,ij->i", ab, ab)
    t = np.clip(np.einsum("ij,ij->i", q - a, ab) / np.maximum(ll, 1e-12), 0.0, 1.0)
    d = np.linalg.norm(a + t[:, None] * ab - q, axis=1)
    d[ll <= 1e-12] = np.inf
    k = int(np.argmin(d))
    if not math.isfinite(float(d[k])):
        return None
    return np.asarray(ab[k] / math.sqrt(float(ll[k])))


def load_xml_plan(
    path: str | os.PathLike[str],
    *,
    resolution_m: float = 0.05,
    wall_thickness_m: float = 0.15,
    door_width_m: float | None = None,
    margin_m: float = 1.0,
) -> RasterPlan:
    """Rasterise an XML plan (see the module docstring): the grid, its rooms, what was skipped.

    ``wall_thickness_m`` is drawn as at least 3 cells; ``door_width_m`` defaults to the door of
    the plan's scale block (usually 0.9 m). The grid's origin is the lower-left corner of the
    plan's bounding box less ``margin_m``; rooms are given in that frame.
    """
    for name, v in (("resolution_m", resolution_m), ("wall_thickness_m", wall_thickness_m),
                    ("margin_m", margin_m)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise FloorPlanError(f"{path}: {name} must be a finite number > 0, got {v!r}")
    plan = parse_xml_plan(path)
    mpp = plan.metres_per_px
    door_m = plan.door_width_m if door_width_m is None else float(door_width_m)
    if not (math.isfinite(door_m) and door_m > 0):
        raise FloorPlanError(f"{path}: door width must be a finite number > 0 m, got {door_width_m!r}")
    allpts = np.concatenate([s.polygon_px for s in plan.spaces]
                            + [s.walls_px.reshape(-1, 2) for s in plan.spaces])
    # map frame: x right, y up (the image's y flipped); origin below-left of the plan
    x0 = float(allpts[:, 0].min()) * mpp - margin_m
    y0 = -float(allpts[:, 1].max()) * mpp - margin_m
    cols = int(math.ceil((float(allpts[:, 0].max()) * mpp + margin_m - x0) / resolution_m))
    rows = int(math.ceil((-float(allpts[:, 1].min()) * mpp + margin_m - y0) / resolution_m))
    if rows * cols > MAX_CELLS:
        raise FloorPlanError(f"{path}: {rows} x {cols} cells at {resolution_m} m exceed the limit of "
                             f"{MAX_CELLS} cells; use a coarser resolution")

    def canvas(px: NDArray[np.float64]) -> list[tuple[float, float]]:
        # pixel -> canvas coordinates where cell (r, c)'s centre is (c, r)
        u = (px[:, 0] * mpp - x0) / resolution_m - 0.5
        v = (-px[:, 1] * mpp - y0) / resolution_m - 0.5
        return list(zip(u.tolist(), v.tolist()))

    def draw(fn: Any) -> NDArray[np.bool_]:
        img = Image.new("1", (cols, rows), 0)
        fn(ImageDraw.Draw(img))
        return np.asarray(img, dtype=bool)

    inside = draw(lambda d: [d.polygon(canvas(s.polygon_px), fill=1, outline=1) for s in plan.spaces])
    lines = draw(lambda d: [d.line(canvas(w), fill=1, width=1) for s in plan.spaces for w in s.walls_px])
    rw = max(1, int(round(wall_thickness_m / 2.0 / resolution_m)))
    walls = ndi.binary_dilation(lines, structure=_disc(rw))
    half_px = door_m / 2.0 / mpp
    doors: list[NDArray[np.float64]] = []
    for s in plan.spaces:
        for q in s.portals_px:
            u = _door_direction(s, q)
            if u is not None:
                doors.append(np.stack([q - half_px * u, q + half_px * u]))
    door_lines = draw(lambda d: [d.line(canvas(seg), fill=1, width=1) for seg in doors])
    door_cut = ndi.binary_dilation(door_lines, structure=_disc(rw + 1)) & inside
    occupied = walls & ~door_cut
    free = inside & ~occupied
    # close the outline: free cells next to the outside become wall (no beam leaks out)
    outside = ~inside & ~occupied
    outline = free & ndi.binary_dilation(outside, structure=np.ones((3, 3), bool))
    occupied |= outline
    free &= ~outline
    cells = np.full((rows, cols), int(Cell.UNKNOWN), CELL_DTYPE)
    cells[occupied] = int(Cell.OCCUPIED)
    cells[free] = int(Cell.FREE)
    grid = OccupancyGrid(cells, resolution_m, Pose2D(x0, y0, 0.0))
    rooms = [Room(s.id, s.label, tuple((float(x) * mpp, -float(y) * mpp) for x, y in s.polygon_px))
             for s in plan.spaces]
    return RasterPlan(grid, tuple(rooms), plan.skipped_spaces, door_m, mpp)


def room_mask(grid: OccupancyGrid, polygon_m: Any) -> NDArray[np.bool_]:
    """Cells [rows, cols] of ``grid`` whose centres lie in the polygon (x, y in metres, map frame).

    Cells on the boundary count as inside (to within half a cell), as in :func:`load_xml_plan`'s fill.
    """
    p = np.asarray(polygon_m, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 2 or len(p) < 3:
        raise FloorPlanError(f"a room polygon needs at least 3 (x, y) vertices, got shape {p.shape}")
    o = grid.origin
    cy, sy = math.cos(o.yaw), math.sin(o.yaw)
    dx, dy = p[:, 0] - o.x, p[:, 1] - o.y
    u = (cy * dx + sy * dy) / grid.resolution_m - 0.5
    v = (-sy * dx + cy * dy) / grid.resolution_m - 0.5
    rows, cols = grid.shape
    img = Image.new("1", (cols, rows), 0)
    ImageDraw.Draw(img).polygon(list(zip(u.tolist(), v.tolist())), fill=1, outline=1)
    return np.asarray(img, dtype=bool)
