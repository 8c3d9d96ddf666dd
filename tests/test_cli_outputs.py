"""CLI contracts shared by every command: output locations checked before the work, global options
after the sub-command, no third-party log lines on stderr."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mapcomplete.cli.common import ensure_output_dir, ensure_output_file
from mapcomplete.cli.main import build_parser, main
from mapcomplete.errors import MapCompleteError, OutputError
from mapcomplete.grid import Cell, OccupancyGrid
from mapcomplete.mapio import save_npz


def _blocker(tmp_path: Path) -> Path:
    """A regular file: a folder below it can never be created (not even by root)."""
    f = tmp_path / "file.txt"
    f.write_text("not a folder\n")
    return f


def test_ensure_output_dir(tmp_path: Path) -> None:
    blocker = _blocker(tmp_path)
    assert issubclass(OutputError, MapCompleteError)
    new = tmp_path / "a" / "b"
    assert ensure_output_dir(new) == new and not new.exists()  # checked, not created
    assert ensure_output_dir(new, create=True) == new and new.is_dir()
    assert sorted(p.name for p in new.iterdir()) == []  # the probe file is gone
    with pytest.raises(OutputError, match=r"file\.txt: exists and is not a folder"):
        ensure_output_dir(blocker)
    with pytest.raises(OutputError, match=r"file\.txt/sub: cannot create the folder: .*file\.txt is a file"):
        ensure_output_dir(blocker / "sub")
    with pytest.raises(OutputError, match=r"file\.txt/sub/x\.png: cannot create the folder"):
        ensure_output_file(blocker / "sub" / "x.png")
    with pytest.raises(OutputError, match=r"is a folder, not a file"):
        ensure_output_file(tmp_path)
    with pytest.raises(OutputError, match=r"x\.jpg: expected a \.png file"):
        ensure_output_file(tmp_path / "x.jpg", suffix=".png")
    assert ensure_output_file(tmp_path / "new" / "x.png", suffix=".png") == tmp_path / "new" / "x.png"
    assert not (tmp_path / "new").exists()


def _bad_output_cases(tmp_path: Path) -> list[tuple[list[str], Path]]:
    """(argv, the output path the error must name): every input is missing too, so the output
    check must come first for the error to name the output."""
    blocker = _blocker(tmp_path)
    bad_dir = blocker / "sub"
    missing = str(tmp_path / "missing")
    return [
        (["simulate", f"{missing}.yaml", "--seed", "0", "--out", str(bad_dir)], bad_dir),
        (["simulate", f"{missing}.yaml", "--seed", "0", "--out", str(blocker)], blocker),
        (["dataset", "build", "--envs", missing, "--runs-per-env", "1", "--out", str(bad_dir)], bad_dir),
        (["dataset", "info", missing, "--samples", str(bad_dir / "s.png")], bad_dir / "s.png"),
        (["export", missing, "--out", str(bad_dir / "m.onnx")], bad_dir / "m.onnx"),
        (["envs", "show", missing, "--out", str(bad_dir / "m.png")], bad_dir / "m.png"),
        (["envs", "generate", "--count", "1", "--seed", "0", "--out", str(blocker)], blocker),
        (["envs", "import", f"{missing}.yaml", "--out", str(bad_dir)], bad_dir),
        (["evaluate", "--data", missing, "--out", str(bad_dir)], bad_dir),
        (["demo", "--env", f"{missing}.yaml", "--out", str(bad_dir)], bad_dir),
        (["demo", "--env", f"{missing}.yaml", "--out", str(blocker)], blocker),
        (["train", "--config", missing, "--data", missing, "--out", str(bad_dir)], bad_dir),
        (["replay", missing, "--out", str(blocker)], blocker),
        (["predict", f"{missing}.npz", "--saliency", str(bad_dir / "s.png")], bad_dir / "s.png"),
    ]


def test_unwritable_outputs_are_one_error_line_before_any_work(tmp_path: Path,
                                                              capsys: pytest.CaptureFixture[str]) -> None:
    for argv, out in _bad_output_cases(tmp_path):
        capsys.readouterr()
        assert main(argv) == 2, argv
        captured = capsys.readouterr()
        lines = captured.err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: "), (argv, captured.err)
        assert f"error: {out}:" in lines[0], (argv, lines[0])
        assert captured.out == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file.txt"]  # nothing was written


def test_global_options_after_the_subcommand() -> None:
    parser = build_parser()
    assert parser.parse_args(["info", "m.npz", "-q"]).quiet is True
    assert parser.parse_args(["-q", "info", "m.npz"]).quiet is True  # not reset by the sub-command
    assert parser.parse_args(["info", "m.npz"]).quiet is False
    args = parser.parse_args(["envs", "import", "p.yaml", "--out", "o", "-v"])
    assert args.verbose is True and args.quiet is False
    assert parser.parse_args(["dataset", "info", "D", "--quiet"]).quiet is True


def test_quiet_and_verbose_together_are_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cells = np.full((4, 4), int(Cell.FREE), np.uint8)
    m = save_npz(OccupancyGrid(cells, 0.5), tmp_path / "m.npz")
    assert main(["info", str(m), "-q"]) == 0
    assert main(["-q", "info", str(m), "-v"]) == 2
    assert "-q/--quiet" in capsys.readouterr().err


def test_third_party_info_logs_stay_off_stderr(tmp_path: Path) -> None:
    """torch registers an atexit hook that logs 'FakeTensor cache stats' at INFO; when Ctrl-C stops
    the torch import before torch has set up its loggers, the hook's records reach the root logger."""
    code = (
        "import atexit, logging, sys\n"
        "from mapcomplete.cli.main import main\n"
        "atexit.register(lambda: logging.getLogger('torch._subclasses.fake_tensor').info('FakeTensor cache stats:'))\n"
        "def ours():\n"
        "    logging.getLogger('mapcomplete.dataset.build').info('our own progress line')\n"
        "    raise KeyboardInterrupt\n"
        "import mapcomplete.cli.info as info\n"
        "info.run = lambda args: ours()\n"
        f"sys.exit(main(['info', {str(tmp_path / 'm.npz')!r}]))\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 130, proc.stderr
    assert "FakeTensor" not in proc.stderr
    assert proc.stderr.splitlines() == ["our own progress line", "error: interrupted"]


def test_count_options_below_one_are_one_error_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """`check_count`: a count option below 1 is refused naming the option and the value; None
    (not given) and 1 pass."""
    from mapcomplete.cli.common import check_count
    from mapcomplete.errors import ConfigError

    check_count("--workers", None)
    check_count("--workers", 1)
    with pytest.raises(ConfigError, match=r"^--workers: expected an integer >= 1, got 0$"):
        check_count("--workers", 0)
    for argv, msg in ((["envs", "generate", "--count", "0", "--seed", "1", "--out", str(tmp_path / "e")], "--count"),
                      (["dataset", "real", "--realmaps", str(tmp_path), "--runs-per-env", "-2",
                        "--out", str(tmp_path / "r")], "--runs-per-env")):
        assert main(argv) == 2
        assert capsys.readouterr().err.startswith(f"error: {msg}: expected an integer >= 1, got ")
