"""One source stamp for numba's on-disk cache of every kernel of this package.

numba (``cache=True``) stamps a kernel's cache with the contents of the kernel's own file
only: a change in a function it calls from another file (``_dda_start`` inlined into the
map update, say) or in a constant it imports would leave it loading stale machine code.
:func:`share_source_stamp` replaces that stamp with one over all the files of the package,
so a change to any kernel file recompiles every kernel once, as when they were one file.
It changes only when the cache is thrown away, never what a kernel computes.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable
from pathlib import Path
from typing import Any

__all__ = ["KERNEL_SOURCES", "source_stamp", "share_source_stamp"]

#: the files whose contents every kernel's cache is keyed on
KERNEL_SOURCES: tuple[Path, ...] = tuple(sorted(Path(__file__).resolve().parent.glob("*.py")))


def source_stamp(files: Iterable[Path | str]) -> bytes:
    """sha256 over the names and contents of ``files`` (in the order given)."""
    h = hashlib.sha256()
    for f in files:
        p = Path(f)
        h.update(p.name.encode())
        h.update(b"\0")
        h.update(p.read_bytes())
        h.update(b"\0")
    return h.digest()


_STAMP = source_stamp(KERNEL_SOURCES)


def share_source_stamp(namespace: dict[str, Any], files: Iterable[Path | str] | None = None) -> int:
    """Key the cache of every numba kernel defined in the module ``namespace`` (its
    ``globals()``) on the contents of ``files`` (default: :data:`KERNEL_SOURCES`).

    Call it at the end of the module, before any kernel runs. Returns the number of kernels
    stamped (0 if this numba keeps its cache index elsewhere, or the package's sources cannot
    be read; then numba's own per-file stamp applies, which ``tests/test_sim_kernels_cache.py``
    notices).
    """
    if files is None and not KERNEL_SOURCES:
        return 0  # no sources to read (a zipped or sources-less install): numba's own stamps
    stamp = _STAMP if files is None else source_stamp(files)
    name = namespace.get("__name__")
    n = 0
    for obj in list(namespace.values()):
        py_func = getattr(obj, "py_func", None)
        if py_func is None or getattr(py_func, "__module__", None) != name:
            continue  # not a kernel, or one imported from another module (stamped there)
        index = getattr(getattr(obj, "_cache", None), "_cache_file", None)
        if index is not None and isinstance(getattr(index, "_source_stamp", None), bytes):
            index._source_stamp = stamp
            n += 1
    return n
