"""The real-building benchmark: the model on real floor plans and real SLAM maps.

``run_real_benchmark(model, realmaps_dir, setups, out_dir, seed)``

1. imports the maps of the chosen splits of ``configs/realmaps-split.yaml`` from the real-map
   folder (``mapcomplete.envs.realmaps``; XML plans rasterised at the set-up's cell size, ROS
   maps at their own and coarsened, :func:`coarsen_environment`), cached under
   ``OUT/envs/res-R/``;
2. explores every map with every robot set-up of :data:`SETUPS` (sensor range, field of view,
   cell size, exploration strategy) with the data-set builder
   (:func:`mapcomplete.dataset.build.build_dataset`: the same simulator, labels by the reference
   rule α = 0.7 / DBSCAN β = 1 m², baseline end T, seeds and resume) into ``OUT/data/SETUP/``
   — :func:`build_real_data` does this step alone, for training data;
3. evaluates each set-up with :func:`mapcomplete.evaluation.evaluate_dataset` (every map
   predicted once, every criterion on every run; the evaluation's own report goes to
   ``OUT/reports/SETUP/``) and pools the figures per source group (``school``, ``office``,
   ``kth``, ``slam``), per set-up and overall: accuracy, FE (% of maps), precision / recall,
   err_A, the stopping figures of ``cnn`` θ = 0.5 and of the recommended online setting
   ``cnn-conservative:theta=0.8:hold_s=30``; plus a *batch view* (the 600 s snapshots of the
   same runs);
4. builds the room-missing / scattered-corners case set of :mod:`.realcases` from the final map
   of each XML plan's first run, and reports how many of each kind the model calls right;
5. measures the monotonicity of Â over time (Spearman's ρ of Â against t within each run), and
   on real map sequences (rosbags, saved-map folders) if the real-map folder holds any.

Everything is seeded (run seeds from the builder's derivation of ``seed``; case seeds
``SeedSequence([seed, crc32(env), crc32(setup)])``); the resolved configuration is written to
``OUT/config.json`` before any work, the figures to ``OUT/results.json`` and ``OUT/report.md``.
A rerun into the same ``OUT`` resumes (imports and runs already there are kept); one with
another selection of maps, seed or runs is refused.
"""

from __future__ import annotations

import csv
import io
import logging
import math
import os
import re
import time
import zlib
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mapcomplete._io import atomic_write_json, atomic_write_text
from mapcomplete._registry import Registry
from mapcomplete._version import __version__
from mapcomplete.dataset.labels import LabelRule
from mapcomplete.dataset.store import DatasetStore
from mapcomplete.envs import Environment, load_environment, save_environment
from mapcomplete.envs.realmaps import RealMap, load_realmaps_split, select_real_maps
from mapcomplete.errors import ConfigError, EvaluationError, FloorPlanError, MapCompleteError
from mapcomplete.evaluation.metrics import (
    RunStop,
    area_errors,
    confusion,
    run_stop,
    summarize_stops,
)
from mapcomplete.evaluation.realcases import CaseOptions, build_case_set
from mapcomplete.evaluation.runner import (
    BatchPredictor,
    EvaluationResult,
    estimator_predictor,
    evaluate_dataset,
)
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
    "coarsen_cells",
    "coarsen_environment",
    "import_real_map",
    "import_real_environments",
    "RealData",
    "build_real_data",
    "find_real_sequences",
    "run_monotonicity",
    "run_real_benchmark",
    "render_realbench_markdown",
]

log = logging.getLogger(__name__)

RESULTS_FORMAT = "mapcomplete-realbench/1"
CONFIG_FILE = "config.json"
RESULTS_FILE = "results.json"

#: report groups, in order: the floor-plan sources and every robot-made (SLAM) map together
GROUPS = ("school", "office", "kth", "slam")
_SLAM_SOURCES = ("radish_slam", "strands", "domestic")

#: the recommended online setting: the project's default online criterion
#: (:data:`mapcomplete.stopping.DEFAULT_ONLINE_CRITERION`)
ONLINE_SETTING: str = DEFAULT_ONLINE_CRITERION
#: the previous recommendation, the hold rule (θ = 0.8 held for 30 s), kept for comparison
HOLD_SETTING = "cnn-conservative:theta=0.8:hold_s=30"


def _unique(specs: Sequence[str]) -> tuple[str, ...]:
    out: dict[str, str] = {}
    for spec in specs:
        out.setdefault(parse_criterion_spec(spec).label, spec)
    return tuple(out.values())


#: criteria of the benchmark: the per-map rule, the recommended online setting, the hold rule,
#: explore_lite's own stop and the oracle (the ideal stop, for Δt̄)
BENCH_CRITERIA: tuple[str, ...] = _unique(("cnn", ONLINE_SETTING, HOLD_SETTING, "frontiers", "oracle"))
_BATCH_EVERY_S = 600.0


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
        if self.strategy == "saliency":
            raise ConfigError(f"robot set-up {self.name}: the saliency strategy needs a model's score "
                              "function and cannot run inside the data-set build")
        SimConfig.from_dict(self.sim_config())  # checks the lidar values

    def sim_config(self) -> dict[str, Any]:
        """The :class:`~mapcomplete.sim.SimConfig` overrides of this set-up (a plain dict)."""
        return {"lidar": {"n_beams": int(self.n_beams), "fov_rad": math.radians(float(self.fov_deg)),
                          "max_range_m": float(self.max_range_m)}}

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["sim_config"] = self.sim_config()
        return d


SETUPS: Registry[RobotSetup] = Registry("robot set-up")
for _s in (
    RobotSetup("reference", "the simulator's default, the shipped model's training set-up: 360° lidar, 15 m, "
               "0.05 m cells, nearest frontier"),
    RobotSetup("short-range", "a short-range 360° lidar (5 m), 0.05 m cells, nearest frontier",
               max_range_m=5.0),
    RobotSetup("front-180", "a front 180° laser (SICK class, 180 beams), 15 m, 0.05 m cells, nearest frontier",
               fov_deg=180.0, n_beams=180),
    RobotSetup("coarse", "the reference lidar (360°, 15 m) on 0.1 m cells, nearest frontier", resolution_m=0.1),
    RobotSetup("coarse-utility", "360°, 15 m, 0.1 m cells, information gain / distance frontiers",
               resolution_m=0.1, strategy="utility"),
    RobotSetup("long-range-270", "a long-range 270° lidar (Hokuyo UTM-30LX class: 30 m, 1080 beams), "
               "0.1 m cells, nearest frontier",
               resolution_m=0.1, max_range_m=30.0, fov_deg=270.0, n_beams=1080),
):
    SETUPS.add(_s.name, _s)

#: the set-ups run when none are named (every registered one)
DEFAULT_SETUPS: tuple[str, ...] = ("reference", "short-range", "front-180", "coarse", "coarse-utility",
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
                    robot_radius_m: float = 0.2) -> Environment:
    """One real map as an environment with ``resolution_m`` cells.

    XML plans are rasterised at ``resolution_m``; ROS maps are imported at their own resolution
    and coarsened (:func:`coarsen_environment`). The metadata gains ``realmap`` (map, source,
    building, split, group) and ``import`` (the importer's report).
    """
    from mapcomplete.envs.floorplan import import_floor_plan

    path = m.path(realmaps_dir)
    name = env_name(m)
    if path.suffix.lower() == ".xml":
        env, report = import_floor_plan(path, resolution_m=resolution_m, robot_radius_m=robot_radius_m, name=name)
    else:
        env, report = import_floor_plan(path, robot_radius_m=robot_radius_m, name=name)
        env = coarsen_environment(env, resolution_m, robot_radius_m=robot_radius_m)
    meta = dict(env.metadata)
    meta["realmap"] = {"map": m.map, "source": m.source, "building": m.building, "split": m.split,
                       "group": group_of(m.source)}
    meta["import"] = report.as_dict()
    return Environment(name=env.name, grid=env.grid, start=env.start, metadata=meta)


def import_real_environments(maps: Sequence[RealMap], realmaps_dir: str | os.PathLike[str],
                             out_dir: str | os.PathLike[str], *, resolution_m: float,
                             robot_radius_m: float = 0.2) -> Path:
    """Import ``maps`` into ``out_dir`` (one environment each, :func:`env_name`); resumable.

    An environment already there (its ``NAME.json`` is written last) is kept. Returns ``out_dir``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    names = [env_name(m) for m in maps]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise EvaluationError(f"real maps: several maps give the environment name(s) {', '.join(dup)}")
    for m, name in zip(maps, names):
        if (out / f"{name}.json").is_file() and (out / f"{name}.yaml").is_file():
            continue
        try:
            env = import_real_map(m, realmaps_dir, resolution_m=resolution_m, robot_radius_m=robot_radius_m)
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
            split_file: str | os.PathLike[str] | None, maps: Sequence[RealMap] | None) -> list[RealMap]:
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
    idle_snapshots: bool = True,
    robot_radius_m: float = 0.2,
    split_file: str | os.PathLike[str] | None = None,
    progress: bool = False,
) -> RealData:
    """Import the real maps and build one labelled data set per robot set-up (no model needed).

    The maps are those of ``splits`` in the split file (or ``maps``); environments go to
    ``out_dir/envs/res-R/``, data sets to ``out_dir/data/SETUP/`` (the data-set builder's
    layout, resumable). Each environment keeps its real-building split in the manifest
    (``env_splits``), so a data set of the ``train`` and ``val`` maps trains a model directly
    (``mapcomplete train --data out_dir/data/SETUP``).
    """
    from mapcomplete.dataset.build import build_dataset

    chosen = _select(realmaps_dir, splits, split_file, maps)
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
                                                  resolution_m=res, robot_radius_m=robot_radius_m)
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
                               seed=seed, workers=workers, sim_config=cfg, strategy=s.strategy,
                               idle_snapshots=idle_snapshots, env_splits=env_splits, progress=progress,
                               on_run_done=count)
        data_dirs[s.name] = out / "data" / s.name
        b = report.to_dict()
        b["cpu_time_s"] = cpu[0]
        builds[s.name] = b
        timing[f"build_{s.name}_s"] = time.perf_counter() - t1
    return RealData(chosen, sets, envs_dirs, data_dirs, builds, timing)


# ------------------------------------------------------------------------------ figures
@dataclass
class _Pool:
    """Map-level arrays of one or more evaluations (env names made unique per set-up)."""

    key: list[str]  # "SETUP/ENV"
    group: list[str]
    run: NDArray[np.int64]
    t_s: NDArray[np.float64]
    area: NDArray[np.float64]
    explored: NDArray[np.bool_]
    p: NDArray[np.float64]
    est: NDArray[np.float64] | None
    batch: NDArray[np.bool_]
    stops: dict[str, list[tuple[str, str, RunStop]]]  # label -> (key, group, stop)
    T_s: dict[tuple[str, int], float]
    t_bar_known: dict[tuple[str, int], bool]  # the run has a map labelled explored
    key_split: dict[str, str]  # "SETUP/ENV" -> the map's real-building split

    def where(self, groups: Sequence[str] | None, split: str | None = None) -> NDArray[np.bool_]:
        sel = np.ones(len(self.key), np.bool_)
        if groups is not None:
            sel &= np.isin(np.asarray(self.group, dtype=object), list(groups))
        if split is not None:
            sel &= np.array([self.key_split.get(k) == split for k in self.key], np.bool_)
        return sel


def _batch_view(times: NDArray[np.float64], every_s: float) -> NDArray[np.bool_]:
    """The snapshots a batch build (``every_s``) keeps of one run's online snapshots (time order):
    the first at or after each multiple of ``every_s``, and the last (the map at T)."""
    keep = np.zeros(times.shape[0], np.bool_)
    next_m = 0
    for i, t in enumerate(times):
        if t >= next_m * every_s - 1e-6:
            keep[i] = True
            next_m = int(math.floor(t / every_s + 1e-9)) + 1
    if keep.size:
        keep[-1] = True
    return keep


def _pool(results: dict[str, EvaluationResult], groups: dict[str, str], every_s: float | None,
          splits: dict[str, str] | None = None) -> _Pool:
    key: list[str] = []
    grp: list[str] = []
    run: list[NDArray[np.int64]] = []
    t: list[NDArray[np.float64]] = []
    a: list[NDArray[np.float64]] = []
    ex: list[NDArray[np.bool_]] = []
    p: list[NDArray[np.float64]] = []
    est: list[NDArray[np.float64]] = []
    batch: list[NDArray[np.bool_]] = []
    has_est = True
    stops: dict[str, list[tuple[str, str, RunStop]]] = {}
    T_s: dict[tuple[str, int], float] = {}
    t_bar_known: dict[tuple[str, int], bool] = {}
    key_split: dict[str, str] = {}
    for setup, res in results.items():
        m = res.maps
        keys = [f"{setup}/{e}" for e in m.env]
        key.extend(keys)
        for e in set(m.env):
            key_split[f"{setup}/{e}"] = (splits or {}).get(e, "")
        grp.extend(groups.get(e, "other") for e in m.env)
        run.append(m.run)
        t.append(m.t_s)
        a.append(m.area_fraction)
        ex.append(m.explored)
        p.append(m.p_explored)
        if m.area_estimate is None:
            has_est = False
        else:
            est.append(m.area_estimate)
        b = np.zeros(len(m), np.bool_)
        rk = m.run_keys()
        for r in np.unique(rk):
            idx = np.flatnonzero(rk == r)
            b[idx] = _batch_view(m.t_s[idx], _BATCH_EVERY_S) if every_s is not None and every_s < _BATCH_EVERY_S \
                else True
        batch.append(b)
        for label, ss in res.stops.items():
            lst = stops.setdefault(label, [])
            for s in ss:
                k = f"{setup}/{s.env}"
                lst.append((k, groups.get(s.env, "other"), s))
                T_s[(k, s.run)] = s.T_s
                t_bar_known[(k, s.run)] = s.t_bar_known
    def cat(xs: Sequence[NDArray[Any]], dt: Any) -> NDArray[Any]:
        return np.concatenate(xs).astype(dt) if xs else np.zeros(0, dt)

    return _Pool(key, grp, cat(run, np.int64), cat(t, np.float64), cat(a, np.float64), cat(ex, np.bool_),
                 cat(p, np.float64), cat(est, np.float64) if has_est else None, cat(batch, np.bool_), stops, T_s,
                 t_bar_known, key_split)


def _classification(explored: NDArray[np.bool_], p: NDArray[np.float64], theta: float) -> dict[str, Any] | None:
    if explored.size == 0:
        return None
    c = confusion(explored, p, theta=theta)
    return {"n_maps": c.n, "te": c.te, "fe": c.fe, "tn": c.tn, "fn": c.fn, "accuracy": c.accuracy,
            "fe_pct": c.pct(c.fe), "precision": c.precision, "recall": c.recall,
            "explored_pct": c.pct(c.te + c.fn)}


def _stop_summary(stops: Sequence[RunStop]) -> dict[str, Any] | None:
    if not stops:
        return None
    s = summarize_stops(stops).as_dict()
    out = {k: s[k] for k in ("n_runs", "delta_t_hat", "delta_t_bar", "err_t", "area_missed", "area_missed_max",
                             "n_early", "n_never_fired", "n_no_t_bar", "t_hat_s")}
    out["n_stop_first_map"] = sum(1 for x in stops if x.stop_index == 0)
    early = [x.area_missed for x in stops if x.early]
    out["area_missed_early_mean"] = float(np.mean(early)) if early else None
    return out


def _spearman(t: NDArray[np.float64], v: NDArray[np.float64]) -> float | None:
    from scipy.stats import spearmanr

    if t.size < 3 or np.ptp(v) == 0 or np.ptp(t) == 0:
        return None
    rho = float(spearmanr(t, v).statistic)
    return rho if math.isfinite(rho) else None


def run_monotonicity(run_ids: Sequence[Any], t_s: NDArray[np.float64], area_estimate: NDArray[np.float64]
                     ) -> dict[str, Any]:
    """Spearman's ρ of Â against t within each run; mean, median and min over the runs where it
    is defined (at least 3 maps, Â not constant). Maps must be in time order within a run."""
    ids = np.asarray(run_ids, dtype=object)
    rhos: list[float] = []
    n_runs = 0
    for r in dict.fromkeys(ids.tolist()):
        idx = np.flatnonzero(ids == r)
        n_runs += 1
        rho = _spearman(t_s[idx], area_estimate[idx])
        if rho is not None:
            rhos.append(rho)
    arr = np.array(rhos)
    return {"n_runs": n_runs, "n_defined": len(rhos),
            "mean": float(arr.mean()) if rhos else None, "median": float(np.median(arr)) if rhos else None,
            "min": float(arr.min()) if rhos else None,
            "frac_at_least_0.9": float(np.mean(arr >= 0.9)) if rhos else None}


def _figures(pool: _Pool, groups: Sequence[str] | None, thetas: Sequence[float],
             split: str | None = None) -> dict[str, Any]:
    sel = pool.where(groups, split)
    ex, p = pool.explored[sel], pool.p[sel]
    keys = np.asarray(pool.key, dtype=object)[sel]
    runs = pool.run[sel]
    run_ids = [f"{k}#{r}" for k, r in zip(keys.tolist(), runs.tolist())]
    gset = None if groups is None else set(groups)
    out: dict[str, Any] = {
        "n_envs": len(set(keys.tolist())),
        "n_runs": len(set(run_ids)),
        "n_maps": int(sel.sum()),
        "classification": {f"{th:g}": _classification(ex, p, th) for th in thetas},
        "err_A": None,
        "stopping": {},
        "monotonicity": None,
        "batch_view": None,
    }
    if pool.est is not None and sel.any():
        err = area_errors(pool.area[sel], pool.est[sel])
        out["err_A"] = float(err.mean())
        out["err_A_median"] = float(np.median(err))
        out["monotonicity"] = run_monotonicity(run_ids, pool.t_s[sel], pool.est[sel])
    # the same on the runs that reach a map labelled explored (a run whose robot left a strip of
    # more than beta unseen, e.g. seen only at a grazing angle, has every map not-explored)
    reach = np.array([pool.t_bar_known.get((k, int(r)), False) for k, r in zip(keys.tolist(), runs.tolist())],
                     np.bool_)
    out["runs_reaching_explored"] = {
        "n_runs": len({rid for rid, ok in zip(run_ids, reach.tolist()) if ok}),
        "n_maps": int(reach.sum()),
        "classification": {f"{th:g}": _classification(ex[reach], p[reach], th) for th in thetas},
    }
    for label, lst in pool.stops.items():
        out["stopping"][label] = _stop_summary([s for k, g, s in lst if (gset is None or g in gset)
                                                and (split is None or pool.key_split.get(k) == split)])
    # batch view: the 600 s snapshots of the same runs, and the cnn θ = 0.5 stop on them
    bsel = sel & pool.batch
    if bsel.any():
        bv: dict[str, Any] = {"n_maps": int(bsel.sum()),
                              "classification": {f"{th:g}": _classification(pool.explored[bsel], pool.p[bsel], th)
                                                 for th in thetas}}
        if pool.est is not None:
            bv["err_A"] = float(area_errors(pool.area[bsel], pool.est[bsel]).mean())
        bkeys = np.asarray(pool.key, dtype=object)[bsel]
        bruns = pool.run[bsel]
        bt, ba, bex, bp = pool.t_s[bsel], pool.area[bsel], pool.explored[bsel], pool.p[bsel]
        ids = np.array([f"{k}#{r}" for k, r in zip(bkeys.tolist(), bruns.tolist())], dtype=object)
        stops = []
        for rid in dict.fromkeys(ids.tolist()):
            idx = np.flatnonzero(ids == rid)
            k, r = str(bkeys[idx[0]]), int(bruns[idx[0]])
            first_ex = np.flatnonzero(bex[idx])
            fired = np.flatnonzero(bp[idx] >= 0.5)
            stops.append(run_stop(env=k, run=r, times_s=bt[idx], area_fraction=ba[idx], T_s=pool.T_s[(k, r)],
                                  t_bar_s=float(bt[idx][first_ex[0]]) if first_ex.size else None,
                                  stop_index=int(fired[0]) if fired.size else None))
        bv["cnn_theta_0.5"] = _stop_summary(stops)
        out["batch_view"] = bv
    return out


# ------------------------------------------------------------------------------ sequences
_BAG_SUFFIXES = (".bag", ".mcap", ".db3")


def find_real_sequences(realmaps_dir: str | os.PathLike[str]) -> list[Path]:
    """Real map sequences in the folder: rosbags anywhere in it, and the folders of saved maps
    under its ``sequences/`` folder. (Its other folders hold one map per building, not sequences.)"""
    root = Path(realmaps_dir)
    found = sorted(p for p in root.rglob("*") if p.is_file() and p.suffix.lower() in _BAG_SUFFIXES)
    seq = root / "sequences"
    if seq.is_dir():
        found.extend(sorted(p for p in seq.iterdir() if p.is_dir()))
    return found


def _sequence_monotonicity(paths: Sequence[Path], predictor: BatchPredictor) -> list[dict[str, Any]]:
    from mapcomplete.mapio.rosbag import read_occupancy_grids
    from mapcomplete.mapio.sequence import read_map_sequence

    out = []
    for path in paths:
        try:
            maps = list(read_occupancy_grids(path)) if path.is_file() else read_map_sequence(path)
            grids = [m.grid for m in maps]
            est = predictor(grids)[1]
            t = np.array([m.stamp_s for m in maps], np.float64)
            rho = None if est is None else _spearman(t, np.asarray(est, np.float64))
            out.append({"path": str(path), "n_maps": len(grids), "spearman": rho})
        except MapCompleteError as exc:
            out.append({"path": str(path), "error": " ".join(str(exc).split())})
    return out


# ------------------------------------------------------------------------------ the benchmark
def _resolve_model(model: Any, batch_size: int) -> tuple[BatchPredictor, dict[str, Any]]:
    if model is None or isinstance(model, (str, os.PathLike)):
        from mapcomplete.model.infer import CompletenessEstimator

        model = CompletenessEstimator.load(model)
    if callable(getattr(model, "predict_many", None)):
        info: dict[str, Any] = {"source": str(getattr(model, "source", "")),
                                "name": getattr(model, "model_name", None),
                                "backend": getattr(model, "backend", None)}
        describe = getattr(model, "describe", None)
        if callable(describe):
            info.update({k: v for k, v in describe().items() if isinstance(v, (str, int, float, bool))})
        return estimator_predictor(model, batch_size=batch_size), info
    if callable(model):
        return model, {"source": "callable", "name": getattr(model, "__name__", type(model).__name__)}
    raise EvaluationError(f"model: expected a model path, an estimator or a predictor, got {type(model).__name__}")


def _check_config(path: Path, selection: dict[str, Any]) -> None:
    import json

    if not path.is_file():
        return
    try:
        old = json.loads(path.read_text(encoding="utf-8")).get("selection")
    except (OSError, ValueError, AttributeError) as exc:
        raise EvaluationError(f"{path}: cannot read the stored benchmark configuration: {exc}") from None
    if old != json.loads(json.dumps(selection)):
        diff = [k for k in sorted(set(old or {}) | set(selection))
                if (old or {}).get(k) != json.loads(json.dumps(selection)).get(k)]
        raise EvaluationError(f"{path.parent}: holds a real-building benchmark of another selection "
                              f"({', '.join(diff)} differ); use another output folder")


def _case_rng(seed: int, env: str, setup: str) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([int(seed), zlib.crc32(env.encode()),
                                                         zlib.crc32(setup.encode())]))


def _run_cases(data: RealData, stores: dict[str, DatasetStore], predictor: BatchPredictor, seed: int,
               options: CaseOptions, rule: LabelRule) -> tuple[list[dict[str, Any]], dict[str, int]]:
    rows: list[dict[str, Any]] = []
    skipped: dict[str, int] = {"map_without_run": 0}
    for s in data.setups:
        store = stores.get(s.name)
        if store is None:
            continue
        first_run: dict[str, str] = {}
        for r in sorted(store.rows(None), key=lambda r: (r.env, r.run)):
            first_run.setdefault(r.env, r.file)
        for m in data.maps:
            name = env_name(m)
            env_path = data.envs_dirs[s.resolution_m] / f"{name}.yaml"
            env = load_environment(env_path)
            rooms = env.metadata.get("rooms")
            if not rooms:
                continue
            if name not in first_run:
                skipped["map_without_run"] += 1
                continue
            rec = store.run(first_run[name])
            r0, r1, c0, c1 = (int(v) for v in rec.extra["crop"])
            base = rec.grid(rec.n_snapshots - 1)
            cs = build_case_set(base, env.free_mask[r0:r1, c0:c1], rooms, _case_rng(seed, name, s.name),
                                start_xy=(env.start.x, env.start.y), options=options, rule=rule,
                                env_cells=env.grid.cells[r0:r1, c0:c1])
            for k, v in cs.skipped.items():
                skipped[k] = skipped.get(k, 0) + v
            out = predictor([c.grid for c in cs.cases])
            p, est = out[0], out[1]
            for i, c in enumerate(cs.cases):
                row = {"setup": s.name, "env": name, "group": group_of(m.source), "run": rec.run,
                       **c.row(), "p_explored": float(p[i]),
                       "area_estimate": None if est is None else float(est[i])}
                rows.append(row)
    return rows, skipped


def _case_figures(rows: Sequence[dict[str, Any]], theta: float = 0.5) -> dict[str, Any]:
    def frac(kind: str, explored: bool) -> dict[str, Any]:
        sel = [r for r in rows if r["kind"] == kind]
        hit = [r for r in sel if (r["p_explored"] >= theta) == explored]
        return {"n": len(sel), "n_right": len(hit), "fraction": len(hit) / len(sel) if sel else None,
                "mean_p_explored": float(np.mean([r["p_explored"] for r in sel])) if sel else None}

    return {"room_missing_called_not_explored": frac("room-missing", False),
            "corners_called_explored": frac("corners", True),
            "base_called_explored": frac("base", True)}


def _cases_csv(rows: Sequence[dict[str, Any]]) -> str:
    cols = ["setup", "env", "group", "run", "kind", "base", "intended_explored", "explored", "area_fraction",
            "largest_cluster_m2", "blanked_m2", "room_id", "room_label", "room_area_m2", "n_patches",
            "p_explored", "area_estimate"]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: r.get(k, "") for k in cols})
    return buf.getvalue()


def run_real_benchmark(
    model: Any,
    realmaps_dir: str | os.PathLike[str],
    setups: Sequence[str | RobotSetup] | str | None = None,
    out_dir: str | os.PathLike[str] = "realbench_out",
    seed: int = 0,
    *,
    splits: Sequence[str] | str = ("test",),
    maps: Sequence[RealMap] | None = None,
    split_file: str | os.PathLike[str] | None = None,
    runs_per_env: int = 2,
    workers: int | None = None,
    protocol: str = "online",
    criteria: Sequence[str] = BENCH_CRITERIA,
    thetas: Sequence[float] = (0.5, 0.8),
    case_options: CaseOptions | None = None,
    robot_radius_m: float = 0.2,
    batch_size: int = 16,
    plots: bool = False,
    progress: bool = False,
    on_stage: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Run the whole benchmark (module docstring) and return its figures (also ``OUT/results.json``).

    ``model`` is a model path (``None``: the shipped model), a
    :class:`~mapcomplete.model.infer.CompletenessEstimator` or any
    :data:`~mapcomplete.evaluation.runner.BatchPredictor`. ``maps`` overrides the selection by
    ``splits``. Raises :class:`~mapcomplete.errors.MapCompleteError` subclasses naming the path for
    a missing real-map folder or split file.
    """
    import json

    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ConfigError(f"seed: expected an integer >= 0, got {seed!r}")
    if isinstance(runs_per_env, bool) or not isinstance(runs_per_env, int) or runs_per_env < 1:
        raise ConfigError(f"runs_per_env: expected an integer >= 1, got {runs_per_env!r}")
    sets = get_setups(setups)
    chosen = _select(realmaps_dir, splits, split_file, maps)
    opts = case_options if case_options is not None else CaseOptions()
    rule = LabelRule()
    from mapcomplete.evaluation.runner import PROTOCOL_SNAPSHOT_EVERY_S, make_criteria

    if protocol not in PROTOCOL_SNAPSHOT_EVERY_S:
        raise ConfigError(f"protocol: expected one of {', '.join(PROTOCOL_SNAPSHOT_EVERY_S)}, got {protocol!r}")
    make_criteria(list(criteria))
    stage = on_stage if on_stage is not None else (lambda msg: log.info("%s", msg))
    t_start = time.perf_counter()
    predictor, model_info = _resolve_model(model, batch_size)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    selection = {
        "maps": [{"map": m.map, "source": m.source, "building": m.building, "split": m.split, "env": env_name(m)}
                 for m in chosen],
        "seed": int(seed), "runs_per_env": int(runs_per_env), "protocol": protocol,
        "robot_radius_m": float(robot_radius_m),
    }
    _check_config(out / CONFIG_FILE, selection)
    config = {
        "format": "mapcomplete-realbench-config/1",
        "mapcomplete_version": __version__,
        "realmaps": str(realmaps_dir),
        "split_file": str(split_file) if split_file is not None else "configs/realmaps-split.yaml",
        "splits": None if maps is not None else ([splits] if isinstance(splits, str) else list(splits)),
        "selection": selection,
        "setups": [s.to_dict() for s in sets],
        "snapshot_every_s": PROTOCOL_SNAPSHOT_EVERY_S[protocol],
        "idle_snapshots": True,
        "batch_view_every_s": _BATCH_EVERY_S,
        "criteria": list(criteria),
        "thetas": [float(t) for t in thetas],
        "label_rule": rule.to_dict(),
        "case_options": opts.to_dict(),
        "model": model_info,
        "seeds": {
            "base_seed": int(seed),
            "runs": "mapcomplete.dataset.build.run_seed: SeedSequence([seed, crc32(env), run, attempt]), "
                    "the same in every set-up",
            "cases": "numpy default_rng(SeedSequence([seed, crc32(env), crc32(setup)]))",
        },
    }
    atomic_write_json(out / CONFIG_FILE, config)
    stage(f"importing {len(chosen)} maps and exploring them with {len(sets)} set-up(s) x {runs_per_env} run(s)")
    data = build_real_data(realmaps_dir, out, maps=chosen, setups=sets, runs_per_env=runs_per_env, seed=seed,
                           workers=workers, protocol=protocol, robot_radius_m=robot_radius_m, progress=progress)
    groups = {env_name(m): group_of(m.source) for m in chosen}
    results: dict[str, EvaluationResult] = {}
    stores: dict[str, DatasetStore] = {}
    notes: list[str] = []
    t_eval = time.perf_counter()
    for s in sets:
        stage(f"evaluating set-up {s.name}")
        # each run is read once per stage: a small cache keeps six set-ups from holding GiBs
        store = DatasetStore(data.data_dirs[s.name], cache_runs=2, cache_bytes=128 << 20)
        if not store.rows(None):
            notes.append(f"set-up {s.name}: every run was rejected (A_T < 0.98 in all attempts); no figures")
            continue
        stores[s.name] = store
        res = evaluate_dataset(store, predictor, protocol=protocol, split=None, criteria=list(criteria),
                               thetas=thetas, progress=progress)
        from mapcomplete.evaluation.report import write_report

        write_report(res, out / "reports" / s.name, model=model_info, plots=plots)
        results[s.name] = res
        notes.extend(f"set-up {s.name}: {n}" for n in res.notes)
    eval_s = time.perf_counter() - t_eval
    every_s = PROTOCOL_SNAPSHOT_EVERY_S[protocol]
    present = [g for g in GROUPS if g in set(groups.values())] + sorted(set(groups.values()) - set(GROUPS))
    per_setup: dict[str, Any] = {}
    for s in sets:
        entry: dict[str, Any] = {"setup": s.to_dict(), "build": data.builds.get(s.name),
                                 "data": str(data.data_dirs[s.name]), "report": str(out / "reports" / s.name)}
        if s.name in results:
            pool = _pool({s.name: results[s.name]}, groups, every_s, {env_name(m): m.split for m in chosen})
            entry["overall"] = _figures(pool, None, thetas)
            entry["by_group"] = {g: _figures(pool, [g], thetas) for g in present}
        per_setup[s.name] = entry
    map_splits = {env_name(m): m.split for m in chosen}
    pooled = _pool(results, groups, every_s, map_splits)
    stage("building and predicting the room-missing / corners case set")
    t_cases = time.perf_counter()
    case_rows, case_skipped = _run_cases(data, stores, predictor, seed, opts, rule)
    atomic_write_text(out / "cases.csv", _cases_csv(case_rows))
    case_groups = [g for g in present if any(r["group"] == g for r in case_rows)]
    cases = {
        "overall": _case_figures(case_rows),
        "by_group": {g: _case_figures([r for r in case_rows if r["group"] == g]) for g in case_groups},
        "by_setup": {s.name: _case_figures([r for r in case_rows if r["setup"] == s.name]) for s in sets},
        "skipped": case_skipped,
        "theta": 0.5,
        "file": "cases.csv",
    }
    cases_s = time.perf_counter() - t_cases
    seqs = find_real_sequences(realmaps_dir)
    real_seq: dict[str, Any] = {"sequences": _sequence_monotonicity(seqs, predictor)}
    if not seqs:
        real_seq["note"] = (f"{realmaps_dir} holds no real map sequence (no rosbag .bag/.mcap/.db3, no folder of "
                            "saved maps under sequences/): Â monotonicity is measured on the simulated runs only")
    overall = _figures(pooled, None, thetas) if len(pooled.key) else None
    by_group = {g: _figures(pooled, [g], thetas) for g in present} if len(pooled.key) else {}
    by_split: dict[str, Any] = {}
    for sp in dict.fromkeys(m.split for m in chosen):
        if len(pooled.key) and pooled.where(None, sp).any():
            by_split[sp] = {"overall": _figures(pooled, None, thetas, sp),
                            "by_group": {g: _figures(pooled, [g], thetas, sp) for g in present
                                         if pooled.where([g], sp).any()}}
    build_cpu = sum(float(b.get("cpu_time_s", 0.0)) for b in data.builds.values() if b)
    result: dict[str, Any] = {
        "format": RESULTS_FORMAT,
        "config": config,
        "groups": present,
        "by_group": by_group,
        "overall": overall,
        "by_split": by_split,
        "setups": per_setup,
        "cases": cases,
        "monotonicity": {
            "simulated": {g: by_group[g]["monotonicity"] for g in by_group} | (
                {"overall": overall["monotonicity"]} if overall else {}),
            "real_sequences": real_seq,
        },
        "notes": notes,
        "timing_s": {**data.timing_s, "evaluate_s": eval_s, "cases_s": cases_s,
                     "build_worker_cpu_s": build_cpu, "wall_s": time.perf_counter() - t_start},
    }
    result = json.loads(json.dumps(result, default=_json_default))
    atomic_write_json(out / RESULTS_FILE, result)
    atomic_write_text(out / "report.md", render_realbench_markdown(result))
    return result


def _json_default(v: Any) -> Any:
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, Path):
        return str(v)
    raise TypeError(f"not JSON serialisable: {type(v).__name__}")


# ------------------------------------------------------------------------------ markdown
def _pct(v: Any, digits: int = 1) -> str:
    return "–" if v is None else f"{100.0 * float(v):.{digits}f} %"


def _stop_cell(st: dict[str, Any] | None) -> str:
    st = st or {}
    return f"{_pct(st.get('delta_t_hat'))} / {_pct(st.get('area_missed'), 2)} / {st.get('n_early', '–')}"


def _row(name: str, f: dict[str, Any] | None, labels: Sequence[str]) -> list[str]:
    if not f:
        return [name] + ["–"] * (9 + len(labels))
    c = f["classification"].get("0.5") or {}
    mono = f.get("monotonicity") or {}
    bv = f.get("batch_view") or {}
    bvc = (bv.get("classification") or {}).get("0.5") or {}
    prec = "–" if c.get("precision") is None else f"{c['precision']:.2f}"
    rec = "–" if c.get("recall") is None else f"{c['recall']:.2f}"
    return [
        name, f"{f['n_envs']} / {f['n_runs']} / {f['n_maps']}", _pct(c.get("accuracy")),
        "–" if c.get("fe_pct") is None else f"{c['fe_pct']:.1f} %", f"{prec} / {rec}", _pct(f.get("err_A")),
        *[_stop_cell(f["stopping"].get(lab)) for lab in labels],
        _pct((f["stopping"].get("oracle") or {}).get("delta_t_hat")),
        "–" if mono.get("mean") is None else f"{mono['mean']:.2f}",
        f"{_pct(bvc.get('accuracy'))} / " + ("–" if bvc.get("fe_pct") is None else f"{bvc['fe_pct']:.1f} %"),
    ]


def _diag_row(name: str, f: dict[str, Any] | None) -> str:
    if not f:
        return f"| {name} | – | – | – | – |"
    r = f.get("runs_reaching_explored") or {}
    c = (r.get("classification") or {}).get("0.5") or {}
    cnn = f["stopping"].get("cnn(theta=0.5)") or {}
    fe = "–" if c.get("fe_pct") is None else f"{c['fe_pct']:.1f} %"
    return (f"| {name} | {r.get('n_runs', '–')} of {f['n_runs']} | {_pct(c.get('accuracy'))} / {fe} | "
            f"{cnn.get('n_stop_first_map', '–')} of {cnn.get('n_runs', '–')} | "
            f"{_pct(cnn.get('area_missed_early_mean'))} ({cnn.get('n_early', '–')} runs) |")


def render_realbench_markdown(result: dict[str, Any]) -> str:
    """``report.md`` of the benchmark: per-source and per-set-up tables, the case set, Â monotonicity."""
    cfg = result["config"]
    specs = [s for s in _unique(("cnn", ONLINE_SETTING, HOLD_SETTING)) if s in cfg["criteria"]]
    labels = [parse_criterion_spec(s).label for s in specs]
    head = ["", "envs / runs / maps", "accuracy θ=0.5", "FE", "precision / recall", "err_A",
            *[f"`{s}`: saved / missed / early" for s in specs], "ideal saved",
            "Spearman Â~t", "batch view: acc. / FE"]

    def table(rows: list[list[str]]) -> str:
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        lines += ["| " + " | ".join(r) + " |" for r in rows]
        return "\n".join(lines)

    parts = [
        "# Real-building benchmark",
        "",
        f"Model: `{cfg['model'].get('source')}` ({cfg['model'].get('name')}). Real maps: `{cfg['realmaps']}`, "
        f"splits {cfg['splits']}, {len(cfg['selection']['maps'])} maps; {cfg['selection']['runs_per_env']} run(s) "
        f"per map and set-up, seed {cfg['selection']['seed']}, {cfg['selection']['protocol']} protocol "
        f"(snapshots every {cfg['snapshot_every_s']:g} s, idle snapshots kept); the batch view takes the "
        f"{cfg['batch_view_every_s']:g} s snapshots of the same runs.",
        "",
        "## Per source (all set-ups pooled)",
        "",
        table([_row(g, result["by_group"].get(g), labels) for g in result["groups"]]
              + [_row("**overall**", result["overall"], labels)]),
        "",
        "Diagnostics: runs that reach a map labelled explored (the others end with more than β unseen, "
        "every map not-explored), the classification on those runs only, and how `cnn` θ = 0.5 stops.",
        "",
        "| | runs reaching explored | accuracy / FE on them | `cnn` stops at the first map | area missed by its "
        "early stops |",
        "|---|---|---|---|---|",
        *[_diag_row(g, result["by_group"].get(g)) for g in result["groups"]],
        _diag_row("**overall**", result["overall"]),
        "",
        "## Per split (all set-ups pooled)",
        "",
        table([_row(f"{sp}: {g}", f, labels) for sp, d in result.get("by_split", {}).items()
               for g, f in [*d["by_group"].items(), ("**all**", d["overall"])]]),
        "",
        "## Per set-up (all sources)",
        "",
        table([_row(name, e.get("overall"), labels) for name, e in result["setups"].items()]),
        "",
        "Set-ups:",
        "",
    ]
    for name, e in result["setups"].items():
        s = e["setup"]
        b = e.get("build") or {}
        parts.append(f"* `{name}`: {s['description']} ({s['fov_deg']:g}°, {s['n_beams']} beams, "
                     f"{s['max_range_m']:g} m, {s['resolution_m']:g} m cells, `{s['strategy']}`); "
                     f"{b.get('n_runs', '–')} runs, {b.get('n_discarded', '–')} discarded and re-run, "
                     f"{b.get('n_rejected', '–')} rejected")
    cases = result["cases"]
    parts += ["", "## One whole room missing vs scattered corners (θ = 0.5)", "",
              "| | room missing → not-explored | corners → explored | complete map → explored |", "|---|---|---|---|"]

    def cell(d: dict[str, Any]) -> str:
        return "–" if not d["n"] else f"{_pct(d['fraction'])} ({d['n_right']} of {d['n']})"

    for g, f in list(cases["by_group"].items()) + [("**overall**", cases["overall"])]:
        parts.append(f"| {g} | {cell(f['room_missing_called_not_explored'])} | {cell(f['corners_called_explored'])} "
                     f"| {cell(f['base_called_explored'])} |")
    parts += ["", f"Skipped: {cases['skipped']}.", "", "## Â monotonicity", ""]
    rs = result["monotonicity"]["real_sequences"]
    if rs.get("note"):
        parts.append(rs["note"] + ".")
    for s in rs["sequences"]:
        parts.append(f"* `{s['path']}`: {s.get('n_maps', '–')} maps, Spearman {s.get('spearman', s.get('error'))}")
    if result["notes"]:
        parts += ["", "## Notes", ""] + [f"* {n}" for n in result["notes"]]
    t = result["timing_s"]
    parts += ["", f"Wall time {t['wall_s']:.0f} s (simulation workers' CPU {t['build_worker_cpu_s']:.0f} s).", ""]
    return "\n".join(parts)
