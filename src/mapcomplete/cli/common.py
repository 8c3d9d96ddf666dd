"""Helpers shared by the CLI commands: map arguments, JSON output, progress bars, output checks."""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path
from typing import Any

from mapcomplete.errors import ConfigError, OutputError
from mapcomplete.grid import OccupancyGrid

__all__ = [
    "add_map_options",
    "check_count",
    "load_map_arg",
    "print_json",
    "progress_enabled",
    "ensure_output_dir",
    "ensure_output_file",
]


#: ``--room-walls`` choices: ``mapcomplete.evaluation.realcases.ROOM_WALLS``, written out so that the
#: CLI starts without importing the evaluation package (tests/test_realbench.py checks they agree)
ROOM_WALLS_CHOICES = ("kept", "seen-from-outside")

#: ``--void`` / ``--slam-void`` choices: ``mapcomplete.envs.VOID_KINDS``, written out for the same
#: reason (tests/test_realbench.py checks they agree)
VOID_CHOICES = ("outside", "unseen")
#: the ``--slam-void`` help of ``dataset real`` and ``realbench``
SLAM_VOID_HELP = ("the SLAM maps' unknown (radish_slam, strands, domestic): unseen, beams end there, so a run's maps "
                  "look like the SLAM map (default); or outside, beams pass through it and clear it up to range "
                  "(every build before 2026-12-24); floor plans are always outside")

def add_map_options(parser: argparse.ArgumentParser) -> None:
    """Options that say how to read an image map (ignored for YAML and npz)."""
    parser.add_argument("--resolution", type=float, default=None, metavar="M",
                        help="metres per pixel, required for plain images")
    parser.add_argument("--occupied-thresh", type=float, default=None, metavar="P",
                        help="images only: darkness in [0,1] above which a pixel is an obstacle "
                             "(default: map_server's trinary rule)")
    parser.add_argument("--negate", action="store_true", help="images only: white means occupied")


def load_map_arg(path: str, args: argparse.Namespace) -> OccupancyGrid:
    from mapcomplete.mapio import load_map

    return load_map(path, resolution_m=args.resolution, threshold=args.occupied_thresh, negate=args.negate)


def parse_split(text: str) -> str | tuple[str, ...]:
    """A ``--split`` value: one split name, or several comma-separated (``train,val``)."""
    return tuple(s.strip() for s in text.split(",")) if "," in text else text


def check_count(option: str, value: int | None) -> None:
    """A count option (``--workers``, ``--runs-per-env`` ...) must be >= 1 when given: else a
    :class:`ConfigError` naming the option and the value."""
    if value is not None and value < 1:
        raise ConfigError(f"{option}: expected an integer >= 1, got {value}")


def print_json(obj: Any) -> None:
    sys.stdout.write(json.dumps(obj, indent=2, sort_keys=True) + "\n")


def progress_enabled(args: argparse.Namespace) -> bool:
    """Progress bars go to stderr unless --quiet or stderr is not a terminal."""
    return not getattr(args, "quiet", False) and sys.stderr.isatty()


def _folder_problem(out: Path, *, create: bool) -> str | None:
    """Why no file can be written in the folder ``out`` (``None``: it can)."""
    existing = out
    while not existing.exists() and existing.parent != existing:
        existing = existing.parent
    if not existing.is_dir():
        return f"cannot create the folder: {existing} is a file, not a folder"
    if create:
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            return f"cannot create the folder: {exc.strerror or exc}"
        existing = out
    try:
        with tempfile.NamedTemporaryFile(prefix=".mapcomplete-probe-", dir=existing):
            pass
    except OSError as exc:
        where = "" if existing == out else f" (in {existing})"
        return f"cannot write here{where}: {exc.strerror or exc}"
    return None


def ensure_output_dir(path: str | os.PathLike[str], *, create: bool = False) -> Path:
    """Check, before any long work, that the folder ``path`` can take the command's output files.

    Refuses (:class:`OutputError`, naming ``path``) an existing non-folder, a path below a
    regular file, and a folder where no file can be created: a real probe file is made (and
    removed at once) with :mod:`tempfile` in ``path``, or, while ``path`` does not exist yet, in
    its nearest existing parent (the folder is then made by the command's first write, so a
    command that fails on a bad input leaves nothing behind). ``create=True`` makes the folder now.
    """
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise OutputError(f"{out}: exists and is not a folder; give a folder for the output files")
    problem = _folder_problem(out, create=create)
    if problem is not None:
        raise OutputError(f"{out}: {problem}")
    return out


def ensure_output_file(path: str | os.PathLike[str], *, suffix: str | None = None) -> Path:
    """Check, before any long work, that the file ``path`` can be written (see :func:`ensure_output_dir`).

    Refuses an existing folder at ``path``, a name not ending in ``suffix`` (e.g. ``".png"``, when
    given) and a folder that cannot take it. An existing file is fine: it is replaced atomically.
    """
    out = Path(path)
    if out.is_dir():
        raise OutputError(f"{out}: is a folder, not a file; give a file name")
    if suffix is not None and out.suffix.lower() != suffix.lower():
        raise OutputError(f"{out}: expected a {suffix} file")
    problem = _folder_problem(out.parent, create=False)
    if problem is not None:
        raise OutputError(f"{out}: {problem}")
    return out
