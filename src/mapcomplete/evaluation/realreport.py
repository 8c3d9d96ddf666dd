"""``report.md`` of the real-building benchmark: :func:`render_realbench_markdown`.

Renders the figures of :func:`mapcomplete.evaluation.realbench.run_real_benchmark` (the dict of
``OUT/results.json``) as Markdown: per-source, per-split and per-set-up tables (classification,
err_A, the stopping figures of ``cnn``, the online setting and the hold rule, the ideal stop,
Â monotonicity, the batch view), the diagnostics of the runs that reach a map labelled explored,
the set-ups, the room-missing / scattered-corners case set and the real map sequences.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from mapcomplete.evaluation.realdata import HOLD_SETTING, ONLINE_SETTING, _unique
from mapcomplete.stopping import parse_criterion_spec

__all__ = ["render_realbench_markdown"]


def _pct(v: Any, digits: int = 1) -> str:
    return "–" if v is None else f"{100.0 * float(v):.{digits}f} %"


def _stop_cell(st: dict[str, Any] | None) -> str:
    st = st or {}
    return f"{_pct(st.get('delta_t_hat'))} / {_pct(st.get('area_missed'), 2)} / {st.get('n_early', '–')}"


def _row(name: str, f: dict[str, Any] | None, labels: Sequence[str]) -> list[str]:
    if not f:
        return [name] + ["–"] * (9 + len(labels))
    c = f["classification"].get("0.5") or {}
    mono = f.get("monotonicity") or {}
    bv = f.get("batch_view") or {}
    bvc = (bv.get("classification") or {}).get("0.5") or {}
    prec = "–" if c.get("precision") is None else f"{c['precision']:.2f}"
    rec = "–" if c.get("recall") is None else f"{c['recall']:.2f}"
    return [
        name, f"{f['n_envs']} / {f['n_runs']} / {f['n_maps']}", _pct(c.get("accuracy")),
        "–" if c.get("fe_pct") is None else f"{c['fe_pct']:.1f} %", f"{prec} / {rec}", _pct(f.get("err_A")),
        *[_stop_cell(f["stopping"].get(lab)) for lab in labels],
        _pct((f["stopping"].get("oracle") or {}).get("delta_t_hat")),
        "–" if mono.get("mean") is None else f"{mono['mean']:.2f}",
        f"{_pct(bvc.get('accuracy'))} / " + ("–" if bvc.get("fe_pct") is None else f"{bvc['fe_pct']:.1f} %"),
    ]


def _diag_row(name: str, f: dict[str, Any] | None) -> str:
    if not f:
        return f"| {name} | – | – | – | – |"
    r = f.get("runs_reaching_explored") or {}
    c = (r.get("classification") or {}).get("0.5") or {}
    cnn = f["stopping"].get("cnn(theta=0.5)") or {}
    fe = "–" if c.get("fe_pct") is None else f"{c['fe_pct']:.1f} %"
    return (f"| {name} | {r.get('n_runs', '–')} of {f['n_runs']} | {_pct(c.get('accuracy'))} / {fe} | "
            f"{cnn.get('n_stop_first_map', '–')} of {cnn.get('n_runs', '–')} | "
            f"{_pct(cnn.get('area_missed_early_mean'))} ({cnn.get('n_early', '–')} runs) |")


def render_realbench_markdown(result: dict[str, Any]) -> str:
    """``report.md`` of the benchmark: per-source and per-set-up tables, the case set, Â monotonicity."""
    cfg = result["config"]
    specs = [s for s in _unique(("cnn", ONLINE_SETTING, HOLD_SETTING)) if s in cfg["criteria"]]
    labels = [parse_criterion_spec(s).label for s in specs]
    head = ["", "envs / runs / maps", "accuracy θ=0.5", "FE", "precision / recall", "err_A",
            *[f"`{s}`: saved / missed / early" for s in specs], "ideal saved",
            "Spearman Â~t", "batch view: acc. / FE"]

    def table(rows: list[list[str]]) -> str:
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        lines += ["| " + " | ".join(r) + " |" for r in rows]
        return "\n".join(lines)

    parts = [
        "# Real-building benchmark",
        "",
        f"Model: `{cfg['model'].get('source')}` ({cfg['model'].get('name')}). Real maps: `{cfg['realmaps']}`, "
        f"splits {cfg['splits']}, {len(cfg['selection']['maps'])} maps; {cfg['selection']['runs_per_env']} run(s) "
        f"per map and set-up, seed {cfg['selection']['seed']}, {cfg['selection']['protocol']} protocol "
        f"(snapshots every {cfg['snapshot_every_s']:g} s, idle snapshots kept); the batch view takes the "
        f"{cfg['batch_view_every_s']:g} s snapshots of the same runs.",
        "",
        "## Per source (all set-ups pooled)",
        "",
        table([_row(g, result["by_group"].get(g), labels) for g in result["groups"]]
              + [_row("**overall**", result["overall"], labels)]),
        "",
        "Diagnostics: runs that reach a map labelled explored (the others end with more than β unseen, "
        "every map not-explored), the classification on those runs only, and how `cnn` θ = 0.5 stops.",
        "",
        "| | runs reaching explored | accuracy / FE on them | `cnn` stops at the first map | area missed by its "
        "early stops |",
        "|---|---|---|---|---|",
        *[_diag_row(g, result["by_group"].get(g)) for g in result["groups"]],
        _diag_row("**overall**", result["overall"]),
        "",
        "## Per split (all set-ups pooled)",
        "",
        table([_row(f"{sp}: {g}", f, labels) for sp, d in result.get("by_split", {}).items()
               for g, f in [*d["by_group"].items(), ("**all**", d["overall"])]]),
        "",
        "## Per set-up (all sources)",
        "",
        table([_row(name, e.get("overall"), labels) for name, e in result["setups"].items()]),
        "",
        "Set-ups:",
        "",
    ]
    for name, e in result["setups"].items():
        s = e["setup"]
        b = e.get("build") or {}
        parts.append(f"* `{name}`: {s['description']} ({s['fov_deg']:g}°, {s['n_beams']} beams, "
                     f"{s['max_range_m']:g} m, {s['resolution_m']:g} m cells, `{s['strategy']}`); "
                     f"{b.get('n_runs', '–')} runs, {b.get('n_discarded', '–')} discarded and re-run, "
                     f"{b.get('n_rejected', '–')} rejected")
    cases = result["cases"]
    parts += ["", "## One whole room missing vs scattered corners (θ = 0.5)", "",
              "| | room missing → not-explored | corners → explored | complete map → explored |", "|---|---|---|---|"]

    def cell(d: dict[str, Any]) -> str:
        return "–" if not d["n"] else f"{_pct(d['fraction'])} ({d['n_right']} of {d['n']})"

    for g, f in list(cases["by_group"].items()) + [("**overall**", cases["overall"])]:
        parts.append(f"| {g} | {cell(f['room_missing_called_not_explored'])} | {cell(f['corners_called_explored'])} "
                     f"| {cell(f['base_called_explored'])} |")
    walls = result.get("config", {}).get("case_options", {}).get("room_walls", "kept")
    parts += ["", f"The blanked room's walls: `{walls}` (`--room-walls`). Skipped: {cases['skipped']}.", "",
              "## Â monotonicity", ""]
    rs = result["monotonicity"]["real_sequences"]
    if rs.get("note"):
        parts.append(rs["note"] + ".")
    for s in rs["sequences"]:
        parts.append(f"* `{s['path']}`: {s.get('n_maps', '–')} maps, Spearman {s.get('spearman', s.get('error'))}")
    if result["notes"]:
        parts += ["", "## Notes", ""] + [f"* {n}" for n in result["notes"]]
    t = result["timing_s"]
    parts += ["", f"Wall time {t['wall_s']:.0f} s (simulation workers' CPU {t['build_worker_cpu_s']:.0f} s).", ""]
    return "\n".join(parts)
