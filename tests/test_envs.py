"""Generated environments: properties over many seeds and every family, determinism, CLI."""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage as ndi

from mapcomplete.cli.main import main
from mapcomplete.envs import (
    FAMILIES,
    SIZES,
    builtin_environment,
    generate_environment,
    generate_environments,
    load_environment,
    save_environment,
)
from mapcomplete.envs.environment import Environment
from mapcomplete.envs.reachability import disc_dilate, disc_erode, disc_structure
from mapcomplete.errors import ConfigError, RegistryError
from mapcomplete.grid import Cell, OccupancyGrid, Pose2D

FOUR = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], bool)
RES = 0.1
SEEDS = range(6)


def check_environment(env: Environment) -> None:
    """The map convention, checked with scipy's own morphology (independent of the generator's)."""
    grid = env.grid
    res = grid.resolution_m
    free = grid.mask(Cell.FREE)
    radius = env.metadata["robot_radius_m"] / res
    disc = disc_structure(radius)
    # no FREE cell on the border
    assert not free[0].any() and not free[-1].any() and not free[:, 0].any() and not free[:, -1].any()
    # one connected region for the robot's radius, covering the start, sweeping every FREE cell
    centres = ndi.binary_erosion(free, disc, border_value=0)
    labels, _ = ndi.label(centres, structure=FOUR)
    r, c = (int(v) for v in grid.world_to_cell(env.start.x, env.start.y))
    assert labels[r, c] > 0, "the start is no valid robot centre"
    main_component = labels == labels[r, c]
    swept = ndi.binary_dilation(main_component, disc)
    assert not (free & ~swept).any(), "some FREE cell is not swept from the start"
    # metadata area == map area
    assert env.metadata["free_area_m2"] == pytest.approx(grid.count(Cell.FREE) * res * res, rel=1e-12)
    # every door passable: the robot stands in it (within one cell of its centre), from the start
    for x, y, _ux, _uy, width in env.metadata["doors"]:
        assert 0.7 - 1e-9 <= width <= 1.5 + 1e-9
        dr, dc = (int(v) for v in grid.world_to_cell(x, y))
        assert main_component[dr - 1 : dr + 2, dc - 1 : dc + 2].any(), f"door at ({x:.2f}, {y:.2f}) blocked"
    # the start keeps clearance
    sr = int(np.ceil(radius))
    assert free[r - sr : r + sr + 1, c - sr : c + sr + 1][disc_structure(radius)].all()


@pytest.mark.parametrize("family", FAMILIES.names())
@pytest.mark.parametrize("size", ["small", "medium"])
def test_properties_every_family(family: str, size: str) -> None:
    for seed in SEEDS:
        env = generate_environment(family=family, size=size, rng=np.random.default_rng(seed), resolution_m=RES)
        check_environment(env)
        spec = SIZES[size]
        assert env.metadata["family"] == family and env.metadata["size"] == size
        assert spec.min_area_m2 <= env.free_area_m2 <= spec.max_area_m2
        assert spec.min_rooms <= env.metadata["n_rooms"] <= spec.max_rooms
        if size == "small":
            assert env.free_area_m2 < 100.0 and env.metadata["n_rooms"] < 10


def test_large_institutional_has_over_100_rooms_and_10000_m2() -> None:
    env = generate_environment(family="institutional", size="large", rng=np.random.default_rng(1),
                               resolution_m=0.2)
    check_environment(env)
    assert env.free_area_m2 > 10_000.0
    assert env.metadata["n_rooms"] > 100


def test_corridor_loop_and_several_doors_exist() -> None:
    env = generate_environment(family="institutional", size="medium", rng=np.random.default_rng(0),
                               resolution_m=RES)
    free = env.grid.mask(Cell.FREE)
    # a loop: the free space has a hole that is not the outside (a block of rooms or a courtyard)
    filled = ndi.binary_fill_holes(free)
    assert (filled & ~free).sum() > 0
    assert env.metadata["n_doors"] > env.metadata["n_rooms"]


def test_clutter_option_changes_only_furniture() -> None:
    a = generate_environment(family="office", size="small", rng=np.random.default_rng(3), resolution_m=RES)
    b = generate_environment(family="office", size="small", rng=np.random.default_rng(3), resolution_m=RES,
                             clutter=False)
    assert a.grid.shape == b.grid.shape
    assert b.grid.count(Cell.OCCUPIED) < a.grid.count(Cell.OCCUPIED)
    assert b.free_area_m2 > a.free_area_m2


def test_disc_morphology_matches_scipy() -> None:
    rng = np.random.default_rng(0)
    mask = ndi.binary_opening(rng.random((40, 50)) > 0.25)
    for radius in (1.0, 2.0, 2.5, 4.0):
        s = disc_structure(radius)
        assert np.array_equal(disc_erode(mask, radius), ndi.binary_erosion(mask, s, border_value=0))
        assert np.array_equal(disc_dilate(mask, radius), ndi.binary_dilation(mask, s))
    # written-out answer: a 5x5 free block eroded by a radius-1 disc leaves its 3x3 core
    block = np.zeros((7, 7), bool)
    block[1:6, 1:6] = True
    expect = np.zeros((7, 7), bool)
    expect[2:5, 2:5] = True
    assert np.array_equal(disc_erode(block, 1.0), expect)


def _digest(directory: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(directory.iterdir())}


def test_determinism_same_seed_same_bytes(tmp_path: Path) -> None:
    for sub, seed in (("a", 5), ("b", 5), ("c", 6)):
        for env in generate_environments(3, seed=seed, size="small", resolution_m=RES):
            save_environment(env, tmp_path / sub)
    a, b, c = _digest(tmp_path / "a"), _digest(tmp_path / "b"), _digest(tmp_path / "c")
    assert a == b
    assert len(a) == 9
    assert set(a.values()).isdisjoint(c.values())
    meta = json.loads((tmp_path / "a" / "env_5_0001.json").read_text())
    assert meta["seed"] == 5 and meta["index"] == 1 and meta["generator_version"] == "1"
    for key in ("family", "size", "n_rooms", "free_area_m2", "bbox", "start", "robot_radius_m", "resolution_m",
                "parameters"):
        assert key in meta


def test_saved_environment_round_trips(tmp_path: Path) -> None:
    env = generate_environment(family="house", size="small", rng=np.random.default_rng(2), resolution_m=RES)
    path = save_environment(env, tmp_path)
    back = load_environment(path)
    assert back.grid == env.grid
    assert back.start == env.start
    check_environment(back)


def test_builtin_demo_is_a_medium_office() -> None:
    env = builtin_environment()
    assert env.metadata["family"] == "office"
    assert 300.0 <= env.free_area_m2 <= 600.0
    assert 10 <= env.metadata["n_rooms"] <= 20
    assert env.grid == builtin_environment("demo").grid
    with pytest.raises(ConfigError, match="valid names: demo"):
        builtin_environment("nope")


def test_bad_arguments_raise_clear_errors() -> None:
    rng = np.random.default_rng(0)
    with pytest.raises(RegistryError, match="valid names: hall, house, institutional, irregular, office"):
        generate_environment(family="castle", size="small", rng=rng)
    with pytest.raises(ConfigError, match="size"):
        generate_environment(family="office", size="huge", rng=rng)
    with pytest.raises(ConfigError, match="resolution_m"):
        generate_environment(family="office", size="small", rng=rng, resolution_m=-1.0)
    with pytest.raises(ConfigError, match="rng"):
        generate_environment(family="office", size="small", rng=3)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="count"):
        list(generate_environments(0, seed=1))


def test_cli_generate_and_show(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "envs"
    args = ["envs", "generate", "--count", "3", "--seed", "11", "--out", str(out), "--size", "small",
            "--resolution", "0.1", "--json"]
    assert main(args) == 0
    report = json.loads(capsys.readouterr().out)
    assert len(report["environments"]) == 3
    first = _digest(out)
    assert main([*args[:7], str(tmp_path / "again"), *args[8:]]) == 0
    assert _digest(tmp_path / "again") == first
    png = tmp_path / "montage.png"
    assert main(["envs", "show", str(out), "--out", str(png), "--max", "2", "--tile", "120"]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["envs", "generate", "--count", "1", "--seed", "1", "--out", str(out), "--family", "x"]) == 2
    assert "unknown environment family 'x'" in capsys.readouterr().err
    assert main(["envs", "show", str(tmp_path / "missing"), "--out", str(png)]) == 2


# --- properties over random seeds (hypothesis) -------------------------------------------------

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from mapcomplete.envs.geometry import clip_polygon, fill_polygon_mask, regular_polygon  # noqa: E402


@settings(max_examples=12, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), family=st.sampled_from(FAMILIES.names()))
def test_properties_random_seeds(seed: int, family: str) -> None:
    env = generate_environment(family=family, size="small", rng=np.random.default_rng(seed), resolution_m=RES)
    check_environment(env)
    spec = SIZES["small"]
    assert spec.min_area_m2 <= env.free_area_m2 <= spec.max_area_m2
    assert spec.min_rooms <= env.metadata["n_rooms"] <= spec.max_rooms


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    n=st.integers(3, 40),
    cx=st.floats(1.0, 9.0), cy=st.floats(1.0, 9.0), radius=st.floats(0.05, 6.0), phase=st.floats(0.0, 6.3),
    angle=st.floats(0.0, 6.3), offset=st.floats(-3.0, 3.0),
)
def test_split_polygon_halves_tile_the_whole(n: int, cx: float, cy: float, radius: float, phase: float,
                                             angle: float, offset: float) -> None:
    """A polygon cut by a line: the halves' cells are disjoint and together are the polygon's cells."""
    shape, res = (200, 200), 0.05
    poly = regular_polygon(cx, cy, radius, n, phase)
    nx, ny = float(np.cos(angle)), float(np.sin(angle))
    c = nx * cx + ny * cy + offset
    left = clip_polygon(poly, [(nx, ny, c)])
    right = clip_polygon(poly, [(-nx, -ny, -c)])

    def full(p: np.ndarray) -> np.ndarray:
        out = np.zeros(shape, bool)
        found = fill_polygon_mask(p, shape, res) if len(p) else None
        if found is not None:
            (r0, r1, c0, c1), m = found
            out[r0:r1, c0:c1] = m
        return out

    whole, a, b = full(poly), full(left), full(right)
    assert not (a & b).any()
    # a cell centre exactly on the cut line may fall to neither half only through rounding of the
    # clipped vertices; allow none here: the union must be the whole
    assert ((a | b) == whole).all()
    # cell centres inside by the even-odd rule, checked against matplotlib's point-in-polygon
    from matplotlib.path import Path as MplPath

    rr, cc = np.nonzero(np.ones(shape, bool))
    pts = np.stack([(cc + 0.5) * res, (rr + 0.5) * res], axis=1)
    ref = MplPath(poly).contains_points(pts).reshape(shape)
    # matplotlib's boundary convention differs on edges: compare away from them
    assert (whole != ref).sum() <= 4 * n



def test_sample_start_draws_reachable_robot_centres_only() -> None:
    """Two rooms joined by a door and a closed pocket: every drawn start is a valid centre of
    the robot's disc in the start's component (never in the pocket, never by a wall); the same
    seed draws the same poses; an environment whose own start is no valid centre is refused."""
    from mapcomplete.envs import sample_start
    from mapcomplete.errors import FloorPlanError

    o, f = int(Cell.OCCUPIED), int(Cell.FREE)
    cells = np.full((20, 30), o, np.uint8)
    cells[1:19, 1:12] = f  # room A
    cells[1:19, 13:20] = f  # room B
    cells[6:14, 12] = f  # the door between them (0.8 m)
    cells[1:19, 22:29] = f  # a pocket behind a wall, not reachable
    grid = OccupancyGrid(cells, 0.1)
    x, y = grid.cell_to_world(5, 5)
    env = Environment(name="two", grid=grid, start=Pose2D(float(x), float(y), 0.0))
    valid = disc_erode(cells == f, 2.0)
    seen = set()
    for pose in (sample_start(env, rng=np.random.default_rng(s), robot_radius_m=0.2) for s in range(200)):
        r, c = (int(v) for v in grid.world_to_cell(pose.x, pose.y))
        assert valid[r, c] and c < 21, (r, c)
        assert -math.pi <= pose.yaw < math.pi
        seen.add(c > 12)
    assert seen == {False, True}  # both rooms
    a = [sample_start(env, rng=np.random.default_rng(7), robot_radius_m=0.2) for _ in range(2)]
    assert a[0] == a[1]
    x, y = grid.cell_to_world(1, 1)  # in a corner: the robot's disc does not fit
    corner = Environment(name="corner", grid=grid, start=Pose2D(float(x), float(y), 0.0))
    with pytest.raises(FloorPlanError, match="environment corner: start cell"):
        sample_start(corner, rng=np.random.default_rng(0), robot_radius_m=0.2)
    with pytest.raises(FloorPlanError, match="robot_radius_m"):
        sample_start(env, rng=np.random.default_rng(0), robot_radius_m=-1.0)
    with pytest.raises(TypeError, match="Generator"):
        sample_start(env, rng=7, robot_radius_m=0.2)  # type: ignore[arg-type]


def test_derived_values_are_computed_once_per_environment_and_key() -> None:
    cells = np.full((3, 4), int(Cell.FREE), np.uint8)
    a = Environment("a", OccupancyGrid(cells, 0.05), Pose2D(0.0, 0.0, 0.0))
    b = Environment("b", OccupancyGrid(cells.copy(), 0.05), Pose2D(0.0, 0.0, 0.0))
    calls: list[tuple[str, int]] = []

    def count(k: int):  # type: ignore[no-untyped-def]
        def compute(env: Environment) -> int:
            calls.append((env.name, k))
            return int(env.free_mask.sum()) + k
        return compute

    assert a.derived(("n", 1), count(1)) == 13
    assert a.derived(("n", 1), count(1)) == 13
    assert a.derived(("n", 2), count(2)) == 14
    assert b.derived(("n", 1), count(1)) == 13
    assert calls == [("a", 1), ("a", 2), ("b", 1)]
    import pickle

    c = pickle.loads(pickle.dumps(a))  # the derived values are not sent to a worker
    assert "_derived_cache" not in c.__dict__ and c.name == "a"
    assert np.array_equal(c.grid.cells, a.grid.cells)


def test_a_worker_reads_an_environment_again_after_its_file_changed(tmp_path: Path) -> None:
    import os

    from mapcomplete.dataset.runs import _load_env
    from mapcomplete.envs import save_environment

    cells = np.full((4, 4), int(Cell.FREE), np.uint8)
    path = save_environment(Environment("e", OccupancyGrid(cells, 0.05), Pose2D(0.1, 0.1, 0.0)), tmp_path)
    first = _load_env(str(path))
    assert _load_env(str(path)) is first
    cells[0, :] = int(Cell.OCCUPIED)
    save_environment(Environment("e", OccupancyGrid(cells, 0.05), Pose2D(0.1, 0.1, 0.0)), tmp_path)
    st = os.stat(path)
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))  # a new mtime even on coarse clocks
    second = _load_env(str(path))
    assert second is not first
    assert int((second.grid.cells == int(Cell.OCCUPIED)).sum()) == 4
