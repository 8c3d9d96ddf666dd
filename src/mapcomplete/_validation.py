"""Input checks shared by the public functions of every layer."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mapcomplete.errors import GridError

__all__ = ["check_2d", "check_positive_finite", "check_nonnegative_finite", "check_fraction", "check_int_at_least"]


def check_2d(name: str, array: Any, *, exc: type[Exception] = GridError) -> NDArray[Any]:
    """Return ``array`` as an ndarray, raising ``exc`` unless it is 2-D and non-empty."""
    arr = np.asarray(array)
    if arr.ndim != 2:
        raise exc(f"{name}: expected a 2-D array, got shape {arr.shape}")
    if arr.size == 0:
        raise exc(f"{name}: expected a non-empty 2-D array, got shape {arr.shape}")
    return arr


def check_positive_finite(name: str, value: Any, *, exc: type[Exception] = GridError) -> float:
    """Return ``value`` as a float, raising ``exc`` unless it is finite and > 0."""
    if isinstance(value, bool):
        raise exc(f"{name}: expected a positive number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise exc(f"{name}: expected a positive number, got {value!r}") from None
    if not math.isfinite(v) or v <= 0.0:
        raise exc(f"{name}: expected a finite number > 0, got {value!r}")
    return v


def check_nonnegative_finite(name: str, value: Any, *, exc: type[Exception] = GridError) -> float:
    """Return ``value`` as a float, raising ``exc`` unless it is a real number (not a bool or a
    string), finite and >= 0."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not math.isfinite(value) or value < 0:
        raise exc(f"{name}: expected a finite number >= 0, got {value!r}")
    return float(value)


def check_fraction(name: str, value: Any, *, exc: type[Exception] = GridError) -> float:
    """Return ``value`` as a float, raising ``exc`` unless 0 <= value <= 1."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise exc(f"{name}: expected a number in [0, 1], got {value!r}") from None
    if not (0.0 <= v <= 1.0):
        raise exc(f"{name}: expected a number in [0, 1], got {value!r}")
    return v


def check_int_at_least(name: str, value: Any, minimum: int, *, exc: type[Exception] = GridError) -> int:
    """Return ``value`` as an int, raising ``exc`` unless it is an integer >= ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise exc(f"{name}: expected an integer >= {minimum}, got {value!r}")
    if value < minimum:
        raise exc(f"{name}: expected an integer >= {minimum}, got {value!r}")
    return int(value)
