"""XML vector floor plans: a hand-written two-room plan with written-out cells, errors, the split."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mapcomplete.cli.main import main
from mapcomplete.envs import load_environment
from mapcomplete.envs.floorplan import import_floor_plan
from mapcomplete.envs.realmaps import load_realmaps_split, select_real_maps
from mapcomplete.envs.xmlplan import Room, load_xml_plan, parse_xml_plan, room_mask
from mapcomplete.errors import EnvironmentFileError, FloorPlanError
from mapcomplete.grid import Cell

ROOT = Path(__file__).resolve().parents[1]
REALMAPS = ROOT.parent / "shared" / "realmaps"


def _space(sid: str, label: str, poly: list[tuple[int, int]], walls: list[tuple[tuple[int, int], tuple[int, int]]],
           portals: list[tuple[int, int]]) -> str:
    pts = "".join(f'<point x="{x}" y="{y}" />' for x, y in poly + poly[:1])
    segs = "".join(f'<linesegment><point x="{a[0]}" y="{a[1]}" /><point x="{b[0]}" y="{b[1]}" />'
                   f"<class>WALL</class><type>EXPLICIT</type></linesegment>" for a, b in walls)
    segs += "".join(f'<linesegment><point x="{x}" y="{y}" /><point x="{x}" y="{y}" />'
                    f"<class>PORTAL</class><type>EXPLICIT</type></linesegment>" for x, y in portals)
    return (f'<space id="{sid}"><labels><label>{label}</label></labels><bounding_polygon>{pts}'
            f"</bounding_polygon><space_representation>{segs}</space_representation></space>")


def two_room_plan(tmp_path: Path, *, scale: str | None = None) -> Path:
    """Two 4 m x 4 m rooms side by side (10 px = 1 m, y down), a door in the shared wall at
    (40, 20) px and an entrance to the outside at (0, 20) px, which must stay closed."""
    a = [(0, 0), (40, 0), (40, 40), (0, 40)]
    b = [(40, 0), (80, 0), (80, 40), (40, 40)]
    walls_a = [((0, 0), (40, 0)), ((40, 0), (40, 40)), ((40, 40), (0, 40)), ((0, 40), (0, 0))]
    walls_b = [((40, 0), (80, 0)), ((80, 0), (80, 40)), ((80, 40), (40, 40)), ((40, 40), (40, 0))]
    scale = scale if scale is not None else (
        "<scale><represented_distance><value>9</value><um>pixel</um></represented_distance>"
        "<real_distance><value>90</value><um>cm</um></real_distance></scale>")
    xml = (f"<building>{scale}<floor><spaces>"
           + _space("A", "OFFICE", a, walls_a, [(40, 20), (0, 20)])
           + _space("B", "CORRIDOR", b, walls_b, [(40, 20)])
           + "<space>A</space></spaces></floor></building>")  # a bare reference, not a space
    path = tmp_path / "plan.xml"
    path.write_text(xml, encoding="utf-8")
    return path


def test_parse_reads_scale_rooms_and_doors(tmp_path: Path) -> None:
    plan = parse_xml_plan(two_room_plan(tmp_path))
    assert plan.metres_per_px == pytest.approx(0.1)
    assert plan.door_width_m == pytest.approx(0.9)
    assert [s.id for s in plan.spaces] == ["A", "B"]
    assert plan.spaces[0].portals_px.tolist() == [[40.0, 20.0], [0.0, 20.0]]


def test_rasterise_two_rooms(tmp_path: Path) -> None:
    r = load_xml_plan(two_room_plan(tmp_path), resolution_m=0.1, wall_thickness_m=0.15, margin_m=1.0)
    g = r.grid
    # x from -1 to 9 m, y from -5 to 1 m (image y flipped) at 0.1 m
    assert g.shape == (60, 100)
    assert (g.origin.x, g.origin.y) == pytest.approx((-1.0, -5.0))

    def at(x: float, y: float) -> int:
        rr, cc = g.world_to_cell(x, y)
        return int(g.cells[int(rr), int(cc)])

    assert at(2.0, -2.0) == Cell.FREE and at(6.0, -2.0) == Cell.FREE  # room interiors
    assert at(4.0, -2.0) == Cell.FREE  # the door in the shared wall
    assert at(4.0, -3.0) == Cell.OCCUPIED and at(4.0, -1.0) == Cell.OCCUPIED  # the wall beside it
    # the entrance to the outside stays closed: a wall between the room and the outside
    assert any(at(x, -2.0) == Cell.OCCUPIED for x in np.arange(-0.3, 0.31, 0.1))
    assert at(0.5, -2.0) == Cell.FREE
    assert at(-0.5, -2.0) == Cell.UNKNOWN and at(8.5, -2.0) == Cell.UNKNOWN  # outside
    # every free cell is enclosed: none touches an unknown cell (no beam leaks out)
    free = g.cells == Cell.FREE
    unknown = np.pad(g.cells == Cell.UNKNOWN, 1)
    near_unknown = unknown[:-2, 1:-1] | unknown[2:, 1:-1] | unknown[1:-1, :-2] | unknown[1:-1, 2:]
    assert not (free & near_unknown).any()
    assert [(room.id, room.label) for room in r.rooms] == [("A", "OFFICE"), ("B", "CORRIDOR")]
    assert r.rooms[0].polygon_m == ((0.0, 0.0), (4.0, 0.0), (4.0, -4.0), (0.0, -4.0))
    assert r.rooms[0].area_m2 == pytest.approx(16.0)


def test_room_mask_covers_the_room(tmp_path: Path) -> None:
    r = load_xml_plan(two_room_plan(tmp_path), resolution_m=0.1, margin_m=1.0)
    mask = room_mask(r.grid, r.rooms[1].polygon_m)
    rows, cols = np.nonzero(mask)
    # cell centres from x = 4.0 to 8.0 m, y = -4.0 to 0.0 m, to within half a cell: 41 x 41 cells
    x, y = r.grid.cell_to_world(rows, cols)
    assert (x.min(), x.max(), y.min(), y.max()) == pytest.approx((4.0, 8.0, -4.0, 0.0), abs=0.051)
    assert 40 * 40 <= mask.sum() <= 42 * 42
    assert Room.from_dict(r.rooms[1].as_dict()) == r.rooms[1]
    with pytest.raises(FloorPlanError, match="3"):
        room_mask(r.grid, [[0.0, 0.0], [1.0, 1.0]])


def test_import_xml_reaches_both_rooms_and_keeps_them(tmp_path: Path) -> None:
    env, rep = import_floor_plan(two_room_plan(tmp_path), resolution_m=0.1)
    assert rep.unreachable_pockets == 0
    a = room_mask(env.grid, env.metadata["rooms"][0]["polygon_m"]) & env.free_mask
    b = room_mask(env.grid, env.metadata["rooms"][1]["polygon_m"]) & env.free_mask
    assert a.sum() > 200 and b.sum() > 200  # the robot reaches both rooms through the door
    assert env.metadata["format"] == "xml-plan" and env.metadata["n_rooms"] == 2
    assert env.metadata["door_width_m"] == pytest.approx(0.9)


@pytest.mark.parametrize(("text", "match"), [
    ("<building><floor/></building>", "scale"),
    ("not xml <", "well-formed"),
    ("<plan/>", "<building>"),
])
def test_bad_plans_name_the_file(tmp_path: Path, text: str, match: str) -> None:
    p = tmp_path / "bad.xml"
    p.write_text(text, encoding="utf-8")
    with pytest.raises(FloorPlanError, match=match) as ei:
        load_xml_plan(p)
    assert str(p) in str(ei.value)


def test_bad_scale_and_points(tmp_path: Path) -> None:
    zero = ("<scale><represented_distance><value>0</value></represented_distance>"
            "<real_distance><value>90</value></real_distance></scale>")
    with pytest.raises(FloorPlanError, match="> 0"):
        load_xml_plan(two_room_plan(tmp_path, scale=zero))
    p = two_room_plan(tmp_path)
    p.write_text(p.read_text().replace('x="80"', 'x="eighty"', 1))
    with pytest.raises(FloorPlanError, match="numeric"):
        load_xml_plan(p)
    p.write_text("<building>" + two_room_plan(tmp_path).read_text()[10:].split("<floor>")[0]
                 + "<floor><spaces/></floor></building>")
    with pytest.raises(FloorPlanError, match="no <space>"):
        load_xml_plan(p)


def test_cli_imports_xml(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    plan = two_room_plan(tmp_path)
    assert main(["envs", "import", str(plan), "--resolution", "0.1", "--out", str(tmp_path / "envs"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    env = load_environment(out["imports"][0]["yaml"])
    assert [r["label"] for r in env.metadata["rooms"]] == ["OFFICE", "CORRIDOR"]
    assert main(["envs", "import", "--out", str(tmp_path / "e2")]) == 2
    assert "PLAN files" in capsys.readouterr().err


def test_split_file_is_by_building() -> None:
    maps = load_realmaps_split()
    assert {m.split for m in maps} == {"train", "val", "test"}
    split_of: dict[str, str] = {}
    for m in maps:
        assert split_of.setdefault(m.building, m.split) == m.split
    # every source is in the test split, so every kind of building is measured
    assert {m.source for m in maps if m.split == "test"} >= {"school", "office", "kth"}


def test_split_file_errors(tmp_path: Path) -> None:
    bad = tmp_path / "split.yaml"
    bad.write_text("maps:\n- {map: a.xml, source: school, building: A, split: train}\n"
                   "- {map: b.xml, source: school, building: A, split: test}\n")
    with pytest.raises(EnvironmentFileError, match="two splits"):
        load_realmaps_split(bad)
    with pytest.raises(EnvironmentFileError, match="not found"):
        load_realmaps_split(tmp_path / "none.yaml")
    with pytest.raises(EnvironmentFileError, match="missing"):
        select_real_maps(tmp_path, "train", split_file=None)
    with pytest.raises(EnvironmentFileError, match="unknown split"):
        select_real_maps(tmp_path, "dev")


@pytest.mark.skipif(not REALMAPS.is_dir(), reason="no ../shared/realmaps beside the checkout")
def test_every_real_map_of_the_split_exists_and_one_imports() -> None:
    maps = select_real_maps(REALMAPS, "test")
    assert len(maps) >= 10
    xml = next(m for m in maps if m.map.endswith(".xml"))
    env, rep = import_floor_plan(xml.path(REALMAPS), resolution_m=0.1)
    assert env.metadata["n_rooms"] >= 5 and rep.free_area_m2 > 50.0
