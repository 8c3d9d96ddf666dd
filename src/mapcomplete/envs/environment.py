"""The :class:`Environment` value type and its files.

An environment is a full map of a building plus what the simulator and the
labels need: where the robot starts and which cells are the ground-truth free
space. On disk it is three files sharing a stem::

    NAME.yaml   ROS map_server YAML (map_saver conventions)
    NAME.pgm    the full map: FREE = ground-truth free space (reachable from the
                start), OCCUPIED = walls and obstacles (they stop lidar beams),
                UNKNOWN = outside the building / unreachable (void)
    NAME.json   metadata: seed, family, generator version, rooms, free area, start pose, ...

What the void is, ``metadata["void"]`` (:data:`VOID_KINDS`): ``"outside"`` (the default, and
every environment written before the key existed) — the space outside a closed plan's walls
and unreachable nooks, which a lidar beam passes through; or ``"unseen"`` — a SLAM map used as
the ground truth, whose unknown cells are space the robot that built it never saw: a beam ends
there with no return, so rays through windows and doorways stop where the SLAM map's own rays
did (the simulator's maps of such an environment then look like the SLAM map).

By construction the ground-truth free space is exactly the FREE cells of the map,
so generated and imported environments are treated alike by every later tool.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Hashable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from mapcomplete._io import atomic_write_json
from mapcomplete.errors import EnvironmentFileError, MapFileError
from mapcomplete.grid import Cell, OccupancyGrid, Pose2D
from mapcomplete.mapio import load_ros_map, save_ros_map

__all__ = ["Environment", "VOID_KINDS", "load_environment", "save_environment", "list_environments"]

#: what an environment's UNKNOWN (void) cells are: outside the walls (beams pass), or a SLAM
#: map's unseen space (beams end there); see the module docstring
VOID_KINDS = ("outside", "unseen")

_T = TypeVar("_T")


@dataclass(frozen=True, eq=False)
class Environment:
    """A full map, the robot's start pose and metadata."""

    name: str
    grid: OccupancyGrid
    start: Pose2D
    metadata: dict[str, Any] = field(default_factory=dict)

    @property
    def free_mask(self) -> NDArray[np.bool_]:
        """Ground-truth free space, [rows, cols] bool (the FREE cells of the full map)."""
        return self.grid.mask(Cell.FREE)

    @property
    def void(self) -> str:
        """What the void (UNKNOWN cells) of the full map is: ``"outside"`` or ``"unseen"``
        (:data:`VOID_KINDS`; ``metadata["void"]``, ``"outside"`` when absent)."""
        return _void_kind(self.metadata.get("void", "outside"), where=f"environment {self.name!r}")

    @property
    def free_area_m2(self) -> float:
        return self.grid.free_m2

    @property
    def resolution_m(self) -> float:
        return self.grid.resolution_m

    def derived(self, key: Hashable, compute: Callable[[Environment], _T]) -> _T:
        """``compute(self)``, worked out once per environment object and ``key`` and kept with
        it (an environment is immutable, so a value derived from it stays valid while the object
        lives): the place for masks that later layers derive from the full map, e.g. the
        simulator's collision mask, instead of a module-level cache."""
        cache: dict[Hashable, Any] | None = self.__dict__.get("_derived_cache")
        if cache is None:
            cache = {}
            object.__setattr__(self, "_derived_cache", cache)
        if key not in cache:
            cache[key] = compute(self)
        return cache[key]  # type: ignore[no-any-return]

    def __getstate__(self) -> dict[str, Any]:
        # derived values stay behind: a worker process works them out again if it needs them
        return {k: v for k, v in self.__dict__.items() if k != "_derived_cache"}

    def __setstate__(self, state: dict[str, Any]) -> None:
        for k, v in state.items():
            object.__setattr__(self, k, v)


def _void_kind(value: Any, *, where: str) -> str:
    if value not in VOID_KINDS:
        raise EnvironmentFileError(f"{where}: 'void' must be one of {', '.join(VOID_KINDS)}, got {value!r}")
    return str(value)


def save_environment(env: Environment, out_dir: str | os.PathLike[str]) -> Path:
    """Write ``NAME.yaml``, ``NAME.pgm`` and ``NAME.json`` into ``out_dir``; returns the YAML path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    yaml_path = save_ros_map(env.grid, out / f"{env.name}.yaml")
    meta = dict(env.metadata)
    meta["name"] = env.name
    meta["start"] = list(env.start.as_tuple())
    meta.setdefault("free_area_m2", env.free_area_m2)
    atomic_write_json(out / f"{env.name}.json", meta)
    return yaml_path


def load_environment(path: str | os.PathLike[str]) -> Environment:
    """Read an environment from its YAML (``NAME.json`` must lie beside it)."""
    p = Path(path)
    if p.is_dir():
        raise EnvironmentFileError(f"{p}: is a directory; give the environment's .yaml file")
    if p.suffix.lower() not in (".yaml", ".yml"):
        p = p.with_suffix(".yaml")
    meta_path = p.with_suffix(".json")
    try:
        grid = load_ros_map(p)
    except MapFileError as exc:
        raise EnvironmentFileError(f"cannot load environment map: {exc}") from None
    try:
        meta = json.loads(meta_path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise EnvironmentFileError(f"{meta_path}: metadata file not found beside {p.name}") from None
    except (OSError, ValueError) as exc:
        raise EnvironmentFileError(f"{meta_path}: cannot read metadata: {exc}") from None
    if not isinstance(meta, dict):
        raise EnvironmentFileError(f"{meta_path}: expected a JSON object")
    start = meta.get("start")
    if not (isinstance(start, list) and len(start) == 3 and all(isinstance(v, (int, float)) for v in start)):
        raise EnvironmentFileError(f"{meta_path}: 'start' must be [x, y, yaw], got {start!r}")
    pose = Pose2D(*start)
    _void_kind(meta.get("void", "outside"), where=str(meta_path))
    r, c = grid.world_to_cell(pose.x, pose.y)
    if not (bool(grid.contains(r, c)) and grid.cells[int(r), int(c)] == int(Cell.FREE)):
        raise EnvironmentFileError(f"{meta_path}: start pose {start} is not on a free cell of {p.name}")
    if grid.count(Cell.FREE) == 0:
        raise EnvironmentFileError(f"{p}: the map has no free cell")
    return Environment(name=str(meta.get("name", p.stem)), grid=grid, start=pose, metadata=meta)


def list_environments(directory: str | os.PathLike[str]) -> list[Path]:
    """The environment YAML files (with a JSON beside them) in ``directory``, sorted by name."""
    d = Path(directory)
    if not d.is_dir():
        raise EnvironmentFileError(f"{d}: environment directory not found")
    found = sorted(p for p in d.glob("*.yaml") if p.with_suffix(".json").exists())
    if not found:
        raise EnvironmentFileError(f"{d}: no environment (NAME.yaml with NAME.json) found")
    return found
