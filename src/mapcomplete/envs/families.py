"""Building families: each turns a random generator and a size class into a :class:`Layout`.

``FAMILIES`` maps a family name to a builder ``(rng, size) -> (Layout, parameters)``;
``parameters`` is a JSON-able record of the choices made (stored in the metadata).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from mapcomplete._registry import Registry
from mapcomplete.envs.geometry import Frame, HalfPlane, rect_polygon, regular_polygon
from mapcomplete.envs.layout import Layout, RectPlan, Space, hits_keepout

__all__ = ["FAMILIES", "SIZES", "SizeClass", "FamilyBuilder"]

FamilyBuilder = Callable[[np.random.Generator, str], tuple[Layout, dict[str, Any]]]
FAMILIES: Registry[FamilyBuilder] = Registry("environment family")


@dataclass(frozen=True)
class SizeClass:
    """Allowed ranges of a size class: free area (m²) and number of rooms, both inclusive."""

    name: str
    min_area_m2: float
    max_area_m2: float
    min_rooms: int
    max_rooms: int

    def accepts(self, area_m2: float, n_rooms: int) -> bool:
        return (self.min_area_m2 <= area_m2 <= self.max_area_m2) and (self.min_rooms <= n_rooms <= self.max_rooms)


SIZES: dict[str, SizeClass] = {
    "small": SizeClass("small", 15.0, 99.99, 1, 9),
    "medium": SizeClass("medium", 100.0, 10_000.0, 3, 400),
    "large": SizeClass("large", 10_000.01, 60_000.0, 101, 5_000),
}
MIXED_SIZE_WEIGHTS = {"small": 0.2, "medium": 0.6, "large": 0.2}


def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


def _wall_thickness(rng: np.random.Generator) -> tuple[float, float]:
    """(interior, exterior) wall thickness, m, within 0.1–0.3 m."""
    interior = _u(rng, 0.10, 0.18)
    exterior = _u(rng, max(interior, 0.18), 0.30)
    return interior, exterior


# --------------------------------------------------------------------------- corridor wing
@dataclass
class WingSpec:
    """Parameters of a corridor wing (rooms on both sides of one or more corridors)."""

    length_m: float
    n_corridors: int = 1
    corridor_w: tuple[float, float] = (1.6, 2.4)
    depth: tuple[float, float] = (3.5, 6.0)
    room_w: tuple[float, float] = (2.8, 5.5)
    n_vertical: int = 0
    deep_p: float = 0.2
    courtyard_p: float = 0.0
    lobby_p: float = 0.03
    shaft_p: float = 0.1
    dead_end_p: float = 0.35
    big_style: str = "openplan"
    room_style: str = "office"
    units: tuple[float, float] | None = None  # split each room into an apartment of this many rooms
    room_start_m: float = 0.0  # rooms start at this x; corridors always start at x = 0 (a hub)

    def width_estimate(self) -> float:
        d = sum(self.depth) / 2
        c = sum(self.corridor_w) / 2
        return self.n_corridors * (2 * d + c)


def _split(rng: np.random.Generator, a: float, b: float, w: tuple[float, float]) -> list[tuple[float, float]]:
    out = []
    x = a
    while b - x > 1e-6:
        width = _u(rng, *w)
        if b - x - width < 0.8 * w[0]:
            width = b - x
        out.append((x, x + width))
        x += width
    return out


def _rooms_in(
    plan: RectPlan, rng: np.random.Generator, spec: WingSpec, x0: float, y0: float, x1: float, y1: float,
    *, unit_counter: list[int], style: str,
) -> None:
    """One room (or an apartment unit of rooms) filling a rectangle."""
    area = (x1 - x0) * (y1 - y0)
    if spec.units is not None and area > 25.0:
        unit = unit_counter[0]
        unit_counter[0] += 1
        n = int(rng.integers(int(spec.units[0]), int(spec.units[1]) + 1))
        for r in _bsp(rng, (x0, y0, x1, y1), n, min_side=2.0):
            plan.add(*r, unit=unit, style="house")
        return
    if area < 9.0 and rng.random() < spec.shaft_p:
        plan.add(x0, y0, x1, y1, doorless=True, style="none")
        return
    if rng.random() < spec.lobby_p:
        plan.add(x0, y0, x1, y1, kind="corridor", group=0, style="corridor")
        return
    plan.add(x0, y0, x1, y1, style="storage" if area < 9.0 else style)


def _bsp(
    rng: np.random.Generator, rect: tuple[float, float, float, float], n: int, *, min_side: float
) -> list[tuple[float, float, float, float]]:
    """Split ``rect`` into about ``n`` axis-aligned rectangles with sides >= ``min_side``."""
    leaves = [rect]
    for _ in range(max(0, n - 1)):
        areas = [(r[2] - r[0]) * (r[3] - r[1]) for r in leaves]
        idx = int(np.argmax(areas))
        x0, y0, x1, y1 = leaves[idx]
        w, h = x1 - x0, y1 - y0
        vertical = w > h if abs(w - h) > 0.3 * min(w, h) else rng.random() < 0.5
        span = w if vertical else h
        if span < 2 * min_side:
            vertical = not vertical
            span = w if vertical else h
            if span < 2 * min_side:
                break
        t = _u(rng, min_side, span - min_side)
        if vertical:
            a, b = (x0, y0, x0 + t, y1), (x0 + t, y0, x1, y1)
        else:
            a, b = (x0, y0, x1, y0 + t), (x0, y0 + t, x1, y1)
        leaves[idx : idx + 1] = [a, b]
    return leaves


def corridor_wing(rng: np.random.Generator, spec: WingSpec) -> RectPlan:
    """Rooms on both sides of ``n_corridors`` parallel corridors along local +x, with cross corridors."""
    plan = RectPlan()
    bands: list[tuple[str, float, float]] = []
    corr_rows: list[tuple[float, float]] = []
    y = 0.0
    for i in range(spec.n_corridors):
        if i == 0:
            d = _u(rng, *spec.depth)
            bands.append(("strip", y, y + d))
            y += d
        c = _u(rng, *spec.corridor_w)
        corr_rows.append((y, y + c))
        bands.append(("corr", y, y + c))
        y += c
        if i < spec.n_corridors - 1:
            if rng.random() < spec.courtyard_p:
                d1, d2 = _u(rng, *spec.depth), _u(rng, *spec.depth)
                gap = _u(rng, 6.0, 16.0)
                bands += [("strip", y, y + d1), ("court", y + d1, y + d1 + gap), ("strip", y + d1 + gap, y + d1 + gap + d2)]
                y += d1 + gap + d2
            elif rng.random() < spec.deep_p:
                dd = _u(rng, 2 * spec.depth[0], 2 * spec.depth[1])
                bands.append(("deep", y, y + dd))
                y += dd
            else:
                d1, d2 = _u(rng, *spec.depth), _u(rng, *spec.depth)
                bands += [("strip", y, y + d1), ("strip", y + d1, y + d1 + d2)]
                y += d1 + d2
        else:
            d = _u(rng, *spec.depth)
            bands.append(("strip", y, y + d))
            y += d
    width = y
    length = spec.length_m
    # cross corridors
    verts: list[tuple[float, float, float, float]] = []
    if spec.n_vertical > 0:
        r0 = spec.room_start_m
        if spec.n_vertical == 1:
            xs = [_u(rng, r0 + 0.3 * (length - r0), r0 + 0.7 * (length - r0))]
        else:
            a = r0 + (_u(rng, 0.0, 0.15 * length) if rng.random() < 0.6 else 0.0)
            b = length - (_u(rng, 0.0, 0.15 * length) if rng.random() < 0.6 else 0.0)
            xs = list(np.linspace(a, b, spec.n_vertical))
        for xv in xs:
            cv = _u(rng, *spec.corridor_w)
            x0 = min(max(r0, xv - cv / 2), length - cv)
            lo, hi = corr_rows[0][0], corr_rows[-1][1]
            if spec.n_corridors == 1:
                if rng.random() < 0.5:
                    lo = 0.0
                else:
                    hi = width
            else:
                if rng.random() < 0.25:
                    lo = 0.0
                if rng.random() < 0.25:
                    hi = width
            verts.append((x0, lo, x0 + cv, hi))
    # corridor rows, possibly ending in a room (dead ends stay where corridors meet the outer wall)
    ends: list[tuple[float, float, float, float]] = []
    for cy0, cy1 in corr_rows:
        xa, xb = 0.0, length
        crossing = [v for v in verts if v[1] <= cy0 and v[3] >= cy1]
        if spec.room_start_m == 0.0 and rng.random() < spec.dead_end_p and all(v[0] > 4.0 for v in crossing):
            xa = _u(rng, 2.5, 4.0)
            ends.append((0.0, cy0, xa, cy1))
        if rng.random() < spec.dead_end_p and all(v[2] < length - 4.0 for v in crossing):
            xb = length - _u(rng, 2.5, 4.0)
            ends.append((xb, cy0, length, cy1))
        plan.add(xa, cy0, xb, cy1, kind="corridor", group=0, style="corridor")
    for v in verts:
        plan.add(*v, kind="corridor", group=0, style="corridor")
    for e in ends:
        plan.add(*e, style=spec.room_style)
    units = [0]
    for kind, y0, y1 in bands:
        if kind in ("corr", "court"):
            continue
        cuts = sorted((v[0], v[2]) for v in verts if v[1] < y1 - 1e-6 and v[3] > y0 + 1e-6)
        segments = []
        x = spec.room_start_m
        for a, b in cuts:
            if a > x + 1e-6:
                segments.append((x, a))
            x = max(x, b)
        if length > x + 1e-6:
            segments.append((x, length))
        for a, b in segments:
            if kind == "deep" and rng.random() < 0.5:
                for ra, rb in _split(rng, a, b, (spec.room_w[0] * 1.5, spec.room_w[1] * 2.5)):
                    _rooms_in(plan, rng, spec, ra, y0, rb, y1, unit_counter=units, style=spec.big_style)
            elif kind == "deep":
                mid = _u(rng, y0 + 0.4 * (y1 - y0), y0 + 0.6 * (y1 - y0))
                for ya, yb in ((y0, mid), (mid, y1)):
                    for ra, rb in _split(rng, a, b, spec.room_w):
                        _rooms_in(plan, rng, spec, ra, ya, rb, yb, unit_counter=units, style=spec.room_style)
            else:
                big = rng.random() < 0.12
                w = (spec.room_w[0] * 2, spec.room_w[1] * 3) if big else spec.room_w
                for ra, rb in _split(rng, a, b, w):
                    style = spec.big_style if (rb - ra) > spec.room_w[1] * 1.6 else spec.room_style
                    _rooms_in(plan, rng, spec, ra, y0, rb, y1, unit_counter=units, style=style)
    return plan


def _finish(
    plan: RectPlan, rng: np.random.Generator, walls: tuple[float, float], *, frame: Frame | None = None,
    clip: tuple[HalfPlane, ...] = (), clutter_amount: float = 1.0, external: tuple[int, ...] = (),
    **door_kw: Any,
) -> Layout:
    plan.place_doors(rng, clip=clip, external_circulation=external, **door_kw)
    plan.furnish(rng, wall_half_m=walls[0] / 2, amount=clutter_amount)
    plan.wall_bumps(rng, wall_half_m=walls[0] / 2)
    layout = plan.to_layout(frame or Frame(), clip=clip)
    layout.wall_interior_m, layout.wall_exterior_m = walls
    return layout


def _target_area(rng: np.random.Generator, size: str) -> float:
    if size == "small":
        return _u(rng, 40.0, 85.0)
    if size == "medium":
        return float(np.exp(rng.uniform(np.log(180.0), np.log(3000.0))))
    return _u(rng, 12_500.0, 15_500.0)


# --------------------------------------------------------------------------- families
def _n_corridors(rng: np.random.Generator, area: float, per_corridor_m: float, aspect: tuple[float, float]) -> int:
    width = math.sqrt(area / _u(rng, *aspect))
    return max(1, int(round(width / per_corridor_m)))


def _maybe_rotate(rng: np.random.Generator, p: float = 0.25) -> Frame:
    return Frame(0.0, 0.0, _u(rng, -math.pi, math.pi) if rng.random() < p else 0.0)


@FAMILIES.register("office")
def office(rng: np.random.Generator, size: str) -> tuple[Layout, dict[str, Any]]:
    """Offices: one or more corridors with rooms on both sides, cross corridors and loops."""
    walls = _wall_thickness(rng)
    area = _target_area(rng, size)
    if size == "small":
        spec = WingSpec(length_m=0.0, depth=(3.0, 4.0), room_w=(2.6, 4.0), corridor_w=(1.3, 1.8), deep_p=0.0,
                        lobby_p=0.0, shaft_p=0.0, dead_end_p=0.0)
    else:
        n_corr = min(_n_corridors(rng, area, 12.5, (1.2, 3.0)), 8)
        spec = WingSpec(length_m=0.0, n_corridors=n_corr, depth=(3.8, 6.5), room_w=(2.8, 5.5),
                        corridor_w=(1.6, 2.6), deep_p=0.3)
        if n_corr >= 2:
            spec.n_vertical = int(rng.integers(2, 4)) if area > 3000 else int(rng.integers(1, 3))
        elif rng.random() < 0.4:
            spec.n_vertical = 1
    spec.length_m = max(6.0, area / spec.width_estimate())
    plan = corridor_wing(rng, spec)
    frame = _maybe_rotate(rng)
    layout = _finish(plan, rng, walls, frame=frame)
    return layout, {"kind": "office", "length_m": spec.length_m, "n_corridors": spec.n_corridors,
                    "n_vertical": spec.n_vertical, "wall_m": list(walls), "target_area_m2": area,
                    "rotation_rad": frame.yaw_rad}


@FAMILIES.register("institutional")
def institutional(rng: np.random.Generator, size: str) -> tuple[Layout, dict[str, Any]]:
    """Hospital, school and university floors: a grid of corridors with loops, courtyards, big rooms."""
    walls = _wall_thickness(rng)
    area = _target_area(rng, size) if size != "medium" else _u(rng, 900.0, 6000.0)
    kind = ["hospital", "school", "university"][int(rng.integers(3))]
    if size == "small":
        spec = WingSpec(length_m=0.0, depth=(3.0, 4.2), room_w=(2.6, 4.2), corridor_w=(1.6, 2.0), deep_p=0.0,
                        lobby_p=0.0, shaft_p=0.0, dead_end_p=0.0, room_style="office")
    else:
        n_corr = min(max(2, _n_corridors(rng, area, 15.0, (1.0, 2.5))), 8)
        spec = WingSpec(
            length_m=0.0, n_corridors=n_corr, depth=(4.5, 7.5) if kind != "hospital" else (3.8, 6.0),
            room_w=(3.0, 6.5) if kind != "hospital" else (3.0, 4.8), corridor_w=(2.2, 3.4),
            n_vertical=int(rng.integers(2, 5)), deep_p=0.35, courtyard_p=0.3 if size == "large" else 0.15,
            lobby_p=0.05, big_style="lecture" if kind != "hospital" else "office",
            room_style="office" if kind != "school" else "lecture",
        )
    spec.length_m = max(6.0, area / spec.width_estimate())
    plan = corridor_wing(rng, spec)
    frame = _maybe_rotate(rng, 0.15)
    layout = _finish(plan, rng, walls, frame=frame, second_door_p=0.3, inter_room_p=0.1)
    return layout, {"kind": kind, "length_m": spec.length_m, "n_corridors": spec.n_corridors,
                    "n_vertical": spec.n_vertical, "wall_m": list(walls), "target_area_m2": area,
                    "rotation_rad": frame.yaw_rad}


def _house_plan(rng: np.random.Generator, area: float, *, unit: int = -1) -> RectPlan:
    """A house or apartment: rooms off a hall (no corridor), rooms behind rooms."""
    plan = RectPlan()
    aspect = _u(rng, 1.0, 1.8)
    w = math.sqrt(area * aspect)
    h = area / w
    hall_w = _u(rng, 1.3, 2.4)
    hy0 = _u(rng, 0.3 * h, 0.6 * h)
    hy1 = min(hy0 + hall_w, h - 2.2)
    hy0 = hy1 - hall_w
    ha = _u(rng, 0.0, 0.3 * w) if rng.random() < 0.7 else 0.0
    hb = w - (_u(rng, 0.0, 0.3 * w) if rng.random() < 0.7 else 0.0)
    if hb - ha < 2.5:
        ha, hb = 0.0, w
    plan.add(ha, hy0, hb, hy1, kind="corridor", group=0, style="corridor")
    n_rooms = max(2, int(round(area / _u(rng, 11.0, 20.0))))
    regions = [(0.0, 0.0, w, hy0), (0.0, hy1, w, h)]
    if ha > 1.6:
        regions.append((0.0, hy0, ha, hy1))
    if w - hb > 1.6:
        regions.append((hb, hy0, w, hy1))
    total = sum((r[2] - r[0]) * (r[3] - r[1]) for r in regions)
    living = rng.random() < 0.5
    for reg in regions:
        share = (reg[2] - reg[0]) * (reg[3] - reg[1]) / total
        rooms = _bsp(rng, reg, max(1, int(round(n_rooms * share))), min_side=2.0)
        for r in rooms:
            ra = (r[2] - r[0]) * (r[3] - r[1])
            if living and ra > 20.0:
                plan.add(*r, kind="corridor", group=0, style="house")
                living = False
            elif ra < 6.0 and rng.random() < 0.1:
                plan.add(*r, doorless=True, style="none", unit=unit)
            else:
                plan.add(*r, style="house" if ra > 5.0 else "storage", unit=unit)
    return plan


@FAMILIES.register("house")
def house(rng: np.random.Generator, size: str) -> tuple[Layout, dict[str, Any]]:
    """Houses and apartments (rooms off a hall); apartment blocks for the larger sizes."""
    walls = _wall_thickness(rng)
    area = _target_area(rng, size)
    if size == "small" or (size == "medium" and area < 450.0):
        plan = _house_plan(rng, area)
        kind = "apartment" if size == "small" else "house"
        frame = _maybe_rotate(rng)
        layout = _finish(plan, rng, walls, frame=frame, second_door_p=0.1, inter_room_p=0.1)
        return layout, {"kind": kind, "wall_m": list(walls), "target_area_m2": area,
                        "rotation_rad": frame.yaw_rad}
    n_corr = min(_n_corridors(rng, area, 19.0, (1.2, 3.0)), 6)
    spec = WingSpec(length_m=0.0, n_corridors=n_corr, depth=(7.0, 10.0), room_w=(6.0, 10.0),
                    corridor_w=(1.6, 2.4), deep_p=0.0, units=(3, 6), n_vertical=int(rng.integers(1, 3)) if n_corr > 1 else 0,
                    dead_end_p=0.5)
    spec.length_m = max(10.0, area / spec.width_estimate())
    plan = corridor_wing(rng, spec)
    frame = _maybe_rotate(rng)
    layout = _finish(plan, rng, walls, frame=frame, second_door_p=0.0, inter_room_p=0.15)
    return layout, {"kind": "apartment block", "length_m": spec.length_m, "n_corridors": n_corr,
                    "wall_m": list(walls), "target_area_m2": area, "rotation_rad": frame.yaw_rad}


def _hall_contents(
    rng: np.random.Generator, plan: RectPlan, i: int, kind: str, wall_half_m: float
) -> None:
    """Pillars, partitions, booths, shelving rows or machines in hall rectangle ``i``."""
    x0, y0, x1, y1 = plan.rects[i]
    keep = plan.keepouts(i, 1.2)

    def put(item: tuple[float, float, float, float], structural: bool) -> None:
        if hits_keepout(item, keep):
            return
        (plan.obstacles if structural else plan.clutter).append(rect_polygon(*item))

    # pillar grid
    sx, sy = _u(rng, 5.0, 9.0), _u(rng, 5.0, 9.0)
    ps = _u(rng, 0.3, 0.7)
    round_p = rng.random() < 0.4
    for px in np.arange(x0 + sx, x1 - 2.0, sx):
        for py in np.arange(y0 + sy, y1 - 2.0, sy):
            if hits_keepout((px - ps, py - ps, px + ps, py + ps), keep):
                continue
            if round_p:
                plan.obstacles.append(regular_polygon(float(px), float(py), ps / 2, 12))
            else:
                plan.obstacles.append(rect_polygon(px - ps / 2, py - ps / 2, px + ps / 2, py + ps / 2))
    m = wall_half_m + 2.5
    if kind == "warehouse":
        depth, aisle = _u(rng, 0.8, 2.0), _u(rng, 2.0, 3.2)
        horizontal = (x1 - x0) >= (y1 - y0)
        cross = rng.random() < 0.6
        a0, a1, b0, b1 = (x0, x1, y0, y1) if horizontal else (y0, y1, x0, x1)
        mid = (a0 + a1) / 2
        b = b0 + m
        while b + depth < b1 - m:
            spans = [(a0 + m, mid - 1.5), (mid + 1.5, a1 - m)] if cross else [(a0 + m, a1 - m)]
            for sa, sb in spans:
                if sb - sa > 1.0:
                    put((sa, b, sb, b + depth) if horizontal else (b, sa, b + depth, sb), False)
            b += depth + aisle
    elif kind == "exhibition":
        t = _u(rng, 0.08, 0.12)
        bw, bd = _u(rng, 2.5, 4.0), _u(rng, 2.0, 3.0)
        y = y0 + m
        while y + 2 * bd < y1 - m:
            x = x0 + m
            while x + bw < x1 - m:
                # two booths back to back, open to the aisles above and below
                put((x, y, x + t, y + 2 * bd), True)
                put((x, y + bd - t / 2, x + bw, y + bd + t / 2), True)
                x += bw
            put((x, y, x + t, y + 2 * bd), True)
            y += 2 * bd + _u(rng, 2.5, 4.0)
    elif kind == "factory":
        for _ in range(int(rng.poisson((x1 - x0) * (y1 - y0) / 40.0))):
            a, b = _u(rng, 1.0, 4.0), _u(rng, 1.0, 3.0)
            if x1 - x0 - 2 * m < a or y1 - y0 - 2 * m < b:
                continue
            mx, my = _u(rng, x0 + m, x1 - m - a), _u(rng, y0 + m, y1 - m - b)
            put((mx, my, mx + a, my + b), False)
    else:  # open hall with free-standing partitions
        t = _u(rng, 0.08, 0.14)
        for _ in range(int(rng.poisson((x1 - x0) * (y1 - y0) / 80.0))):
            ln = _u(rng, 2.0, 6.0)
            px, py = _u(rng, x0 + m, max(x0 + m, x1 - m - ln)), _u(rng, y0 + m, max(y0 + m, y1 - m - ln))
            put((px, py, px + ln, py + t) if rng.random() < 0.5 else (px, py, px + t, py + ln), True)


@FAMILIES.register("hall")
def hall(rng: np.random.Generator, size: str) -> tuple[Layout, dict[str, Any]]:
    """Open halls (warehouses, exhibition halls, factories) with pillars and partitions, side rooms."""
    walls = _wall_thickness(rng)
    area = _target_area(rng, size)
    plan = RectPlan()
    kinds: list[str] = []
    band = _u(rng, 3.5, 5.5)
    if size == "small":
        w = _u(rng, 6.0, 9.0)
        hh = area * 0.7 / w
        plan.add(0.0, 0.0, w, hh, kind="hall", group=0, style="hall")
        kinds.append("open")
        for a, b in _split(rng, 0.0, w, (2.5, 4.5)):
            plan.add(a, hh, b, hh + _u(rng, 2.4, 3.2) if False else hh + 2.8, style="storage")
        layout_kind = "workshop"
    else:
        n = 1 if size == "medium" and area < 1500 else int(rng.integers(2, 4))
        m = 1 if n == 1 else int(rng.integers(1, 3)) if size == "medium" else int(rng.integers(2, 4))
        hall_area = area * (0.8 if size == "medium" else 0.75) / (n * m)
        aspect = _u(rng, 1.0, 2.0)
        hw, hh = math.sqrt(hall_area * aspect), math.sqrt(hall_area / aspect)
        g = 0
        for i in range(n):
            for j in range(m):
                k = ["warehouse", "exhibition", "factory", "open"][int(rng.integers(4))]
                plan.add(i * hw, j * hh, (i + 1) * hw, (j + 1) * hh, kind="hall", group=g, style="hall")
                kinds.append(k)
                g += 1
        total_w, total_h = n * hw, m * hh
        sides = [0] if size == "medium" else [0, 1, 2, 3]
        if size == "medium" and rng.random() < 0.5:
            sides.append(2)
        rw = (3.0, 5.0) if size == "medium" else (2.8, 4.2)
        for side in sides:
            if side == 0:
                for a, b in _split(rng, 0.0, total_w, rw):
                    plan.add(a, -band, b, 0.0, style="office")
            elif side == 2:
                for a, b in _split(rng, 0.0, total_w, rw):
                    plan.add(a, total_h, b, total_h + band, style="office")
            elif side == 1:
                for a, b in _split(rng, 0.0, total_h, rw):
                    plan.add(total_w, a, total_w + band, b, style="office")
            else:
                for a, b in _split(rng, 0.0, total_h, rw):
                    plan.add(-band, a, 0.0, b, style="office")
        layout_kind = "hall complex" if n * m > 1 else kinds[0] + " hall"
    plan.place_doors(rng, group_doors=(2, 4), second_door_p=0.1, inter_room_p=0.05)
    for i, k in enumerate(kinds):
        _hall_contents(rng, plan, i, k, walls[0] / 2)
    plan.furnish(rng, wall_half_m=walls[0] / 2)
    plan.wall_bumps(rng, wall_half_m=walls[0] / 2)
    frame = _maybe_rotate(rng)
    layout = plan.to_layout(frame)
    layout.wall_interior_m, layout.wall_exterior_m = walls
    return layout, {"kind": layout_kind, "halls": kinds, "wall_m": list(walls), "target_area_m2": area,
                    "rotation_rad": frame.yaw_rad}


def _end_clip(rng: np.random.Generator, length: float, half_w: float, room_start: float) -> tuple[str, tuple[HalfPlane, ...]]:
    """A diagonal or rounded far end for a wing along +x (local half-planes)."""
    r = rng.random()
    if r < 0.4:
        phi = _u(rng, -0.9, 0.9)
        if length - half_w * abs(math.tan(phi)) < room_start + 6.0:
            return "square", ()
        return "diagonal", ((math.cos(phi), math.sin(phi), math.cos(phi) * length),)
    if r < 0.7:
        rho = _u(rng, 1.0, 1.6) * half_w
        cx = length - rho
        if cx < room_start + 4.0:
            return "square", ()
        planes = []
        for t in np.linspace(-math.pi / 2, math.pi / 2, 33):
            planes.append((math.cos(t), math.sin(t), math.cos(t) * cx + rho))
        return "rounded", tuple(planes)
    return "square", ()


@FAMILIES.register("irregular")
def irregular(rng: np.random.Generator, size: str) -> tuple[Layout, dict[str, Any]]:
    """Wings at arbitrary angles around a hub (rotunda, atrium courtyard), diagonal and curved walls."""
    walls = _wall_thickness(rng)
    area = _target_area(rng, size)
    if size == "small":
        spec = WingSpec(length_m=0.0, depth=(3.0, 4.0), room_w=(2.6, 4.0), corridor_w=(1.3, 1.8), deep_p=0.0,
                        lobby_p=0.0, shaft_p=0.0, dead_end_p=0.0)
        spec.length_m = max(7.0, area / spec.width_estimate() * 1.15)
        plan = corridor_wing(rng, spec)
        small_w = max(r[3] for r in plan.rects)
        end, clip = _end_clip(rng, spec.length_m, small_w / 2, 0.0)
        plan.shift(0.0, -small_w / 2)
        frame = Frame(0.0, 0.0, _u(rng, -math.pi, math.pi))
        layout = _finish(plan, rng, walls, frame=frame, clip=clip)
        return layout, {"kind": "angled wing", "end": end, "wall_m": list(walls), "target_area_m2": area,
                        "rotation_rad": frame.yaw_rad}
    k = 2 if area < 700 else int(rng.integers(2, 5)) if size == "medium" else int(rng.integers(3, 5))
    per_wing = area / k
    n_corr = 1 if per_wing < 1500 else max(1, int(round(math.sqrt(per_wing / _u(rng, 0.8, 1.5)) / 12.5)))
    spec0 = WingSpec(length_m=0.0, n_corridors=n_corr, depth=(3.8, 6.0), room_w=(2.8, 5.0), corridor_w=(1.6, 2.6))
    half_w = spec0.width_estimate() / 2 + 1.0
    min_gap = math.radians(100.0 if k == 2 else 360.0 / k * 0.7)
    for _ in range(200):
        angles = np.sort(rng.uniform(0.0, 2 * math.pi, k)).astype(np.float64)
        gaps = np.diff(np.concatenate([angles, angles[:1] + 2 * math.pi]))
        if gaps.min() >= min_gap:
            break
    else:
        angles = (np.arange(k) * (2 * math.pi / k) + rng.uniform(0, 2 * math.pi)).astype(np.float64)
        gaps = np.full(k, 2 * math.pi / k)
    radius = max(_u(rng, 5.0, 9.0), (half_w + 0.5) / math.tan(float(gaps.min()) / 2))
    hub_area = math.pi * radius * radius
    wing_len = max(radius + 8.0, radius + max(area - hub_area, 100.0 * k) / (k * 2 * half_w))
    layout = Layout()
    ends = []
    for ang in angles:
        spec = WingSpec(length_m=wing_len * _u(rng, 0.75, 1.25), n_corridors=n_corr, depth=spec0.depth,
                        room_w=spec0.room_w, corridor_w=spec0.corridor_w, room_start_m=radius,
                        n_vertical=1 if rng.random() < 0.3 else 0, deep_p=0.25)
        plan = corridor_wing(rng, spec)
        width = max(r[3] for r in plan.rects)
        plan.shift(0.0, -width / 2)
        end, clip = _end_clip(rng, spec.length_m, width / 2, radius)
        ends.append(end)
        wing = _finish(plan, rng, walls, frame=Frame(0.0, 0.0, float(ang)), clip=clip)
        layout.extend(wing)
    # the hub: a rotunda or polygonal atrium joining the corridors, maybe with an open courtyard
    sides = int(rng.choice([6, 8, 48]))
    hub = regular_polygon(0.0, 0.0, radius / math.cos(math.pi / sides), sides, _u(rng, 0, 2 * math.pi))
    layout.spaces.append(Space(hub, "hall", 0))
    court = radius > 9.0 and rng.random() < 0.6
    if court:
        cr = _u(rng, 2.5, radius - 5.0)
        layout.voids.append(regular_polygon(0.0, 0.0, cr, int(rng.choice([4, 6, 48])), _u(rng, 0, 2 * math.pi)))
        pill_r = cr + 1.8
    else:
        pill_r = radius * 0.55
    if rng.random() < 0.7:
        n_p = int(max(6, 2 * math.pi * pill_r / _u(rng, 3.0, 5.0)))
        for t in np.arange(n_p) * (2 * math.pi / n_p):
            layout.obstacles.append(regular_polygon(pill_r * math.cos(t), pill_r * math.sin(t), 0.25, 10))
    layout.wall_interior_m, layout.wall_exterior_m = walls
    return layout, {"kind": "hub and wings", "wings": k, "angles_rad": angles.tolist(), "hub_radius_m": radius,
                    "ends": ends, "courtyard": court, "wall_m": list(walls), "target_area_m2": area}
