"""The default online stopping criterion of ``demo``, ``replay``, the ROS 2 node and the Python API.

Chosen by a written rule on validation runs only (``benchmarks/bench_criteria.py``; the rule, the
candidates and the data are in docs/evaluation.md, "Choosing the default criterion"): among the
candidates (``cnn`` θ, the hold rule θ × ``hold_s``, ``sprt`` threshold × p0 × decay_growth; since
2026-12-21 also crossed with run-start guards ``min_time_s``), the one that saves the most time with
a mean area missed <= 0.5 % and no run missing more than 3 %. The per-map rule stays available by
name (``cnn``, ``cnn:theta=0.8``), the previous defaults as ``cnn-conservative:theta=0.8:hold_s=30``
and ``sprt:threshold=3:p0=0.5``. Rerun the selection (one command) whenever the shipped
model or its ``calibration.json`` changes, and put its pick here.
"""

from __future__ import annotations

__all__ = ["DEFAULT_ONLINE_CRITERION", "DEFAULT_CRITERION_SELECTION"]

#: ``NAME[:KEY=VALUE...]`` spec of the default online criterion.
DEFAULT_ONLINE_CRITERION = "cnn-conservative:theta=0.5:hold_s=180"

#: Where the pick came from (benchmarks/bench_criteria.py's output, abridged; fractions of T / of the area;
#: benchmarks/results/criteria_real_val_guards_random_start.json in full).
DEFAULT_CRITERION_SELECTION: dict[str, object] = {
    "command": "python benchmarks/bench_criteria.py --data R3/data/reference R3/data/front-180 "
               "RS/data/random-start --model src/mapcomplete/data/model --select-split val --report-split test "
               "--guards 0,60,120,300,600",
    "model": "src/mapcomplete/data/model (the shipped 'small' two-head CNN, side input map-v2) with its "
             "calibration.json (auto -> isotonic, fitted on the real validation maps)",
    "data": "mapcomplete realbench --split val,test: the real-building split of configs/realmaps-split.yaml, "
            "set-ups reference and front-180 (the floors' own starts) and random-start (a start per run drawn "
            "in the reachable free space), online, 2 runs per floor",
    "selection_runs": "val: 25 floors, 140 runs, 10,305 maps; 385 of 430 candidates admissible (86 x run-start "
                      "guards 0, 60, 120, 300, 600 s)",
    "pick_on_selection_runs": {"delta_t_hat": 0.224, "area_missed": 0.0031, "area_missed_max": 0.020},
    "previous_default_on_selection_runs": {"spec": "cnn-conservative:theta=0.8:hold_s=30", "delta_t_hat": 0.205,
                                           "area_missed": 0.0035, "area_missed_max": 0.027},
    "report_runs": "test: 16 floors, 87 runs, 8,576 maps",
    "pick_on_report_runs": {"delta_t_hat": 0.194, "area_missed": 0.0013, "area_missed_max": 0.019},
    "previous_default_on_report_runs": {"delta_t_hat": 0.236, "area_missed": 0.0225, "area_missed_max": 0.921},
}
