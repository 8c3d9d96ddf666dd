"""Compact snapshots (two bits a cell, known box only) and the streamed npz writer (issue 18, memory)."""

from __future__ import annotations

import io

import numpy as np
import pytest

from mapcomplete._io import StreamedArray, atomic_save_npz
from mapcomplete.errors import SimulationError
from mapcomplete.grid import OccupancyGrid, Pose2D
from mapcomplete.sim.snapshot import PackedCells, Snapshot


def _padded(cells: np.ndarray, pad: int) -> np.ndarray:
    big = np.zeros((cells.shape[0] + 2 * pad, cells.shape[1] + 2 * pad), np.uint8)
    big[pad : pad + cells.shape[0], pad : pad + cells.shape[1]] = cells
    return big


def test_pack_and_windows_match_the_plain_cells() -> None:
    rng = np.random.default_rng(0)
    for _ in range(300):
        rows, cols = (int(v) for v in rng.integers(1, 30, 2))
        r0 = int(rng.integers(0, rows + 1))
        r1 = int(rng.integers(r0, rows + 1))
        c0 = int(rng.integers(0, cols + 1))
        c1 = int(rng.integers(c0, cols + 1))
        cells = np.zeros((rows, cols), np.uint8)
        cells[r0:r1, c0:c1] = rng.integers(0, 3, (r1 - r0, c1 - c0))
        packed = PackedCells(cells, (r0, r1, c0, c1))
        assert packed.nbytes == (r1 - r0) * ((c1 - c0 + 3) // 4)
        np.testing.assert_array_equal(packed.unpack(), cells)
        # any window, reaching outside the map too (UNKNOWN there)
        wr0 = int(rng.integers(-4, rows + 4))
        wr1 = int(rng.integers(wr0, rows + 6))
        wc0 = int(rng.integers(-4, cols + 4))
        wc1 = int(rng.integers(wc0, cols + 6))
        big = _padded(cells, 10)
        want = big[wr0 + 10 : wr1 + 10, wc0 + 10 : wc1 + 10]
        np.testing.assert_array_equal(packed.window(wr0, wr1, wc0, wc1), want)
        out = np.full(want.shape, 7, np.uint8)
        assert packed.window(wr0, wr1, wc0, wc1, out=out) is out
        np.testing.assert_array_equal(out, want)
        part = PackedCells.from_part(cells[r0:r1, c0:c1], r0, c0, (rows, cols))
        np.testing.assert_array_equal(part.unpack(), cells)


def test_packed_cells_refuse_bad_boxes_and_are_immutable() -> None:
    cells = np.zeros((4, 5), np.uint8)
    with pytest.raises(SimulationError, match="not inside"):
        PackedCells(cells, (0, 5, 0, 5))
    with pytest.raises(SimulationError, match="do not fit"):
        PackedCells.from_part(cells, 1, 0, (4, 5))
    p = PackedCells(cells)
    with pytest.raises(AttributeError):
        p.box = (0, 0, 0, 0)  # type: ignore[misc]
    assert not p.data.flags.writeable
    with pytest.raises(SimulationError, match="out must be"):
        p.window(0, 4, 0, 5, out=np.zeros((4, 4), np.uint8))


def test_snapshot_from_packed_gives_the_grid_and_shares_it_on_replace() -> None:
    rng = np.random.default_rng(1)
    cells = np.zeros((40, 50), np.uint8)
    cells[5:30, 7:44] = rng.integers(0, 3, (25, 37))
    origin = Pose2D(1.0, -2.0, 0.3)
    snap = Snapshot.from_packed(time_s=12.0, cells=PackedCells(cells, (5, 30, 7, 44)), resolution_m=0.05,
                                origin=origin, pose=Pose2D(1.5, 0.5, 0.0), distance_m=3.0, n_frontiers=2,
                                area_fraction=0.4)
    grid = snap.grid
    assert grid == OccupancyGrid(cells, 0.05, origin)
    assert snap.grid is grid  # held by the caller: not rebuilt
    assert snap.shape == (40, 50) and snap.known_box == (5, 30, 7, 44)
    assert snap.resolution_m == 0.05 and snap.origin == origin
    assert snap.nbytes == 25 * 10
    np.testing.assert_array_equal(snap.cells_window(0, 40, 0, 50), cells)
    later = snap.replace(time_s=42.0)
    assert later.time_s == 42.0 and later.packed is snap.packed and later.pose == snap.pose
    with pytest.raises(AttributeError):
        snap.time_s = 1.0  # type: ignore[misc]
    with pytest.raises(SimulationError, match="unknown field"):
        snap.replace(colour="red")
    # a snapshot made from a grid keeps that grid
    plain = Snapshot(time_s=1.0, grid=grid, pose=Pose2D(), distance_m=0.0, n_frontiers=0, area_fraction=0.0)
    assert plain.grid is grid and plain.packed is None and plain.known_box == grid.known_bbox()
    np.testing.assert_array_equal(plain.cells_window(5, 30, 7, 44), cells[5:30, 7:44])
    assert plain.replace(time_s=3.0).grid is grid
    # pickled and copied like the dataclass it replaced
    import copy
    import pickle

    for s in (snap, plain):
        back = pickle.loads(pickle.dumps(s))
        assert back.grid == s.grid and back.time_s == s.time_s and back.pose == s.pose
        assert copy.deepcopy(s).grid == s.grid
    assert pickle.loads(pickle.dumps(snap.packed)).box == snap.packed.box  # type: ignore[union-attr]


def test_streamed_npz_is_the_same_file_as_savez_compressed(tmp_path) -> None:
    rng = np.random.default_rng(2)
    stack = rng.integers(0, 3, (5, 33, 47)).astype(np.uint8)
    other = {"times_s": np.arange(5, dtype=np.float64), "name": np.array("run")}
    atomic_save_npz(tmp_path / "whole.npz", cells=stack, **other)
    atomic_save_npz(tmp_path / "parts.npz", cells=StreamedArray(stack.shape, np.uint8, lambda: iter(stack)), **other)
    assert (tmp_path / "whole.npz").read_bytes() == (tmp_path / "parts.npz").read_bytes()
    with np.load(tmp_path / "parts.npz") as z:
        np.testing.assert_array_equal(z["cells"], stack)
    # parts of several frames, and wrong counts refused (no file left behind)
    atomic_save_npz(tmp_path / "chunks.npz", cells=StreamedArray(stack.shape, np.uint8, lambda: (stack[:2], stack[2:])))
    with np.load(io.BytesIO((tmp_path / "chunks.npz").read_bytes())) as z:
        np.testing.assert_array_equal(z["cells"], stack)
    with pytest.raises(ValueError, match="needs 5"):
        atomic_save_npz(tmp_path / "short.npz", cells=StreamedArray(stack.shape, np.uint8, lambda: iter(stack[:4])))
    with pytest.raises(ValueError, match="more parts"):
        atomic_save_npz(tmp_path / "long.npz", cells=StreamedArray((4, 33, 47), np.uint8, lambda: iter(stack)))
    assert not (tmp_path / "short.npz").exists() and not (tmp_path / "long.npz").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["chunks.npz", "parts.npz", "whole.npz"]


def test_run_length_member_is_plain_deflate_written_with_z_rle(tmp_path) -> None:
    import zipfile
    import zlib

    rng = np.random.default_rng(3)
    stack = np.zeros((4, 60, 80), np.uint8)  # maps: long runs of one state, a few changes
    for k in range(4):
        stack[k, : 15 * (k + 1)] = 1
        stack[k, rng.integers(0, 60, 30), rng.integers(0, 80, 30)] = 2
    atomic_save_npz(tmp_path / "rle.npz", cells=StreamedArray(stack.shape, np.uint8, lambda: iter(stack), run_length=True))
    with np.load(tmp_path / "rle.npz") as z:
        np.testing.assert_array_equal(z["cells"], stack)
    with zipfile.ZipFile(tmp_path / "rle.npz") as zf:
        assert zf.testzip() is None
        info = zf.getinfo("cells.npy")
        raw = zf.read("cells.npy")
    # the member's deflate stream is zlib's Z_RLE one (the swap happened on this Python)
    co = zlib.compressobj(1, zlib.DEFLATED, -15, 8, zlib.Z_RLE)
    rle_size = len(co.compress(raw) + co.flush())
    co = zlib.compressobj(zlib.Z_DEFAULT_COMPRESSION, zlib.DEFLATED, -15)
    default_size = len(co.compress(raw) + co.flush())
    assert rle_size != default_size
    assert info.compress_size == rle_size
