"""Large runs are read and evaluated one map at a time: ``NpzFrames``, ``read_run``'s lazy path
and the evaluation's chunked prediction, each against the whole-array path on the same files.

The real case that needed it: the infinite-corridor SLAM map explored with a 5 m lidar, 722 maps
of 4,473 x 4,965 cells (16 GB decompressed), which an evaluation process read whole and was
killed for (out of memory) on a 24 GB machine.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

import mapcomplete.dataset.store as store_mod
import mapcomplete.evaluation.runner as runner_mod
from mapcomplete._io import NpzFrames, atomic_save_npz, npz_member_nbytes
from mapcomplete.dataset.store import DatasetStore, read_run, write_run
from mapcomplete.errors import DatasetError
from mapcomplete.evaluation import evaluate_dataset
from test_evaluation import known_fraction_predictor, write_tiny_dataset


def stack(n: int = 5, rows: int = 3, cols: int = 4) -> np.ndarray:
    return (np.arange(n * rows * cols) % 3).astype(np.uint8).reshape(n, rows, cols)


def test_frames_read_forward_backward_and_whole(tmp_path: Path) -> None:
    a = stack()
    path = tmp_path / "a.npz"
    atomic_save_npz(path, cells=a, flat=np.arange(4))
    assert npz_member_nbytes(path, "cells") == a.nbytes + 128  # the .npy header is 128 bytes
    f = NpzFrames(path, "cells")
    assert f.shape == (5, 3, 4) and f.dtype == np.uint8 and len(f) == 5
    assert f.nbytes == 12  # one frame
    for i in (0, 1, 4, 2, 0, -1):  # forward, then backward (the stream restarts), negative
        np.testing.assert_array_equal(f[i], a[i])
    np.testing.assert_array_equal(np.asarray(f), a)
    with pytest.raises(IndexError, match="frame 5 of 5"):
        f[5]
    with pytest.raises(ValueError, match="expected a C-ordered 3-D array"):
        NpzFrames(path, "flat")
    f.close()


def test_read_run_lazy_gives_the_same_run(tmp_path: Path) -> None:
    data = write_tiny_dataset(tmp_path / "d")
    file = sorted((data / "runs").rglob("*.npz"))[0]
    whole = read_run(file)
    lazy = read_run(file, max_eager_bytes=0)
    assert isinstance(lazy.cells, NpzFrames) and isinstance(whole.cells, np.ndarray)
    assert lazy.n_snapshots == whole.n_snapshots and lazy.cells.shape == whole.cells.shape
    for i in reversed(range(whole.n_snapshots)):
        np.testing.assert_array_equal(lazy.grid(i).cells, whole.grid(i).cells)
    # written again from the lazy record (streamed): the same cells
    write_run(tmp_path / "again", lazy)
    again = read_run(tmp_path / "again" / file.relative_to(data))
    np.testing.assert_array_equal(again.cells, whole.cells)
    with pytest.raises(DatasetError, match="run file not found"):
        read_run(tmp_path / "none.npz", max_eager_bytes=0)


def figures(res: Any) -> tuple[Any, ...]:
    m = res.maps
    return (m.p_explored.tolist(), m.area_estimate.tolist(),
            {k: [(s.stop_index, s.fired) for s in v] for k, v in res.stops.items()})


def test_evaluation_in_chunks_of_lazily_read_maps_equals_the_whole_run(tmp_path: Path,
                                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    data = write_tiny_dataset(tmp_path / "d")
    crits = ["cnn", "cnn-conservative:theta=0.5:hold_s=600", "sprt:threshold=1:p0=0.5:min_area=0.7",
             "baseline:window_s=1200", "oracle"]
    calls: list[int] = []

    def predictor(grids: Any) -> Any:
        calls.append(len(grids))
        return known_fraction_predictor(grids)

    whole = evaluate_dataset(data, predictor, protocol="batch", criteria=crits)
    assert max(calls) == 6  # one call per run: the longest run has 6 maps
    calls.clear()
    monkeypatch.setattr(store_mod, "EAGER_READ_MAX_BYTES", 0)  # every run file read frame by frame
    monkeypatch.setattr(runner_mod, "_PREDICT_CHUNK_BYTES", 2 * 144)  # two 12 x 12 maps per call
    monkeypatch.setattr(runner_mod, "_PREDICT_CHUNK_MIN", 2)
    assert isinstance(DatasetStore(data).run(sorted(r.file for r in DatasetStore(data).rows())[0]).cells, NpzFrames)
    chunked = evaluate_dataset(data, predictor, protocol="batch", criteria=crits)
    assert max(calls) == 2 and sum(calls) == 20  # 20 maps, two at a time
    assert figures(chunked) == figures(whole)
    assert any(s.fired for s in chunked.stops[next(iter(chunked.stops))])  # the stops are not all empty
