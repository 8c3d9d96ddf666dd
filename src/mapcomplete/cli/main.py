"""The ``mapcomplete`` command line.

Each sub-command lives in its own module of this package; a module that
defines ``ORDER`` (an int for the help listing) and ``register(subparsers)``
is discovered automatically. ``register`` adds a parser and sets its
``func(args) -> int``.

Exit codes: 0 success, 1 the command ran but reports a failed check (documented
per command), 2 a user error (bad file, bad argument), 130 interrupted.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import pkgutil
import sys
from collections.abc import Callable, Iterable, Sequence
from typing import Any, TextIO, cast

from mapcomplete._version import __version__
from mapcomplete.errors import MapCompleteError

__all__ = ["main", "build_parser", "EXIT_OK", "EXIT_CHECK_FAILED", "EXIT_USAGE", "EXIT_INTERRUPTED"]

EXIT_OK = 0
EXIT_CHECK_FAILED = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        self.print_usage(sys.stderr)
        sys.stderr.write(f"error: {message}\n")
        raise SystemExit(EXIT_USAGE)


class _StdoutError(MapCompleteError):
    """Standard output cannot be written (a full disk, a device error)."""


def _point_at_devnull(stream: TextIO) -> None:
    """Send what is still buffered for ``stream`` to os.devnull: the interpreter flushes it at exit,
    and a second failure there would print 'Exception ignored ...' (Python's docs, "Note on SIGPIPE")."""
    try:
        fd = stream.fileno()
    except (OSError, ValueError, AttributeError):  # io.UnsupportedOperation: not a real file
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, fd)
    finally:
        os.close(devnull)


class _GuardedStdout:
    """``sys.stdout`` while a command runs, so that a failed write says it was standard output.

    A closed pipe (the reader, ``head`` say, has all it wants) stays a BrokenPipeError, a
    quiet end; any other OSError (ENOSPC: ``> /dev/full``, EIO) becomes one ``error:`` line.
    """

    def __init__(self, stream: TextIO) -> None:
        self.stream = stream

    def _failed(self, exc: OSError) -> BaseException:
        _point_at_devnull(self.stream)
        if isinstance(exc, BrokenPipeError):
            return exc
        return _StdoutError(f"cannot write to standard output: {exc.strerror or exc}")

    def write(self, text: str) -> int:
        try:
            return self.stream.write(text)
        except OSError as exc:
            raise self._failed(exc) from None

    def writelines(self, lines: Iterable[str]) -> None:
        for line in lines:
            self.write(line)

    def flush(self) -> None:
        try:
            self.stream.flush()
        except OSError as exc:
            raise self._failed(exc) from None

    def __getattr__(self, name: str) -> Any:
        return getattr(self.stream, name)


def _run(func: Callable[[argparse.Namespace], Any], args: argparse.Namespace) -> int:
    """``func(args)`` with standard output guarded, and flushed before the exit code counts."""
    original = sys.stdout
    guarded = _GuardedStdout(original)
    stand_in = cast(TextIO, guarded)
    sys.stdout = stand_in
    try:
        code = int(func(args) or 0)
        guarded.flush()
        return code
    finally:
        if sys.stdout is stand_in:
            sys.stdout = original


def _command_modules() -> list[object]:
    import mapcomplete.cli as pkg

    mods = []
    for info in pkgutil.iter_modules(pkg.__path__):
        if info.name.startswith("_") or info.name in ("main", "common"):
            continue
        mod = importlib.import_module(f"mapcomplete.cli.{info.name}")
        if hasattr(mod, "register"):
            mods.append(mod)
    return sorted(mods, key=lambda m: (getattr(m, "ORDER", 100), m.__name__))


def _add_global_options(parser: argparse.ArgumentParser, *, default: object) -> None:
    verbosity = parser.add_mutually_exclusive_group()
    verbosity.add_argument("-q", "--quiet", action="store_true", default=default,
                           help="print only results and errors")
    verbosity.add_argument("-v", "--verbose", action="store_true", default=default,
                           help="print debugging information")


def _subparsers(parser: argparse.ArgumentParser) -> list[argparse.ArgumentParser]:
    """Every sub-command parser below ``parser``, nested ones (``envs generate``) included."""
    out: list[argparse.ArgumentParser] = []
    for action in parser._actions:  # noqa: SLF001 - argparse keeps sub-parsers only here
        if isinstance(action, argparse._SubParsersAction):  # noqa: SLF001
            for child in dict.fromkeys(action.choices.values()):
                out.append(child)
                out.extend(_subparsers(child))
    return out


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="mapcomplete",
        description="Estimate how complete a robot's occupancy-grid map is, and when exploration can stop.",
    )
    parser.add_argument("--version", action="version", version=f"mapcomplete {__version__}")
    _add_global_options(parser, default=False)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for mod in _command_modules():
        mod.register(sub)  # type: ignore[attr-defined]
    # The global options also work after the sub-command ('mapcomplete envs import ... -q'). A
    # sub-parser's defaults would overwrite a value given before the sub-command, hence SUPPRESS.
    for child in _subparsers(parser):
        _add_global_options(child, default=argparse.SUPPRESS)
    return parser


def _configure_logging(args: argparse.Namespace) -> None:
    """Our own loggers (``mapcomplete.*``) at the level of -q/-v, every other library at WARNING.

    Only WARNING and above of other libraries reach stderr: torch, for one, logs its
    'FakeTensor cache stats' at INFO from an atexit hook, which a Ctrl-C during ``import torch``
    (before torch has set up its own loggers) would otherwise print after 'error: interrupted'.
    """
    level = logging.WARNING if args.quiet else logging.DEBUG if args.verbose else logging.INFO
    logging.basicConfig(level=logging.WARNING, format="%(message)s", stream=sys.stderr)
    logging.getLogger("mapcomplete").setLevel(level)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.quiet and args.verbose:  # one before the sub-command, one after it
        parser.print_usage(sys.stderr)
        sys.stderr.write("error: argument -v/--verbose: not allowed with argument -q/--quiet\n")
        return EXIT_USAGE
    _configure_logging(args)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    try:
        return _run(args.func, args)
    except MapCompleteError as exc:
        # one line, whatever the underlying library put in the message
        sys.stderr.write("error: " + " ".join(str(exc).split()) + "\n")
        return EXIT_USAGE
    except ModuleNotFoundError as exc:
        # a light install (no torch, timm, onnx) and a path that needs the train extra
        from mapcomplete.model.files import TRAIN_EXTRA_MODULES, train_extra_message

        missing = (exc.name or "").split(".")[0]
        if missing not in TRAIN_EXTRA_MODULES:
            raise
        sys.stderr.write("error: " + train_extra_message(f"mapcomplete {args.command}", missing) + "\n")
        return EXIT_USAGE
    except KeyboardInterrupt:
        sys.stderr.write("error: interrupted\n")
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        return EXIT_OK
    except OSError as exc:
        # A write that failed although the output was checked first (disk full, the folder
        # removed meanwhile, ...): still one line naming the file, not a traceback.
        where = f"{exc.filename}: " if exc.filename else ""
        sys.stderr.write(f"error: {where}{exc.strerror or exc}\n")
        return EXIT_USAGE
