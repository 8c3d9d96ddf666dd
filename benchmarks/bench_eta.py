"""The time to completion on labelled runs: fit ``eta = gain · R̂ / rate + tail_s`` and score it.

For every map of ``--split`` (maps before the explorer's own end ``T_frontiers``) the truth is the
time the explorer still needed, ``T_frontiers − t``; the estimate is built from the model's
remaining free area ``R̂`` and the recent coverage rate over ``window_s``
(:class:`mapcomplete.model.remaining.CoverageRate`). With ``--fit`` the benchmark fits ``gain`` and
``tail_s`` (both >= 0) by median (least absolute deviation) regression of the truth on ``R̂ / rate``
for each ``--windows`` value, scores each fit on held-out buildings (``--folds`` group folds, the
building of each floor from ``--split-file``; other environments are their own group) by the median
absolute error in seconds, and compares with the plain ``R̂ / rate`` over ``--baseline-window`` on
the same maps. Without ``--fit`` it scores the parameters given by ``--gain --tail-s --window``
(a report, e.g. on test runs) next to the baseline, overall and per bin of the true A_t.

Usage::

    python benchmarks/bench_eta.py --data D1 [D2 ...] --split val --fit [--windows 120 300 600]
    python benchmarks/bench_eta.py --data D1 [D2 ...] --split test --gain G --tail-s B --window W

Prints one JSON object.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from scipy import sparse
from scipy.optimize import linprog
from sklearn.model_selection import GroupKFold

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import emit  # noqa: E402
from mapcomplete.dataset.store import DatasetStore  # noqa: E402
from mapcomplete.evaluation.realdata import buildings_by_env  # noqa: E402
from mapcomplete.model.infer import CompletenessEstimator  # noqa: E402
from mapcomplete.model.remaining import CoverageRate  # noqa: E402

BINS = (0.0, 0.5, 0.7, 0.8, 0.9, 0.95, 1.0000001)


def collect(data_dirs: list[str], est: CompletenessEstimator, split: str, windows: list[float],
            batch_size: int) -> dict[str, np.ndarray]:
    """One row per map before the explorer's end: group, A_t, truth (s), R̂ / rate for each window
    (NaN where the rate is not positive or R̂ is undefined)."""
    cols: dict[str, list[Any]] = {"env": [], "a_t": [], "need_s": []}
    per_w: list[list[float]] = [[] for _ in windows]
    for data in data_dirs:
        store = DatasetStore(data)
        files: dict[str, list[int]] = {}
        for r in sorted(store.rows(split), key=lambda r: (r.env, r.run, r.snapshot)):
            files.setdefault(r.file, []).append(r.snapshot)
        for file, snaps in files.items():
            rec = store.run(file)
            summary = rec.extra.get("summary", {}) if isinstance(rec.extra, dict) else {}
            t_front = summary.get("T_frontiers_s")
            if t_front is None:
                continue
            keep = [i for i in snaps if rec.grid(i).known_mask.any()]
            preds = est.predict_many([rec.grid(i) for i in keep], batch_size=batch_size)
            rates = [CoverageRate(w) for w in windows]
            for i, pr in zip(keep, preds):
                t = float(rec.times_s[i])
                free = float(pr.known_free_m2 or 0.0)
                xs = []
                rem = pr.remaining_free_m2
                for cr in rates:
                    rate, _ = cr.update(t, free)
                    xs.append(rem / rate if rate is not None and rate > 0.0 and rem is not None else np.nan)
                if t >= float(t_front):
                    continue
                cols["env"].append(rec.env)
                cols["a_t"].append(float(rec.area_fraction[i]))
                cols["need_s"].append(float(t_front) - t)
                for k, x in enumerate(xs):
                    per_w[k].append(x)
    out = {k: np.asarray(v) for k, v in cols.items()}
    out["x"] = np.asarray(per_w, dtype=np.float64).reshape(len(windows), -1)
    return out


def fit_lad(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """``(gain, tail_s)`` >= 0 minimising sum |y − gain·x − tail_s| (a linear programme, HiGHS)."""
    n = x.size
    eye = sparse.identity(n, format="csr")
    a_eq = sparse.hstack([sparse.csr_matrix(x.reshape(-1, 1)), sparse.csr_matrix(np.ones((n, 1))), eye, -eye],
                         format="csr")
    c = np.concatenate([[0.0, 0.0], np.ones(2 * n)])
    res = linprog(c, A_eq=a_eq, b_eq=y, bounds=[(0, None)] * (2 + 2 * n), method="highs")
    if not res.success:
        raise RuntimeError(f"LAD fit failed: {res.message}")
    return float(res.x[0]), float(res.x[1])


def score(pred: np.ndarray, y: np.ndarray) -> dict[str, float]:
    ratio = pred / np.maximum(y, 1e-9)
    return {"abs_err_s_median": float(np.median(np.abs(pred - y))), "ratio_median": float(np.median(ratio)),
            "n_maps": int(y.size)}


def by_bin(pred: np.ndarray, y: np.ndarray, a_t: np.ndarray) -> list[dict[str, Any]]:
    out = []
    for lo, hi in zip(BINS[:-1], BINS[1:]):
        sel = (a_t >= lo) & (a_t < hi)
        if sel.any():
            out.append({"a_t_lo": lo, "a_t_hi": min(hi, 1.0), **score(pred[sel], y[sel])})
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", nargs="+", required=True)
    ap.add_argument("--model", default=None)
    ap.add_argument("--split", default="val")
    ap.add_argument("--fit", action="store_true")
    ap.add_argument("--windows", nargs="+", type=float, default=[120.0, 300.0, 600.0])
    ap.add_argument("--baseline-window", type=float, default=300.0)
    ap.add_argument("--gain", type=float, default=1.0)
    ap.add_argument("--tail-s", type=float, default=0.0)
    ap.add_argument("--window", type=float, default=300.0)
    ap.add_argument("--folds", type=int, default=5)
    ap.add_argument("--split-file", default="configs/realmaps-split.yaml")
    ap.add_argument("--batch-size", type=int, default=32)
    args = ap.parse_args()

    t0 = time.perf_counter()
    est = CompletenessEstimator.load(args.model)
    windows = sorted(set(args.windows) | {args.baseline_window} | ({args.window} if not args.fit else set()))
    rows = collect(args.data, est, args.split, windows, args.batch_size)
    x_all, y_all, a_all = rows["x"], rows["need_s"], rows["a_t"]
    ok = np.isfinite(x_all).all(axis=0)  # the same maps for every window
    x, y, a_t, envs = x_all[:, ok], y_all[ok], a_all[ok], rows["env"][ok]
    if y.size == 0:
        raise SystemExit(f"{args.data}: no map with a rate and a truth in split {args.split!r}")
    building = buildings_by_env(args.split_file)
    groups = np.array([building.get(e, e) for e in envs])
    base = x[windows.index(args.baseline_window)]
    report: dict[str, Any] = {
        "data": args.data, "split": args.split, "model": est.model_name, "windows_s": windows,
        "n_maps_with_truth": int(y_all.size), "n_maps_scored": int(y.size),
        "n_groups": int(np.unique(groups).size),
        "baseline": {"gain": 1.0, "tail_s": 0.0, "window_s": args.baseline_window, **score(base, y),
                     "by_a_t": by_bin(base, y, a_t)},
    }
    if args.fit:
        folds = list(GroupKFold(n_splits=min(args.folds, int(np.unique(groups).size))).split(x[0], y, groups))
        fits = []
        for k, w in enumerate(windows):
            xw = x[k]
            cv_pred = np.empty_like(y)
            for tr, te in folds:
                g, b = fit_lad(xw[tr], y[tr])
                cv_pred[te] = g * xw[te] + b
            g, b = fit_lad(xw, y)
            fits.append({"window_s": w, "gain": g, "tail_s": b, "cv": score(cv_pred, y),
                         "in_sample": score(g * xw + b, y), "plain": score(xw, y)})
        best = min(fits, key=lambda f: f["cv"]["abs_err_s_median"])
        gain_pct = 100.0 * (1.0 - best["cv"]["abs_err_s_median"] / report["baseline"]["abs_err_s_median"])
        report.update({"fits": fits, "pick": best, "cv_improvement_pct": gain_pct,
                       "folds": len(folds), "rule": "adopt the pick if its CV error is >= 20 % below the baseline's"})
    else:
        xw = x[windows.index(args.window)]
        pred = args.gain * xw + args.tail_s
        report["applied"] = {"gain": args.gain, "tail_s": args.tail_s, "window_s": args.window, **score(pred, y),
                             "by_a_t": by_bin(pred, y, a_t)}
    report["wall_s"] = time.perf_counter() - t0
    emit("eta", report)


if __name__ == "__main__":
    main()
