"""Why a model's per-map calls are wrong: each error put in a class by what the ground truth says.

For a partial map the reference rule (:class:`mapcomplete.dataset.labels.LabelRule`) says
*not-explored* when ``A_t < α`` or when its largest DBSCAN cluster of still-unknown ground-truth
free cells is over β. A model's error on a map falls in one of these classes:

* **false explored** (``p ≥ θ``, truth not-explored): ``far`` — ``A_t < α``; ``visible pocket``
  — ``A_t ≥ α`` and the largest cluster touches a known free cell (8-neighbour: the map shows a
  frontier into it); ``hidden pocket`` — ``A_t ≥ α`` and it does not (nothing in the map leads
  to it: behind a wall, an unreachable corner);
* **false not-explored** (``p < θ``, truth explored): ``door pocket`` — the map has an enclosed
  unknown region behind a door-sized frontier (the doorway statistic
  ``largest_door_pocket_m2`` of :mod:`mapcomplete.grid.doors` ≥ β: a courtyard, a shaft, a SLAM
  map's unmapped part, which look like an unseen room), or ``other``.

Every map has a *kind* (the same classes, whatever the model said), so each error class can be
read against how common its kind is. :func:`summarize_error_causes` also bins the nearly
complete not-explored maps by their largest cluster's area and, up to ``small_m2``, by its width:
twice the largest distance from a cluster cell's centre to the nearest cell outside the cluster
(the width of a band within one cell; a strip of sensor shadow along a wall is narrow, a corner
or a nook is not). ``benchmarks/bench_error_causes.py`` runs this over explored runs.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import ndimage

from mapcomplete._validation import check_positive_finite
from mapcomplete.dataset.labels import LabelRule, dbscan_grid_labels
from mapcomplete.errors import DatasetError, EvaluationError, GridError
from mapcomplete.grid import Cell, as_cells

__all__ = [
    "FE_CLASSES",
    "FN_CLASSES",
    "AREA_EDGES_M2",
    "WIDTH_EDGES_M",
    "Pocket",
    "MapFacts",
    "largest_pocket",
    "map_kind",
    "error_class",
    "summarize_error_causes",
]

FE_CLASSES = ("far", "visible pocket", "hidden pocket")
FN_CLASSES = ("door pocket", "other")
#: Bin edges (m²) of the largest cluster of the nearly complete not-explored maps.
AREA_EDGES_M2 = (1.0, 2.0, 5.0, 20.0, 100.0, float("inf"))
#: Bin edges (m) of that cluster's width, for clusters up to ``small_m2``.
WIDTH_EDGES_M = (0.0, 0.2, 0.4, 0.8, 1.6, float("inf"))


@dataclass(frozen=True)
class Pocket:
    """The largest DBSCAN cluster of unknown ground-truth free cells of a partial map."""

    area_m2: float
    width_m: float
    visible: bool
    """Whether a cell of it has a known free 8-neighbour."""


@dataclass(frozen=True)
class MapFacts:
    """What :func:`error_class` needs of one map: the model's ``p`` and the ground truth's view."""

    p: float
    explored: bool
    area_fraction: float
    pocket: Pocket | None = None
    """For a not-explored map with ``A_t ≥ α``: its largest cluster (``None`` otherwise)."""
    door_pocket_m2: float = 0.0
    """For an explored map: its ``largest_door_pocket_m2`` (0 when not computed)."""


def largest_pocket(partial_cells: Any, truth_free_mask: Any, *, resolution_m: float,
                   rule: LabelRule | None = None) -> Pocket | None:
    """The largest cluster of the label rule's DBSCAN (``rule``, default the reference one) over
    the unknown cells of ``truth_free_mask`` ([rows, cols] bool) in ``partial_cells`` ([rows,
    cols] :class:`~mapcomplete.grid.Cell` values), or ``None`` when there is no cluster."""
    rule = rule or LabelRule()
    try:
        partial = as_cells(partial_cells, name="partial_cells")
    except GridError as exc:
        raise EvaluationError(str(exc)) from None
    truth = np.asarray(truth_free_mask)
    if truth.dtype != np.bool_ or truth.shape != partial.shape:
        raise EvaluationError(f"truth_free_mask: expected a bool array of shape {partial.shape}, "
                              f"got {truth.dtype} {truth.shape}")
    res = check_positive_finite("resolution_m", resolution_m, exc=EvaluationError)
    mask = truth & (partial == int(Cell.UNKNOWN))
    if not mask.any():
        return None
    try:
        lab = dbscan_grid_labels(mask, eps_cells=rule.eps_for(res) / res,
                                 min_samples=rule.min_samples)
    except DatasetError as exc:
        raise EvaluationError(str(exc)) from None
    if (lab < 0).all():
        return None
    sizes = np.bincount(lab[lab >= 0])
    cluster = lab == int(sizes.argmax())
    ring = ndimage.binary_dilation(cluster, structure=np.ones((3, 3), bool))
    width_cells = 2.0 * float(ndimage.distance_transform_edt(np.pad(cluster, 1)).max())
    return Pocket(area_m2=float(sizes.max()) * res * res, width_m=width_cells * res,
                  visible=bool((ring & (partial == int(Cell.FREE))).any()))


def map_kind(facts: MapFacts, *, alpha: float = 0.7, beta_m2: float = 1.0) -> str:
    """The class a map's error would fall in: one of :data:`FE_CLASSES` for a not-explored map,
    of :data:`FN_CLASSES` for an explored one."""
    if not facts.explored:
        if facts.area_fraction < alpha:
            return "far"
        if facts.pocket is None:
            raise EvaluationError("a not-explored map with A_t >= alpha needs its pocket (largest_pocket)")
        return "visible pocket" if facts.pocket.visible else "hidden pocket"
    return "door pocket" if facts.door_pocket_m2 >= beta_m2 else "other"


def error_class(facts: MapFacts, *, theta: float = 0.5, alpha: float = 0.7, beta_m2: float = 1.0) -> str | None:
    """The class of the model's error on this map (``None`` when its call ``p ≥ θ`` is right)."""
    if (facts.p >= theta) == facts.explored:
        return None
    return map_kind(facts, alpha=alpha, beta_m2=beta_m2)


def _called_by(facts: Sequence[MapFacts], value: Any, edges: Sequence[float], theta: float,
               unit: str) -> dict[str, Any]:
    out = {}
    for lo, hi in zip(edges[:-1], edges[1:]):
        inside = [f for f in facts if lo < value(f) <= hi]
        called = sum(1 for f in inside if f.p >= theta)
        out[f"({lo:g}, {hi:g}] {unit}"] = {"maps": len(inside), "called_explored": called,
                                          "share_called_explored": round(called / len(inside), 3) if inside else None}
    return out


def summarize_error_causes(facts: Sequence[MapFacts], *, theta: float = 0.5, alpha: float = 0.7,
                           beta_m2: float = 1.0, small_m2: float = 5.0) -> dict[str, Any]:
    """Counts of every error class and map kind, with the nearly complete not-explored maps
    binned by their pocket's area (:data:`AREA_EDGES_M2`) and, up to ``small_m2``, its width
    (:data:`WIDTH_EDGES_M`): JSON-ready."""
    n = len(facts)
    errors = [error_class(f, theta=theta, alpha=alpha, beta_m2=beta_m2) for f in facts]
    kinds = [map_kind(f, alpha=alpha, beta_m2=beta_m2) for f in facts]
    fe = {c: errors.count(c) for c in FE_CLASSES}
    fn = {c: errors.count(c) for c in FN_CLASSES}
    base = {c: kinds.count(c) for c in FE_CLASSES + FN_CLASSES}
    pockets = [f for f in facts if not f.explored and f.area_fraction >= alpha and f.pocket is not None]
    small = [f for f in pockets if f.pocket is not None and f.pocket.area_m2 <= small_m2]

    def share(k: int, of: int) -> float | None:
        return round(k / of, 4) if of else None

    return {
        "maps": n,
        "accuracy": share(n - sum(fe.values()) - sum(fn.values()), n),
        "false_explored": {c: {"maps": fe[c], "share_of_maps": share(fe[c], n),
                               "of_this_kind_called_explored": share(fe[c], base[c])} for c in FE_CLASSES},
        "false_not_explored": {c: {"maps": fn[c], "share_of_maps": share(fn[c], n),
                                   "of_this_kind_called_not_explored": share(fn[c], base[c])} for c in FN_CLASSES},
        "not_explored_maps_by_kind": {c: base[c] for c in FE_CLASSES},
        "explored_maps_by_kind": {c: base[c] for c in FN_CLASSES},
        "not_explored_with_A_over_alpha_by_cluster_m2": _called_by(
            pockets, lambda f: f.pocket.area_m2 if f.pocket else 0.0, AREA_EDGES_M2, theta, "m2"),
        f"clusters_up_to_{small_m2:g}m2_by_width_m": _called_by(
            small, lambda f: f.pocket.width_m if f.pocket else 0.0, WIDTH_EDGES_M, theta, "m"),
    }
