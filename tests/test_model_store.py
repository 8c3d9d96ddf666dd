"""A tiny hand-made data set for the model tests (no simulator), and checks of it.

Each environment is a square of four rooms (outer walls, a cross of inner walls with
doors). A run reveals the rooms one by one: snapshot k shows the first k+1 rooms, so the
first snapshots miss whole rooms (not-explored) and the last is complete (explored).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from mapcomplete.dataset.store import (
    DatasetStore,
    RunRecord,
    manifest_rows,
    write_manifest,
    write_metadata,
    write_run,
)
from mapcomplete.grid import Cell, Pose2D

RES_M = 0.1


def four_rooms(side: int) -> NDArray[np.uint8]:
    """A side x side full map: walls on the border and a cross of walls with a door in each arm."""
    g = np.full((side, side), int(Cell.FREE), np.uint8)
    g[0, :] = g[-1, :] = g[:, 0] = g[:, -1] = int(Cell.OCCUPIED)
    m = side // 2
    g[m, :] = int(Cell.OCCUPIED)
    g[:, m] = int(Cell.OCCUPIED)
    q = side // 4
    for r, c in ((m, q), (m, m + q), (q, m), (m + q, m)):  # doors
        g[r, c] = int(Cell.FREE)
    return g


def reveal(full: NDArray[np.uint8], rooms: int) -> NDArray[np.uint8]:
    """The partial map with the first ``rooms`` (1..4) quadrants known, the rest unknown."""
    side = full.shape[0]
    m = side // 2
    quads = [(slice(0, m + 1), slice(0, m + 1)), (slice(0, m + 1), slice(m, side)),
             (slice(m, side), slice(m, side)), (slice(m, side), slice(0, m + 1))]
    out = np.zeros_like(full)
    for rs, cs in quads[:rooms]:
        out[rs, cs] = full[rs, cs]
    return out


def make_tiny_store(root: Path, *, envs: int = 6, runs_per_env: int = 2, seed: int = 0) -> DatasetStore:
    """Write a data set of ``envs`` four-room environments (sides 24..40 cells) under ``root``."""
    rng = np.random.default_rng(seed)
    splits = ["train", "train", "train", "train", "val", "test"]
    rows = []
    for e in range(envs):
        side = int(rng.integers(24, 41))
        full = four_rooms(side)
        free_truth = full == int(Cell.FREE)
        for r in range(runs_per_env):
            snaps = [reveal(full, k) for k in (1, 2, 3, 4, 4)]
            snaps[-1] = snaps[-1].copy()
            # a few scattered unknown cells left in the complete map: still explored
            pick = rng.choice(side * side, size=4, replace=False)
            snaps[-1].flat[pick] = int(Cell.UNKNOWN)
            cells = np.stack(snaps)
            known = cells != int(Cell.UNKNOWN)
            area = (known & free_truth).reshape(len(snaps), -1).sum(1) / free_truth.sum()
            explored = area >= 0.95
            rec = RunRecord(
                env=f"env{e:02d}", run=r, seed=seed * 100 + e * 10 + r, resolution_m=RES_M,
                origin=Pose2D(0.0, 0.0, 0.0), cells=cells,
                times_s=np.arange(len(snaps), dtype=np.float64) * 600.0,
                poses=np.zeros((len(snaps), 3)), distance_m=np.arange(len(snaps), dtype=np.float64),
                n_frontiers=np.zeros(len(snaps), np.int64), area_fraction=area,
                largest_cluster_m2=np.where(explored, 0.0, 4.0), explored=explored,
                T_s=2400.0, t_bar_s=float(np.flatnonzero(explored)[0] * 600.0),
            )
            write_run(root, rec)
            rows.extend(manifest_rows(rec, split=splits[e % len(splits)]))
    write_manifest(root, rows)
    write_metadata(root, {"generator": "tests/test_model_store.py", "seed": seed, "envs": envs})
    return DatasetStore(root)


def test_tiny_store_has_both_classes_in_every_split(tmp_path: Path) -> None:
    store = make_tiny_store(tmp_path)
    for split in ("train", "val", "test"):
        labels = {r.explored for r in store.rows(split)}
        assert labels == {True, False}, split
    assert store.splits() == ["test", "train", "val"]


def test_reveal_one_room_of_a_24_cell_map() -> None:
    full = four_rooms(24)
    part = reveal(full, 1)
    assert (part[:13, :13] == full[:13, :13]).all()
    assert (part[13:, :] == int(Cell.UNKNOWN)).all() and (part[:, 13:] == int(Cell.UNKNOWN)).all()
