"""Simulator building blocks: configuration, lidar, frontiers, planning, strategies, baseline norm."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from mapcomplete.errors import ConfigError, GridError, NoPathError, RegistryError, SimulationError
from mapcomplete.grid import Cell, OccupancyGrid
from mapcomplete.sim import (
    STRATEGIES,
    BaselineConfig,
    BaselineTracker,
    LidarConfig,
    MotionConfig,
    SimConfig,
    distance_field,
    extract_path,
    find_frontiers,
    frontier_mask,
    make_strategy,
    map_difference_norm,
    traversable_mask,
)
from mapcomplete.sim.kernels import mapping as KM
from mapcomplete.sim.kernels.common import FRONTIER_TILE
from mapcomplete.sim.kernels.raycast import cast_beams
from sim_reference import group_frontiers_tiled

U, F, O = int(Cell.UNKNOWN), int(Cell.FREE), int(Cell.OCCUPIED)


# --------------------------------------------------------------------- config
def test_config_round_trips_through_plain_dicts() -> None:
    cfg = SimConfig(lidar=LidarConfig(n_beams=720, max_range_m=12.0), max_time_s=3600.0)
    d = cfg.to_dict()
    assert d["lidar"]["n_beams"] == 720 and d["motion"]["max_speed_m_s"] == 0.5
    assert SimConfig.from_dict(d) == cfg
    assert SimConfig.from_dict({}) == SimConfig()
    assert SimConfig.from_dict({"motion": {"robot_radius_m": 0.3}}).motion.robot_radius_m == 0.3


def test_config_defaults_follow_the_reference() -> None:
    cfg = SimConfig()
    assert cfg.motion.robot_radius_m == 0.2 and cfg.motion.max_speed_m_s == 0.5
    assert cfg.lidar.fov_rad == pytest.approx(2 * math.pi) and 360 <= cfg.lidar.n_beams <= 800
    assert 10.0 <= cfg.lidar.max_range_m <= 15.0
    assert cfg.frontiers.min_size_m == 0.6
    assert cfg.baseline.window_s == 600.0


@pytest.mark.parametrize(
    ("data", "needle"),
    [
        ({"lidar": {"n_beams": 0}}, "LidarConfig.n_beams"),
        ({"lidar": {"beams": 10}}, "unknown key 'beams'"),
        ({"motoin": {}}, "unknown key 'motoin'"),
        ({"motion": {"max_speed_m_s": -1.0}}, "MotionConfig.max_speed_m_s"),
        ({"baseline": {"norm": "l3"}}, "BaselineConfig.norm"),
        ({"baseline": {"window_s": 100.0, "check_every_s": 30.0}}, "multiple"),
        ({"max_time_s": float("nan")}, "max_time_s"),
        ({"lidar": 3}, "expected a mapping"),
    ],
)
def test_config_rejects_bad_values_naming_them(data: dict, needle: str) -> None:
    with pytest.raises(ConfigError, match=needle):
        SimConfig.from_dict(data)


# ---------------------------------------------------------------------- lidar
def test_beams_stop_at_the_first_obstacle_with_exact_ranges() -> None:
    truth = np.full((10, 10), F, np.uint8)
    truth[:, 9] = O  # wall at column 9
    truth[0, :] = O  # wall at row 0
    offsets = np.array([0.0, -math.pi / 2, math.pi, math.pi / 2])
    ranges, hits = np.empty(4), np.empty(4, np.bool_)
    # robot at the centre of cell (5, 2): u = 2.5, v = 5.5 (cell units)
    cast_beams(truth, 2.5, 5.5, 0.0, offsets, 100.0, np.zeros(4, np.bool_), False, ranges, hits)
    assert hits.tolist() == [True, True, False, False]
    assert ranges[0] == pytest.approx(6.5)  # from u=2.5 to the face u=9
    assert ranges[1] == pytest.approx(4.5)  # from v=5.5 down to the face v=1
    assert ranges[2] == 100.0  # left edge of the grid: no return, reported at max range
    # a pass-through beam ignores the first wall and reports the next one
    truth[:, 6] = O
    cast_beams(truth, 2.5, 5.5, 0.0, offsets[:1], 100.0, np.array([True]), False, ranges[:1], hits[:1])
    assert ranges[0] == pytest.approx(6.5)


def test_void_stops_beams_ends_a_beam_where_the_void_begins() -> None:
    """With ``void_stops`` a beam that meets an UNKNOWN cell of the full map ends there with no
    return (its range is where it enters the void); without, it passes through the void."""
    truth = np.full((10, 10), F, np.uint8)
    truth[:, 9] = O  # wall at column 9
    truth[5, 6:8] = U  # void on the beam's way, columns 6-7 of row 5
    offsets = np.array([0.0, math.pi / 2])
    ranges, hits = np.empty(2), np.empty(2, np.bool_)
    cast_beams(truth, 2.5, 5.5, 0.0, offsets, 100.0, np.zeros(2, np.bool_), True, ranges, hits)
    assert hits.tolist() == [False, False]
    assert ranges[0] == pytest.approx(3.5)  # from u=2.5 to the void's face u=6
    assert ranges[1] == 100.0  # the other beam leaves the grid: no return at max range
    cast_beams(truth, 2.5, 5.5, 0.0, offsets, 100.0, np.zeros(2, np.bool_), False, ranges, hits)
    assert hits.tolist() == [True, False] and ranges[0] == pytest.approx(6.5)  # through the void to the wall


@pytest.mark.parametrize("void_stops", [False, True])
def test_one_scan_into_the_void_maps_it_only_without_void_stops(void_stops: bool) -> None:
    """A room whose right wall has a 2-cell gap onto the void: the scan clears the void behind
    the gap up to max range, unless beams stop at the void, which then stays unknown."""
    truth = np.full((12, 20), U, np.uint8)
    truth[0:12, 0:12] = O
    truth[1:11, 1:11] = F
    truth[5:7, 11] = F  # the gap in the wall at column 11; columns 12-19 are void
    n = 720
    offsets = np.arange(n) * (2 * math.pi / n)
    ranges, hits = np.empty(n), np.empty(n, np.bool_)
    cast_beams(truth, 6.5, 6.0, 0.0, offsets, 50.0, np.zeros(n, np.bool_), void_stops, ranges, hits)
    shape = truth.shape
    cells, logodds = np.zeros(shape, np.uint8), np.zeros(shape, np.float32)
    infl, infl2, front = np.zeros(shape, np.int32), np.zeros(shape, np.int32), np.zeros(shape, np.bool_)
    stats = np.zeros(KM.N_STATS, np.int64)
    stats[KM.ST_R0], stats[KM.ST_C0] = shape
    blocks = np.zeros((3, *shape), np.int32)
    blocks[:2] = 1
    ftile, frow, fdirty = np.zeros((1, 1), np.int32), np.zeros((12, 1), np.int32), np.zeros((1, 1), np.uint8)
    KM._integrate(cells, logodds, np.zeros(shape, np.bool_), True, truth, infl, infl2, front, ftile, frow, fdirty,
                  np.zeros((1, 2), np.int64), np.zeros((1, 2), np.int64), stats, blocks, np.zeros(shape, np.uint8), 1,
                  6.5, 6.0, 0.0, offsets, ranges, hits, np.ones(n, np.bool_), np.full(n, -1.0), 50.0, True, void_stops,
                  -0.4, 0.85, -2.0, 3.5, 0.0, np.empty((64, 4), np.int64))
    assert (cells[5:7, 11] == F).all()  # the gap itself is mapped free either way
    behind = cells[:, 12:]
    if void_stops:
        assert (behind == U).all()  # nothing behind the gap is mapped
        assert front[5:7, 11].all()  # the gap stays a frontier onto the void
    else:
        assert (behind[5:7, :] == F).all()  # the beams through the gap clear the void up to the grid's edge
        assert stats[KM.ST_KNOWN_TRUTH_FREE] == 102  # only the room's and the gap's free cells count as truth


def test_one_scan_maps_a_closed_room_exactly_without_noise() -> None:
    truth = np.full((12, 12), O, np.uint8)
    truth[1:11, 1:11] = F
    cells = np.zeros_like(truth)
    logodds = np.zeros(truth.shape, np.float32)
    infl = np.zeros(truth.shape, np.int32)
    infl2 = np.zeros(truth.shape, np.int32)
    front = np.zeros(truth.shape, np.bool_)
    stats = np.zeros(KM.N_STATS, np.int64)
    stats[KM.ST_R0], stats[KM.ST_C0] = 12, 12
    n = 720
    offsets = np.arange(n) * (2 * math.pi / n)
    ranges, hits = np.empty(n), np.empty(n, np.bool_)
    cast_beams(truth, 6.5, 6.5, 0.0, offsets, 50.0, np.zeros(n, np.bool_), False, ranges, hits)
    disc = np.zeros((1, 2), np.int64)
    blocks = np.zeros((3, 12, 12), np.int32)
    blocks[:2] = 1
    ftile = np.zeros((1, 1), np.int32)
    frow, fdirty = np.zeros((12, 1), np.int32), np.zeros((1, 1), np.uint8)
    bflags = np.zeros((12, 12), np.uint8)
    KM._integrate(cells, logodds, np.zeros(truth.shape, np.bool_), True, truth, infl, infl2, front, ftile, frow, fdirty,
                  disc, disc, stats, blocks, bflags, 1, 6.5, 6.5, 0.0, offsets, ranges, hits, np.ones(n, np.bool_),
                  np.full(n, -1.0), 50.0, True, False, -0.4, 0.85, -2.0, 3.5, 0.0, np.empty((64, 4), np.int64))
    corners = np.zeros(truth.shape, bool)
    corners[[0, 0, -1, -1], [0, -1, 0, -1]] = True
    # every cell but the four corners is mapped exactly (a 45-degree beam may graze a corner)
    assert np.array_equal(cells[~corners], truth[~corners])
    assert set(cells[corners].tolist()) <= {U, O}
    n_corners = int((cells[corners] == O).sum())
    assert stats[KM.ST_KNOWN_TRUTH_FREE] == 100 and stats[KM.ST_KNOWN] == 140 + n_corners
    assert not front.any() and ftile[0, 0] == 0  # a closed, fully seen room has no frontier
    assert int(infl.sum()) == 40 + n_corners  # radius 0: each occupied cell counts itself once
    # planner blocks of one cell: free cells are traversable (count 0), the rest block
    assert np.array_equal(blocks[0] == 0, cells == F) and np.array_equal(blocks[2], (cells == F).astype(int))


# ------------------------------------------------------------------ frontiers
def test_find_frontiers_on_a_literal_map() -> None:
    cells = np.array(
        [
            [F, F, F, U, U],
            [F, F, F, U, U],
            [O, O, F, F, F],
            [F, U, O, O, O],
        ],
        np.uint8,
    )
    mask = frontier_mask(cells)
    expected = np.array(
        [
            [0, 0, 1, 0, 0],
            [0, 0, 1, 0, 0],
            [0, 0, 0, 1, 1],
            [1, 0, 0, 0, 0],
        ],
        bool,
    )
    assert np.array_equal(mask, expected)
    fr = find_frontiers(cells, resolution_m=0.5, min_size_m=0.0)
    groups = sorted(sorted(map(tuple, f.cells.tolist())) for f in fr)
    # (0,2),(1,2),(2,3),(2,4) are 8-connected: one frontier; (3,0) is alone
    assert groups == [[(0, 2), (1, 2), (2, 3), (2, 4)], [(3, 0)]]
    big = next(f for f in fr if f.n_cells == 4)
    assert big.size_m == 2.0
    assert big.goal in {(1, 2), (2, 3)}  # the cells nearest the centroid (1.25, 2.75)
    # minimum size 0.6 m at 0.5 m/cell drops the single cell (0.5 m)
    assert [f.n_cells for f in find_frontiers(cells, resolution_m=0.5, min_size_m=0.6)] == [4]


def test_find_frontiers_edge_cases() -> None:
    assert find_frontiers(np.full((3, 3), F, np.uint8), resolution_m=0.1) == []
    assert find_frontiers(np.zeros((3, 3), np.uint8), resolution_m=0.1) == []
    grid = OccupancyGrid(np.array([[F, U]], np.uint8), 0.05)
    assert len(find_frontiers(grid, resolution_m=0.05, min_size_m=0.0)) == 1
    with pytest.raises(GridError):
        find_frontiers(np.array([[5]], np.uint8), resolution_m=0.1)
    with pytest.raises(GridError, match="resolution_m"):
        find_frontiers(np.zeros((2, 2), np.uint8), resolution_m=0.0)
    with pytest.raises(GridError, match="min_size_m"):
        find_frontiers(np.zeros((2, 2), np.uint8), resolution_m=0.1, min_size_m=-1)


@settings(max_examples=60, deadline=None)
@given(arrays(np.uint8, st.tuples(st.integers(1, 14), st.integers(1, 14)), elements=st.sampled_from([U, F, O])))
def test_every_frontier_cell_is_free_and_next_to_unknown(cells: np.ndarray) -> None:
    fr = find_frontiers(cells, resolution_m=0.1, min_size_m=0.0)
    rows, cols = cells.shape
    seen: set[tuple[int, int]] = set()
    for f in fr:
        assert tuple(f.goal) in set(map(tuple, f.cells.tolist()))
        for r, c in f.cells.tolist():
            assert cells[r, c] == F
            nbrs = [(r + dr, c + dc) for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1))]
            assert any(0 <= a < rows and 0 <= b < cols and cells[a, b] == U for a, b in nbrs)
            assert (r, c) not in seen
            seen.add((r, c))
    # and every such cell belongs to some frontier when there is no minimum size
    padded = np.pad(cells, 1, constant_values=O)
    unk4 = np.zeros_like(cells, bool)
    for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1)):
        unk4 |= padded[1 + dr : 1 + dr + rows, 1 + dc : 1 + dc + cols] == U
    assert seen == set(map(tuple, np.argwhere((cells == F) & unk4).tolist()))


# ------------------------------------------------------------------- planning
def test_distance_field_and_path_on_a_literal_grid() -> None:
    trav = np.array(
        [
            [1, 1, 1, 1],
            [0, 0, 0, 1],
            [1, 1, 1, 1],
        ],
        bool,
    )
    field = distance_field(trav, (0, 0), resolution_m=0.5)
    # no corner cutting: (0,2) -> (1,3) and (1,3) -> (2,2) are not allowed, (1,2) is blocked
    assert field[0, 3] == pytest.approx(1.5)
    assert field[1, 3] == pytest.approx(2.0)
    assert field[2, 3] == pytest.approx(2.5)
    assert field[2, 2] == pytest.approx(3.0)
    assert field[2, 0] == pytest.approx(4.0)
    assert np.isinf(field[1, 0])
    path = extract_path(field, (2, 0))
    assert path[0].tolist() == [0, 0] and path[-1].tolist() == [2, 0]
    steps = np.abs(np.diff(path, axis=0))
    assert steps.max() <= 1 and (steps.sum(axis=1) >= 1).all()
    assert all(trav[r, c] for r, c in path.tolist())
    assert distance_field(np.ones((2, 2), bool), (0, 0))[1, 1] == pytest.approx(math.sqrt(2))


def test_no_path_raises_and_never_returns_a_partial_path() -> None:
    trav = np.array([[1, 0, 1]], bool)
    field = distance_field(trav, (0, 0))
    with pytest.raises(NoPathError, match=r"\(0, 2\)"):
        extract_path(field, (0, 2))
    with pytest.raises(SimulationError, match="outside"):
        extract_path(field, (5, 5))
    with pytest.raises(SimulationError, match="bool"):
        distance_field(np.ones((2, 2), int), (0, 0))
    with pytest.raises(SimulationError, match="start_rc"):
        distance_field(np.ones((2, 2), bool), (2, 0))


def test_traversable_mask_keeps_the_robot_clear_of_obstacles() -> None:
    cells = np.full((1, 7), F, np.uint8)
    cells[0, 0] = O
    cells[0, 6] = U
    trav = traversable_mask(cells, resolution_m=0.1, robot_radius_m=0.2)
    assert trav.tolist() == [[False, False, False, True, True, True, False]]


# ----------------------------------------------------------------- strategies
def test_strategy_registry_and_errors() -> None:
    assert {"nearest", "utility", "saliency"} <= set(STRATEGIES.names())
    with pytest.raises(RegistryError, match="valid names"):
        make_strategy("closest")
    with pytest.raises(ConfigError, match="bad options"):
        make_strategy("nearest", {"speed": 1})
    with pytest.raises(ConfigError, match="score_fn"):
        make_strategy("saliency", {"score_fn": 3})


def test_nearest_and_utility_choices() -> None:
    from mapcomplete.grid import Pose2D
    from mapcomplete.sim.explorer import Observation
    from mapcomplete.sim.frontiers import Frontier

    cells = np.zeros((20, 20), np.uint8)
    cells[:, :10] = F  # left half known and free, right half unknown
    grid = OccupancyGrid(cells, 0.1)
    near = Frontier(cells=np.array([[0, 9], [1, 9]]), goal=(0, 9), size_m=0.2)
    far = Frontier(cells=np.array([[10, 9], [11, 9]]), goal=(10, 9), size_m=0.2)
    obs = Observation(grid=grid, pose=Pose2D(), time_s=0.0, distance_m=0.0, frontiers=[near, far],
                      area_fraction=0.5)
    nearest = make_strategy("nearest")
    nearest.reset(np.random.default_rng(0))
    assert nearest.select([near, far], np.array([3.0, 1.0]), obs) == 1
    # utility: the same gain (unknown area around the goal) => the closer one; the far frontier
    # sits mid-edge with twice the unknown area around it
    util = make_strategy("utility", {"gain_radius_m": 0.5, "distance_offset_m": 1.0})
    util.reset(np.random.default_rng(0))
    assert util.select([near, far], np.array([1.0, 1.5]), obs) == 1
    assert util.select([near, far], np.array([1.0, 10.0]), obs) == 0


def test_saliency_strategy_weights_distance_by_score_and_caches_queries() -> None:
    from mapcomplete.grid import Pose2D
    from mapcomplete.sim.explorer import Observation
    from mapcomplete.sim.frontiers import Frontier

    grid = OccupancyGrid(np.full((4, 4), F, np.uint8), 0.1)
    calls: list[float] = []

    def score_fn(g: OccupancyGrid) -> np.ndarray:
        calls.append(1.0)
        s = np.zeros(g.shape, np.float32)
        s[3, 3] = 1.0
        return s

    a = Frontier(cells=np.array([[0, 0]]), goal=(0, 0), size_m=0.1)
    b = Frontier(cells=np.array([[3, 3]]), goal=(3, 3), size_m=0.1)
    strat = make_strategy("saliency", {"score_fn": score_fn, "query_every_s": 30.0, "weight": 4.0})
    strat.reset(np.random.default_rng(0))
    for t in (0.0, 10.0, 29.0):
        obs = Observation(grid=grid, pose=Pose2D(), time_s=t, distance_m=0.0, frontiers=[a, b], area_fraction=1)
        # b is 4 m away but fully salient: 4 / (1 + 4) = 0.8 < 1.0
        assert strat.select([a, b], np.array([1.0, 4.0]), obs) == 1
    assert len(calls) == 1
    obs = Observation(grid=grid, pose=Pose2D(), time_s=30.0, distance_m=0.0, frontiers=[a, b], area_fraction=1)
    assert strat.select([a, b], np.array([1.0, 6.0]), obs) == 0  # 6 / 5 = 1.2 > 1.0
    assert len(calls) == 2

    bad = make_strategy("saliency", {"score_fn": lambda g: np.full(g.shape, 2.0, np.float32)})
    bad.reset(np.random.default_rng(0))
    with pytest.raises(SimulationError, match=r"\[0, 1\]"):
        bad.select([a], np.array([1.0]), obs)


# ------------------------------------------------------------------- baseline
def test_map_difference_norm_literals() -> None:
    a = np.array([[U, F, O, F]], np.uint8)
    b = np.array([[F, F, F, U]], np.uint8)
    # differences: 0.5 (U/F), 0, 1 (O/F), 0.5 (F/U) => L2 = sqrt(0.25 + 1 + 0.25), L1 = 2
    assert map_difference_norm(a, b, resolution_m=0.1) == pytest.approx(0.1 * math.sqrt(1.5))
    assert map_difference_norm(a, b, resolution_m=0.1, norm="l1") == pytest.approx(0.01 * 2.0)
    assert map_difference_norm(a, a, resolution_m=0.1) == 0.0
    with pytest.raises(SimulationError, match="shapes"):
        map_difference_norm(a, b[:, :2], resolution_m=0.1)


def test_baseline_fires_a_window_after_the_map_stops_changing() -> None:
    cfg = BaselineConfig(window_s=60.0, check_every_s=30.0, norm="l1", threshold=0.5)
    tr = BaselineTracker(cfg, resolution_m=1.0)
    maps = [np.zeros((1, 4), np.uint8) for _ in range(4)]
    maps[1][0, 0] = F
    maps[2][0, :2] = F
    maps[3][0, :2] = F  # no change from 60 s to 90 s, but 30 s -> 90 s differs by one cell (0.5)
    fired = [tr.record(30.0 * i, m) for i, m in enumerate(maps)]
    assert fired == [False, False, False, False]
    assert [round(v, 3) for _, v in tr.norms] == [1.0, 0.5]
    # idle from here on: the map at 120 s equals the one at 60 s => fires at 120 s
    assert tr.finish_idle(90.0, maps[3]) == 120.0
    assert tr.fired_s == 120.0


def test_baseline_skips_comparisons_the_newly_known_cells_decide() -> None:
    cfg = BaselineConfig(window_s=30.0, check_every_s=30.0, norm="l1", threshold=1.0)
    m0 = np.zeros((2, 4), np.uint8)
    m1 = m0.copy()
    m1[:, :2] = F  # 4 newly known cells: L1 >= 0.5 * 4 = 2 >= 1, cannot fire
    m2 = m1.copy()
    m2[0, 0] = O  # one free cell turned occupied: L1 = 1 (full difference), 0 newly known
    m3 = m2.copy()  # unchanged: fires
    plain = BaselineTracker(cfg, resolution_m=1.0)
    fast = BaselineTracker(cfg, resolution_m=1.0)
    for i, m in enumerate([m0, m1, m2, m3]):
        n_known = int((m != U).sum())
        assert plain.record(30.0 * i, m) == fast.record(30.0 * i, m, n_known=n_known)
    assert plain.fired_s == fast.fired_s == 90.0
    assert [v for _, v in plain.norms] == [2.0, 1.0, 0.0]
    assert fast.skipped_checks == 1 and [v for _, v in fast.norms] == [1.0, 0.0]


def test_logged_difference_counts_by_hand() -> None:
    from mapcomplete.sim.run import logged_difference_counts

    before = np.array([[U, F], [O, F]], np.uint8)
    after = np.array([[F, F], [F, F]], np.uint8)
    log = np.array([(0 << 2) | U,  # (0, 0) unknown -> free: half a grey level
                    (1 << 2) | F, (1 << 2) | O,  # (0, 1) free -> occupied -> free: back as it was
                    (2 << 2) | O],  # (1, 0) occupied -> free: a full grey level
                   np.int64)
    assert logged_difference_counts(after, log) == (1, 1)
    assert logged_difference_counts(after, log[:0]) == (0, 0)
    # the counts of the whole-map comparison
    from mapcomplete.sim.kernels.mapdiff import image_difference_counts

    assert tuple(image_difference_counts(after, before)) == (1, 1)


def test_baseline_with_a_change_log_equals_the_kept_maps() -> None:
    """A tracker fed the simulator's change log (no map copies) makes the decisions of one that
    keeps the map of every check, on a live run with map noise (known cells flip between free
    and occupied); the log undone from the final map gives back the map it started from."""
    from mapcomplete.envs.generate import generate_environment
    from mapcomplete.sim import ExplorationSim
    from mapcomplete.sim.changelog import log_entry_cell, log_entry_old

    env = generate_environment(family="office", size="medium", rng=np.random.default_rng(1))
    sim = ExplorationSim(env, SimConfig(max_time_s=900.0))
    sim.reset(seed=3)
    start = np.array(sim.cells)
    with pytest.raises(SimulationError, match="start_change_log"):
        sim.take_changes()
    sim.start_change_log()
    sim._change_log.buf = np.empty(1, np.int64)  # type: ignore[union-attr]  # too small: scans grow it
    cfg = BaselineConfig(window_s=60.0, check_every_s=30.0, norm="l1", threshold=0.05)
    kept = BaselineTracker(cfg, resolution_m=env.grid.resolution_m)
    logged = BaselineTracker(cfg, resolution_m=env.grid.resolution_m, change_log=True)
    every: list[np.ndarray] = []
    t = 0.0
    while not sim.terminated and sim.time_s < 600.0:
        if sim.time_s >= t:
            changes = sim.take_changes()
            every.append(changes)
            assert kept.record(t, sim.cells) == logged.record(t, sim.cells, changes=changes)
            t += 30.0
        sim.advance()
    final = sim.take_changes()
    every.append(final)
    assert kept.finish_idle(sim.time_s, sim.cells) == logged.finish_idle(sim.time_s, sim.cells, changes=final)
    assert len(kept.norms) >= 15 and kept.norms == logged.norms and kept.fired_s == logged.fired_s
    log = np.concatenate(every)
    assert (log_entry_old(log) != U).sum() > 100  # known cells did change state
    undone = np.array(sim.cells).reshape(-1)
    undone[log_entry_cell(log[::-1])] = log_entry_old(log[::-1])
    assert np.array_equal(undone.reshape(start.shape), start)
    with pytest.raises(SimulationError, match="changes"):
        kept.record(t, sim.cells, changes=np.zeros(0, np.int64))
    with pytest.raises(SimulationError, match="changes"):
        logged.record(t, sim.cells)
    with pytest.raises(SimulationError, match="1-D int64"):
        logged.record(t, sim.cells, changes=np.zeros(3, np.int32))
    with pytest.raises(SimulationError, match="1-D int64"):
        logged.record(t, sim.cells, changes=np.zeros((2, 2), np.int64))


def test_motion_config_checks() -> None:
    with pytest.raises(ConfigError, match="robot_radius_m"):
        MotionConfig(robot_radius_m=0.0)
    with pytest.raises(ConfigError, match="recovery_s"):
        MotionConfig(recovery_s=-1.0)


def test_incremental_book_keeping_matches_a_recomputation() -> None:
    """After a real run, the frontier mask, its tile counts, the inflation and the planner's
    block counts kept by the map update equal the same things computed from scratch."""
    from mapcomplete.envs import Environment
    from mapcomplete.grid import Pose2D
    from mapcomplete.sim import ExplorationSim
    from mapcomplete.sim.planning import disc_offsets

    cells = np.full((40, 64), O, np.uint8)
    cells[1:39, 1:63] = F
    cells[1:39, 30] = O
    cells[5:12, 30] = F
    env = Environment(name="two", grid=OccupancyGrid(cells, 0.05), start=Pose2D(0.5, 0.5, 0.0))
    sim = ExplorationSim(env, SimConfig(lidar=LidarConfig(n_beams=90, max_range_m=2.0)))
    sim.reset(seed=0)
    for _ in range(12):  # part way: frontiers are left
        sim.advance()
    m = sim.cells
    assert np.array_equal(sim._front, frontier_mask(m))
    tile = FRONTIER_TILE
    padded = np.zeros((sim._ftile.shape[0] * tile, sim._ftile.shape[1] * tile), np.int64)
    padded[: m.shape[0], : m.shape[1]] = sim._front
    tiles = padded.reshape(sim._ftile.shape[0], tile, sim._ftile.shape[1], tile).sum(axis=(1, 3))
    assert np.array_equal(sim._ftile, tiles)
    occ = np.argwhere(m == O)
    infl = np.zeros(m.shape, np.int64)
    for dr, dc in disc_offsets(0.2 / 0.05).tolist():
        rr, cc = occ[:, 0] + dr, occ[:, 1] + dc
        ok = (rr >= 0) & (rr < m.shape[0]) & (cc >= 0) & (cc < m.shape[1])
        np.add.at(infl, (rr[ok], cc[ok]), 1)
    assert np.array_equal(sim._infl, infl)
    k = sim._k
    assert k == 2
    good = (m == F) & (infl == 0)
    blocks = (~good).reshape(20, 2, 32, 2).sum(axis=(1, 3))
    assert np.array_equal(sim._blocks[0], blocks)
    assert np.array_equal(sim._blocks[2], (m == F).reshape(20, 2, 32, 2).sum(axis=(1, 3)))
    # tiled grouping finds the same frontiers as the plain one
    stamp = np.zeros(m.shape, np.int64)
    rows, cols, starts = group_frontiers_tiled(sim._front, sim._ftile, stamp, 1, 0, 40, 0, 64)
    tiled = sorted(sorted(zip(rows[a:b].tolist(), cols[a:b].tolist())) for a, b in zip(starts[:-1], starts[1:]))
    plain = sorted(sorted(map(tuple, f.cells.tolist())) for f in find_frontiers(m, resolution_m=0.05, min_size_m=0))
    assert tiled == plain and len(plain) > 0


def test_baseline_idle_end_after_a_long_history() -> None:
    cfg = BaselineConfig(window_s=60.0, check_every_s=30.0, norm="l2", threshold=0.1)
    tr = BaselineTracker(cfg, resolution_m=1.0)
    for i in range(50):  # 50 checks of a map that keeps changing: never fires
        m = np.zeros((1, 60), np.uint8)
        m[0, : i + 1] = F
        assert not tr.record(30.0 * i, m)
    assert tr.finish_idle(1490.0, m) == 30.0 * 49 + 60.0


def _front_180(known_start_footprint: bool) -> SimConfig:
    return SimConfig.from_dict({"lidar": {"n_beams": 180, "fov_rad": math.pi, "max_range_m": 15.0},
                                "mapping": {"known_start_footprint": known_start_footprint}})


def test_a_front_laser_robot_that_knows_its_footprint_leaves_its_start() -> None:
    """A generated hall where a 180° front laser leaves the cells under the robot unknown: without
    the footprint no path leaves the start, the first goal is blacklisted and the run ends at once
    (the default, kept so that recorded runs reproduce); with it the robot explores the hall."""
    from mapcomplete.envs import generate_environment
    from mapcomplete.sim.explorer import ExplorationSim

    env = generate_environment(family="hall", size="small", rng=np.random.default_rng(6))
    stuck = ExplorationSim(env, _front_180(False))
    stuck.reset(seed=1)
    _obs, terminated, _trunc, _info = stuck.step()
    assert terminated and stuck.observation().time_s < 5.0
    sim = ExplorationSim(env, _front_180(True))
    sim.reset(seed=1)
    terminated = truncated = False
    while not (terminated or truncated):
        _obs, terminated, truncated, _info = sim.step()
    known = (sim.observation().grid.cells == int(Cell.FREE)) & env.free_mask
    assert known.sum() / env.free_mask.sum() > 0.9
    assert sim.observation().time_s > 60.0


def test_known_start_footprint_must_be_a_bool() -> None:
    with pytest.raises(ConfigError, match="known_start_footprint"):
        SimConfig.from_dict({"mapping": {"known_start_footprint": 1}})


def _room_with_a_window(void: str | None) -> object:
    """A closed 3 m x 3 m room at 0.05 m whose right wall has a 1 m gap onto 2 m of void (an
    outside the SLAM map never saw), the rest of the grid void too."""
    from mapcomplete.envs import Environment
    from mapcomplete.grid import Pose2D

    cells = np.full((64, 104), U, np.uint8)
    cells[0:62, 0:62] = O
    cells[1:61, 1:61] = F
    cells[21:41, 61] = F  # the window: free cells in the wall, void behind it
    meta = {} if void is None else {"void": void}
    return Environment(name="window", grid=OccupancyGrid(cells, 0.05), start=Pose2D(1.5, 1.55, 0.0), metadata=meta)


@pytest.mark.parametrize("void", [None, "outside", "unseen"])
def test_a_run_in_an_unseen_void_leaves_the_void_unknown(void: str | None) -> None:
    """The same room and seed: with the void 'outside' (and without the key: every environment
    written before it) the beams through the window clear the void behind it; with 'unseen' it
    stays unknown, the window stays a frontier, the explorer goes there once, blacklists it and
    the run ends with the room mapped."""
    from mapcomplete.sim.explorer import ExplorationSim

    env = _room_with_a_window(void)
    sim = ExplorationSim(env, SimConfig(lidar=LidarConfig(n_beams=360, max_range_m=5.0)))
    sim.reset(seed=3)
    terminated = truncated = False
    while not (terminated or truncated):
        _obs, terminated, truncated, _info = sim.step()
    assert terminated
    m = sim.observation().grid.cells
    behind = m[:, 62:]
    known_free = (m == F) & env.free_mask
    assert known_free.sum() / env.free_mask.sum() > 0.95  # the room is mapped either way
    if void == "unseen":
        # beams end at the void; traced from the mapper's pose estimate (its error of a few cm) an end
        # point may fall a cell behind the window, never further
        assert not (m[:, 64:] == F).any() and (behind == F).sum() < 40
        assert sim.info()["blacklisted"] >= 1  # the window's frontier can never be observed away
    else:
        assert (behind == F).sum() > 200  # the rays through the window cleared part of the void


def test_an_environment_void_must_be_a_known_kind(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from mapcomplete.envs import VOID_KINDS, load_environment, save_environment
    from mapcomplete.errors import EnvironmentFileError

    assert VOID_KINDS == ("outside", "unseen")
    env = _room_with_a_window("unseen")
    assert env.void == "unseen" and _room_with_a_window(None).void == "outside"
    path = save_environment(env, tmp_path)
    assert load_environment(path).void == "unseen"
    bad = _room_with_a_window("glass")
    with pytest.raises(EnvironmentFileError, match="'void' must be one of outside, unseen, got 'glass'"):
        _ = bad.void
    save_environment(bad, tmp_path / "bad")
    with pytest.raises(EnvironmentFileError, match=r"window\.json: 'void' must be one of"):
        load_environment(tmp_path / "bad" / "window.yaml")
