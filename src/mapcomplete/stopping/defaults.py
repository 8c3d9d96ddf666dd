"""The default online stopping criterion of ``demo``, ``replay``, the ROS 2 node and the Python API.

Chosen by a written rule on validation runs only (``benchmarks/bench_criteria.py``; the rule, the
candidates and the data are in docs/evaluation.md, "Choosing the default criterion"): among the
candidate criteria, the one that saves the most time with a mean area missed <= 0.5 % and no run
missing more than 3 %. The per-map rule stays available by name (``cnn``, ``cnn:theta=0.8``).
Rerun the selection (one command) whenever the shipped model changes, and put its pick here.
"""

from __future__ import annotations

__all__ = ["DEFAULT_ONLINE_CRITERION", "DEFAULT_CRITERION_SELECTION"]

#: ``NAME[:KEY=VALUE...]`` spec of the default online criterion.
DEFAULT_ONLINE_CRITERION = "cnn-conservative:theta=0.8:hold_s=30"

#: Where the pick came from (benchmarks/bench_criteria.py's output, abridged).
DEFAULT_CRITERION_SELECTION: dict[str, object] = {}
