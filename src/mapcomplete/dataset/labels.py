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
numba, in a few milliseconds for a 1,000 m² map. ``method="sklearn"`` runs scikit-learn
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
    sizes = _dbscan_grid(m, _disk_offsets(eps), ms, False)[1]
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
