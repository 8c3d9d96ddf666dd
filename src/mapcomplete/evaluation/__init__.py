"""Evaluation: protocols (batch, online), metrics, reports and plots.

``evaluate_dataset(data, predictor, protocol=..., criteria=...)`` predicts every map of
a data set once, lets every stopping criterion observe every run, and returns an
:class:`EvaluationResult`; ``write_report(result, out_dir)`` writes report.md,
metrics.json, predictions.csv and the PNG plots.
"""

from mapcomplete.evaluation.metrics import (
    AreaBin,
    AreaErrorSummary,
    Confusion,
    RunStop,
    StopSummary,
    area_error_bins,
    area_error_by_env,
    area_errors,
    confusion,
    false_explored_area_gap,
    pareto_front,
    run_stop,
    summarize_area_errors,
    summarize_stops,
    summarize_stops_by_env,
)
from mapcomplete.evaluation.reference import REFERENCE
from mapcomplete.evaluation.report import CONVENTIONS, metrics_dict, render_markdown, write_report
from mapcomplete.evaluation.runner import (
    DEFAULT_CRITERIA,
    DEFAULT_THETAS,
    PROTOCOL_SNAPSHOT_EVERY_S,
    PROTOCOLS,
    BatchPredictor,
    EvaluationResult,
    MapTable,
    estimator_predictor,
    evaluate_dataset,
    make_criteria,
    simulate_dataset,
)

__all__ = [
    "AreaBin",
    "AreaErrorSummary",
    "Confusion",
    "RunStop",
    "StopSummary",
    "area_error_bins",
    "area_error_by_env",
    "area_errors",
    "confusion",
    "false_explored_area_gap",
    "pareto_front",
    "run_stop",
    "summarize_area_errors",
    "summarize_stops",
    "summarize_stops_by_env",
    "REFERENCE",
    "CONVENTIONS",
    "metrics_dict",
    "render_markdown",
    "write_report",
    "DEFAULT_CRITERIA",
    "DEFAULT_THETAS",
    "PROTOCOL_SNAPSHOT_EVERY_S",
    "PROTOCOLS",
    "BatchPredictor",
    "EvaluationResult",
    "MapTable",
    "estimator_predictor",
    "evaluate_dataset",
    "make_criteria",
    "simulate_dataset",
]
