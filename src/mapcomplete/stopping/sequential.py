"""``sprt``: a sequential stopping criterion that adds up the model's evidence over the run.

The per-map rule (``cnn``: stop at the first map with ``p_explored >= θ``) trusts one map; online,
with a map every 30 s, one false-explored call is enough to stop early. ``sprt`` instead keeps a
running log-likelihood ratio (LLR, nats) of *explored* against *not explored* and stops when it
reaches the threshold A — Wald's sequential test, restarted at 0 whenever the evidence for
*not explored* wins (Page's CUSUM, a repeated SPRT, the standard rule for detecting a change:
here the change from not-explored to explored). For each map i, in time order:

* **evidence of one map** ``ℓ_i = logit(p_i) − logit(p0)`` with ``p_i`` the *calibrated*
  ``p_explored`` (``CriterionInput.p_calibrated``; the raw ``p_explored`` when the model has no
  calibration) clipped to ``[1 − p_clip, p_clip]``. For a calibrated posterior, the likelihood
  ratio of a map is its posterior odds over the prior odds; ``p0`` plays the prior: with ``p0``
  at the calibration set's explored rate it is exactly that ratio, a larger ``p0`` asks more of
  each map (a map at ``p0`` is no evidence either way);
* **map-change model: evidence per independent look, not per snapshot.** Consecutive maps of a
  run are nearly the same map, so their errors are not independent; maps ``corr_s`` seconds
  apart are taken as independent looks, closer ones as part of one. Map i is weighted by
  ``w_i = min(t_i − t_{i−1}, corr_s) / corr_s`` (the first map of a run by its time since the
  start, so a map at t = 0 counts nothing): an unchanged map watched for 30 s counts half a look
  at ``corr_s = 60``, not one look per snapshot, and a map after a long gap counts one look, not
  more. The parameters are in seconds, so the same settings mean the same evidence per minute of
  exploration at a 30 s and at a 10 min snapshot period (at 10 min every map is one look);
* **decay when the map grows**: when the known area (free + occupied) grows by a fraction g
  since the previous map, the evidence gathered so far is multiplied by ``exp(−g / decay_growth)``
  (``decay_growth=None``: no decay). Growth means the earlier maps were missing something the
  robot has now found: the explored calls made on them should not carry over in full. Being a
  product over the growth steps, the decay depends on the total growth, not on the period;
* **area gate** (``min_area``, default ``None``: no gate): a map whose area estimate Â is below
  ``min_area`` brings no evidence *for* explored (its ℓ is capped at 0; evidence against still
  counts). The label itself calls a map with less than α = 0.7 of the area known not-explored, so
  a model that says "explored" while its own Â says "two thirds known" contradicts itself; with
  ``min_area=0.7`` such a map cannot push the test toward a stop (a large floor whose first
  looks see one finished-looking hall: docs/criteria-selections.md, "An area gate");
* ``S_i = max(0, S_{i−1} · decay_i + w_i · ℓ_i)``; stop at the first map with ``S_i >= threshold``.

A map the model cannot judge (``judgeable=False``) resets S to 0. With constant evidence the stop
comes ``threshold / ℓ`` looks after the map turned explored: at ``p0 = 0.5``, ``corr_s = 60``,
``threshold = 3`` and maps at p = 0.9 (ℓ = 2.20 per look) every 30 s, the third such map (after
1 min 30 s) stops. The hold rule ``cnn-conservative:theta=θ:hold_s=H`` is the special case of
evidence +1 per second above θ and a reset at any map below θ; ``sprt`` weighs a map by how sure
the (calibrated) model is and forgives one doubtful map in a confident streak.
"""

from __future__ import annotations

import math
from typing import Any

from mapcomplete._validation import check_fraction, check_positive_finite
from mapcomplete.errors import ConfigError, EvaluationError
from mapcomplete.stopping.base import CRITERIA, Criterion, CriterionInput
from mapcomplete.stopping.mapdiff import known_area_m2

__all__ = ["SprtCriterion", "map_evidence"]


def _logit(p: float) -> float:
    return math.log(p) - math.log1p(-p)


def map_evidence(p: float, *, p0: float = 0.5, p_clip: float = 0.99) -> float:
    """``logit(clip(p)) − logit(p0)``: one map's log-likelihood ratio (nats), ``p`` clipped to [1 − p_clip, p_clip]."""
    q = min(max(float(p), 1.0 - p_clip), p_clip)
    return _logit(q) - _logit(p0)


def _open_fraction(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0.0 < float(value) < 1.0:
        raise ConfigError(f"criterion 'sprt': {name}: expected a probability in (0, 1), got {value!r}")
    return float(value)


@CRITERIA.register("sprt")
class SprtCriterion(Criterion):
    """Sequential test on the calibrated ``p_explored`` (module docstring): stop when the LLR reaches ``threshold``.

    ``threshold`` (nats, > 0), ``p0`` (the calibrated p that is no evidence), ``corr_s`` (s: maps
    this far apart are independent looks; closer ones share a look), ``decay_growth`` (fraction of
    known-area growth that divides the gathered evidence by e; ``None`` for no decay),
    ``p_clip`` (largest p believed, so that one map carries at most ``logit(p_clip) − logit(p0)``),
    ``min_area`` (a map with area estimate Â below it brings no evidence for explored; ``None``: no
    gate; needs a model with an area regressor).
    """

    name = "sprt"
    needs_model = True

    def __init__(
        self,
        *,
        threshold: float = 3.0,
        p0: float = 0.5,
        corr_s: float = 60.0,
        decay_growth: float | None = None,
        p_clip: float = 0.99,
        min_area: float | None = None,
        min_time_s: float = 0.0,
    ) -> None:
        self._set_min_time(min_time_s)
        self.threshold = check_positive_finite("criterion 'sprt': threshold", threshold, exc=ConfigError)
        self.p0 = _open_fraction("p0", p0)
        self.corr_s = check_positive_finite("criterion 'sprt': corr_s", corr_s, exc=ConfigError)
        self.decay_growth = (None if decay_growth is None else
                             check_positive_finite("criterion 'sprt': decay_growth", decay_growth, exc=ConfigError))
        self.p_clip = _open_fraction("p_clip", p_clip)
        if self.p_clip <= 0.5 or self.p_clip <= self.p0:
            raise ConfigError(f"criterion 'sprt': p_clip: expected a probability above 0.5 and above p0 "
                              f"({self.p0:g}), got {p_clip!r}")
        self.min_area = (None if min_area is None else
                         check_fraction("criterion 'sprt': min_area", min_area, exc=ConfigError))
        super().__init__()

    @property
    def params(self) -> dict[str, Any]:
        return {"threshold": self.threshold, "p0": self.p0, "corr_s": self.corr_s,
                "decay_growth": self.decay_growth, "p_clip": self.p_clip,
                **({} if self.min_area is None else {"min_area": self.min_area}), **self._guard_params()}

    @property
    def needs_area(self) -> bool:
        return self.min_area is not None

    @property
    def llr(self) -> float:
        """The evidence gathered so far, nats (0 after :meth:`reset`)."""
        return self._llr

    def _reset_state(self) -> None:
        self._llr = 0.0
        self._prev_t: float | None = None
        self._prev_known: float | None = None

    def _step_inputs(self, obs: CriterionInput) -> tuple[float, float]:
        """(weight of this map, decay of the evidence so far); records the map as the previous one."""
        dt = obs.time_s - (0.0 if self._prev_t is None else self._prev_t)
        weight = min(max(dt, 0.0), self.corr_s) / self.corr_s
        known = known_area_m2(obs.grid)
        decay = 1.0
        if self.decay_growth is not None and self._prev_known is not None and self._prev_known > 0.0:
            growth = max(0.0, known - self._prev_known) / self._prev_known
            decay = math.exp(-growth / self.decay_growth)
        self._prev_t = obs.time_s
        self._prev_known = known
        return weight, decay

    def _observe(self, obs: CriterionInput) -> bool:
        assert obs.p_explored is not None  # checked by Criterion.observe (needs_model)
        p = obs.p_calibrated if obs.p_calibrated is not None else obs.p_explored
        weight, decay = self._step_inputs(obs)
        evidence = map_evidence(p, p0=self.p0, p_clip=self.p_clip)
        if self.min_area is not None:
            if obs.area_estimate is None:
                raise EvaluationError(
                    f"criterion 'sprt' with min_area needs the model's area estimate: the input at "
                    f"t={obs.time_s:g} s has none (the model has no area regressor?)")
            if obs.area_estimate < self.min_area:
                evidence = min(evidence, 0.0)
        self._llr = max(0.0, self._llr * decay + weight * evidence)
        return self._llr >= self.threshold - 1e-12

    def _observe_unjudgeable(self, obs: CriterionInput) -> None:
        self._step_inputs(obs)
        self._llr = 0.0
