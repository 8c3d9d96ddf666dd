"""Procedural indoor environments: layout -> raster -> reachable free space -> :class:`Environment`.

Map convention (see :mod:`mapcomplete.envs.environment`): FREE cells are exactly the
free space a disc robot of radius ``robot_radius_m`` sweeps from the start pose,
walls and furniture are OCCUPIED, and the outside of the building and pockets the
robot cannot reach are UNKNOWN. No FREE cell lies on the image border.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from mapcomplete._validation import check_int_at_least, check_positive_finite
from mapcomplete.envs.environment import Environment
from mapcomplete.envs.families import FAMILIES, MIXED_SIZE_WEIGHTS, SIZES
from mapcomplete.envs.geometry import fill_polygon, fill_polygon_mask
from mapcomplete.envs.layout import Layout
from mapcomplete.envs.reachability import (
    disc_erode,
    disc_structure,
    radius_cells,
    reachable_free_space,
)
from mapcomplete.errors import ConfigError, FloorPlanError
from mapcomplete.grid import CELL_DTYPE, Cell, OccupancyGrid, Pose2D

__all__ = [
    "GENERATOR_VERSION",
    "DEFAULT_ROBOT_RADIUS_M",
    "generate_environment",
    "generate_environments",
    "builtin_environment",
    "Raster",
    "rasterise",
]

GENERATOR_VERSION = "1"
DEFAULT_ROBOT_RADIUS_M = 0.2
MARGIN_M = 1.0
START_CLEARANCE_M = 0.35  # beyond the robot radius
MAX_ATTEMPTS = 25
_BUILTIN_SEEDS = {"demo": 20240607}


class Raster:
    """A rasterised layout: labels of spaces, walls/obstacles, doors, in a grid with origin (0, 0)."""

    def __init__(self, labels: NDArray[np.int32], occupied: NDArray[np.bool_], room_label_min: int,
                 main_label: int, resolution_m: float) -> None:
        self.labels = labels
        self.occupied = occupied
        self.room_label_min = room_label_min
        self.main_label = main_label
        self.resolution_m = resolution_m

    @property
    def free(self) -> NDArray[np.bool_]:
        return (self.labels > 0) & ~self.occupied


def _square_dilate(mask: NDArray[np.bool_], half: int) -> NDArray[np.bool_]:
    """Dilation by the ``(2 half + 1)``-cell square (cells outside the array count as empty)."""
    if half <= 0:
        return mask
    return _square_dilate_kernel(np.ascontiguousarray(mask), half)


@njit(cache=True)
def _square_dilate_kernel(mask: NDArray[np.bool_], half: int) -> NDArray[np.bool_]:
    # separable: along rows, then along columns; only set cells spread (walls are sparse)
    rows, cols = mask.shape
    tmp = np.zeros((rows, cols), np.bool_)
    for r in range(rows):
        for c in range(cols):
            if mask[r, c]:
                for cc in range(max(0, c - half), min(cols, c + half + 1)):
                    tmp[r, cc] = True
    out = np.zeros((rows, cols), np.bool_)
    for r in range(rows):
        for c in range(cols):
            if tmp[r, c]:
                for rr in range(max(0, r - half), min(rows, r + half + 1)):
                    out[rr, c] = True
    return out


@njit(cache=True)
def _boundary_kernel(values: NDArray[Any]) -> NDArray[np.bool_]:
    rows, cols = values.shape
    out = np.zeros((rows, cols), np.bool_)
    for r in range(rows):
        for c in range(cols):
            v = values[r, c]
            if (c + 1 < cols and values[r, c + 1] != v) or (c > 0 and values[r, c - 1] != v) \
                    or (r + 1 < rows and values[r + 1, c] != v) or (r > 0 and values[r - 1, c] != v):
                out[r, c] = True
    return out


def _boundary(values: NDArray[Any]) -> NDArray[np.bool_]:
    """Cells with a 4-neighbour of a different value."""
    return _boundary_kernel(np.ascontiguousarray(values))


def rasterise(layout: Layout, resolution_m: float, *, margin_m: float = MARGIN_M) -> Raster:
    """Paint ``layout`` (translated so its bounding box starts at ``margin_m``) into a :class:`Raster`."""
    res = resolution_m
    x0, y0, x1, y1 = layout.bounds()
    layout.translate(margin_m - x0, margin_m - y0)
    cols = int(math.ceil((x1 - x0 + 2 * margin_m) / res))
    rows = int(math.ceil((y1 - y0 + 2 * margin_m) / res))
    labels = np.zeros((rows, cols), np.int32)
    groups = sorted({s.group for s in layout.spaces if s.group >= 0})
    group_label = {g: i + 1 for i, g in enumerate(groups)}
    next_label = len(groups) + 1
    room_min = next_label
    for s in layout.spaces:
        if s.group >= 0:
            lab = group_label[s.group]
        else:
            lab = next_label
            next_label += 1
        fill_polygon(labels, s.poly, lab, res)
    for v in layout.voids:
        fill_polygon(labels, v, 0, res)
    inside = labels > 0
    k_int = max(1, int(round(layout.wall_interior_m / (2 * res))))
    k_ext = max(1, int(round(layout.wall_exterior_m / (2 * res))))
    occupied = _square_dilate(_boundary(labels) & inside, k_int - 1)
    ext = _boundary(inside)
    occupied |= _square_dilate(ext, k_ext - 1)
    # doors: cut openings through the interior walls
    half_depth = (k_int + 3) * res + 0.05  # covers the stair-stepped walls of rotated wings
    shape = (rows, cols)
    for d in layout.doors:
        ux, uy = d.ux, d.uy
        nx, ny = -uy, ux
        hw = d.width_m / 2
        poly = np.array(
            [
                [d.x_m - ux * hw - nx * half_depth, d.y_m - uy * hw - ny * half_depth],
                [d.x_m + ux * hw - nx * half_depth, d.y_m + uy * hw - ny * half_depth],
                [d.x_m + ux * hw + nx * half_depth, d.y_m + uy * hw + ny * half_depth],
                [d.x_m - ux * hw + nx * half_depth, d.y_m - uy * hw + ny * half_depth],
            ]
        )
        found = fill_polygon_mask(poly, shape, res)
        if found is None:
            continue
        (r0, r1, c0, c1), m = found
        win = occupied[r0:r1, c0:c1]
        win[m & inside[r0:r1, c0:c1] & ~ext[r0:r1, c0:c1]] = False
    for ob in [*layout.obstacles, *layout.clutter]:
        lo, hi = ob.min(axis=0), ob.max(axis=0)
        if (hi - lo).min() < 1.01 * res:  # a thin item (table leg) still marks the cell at its centre
            cx, cy = (lo + hi) / 2
            r, c = int(cy / res), int(cx / res)
            if 0 <= r < rows and 0 <= c < cols:
                occupied[r, c] = True
        fill_polygon(occupied, ob, True, res)
    main = group_label.get(0, room_min)
    return Raster(labels, occupied, room_min, main, res)


def _choose_start(
    rng: np.random.Generator, raster: Raster, valid: NDArray[np.bool_], clearance_cells: float
) -> tuple[int, int]:
    """A valid robot centre in the main circulation with extra clearance (random, reproducible)."""
    free = raster.free
    disc = disc_structure(clearance_cells)
    k = disc.shape[0] // 2
    cand = np.flatnonzero((raster.labels == raster.main_label).ravel() & valid.ravel())
    if cand.size == 0:
        cand = np.flatnonzero(valid.ravel())
    if cand.size == 0:
        raise FloorPlanError("the layout has no cell where the robot fits")
    rows, cols = free.shape
    for _ in range(200):
        idx = int(cand[int(rng.integers(cand.size))])
        r, c = divmod(idx, cols)
        if k <= r < rows - k and k <= c < cols - k and free[r - k : r + k + 1, c - k : c + k + 1][disc].all():
            return r, c
    idx = int(cand[int(rng.integers(cand.size))])
    r, c = divmod(idx, cols)
    return int(r), int(c)


def _check_choice(name: str, value: str, valid: list[str]) -> str:
    if value not in valid:
        raise ConfigError(f"{name}: unknown value {value!r}; valid values: {', '.join(valid)}")
    return value


def _resolve(rng: np.random.Generator, family: str | None, size: str) -> tuple[str, str]:
    fam = FAMILIES.names()[int(rng.integers(len(FAMILIES.names())))] if family in (None, "mixed") else family
    if size == "mixed":
        names = list(MIXED_SIZE_WEIGHTS)
        p = np.array([MIXED_SIZE_WEIGHTS[n] for n in names])
        size = names[int(rng.choice(len(names), p=p / p.sum()))]
    return str(fam), size


def _build(
    *, family: str, size: str, rng: np.random.Generator, resolution_m: float, clutter: bool, name: str | None,
    robot_radius_m: float, seed_info: dict[str, Any],
) -> Environment:
    res = check_positive_finite("resolution_m", resolution_m, exc=ConfigError)
    radius_m = check_positive_finite("robot_radius_m", robot_radius_m, exc=ConfigError)
    if res > 0.2:
        raise ConfigError(f"resolution_m: at most 0.2 m per cell for floor plans, got {res!r}")
    if not isinstance(clutter, bool):
        raise ConfigError(f"clutter: expected True or False, got {clutter!r}")
    _check_choice("size", size, [*SIZES, "mixed"])
    if family not in (None, "mixed"):
        FAMILIES.get(family)  # raises RegistryError listing the families
    state = rng.bit_generator.state
    fam, size_name = _resolve(rng, family, size)
    builder = FAMILIES.get(fam)
    spec = SIZES[size_name]
    rc = radius_cells(radius_m, res)
    last = ""
    for attempt in range(MAX_ATTEMPTS):
        sub = np.random.default_rng(rng.integers(0, 2**63 - 1))
        layout, params = builder(sub, size_name)
        if not clutter:
            layout.clutter = []
        raster = rasterise(layout, res)
        free = raster.free
        valid = disc_erode(free, rc)
        try:
            start_rc = _choose_start(sub, raster, valid, rc + START_CLEARANCE_M / res)
        except FloorPlanError as exc:
            last = str(exc)
            continue
        reach = reachable_free_space(free, start_rc, rc, valid_centres=valid)
        cells = np.full(free.shape, int(Cell.UNKNOWN), CELL_DTYPE)
        cells[raster.occupied] = int(Cell.OCCUPIED)
        cells[reach.free] = int(Cell.FREE)
        area = float(np.count_nonzero(reach.free)) * res * res
        room_labels = raster.labels[reach.free]
        n_rooms = int(np.count_nonzero(np.bincount(room_labels)[raster.room_label_min:]))
        door_ok = _doors_passable(layout, reach.centres, res)
        if not spec.accepts(area, n_rooms) or not door_ok:
            last = f"area {area:.1f} m2, {n_rooms} rooms, doors passable: {door_ok}"
            continue
        grid = OccupancyGrid(cells, res, Pose2D(0.0, 0.0, 0.0))
        x, y = grid.cell_to_world(start_rc[0], start_rc[1])
        start = Pose2D(float(x), float(y), float(sub.uniform(-math.pi, math.pi)))
        known = cells != int(Cell.UNKNOWN)
        rr = np.flatnonzero(known.any(axis=1))
        cc = np.flatnonzero(known.any(axis=0))
        bbox = [float(cc[0] * res), float(rr[0] * res), float((cc[-1] + 1) * res), float((rr[-1] + 1) * res)]
        env_name = name or f"{fam}_{size_name}"
        metadata: dict[str, Any] = {
            **seed_info,
            "rng_state": state,
            "family": fam,
            "size": size_name,
            "generator_version": GENERATOR_VERSION,
            "n_rooms": n_rooms,
            "n_doors": len(layout.doors),
            "free_area_m2": area,
            "bbox": bbox,
            "start": list(start.as_tuple()),
            "robot_radius_m": radius_m,
            "resolution_m": res,
            "clutter": clutter,
            "attempt": attempt,
            "unreachable_pockets": reach.pocket_count,
            "unreachable_area_m2": reach.pocket_cells * res * res,
            "doors": [[round(d.x_m, 4), round(d.y_m, 4), round(d.ux, 6), round(d.uy, 6), round(d.width_m, 4)]
                      for d in layout.doors],
            "parameters": params,
        }
        return Environment(name=env_name, grid=grid, start=start, metadata=metadata)
    raise FloorPlanError(
        f"could not generate a {size_name} {fam} environment in {MAX_ATTEMPTS} attempts (last: {last})"
    )


def _doors_passable(layout: Layout, centres: NDArray[np.bool_], res: float) -> bool:
    if not layout.doors:
        return True
    xy = np.array([[d.x_m, d.y_m] for d in layout.doors])
    c = np.floor(xy[:, 0] / res).astype(np.int64)
    r = np.floor(xy[:, 1] / res).astype(np.int64)
    inside = (r >= 0) & (r < centres.shape[0]) & (c >= 0) & (c < centres.shape[1])
    if not inside.all():
        return False
    # a door is passable when the robot can stand in it (within one cell of its centre)
    ok = np.zeros(len(r), bool)
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            rr = np.clip(r + dr, 0, centres.shape[0] - 1)
            cc = np.clip(c + dc, 0, centres.shape[1] - 1)
            ok |= centres[rr, cc]
    return bool(ok.all())


def generate_environment(
    *,
    family: str,
    size: str,
    rng: np.random.Generator,
    resolution_m: float = 0.05,
    clutter: bool = True,
    name: str | None = None,
    robot_radius_m: float = DEFAULT_ROBOT_RADIUS_M,
) -> Environment:
    """Generate one building of ``family`` (a name in :data:`FAMILIES` or ``"mixed"``) and ``size``.

    ``size`` is ``"small"`` (< 100 m², < 10 rooms), ``"medium"``, ``"large"``
    (> 10,000 m², > 100 rooms) or ``"mixed"``. Every random choice comes from
    ``rng``; its state on entry is recorded in ``metadata["rng_state"]``.
    """
    if not isinstance(rng, np.random.Generator):
        raise ConfigError(f"rng: expected a numpy.random.Generator, got {type(rng).__name__}")
    return _build(family=family, size=size, rng=rng, resolution_m=resolution_m, clutter=clutter, name=name,
                  robot_radius_m=robot_radius_m, seed_info={"seed": None})


def generate_environments(
    count: int,
    *,
    seed: int,
    family: str | None = None,
    size: str = "mixed",
    resolution_m: float = 0.05,
    clutter: bool = True,
    robot_radius_m: float = DEFAULT_ROBOT_RADIUS_M,
) -> Iterator[Environment]:
    """``count`` environments; environment ``i`` uses ``SeedSequence(seed).spawn(count)[i]``.

    ``family=None`` mixes the families. Names are ``env_SEED_IIII``; the metadata
    records ``seed`` and ``index``, so one environment can be regenerated alone.
    """
    n = check_int_at_least("count", count, 1, exc=ConfigError)
    s = check_int_at_least("seed", seed, 0, exc=ConfigError)
    _check_choice("size", size, [*SIZES, "mixed"])
    if family is not None and family != "mixed":
        FAMILIES.get(family)
    children = np.random.SeedSequence(s).spawn(n)
    for i, child in enumerate(children):
        rng = np.random.default_rng(child)
        yield _build(family=family, size=size, rng=rng, resolution_m=resolution_m, clutter=clutter,  # type: ignore[arg-type]
                     name=f"env_{s}_{i:04d}", robot_radius_m=robot_radius_m,
                     seed_info={"seed": s, "index": i})


def builtin_environment(name: str = "demo") -> Environment:
    """A fixed environment that needs no file: ``"demo"`` is a medium office of ~300–600 m²."""
    if name not in _BUILTIN_SEEDS:
        raise ConfigError(f"unknown built-in environment {name!r}; valid names: {', '.join(sorted(_BUILTIN_SEEDS))}")
    seed = _BUILTIN_SEEDS[name]
    for k in range(1000):
        rng = np.random.default_rng([seed, k])
        env = _build(family="office", size="medium", rng=rng, resolution_m=0.05, clutter=True, name=name,
                     robot_radius_m=DEFAULT_ROBOT_RADIUS_M, seed_info={"seed": [seed, k], "builtin": name})
        if 300.0 <= env.free_area_m2 <= 600.0 and 10 <= int(env.metadata["n_rooms"]) <= 20:
            return env
    raise FloorPlanError(f"built-in environment {name!r} could not be generated")  # pragma: no cover
