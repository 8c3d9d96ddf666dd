"""The default online stopping criterion of ``demo``, ``replay``, the ROS 2 node and the Python API.

Chosen by a written rule on validation runs only (``benchmarks/bench_criteria.py``; the rule, the
candidates and the data are in docs/evaluation.md, "Choosing the default criterion"): among 86
candidates (``cnn`` θ, the hold rule θ × ``hold_s``, ``sprt`` threshold × p0 × decay_growth), the
one that saves the most time with a mean area missed <= 0.5 % and no run missing more than 3 %.
The per-map rule stays available by name (``cnn``, ``cnn:theta=0.8``), the previous default as
``cnn-conservative:theta=0.8:hold_s=30``. Rerun the selection (one command) whenever the shipped
model or its ``calibration.json`` changes, and put its pick here.
"""

from __future__ import annotations

__all__ = ["DEFAULT_ONLINE_CRITERION", "DEFAULT_CRITERION_SELECTION"]

#: ``NAME[:KEY=VALUE...]`` spec of the default online criterion.
DEFAULT_ONLINE_CRITERION = "sprt:threshold=3:p0=0.5"

#: Where the pick came from (benchmarks/bench_criteria.py's output, abridged; fractions of T / of the area).
DEFAULT_CRITERION_SELECTION: dict[str, object] = {
    "command": "python benchmarks/bench_criteria.py --data DATA --select-split train",
    "model": "src/mapcomplete/data/model (the shipped 'small' two-head CNN) with its "
             "calibration.json (auto -> identity, fitted on DATA's train + val splits)",
    "data": "DATA = mapcomplete envs generate --count 10 --seed 161 --size medium; mapcomplete dataset build "
            "--runs-per-env 4 --protocol online --idle-snapshots --seed 16 (10 buildings, 40 runs, 4,495 maps; "
            "no model was trained on it)",
    "selection_runs": "train split: 7 buildings, 28 runs",
    "pick_on_selection_runs": {"delta_t_hat": 0.248, "area_missed": 0.0046, "area_missed_max": 0.025},
    "previous_default_on_selection_runs": {"spec": "cnn-conservative:theta=0.8:hold_s=30", "delta_t_hat": 0.239,
                                           "area_missed": 0.0050, "area_missed_max": 0.036},
    "report_runs": "test split: 1 building, 4 runs",
    "pick_on_report_runs": {"delta_t_hat": 0.265, "area_missed": 0.0058, "area_missed_max": 0.018},
}
