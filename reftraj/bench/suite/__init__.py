"""The benchmark suite: the paper's tables and figures as grids of cells, local or on Ray.

``reftraj bench SUITE`` (or :func:`run_suite`) reads ``benchmarks/suites/SUITE.toml``
(:mod:`.config`), expands its grid of tasks x methods x seeds x plants into cells
(:mod:`.cells`), runs them on a local process pool or a Ray cluster (:mod:`.executors`), writes
each finished cell atomically into ``DIR/SUITE/<timestamp>/`` (:mod:`.runner`) and a
``summary.md`` with PNG plots (:mod:`.reporting`). See docs/benchmarks.md.
"""

from reftraj.bench.suite.cells import TIMING_COLUMNS, Cell, CellOutput, expand, run_cell
from reftraj.bench.suite.config import KINDS, SUITES_DIR, SuiteConfig, find_suite, load_suite
from reftraj.bench.suite.executors import EXECUTORS, run_cells
from reftraj.bench.suite.reporting import stats, write_report
from reftraj.bench.suite.runner import BENCH_FORMAT, SuiteRun, read_rows, run_suite

__all__ = [
    "BENCH_FORMAT",
    "EXECUTORS",
    "KINDS",
    "SUITES_DIR",
    "TIMING_COLUMNS",
    "Cell",
    "CellOutput",
    "SuiteConfig",
    "SuiteRun",
    "expand",
    "find_suite",
    "load_suite",
    "read_rows",
    "run_cell",
    "run_cells",
    "run_suite",
    "stats",
    "write_report",
]
