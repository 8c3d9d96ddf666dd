"""ROS map_server maps: a YAML file naming an image (PGM/PNG) beside it.

Reading follows map_server's rules. For each pixel, with ``v`` its value in
[0, 255] (colour images averaged over their colour channels):

* ``p = (255 - v) / 255`` (or ``v / 255`` when ``negate`` is set) is the
  occupancy probability;
* ``mode: trinary`` (default) — ``p > occupied_thresh`` occupied,
  ``p < free_thresh`` free, anything else unknown;
* ``mode: scale`` — the same thresholds, and a fully transparent pixel
  (alpha 0) is unknown; map_server's intermediate probabilities have no
  three-state equivalent, so they are unknown too;
* ``mode: raw`` — ``v`` is the occupancy value itself: 0..100 in percent
  (thresholded with ``occupied_thresh``/``free_thresh`` × 100), anything above
  100 (255 in particular, which is -1 as ``int8``) unknown.

Writing follows map_saver: free 254, occupied 0, unknown 205, a ``.pgm`` and a
YAML with ``negate: 0``, ``occupied_thresh: 0.65``, ``free_thresh: 0.196``.
"""

from __future__ import annotations

import io
import math
import os
import re
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray
from PIL import Image, UnidentifiedImageError

from mapcomplete._io import atomic_write_bytes, atomic_write_text
from mapcomplete.errors import GridError, MapFileError
from mapcomplete.grid import CELL_DTYPE, Cell, OccupancyGrid, Pose2D
from mapcomplete.mapio._limits import MAX_CELLS, MAX_NAME_CHARS, MAX_YAML_BYTES, short_repr

__all__ = [
    "MODES",
    "load_ros_map",
    "save_ros_map",
    "read_image_pixels",
    "cells_from_pixels",
    "load_image_map",
]

MODES = ("trinary", "scale", "raw")
SAVER_FREE = 254
SAVER_OCCUPIED = 0
SAVER_UNKNOWN = 205
DEFAULT_OCCUPIED_THRESH = 0.65
DEFAULT_FREE_THRESH = 0.196
# A number as ROS reads one (yaml-cpp ``as<double>``): PyYAML's YAML 1.1 rules read ``5e-2``
# or ``1e+3`` (no dot) as strings, so such strings are numbers too.
_NUMBER_TEXT = re.compile(r"[-+]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][-+]?[0-9]+)?")


def read_image_pixels(path: Path) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
    """Grey values [0, 255] (top row first) and alpha [0, 255] (or ``None``) of an image file.

    The size in the image's header is checked against :data:`MAX_CELLS` before any
    pixel is decoded (``Image.open`` reads only the header); Pillow's own
    decompression-bomb check (an error above twice ``Image.MAX_IMAGE_PIXELS``)
    becomes a :class:`MapFileError` and its warning is not shown.
    """
    try:
        with warnings.catch_warnings():
            # our own limit below applies; Pillow's warning would precede the error: line
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            img_cm = Image.open(path)
        with img_cm as img:
            if img.width * img.height > MAX_CELLS:
                raise MapFileError(
                    f"{path}: image of {img.width}x{img.height} pixels is too large "
                    f"(the limit is {MAX_CELLS} pixels)"
                )
            img.load()
            mode = img.mode
            if mode in ("I;16", "I;16B", "I;16L", "I"):
                arr = np.asarray(img, dtype=np.float64)
                peak = 65535.0 if arr.max(initial=0) > 255 else 255.0
                return arr * (255.0 / peak), None
            alpha = None
            if mode in ("RGBA", "LA", "PA") or (mode == "P" and "transparency" in img.info):
                rgba = img.convert("RGBA" if mode != "LA" else "LA")
                a = np.asarray(rgba, dtype=np.float64)
                alpha = a[..., -1]
                colour = a[..., :-1]
            elif mode in ("RGB", "P", "CMYK", "YCbCr", "HSV"):
                colour = np.asarray(img.convert("RGB"), dtype=np.float64)
            elif mode in ("L", "1"):
                colour = np.asarray(img.convert("L"), dtype=np.float64)[..., None]
            else:
                colour = np.asarray(img.convert("L"), dtype=np.float64)[..., None]
    except MapFileError:
        raise
    except FileNotFoundError:
        raise MapFileError(f"{path}: file not found") from None
    except Image.DecompressionBombError as exc:
        raise MapFileError(f"{path}: image is too large: {exc}") from None
    except (UnidentifiedImageError, OSError, ValueError, SyntaxError) as exc:
        raise MapFileError(f"{path}: cannot read image: {exc}") from None
    grey = colour.mean(axis=-1)
    if grey.ndim != 2 or grey.size == 0:
        raise MapFileError(f"{path}: image is empty")
    return grey, alpha


def cells_from_pixels(
    grey: NDArray[np.float64],
    alpha: NDArray[np.float64] | None,
    *,
    mode: str = "trinary",
    negate: bool = False,
    occupied_thresh: float = DEFAULT_OCCUPIED_THRESH,
    free_thresh: float = DEFAULT_FREE_THRESH,
) -> NDArray[np.uint8]:
    """Cell states (top row first, as in the image) of grey pixel values by map_server's rules."""
    if mode not in MODES:
        raise GridError(f"mode: expected one of {', '.join(MODES)}, got {short_repr(mode)}")
    if not (0.0 <= free_thresh <= occupied_thresh <= 1.0):
        raise GridError(
            f"thresholds: need 0 <= free_thresh <= occupied_thresh <= 1, got {free_thresh}, {occupied_thresh}"
        )
    out = np.full(grey.shape, int(Cell.UNKNOWN), CELL_DTYPE)
    if mode == "raw":
        v = np.rint(grey).astype(np.int64)
        if negate:
            v = 255 - v
        known = v <= 100
        out[known & (v <= free_thresh * 100.0)] = int(Cell.FREE)
        out[known & (v >= occupied_thresh * 100.0)] = int(Cell.OCCUPIED)
        return out
    p = grey / 255.0 if negate else (255.0 - grey) / 255.0
    out[p > occupied_thresh] = int(Cell.OCCUPIED)
    out[p < free_thresh] = int(Cell.FREE)
    if mode == "scale" and alpha is not None:
        out[alpha <= 0.0] = int(Cell.UNKNOWN)
    return out


class _NoAliasLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that refuses aliases (``*name``).

    An alias repeats a node without copying it, so a few hundred bytes of nested
    aliases ("billion laughs") stand for a value whose text is gigabytes long;
    map_server files never use them.
    """

    def compose_node(self, parent: yaml.Node | None, index: Any) -> yaml.Node | None:
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()  # type: ignore[no-untyped-call]
            raise yaml.composer.ComposerError(
                None, None, "YAML aliases (*name) are not allowed in a map file", event.start_mark
            )
        return super().compose_node(parent, index)


def _load_yaml(path: Path) -> dict[str, Any]:
    try:
        with path.open("rb") as fh:
            raw = fh.read(MAX_YAML_BYTES + 1)
    except FileNotFoundError:
        raise MapFileError(f"{path}: file not found") from None
    except OSError as exc:
        raise MapFileError(f"{path}: cannot read YAML: {exc}") from None
    if len(raw) > MAX_YAML_BYTES:
        raise MapFileError(f"{path}: YAML file is too large for a map file (over {MAX_YAML_BYTES} bytes)")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise MapFileError(f"{path}: cannot read YAML: {exc}") from None
    try:
        data = yaml.load(text, Loader=_NoAliasLoader)  # a SafeLoader subclass
    except yaml.YAMLError as exc:
        raise MapFileError(f"{path}: invalid YAML: {exc}") from None
    except (ValueError, RecursionError) as exc:  # e.g. an integer of more than 4300 digits
        raise MapFileError(f"{path}: invalid YAML: {str(exc)[:200]}") from None
    if not isinstance(data, dict):
        raise MapFileError(f"{path}: expected a YAML mapping, got {type(data).__name__}")
    return data


def _as_number(value: Any) -> float | None:
    """``value`` as a float if it is a number or a string that spells one (``5e-2``), else ``None``."""
    if isinstance(value, bool):
        return None
    if isinstance(value, (int, float)):
        try:
            return float(value)
        except OverflowError:  # an int beyond the float range
            return math.inf
    if isinstance(value, str) and len(value) <= 100 and _NUMBER_TEXT.fullmatch(value.strip()):
        return float(value.strip())
    return None


def _number(path: Path, data: dict[str, Any], key: str, default: float | None = None) -> float:
    if key not in data:
        if default is None:
            raise MapFileError(f"{path}: missing required key {key!r}")
        return default
    value = data[key]
    number = _as_number(value)
    if number is None:
        raise MapFileError(f"{path}: key {key!r} must be a number, got {short_repr(value)}")
    if not math.isfinite(number):
        raise MapFileError(f"{path}: key {key!r} must be finite, got {short_repr(value)}")
    return number


def load_ros_map(yaml_path: str | os.PathLike[str]) -> OccupancyGrid:
    """Read a map_server YAML and its image into an :class:`OccupancyGrid`."""
    path = Path(yaml_path)
    data = _load_yaml(path)
    image = data.get("image")
    if image is None:
        raise MapFileError(f"{path}: missing required key 'image'")
    if not isinstance(image, str) or not image.strip():
        raise MapFileError(f"{path}: key 'image' must be a file name, got {short_repr(image)}")
    if len(image) > MAX_NAME_CHARS:
        raise MapFileError(
            f"{path}: key 'image' is too long for a file name ({len(image)} characters): {short_repr(image)}"
        )
    resolution = _number(path, data, "resolution")
    if resolution <= 0:
        raise MapFileError(f"{path}: key 'resolution' must be > 0, got {resolution!r}")
    origin_raw = data.get("origin")
    if origin_raw is None:
        raise MapFileError(f"{path}: missing required key 'origin'")
    origin = [_as_number(v) for v in origin_raw] if isinstance(origin_raw, (list, tuple)) else []
    if (
        len(origin) not in (2, 3)
        or any(v is None or not math.isfinite(v) for v in origin)
    ):
        raise MapFileError(f"{path}: key 'origin' must be [x, y, yaw] numbers, got {short_repr(origin_raw)}")
    negate_raw = data.get("negate", 0)
    if isinstance(negate_raw, bool) or negate_raw in (0, 1):
        negate = bool(negate_raw)
    else:
        raise MapFileError(f"{path}: key 'negate' must be 0 or 1, got {short_repr(negate_raw)}")
    occ = _number(path, data, "occupied_thresh", DEFAULT_OCCUPIED_THRESH)
    free = _number(path, data, "free_thresh", DEFAULT_FREE_THRESH)
    if not (0.0 <= free <= occ <= 1.0):
        raise MapFileError(
            f"{path}: need 0 <= free_thresh <= occupied_thresh <= 1, got free_thresh={free}, occupied_thresh={occ}"
        )
    mode = data.get("mode", "trinary")
    if not isinstance(mode, str) or mode.lower() not in MODES:
        raise MapFileError(f"{path}: unknown mode {short_repr(mode)}; expected one of {', '.join(MODES)}")
    image_path = Path(image) if Path(image).is_absolute() else path.parent / image
    try:
        grey, alpha = read_image_pixels(image_path)
    except MapFileError as exc:
        raise MapFileError(f"{path}: image {short_repr(image)}: {exc}") from None
    cells = cells_from_pixels(grey, alpha, mode=mode.lower(), negate=negate, occupied_thresh=occ, free_thresh=free)
    x, y, *rest = (float(v) for v in origin if v is not None)
    return OccupancyGrid(np.flipud(cells), resolution, Pose2D(x, y, rest[0] if rest else 0.0))


def _pgm_bytes(grid: OccupancyGrid) -> bytes:
    lut = np.empty(len(Cell), np.uint8)
    lut[int(Cell.FREE)] = SAVER_FREE
    lut[int(Cell.OCCUPIED)] = SAVER_OCCUPIED
    lut[int(Cell.UNKNOWN)] = SAVER_UNKNOWN
    pixels = np.ascontiguousarray(np.flipud(lut[grid.cells]))
    h, w = pixels.shape
    return f"P5\n# CREATOR: mapcomplete {resolution_text(grid.resolution_m)} m/pix\n{w} {h}\n255\n".encode() + pixels.tobytes()


def resolution_text(resolution_m: float) -> str:
    return repr(float(resolution_m))


def save_ros_map(
    grid: OccupancyGrid, yaml_path: str | os.PathLike[str], *, image_format: str = "pgm"
) -> Path:
    """Write ``grid`` as map_saver does: ``NAME.pgm`` (or ``.png``) and ``NAME.yaml``; returns the YAML path."""
    path = Path(yaml_path)
    if path.suffix.lower() not in (".yaml", ".yml"):
        raise MapFileError(f"{path}: a ROS map file name must end in .yaml")
    fmt = image_format.lower()
    if fmt not in ("pgm", "png"):
        raise MapFileError(f"{path}: image_format must be 'pgm' or 'png', got {short_repr(image_format)}")
    image_path = path.with_suffix("." + fmt)
    if fmt == "pgm":
        payload = _pgm_bytes(grid)
    else:
        buf = io.BytesIO()
        lut = np.array([SAVER_UNKNOWN, SAVER_FREE, SAVER_OCCUPIED], np.uint8)
        Image.fromarray(np.ascontiguousarray(np.flipud(lut[grid.cells])), mode="L").save(buf, format="PNG")
        payload = buf.getvalue()
    o = grid.origin
    text = (
        f"image: {image_path.name}\n"
        f"mode: trinary\n"
        f"resolution: {resolution_text(grid.resolution_m)}\n"
        f"origin: [{o.x!r}, {o.y!r}, {o.yaw!r}]\n"
        f"negate: 0\n"
        f"occupied_thresh: {DEFAULT_OCCUPIED_THRESH}\n"
        f"free_thresh: {DEFAULT_FREE_THRESH}\n"
    )
    atomic_write_bytes(image_path, payload)
    atomic_write_text(path, text)
    return path


def load_image_map(
    image_path: str | os.PathLike[str],
    *,
    resolution_m: float,
    origin: Pose2D | tuple[float, float, float] = (0.0, 0.0, 0.0),
    threshold: float | None = None,
    negate: bool = False,
    occupied_thresh: float = DEFAULT_OCCUPIED_THRESH,
    free_thresh: float = DEFAULT_FREE_THRESH,
) -> OccupancyGrid:
    """Read a plain floor-plan image (PNG/PGM/JPEG; RGB, RGBA, LA converted to grey).

    With ``threshold`` (a darkness in [0, 1]) every pixel is either occupied
    (darker than ``threshold``: ``p > threshold``) or free; without it map_server's
    trinary rule applies, so map_saver's grey 205 reads as unknown.
    """
    path = Path(image_path)
    if isinstance(resolution_m, bool) or not isinstance(resolution_m, (int, float)) or not (
        math.isfinite(float(resolution_m)) and float(resolution_m) > 0
    ):
        raise MapFileError(f"{path}: resolution must be a finite number > 0, got {short_repr(resolution_m)}")
    grey, alpha = read_image_pixels(path)
    if threshold is not None:
        if not (0.0 <= float(threshold) <= 1.0):
            raise MapFileError(f"{path}: threshold must lie in [0, 1], got {short_repr(threshold)}")
        p = grey / 255.0 if negate else (255.0 - grey) / 255.0
        cells = np.where(p > float(threshold), int(Cell.OCCUPIED), int(Cell.FREE)).astype(CELL_DTYPE)
        if alpha is not None:
            cells[alpha <= 0.0] = int(Cell.UNKNOWN)
    else:
        try:
            cells = cells_from_pixels(
                grey, alpha, mode="trinary", negate=negate, occupied_thresh=occupied_thresh, free_thresh=free_thresh
            )
        except GridError as exc:
            raise MapFileError(f"{path}: {exc}") from None
    pose = origin if isinstance(origin, Pose2D) else Pose2D(*origin)
    return OccupancyGrid(np.flipud(cells), float(resolution_m), pose)
