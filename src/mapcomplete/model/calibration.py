"""Calibration of ``p_explored`` and the error model of Â, stored beside a model as ``calibration.json``.

A classifier trained with cross-entropy is often over- or under-confident: among the maps it
calls explored with p = 0.9, far more or far fewer than 90 % may be explored. A criterion that
adds up evidence over a run (``sprt``, :mod:`mapcomplete.stopping.sequential`) needs
probabilities that mean what they say, so this module fits, on a data set's validation split:

* **temperature scaling** — ``p_cal = sigmoid(z / T)`` with ``z = logit(p)``, the logit
  difference of the 2-way softmax (recovered from p, clipped to [1e-7, 1 − 1e-7], so the ONNX
  and PyTorch backends are calibrated alike); ``T`` minimises the negative log-likelihood of
  the labels. One parameter, monotone, keeps ``p = 0.5`` where it is.
* **isotonic regression** (scikit-learn) — the best monotone step function from p to the
  observed explored rate, stored as its knots and applied by linear interpolation between them.
Both fit to Platt's smoothed targets — ``(N₊ + 1) / (N₊ + 2)`` for an explored map and
``1 / (N₋ + 2)`` for a not-explored one (N₊, N₋ the class counts) instead of 1 and 0 — so that a
validation split the model happens to separate perfectly (small, or easy) gives a finite
temperature and probabilities short of 0 and 1 rather than a step from 0 to 1.

* ``auto`` — the one with the lowest *cross-validated* log-loss (folds by environment, else by
  run; probabilities clipped to [1e-4, 1 − 1e-4] when scored), so isotonic regression's
  in-sample fit does not win by overfitting; ``identity`` (the raw p, no fit) competes too,
  with its plain log-loss: when neither fit helps on buildings it was not fitted on, the raw
  p is kept (ties go to the simpler: identity, then temperature). Without two groups to
  cross-validate on, ``auto`` takes temperature scaling.

**ECE** (expected calibration error), as reported by ``mapcomplete calibrate`` and
``mapcomplete evaluate``: the probabilities of the *explored* class are put in 15 equal-width
bins ``[0, 1/15), [1/15, 2/15), ..., [14/15, 1]``; ``ECE = Σ_b (n_b / N) · |ȳ_b − p̄_b|``,
``ȳ_b`` the fraction of maps of bin b labelled explored, ``p̄_b`` their mean probability
(empty bins count 0). :func:`expected_calibration_error`, :func:`reliability_bins`.

**The area estimate Â** (:mod:`mapcomplete.model.area_calibration`): with A_t and Â per map,
the fit can also map the regressor's Â to A_t by isotonic regression (``area_method``, opt-in:
fitted on other buildings it did not carry to the real test floors), and keeps the error quantiles of the (calibrated) Â per
bin of Â, which :func:`mapcomplete.model.remaining.estimate_remaining` turns into an interval of
the remaining free area.

``calibration.json`` (format ``mapcomplete-calibration/2``; ``/1`` files, which have no area
calibration, are still read) holds the chosen method and its parameters, every candidate's ECE /
log-loss (in-sample and cross-validated), the explored base rate, the area calibration and the Â
error bins, where the fit came from (data set, split, model, counts) and the
SHA-256 of the model files it was fitted for (``model_sha256``). :func:`load_calibration` raises
:class:`~mapcomplete.errors.ModelError` naming the file for a file that is not valid JSON or not
such a record; :func:`fingerprint_mismatch` says when a model file beside it has changed since
(a retrained model: the estimator then ignores the calibration, with a warning, until
``mapcomplete calibrate`` is run again).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mapcomplete._io import atomic_write_json
from mapcomplete.errors import ModelError
from mapcomplete.model.area_calibration import (
    AREA_BINS,
    AREA_METHODS,
    AREA_QUANTILES,
    MIN_BIN_MAPS,
    AreaCalibration,
    AreaErrorModel,
    fit_area_calibration,
    fit_area_error_model,
    group_folds,
    read_knots,
)

__all__ = [
    "CALIBRATION_FORMAT",
    "CALIBRATION_FILE",
    "METHODS",
    "ECE_BINS",
    "AREA_BINS",
    "MIN_BIN_MAPS",
    "AREA_QUANTILES",
    "AREA_METHODS",
    "Calibration",
    "AreaCalibration",
    "AreaErrorModel",
    "expected_calibration_error",
    "reliability_bins",
    "fit_temperature",
    "smoothed_targets",
    "fit_isotonic",
    "fit_area_error_model",
    "fit_area_calibration",
    "fit_calibration",
    "log_loss",
    "load_calibration",
    "save_calibration",
    "calibration_path_for",
    "model_fingerprint",
    "fingerprint_mismatch",
]

CALIBRATION_FORMAT = "mapcomplete-calibration/2"
#: Formats :func:`load_calibration` reads (``/1``: no area calibration).
READ_FORMATS = ("mapcomplete-calibration/1", CALIBRATION_FORMAT)
#: The file's name beside a model (``MODEL_DIR/calibration.json``, or beside ``model.onnx``).
CALIBRATION_FILE = "calibration.json"
#: Calibration methods ``fit_calibration`` knows (``auto`` picks the one of the first three with the
#: lowest cross-validated log-loss; ``identity`` keeps the raw p, and still fits the area error model).
METHODS = ("temperature", "isotonic", "identity", "auto")
#: Equal-width bins of the ECE.
ECE_BINS = 15

_P_EPS = 1e-7  # clip of p before the logit (float32 resolution near 1)
_SCORE_EPS = 1e-4  # clip of p when scoring the log-loss


# --------------------------------------------------------------------------- metrics
def _probs_labels(p: ArrayLike, y: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    pa = np.asarray(p, dtype=np.float64).ravel()
    ya = np.asarray(y).ravel()
    if pa.shape != ya.shape:
        raise ModelError(f"calibration: {pa.size} probabilities but {ya.size} labels")
    if pa.size and (not np.isfinite(pa).all() or pa.min() < 0.0 or pa.max() > 1.0):
        raise ModelError("calibration: probabilities must be finite and in [0, 1]")
    return pa, ya.astype(np.float64)


def reliability_bins(p: ArrayLike, y: ArrayLike, *, n_bins: int = ECE_BINS) -> list[dict[str, Any]]:
    """The reliability diagram's bins: ``lo``, ``hi``, ``n``, ``mean_p``, ``frac_explored`` (None when empty).

    Equal-width bins over [0, 1], the last one closed (p = 1 falls in it).
    """
    pa, ya = _probs_labels(p, y)
    idx = np.minimum((pa * n_bins).astype(np.int64), n_bins - 1)
    out = []
    for b in range(n_bins):
        m = idx == b
        n = int(m.sum())
        out.append({"lo": b / n_bins, "hi": (b + 1) / n_bins, "n": n,
                    "mean_p": float(pa[m].mean()) if n else None,
                    "frac_explored": float(ya[m].mean()) if n else None})
    return out


def expected_calibration_error(p: ArrayLike, y: ArrayLike, *, n_bins: int = ECE_BINS) -> float | None:
    """ECE of the explored-class probabilities ``p`` against labels ``y`` (1 = explored); None for no map.

    ``Σ_b (n_b / N) · |mean(y in b) − mean(p in b)|`` over ``n_bins`` equal-width bins of [0, 1].
    """
    pa, ya = _probs_labels(p, y)
    if pa.size == 0:
        return None
    total = 0.0
    for b in reliability_bins(pa, ya, n_bins=n_bins):
        if b["n"]:
            total += b["n"] * abs(b["frac_explored"] - b["mean_p"])
    return total / pa.size


def log_loss(p: ArrayLike, y: ArrayLike) -> float | None:
    """Mean negative log-likelihood (nats) with p clipped to [1e-4, 1 − 1e-4]; None for no map."""
    pa, ya = _probs_labels(p, y)
    if pa.size == 0:
        return None
    q = np.clip(pa, _SCORE_EPS, 1.0 - _SCORE_EPS)
    return float(-np.mean(ya * np.log(q) + (1.0 - ya) * np.log1p(-q)))


def _logit(p: NDArray[np.float64]) -> NDArray[np.float64]:
    q = np.clip(p, _P_EPS, 1.0 - _P_EPS)
    return np.log(q) - np.log1p(-q)


def _sigmoid(z: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.asarray(0.5 * (1.0 + np.tanh(0.5 * z)), dtype=np.float64)


# --------------------------------------------------------------------------- fitting
def smoothed_targets(y: ArrayLike) -> NDArray[np.float64]:
    """Platt's targets: ``(N₊ + 1) / (N₊ + 2)`` for label 1, ``1 / (N₋ + 2)`` for label 0."""
    ya = np.asarray(y, np.float64).ravel()
    n_pos = float(np.sum(ya > 0.5))
    n_neg = float(ya.size - n_pos)
    return np.where(ya > 0.5, (n_pos + 1.0) / (n_pos + 2.0), 1.0 / (n_neg + 2.0))


def fit_temperature(p: ArrayLike, y: ArrayLike) -> float:
    """The temperature T in [0.05, 20] minimising the cross-entropy of ``sigmoid(logit(p) / T)``
    against Platt's smoothed targets (:func:`smoothed_targets`)."""
    from scipy.optimize import minimize_scalar

    pa, ya = _probs_labels(p, y)
    if pa.size == 0:
        raise ModelError("calibration: no map to fit a temperature on")
    z = _logit(pa)
    ya = smoothed_targets(ya)

    def nll(log_t: float) -> float:
        q = np.clip(_sigmoid(z / math.exp(log_t)), 1e-12, 1.0 - 1e-12)
        return float(-np.mean(ya * np.log(q) + (1.0 - ya) * np.log1p(-q)))

    res = minimize_scalar(nll, bounds=(math.log(0.05), math.log(20.0)), method="bounded",
                          options={"xatol": 1e-6})
    return float(math.exp(float(res.x)))


def fit_isotonic(p: ArrayLike, y: ArrayLike) -> tuple[list[float], list[float]]:
    """Knots ``(x, y)`` of the isotonic regression of Platt's smoothed targets on ``p`` (increasing)."""
    from sklearn.isotonic import IsotonicRegression

    pa, ya = _probs_labels(p, y)
    if pa.size == 0:
        raise ModelError("calibration: no map to fit an isotonic regression on")
    ya = smoothed_targets(ya)
    iso = IsotonicRegression(y_min=0.0, y_max=1.0, increasing=True, out_of_bounds="clip")
    iso.fit(pa, ya)
    xs = [float(v) for v in iso.X_thresholds_]
    ys = [float(v) for v in iso.y_thresholds_]
    return xs, ys


def _apply(method: str, params: dict[str, Any], p: NDArray[np.float64]) -> NDArray[np.float64]:
    if method == "identity":
        return p
    if method == "temperature":
        return _sigmoid(_logit(p) / float(params["temperature"]))
    if method == "isotonic":
        xs = np.asarray(params["x"], np.float64)
        ys = np.asarray(params["y"], np.float64)
        if xs.size == 1:
            return np.full_like(p, ys[0])
        return np.asarray(np.interp(p, xs, ys), dtype=np.float64)
    raise ModelError(f"calibration: unknown method {method!r}")


def _fit_params(method: str, p: NDArray[np.float64], y: NDArray[np.float64]) -> dict[str, Any]:
    if method == "temperature":
        return {"temperature": fit_temperature(p, y)}
    xs, ys = fit_isotonic(p, y)
    return {"x": xs, "y": ys}


def _cross_validated(method: str, p: NDArray[np.float64], y: NDArray[np.float64],
                     folds: list[NDArray[np.bool_]] | None) -> NDArray[np.float64] | None:
    if folds is None:
        return None
    out = np.empty_like(p)
    for test in folds:
        train = ~test
        if not train.any():
            return None
        out[test] = _apply(method, _fit_params(method, p[train], y[train]), p[test])
    return out


# --------------------------------------------------------------------------- record
@dataclass(frozen=True)
class Calibration:
    """A fitted calibration of ``p_explored`` (and optionally the error model of Â).

    ``method`` is ``temperature``, ``isotonic`` or ``identity`` (no change); ``params`` its
    parameters (``{"temperature": T}`` or ``{"x": [...], "y": [...]}``); ``base_rate`` the
    fraction of explored maps it was fitted on; ``area_calibration`` the map of the regressor's
    Â to A_t (``None`` without a regressor, or in a ``/1`` file: Â stays as it is); ``area_error``
    the error model of the (calibrated) Â (``None`` without a regressor); ``fit`` every figure of
    the fit (ECE, log-loss, counts, source).
    """

    method: str
    params: dict[str, Any]
    base_rate: float | None = None
    area_error: AreaErrorModel | None = None
    fit: dict[str, Any] = field(default_factory=dict)
    path: Path | None = None
    area_calibration: AreaCalibration | None = None

    def apply(self, p: ArrayLike) -> NDArray[np.float64]:
        """Calibrated probabilities of the explored class for raw ``p`` (same shape)."""
        pa = np.asarray(p, np.float64)
        return np.clip(_apply(self.method, self.params, pa.ravel()), 0.0, 1.0).reshape(pa.shape)

    def apply_one(self, p: float) -> float:
        return float(self.apply(np.array([p], np.float64))[0])

    def apply_area(self, area_estimate: float) -> float:
        """The regressor's Â through :attr:`area_calibration` (clipped to [0, 1]; unchanged without one)."""
        a = min(max(float(area_estimate), 0.0), 1.0)
        return a if self.area_calibration is None else self.area_calibration.apply_one(a)

    def to_dict(self) -> dict[str, Any]:
        return {"format": CALIBRATION_FORMAT, "method": self.method, "params": self.params,
                "base_rate": self.base_rate,
                "area_calibration": None if self.area_calibration is None else self.area_calibration.to_dict(),
                "area_error": None if self.area_error is None else self.area_error.to_dict(),
                "fit": self.fit}

    @classmethod
    def from_dict(cls, d: Any, *, where: str = "calibration") -> Calibration:
        if not isinstance(d, dict):
            raise ModelError(f"{where}: expected a JSON object, got {type(d).__name__}")
        if d.get("format") not in READ_FORMATS:
            raise ModelError(f"{where}: not a mapcomplete calibration (format {d.get('format')!r}, "
                             f"expected one of {', '.join(READ_FORMATS)}); write one with 'mapcomplete calibrate'")
        method = d.get("method")
        params = d.get("params")
        if not isinstance(params, dict):
            raise ModelError(f"{where}: 'params' must be an object")
        if method == "temperature":
            t = params.get("temperature")
            if isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(t) or t <= 0:
                raise ModelError(f"{where}: temperature must be a number > 0, got {t!r}")
            params = {"temperature": float(t)}
        elif method == "isotonic":
            xs, ys = read_knots(params, where=f"{where}: isotonic 'params'")
            params = {"x": xs, "y": ys}
        elif method == "identity":
            params = {}
        else:
            raise ModelError(f"{where}: unknown calibration method {method!r}; expected temperature, isotonic "
                             "or identity")
        base = d.get("base_rate")
        if base is not None and (isinstance(base, bool) or not isinstance(base, (int, float))
                                 or not 0.0 <= float(base) <= 1.0):
            raise ModelError(f"{where}: base_rate must be a fraction in [0, 1] or null, got {base!r}")
        area = d.get("area_error")
        area_cal = d.get("area_calibration")
        fit = d.get("fit") if isinstance(d.get("fit"), dict) else {}
        return cls(method=str(method), params=params, base_rate=None if base is None else float(base),
                   area_error=None if area is None else AreaErrorModel.from_dict(area, where=where),
                   fit=fit,
                   area_calibration=None if area_cal is None else AreaCalibration.from_dict(area_cal, where=where))


#: The model files a calibration is tied to.
_MODEL_FILES = ("model.onnx", "model.pt")


def _model_files(model: str | os.PathLike[str]) -> list[Path]:
    root = Path(model)
    folder = root if root.is_dir() else root.parent
    return [folder / name for name in _MODEL_FILES if (folder / name).is_file()]


def model_fingerprint(model: str | os.PathLike[str]) -> dict[str, str]:
    """SHA-256 of ``model.onnx`` / ``model.pt`` in a model directory (or beside a model file)."""
    out = {}
    for f in _model_files(model):
        h = hashlib.sha256()
        with f.open("rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                h.update(block)
        out[f.name] = h.hexdigest()
    return out


def fingerprint_mismatch(cal: Calibration, model: str | os.PathLike[str]) -> str | None:
    """Why ``cal`` does not belong to ``model`` (a recorded model file that changed), or None."""
    recorded = cal.fit.get("model_sha256") if isinstance(cal.fit, dict) else None
    if not isinstance(recorded, dict) or not recorded:
        return None
    now = model_fingerprint(model)
    changed = sorted(k for k, v in recorded.items() if k in now and now[k] != v)
    if changed:
        return (f"{cal.path or 'calibration'}: fitted for another {', '.join(changed)} (SHA-256 differs); "
                "the model was replaced since: rerun 'mapcomplete calibrate' for it")
    return None


def calibration_path_for(model: str | os.PathLike[str]) -> Path:
    """Where a model's ``calibration.json`` lives: inside a model directory, or beside a model file."""
    root = Path(model)
    return root / CALIBRATION_FILE if root.is_dir() else root.with_name(CALIBRATION_FILE)


def load_calibration(path: str | os.PathLike[str]) -> Calibration:
    """Read ``calibration.json``; a missing, unreadable or invalid file is a ModelError naming it."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ModelError(f"{p}: calibration file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ModelError(f"{p}: cannot read the calibration file: {exc}") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ModelError(f"{p}: the calibration file is not valid JSON ({exc}); rewrite it with "
                         "'mapcomplete calibrate' or delete it") from None
    cal = Calibration.from_dict(data, where=str(p))
    return replace(cal, path=p)


def save_calibration(cal: Calibration, path: str | os.PathLike[str]) -> Path:
    """Write ``cal`` as JSON (atomically); returns the path."""
    p = Path(path)
    atomic_write_json(p, cal.to_dict())
    return p


def fit_calibration(
    p: ArrayLike,
    y: ArrayLike,
    *,
    method: str = "auto",
    groups: Sequence[str] | None = None,
    area_true: ArrayLike | None = None,
    area_estimate: ArrayLike | None = None,
    area_method: str = "identity",
    n_bins: int = ECE_BINS,
    source: dict[str, Any] | None = None,
) -> Calibration:
    """Fit a calibration of raw ``p`` (explored-class probabilities) to labels ``y`` (1 = explored).

    ``groups`` (one name per map: its environment, or run) defines the cross-validation folds
    that ``auto`` chooses by and that the cross-validated ECE is measured on. ``area_true`` /
    ``area_estimate`` (A_t and the regressor's Â per map) add the area calibration
    (``area_method``: ``identity`` by default, ``isotonic`` or ``auto``,
    :func:`~mapcomplete.model.area_calibration.fit_area_calibration`, folds by the same ``groups``)
    and the error model of the (calibrated) Â. ``source`` is recorded.
    """
    if method not in METHODS:
        raise ModelError(f"calibration method: expected one of {', '.join(METHODS)}, got {method!r}")
    if area_method not in AREA_METHODS:
        raise ModelError(f"area calibration method: expected one of {', '.join(AREA_METHODS)}, got {area_method!r}")
    pa, ya = _probs_labels(p, y)
    if pa.size == 0:
        raise ModelError("calibration: no map to fit on")
    n_pos = int(ya.sum())
    if n_pos == 0 or n_pos == pa.size:
        raise ModelError(f"calibration: the {pa.size} maps are all {'explored' if n_pos else 'not-explored'}; "
                         "calibration needs maps of both classes")
    folds = group_folds(groups, pa.size)
    candidates: dict[str, dict[str, Any]] = {}
    fitted: dict[str, dict[str, Any]] = {}
    raw_ece = expected_calibration_error(pa, ya, n_bins=n_bins)
    for m in ("temperature", "isotonic"):
        params = _fit_params(m, pa, ya)
        fitted[m] = params
        q_in = _apply(m, params, pa)
        q_cv = _cross_validated(m, pa, ya, folds)
        candidates[m] = {
            "ece_in_sample": expected_calibration_error(q_in, ya, n_bins=n_bins),
            "log_loss_in_sample": log_loss(q_in, ya),
            "ece_cv": None if q_cv is None else expected_calibration_error(q_cv, ya, n_bins=n_bins),
            "log_loss_cv": None if q_cv is None else log_loss(q_cv, ya),
        }
    raw_ll = log_loss(pa, ya)
    candidates["identity"] = {"ece_in_sample": raw_ece, "log_loss_in_sample": raw_ll,
                              "ece_cv": raw_ece if folds is not None else None,
                              "log_loss_cv": raw_ll if folds is not None else None}
    fitted["identity"] = {}
    if method == "auto":
        cv = {m: c["log_loss_cv"] for m, c in candidates.items()}
        if any(v is None for v in cv.values()):
            chosen = "temperature"  # no folds to compare on: the one-parameter fit overfits least
            why = "fewer than 2 groups to cross-validate on: temperature (one parameter) taken"
        else:
            order = ("identity", "temperature", "isotonic")
            chosen = min(order, key=lambda m: (round(cv[m], 12), order.index(m)))
            why = (f"lowest cross-validated log-loss: {chosen} {cv[chosen]:.4f}; identity (the raw p, no fit) "
                   f"{cv['identity']:.4f}, temperature {cv['temperature']:.4f}, isotonic {cv['isotonic']:.4f}")
    else:
        chosen, why = method, "asked for"
    q_chosen = _apply(chosen, fitted[chosen], pa)
    area_model = None
    area_cal: AreaCalibration | None = None
    area_fit: dict[str, Any] | None = None
    if area_true is not None and area_estimate is not None:
        area_cal, area_fit = fit_area_calibration(area_true, area_estimate, method=area_method, groups=groups)
        area_model = fit_area_error_model(area_true, area_cal.apply(area_estimate))
    fit = {
        "n_maps": int(pa.size),
        "n_explored": n_pos,
        "n_groups": None if groups is None else len(set(str(g) for g in groups)),
        "n_folds": None if folds is None else len(folds),
        "ece_bins": n_bins,
        "ece_raw": raw_ece,
        "log_loss_raw": log_loss(pa, ya),
        "ece_calibrated_in_sample": expected_calibration_error(q_chosen, ya, n_bins=n_bins),
        "ece_calibrated_cv": candidates[chosen]["ece_cv"],
        "requested_method": method,
        "chosen_because": why,
        "candidates": candidates,
        "reliability_raw": reliability_bins(pa, ya, n_bins=n_bins),
        "reliability_calibrated": reliability_bins(q_chosen, ya, n_bins=n_bins),
        "area_calibration": area_fit,
        "source": source or {},
    }
    return Calibration(method=chosen, params=fitted[chosen], base_rate=n_pos / pa.size,
                       area_error=area_model, fit=fit, area_calibration=area_cal)
