"""Building families: each turns a random generator and a size class into a :class:`Layout`.

``FAMILIES`` maps a family name to a builder ``(rng, size) -> (Layout, parameters)``;
``parameters`` is a JSON-able record of the choices made (stored in the metadata).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from mapcomplete._registry import Registry
from mapcomplete.envs.geometry import Frame, HalfPlane
from mapcomplete.envs.layout import Layout, RectPlan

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
    start_x_m: float = 0.0  # corridors start at this x (wings attached to a hub start at 0)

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
        if spec.n_vertical == 1:
            xs = [_u(rng, 0.3 * length, 0.7 * length)]
        else:
            a = _u(rng, 0.0, 0.15 * length) if rng.random() < 0.6 else 0.0
            b = length - (_u(rng, 0.0, 0.15 * length) if rng.random() < 0.6 else 0.0)
            xs = list(np.linspace(a, b, spec.n_vertical))
        for xv in xs:
            cv = _u(rng, *spec.corridor_w)
            x0 = min(max(0.0, xv - cv / 2), length - cv)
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
        xa, xb = spec.start_x_m, length
        crossing = [v for v in verts if v[1] <= cy0 and v[3] >= cy1]
        if spec.start_x_m == 0.0 and rng.random() < spec.dead_end_p and all(v[0] > 4.0 for v in crossing):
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
        x = spec.start_x_m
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
@FAMILIES.register("office")
def office(rng: np.random.Generator, size: str) -> tuple[Layout, dict[str, Any]]:
    """Offices: one or more corridors with rooms on both sides, cross corridors and loops."""
    walls = _wall_thickness(rng)
    area = _target_area(rng, size)
    if size == "small":
        spec = WingSpec(length_m=0.0, depth=(3.0, 4.0), room_w=(2.6, 4.0), corridor_w=(1.3, 1.8), deep_p=0.0,
                        lobby_p=0.0, shaft_p=0.0, dead_end_p=0.0)
    else:
        n_corr = 1 if area < 900 else int(rng.integers(1, 3)) if area < 2500 else int(rng.integers(2, 4))
        if size == "large":
            n_corr = int(rng.integers(3, 5))
        spec = WingSpec(length_m=0.0, n_corridors=n_corr, depth=(3.8, 6.5), room_w=(2.8, 5.5),
                        corridor_w=(1.6, 2.6), deep_p=0.3)
        if n_corr >= 2:
            spec.n_vertical = int(rng.integers(2, 4)) if size == "large" else int(rng.integers(1, 3))
        elif rng.random() < 0.4:
            spec.n_vertical = 1
    spec.length_m = max(6.0, area / spec.width_estimate())
    plan = corridor_wing(rng, spec)
    layout = _finish(plan, rng, walls, frame=Frame(0.0, 0.0, 0.0))
    return layout, {"kind": "office", "length_m": spec.length_m, "n_corridors": spec.n_corridors,
                    "n_vertical": spec.n_vertical, "wall_m": list(walls), "target_area_m2": area}
