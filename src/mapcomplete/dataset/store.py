"""On-disk layout of a labelled data set of partial maps.

::

    DATA/
      metadata.json            every build parameter, versions, label rule, discarded runs
      manifest.csv             one row per snapshot (columns: MANIFEST_COLUMNS)
      runs/ENV/run_KKK.npz     one compressed file per exploration run

A run file holds ``cells`` [n_snapshots, rows, cols] (``uint8`` Cell values, all
snapshots cropped to the same window: the extent of the environment's map),
``origin`` (x, y, yaw of that window, m/rad), ``resolution_m``, per-snapshot
``times_s``, ``poses`` [n, 3], ``distance_m``, ``n_frontiers``, the labels
``area_fraction``, ``largest_cluster_m2``, ``explored``, and the run's ``seed``,
``T_s`` (baseline end) and ``t_bar_s`` (first explored snapshot, NaN if none).
Every file is written atomically (temporary file, then rename).
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import threading
import zipfile
from collections import OrderedDict
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mapcomplete._io import (
    NpzFrames,
    StreamedArray,
    atomic_save_npz,
    atomic_write_json,
    atomic_write_text,
    npz_member_nbytes,
)
from mapcomplete.errors import DatasetError
from mapcomplete.grid import OccupancyGrid, Pose2D, as_cells

__all__ = [
    "EXPLORED",
    "NOT_EXPLORED",
    "MANIFEST_COLUMNS",
    "EAGER_READ_MAX_BYTES",
    "RunRecord",
    "ManifestRow",
    "write_run",
    "read_run",
    "RunSummary",
    "read_run_summary",
    "run_path",
    "manifest_rows",
    "write_manifest",
    "read_manifest",
    "write_metadata",
    "read_metadata",
    "DatasetStore",
]

EXPLORED = "explored"
NOT_EXPLORED = "not-explored"
RUN_FORMAT_VERSION = 1

#: A run file whose cells decompress to more than this many bytes is read one snapshot at a time
#: (:class:`~mapcomplete._io.NpzFrames`) instead of whole: the infinite-corridor SLAM map explored
#: with a 5 m lidar is 722 maps of 4,473 x 4,965 cells, 16 GB whole.
EAGER_READ_MAX_BYTES = 1 << 30


@dataclass
class RunRecord:
    """All snapshots of one exploration run, with their labels."""

    env: str
    run: int
    seed: int
    resolution_m: float
    origin: Pose2D
    #: [n, rows, cols]; a :class:`~mapcomplete._io.StreamedArray` is written snapshot by snapshot
    #: (the data set build: a large building's run never holds the stack whole); a run file whose
    #: cells are larger than :data:`EAGER_READ_MAX_BYTES` is read as a
    #: :class:`~mapcomplete._io.NpzFrames` (one snapshot decompressed at a time)
    cells: NDArray[np.uint8] | StreamedArray | NpzFrames
    times_s: NDArray[np.float64]
    poses: NDArray[np.float64]  # [n, 3] x, y, yaw
    distance_m: NDArray[np.float64]
    n_frontiers: NDArray[np.int64]
    area_fraction: NDArray[np.float64]
    largest_cluster_m2: NDArray[np.float64]
    explored: NDArray[np.bool_]
    T_s: float
    t_bar_s: float  # NaN when no snapshot is explored
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        shape = (self.cells.shape if isinstance(self.cells, (StreamedArray, NpzFrames))
                 else np.asarray(self.cells).shape)
        if len(shape) != 3:
            raise DatasetError(f"run {self.env}/{self.run}: cells must be [n, rows, cols], got shape {shape}")
        n = shape[0]
        for name in ("times_s", "distance_m", "n_frontiers", "area_fraction", "largest_cluster_m2", "explored"):
            if np.asarray(getattr(self, name)).shape != (n,):
                raise DatasetError(f"run {self.env}/{self.run}: {name} must have {n} values")
        if np.asarray(self.poses).shape != (n, 3):
            raise DatasetError(f"run {self.env}/{self.run}: poses must be [{n}, 3]")

    @property
    def n_snapshots(self) -> int:
        return int(self.cells.shape[0])

    def grid(self, index: int) -> OccupancyGrid:
        """Snapshot ``index`` as an :class:`OccupancyGrid` (in the run's crop window)."""
        if isinstance(self.cells, StreamedArray):
            raise DatasetError(f"run {self.env}/{self.run}: a streamed record's snapshots are only written")
        return OccupancyGrid(self.cells[index], self.resolution_m, self.origin)


@dataclass(frozen=True)
class ManifestRow:
    """One snapshot of the data set, as a row of ``manifest.csv``."""

    env: str
    run: int
    seed: int
    snapshot: int
    t_s: float
    area_fraction: float
    largest_cluster_m2: float
    explored: bool
    label: str
    T_s: float
    t_bar_s: float
    split: str
    file: str  # relative to the data set root
    resolution_m: float


MANIFEST_COLUMNS = tuple(f.name for f in fields(ManifestRow))


def run_path(env: str, run: int) -> str:
    """Relative path of a run file inside a data set."""
    return f"runs/{env}/run_{run:03d}.npz"


def write_run(data_dir: str | os.PathLike[str], record: RunRecord) -> Path:
    """Write ``record`` atomically to its place under ``data_dir``; returns the path."""
    target = Path(data_dir) / run_path(record.env, record.run)
    cells = record.cells
    if isinstance(cells, NpzFrames):  # a large run read frame by frame is written the same way
        frames = cells
        cells = StreamedArray(frames.shape, frames.dtype, lambda: (frames[i] for i in range(len(frames))))
    atomic_save_npz(
        target,
        format_version=np.int64(RUN_FORMAT_VERSION),
        env=np.array(record.env),
        run=np.int64(record.run),
        seed=np.int64(record.seed),
        resolution_m=np.float64(record.resolution_m),
        origin=np.array(record.origin.as_tuple(), np.float64),
        cells=cells if isinstance(cells, StreamedArray) else np.ascontiguousarray(cells, np.uint8),
        times_s=np.asarray(record.times_s, np.float64),
        poses=np.asarray(record.poses, np.float64),
        distance_m=np.asarray(record.distance_m, np.float64),
        n_frontiers=np.asarray(record.n_frontiers, np.int64),
        area_fraction=np.asarray(record.area_fraction, np.float64),
        largest_cluster_m2=np.asarray(record.largest_cluster_m2, np.float64),
        explored=np.asarray(record.explored, np.bool_),
        T_s=np.float64(record.T_s),
        t_bar_s=np.float64(record.t_bar_s),
        extra=np.array(json.dumps(record.extra, sort_keys=True, default=str)),
    )
    return target


def read_run(path: str | os.PathLike[str], *, max_eager_bytes: int | None = None) -> RunRecord:
    """Read a run file written by :func:`write_run`.

    Cells of at most ``max_eager_bytes`` (decompressed; default :data:`EAGER_READ_MAX_BYTES`) are
    read whole, as an array; larger ones as a :class:`~mapcomplete._io.NpzFrames`, which
    decompresses one snapshot per index (fast in time order, slow backward): the memory such a
    run takes stays that of one snapshot."""
    p = Path(path)
    try:
        limit = EAGER_READ_MAX_BYTES if max_eager_bytes is None else int(max_eager_bytes)
        lazy = p.exists() and npz_member_nbytes(p, "cells") > limit
        with np.load(p, allow_pickle=False) as d:
            cells = NpzFrames(p, "cells") if lazy else d["cells"]
            rec = RunRecord(
                env=str(d["env"]),
                run=int(d["run"]),
                seed=int(d["seed"]),
                resolution_m=float(d["resolution_m"]),
                origin=Pose2D(*(float(v) for v in d["origin"])),
                cells=cells,
                times_s=d["times_s"],
                poses=d["poses"],
                distance_m=d["distance_m"],
                n_frontiers=d["n_frontiers"],
                area_fraction=d["area_fraction"],
                largest_cluster_m2=d["largest_cluster_m2"],
                explored=d["explored"],
                T_s=float(d["T_s"]),
                t_bar_s=float(d["t_bar_s"]),
                extra=json.loads(str(d["extra"])),
            )
    except FileNotFoundError:
        raise DatasetError(f"{p}: run file not found") from None
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError) as exc:
        raise DatasetError(f"{p}: cannot read run file: {exc}") from None
    if cells.shape[0] and cells.shape[1] * cells.shape[2]:
        as_cells(cells[0], name=f"{p}: cells")
    return rec


@dataclass(frozen=True)
class RunSummary:
    """The labels and scalars of a run file, without its snapshots' cells (fast to read)."""

    env: str
    run: int
    seed: int
    resolution_m: float
    times_s: NDArray[np.float64]
    area_fraction: NDArray[np.float64]
    largest_cluster_m2: NDArray[np.float64]
    explored: NDArray[np.bool_]
    T_s: float
    t_bar_s: float
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def n_snapshots(self) -> int:
        return int(np.asarray(self.times_s).shape[0])


def read_run_summary(path: str | os.PathLike[str]) -> RunSummary:
    """Read the labels of a run file written by :func:`write_run` (the cells are not decompressed)."""
    p = Path(path)
    try:
        with np.load(p, allow_pickle=False) as d:
            rec = RunSummary(
                env=str(d["env"]),
                run=int(d["run"]),
                seed=int(d["seed"]),
                resolution_m=float(d["resolution_m"]),
                times_s=d["times_s"],
                area_fraction=d["area_fraction"],
                largest_cluster_m2=d["largest_cluster_m2"],
                explored=d["explored"],
                T_s=float(d["T_s"]),
                t_bar_s=float(d["t_bar_s"]),
                extra=json.loads(str(d["extra"])),
            )
    except FileNotFoundError:
        raise DatasetError(f"{p}: run file not found") from None
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError) as exc:
        raise DatasetError(f"{p}: cannot read run file: {exc}") from None
    n = rec.n_snapshots
    for name in ("area_fraction", "largest_cluster_m2", "explored"):
        if np.asarray(getattr(rec, name)).shape != (n,):
            raise DatasetError(f"{p}: {name} must have {n} values")
    return rec


def manifest_rows(record: RunRecord | RunSummary, *, split: str) -> list[ManifestRow]:
    """The manifest rows of every snapshot of ``record``."""
    rel = run_path(record.env, record.run)
    return [
        ManifestRow(
            env=record.env,
            run=record.run,
            seed=record.seed,
            snapshot=i,
            t_s=float(record.times_s[i]),
            area_fraction=float(record.area_fraction[i]),
            largest_cluster_m2=float(record.largest_cluster_m2[i]),
            explored=bool(record.explored[i]),
            label=EXPLORED if record.explored[i] else NOT_EXPLORED,
            T_s=float(record.T_s),
            t_bar_s=float(record.t_bar_s),
            split=split,
            file=rel,
            resolution_m=float(record.resolution_m),
        )
        for i in range(record.n_snapshots)
    ]


def _fmt(v: Any) -> str:
    if isinstance(v, bool):
        return "1" if v else "0"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else repr(v)
    return str(v)


def write_manifest(data_dir: str | os.PathLike[str], rows: Iterable[ManifestRow]) -> Path:
    """Write ``manifest.csv`` atomically, rows sorted by (env, run, snapshot)."""
    ordered = sorted(rows, key=lambda r: (r.env, r.run, r.snapshot))
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(MANIFEST_COLUMNS)
    for r in ordered:
        w.writerow([_fmt(v) for v in asdict(r).values()])
    target = Path(data_dir) / "manifest.csv"
    atomic_write_text(target, buf.getvalue())
    return target


_CASTS: dict[str, Any] = {
    "env": str,
    "run": int,
    "seed": int,
    "snapshot": int,
    "t_s": float,
    "area_fraction": float,
    "largest_cluster_m2": float,
    "explored": lambda s: s == "1",
    "label": str,
    "T_s": float,
    "t_bar_s": float,
    "split": str,
    "file": str,
    "resolution_m": float,
}


def read_manifest(data_dir: str | os.PathLike[str]) -> list[ManifestRow]:
    """Read ``manifest.csv`` of a data set."""
    path = Path(data_dir) / "manifest.csv"
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            reader = csv.DictReader(fh)
            if reader.fieldnames is None or tuple(reader.fieldnames) != MANIFEST_COLUMNS:
                raise DatasetError(f"{path}: expected columns {', '.join(MANIFEST_COLUMNS)}, got {reader.fieldnames}")
            out = []
            for lineno, raw in enumerate(reader, start=2):
                try:
                    out.append(ManifestRow(**{k: _CASTS[k](raw[k]) for k in MANIFEST_COLUMNS}))
                except (TypeError, ValueError) as exc:
                    raise DatasetError(f"{path}:{lineno}: bad value: {exc}") from None
            return out
    except FileNotFoundError:
        raise DatasetError(f"{path}: not found; is {data_dir} a data set built by 'mapcomplete dataset build'?") from None
    except OSError as exc:
        raise DatasetError(f"{path}: cannot read: {exc}") from None


def write_metadata(data_dir: str | os.PathLike[str], metadata: dict[str, Any]) -> Path:
    target = Path(data_dir) / "metadata.json"
    atomic_write_json(target, metadata)
    return target


def read_metadata(data_dir: str | os.PathLike[str]) -> dict[str, Any]:
    path = Path(data_dir) / "metadata.json"
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise DatasetError(f"{path}: not found; is {data_dir} a data set?") from None
    except (OSError, ValueError) as exc:
        raise DatasetError(f"{path}: cannot read: {exc}") from None
    if not isinstance(data, dict):
        raise DatasetError(f"{path}: expected a JSON object")
    return data


class DatasetStore:
    """Read access to a data set directory; thread-safe, with a small cache of run files.

    The cache holds at most ``cache_runs`` decompressed runs and about ``cache_bytes`` of
    cells (always at least the latest run).
    """

    def __init__(
        self, path: str | os.PathLike[str], *, cache_runs: int = 64, cache_bytes: int = 1 << 30
    ) -> None:
        self.path = Path(path)
        if not self.path.is_dir():
            raise DatasetError(f"{self.path}: data set directory not found")
        self.metadata = read_metadata(self.path)
        self._rows = read_manifest(self.path)
        self._cache: OrderedDict[str, RunRecord] = OrderedDict()
        self._cache_size = cache_runs
        self._cache_bytes = cache_bytes  # a large building's run decompresses to hundreds of MB
        self._lock = threading.Lock()

    def rows(self, split: str | Sequence[str] | None = None) -> list[ManifestRow]:
        """Manifest rows, optionally only those of one split (or several)."""
        if split is None:
            return list(self._rows)
        wanted = {split} if isinstance(split, str) else set(split)
        return [r for r in self._rows if r.split in wanted]

    def snapshots_by_file(self, split: str | Sequence[str] | None = None) -> dict[str, list[int]]:
        """The snapshot indices of ``split``'s rows, per run file, runs in (env, run) order and
        snapshots in time order: how the readers walk a data set one run file at a time."""
        groups: dict[str, list[int]] = {}
        for r in sorted(self.rows(split), key=lambda r: (r.env, r.run, r.snapshot)):
            groups.setdefault(r.file, []).append(r.snapshot)
        return groups

    def splits(self) -> list[str]:
        return sorted({r.split for r in self._rows})

    def run(self, file: str) -> RunRecord:
        with self._lock:
            rec = self._cache.get(file)
            if rec is not None:
                self._cache.move_to_end(file)
                return rec
        rec = read_run(self.path / file)
        with self._lock:
            self._cache[file] = rec
            while len(self._cache) > 1 and (
                len(self._cache) > self._cache_size
                or sum(r.cells.nbytes for r in self._cache.values()) > self._cache_bytes
            ):
                self._cache.popitem(last=False)
        return rec

    def load_grid(self, row: ManifestRow) -> OccupancyGrid:
        """The partial map of one manifest row."""
        rec = self.run(row.file)
        if not 0 <= row.snapshot < rec.n_snapshots:
            raise DatasetError(f"{self.path / row.file}: no snapshot {row.snapshot}")
        return rec.grid(row.snapshot)

    def __len__(self) -> int:
        return len(self._rows)
