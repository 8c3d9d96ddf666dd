"""Limits on what a map file may ask for, and short quotes of bad values for error messages.

A map file is user input: a few hundred bytes can claim a 60,000 x 60,000
image, or (through YAML aliases) a value whose text runs to gigabytes. Readers
check sizes against :data:`MAX_CELLS` before they allocate, and quote a bad
value with :func:`short_repr`, never with a plain ``repr``.
"""

from __future__ import annotations

import reprlib
from typing import Any

__all__ = ["MAX_CELLS", "MAX_YAML_BYTES", "MAX_NAME_CHARS", "short_repr"]

MAX_CELLS = 400_000_000
"""The most cells (or pixels) a map file may hold: 400 M, 20,000 x 20,000."""

MAX_YAML_BYTES = 1024 * 1024
"""The largest map YAML read (map_server files are a few hundred bytes)."""

MAX_NAME_CHARS = 4096
"""The longest ``image`` file name a map YAML may give (Linux's PATH_MAX)."""

_QUOTE_CHARS = 80

_repr = reprlib.Repr()
_repr.maxlevel = 3
_repr.maxlist = _repr.maxtuple = _repr.maxset = _repr.maxfrozenset = _repr.maxdeque = 6
_repr.maxarray = 6
_repr.maxdict = 4
_repr.maxstring = _QUOTE_CHARS
_repr.maxlong = 40
_repr.maxother = _QUOTE_CHARS


def short_repr(value: Any, limit: int = _QUOTE_CHARS) -> str:
    """``repr(value)`` cut to at most ``limit`` characters (``...`` marks a cut).

    The work is bounded too: containers are quoted only to a few items and
    levels (:mod:`reprlib`), so a value built from shared parts costs nothing.
    """
    try:
        text = _repr.repr(value)
    except Exception:  # a broken __repr__ of some user object; the type is enough
        text = f"<{type(value).__name__}>"
    if len(text) > limit:
        text = text[: max(limit - 3, 0)] + "..."
    return text
