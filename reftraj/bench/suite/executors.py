"""Executors: where a suite's cells run (a local process pool, or a Ray cluster).

Both take the cells and yield ``(cell, output_or_error)`` as cells finish, in any order; the
run writes each result as it comes. A cell seeds itself from its key
(:meth:`~reftraj.bench.suite.cells.Cell.seed_globals`), so the numbers do not depend on the
executor, the number of workers or the order.
"""

from __future__ import annotations

import os
import traceback
from collections.abc import Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any

from reftraj.bench.suite.cells import Cell, CellOutput, run_cell
from reftraj.errors import ConfigError

__all__ = ["EXECUTORS", "CellFailure", "run_cells"]

#: The executors ``reftraj bench --executor`` accepts.
EXECUTORS = ("local", "ray")


#: Seconds an interrupted local pool waits for its running cells to stop (a training stops at
#: its next episode boundary, with a checkpoint) before it kills the workers still alive.
STOP_GRACE = 60.0

#: Modules the local pool's fork server imports before forking the workers.
_PRELOAD = (
    "reftraj.bench.suite.cells",
    "reftraj.bench.methods",
    "reftraj.learners.train",
    "reftraj.planning.reference",
)


class CellFailure:
    """A cell that raised: its error's type, message and traceback (recorded, retried on resume)."""

    def __init__(self, error: str, trace: str) -> None:
        self.error = error
        self.trace = trace


def _safe(cell: Cell) -> CellOutput | CellFailure:
    """Run ``cell``; an exception becomes a :class:`CellFailure` (the suite goes on)."""
    try:
        return run_cell(cell)
    except KeyboardInterrupt:
        raise
    except Exception as exc:  # recorded with its traceback
        return CellFailure(f"{type(exc).__name__}: {exc}", traceback.format_exc())


def default_workers() -> int:
    """One worker per core available to this process."""
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except AttributeError:  # pragma: no cover - not Linux
        return max(os.cpu_count() or 1, 1)


def run_cells(
    cells: Sequence[Cell],
    executor: str = "local",
    workers: int | None = None,
    address: str | None = None,
) -> Iterator[tuple[Cell, CellOutput | CellFailure]]:
    """Run ``cells`` on ``executor``; yield each with its output as it finishes.

    Args:
        cells: the cells to run.
        executor: ``"local"`` (a process pool; one worker runs the cells in this process) or
            ``"ray"`` (the ``ray`` extra: a local Ray instance, or the cluster at ``address``).
        workers: parallel cells (default: the cores; on Ray, the cluster's CPUs).
        address: the Ray cluster's address (``ray.init(address=...)``; e.g. ``"auto"``).

    Raises:
        ConfigError: an unknown executor, ``workers`` < 1, or Ray asked for but not installed.
    """
    if executor not in EXECUTORS:
        raise ConfigError(
            f"executor must be one of {list(EXECUTORS)}, got {executor!r}",
            input="executor",
            value=executor,
        )
    if workers is not None and workers < 1:
        raise ConfigError(f"workers must be >= 1, got {workers}", input="workers", value=workers)
    if executor == "ray":
        yield from _ray(cells, workers, address)
        return
    n = workers or default_workers()
    if n == 1 or len(cells) <= 1:
        for c in cells:
            yield c, _safe(c)
        return
    import multiprocessing as mp

    # a fork server that imported the heavy modules once (and ran nothing) forks the workers:
    # they start at once, and never inherit threads of a process that trained
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(list(_PRELOAD))
    pool = ProcessPoolExecutor(max_workers=n, mp_context=ctx)
    pending: dict[Future[Any], Cell] = {}
    todo = iter(cells)

    def top_up() -> None:
        # at most one cell per worker handed to the pool: the pool queues what it is given, and
        # a worker that stopped its cell on Ctrl-C would start the next queued one
        while len(pending) < n and (cell := next(todo, None)) is not None:
            pending[pool.submit(_safe, cell)] = cell

    try:
        top_up()
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for f in done:
                yield pending.pop(f), f.result()
            top_up()
    finally:
        if pending:  # stopped early (Ctrl-C reaches the workers too)
            _stop(pool, pending)
        else:
            pool.shutdown(wait=True)


def _stop(pool: ProcessPoolExecutor, running: dict[Future[Any], Cell]) -> None:
    """Stop an interrupted pool, leaving no worker behind.

    No new cell starts; the running ones get :data:`STOP_GRACE` seconds to stop (a Ctrl-C in
    the terminal reaches them too), then the workers left are killed. Cells write their files
    atomically, so a killed cell leaves its last checkpoint intact.
    """
    workers = list(getattr(pool, "_processes", {}).values())  # CPython's own record
    pool.shutdown(wait=False, cancel_futures=True)
    wait(running, timeout=STOP_GRACE)
    for proc in workers:
        if proc.is_alive():
            proc.kill()
            proc.join(timeout=5.0)


def _ray(
    cells: Sequence[Cell], workers: int | None, address: str | None
) -> Iterator[tuple[Cell, CellOutput | CellFailure]]:
    try:
        import ray
    except ImportError as exc:
        raise ConfigError(
            "the ray executor needs the ray package: pip install 'reftraj[ray]' (or use "
            "--executor local)",
            input="executor",
            value="ray",
        ) from exc
    started = not ray.is_initialized()
    if started:
        kw: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
        if address:
            kw["address"] = address
        elif workers:
            kw["num_cpus"] = workers
        # the workers import reftraj from where this process does
        kw["runtime_env"] = {"env_vars": {"PYTHONPATH": os.environ.get("PYTHONPATH", "")}}
        ray.init(**kw)
    pending: dict[Any, Cell] = {}
    try:
        remote = ray.remote(num_cpus=1)(_safe)
        pending.update({remote.remote(c): c for c in cells})
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                yield pending.pop(ref), ray.get(ref)
    finally:
        for ref in pending:  # stopped early (an interruption): cancel the rest
            ray.cancel(ref, force=True)
        if started:
            ray.shutdown()
