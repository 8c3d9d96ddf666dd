"""The real-building benchmark: the case-set builder on a literal two-room map (written-out
labels), the robot set-up registry, coarsening, the CLI's error lines, and end-to-end runs on a
tiny real-map folder (one XML plan, one ROS map) with a stand-in predictor and a tiny model."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from mapcomplete.cli.main import main
from mapcomplete.dataset.store import DatasetStore
from mapcomplete.envs import Environment
from mapcomplete.envs.realmaps import RealMap
from mapcomplete.errors import ConfigError, DatasetError, EvaluationError, RegistryError
from mapcomplete.evaluation.realbench import (
    BENCH_CRITERIA,
    DEFAULT_SETUPS,
    KILL_EVAL_ENV,
    SETUPS,
    RobotSetup,
    build_real_data,
    coarsen_cells,
    coarsen_environment,
    env_name,
    get_setups,
    group_of,
    run_monotonicity,
    run_real_benchmark,
)
from mapcomplete.evaluation.realcases import CaseOptions, build_case_set, complete_map
from mapcomplete.grid import Cell, OccupancyGrid, Pose2D
from mapcomplete.mapio import save_ros_map
from mapcomplete.stopping import DEFAULT_ONLINE_CRITERION, parse_criterion_spec

ROOT = Path(__file__).resolve().parents[1]
REALMAPS = ROOT.parent / "shared" / "realmaps"

# ------------------------------------------------------------------ the literal two-room map
RES_M = 0.1
#: rows 0..31 x cols 0..107: walls around, room A (cols 1..80, 3 m x 8 m), a wall at col 81 with
#: a 0.6 m door (rows 13..18), room B (cols 82..106, 3 m x 2.5 m)
ROOM_A = [[0.05, 0.05], [8.15, 0.05], [8.15, 3.15], [0.05, 3.15]]
ROOM_B = [[8.15, 0.05], [10.75, 0.05], [10.75, 3.15], [8.15, 3.15]]
ROOMS = [{"id": "A", "label": "OFFICE", "polygon_m": ROOM_A}, {"id": "B", "label": "CLASSROOM", "polygon_m": ROOM_B}]
N_TRUTH = 30 * 80 + 30 * 25 + 6  # free cells of A, B and the door: 3156


def two_room_grid() -> OccupancyGrid:
    cells = np.full((32, 108), int(Cell.OCCUPIED), np.uint8)
    cells[1:31, 1:107] = int(Cell.FREE)
    cells[:, 81] = int(Cell.OCCUPIED)
    cells[13:19, 81] = int(Cell.FREE)
    return OccupancyGrid(cells, RES_M, Pose2D(0.0, 0.0, 0.0))


def test_case_set_on_two_rooms() -> None:
    grid = two_room_grid()
    truth = grid.cells == int(Cell.FREE)
    assert truth.sum() == N_TRUTH
    cs = build_case_set(grid, truth, ROOMS, np.random.default_rng(3), start_xy=(2.0, 1.5))
    kinds = [c.kind for c in cs.cases]
    assert kinds[0] == "base" and kinds.count("room-missing") == 1 and kinds.count("corners") == 4
    base = cs.cases[0]
    assert (base.explored, base.area_fraction, base.largest_cluster_m2) == (True, 1.0, 0.0)
    # room A holds the start: never blanked; room B (7.5 m² + the door's 0.06 m², both in its polygon)
    assert cs.skipped["room_of_start"] == 1
    room = cs.of_kind("room-missing")[0]
    assert room.detail["room_id"] == "B" and room.detail["room_label"] == "CLASSROOM"
    assert not room.explored and not room.intended_explored
    assert room.blanked_m2 == pytest.approx(7.56)
    assert room.area_fraction == pytest.approx(2400 / N_TRUTH)  # 0.760: above alpha, so DBSCAN decides
    assert room.largest_cluster_m2 == pytest.approx(7.56)
    # the walls stay: the blanked room's wall cells are still OCCUPIED, its free cells UNKNOWN
    b = room.grid.cells
    assert (b[:, 107] == int(Cell.OCCUPIED)).all() and (b[0, 82:107] == int(Cell.OCCUPIED)).all()
    assert (b[1:31, 82:107] == int(Cell.UNKNOWN)).all() and (b[1:31, 1:81] == int(Cell.FREE)).all()
    for c in cs.of_kind("corners"):
        assert c.explored and c.intended_explored
        patches = c.detail["patch_m2"]
        assert 3 <= len(patches) <= 6 and all(0 < a < 0.9 for a in patches)
        # each patch is a k x k corner square of free cells, each its own cluster
        assert all(math.isclose(math.sqrt(a / 0.01), round(math.sqrt(a / 0.01))) for a in patches)
        assert c.largest_cluster_m2 == pytest.approx(max(patches))
        assert c.blanked_m2 == pytest.approx(sum(patches))
        assert c.area_fraction == pytest.approx(1.0 - sum(patches) / (N_TRUTH * 0.01))
    # seeded: the same generator seed gives the same cases
    again = build_case_set(grid, truth, ROOMS, np.random.default_rng(3), start_xy=(2.0, 1.5))
    assert [c.row() for c in again.cases] == [c.row() for c in cs.cases]



def test_room_walls_seen_from_outside_keeps_only_what_the_corridor_side_saw() -> None:
    """Room B blanked as a robot that never looked in would have mapped it: the shared wall
    (col 81, next to room A's free cells) stays, B's outer walls (row 0, row 31 and col 107 for
    cols 82..107, facing no known free space) and a table inside B go back to UNKNOWN; the label
    is the same as with the walls kept."""
    grid = two_room_grid()
    cells = grid.cells.copy()
    cells[10:13, 95:98] = int(Cell.OCCUPIED)  # a table in room B
    truth = cells == int(Cell.FREE)
    grid = OccupancyGrid(cells, RES_M, grid.origin)
    kw = {"start_xy": (2.0, 1.5)}
    kept = build_case_set(grid, truth, ROOMS, np.random.default_rng(3), options=CaseOptions(corner_sets_per_map=0), **kw)
    seen = build_case_set(grid, truth, ROOMS, np.random.default_rng(3),
                          options=CaseOptions(corner_sets_per_map=0, room_walls="seen-from-outside"), **kw)
    (rk,), (rs,) = kept.of_kind("room-missing"), seen.of_kind("room-missing")
    assert (rk.explored, rk.area_fraction, rk.largest_cluster_m2) == (rs.explored, rs.area_fraction, rs.largest_cluster_m2)
    assert (rk.grid.cells[10:13, 95:98] == int(Cell.OCCUPIED)).all() and (rk.grid.cells[:, 107] == int(Cell.OCCUPIED)).all()
    b = rs.grid.cells
    assert (b[:, 82:108] == int(Cell.UNKNOWN)).all()  # B's inside, its table and its outer walls
    col81 = np.full(32, int(Cell.OCCUPIED), np.uint8)
    col81[13:19] = int(Cell.UNKNOWN)  # the door's free cells lie in B's polygon
    assert (b[:, 81] == col81).all()
    assert (b[:, :81] == cells[:, :81]).all()  # room A and its walls untouched
    assert CaseOptions(room_walls="seen-from-outside").to_dict()["room_walls"] == "seen-from-outside"



def test_the_cli_room_wall_choices_are_the_case_builders() -> None:
    from mapcomplete.cli.common import ROOM_WALLS_CHOICES
    from mapcomplete.evaluation.realcases import ROOM_WALLS

    assert ROOM_WALLS_CHOICES == ROOM_WALLS

@pytest.mark.parametrize(("kw", "msg"), [
    ({"room_walls": "gone"}, "room_walls: expected one of kept, seen-from-outside, got 'gone'"),
    ({"room_wall_reach_m": -0.1}, "room_wall_reach_m: expected a number >= 0 m, got -0.1"),
])
def test_bad_room_wall_options_are_named(kw: dict[str, object], msg: str) -> None:
    with pytest.raises(EvaluationError, match=msg):
        CaseOptions(**kw)  # type: ignore[arg-type]

def test_case_set_without_start_blanks_both_rooms_and_skips_small_ones() -> None:
    grid = two_room_grid()
    truth = grid.cells == int(Cell.FREE)
    cs = build_case_set(grid, truth, ROOMS, np.random.default_rng(0), options=CaseOptions(corner_sets_per_map=0))
    rooms = {c.detail["room_id"]: c for c in cs.of_kind("room-missing")}
    assert set(rooms) == {"A", "B"}
    # blanking room A (and the door) leaves 750 of 3156 cells: below alpha
    assert rooms["A"].area_fraction == pytest.approx(750 / N_TRUTH) and not rooms["A"].explored
    cs = build_case_set(grid, truth, ROOMS, np.random.default_rng(0), options=CaseOptions(min_room_m2=8.0))
    assert [c.detail["room_id"] for c in cs.of_kind("room-missing")] == ["A"]
    assert cs.skipped["room_too_small"] == 1


def test_incomplete_base_is_completed_from_the_environment() -> None:
    grid = two_room_grid()
    truth = grid.cells == int(Cell.FREE)
    cells = grid.cells.copy()
    cells[1:31, 95:107] = int(Cell.UNKNOWN)  # the robot never saw the end of room B
    cells[:, 107] = int(Cell.UNKNOWN)
    seen = OccupancyGrid(cells, RES_M, grid.origin)
    done = complete_map(cells, grid.cells, truth)
    assert (done == grid.cells).all()
    cs = build_case_set(seen, truth, ROOMS, np.random.default_rng(0), options=CaseOptions(corner_sets_per_map=0))
    assert [c.kind for c in cs.cases] == ["base"] and cs.skipped["base_not_explored"] == 1
    cs = build_case_set(seen, truth, ROOMS, np.random.default_rng(0), env_cells=grid.cells,
                        options=CaseOptions(corner_sets_per_map=0))
    assert cs.cases[0].explored and cs.cases[0].detail["base"] == "completed"
    assert len(cs.of_kind("room-missing")) == 2


# ------------------------------------------------------------------ set-ups, coarsening
def test_setup_registry_covers_the_robots_and_names_the_valid_ones() -> None:
    sets = get_setups(None)
    assert [s.name for s in sets] == list(DEFAULT_SETUPS)
    # every registered set-up runs by default but the random starts and the front laser that does
    # not know its start footprint (the shipped model's training set-up), which are named
    assert set(DEFAULT_SETUPS) == set(SETUPS.names()) - {"random-start", "front-180"}
    assert "front-180-footprint" in DEFAULT_SETUPS
    assert SETUPS.get("random-start").start == "random" and all(s.start == "env" for s in sets)
    assert min(s.max_range_m for s in sets) == 5.0 and max(s.max_range_m for s in sets) == 30.0
    assert {s.fov_deg for s in sets} == {180.0, 270.0, 360.0}
    assert {s.resolution_m for s in sets} == {0.05, 0.1}
    assert {s.strategy for s in sets} == {"nearest", "utility"}
    assert [s.name for s in get_setups("reference, coarse")] == ["reference", "coarse"]
    with pytest.raises(RegistryError, match=r"unknown robot set-up 'bogus'; valid names: coarse, coarse-utility, "
                                            r"front-180, front-180-footprint, long-range-270, random-start, "
                                            r"reference, short-range"):
        get_setups("reference,bogus")
    with pytest.raises(RegistryError, match="unknown exploration strategy 'spiral'"):
        RobotSetup("x", "x", strategy="spiral")
    with pytest.raises(ConfigError, match="start must be one of env, random, got 'dock'"):
        RobotSetup("x", "x", start="dock")
    s = SETUPS.get("front-180").sim_config()
    assert s["lidar"]["fov_rad"] == pytest.approx(math.pi) and s["lidar"]["n_beams"] == 180
    assert "mapping" not in s and "known_start_footprint" not in SETUPS.get("front-180").to_dict()
    f = SETUPS.get("front-180-footprint")
    assert f.sim_config() == {**s, "mapping": {"known_start_footprint": True}}
    assert f.to_dict()["known_start_footprint"] is True


def test_coarsen_cells_matches_the_block_rule() -> None:
    rng = np.random.default_rng(5)
    cells = rng.integers(0, 3, (20, 30)).astype(np.uint8)
    out = coarsen_cells(cells, 2.0)
    blocks = cells.reshape(10, 2, 15, 2)
    occ = (blocks == int(Cell.OCCUPIED)).any(axis=(1, 3))
    free = (blocks == int(Cell.FREE)).sum(axis=(1, 3))
    unk = (blocks == int(Cell.UNKNOWN)).sum(axis=(1, 3))
    want = np.where(occ, int(Cell.OCCUPIED), np.where((free >= unk) & (free > 0), int(Cell.FREE), int(Cell.UNKNOWN)))
    assert (out == want).all()
    assert coarsen_cells(cells, 2.5).shape == (8, 12)


def fine_two_rooms() -> Environment:
    """The 10 m x 6 m two-room environment of the stopping tests, on 0.05 m cells."""
    from test_stopping_observer import two_rooms

    env = two_rooms()
    cells = np.kron(env.grid.cells, np.ones((2, 2), np.uint8))
    return Environment(name="fine", grid=OccupancyGrid(cells, 0.05, env.grid.origin), start=env.start,
                       metadata={"rooms": ROOMS})


def test_coarsen_environment_recomputes_the_truth() -> None:
    env = fine_two_rooms()
    coarse = coarsen_environment(env, 0.1)
    assert coarse.resolution_m == 0.1 and coarse.grid.shape == (66, 106)
    assert coarse.metadata["coarsened_from_m"] == 0.05 and coarse.metadata["rooms"] == ROOMS
    assert coarse.free_area_m2 == pytest.approx(env.free_area_m2, rel=0.02)
    assert coarsen_environment(env, 0.05) is env
    with pytest.raises(Exception, match="cannot refine"):
        coarsen_environment(coarse, 0.05)


def test_groups_and_names() -> None:
    assert [group_of(s) for s in ("school", "office", "kth", "radish_slam", "strands", "domestic")] == \
        ["school", "office", "kth", "slam", "slam", "slam"]
    assert env_name(RealMap("floorplans_xml/school/st joseph's.xml", "school", "b", "test")) == "school-st_joseph_s"


def test_monotonicity() -> None:
    t = np.arange(8.0)
    m = run_monotonicity(["a"] * 4 + ["b"] * 4, np.r_[t[:4], t[:4]], np.r_[[0.1, 0.2, 0.3, 0.4], [0.4, 0.3, 0.5, 0.6]])
    assert m["n_runs"] == 2 and m["n_defined"] == 2
    assert m["mean"] == pytest.approx((1.0 + 0.8) / 2) and m["min"] == pytest.approx(0.8)
    assert run_monotonicity(["a"] * 3, t[:3], np.full(3, 0.5))["n_defined"] == 0  # constant: undefined


# ------------------------------------------------------------------ a tiny real-map folder
@pytest.fixture(scope="module")
def realmaps(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from test_envs_xmlplan import two_room_plan

    root = tmp_path_factory.mktemp("realmaps")
    school = root / "floorplans_xml" / "school"
    school.mkdir(parents=True)
    two_room_plan(school)
    kth = root / "kth"
    kth.mkdir()
    save_ros_map(fine_two_rooms().grid, kth / "tworooms.yaml")
    split = {"seed": 0, "maps": [
        {"map": "floorplans_xml/school/plan.xml", "source": "school", "building": "plan", "split": "test"},
        {"map": "kth/tworooms.yaml", "source": "kth", "building": "tworooms", "split": "test"},
    ]}
    (root / "split.yaml").write_text(yaml.safe_dump(split), encoding="utf-8")
    return root


def known_fraction(grids):  # type: ignore[no-untyped-def]
    v = np.array([float(np.count_nonzero(g.known_mask)) / g.cells.size for g in grids])
    return np.clip(2 * v, 0, 1), np.clip(2 * v, 0, 1)


FAST = RobotSetup("fast", "test: 360°, 6 m, 0.1 m cells", resolution_m=0.1, max_range_m=6.0, n_beams=120)


def test_build_real_data_keeps_the_split(realmaps: Path, tmp_path: Path) -> None:
    data = build_real_data(realmaps, tmp_path / "o", splits="test", split_file=realmaps / "split.yaml",
                           setups=[FAST], runs_per_env=1, workers=1)
    store = DatasetStore(data.data_dirs["fast"])
    assert {r.env for r in store.rows(None)} == {"school-plan", "kth-tworooms"}
    assert {r.split for r in store.rows(None)} == {"test"}
    assert json.loads((data.data_dirs["fast"] / "build.json").read_text())["params"]["env_splits"] == \
        {"kth-tworooms": "test", "school-plan": "test"}
    env_json = json.loads((data.envs_dirs[0.1] / "kth-tworooms.json").read_text())
    assert env_json["realmap"]["group"] == "kth" and env_json["coarsened_from_m"] == 0.05
    assert env_json["resolution_m"] == 0.1


def test_build_real_data_excludes_buildings_given_as_one_name(realmaps: Path, tmp_path: Path) -> None:
    """``exclude_buildings="plan"`` is the building 'plan' (not its letters); the rest is built."""
    data = build_real_data(realmaps, tmp_path / "o", splits="test", split_file=realmaps / "split.yaml",
                           setups=[FAST], runs_per_env=1, workers=1, exclude_buildings="plan")
    assert [m.building for m in data.maps] == ["tworooms"]
    with pytest.raises(ConfigError, match="building 'p' to exclude: no map of it in the selection"):
        build_real_data(realmaps, tmp_path / "o2", splits="test", split_file=realmaps / "split.yaml",
                        setups=[FAST], runs_per_env=1, workers=1, exclude_buildings=["p"])


def test_slam_maps_import_with_the_void_asked_for_and_a_mixed_folder_is_refused(realmaps: Path,
                                                                                 tmp_path: Path) -> None:
    """``slam_void="unseen"`` (the default) marks the SLAM maps' environments (here a ROS map given
    the source 'strands'), never a plan's; resuming a folder imported with the other void is refused."""
    from mapcomplete.evaluation.realdata import import_real_environments

    maps = [RealMap("floorplans_xml/school/plan.xml", "school", "plan", "test"),
            RealMap("kth/tworooms.yaml", "strands", "tworooms", "test")]
    out = import_real_environments(maps, realmaps, tmp_path / "e", resolution_m=0.1, slam_void="unseen")
    assert json.loads((out / "school-plan.json").read_text())["void"] == "outside"
    assert json.loads((out / "strands-tworooms.json").read_text())["void"] == "unseen"
    import_real_environments(maps, realmaps, out, resolution_m=0.1, slam_void="unseen")  # resumes
    with pytest.raises(EvaluationError, match=r"strands-tworooms\.json: imported with void 'unseen', but this "
                                              r"build asks for 'outside'"):
        import_real_environments(maps, realmaps, out, resolution_m=0.1, slam_void="outside")
    with pytest.raises(ConfigError, match="slam_void: expected one of outside, unseen, got 'glass'"):
        import_real_environments(maps, realmaps, out, resolution_m=0.1, slam_void="glass")


def test_the_cli_void_choices_are_the_environments() -> None:
    from mapcomplete.cli.common import VOID_CHOICES
    from mapcomplete.envs import VOID_KINDS

    assert VOID_CHOICES == VOID_KINDS


def test_env_splits_must_name_every_environment(tmp_path: Path) -> None:
    from mapcomplete.dataset.build import build_dataset
    from mapcomplete.envs import save_environment

    save_environment(fine_two_rooms(), tmp_path / "e")
    with pytest.raises(DatasetError, match="no split for environment"):
        build_dataset(tmp_path / "e", tmp_path / "d", runs_per_env=1, env_splits={"other": "train"}, progress=False)
    with pytest.raises(DatasetError, match="unknown split"):
        build_dataset(tmp_path / "e", tmp_path / "d", runs_per_env=1, env_splits={"fine": "dev"}, progress=False)


def test_run_real_benchmark_end_to_end(realmaps: Path, tmp_path: Path) -> None:
    out = tmp_path / "bench"
    res = run_real_benchmark(known_fraction, realmaps, [FAST], out, 7, splits=["test"],
                             split_file=realmaps / "split.yaml", runs_per_env=2, workers=1)
    assert res["groups"] == ["school", "kth"]
    for g in ("school", "kth"):
        f = res["by_group"][g]
        assert f["n_envs"] == 1 and f["n_runs"] == 2 and f["n_maps"] > 2
        assert set(f["classification"]) == {"0.5", "0.8"} and 0 <= f["err_A"] <= 1
        assert set(f["stopping"]) == {parse_criterion_spec(c).label for c in BENCH_CRITERIA}
        assert {"cnn(theta=0.5)", "oracle", parse_criterion_spec(DEFAULT_ONLINE_CRITERION).label,
                parse_criterion_spec("cnn-conservative:theta=0.8:hold_s=30").label} <= set(f["stopping"])
        assert f["batch_view"]["n_maps"] <= f["n_maps"]
        assert f["runs_reaching_explored"]["n_runs"] <= f["n_runs"]
        assert f["stopping"]["cnn(theta=0.5)"]["n_stop_first_map"] <= 2
    assert res["overall"]["n_runs"] == 4
    assert set(res["by_split"]) == {"test"} and res["by_split"]["test"]["overall"] == res["overall"]
    # the case set comes from the XML plan only (school); every kind is labelled by the rule
    assert set(res["cases"]["by_group"]) == {"school"}
    assert res["cases"]["overall"]["base_called_explored"]["n"] == 1
    rows = (out / "cases.csv").read_text().splitlines()
    assert rows[0].startswith("setup,env,group,run,kind") and all(",school-plan,school," in r for r in rows[1:])
    assert res["monotonicity"]["real_sequences"]["sequences"] == []
    assert "holds no real map sequence" in res["monotonicity"]["real_sequences"]["note"]
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["selection"]["seed"] == 7 and cfg["setups"][0]["name"] == "fast"
    assert cfg["seeds"]["base_seed"] == 7 and "crc32" in cfg["seeds"]["cases"]
    assert json.loads((out / "results.json").read_text())["overall"] == res["overall"]
    assert "Real-building benchmark" in (out / "report.md").read_text()
    assert (out / "reports" / "fast" / "metrics.json").is_file()
    # resumable: the same call again builds nothing and gives the same figures
    again = run_real_benchmark(known_fraction, realmaps, [FAST], out, 7, splits=["test"],
                               split_file=realmaps / "split.yaml", runs_per_env=2, workers=1)
    assert again["setups"]["fast"]["build"]["n_runs_built"] == 0
    assert again["overall"] == res["overall"] and again["cases"] == res["cases"]
    with pytest.raises(EvaluationError, match="another selection"):
        run_real_benchmark(known_fraction, realmaps, [FAST], out, 8, splits=["test"],
                           split_file=realmaps / "split.yaml", runs_per_env=2, workers=1)


# ------------------------------------------------------------------ CLI
def test_cli_errors(tmp_path: Path, realmaps: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["realbench", "--realmaps", str(tmp_path / "nope"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err == f"error: {tmp_path / 'nope'}: real-map folder not found\n"
    assert main(["realbench", "--realmaps", str(realmaps), "--split-file", str(tmp_path / "none.yaml"),
                 "--out", str(tmp_path / "o")]) == 2
    assert capsys.readouterr().err == f"error: {tmp_path / 'none.yaml'}: real-building split file not found\n"
    assert main(["realbench", "--realmaps", str(realmaps), "--setups", "reference,bogus",
                 "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: unknown robot set-up 'bogus'; valid names: coarse,") and err.count("\n") == 1
    assert main(["realbench", "--out", str(tmp_path / "o")]) == 2
    assert "give --realmaps DIR" in capsys.readouterr().err
    blocker = tmp_path / "file.txt"
    blocker.write_text("x")
    assert main(["realbench", "--realmaps", str(tmp_path / "nope"), "--out", str(blocker / "sub")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {blocker / 'sub'}:") and err.count("\n") == 1
    assert main(["realbench", "--list-setups"]) == 0
    listed = capsys.readouterr().out.splitlines()
    marked = {line.split(":")[0].removesuffix(" (default)") for line in listed if " (default):" in line}
    assert marked == set(DEFAULT_SETUPS) and len(listed) == len(SETUPS.names())
    assert any(line.startswith("front-180-footprint (default):") and "start footprint known" in line
               for line in listed)
    assert any(line.startswith("front-180:") for line in listed)


@pytest.fixture(scope="module")
def tiny_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from mapcomplete.model.train import TrainConfig, train
    from test_evaluation import write_tiny_dataset

    data = write_tiny_dataset(tmp_path_factory.mktemp("tinydata"))
    out = tmp_path_factory.mktemp("model") / "m"
    cfg = TrainConfig(model="tiny", image_size=32, batch_size=8, epochs=1, num_threads=1, patience=0,
                      augment=False, train_split="test", val_split="test", test_split=None)
    train(cfg, data_dir=data, out_dir=out, progress=False)
    return out


def test_cli_end_to_end_with_a_tiny_model(realmaps: Path, tiny_model: Path, tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "r"
    rc = main(["realbench", "--realmaps", str(realmaps), "--split-file", str(realmaps / "split.yaml"),
               "--split", "test", "--model", str(tiny_model), "--setups", "coarse", "--runs-per-env", "1",
               "--workers", "1", "--out", str(out), "--room-walls", "seen-from-outside", "--json"])
    assert rc == 0
    head = json.loads(capsys.readouterr().out)
    assert set(head["by_group"]) == {"school", "kth"} and head["overall"]["n_runs"] == 2
    assert 0.0 <= head["overall"]["accuracy"] <= 1.0
    assert set(head["cases"]) == {"school", "overall"}
    for name in ("results.json", "report.md", "cases.csv", "config.json"):
        assert (out / name).is_file()
    config = json.loads((out / "config.json").read_text())
    assert config["model"]["source"] == str(tiny_model)
    assert config["case_options"]["room_walls"] == "seen-from-outside"
    assert "The blanked room's walls: `seen-from-outside`" in (out / "report.md").read_text()


@pytest.mark.skipif(not (REALMAPS / "floorplans_xml").is_dir(), reason="../shared/realmaps not present")
def test_real_plan_gives_room_cases() -> None:
    """One real school plan: its rooms give room-missing cases labelled not-explored by the rule."""
    from mapcomplete.envs.realmaps import load_realmaps_split
    from mapcomplete.evaluation.realbench import import_real_map

    m = next(m for m in load_realmaps_split() if m.map.endswith("Sabadell3_updated.xml"))
    env = import_real_map(m, REALMAPS, resolution_m=0.1)
    assert env.metadata["realmap"]["group"] == "school" and env.metadata["rooms"]
    cs = build_case_set(env.grid, env.free_mask, env.metadata["rooms"], np.random.default_rng(0),
                        start_xy=(env.start.x, env.start.y))
    assert cs.cases[0].explored
    assert cs.of_kind("room-missing") and all(not c.explored for c in cs.of_kind("room-missing"))
    assert cs.of_kind("corners") and all(c.explored for c in cs.of_kind("corners"))


def test_set_ups_evaluated_on_two_processes_give_the_figures_of_one(realmaps: Path, tiny_model: Path,
                                                                     tmp_path: Path) -> None:
    """With a model file and more than one worker, the set-ups are evaluated in parallel processes
    (each loads the model): the same figures and reports as one process."""
    slow = RobotSetup("fast-short", "test: 360°, 4 m, 0.1 m cells", resolution_m=0.1, max_range_m=4.0, n_beams=90)
    kw = {"splits": ["test"], "split_file": realmaps / "split.yaml", "runs_per_env": 1}
    one = run_real_benchmark(str(tiny_model), realmaps, [FAST, slow], tmp_path / "one", 3, workers=1, **kw)
    two = run_real_benchmark(str(tiny_model), realmaps, [FAST, slow], tmp_path / "two", 3, workers=2, **kw)
    assert two["overall"] == one["overall"] and two["cases"] == one["cases"]
    for name in ("fast", "fast-short"):
        assert two["setups"][name]["overall"] == one["setups"][name]["overall"]
        got, want = (json.loads((tmp_path / d / "reports" / name / "metrics.json").read_text()
                                .replace(str(tmp_path / d), "OUT")) for d in ("two", "one"))
        got.pop("timing_s"), want.pop("timing_s")  # wall times
        assert got == want


def test_an_evaluation_process_killed_by_the_os_is_an_error_not_a_hang(realmaps: Path, tiny_model: Path,
                                                                        tmp_path: Path,
                                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    """The process evaluating one set-up is killed (the stand-in for the OOM killer): the command
    fails with an EvaluationError naming the set-up instead of waiting for ever; run again, it
    resumes from the kept runs and finishes."""
    slow = RobotSetup("fast-short", "test: 360°, 4 m, 0.1 m cells", resolution_m=0.1, max_range_m=4.0, n_beams=90)
    kw = {"splits": ["test"], "split_file": realmaps / "split.yaml", "runs_per_env": 1}
    monkeypatch.setenv(KILL_EVAL_ENV, "fast-short")
    with pytest.raises(EvaluationError, match=r"evaluation process died .* not evaluated: .*fast-short"):
        run_real_benchmark(str(tiny_model), realmaps, [FAST, slow], tmp_path / "out", 3, workers=2, **kw)
    monkeypatch.delenv(KILL_EVAL_ENV)
    again = run_real_benchmark(str(tiny_model), realmaps, [FAST, slow], tmp_path / "out", 3, workers=2, **kw)
    assert set(again["setups"]) == {"fast", "fast-short"}


def test_cli_dataset_real_builds_training_data_of_a_split(realmaps: Path, tmp_path: Path,
                                                          capsys: pytest.CaptureFixture[str]) -> None:
    """`dataset real`: the maps of a split less the excluded buildings, one data set per set-up with
    the snapshot period asked for, every map keeping its building's split; a second run resumes."""
    out = tmp_path / "r"
    argv = ["dataset", "real", "--realmaps", str(realmaps), "--split-file", str(realmaps / "split.yaml"),
            "--split", "test", "--setups", "coarse", "--exclude", "plan", "--runs-per-env", "1",
            "--snapshot-every", "120", "--workers", "1", "--seed", "5", "--out", str(out), "--json"]
    assert main(argv) == 0
    head = json.loads(capsys.readouterr().out)
    assert head["maps"] == ["kth/tworooms.yaml"] and set(head["data"]) == {"coarse"}
    assert head["builds"]["coarse"]["n_runs_built"] == 1
    build = json.loads((out / "data" / "coarse" / "build.json").read_text())["params"]
    assert build["snapshot_every_s"] == 120.0 and build["seed"] == 5 and build["protocol"] == "batch"
    assert build["env_splits"] == {"kth-tworooms": "test"}
    rows = DatasetStore(out / "data" / "coarse").rows(None)
    assert rows and {r.env for r in rows} == {"kth-tworooms"} and {r.split for r in rows} == {"test"}
    assert main(argv) == 0
    assert json.loads(capsys.readouterr().out)["builds"]["coarse"]["n_runs_built"] == 0
    for bad, msg in ((["--exclude", "nowhere"], "error: building 'nowhere' to exclude: no map of it in the selection\n"),
                     (["--exclude", "plan,tworooms"], f"error: {realmaps}: no real map selected\n"),
                     (["--setups", "bogus"], "error: unknown robot set-up 'bogus'; valid names: coarse,"),
                     (["--snapshot-every", "0"], "error: snapshot_every_s: expected a finite number > 0, got 0.0\n"),
                     (["--split", "dev"], "error: unknown split 'dev'; expected one of ")):
        args = [*argv]
        i = args.index(bad[0])
        args[i + 1] = bad[1]
        assert main(args) == 2
        err = capsys.readouterr().err
        assert err.startswith(msg) and err.count("\n") == 1


def test_buildings_by_env_names_environments_as_the_importer_does(tmp_path: Path) -> None:
    from mapcomplete.errors import EnvironmentFileError
    from mapcomplete.evaluation.realdata import buildings_by_env

    split = tmp_path / "split.yaml"
    split.write_text("maps:\n"
                     "- {map: school/North Wing (2).xml, source: school, building: North, split: val}\n"
                     "- {map: kth/kth_1.yaml, source: kth, building: kth_1, split: test}\n")
    # the odd characters of a file name become '_', as in the environment the importer writes
    assert buildings_by_env(split) == {"school-North_Wing_2": "North", "kth-kth_1": "kth_1"}
    with pytest.raises(EnvironmentFileError, match="missing.yaml: real-building split file not found"):
        buildings_by_env(tmp_path / "missing.yaml")
