"""Import a real floor plan (an image, a ROS map or an XML vector plan) as an :class:`Environment`.

The ground truth is the free space a disc robot of radius ``robot_radius_m``
reaches from the start pose (given, or chosen automatically at the point of
largest clearance in the largest free region). Free pockets it cannot reach are
reported and become UNKNOWN; the area in the metadata is that of the FREE cells.
"""

from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy import ndimage as ndi

from mapcomplete.envs.environment import VOID_KINDS, Environment
from mapcomplete.envs.reachability import disc_erode, radius_cells, reachable_free_space
from mapcomplete.envs.xmlplan import XML_SUFFIXES, load_xml_plan
from mapcomplete.errors import FloorPlanError, GridError, MapCompleteError
from mapcomplete.grid import CELL_DTYPE, Cell, OccupancyGrid, Pose2D
from mapcomplete.mapio import IMAGE_SUFFIXES, YAML_SUFFIXES, load_image_map, load_ros_map

__all__ = ["ImportReport", "import_floor_plan", "IMPORTER_VERSION"]

IMPORTER_VERSION = "2"
"""2: XML vector plans (rooms kept in the metadata); ROS maps and images import as in 1."""

#: cell size of an XML plan imported without ``resolution_m``, m
DEFAULT_XML_RESOLUTION_M = 0.05


@dataclass(frozen=True)
class ImportReport:
    """What :func:`import_floor_plan` found."""

    source: str
    free_area_m2: float
    """Area of the ground-truth free space (FREE cells of the environment), m²."""
    plan_free_area_m2: float
    """Area of every free cell of the plan, reachable or not, m²."""
    unreachable_pockets: int
    """Free regions where the robot fits but that it cannot reach from the start."""
    unreachable_area_m2: float
    """Free area of the plan the robot cannot sweep (pockets, narrow gaps, corners), m²."""
    start: tuple[float, float, float]
    start_chosen: bool
    resolution_m: float

    def as_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["start"] = list(self.start)
        return d


def _load(path: Path, resolution_m: float | None, threshold: float | None
          ) -> tuple[OccupancyGrid, dict[str, Any]]:
    """The plan as a grid, plus what the format adds to the metadata (rooms of a vector plan)."""
    if not path.exists():
        raise FloorPlanError(f"{path}: floor plan not found")
    suffix = path.suffix.lower()
    if suffix in XML_SUFFIXES:
        plan = load_xml_plan(path, resolution_m=DEFAULT_XML_RESOLUTION_M if resolution_m is None
                             else resolution_m)
        return plan.grid, {"format": "xml-plan", "rooms": [r.as_dict() for r in plan.rooms],
                           "n_rooms": len(plan.rooms), "skipped_spaces": plan.skipped_spaces,
                           "door_width_m": plan.door_width_m, "plan_metres_per_px": plan.metres_per_px}
    return _load_raster(path, suffix, resolution_m, threshold), {}


def _load_raster(path: Path, suffix: str, resolution_m: float | None, threshold: float | None
                 ) -> OccupancyGrid:
    try:
        if suffix in YAML_SUFFIXES:
            grid = load_ros_map(path)
            if resolution_m is not None and abs(resolution_m - grid.resolution_m) > 1e-12:
                raise FloorPlanError(
                    f"{path}: the YAML says resolution {grid.resolution_m} m; do not pass another one "
                    f"({resolution_m})"
                )
            return grid
        if suffix in IMAGE_SUFFIXES:
            if resolution_m is None:
                raise FloorPlanError(f"{path}: an image floor plan needs a resolution (metres per pixel)")
            return load_image_map(path, resolution_m=resolution_m,
                                  threshold=0.5 if threshold is None else threshold)
    except GridError as exc:
        raise FloorPlanError(f"{path}: {exc}") from None
    except MapCompleteError as exc:
        if isinstance(exc, FloorPlanError):
            raise
        raise FloorPlanError(f"cannot read floor plan: {exc}") from None
    raise FloorPlanError(
        f"{path}: unsupported floor plan type {suffix or '(none)'!r}; expected a ROS map YAML, an XML "
        f"vector plan or an image ({', '.join(IMAGE_SUFFIXES)})"
    )


def import_floor_plan(
    path: str | os.PathLike[str],
    *,
    resolution_m: float | None = None,
    threshold: float | None = None,
    start: tuple[float, float] | tuple[float, float, float] | None = None,
    robot_radius_m: float = 0.2,
    name: str | None = None,
    void: str = "outside",
) -> tuple[Environment, ImportReport]:
    """Turn a floor plan into an environment; see the module docstring.

    ``path`` is a ROS map YAML (its resolution and thresholds apply), an XML vector plan
    (:mod:`mapcomplete.envs.xmlplan`; rasterised at ``resolution_m``, default 0.05 m; its rooms'
    polygons go into ``metadata["rooms"]``) or an image (``resolution_m`` required;
    ``threshold`` is the darkness in [0, 1] above which a pixel is a wall, default 0.5).
    ``start`` is ``(x, y[, yaw])`` in metres in the map frame (the image's bottom-left
    corner is the origin for images). ``void`` is what the plan's unknown cells are
    (:data:`~mapcomplete.envs.environment.VOID_KINDS`): ``"outside"`` for a plan, ``"unseen"`` for
    a SLAM map whose unknown is space its robot never saw (``metadata["void"]``; the simulator's
    beams end there).

    Raises :class:`FloorPlanError` naming the file when the plan has no free
    space, when the start is not free or too close to a wall, or when the free
    space reachable from the start touches the image border (the plan is open to
    the outside).
    """
    p = Path(path)
    if resolution_m is not None and (
        isinstance(resolution_m, bool) or not isinstance(resolution_m, (int, float))
        or not math.isfinite(resolution_m) or resolution_m <= 0
    ):
        raise FloorPlanError(f"{p}: resolution must be a finite number > 0 m, got {resolution_m!r}")
    if threshold is not None and not (0.0 <= float(threshold) <= 1.0):
        raise FloorPlanError(f"{p}: threshold must lie in [0, 1], got {threshold!r}")
    if isinstance(robot_radius_m, bool) or not (
        isinstance(robot_radius_m, (int, float)) and math.isfinite(robot_radius_m) and robot_radius_m > 0
    ):
        raise FloorPlanError(f"{p}: robot radius must be a finite number > 0 m, got {robot_radius_m!r}")
    if void not in VOID_KINDS:
        raise FloorPlanError(f"{p}: void must be one of {', '.join(VOID_KINDS)}, got {void!r}")
    grid, format_meta = _load(p, resolution_m, threshold)
    res = grid.resolution_m
    free = grid.mask(Cell.FREE)
    if not free.any():
        raise FloorPlanError(f"{p}: the floor plan has no free space (check --threshold and the colours)")
    rc = radius_cells(robot_radius_m, res)
    valid = disc_erode(free, rc)
    chosen = start is None
    if start is None:
        if not valid.any():
            raise FloorPlanError(
                f"{p}: no reachable start: the robot (radius {robot_radius_m} m) fits nowhere in the free space"
            )
        labels, count = ndi.label(valid, structure=np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], bool))
        sizes = np.bincount(labels.ravel())
        sizes[0] = 0
        largest = labels == int(np.argmax(sizes))
        clearance = ndi.distance_transform_edt(free)
        clearance[~largest] = -1.0
        idx = int(np.argmax(clearance))
        r, c = divmod(idx, free.shape[1])
        x, y = grid.cell_to_world(r, c)
        pose = Pose2D(float(x), float(y), 0.0)
    else:
        if len(start) not in (2, 3) or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in start):
            raise FloorPlanError(f"{p}: start must be (x, y) or (x, y, yaw) numbers, got {start!r}")
        pose = Pose2D(float(start[0]), float(start[1]), float(start[2]) if len(start) == 3 else 0.0)
        rr, cc = grid.world_to_cell(pose.x, pose.y)
        r, c = int(rr), int(cc)
        if not bool(grid.contains(r, c)):
            raise FloorPlanError(f"{p}: start ({pose.x:g}, {pose.y:g}) m lies outside the plan")
        if not free[r, c]:
            raise FloorPlanError(f"{p}: start ({pose.x:g}, {pose.y:g}) m is not on a free cell")
        if not valid[r, c]:
            raise FloorPlanError(
                f"{p}: start ({pose.x:g}, {pose.y:g}) m is too close to a wall for a robot of radius "
                f"{robot_radius_m} m"
            )
    reach = reachable_free_space(free, (r, c), rc, valid_centres=valid)
    border = np.zeros(free.shape, bool)
    border[0, :] = border[-1, :] = border[:, 0] = border[:, -1] = True
    if (reach.free & border).any():
        raise FloorPlanError(
            f"{p}: the plan is open to the outside: free space reachable from the start touches the image "
            f"border; close the outer walls or crop the image with a wall margin"
        )
    cells = np.full(free.shape, int(Cell.UNKNOWN), CELL_DTYPE)
    cells[grid.mask(Cell.OCCUPIED)] = int(Cell.OCCUPIED)
    cells[reach.free] = int(Cell.FREE)
    out_grid = OccupancyGrid(cells, res, grid.origin)
    cell_m2 = res * res
    report = ImportReport(
        source=str(p),
        free_area_m2=float(np.count_nonzero(reach.free)) * cell_m2,
        plan_free_area_m2=float(np.count_nonzero(free)) * cell_m2,
        unreachable_pockets=reach.pocket_count,
        unreachable_area_m2=reach.pocket_cells * cell_m2,
        start=pose.as_tuple(),
        start_chosen=chosen,
        resolution_m=res,
    )
    known = cells != int(Cell.UNKNOWN)
    rows = np.flatnonzero(known.any(axis=1))
    cols = np.flatnonzero(known.any(axis=0))
    x0, y0 = grid.cell_to_world(rows[0], cols[0])
    x1, y1 = grid.cell_to_world(rows[-1], cols[-1])
    meta: dict[str, Any] = {
        "seed": None,
        "family": "imported",
        "size": None,
        "generator_version": f"import-{IMPORTER_VERSION}",
        "source": p.name,
        "n_rooms": None,
        "free_area_m2": report.free_area_m2,
        "bbox": [float(min(x0, x1)) - res / 2, float(min(y0, y1)) - res / 2,
                 float(max(x0, x1)) + res / 2, float(max(y0, y1)) + res / 2],
        "start": list(pose.as_tuple()),
        "robot_radius_m": float(robot_radius_m),
        "resolution_m": res,
        "unreachable_pockets": report.unreachable_pockets,
        "unreachable_area_m2": report.unreachable_area_m2,
        "parameters": {"threshold": threshold, "start_chosen": chosen},
        "format": "ros-map" if p.suffix.lower() in YAML_SUFFIXES else "image",
        "void": void,
    }
    meta.update(format_meta)
    env = Environment(name=name or p.stem, grid=out_grid, start=pose, metadata=meta)
    return env, report
