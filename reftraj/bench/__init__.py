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

__all__ = [
    "BASELINES",
    "MethodResult",
    "baseline_controller",
    "baselines_for",
    "evaluate",
    "evaluate_policy_method",
    "paper_table",
    "results_table",
    "run_baseline",
]
