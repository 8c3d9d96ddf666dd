"""PNG plots of an evaluation (matplotlib, Agg backend; no figure state leaks between calls).

* ``area_error.png`` — err_A against A_t: mean per bin with ±1 standard deviation
  (the reference's figure of the area estimate's error as exploration progresses);
* ``pareto.png`` — time saved Δt̂ against area missed 1 − A_t̂, one point per
  criterion, the Pareto front joined;
* ``confusion.png`` — the classification confusion matrices at each θ;
* ``reliability.png`` — the reliability diagram of p_explored (explored fraction against mean p
  per bin, 15 equal-width bins; raw and, for a calibrated model, calibrated) with the ECE.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mapcomplete._io import atomic_open
from mapcomplete.evaluation.metrics import summarize_stops
from mapcomplete.evaluation.runner import EvaluationResult

__all__ = ["write_plots", "plot_area_error", "plot_pareto", "plot_confusion", "plot_reliability",
           "reliability_figure"]


def _figure(width_in: float, height_in: float):  # type: ignore[no-untyped-def]
    from matplotlib.figure import Figure

    return Figure(figsize=(width_in, height_in), dpi=110, layout="constrained")


def _save(fig, path: Path) -> None:  # type: ignore[no-untyped-def]
    with atomic_open(path, "wb") as fh:
        fig.savefig(fh, format="png")


def plot_area_error(result: EvaluationResult, path: str | os.PathLike[str]) -> Path:
    """err_A (%) against A_t (%): bin means with a ±1 std band; empty bins are skipped."""
    fig = _figure(5.5, 3.6)
    ax = fig.add_subplot()
    bins = [b for b in result.area_bins if b.n_maps > 0 and b.mean is not None and b.std is not None]
    if bins:
        x = np.array([100.0 * (b.lo + b.hi) / 2 for b in bins])
        m = np.array([100.0 * float(b.mean or 0.0) for b in bins])
        s = np.array([100.0 * float(b.std or 0.0) for b in bins])
        ax.fill_between(x, np.maximum(m - s, 0.0), m + s, color="lightblue", alpha=0.7, label="± 1 std")
        ax.errorbar(x, m, yerr=s, fmt="o-", color="tab:blue", capsize=3, label="mean err_A")
        for xi, mi, b in zip(x, m, bins):
            ax.annotate(str(b.n_maps), (xi, mi), textcoords="offset points", xytext=(0, 6), fontsize=7,
                        ha="center", color="0.35")
        ax.legend(loc="upper right", fontsize=8)
    else:
        ax.text(0.5, 0.5, "no area estimates", ha="center", va="center", transform=ax.transAxes)
    ax.set_xlim(0, 100)
    ax.set_ylim(bottom=0)
    ax.set_xlabel("explored area A_t (%)")
    ax.set_ylabel("err_A = |A_t − Â_t| (%)")
    ax.set_title(f"Area estimate error ({result.protocol}; numbers: maps per bin)", fontsize=9)
    ax.grid(alpha=0.3)
    out = Path(path)
    _save(fig, out)
    return out


def plot_pareto(result: EvaluationResult, path: str | os.PathLike[str], *, front: Sequence[str] = ()) -> Path:
    """Time saved (%) against area missed (%), one labelled point per criterion."""
    fig = _figure(6.5, 4.5)
    ax = fig.add_subplot()
    short = {info["label"]: info["short_label"] for info in result.criteria}
    front_short = {short.get(f, f) for f in front}
    pts = []
    for info in result.criteria:
        s = summarize_stops(result.stops[info["label"]])
        pts.append((info["short_label"], 100.0 * s.area_missed, 100.0 * s.delta_t_hat, info["uses_truth"],
                    info["needs_model"]))
    for label, x, y, truth, model in pts:
        marker, color = ("*", "tab:green") if truth else (("o", "tab:red") if model else ("s", "tab:gray"))
        ax.scatter([x], [y], marker=marker, s=90 if truth else 50, color=color, zorder=3,
                   edgecolor="black" if label in front_short else "none")
        ax.annotate(label, (x, y), textcoords="offset points", xytext=(5, 4), fontsize=7)
    on_front = sorted((x, y) for label, x, y, _, _ in pts if label in front_short)
    if len(on_front) > 1:
        ax.plot([p[0] for p in on_front], [p[1] for p in on_front], "--", color="0.5", zorder=2,
                label="Pareto front")
        ax.legend(loc="lower right", fontsize=8)
    ax.set_xlabel("area missed at the stop, mean 1 − A_t̂ (%)")
    ax.set_ylabel("time saved, mean Δt̂ (%)")
    ax.set_title(f"Stopping criteria ({result.protocol}, {result.n_runs} runs): "
                 "red model, grey model-free, green oracle", fontsize=8)
    ax.set_xlim(left=min(-0.5, min((p[1] for p in pts), default=0.0) - 0.5))
    ax.grid(alpha=0.3)
    out = Path(path)
    _save(fig, out)
    return out


def plot_confusion(result: EvaluationResult, path: str | os.PathLike[str]) -> Path:
    """One 2×2 confusion matrix (counts and % of maps) per θ."""
    thetas = list(result.classification)
    fig = _figure(3.0 * max(1, len(thetas)), 3.0)
    axes = fig.subplots(1, max(1, len(thetas)), squeeze=False)[0]
    for ax, th in zip(axes, thetas):
        c = result.classification[th]
        mat = np.array([[c.te, c.fn], [c.fe, c.tn]], float)
        ax.imshow(mat, cmap="Blues", vmin=0, vmax=max(1.0, float(mat.max())))
        for (i, j), v in np.ndenumerate(mat):
            pct = c.pct(int(v))
            ax.text(j, i, f"{int(v)}\n({0.0 if pct is None else pct:.1f}%)", ha="center", va="center", fontsize=8,
                    color="white" if v > mat.max() / 2 else "black")
        ax.set_xticks([0, 1], ["pred. explored", "pred. not-expl."], fontsize=7)
        ax.set_yticks([0, 1], ["explored", "not-explored"], fontsize=7)
        ax.set_title(f"θ = {th:g}", fontsize=9)
    out = Path(path)
    _save(fig, out)
    return out


def reliability_figure(curves: Sequence[tuple[str, Sequence[dict[str, Any]], float | None]], *,
                       title: str = ""):  # type: ignore[no-untyped-def]
    """A reliability diagram: per curve ``(label, bins, ece)`` with bins as in
    :func:`mapcomplete.model.calibration.reliability_bins`; bars of the map counts below."""
    fig = _figure(5.0, 5.4)
    ax, axn = fig.subplots(2, 1, height_ratios=[3, 1], sharex=True)
    ax.plot([0, 1], [0, 1], ls=":", color="0.5", label="perfectly calibrated")
    colours = ["tab:red", "tab:blue", "tab:green", "tab:purple"]
    width = 1.0 / max(1, len(curves[0][1])) if curves else 0.0
    for k, (label, bins, ece) in enumerate(curves):
        pts = [(b["mean_p"], b["frac_explored"]) for b in bins if b["n"]]
        tag = label if ece is None else f"{label} (ECE {100.0 * ece:.1f} %)"
        if pts:
            ax.plot([p[0] for p in pts], [p[1] for p in pts], "o-", color=colours[k % len(colours)], ms=4, label=tag)
        lo = [b["lo"] for b in bins]
        n = [b["n"] for b in bins]
        axn.bar([x + width * (0.25 + 0.5 * k / max(1, len(curves))) for x in lo], n,
                width=width / max(1, len(curves)) * 0.9, color=colours[k % len(colours)], alpha=0.6, align="edge")
    ax.set_xlim(0, 1)
    ax.set_ylim(-0.02, 1.02)
    ax.set_ylabel("fraction labelled explored")
    ax.set_title(title or "Reliability of p_explored", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    axn.set_yscale("symlog")
    axn.set_xlabel("predicted p_explored (bin mean)")
    axn.set_ylabel("# maps")
    axn.grid(alpha=0.3)
    return fig


def plot_reliability(result: EvaluationResult, path: str | os.PathLike[str]) -> Path:
    """The reliability diagram of the evaluation's maps (raw p, and calibrated p when there is one)."""
    cal = result.calibration or {}
    curves: list[tuple[str, Sequence[dict[str, Any]], float | None]] = []
    if cal.get("reliability_raw"):
        curves.append(("raw p_explored", cal["reliability_raw"], cal.get("ece_raw")))
    if cal.get("reliability_calibrated"):
        curves.append(("calibrated", cal["reliability_calibrated"], cal.get("ece_calibrated")))
    fig = reliability_figure(curves, title=f"Reliability of p_explored ({result.protocol}, "
                                           f"{cal.get('n_maps', 0)} maps, {cal.get('n_bins', 15)} bins)")
    out = Path(path)
    _save(fig, out)
    return out


def write_plots(result: EvaluationResult, out_dir: str | os.PathLike[str], *,
                pareto: Sequence[str] = ()) -> dict[str, str]:
    """Write the four plots into ``out_dir``; returns ``{name: file name}``."""
    out = Path(out_dir)
    files = {
        "area_error": plot_area_error(result, out / "area_error.png"),
        "pareto": plot_pareto(result, out / "pareto.png", front=pareto),
        "confusion": plot_confusion(result, out / "confusion.png"),
        "reliability": plot_reliability(result, out / "reliability.png"),
    }
    return {k: v.name for k, v in files.items()}
