"""How good is "how much is left": the estimated remaining free area (and its interval) and the
time to completion, against the truth, by bin of the true explored fraction A_t.

For every map of ``--split`` the model's estimate ``R̂ = F_t (1/Â − 1)`` (``F_t`` the map's known
free area; :mod:`mapcomplete.model.remaining`) is compared with the truth ``R = F (1 − A_t)``,
``F`` the environment's free area (the run's ``summary.free_area_m2``); the interval comes from
the model's ``calibration.json`` (its Â error quantiles; none without one: fit it on another
split with ``mapcomplete calibrate``). The time to completion ``R̂ / rate`` (free m² per s over the
last ``--rate-window-s``) is compared with the time the explorer still needed, ``T_frontiers − t``
(explore_lite's own end), for maps before that end.

Usage::

    python benchmarks/bench_remaining.py --data DATA --model MODEL [--split test] [--rate-window-s 300]

Prints one JSON object: overall and per A_t bin -- median and mean absolute error of R̂ (m², and
as % of the building's free area F), median error of the total F̂ (%), the interval's coverage and
median width, and the time-to-completion error (median |error| s, median ratio estimate / truth).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import emit  # noqa: E402
from mapcomplete.dataset.store import DatasetStore  # noqa: E402
from mapcomplete.model.infer import CompletenessEstimator  # noqa: E402
from mapcomplete.model.remaining import CoverageRate  # noqa: E402

BINS = (0.0, 0.5, 0.7, 0.8, 0.9, 0.95, 1.0000001)


def _stats(rows: list[dict[str, Any]]) -> dict[str, Any]:
    if not rows:
        return {"n_maps": 0}
    err = np.array([r["err_m2"] for r in rows if r["err_m2"] is not None])
    err_pct = np.array([r["err_pct_of_total"] for r in rows if r["err_pct_of_total"] is not None])
    tot = np.array([r["total_err_pct"] for r in rows if r["total_err_pct"] is not None])
    cov = [r["covered"] for r in rows if r["covered"] is not None]
    width = np.array([r["width_m2"] for r in rows if r["width_m2"] is not None])
    eta = [r for r in rows if r["eta_err_s"] is not None]
    out: dict[str, Any] = {
        "n_maps": len(rows),
        "n_estimated": int(err.size),
        "remaining_true_m2_median": float(np.median([r["remaining_true_m2"] for r in rows])),
        "abs_err_m2_median": float(np.median(np.abs(err))) if err.size else None,
        "abs_err_m2_mean": float(np.mean(np.abs(err))) if err.size else None,
        "err_m2_median": float(np.median(err)) if err.size else None,
        "abs_err_pct_of_total_median": float(np.median(np.abs(err_pct))) if err_pct.size else None,
        "total_err_pct_median": float(np.median(tot)) if tot.size else None,
        "total_abs_err_pct_median": float(np.median(np.abs(tot))) if tot.size else None,
        "interval_coverage": (sum(cov) / len(cov)) if cov else None,
        "n_interval": len(cov),
        "interval_width_m2_median": float(np.median(width)) if width.size else None,
        "n_eta": len(eta),
        "eta_abs_err_s_median": float(np.median([abs(r["eta_err_s"]) for r in eta])) if eta else None,
        "eta_ratio_median": (float(np.median([r["eta_ratio"] for r in eta if r["eta_ratio"] is not None]))
                             if any(r["eta_ratio"] is not None for r in eta) else None),
    }
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", required=True)
    ap.add_argument("--model", default=None)
    ap.add_argument("--split", default="test")
    ap.add_argument("--rate-window-s", type=float, default=300.0)
    ap.add_argument("--batch-size", type=int, default=32)
    args = ap.parse_args()

    t0 = time.perf_counter()
    est = CompletenessEstimator.load(args.model)
    store = DatasetStore(args.data)
    rows = store.rows(args.split)
    if not rows:
        raise SystemExit(f"{args.data}: no map in split {args.split!r}")
    files: dict[str, list[int]] = {}
    for r in sorted(rows, key=lambda r: (r.env, r.run, r.snapshot)):
        files.setdefault(r.file, []).append(r.snapshot)
    out_rows: list[dict[str, Any]] = []
    for file, snaps in files.items():
        rec = store.run(file)
        summary = rec.extra.get("summary", {}) if isinstance(rec.extra, dict) else {}
        total = float(summary["free_area_m2"])
        t_front = summary.get("T_frontiers_s")
        keep = [i for i in snaps if rec.grid(i).known_mask.any()]
        preds = est.predict_many([rec.grid(i) for i in keep], batch_size=args.batch_size)
        rate = CoverageRate(args.rate_window_s)
        for i, pr in zip(keep, preds):
            t = float(rec.times_s[i])
            a_t = float(rec.area_fraction[i])
            true_rem = total * (1.0 - a_t)
            _, eta = rate.update(t, float(pr.known_free_m2 or 0.0), pr.remaining_free_m2)
            r_hat = pr.remaining_free_m2
            lo, hi = pr.remaining_free_m2_low, pr.remaining_free_m2_high
            covered = None
            if lo is not None or hi is not None:
                covered = (lo is None or lo <= true_rem + 1e-9) and (hi is None or true_rem <= hi + 1e-9)
            eta_err = eta_ratio = None
            if eta is not None and t_front is not None and t < float(t_front):
                need = float(t_front) - t
                eta_err = eta - need
                eta_ratio = eta / need if need > 0 else None
            out_rows.append({
                "a_t": a_t, "remaining_true_m2": true_rem,
                "err_m2": None if r_hat is None else r_hat - true_rem,
                "err_pct_of_total": None if r_hat is None else 100.0 * (r_hat - true_rem) / total,
                "total_err_pct": (None if pr.estimated_total_free_m2 is None
                                  else 100.0 * (pr.estimated_total_free_m2 - total) / total),
                "covered": covered,
                "width_m2": None if lo is None or hi is None else hi - lo,
                "eta_err_s": eta_err, "eta_ratio": eta_ratio,
            })
    by_bin = []
    for lo_b, hi_b in zip(BINS[:-1], BINS[1:]):
        sel = [r for r in out_rows if lo_b <= r["a_t"] < hi_b]
        by_bin.append({"a_t_lo": lo_b, "a_t_hi": min(hi_b, 1.0), **_stats(sel)})
    cal = est.calibration
    emit("remaining", {
        "data": str(args.data), "split": args.split, "model": est.model_name,
        "calibration": None if cal is None else {"method": cal.method, "file": str(cal.path),
                                                 "fit_source": cal.fit.get("source")},
        "rate_window_s": args.rate_window_s,
        "n_runs": len(files), "envs": sorted({r.env for r in rows}),
        "overall": _stats(out_rows),
        "by_a_t": by_bin,
        "wall_s": time.perf_counter() - t0,
        "notes": ["err = estimate - truth; truth R = F (1 - A_t), F the environment's free area",
                  "interval: the calibration's 5 %-95 % quantiles of A_t - Â in the map's bin of Â",
                  "time to completion against T_frontiers - t (explore_lite's end), maps before it"],
    })


if __name__ == "__main__":
    main()
