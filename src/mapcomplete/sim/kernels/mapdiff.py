"""Differences between two maps' model images (0 obstacle, 0.5 unknown, 1 free), counted for the
baseline stopping rule (:class:`~mapcomplete.sim.run.BaselineTracker`)."""

from __future__ import annotations

import numba

from mapcomplete.sim.kernels._cache import share_source_stamp
from mapcomplete.sim.kernels.common import UNKNOWN

__all__ = ["image_difference_counts", "boxed_difference_counts"]


@numba.njit(cache=True, nogil=True)
def image_difference_counts(a, b):  # pragma: no cover
    """``(n_half, n_full)``: cells whose model-image values differ by 0.5 and by 1 (FREE vs OCCUPIED)."""
    n_half = 0
    n_full = 0
    for r in range(a.shape[0]):
        for c in range(a.shape[1]):
            x = a[r, c]
            y = b[r, c]
            if x != y:
                if x != UNKNOWN and y != UNKNOWN:
                    n_full += 1
                else:
                    n_half += 1
    return n_half, n_full


@numba.njit(cache=True, nogil=True)
def boxed_difference_counts(a, a_r0, a_c0, b, b_r0, b_c0):  # pragma: no cover
    """:func:`image_difference_counts` of two maps given as boxes (``a`` is the part of one map
    from row ``a_r0``, column ``a_c0``; every cell outside a box is UNKNOWN)."""
    r0 = min(a_r0, b_r0)
    c0 = min(a_c0, b_c0)
    r1 = max(a_r0 + a.shape[0], b_r0 + b.shape[0])
    c1 = max(a_c0 + a.shape[1], b_c0 + b.shape[1])
    n_half = 0
    n_full = 0
    for r in range(r0, r1):
        ia = r - a_r0
        ib = r - b_r0
        for c in range(c0, c1):
            ja = c - a_c0
            jb = c - b_c0
            x = a[ia, ja] if 0 <= ia < a.shape[0] and 0 <= ja < a.shape[1] else UNKNOWN
            y = b[ib, jb] if 0 <= ib < b.shape[0] and 0 <= jb < b.shape[1] else UNKNOWN
            if x != y:
                if x != UNKNOWN and y != UNKNOWN:
                    n_full += 1
                else:
                    n_half += 1
    return n_half, n_full


share_source_stamp(globals())
