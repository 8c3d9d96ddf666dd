"""The explorer's fast kernels against the plain versions in ``tests/sim_reference.py``.

The regression fixture checks whole runs; these check the kernels one by one, bit for bit,
on random inputs and on the live state of a simulator part way through a run.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mapcomplete.envs import Environment
from mapcomplete.grid import Cell, OccupancyGrid, Pose2D
from mapcomplete.sim import ExplorationSim, LidarConfig, SimConfig
from mapcomplete.sim.kernels import mapping as KM
from mapcomplete.sim.kernels.common import BF_ESCAPE, BF_FREE, BF_TRAV, FRONTIER_TILE
from mapcomplete.sim.kernels.frontiers import group_frontiers, group_frontiers_rows
from mapcomplete.sim.kernels.planning import (
    descend,
    dijkstra,
    frontier_distances_boxed,
    plan_field,
    shortcut_path_usable,
    targets_unreachable,
)
from mapcomplete.sim.kernels.raycast import cast_beams
from mapcomplete.sim.planning import disc_offsets
from sim_reference import (
    block_all,
    block_any,
    frontier_distances,
    group_frontiers_tiled,
    integrate_scan,
    shortcut_path,
)

U, F, O = int(Cell.UNKNOWN), int(Cell.FREE), int(Cell.OCCUPIED)


def _random_blocks(rng: np.random.Generator, shape: tuple[int, int]) -> np.ndarray:
    """Block flags: traversable blocks, escape-only blocks around them, some free bits."""
    trav = rng.random(shape) < 0.72
    escape = trav | (rng.random(shape) < 0.5)
    return (trav * BF_TRAV + escape * BF_ESCAPE + (rng.random(shape) < 0.9) * BF_FREE).astype(np.uint8)


def _plan(bflags: np.ndarray, start: tuple[int, int], escape_m: float, f_rows: np.ndarray, f_cols: np.ndarray,
          k: int, nearest_only: bool, slack_m: float, settled: np.ndarray | None = None,
          tcount: np.ndarray | None = None) -> np.ndarray:
    dist = np.full(bflags.shape, np.inf)
    touched = np.empty(bflags.size, np.int64)
    state = np.zeros(1, np.int64)
    cap = 1 << 4  # small rings: the overflow path (grow and search again) is taken too
    while True:
        q = (np.empty((2, cap)), np.empty((2, cap), np.int64))
        if tcount is not None:
            # the targets from the counts: the frontier cells are not read
            no_cells = np.zeros(0, np.int64)
            ok = plan_field(bflags, BF_ESCAPE, start[0], start[1], 0.1, escape_m, no_cells, no_cells, k, nearest_only,
                            slack_m, dist, touched, state, *q, settled, tcount)
        elif settled is None:
            ok = plan_field(bflags, BF_ESCAPE, start[0], start[1], 0.1, escape_m, f_rows, f_cols, k, nearest_only,
                            slack_m, dist, touched, state, *q)
        else:
            ok = plan_field(bflags, BF_ESCAPE, start[0], start[1], 0.1, escape_m, f_rows, f_cols, k, nearest_only,
                            slack_m, dist, touched, state, *q, settled)
        if ok:
            return dist
        cap *= 2


def _counts(shape: tuple[int, int], f_rows: np.ndarray, f_cols: np.ndarray, k: int) -> np.ndarray:
    """Frontier cells per block, counted from scratch."""
    tcount = np.zeros(shape, np.uint16)
    np.add.at(tcount, (f_rows // k, f_cols // k), 1)
    return tcount


@pytest.mark.parametrize("seed", range(6))
def test_plan_field_and_frontier_distances_equal_the_plain_dijkstra(seed: int) -> None:
    rng = np.random.default_rng(seed)
    nb = (int(rng.integers(8, 40)), int(rng.integers(8, 40)))
    k = 2
    bflags = _random_blocks(rng, nb)
    start = (int(rng.integers(nb[0])), int(rng.integers(nb[1])))
    n = int(rng.integers(1, 60))
    f_rows = np.sort(rng.integers(0, nb[0] * k, n)).astype(np.int64)
    f_cols = rng.integers(0, nb[1] * k, n).astype(np.int64)
    starts = np.unique(np.r_[0, np.sort(rng.integers(0, n, 4)), n]).astype(np.int64)
    trav = (bflags & BF_TRAV) != 0
    escape = (bflags & BF_ESCAPE) != 0
    targets = np.zeros(nb, np.bool_)
    targets[f_rows // k, f_cols // k] = True
    targets &= trav
    for nearest_only, slack in ((False, 0.0), (True, 0.0), (True, 0.25)):
        escape_m = float(rng.choice([0.0, 0.35, 1.0]))
        got = _plan(bflags.copy(), start, escape_m, f_rows, f_cols, k, nearest_only, slack)
        stop_after = 1 if nearest_only else int(targets.sum())
        want = dijkstra(trav, escape, start[0], start[1], 0.1, escape_m, targets, stop_after, slack)
        assert np.array_equal(got, want), (seed, nearest_only, slack)
        d_ref, a_ref = frontier_distances(want, trav, f_rows, f_cols, starts, 0, 0, k)
        # the explorer's: groups whose box holds no target the search settled are not read
        settled = np.full(n + 1, -7, np.int64)
        again = _plan(bflags.copy(), start, escape_m, f_rows, f_cols, k, nearest_only, slack, settled)
        assert np.array_equal(again, got)
        n_set = int(settled[0])
        want_set = np.flatnonzero(np.isfinite(got).ravel() & targets.ravel())
        assert sorted(settled[1:n_set + 1].tolist()) == want_set.tolist()
        boxes = np.array([[f_rows[a:b].min(), f_rows[a:b].max() + 1, f_cols[a:b].min(), f_cols[a:b].max() + 1]
                          for a, b in zip(starts[:-1], starts[1:])], np.int64).reshape(-1, 4)
        d_box, a_box = frontier_distances_boxed(got, bflags, f_rows, f_cols, starts, k, boxes, settled)
        assert np.array_equal(d_box, d_ref) and np.array_equal(a_box, a_ref)
        if nearest_only:
            # the targets from per-block counts instead of the cells: the same field and settled set
            settled_c = np.full(n + 1, -7, np.int64)
            flags = bflags.copy()
            by_count = _plan(flags, start, escape_m, f_rows, f_cols, k, True, slack, settled_c,
                             _counts(nb, f_rows, f_cols, k))
            assert np.array_equal(by_count, want) and np.array_equal(flags, bflags)
            assert sorted(settled_c[1:int(settled_c[0]) + 1].tolist()) == want_set.tolist()


def test_plan_field_with_counts_needs_a_nearest_search() -> None:
    bflags = np.full((4, 4), BF_TRAV, np.uint8)
    with pytest.raises(ValueError, match="nearest_only"):
        _plan(bflags, (0, 0), 0.0, np.zeros(0, np.int64), np.zeros(0, np.int64), 2, False, 0.0,
              np.zeros(3, np.int64), np.ones((4, 4), np.uint16))


def test_frontier_distances_with_many_settled_targets_read_every_group() -> None:
    """A search to every frontier settles more targets than the box check is worth: the groups
    are read as the plain reference reads them, with the same result."""
    rng = np.random.default_rng(11)
    nb, k = (60, 60), 2
    bflags = _random_blocks(rng, nb)
    f_rows = np.sort(rng.integers(0, nb[0] * k, 400)).astype(np.int64)
    f_cols = rng.integers(0, nb[1] * k, 400).astype(np.int64)
    starts = np.arange(0, 401, 8, dtype=np.int64)
    settled = np.empty(401, np.int64)
    got = _plan(bflags.copy(), (30, 30), 0.35, f_rows, f_cols, k, False, 0.0, settled)
    assert settled[0] > 64
    boxes = np.array([[f_rows[a:b].min(), f_rows[a:b].max() + 1, f_cols[a:b].min(), f_cols[a:b].max() + 1]
                      for a, b in zip(starts[:-1], starts[1:])], np.int64)
    d_box, a_box = frontier_distances_boxed(got, bflags, f_rows, f_cols, starts, k, boxes, settled)
    d_ref, a_ref = frontier_distances(got, (bflags & BF_TRAV) != 0, f_rows, f_cols, starts, 0, 0, k)
    assert np.isfinite(d_ref).sum() > 10
    assert np.array_equal(d_box, d_ref) and np.array_equal(a_box, a_ref)


def test_the_targets_side_proof_of_unreachability_agrees_with_the_wavefront() -> None:
    """targets_unreachable (the explorer's shortcut at the end of an exploration, when only
    unreachable frontiers are left) says True only where the wavefront reaches no target, for
    either escape rule; and it does prove some cases (walls cut these grids into pockets)."""
    n_proven = sum(_proof_case(seed) for seed in range(60))
    assert n_proven >= 10


def _proof_case(seed: int) -> int:
    rng = np.random.default_rng(500 + seed)
    nb = (int(rng.integers(10, 45)), int(rng.integers(10, 45)))
    k = 2
    bflags = _random_blocks(rng, nb)
    # walls of non-traversable blocks (escape-only or blocked) cut the grid into pockets
    for _ in range(int(rng.integers(1, 5))):
        if rng.random() < 0.5:
            bflags[int(rng.integers(nb[0])), :] &= ~np.uint8(BF_TRAV)
        else:
            bflags[:, int(rng.integers(nb[1]))] &= ~np.uint8(BF_TRAV)
    start = (int(rng.integers(nb[0])), int(rng.integers(nb[1])))
    n = int(rng.integers(1, 12))
    f_rows = rng.integers(0, nb[0] * k, n).astype(np.int64)
    f_cols = rng.integers(0, nb[1] * k, n).astype(np.int64)
    starts = np.array([0, n], np.int64)
    stamp = np.zeros(nb, np.uint8)
    queue = np.empty(nb[0] * nb[1] + 8, np.int64)
    n_proven = 0
    for escape_bit, escape_m in ((BF_ESCAPE, 0.3), (BF_FREE, 1.0), (BF_ESCAPE, 0.0)):
        radius = int(math.floor(escape_m / 0.1)) + 3
        proven = targets_unreachable(bflags, f_rows, f_cols, k, start[0], start[1], radius, nb[0] * nb[1],
                                     stamp, queue)
        assert not stamp.any()
        # the wavefront with this escape rule
        dist = np.full(nb, np.inf)
        touched = np.empty(bflags.size, np.int64)
        state = np.zeros(1, np.int64)
        cap = 1 << 12
        assert plan_field(bflags, escape_bit, start[0], start[1], 0.1, escape_m, f_rows, f_cols, k, False, 0.0,
                          dist, touched, state, np.empty((2, cap)), np.empty((2, cap), np.int64))
        d, _ = frontier_distances(dist, (bflags & BF_TRAV) != 0, f_rows, f_cols, starts, 0, 0, k)
        if proven:
            assert not np.isfinite(d).any(), (seed, escape_bit)
            n_proven += 1
        # a visit budget too small to finish gives up, never a wrong proof
        assert not targets_unreachable(bflags, f_rows, f_cols, k, start[0], start[1], radius, 0, stamp, queue) \
            or not ((bflags[f_rows // k, f_cols // k] & BF_TRAV) != 0).any()
    return n_proven


def test_the_targets_side_proof_finds_pockets() -> None:
    """A pocket of traversable blocks behind a wall, with the frontier in it: proven at once."""
    bflags = np.full((20, 30), BF_TRAV | BF_ESCAPE | BF_FREE, np.uint8)
    bflags[:, 15] = BF_FREE  # a wall of free but non-traversable blocks (too narrow for the robot)
    f_rows, f_cols = np.array([10 * 2], np.int64), np.array([25 * 2], np.int64)
    stamp, queue = np.zeros(bflags.shape, np.uint8), np.empty(bflags.size + 8, np.int64)
    assert targets_unreachable(bflags, f_rows, f_cols, 2, 10, 3, 6, 10_000, stamp, queue)
    assert not targets_unreachable(bflags, f_rows, f_cols, 2, 10, 13, 6, 10_000, stamp, queue)  # near the wall
    bflags[10, 15] |= BF_TRAV  # a door
    assert not targets_unreachable(bflags, f_rows, f_cols, 2, 10, 3, 6, 10_000, stamp, queue)
    assert not stamp.any()


@pytest.mark.parametrize("seed", range(6))
def test_shortcuts_over_the_block_flags_equal_the_plain_ones(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    nb = (30, 40)
    bflags = _random_blocks(rng, nb)
    bflags[14:17, 19:22] |= BF_TRAV | BF_ESCAPE
    # a border of blocked blocks, as maps have: the line checks of both versions walk past the
    # end point (a known quirk, kept: it is part of the simulator's results), and without a
    # blocked border they could walk off the grid, where numba does no bounds checks
    bflags[[0, -1], :] = 0
    bflags[:, [0, -1]] = 0
    trav = (bflags & BF_TRAV) != 0
    escape = (bflags & BF_ESCAPE) != 0
    escape_m = 0.45
    field = dijkstra(trav, escape, 15, 20, 0.1, escape_m, np.zeros(nb, np.bool_), 0, 0.0)
    reach = np.argwhere(np.isfinite(field) & (field > 0))
    assert len(reach) > 0
    for r, c in reach[rng.choice(len(reach), min(8, len(reach)), replace=False)]:
        path = descend(field, int(r), int(c))
        assert path.shape[0] >= 2
        for lookahead in (3, 80):
            mask = trav | (escape & (field < escape_m))
            want = shortcut_path(path, mask, lookahead)
            assert np.array_equal(shortcut_path_usable(path, bflags, field, escape_m, lookahead), want)


@pytest.fixture(scope="module")
def sim() -> ExplorationSim:
    """A simulator part way through a run of two rooms joined by a door (frontiers left)."""
    cells = np.full((40, 64), O, np.uint8)
    cells[1:39, 1:63] = F
    cells[1:39, 30] = O
    cells[5:12, 30] = F
    cells[20:23, 40:44] = O
    env = Environment(name="two", grid=OccupancyGrid(cells, 0.05), start=Pose2D(0.5, 0.5, 0.0))
    s = ExplorationSim(env, SimConfig(lidar=LidarConfig(n_beams=90, max_range_m=2.0)))
    s.reset(seed=3)
    for _ in range(25):
        s.advance()
    assert not s.terminated and s.n_frontiers > 0
    return s


def test_incremental_block_flags_equal_the_blocks_computed_from_scratch(sim: ExplorationSim) -> None:
    m, k = sim.cells, sim._k
    assert m.shape[0] % k == 0 and m.shape[1] % k == 0
    free = m == F
    assert np.array_equal((sim._bflags & BF_TRAV) != 0, block_all(free & (sim._infl == 0), k))
    assert np.array_equal((sim._bflags & BF_ESCAPE) != 0, block_all(free & (sim._infl_near == 0), k))
    assert np.array_equal((sim._bflags & BF_FREE) != 0, block_any(free, k))
    # the inflation counts themselves (near disc: half the robot radius)
    occ = np.argwhere(m == O)
    near = np.zeros(m.shape, np.int64)
    for dr, dc in disc_offsets(0.5 * 0.2 / 0.05).tolist():
        rr, cc = occ[:, 0] + dr, occ[:, 1] + dc
        ok = (rr >= 0) & (rr < m.shape[0]) & (cc >= 0) & (cc < m.shape[1])
        np.add.at(near, (rr[ok], cc[ok]), 1)
    assert np.array_equal(sim._infl_near, near)


def test_row_grouping_equals_the_tiled_and_the_plain_grouping(sim: ExplorationSim) -> None:
    front, ftile, frow = sim._front.copy(), sim._ftile.copy(), sim._frow.copy()
    rows, cols = front.shape
    for box in ((0, rows, 0, cols), (3, 37, 5, 61), (10, 11, 0, cols)):
        got = group_frontiers_rows(sim._front, sim._ftile, sim._frow, *box)
        stamp = np.zeros(front.shape, np.int64)
        want = group_frontiers_tiled(front, ftile, stamp, 1, *box)
        for a, b in zip(got, want):
            assert np.array_equal(a, b), box
        # the visit marks are undone
        assert np.array_equal(sim._front, front) and np.array_equal(sim._ftile, ftile)
        assert np.array_equal(sim._frow, frow)
    # the same groups as the plain whole-mask grouping (which numbers them in raster order)
    r, c, s = group_frontiers_rows(sim._front, sim._ftile, sim._frow, 0, rows, 0, cols)
    pr, pc, ps = group_frontiers(front)
    assert len(s) == len(ps) and len(s) > 2
    groups = sorted(sorted(zip(r[a:b].tolist(), c[a:b].tolist())) for a, b in zip(s[:-1], s[1:]))
    plain = sorted(sorted(zip(pr[a:b].tolist(), pc[a:b].tolist())) for a, b in zip(ps[:-1], ps[1:]))
    assert groups == plain


def _explore(family: str, size: str, env_seed: int, until_s: float = 1500.0) -> ExplorationSim:
    """A run (seed 3) of a generated building, to ``until_s`` or its end."""
    from mapcomplete.envs.generate import generate_environment

    sim = ExplorationSim(generate_environment(family=family, size=size, rng=np.random.default_rng(env_seed)))
    sim.reset(seed=3)
    while not sim.terminated and sim.time_s < until_s:
        sim.advance()
    return sim


@pytest.mark.parametrize(("family", "size", "env_seed"), [("office", "medium", 1), ("house", "small", 0)])
def test_incremental_regrouping_equals_the_whole_grouping_at_every_goal_selection(
    family: str, size: str, env_seed: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    """regroup_frontiers (the explorer's: only around the tiles that changed since the last goal
    selection) gives the groups of group_frontiers_rows and of the plain reference
    group_frontiers_tiled, in the same order, at every goal selection of whole runs, and leaves
    the mask and its counts as they were."""
    import mapcomplete.sim.explorer as explorer

    real = explorer.regroup_frontiers
    calls = [0]

    def checked(front, ftile, frow, fdirty, r0, r1, c0, c1, *prev):  # type: ignore[no-untyped-def]
        copies = front.copy(), ftile.copy(), frow.copy()
        want = group_frontiers_rows(front, ftile, frow, r0, r1, c0, c1)
        # and the plain reference of the grouping (stamp array, no visit marks)
        plain = group_frontiers_tiled(copies[0], copies[1].copy(), np.zeros(front.shape, np.int64), 1, r0, r1, c0, c1)
        got = real(front, ftile, frow, fdirty, r0, r1, c0, c1, *prev)
        for a, b, c in zip(got[:3], want, plain):
            assert np.array_equal(a, b) and np.array_equal(a, c), calls[0]
        assert not fdirty.any()
        assert all(np.array_equal(x, y) for x, y in zip((front, ftile, frow), copies))
        for g in range(len(got[2]) - 1):  # the boxes bound their groups
            a, b = got[2][g], got[2][g + 1]
            assert tuple(got[3][g]) == (got[0][a:b].min(), got[0][a:b].max() + 1, got[1][a:b].min(),
                                        got[1][a:b].max() + 1)
        calls[0] += 1
        return got

    monkeypatch.setattr(explorer, "regroup_frontiers", checked)
    _explore(family, size, env_seed)
    assert calls[0] > 10


def test_select_groups_reuse_equals_a_fresh_selection_at_every_goal_selection(monkeypatch: pytest.MonkeyPatch) -> None:
    """select_groups with the previous verdicts and goals of the groups kept by the regrouping
    gives what a selection from scratch gives, at every goal selection of a whole run (with
    blacklisted goals: the reuse is switched off after each)."""
    import mapcomplete.sim.explorer as explorer
    from mapcomplete.sim.kernels.frontiers import select_groups

    calls = {"n": 0, "reused": 0}

    def checked(rows, cols, starts, min_cells, exclude, src, p_goal, reuse):  # type: ignore[no-untyped-def]
        got = select_groups(rows, cols, starts, min_cells, exclude, src, p_goal, reuse)
        fresh = select_groups(rows, cols, starts, min_cells, exclude, src, p_goal, False)
        assert all(np.array_equal(a, b) for a, b in zip(got, fresh)), calls["n"]
        calls["n"] += 1
        calls["reused"] += int(reuse and (src >= 0).any())
        return got

    monkeypatch.setattr(explorer, "select_groups", checked)
    _explore("office", "medium", 1)
    assert calls["n"] > 10 and calls["reused"] > 5


@pytest.mark.parametrize(("skip_saturated", "void_stops"), [(False, False), (True, False), (True, True)])
def test_scan_update_equals_the_plain_map_update(skip_saturated: bool, void_stops: bool) -> None:
    """scan_update (cast, noise, update with the deferred book-keeping, the frontier rechecks of
    flagged neighbours only and the saturated-cell skip) leaves the map, log-odds, inflation,
    blocks, frontiers with their counts and the counters of the plain integrate_scan; so does
    its map update with a change buffer of 1 and 3 rows (the book-keeping runs whenever it is
    full, mid-beam too). With ``void_stops`` beams end at the void."""
    rng = np.random.default_rng(7)
    truth = np.full((48, 60), O, np.uint8)
    truth[2:46, 2:58] = F
    truth[2:30, 25] = O
    truth[30:34, 40:45] = O
    truth[10:12, 8:12] = U  # void inside: beams pass
    shape, k = truth.shape, 2
    nb = (shape[0] // k, shape[1] // k)
    disc, disc_near = disc_offsets(4.0), disc_offsets(2.0)
    tile = FRONTIER_TILE
    ntile = ((shape[0] + tile - 1) // tile, (shape[1] + tile - 1) // tile)

    def fresh() -> dict[str, np.ndarray]:
        stats = np.zeros(KM.N_STATS, np.int64)
        stats[KM.ST_R0], stats[KM.ST_C0] = shape
        blocks = np.zeros((3, *nb), np.int32)
        blocks[:2] = k * k
        return {"cells": np.zeros(shape, np.uint8), "logodds": np.zeros(shape, np.float32),
                "infl": np.zeros(shape, np.int32), "infl_near": np.zeros(shape, np.int32),
                "front": np.zeros(shape, np.bool_), "ftile": np.zeros(ntile, np.int32),
                "frow": np.zeros((shape[0], ntile[1]), np.int32), "stats": stats,
                "blocks": blocks}

    fast, ref, small, tiny = fresh(), fresh(), fresh(), fresh()
    sat = {id(d): np.zeros(shape, np.bool_) for d in (fast, small, tiny)}
    bflags = {id(d): np.zeros(nb, np.uint8) for d in (fast, small, tiny)}
    fdirty = np.zeros(ntile, np.uint8)
    n = 180
    offsets = np.arange(n) * (2 * math.pi / n)
    args = (-0.4, 0.85, -2.0, 3.5, 0.0)
    for i in range(30):
        u, v, yaw = 5.0 + 1.5 * i, 5.0 + 1.2 * (i % 30), 0.3 * i
        passes = rng.random(n) < 0.1
        valid = rng.random(n) >= 0.05
        noise = rng.normal(0.0, 0.2, n)
        eu, ev, eyaw = u + rng.normal(0, 0.1), v + rng.normal(0, 0.1), yaw + rng.normal(0, 0.01)
        KM.scan_update(truth, fast["cells"], fast["logodds"], sat[id(fast)], skip_saturated, fast["infl"],
                       fast["infl_near"], fast["front"], fast["ftile"], fast["frow"], fdirty, disc, disc_near,
                       fast["stats"], fast["blocks"], bflags[id(fast)], k, u, v, yaw, eu, ev, eyaw, offsets, 30.0,
                       passes, noise, valid, True, void_stops, *args)
        # the reference: the same cast, noise and pass-through ranges, then the plain update
        ranges, hits = np.empty(n), np.empty(n, np.bool_)
        cast_beams(truth, u, v, yaw, offsets, 30.0, passes, void_stops, ranges, hits)
        first, first_hit = np.empty(n), np.empty(n, np.bool_)
        cast_beams(truth, u, v, yaw, offsets, 30.0, np.zeros(n, np.bool_), void_stops, first, first_hit)
        pass_range = np.where(passes & first_hit, first, -1.0)
        ranges = np.where(hits, np.maximum(ranges + noise, 0.0), ranges)
        integrate_scan(ref["cells"], ref["logodds"], truth, ref["infl"], ref["infl_near"], ref["front"],
                       ref["ftile"], ref["frow"], disc, disc_near, ref["stats"], ref["blocks"], k, eu, ev, eyaw,
                       offsets, ranges, hits, valid, pass_range, 30.0, True, void_stops, *args)
        for d, rows in ((small, 3), (tiny, 1)):
            KM._integrate(d["cells"], d["logodds"], sat[id(d)], skip_saturated, truth, d["infl"], d["infl_near"],
                          d["front"], d["ftile"], d["frow"], fdirty, disc, disc_near, d["stats"], d["blocks"],
                          bflags[id(d)], k, eu, ev, eyaw, offsets, ranges, hits, valid, pass_range, 30.0, True,
                          void_stops, *args,
                          np.empty((rows, 4), np.int64))
        for name in fast:
            for d in (fast, small, tiny):
                assert np.array_equal(d[name], ref[name]), (i, name)
    assert int(fast["stats"][KM.ST_KNOWN]) > 1000 and fast["front"].any()
    for d in (fast, small, tiny):
        assert np.array_equal(sat[id(d)], d["logodds"] == np.float32(-2.0))
        # the block flags follow the block counts
        blocks = d["blocks"]
        want = ((blocks[0] == 0) * BF_TRAV | (blocks[1] == 0) * BF_ESCAPE | (blocks[2] > 0) * BF_FREE).astype(np.uint8)
        assert np.array_equal(bflags[id(d)], want)


@pytest.mark.parametrize("radius_m", [0.2, 0.05, 0.35, 1.0])
def test_truth_blocked_mask_equals_the_distance_transform_rule(radius_m: float) -> None:
    """The explorer's collision mask (obstacles dilated by the offsets closer than the limit)
    is the rule it replaced, a float32 Euclidean clearance compared with the limit."""
    from scipy import ndimage

    from mapcomplete.sim.explorer import _COLLISION_CLEARANCE
    from mapcomplete.sim.planning import truth_blocked

    rng = np.random.default_rng(int(radius_m * 100))
    cells = np.full((70, 90), F, np.uint8)
    cells[rng.random(cells.shape) < 0.02] = O
    cells[:, 0] = O
    cells[30, 10:60] = O
    cells[5:9, 70:74] = U
    env = Environment(name="mask", grid=OccupancyGrid(cells, 0.05, Pose2D()), start=Pose2D(1.0, 1.0, 0.0))
    limit = _COLLISION_CLEARANCE * radius_m
    clearance = (ndimage.distance_transform_edt(cells != O) * 0.05).astype(np.float32)
    want = np.array([[clearance[r, c] < limit for c in range(cells.shape[1])] for r in range(cells.shape[0])])
    got = truth_blocked(env, limit)
    assert np.array_equal(got, want)
    assert truth_blocked(env, limit) is got  # cached


def test_target_counts_equal_a_recount_of_the_selected_groups_at_every_goal_selection(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The per-block counts of selected frontier cells, updated from one grouping to the next
    (only the groups that appeared, went or changed their verdict), equal a count from scratch
    of the selected groups' cells at every goal selection of a whole run with blacklisted goals."""
    import mapcomplete.sim.explorer as explorer
    from mapcomplete.sim.kernels.frontiers import update_target_counts

    calls = {"n": 0, "kept": 0}

    def checked(tcount, k, p_rows, p_cols, p_starts, p_goal, rows, cols, starts, goal_in, src):  # type: ignore[no-untyped-def]
        update_target_counts(tcount, k, p_rows, p_cols, p_starts, p_goal, rows, cols, starts, goal_in, src)
        sel = np.zeros(rows.shape[0], np.bool_)
        for i in np.flatnonzero(goal_in >= 0):
            sel[starts[i]:starts[i + 1]] = True
        assert np.array_equal(tcount, _counts(tcount.shape, rows[sel], cols[sel], k)), calls["n"]
        calls["n"] += 1
        calls["kept"] += int((src >= 0).any())
        return None

    monkeypatch.setattr(explorer, "update_target_counts", checked)
    sim = _explore("office", "medium", 1)
    assert calls["n"] > 10 and calls["kept"] > 5 and sim.counters["blacklisted"] > 0


def test_target_counts_follow_kept_groups_that_change_their_verdict() -> None:
    """Written-out case, blocks of 2 x 2 cells: previous groups A (selected), B (not), D
    (selected); now A is kept but no longer selected, B kept and now selected, D gone, C new
    and selected."""
    from mapcomplete.sim.kernels.frontiers import update_target_counts

    a = [(0, 0), (0, 1), (1, 1)]  # block (0, 0) x3
    b = [(0, 4), (2, 4)]  # blocks (0, 2), (1, 2)
    d = [(3, 0)]  # block (1, 0)
    c = [(2, 2), (3, 3)]  # block (1, 1) x2

    def flat(groups: list[list[tuple[int, int]]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        cells = [rc for g in groups for rc in g]
        starts = np.cumsum([0] + [len(g) for g in groups]).astype(np.int64)
        return (np.array([r for r, _ in cells], np.int64), np.array([c_ for _, c_ in cells], np.int64), starts)

    tcount = np.zeros((2, 3), np.uint16)
    tcount[0, 0], tcount[1, 0] = 3, 1  # A and D counted
    p_rows, p_cols, p_starts = flat([a, b, d])
    rows, cols, starts = flat([a, b, c])
    update_target_counts(tcount, 2, p_rows, p_cols, p_starts, np.array([0, -1, 0], np.int64), rows, cols, starts,
                         np.array([-1, 1, 0], np.int64), np.array([0, 1, -1], np.int64))
    assert tcount.tolist() == [[0, 0, 1], [0, 2, 1]]
