"""Choose the default online stopping criterion by the written rule, on validation runs only.

Sweeps the candidates of :func:`mapcomplete.evaluation.selection.candidate_specs` (the per-map
rule ``cnn`` θ, the hold rule ``cnn-conservative`` θ × ``hold_s``, the sequential test ``sprt``
threshold × p0 × decay_growth) on the ``--select-split`` runs (default ``val``) of an online data
set (built with ``--protocol online --idle-snapshots``), picks by the rule of
:func:`~mapcomplete.evaluation.selection.select_by_rule` (the most time saved with a mean area
missed <= 0.5 % and no run over 3 %), then evaluates the pick -- and, for comparison, the best
of each family (with ``--either``, also the best composite) on the selection runs, the current default, the per-map θ = 0.5 rule,
explore_lite's own stop and the oracle -- once on the ``--report-split`` runs (default
``test``). Every map is predicted once per split; the model's ``calibration.json`` (if any)
gives the calibrated p that ``sprt`` uses.

Usage (the whole selection, one command)::

    python benchmarks/bench_criteria.py --data DATA_ONLINE [DATA2 ...] --model MODEL [--select-split val]
        [--report-split test] [--max-mean-missed 0.005] [--max-worst-missed 0.03] [--guards 0,120,300]
        [--area-gate 0.7] [--either frontiers] [--out pick.json]

Prints one JSON object (``pick``: the chosen spec, ``default_line``: the line to put in
``src/mapcomplete/stopping/defaults.py``).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import emit  # noqa: E402
from mapcomplete.evaluation import estimator_predictor, evaluate_dataset  # noqa: E402
from mapcomplete.evaluation.metrics import summarize_stops  # noqa: E402
from mapcomplete.evaluation.selection import (  # noqa: E402
    MAX_MEAN_MISSED,
    MAX_WORST_MISSED,
    candidate_specs,
    family_of,
    select_by_rule,
)
from mapcomplete.model.infer import CompletenessEstimator  # noqa: E402
from mapcomplete.stopping import DEFAULT_ONLINE_CRITERION, parse_criterion_spec  # noqa: E402

REFERENCES = ("cnn", "frontiers", "oracle")


def overall(results: list[Any]) -> dict[str, dict[str, Any]]:
    """Stopping figures per criterion label, runs of every data set pooled."""
    return {label: summarize_stops([s for r in results for s in r.stops[label]]).as_dict()
            for label in results[0].stops}


def evaluate_all(data: list[str], predictor: Any, split: Any, criteria: list[str]) -> list[Any]:
    return [evaluate_dataset(d, predictor, protocol="online", split=split, criteria=criteria) for d in data]


def row(fig: dict[str, Any]) -> dict[str, Any]:
    """The stopping figures a report keeps of one criterion."""
    return {k: fig[k] for k in ("delta_t_hat", "area_missed", "area_missed_max", "n_early", "n_never_fired",
                                "delta_t_bar", "n_runs")}


def split_arg(text: str) -> Any:
    """A ``--*-split`` value: one split name, or several comma-separated (a tuple)."""
    return tuple(text.split(",")) if "," in text else text


def counts(results: list[Any]) -> dict[str, Any]:
    return {"n_runs": sum(r.n_runs for r in results), "n_maps": sum(len(r.maps) for r in results),
            "envs": sorted({e for r in results for e in r.envs})}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", required=True, nargs="+",
                    help="online data set(s) (built with --protocol online --idle-snapshots, or realbench's "
                         "OUT/data/SETUP); the runs of several are pooled")
    ap.add_argument("--model", default=None, help="model directory or file (default: the shipped model)")
    ap.add_argument("--select-split", default="val",
                    help="split the rule is applied on (default val; several: comma-separated, e.g. train,val for "
                         "an evaluation set no model was trained on)")
    ap.add_argument("--report-split", default="test", help="split the pick is reported on once (default test)")
    ap.add_argument("--max-mean-missed", type=float, default=MAX_MEAN_MISSED)
    ap.add_argument("--max-worst-missed", type=float, default=MAX_WORST_MISSED)
    ap.add_argument("--guards", default="0",
                    help="run-start guards min_time_s to cross with every candidate, seconds, comma-separated "
                         "(default 0: none; e.g. 0,60,120,300,600)")
    ap.add_argument("--area-gate", type=float, default=None, metavar="G",
                    help="also every candidate's twin gated by the area estimate (Â >= G, e.g. 0.7: the label's alpha)")
    ap.add_argument("--either", nargs="*", default=[], metavar="SPEC",
                    help="also every candidate's composite 'CANDIDATE|SPEC' (first stop of the two), e.g. frontiers")
    ap.add_argument("--only", nargs="+", default=None, metavar="SPEC",
                    help="no selection: just these criteria's figures on the select and report splits "
                         "(e.g. one criterion in two spellings)")
    ap.add_argument("--out", default=None, help="also write the JSON here")
    args = ap.parse_args()

    t0 = time.perf_counter()
    est = CompletenessEstimator.load(args.model)
    predictor = estimator_predictor(est, batch_size=32)
    if args.only is not None:
        only: dict[str, Any] = {"data": [str(Path(d)) for d in args.data], "model": est.model_name,
                                "command": " ".join(["python", *sys.argv])}
        for split in dict.fromkeys([args.select_split, args.report_split]):
            fig = overall(evaluate_all(args.data, predictor, split_arg(split), list(args.only)))
            only[split] = {s: row(fig[parse_criterion_spec(s).label]) for s in args.only}
        only["wall_s"] = time.perf_counter() - t0
        emit("criteria_only", only, out=args.out)
        return
    guards = [float(g) for g in args.guards.split(",")]
    specs = candidate_specs(guards_s=guards, either=args.either, area_gate=args.area_gate)
    labels = {parse_criterion_spec(s).label: s for s in specs}
    sel_split = split_arg(args.select_split)
    sel_res = evaluate_all(args.data, predictor, sel_split, [*specs, "frontiers", "oracle"])
    sel_fig = overall(sel_res)
    selection = select_by_rule({k: sel_fig[k] for k in labels}, list(labels),
                               max_mean_missed=args.max_mean_missed, max_worst_missed=args.max_worst_missed)
    pick_label = selection.pick
    pick = None if pick_label is None else labels[pick_label]

    # the best of each family on the selection runs, by the same rule within the family
    family_best: dict[str, str | None] = {}
    for fam in ("cnn", "cnn-conservative", "sprt") + (("composite",) if args.either else ()):
        fam_labels = [k for k in labels if ("|" in k if fam == "composite" else "|" not in k and family_of(k) == fam)]
        s = select_by_rule({k: sel_fig[k] for k in fam_labels}, fam_labels,
                           max_mean_missed=args.max_mean_missed, max_worst_missed=args.max_worst_missed)
        family_best[fam] = None if s.pick is None else labels[s.pick]

    report_specs: list[str] = []
    for s in [pick, *family_best.values(), DEFAULT_ONLINE_CRITERION, *REFERENCES]:
        if s is not None and parse_criterion_spec(s).label not in {parse_criterion_spec(x).label for x in report_specs}:
            report_specs.append(s)
    rep_res = evaluate_all(args.data, predictor, args.report_split, report_specs)
    rep_fig = overall(rep_res)

    by_spec_sel = {labels.get(k, k): row(v) for k, v in sel_fig.items()}
    by_spec_rep = {s: row(rep_fig[parse_criterion_spec(s).label]) for s in report_specs}
    cal = est.calibration
    figures = {
        "data": [str(Path(d)) for d in args.data],
        "model": est.model_name,
        "calibration": None if cal is None else {"method": cal.method, "file": str(cal.path),
                                                 "fit_source": cal.fit.get("source")},
        "command": " ".join(["python", *sys.argv]),
        "rule": selection.rule,
        "select_split": args.select_split,
        "guards_s": guards,
        "area_gate": args.area_gate,
        "report_split": args.report_split,
        "n_candidates": len(specs),
        "select_counts": counts(sel_res),
        "report_counts": counts(rep_res),
        "pick": pick,
        "pick_label": pick_label,
        "default_line": None if pick is None else f'DEFAULT_ONLINE_CRITERION = "{pick}"',
        "n_admissible": len(selection.admissible),
        "family_best_on_select": family_best,
        "select": {"pick": None if pick is None else by_spec_sel[pick],
                   "family_best": {f: None if s is None else by_spec_sel[s] for f, s in family_best.items()},
                   "references": {s: by_spec_sel[parse_criterion_spec(s).label] for s in ("frontiers", "oracle")},
                   "candidates": by_spec_sel},
        "report": by_spec_rep,
        "wall_s": time.perf_counter() - t0,
    }
    emit("criteria", figures, out=args.out)


if __name__ == "__main__":
    main()
