"""The default online stopping criterion of ``demo``, ``replay``, the ROS 2 node and the Python API.

Chosen by a written rule on validation runs only (``benchmarks/bench_criteria.py``; the rule, the
candidates and the data are in docs/evaluation.md, "Choosing the default criterion"): among 86
candidates (``cnn`` θ, the hold rule θ × ``hold_s``, ``sprt`` threshold × p0 × decay_growth), the
one that saves the most time with a mean area missed <= 0.5 % and no run missing more than 3 %.
The per-map rule stays available by name (``cnn``, ``cnn:theta=0.8``), the previous default as
``sprt:threshold=3:p0=0.5``. Rerun the selection (one command) whenever the shipped
model or its ``calibration.json`` changes, and put its pick here.
"""

from __future__ import annotations

__all__ = ["DEFAULT_ONLINE_CRITERION", "DEFAULT_CRITERION_SELECTION"]

#: ``NAME[:KEY=VALUE...]`` spec of the default online criterion.
DEFAULT_ONLINE_CRITERION = "cnn-conservative:theta=0.8:hold_s=30"

#: Where the pick came from (benchmarks/bench_criteria.py's output, abridged; fractions of T / of the area;
#: benchmarks/results/criteria_real_val_doors.json in full).
DEFAULT_CRITERION_SELECTION: dict[str, object] = {
    "command": "python benchmarks/bench_criteria.py --data REALBENCH/data/reference REALBENCH/data/coarse-utility "
               "REALBENCH/data/front-180 --model src/mapcomplete/data/model --select-split val --report-split test",
    "model": "src/mapcomplete/data/model (the shipped 'small' two-head CNN, side input map-v2) with its "
             "calibration.json (auto -> isotonic, fitted on the real validation maps)",
    "data": "mapcomplete realbench --split val,test: the real-building split of configs/realmaps-split.yaml, "
            "set-ups reference, coarse-utility and front-180, online, 2 runs per floor",
    "selection_runs": "val: 26 floors of 14 buildings, 142 runs, 11,762 maps; 76 of 86 candidates admissible",
    "pick_on_selection_runs": {"delta_t_hat": 0.251, "area_missed": 0.0027, "area_missed_max": 0.020},
    "previous_default_on_selection_runs": {"spec": "sprt:threshold=3:p0=0.5", "delta_t_hat": 0.239,
                                           "area_missed": 0.0025, "area_missed_max": 0.020},
    "report_runs": "test: 16 floors, 86 runs, 9,655 maps",
    "pick_on_report_runs": {"delta_t_hat": 0.274, "area_missed": 0.034, "area_missed_max": 0.92},
}
