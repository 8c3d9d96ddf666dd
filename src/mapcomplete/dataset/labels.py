"""Labels of a partial map, computed from the full map (which inference never sees).

For a partial map ``M_t`` and the ground-truth free space ``F`` of its environment:

* ``A_t`` (:attr:`SnapshotLabel.area_fraction`) = number of cells of ``F`` that are
  known (free or occupied) in ``M_t`` / number of cells of ``F``.
* The class: ``A_t < alpha`` ⇒ ``not-explored``. Otherwise the cells of ``F`` that are
  still unknown in ``M_t`` are clustered with DBSCAN (``eps_m``, ``min_samples``,
  Euclidean distance between cell centres in metres); if the largest cluster covers
  more than ``beta_m2`` the map is ``not-explored``, else ``explored``.

:func:`largest_cluster_cells` computes the DBSCAN clusters exactly as
:class:`sklearn.cluster.DBSCAN` does (same core points, same clusters, and border
points that several clusters could claim go to the cluster sklearn gives them: the one
whose lowest-index core point comes first in row-major order) but on the grid, with
numba, in a few milliseconds for a 1,000 m² map (with the default 1.5-cell radius, a
raster-order union-find kernel: about 13 ns per unknown free cell, 72 ms for a 13,700 m²
building's first map against 290 ms for the general one). ``method="sklearn"`` runs scikit-learn
itself (slow and memory hungry on large maps; used by the tests to check the grid path).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Literal

import numba
import numpy as np
from numpy.typing import NDArray

from mapcomplete._validation import check_fraction, check_int_at_least, check_positive_finite
from mapcomplete.errors import DatasetError, GridError
from mapcomplete.grid import Cell, as_cells

__all__ = [
    "DEFAULT_ALPHA",
    "DEFAULT_BETA_M2",
    "DEFAULT_EPS_CELLS",
    "DEFAULT_MIN_SAMPLES",
    "LabelRule",
    "SnapshotLabel",
    "label_snapshot",
    "area_fraction",
    "dbscan_grid_labels",
    "largest_cluster_cells",
]

#: ``A_t`` below this ⇒ not-explored (reference: 0.7).
DEFAULT_ALPHA = 0.7
#: Largest unexplored cluster above this area ⇒ not-explored, m² (reference: 1 m²).
DEFAULT_BETA_M2 = 1.0
#: Default DBSCAN radius in cells when ``eps_m`` is ``None``: 1.5 cells reaches the
#: 8 neighbours of a cell (distance 1 and √2 cells) and nothing further.
DEFAULT_EPS_CELLS = 1.5
#: Default DBSCAN ``min_samples`` (scikit-learn's default; the point itself counts):
#: with the 3×3 neighbourhood, a core cell has ≥ 4 unknown-free neighbours, so thin
#: one-cell slivers of sensor shadow along walls are noise, not clusters.
DEFAULT_MIN_SAMPLES = 5

Method = Literal["grid", "sklearn"]
_METHODS = ("grid", "sklearn")


@dataclass(frozen=True)
class SnapshotLabel:
    """Labels of one partial map."""

    area_fraction: float  # A_t in [0, 1]
    largest_cluster_m2: float  # area of the largest DBSCAN cluster of unknown truth-free cells
    explored: bool

    @property
    def label(self) -> str:
        return "explored" if self.explored else "not-explored"


@dataclass(frozen=True)
class LabelRule:
    """Parameters of the labelling rule (recorded in a data set's metadata).

    ``eps_m=None`` means ``DEFAULT_EPS_CELLS × resolution`` of the map being labelled.
    """

    alpha: float = DEFAULT_ALPHA
    beta_m2: float = DEFAULT_BETA_M2
    eps_m: float | None = None
    min_samples: int = DEFAULT_MIN_SAMPLES

    def __post_init__(self) -> None:
        object.__setattr__(self, "alpha", check_fraction("LabelRule.alpha", self.alpha, exc=DatasetError))
        if isinstance(self.beta_m2, bool):
            raise DatasetError(f"LabelRule.beta_m2: expected a number >= 0, got {self.beta_m2!r}")
        try:
            beta = float(self.beta_m2)
        except (TypeError, ValueError):
            raise DatasetError(f"LabelRule.beta_m2: expected a number >= 0, got {self.beta_m2!r}") from None
        if not math.isfinite(beta) or beta < 0.0:
            raise DatasetError(f"LabelRule.beta_m2: expected a finite number >= 0, got {self.beta_m2!r}")
        object.__setattr__(self, "beta_m2", beta)
        if self.eps_m is not None:
            object.__setattr__(self, "eps_m", check_positive_finite("LabelRule.eps_m", self.eps_m, exc=DatasetError))
        object.__setattr__(
            self, "min_samples", check_int_at_least("LabelRule.min_samples", self.min_samples, 1, exc=DatasetError)
        )

    def eps_for(self, resolution_m: float) -> float:
        """The DBSCAN radius in metres for a map of ``resolution_m``."""
        return self.eps_m if self.eps_m is not None else DEFAULT_EPS_CELLS * resolution_m

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["eps_default_cells"] = DEFAULT_EPS_CELLS
        d["clustering"] = "DBSCAN over ground-truth-free cells unknown in the partial map (Euclidean, cell centres)"
        return d

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> LabelRule:
        try:
            return cls(
                alpha=data.get("alpha", DEFAULT_ALPHA),
                beta_m2=data.get("beta_m2", DEFAULT_BETA_M2),
                eps_m=data.get("eps_m"),
                min_samples=data.get("min_samples", DEFAULT_MIN_SAMPLES),
            )
        except AttributeError:
            raise DatasetError(f"label rule: expected a mapping, got {type(data).__name__}") from None

    def label(
        self, partial_cells: Any, truth_free_mask: Any, *, resolution_m: float, method: Method = "grid"
    ) -> SnapshotLabel:
        """Apply this rule to one partial map (see :func:`label_snapshot`)."""
        return label_snapshot(
            partial_cells,
            truth_free_mask,
            resolution_m=resolution_m,
            alpha=self.alpha,
            beta_m2=self.beta_m2,
            eps_m=self.eps_m,
            min_samples=self.min_samples,
            method=method,
        )


# --------------------------------------------------------------------------- checks
def _check_inputs(partial_cells: Any, truth_free_mask: Any) -> tuple[NDArray[np.uint8], NDArray[np.bool_]]:
    try:
        partial = as_cells(partial_cells, name="partial_cells")
    except GridError as exc:
        raise DatasetError(str(exc)) from None
    truth = np.asarray(truth_free_mask)
    if truth.dtype != np.bool_:
        raise DatasetError(f"truth_free_mask: expected a bool array, got dtype {truth.dtype}")
    if truth.shape != partial.shape:
        raise DatasetError(
            f"truth_free_mask: shape {truth.shape} differs from partial_cells shape {partial.shape}; "
            "both must be in the same frame"
        )
    if not truth.any():
        raise DatasetError("truth_free_mask: the ground truth has no free cell, A_t is undefined")
    return partial, truth


def area_fraction(partial_cells: Any, truth_free_mask: Any) -> float:
    """``A_t``: ground-truth free cells known in the partial map / ground-truth free cells."""
    partial, truth = _check_inputs(partial_cells, truth_free_mask)
    return _area_fraction(partial, truth)


def _area_fraction(partial: NDArray[np.uint8], truth: NDArray[np.bool_]) -> float:
    n_truth = int(np.count_nonzero(truth))
    n_known = int(np.count_nonzero(truth & (partial != int(Cell.UNKNOWN))))
    return n_known / n_truth


# ------------------------------------------------------------------------ clustering
def _disk_offsets(eps_cells: float) -> NDArray[np.int64]:
    """Offsets (dr, dc) with dr² + dc² <= eps² (in cells), self included, row-major order."""
    r = int(math.floor(eps_cells + 1e-9))
    dr, dc = np.mgrid[-r : r + 1, -r : r + 1]
    keep = (dr * dr + dc * dc) <= eps_cells * eps_cells * (1.0 + 1e-12)
    return np.stack([dr[keep], dc[keep]], axis=1).astype(np.int64)


@numba.njit(cache=True, nogil=True)
def _dbscan_grid(mask: NDArray[np.bool_], offsets: NDArray[np.int64], min_samples: int,
                 want_labels: bool) -> tuple[NDArray[np.int32], NDArray[np.int64]]:  # pragma: no cover - numba
    """DBSCAN of the True cells of ``mask`` with the neighbourhood ``offsets`` (self included).

    Returns ``(labels, sizes)``: labels [rows, cols] (-1 noise or not masked; a 0 x 0 array
    unless ``want_labels``) and the number of cells of every cluster.

    The passes run over the list of masked cells (row-major), in a copy of the mask padded by
    the neighbourhood's reach, with flat indices: no bounds checks, no division to find a
    cell's row, and scratch arrays that start zeroed (their untouched pages cost nothing), so
    a map with few unknown free cells costs little more than finding them."""
    rows, cols = mask.shape
    reach = 0
    for k in range(offsets.shape[0]):
        reach = max(reach, abs(offsets[k, 0]), abs(offsets[k, 1]))
    pc = cols + 2 * reach
    n_pad = (rows + 2 * reach) * pc
    n_off = offsets.shape[0]
    off = np.empty(n_off, np.int64)
    for k in range(n_off):
        off[k] = offsets[k, 0] * pc + offsets[k, 1]
    n = 0
    for r in range(rows):
        for c in range(cols):
            if mask[r, c]:
                n += 1
    cell = np.empty(n, np.int64)  # padded flat index of every masked cell, row-major
    # one int32 per padded cell: bit 0 masked, bit 1 core, bits 2.. cluster + 1 (0: none)
    st = np.zeros(n_pad, np.int32)
    j = 0
    for r in range(rows):
        base = (r + reach) * pc + reach
        for c in range(cols):
            if mask[r, c]:
                cell[j] = base + c
                st[base + c] = 1
                j += 1
    # 1. core cells: at least min_samples masked cells (self included) within eps.
    n_core = 0
    for j in range(n):
        i = cell[j]
        cnt = 0
        for k in range(n_off):
            cnt += st[i + off[k]] & 1
        if cnt >= min_samples:
            st[i] = 3
            n_core += 1
    # 2. clusters of core cells, numbered in row-major order of their first core cell
    stack = np.empty(max(n_core, 1), np.int64)
    sizes = np.zeros(max(n_core, 1), np.int64)
    n_clusters = 0
    for j in range(n):
        i = cell[j]
        if st[i] != 3:  # not core, or core with a cluster already
            continue
        n_clusters += 1
        tag = 3 | (n_clusters << 2)
        st[i] = tag
        stack[0] = i
        top = 1
        size = 1
        while top > 0:
            top -= 1
            p = stack[top]
            for k in range(n_off):
                q = p + off[k]
                if st[q] == 3:
                    st[q] = tag
                    stack[top] = q
                    top += 1
                    size += 1
        sizes[n_clusters - 1] = size
    # 3. border cells join the lowest-numbered cluster with a core cell within eps
    #    (the cluster scikit-learn's expansion reaches them from first).
    for j in range(n):
        i = cell[j]
        if st[i] != 1:
            continue
        best = 0
        for k in range(n_off):
            v = st[i + off[k]]
            if v & 2:
                b = v >> 2
                if best == 0 or b < best:
                    best = b
        if best > 0:
            st[i] = 1 | (best << 2)
            sizes[best - 1] += 1
    if not want_labels:
        return np.empty((0, 0), np.int32), sizes[:n_clusters].copy()
    out = np.full((rows, cols), -1, np.int32)
    for j in range(n):
        i = cell[j]
        r = i // pc - reach
        out[r, i - (r + reach) * pc - reach] = (st[i] >> 2) - 1
    return out, sizes[:n_clusters].copy()


@numba.njit(cache=True, nogil=True)
def _find_root(parent: NDArray[np.int32], x: int) -> int:  # pragma: no cover - numba
    """Root of ``x`` in a union-find forest whose parents are smaller labels (path halving)."""
    while parent[x] != x:
        parent[x] = parent[parent[x]]
        x = parent[x]
    return x


@numba.njit(cache=True, nogil=True)
def _grown(a: NDArray[Any], n: int) -> NDArray[Any]:  # pragma: no cover - numba
    """``a`` copied into an array of its dtype twice as long (its first ``n`` entries; the rest zero)."""
    out = np.zeros(2 * a.shape[0], a.dtype)
    out[:n] = a[:n]
    return out


@numba.njit(cache=True, nogil=True)
def _dbscan_block3_sizes(mask: NDArray[np.bool_], min_samples: int) -> NDArray[np.int64]:  # pragma: no cover - numba
    """Cluster sizes of :func:`_dbscan_grid` for the 3 x 3 neighbourhood (1.5 cells), in one raster pass.

    The same clusters, numbered the same way, as the general kernel, but cache-friendly on
    maps where most of a large building is still unknown (2-4x faster there): a cell's
    neighbour count comes from per-column sums of three mask rows; core cells are labelled
    in row-major order with a union-find forest over provisional labels in which the smaller
    label is always the parent, so a cluster's root is the label created at its first core
    cell in row-major order (the cell has no core neighbour before it) and roots in label
    order are the clusters in scikit-learn's order. Border cells (masked, not core) are
    listed on the way and afterwards join the lowest root among the core cells around them.
    """
    rows, cols = mask.shape
    pc = cols + 2
    n = 0
    in_row = np.zeros(rows, np.int64)  # masked cells per row: rows without any are skipped below
    for r in range(rows):
        m_r = 0
        for c in range(cols):
            m_r += mask[r, c]
        in_row[r] = m_r
        n += m_r
    if n == 0:
        return np.zeros(0, np.int64)
    lab = np.zeros((rows + 2) * pc, np.int32)  # padded by one cell; nonzero exactly at core cells
    # border cells and provisional labels are few next to the masked cells (millions while a
    # large building is mostly unknown): these grow on demand instead of being sized for every
    # masked cell, whose first touch of fresh pages cost most of the time
    cap0 = min(n, 4096)
    border = np.empty(cap0, np.int64)  # padded flat index of every masked non-core cell
    parent = np.empty(cap0 + 1, np.int32)
    size = np.zeros(cap0 + 1, np.int64)
    colsum = np.zeros(pc, np.int32)  # masked cells of rows r-1..r+1 in each (padded) column
    nb = 0
    nl = 0
    for r in range(rows):
        if in_row[r] == 0:
            continue  # nothing to label in this row (late in a run most rows of a building)
        for c in range(cols):
            s = np.int32(mask[r, c])
            if r > 0:
                s += mask[r - 1, c]
            if r + 1 < rows:
                s += mask[r + 1, c]
            colsum[c + 1] = s
        b = (r + 1) * pc + 1
        for c in range(cols):
            if not mask[r, c]:
                continue
            i = b + c
            if colsum[c] + colsum[c + 1] + colsum[c + 2] < min_samples:
                if nb == border.shape[0]:
                    border = _grown(border, nb)
                border[nb] = i
                nb += 1
                continue
            up = lab[i - pc]
            if up:  # the cell above touches every earlier neighbour: same cluster
                lab[i] = up
                size[up] += 1
                continue
            left = lab[i - 1]
            if left == 0:
                left = lab[i - pc - 1]
            ur = lab[i - pc + 1]
            if left and ur:  # two provisional labels meet: union, smaller root wins
                ra = _find_root(parent, left)
                rb = _find_root(parent, ur)
                if ra < rb:
                    parent[rb] = ra
                elif rb < ra:
                    parent[ra] = rb
                lab_i = min(ra, rb)
            elif left:
                lab_i = left
            elif ur:
                lab_i = ur
            else:
                nl += 1
                if nl == parent.shape[0]:
                    parent = _grown(parent, nl)
                    size = _grown(size, nl)
                parent[nl] = nl
                lab_i = nl
            lab[i] = lab_i
            size[lab_i] += 1
    # parents are smaller labels: in increasing order every parent already points at its root
    for lab_k in range(1, nl + 1):
        p = parent[lab_k]
        if p != lab_k:
            p = parent[p]
            parent[lab_k] = p
            size[p] += size[lab_k]
    for j in range(nb):
        i = border[j]
        best = 0
        for q in (i - pc - 1, i - pc, i - pc + 1, i - 1, i + 1, i + pc - 1, i + pc, i + pc + 1):
            v = lab[q]
            if v:
                rt = parent[v]
                if best == 0 or rt < best:
                    best = rt
        if best:
            size[best] += 1
    n_cl = 0
    for lab_k in range(1, nl + 1):
        if parent[lab_k] == lab_k:
            n_cl += 1
    out = np.empty(n_cl, np.int64)
    k = 0
    for lab_k in range(1, nl + 1):
        if parent[lab_k] == lab_k:
            out[k] = size[lab_k]
            k += 1
    return out


def _cluster_sizes(mask: NDArray[np.bool_], eps_cells: float, min_samples: int) -> NDArray[np.int64]:
    """Sizes of the DBSCAN clusters of ``mask``, in cluster order (the fast kernel where it applies)."""
    offsets = _disk_offsets(eps_cells)
    if offsets.shape[0] == 9 and int(np.abs(offsets).max()) == 1:  # exactly the 3 x 3 block
        return _dbscan_block3_sizes(mask, min_samples)
    return _dbscan_grid(mask, offsets, min_samples, False)[1]


def _check_cluster_args(mask: Any, eps_cells: float, min_samples: int) -> tuple[NDArray[np.bool_], float, int]:
    m = np.asarray(mask)
    if m.ndim != 2 or m.dtype != np.bool_:
        raise DatasetError(f"mask: expected a 2-D bool array, got shape {m.shape} dtype {m.dtype}")
    eps = check_positive_finite("eps_cells", eps_cells, exc=DatasetError)
    ms = check_int_at_least("min_samples", min_samples, 1, exc=DatasetError)
    return np.ascontiguousarray(m), eps, ms


def dbscan_grid_labels(mask: Any, *, eps_cells: float, min_samples: int) -> NDArray[np.int32]:
    """DBSCAN cluster of every ``True`` cell of ``mask`` ([rows, cols] int32; -1 noise or not masked).

    Identical to ``sklearn.cluster.DBSCAN(eps=eps_cells, min_samples=min_samples)`` fitted
    on ``np.argwhere(mask)`` (cell centres, row-major order), label for label.
    """
    m, eps, ms = _check_cluster_args(mask, eps_cells, min_samples)
    return _dbscan_grid(m, _disk_offsets(eps), ms, True)[0]


def largest_cluster_cells(
    mask: Any, *, eps_cells: float, min_samples: int, method: Method = "grid"
) -> int:
    """Number of cells in the largest DBSCAN cluster of the ``True`` cells of ``mask`` (0 if none)."""
    if method not in _METHODS:
        raise DatasetError(f"method: expected one of {', '.join(_METHODS)}, got {method!r}")
    m, eps, ms = _check_cluster_args(mask, eps_cells, min_samples)
    if not m.any():
        return 0
    if method == "sklearn":
        from sklearn.cluster import DBSCAN

        pts = np.argwhere(m).astype(np.float64)
        lab = DBSCAN(eps=eps, min_samples=ms).fit(pts).labels_
        lab = lab[lab >= 0]
        return int(np.bincount(lab).max()) if lab.size else 0
    sizes = _cluster_sizes(m, eps, ms)
    return int(sizes.max()) if sizes.size else 0


def label_snapshot(
    partial_cells: Any,
    truth_free_mask: Any,
    *,
    resolution_m: float,
    alpha: float = DEFAULT_ALPHA,
    beta_m2: float = DEFAULT_BETA_M2,
    eps_m: float | None = None,
    min_samples: int = DEFAULT_MIN_SAMPLES,
    method: Method = "grid",
) -> SnapshotLabel:
    """Label one partial map against the ground-truth free space of its environment.

    Args:
        partial_cells: [rows, cols] :class:`~mapcomplete.grid.Cell` values of the partial map.
        truth_free_mask: [rows, cols] bool, the ground-truth free space, same frame.
        resolution_m: side of one cell, metres.
        alpha: ``A_t`` below this ⇒ not-explored.
        beta_m2: largest unknown cluster above this area (m²) ⇒ not-explored.
        eps_m: DBSCAN radius, metres (``None``: ``DEFAULT_EPS_CELLS`` × ``resolution_m``).
        min_samples: DBSCAN core threshold, cells within ``eps_m`` including the cell itself.
        method: ``"grid"`` (exact, numba) or ``"sklearn"`` (scikit-learn's DBSCAN).

    The largest cluster is computed for every snapshot (also when ``A_t < alpha``), so the
    manifest always records it.
    """
    res = check_positive_finite("resolution_m", resolution_m, exc=DatasetError)
    rule = LabelRule(alpha=alpha, beta_m2=beta_m2, eps_m=eps_m, min_samples=min_samples)
    partial, truth = _check_inputs(partial_cells, truth_free_mask)
    a_t = _area_fraction(partial, truth)
    # Only the bounding box of the ground truth can hold clusters: label there.
    rows = np.flatnonzero(truth.any(axis=1))
    cols = np.flatnonzero(truth.any(axis=0))
    win = (slice(int(rows[0]), int(rows[-1]) + 1), slice(int(cols[0]), int(cols[-1]) + 1))
    unknown_free = truth[win] & (partial[win] == int(Cell.UNKNOWN))
    n_cells = largest_cluster_cells(
        unknown_free, eps_cells=rule.eps_for(res) / res, min_samples=rule.min_samples, method=method
    )
    cluster_m2 = n_cells * res * res
    explored = a_t >= rule.alpha and not cluster_m2 > rule.beta_m2
    return SnapshotLabel(area_fraction=a_t, largest_cluster_m2=cluster_m2, explored=bool(explored))
