"""``mapcomplete calibrate``: fit the calibration of p_explored (and of Â) on a validation split.

Predicts every map of ``--split`` (default ``val``) of ``--data`` with the raw model, fits
temperature scaling and isotonic regression (``--method auto`` keeps the one with the lower
cross-validated log-loss), the map of Â to A_t (``--area-method``, identity by default) and Â's
error model, and writes ``calibration.json`` beside the model (or ``--out``), where
``CompletenessEstimator.load`` finds it, plus ``calibration_reliability.png`` (the reliability
diagram before and after) beside it. ECE before / after is in the file and in ``--json``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from mapcomplete.cli.common import check_count, parse_split, print_json
from mapcomplete.errors import ConfigError, DatasetError, ModelError

ORDER = 59


def register(sub: Any) -> None:
    p = sub.add_parser(
        "calibrate",
        help="calibrate p_explored (temperature / isotonic) on a data set's validation split",
        description="Predict the maps of a data set split with the model, fit temperature scaling and isotonic "
                    "regression of p_explored, choose one (--method), and write calibration.json beside the model "
                    "(read by every command that loads it) with the ECE before and after, the error quantiles "
                    "of the area estimate, and a reliability diagram PNG.",
    )
    p.add_argument("--model", default=None, metavar="M",
                   help="model directory or file (default: the shipped model)")
    p.add_argument("--data", required=True, metavar="DATA", help="data set directory ('mapcomplete dataset build')")
    p.add_argument("--split", default="val",
                   help="split to fit on (default val; several comma-separated, e.g. train,val of an evaluation "
                        "set no model was trained on)")
    p.add_argument("--method", choices=("temperature", "isotonic", "identity", "auto"), default="auto",
                   help="calibration method (default auto: the lowest cross-validated log-loss of the three; "
                        "identity keeps the raw p, e.g. when the stopping criteria were chosen on it)")
    p.add_argument("--area-method", choices=("identity", "isotonic", "auto"), default="identity",
                   help="map of the area estimate to A_t: identity (default: the raw estimate), isotonic "
                        "regression, or auto (isotonic when it lowers the error cross-validated by environment); "
                        "fitted on other buildings it did not carry to the real test floors (docs/evaluation.md)")
    p.add_argument("--split-file", default=None, metavar="FILE.yaml",
                   help="cross-validate by building: a real-building split file naming each floor's building "
                        "(e.g. configs/realmaps-split.yaml); floors it does not name are groups of their own "
                        "(default: folds by environment, so the floors of one building can fall on both sides)")
    p.add_argument("--out", default=None, metavar="FILE.json",
                   help="where to write the calibration (default: calibration.json beside the model)")
    p.add_argument("--backend", choices=("auto", "onnx", "torch"), default="auto", help="inference backend")
    p.add_argument("--batch-size", type=int, default=32, help="maps per inference batch (default 32)")
    p.add_argument("--no-plot", action="store_true", help="skip the reliability diagram")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(func=run)


def collect_predictions(store: Any, estimator: Any, split: Any, *, batch_size: int = 32) -> dict[str, Any]:
    """Raw predictions and labels of every judgeable map of ``split``: arrays ``p``, ``y``, ``area_true``,
    ``area_estimate`` (or None), ``env``, ``run`` (one per map), and ``n_skipped``."""
    import numpy as np

    files = store.snapshots_by_file(split)
    if not files:
        have = ", ".join(store.splits()) or "(none)"
        raise DatasetError(f"{store.path}: no map in split {split!r} to calibrate on; splits in the data set: {have}"
                           " (calibrate on a validation split the model was not trained on)")
    p: list[float] = []
    y: list[float] = []
    at: list[float] = []
    ah: list[float] = []
    env: list[str] = []
    run: list[str] = []
    has_area = True
    skipped = 0
    for file, snaps in files.items():
        rec = store.run(file)
        grids = []
        keep = []
        for i in snaps:
            g = rec.grid(i)
            if g.known_mask.any():
                grids.append(g)
                keep.append(i)
            else:
                skipped += 1
        if not grids:
            continue
        for i, pr in zip(keep, estimator.predict_many(grids, batch_size=batch_size)):
            if not getattr(pr, "judgeable", True):
                skipped += 1
                continue
            p.append(float(pr.p_explored))
            y.append(1.0 if bool(rec.explored[i]) else 0.0)
            at.append(float(rec.area_fraction[i]))
            if pr.area_fraction is None:
                has_area = False
                ah.append(0.0)
            else:
                ah.append(float(pr.area_fraction))
            env.append(rec.env)
            run.append(f"{rec.env}/{rec.run}")
    return {"p": np.array(p), "y": np.array(y), "area_true": np.array(at),
            "area_estimate": np.array(ah) if has_area else None, "env": env, "run": run, "n_skipped": skipped}


def _hint_buildings(envs: list[str]) -> None:
    """Folds by environment where the environments are real floors sharing buildings (the checkout's
    real-building split names them): say on stderr that ``--split-file`` folds by building."""
    from mapcomplete.envs.realmaps import default_split_file
    from mapcomplete.errors import MapCompleteError
    from mapcomplete.evaluation.realdata import buildings_by_env

    path = default_split_file()
    if not path.is_file():
        return
    try:
        building_of = buildings_by_env(path)
    except MapCompleteError:
        return
    named = [e for e in envs if e in building_of]
    n_buildings = len({building_of[e] for e in named})
    if n_buildings < len(named):
        sys.stderr.write(f"warning: {len(named)} of the {len(envs)} environments are floors of {n_buildings} real "
                         f"buildings ({path.name}); the folds are by environment, so floors of one building fall "
                         f"on both sides: --split-file {path} folds by building\n")


def run(args: argparse.Namespace) -> int:
    from mapcomplete.dataset.store import DatasetStore
    from mapcomplete.model.calibration import (
        calibration_path_for,
        fit_calibration,
        load_calibration,
        model_fingerprint,
        save_calibration,
    )
    from mapcomplete.model.infer import DEFAULT_MODEL_DIR, CompletenessEstimator

    check_count("--batch-size", args.batch_size)
    store = DatasetStore(args.data)
    estimator = CompletenessEstimator.load(args.model, backend=args.backend, calibration=False)
    target = Path(args.out) if args.out else calibration_path_for(args.model or DEFAULT_MODEL_DIR)
    if target.is_dir():
        raise ConfigError(f"--out {target}: is a directory; give the calibration file's path (e.g. {target / 'calibration.json'})")
    split = parse_split(args.split)
    building_of: dict[str, str] | None = None
    if args.split_file:  # read before the maps are predicted: a bad file fails at once
        from mapcomplete.evaluation.realdata import buildings_by_env

        building_of = buildings_by_env(args.split_file)
    data = collect_predictions(store, estimator, split, batch_size=args.batch_size)
    envs = sorted(set(data["env"]))
    groups = data["env"] if len(envs) >= 2 else data["run"]
    folds_by = "environment" if len(envs) >= 2 else "run"
    if building_of is None:
        _hint_buildings(envs)
    elif not any(e in building_of for e in envs):
        raise ConfigError(f"--split-file {args.split_file}: names none of the {len(envs)} environments of "
                          f"{store.path} (e.g. {envs[0]!r}; real floors are named SOURCE-STEM, as realbench "
                          "names them)")
    else:
        groups = [building_of.get(e, e) for e in data["env"]]
        folds_by = "building"
    source = {"data": str(store.path), "split": args.split, "model": estimator.model_name,
              "backend": estimator.backend, "n_envs": len(envs), "n_runs": len(set(data["run"])),
              "n_skipped_maps": data["n_skipped"], "folds_by": folds_by, "n_groups": len(set(groups)),
              "split_file": args.split_file}
    try:
        cal = fit_calibration(data["p"], data["y"], method=args.method, groups=groups,
                              area_true=data["area_true"] if data["area_estimate"] is not None else None,
                              area_estimate=data["area_estimate"], area_method=args.area_method, source=source)
    except ModelError as exc:
        raise ModelError(f"{store.path} (split {args.split!r}): {exc}") from None
    cal.fit["model_sha256"] = model_fingerprint(args.model or DEFAULT_MODEL_DIR)
    target.parent.mkdir(parents=True, exist_ok=True)
    save_calibration(cal, target)
    load_calibration(target)  # what load() will read back
    png = None
    if not args.no_plot:
        from mapcomplete._io import atomic_open
        from mapcomplete.evaluation.plots import reliability_figure

        fit = cal.fit
        fig = reliability_figure(
            [("raw p_explored", fit["reliability_raw"], fit["ece_raw"]),
             (f"{cal.method} (in-sample)", fit["reliability_calibrated"], fit["ece_calibrated_in_sample"])],
            title=f"{args.split} split of {store.path.name}: {fit['n_maps']} maps, {fit['ece_bins']} bins")
        png = target.with_name(target.stem + "_reliability.png")
        with atomic_open(png, "wb") as fh:
            fig.savefig(fh, format="png")
    fit = cal.fit
    summary = {
        "calibration": str(target),
        "reliability_png": None if png is None else str(png),
        "method": cal.method,
        "params": {"n_knots": len(cal.params["x"])} if cal.method == "isotonic" else cal.params,
        "n_maps": fit["n_maps"],
        "n_explored": fit["n_explored"],
        "ece_bins": fit["ece_bins"],
        "ece_raw": fit["ece_raw"],
        "ece_calibrated_in_sample": fit["ece_calibrated_in_sample"],
        "ece_calibrated_cv": fit["ece_calibrated_cv"],
        "log_loss_raw": fit["log_loss_raw"],
        "candidates": fit["candidates"],
        "chosen_because": fit["chosen_because"],
        "area_calibration": fit.get("area_calibration"),
        "area_error": None if cal.area_error is None else cal.area_error.overall,
        "source": source,
    }
    if args.json:
        print_json(summary)
        return 0

    def pct(v: float | None) -> str:
        return "n/a" if v is None else f"{100 * v:.2f}%"

    extra = {"temperature": lambda: f"T = {cal.params['temperature']:.3f}",
             "isotonic": lambda: f"{len(cal.params['x'])} knots",
             "identity": lambda: "the raw p kept"}[cal.method]()
    print(f"{target}: {cal.method} ({extra}; {fit['chosen_because']}) from {fit['n_maps']} maps "
          f"({fit['n_explored']} explored) of split {args.split!r}")
    print(f"  ECE ({fit['ece_bins']} bins): raw {pct(fit['ece_raw'])} -> calibrated {pct(fit['ece_calibrated_in_sample'])} "
          f"in-sample, {pct(fit['ece_calibrated_cv'])} cross-validated")
    area = fit.get("area_calibration")
    if area is not None:
        print(f"  area estimate: {area['method']} ({area['chosen_because']}); mean abs. error raw "
              f"{pct(area['mean_abs_error_raw'])}, isotonic {pct(area['mean_abs_error_isotonic_in_sample'])} in-sample, "
              f"{pct(area['mean_abs_error_isotonic_cv'])} cross-validated")
    if png is not None:
        print(f"  reliability diagram {png}")
    return 0
