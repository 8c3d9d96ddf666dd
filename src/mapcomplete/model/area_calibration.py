"""The area estimate Â: its calibration (a monotone map from the regressor's output to A_t) and
its error model, both fitted on a validation split and stored in ``calibration.json``.

**Area calibration.** The regressor is trained on generated and real training buildings; on
buildings it has not seen its Â is biased in a way that depends on Â itself (on the real
validation floors of the shipped model, half-explored maps are under-estimated by 3–9 points and
maps it calls nearly complete are about right). :func:`fit_area_calibration` fits scikit-learn's
isotonic regression of ``A_t`` on Â (increasing, clipped to [0, 1]; least squares), stored as its
knots and applied by linear interpolation between them (:class:`AreaCalibration`). ``auto`` keeps
it only when its cross-validated mean absolute error (folds by the groups given: environments,
else runs) is lower than the raw Â's; otherwise ``identity``. Being monotone it keeps the order of
the estimates (a run's Â rises where it rose before). ``mapcomplete calibrate`` fits it only when
asked (``--area-method``): for the shipped model, a map fitted on the real validation floors did
not lower the error on the real test floors (docs/evaluation.md, "Calibration of the area
estimate").

**Error model.** For the same maps, the signed error ``A_t − Â`` (Â after the area calibration)
in 10 bins of Â (the value known online; A_t is not) — its 5 %, 50 % and 95 % quantiles per bin
(bins with fewer than :data:`MIN_BIN_MAPS` maps use the quantiles of all maps).
:func:`mapcomplete.model.remaining.estimate_remaining` turns them into an interval of the
remaining free area (:class:`AreaErrorModel`, :func:`fit_area_error_model`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mapcomplete.errors import ModelError

__all__ = [
    "AREA_BINS",
    "MIN_BIN_MAPS",
    "AREA_QUANTILES",
    "AREA_METHODS",
    "AreaCalibration",
    "AreaErrorModel",
    "fit_area_calibration",
    "fit_area_error_model",
    "group_folds",
    "read_knots",
]

#: Bins of Â for the error model of the area estimate.
AREA_BINS = 10
#: Fewer maps than this in an Â bin: that bin uses the quantiles of all maps.
MIN_BIN_MAPS = 20
#: Quantiles of A_t − Â kept per bin (a 90 % interval and the median).
AREA_QUANTILES = (0.05, 0.5, 0.95)
#: Area calibration methods :func:`fit_area_calibration` knows (``auto`` picks one of the others).
AREA_METHODS = ("auto", "isotonic", "identity")


def group_folds(groups: Sequence[str] | None, n: int, k: int = 5) -> list[NDArray[np.bool_]] | None:
    """Test masks of a group k-fold (groups dealt round-robin in sorted order); None below 2 groups."""
    if groups is None:
        return None
    g = np.asarray([str(v) for v in groups])
    if g.shape != (n,):
        raise ModelError(f"calibration: {g.size} group names for {n} maps")
    names = sorted(set(g.tolist()))
    if len(names) < 2:
        return None
    k = min(k, len(names))
    fold_of = {name: i % k for i, name in enumerate(names)}
    f = np.array([fold_of[v] for v in g.tolist()])
    return [f == i for i in range(k)]


def _area_pair(area_true: ArrayLike, area_estimate: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    at = np.asarray(area_true, np.float64).ravel()
    ah = np.clip(np.asarray(area_estimate, np.float64).ravel(), 0.0, 1.0)
    if at.shape != ah.shape or at.size == 0:
        raise ModelError(f"calibration: the area model needs as many A_t as Â values (got {at.size}, {ah.size})")
    if not (np.isfinite(at).all() and np.isfinite(ah).all()):
        raise ModelError("calibration: A_t and Â must be finite")
    return at, ah


def read_knots(d: Any, *, where: str) -> tuple[list[float], list[float]]:
    """The knots ``d["x"]``, ``d["y"]`` of a stored isotonic map (finite, sorted, in [0, 1], as many
    x as y); a ModelError starting with ``where`` otherwise."""
    try:
        xs = [float(v) for v in d["x"]]
        ys = [float(v) for v in d["y"]]
    except (KeyError, TypeError, ValueError):
        raise ModelError(f"{where} needs lists 'x' and 'y' of numbers") from None
    ok = (len(xs) == len(ys) >= 1 and all(math.isfinite(v) for v in xs + ys)
          and xs == sorted(xs) and ys == sorted(ys) and all(0.0 <= v <= 1.0 for v in xs + ys))
    if not ok:
        raise ModelError(f"{where}: knots must be finite, sorted, in [0, 1] and as many x as y")
    return xs, ys


# --------------------------------------------------------------------------- calibration
@dataclass(frozen=True)
class AreaCalibration:
    """A monotone map of the regressor's Â: ``identity`` or ``isotonic`` with knots ``x``, ``y``."""

    method: str
    x: tuple[float, ...] = ()
    y: tuple[float, ...] = ()

    def apply(self, area_estimate: ArrayLike) -> NDArray[np.float64]:
        """The calibrated Â for raw ``area_estimate`` (clipped to [0, 1] first; same shape)."""
        a = np.clip(np.asarray(area_estimate, np.float64), 0.0, 1.0)
        if self.method == "identity":
            return a
        if len(self.x) == 1:
            return np.full_like(a, self.y[0])
        out = np.interp(a.ravel(), np.asarray(self.x), np.asarray(self.y))
        return np.asarray(out, np.float64).reshape(a.shape)

    def apply_one(self, area_estimate: float) -> float:
        return float(self.apply(np.array([area_estimate], np.float64))[0])

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"method": self.method, "maps": "A_hat -> A_t"}
        if self.method == "isotonic":
            d |= {"x": list(self.x), "y": list(self.y)}
        return d

    @classmethod
    def from_dict(cls, d: Any, *, where: str) -> AreaCalibration:
        if not isinstance(d, dict):
            raise ModelError(f"{where}: 'area_calibration' must be an object or null")
        method = d.get("method")
        if method == "identity":
            return cls(method="identity")
        if method != "isotonic":
            raise ModelError(f"{where}: unknown area calibration method {method!r}; expected isotonic or identity")
        xs, ys = read_knots(d, where=f"{where}: isotonic 'area_calibration'")
        return cls(method="isotonic", x=tuple(xs), y=tuple(ys))


def _fit_isotonic_area(at: NDArray[np.float64], ah: NDArray[np.float64]) -> AreaCalibration:
    from sklearn.isotonic import IsotonicRegression

    iso = IsotonicRegression(y_min=0.0, y_max=1.0, increasing=True, out_of_bounds="clip")
    iso.fit(ah, at)
    return AreaCalibration(method="isotonic", x=tuple(float(v) for v in iso.X_thresholds_),
                           y=tuple(float(v) for v in iso.y_thresholds_))


def fit_area_calibration(area_true: ArrayLike, area_estimate: ArrayLike, *, method: str = "auto",
                         groups: Sequence[str] | None = None,
                         n_folds: int = 5) -> tuple[AreaCalibration, dict[str, Any]]:
    """Fit the map from raw Â (``area_estimate``) to ``area_true`` (A_t), one value per map.

    ``groups`` (one name per map: its environment, building or run) define the cross-validation
    over ``n_folds`` folds of whole groups (at most one per group) that ``auto`` decides by; without two groups ``auto`` keeps ``identity`` (no evidence that a
    fit carries to other buildings). Returns the calibration and its figures: mean absolute error
    raw / in-sample / cross-validated, the choice and why.
    """
    if method not in AREA_METHODS:
        raise ModelError(f"area calibration method: expected one of {', '.join(AREA_METHODS)}, got {method!r}")
    at, ah = _area_pair(area_true, area_estimate)
    folds = group_folds(groups, at.size, k=n_folds)
    raw = float(np.mean(np.abs(at - ah)))
    iso = _fit_isotonic_area(at, ah)
    cv: float | None = None
    if folds is not None:
        pred = np.empty_like(at)
        for test in folds:
            pred[test] = _fit_isotonic_area(at[~test], ah[~test]).apply(ah[test])
        cv = float(np.mean(np.abs(at - pred)))
    if method == "auto":
        if cv is None:
            chosen, why = "identity", "fewer than 2 groups to cross-validate on: the raw Â kept"
        elif cv < raw:
            chosen, why = "isotonic", f"cross-validated mean abs. error {cv:.4f} below the raw Â's {raw:.4f}"
        else:
            chosen, why = "identity", f"cross-validated mean abs. error {cv:.4f} not below the raw Â's {raw:.4f}"
    else:
        chosen, why = method, "asked for"
    cal = iso if chosen == "isotonic" else AreaCalibration(method="identity")
    fit = {"requested_method": method, "method": chosen, "chosen_because": why, "n_maps": int(at.size),
           "n_folds": None if folds is None else len(folds), "mean_abs_error_raw": raw,
           "mean_abs_error_isotonic_in_sample": float(np.mean(np.abs(at - iso.apply(ah)))),
           "mean_abs_error_isotonic_cv": cv, "n_knots": len(iso.x)}
    return cal, fit


# --------------------------------------------------------------------------- error model
@dataclass(frozen=True)
class AreaErrorModel:
    """Quantiles of ``A_t − Â`` per bin of Â (``edges`` has ``len(bins) + 1`` values in [0, 1]).

    ``bins[i]``: ``{"lo", "hi", "n", "pooled", "q"}`` where ``q`` lists the quantiles
    :attr:`quantiles` of the signed error (``pooled``: the bin had fewer than
    :data:`MIN_BIN_MAPS` maps and holds the quantiles of all maps).
    """

    quantiles: tuple[float, ...]
    edges: tuple[float, ...]
    bins: tuple[dict[str, Any], ...]
    overall: dict[str, Any]

    def quantiles_for(self, area_estimate: float) -> tuple[float, ...]:
        """The error quantiles for a map whose estimate is ``area_estimate`` (clipped to [0, 1])."""
        a = min(max(float(area_estimate), 0.0), 1.0)
        i = int(np.searchsorted(np.asarray(self.edges[1:-1]), a, side="right"))
        return tuple(float(v) for v in self.bins[i]["q"])

    def to_dict(self) -> dict[str, Any]:
        return {"error": "A_t - A_hat", "binned_by": "A_hat", "quantiles": list(self.quantiles),
                "edges": list(self.edges), "bins": [dict(b) for b in self.bins], "overall": dict(self.overall)}

    @classmethod
    def from_dict(cls, d: Any, *, where: str) -> AreaErrorModel:
        try:
            qs = tuple(float(v) for v in d["quantiles"])
            edges = tuple(float(v) for v in d["edges"])
            bins = tuple(dict(b) for b in d["bins"])
            overall = dict(d["overall"])
            for b in bins:
                q = [float(v) for v in b["q"]]
                if len(q) != len(qs) or not all(math.isfinite(v) for v in q):
                    raise ValueError("a bin's quantiles do not match 'quantiles'")
                b["q"] = q
        except (KeyError, TypeError, ValueError) as exc:
            raise ModelError(f"{where}: 'area_error' is not a valid error model: {exc}") from None
        if len(edges) != len(bins) + 1 or len(bins) < 1 or list(edges) != sorted(edges):
            raise ModelError(f"{where}: 'area_error' needs sorted edges, one more than its bins")
        return cls(quantiles=qs, edges=edges, bins=bins, overall=overall)


def fit_area_error_model(area_true: ArrayLike, area_estimate: ArrayLike, *, n_bins: int = AREA_BINS,
                         quantiles: Sequence[float] = AREA_QUANTILES,
                         min_maps: int = MIN_BIN_MAPS) -> AreaErrorModel:
    """Quantiles of ``A_t − Â`` per equal-width bin of Â (pooled where a bin is thin)."""
    at, ah = _area_pair(area_true, area_estimate)
    err = at - ah
    qs = tuple(float(q) for q in quantiles)
    overall_q = [float(v) for v in np.quantile(err, qs)]
    overall = {"n": int(err.size), "q": overall_q, "mean_abs": float(np.mean(np.abs(err)))}
    edges = tuple(i / n_bins for i in range(n_bins + 1))
    idx = np.minimum((ah * n_bins).astype(np.int64), n_bins - 1)
    bins = []
    for b in range(n_bins):
        m = idx == b
        n = int(m.sum())
        pooled = n < min_maps
        q = overall_q if pooled else [float(v) for v in np.quantile(err[m], qs)]
        bins.append({"lo": edges[b], "hi": edges[b + 1], "n": n, "pooled": pooled, "q": q})
    return AreaErrorModel(quantiles=qs, edges=edges, bins=tuple(bins), overall=overall)
