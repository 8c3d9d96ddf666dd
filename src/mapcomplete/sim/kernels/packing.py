"""Two bits a cell: the compact form in which a run keeps its snapshots (:mod:`mapcomplete.sim.snapshot`).

A packed box holds the cells of rows ``r0:r1`` and columns ``c0:c1`` of a map as a
``[r1 - r0, ceil((c1 - c0) / 4)]`` uint8 array, four cells a byte, the first cell of a row in
the lowest two bits; the last byte of a row is padded with UNKNOWN (0). Cell values are the
:class:`~mapcomplete.grid.Cell` integers 0, 1, 2, so two bits hold any of them.
"""

from __future__ import annotations

import numba
import numpy as np

from mapcomplete.sim.kernels._cache import share_source_stamp

__all__ = ["pack_box", "unpack_window"]


@numba.njit(cache=True, nogil=True)
def pack_box(cells, r0, r1, c0, c1):  # pragma: no cover - numba
    """The cells of ``cells[r0:r1, c0:c1]`` packed four a byte (module docstring)."""
    h = r1 - r0
    w = c1 - c0
    nb = (w + 3) // 4
    full = w // 4
    out = np.zeros((h, nb), np.uint8)
    two = np.uint8(2)
    four = np.uint8(4)
    six = np.uint8(6)
    for i in range(h):
        row = cells[r0 + i, c0:c1]
        o = out[i]
        for j in range(full):
            c = 4 * j
            # uint8 arithmetic throughout: numba vectorises it (int64 promotion made it 15x slower)
            o[j] = row[c] | (row[c + 1] << two) | (row[c + 2] << four) | (row[c + 3] << six)
        if full < nb:
            v = np.uint8(0)
            for k in range(w - 4 * full):
                v |= row[4 * full + k] << np.uint8(2 * k)
            o[full] = v
    return out


@numba.njit(cache=True, nogil=True)
def unpack_window(packed, b_r0, b_c0, b_w, w_r0, w_c0, out):  # pragma: no cover - numba
    """Write the cells of the window of ``out.shape`` from row ``w_r0``, column ``w_c0`` into
    ``out``, from the box packed in ``packed`` (its first cell at ``b_r0``, ``b_c0``; ``b_w``
    cells a row); cells of the window outside the box are UNKNOWN (0)."""
    h_out, w_out = out.shape
    b_h = packed.shape[0]
    out[:, :] = 0
    ra = max(b_r0, w_r0)
    rb = min(b_r0 + b_h, w_r0 + h_out)
    # box columns ja:jb land in window columns from ja + b_c0 - w_c0 on
    ja = max(b_c0, w_c0) - b_c0
    jb = min(b_c0 + b_w, w_c0 + w_out) - b_c0
    if jb <= ja:
        return out
    shift = b_c0 - w_c0
    # whole bytes: box columns jf:jl, jf the first multiple of 4 at or after ja
    jf = min((ja + 3) // 4 * 4, jb)
    jl = max(jf, jb // 4 * 4)
    three = np.uint8(3)
    for r in range(ra, rb):
        src = packed[r - b_r0]
        dst = out[r - w_r0]
        for j in range(ja, jf):
            dst[j + shift] = (src[j >> 2] >> np.uint8((j & 3) << 1)) & three
        for q in range(jf >> 2, jl >> 2):
            v = src[q]
            d = 4 * q + shift
            dst[d] = v & three
            dst[d + 1] = (v >> np.uint8(2)) & three
            dst[d + 2] = (v >> np.uint8(4)) & three
            dst[d + 3] = v >> np.uint8(6)
        for j in range(jl, jb):
            dst[j + shift] = (src[j >> 2] >> np.uint8((j & 3) << 1)) & three
    return out


share_source_stamp(globals())
