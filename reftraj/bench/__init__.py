"""Benchmarking: every method through one rollout and one set of metrics."""

from reftraj.bench.methods import (
    BASELINES,
    MethodResult,
    baseline_controller,
    evaluate,
    results_table,
    run_baseline,
)

__all__ = [
    "BASELINES",
    "MethodResult",
    "baseline_controller",
    "evaluate",
    "results_table",
    "run_baseline",
]
