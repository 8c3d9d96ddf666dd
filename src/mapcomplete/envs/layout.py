"""Vector floor plans: spaces, doors and obstacles, and the rectangle-plan engine.

A :class:`Layout` is what every family generator produces, in metres in the map
frame:

* ``spaces`` — rooms, corridors and halls as polygons. Circulation spaces
  (corridors, halls) of one ``group`` form one open area (no wall between them);
  every other pair of adjacent spaces is separated by a wall.
* ``voids`` — polygons painted back to "outside" after the spaces (courtyards,
  atria open to the sky).
* ``doors`` — openings cut through walls, 0.7–1.5 m wide.
* ``obstacles`` — structure inside spaces: pillars, partitions (occupied cells).
* ``clutter`` — furniture, shelves, table legs and wall bumps (occupied; optional).

A :class:`RectPlan` builds one wing of a building from axis-aligned rectangles in a
local frame: it finds shared walls, places doors so that every room is connected to
the circulation (directly, or through other rooms of its unit), adds extra doors for
rooms with several doors and loops, furnishes the rooms, and transforms the result
into the map frame (optionally clipped by half-planes for diagonal and curved
walls).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from mapcomplete.envs.geometry import (
    Frame,
    HalfPlane,
    clip_polygon,
    clip_segment,
    polygon_area,
    rect_polygon,
)

__all__ = ["Space", "Door", "Layout", "RectPlan", "hits_keepout", "furnish_rect", "DOOR_MIN_M", "DOOR_MAX_M", "CIRCULATION"]

DOOR_MIN_M = 0.7
DOOR_MAX_M = 1.5
DOOR_MARGIN_M = 0.4  # clear wall between a door and the corner of the wall it is cut in
CIRCULATION = ("corridor", "hall")


@dataclass
class Space:
    poly: NDArray[np.float64]
    kind: str  # "room", "corridor" or "hall"
    group: int = -1  # circulation group; -1 for rooms


@dataclass
class Door:
    x_m: float
    y_m: float
    ux: float  # unit vector along the wall
    uy: float
    width_m: float


@dataclass
class Layout:
    spaces: list[Space] = field(default_factory=list)
    voids: list[NDArray[np.float64]] = field(default_factory=list)
    doors: list[Door] = field(default_factory=list)
    obstacles: list[NDArray[np.float64]] = field(default_factory=list)
    clutter: list[NDArray[np.float64]] = field(default_factory=list)
    wall_interior_m: float = 0.12
    wall_exterior_m: float = 0.25

    def extend(self, other: Layout) -> None:
        self.spaces.extend(other.spaces)
        self.voids.extend(other.voids)
        self.doors.extend(other.doors)
        self.obstacles.extend(other.obstacles)
        self.clutter.extend(other.clutter)

    def bounds(self) -> tuple[float, float, float, float]:
        pts = np.concatenate([s.poly for s in self.spaces], axis=0)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])

    def translate(self, dx: float, dy: float) -> None:
        off = np.array([dx, dy])
        for s in self.spaces:
            s.poly = s.poly + off
        self.voids = [v + off for v in self.voids]
        self.obstacles = [o + off for o in self.obstacles]
        self.clutter = [o + off for o in self.clutter]
        for d in self.doors:
            d.x_m += dx
            d.y_m += dy


@dataclass
class _LocalDoor:
    x: float
    y: float
    ux: float
    uy: float
    width_m: float
    a: int
    b: int


@dataclass
class _Shared:
    a: int
    b: int
    p: tuple[float, float]
    q: tuple[float, float]

    @property
    def length_m(self) -> float:
        return math.hypot(self.q[0] - self.p[0], self.q[1] - self.p[1])


class RectPlan:
    """Axis-aligned rectangles of one wing in its local frame (see the module docstring)."""

    def __init__(self) -> None:
        self.rects: list[tuple[float, float, float, float]] = []
        self.kinds: list[str] = []
        self.groups: list[int] = []
        self.units: list[int] = []
        self.styles: list[str] = []
        self.doorless: list[bool] = []
        self.obstacles: list[NDArray[np.float64]] = []
        self.clutter: list[NDArray[np.float64]] = []
        self.doors: list[_LocalDoor] = []
        self.extra_shared: list[_Shared] = []
        self._door_cache: NDArray[np.float64] | None = None

    def add(
        self,
        x0: float,
        y0: float,
        x1: float,
        y1: float,
        *,
        kind: str = "room",
        group: int = -1,
        unit: int = -1,
        style: str = "office",
        doorless: bool = False,
    ) -> int:
        if x1 - x0 <= 1e-6 or y1 - y0 <= 1e-6:
            return -1
        self.rects.append((float(x0), float(y0), float(x1), float(y1)))
        self.kinds.append(kind)
        self.groups.append(group if kind in CIRCULATION else -1)
        self.units.append(unit)
        self.styles.append(style)
        self.doorless.append(doorless)
        return len(self.rects) - 1

    # -------------------------------------------------------------- adjacency
    def shared_walls(self, clip: Sequence[HalfPlane] = ()) -> list[_Shared]:
        """Segments shared by two rectangles (clipped to ``clip``), longer than a minimal door."""
        if len(self.rects) < 2:
            return []
        r = np.asarray(self.rects, dtype=np.float64)
        eps = 1e-6
        need = DOOR_MIN_M + 2 * DOOR_MARGIN_M
        out: list[_Shared] = []
        # vertical walls: right edge of i on left edge of j
        for ax, (lo_i, hi_i) in ((0, (1, 3)), (1, (0, 2))):
            e_hi = r[:, 2 + ax]
            e_lo = r[:, ax]
            touch = np.abs(e_hi[:, None] - e_lo[None, :]) < eps
            lo = np.maximum(r[:, None, lo_i], r[None, :, lo_i])
            hi = np.minimum(r[:, None, hi_i], r[None, :, hi_i])
            ii, jj = np.nonzero(touch & (hi - lo >= need))
            for i, j in zip(ii.tolist(), jj.tolist()):
                line = float(e_hi[i])
                a, b = float(lo[i, j]), float(hi[i, j])
                p = (line, a) if ax == 0 else (a, line)
                q = (line, b) if ax == 0 else (b, line)
                t = clip_segment(p, q, clip) if clip else (0.0, 1.0)
                if t is None:
                    continue
                p2 = (p[0] + t[0] * (q[0] - p[0]), p[1] + t[0] * (q[1] - p[1]))
                q2 = (p[0] + t[1] * (q[0] - p[0]), p[1] + t[1] * (q[1] - p[1]))
                s = _Shared(i, j, p2, q2)
                if s.length_m >= need:
                    out.append(s)
        return out

    def _door_on(self, rng: np.random.Generator, s: _Shared, taken: list[_LocalDoor]) -> _LocalDoor | None:
        length = s.length_m
        wmax = min(DOOR_MAX_M, length - 2 * DOOR_MARGIN_M)
        if wmax < DOOR_MIN_M:
            return None
        ux, uy = (s.q[0] - s.p[0]) / length, (s.q[1] - s.p[1]) / length
        for _ in range(4):
            w = float(rng.uniform(DOOR_MIN_M, wmax)) if rng.random() < 0.7 else float(
                rng.uniform(DOOR_MIN_M, min(1.0, wmax))
            )
            lo = DOOR_MARGIN_M + w / 2
            t = float(rng.uniform(lo, length - lo))
            x, y = s.p[0] + t * ux, s.p[1] + t * uy
            if all(math.hypot(d.x - x, d.y - y) > (d.width_m + w) / 2 + 0.6 for d in taken):
                return _LocalDoor(x, y, ux, uy, w, s.a, s.b)
        return None

    def place_doors(
        self,
        rng: np.random.Generator,
        *,
        clip: Sequence[HalfPlane] = (),
        main_group: int = 0,
        second_door_p: float = 0.15,
        inter_room_p: float = 0.08,
        group_doors: tuple[int, int] = (1, 3),
        external_circulation: Sequence[int] = (),
    ) -> None:
        """Connect every room (that is not ``doorless``) to the circulation; see the module docstring.

        ``external_circulation`` lists rectangles known to be connected already
        (e.g. corridors that run into a hub of another plan).
        """
        walls = self.shared_walls(clip)
        walls = walls + [s for s in self.extra_shared]
        n = len(self.rects)
        by_node: dict[int, list[_Shared]] = {i: [] for i in range(n)}
        for s in walls:
            by_node[s.a].append(s)
            by_node[s.b].append(s)
        circ = [k in CIRCULATION for k in self.kinds]
        connected = [False] * n
        for i in range(n):
            if circ[i] and (self.groups[i] == main_group or i in external_circulation):
                connected[i] = True
        groups_connected = {main_group} | {self.groups[i] for i in external_circulation}
        doors = self.doors

        def other(s: _Shared, i: int) -> int:
            return s.b if s.a == i else s.a

        near: dict[int, list[_LocalDoor]] = {i: [] for i in range(n)}
        for d in doors:
            near[d.a].append(d)
            near[d.b].append(d)

        def add(s: _Shared) -> bool:
            d = self._door_on(rng, s, near[s.a] + near[s.b])
            if d is None:
                return False
            doors.append(d)
            near[s.a].append(d)
            near[s.b].append(d)
            return True

        # 1. circulation groups joined to the main one
        progress = True
        while progress:
            progress = False
            for g in sorted({self.groups[i] for i in range(n) if circ[i]} - groups_connected):
                cand = [
                    s for s in walls
                    if circ[s.a] and circ[s.b]
                    and ({self.groups[s.a], self.groups[s.b]} & groups_connected)
                    and g in (self.groups[s.a], self.groups[s.b])
                ]
                if not cand:
                    continue
                k = int(rng.integers(group_doors[0], group_doors[1] + 1))
                order = rng.permutation(len(cand))
                made = 0
                for idx in order:
                    if made >= k:
                        break
                    made += add(cand[int(idx)])
                if made:
                    groups_connected.add(g)
                    for i in range(n):
                        if circ[i] and self.groups[i] == g:
                            connected[i] = True
                    progress = True
        # 2. unit entries and stand-alone rooms onto the circulation
        entry_of_unit: dict[int, int] = {}
        for i in range(n):
            if circ[i] or self.doorless[i]:
                continue
            best = max(
                (s for s in by_node[i] if connected[other(s, i)] and circ[other(s, i)]),
                key=lambda s: s.length_m,
                default=None,
            )
            if best is None:
                continue
            u = self.units[i]
            if u >= 0 and u in entry_of_unit:
                continue
            if add(best):
                connected[i] = True
                if u >= 0:
                    entry_of_unit[u] = i
                if rng.random() < second_door_p:
                    alts = [s for s in by_node[i] if connected[other(s, i)] and circ[other(s, i)]]
                    add(alts[int(rng.integers(len(alts)))])
        # 3. the remaining rooms through already connected rooms (same unit first)
        progress = True
        while progress:
            progress = False
            for i in range(n):
                if connected[i] or circ[i] or self.doorless[i]:
                    continue
                cand = [s for s in by_node[i] if connected[other(s, i)] and not circ[other(s, i)]
                        and not self.doorless[other(s, i)]]
                same = [s for s in cand if self.units[other(s, i)] == self.units[i]]
                pool = same or (cand if self.units[i] < 0 else [])
                if not pool:
                    continue
                if add(pool[int(rng.integers(len(pool)))]):
                    connected[i] = True
                    progress = True
        # 4. extra doors between rooms (several doors per room, loops)
        for s in walls:
            if circ[s.a] or circ[s.b] or self.doorless[s.a] or self.doorless[s.b]:
                continue
            if not (connected[s.a] and connected[s.b]):
                continue
            if self.units[s.a] != self.units[s.b] and self.units[s.a] >= 0:
                continue
            if rng.random() < inter_room_p:
                add(s)

    # ---------------------------------------------------------------- output
    def to_layout(self, frame: Frame, *, clip: Sequence[HalfPlane] = (), min_area_m2: float = 1.0) -> Layout:
        """The plan in the map frame; rectangles clipped by ``clip`` (local half-planes)."""
        out = Layout()
        for rect, kind, group in zip(self.rects, self.kinds, self.groups):
            poly = rect_polygon(*rect)
            if clip:
                poly = clip_polygon(poly, clip)
                if poly.shape[0] < 3 or polygon_area(poly) < min_area_m2:
                    continue
            out.spaces.append(Space(frame.points(poly), kind, group))
        for d in self.doors:
            (x, y), = frame.points(np.array([[d.x, d.y]]))
            ux, uy = frame.vector(d.ux, d.uy)
            out.doors.append(Door(float(x), float(y), ux, uy, d.width_m))
        for src, dst in ((self.obstacles, out.obstacles), (self.clutter, out.clutter)):
            for ob in src:
                poly = clip_polygon(ob, clip) if clip else ob
                if poly.shape[0] >= 3:
                    dst.append(frame.points(poly))
        return out

    def shift(self, dx: float, dy: float) -> None:
        """Move every rectangle and obstacle by ``(dx, dy)`` (before doors are placed)."""
        self.rects = [(a + dx, b + dy, c + dx, d + dy) for a, b, c, d in self.rects]
        off = np.array([dx, dy])
        self.obstacles = [o + off for o in self.obstacles]
        self.clutter = [o + off for o in self.clutter]
        for d in self.doors:
            d.x += dx
            d.y += dy
        self._door_cache = None

    def keepouts(self, i: int, extra_m: float = 0.75) -> list[tuple[float, float, float]]:
        """Discs around the doors in or near rectangle ``i`` that furniture must not touch."""
        if not self.doors:
            return []
        if self._door_cache is None or self._door_cache.shape[0] != len(self.doors):
            self._door_cache = np.array([[d.x, d.y, d.width_m] for d in self.doors])
        x0, y0, x1, y1 = self.rects[i]
        reach = DOOR_MAX_M + extra_m
        dc = self._door_cache
        sel = (dc[:, 0] >= x0 - reach) & (dc[:, 0] <= x1 + reach) & (dc[:, 1] >= y0 - reach) & (dc[:, 1] <= y1 + reach)
        return [(float(x), float(y), float(w) / 2 + extra_m) for x, y, w in dc[sel]]

    # ------------------------------------------------------------- furniture
    def furnish(self, rng: np.random.Generator, *, wall_half_m: float, amount: float = 1.0) -> None:
        """Add clutter to every space according to its style, keeping door areas clear."""
        for i, (rect, style) in enumerate(zip(self.rects, self.styles)):
            if self.doorless[i]:
                continue
            keep = self.keepouts(i)
            self.clutter.extend(furnish_rect(rng, rect, style, keep, wall_half_m=wall_half_m, amount=amount))

    def wall_bumps(self, rng: np.random.Generator, *, wall_half_m: float, per_m: float = 0.12) -> None:
        """Small irregularities along walls (pipes, radiators, pilasters), away from doors."""
        for i, rect in enumerate(self.rects):
            keep = self.keepouts(i)
            x0, y0, x1, y1 = rect
            perim = 2 * ((x1 - x0) + (y1 - y0))
            for _ in range(int(rng.poisson(per_m * perim))):
                item = _wall_item(rng, rect, wall_half_m, length=(0.08, 0.45), depth=(0.04, 0.14))
                if item is not None and not hits_keepout(item, keep):
                    self.clutter.append(rect_polygon(*item))


Rect = tuple[float, float, float, float]


def hits_keepout(item: Rect, keep: Sequence[tuple[float, float, float]]) -> bool:
    x0, y0, x1, y1 = item
    for cx, cy, r in keep:
        dx = max(x0 - cx, 0.0, cx - x1)
        dy = max(y0 - cy, 0.0, cy - y1)
        if dx * dx + dy * dy < r * r:
            return True
    return False


def _wall_item(
    rng: np.random.Generator, rect: Rect, wall_half_m: float, *, length: tuple[float, float],
    depth: tuple[float, float], side: int | None = None,
) -> Rect | None:
    x0, y0, x1, y1 = rect
    x0, y0, x1, y1 = x0 + wall_half_m, y0 + wall_half_m, x1 - wall_half_m, y1 - wall_half_m
    s = int(rng.integers(4)) if side is None else side
    span = (x1 - x0) if s in (0, 2) else (y1 - y0)
    ln = float(rng.uniform(*length))
    dp = float(rng.uniform(*depth))
    if span < ln + 0.2:
        return None
    a = float(rng.uniform(0.0, span - ln))
    if s == 0:  # bottom wall
        return (x0 + a, y0, x0 + a + ln, y0 + dp)
    if s == 2:  # top wall
        return (x0 + a, y1 - dp, x0 + a + ln, y1)
    if s == 1:  # right wall
        return (x1 - dp, y0 + a, x1, y0 + a + ln)
    return (x0, y0 + a, x0 + dp, y0 + a + ln)


def _legs(x0: float, y0: float, x1: float, y1: float, leg_m: float) -> list[NDArray[np.float64]]:
    inset = 0.04
    out = []
    for x in (x0 + inset, x1 - inset - leg_m):
        for y in (y0 + inset, y1 - inset - leg_m):
            out.append(rect_polygon(x, y, x + leg_m, y + leg_m))
    return out


def furnish_rect(
    rng: np.random.Generator,
    rect: Rect,
    style: str,
    keep: Sequence[tuple[float, float, float]],
    *,
    wall_half_m: float,
    amount: float = 1.0,
) -> list[NDArray[np.float64]]:
    """Furniture polygons for one rectangular space of a given style (local frame)."""
    x0, y0, x1, y1 = rect
    w, h = x1 - x0, y1 - y0
    area = w * h
    items: list[NDArray[np.float64]] = []
    placed: list[Rect] = []

    def free_of(it: Rect, gap: float) -> bool:
        if hits_keepout(it, keep):
            return False
        a0, b0, a1, b1 = it
        for c0, d0, c1, d1 in placed:
            if a0 < c1 + gap and c0 < a1 + gap and b0 < d1 + gap and d0 < b1 + gap:
                return False
        return True

    # opposite wall items always leave an aisle of at least 1 m between them
    max_depth = max(0.15, (min(w, h) - 2 * wall_half_m - 1.0) / 2)

    def along_walls(n: int, length: tuple[float, float], depth: tuple[float, float]) -> None:
        depth = (min(depth[0], max_depth), min(depth[1], max_depth))
        for _ in range(n):
            it = _wall_item(rng, rect, wall_half_m, length=length, depth=depth)
            if it is not None and free_of(it, 0.0):
                placed.append(it)
                items.append(rect_polygon(*it))

    def tables(n: int, size: tuple[float, float], leg_m: float, chairs: bool) -> None:
        margin = wall_half_m + 0.7
        for _ in range(n):
            a = float(rng.uniform(*size))
            b = float(rng.uniform(0.6, min(1.2, a)))
            if rng.random() < 0.5:
                a, b = b, a
            if w - 2 * margin < a or h - 2 * margin < b:
                continue
            tx = float(rng.uniform(x0 + margin, x1 - margin - a))
            ty = float(rng.uniform(y0 + margin, y1 - margin - b))
            it = (tx, ty, tx + a, ty + b)
            if not free_of(it, 0.5):
                continue
            placed.append(it)
            items.extend(_legs(tx, ty, tx + a, ty + b, leg_m))
            if chairs:
                for _ in range(int(rng.integers(1, 5))):
                    side = int(rng.integers(4))
                    cx = float(rng.uniform(tx, tx + a - 0.4)) if side in (0, 2) else (
                        tx - 0.5 if side == 3 else tx + a + 0.1)
                    cy = float(rng.uniform(ty, ty + b - 0.4)) if side in (1, 3) else (
                        ty - 0.5 if side == 0 else ty + b + 0.1)
                    if hits_keepout((cx, cy, cx + 0.4, cy + 0.4), keep):
                        continue
                    items.extend(_legs(cx, cy, cx + 0.4, cy + 0.4, 0.04))

    if style == "office":
        along_walls(int(rng.poisson(amount * (1.0 + area / 10.0))), (0.8, 2.0), (0.4, 0.8))
        tables(int(rng.poisson(amount * area / 25.0)), (1.0, 2.0), 0.06, True)
    elif style == "openplan":
        along_walls(int(rng.poisson(amount * area / 15.0)), (0.8, 2.5), (0.3, 0.6))
        _desk_rows(rng, rect, keep, wall_half_m, items, amount)
    elif style == "house":
        along_walls(int(rng.poisson(amount * (1.5 + area / 8.0))), (0.6, 2.2), (0.35, 1.6))
        tables(int(rng.poisson(amount * 0.6)), (0.8, 1.8), 0.06, True)
    elif style == "lecture":
        _desk_rows(rng, rect, keep, wall_half_m, items, amount, solid=False)
    elif style == "storage":
        along_walls(int(rng.poisson(amount * (2.0 + area / 4.0))), (0.8, 3.0), (0.4, 0.9))
    elif style == "corridor":
        along_walls(int(rng.poisson(amount * (w + h) / 14.0)), (0.4, 1.6), (0.25, 0.45))
    elif style == "hall":
        along_walls(int(rng.poisson(amount * (w + h) / 6.0)), (1.0, 4.0), (0.4, 1.0))
        tables(int(rng.poisson(amount * area / 120.0)), (1.2, 2.5), 0.08, rng.random() < 0.5)
    return items


def _desk_rows(
    rng: np.random.Generator, rect: Rect, keep: Sequence[tuple[float, float, float]], wall_half_m: float,
    items: list[NDArray[np.float64]], amount: float, *, solid: bool = True,
) -> None:
    x0, y0, x1, y1 = rect
    margin = wall_half_m + 1.0
    depth = float(rng.uniform(0.6, 0.9)) if solid else float(rng.uniform(0.4, 0.6))
    aisle = float(rng.uniform(1.1, 1.8))
    horizontal = (x1 - x0) >= (y1 - y0)
    if rng.random() > amount:
        return
    if horizontal:
        y = y0 + margin
        while y + depth < y1 - margin:
            seg = float(rng.uniform(2.0, 5.0))
            x = x0 + margin
            while x + 1.0 < x1 - margin:
                xe = min(x + seg, x1 - margin)
                it = (x, y, xe, y + depth)
                if not hits_keepout(it, keep):
                    items.extend([rect_polygon(*it)] if solid else _legs(*it, 0.06))
                x = xe + float(rng.uniform(0.9, 1.5))
            y += depth + aisle
    else:
        x = x0 + margin
        while x + depth < x1 - margin:
            seg = float(rng.uniform(2.0, 5.0))
            y = y0 + margin
            while y + 1.0 < y1 - margin:
                ye = min(y + seg, y1 - margin)
                it = (x, y, x + depth, ye)
                if not hits_keepout(it, keep):
                    items.extend([rect_polygon(*it)] if solid else _legs(*it, 0.06))
                y = ye + float(rng.uniform(0.9, 1.5))
            x += depth + aisle
