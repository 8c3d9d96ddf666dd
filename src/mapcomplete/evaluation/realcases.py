"""Hard cases from real floor plans: one whole room missing against a few scattered corners.

The reference rule calls a map *not-explored* when a cluster of still-unknown ground-truth free
space is larger than β = 1 m². A model that only looks at how much of the map is unknown cannot
tell the two cases this module builds apart, although the rule gives them opposite labels:

* **room missing** — from a complete map, the free cells of one whole room (its polygon from the
  vector plan, :func:`mapcomplete.envs.xmlplan.room_mask`) go back to UNKNOWN: the map lacks a
  room, truth *not-explored*. What happens to the room's walls and furniture is
  ``CaseOptions.room_walls``: ``"kept"`` (every OCCUPIED cell stays: a closed outline around an
  unknown hole, the case set of every session before the fourteenth) or ``"seen-from-outside"``
  (only the OCCUPIED cells next to a free cell outside the room stay — what a robot that never
  looked into the room has seen of it; the furniture, the inner faces of thick walls and the
  outer walls within ``room_wall_reach_m`` of the room go back to UNKNOWN too). Only rooms whose
  ground-truth free area exceeds ``min_room_m2`` (default 4 m², well above β) are used, and never
  the room the robot starts in (a robot's map always holds its surroundings).
* **corners** — from the same complete map, several (``patches`` = 3–6) sub-m² patches at room
  corners (polygon vertices: the part of the room within a square around the vertex) go back to
  UNKNOWN, at least ``min_patch_spacing_m`` apart: the missed corners of a finished exploration,
  truth *explored*.

Every case is labelled with the reference rule against the environment's ground truth
(:class:`mapcomplete.dataset.labels.LabelRule`); a case whose rule label is not the intended one
(a room the base map had already half missed, a patch that joined a sensor shadow into a cluster
over β) is dropped and counted, not relabelled. All random choices take a
:class:`numpy.random.Generator`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mapcomplete.dataset.labels import LabelRule
from mapcomplete.errors import EvaluationError
from mapcomplete.grid import Cell, OccupancyGrid

__all__ = [
    "CASE_KINDS",
    "ROOM_WALLS",
    "CaseOptions",
    "MapCase",
    "CaseSet",
    "blank_room",
    "blank_patches",
    "corner_patch",
    "complete_map",
    "build_case_set",
]

#: ``base`` is the complete map itself (a control: it should be called explored)
CASE_KINDS = ("base", "room-missing", "corners")

#: what a room-missing case keeps of the room's OCCUPIED cells (see the module docstring)
ROOM_WALLS = ("kept", "seen-from-outside")

RoomMaskFn = Callable[[OccupancyGrid, Any], NDArray[np.bool_]]


def _default_room_mask(grid: OccupancyGrid, polygon_m: Any) -> NDArray[np.bool_]:
    from mapcomplete.envs.xmlplan import room_mask

    return room_mask(grid, polygon_m)


@dataclass(frozen=True)
class CaseOptions:
    """How many cases of each kind a map gives, and their sizes."""

    #: smallest ground-truth free area of a room to blank, m² (must exceed the rule's β)
    min_room_m2: float = 4.0
    #: rooms blanked per map (one case each), drawn at random among the eligible ones
    rooms_per_map: int = 4
    #: corner cases per map
    corner_sets_per_map: int = 4
    #: patches per corner case, drawn uniformly in [lo, hi]
    patches: tuple[int, int] = (3, 6)
    #: half-side of the square around a room vertex, m, drawn uniformly in [lo, hi]
    patch_half_side_m: tuple[float, float] = (0.4, 0.9)
    #: a patch whose ground-truth free area reaches this is not used, m² (below β)
    max_patch_m2: float = 0.9
    #: smallest distance between two patches' vertices, m
    min_patch_spacing_m: float = 2.0
    #: the blanked room's OCCUPIED cells: one of ROOM_WALLS
    room_walls: str = "kept"
    #: with ``room_walls="seen-from-outside"``: how far beyond the room polygon its walls reach, m
    room_wall_reach_m: float = 0.4

    def __post_init__(self) -> None:
        if not (math.isfinite(self.min_room_m2) and self.min_room_m2 > 0):
            raise EvaluationError(f"min_room_m2: expected a number > 0 m², got {self.min_room_m2!r}")
        for name in ("rooms_per_map", "corner_sets_per_map"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise EvaluationError(f"{name}: expected an integer >= 0, got {v!r}")
        lo, hi = self.patches
        if not (isinstance(lo, int) and isinstance(hi, int) and 1 <= lo <= hi):
            raise EvaluationError(f"patches: expected integers 1 <= lo <= hi, got {self.patches!r}")
        a, b = self.patch_half_side_m
        if not (0 < a <= b and math.isfinite(b)):
            raise EvaluationError(f"patch_half_side_m: expected 0 < lo <= hi m, got {self.patch_half_side_m!r}")
        if not (math.isfinite(self.max_patch_m2) and self.max_patch_m2 > 0):
            raise EvaluationError(f"max_patch_m2: expected a number > 0 m², got {self.max_patch_m2!r}")
        if not (math.isfinite(self.min_patch_spacing_m) and self.min_patch_spacing_m >= 0):
            raise EvaluationError(f"min_patch_spacing_m: expected a number >= 0 m, got {self.min_patch_spacing_m!r}")
        if self.room_walls not in ROOM_WALLS:
            raise EvaluationError(f"room_walls: expected one of {', '.join(ROOM_WALLS)}, got {self.room_walls!r}")
        if not (math.isfinite(self.room_wall_reach_m) and self.room_wall_reach_m >= 0):
            raise EvaluationError(f"room_wall_reach_m: expected a number >= 0 m, got {self.room_wall_reach_m!r}")

    def to_dict(self) -> dict[str, Any]:
        return {"min_room_m2": self.min_room_m2, "rooms_per_map": self.rooms_per_map,
                "corner_sets_per_map": self.corner_sets_per_map, "patches": list(self.patches),
                "patch_half_side_m": list(self.patch_half_side_m), "max_patch_m2": self.max_patch_m2,
                "min_patch_spacing_m": self.min_patch_spacing_m, "room_walls": self.room_walls,
                "room_wall_reach_m": self.room_wall_reach_m}


@dataclass(frozen=True)
class MapCase:
    """One partial map of the case set, with its rule label."""

    kind: str  # one of CASE_KINDS
    grid: OccupancyGrid
    intended_explored: bool
    explored: bool  # the reference rule's label against the ground truth
    area_fraction: float
    largest_cluster_m2: float
    blanked_m2: float  # ground-truth free area turned unknown by the case
    detail: dict[str, Any] = field(default_factory=dict)  # room id/label/area, patch areas

    def row(self) -> dict[str, Any]:
        """Plain values (no grid), for tables."""
        return {"kind": self.kind, "intended_explored": self.intended_explored, "explored": self.explored,
                "area_fraction": self.area_fraction, "largest_cluster_m2": self.largest_cluster_m2,
                "blanked_m2": self.blanked_m2, **self.detail}


@dataclass
class CaseSet:
    """The cases of one map, and what was left out."""

    cases: list[MapCase]
    skipped: dict[str, int]

    def of_kind(self, kind: str) -> list[MapCase]:
        return [c for c in self.cases if c.kind == kind]


def blank_room(cells: NDArray[np.uint8], room: NDArray[np.bool_], *, walls: str = "kept",
               wall_reach_cells: int = 0) -> NDArray[np.uint8]:
    """``cells`` [rows, cols] with the FREE cells of ``room`` back to UNKNOWN.

    ``walls="kept"``: every OCCUPIED cell stays. ``walls="seen-from-outside"``: of the OCCUPIED
    cells within ``wall_reach_cells`` (8-connected steps) of ``room``, only those with a FREE
    8-neighbour outside ``room`` stay; the others (furniture, the room's side of thick walls, outer
    walls that face no known free space) go back to UNKNOWN too.
    """
    if walls not in ROOM_WALLS:
        raise EvaluationError(f"walls: expected one of {', '.join(ROOM_WALLS)}, got {walls!r}")
    if isinstance(wall_reach_cells, bool) or not isinstance(wall_reach_cells, int) or wall_reach_cells < 0:
        raise EvaluationError(f"wall_reach_cells: expected an integer >= 0, got {wall_reach_cells!r}")
    out: NDArray[np.uint8] = cells.copy()
    free = cells == int(Cell.FREE)
    out[room & free] = int(Cell.UNKNOWN)
    if walls == "kept":
        return out
    from scipy import ndimage as ndi

    eight = np.ones((3, 3), bool)
    zone = ndi.binary_dilation(room, structure=eight, iterations=wall_reach_cells) if wall_reach_cells else room
    seen = ndi.binary_dilation(free & ~room, structure=eight)
    out[zone & (cells == int(Cell.OCCUPIED)) & ~seen] = int(Cell.UNKNOWN)
    return out


def blank_patches(cells: NDArray[np.uint8], patches: Sequence[NDArray[np.bool_]]) -> NDArray[np.uint8]:
    """``cells`` with the FREE cells of every patch back to UNKNOWN."""
    out: NDArray[np.uint8] = cells.copy()
    for p in patches:
        out[p & (out == int(Cell.FREE))] = int(Cell.UNKNOWN)
    return out


def corner_patch(grid: OccupancyGrid, room: NDArray[np.bool_], vertex_m: tuple[float, float],
                 half_side_m: float) -> NDArray[np.bool_]:
    """The cells of ``room`` whose centres lie in the square of half-side ``half_side_m`` around
    the vertex (map frame, metres): the room's corner there."""
    rows, cols = grid.shape
    rr, cc = grid.world_to_cell(float(vertex_m[0]), float(vertex_m[1]))
    r, c = int(rr), int(cc)
    k = int(math.ceil(half_side_m / grid.resolution_m)) + 1
    out = np.zeros(grid.shape, np.bool_)
    r0, r1, c0, c1 = max(0, r - k), min(rows, r + k + 1), max(0, c - k), min(cols, c + k + 1)
    if r0 >= r1 or c0 >= c1:
        return out
    ri, ci = np.mgrid[r0:r1, c0:c1]
    x, y = grid.cell_to_world(ri.ravel(), ci.ravel())
    o = grid.origin
    # the square is axis-aligned in the map frame's own axes (the grid's frame when yaw = 0)
    dx = np.asarray(x, np.float64) - float(vertex_m[0])
    dy = np.asarray(y, np.float64) - float(vertex_m[1])
    cy, sy = math.cos(o.yaw), math.sin(o.yaw)
    du, dv = cy * dx + sy * dy, -sy * dx + cy * dy
    inside = (np.abs(du) <= half_side_m + 1e-9) & (np.abs(dv) <= half_side_m + 1e-9)
    out[ri.ravel()[inside], ci.ravel()[inside]] = True
    return out & room


def complete_map(cells: NDArray[np.uint8], env_cells: NDArray[np.uint8], truth_free: NDArray[np.bool_], *,
                 margin_cells: int = 2) -> NDArray[np.uint8]:
    """A robot's final map made complete: the ground-truth free cells it never saw, and the
    environment's cells within ``margin_cells`` of them (the walls behind), are filled in from
    the environment's map; everything the robot saw stays as it saw it."""
    from scipy import ndimage as ndi

    missing = truth_free & (cells == int(Cell.UNKNOWN))
    if not missing.any():
        same: NDArray[np.uint8] = cells.copy()
        return same
    near = ndi.binary_dilation(missing, structure=np.ones((3, 3), bool), iterations=max(0, int(margin_cells))) \
        if margin_cells > 0 else missing
    out: NDArray[np.uint8] = cells.copy()
    fill = near & (cells == int(Cell.UNKNOWN)) & (env_cells != int(Cell.UNKNOWN))
    out[fill] = env_cells[fill]
    return out


def _point_cell(grid: OccupancyGrid, x: float, y: float) -> tuple[int, int] | None:
    rr, cc = grid.world_to_cell(float(x), float(y))
    r, c = int(rr), int(cc)
    return (r, c) if bool(grid.contains(r, c)) else None


def build_case_set(
    base: OccupancyGrid,
    truth_free: NDArray[np.bool_],
    rooms: Sequence[dict[str, Any]],
    rng: np.random.Generator,
    *,
    start_xy: tuple[float, float] | None = None,
    options: CaseOptions | None = None,
    rule: LabelRule | None = None,
    room_mask_fn: RoomMaskFn | None = None,
    env_cells: NDArray[np.uint8] | None = None,
) -> CaseSet:
    """The cases of one complete map (see the module docstring).

    ``base`` is the complete map (the final snapshot of a run, or the environment's map);
    ``truth_free`` the ground-truth free cells in ``base``'s frame; ``rooms`` the environment's
    ``metadata["rooms"]`` (dicts with ``id``, ``label``, ``polygon_m``). The base map itself is
    the first case (kind ``base``). When the rule does not call ``base`` explored (a robot's final
    map may miss a strip it only saw at a grazing angle) and ``env_cells`` (the environment's map
    in the same frame) is given, the base is first made complete with :func:`complete_map`
    (``detail["base"] = "completed"``); a base still not explored gives no other case
    (``skipped["base_not_explored"]``).
    """
    if not isinstance(rng, np.random.Generator):
        raise EvaluationError(f"rng: expected a numpy.random.Generator, got {type(rng).__name__}")
    opts = options if options is not None else CaseOptions()
    lab = rule if rule is not None else LabelRule()
    mask_fn = room_mask_fn if room_mask_fn is not None else _default_room_mask
    truth = np.asarray(truth_free, dtype=np.bool_)
    if truth.shape != base.shape:
        raise EvaluationError(f"truth_free has shape {truth.shape}, the map {base.shape}")
    res = base.resolution_m
    cell_m2 = res * res
    skipped = {"base_not_explored": 0, "room_too_small": 0, "room_of_start": 0, "room_label_differs": 0,
               "corner_label_differs": 0, "corner_too_few_patches": 0}

    def labelled(kind: str, cells: NDArray[np.uint8], intended: bool, blanked: int,
                 detail: dict[str, Any]) -> MapCase:
        s = lab.label(cells, truth, resolution_m=res)
        return MapCase(kind=kind, grid=OccupancyGrid(cells, res, base.origin), intended_explored=intended,
                       explored=bool(s.explored), area_fraction=float(s.area_fraction),
                       largest_cluster_m2=float(s.largest_cluster_m2), blanked_m2=blanked * cell_m2,
                       detail=detail)

    cells0 = np.asarray(base.cells, np.uint8)
    base_kind = "as-given"
    base_case = labelled("base", cells0.copy(), True, 0, {"base": base_kind})
    if not base_case.explored and env_cells is not None:
        ec = np.asarray(env_cells, np.uint8)
        if ec.shape != base.shape:
            raise EvaluationError(f"env_cells has shape {ec.shape}, the map {base.shape}")
        cells0 = complete_map(cells0, ec, truth)
        base_kind = "completed"
        base_case = labelled("base", cells0.copy(), True, 0, {"base": base_kind})
    cases = [base_case]
    if not base_case.explored:
        skipped["base_not_explored"] = 1
        return CaseSet(cases, skipped)
    known_free = cells0 == int(Cell.FREE)
    start_cell = _point_cell(base, *start_xy) if start_xy is not None else None
    masks: list[tuple[dict[str, Any], NDArray[np.bool_]]] = []
    for room in rooms:
        poly = room.get("polygon_m")
        if poly is None or len(poly) < 3:
            continue
        masks.append((room, mask_fn(base, poly)))

    # (a) one whole room missing
    eligible = []
    for room, m in masks:
        if start_cell is not None and m[start_cell]:
            skipped["room_of_start"] += 1
            continue
        if np.count_nonzero(m & truth) * cell_m2 <= max(opts.min_room_m2, lab.beta_m2):
            skipped["room_too_small"] += 1
            continue
        eligible.append((room, m))
    order = rng.permutation(len(eligible)) if eligible else np.zeros(0, np.int64)
    reach = int(math.ceil(opts.room_wall_reach_m / res - 1e-9))  # wall reach in cells
    n_room = 0
    for i in order:
        if n_room >= opts.rooms_per_map:
            break
        room, m = eligible[int(i)]
        blank = m & known_free
        case = labelled("room-missing", blank_room(cells0, m, walls=opts.room_walls, wall_reach_cells=reach),
                        False, int(np.count_nonzero(blank & truth)),
                        {"base": base_kind, "room_id": str(room.get("id", "")),
                         "room_label": str(room.get("label", "")),
                         "room_area_m2": float(np.count_nonzero(m & truth) * cell_m2)})
        if case.explored:
            skipped["room_label_differs"] += 1
            continue
        cases.append(case)
        n_room += 1

    # (b) scattered corners
    corners = [(room, m, (float(x), float(y))) for room, m in masks for x, y in room["polygon_m"]]
    for _ in range(opts.corner_sets_per_map):
        if not corners:
            break
        want = int(rng.integers(opts.patches[0], opts.patches[1] + 1))
        picked: list[tuple[float, float]] = []
        patches: list[NDArray[np.bool_]] = []
        details: list[dict[str, Any]] = []
        for j in rng.permutation(len(corners)):
            if len(patches) >= want:
                break
            room, m, v = corners[int(j)]
            if any(math.hypot(v[0] - p[0], v[1] - p[1]) < opts.min_patch_spacing_m for p in picked):
                continue
            half = float(rng.uniform(*opts.patch_half_side_m))
            patch = corner_patch(base, m, v, half) & known_free
            a_m2 = np.count_nonzero(patch & truth) * cell_m2
            if a_m2 <= 0 or a_m2 >= opts.max_patch_m2:
                continue
            picked.append(v)
            patches.append(patch)
            details.append({"room_id": str(room.get("id", "")), "area_m2": float(a_m2)})
        if len(patches) < opts.patches[0]:
            skipped["corner_too_few_patches"] += 1
            continue
        blanked = int(np.count_nonzero(np.logical_or.reduce(patches) & truth))
        case = labelled("corners", blank_patches(cells0, patches), True, blanked,
                        {"base": base_kind, "n_patches": len(patches),
                         "patch_m2": [d["area_m2"] for d in details]})
        if not case.explored:
            skipped["corner_label_differs"] += 1
            continue
        cases.append(case)
    return CaseSet(cases, skipped)
