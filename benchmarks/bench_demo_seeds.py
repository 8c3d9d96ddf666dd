"""The demo's seeds as a check on stopping criteria: t̂, t̄, T and the area at the stop, per seed.

Each seed of ``mapcomplete demo`` (its building, simulator, model and 30 s maps) is explored once
and recorded (:func:`mapcomplete.demo.record_demo`); every criterion is then replayed on the
records, which gives each the stop it would have had online. A stop is *early* when it comes
before t̄ (the first map labelled explored), or before T on a run with no explored map.

    python benchmarks/bench_demo_seeds.py --criteria "cnn-conservative:theta=0.5:hold_s=180" "cnn:theta=0.8"

With ``--select FILE`` (a ``bench_criteria.py`` output) the validation figures of its candidates
are ranked by the written rule (mapcomplete.evaluation.selection) and the pick is the first
admissible candidate that stops no demo seed early (docs/evaluation.md, the selection with the
demo's target); ``--also FILE ...`` (more ``bench_criteria.py`` outputs, e.g. generated online runs)
asks every candidate to be admissible by the same rule on those files' selection runs as well;
``--explorer-frontiers`` spells every composite's ``frontiers`` member
``frontiers:source=explorer`` (the same stops in simulation, where the explorer's count is always
given).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from _common import emit
from mapcomplete.demo import DemoRecord, demo_stop, record_demo
from mapcomplete.evaluation.selection import candidate_specs, select_by_rule
from mapcomplete.model.infer import CompletenessEstimator
from mapcomplete.stopping import DEFAULT_ONLINE_CRITERION


def explorer_frontiers(spec: str) -> str:
    """``A|frontiers`` → ``A|frontiers:source=explorer`` (members other than a bare ``frontiers`` kept)."""
    parts = [p.strip() for p in spec.split("|")]
    if len(parts) == 1:
        return spec
    return "|".join("frontiers:source=explorer" if p == "frontiers" else p for p in parts)


def seed_figures(rec: DemoRecord, spec: str) -> dict[str, Any]:
    i = demo_stop(rec, spec)
    i_bar = rec.ideal_index
    t = rec.series["t_s"]
    t_hat = None if i is None else t[i]
    t_bar = None if i_bar is None else t[i_bar]
    if t_hat is None:
        early = False
    elif t_bar is None:
        early = t_hat < rec.T_s
    else:
        early = t_hat < t_bar
    return {"seed": rec.seed, "t_hat_s": t_hat, "t_bar_s": t_bar, "T_s": rec.T_s,
            "time_saved": None if t_hat is None else (rec.T_s - t_hat) / rec.T_s,
            "area_at_stop": None if i is None else rec.area_true[i], "early": early}


def selection_figures(path: Path, wanted: list[str]) -> dict[str, Any]:
    """The selection runs' figures of a ``bench_criteria.py`` output, checked to hold every ``wanted`` spec."""
    cands: dict[str, Any] = json.loads(path.read_text())["select"]["candidates"]
    missing = [c for c in wanted if c not in cands]
    if missing:
        raise SystemExit(f"error: {path}: no selection figures for {len(missing)} candidates, e.g. {missing[0]!r}")
    return cands


def figures_of(records: list[DemoRecord], spec: str) -> dict[str, Any]:
    seeds = [seed_figures(r, spec) for r in records]
    saved = [s["time_saved"] or 0.0 for s in seeds]
    return {"n_early": sum(s["early"] for s in seeds), "time_saved_mean": sum(saved) / len(saved),
            "seeds": seeds}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=list(range(10)))
    ap.add_argument("--model", default=None, help="model (default: the shipped one)")
    ap.add_argument("--criteria", nargs="*", default=[], help="criterion specs to report")
    ap.add_argument("--select", type=Path, default=None, help="a bench_criteria.py output: apply the rule + demo check")
    ap.add_argument("--guards", default="0", help="the selection's guards (as given to bench_criteria.py)")
    ap.add_argument("--either", nargs="*", default=[], help="the selection's --either specs")
    ap.add_argument("--area-gate", type=float, default=None, help="the selection's --area-gate")
    ap.add_argument("--also", type=Path, nargs="*", default=[],
                    help="more bench_criteria.py outputs whose selection runs the pick must also pass by the rule")
    ap.add_argument("--explorer-frontiers", action="store_true")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)

    t0 = time.perf_counter()
    estimator = CompletenessEstimator.load(args.model)
    records = [record_demo(seed=s, estimator=estimator) for s in args.seeds]
    record_s = time.perf_counter() - t0
    report: dict[str, Any] = {"seeds": args.seeds, "model": str(estimator.source), "record_wall_s": record_s,
                              "command": " ".join(sys.argv)}
    specs = [DEFAULT_ONLINE_CRITERION, *args.criteria]
    if args.select is not None:
        order = candidate_specs(guards_s=[float(g) for g in args.guards.split(",")], either=args.either,
                                area_gate=args.area_gate)
        cands = selection_figures(args.select, order)
        sel = select_by_rule(cands, order)
        ranked = sel.ranked
        # admissible by the same rule on each further output's selection runs
        also_ok = {str(path): set(select_by_rule(selection_figures(path, ranked), ranked).admissible)
                   for path in args.also}
        checked = []
        pick = None
        for spec in ranked:
            demo_spec = explorer_frontiers(spec) if args.explorer_frontiers else spec
            f = figures_of(records, demo_spec)
            passes_also = {name: spec in ok for name, ok in also_ok.items()}
            checked.append({"candidate": spec, "spec": demo_spec, "val": cands[spec], "demo_n_early": f["n_early"],
                            "demo_time_saved_mean": f["time_saved_mean"], "also_admissible": passes_also})
            if f["n_early"] == 0 and all(passes_also.values()) and pick is None:
                pick = demo_spec
        report["selection"] = {"source": str(args.select), "n_candidates": len(order),
                               "n_admissible": len(ranked), "rule_pick": sel.pick, "pick": pick,
                               "n_admissible_demo_safe": sum(c["demo_n_early"] == 0 for c in checked),
                               "also": [str(p) for p in args.also],
                               "n_admissible_demo_safe_also": sum(c["demo_n_early"] == 0
                                                                  and all(c["also_admissible"].values())
                                                                  for c in checked),
                               "ranked": checked}
        if pick is not None:
            specs.append(pick)
    report["criteria"] = {s: figures_of(records, s) for s in dict.fromkeys(specs)}
    report["wall_s"] = time.perf_counter() - t0
    if args.out is not None:
        args.out.write_text(json.dumps(report, indent=2, sort_keys=True))
    emit("demo_seeds", report)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
