"""Atomic writes give files the mode a plain ``open(path, "w")`` would (issue 17)."""

from __future__ import annotations

import os
import stat
import threading
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest

from mapcomplete import _io
from mapcomplete._io import (
    atomic_open,
    atomic_save_npz,
    atomic_write_bytes,
    atomic_write_json,
    atomic_write_text,
)
from mapcomplete.grid import OccupancyGrid
from mapcomplete.mapio import save_npz, save_ros_map

pytestmark = pytest.mark.skipif(os.name != "posix", reason="file modes are POSIX")


@pytest.fixture
def umask() -> Iterator[Callable[[int], None]]:
    old = os.umask(0o022)
    os.umask(old)

    def set_umask(mask: int) -> None:
        os.umask(mask)

    try:
        yield set_umask
    finally:
        os.umask(old)


def mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


@pytest.mark.parametrize(("mask", "expected"), [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664), (0o000, 0o666)])
def test_new_files_honour_the_umask(tmp_path: Path, umask: Callable[[int], None], mask: int, expected: int) -> None:
    umask(mask)
    atomic_write_text(tmp_path / "a.txt", "hi\n")
    atomic_write_bytes(tmp_path / "b.bin", b"\0")
    atomic_write_json(tmp_path / "c.json", {"a": 1})
    atomic_save_npz(tmp_path / "d.npz", a=np.zeros(2))
    for name in ("a.txt", "b.bin", "c.json", "d.npz"):
        assert mode(tmp_path / name) == expected, name
    save_ros_map(OccupancyGrid(np.ones((2, 2), np.uint8), 0.1), tmp_path / "m.yaml")
    save_npz(OccupancyGrid(np.ones((2, 2), np.uint8), 0.1), tmp_path / "g.npz")
    for name in ("m.yaml", "m.pgm", "g.npz"):
        assert mode(tmp_path / name) == expected, name


def test_umask_is_read_without_changing_it(umask: Callable[[int], None]) -> None:
    umask(0o027)
    assert _io.current_umask() == 0o027
    assert os.umask(0o027) == 0o027  # still set


def test_umask_fallback_without_proc(monkeypatch: pytest.MonkeyPatch, umask: Callable[[int], None]) -> None:
    umask(0o037)
    monkeypatch.setattr(_io, "_PROC_STATUS", "/nonexistent/status")
    assert _io.current_umask() == 0o037
    assert os.umask(0o037) == 0o037


def test_replacing_a_file_keeps_its_mode(tmp_path: Path, umask: Callable[[int], None]) -> None:
    umask(0o022)
    target = tmp_path / "keep.txt"
    target.write_text("old\n")
    target.chmod(0o640)
    atomic_write_text(target, "new\n")
    assert target.read_text() == "new\n" and mode(target) == 0o640
    target.chmod(0o604)
    with atomic_open(target, "w") as fh:
        fh.write("newer\n")
    assert mode(target) == 0o604


def test_setuid_bits_are_not_copied(tmp_path: Path, umask: Callable[[int], None]) -> None:
    umask(0o022)
    target = tmp_path / "s.bin"
    target.write_bytes(b"x")
    target.chmod(0o4755)
    atomic_write_bytes(target, b"y")
    assert mode(target) == 0o755


def test_writes_from_threads_keep_the_umask(tmp_path: Path, umask: Callable[[int], None]) -> None:
    umask(0o027)
    errors: list[BaseException] = []

    def work(i: int) -> None:
        try:
            for j in range(20):
                atomic_write_text(tmp_path / f"t{i}-{j}.txt", "x")
        except BaseException as exc:  # pragma: no cover - reported below
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    assert os.umask(0o027) == 0o027
    assert {mode(p) for p in tmp_path.iterdir()} == {0o640}
