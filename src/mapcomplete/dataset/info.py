"""The data-set card: counts per class and split, the A_t histogram, runs per environment."""

from __future__ import annotations

import math
import os
from collections import Counter
from typing import Any

import numpy as np

from mapcomplete._validation import check_int_at_least
from mapcomplete.dataset.splits import SPLIT_NAMES
from mapcomplete.dataset.store import EXPLORED, NOT_EXPLORED, DatasetStore
from mapcomplete.errors import DatasetError

__all__ = ["dataset_info", "format_info"]


def dataset_info(data_dir: str | os.PathLike[str] | DatasetStore, *, bins: int = 10) -> dict[str, Any]:
    """Figures of a data set directory as a plain JSON-able dict.

    Keys: ``path``, ``protocol``, ``snapshot_every_s``, ``n_snapshots``, ``n_runs``,
    ``n_envs``, ``classes`` ({class: n}), ``splits`` ({split: {"envs", "runs",
    "snapshots", class: n}}), ``area_fraction_histogram`` ({"edges", "counts"} over
    [0, 1] in ``bins`` bins, per class too), ``runs_per_env``, ``discarded_runs``,
    ``rejected_runs``, ``label_rule``, ``T_s`` and ``t_bar_s`` statistics.
    """
    n_bins = check_int_at_least("bins", bins, 1, exc=DatasetError)
    store = data_dir if isinstance(data_dir, DatasetStore) else DatasetStore(data_dir)
    rows = store.rows()
    meta = store.metadata
    params = meta.get("params", {}) if isinstance(meta.get("params"), dict) else {}
    classes = {EXPLORED: 0, NOT_EXPLORED: 0}
    for r in rows:
        classes[r.label] = classes.get(r.label, 0) + 1
    splits: dict[str, dict[str, Any]] = {}
    for s in [*SPLIT_NAMES, *sorted({r.split for r in rows} - set(SPLIT_NAMES))]:
        srows = [r for r in rows if r.split == s]
        splits[s] = {
            "envs": len({r.env for r in srows}),
            "runs": len({(r.env, r.run) for r in srows}),
            "snapshots": len(srows),
            EXPLORED: sum(1 for r in srows if r.explored),
            NOT_EXPLORED: sum(1 for r in srows if not r.explored),
        }
    edges = np.linspace(0.0, 1.0, n_bins + 1)
    a_t = np.array([r.area_fraction for r in rows], np.float64)
    expl = np.array([r.explored for r in rows], np.bool_)

    def hist(values: np.ndarray) -> list[int]:
        return [int(v) for v in np.histogram(values, bins=edges)[0]]

    runs: dict[tuple[str, int], tuple[float, float]] = {}
    for r in rows:
        runs[(r.env, r.run)] = (r.T_s, r.t_bar_s)
    per_env = Counter(env for env, _ in runs)
    t_values = np.array([t for t, _ in runs.values()], np.float64)
    tbar = np.array([tb for _, tb in runs.values() if not math.isnan(tb)], np.float64)
    counts = meta.get("counts", {}) if isinstance(meta.get("counts"), dict) else {}
    return {
        "path": str(store.path),
        "protocol": params.get("protocol"),
        "snapshot_every_s": params.get("snapshot_every_s"),
        "seed": params.get("seed"),
        "n_snapshots": len(rows),
        "n_runs": len(runs),
        "n_envs": len(per_env),
        "classes": classes,
        "splits": splits,
        "area_fraction_histogram": {
            "edges": [float(e) for e in edges],
            "counts": hist(a_t),
            EXPLORED: hist(a_t[expl]),
            NOT_EXPLORED: hist(a_t[~expl]),
        },
        "runs_per_env": dict(sorted(per_env.items())),
        "discarded_runs": int(counts.get("discarded_runs", len(meta.get("discarded_runs", [])))),
        "rejected_runs": int(counts.get("rejected_runs", len(meta.get("rejected_runs", [])))),
        "label_rule": meta.get("label_rule"),
        "T_s": _stats(t_values),
        "t_bar_s": {**_stats(tbar), "runs_never_explored": int(len(runs) - tbar.size)},
        "versions": meta.get("versions"),
    }


def _stats(values: np.ndarray) -> dict[str, float | None]:
    if values.size == 0:
        return {"mean": None, "min": None, "max": None}
    return {"mean": float(values.mean()), "min": float(values.min()), "max": float(values.max())}


def _fmt_s(v: float | None) -> str:
    return "-" if v is None else f"{v / 60.0:.1f} min"


def format_info(info: dict[str, Any]) -> str:
    """The data-set card as text (what ``mapcomplete dataset info`` prints)."""
    lines = [
        f"{info['path']}",
        f"  protocol     {info['protocol']} (snapshot every {info['snapshot_every_s']} s), seed {info['seed']}",
        f"  size         {info['n_snapshots']} snapshots, {info['n_runs']} runs, {info['n_envs']} environments",
        f"  classes      {EXPLORED} {info['classes'][EXPLORED]}, {NOT_EXPLORED} {info['classes'][NOT_EXPLORED]}",
        f"  discarded    {info['discarded_runs']} runs (baseline fired with A_T < 0.98, replaced); "
        f"{info['rejected_runs']} rejected after all attempts",
        f"  T            mean {_fmt_s(info['T_s']['mean'])} [{_fmt_s(info['T_s']['min'])}, {_fmt_s(info['T_s']['max'])}]",
        f"  t_bar        mean {_fmt_s(info['t_bar_s']['mean'])}; "
        f"{info['t_bar_s']['runs_never_explored']} runs never labelled explored",
        "",
        f"  {'split':<8}{'envs':>6}{'runs':>7}{'maps':>8}{EXPLORED:>10}{NOT_EXPLORED:>14}",
    ]
    for s, c in info["splits"].items():
        lines.append(f"  {s:<8}{c['envs']:>6}{c['runs']:>7}{c['snapshots']:>8}{c[EXPLORED]:>10}{c[NOT_EXPLORED]:>14}")
    h = info["area_fraction_histogram"]
    peak = max([1, *h["counts"]])
    lines += ["", "  A_t histogram" + " " * 18 + f"{'all':>7}{EXPLORED:>10}{NOT_EXPLORED:>14}"]
    for i, n in enumerate(h["counts"]):
        lo, hi = h["edges"][i], h["edges"][i + 1]
        bar = "#" * round(20 * n / peak)
        lines.append(f"  [{lo:.1f}, {hi:.1f}{']' if i == len(h['counts']) - 1 else ')'} {bar:<20}"
                     f"{n:>7}{h[EXPLORED][i]:>10}{h[NOT_EXPLORED][i]:>14}")
    lines += ["", "  runs per environment"]
    for env, n in info["runs_per_env"].items():
        lines.append(f"    {env:<30}{n:>5}")
    return "\n".join(lines) + "\n"
