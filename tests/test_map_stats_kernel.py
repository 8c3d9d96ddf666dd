"""The map statistics' numba kernel (``grid._kernels``) against its slow reference."""

from __future__ import annotations

import numpy as np
import pytest

from mapcomplete.grid import Cell, OccupancyGrid
from mapcomplete.grid._kernels import frontier_groups_and_pockets
from mapcomplete.grid.stats import MAP_V3, map_stats_vector
from reference_map_stats import frontier_groups_and_pockets as reference

F, O, U = int(Cell.FREE), int(Cell.OCCUPIED), int(Cell.UNKNOWN)


def _kernel(box: np.ndarray, edges: tuple[bool, bool, bool, bool]):
    return frontier_groups_and_pockets(np.ascontiguousarray(box, dtype=np.uint8), F, U, *edges)


def _random_box(rng: np.random.Generator, shape: tuple[int, int], p: tuple[float, float, float],
                blobs: int) -> np.ndarray:
    """Cells drawn per cell with probabilities ``p`` (free, occupied, unknown), then a few
    rectangles of one kind painted over them (rooms, walls, unseen regions)."""
    box = rng.choice(np.array([F, O, U], np.uint8), size=shape, p=p)
    for _ in range(blobs):
        r0, c0 = rng.integers(0, shape[0]), rng.integers(0, shape[1])
        box[r0:r0 + rng.integers(1, 12), c0:c0 + rng.integers(1, 12)] = rng.choice([F, O, U])
    return box


def _cases():
    rng = np.random.default_rng(7)
    out = []
    for shape in ((1, 1), (1, 9), (9, 1), (2, 2), (7, 5), (31, 40), (64, 64)):
        for p in ((0.6, 0.1, 0.3), (0.3, 0.2, 0.5), (0.85, 0.05, 0.1), (0.1, 0.1, 0.8), (1.0, 0.0, 0.0)):
            for blobs in (0, 6):
                edges = tuple(bool(v) for v in rng.integers(0, 2, 4))
                out.append((_random_box(rng, shape, p, blobs), edges))
    return out


@pytest.mark.parametrize("case", range(len(_cases())))
def test_kernel_equals_the_reference(case):
    box, edges = _cases()[case]
    labels, groups, pockets, n_free, n_unknown, cells = _kernel(box, edges)
    ref_labels, ref_groups, ref_pockets, ref_free, ref_unknown, ref_cells = reference(box, *edges)
    np.testing.assert_array_equal(labels, ref_labels)  # the same groups, numbered the same way
    np.testing.assert_array_equal(cells, ref_cells)
    np.testing.assert_array_equal(groups, ref_groups)
    np.testing.assert_array_equal(pockets, ref_pockets)  # the same pockets, in label order
    assert (n_free, n_unknown) == (ref_free, ref_unknown)


def test_by_hand():
    # two frontier groups (an 8-connected diagonal pair counts as one), one inner pocket at a
    # frontier, one border pocket; the box's outside is known on every side
    box = np.array([
        [O, O, O, O, O, O],
        [O, F, F, U, F, O],
        [O, F, O, O, F, O],
        [O, O, O, O, O, U],
    ], np.uint8)
    labels, groups, pockets, n_free, n_unknown, _ = _kernel(box, (False, False, False, False))
    assert (n_free, n_unknown) == (5, 2)
    np.testing.assert_array_equal(labels, [
        [0, 0, 0, 0, 0, 0],
        [0, 0, 1, 0, 2, 0],
        [0, 0, 0, 0, 0, 0],
        [0, 0, 0, 0, 0, 0],
    ])
    np.testing.assert_array_equal(groups, [0, 1, 1])
    # [cells, on the border, has a free 4-neighbour]
    np.testing.assert_array_equal(pockets, [[1, 0, 1], [1, 1, 0]])
    # unknown beyond the left edge: nothing there is free, so nothing changes; unknown above
    # makes nothing free either (row 0 is occupied)
    assert np.array_equal(_kernel(box, (True, False, True, False))[0], labels)
    # beyond the right edge: the free cell at (1, 4) is not on the edge, so still two groups
    free_edge = box.copy()
    free_edge[1, 5] = F
    lab2, grp2 = _kernel(free_edge, (False, False, False, True))[:2]
    assert grp2.tolist() == [0, 1, 2] and lab2[1, 5] == 2


def test_comb_shaped_pocket_is_one():
    # a comb of unknown cells whose three teeth meet only at the bottom row: one pocket of 14
    # cells (4 + 4 + 4 + 5, less the three shared); the free
    # cells around it are one 8-connected frontier though first seen as three pieces
    box = np.full((6, 7), F, np.uint8)
    box[1:5, 1] = U
    box[1:5, 3] = U
    box[1:5, 5] = U
    box[4, 1:6] = U
    labels, groups, pockets, _, _, _ = _kernel(box, (False,) * 4)
    ref = reference(box, False, False, False, False)
    np.testing.assert_array_equal(labels, ref[0])
    assert groups.tolist() == [0, int((labels == 1).sum())] and pockets.tolist() == [[14, 0, 1]]


def test_empty_and_uniform_boxes():
    for fill in (F, O, U):
        box = np.full((4, 5), fill, np.uint8)
        for edges in ((False,) * 4, (True,) * 4):
            got = _kernel(box, edges)
            ref = reference(box, *edges)
            for a, b in zip(got, ref):
                np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    labels, groups, pockets, n_free, n_unknown, _ = _kernel(np.zeros((0, 0), np.uint8), (False,) * 4)
    assert labels.shape == (0, 0) and groups.tolist() == [0] and pockets.shape == (0, 3)
    assert n_free == n_unknown == 0


def test_statistics_unchanged_on_a_real_looking_map():
    """Every map-v3 value of a map with rooms, doors, pockets and speckle, from the kernel and
    from the reference path, through the public function (the reference path patched in)."""
    import mapcomplete.grid.stats as stats

    rng = np.random.default_rng(3)
    cells = np.full((160, 180), U, np.uint8)
    cells[10:150, 10:170] = O
    for r0, c0, h, w in ((12, 12, 60, 70), (12, 84, 60, 84), (74, 12, 74, 156)):
        cells[r0:r0 + h, c0:c0 + w] = F
    cells[72:74, 30:48] = F  # a 0.9 m door
    cells[100:120, 120:150] = U  # an unseen room
    speck = rng.random(cells.shape) < 0.02
    cells[speck & (cells == F)] = U
    grid = OccupancyGrid(cells, resolution_m=0.05)
    fast = map_stats_vector(grid, version=MAP_V3)
    orig = stats.frontier_groups_and_pockets
    try:
        stats.frontier_groups_and_pockets = lambda box, free, unk, *edges: reference(box, *edges)
        slow = map_stats_vector(grid, version=MAP_V3)
    finally:
        stats.frontier_groups_and_pockets = orig
    np.testing.assert_array_equal(fast, slow)
    assert fast[4] > 0  # frontier length: the test is not of an empty map


@pytest.mark.parametrize("seed", range(12))
def test_opening_equals_two_distance_transforms(seed):
    from mapcomplete.grid._kernels import open_unknown_blocks
    from reference_map_stats import open_unknown_blocks as reference_opening

    rng = np.random.default_rng(seed)
    for _ in range(20):
        h, w = (int(v) for v in rng.integers(1, 40, 2))
        f, rc = int(rng.integers(1, 4)), int(rng.integers(0, 4))
        pad = f * int(rng.integers(0, rc + 4))
        hh, ww = h + 2 * pad, w + 2 * pad
        hh += (-hh) % f
        ww += (-ww) % f
        unknown = rng.random((h, w)) < rng.uniform(0.2, 0.95)
        for _ in range(int(rng.integers(0, 5))):  # known walls and rooms
            r0, c0 = int(rng.integers(0, h)), int(rng.integers(0, w))
            unknown[r0:r0 + int(rng.integers(1, 10)), c0:c0 + int(rng.integers(1, 10))] = bool(rng.integers(0, 2))
        got = open_unknown_blocks(unknown.view(np.uint8), 1, f, pad, hh, ww, rc)
        np.testing.assert_array_equal(got, reference_opening(unknown, f, pad, hh, ww, rc))
        # the same box as map cell codes (known cells FREE or OCCUPIED at random)
        cells = np.where(unknown, U, np.where(rng.random((h, w)) < 0.5, F, O)).astype(np.uint8)
        np.testing.assert_array_equal(open_unknown_blocks(cells, U, f, pad, hh, ww, rc), got)


def test_open_unknown_of_cells_equals_of_box():
    from mapcomplete.grid.doors import OpenUnknown

    rng = np.random.default_rng(3)
    for _ in range(20):
        h, w = (int(v) for v in rng.integers(1, 60, 2))
        cells = rng.choice(np.array([U, F, O], np.uint8), size=(h, w), p=rng.dirichlet([3, 2, 1]))
        for res in (0.02, 0.05, 0.1):
            a = OpenUnknown.of_cells(cells, res)
            b = OpenUnknown.of_box(cells == U, res)
            np.testing.assert_array_equal(a.opened, b.opened)
            assert (a.factor, a.pad, a.box_shape, a.padded_shape) == (b.factor, b.pad, b.box_shape, b.padded_shape)


def test_opening_edge_cases_of_the_distance_transforms():
    from mapcomplete.grid._kernels import open_unknown_blocks
    from reference_map_stats import open_unknown_blocks as reference_opening

    # all unknown, no margin: every block is open; a checkerboard of known cells: no window of
    # 3 x 3 blocks (cut at the frame's edge) is all unknown, so no block is eroded, and the
    # distance transform then finds no eroded block at all and leaves every unknown block open
    checker = (np.add.outer(np.arange(6), np.arange(6)) % 2) == 0
    for unknown in (np.ones((6, 6), bool), checker):
        got = open_unknown_blocks(unknown.view(np.uint8), 1, 1, 0, 6, 6, 1)
        np.testing.assert_array_equal(got, reference_opening(unknown, 1, 0, 6, 6, 1))
        np.testing.assert_array_equal(got, unknown)
    # one known cell in the middle of a 5 x 5 frame, square of 3: the eroded blocks are the
    # 16 on the frame's edge, and their squares cover everything but the known cell
    unknown = np.ones((5, 5), bool)
    unknown[2, 2] = False
    expected = unknown.copy()
    np.testing.assert_array_equal(open_unknown_blocks(unknown.view(np.uint8), 1, 1, 0, 5, 5, 1), expected)
    # a one-block-wide unknown strip between known cells drops out of the opening
    unknown = np.zeros((7, 9), bool)
    unknown[:, 4] = True
    unknown[:, 7:] = True
    got = open_unknown_blocks(unknown.view(np.uint8), 1, 1, 0, 7, 9, 1)
    assert not got[:, 4].any() and got[:, 7:].all()


def test_known_box():
    from mapcomplete.grid._kernels import known_box
    from reference_map_stats import known_box as reference_box

    def fast(cells):
        return known_box(np.ascontiguousarray(cells, np.uint8), U)

    # by hand: the known cells span rows 1-2 and columns 1-3
    cells = np.array([[U, U, U, U, U],
                      [U, F, U, U, U],
                      [U, U, O, F, U],
                      [U, U, U, U, U]], np.uint8)
    assert fast(cells) == (1, 3, 1, 4)
    assert fast(np.full((3, 4), U, np.uint8)) == (0, 0, 0, 0)
    assert fast(np.zeros((0, 5), np.uint8)) == (0, 0, 0, 0)
    for box, _ in _cases():
        assert fast(box) == reference_box(box)
    # rows wider than the 64-cell chunks the kernel reads at once: one known cell at and around
    # the chunk edges, from either end, and sparse random rows
    for w in (63, 64, 65, 128, 129, 200):
        for c in sorted({0, 1, 62, 63, 64, 65, 127, 128, w - 65, w - 64, w - 63, w - 2, w - 1}):
            if 0 <= c < w:
                cells = np.full((3, w), U, np.uint8)
                cells[1, c] = O
                assert fast(cells) == (1, 2, c, c + 1)
    rng = np.random.default_rng(4)
    for _ in range(40):
        h, w = int(rng.integers(1, 6)), int(rng.integers(1, 300))
        cells = np.where(rng.random((h, w)) < 0.01, F, U).astype(np.uint8)
        assert fast(cells) == reference_box(cells)


def test_door_pairs_equal_the_block_maximum_and_dilation():
    from mapcomplete.grid._kernels import door_pairs, frozen_c, label4
    from mapcomplete.grid.doors import OpenUnknown
    from reference_map_stats import door_pairs as reference_pairs

    rng = np.random.default_rng(21)
    n_pairs = 0
    for _ in range(40):
        shape = tuple(int(v) for v in rng.integers(4, 70, 2))
        box = _random_box(rng, shape, (0.55, 0.1, 0.35), 8)
        labels, groups, _, _, _, cells = _kernel(box, (True, True, True, True))
        is_door = rng.random(groups.size) < 0.6
        is_door[0] = False
        for res in (0.02, 0.05, 0.1):
            space = OpenUnknown.of_cells(box, res)
            comp, _ = label4(frozen_c(space.opened, np.bool_))
            for k in (1, 2):
                got = door_pairs(frozen_c(cells, np.int64), frozen_c(labels, np.int32), frozen_c(is_door, np.bool_),
                                 space.factor, space.pad, k, frozen_c(space.opened, np.bool_), frozen_c(comp, np.int32))
                want = reference_pairs(labels, is_door, space.factor, space.pad, k, space.opened, comp)
                assert set(zip(got[0].tolist(), got[1].tolist())) == want
                n_pairs += len(want)
    assert n_pairs > 100  # the cases hold doors next to open space, not only empty answers
