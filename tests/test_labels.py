"""Label rule of the data set: hand-made maps with known answers, and grid DBSCAN == sklearn."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.cluster import DBSCAN

from handmade_maps import walled_room
from mapcomplete.dataset.labels import (
    DEFAULT_MIN_SAMPLES,
    LabelRule,
    SnapshotLabel,
    area_fraction,
    dbscan_grid_labels,
    label_snapshot,
    largest_cluster_cells,
)
from mapcomplete.errors import DatasetError
from mapcomplete.grid import Cell

U, F, O = int(Cell.UNKNOWN), int(Cell.FREE), int(Cell.OCCUPIED)


def _building(rows: int = 30, cols: int = 40) -> tuple[np.ndarray, np.ndarray]:
    """A walled rectangle: truth-free interior (rows-2)*(cols-2) cells, fully mapped copy."""
    return walled_room(rows, cols)


def test_area_fraction_by_hand() -> None:
    truth = np.array(
        [
            [0, 1, 1, 1, 0],
            [0, 1, 1, 1, 0],
            [0, 1, 1, 0, 0],
        ],
        bool,
    )  # 8 truth-free cells
    partial = np.array(
        [
            [F, F, U, O, O],  # (0,1) free, (0,2) unknown, (0,3) occupied -> 2 known
            [U, U, F, U, F],  # (1,2) known -> 1 known; (1,4) is not truth-free
            [O, O, U, U, U],  # (2,1) occupied counts as known -> 1 known
        ],
        np.uint8,
    )
    assert area_fraction(partial, truth) == 4 / 8
    lab = label_snapshot(partial, truth, resolution_m=0.5)
    assert lab.area_fraction == 0.5
    assert lab.explored is False  # 0.5 < alpha
    assert lab.label == "not-explored"


def test_one_missing_room_is_not_explored() -> None:
    truth, partial = _building()
    partial[10:25, 20:35] = U  # a 15 x 15 room (2.25 m² at 0.1 m) never seen
    lab = label_snapshot(partial, truth, resolution_m=0.1)
    n_truth = 28 * 38
    assert lab.area_fraction == (n_truth - 225) / n_truth  # 0.788 >= alpha
    assert lab.largest_cluster_m2 == pytest.approx(2.25)
    assert lab.explored is False


def test_scattered_small_corners_are_explored() -> None:
    truth, partial = _building()
    for r0, c0 in ((1, 1), (1, 36), (26, 1), (26, 36), (14, 18)):
        partial[r0 : r0 + 3, c0 : c0 + 3] = U  # five 3x3 pockets, 0.09 m² each
    lab = label_snapshot(partial, truth, resolution_m=0.1)
    assert lab.area_fraction == (28 * 38 - 45) / (28 * 38)
    assert lab.largest_cluster_m2 == pytest.approx(0.09)
    assert lab.explored is True
    assert lab.label == "explored"


def test_low_area_fraction_is_not_explored_whatever_the_clusters() -> None:
    truth = np.ones((20, 20), bool)
    partial = np.full((20, 20), F, np.uint8)
    partial[::2, ::2] = U  # 100 isolated unknown cells: A_t = 0.75, every cell is DBSCAN noise
    lab = label_snapshot(partial, truth, resolution_m=0.1)
    assert lab == SnapshotLabel(area_fraction=0.75, largest_cluster_m2=0.0, explored=True)
    lab = label_snapshot(partial, truth, resolution_m=0.1, alpha=0.8)
    assert lab == SnapshotLabel(area_fraction=0.75, largest_cluster_m2=0.0, explored=False)
    # Half unknown in one block, with beta so large that no cluster can exceed it.
    partial = np.full((20, 20), F, np.uint8)
    partial[:10] = U
    lab = label_snapshot(partial, truth, resolution_m=0.1, beta_m2=1e6)
    assert lab.area_fraction == 0.5
    assert lab.explored is False


def test_all_unknown_and_fully_known() -> None:
    truth, full = _building(12, 10)
    lab = label_snapshot(np.zeros_like(full), truth, resolution_m=0.5)
    assert lab == SnapshotLabel(area_fraction=0.0, largest_cluster_m2=10 * 8 * 0.25, explored=False)
    lab = label_snapshot(full, truth, resolution_m=0.5)
    assert lab == SnapshotLabel(area_fraction=1.0, largest_cluster_m2=0.0, explored=True)


def test_thresholds_are_strict_as_in_the_rule() -> None:
    # A_t == alpha is not "< alpha"; a cluster of exactly beta is not "> beta".
    truth = np.ones((10, 10), bool)
    partial = np.full((10, 10), F, np.uint8)
    partial[0:2, 0:2] = U  # 4 cells * 0.25 m² = 1.0 m² exactly at 0.5 m
    lab = label_snapshot(partial, truth, resolution_m=0.5, alpha=0.96, min_samples=4)
    assert lab == SnapshotLabel(area_fraction=0.96, largest_cluster_m2=1.0, explored=True)
    partial[2, 0] = U  # 5 cells: 1.25 m² > beta
    lab = label_snapshot(partial, truth, resolution_m=0.5, min_samples=4)
    assert lab.largest_cluster_m2 == 1.25
    assert lab.explored is False


def test_min_samples_makes_thin_slivers_noise() -> None:
    truth, partial = _building(12, 204)
    partial[5, 2:202] = U  # a one-cell-wide, 200-cell (2 m²) sliver along a wall
    assert DEFAULT_MIN_SAMPLES == 5
    lab = label_snapshot(partial, truth, resolution_m=0.1)
    assert lab.largest_cluster_m2 == 0.0  # each cell has 3 neighbours within eps: noise
    assert lab.explored is True
    lab = label_snapshot(partial, truth, resolution_m=0.1, min_samples=1)
    assert lab.largest_cluster_m2 == pytest.approx(2.0)
    assert lab.explored is False


def test_eps_in_metres_bridges_gaps() -> None:
    truth = np.ones((12, 12), bool)
    partial = np.full((12, 12), F, np.uint8)
    partial[0:10, 0:3] = U  # 30 cells
    partial[0:10, 5:8] = U  # 30 cells, two columns apart from the first block
    kw = {"resolution_m": 0.25, "min_samples": 1, "beta_m2": 2.0}
    assert label_snapshot(partial, truth, **kw).largest_cluster_m2 == 30 * 0.0625
    # eps = 0.8 m = 3.2 cells reaches across the two-cell gap: one cluster of 60 cells.
    lab = label_snapshot(partial, truth, eps_m=0.8, **kw)
    assert lab.largest_cluster_m2 == 60 * 0.0625
    assert lab.explored is False


@pytest.mark.parametrize("eps_cells", [0.9, 1.2, 1.5, 2.3, 3.1])
@pytest.mark.parametrize("min_samples", [1, 3, 5, 9])
def test_grid_dbscan_equals_sklearn(eps_cells: float, min_samples: int) -> None:
    rng = np.random.default_rng(int(eps_cells * 10) * 100 + min_samples)
    for _ in range(12):
        rows, cols = rng.integers(1, 30, size=2)
        density = rng.uniform(0.05, 0.9)
        mask = rng.random((rows, cols)) < density
        if rng.random() < 0.5:  # add a solid blob, as an unexplored room would be
            r0, c0 = rng.integers(0, rows), rng.integers(0, cols)
            mask[r0 : r0 + 8, c0 : c0 + 6] = True
        grid_lab = dbscan_grid_labels(mask, eps_cells=eps_cells, min_samples=min_samples)
        assert (grid_lab[~mask] == -1).all()
        if not mask.any():
            continue
        pts = np.argwhere(mask).astype(np.float64)
        sk = DBSCAN(eps=eps_cells, min_samples=min_samples).fit(pts).labels_
        np.testing.assert_array_equal(grid_lab[mask], sk)  # row-major order on both sides
        expect = int(np.bincount(sk[sk >= 0]).max()) if (sk >= 0).any() else 0
        assert largest_cluster_cells(mask, eps_cells=eps_cells, min_samples=min_samples) == expect
        got = largest_cluster_cells(mask, eps_cells=eps_cells, min_samples=min_samples, method="sklearn")
        assert got == expect


def test_label_methods_agree_on_random_partial_maps() -> None:
    rng = np.random.default_rng(7)
    for _ in range(20):
        truth = rng.random((25, 25)) < 0.8
        truth[0, 0] = True
        partial = rng.choice([U, F, O], size=(25, 25), p=[0.3, 0.6, 0.1]).astype(np.uint8)
        a = label_snapshot(partial, truth, resolution_m=0.1, alpha=0.5, beta_m2=0.05)
        b = label_snapshot(partial, truth, resolution_m=0.1, alpha=0.5, beta_m2=0.05, method="sklearn")
        assert a == b


def test_label_rule_round_trip_and_apply() -> None:
    rule = LabelRule(alpha=0.6, beta_m2=2.0, eps_m=0.3, min_samples=3)
    assert LabelRule.from_dict(rule.to_dict()) == rule
    assert rule.eps_for(0.05) == 0.3
    assert LabelRule().eps_for(0.05) == pytest.approx(0.075)
    truth, full = _building(8, 8)
    assert rule.label(full, truth, resolution_m=0.1) == SnapshotLabel(1.0, 0.0, True)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"alpha": 1.5}, "alpha"),
        ({"beta_m2": -1.0}, "beta_m2"),
        ({"eps_m": 0.0}, "eps_m"),
        ({"min_samples": 0}, "min_samples"),
        ({"resolution_m": -0.1}, "resolution_m"),
        ({"method": "kmeans"}, "method"),
    ],
)
def test_bad_parameters_raise(kwargs: dict[str, object], match: str) -> None:
    truth, full = _building(6, 6)
    args: dict[str, object] = {"resolution_m": 0.1, **kwargs}
    with pytest.raises(DatasetError, match=match):
        label_snapshot(full, truth, **args)  # type: ignore[arg-type]


def test_bad_inputs_raise() -> None:
    truth, full = _building(6, 6)
    with pytest.raises(DatasetError, match="shape"):
        label_snapshot(full[:5], truth, resolution_m=0.1)
    with pytest.raises(DatasetError, match="no free cell"):
        label_snapshot(full, np.zeros_like(truth), resolution_m=0.1)
    with pytest.raises(DatasetError, match="bool"):
        label_snapshot(full, truth.astype(np.uint8), resolution_m=0.1)
    with pytest.raises(DatasetError, match="Cell values"):
        label_snapshot(full + 5, truth, resolution_m=0.1)


def _spiral(n: int) -> np.ndarray:
    """A one-cell-wide square spiral of side n (one cluster that folds back many times)."""
    m = np.zeros((n, n), bool)
    r0, c0, r1, c1 = 0, 0, n - 1, n - 1
    while r0 <= r1 and c0 <= c1:
        m[r0, c0 : c1 + 1] = True
        m[r0 : r1 + 1, c1] = True
        m[r1, c0 : c1 + 1] = True
        m[r0 + 2 : r1 + 1, c0] = True
        r0, c0, r1, c1 = r0 + 2, c0 + 2, r1 - 2, c1 - 2
        if r0 <= r1:
            m[r0, c0 - 1] = True  # the turn into the next ring
    return m


@pytest.mark.parametrize("min_samples", [1, 2, 3, 4, 5, 9])
def test_block3_kernel_equals_general_kernel(min_samples: int) -> None:
    """The raster union-find kernel of the 1.5-cell radius gives the general kernel's clusters."""
    from mapcomplete.dataset.labels import _dbscan_block3_sizes, _dbscan_grid, _disk_offsets

    rng = np.random.default_rng(100 + min_samples)
    masks = [rng.random(tuple(rng.integers(1, 60, size=2))) < rng.uniform(0.1, 0.95) for _ in range(60)]
    w = np.zeros((9, 17), bool)  # a "W": three arms joined only at the bottom row, found late
    w[:, [0, 8, 16]] = True
    w[-1, :] = True
    rows_apart = np.zeros((40, 30), bool)  # rows without a masked cell between (the kernel skips them)
    rows_apart[[0, 3, 4, 17, 39], 5:25] = True
    rows_apart[18, ::2] = True
    masks += [w, _spiral(31), np.ones((1, 1), bool), np.zeros((4, 5), bool), np.ones((7, 3), bool), rows_apart]
    for mask in masks:
        expect = _dbscan_grid(mask, _disk_offsets(1.5), min_samples, False)[1]
        np.testing.assert_array_equal(_dbscan_block3_sizes(mask, min_samples), expect)


def test_block3_kernel_grows_its_label_and_border_lists() -> None:
    """Over 4,096 provisional labels and border cells (the lists start that long and grow on
    demand): the general kernel's clusters still, sizes and order."""
    from mapcomplete.dataset.labels import _dbscan_block3_sizes, _dbscan_grid, _disk_offsets

    mask = np.zeros((400, 240), bool)
    mask[:300:3, ::3] = True  # 8,000 isolated cells: with min_samples 1 each is a cluster of its own
    mask[300:, :] = np.random.default_rng(5).random((100, 240)) < 0.35  # border cells at min_samples 4
    for min_samples in (1, 4):
        expect = _dbscan_grid(mask, _disk_offsets(1.5), min_samples, False)[1]
        got = _dbscan_block3_sizes(mask, min_samples)
        np.testing.assert_array_equal(got, expect)
    assert _dbscan_block3_sizes(mask, 1).shape[0] > 4096


def test_block3_kernel_by_hand() -> None:
    # two blobs the border cell between them could join; it goes to the first (upper-left) one
    mask = np.array(
        [
            [1, 1, 0, 0, 0],
            [1, 1, 0, 0, 0],
            [0, 0, 1, 0, 0],
            [0, 0, 0, 1, 1],
            [0, 0, 0, 1, 1],
        ],
        bool,
    )
    from mapcomplete.dataset.labels import _dbscan_block3_sizes

    # min_samples 4: the blobs' cells are core (4 in their 3 x 3), the centre has 3 -> border
    np.testing.assert_array_equal(_dbscan_block3_sizes(mask, 4), [5, 4])
    # min_samples 3: the centre is core too and joins everything
    np.testing.assert_array_equal(_dbscan_block3_sizes(mask, 3), [9])
    assert largest_cluster_cells(_spiral(31), eps_cells=1.5, min_samples=3) == int(_spiral(31).sum())
