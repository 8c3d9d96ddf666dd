"""Pictures of environments for people: a montage of many maps (matplotlib, Agg backend)."""

from __future__ import annotations

import io
import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from mapcomplete._io import atomic_write_bytes
from mapcomplete.envs.environment import Environment
from mapcomplete.errors import ConfigError
from mapcomplete.grid import Cell

__all__ = ["environment_image", "save_montage"]

_COLOURS = {Cell.UNKNOWN: (0.80, 0.80, 0.82), Cell.FREE: (1.0, 1.0, 1.0), Cell.OCCUPIED: (0.10, 0.10, 0.12)}


def environment_image(env: Environment, *, max_side_px: int = 600) -> NDArray[np.float32]:
    """An RGB image [h, w, 3] of ``env`` (top row = largest y), downsampled to ``max_side_px``.

    Downsampling keeps walls visible: a pixel is OCCUPIED if any cell it covers is.
    """
    cells = env.grid.cells
    step = max(1, int(math.ceil(max(cells.shape) / max_side_px)))
    if step > 1:
        h, w = (cells.shape[0] // step) * step, (cells.shape[1] // step) * step
        blocks = cells[:h, :w].reshape(h // step, step, w // step, step)
        occ = (blocks == int(Cell.OCCUPIED)).any(axis=(1, 3))
        free = (blocks == int(Cell.FREE)).any(axis=(1, 3))
        small = np.full(occ.shape, int(Cell.UNKNOWN), np.uint8)
        small[free] = int(Cell.FREE)
        small[occ] = int(Cell.OCCUPIED)
        cells = small
    lut = np.zeros((len(Cell), 3), np.float32)
    for state, rgb in _COLOURS.items():
        lut[int(state)] = rgb
    return np.ascontiguousarray(np.flipud(lut[cells]))


def save_montage(
    envs: Sequence[Environment], out_path: str | os.PathLike[str], *, columns: int | None = None,
    tile_px: int = 300, dpi: int = 100,
) -> Path:
    """Write a PNG montage of ``envs``, each tile titled name / family / area / rooms."""
    if not envs:
        raise ConfigError("montage: no environment to show")
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    n = len(envs)
    cols = columns or int(math.ceil(math.sqrt(n)))
    rows = int(math.ceil(n / cols))
    inch = tile_px / dpi
    fig, axes = plt.subplots(rows, cols, figsize=(cols * inch, rows * inch * 1.08), dpi=dpi, squeeze=False)
    for ax in axes.ravel():
        ax.axis("off")
    for ax, env in zip(axes.ravel(), envs):
        img = environment_image(env, max_side_px=tile_px * 2)
        w_m, h_m = env.grid.extent_m
        ax.imshow(img, interpolation="nearest", extent=(0.0, w_m, 0.0, h_m))
        fam = env.metadata.get("family", "imported")
        rooms = env.metadata.get("n_rooms", "?")
        ax.set_title(f"{env.name}\n{fam} {env.free_area_m2:,.0f} m² {rooms} rooms ({w_m:.0f}x{h_m:.0f} m)",
                     fontsize=6)
        r, c = env.grid.world_to_cell(env.start.x, env.start.y)
        ax.plot([(float(c) + 0.5) * env.resolution_m], [(float(r) + 0.5) * env.resolution_m],
                marker="o", color="tab:red", markersize=2)
    fig.tight_layout(pad=0.3)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    plt.close(fig)
    out = Path(out_path)
    atomic_write_bytes(out, buf.getvalue())
    return out
