"""Pictures of exploration runs: a PNG strip of snapshots and an animated GIF (Pillow).

Maps are drawn like image map files: +y up (the last row on top), free white,
occupied black, unknown grey; the trajectory driven so far in red, the robot as a
blue dot, and the time written in each panel's corner.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from PIL import Image, ImageDraw

from mapcomplete._io import atomic_open
from mapcomplete._validation import check_int_at_least
from mapcomplete.errors import SimulationError
from mapcomplete.grid import Cell, OccupancyGrid
from mapcomplete.sim.run import ExplorationRun, Snapshot

__all__ = ["render_snapshot", "render_strip", "render_gif", "render_run"]

_COLOURS = np.zeros((len(Cell), 3), np.uint8)
_COLOURS[int(Cell.UNKNOWN)] = (160, 160, 160)
_COLOURS[int(Cell.FREE)] = (255, 255, 255)
_COLOURS[int(Cell.OCCUPIED)] = (0, 0, 0)


def _window(run: ExplorationRun, margin_cells: int = 10) -> tuple[int, int, int, int]:
    boxes = [b for b in (s.grid.known_bbox() for s in run.snapshots) if b is not None]
    grid = run.snapshots[-1].grid
    if not boxes:
        return (0, grid.height, 0, grid.width)
    arr = np.array(boxes)
    return (max(0, int(arr[:, 0].min()) - margin_cells), min(grid.height, int(arr[:, 1].max()) + margin_cells),
            max(0, int(arr[:, 2].min()) - margin_cells), min(grid.width, int(arr[:, 3].max()) + margin_cells))


def _to_pixels(grid: OccupancyGrid, xy: NDArray[np.float64], window: tuple[int, int, int, int],
               scale: float) -> list[tuple[float, float]]:
    _, r1, c0, _ = window
    if xy.shape[0] == 0:
        return []
    o = grid.origin
    cy, sy = np.cos(o.yaw), np.sin(o.yaw)
    dx, dy = xy[:, 0] - o.x, xy[:, 1] - o.y
    u = (cy * dx + sy * dy) / grid.resolution_m
    v = (-sy * dx + cy * dy) / grid.resolution_m
    px = (u - c0) * scale
    py = (r1 - v) * scale
    return list(zip(px.tolist(), py.tolist()))


def render_snapshot(snapshot: Snapshot, trajectory: NDArray[np.float64] | None = None, *,
                    window: tuple[int, int, int, int] | None = None, scale: float = 1.0) -> Image.Image:
    """One snapshot as an RGB image, with the trajectory rows whose time is <= the snapshot's."""
    grid = snapshot.grid
    r0, r1, c0, c1 = window if window is not None else (0, grid.height, 0, grid.width)
    rgb = _COLOURS[grid.cells[r0:r1, c0:c1]][::-1]
    img = Image.fromarray(np.ascontiguousarray(rgb), "RGB")
    if scale != 1.0:
        img = img.resize((max(1, round(img.width * scale)), max(1, round(img.height * scale))), Image.NEAREST)
    draw = ImageDraw.Draw(img)
    win = (r0, r1, c0, c1)
    if trajectory is not None and len(trajectory):
        past = trajectory[trajectory[:, 2] <= snapshot.time_s + 1e-9]
        pts = _to_pixels(grid, past[:, :2], win, scale)
        if len(pts) >= 2:
            draw.line(pts, fill=(220, 30, 30), width=max(1, round(scale)))
    (px, py), = _to_pixels(grid, np.array([[snapshot.pose.x, snapshot.pose.y]]), win, scale)
    rad = max(2.0, 3.0 * scale)
    draw.ellipse([px - rad, py - rad, px + rad, py + rad], fill=(30, 60, 220))
    minutes = snapshot.time_s / 60.0
    draw.text((3, 2), f"t={minutes:.1f} min A={snapshot.area_fraction:.2f}", fill=(0, 110, 0))
    return img


def _scale_for(window: tuple[int, int, int, int], panel_px: int) -> float:
    r0, r1, c0, c1 = window
    return panel_px / max(r1 - r0, c1 - c0)


def _pick(n: int, k: int) -> list[int]:
    if n <= k:
        return list(range(n))
    return sorted({int(round(i)) for i in np.linspace(0, n - 1, k)})


def render_strip(run: ExplorationRun, path: str | os.PathLike[str], *, max_panels: int = 8,
                 panel_px: int = 320) -> Path:
    """Write a PNG with up to ``max_panels`` snapshots (evenly chosen, first and last included)."""
    if not run.snapshots:
        raise SimulationError("render_strip: the run has no snapshot")
    k = check_int_at_least("max_panels", max_panels, 1, exc=SimulationError)
    px = check_int_at_least("panel_px", panel_px, 16, exc=SimulationError)
    win = _window(run)
    scale = _scale_for(win, px)
    panels = [render_snapshot(run.snapshots[i], run.trajectory, window=win, scale=scale)
              for i in _pick(len(run.snapshots), k)]
    gap = 6
    width = sum(p.width for p in panels) + gap * (len(panels) - 1)
    strip = Image.new("RGB", (width, max(p.height for p in panels)), (255, 255, 255))
    x = 0
    for p in panels:
        strip.paste(p, (x, 0))
        x += p.width + gap
    out = Path(path)
    with atomic_open(out, "wb") as fh:
        strip.save(fh, format="PNG")
    return out


def render_gif(run: ExplorationRun, path: str | os.PathLike[str], *, max_frames: int = 120,
               panel_px: int = 400, frame_ms: int = 150) -> Path:
    """Write an animated GIF of the snapshots (at most ``max_frames``, evenly chosen)."""
    if not run.snapshots:
        raise SimulationError("render_gif: the run has no snapshot")
    k = check_int_at_least("max_frames", max_frames, 1, exc=SimulationError)
    px = check_int_at_least("panel_px", panel_px, 16, exc=SimulationError)
    ms = check_int_at_least("frame_ms", frame_ms, 10, exc=SimulationError)
    win = _window(run)
    scale = _scale_for(win, px)
    frames = [render_snapshot(run.snapshots[i], run.trajectory, window=win, scale=scale).convert(
        "P", palette=Image.ADAPTIVE, colors=32) for i in _pick(len(run.snapshots), k)]
    durations = [ms] * len(frames)
    durations[-1] = ms * 8  # linger on the final map
    out = Path(path)
    with atomic_open(out, "wb") as fh:
        frames[0].save(fh, format="GIF", save_all=True, append_images=frames[1:], duration=durations, loop=0)
    return out


def render_run(run: ExplorationRun, out_dir: str | os.PathLike[str], *, stem: str = "run") -> dict[str, Path]:
    """Write ``STEM_strip.png`` and ``STEM.gif`` into ``out_dir``; returns their paths."""
    d = Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    return {"strip": render_strip(run, d / f"{stem}_strip.png"), "gif": render_gif(run, d / f"{stem}.gif")}
