"""Inference for robots: load a model once, then estimate each partial map's completeness.

>>> est = CompletenessEstimator.load()                 # the shipped default model
>>> pred = est.predict(grid)                            # an OccupancyGrid
>>> pred.p_explored, pred.explored, pred.area_fraction, pred.latency_ms

Backends: ``"onnx"`` (onnxruntime on the CPU, the fast path), ``"torch"`` (PyTorch, from
``model.pt``), ``"auto"`` (ONNX when a ``model.onnx`` is there, else PyTorch). The estimator is
thread-safe: the onnxruntime session serves concurrent calls, the PyTorch path runs under a
lock. ``latency_ms`` covers preprocessing and the network.

A map whose known area (free + occupied) is below ``min_known_m2`` (default
:data:`DEFAULT_MIN_KNOWN_M2` = 5 m²) is too small to judge: the model would see one scan's
worth of cells blown up to the whole image, and a 1 × 1 free map comes out "explored" with
p = 1.0. Its prediction is flagged ``judgeable=False`` and ``explored=False`` (the network
still runs; ``p_explored`` and ``area_fraction`` are its raw answers, not to be acted on), so
no stopping criterion stops on it.
When a ``calibration.json`` lies beside the model (``mapcomplete calibrate``,
:mod:`mapcomplete.model.calibration`), :meth:`CompletenessEstimator.load` reads it and every
prediction also carries ``p_calibrated`` (the calibrated probability of *explored*;
``p_explored`` and ``explored`` stay the network's own, so θ keeps its meaning); with an
area head, ``area_fraction`` is the regressor's Â through the calibration's area map when it has
one (a ``mapcomplete-calibration/2`` file; ``area_fraction_raw`` keeps the network's value), and
how much is left: ``estimated_total_free_m2`` = known free area / Â,
``remaining_free_m2`` and its interval from the validation error of Â
(:mod:`mapcomplete.model.remaining`). Without a calibration file ``p_calibrated`` is ``None``
and the remaining area has no interval.
"""

from __future__ import annotations

import logging
import math
import os
import threading
import time
import weakref
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mapcomplete._validation import check_fraction, check_int_at_least
from mapcomplete.errors import GridError, ModelError
from mapcomplete.grid import Cell, OccupancyGrid, as_cells
from mapcomplete.grid.image import RESIZE_RULES, map_to_model_image
from mapcomplete.grid.stats import STATS_INPUTS, side_input
from mapcomplete.model.calibration import (
    Calibration,
    calibration_path_for,
    fingerprint_mismatch,
    load_calibration,
)
from mapcomplete.model.files import require_train_extra
from mapcomplete.model.remaining import estimate_remaining, known_free_m2

__all__ = [
    "DEFAULT_MODEL_DIR",
    "DEFAULT_MIN_KNOWN_M2",
    "BACKENDS",
    "Prediction",
    "CompletenessEstimator",
    "default_model_dir",
]

#: Where the trained default model is shipped inside the package.
DEFAULT_MODEL_DIR = Path(__file__).resolve().parent.parent / "data" / "model"
BACKENDS = ("auto", "onnx", "torch")
#: Smallest known area (free + occupied, m²) of a map the model is asked to judge. Below a
#: robot's first scan: one 360° scan of a short-range lidar (3.5 m, TurtleBot3's LDS) in a
#: 0.8 m corridor already sees ~5.6 m², and the simulator's first scans in small generated
#: buildings see 14-34 m² (so no training or evaluation map is below it); 5 m² is a room of
#: 2.2 m x 2.2 m. A SLAM map smaller than that is a start-up map, not one to stop on.
DEFAULT_MIN_KNOWN_M2 = 5.0

_HOW_TO_TRAIN = (
    "build a data set and train one: 'mapcomplete train --config configs/default.yaml --data DATA "
    "--out MODEL_DIR' then 'mapcomplete export MODEL_DIR --out MODEL_DIR/model.onnx', and pass "
    "--model MODEL_DIR (docs/model.md)"
)


def default_model_dir() -> Path:
    """The package's shipped model directory (it may not hold a model yet)."""
    return DEFAULT_MODEL_DIR


@dataclass(frozen=True)
class Prediction:
    """The estimate for one map.

    ``p_explored``: probability of the explored class; ``explored``: ``judgeable and
    p_explored >= threshold``; ``area_fraction``: estimated explored-area fraction A_t in [0, 1]
    (``None`` when the model has no regressor); ``latency_ms``: preprocessing + network time for
    this map. ``known_m2``: the map's free + occupied area (m²; ``None`` for a bare cell array,
    which has no cell size); ``judgeable``: ``known_m2 >= min_known_m2`` (``True`` when
    ``known_m2`` is ``None``) -- when ``False`` the map is too small for the model to judge and
    ``explored`` is ``False`` whatever ``p_explored`` says.
    ``p_calibrated``: ``p_explored`` through the model's calibration (``None`` without a
    ``calibration.json``); ``area_fraction_raw``: the regressor's own Â, which ``area_fraction``
    equals unless the calibration maps Â (its ``area_calibration``, fitted on a validation
    split; :mod:`mapcomplete.model.area_calibration`); ``known_free_m2``: the map's free area (m²); ``estimated_total_free_m2``
    (known free / Â), ``remaining_free_m2`` and its interval ``remaining_free_m2_low`` /
    ``remaining_free_m2_high`` (from the calibration's Â error quantiles; ``None`` when unknown or
    unbounded) -- see :mod:`mapcomplete.model.remaining`.
    """

    p_explored: float
    explored: bool
    area_fraction: float | None
    threshold: float
    latency_ms: float
    p_calibrated: float | None = None
    area_fraction_raw: float | None = None
    known_free_m2: float | None = None
    estimated_total_free_m2: float | None = None
    remaining_free_m2: float | None = None
    remaining_free_m2_low: float | None = None
    remaining_free_m2_high: float | None = None
    judgeable: bool = True
    known_m2: float | None = None
    min_known_m2: float = DEFAULT_MIN_KNOWN_M2

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _check_grid(grid: Any, index: int | None = None) -> OccupancyGrid | NDArray[np.uint8]:
    where = "map" if index is None else f"map {index}"
    if isinstance(grid, OccupancyGrid):
        cells: NDArray[np.uint8] = grid.cells
        out: OccupancyGrid | NDArray[np.uint8] = grid
    else:
        try:
            cells = as_cells(grid, name=where)
        except GridError as exc:
            raise ModelError(f"{where}: expected an OccupancyGrid or a 2-D array of Cell values: {exc}") from None
        out = cells
    if not (cells != 0).any():
        raise ModelError(f"{where}: has no known cell (all unknown); there is nothing to estimate")
    return out


def _known_m2(grid: OccupancyGrid | NDArray[np.uint8]) -> float | None:
    """Free + occupied area of ``grid`` in m² (``None`` for a bare cell array: no cell size)."""
    if not isinstance(grid, OccupancyGrid):
        return None
    return float(grid.count(Cell.FREE) + grid.count(Cell.OCCUPIED)) * grid.cell_area_m2


def _check_min_known_m2(value: Any) -> float:
    if isinstance(value, bool):
        raise ModelError(f"min_known_m2: expected an area >= 0 m², got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ModelError(f"min_known_m2: expected an area >= 0 m², got {value!r}") from None
    if not math.isfinite(v) or v < 0.0:
        raise ModelError(f"min_known_m2: expected a finite area >= 0 m², got {value!r}")
    return v


def _find_calibration(root: Path, calibration: Any) -> Calibration | None:
    """The calibration to use: ``True`` the ``calibration.json`` beside the model if there is one,
    ``False``/``None`` none, else the path of one (which must exist). One fitted for another
    model file (a retrained model: :func:`~mapcomplete.model.calibration.fingerprint_mismatch`)
    is ignored with a warning."""
    if calibration is None or calibration is False:
        return None
    if calibration is True:
        path = calibration_path_for(root)
        if not path.is_file():
            return None
        cal = load_calibration(path)
    else:
        cal = load_calibration(Path(calibration))
    why = fingerprint_mismatch(cal, root)
    if why is not None:
        logging.getLogger(__name__).warning("%s; calibration ignored", why)
        return None
    return cal


class CompletenessEstimator:
    """A loaded completeness model; create it with :meth:`load`."""

    def __init__(
        self,
        *,
        backend: str,
        image_size: int,
        threshold: float,
        source: Path,
        onnx_path: Path | None,
        checkpoint_path: Path | None,
        num_threads: int,
        has_area: bool,
        min_known_m2: float = DEFAULT_MIN_KNOWN_M2,
    ) -> None:
        self.backend = backend
        self.min_known_m2 = min_known_m2
        self.image_size = image_size
        self.resize = "obstacle"  # set from the model file when it is opened
        #: The model's metric side input (``mapcomplete.grid.stats.STATS_INPUTS``; "none": image only).
        self.stats = "none"
        self.threshold = threshold
        self.source = source
        self.onnx_path = onnx_path
        self.checkpoint_path = checkpoint_path
        self.num_threads = num_threads
        self.has_area = has_area
        self._lock = threading.Lock()
        self._session: Any = None
        self._module: Any = None
        self._networks: Any = None
        self.calibration: Calibration | None = None
        #: Whether the ONNX model has the ``class_maps`` output (CAM saliency without torch).
        self.has_class_maps = False
        self._predict_outputs: list[str] = ["p_explored"]
        # the side input of the latest OccupancyGrid (grids are immutable): predict() and the
        # saliency of the same map compute the statistics once
        self._last_side: tuple[weakref.ref[OccupancyGrid], NDArray[np.float32]] | None = None

    # ------------------------------------------------------------------ loading
    @classmethod
    def load(
        cls,
        path: str | os.PathLike[str] | None = None,
        *,
        backend: str = "auto",
        threshold: float = 0.5,
        num_threads: int = 1,
        warmup: bool = True,
        calibration: bool | str | os.PathLike[str] = True,
        min_known_m2: float = DEFAULT_MIN_KNOWN_M2,
    ) -> CompletenessEstimator:
        """Load a model file (``.onnx`` / ``.pt``) or directory; ``None``: the shipped default model.

        ``threshold``: p_explored at or above which a map is called explored (0.5 default, 0.8
        conservative). ``num_threads``: CPU threads of the network (for the PyTorch backend this
        sets ``torch.set_num_threads``, which is process-wide). ``warmup``: run one prediction on a
        tiny map at load time so the first real map does not pay for JIT compilation (~0.5 s).
        ``min_known_m2``: smallest known area (m², >= 0) of a map the model judges; smaller maps
        are predicted ``judgeable=False``, ``explored=False`` (module docstring; 0 judges every map).
        ``calibration``: ``True`` (default) reads the ``calibration.json`` beside the model when
        there is one, ``False`` ignores it, a path names another; a corrupt file is a ModelError
        naming it.
        """
        if backend not in BACKENDS:
            raise ModelError(f"backend: expected one of {', '.join(BACKENDS)}, got {backend!r}")
        thr = check_fraction("threshold", threshold, exc=ModelError)
        threads = check_int_at_least("num_threads", num_threads, 1, exc=ModelError)
        min_known = _check_min_known_m2(min_known_m2)
        if path is None:
            root = DEFAULT_MODEL_DIR
            if not (root / "model.onnx").is_file() and not (root / "model.pt").is_file():
                raise ModelError(f"no trained default model is shipped in {root}; {_HOW_TO_TRAIN}")
        else:
            root = Path(path)
            if not root.exists():
                raise ModelError(f"{root}: model file or directory not found")
        onnx_path, ckpt = cls._locate(root)
        if backend == "auto":
            backend = "onnx" if onnx_path is not None else "torch"
        if backend == "onnx" and onnx_path is None:
            raise ModelError(f"{root}: no model.onnx; export one with 'mapcomplete export {root} --out "
                             f"{root / 'model.onnx' if root.is_dir() else root.with_suffix('.onnx')}'")
        if backend == "torch" and ckpt is None:
            raise ModelError(f"{root}: no PyTorch checkpoint (model.pt) for the torch backend; {_HOW_TO_TRAIN}")
        if backend == "torch":
            require_train_extra(f"{root}: the torch backend (no model.onnx)" if onnx_path is None
                                else "the torch backend")
        est = cls(backend=backend, image_size=0, threshold=thr, source=root, onnx_path=onnx_path,
                  checkpoint_path=ckpt, num_threads=threads, has_area=False, min_known_m2=min_known)
        if backend == "onnx":
            est._open_onnx()
        else:
            import torch

            torch.set_num_threads(threads)
            est._open_torch()
        est.calibration = _find_calibration(root, calibration)
        if warmup:
            est._warm_up()
        return est

    def _warm_up(self) -> None:
        """One prediction on a small map, so that JIT compilation (numba preprocessing and map
        statistics) and session start-up are paid at load time, not by the robot's first map.
        The map's known box holds an unknown region behind a 1.55 m frontier, so the doorway
        statistics' kernels run too."""
        cells = np.full((32, 32), int(Cell.FREE), np.uint8)
        cells[0, :] = int(Cell.OCCUPIED)
        cells[:, 20:30] = int(Cell.UNKNOWN)
        cells[:, 30:] = int(Cell.OCCUPIED)
        self.predict(OccupancyGrid(cells, 0.05))

    @staticmethod
    def _locate(root: Path) -> tuple[Path | None, Path | None]:
        """(ONNX file, checkpoint file or directory) available at ``root``."""
        from mapcomplete.model.files import resolve_checkpoints

        if root.is_file():
            if root.suffix.lower() == ".onnx":
                sibling = root.with_name("model.pt")
                return root, (sibling if sibling.is_file() else None)
            return None, root
        onnx_path = root / "model.onnx"
        try:
            resolve_checkpoints(root)
            ckpt: Path | None = root
        except ModelError:
            ckpt = None
        if not onnx_path.is_file() and ckpt is None:
            raise ModelError(f"{root}: holds no model (model.onnx or model.pt); {_HOW_TO_TRAIN}")
        return (onnx_path if onnx_path.is_file() else None), ckpt

    def _open_onnx(self) -> None:
        import onnxruntime as ort

        if self.onnx_path is None:
            raise ModelError(f"{self.source}: no ONNX model to open")
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = self.num_threads
        opts.inter_op_num_threads = 1
        opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
        opts.log_severity_level = 3
        try:
            sess = ort.InferenceSession(str(self.onnx_path), sess_options=opts, providers=["CPUExecutionProvider"])
        except Exception as exc:  # onnxruntime raises its own exception types
            raise ModelError(f"{self.onnx_path}: cannot load ONNX model: {exc}") from None
        meta = sess.get_modelmeta().custom_metadata_map
        if meta.get("format") != "mapcomplete-onnx":
            raise ModelError(f"{self.onnx_path}: not a mapcomplete ONNX model (export it with 'mapcomplete export')")
        self._session = sess
        self.image_size = int(meta["image_size"])
        self.resize = meta.get("resize", "obstacle")  # exports before the resize rule: the plain rule
        if self.resize not in RESIZE_RULES:
            raise ModelError(f"{self.onnx_path}: unknown resize rule {self.resize[:40]!r} in the metadata")
        self.stats = meta.get("stats", "none")  # exports before side inputs: image only
        if self.stats not in STATS_INPUTS:
            raise ModelError(f"{self.onnx_path}: unknown map statistics {self.stats[:40]!r} in the metadata "
                             f"(this version knows {', '.join(STATS_INPUTS)})")
        outputs = [o.name for o in sess.get_outputs()]
        self.has_area = "area_fraction" in outputs
        self.has_class_maps = "class_maps" in outputs
        self._outputs = outputs
        self._predict_outputs = ["p_explored"] + (["area_fraction"] if self.has_area else [])

    def _open_torch(self) -> None:
        from mapcomplete.model.checkpoint import load_networks
        from mapcomplete.model.export import ExportModule

        if self.checkpoint_path is None:
            raise ModelError(f"{self.source}: no PyTorch checkpoint to open")
        nets = load_networks(self.checkpoint_path)
        self._networks = nets
        self._module = ExportModule(nets.classifier, nets.regressor).eval()  # type: ignore[arg-type]
        self.image_size = nets.image_size
        self.resize = nets.resize
        self.stats = nets.stats
        self.has_area = nets.regressor is not None

    # --------------------------------------------------------------- properties
    @property
    def torch_model(self) -> Any:
        """The PyTorch classifier network (a ``CompletenessNet`` in eval mode), e.g. for Grad-CAM."""
        with self._lock:
            if self._networks is None:
                if self.checkpoint_path is None:
                    raise ModelError(f"{self.source}: no model.pt beside the ONNX model; the PyTorch network "
                                     "(needed for saliency) is not available")
                require_train_extra("the PyTorch network (Grad-CAM saliency)")
                from mapcomplete.model.checkpoint import load_networks

                self._networks = load_networks(self.checkpoint_path)
            return self._networks.classifier

    @property
    def model_name(self) -> str:
        return str(self.onnx_path if self.backend == "onnx" else self.checkpoint_path)

    def describe(self) -> dict[str, Any]:
        return {"backend": self.backend, "model": self.model_name, "image_size": self.image_size, "resize": self.resize,
                "stats": self.stats, "threshold": self.threshold, "has_area": self.has_area, "num_threads": self.num_threads,
                "min_known_m2": self.min_known_m2}

    # -------------------------------------------------------------- prediction
    def preprocess(self, grid: OccupancyGrid | NDArray[np.uint8]) -> NDArray[np.float32]:
        """The model image ``[S, S]`` of ``grid`` (the same preprocessing as training)."""
        g = _check_grid(grid)
        image, _ = map_to_model_image(g, size=self.image_size, resize=self.resize)
        return image

    @property
    def n_stats(self) -> int:
        """Number of side-input values the model takes beside the image (0: image only)."""
        return STATS_INPUTS[self.stats]

    def side_input(self, grid: OccupancyGrid | NDArray[np.uint8]) -> NDArray[np.float32]:
        """The model's side input ``[K]`` of ``grid`` (``[0]`` for an image-only model). The map
        statistics are in metres, so a model that takes them needs an :class:`OccupancyGrid`.
        The values of the latest grid are kept (a weak reference to it: grids are immutable), so
        :meth:`predict` and the saliency of the same map compute them once (``map-v2``: 4–6 ms median
        on real validation maps, about 0.1 s on the largest)."""
        if not self.n_stats:
            return np.zeros(0, np.float32)
        if not isinstance(grid, OccupancyGrid):
            raise ModelError(f"{self.model_name}: the model takes the {self.stats!r} map statistics (metres); "
                             "pass an OccupancyGrid with its resolution, not a bare cell array")
        last = self._last_side
        if last is not None and last[0]() is grid:
            return last[1].copy()
        vec = side_input(grid, self.stats)
        self._last_side = (weakref.ref(grid), vec.copy())
        return vec

    def _check_stats(self, stats: Any, batch: int) -> NDArray[np.float32] | None:
        if not self.n_stats:
            return None
        if stats is None:
            raise ModelError(f"{self.model_name}: the model takes the {self.stats!r} map statistics; none were given")
        s = np.ascontiguousarray(stats, dtype=np.float32)
        if s.shape != (batch, self.n_stats):
            raise ModelError(f"stats: expected [{batch}, {self.n_stats}], got {s.shape}")
        return s

    def _feeds(self, x: NDArray[np.float32], stats: NDArray[np.float32] | None) -> dict[str, NDArray[np.float32]]:
        return {"image": x} if stats is None else {"image": x, "stats": stats}

    def run_images(self, images: NDArray[np.float32], stats: NDArray[np.float32] | None = None
                   ) -> tuple[NDArray[np.float32], NDArray[np.float32] | None]:
        """``(p_explored [B], area_fraction [B] or None)`` of a batch of model images ``[B, 1, S, S]``
        (and, for a model with a side input, its values ``stats [B, K]``, :meth:`side_input`)."""
        x = np.ascontiguousarray(images, dtype=np.float32)
        if x.ndim != 4 or x.shape[1:] != (1, self.image_size, self.image_size):
            raise ModelError(f"images: expected [B, 1, {self.image_size}, {self.image_size}], got {x.shape}")
        s = self._check_stats(stats, x.shape[0])
        if self.backend == "onnx":
            outs = self._session.run(self._predict_outputs, self._feeds(x, s))
            p = np.asarray(outs[0], np.float32)
            a = np.asarray(outs[1], np.float32) if self.has_area else None
            return p, a
        import torch

        with self._lock, torch.inference_mode():
            res = self._module(torch.from_numpy(x), None if s is None else torch.from_numpy(s))
        p = res[0].numpy().astype(np.float32)
        a = res[1].numpy().astype(np.float32) if self.has_area else None
        return p, a

    def class_maps(self, image: NDArray[np.float32], stats: NDArray[np.float32] | None = None
                   ) -> tuple[NDArray[np.float32], float]:
        """``(class_maps [2, h, w], p_explored)`` of one model image ``[S, S]`` from the ONNX model:
        the classifier head applied at every cell of the last feature map, for CAM saliency
        (:mod:`mapcomplete.model.saliency`) without torch. Needs :attr:`has_class_maps`."""
        if self.backend != "onnx" or not self.has_class_maps:
            raise ModelError(f"{self.model_name}: the model has no class_maps output (an ONNX model exported "
                             "by this version of 'mapcomplete export' has)")
        x = np.ascontiguousarray(image, dtype=np.float32)
        if x.shape != (self.image_size, self.image_size):
            raise ModelError(f"image: expected [{self.image_size}, {self.image_size}], got {x.shape}")
        s = self._check_stats(None if stats is None else np.asarray(stats, np.float32)[None], 1)
        p, maps = self._session.run(["p_explored", "class_maps"], self._feeds(x[None, None], s))
        return np.asarray(maps[0], np.float32), float(p[0])

    def _prediction(self, p: float, a: float | None, latency_ms: float, known_m2: float | None) -> Prediction:
        area = None if a is None else float(min(1.0, max(0.0, a)))
        judgeable = known_m2 is None or known_m2 >= self.min_known_m2
        return Prediction(p_explored=float(p), explored=bool(judgeable and p >= self.threshold),
                          area_fraction=area, area_fraction_raw=area, threshold=self.threshold, latency_ms=latency_ms,
                          judgeable=bool(judgeable), known_m2=known_m2, min_known_m2=self.min_known_m2)

    def _finish(self, grid: OccupancyGrid | NDArray[np.uint8], pred: Prediction) -> Prediction:
        """Add the calibrated p, the calibrated Â and how much is left (module docstring) to ``pred``."""
        cal = self.calibration
        p_cal = None if cal is None else cal.apply_one(pred.p_explored)
        if cal is not None and pred.area_fraction_raw is not None:
            pred = replace(pred, area_fraction=cal.apply_area(pred.area_fraction_raw))
        if not isinstance(grid, OccupancyGrid):
            return replace(pred, p_calibrated=p_cal)
        free = known_free_m2(grid)
        rem = estimate_remaining(free, pred.area_fraction if getattr(pred, "judgeable", True) else None,
                                 None if cal is None else cal.area_error)
        return replace(pred, p_calibrated=p_cal, known_free_m2=free,
                       estimated_total_free_m2=rem.estimated_total_free_m2,
                       remaining_free_m2=rem.remaining_free_m2, remaining_free_m2_low=rem.remaining_free_m2_low,
                       remaining_free_m2_high=rem.remaining_free_m2_high)

    def predict(self, grid: OccupancyGrid | NDArray[np.uint8]) -> Prediction:
        """The estimate for one partial map. Raises :class:`ModelError` when no cell is known, and
        for a model with a metric side input (:attr:`stats`, the shipped one) when ``grid`` is a bare
        cell array: the statistics are in metres and need the grid's resolution."""
        t0 = time.perf_counter()
        image = self.preprocess(grid)
        stats = self.side_input(grid)[None] if self.n_stats else None
        p, a = self.run_images(image[None, None], stats)
        ms = (time.perf_counter() - t0) * 1e3
        pred = self._prediction(float(p[0]), None if a is None else float(a[0]), ms, _known_m2(grid))
        return self._finish(grid, pred)

    def predict_many(
        self, grids: Iterable[OccupancyGrid | NDArray[np.uint8]], *, batch_size: int = 16
    ) -> list[Prediction]:
        """Estimates for several maps, run in batches; ``latency_ms`` is the per-map average."""
        bs = check_int_at_least("batch_size", batch_size, 1, exc=ModelError)
        items: Sequence[Any] = list(grids)
        checked = [_check_grid(g, i) for i, g in enumerate(items)]
        out: list[Prediction] = []
        for start in range(0, len(checked), bs):
            t0 = time.perf_counter()
            chunk = checked[start : start + bs]
            images = np.stack([map_to_model_image(g, size=self.image_size, resize=self.resize)[0]
                               for g in chunk])[:, None]
            stats = np.stack([self.side_input(g) for g in chunk]) if self.n_stats else None
            p, a = self.run_images(images, stats)
            ms = (time.perf_counter() - t0) * 1e3 / len(chunk)
            out.extend(self._prediction(float(p[i]), None if a is None else float(a[i]), ms, _known_m2(g))
                       for i, g in enumerate(chunk))
        return [self._finish(g, pr) for g, pr in zip(checked, out)]
