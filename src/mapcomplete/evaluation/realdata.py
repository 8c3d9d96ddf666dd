"""What the real-building benchmark runs on: groups, criteria, robot set-ups, maps, data sets.

The fixed choices of :mod:`mapcomplete.evaluation.realbench` and its first two steps:

* :data:`GROUPS` / :func:`group_of` (the report group of a map source) and the criteria of the
  benchmark (:data:`BENCH_CRITERIA`: ``cnn``, the recommended online setting
  :data:`ONLINE_SETTING`, the hold rule :data:`HOLD_SETTING`, ``frontiers`` and ``oracle``);
* the robot set-ups: :class:`RobotSetup` (sensor range, field of view, cell size, exploration
  strategy), the :data:`SETUPS` registry, :data:`DEFAULT_SETUPS` and :func:`get_setups`;
* the import of real maps (``mapcomplete.envs.realmaps``) as environments:
  :func:`env_name`, :func:`coarsen_cells` / :func:`coarsen_environment` (ROS maps on a coarser
  set-up's cells), :func:`import_real_map` and :func:`import_real_environments` (resumable,
  ``OUT/envs/res-R/``);
* the exploration: :func:`build_real_data` builds one labelled data set per set-up with the
  data-set builder (``OUT/data/SETUP/``) and returns a :class:`RealData` — the benchmark's step
  alone, for training data (no model needed).
"""

from __future__ import annotations

import json
import math
import os
import re
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mapcomplete._registry import Registry
from mapcomplete._validation import check_positive_finite
from mapcomplete.envs import START_MODES, VOID_KINDS, Environment, save_environment
from mapcomplete.envs.realmaps import RealMap, load_realmaps_split, select_real_maps
from mapcomplete.errors import ConfigError, EvaluationError, FloorPlanError, MapCompleteError
from mapcomplete.grid import CELL_DTYPE, Cell, OccupancyGrid, Pose2D
from mapcomplete.stopping import DEFAULT_ONLINE_CRITERION, parse_criterion_spec

__all__ = [
    "GROUPS",
    "group_of",
    "RobotSetup",
    "SETUPS",
    "DEFAULT_SETUPS",
    "BENCH_CRITERIA",
    "ONLINE_SETTING",
    "HOLD_SETTING",
    "get_setups",
    "env_name",
    "buildings_by_env",
    "coarsen_cells",
    "coarsen_environment",
    "import_real_map",
    "import_real_environments",
    "RealData",
    "build_real_data",
]

#: report groups, in order: the floor-plan sources and every robot-made (SLAM) map together
GROUPS = ("school", "office", "kth", "slam")
_SLAM_SOURCES = ("radish_slam", "strands", "domestic")

#: the recommended online setting: the project's default online criterion
#: (:data:`mapcomplete.stopping.DEFAULT_ONLINE_CRITERION`)
ONLINE_SETTING: str = DEFAULT_ONLINE_CRITERION
#: the hold rule (θ = 0.8 held for 30 s), always reported (the default online setting from the map-v2 model
#: to 2026-12-21)
HOLD_SETTING = "cnn-conservative:theta=0.8:hold_s=30"


def _unique(specs: Sequence[str]) -> tuple[str, ...]:
    out: dict[str, str] = {}
    for spec in specs:
        out.setdefault(parse_criterion_spec(spec).label, spec)
    return tuple(out.values())


#: criteria of the benchmark: the per-map rule, the recommended online setting, the hold rule,
#: explore_lite's own stop and the oracle (the ideal stop, for Δt̄)
BENCH_CRITERIA: tuple[str, ...] = _unique(("cnn", ONLINE_SETTING, HOLD_SETTING, "frontiers", "oracle"))


def group_of(source: str) -> str:
    """The report group of a map source: ``slam`` for robot-made maps, else the source itself."""
    return "slam" if source in _SLAM_SOURCES else source


# ------------------------------------------------------------------------------ set-ups
@dataclass(frozen=True)
class RobotSetup:
    """A robot: its lidar, the cell size of its map and how it chooses frontiers.

    Everything else is the simulator's default (:class:`mapcomplete.sim.SimConfig`: a 0.2 m
    disc robot at 0.5 m/s on a ROS navigation stack, GMapping's scan schedule).
    """

    name: str
    description: str
    resolution_m: float = 0.05
    max_range_m: float = 15.0
    fov_deg: float = 360.0
    n_beams: int = 360
    strategy: str = "nearest"
    #: where each run starts: the imported floor's own start (its most open spot, ``"env"``) or a
    #: pose drawn per run among the reachable robot centres (``"random"``)
    start: str = "env"
    #: map the robot's footprint at the start (``MappingConfig.known_start_footprint``): a sensor
    #: that does not see behind the robot needs it to leave its start on some floors
    known_start_footprint: bool = False

    def __post_init__(self) -> None:
        from mapcomplete.sim import SimConfig
        from mapcomplete.sim.strategies import STRATEGIES

        if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]*", self.name):
            raise ConfigError(f"robot set-up name {self.name!r}: use letters, digits, '_', '.', '-'")
        if isinstance(self.resolution_m, bool) or not (isinstance(self.resolution_m, (int, float))
                                                       and math.isfinite(self.resolution_m)
                                                       and 0 < self.resolution_m <= 1.0):
            raise ConfigError(f"robot set-up {self.name}: resolution_m must lie in (0, 1] m, got {self.resolution_m!r}")
        if not (isinstance(self.fov_deg, (int, float)) and 0 < self.fov_deg <= 360):
            raise ConfigError(f"robot set-up {self.name}: fov_deg must lie in (0, 360], got {self.fov_deg!r}")
        STRATEGIES.get(self.strategy)  # unknown names list the valid ones
        if self.start not in START_MODES:
            raise ConfigError(f"robot set-up {self.name}: start must be one of {', '.join(START_MODES)}, "
                              f"got {self.start!r}")
        if self.strategy == "saliency":
            raise ConfigError(f"robot set-up {self.name}: the saliency strategy needs a model's score "
                              "function and cannot run inside the data-set build")
        SimConfig.from_dict(self.sim_config())  # checks the lidar values

    def sim_config(self) -> dict[str, Any]:
        """The :class:`~mapcomplete.sim.SimConfig` overrides of this set-up (a plain dict)."""
        out: dict[str, Any] = {"lidar": {"n_beams": int(self.n_beams), "fov_rad": math.radians(float(self.fov_deg)),
                                         "max_range_m": float(self.max_range_m)}}
        if self.known_start_footprint:  # only then: the set-ups without it keep their recorded config
            out["mapping"] = {"known_start_footprint": True}
        return out

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        if not self.known_start_footprint:  # the records of the set-ups without it stay as they were
            del d["known_start_footprint"]
        d["sim_config"] = self.sim_config()
        return d


SETUPS: Registry[RobotSetup] = Registry("robot set-up")
for _s in (
    RobotSetup("reference", "the simulator's default, the shipped model's training set-up: 360° lidar, 15 m, "
               "0.05 m cells, nearest frontier"),
    RobotSetup("short-range", "a short-range 360° lidar (5 m), 0.05 m cells, nearest frontier",
               max_range_m=5.0),
    RobotSetup("front-180", "a front 180° laser (SICK class, 180 beams), 15 m, 0.05 m cells, nearest frontier",
               fov_deg=180.0, n_beams=180),  # as recorded: the shipped model's training set-up (see below)
    RobotSetup("coarse", "the reference lidar (360°, 15 m) on 0.1 m cells, nearest frontier", resolution_m=0.1),
    RobotSetup("coarse-utility", "360°, 15 m, 0.1 m cells, information gain / distance frontiers",
               resolution_m=0.1, strategy="utility"),
    RobotSetup("long-range-270", "a long-range 270° lidar (Hokuyo UTM-30LX class: 30 m, 1080 beams), "
               "0.1 m cells, nearest frontier",
               resolution_m=0.1, max_range_m=30.0, fov_deg=270.0, n_beams=1080),
    RobotSetup("random-start", "the reference robot (360°, 15 m, 0.05 m cells, nearest frontier) started at a "
               "pose drawn per run anywhere in the reachable free space, not at the floor's most open spot",
               start="random"),
    RobotSetup("front-180-footprint", "the front-180 robot (180° front laser, 15 m, 0.05 m cells, nearest "
               "frontier) knowing its footprint at the start, as a costmap does: without it the robot cannot "
               "leave its start on some floors", fov_deg=180.0, n_beams=180, known_start_footprint=True),
):
    SETUPS.add(_s.name, _s)

#: the set-ups run when none are named: every registered one but ``random-start`` (named) and
#: ``front-180``. The front laser runs as ``front-180-footprint`` (since 2026-12-24, twelfth
#: session): the plain ``front-180`` robot cannot leave its start on about a quarter of the real
#: floors (docs/simulator.md, "A robot that does not see behind it"), so a benchmark of it lacks
#: those floors. ``front-180`` stays registered, unchanged, because the shipped model was trained
#: on its runs (scripts/build_default_model.sh) and the figures published before then are of it.
DEFAULT_SETUPS: tuple[str, ...] = ("reference", "short-range", "front-180-footprint", "coarse", "coarse-utility",
                                   "long-range-270")


def get_setups(setups: Sequence[str | RobotSetup] | str | None = None) -> list[RobotSetup]:
    """Set-ups from names (a comma-separated string or a list; ``None``: the defaults) or objects.

    Unknown names raise :class:`~mapcomplete.errors.RegistryError` listing the valid ones.
    """
    if setups is None:
        setups = DEFAULT_SETUPS
    if isinstance(setups, str):
        setups = [s.strip() for s in setups.split(",") if s.strip()]
    out = [s if isinstance(s, RobotSetup) else SETUPS.get(str(s)) for s in setups]
    if not out:
        raise ConfigError("set-ups: at least one robot set-up is required; valid names: "
                          + ", ".join(SETUPS.names()))
    names = [s.name for s in out]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ConfigError(f"set-ups: listed twice: {', '.join(dup)}")
    return out


# ------------------------------------------------------------------------------ environments
def env_name(m: RealMap) -> str:
    """The environment name of a real map: ``SOURCE-STEM`` with only file-name-safe characters."""
    stem = re.sub(r"[^A-Za-z0-9_.-]+", "_", Path(m.map).stem).strip("_") or "map"
    return f"{m.source}-{stem}"


def buildings_by_env(split_file: str | os.PathLike[str] | None = None) -> dict[str, str]:
    """Environment name (:func:`env_name`) -> building, for every map of the real-building split
    file (default ``configs/realmaps-split.yaml``); a missing or bad file raises
    :class:`~mapcomplete.errors.EnvironmentFileError` naming it."""
    return {env_name(m): m.building for m in load_realmaps_split(split_file)}


def _res_dir_name(resolution_m: float) -> str:
    return f"res-{resolution_m:g}"


def coarsen_cells(cells: NDArray[np.uint8], factor: float) -> NDArray[np.uint8]:
    """``cells`` on a grid ``factor`` (>= 1, any real) times coarser, sharing its corner.

    A coarse cell gathers the fine cells whose centres fall in it: OCCUPIED if any of them is,
    else FREE if at least as many are free as unknown (and one is), else UNKNOWN — the rule of
    ``benchmarks/bench_rotation.py --coarsen`` for integer factors, where it gives the same cells
    on the whole blocks.
    """
    if not (math.isfinite(factor) and factor >= 1.0):
        raise FloorPlanError(f"coarsen: the factor must be a number >= 1, got {factor!r}")
    rows, cols = cells.shape
    out_rows = max(1, int(math.ceil(rows / factor - 1e-9)))
    out_cols = max(1, int(math.ceil(cols / factor - 1e-9)))
    ri = np.minimum(((np.arange(rows) + 0.5) / factor).astype(np.int64), out_rows - 1)
    ci = np.minimum(((np.arange(cols) + 0.5) / factor).astype(np.int64), out_cols - 1)
    flat = (ri[:, None] * out_cols + ci[None, :]).ravel()
    n = out_rows * out_cols
    v = np.asarray(cells).ravel()
    occ = np.bincount(flat, weights=(v == int(Cell.OCCUPIED)), minlength=n)
    free = np.bincount(flat, weights=(v == int(Cell.FREE)), minlength=n)
    unk = np.bincount(flat, weights=(v == int(Cell.UNKNOWN)), minlength=n)
    out = np.full(n, int(Cell.UNKNOWN), CELL_DTYPE)
    out[(free >= unk) & (free > 0)] = int(Cell.FREE)
    out[occ > 0] = int(Cell.OCCUPIED)
    return out.reshape(out_rows, out_cols)


def coarsen_environment(env: Environment, resolution_m: float, *, robot_radius_m: float = 0.2) -> Environment:
    """``env`` on ``resolution_m`` cells (>= its own), ground truth recomputed for the robot.

    The map is coarsened by :func:`coarsen_cells`; the ground truth becomes the free space a
    disc of ``robot_radius_m`` reaches from the start on the coarse map (a door narrowed by the
    coarser walls may cut a room off: its cells become UNKNOWN, as in
    :func:`mapcomplete.envs.floorplan.import_floor_plan`). A start that is no valid robot centre
    any more moves to the nearest one. The metadata (rooms included) is kept, with the new
    resolution, free area and ``coarsened_from_m``.
    """
    from scipy import ndimage as ndi

    from mapcomplete.envs.reachability import disc_erode, radius_cells, reachable_free_space

    src = env.resolution_m
    if resolution_m < src - 1e-12:
        raise FloorPlanError(f"environment {env.name}: its map has {src:g} m cells; cannot refine them to "
                             f"{resolution_m:g} m")
    if abs(resolution_m - src) <= 1e-12:
        return env
    cells = coarsen_cells(env.grid.cells, resolution_m / src)
    grid = OccupancyGrid(cells, float(resolution_m), env.grid.origin)
    free = cells == int(Cell.FREE)
    rc = radius_cells(robot_radius_m, resolution_m)
    valid = disc_erode(free, rc)
    if not valid.any():
        raise FloorPlanError(f"environment {env.name}: at {resolution_m:g} m the robot (radius {robot_radius_m} m) "
                             "fits nowhere in the free space")
    rr, cc = grid.world_to_cell(env.start.x, env.start.y)
    r, c = int(rr), int(cc)
    start = env.start
    moved = False
    if not (bool(grid.contains(r, c)) and valid[r, c]):
        _, (ir, ic) = ndi.distance_transform_edt(~valid, return_indices=True)
        r0, c0 = min(max(r, 0), cells.shape[0] - 1), min(max(c, 0), cells.shape[1] - 1)
        r, c = int(ir[r0, c0]), int(ic[r0, c0])
        x, y = grid.cell_to_world(r, c)
        start = Pose2D(float(x), float(y), env.start.yaw)
        moved = True
    reach = reachable_free_space(free, (r, c), rc, valid_centres=valid)
    cells[free & ~reach.free] = int(Cell.UNKNOWN)
    grid = OccupancyGrid(cells, float(resolution_m), env.grid.origin)
    meta = dict(env.metadata)
    meta.update({
        "resolution_m": float(resolution_m),
        "coarsened_from_m": float(src),
        "free_area_m2": grid.free_m2,
        "free_area_before_coarsening_m2": env.free_area_m2,
        "start": list(start.as_tuple()),
        "start_moved_by_coarsening": moved,
    })
    return Environment(name=env.name, grid=grid, start=start, metadata=meta)


def import_real_map(m: RealMap, realmaps_dir: str | os.PathLike[str], *, resolution_m: float,
                    robot_radius_m: float = 0.2, slam_void: str = "unseen") -> Environment:
    """One real map as an environment with ``resolution_m`` cells.

    XML plans are rasterised at ``resolution_m``; ROS maps are imported at their own resolution
    and coarsened (:func:`coarsen_environment`). The metadata gains ``realmap`` (map, source,
    building, split, group) and ``import`` (the importer's report). ``slam_void`` is the
    environment's ``void`` when the map is a SLAM map (:attr:`RealMap.is_slam`; ``"unseen"``:
    simulated beams end at its unknown, as the SLAM robot's did); plans are always ``"outside"``.
    """
    from mapcomplete.envs.floorplan import import_floor_plan

    path = m.path(realmaps_dir)
    name = env_name(m)
    void = m.void(_check_slam_void(slam_void))
    if path.suffix.lower() == ".xml":
        env, report = import_floor_plan(path, resolution_m=resolution_m, robot_radius_m=robot_radius_m, name=name,
                                        void=void)
    else:
        env, report = import_floor_plan(path, robot_radius_m=robot_radius_m, name=name, void=void)
        env = coarsen_environment(env, resolution_m, robot_radius_m=robot_radius_m)
    meta = dict(env.metadata)
    meta["realmap"] = {"map": m.map, "source": m.source, "building": m.building, "split": m.split,
                       "group": group_of(m.source)}
    meta["import"] = report.as_dict()
    return Environment(name=env.name, grid=env.grid, start=env.start, metadata=meta)


def _check_slam_void(slam_void: str) -> str:
    if slam_void not in VOID_KINDS:
        raise ConfigError(f"slam_void: expected one of {', '.join(VOID_KINDS)}, got {slam_void!r}")
    return slam_void


def import_real_environments(maps: Sequence[RealMap], realmaps_dir: str | os.PathLike[str],
                             out_dir: str | os.PathLike[str], *, resolution_m: float,
                             robot_radius_m: float = 0.2, slam_void: str = "unseen") -> Path:
    """Import ``maps`` into ``out_dir`` (one environment each, :func:`env_name`); resumable.

    An environment already there (its ``NAME.json`` is written last) is kept, unless it was
    imported with another ``void`` than ``slam_void`` asks for (:func:`import_real_map`): that is
    refused, naming the file, rather than mixing the two kinds of runs in one folder. Returns
    ``out_dir``.
    """
    _check_slam_void(slam_void)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    names = [env_name(m) for m in maps]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise EvaluationError(f"real maps: several maps give the environment name(s) {', '.join(dup)}")
    for m, name in zip(maps, names):
        meta_path = out / f"{name}.json"
        if meta_path.is_file() and (out / f"{name}.yaml").is_file():
            want = m.void(slam_void)
            try:
                have = json.loads(meta_path.read_text(encoding="utf-8")).get("void", "outside")
            except (OSError, ValueError, AttributeError) as exc:
                raise EvaluationError(f"{meta_path}: cannot read the environment's metadata: {exc}") from None
            if have != want:
                raise EvaluationError(
                    f"{meta_path}: imported with void {have!r}, but this build asks for {want!r} "
                    f"(slam_void={slam_void!r}); use another output folder"
                )
            continue
        try:
            env = import_real_map(m, realmaps_dir, resolution_m=resolution_m, robot_radius_m=robot_radius_m,
                                  slam_void=slam_void)
        except MapCompleteError as exc:
            raise EvaluationError(f"{m.path(realmaps_dir)}: cannot import: {exc}") from None
        save_environment(env, out)
    return out


# ------------------------------------------------------------------------------ data
@dataclass
class RealData:
    """What :func:`build_real_data` built: environments per cell size, a data set per set-up."""

    maps: list[RealMap]
    setups: list[RobotSetup]
    envs_dirs: dict[float, Path]
    data_dirs: dict[str, Path]
    builds: dict[str, dict[str, Any]] = field(default_factory=dict)
    timing_s: dict[str, float] = field(default_factory=dict)


def _select(realmaps_dir: str | os.PathLike[str], splits: Sequence[str] | str,
            split_file: str | os.PathLike[str] | None, maps: Sequence[RealMap] | None,
            exclude_buildings: Sequence[str] = ()) -> list[RealMap]:
    root = Path(realmaps_dir)
    if maps is not None:
        if not root.is_dir():
            raise EvaluationError(f"{root}: real-map folder not found")
        chosen = list(maps)
        missing = [m.map for m in chosen if not m.path(root).is_file()]
        if missing:
            raise EvaluationError(f"{root}: {len(missing)} of the given maps are missing, e.g. {missing[0]}")
    else:
        wanted = [splits] if isinstance(splits, str) else list(splits)
        if not wanted:
            raise ConfigError("splits: at least one of train, val, test")
        load_realmaps_split(split_file)  # a missing or bad split file is named before the folder
        chosen = []
        for s in wanted:
            chosen.extend(select_real_maps(root, s, split_file=split_file))
    # one name given as a string is one building, not a set of its letters
    excluded = {exclude_buildings} if isinstance(exclude_buildings, str) else set(exclude_buildings)
    unknown = sorted(excluded - {m.building for m in chosen})
    if unknown:
        raise ConfigError(f"building {unknown[0]!r} to exclude: no map of it in the selection")
    chosen = [m for m in chosen if m.building not in excluded]
    if not chosen:
        raise EvaluationError(f"{root}: no real map selected")
    return chosen


def build_real_data(
    realmaps_dir: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    *,
    splits: Sequence[str] | str = ("test",),
    maps: Sequence[RealMap] | None = None,
    setups: Sequence[str | RobotSetup] | str | None = None,
    runs_per_env: int = 2,
    seed: int = 0,
    workers: int | None = None,
    protocol: str = "online",
    snapshot_every_s: float | None = None,
    idle_snapshots: bool = True,
    robot_radius_m: float = 0.2,
    split_file: str | os.PathLike[str] | None = None,
    exclude_buildings: Sequence[str] = (),
    progress: bool = False,
    slam_void: str = "unseen",
) -> RealData:
    """Import the real maps and build one labelled data set per robot set-up (no model needed).

    The maps are those of ``splits`` in the split file (or ``maps``); environments go to
    ``out_dir/envs/res-R/``, data sets to ``out_dir/data/SETUP/`` (the data-set builder's
    layout, resumable). Each environment keeps its real-building split in the manifest
    (``env_splits``), so a data set of the ``train`` and ``val`` maps trains a model directly
    (``mapcomplete train --data out_dir/data/SETUP``). ``snapshot_every_s`` overrides the
    protocol's snapshot period (training data: 120 s); ``exclude_buildings`` leaves out the maps of
    those buildings of the split file (a name no selected map has is refused). ``slam_void``: the
    ``void`` of the SLAM maps' environments (``"unseen"``, the default since 2026-12-24: the
    simulator's beams end at a SLAM map's unknown, so its runs look like the SLAM map;
    ``"outside"``, every build before: they pass through and clear it to range;
    :func:`import_real_map`).
    """
    from mapcomplete.dataset.build import build_dataset

    if snapshot_every_s is not None:  # checked before the import, not after it
        snapshot_every_s = check_positive_finite("snapshot_every_s", snapshot_every_s, exc=ConfigError)
    _check_slam_void(slam_void)
    chosen = _select(realmaps_dir, splits, split_file, maps, exclude_buildings)
    sets = get_setups(setups)
    out = Path(out_dir)
    envs_dirs: dict[float, Path] = {}
    data_dirs: dict[str, Path] = {}
    builds: dict[str, dict[str, Any]] = {}
    timing: dict[str, float] = {}
    env_splits = {env_name(m): m.split for m in chosen}
    t0 = time.perf_counter()
    for res in sorted({s.resolution_m for s in sets}):
        envs_dirs[res] = import_real_environments(chosen, realmaps_dir, out / "envs" / _res_dir_name(res),
                                                  resolution_m=res, robot_radius_m=robot_radius_m,
                                                  slam_void=slam_void)
    timing["import_s"] = time.perf_counter() - t0
    for s in sets:
        cpu = [0.0]

        def count(o: Any, cpu: list[float] = cpu) -> None:
            cpu[0] += float(getattr(o, "cpu_time_s", 0.0))

        t1 = time.perf_counter()
        cfg = s.sim_config()
        cfg["motion"] = {"robot_radius_m": float(robot_radius_m)}
        report = build_dataset(envs_dirs[s.resolution_m], out / "data" / s.name, runs_per_env=runs_per_env,
                               protocol=protocol,  # type: ignore[arg-type]
                               snapshot_every_s=snapshot_every_s, seed=seed, workers=workers, sim_config=cfg, strategy=s.strategy,
                               idle_snapshots=idle_snapshots, env_splits=env_splits, progress=progress,
                               on_run_done=count, start=s.start)
        data_dirs[s.name] = out / "data" / s.name
        b = report.to_dict()
        b["cpu_time_s"] = cpu[0]
        builds[s.name] = b
        timing[f"build_{s.name}_s"] = time.perf_counter() - t1
    return RealData(chosen, sets, envs_dirs, data_dirs, builds, timing)

