from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mapcomplete import __version__
from mapcomplete.cli.main import main
from mapcomplete.grid import Cell, OccupancyGrid
from mapcomplete.mapio import save_npz, save_ros_map


def make_map(tmp_path: Path) -> Path:
    cells = np.full((20, 40), int(Cell.UNKNOWN), np.uint8)
    cells[5:15, 5:35] = int(Cell.FREE)  # 300 cells
    cells[4, 5:35] = int(Cell.OCCUPIED)  # 30 cells
    return save_ros_map(OccupancyGrid(cells, 0.1), tmp_path / "m.yaml")


def test_version(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    assert capsys.readouterr().out.strip() == f"mapcomplete {__version__}"


def test_info_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = make_map(tmp_path)
    assert main(["info", str(path), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert (info["width"], info["height"], info["resolution_m"]) == (40, 20, 0.1)
    assert info["free_m2"] == pytest.approx(3.0)
    assert info["occupied_m2"] == pytest.approx(0.3)
    assert info["unknown_m2"] == pytest.approx(8.0 - 3.3)


def test_info_text_and_npz_and_image(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = make_map(tmp_path)
    assert main(["info", str(path)]) == 0
    assert "3.00 m2" in capsys.readouterr().out
    save_npz(OccupancyGrid(np.ones((3, 3), np.uint8), 0.5), tmp_path / "g.npz")
    assert main(["info", str(tmp_path / "g.npz"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["free_m2"] == pytest.approx(2.25)
    assert main(["info", str(tmp_path / "m.pgm"), "--resolution", "0.1", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["free_m2"] == pytest.approx(3.0)


def test_info_errors_one_line_exit_2(tmp_path: Path) -> None:
    for args in (["info", str(tmp_path / "none.yaml")], ["info", str(make_map(tmp_path).with_suffix(".pgm"))]):
        proc = subprocess.run([sys.executable, "-m", "mapcomplete", *args], capture_output=True, text=True)
        assert proc.returncode == 2
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error:"), proc.stderr
        assert "Traceback" not in proc.stderr


def test_usage_error_exit_2() -> None:
    proc = subprocess.run([sys.executable, "-m", "mapcomplete", "info"], capture_output=True, text=True)
    assert proc.returncode == 2
    assert "error:" in proc.stderr
