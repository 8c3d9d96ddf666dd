"""PyTorch loading of a data set of partial maps: model images, metric side inputs, classes and A_t.

Every map goes through :func:`mapcomplete.grid.image.map_to_model_image` (crop to the known
cells, centre, pad with unknown, resize), the same preprocessing as inference.

Augmentation (training split only, as in the reference): horizontal and vertical flips,
90-degree rotations and a zoom factor in [1.0, 1.3]; optionally (``rotate_prob`` > 0) a
rotation by an arbitrary angle, because a SLAM map's frame is the robot's start pose and real
maps are rarely axis-aligned (the rotated map is re-cropped and re-fitted, so nothing is cut
off). The zoom shrinks the map by the factor
and pads it with unknown, so no known cell is cut off (cutting one could turn a
not-explored map into one that looks explored). Shrinking uses the preprocessing's own
resize rule (an obstacle pixel wins, so thin walls survive), so the image keeps exactly the
three values {0, 0.5, 1}. Random draws come from ``numpy.random.default_rng([seed, epoch,
index])``: the same seed, epoch and index always give the same image, in any worker and
after a resume.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray
from torch.utils.data import Dataset

from mapcomplete._validation import check_fraction
from mapcomplete.dataset.store import DatasetStore, ManifestRow
from mapcomplete.errors import ConfigError, DatasetError, GridError
from mapcomplete.grid import Cell
from mapcomplete.grid.image import RESIZE_RULES, map_to_model_image, rotate_cells
from mapcomplete.grid.stats import side_input
from mapcomplete.model.nets import EXPLORED_INDEX, NOT_EXPLORED_INDEX, stats_size

__all__ = [
    "UNKNOWN_VALUE",
    "MapImageDataset",
    "augment_image",
    "zoom_out",
    "flip_rotate",
    "rotate_image",
]

UNKNOWN_VALUE = 0.5

# model image value * 2 (0 obstacle, 1 unknown, 2 free) -> Cell
_CODE_TO_CELL = np.array([int(Cell.OCCUPIED), int(Cell.UNKNOWN), int(Cell.FREE)], np.uint8)


def _to_codes(image: NDArray[np.float32]) -> NDArray[np.uint8]:
    return np.rint(np.asarray(image) * 2.0).astype(np.uint8)


def _from_codes(codes: NDArray[np.uint8]) -> NDArray[np.float32]:
    return codes.astype(np.float32) * np.float32(0.5)


def flip_rotate(image: NDArray[np.float32], *, flip_rows: bool, flip_cols: bool, k90: int) -> NDArray[np.float32]:
    """``image`` flipped (rows, columns) and then rotated by ``k90`` quarter turns."""
    out = image
    if flip_rows:
        out = out[::-1, :]
    if flip_cols:
        out = out[:, ::-1]
    out = np.rot90(out, k=int(k90) % 4)
    return np.ascontiguousarray(out, dtype=np.float32)


def zoom_out(image: NDArray[np.float32], factor: float) -> NDArray[np.float32]:
    """Shrink a square model image by ``factor`` >= 1 and centre it in unknown padding.

    Values stay in {0, 0.5, 1}: the shrink uses the preprocessing's resize rule.
    """
    img = np.asarray(image, dtype=np.float32)
    if img.ndim != 2 or img.shape[0] != img.shape[1]:
        raise GridError(f"zoom_out: expected a square 2-D image, got shape {img.shape}")
    if not np.isfinite(factor) or factor < 1.0:
        raise GridError(f"zoom_out: factor must be >= 1, got {factor!r}")
    size = img.shape[0]
    inner = max(1, int(round(size / factor)))
    if inner >= size:
        return img.copy()
    cells = _CODE_TO_CELL[_to_codes(img)]
    out = np.full((size, size), UNKNOWN_VALUE, np.float32)
    small = _shrink_square(cells, inner)
    off = (size - inner) // 2
    out[off : off + inner, off : off + inner] = small
    return out


def _shrink_square(cells: NDArray[np.uint8], inner: int) -> NDArray[np.float32]:
    """Resize a square of cells to ``inner`` pixels with the preprocessing's block rule.

    A pixel is an obstacle if any of its cells is occupied, else free if at least as many
    cells are free as unknown, else unknown (``map_to_model_image`` crops first, so it is
    not reused here: the square must keep its padding).
    """
    side = cells.shape[0]
    idx = (np.arange(side) * inner) // side
    flat = (idx[:, None] * inner + idx[None, :]).ravel()
    c = cells.ravel()
    n = inner * inner
    n_occ = np.bincount(flat, weights=(c == int(Cell.OCCUPIED)), minlength=n)
    n_free = np.bincount(flat, weights=(c == int(Cell.FREE)), minlength=n)
    n_unk = np.bincount(flat, weights=(c == int(Cell.UNKNOWN)), minlength=n)
    out = np.full(n, UNKNOWN_VALUE, np.float32)
    out[n_free >= n_unk] = 1.0
    out[n_occ > 0] = 0.0
    return out.reshape(inner, inner)


def rotate_image(image: NDArray[np.float32], angle_rad: float) -> NDArray[np.float32]:
    """A square model image rotated by ``angle_rad``, re-cropped to its known pixels and re-fitted.

    Values stay in {0, 0.5, 1} (nearest pixel, then the preprocessing's resize rule).
    """
    img = np.asarray(image, dtype=np.float32)
    if img.ndim != 2 or img.shape[0] != img.shape[1]:
        raise GridError(f"rotate_image: expected a square 2-D image, got shape {img.shape}")
    cells = _CODE_TO_CELL[_to_codes(img)]
    rotated = rotate_cells(cells, angle_rad)
    if not (rotated != int(Cell.UNKNOWN)).any():
        return img.copy()
    out, _ = map_to_model_image(rotated, size=img.shape[0])
    return out


def augment_image(
    image: NDArray[np.float32], rng: np.random.Generator, *, zoom_range: tuple[float, float] = (1.0, 1.3),
    rotate_prob: float = 0.0,
) -> NDArray[np.float32]:
    """A random flip / 90-degree rotation / zoom-out of a square model image (values kept).

    With probability ``rotate_prob`` the image is also rotated by an angle drawn uniformly
    in [0, 2π) (:func:`rotate_image`) before the zoom.
    """
    lo, hi = float(zoom_range[0]), float(zoom_range[1])
    if not 1.0 <= lo <= hi:
        raise ConfigError(f"zoom_range: expected 1 <= low <= high, got {zoom_range!r}")
    p = check_fraction("rotate_prob", rotate_prob, exc=ConfigError)
    flip_rows = bool(rng.integers(2))
    flip_cols = bool(rng.integers(2))
    k90 = int(rng.integers(4))
    factor = float(rng.uniform(lo, hi)) if hi > lo else lo
    out = flip_rotate(image, flip_rows=flip_rows, flip_cols=flip_cols, k90=k90)
    if p > 0.0:  # no draws at p = 0: the augmentation stream stays what it was without rotation
        turn = float(rng.random()) < p
        angle = float(rng.uniform(0.0, 2.0 * np.pi))
        if turn:
            out = rotate_image(out, angle)
    return zoom_out(out, factor) if factor > 1.0 else out


class MapImageDataset(Dataset[tuple[torch.Tensor, torch.Tensor, int, float]]):
    """Items ``(image [in_chans, S, S] float32, stats [K] float32, class index, A_t)`` of one split.

    ``stats``: the metric side input of the network (``ModelConfig.stats``; ``"none"`` gives
    an empty ``[0]`` tensor), computed on the map's own cells (:mod:`mapcomplete.grid.stats`),
    the same for every augmented view of a map.

    Class index 1 = explored, 0 = not-explored. ``augment`` should be True only for the
    training split. ``cache``: keep the preprocessed images in memory (1 byte per pixel),
    so later epochs skip the map files and the resize. ``max_maps``: a deterministic random
    subset (by ``seed``) of at most that many maps. Call :meth:`set_epoch` before each epoch
    so that augmentation differs between epochs.
    """

    def __init__(
        self,
        store: DatasetStore,
        split: str | Sequence[str],
        *,
        image_size: int,
        augment: bool,
        seed: int,
        in_chans: int = 1,
        zoom_range: tuple[float, float] = (1.0, 1.3),
        rotate_prob: float = 0.0,
        cache: bool = True,
        max_maps: int | None = None,
        resize: str = "obstacle",
        stats: str = "none",
    ) -> None:
        n_stats = stats_size(stats)  # ConfigError listing the valid names
        if isinstance(image_size, bool) or not isinstance(image_size, int) or image_size < 1:
            raise ConfigError(f"image_size: expected a positive integer, got {image_size!r}")
        if in_chans not in (1, 3):
            raise ConfigError(f"in_chans: expected 1 or 3, got {in_chans!r}")
        rows = store.rows(split)
        if not rows:
            raise DatasetError(
                f"{store.path}: split {split!r} has no maps; splits present: {', '.join(store.splits()) or '(none)'}"
            )
        if max_maps is not None:
            if max_maps < 1:
                raise ConfigError(f"max_maps: expected an integer >= 1, got {max_maps!r}")
            if max_maps < len(rows):
                pick = np.sort(np.random.default_rng([int(seed), 7]).choice(len(rows), max_maps, replace=False))
                rows = [rows[int(i)] for i in pick]
        self.store = store
        self.split = split
        self.rows: list[ManifestRow] = rows
        self.image_size = image_size
        self.augment = bool(augment)
        self.seed = int(seed)
        self.in_chans = in_chans
        self.zoom_range = (float(zoom_range[0]), float(zoom_range[1]))
        self.rotate_prob = check_fraction("rotate_prob", rotate_prob, exc=ConfigError)
        if resize not in RESIZE_RULES:
            raise ConfigError(f"resize: expected one of {', '.join(RESIZE_RULES)}, got {str(resize)[:40]!r}")
        self.resize = resize
        self.stats = stats
        self.n_stats = n_stats
        self.epoch = 0
        self._cache: list[NDArray[np.uint8] | None] | None = [None] * len(rows) if cache else None
        self._stats: list[NDArray[np.float32] | None] = [None] * len(rows)
        if self._cache is not None:
            self.fill_cache()

    def fill_cache(self) -> None:
        """Preprocess every map once, run file by run file, so that each (compressed, possibly
        large) run file is read once instead of once per randomly ordered item."""
        if self._cache is None:
            return
        order = sorted(range(len(self.rows)), key=lambda i: (self.rows[i].file, self.rows[i].snapshot))
        for i in order:
            if self._cache[i] is None:
                self._cache[i] = _to_codes(self._preprocess(i))
            if self.n_stats and self._stats[i] is None:
                self._stats[i] = self._map_stats(i)

    def __len__(self) -> int:
        return len(self.rows)

    def set_epoch(self, epoch: int) -> None:
        self.epoch = int(epoch)

    @property
    def classes(self) -> NDArray[np.int64]:
        """Class index of every item (1 explored, 0 not-explored)."""
        return np.array([EXPLORED_INDEX if r.explored else NOT_EXPLORED_INDEX for r in self.rows], np.int64)

    @property
    def area_fractions(self) -> NDArray[np.float32]:
        return np.array([r.area_fraction for r in self.rows], np.float32)

    def base_image(self, index: int) -> NDArray[np.float32]:
        """The preprocessed, un-augmented model image ``[S, S]`` of item ``index``."""
        if self._cache is not None:
            codes = self._cache[index]
            if codes is None:
                codes = _to_codes(self._preprocess(index))
                self._cache[index] = codes
            return _from_codes(codes)
        return self._preprocess(index)

    def _preprocess(self, index: int) -> NDArray[np.float32]:
        row = self.rows[index]
        grid = self.store.load_grid(row)
        try:
            image, _ = map_to_model_image(grid, size=self.image_size, resize=self.resize)
        except GridError as exc:
            raise DatasetError(f"{self.store.path / row.file} snapshot {row.snapshot}: {exc}") from None
        return image

    def _map_stats(self, index: int) -> NDArray[np.float32]:
        row = self.rows[index]
        try:
            return side_input(self.store.load_grid(row), self.stats)
        except GridError as exc:
            raise DatasetError(f"{self.store.path / row.file} snapshot {row.snapshot}: {exc}") from None

    def map_stats(self, index: int) -> NDArray[np.float32]:
        """The side input ``[K]`` of item ``index`` (``[0]`` when the data set has none)."""
        if not self.n_stats:
            return np.zeros(0, np.float32)
        vec = self._stats[index]
        if vec is None:
            vec = self._map_stats(index)
            self._stats[index] = vec
        return vec

    def image(self, index: int) -> NDArray[np.float32]:
        """The model image of item ``index`` as the training loop sees it (augmented or not)."""
        img = self.base_image(index)
        if self.augment:
            rng = np.random.default_rng([self.seed, self.epoch, int(index)])
            img = augment_image(img, rng, zoom_range=self.zoom_range, rotate_prob=self.rotate_prob)
        return img

    def __getitem__(self, index: int) -> tuple[torch.Tensor, torch.Tensor, int, float]:
        if not 0 <= index < len(self.rows):
            raise IndexError(index)
        row = self.rows[index]
        x = torch.from_numpy(self.image(index))[None]
        if self.in_chans == 3:
            x = x.expand(3, -1, -1).contiguous()
        label = EXPLORED_INDEX if row.explored else NOT_EXPLORED_INDEX
        return x, torch.from_numpy(self.map_stats(index)), label, float(row.area_fraction)

    def describe(self) -> dict[str, Any]:
        classes = self.classes
        return {
            "split": self.split,
            "maps": len(self),
            "explored": int(classes.sum()),
            "not_explored": int(len(classes) - classes.sum()),
            "augment": self.augment,
        }
