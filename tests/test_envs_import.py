"""Importing real floor plans: hand-made plans with written-out answers, every error case, CLI."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from mapcomplete.cli.main import main
from mapcomplete.envs import load_environment
from mapcomplete.envs.floorplan import import_floor_plan
from mapcomplete.errors import FloorPlanError
from mapcomplete.grid import Cell, OccupancyGrid, Pose2D
from mapcomplete.mapio import save_ros_map

RES = 0.1


def plan_image(tmp_path: Path, pixels: np.ndarray, name: str = "plan.png") -> Path:
    path = tmp_path / name
    Image.fromarray(pixels.astype(np.uint8), mode="L").save(path)
    return path


def two_rooms() -> np.ndarray:
    """40x40 px: black walls, a 20x20 px room and a closed 6x6 px pocket (white = free)."""
    img = np.zeros((40, 40), np.uint8)
    img[5:25, 5:25] = 255
    img[30:36, 30:36] = 255
    return img


def test_import_known_area(tmp_path: Path) -> None:
    env, rep = import_floor_plan(plan_image(tmp_path, two_rooms()), resolution_m=RES)
    # robot radius 0.2 m = 2 cells: the disc cannot sweep 3 cells in each corner of the 20x20 room
    assert env.grid.count(Cell.FREE) == 400 - 4 * 3
    assert rep.free_area_m2 == pytest.approx(3.88)
    assert env.metadata["free_area_m2"] == pytest.approx(3.88)
    assert rep.plan_free_area_m2 == pytest.approx(4.36)
    assert rep.unreachable_pockets == 1  # the closed 6x6 room
    assert rep.unreachable_area_m2 == pytest.approx(0.12 + 0.36)
    assert rep.start_chosen
    # image row 0 is the top: the room spans map rows 15..34, columns 5..24
    r, c = (int(v) for v in env.grid.world_to_cell(env.start.x, env.start.y))
    assert 15 + 2 <= r <= 34 - 2 and 5 + 2 <= c <= 24 - 2
    assert env.grid.cells[r, c] == Cell.FREE
    # walls stay occupied, the pocket becomes unknown
    assert env.grid.cells[39 - 32, 32] == Cell.UNKNOWN
    assert env.grid.cells[0, 0] == Cell.OCCUPIED


def test_import_given_start_in_the_small_room(tmp_path: Path) -> None:
    # the 6x6 pocket occupies map rows 4..9, columns 30..35; its centre is at x = y ~ 3.3 m / 0.7 m
    env, rep = import_floor_plan(plan_image(tmp_path, two_rooms()), resolution_m=RES, start=(3.3, 0.7))
    assert env.grid.count(Cell.FREE) == 36 - 12
    assert rep.unreachable_pockets == 1
    assert not rep.start_chosen


def test_import_ros_yaml_uses_its_resolution(tmp_path: Path) -> None:
    cells = np.full((30, 30), int(Cell.OCCUPIED), np.uint8)
    cells[3:27, 3:27] = int(Cell.FREE)
    yaml_path = save_ros_map(OccupancyGrid(cells, 0.05, Pose2D(-1.0, -2.0, 0.0)), tmp_path / "m.yaml")
    env, rep = import_floor_plan(yaml_path)
    assert rep.resolution_m == 0.05
    assert env.grid.origin == Pose2D(-1.0, -2.0, 0.0)
    # radius 0.2 m = 4 cells on a 24x24 room: corners lose the cells outside the swept discs
    free = env.grid.mask(Cell.FREE)
    assert free[3:27, 3:27].sum() == free.sum()
    assert free[3, 3] == 0 and free[15, 3] == 1
    with pytest.raises(FloorPlanError, match="do not pass another"):
        import_floor_plan(yaml_path, resolution_m=0.1)


def test_error_open_to_the_outside(tmp_path: Path) -> None:
    img = two_rooms()
    img[10:15, 0:6] = 255  # a doorway through the outer wall to the image border
    path = plan_image(tmp_path, img, "open.png")
    with pytest.raises(FloorPlanError, match=r"open\.png: the plan is open to the outside"):
        import_floor_plan(path, resolution_m=RES)


def test_error_no_free_space(tmp_path: Path) -> None:
    path = plan_image(tmp_path, np.zeros((10, 10)), "black.png")
    with pytest.raises(FloorPlanError, match=r"black\.png: the floor plan has no free space"):
        import_floor_plan(path, resolution_m=RES)


def test_error_no_reachable_start(tmp_path: Path) -> None:
    img = np.zeros((20, 20), np.uint8)
    img[5:15, 9:11] = 255  # a corridor 0.2 m wide: a robot of radius 0.2 m fits nowhere
    path = plan_image(tmp_path, img, "narrow.png")
    with pytest.raises(FloorPlanError, match=r"narrow\.png: no reachable start"):
        import_floor_plan(path, resolution_m=RES)


def test_error_start_on_wall_or_too_close(tmp_path: Path) -> None:
    path = plan_image(tmp_path, two_rooms(), "p.png")
    with pytest.raises(FloorPlanError, match=r"p\.png: start \(0\.2, 0\.2\) m is not on a free cell"):
        import_floor_plan(path, resolution_m=RES, start=(0.2, 0.2))
    with pytest.raises(FloorPlanError, match="too close to a wall"):
        import_floor_plan(path, resolution_m=RES, start=(0.55, 1.55))
    with pytest.raises(FloorPlanError, match="outside the plan"):
        import_floor_plan(path, resolution_m=RES, start=(50.0, 1.0))


def test_error_image_without_resolution_and_missing_file(tmp_path: Path) -> None:
    path = plan_image(tmp_path, two_rooms(), "p.png")
    with pytest.raises(FloorPlanError, match="needs a resolution"):
        import_floor_plan(path)
    with pytest.raises(FloorPlanError, match="not found"):
        import_floor_plan(tmp_path / "none.png", resolution_m=RES)


def test_cli_import(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    a = plan_image(tmp_path, two_rooms(), "a.png")
    out = tmp_path / "out"
    assert main(["envs", "import", str(a), "--resolution", "0.1", "--out", str(out), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["imports"][0]["free_area_m2"] == pytest.approx(3.88)
    env = load_environment(out / "a.yaml")
    assert env.metadata["family"] == "imported"
    assert env.free_area_m2 == pytest.approx(3.88)
    assert main(["envs", "import", str(a), "--out", str(out)]) == 2
    assert "needs a resolution" in capsys.readouterr().err


def test_import_records_what_the_void_is(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``void``: 'outside' by default, 'unseen' for a SLAM map (the simulator's beams end there);
    another value is refused naming the file; the CLI's ``--void`` sets it."""
    a = plan_image(tmp_path, two_rooms(), "a.png")
    env, _ = import_floor_plan(a, resolution_m=RES)
    assert env.metadata["void"] == "outside" and env.void == "outside"
    env, _ = import_floor_plan(a, resolution_m=RES, void="unseen")
    assert env.void == "unseen"
    with pytest.raises(FloorPlanError, match=r"a\.png: void must be one of outside, unseen, got 'glass'"):
        import_floor_plan(a, resolution_m=RES, void="glass")
    out = tmp_path / "out"
    assert main(["envs", "import", str(a), "--resolution", "0.1", "--void", "unseen", "--out", str(out), "-q"]) == 0
    assert load_environment(out / "a.yaml").void == "unseen"
    with pytest.raises(SystemExit) as exc:
        main(["envs", "import", str(a), "--resolution", "0.1", "--void", "glass", "--out", str(out)])
    assert exc.value.code == 2 and "invalid choice: 'glass'" in capsys.readouterr().err
