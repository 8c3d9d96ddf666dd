"""The reference paper's published figures, to put next to ours (Tables I and II, text).

Fractions, not percentages. ``None`` where the paper gives no figure.
"""

from __future__ import annotations

from typing import Any

__all__ = ["REFERENCE"]

#: Table I rows: (TE, FE, TN, FN, accuracy, precision, recall) per protocol and theta.
_TABLE_I: dict[str, dict[float, tuple[int, int, int, int, float, float, float]]] = {
    "batch": {
        0.5: (1472, 53, 1324, 160, 0.92, 0.97, 0.91),
        0.8: (1376, 21, 1352, 260, 0.91, 0.99, 0.84),
    },
    "online": {
        0.5: (970, 48, 1116, 121, 0.93, 0.95, 0.89),
        0.8: (926, 28, 1136, 165, 0.91, 0.97, 0.85),
    },
}


def _classification(protocol: str) -> dict[str, dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {}
    for theta, (te, fe, tn, fn, acc, prec, rec) in _TABLE_I[protocol].items():
        n = te + fe + tn + fn
        out[f"{theta:g}"] = {
            "te": te, "fe": fe, "tn": tn, "fn": fn, "n_maps": n,
            "te_pct": 100.0 * te / n, "fe_pct": 100.0 * fe / n,
            "tn_pct": 100.0 * tn / n, "fn_pct": 100.0 * fn / n,
            # computed from the counts (the text's 92.9 % is (TE + TN) / n) ...
            "accuracy": (te + tn) / n, "precision": te / (te + fe), "recall": te / (te + fn),
            # ... and as printed (rounded) in Table I
            "printed": {"accuracy": acc, "precision": prec, "recall": rec},
        }
    return out


#: Everything the paper reports that our report can be compared with.
REFERENCE: dict[str, dict[str, Any]] = {
    "batch": {
        "n_envs": 15,
        "n_runs": 613,
        "n_maps": 3009,
        "snapshot_every_s": 600.0,
        "classification": _classification("batch"),
        # text: accuracy 92.9 % and FE 1.76 % at theta 0.5
        "stopping": {"delta_t_hat": 0.3162, "delta_t_bar": 0.3346, "err_t_below": 0.02},
        "err_A": 0.0468,
        "fe_area_gap": 0.0251,
    },
    "online": {
        "n_envs": 10,
        "n_runs": 50,
        "n_maps": 2255,
        "snapshot_every_s": 30.0,
        "classification": _classification("online"),
        # Table II right: 37.37 % (text: "about 40 %"), err_t = 0, area missed < 1 %
        "stopping": {"delta_t_hat": 0.3737, "err_t": 0.0, "area_missed_below": 0.01,
                     "theta_0.8": {"delta_t": 0.35, "err_t": 0.0192}},
        "err_A": None,
        "fe_area_gap": None,
    },
}
