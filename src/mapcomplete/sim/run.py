"""Whole exploration runs: snapshots, the reference end times, and their files.

:func:`run_exploration` drives an :class:`~mapcomplete.sim.explorer.ExplorationSim`
until no reachable frontier is left (``T_frontiers_s``) or the time budget is spent,
taking a :class:`Snapshot` at t = 0, every ``snapshot_every_s`` and at the end. An
``observer`` sees every snapshot as it is taken and stops the run by returning True
(this is how online stopping criteria watch a run).

The baseline end time ``T_baseline_s`` (the reference's stopping rule) is computed
on an internal history of the map every ``config.baseline.check_every_s``,
independently of the snapshots; see :class:`~mapcomplete.sim.config.BaselineConfig`.

Files written by :func:`save_run` into ``RUN_DIR``::

    snapshots.npz   cells [n, rows, cols] uint8 (cropped to the known extent of the
                    environment's map), crop (row0, col0), shape (full rows, cols),
                    resolution_m, origin (x, y, yaw of the full map), times_s, poses [n, 3],
                    distance_m, n_frontiers, area_fraction, trajectory [N, 3] (x_m, y_m, t_s)
    summary.json    seed, sim_time_s, wall_time_s, distance_m, final_area_fraction,
                    snapshots, T_frontiers_s, T_baseline_s, baseline, config, ...
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import time
import zipfile
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mapcomplete._io import StreamedArray, atomic_save_npz, atomic_write_json
from mapcomplete._validation import check_int_at_least
from mapcomplete._version import __version__
from mapcomplete.envs import Environment
from mapcomplete.errors import SimulationError
from mapcomplete.grid import Cell, Pose2D, as_cells
from mapcomplete.sim.changelog import log_entry_cell, log_entry_old
from mapcomplete.sim.config import SIM_VERSION, BaselineConfig, SimConfig
from mapcomplete.sim.explorer import ExplorationSim
from mapcomplete.sim.kernels.mapdiff import boxed_difference_counts, image_difference_counts
from mapcomplete.sim.snapshot import PackedCells, Snapshot
from mapcomplete.sim.strategies import Strategy

__all__ = [
    "Snapshot",
    "ExplorationRun",
    "run_exploration",
    "save_run",
    "load_run",
    "map_difference_norm",
    "BaselineTracker",
    "logged_difference_counts",
    "RUN_FORMAT_VERSION",
]

RUN_FORMAT_VERSION = 1


@dataclass(eq=False)
class ExplorationRun:
    """Snapshots, the trajectory ``[N, 3]`` (x_m, y_m, t_s, one row per step) and a summary."""

    snapshots: list[Snapshot]
    trajectory: NDArray[np.float64]
    summary: dict[str, Any] = field(default_factory=dict)

    @property
    def seed(self) -> int:
        return int(self.summary["seed"])

    @property
    def times_s(self) -> NDArray[np.float64]:
        return np.array([s.time_s for s in self.snapshots], np.float64)


def map_difference_norm(a: NDArray[np.uint8], b: NDArray[np.uint8], *, resolution_m: float,
                        norm: str = "l2") -> float:
    """Norm of the difference of the model images (0/0.5/1) of two cell arrays of one shape.

    ``"l2"``: ``resolution_m * ||diff||_2`` (metres); ``"l1"``: ``resolution_m² * ||diff||_1`` (m²).
    """
    if a.shape != b.shape:
        raise SimulationError(f"map_difference_norm: shapes differ, {a.shape} vs {b.shape}")
    n_half, n_full = image_difference_counts(np.ascontiguousarray(a, np.uint8), np.ascontiguousarray(b, np.uint8))
    return _norm_from_counts(int(n_half), int(n_full), resolution_m=resolution_m, norm=norm)


def logged_difference_counts(cells: NDArray[np.uint8], log: NDArray[np.int64]) -> tuple[int, int]:
    """``(n_half, n_full)`` of :func:`image_difference_counts` between ``cells`` and the map it was
    before the changes ``log`` (change-log entries in the order they happened, the last one
    leading to ``cells``): a changed cell's old state is that of its first entry."""
    if log.shape[0] == 0:
        return 0, 0
    idx = log_entry_cell(log)
    order = np.argsort(idx, kind="stable")
    first = order[np.concatenate(([True], idx[order][1:] != idx[order][:-1]))]
    old = log_entry_old(log[first]).astype(np.uint8)
    new = cells.reshape(-1)[idx[first]]
    differ = old != new
    full = differ & (old != int(Cell.UNKNOWN)) & (new != int(Cell.UNKNOWN))
    return int(differ.sum() - full.sum()), int(full.sum())


def _norm_from_counts(n_half: int, n_full: int, *, resolution_m: float, norm: str) -> float:
    if norm == "l2":
        return float(resolution_m * math.sqrt(0.25 * n_half + n_full))
    if norm == "l1":
        return float(resolution_m * resolution_m * (0.5 * n_half + n_full))
    raise SimulationError(f"map_difference_norm: norm must be 'l1' or 'l2', got {norm!r}")


#: (row0, row1, col0, col1), half-open
Box = tuple[int, int, int, int]


class BaselineTracker:
    """The reference's baseline: the map now vs. ``window_s`` ago, checked every ``check_every_s``.

    :meth:`record` is called with the cells at check times ``k * check_every_s``;
    it keeps only the window of history the rule needs. ``fired_s`` is the first
    check time ``t >= window_s`` with a difference below the threshold.
    """

    def __init__(self, config: BaselineConfig, *, resolution_m: float, change_log: bool = False) -> None:
        self.config = config
        self.resolution_m = resolution_m
        self._lag = int(round(config.window_s / config.check_every_s))
        #: with ``change_log`` every :meth:`record` passes the cell changes since the previous one
        #: (:meth:`ExplorationSim.take_changes`) and no copy of the map is kept: the map of a
        #: window ago is the current one with those changes undone (the same decisions; packing
        #: the known box every check was most of the rule's cost in a large building)
        self.change_log = bool(change_log)
        # (box, cells inside the box packed two bits a cell or None, known cells or None, the
        # changes since the previous record or None): cells outside the box are UNKNOWN (21 maps
        # of a 13,700 m2 building: 36 MiB packed, 145 MiB as bytes)
        self._history: deque[tuple[Box, PackedCells | None, int | None, NDArray[np.int64] | None]] = \
            deque(maxlen=self._lag + 1)
        self.next_check_s = 0.0
        self.fired_s: float | None = None
        #: (check time, norm) of every comparison made
        self.norms: list[tuple[float, float]] = []
        #: comparisons skipped because the newly known cells alone kept the norm above the threshold
        self.skipped_checks = 0

    def record(self, t_s: float, cells: NDArray[np.uint8], *, known_box: Box | None = None,
               n_known: int | None = None, changes: NDArray[np.int64] | None = None) -> bool:
        """Record the map at check time ``t_s``; returns True when the baseline fires now.

        ``known_box`` (row0, row1, col0, col1), if given, promises that every cell outside
        it is UNKNOWN: only the box is stored and compared (the same result, less work).
        ``n_known``, if given, is the number of known cells of ``cells``. A known cell never
        becomes unknown again (the simulator's maps), so the cells that differ by half a grey
        level between two maps are exactly the newly known ones: when their number alone puts
        the norm at or above the threshold the rule cannot fire, and the cell-by-cell
        comparison is skipped (the same decisions, less work). ``changes`` (required with
        ``change_log``, refused without): the change-log entries of ``cells`` since the previous
        record, in order (:meth:`~mapcomplete.sim.explorer.ExplorationSim.take_changes`).
        """
        rows, cols = cells.shape
        box = (0, rows, 0, cols) if known_box is None else tuple(int(v) for v in known_box)
        if len(box) != 4 or not (0 <= box[0] <= box[1] <= rows and 0 <= box[2] <= box[3] <= cols):
            raise SimulationError(f"known_box: expected (row0, row1, col0, col1) inside {cells.shape}, "
                                  f"got {known_box!r}")
        r0, r1, c0, c1 = box
        known = None if n_known is None else int(n_known)
        if (changes is None) == self.change_log:
            raise SimulationError("BaselineTracker.record: pass changes exactly when the tracker keeps a change log")
        if changes is None:
            self._history.append(((r0, r1, c0, c1), PackedCells(cells, (r0, r1, c0, c1)), known, None))
        else:
            log = np.asarray(changes)
            if log.ndim != 1 or log.dtype != np.int64:
                raise SimulationError(f"changes: expected a 1-D int64 array, got shape {log.shape} dtype {log.dtype}")
            self._history.append(((r0, r1, c0, c1), None, known, log))
        self.next_check_s = t_s + self.config.check_every_s
        if len(self._history) <= self._lag or self.fired_s is not None:
            return False
        known_a = self._history[-1][2]
        (rb, rb1, cb, cb1), packed_b, known_b, _ = self._history[0]
        if known_a is not None and known_b is not None:
            lower = _norm_from_counts(known_a - known_b, 0, resolution_m=self.resolution_m, norm=self.config.norm)
            if lower >= self.config.threshold:
                self.skipped_checks += 1
                return False
        if packed_b is None:
            logs = [h[3] for h in list(self._history)[1:] if h[3] is not None]
            n_half, n_full = logged_difference_counts(cells, np.concatenate(logs) if logs else np.zeros(0, np.int64))
        else:
            # the newest map is ``cells`` itself; only the old one is unpacked
            a = np.ascontiguousarray(cells[r0:r1, c0:c1], np.uint8)
            b = packed_b.window(rb, rb1, cb, cb1)
            n_half, n_full = boxed_difference_counts(a, r0, c0, b, rb, cb)
        value = _norm_from_counts(int(n_half), int(n_full), resolution_m=self.resolution_m, norm=self.config.norm)
        self.norms.append((t_s, value))
        if value < self.config.threshold:
            self.fired_s = t_s
            return True
        return False

    def finish_idle(self, t_end_s: float, cells: NDArray[np.uint8], *, known_box: Box | None = None,
                    changes: NDArray[np.int64] | None = None) -> float:
        """Baseline time if the robot stays idle from ``t_end_s`` with the map ``cells``
        (``changes``: those since the latest record, with ``change_log``)."""
        t = max(self.next_check_s, 0.0)
        none = np.zeros(0, np.int64) if self.change_log else None
        # after lag + 1 records of the same map the difference is zero, so this ends
        for _ in range(self._lag + 2):
            if self.fired_s is not None or self.record(t, cells, known_box=known_box, changes=changes):
                break
            t = self.next_check_s
            changes = none
        if self.fired_s is None:  # cannot happen: an unchanged map gives a zero difference
            raise SimulationError("baseline did not fire on an unchanging map (internal error)")
        return self.fired_s


def run_exploration(
    env: Environment,
    config: SimConfig | None = None,
    *,
    seed: int,
    snapshot_every_s: float = 600.0,
    strategy: str | Strategy = "nearest",
    strategy_kwargs: dict[str, Any] | None = None,
    observer: Callable[[Snapshot], bool | None] | None = None,
    progress: Callable[[float], None] | None = None,
    stop_at_baseline: bool = False,
) -> ExplorationRun:
    """Explore ``env`` until no reachable frontier is left, the budget is spent, or ``observer`` says stop.

    With ``stop_at_baseline`` the run also ends at the step where the baseline rule fires
    (``end_reason`` ``"baseline"``; the last snapshot is the map the rule fired on): what a
    data set build needs, since nothing after ``T_baseline_s`` is kept. The run up to there
    is the same as without it; ``T_frontiers_s`` is then None unless exploration ended first.

    Snapshots are taken at the first step at or after t = 0, ``snapshot_every_s``,
    2 ``snapshot_every_s``, ... and at the final state. ``progress(time_s)`` is called
    after every step (for progress bars). ``T_baseline_s`` in the summary is the time
    the baseline rule fires; if exploration ends first, the map stays fixed and it is
    the time the rule would fire with the robot idle. It is None only when the run was
    stopped by the observer or the budget before the rule fired.
    """
    if isinstance(snapshot_every_s, bool) or not isinstance(snapshot_every_s, (int, float)) \
            or not (snapshot_every_s > 0 and math.isfinite(snapshot_every_s)):
        raise SimulationError(f"snapshot_every_s: expected a positive number of seconds, got {snapshot_every_s!r}")
    seed = check_int_at_least("seed", seed, 0, exc=SimulationError)
    wall0 = time.perf_counter()
    sim = ExplorationSim(env, config, strategy=strategy, strategy_kwargs=strategy_kwargs)
    cfg = sim.config
    sim.reset(seed=int(seed))
    sim.start_change_log()
    baseline = BaselineTracker(cfg.baseline, resolution_m=env.grid.resolution_m, change_log=True)
    snapshots: list[Snapshot] = []
    traj: list[tuple[float, float, float]] = []

    origin = env.grid.origin
    res = env.grid.resolution_m

    def take() -> bool:
        # the known box only, two bits a cell: a run of a large building keeps hundreds of these
        snap = Snapshot.from_packed(time_s=sim.time_s, cells=sim.packed_cells(), resolution_m=res, origin=origin,
                                    pose=sim.pose, distance_m=sim.distance_m, n_frontiers=sim.n_frontiers,
                                    area_fraction=sim.area_fraction)
        snapshots.append(snap)
        return bool(observer(snap)) if observer is not None else False

    def track() -> None:
        x, y = sim._world_xy()  # the x, y of sim.pose
        traj.append((x, y, sim.time_s))
        while sim.time_s >= baseline.next_check_s and not sim.terminated:
            baseline.record(baseline.next_check_s, sim.cells, known_box=sim.known_box(), n_known=sim.n_known,
                            changes=sim.take_changes())

    track()
    stopped_by_observer = take()
    next_snap = float(snapshot_every_s)
    truncated = False
    while not stopped_by_observer and not sim.terminated:
        sim.advance()
        track()
        if progress is not None:
            progress(sim.time_s)
        if stop_at_baseline and baseline.fired_s is not None:
            break
        truncated = sim.time_s >= cfg.max_time_s and not sim.terminated
        if sim.time_s >= next_snap and not (sim.terminated or truncated):
            while next_snap <= sim.time_s:
                next_snap += float(snapshot_every_s)
            stopped_by_observer = take()
        if truncated:
            break
    if not stopped_by_observer:
        last = snapshots[-1]
        if last.time_s != sim.time_s or last.distance_m != sim.distance_m:
            stopped_by_observer = take()
    t_end = sim.time_s
    t_frontiers = t_end if sim.terminated else None
    if baseline.fired_s is None and sim.terminated:
        t_baseline: float | None = baseline.finish_idle(t_end, sim.cells, known_box=sim.known_box(),
                                                        changes=sim.take_changes())
    else:
        t_baseline = baseline.fired_s
    wall = time.perf_counter() - wall0
    at_baseline = stop_at_baseline and baseline.fired_s is not None and not sim.terminated and not stopped_by_observer
    end_reason = ("no_frontiers" if sim.terminated else "baseline" if at_baseline
                  else "time_budget" if truncated else "observer")
    summary: dict[str, Any] = {
        "format_version": RUN_FORMAT_VERSION,
        "mapcomplete_version": __version__,
        "simulator_version": SIM_VERSION,
        "env": env.name,
        "seed": int(seed),
        "strategy": sim.strategy_name,
        "strategy_kwargs": {k: v for k, v in (strategy_kwargs or {}).items() if not callable(v)},
        "end_reason": end_reason,
        "sim_time_s": t_end,
        "wall_time_s": wall,
        "speedup": t_end / wall if wall > 0 else None,
        "distance_m": sim.distance_m,
        "final_area_fraction": sim.area_fraction,
        "snapshots": len(snapshots),
        "snapshot_every_s": float(snapshot_every_s),
        "T_frontiers_s": t_frontiers,
        "T_baseline_s": t_baseline,
        "baseline": dataclasses.asdict(cfg.baseline) | {"norm_units": "m" if cfg.baseline.norm == "l2" else "m2"},
        "free_area_m2": env.free_area_m2,
        "counters": sim.counters,
        "time_budget": sim.time_budget,
        "scan_wall_s": sim.timing["scan_s"],
        "replan_wall_s": sim.timing["replan_s"],
        "frontier_wall_s": sim.timing["frontier_s"],
        "config": cfg.to_dict(),
    }
    return ExplorationRun(snapshots=snapshots, trajectory=np.array(traj, np.float64).reshape(-1, 3),
                          summary=summary)


# ---------------------------------------------------------------------- files
def _crop_box(snap: Snapshot) -> tuple[int, int, int, int]:
    box = snap.known_box
    if box is None:
        rows, cols = snap.shape
        return (0, rows, 0, cols)
    return box


def save_run(run: ExplorationRun, out_dir: str | os.PathLike[str], *, env: Environment | None = None) -> Path:
    """Write ``snapshots.npz`` and ``summary.json`` into ``out_dir`` (atomically); returns the folder.

    Snapshots are cropped to the known extent of ``env.grid`` when ``env`` is given,
    else to the union of the snapshots' known extents. They are written one at a time
    (the stack of cropped maps is never held in memory).
    """
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise SimulationError(f"{out}: exists and is not a directory")
    if not run.snapshots:
        raise SimulationError("save_run: the run has no snapshot")
    first = run.snapshots[0]
    if env is not None:
        box = env.grid.known_bbox()
        r0, r1, c0, c1 = (0, env.grid.height, 0, env.grid.width) if box is None else box
    else:
        boxes = np.array([_crop_box(s) for s in run.snapshots])
        r0, r1 = int(boxes[:, 0].min()), int(boxes[:, 1].max())
        c0, c1 = int(boxes[:, 2].min()), int(boxes[:, 3].max())
    snaps = list(run.snapshots)

    def frames() -> Iterator[NDArray[np.uint8]]:
        buf = np.empty((r1 - r0, c1 - c0), np.uint8)
        for s in snaps:
            yield s.cells_window(r0, r1, c0, c1, out=buf)

    out.mkdir(parents=True, exist_ok=True)
    atomic_save_npz(
        out / "snapshots.npz",
        format_version=np.int64(RUN_FORMAT_VERSION),
        cells=StreamedArray((len(snaps), r1 - r0, c1 - c0), np.uint8, frames, run_length=True),
        crop=np.array([r0, c0], np.int64),
        shape=np.array(first.shape, np.int64),
        resolution_m=np.float64(first.resolution_m),
        origin=np.array(first.origin.as_tuple(), np.float64),
        times_s=run.times_s,
        poses=np.array([s.pose.as_tuple() for s in run.snapshots], np.float64).reshape(-1, 3),
        distance_m=np.array([s.distance_m for s in run.snapshots], np.float64),
        n_frontiers=np.array([s.n_frontiers for s in run.snapshots], np.int64),
        area_fraction=np.array([s.area_fraction for s in run.snapshots], np.float64),
        trajectory=np.asarray(run.trajectory, np.float64).reshape(-1, 3),
    )
    atomic_write_json(out / "summary.json", run.summary)
    return out


def load_run(run_dir: str | os.PathLike[str]) -> ExplorationRun:
    """Read a run written by :func:`save_run` (snapshots back in the full map frame)."""
    d = Path(run_dir)
    npz, js = d / "snapshots.npz", d / "summary.json"
    try:
        summary = json.loads(js.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise SimulationError(f"{js}: run summary not found") from None
    except (OSError, ValueError) as exc:
        raise SimulationError(f"{js}: cannot read run summary: {exc}") from None
    try:
        with np.load(npz, allow_pickle=False) as z:
            cells = z["cells"]
            r0, c0 = (int(v) for v in z["crop"])
            rows, cols = (int(v) for v in z["shape"])
            res = float(z["resolution_m"])
            origin = Pose2D(*(float(v) for v in z["origin"]))
            times, poses = z["times_s"], z["poses"]
            dist, nf, af = z["distance_m"], z["n_frontiers"], z["area_fraction"]
            traj = z["trajectory"]
    except FileNotFoundError:
        raise SimulationError(f"{npz}: snapshot file not found") from None
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError) as exc:
        raise SimulationError(f"{npz}: cannot read snapshots: {exc}") from None
    if cells.ndim != 3 or r0 + cells.shape[1] > rows or c0 + cells.shape[2] > cols:
        raise SimulationError(f"{npz}: cells of shape {cells.shape} do not fit the map shape {(rows, cols)}")
    snaps = []
    for i in range(cells.shape[0]):
        packed = PackedCells.from_part(as_cells(cells[i], name=f"{npz}: cells[{i}]"), r0, c0, (rows, cols))
        snaps.append(Snapshot.from_packed(time_s=float(times[i]), cells=packed, resolution_m=res, origin=origin,
                                          pose=Pose2D(*(float(v) for v in poses[i])), distance_m=float(dist[i]),
                                          n_frontiers=int(nf[i]), area_fraction=float(af[i])))
    return ExplorationRun(snapshots=snaps, trajectory=np.asarray(traj, np.float64), summary=summary)
