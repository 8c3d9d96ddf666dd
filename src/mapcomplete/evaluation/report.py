"""Turn an :class:`~mapcomplete.evaluation.runner.EvaluationResult` into metrics.json and report.md.

``metrics_dict`` is the machine-readable record (keys documented in docs/evaluation.md);
``render_markdown`` lays the same figures out as the reference's tables, with the
reference's published figures beside ours; ``write_report`` writes both, the plots and
``predictions.csv`` atomically into a directory.
"""

from __future__ import annotations

import csv
import io
import math
import os
from pathlib import Path
from typing import Any

from mapcomplete._io import atomic_write_json, atomic_write_text
from mapcomplete._version import __version__
from mapcomplete.evaluation.metrics import pareto_front, summarize_stops, summarize_stops_by_env
from mapcomplete.evaluation.reference import REFERENCE
from mapcomplete.evaluation.runner import EvaluationResult

__all__ = ["METRICS_FORMAT", "CONVENTIONS", "metrics_dict", "render_markdown", "write_report"]

METRICS_FORMAT = "mapcomplete-evaluation/1"

#: How undefined or missing stops are counted; repeated in every report.
CONVENTIONS: dict[str, str] = {
    "never_fired": "a criterion that never fires within a run stops at the run's end: t_hat = T "
                   "(time saved 0) and A_t_hat = A of the run's last snapshot",
    "no_t_bar": "a run without any snapshot labelled explored has t_bar = T",
    "early": "a run is stopped too early when t_hat < t_bar",
    "theta": "a map is predicted explored when p_explored >= theta",
    "empty_map": "a map without any known cell is predicted p_explored = 0, A_hat = 0 (no model call)",
    "means": "per-environment figures are means over the environment's runs (maps for err_A); "
             "'all' is the mean over all runs (maps), as in the reference's tables",
}


def _pct(v: float | None, digits: int = 2) -> str:
    return "n/a" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{100.0 * v:.{digits}f}%"


def _num(v: float | None, digits: int = 3) -> str:
    return "n/a" if v is None else f"{v:.{digits}f}"


def _criterion_summaries(result: EvaluationResult) -> dict[str, dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {}
    for info in result.criteria:
        label = info["label"]
        stops = result.stops[label]
        out[label] = {
            **info,
            "overall": summarize_stops(stops).as_dict(),
            "by_env": {e: s.as_dict() for e, s in summarize_stops_by_env(stops).items()},
            "runs": [s.as_dict() for s in stops],
        }
    return out


def _pareto(crit: dict[str, dict[str, Any]]) -> list[str]:
    labels = list(crit)
    ts = [crit[k]["overall"]["delta_t_hat"] for k in labels]
    am = [crit[k]["overall"]["area_missed"] for k in labels]
    return [labels[i] for i in pareto_front(ts, am)]


def metrics_dict(result: EvaluationResult, *, model: dict[str, Any] | None = None,
                 plots: dict[str, str] | None = None) -> dict[str, Any]:
    """Every figure of ``result`` as plain JSON values (fractions, not %; times in s)."""
    crit = _criterion_summaries(result)
    classification = {}
    for th, c in result.classification.items():
        classification[f"{th:g}"] = {**c.as_dict(), "fe_area_gap": result.fe_area_gap[th]}
    area: dict[str, Any] | None = None
    if result.area_overall is not None:
        area = {
            "overall": result.area_overall.as_dict(),
            "by_env": {e: s.as_dict() for e, s in result.area_by_env.items()},
            "env_mean": sum(s.mean for s in result.area_by_env.values()) / len(result.area_by_env),
            "bins": [b.as_dict() for b in result.area_bins],
        }
    return {
        "format": METRICS_FORMAT,
        "mapcomplete_version": __version__,
        "protocol": result.protocol,
        "source": result.source,
        "model": model or {},
        "counts": {
            "n_envs": len(result.envs),
            "n_runs": result.n_runs,
            "n_maps": len(result.maps),
            "n_predicted": result.n_predicted,
            "envs": result.envs,
        },
        "classification": classification,
        "stopping": {
            "primary": result.primary,
            "order": [info["label"] for info in result.criteria],
            "conventions": CONVENTIONS,
            "criteria": crit,
            "pareto_front": _pareto(crit),
        },
        "area": area,
        "calibration": result.calibration,
        "reference": REFERENCE[result.protocol],
        "notes": list(result.notes),
        "timing_s": dict(result.timing_s),
        "plots": plots or {},
    }


# ------------------------------------------------------------------ markdown
def _table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def _conf_row(tag: str, theta: str, c: dict[str, Any]) -> list[str]:
    def cell(k: str) -> str:
        p = c[f"{k}_pct"]
        return f"{c[k]} ({'n/a' if p is None else f'{p:.2f}'})"

    return [tag, theta, cell("te"), cell("fe"), cell("tn"), cell("fn"),
            _num(c["accuracy"], 2), _num(c["precision"], 2), _num(c["recall"], 2)]


def render_markdown(metrics: dict[str, Any]) -> str:
    """report.md from :func:`metrics_dict`'s output."""
    proto = metrics["protocol"]
    tag = "B" if proto == "batch" else "O"
    ref = metrics["reference"]
    counts = metrics["counts"]
    src = metrics["source"]
    out: list[str] = [f"# mapcomplete evaluation: {proto} protocol", ""]
    model = metrics.get("model") or {}
    out += [
        f"- data: `{src['data']}` (split: {src['split'] or 'all'}; snapshots every "
        f"{'?' if src.get('snapshot_every_s') is None else format(src['snapshot_every_s'], 'g')} s)",
        f"- model: `{model.get('source', 'n/a')}` ({model.get('name', 'n/a')}, backend {model.get('backend', 'n/a')})",
        f"- {counts['n_envs']} environments, {counts['n_runs']} runs, {counts['n_maps']} maps "
        f"(reference: {ref['n_envs']}, {ref['n_runs']}, {ref['n_maps']}); each map predicted once "
        f"({counts['n_predicted']} predictions)",
        f"- mapcomplete {metrics['mapcomplete_version']}",
        "",
    ]

    # Table I
    out += ["## Map classification (Table I layout)", ""]
    rows = [_conf_row(f"{tag} (ours)", th, c) for th, c in metrics["classification"].items()]
    rows += [_conf_row(f"{tag} (reference)", th, {**c, **c["printed"]}) for th, c in ref["classification"].items()]
    out += [_table(["", "θ", "TE (%)", "FE (%)", "TN (%)", "FN (%)", "A", "P", "R"], rows), ""]
    gaps = ", ".join(f"θ={th}: {_pct(c['fe_area_gap'])}" for th, c in metrics["classification"].items())
    ref_gap = f" (reference, batch θ=0.5: {_pct(ref['fe_area_gap'])})" if ref.get("fe_area_gap") else ""
    out += [f"A map wrongly called explored (FE) covers on average less area than the first truly "
            f"explored map of its run by: {gaps}{ref_gap}.", ""]

    # Table II
    stopping = metrics["stopping"]
    crit = stopping["criteria"]
    primary = stopping["primary"]
    area = metrics["area"]
    if primary is not None:
        c = crit[primary]
        out += [f"## Stopping with `{primary}`, per environment (Table II layout)", ""]
        header = ["envs", "# runs", "Δt̂", "Δt̄", "err_t", "1 − A_t̂", "stopped before t̄", "err_A"]
        rows = []
        for env, s in c["by_env"].items():
            e_a = area["by_env"][env]["mean"] if area and env in area["by_env"] else None
            rows.append([env, str(s["n_runs"]), _pct(s["delta_t_hat"]), _pct(s["delta_t_bar"]), _pct(s["err_t"]),
                         _pct(s["area_missed"]), str(s["n_early"]), _pct(e_a)])
        o = c["overall"]
        rows.append(["**all**", str(o["n_runs"]), _pct(o["delta_t_hat"]), _pct(o["delta_t_bar"]), _pct(o["err_t"]),
                     _pct(o["area_missed"]), str(o["n_early"]), _pct(area["overall"]["mean"] if area else None)])
        rs = ref["stopping"]
        ref_err_t = (f"< {_pct(rs['err_t_below'], 0)}" if "err_t_below" in rs else _pct(rs.get("err_t")))
        ref_missed = f"< {_pct(rs['area_missed_below'], 0)}" if "area_missed_below" in rs else "n/a"
        rows.append(["reference all", str(ref["n_runs"]), _pct(rs["delta_t_hat"]), _pct(rs.get("delta_t_bar")),
                     ref_err_t, ref_missed, "n/a", _pct(ref.get("err_A"))])
        out += [_table(header, rows), ""]
        out += ["Δt̂ = |T − t̂|/T (time saved against the baseline end T), Δt̄ = |T − t̄|/T (the ideal), "
                "err_t = |t̄ − t̂|/T, 1 − A_t̂ the area still missing at the stop.", ""]

    # Area estimation
    out += ["## Area estimation", ""]
    if area is None:
        out += ["The model has no area regressor.", ""]
    else:
        rows = [[env, str(s["n_maps"]), _pct(s["mean"]), _pct(s["std"]), _pct(s["median"]), _pct(s["max"])]
                for env, s in area["by_env"].items()]
        o = area["overall"]
        rows.append(["**all**", str(o["n_maps"]), _pct(o["mean"]), _pct(o["std"]), _pct(o["median"]), _pct(o["max"])])
        rows.append(["reference all", str(ref["n_maps"]), _pct(ref.get("err_A")), "n/a", "n/a", "n/a"])
        out += [_table(["envs", "# maps", "err_A mean", "std", "median", "max"], rows), ""]
        brows = [[f"[{b['lo']:.1f}, {b['hi']:.1f}{']' if b['hi'] >= 1.0 else ')'}", str(b["n_maps"]),
                  _pct(b["mean"]), _pct(b["std"])] for b in area["bins"]]
        out += ["err_A against A_t:", "", _table(["A_t", "# maps", "err_A mean", "std"], brows), ""]
        if proto == "online":
            out += ["(The reference reports err_A for the batch protocol only: the online runs hold many "
                    "near-identical late maps.)", ""]

    # Calibration
    cal = metrics.get("calibration")
    if cal:
        out += ["## Calibration of p_explored", ""]
        ece_c = cal.get("ece_calibrated")
        out += [f"ECE ({cal['n_bins']} equal-width bins of p_explored; Σ n_b/N · |explored fraction − mean p|): "
                f"raw {_pct(cal['ece_raw'])}"
                + ("" if ece_c is None else f", calibrated {_pct(ece_c)}")
                + f" over {cal['n_maps']} maps.", ""]
        rows = []
        cal_bins = cal.get("reliability_calibrated") or [None] * len(cal["reliability_raw"])
        for b, bc in zip(cal["reliability_raw"], cal_bins):
            row = [f"[{b['lo']:.3f}, {b['hi']:.3f}{']' if b['hi'] >= 1.0 else ')'}", str(b["n"]),
                   _num(b["mean_p"]), _num(b["frac_explored"])]
            if bc is not None:
                row += [str(bc["n"]), _num(bc["mean_p"]), _num(bc["frac_explored"])]
            rows.append(row)
        header = ["p bin", "# maps (raw)", "mean p", "explored fraction"]
        if cal.get("reliability_calibrated"):
            header += ["# maps (calibrated)", "mean p_cal", "explored fraction"]
        out += [_table(header, rows), ""]

    # Criteria comparison
    out += ["## Every criterion on the same runs", ""]
    header = ["criterion", "uses truth", "# runs", "Δt̂ (time saved)", "err_t", "1 − A_t̂ mean", "1 − A_t̂ max",
              "stopped before t̄", "never fired", "mean t̂ (s)"]
    rows = []
    front = set(stopping["pareto_front"])
    for label in stopping["order"]:
        c = crit[label]
        o = c["overall"]
        name = f"**{label}**" if label in front else label
        rows.append([name, "yes (evaluation only)" if c["uses_truth"] else "no", str(o["n_runs"]),
                     _pct(o["delta_t_hat"]), _pct(o["err_t"]), _pct(o["area_missed"]), _pct(o["area_missed_max"]),
                     str(o["n_early"]), str(o["n_never_fired"]), f"{o['t_hat_s']:.0f}"])
    rows.append(["reference `cnn` θ=0.5", "no", str(ref["n_runs"]), _pct(ref["stopping"]["delta_t_hat"]),
                 "n/a", "n/a", "n/a", "n/a", "n/a", "n/a"])
    out += [_table(header, rows), ""]
    out += [f"Bold: the Pareto front (no other criterion saves more time while missing less area): "
            f"{', '.join(stopping['pareto_front'])}.", ""]

    # Side by side
    out += ["## Reference figures next to ours", ""]
    ours_c = metrics["classification"]
    refc = ref["classification"]
    rows = []
    for th in ("0.5", "0.8"):
        if th in ours_c and th in refc:
            rows.append([f"accuracy, θ={th}", _pct(refc[th]["accuracy"], 1), _pct(ours_c[th]["accuracy"], 1)])
            rows.append([f"FE % of maps, θ={th}", f"{refc[th]['fe_pct']:.2f}%",
                         "n/a" if ours_c[th]["fe_pct"] is None else f"{ours_c[th]['fe_pct']:.2f}%"])
    if primary is not None:
        o = crit[primary]["overall"]
        rs = ref["stopping"]
        rows.append([f"time saved Δt̂ ({primary})", _pct(rs["delta_t_hat"]), _pct(o["delta_t_hat"])])
        if rs.get("delta_t_bar") is not None:
            rows.append(["ideal time saved Δt̄", _pct(rs["delta_t_bar"]), _pct(o["delta_t_bar"])])
        rows.append(["err_t", f"< {_pct(rs['err_t_below'], 0)}" if "err_t_below" in rs else _pct(rs.get("err_t")),
                     _pct(o["err_t"])])
    if area is not None:
        rows.append(["err_A (all maps)", _pct(ref.get("err_A")), _pct(area["overall"]["mean"])])
    out += [_table(["figure", "reference", "ours"], rows), ""]

    # Plots, notes
    plots = metrics.get("plots") or {}
    if plots:
        out += ["## Plots", ""]
        out += [f"![{k}]({v})" for k, v in plots.items()] + [""]
    out += ["## Conventions and notes", ""]
    out += [f"- {v}" for v in CONVENTIONS.values()]
    out += [f"- {n}" for n in metrics["notes"]]
    out.append("")
    return "\n".join(out)


def _predictions_csv(result: EvaluationResult) -> str:
    m = result.maps
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["env", "run", "snapshot", "t_s", "area_fraction", "explored", "p_explored", "area_estimate",
                "p_calibrated"])
    for i in range(len(m)):
        est = "" if m.area_estimate is None else repr(float(m.area_estimate[i]))
        cal = "" if m.p_calibrated is None else repr(float(m.p_calibrated[i]))
        w.writerow([m.env[i], int(m.run[i]), int(m.snapshot[i]), repr(float(m.t_s[i])), repr(float(m.area_fraction[i])),
                    int(m.explored[i]), repr(float(m.p_explored[i])), est, cal])
    return buf.getvalue()


def write_report(result: EvaluationResult, out_dir: str | os.PathLike[str], *,
                 model: dict[str, Any] | None = None, plots: bool = True) -> dict[str, Any]:
    """Write report.md, metrics.json, predictions.csv and the PNG plots into ``out_dir``.

    Returns the metrics dictionary (as written to metrics.json).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    crit = _criterion_summaries(result)
    plot_files: dict[str, str] = {}
    if plots:
        from mapcomplete.evaluation.plots import write_plots

        plot_files = write_plots(result, out, pareto=_pareto(crit))
    metrics = metrics_dict(result, model=model, plots=plot_files)
    atomic_write_json(out / "metrics.json", metrics)
    atomic_write_text(out / "report.md", render_markdown(metrics))
    atomic_write_text(out / "predictions.csv", _predictions_csv(result))
    return metrics
