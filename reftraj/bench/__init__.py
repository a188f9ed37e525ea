"""Benchmarking: every method through one rollout, one set of metrics and the verifier."""

from reftraj.bench.methods import (
    BASELINES,
    MethodResult,
    baseline_controller,
    baselines_for,
    evaluate,
    evaluate_policy_method,
    paper_table,
    results_table,
    run_baseline,
)
from reftraj.bench.pid_tuning import PIDTuneConfig, TuneResult, tune_pid

__all__ = [
    "BASELINES",
    "MethodResult",
    "PIDTuneConfig",
    "TuneResult",
    "baseline_controller",
    "baselines_for",
    "evaluate",
    "evaluate_policy_method",
    "paper_table",
    "results_table",
    "run_baseline",
    "tune_pid",
]
