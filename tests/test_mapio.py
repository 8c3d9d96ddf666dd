from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from PIL import Image

from mapcomplete.errors import MapCompleteError, MapFileError
from mapcomplete.grid import Cell, OccupancyGrid, Pose2D
from mapcomplete.mapio import (
    load_image_map,
    load_map,
    load_npz,
    load_ros_map,
    save_npz,
    save_ros_map,
)

U, F, O = int(Cell.UNKNOWN), int(Cell.FREE), int(Cell.OCCUPIED)


def grid() -> OccupancyGrid:
    cells = np.array([[O, O, O], [O, F, U], [F, F, F], [U, U, O]], np.uint8)
    return OccupancyGrid(cells, 0.05, Pose2D(-1.5, 2.25, 0.3))


def write_pgm(path: Path, pixels: np.ndarray) -> None:
    h, w = pixels.shape
    path.write_bytes(f"P5\n{w} {h}\n255\n".encode() + pixels.astype(np.uint8).tobytes())


def write_yaml(path: Path, **keys: object) -> None:
    path.write_text(yaml.safe_dump(keys))


def test_ros_round_trip(tmp_path: Path) -> None:
    g = grid()
    y = save_ros_map(g, tmp_path / "m.yaml")
    assert load_ros_map(y) == g
    assert load_map(y) == g
    # map_saver pixel values, top row of the image is the last grid row
    img = np.asarray(Image.open(tmp_path / "m.pgm"))
    assert img.tolist() == [[205, 205, 0], [254, 254, 254], [0, 254, 205], [0, 0, 0]]
    meta = yaml.safe_load((tmp_path / "m.yaml").read_text())
    assert meta["image"] == "m.pgm" and meta["negate"] == 0 and meta["free_thresh"] == 0.196
    assert meta["occupied_thresh"] == 0.65 and meta["origin"] == [-1.5, 2.25, 0.3]


def test_png_round_trip_and_npz(tmp_path: Path) -> None:
    g = grid()
    assert load_ros_map(save_ros_map(g, tmp_path / "p.yaml", image_format="png")) == g
    save_npz(g, tmp_path / "g.npz")
    assert load_npz(tmp_path / "g.npz") == g
    assert load_map(tmp_path / "g.npz") == g


def test_reads_map_saver_files_from_other_tools(tmp_path: Path) -> None:
    # a 4 x 2 map as map_saver writes it: 254 free, 205 unknown, 0 occupied
    write_pgm(tmp_path / "lab.pgm", np.array([[254, 254, 205, 0], [0, 254, 254, 254]]))
    (tmp_path / "lab.yaml").write_text(
        "image: lab.pgm\nresolution: 0.050000\norigin: [-10.000000, -10.000000, 0.000000]\n"
        "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n\n"
    )
    g = load_map(tmp_path / "lab.yaml")
    assert g.cells.tolist() == [[O, F, F, F], [F, F, U, O]]
    assert g.free_m2 == pytest.approx(5 * 0.0025)
    assert g.occupied_m2 == pytest.approx(2 * 0.0025)
    assert g.unknown_m2 == pytest.approx(0.0025)
    assert g.origin == Pose2D(-10.0, -10.0, 0.0)


PIX = np.array([[0, 50, 100, 128], [180, 205, 230, 255]])


@pytest.mark.parametrize(
    ("mode", "negate", "expected"),
    [
        # p = (255 - v)/255: 1.0, .80, .61, .50 / .29, .196, .098, 0  -> > .65 occ, < .196 free
        ("trinary", 0, [[O, O, U, U], [U, U, F, F]]),
        # p = v/255: 0, .196, .39, .50 / .71, .80, .90, 1
        ("trinary", 1, [[F, U, U, U], [O, O, O, O]]),
        ("scale", 0, [[O, O, U, U], [U, U, F, F]]),
        # raw: value is the occupancy in percent; > 100 unknown; <= 19.6 free, >= 65 occupied
        ("raw", 0, [[F, U, O, U], [U, U, U, U]]),
        # raw + negate: 255 - v -> 255, 205, 155, 127 / 75, 50, 25, 0
        ("raw", 1, [[U, U, U, U], [O, U, U, F]]),
    ],
)
def test_modes_and_negate(tmp_path: Path, mode: str, negate: int, expected: list[list[int]]) -> None:
    write_pgm(tmp_path / "m.pgm", PIX)
    write_yaml(tmp_path / "m.yaml", image="m.pgm", resolution=0.1, origin=[0, 0, 0], negate=negate,
               occupied_thresh=0.65, free_thresh=0.196, mode=mode)
    g = load_ros_map(tmp_path / "m.yaml")
    assert np.flipud(g.cells).tolist() == expected


def test_scale_mode_alpha_is_unknown(tmp_path: Path) -> None:
    rgba = np.zeros((1, 2, 4), np.uint8)
    rgba[..., :3] = 255
    rgba[0, 0, 3] = 255
    rgba[0, 1, 3] = 0
    Image.fromarray(rgba, "RGBA").save(tmp_path / "a.png")
    write_yaml(tmp_path / "a.yaml", image="a.png", resolution=0.1, origin=[0, 0, 0], negate=0,
               occupied_thresh=0.65, free_thresh=0.196, mode="scale")
    assert load_ros_map(tmp_path / "a.yaml").cells.tolist() == [[F, U]]


@pytest.mark.parametrize("mode", ["RGB", "RGBA", "LA", "L"])
def test_plain_image_colour_modes(tmp_path: Path, mode: str) -> None:
    grey = np.array([[255, 0, 255], [255, 255, 0]], np.uint8)
    img = Image.fromarray(grey, "L").convert(mode)
    img.save(tmp_path / "plan.png")
    g = load_image_map(tmp_path / "plan.png", resolution_m=0.1, threshold=0.5)
    assert np.flipud(g.cells).tolist() == [[F, O, F], [F, F, O]]
    assert load_map(tmp_path / "plan.png", resolution_m=0.1, threshold=0.5) == g


def test_image_needs_resolution(tmp_path: Path) -> None:
    Image.fromarray(np.zeros((2, 2), np.uint8)).save(tmp_path / "p.png")
    with pytest.raises(MapFileError, match=r"p\.png.*resolution"):
        load_map(tmp_path / "p.png")


def _bad(tmp_path: Path, text: str, *, image: bool = True) -> Path:
    if image:
        write_pgm(tmp_path / "m.pgm", np.full((2, 2), 254))
    (tmp_path / "m.yaml").write_text(text)
    return tmp_path / "m.yaml"


BASE = "image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"


@pytest.mark.parametrize(
    ("text", "msg"),
    [
        ("- a\n- b\n", "expected a YAML mapping"),
        ("image: [unclosed\n", "invalid YAML"),
        (BASE.replace("image: m.pgm\n", ""), "missing required key 'image'"),
        (BASE.replace("resolution: 0.05\n", ""), "missing required key 'resolution'"),
        (BASE.replace("origin: [0, 0, 0]\n", ""), "missing required key 'origin'"),
        (BASE.replace("0.05", "fast"), "'resolution' must be a number"),
        (BASE.replace("0.05", "-0.05"), "'resolution' must be > 0"),
        (BASE.replace("0.05", "0"), "'resolution' must be > 0"),
        (BASE.replace("0.05", ".nan"), "'resolution' must be finite"),
        (BASE.replace("0.05", ".inf"), "'resolution' must be finite"),
        (BASE.replace("[0, 0, 0]", "[0, x]"), "'origin' must be"),
        (BASE + "mode: fancy\n", "unknown mode 'fancy'"),
        (BASE.replace("negate: 0", "negate: 3"), "'negate' must be 0 or 1"),
        (BASE.replace("0.196", "0.9"), "free_thresh"),
        (BASE.replace("m.pgm", "missing.pgm"), "missing.pgm.*file not found"),
    ],
)
def test_bad_yaml(tmp_path: Path, text: str, msg: str) -> None:
    path = _bad(tmp_path, text)
    with pytest.raises(MapFileError, match=msg) as info:
        load_ros_map(path)
    assert str(path) in str(info.value)


def test_bad_files(tmp_path: Path) -> None:
    with pytest.raises(MapFileError, match="nope.yaml: file not found"):
        load_map(tmp_path / "nope.yaml")
    (tmp_path / "junk.png").write_bytes(b"not an image")
    with pytest.raises(MapFileError, match="junk.png: cannot read image"):
        load_map(tmp_path / "junk.png", resolution_m=0.1)
    (tmp_path / "junk.yaml").write_text(BASE.replace("m.pgm", "junk.png"))
    with pytest.raises(MapFileError, match="junk.yaml.*junk.png.*cannot read image"):
        load_map(tmp_path / "junk.yaml")
    (tmp_path / "x.npz").write_bytes(b"PK garbage")
    with pytest.raises(MapFileError, match="x.npz: cannot read npz"):
        load_map(tmp_path / "x.npz")
    np.savez(tmp_path / "other.npz", a=np.zeros(3))
    with pytest.raises(MapFileError, match="other.npz: not a mapcomplete map"):
        load_map(tmp_path / "other.npz")
    (tmp_path / "m.txt").write_text("hi")
    with pytest.raises(MapFileError, match="unsupported map file type"):
        load_map(tmp_path / "m.txt")
    with pytest.raises(MapFileError, match="is a directory"):
        load_map(tmp_path)


def test_empty_image(tmp_path: Path) -> None:
    (tmp_path / "e.pgm").write_bytes(b"P5\n0 0\n255\n")
    with pytest.raises(MapFileError, match="e.pgm"):
        load_map(tmp_path / "e.pgm", resolution_m=0.1)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.binary(max_size=300), suffix=st.sampled_from([".png", ".pgm", ".npz", ".yaml"]))
def test_random_bytes_raise_only_project_errors(tmp_path: Path, data: bytes, suffix: str) -> None:
    path = tmp_path / f"r{suffix}"
    path.write_bytes(data)
    try:
        load_map(path, resolution_m=0.1)
    except MapCompleteError:
        pass


yaml_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=8),
    lambda c: st.lists(c, max_size=3) | st.dictionaries(st.text(max_size=5), c, max_size=3),
    max_leaves=6,
)


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    doc=st.fixed_dictionaries(
        {},
        optional={
            "image": st.sampled_from(["m.pgm", "x.png", ""]) | yaml_values,
            "resolution": st.floats() | yaml_values,
            "origin": st.lists(st.floats(), max_size=4) | yaml_values,
            "negate": yaml_values,
            "occupied_thresh": st.floats() | yaml_values,
            "free_thresh": st.floats() | yaml_values,
            "mode": st.sampled_from(["trinary", "scale", "raw", "x"]) | yaml_values,
        },
    )
    | yaml_values
)
def test_random_yaml_raises_only_project_errors(tmp_path: Path, doc: object) -> None:
    write_pgm(tmp_path / "m.pgm", np.array([[0, 254], [205, 100]]))
    (tmp_path / "r.yaml").write_text(yaml.safe_dump(doc))
    try:
        load_map(tmp_path / "r.yaml")
    except MapCompleteError:
        pass
