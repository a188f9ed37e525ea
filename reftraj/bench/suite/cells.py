"""Cells: the units of work of a suite, and the function that runs each kind.

A :class:`Cell` is one point of a suite's grid with one seed (``task=bookshelf-1, method=rl,
plant=acceleration, seed=3``). :func:`run_cell` runs it in a fresh state: it seeds Python's,
NumPy's and torch's global generators from the cell's key and uses one torch thread, and every
random draw of the work itself comes from generators seeded by the cell's ``seed`` (the
planner's, the learner's), so a cell gives the same numbers on any executor, in any order,
alone or beside others; only the timing columns (:data:`TIMING_COLUMNS`) differ.

A cell returns a :class:`CellOutput`: its rows (one per evaluation: flat dicts of numbers,
strings, booleans and None) and its artifacts (file name -> bytes, e.g. a trajectory's
accelerations for the Figure 5 plot), which the run writes into its folder.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import random
import re
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from reftraj.bench.suite.config import SuiteConfig
from reftraj.errors import ConfigError

__all__ = ["TIMING_COLUMNS", "Cell", "CellOutput", "expand", "parse_key", "run_cell"]

#: Columns that measure time on the machine or how the run went (they differ between runs;
#: every other column of a cell's rows is the same for the same key).
TIMING_COLUMNS = frozenset(
    {
        "setup_time",
        "wall_time",
        "steps_per_s",
        "cell_time",
        "ours",
        "reference",
        "ratio",
        "resumed_training",
    }
)


#: Grid key -> the cell parameter it gives (``tasks = [...]`` gives each cell a ``task``).
_PARAM = {
    "tasks": "task",
    "methods": "method",
    "plants": "plant",
    "variants": "variant",
    "cases": "case",
    "caps": "cap",
    "measures": "measure",
}


@dataclass(frozen=True)
class Cell:
    """One unit of work: a grid point with one seed.

    Attributes:
        kind: the suite's kind (which function runs it).
        params: parameter -> value (``task``, ``method``, ``plant``, ``seed``, ...).
        settings: the suite's settings (budgets), the same for every cell of a run.
        work_dir: where the cell's training checkpoints itself (None: nowhere); a cell stopped
            mid-training continues from its checkpoint there when it runs again. Not part of
            the key.
    """

    kind: str
    params: dict[str, Any]
    settings: dict[str, Any] = field(default_factory=dict)
    work_dir: str | None = field(default=None, compare=False)

    @property
    def key(self) -> str:
        """``task=bookshelf-1,method=rl,seed=0``: the parameters sorted, the cell's identity."""
        return ",".join(f"{k}={_text(v)}" for k, v in sorted(self.params.items()))

    @property
    def id(self) -> str:
        """A file-name-safe id of the key: 16 hex digits of its SHA-256."""
        return hashlib.sha256(self.key.encode()).hexdigest()[:16]

    def seed_globals(self) -> None:
        """Seed Python's, NumPy's and torch's global generators from the key."""
        s = int(hashlib.sha256(self.key.encode()).hexdigest()[:8], 16)
        random.seed(s)
        np.random.seed(s)  # noqa: NPY002 - the legacy global generator, for libraries using it
        try:
            import torch
        except ImportError:  # pragma: no cover - torch is a dependency
            return
        torch.manual_seed(s)
        torch.set_num_threads(1)


@dataclass
class CellOutput:
    """What a cell produced: its rows and its artifacts (file name -> bytes)."""

    rows: list[dict[str, Any]]
    artifacts: dict[str, bytes] = field(default_factory=dict)


def _text(v: Any) -> str:
    return json.dumps(v, separators=(",", ":")) if isinstance(v, list | dict) else str(v)


#: a comma that starts the next ``name=`` of a key (a list value's own commas do not)
_KEY_SEP = re.compile(r",(?=[A-Za-z_][A-Za-z0-9_]*=)")


def parse_key(key: str) -> dict[str, str]:
    """A :attr:`Cell.key` back as parameter -> value text.

    ``case=[100,100,10],seed=0`` gives ``{"case": "[100,100,10]", "seed": "0"}``: a list
    value's own commas stay in it.
    """
    return dict(item.split("=", 1) for item in _KEY_SEP.split(key) if "=" in item)


def _applies(kind: str, p: dict[str, Any]) -> bool:
    """Whether a grid point is meaningful (e.g. the unlimited PID only on the velocity plant)."""
    if kind != "methods":
        return True
    from reftraj.bench.methods import OPTIMAL, baselines_for

    m, plant = p["method"], p["plant"]
    if m == OPTIMAL:
        return plant != "velocity"
    if m == "rl":
        return True
    return m in baselines_for(plant)


def _known(suite: SuiteConfig) -> dict[str, list[Any]]:
    """Grid key -> the values it accepts (for this suite's kind)."""
    from reftraj.bench.methods import BASELINES, OPTIMAL
    from reftraj.bench.suite.motions import FRONTIER_METHODS
    from reftraj.bench.suite.perf import MEASURES
    from reftraj.learners.train_config import VARIANTS
    from reftraj.sim import PLANTS
    from reftraj.tasks import available_tasks

    methods = [*BASELINES, OPTIMAL, "rl"]
    return {
        "tasks": list(available_tasks()),
        "methods": ["bound", *FRONTIER_METHODS] if suite.kind == "frontier" else methods,
        "plants": list(PLANTS),
        "variants": list(VARIANTS),
        "measures": sorted(MEASURES),
    }


def _check(suite: SuiteConfig) -> None:
    """Refuse a grid value no cell could run (before anything is written)."""
    from reftraj.bench.suite.learning import parse_case

    known = _known(suite)
    where = f"suite file {suite.source}" + (" ([quick] values)" if suite.quick else "")
    for key, values in suite.grid.items():
        for v in values:
            if key == "cases":
                try:
                    parse_case(v)
                except ConfigError as exc:
                    raise ConfigError(f"{where}: grid.cases: {exc}", input="grid.cases") from exc
            elif key == "caps":
                if isinstance(v, bool) or not isinstance(v, int | float) or not v > 0:
                    raise ConfigError(
                        f"{where}: grid.caps must hold numbers > 0, got {v!r}", input="grid.caps"
                    )
            elif v not in known[key]:
                raise ConfigError(
                    f"{where}: grid.{key} has {v!r}; expected one of {known[key]}",
                    input=f"grid.{key}",
                    value=v,
                )
    for key in ("plant", "task"):
        v = suite.settings.get(key)
        options = known["plants" if key == "plant" else "tasks"]
        if v is not None and v not in options:
            raise ConfigError(
                f"{where}: settings.{key} is {v!r}; expected one of {options}",
                input=f"settings.{key}",
                value=v,
            )


def expand(suite: SuiteConfig) -> list[Cell]:
    """The cells of ``suite``: the product of its grid with its seeds, in file order.

    Raises:
        ConfigError: a grid value no cell could run (an unknown task, method, plant, variant or
            measure, a malformed case or cap), naming the file and the key.
    """
    _check(suite)
    keys = list(suite.grid)
    cells = []
    for values in itertools.product(*(suite.grid[k] for k in keys)):
        p = {_PARAM[k]: v for k, v in zip(keys, values, strict=True)}
        if not _applies(suite.kind, p):
            continue
        for seed in range(suite.seeds):
            cells.append(Cell(suite.kind, {**p, "seed": seed}, dict(suite.settings)))
    return cells


def run_cell(cell: Cell) -> CellOutput:
    """Run one cell in a fresh state (see the module docstring) and return its output.

    Every row gets the cell's parameters and ``cell_time`` (seconds the cell took).
    """
    from reftraj.bench.suite.training import WORK

    cell.seed_globals()
    fn = _kinds().get(cell.kind)
    if fn is None:
        raise ConfigError(f"unknown cell kind {cell.kind!r}", input="kind", value=cell.kind)
    t0 = time.perf_counter()
    token = WORK.set(cell.work_dir)
    try:
        out = fn(cell.params, cell.settings)
    finally:
        WORK.reset(token)
    dt = time.perf_counter() - t0
    out.rows = [{**cell.params, **_flat(r), "cell_time": dt} for r in out.rows]
    return out


def _flat(row: dict[str, Any]) -> dict[str, Any]:
    """A row as CSV-ready values: nested values as JSON text, numpy scalars as Python ones."""
    out: dict[str, Any] = {}
    for k, v in row.items():
        if isinstance(v, np.generic):
            v = v.item()
        if isinstance(v, dict | list | tuple):
            v = json.dumps(v, default=str, separators=(",", ":"))
        out[k] = v
    return out


def _kinds() -> dict[str, Callable[[dict[str, Any], dict[str, Any]], CellOutput]]:
    """Suite kind -> the function that runs its cells (imported when a cell runs)."""
    from reftraj.bench.suite import learning, motions, perf

    return {
        "methods": motions.methods_cell,
        "learning": learning.learning_cell,
        "profiles": motions.profiles_cell,
        "generalization": learning.generalization_cell,
        "frontier": motions.frontier_cell,
        "perf": perf.perf_cell,
    }
