"""Atomic file writes: write to a temporary file in the same folder, then rename.

A reader never sees a half-written file, and a crash (even ``kill -9``) leaves
either the old file or the new one.

File modes: a new file gets ``0o666 & ~umask`` (what ``open(path, "w")`` gives;
``tempfile.mkstemp`` alone would leave every file ``0o600``), and a file that
replaces an existing regular file keeps that file's permission bits (without
set-user-ID, set-group-ID or sticky bits), as writing it in place would. The
umask is read once per write, from ``/proc/self/status`` where there is one, so
it is never changed, even for a moment, under other threads.
"""

from __future__ import annotations

import contextlib
import json
import os
import stat
import tempfile
import threading
import zipfile
import zlib
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import IO, Any

import numpy as np

__all__ = [
    "atomic_open",
    "atomic_write_bytes",
    "atomic_write_text",
    "atomic_write_json",
    "atomic_save_npz",
    "StreamedArray",
    "NpzFrames",
    "npz_member_nbytes",
    "current_umask",
]

_PROC_STATUS = "/proc/self/status"
_UMASK_LOCK = threading.Lock()


def current_umask() -> int:
    """The process's umask, read without changing it where the system allows.

    Linux (4.7 and later) shows it in ``/proc/self/status``; elsewhere it is read
    by setting a strict umask (``0o077``) and putting the old one back at once: a
    file another thread creates in between is then too private, never too open.
    """
    try:
        with open(_PROC_STATUS, encoding="ascii", errors="replace") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8) & 0o777
    except (OSError, ValueError, IndexError):
        pass
    with _UMASK_LOCK:
        old = os.umask(0o077)
        os.umask(old)
    return old & 0o777


def _mode_for(target: Path) -> int:
    """Permission bits for a file written to ``target`` (see the module docstring)."""
    try:
        st = os.stat(target)
    except OSError:
        st = None
    if st is not None and stat.S_ISREG(st.st_mode):
        return stat.S_IMODE(st.st_mode) & 0o777
    return 0o666 & ~current_umask()


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike[str], mode: str = "wb") -> Iterator[IO[Any]]:
    """Open a temporary file beside ``path``; on success it is fsynced and renamed onto ``path``.

    The file gets the mode a plain ``open(path, "w")`` would give it (module docstring).
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        with os.fdopen(fd, mode) as fh:
            if hasattr(os, "fchmod"):
                os.fchmod(fh.fileno(), _mode_for(target))
            else:  # pragma: no cover - Windows
                os.chmod(tmp, _mode_for(target))
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    with atomic_open(path, "wb") as fh:
        fh.write(data)


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    with atomic_open(path, "w") as fh:
        fh.write(text)


def atomic_write_json(path: str | os.PathLike[str], obj: Any, *, indent: int = 2) -> None:
    atomic_write_text(path, json.dumps(obj, indent=indent, sort_keys=True, default=_json_default) + "\n")


class StreamedArray:
    """An array for :func:`atomic_save_npz` given by its ``shape``, ``dtype`` and its parts along
    the first axis (``parts()`` yields arrays of ``shape[1:]`` or ``[k, *shape[1:]]``), written
    one part at a time: a stack of snapshots is never held whole in memory.

    ``run_length=True`` compresses the member with zlib's run-length strategy (``Z_RLE``)
    instead of the default one: for occupancy maps (long runs of one cell state) it takes about
    a quarter of the time for a member a few per cent larger (26 snapshots of a 13,700 m²
    building: 0.31 s / 2.49 MB against 1.39 s / 2.41 MB). The member is still plain deflate,
    read by ``np.load`` and any zip reader as before."""

    def __init__(
        self, shape: tuple[int, ...], dtype: Any, parts: Callable[[], Iterable[Any]], *, run_length: bool = False
    ) -> None:
        self.shape = tuple(int(v) for v in shape)
        self.dtype = np.dtype(dtype)
        self.parts = parts
        self.ndim = len(self.shape)
        self.run_length = bool(run_length)

    def __len__(self) -> int:
        return self.shape[0]


def atomic_save_npz(path: str | os.PathLike[str], **arrays: Any) -> None:
    """``np.savez_compressed`` to ``path`` atomically; a :class:`StreamedArray` value is written
    part by part (the file is the same as for the whole array)."""
    if not any(isinstance(v, StreamedArray) for v in arrays.values()):
        with atomic_open(path, "wb") as fh:
            np.savez_compressed(fh, **arrays)
        return
    # what np.savez_compressed does, member by member
    with atomic_open(path, "wb") as fh, zipfile.ZipFile(fh, mode="w", compression=zipfile.ZIP_DEFLATED,
                                                        allowZip64=True) as zf:
        for name, value in arrays.items():
            with zf.open(name + ".npy", "w", force_zip64=True) as member:
                if isinstance(value, StreamedArray):
                    if value.run_length:
                        _use_run_length(member)
                    _write_streamed(member, value, name)
                else:
                    np.lib.format.write_array(member, np.asanyarray(value), allow_pickle=False)


def _use_run_length(member: IO[bytes]) -> None:
    """Make a zip member opened for writing, before its first byte, compress with ``Z_RLE``.

    zipfile has no public way to choose zlib's strategy. Its member writer keeps the compressor
    in ``_compressor`` and only calls ``compress`` and ``flush`` on it (the CRC and the sizes
    are computed by zipfile itself), so a ``Z_RLE`` compressor put there before the first write
    gives a valid deflate member. Where the attribute is missing (another Python), the default
    compressor stays: the same file contents, just slower to write. ``tests/test_sim_snapshot.py``
    checks that the swap happens on the Python the lock file installs."""
    if isinstance(getattr(member, "_compressor", None), type(zlib.compressobj())):
        member._compressor = zlib.compressobj(1, zlib.DEFLATED, -15, 8, zlib.Z_RLE)  # type: ignore[attr-defined]


def _write_streamed(member: IO[bytes], value: StreamedArray, name: str) -> None:
    header = {"descr": np.lib.format.dtype_to_descr(value.dtype), "fortran_order": False, "shape": value.shape}
    np.lib.format.write_array_header_1_0(member, header)
    row = value.shape[1:]
    n = 0
    for part in value.parts():
        arr = np.ascontiguousarray(part, value.dtype)
        if arr.shape == row:
            k = 1
        elif arr.shape[1:] == row and arr.ndim == len(row) + 1:
            k = arr.shape[0]
        else:
            raise ValueError(f"{name}: a part of shape {arr.shape} does not fit an array of shape {value.shape}")
        n += k
        if n > value.shape[0]:
            raise ValueError(f"{name}: more parts than the {value.shape[0]} of its shape {value.shape}")
        member.write(arr.reshape(-1).view(np.uint8).data)
    if n != value.shape[0]:
        raise ValueError(f"{name}: {n} parts written, its shape {value.shape} needs {value.shape[0]}")


class NpzFrames:
    """The frames of a 3-D array member ``NAME.npy`` of an ``.npz`` file, decompressed one at a
    time when indexed: a run of a large building (722 maps of 4,473 x 4,965 cells: 16 GB
    decompressed) is read without holding the stack in memory.

    ``frames[i]`` reads frame ``i`` ([rows, cols], a new array); reading forward continues the
    open deflate stream, reading backward starts it again (correct, but each backward step
    costs a decompression from the start: walk the frames in order). ``nbytes`` is what the
    reader holds (one frame), not the stack's size. Reads are serialised by a lock, so threads
    may share one reader.
    """

    def __init__(self, path: str | os.PathLike[str], name: str) -> None:
        self.path = Path(path)
        self.name = name
        self._zf = zipfile.ZipFile(self.path)
        try:
            self._fh: IO[bytes] = self._zf.open(f"{name}.npy")
            version = np.lib.format.read_magic(self._fh)
            if version == (1, 0):
                shape, fortran, dtype = np.lib.format.read_array_header_1_0(self._fh)
            elif version == (2, 0):
                shape, fortran, dtype = np.lib.format.read_array_header_2_0(self._fh)
            else:
                raise ValueError(f"member {name!r}: unsupported .npy format version {version}")
            if fortran or len(shape) != 3 or dtype.hasobject:
                raise ValueError(f"member {name!r}: expected a C-ordered 3-D array, got shape {shape}"
                                 f"{' in Fortran order' if fortran else ''} of {dtype}")
        except BaseException:
            self._zf.close()
            raise
        self._data_start = self._fh.tell()
        self.shape: tuple[int, int, int] = (int(shape[0]), int(shape[1]), int(shape[2]))
        self.dtype = np.dtype(dtype)
        self.ndim = 3
        self._frame_bytes = self.shape[1] * self.shape[2] * self.dtype.itemsize
        self._lock = threading.Lock()

    @property
    def nbytes(self) -> int:
        return self._frame_bytes

    def __len__(self) -> int:
        return self.shape[0]

    def __getitem__(self, index: int) -> np.ndarray[Any, Any]:
        i = int(index)
        if i < 0:
            i += self.shape[0]
        if not 0 <= i < self.shape[0]:
            raise IndexError(f"{self.path}: frame {index} of {self.shape[0]}")
        with self._lock:
            self._fh.seek(self._data_start + i * self._frame_bytes)
            buf = self._fh.read(self._frame_bytes)
        if len(buf) != self._frame_bytes:
            raise ValueError(f"{self.path}: member {self.name!r} ends inside frame {i}")
        return np.frombuffer(buf, self.dtype).reshape(self.shape[1:]).copy()

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray[Any, Any]:
        out = np.stack([self[i] for i in range(self.shape[0])]) if self.shape[0] else np.zeros(self.shape, self.dtype)
        return out if dtype is None else out.astype(dtype)

    def close(self) -> None:
        self._fh.close()
        self._zf.close()

    def __del__(self) -> None:
        with contextlib.suppress(Exception):
            self.close()


def npz_member_nbytes(path: str | os.PathLike[str], name: str) -> int:
    """Uncompressed size of member ``NAME.npy`` of an ``.npz`` file, bytes (from the zip directory)."""
    with zipfile.ZipFile(path) as zf:
        return int(zf.getinfo(f"{name}.npy").file_size)


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"Object of type {type(obj).__name__} is not JSON serializable")
