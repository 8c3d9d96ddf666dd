"""Hostile map files (issue 17): YAML alias bombs, zip bombs, pixel bombs, odd types.

The bombs run in a child process with an address-space limit, so a regression
fails the test instead of eating the machine's memory.
"""

from __future__ import annotations

import io
import json
import os
import resource
import subprocess
import sys
import textwrap
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest
import yaml

from mapcomplete.errors import MapFileError
from mapcomplete.grid import Cell, OccupancyGrid, Pose2D
from mapcomplete.mapio import load_image_map, load_map, load_npz, load_ros_map, save_npz

U, F, O = int(Cell.UNKNOWN), int(Cell.FREE), int(Cell.OCCUPIED)
CHILD_MEMORY_BYTES = 2 * 1024**3


def write_pgm(path: Path, pixels: np.ndarray) -> None:
    h, w = pixels.shape
    path.write_bytes(f"P5\n{w} {h}\n255\n".encode() + pixels.astype(np.uint8).tobytes())


def _limit_memory() -> None:  # runs in the child before exec
    resource.setrlimit(resource.RLIMIT_AS, (CHILD_MEMORY_BYTES, CHILD_MEMORY_BYTES))


def load_in_child(path: Path, timeout_s: float = 60.0) -> dict[str, object]:
    """Load ``path`` with ``load_map`` in a memory-limited child; its outcome as a dict."""
    code = textwrap.dedent(
        """
        import json, resource, sys, time
        from mapcomplete.errors import MapCompleteError
        from mapcomplete.mapio import load_map
        t0 = time.perf_counter()
        try:
            load_map(sys.argv[1], resolution_m=0.1)
            out = {"error": None}
        except MapCompleteError as exc:
            out = {"error": type(exc).__name__, "message": str(exc)}
        out["elapsed_s"] = time.perf_counter() - t0
        out["peak_rss_kib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        print(json.dumps(out))
        """
    )
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    proc = subprocess.run(
        [sys.executable, "-c", code, str(path)],
        capture_output=True, text=True, timeout=timeout_s, preexec_fn=_limit_memory, env=env,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    result: dict[str, object] = json.loads(proc.stdout.strip().splitlines()[-1])
    return result


# --------------------------------------------------------------------------- YAML aliases
LAUGHS = (
    'a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n'
    "b: &b [*a,*a,*a,*a,*a,*a,*a,*a,*a]\n"
    "c: &c [*b,*b,*b,*b,*b,*b,*b,*b,*b]\n"
    "d: &d [*c,*c,*c,*c,*c,*c,*c,*c,*c]\n"
    "e: &e [*d,*d,*d,*d,*d,*d,*d,*d,*d]\n"
    "f: &f [*e,*e,*e,*e,*e,*e,*e,*e,*e]\n"
    "g: &g [*f,*f,*f,*f,*f,*f,*f,*f,*f]\n"
    "h: &h [*g,*g,*g,*g,*g,*g,*g,*g,*g]\n"
    "i: &i [*h,*h,*h,*h,*h,*h,*h,*h,*h]\n"
)
GOOD = "image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"


@pytest.mark.parametrize(
    "keys",
    [
        "image: m.pgm\nresolution: 0.05\norigin: *i\n",
        "image: *i\nresolution: 0.05\norigin: [0, 0, 0]\n",
        "image: m.pgm\nresolution: *i\norigin: [0, 0, 0]\n",
    ],
)
def test_yaml_alias_bomb_is_refused_quickly(tmp_path: Path, keys: str) -> None:
    write_pgm(tmp_path / "m.pgm", np.full((2, 2), 254))
    path = tmp_path / "bomb.yaml"
    path.write_text(LAUGHS + keys)
    assert len(path.read_bytes()) < 600
    out = load_in_child(path)
    assert out["error"] == "MapFileError", out
    assert str(path) in str(out["message"]) and "alias" in str(out["message"])
    assert len(str(out["message"])) < 500
    assert float(out["elapsed_s"]) < 5.0  # type: ignore[arg-type]


def test_yaml_alias_refused_and_plain_yaml_still_loads(tmp_path: Path) -> None:
    write_pgm(tmp_path / "m.pgm", np.full((2, 2), 254))
    (tmp_path / "ok.yaml").write_text(GOOD)
    assert load_ros_map(tmp_path / "ok.yaml").cells.tolist() == [[F, F], [F, F]]
    (tmp_path / "alias.yaml").write_text("o: &o [0, 0, 0]\n" + GOOD.replace("[0, 0, 0]", "*o"))
    with pytest.raises(MapFileError, match=r"alias\.yaml.*alias"):
        load_ros_map(tmp_path / "alias.yaml")


@pytest.mark.parametrize(
    ("old", "new", "key"),
    [
        ("0.05", "[" + ", ".join(["0"] * 20000) + "]", "resolution"),
        ("[0, 0, 0]", '"' + "x" * 100_000 + '"', "origin"),
        ("[0, 0, 0]", "[" + ", ".join(["1"] * 20000) + "]", "origin"),
        ("negate: 0", "negate: " + "y" * 100_000, "negate"),
        ("free_thresh: 0.196", "free_thresh: " + "z" * 100_000, "free_thresh"),
        ("negate: 0", "negate: 0\nmode: " + "q" * 100_000, "mode"),
        ("image: m.pgm", "image: [" + ", ".join(["1"] * 20000) + "]", "image"),
    ],
)
def test_wrong_values_are_quoted_short(tmp_path: Path, old: str, new: str, key: str) -> None:
    write_pgm(tmp_path / "m.pgm", np.full((2, 2), 254))
    path = tmp_path / "m.yaml"
    path.write_text(GOOD.replace(old, new))
    with pytest.raises(MapFileError, match=key) as info:
        load_ros_map(path)
    assert str(path) in str(info.value)
    assert len(str(info.value)) < len(str(path)) + 300, str(info.value)[:400]


def test_long_image_name_is_refused_short(tmp_path: Path) -> None:
    path = tmp_path / "m.yaml"
    path.write_text(GOOD.replace("m.pgm", "n" * 100_000 + ".pgm"))
    with pytest.raises(MapFileError, match="image") as info:
        load_ros_map(path)
    assert len(str(info.value)) < len(str(path)) + 300


@pytest.mark.parametrize("digits", [400, 5000])
def test_huge_integer_in_yaml_is_a_map_file_error(tmp_path: Path, digits: int) -> None:
    # 400 digits: float() overflows; 5000: PyYAML's int() refuses more than 4300 digits (ValueError)
    write_pgm(tmp_path / "m.pgm", np.full((2, 2), 254))
    path = tmp_path / "m.yaml"
    path.write_text(GOOD.replace("0.05", "1" * digits))
    with pytest.raises(MapFileError, match=r"m\.yaml") as info:
        load_ros_map(path)
    assert len(str(info.value)) < len(str(path)) + 300


def test_deeply_nested_yaml_is_a_map_file_error(tmp_path: Path) -> None:
    path = tmp_path / "m.yaml"
    path.write_text(GOOD.replace("[0, 0, 0]", "[" * 100_000 + "]" * 100_000))
    with pytest.raises(MapFileError, match=r"m\.yaml"):
        load_ros_map(path)


def test_oversized_yaml_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "big.yaml"
    path.write_text(GOOD + "# " + "x" * (2 * 1024 * 1024) + "\n")
    with pytest.raises(MapFileError, match=r"big\.yaml.*too large"):
        load_ros_map(path)


# --------------------------------------------------------------------------- numeric strings
def test_numeric_strings_are_numbers(tmp_path: Path) -> None:
    # PyYAML (YAML 1.1) reads 5e-2 and 1e+0 as strings; ROS map_server reads them as numbers
    write_pgm(tmp_path / "m.pgm", np.array([[0, 254]]))
    (tmp_path / "m.yaml").write_text(
        "image: m.pgm\nresolution: 5e-2\norigin: [1e-1, -2E+0, 0.5e0]\nnegate: 0\n"
        "occupied_thresh: 6.5e-1\nfree_thresh: '1.96e-1'\n"
    )
    g = load_ros_map(tmp_path / "m.yaml")
    assert g.resolution_m == 0.05
    assert g.origin == Pose2D(0.1, -2.0, 0.5)
    assert g.cells.tolist() == [[O, F]]


@pytest.mark.parametrize(
    ("value", "msg"),
    [("1e999", "finite"), ("nan", "must be a number"), ("1_000", "must be a number"), ("0x10p0", "must be a number")],
)
def test_numeric_strings_still_checked(tmp_path: Path, value: str, msg: str) -> None:
    write_pgm(tmp_path / "m.pgm", np.full((2, 2), 254))
    (tmp_path / "m.yaml").write_text(GOOD.replace("0.05", f"'{value}'"))
    with pytest.raises(MapFileError, match=msg):
        load_ros_map(tmp_path / "m.yaml")


# --------------------------------------------------------------------------- npz
def _npy_header(shape: tuple[int, ...], dtype: str = "|u1") -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": dtype, "fortran_order": False, "shape": shape})
    return buf.getvalue()  # magic string, version and header: no data


def _npz(path: Path, members: dict[str, bytes]) -> Path:
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    return path


def _npy(arr: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, arr)
    return buf.getvalue()


def test_npz_claiming_a_huge_cells_array_is_refused(tmp_path: Path) -> None:
    path = _npz(tmp_path / "bomb.npz", {
        "cells.npy": _npy_header((60_000, 60_000)) + bytes(1000),
        "resolution_m.npy": _npy(np.float64(0.05)),
        "origin.npy": _npy(np.zeros(3)),
    })
    out = load_in_child(path)
    assert out["error"] == "MapFileError", out
    assert "bomb.npz" in str(out["message"]) and "too large" in str(out["message"])
    assert "60000" in str(out["message"])


def test_npz_huge_resolution_array_is_refused(tmp_path: Path) -> None:
    path = _npz(tmp_path / "r.npz", {
        "cells.npy": _npy(np.ones((2, 2), np.uint8)),
        "resolution_m.npy": _npy_header((60_000, 60_000), "<f8") + bytes(1000),
        "origin.npy": _npy(np.zeros(3)),
    })
    with pytest.raises(MapFileError, match=r"r\.npz.*resolution_m.*shape"):
        load_npz(path)


def test_npz_compressed_zeros_over_the_cell_limit(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import mapcomplete.mapio.npz as npz_mod

    save_npz(OccupancyGrid(np.zeros((1000, 1000), np.uint8), 0.05), tmp_path / "z.npz")
    assert (tmp_path / "z.npz").stat().st_size < 20_000
    monkeypatch.setattr(npz_mod, "MAX_CELLS", 999_999)
    with pytest.raises(MapFileError, match=r"z\.npz.*1000 x 1000.*too large"):
        load_npz(tmp_path / "z.npz")
    monkeypatch.setattr(npz_mod, "MAX_CELLS", 1_000_000)
    assert load_npz(tmp_path / "z.npz").shape == (1000, 1000)


@pytest.mark.parametrize(
    ("resolution", "origin", "msg"),
    [
        (np.str_("fast"), np.zeros(3), "resolution_m.*real number"),
        (np.bool_(True), np.zeros(3), "resolution_m.*real number"),
        (np.float64(0.05), np.array([1 + 2j, 0, 0]), "origin.*real numbers"),
        (np.float64(0.05), np.array(["a", "b", "c"]), "origin.*real numbers"),
        (np.float64(np.nan), np.zeros(3), "resolution_m"),
        (np.float64(-1.0), np.zeros(3), "resolution_m"),
    ],
)
def test_npz_wrong_types_are_map_file_errors(tmp_path: Path, resolution: np.ndarray, origin: np.ndarray,
                                             msg: str) -> None:
    path = tmp_path / "t.npz"
    np.savez(path, cells=np.ones((2, 2), np.uint8), resolution_m=resolution, origin=origin)
    with pytest.raises(MapFileError, match=msg) as info:
        load_npz(path)
    assert "t.npz" in str(info.value)


@pytest.mark.parametrize(("flag", "method", "msg"), [(1, 0, "encrypted"), (0, 99, "compression method")])
def test_npz_encrypted_or_unknown_compression(tmp_path: Path, flag: int, method: int, msg: str) -> None:
    path = _npz(tmp_path / "z.npz", {"cells.npy": _npy(np.ones((2, 2), np.uint8))})
    data = bytearray(path.read_bytes())
    local, central = data.find(b"PK\x03\x04"), data.find(b"PK\x01\x02")
    data[local + 6] |= flag
    data[central + 8] |= flag
    if method:
        data[local + 8] = data[central + 10] = method
    path.write_bytes(bytes(data))
    with pytest.raises(MapFileError, match=rf"z\.npz: cannot read npz.*{msg}"):
        load_npz(path)


def test_npz_round_trip_still_works(tmp_path: Path) -> None:
    g = OccupancyGrid(np.array([[U, F], [O, F]], np.uint8), 0.05, Pose2D(1.0, -2.0, 0.25))
    save_npz(g, tmp_path / "g.npz", extra=np.arange(4))
    assert load_npz(tmp_path / "g.npz") == g
    # an int resolution and a float32 origin are fine
    np.savez(tmp_path / "i.npz", cells=np.ones((2, 2), np.uint8), resolution_m=np.int64(1),
             origin=np.zeros(3, np.float32))
    assert load_npz(tmp_path / "i.npz").resolution_m == 1.0


# --------------------------------------------------------------------------- pixel bombs
def test_pgm_pixel_bomb_is_a_map_file_error(tmp_path: Path) -> None:
    path = tmp_path / "bomb.pgm"
    path.write_bytes(b"P5\n100000 100000\n255\n" + bytes(64))
    with pytest.raises(MapFileError, match=r"bomb\.pgm.*too large.*10000000000 pixels"):
        load_image_map(path, resolution_m=0.1)
    (tmp_path / "b.yaml").write_text(GOOD.replace("m.pgm", "bomb.pgm"))
    with pytest.raises(MapFileError, match=r"b\.yaml.*bomb\.pgm.*too large"):
        load_map(tmp_path / "b.yaml")


def test_png_pixel_bomb_is_a_map_file_error(tmp_path: Path) -> None:
    # a PNG header (IHDR) claiming 100000 x 100000 pixels, no image data
    import struct
    import zlib

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    png = (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", 100_000, 100_000, 8, 0, 0, 0, 0))
           + chunk(b"IDAT", zlib.compress(bytes(100))) + chunk(b"IEND", b""))
    (tmp_path / "bomb.png").write_bytes(png)
    with pytest.raises(MapFileError, match=r"bomb\.png.*too large"):
        load_image_map(tmp_path / "bomb.png", resolution_m=0.1)


def test_image_over_the_project_limit_is_refused_before_decoding(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import mapcomplete.mapio.ros_map as ros_map

    path = tmp_path / "big.pgm"
    path.write_bytes(b"P5\n2000 1000\n255\n" + bytes(10))  # truncated: decoding would fail differently
    monkeypatch.setattr(ros_map, "MAX_CELLS", 1_999_999)
    with pytest.raises(MapFileError, match=r"big\.pgm.*2000x1000.*too large"):
        load_image_map(path, resolution_m=0.1)


def test_pil_bomb_warning_is_not_shown(tmp_path: Path) -> None:
    # 12000 x 12000 is above Pillow's warning level (89 M pixels) but below the project's limit
    path = tmp_path / "warn.pgm"
    path.write_bytes(b"P5\n12000 12000\n255\n" + bytes(64))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(MapFileError, match=r"warn\.pgm"):
            load_image_map(path, resolution_m=0.1)


def test_pixel_bomb_cli_prints_one_error_line(tmp_path: Path) -> None:
    for name, header in (("w.pgm", b"P5\n12000 12000\n255\n"), ("e.pgm", b"P5\n100000 100000\n255\n")):
        (tmp_path / name).write_bytes(header + bytes(64))
        proc = subprocess.run(
            [sys.executable, "-m", "mapcomplete", "info", str(tmp_path / name), "--resolution", "0.1"],
            capture_output=True, text=True, timeout=120, preexec_fn=_limit_memory,
        )
        assert proc.returncode == 2, proc.stderr
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error:") and name in lines[0], proc.stderr


def test_normal_yaml_with_bomb_checks_is_unchanged(tmp_path: Path) -> None:
    write_pgm(tmp_path / "m.pgm", np.array([[0, 254], [205, 254]]))
    (tmp_path / "m.yaml").write_text(yaml.safe_dump({"image": "m.pgm", "resolution": 0.1, "origin": [0, 0, 0]}))
    assert np.flipud(load_ros_map(tmp_path / "m.yaml").cells).tolist() == [[O, F], [U, F]]
