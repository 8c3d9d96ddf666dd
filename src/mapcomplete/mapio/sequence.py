"""A directory of saved maps read as a time series, the same way as a bag.

The directory holds map_saver maps (``NAME.yaml`` + the image it names) and/or
``.npz`` maps (:func:`mapcomplete.mapio.save_npz`); other files (the images,
notes, ...) and hidden files are ignored. Sub-directories are not searched.

Order and time stamps (the rule, in this order):

1. **Order.** When every map's file name holds a number, maps are sorted by
   their names in natural order (numbers compared by value, so ``map_9`` comes
   before ``map_10``; the numbers are the digit runs of the name, an optional
   decimal fraction included). Otherwise they are sorted by file modification
   time (ties by name).
2. **Time stamps.** With ``period_s`` the i-th map (0-based) is stamped
   ``i * period_s``. Otherwise, when the last number of every name is a Unix
   time — seconds (``1e9 <= n < 1e10``, e.g. ``map_1718000000.yaml`` from
   ``map_saver_cli -f map_$(date +%s)``), milliseconds (``1e12 <= n < 1e13``)
   or nanoseconds (``1e18 <= n < 1e19``) — that time is the stamp. Otherwise
   the file modification time is the stamp.

Stamps must not decrease in map order; if they do (for example maps copied
in another order than they were saved), :class:`BagError` says so and
suggests ``period_s``.
"""

from __future__ import annotations

import os
import re
from collections.abc import Sequence
from pathlib import Path

from mapcomplete._validation import check_positive_finite
from mapcomplete.errors import BagError, GridError, MapCompleteError
from mapcomplete.mapio.load import YAML_SUFFIXES
from mapcomplete.mapio.npz import load_npz
from mapcomplete.mapio.ros_map import load_ros_map
from mapcomplete.mapio.rosbag import OnBad, SkippedMap, TimedMap

__all__ = ["MAP_SUFFIXES", "list_map_files", "natural_key", "read_map_sequence", "unix_time_from_name"]

#: File suffixes read as maps (lower case).
MAP_SUFFIXES = tuple(YAML_SUFFIXES) + (".npz",)
_NUMBER = re.compile(r"\d+(?:\.\d+)?")
#: (lowest, highest, seconds per unit) of the Unix time spellings recognised in names.
_UNIX_SCALES = ((1e9, 1e10, 1.0), (1e12, 1e13, 1e-3), (1e18, 1e19, 1e-9))


def natural_key(name: str) -> tuple[tuple[int, float, str], ...]:
    """Sort key of ``name`` with its numbers compared by value (``a9`` < ``a10``)."""
    key: list[tuple[int, float, str]] = []
    pos = 0
    for m in _NUMBER.finditer(name):
        if m.start() > pos:
            key.append((0, 0.0, name[pos : m.start()].lower()))
        key.append((1, float(m.group()), m.group()))
        pos = m.end()
    if pos < len(name):
        key.append((0, 0.0, name[pos:].lower()))
    # Text parts sort with (0, ..), numbers with (1, ..): a stable, total order.
    return tuple(key)


def unix_time_from_name(name: str) -> float | None:
    """Seconds of the last number in ``name`` when it spells a Unix time (see the module rule)."""
    numbers = _NUMBER.findall(Path(name).stem)
    if not numbers:
        return None
    n = float(numbers[-1])
    for lo, hi, scale in _UNIX_SCALES:
        if lo <= n < hi:
            return n * scale
    return None


def list_map_files(directory: str | os.PathLike[str]) -> list[Path]:
    """The map files of ``directory`` (unordered rule aside: sorted by name)."""
    d = Path(directory)
    if not d.exists():
        raise BagError(f"{d}: directory not found")
    if not d.is_dir():
        raise BagError(f"{d}: not a directory")
    files = sorted(
        p for p in d.iterdir()
        if p.is_file() and not p.name.startswith(".") and p.suffix.lower() in MAP_SUFFIXES
    )
    if not files:
        raise BagError(
            f"{d}: no saved maps here (expected map_saver .yaml files or .npz maps; "
            f"found {sum(1 for _ in d.iterdir())} other entries)"
        )
    stems: dict[str, Path] = {}
    for p in files:
        if p.stem in stems:
            raise BagError(f"{d}: map {p.stem!r} is saved twice ({stems[p.stem].name}, {p.name})")
        stems[p.stem] = p
    return files


def _ordered(files: Sequence[Path]) -> tuple[list[Path], list[float]]:
    mtimes = {p: p.stat().st_mtime for p in files}
    if all(_NUMBER.search(p.stem) for p in files):
        ordered = sorted(files, key=lambda p: natural_key(p.name))
    else:
        ordered = sorted(files, key=lambda p: (mtimes[p], p.name))
    return ordered, [mtimes[p] for p in ordered]


def read_map_sequence(
    directory: str | os.PathLike[str], *, period_s: float | None = None, on_bad: OnBad | None = None
) -> list[TimedMap]:
    """The maps saved in ``directory`` as :class:`TimedMap` items, in time order (module rule).

    Raises :class:`BagError` for a missing or empty directory, a map saved twice
    under one name, or stamps that decrease in name order; a map file that
    cannot be read raises :class:`mapcomplete.errors.MapFileError` naming it, or,
    with ``on_bad``, is left out and reported to ``on_bad`` as a
    :class:`~mapcomplete.mapio.rosbag.SkippedMap` (the other maps keep their stamps).
    """
    d = Path(directory)
    files = list_map_files(d)
    ordered, mtimes = _ordered(files)
    if period_s is not None:
        step = check_positive_finite("period_s", period_s, exc=BagError)
        stamps = [i * step for i in range(len(ordered))]
    else:
        unix = [unix_time_from_name(p.name) for p in ordered]
        stamps = [u for u in unix if u is not None] if all(u is not None for u in unix) else mtimes
    for i in range(1, len(stamps)):
        if stamps[i] < stamps[i - 1]:
            raise BagError(
                f"{d}: time stamps decrease from {ordered[i - 1].name} to {ordered[i].name} "
                f"(file modification times?); give a fixed period between maps (period_s / --period-s)"
            )
    out: list[TimedMap] = []
    for p, stamp in zip(ordered, stamps):
        try:
            grid = load_npz(p) if p.suffix.lower() == ".npz" else load_ros_map(p)
            try:
                out.append(TimedMap(stamp, grid, p.name))
            except GridError as exc:
                raise BagError(f"{p}: {exc}") from None
        except MapCompleteError as exc:
            if on_bad is None:
                raise
            on_bad(SkippedMap(p.name, str(exc)))
    return out
