"""Standard output that cannot be written (issue 17): one ``error:`` line, exit 2; a closed pipe is quiet."""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mapcomplete.cli.main import main
from mapcomplete.grid import OccupancyGrid
from mapcomplete.mapio import save_npz

DEV_FULL = Path("/dev/full")


def make_map(tmp_path: Path) -> Path:
    return save_npz(OccupancyGrid(np.ones((3, 4), np.uint8), 0.1), tmp_path / "g.npz")


@pytest.mark.skipif(not DEV_FULL.exists(), reason="needs /dev/full")
@pytest.mark.parametrize("extra", [[], ["--json"]])
def test_stdout_on_a_full_disk_is_one_error_line(tmp_path: Path, extra: list[str]) -> None:
    path = make_map(tmp_path)
    with DEV_FULL.open("w") as full:
        proc = subprocess.run(
            [sys.executable, "-m", "mapcomplete", "info", str(path), *extra],
            stdout=full, stderr=subprocess.PIPE, text=True, timeout=120,
        )
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("error:") and "standard output" in lines[0], proc.stderr
    assert "No space left" in lines[0]


@pytest.mark.skipif(os.name != "posix", reason="pipes and SIGPIPE are POSIX")
def test_closed_pipe_is_quiet(tmp_path: Path) -> None:
    path = make_map(tmp_path)
    # a reader that goes away before the writer is done: the writer sees EPIPE
    code = (
        "import sys, os\n"
        "r, w = os.pipe()\n"
        "os.close(r)\n"
        "os.dup2(w, 1)\n"
        "from mapcomplete.cli.main import main\n"
        "sys.exit(main(sys.argv[1:]))\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code, "info", str(path), "--json"],
        capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == "", proc.stderr


def test_stdout_errors_in_process(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                  capsys: pytest.CaptureFixture[str]) -> None:
    import errno

    path = make_map(tmp_path)

    class Full:
        def write(self, text: str) -> int:
            raise OSError(errno.ENOSPC, "No space left on device")

        def flush(self) -> None:
            raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(sys, "stdout", Full())
    assert main(["info", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: cannot write to standard output"), err


def test_other_os_errors_are_not_blamed_on_stdout(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    import mapcomplete.cli.info as info

    def broken(*_: object) -> None:
        raise OSError(5, "Input/output error")

    monkeypatch.setattr(info, "load_map_arg", broken)
    stdout = sys.stdout
    with contextlib.suppress(OSError):  # whether main reports it or lets it through, it is not stdout's
        main(["info", str(make_map(tmp_path))])
    assert "standard output" not in capsys.readouterr().err
    assert sys.stdout is stdout  # put back


def test_stdout_is_put_back_and_output_arrives(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    stdout = sys.stdout
    assert main(["info", str(make_map(tmp_path)), "--json"]) == 0
    assert sys.stdout is stdout
    assert '"width": 4' in capsys.readouterr().out
