"""Choosing a stopping criterion by a written rule: the candidates, the rule, the pick.

The rule (docs/evaluation.md, "Choosing the default criterion"), applied to the candidates'
figures on **validation runs only**:

1. a candidate is *admissible* when its mean area missed at the stop, mean over runs of
   ``1 − A_t̂``, is at most ``max_mean_missed`` (0.5 %) and its worst run misses at most
   ``max_worst_missed`` (3 %);
2. among the admissible candidates, the pick saves the most time (mean ``Δt̂``);
3. ties (within 1e-9) go to the lower mean area missed, then to the earlier candidate in the list
   (the list runs from the simpler rules to the richer ones);
4. if no candidate is admissible, there is no pick (``None``): the rule says to keep the
   current default and widen the candidates or improve the model, not to relax the limits.

The candidate grid, :func:`candidate_specs`, covers the per-map rule ``cnn`` (θ), the hold rule
``cnn-conservative`` (θ × ``hold_s``) and the sequential test ``sprt`` (threshold × p0 ×
decay_growth), each optionally with run-start guards (``min_time_s``: no stop before then) and
an area gate (no stop, or for ``sprt`` no evidence for explored, while the area estimate Â is
below the gate).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from mapcomplete.errors import EvaluationError

__all__ = [
    "MAX_MEAN_MISSED",
    "MAX_WORST_MISSED",
    "candidate_specs",
    "Selection",
    "select_by_rule",
    "family_of",
]

#: The rule's limits: mean area missed over runs and the worst run's, fractions.
MAX_MEAN_MISSED = 0.005
MAX_WORST_MISSED = 0.03

_CNN_THETAS = (0.5, 0.8, 0.9, 0.95, 0.99)
_HOLD_THETAS = (0.5, 0.8, 0.9)
_HOLD_S = (30, 60, 90, 120, 180, 300)
_SPRT_THRESHOLDS = (1, 2, 3, 4, 6, 8, 12)
_SPRT_P0 = (0.5, 0.8, 0.9)
_SPRT_DECAY: tuple[float | None, ...] = (None, 0.01, 0.03)


def _gated(spec: str, gate: float) -> str:
    """``spec`` with the area gate ``gate``: ``cnn`` as the one-map hold rule with ``area_threshold``."""
    family = family_of(spec)
    if family == "cnn":
        return spec.replace("cnn:", "cnn-conservative:", 1) + f":k=1:area_threshold={gate:g}"
    if family == "cnn-conservative":
        return f"{spec}:area_threshold={gate:g}"
    return f"{spec}:min_area={gate:g}"


def candidate_specs(*, guards_s: Sequence[float] = (0.0,), either: Sequence[str] = (),
                    area_gate: float | None = None) -> list[str]:
    """The candidates, simplest first: ``cnn`` θ, then the hold rule, then ``sprt`` (86 specs).

    ``guards_s``: each candidate once per run-start guard ``min_time_s`` (no stop before that
    many seconds; 0 is the candidate itself, written without it), guards in the given order
    within each candidate: ``(0, 120)`` gives 172 specs. ``either``: specs of criteria that do
    not need the model (e.g. ``frontiers``); every candidate is followed by its composites
    ``CANDIDATE|E`` (the first of the two stops), one per spec of ``either``. ``area_gate`` (a
    fraction, e.g. the label's α = 0.7): every spec is followed by its gated twin (``cnn:theta=t``
    as ``cnn-conservative:theta=t:k=1:area_threshold=G``, the hold rule with
    ``area_threshold=G``, ``sprt`` with ``min_area=G``) before the guards are crossed in: twice
    the specs."""
    guards = [float(g) for g in guards_s]
    if not guards or any(not math.isfinite(g) or g < 0.0 for g in guards) or len(set(guards)) != len(guards):
        raise EvaluationError(f"guards_s: expected distinct seconds >= 0, got {list(guards_s)!r}")
    base = [f"cnn:theta={t:g}" for t in _CNN_THETAS]
    base += [f"cnn-conservative:theta={t:g}:hold_s={h:g}" for t in _HOLD_THETAS for h in _HOLD_S]
    for a in _SPRT_THRESHOLDS:
        for p0 in _SPRT_P0:
            for d in _SPRT_DECAY:
                spec = f"sprt:threshold={a:g}:p0={p0:g}"
                base.append(spec if d is None else f"{spec}:decay_growth={d:g}")
    if area_gate is not None:
        if isinstance(area_gate, bool) or not isinstance(area_gate, (int, float)) or not 0.0 < area_gate <= 1.0:
            raise EvaluationError(f"area_gate: expected a fraction in (0, 1], got {area_gate!r}")
        base = [c for spec in base for c in (spec, _gated(spec, float(area_gate)))]
    plain = [spec if g == 0.0 else f"{spec}:min_time_s={g:g}" for spec in base for g in guards]
    extra = [str(e).strip() for e in either]
    if any(not e or "|" in e for e in extra) or len(set(extra)) != len(extra):
        raise EvaluationError(f"either: expected distinct plain criterion specs, got {list(either)!r}")
    return [c for spec in plain for c in [spec] + [f"{spec}|{e}" for e in extra]]


def family_of(spec_or_name: str) -> str:
    """``cnn``, ``cnn-conservative`` or ``sprt`` (the name before the first ':' or '(')."""
    return spec_or_name.split(":")[0].split("(")[0].strip()


@dataclass(frozen=True)
class Selection:
    """The pick (``None`` when no candidate is admissible) and every candidate's verdict."""

    pick: str | None
    admissible: list[str]
    table: list[dict[str, Any]]
    rule: dict[str, Any]

    def to_dict(self) -> dict[str, Any]:
        return {"pick": self.pick, "admissible": self.admissible, "table": self.table, "rule": self.rule}

    @property
    def ranked(self) -> list[str]:
        """The admissible candidates in the rule's order of preference: the pick, then the pick
        among the rest, and so on (most time saved, ties within 1e-9 to the lower mean area missed,
        then the earlier candidate). For a rule with a further check (e.g. the demo's seeds),
        the pick is the first of these that passes it."""
        rest = [r for r in self.table if r["admissible"]]
        out: list[str] = []
        while rest:
            best = max(r["delta_t_hat"] for r in rest)
            tied = [r for r in rest if r["delta_t_hat"] >= best - 1e-9]
            top = min(tied, key=lambda r: (r["area_missed"], r["index"]))
            out.append(top["label"])
            rest.remove(top)
        return out


def select_by_rule(
    figures: Mapping[str, Mapping[str, Any]],
    order: Sequence[str] | None = None,
    *,
    max_mean_missed: float = MAX_MEAN_MISSED,
    max_worst_missed: float = MAX_WORST_MISSED,
) -> Selection:
    """Apply the rule (module docstring) to ``figures[label]`` = ``{"delta_t_hat", "area_missed",
    "area_missed_max", ...}`` (an evaluation's ``stopping.criteria.LABEL.overall``)."""
    labels = list(order) if order is not None else list(figures)
    missing = [k for k in labels if k not in figures]
    if missing:
        raise EvaluationError(f"select_by_rule: no figures for {', '.join(missing)}")
    if not labels:
        raise EvaluationError("select_by_rule: no candidate")
    table = []
    for i, k in enumerate(labels):
        f = figures[k]
        ok = (float(f["area_missed"]) <= max_mean_missed + 1e-12
              and float(f["area_missed_max"]) <= max_worst_missed + 1e-12)
        table.append({"label": k, "index": i, "admissible": ok, "delta_t_hat": float(f["delta_t_hat"]),
                      "area_missed": float(f["area_missed"]), "area_missed_max": float(f["area_missed_max"]),
                      **{x: f[x] for x in ("n_early", "n_never_fired", "n_runs") if x in f}})
    adm = [r for r in table if r["admissible"]]
    pick = None
    if adm:
        best = max(r["delta_t_hat"] for r in adm)
        tied = [r for r in adm if r["delta_t_hat"] >= best - 1e-9]
        pick = min(tied, key=lambda r: (r["area_missed"], r["index"]))["label"]
    rule = {"max_mean_missed": max_mean_missed, "max_worst_missed": max_worst_missed,
            "text": (f"admissible: mean area missed <= {100 * max_mean_missed:g} % and worst run <= "
                     f"{100 * max_worst_missed:g} %; pick: the most time saved (mean delta_t_hat); ties: lower "
                     "mean area missed, then the earlier candidate; none admissible: no pick")}
    return Selection(pick=pick, admissible=[r["label"] for r in adm], table=table, rule=rule)
