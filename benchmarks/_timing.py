"""Small timing helpers shared by the benchmark scripts."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable


def per_call_us(fn: Callable[[], object], n: int = 20000, repeats: int = 5) -> float:
    """Median over ``repeats`` runs of the mean time of one call of ``fn`` [us]."""
    fn()  # warm up
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        runs.append((time.perf_counter() - t0) / n * 1e6)
    return statistics.median(runs)


def interleaved_us(
    fns: dict[str, Callable[[], object]], n: int = 20000, repeats: int = 7
) -> dict[str, float]:
    """Like :func:`per_call_us` for several functions, interleaving their runs so that a
    change in machine load affects all of them alike. Returns name -> median time [us]."""
    runs: dict[str, list[float]] = {k: [] for k in fns}
    for fn in fns.values():
        fn()
    for _ in range(repeats):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            for _ in range(n):
                fn()
            runs[name].append((time.perf_counter() - t0) / n * 1e6)
    return {k: statistics.median(v) for k, v in runs.items()}
