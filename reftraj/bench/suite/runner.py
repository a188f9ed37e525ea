"""A suite's run: its folder, its cells run on an executor, resumable after any stop.

``run_suite("table1", out="bench")`` writes ``bench/table1/<UTC timestamp>/``:

* ``run.json``: the header: format, the suite's resolved configuration (grid, seeds,
  settings, quick or not), the command, the commit (and whether the tree had local changes),
  the machine, the start date, the number of cells;
* ``cells/<id>.json``: one file per finished cell (its key, parameters, rows, date and the
  commit that ran it: a resumed run may span commits), written atomically when the cell ends:
  the marker that the cell is done;
* ``artifacts/<id>-<name>``: files a cell produced (Figure 5's trajectories), written before its
  cell file;
* ``failed/<id>.json``: a cell that raised (error and traceback); it is run again on resume;
* ``work/<id>/``: the checkpoints of a cell's training while it runs (removed when the cell
  is done): a cell stopped mid-training continues from there (not on a remote Ray cluster,
  whose nodes do not share this disk);
* ``cells.csv``: every finished cell's rows, one line per cell and evaluation, rewritten
  atomically after each cell (so a kill never leaves half a line);
* ``summary.md`` and the plots (``*.png``), written at the end (:mod:`.reporting`).

Resuming. A run skips the cells whose file is in its folder. By default (neither ``resume``
nor ``new``) ``run_suite`` continues the newest folder of the suite under ``out`` that is not
finished and has the same configuration; otherwise it starts a new folder. ``resume=PATH``
continues that folder (refused, naming the differing keys, when its configuration differs);
``new`` always starts a new folder. The executor and the number of workers may differ on
resume: they do not change the numbers.

A slice of the grid. ``only={"task": ["ur5-*"], "seed": ["1", "2"]}`` (``--only
task=ur5-* --only seed=1,2``) runs just the cells whose parameters match (shell-style patterns
on each value's text; a cell must match every key given), in the same folder as the whole run:
the configuration is unchanged, so a later call without ``only`` continues with the rest.
"""

from __future__ import annotations

import csv
import datetime as _dt
import fnmatch
import io
import json
import os
import platform
import shlex
import shutil
import subprocess
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from reftraj._diff import describe_differences, differences
from reftraj._io import atomic_write_bytes, atomic_write_text, json_dumps, remove_orphan_temporaries
from reftraj.bench.suite.cells import Cell, CellOutput, _text, expand
from reftraj.bench.suite.config import SuiteConfig, load_suite
from reftraj.bench.suite.executors import CellFailure, run_cells
from reftraj.errors import ConfigError

__all__ = [
    "BENCH_FORMAT",
    "SuiteRun",
    "parse_only",
    "read_rows",
    "run_order",
    "run_suite",
    "select_cells",
    "trains",
]

#: ``run.json``'s ``format``: what marks a folder as a suite run.
BENCH_FORMAT = "reftraj-bench"


@dataclass
class SuiteRun:
    """What :func:`run_suite` did.

    Attributes:
        folder: the run folder.
        suite: the configuration it ran.
        total: cells of the suite.
        skipped: cells already finished (resumed).
        ran: cells run by this call that finished.
        failed: keys of the cells that raised (with their error).
        resumed: whether an existing folder was continued.
        left_out: unfinished cells outside ``only``'s slice (not run by this call).
    """

    folder: Path
    suite: SuiteConfig
    total: int
    skipped: int = 0
    ran: int = 0
    failed: dict[str, str] = field(default_factory=dict)
    resumed: bool = False
    left_out: int = 0

    @property
    def complete(self) -> bool:
        """Whether every cell of the suite is finished."""
        return self.skipped + self.ran == self.total


def _git(*args: str) -> str | None:
    root = Path(__file__).resolve().parents[3]
    try:
        r = subprocess.run(
            ["git", "-C", str(root), *args], capture_output=True, text=True, timeout=10
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return r.stdout.strip() if r.returncode == 0 else None


def _machine() -> dict[str, Any]:
    from reftraj.bench.suite.executors import default_workers

    return {
        "node": platform.node(),
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cores": default_workers(),
        "python": sys.version.split()[0],
    }


def _now() -> _dt.datetime:
    return _dt.datetime.now(_dt.timezone.utc)


def _is_run(folder: Path) -> dict[str, Any] | None:
    try:
        head = json.loads((folder / "run.json").read_text())
    except (OSError, ValueError):
        return None
    return head if isinstance(head, dict) and head.get("format") == BENCH_FORMAT else None


def _done_ids(folder: Path) -> set[str]:
    return {p.stem for p in (folder / "cells").glob("*.json")}


def _pick_folder(
    suite: SuiteConfig, out: Path, resume: str | Path | None, new: bool, n_cells: int
) -> tuple[Path, bool]:
    config = suite.to_dict()
    if resume is not None:
        folder = Path(resume)
        head = _is_run(folder)
        if head is None:
            raise ConfigError(
                f"--resume {folder}: not a suite run folder (no run.json written by reftraj bench)",
                input="resume",
                value=str(folder),
            )
        diff = differences(head.get("config", {}), config)
        if diff:
            raise ConfigError(
                f"--resume {folder}: its suite configuration differs from this one: "
                f"{describe_differences(head.get('config', {}), config, diff)}",
                input="resume",
                value=str(folder),
            )
        return folder, True
    root = out / suite.name
    if not new and root.is_dir():
        for folder in sorted((p for p in root.iterdir() if p.is_dir()), reverse=True):
            head = _is_run(folder)
            if head is None or differences(head.get("config", {}), config):
                continue
            if len(_done_ids(folder)) < n_cells:
                return folder, True
            break  # the newest run of this configuration is finished: start another
    stamp = _now().strftime("%Y%m%dT%H%M%SZ")
    folder = root / stamp
    k = 1
    while folder.exists():
        folder = root / f"{stamp}-{k}"
        k += 1
    return folder, False


def parse_only(items: Sequence[str]) -> dict[str, list[str]]:
    """``["task=ur5-*,panda-*", "seed=1"]`` -> ``{"task": ["ur5-*", "panda-*"], "seed": ["1"]}``.

    Raises:
        ConfigError: an item that is not ``KEY=PATTERN[,PATTERN...]``.
    """
    only: dict[str, list[str]] = {}
    for item in items:
        key, sep, values = item.partition("=")
        patterns = [v.strip() for v in values.split(",") if v.strip()]
        if not sep or not key.strip() or not patterns:
            raise ConfigError(
                f"--only {item!r}: expected KEY=PATTERN[,PATTERN...], e.g. task=ur5-*,panda-*",
                input="only",
                value=item,
            )
        only.setdefault(key.strip(), []).extend(patterns)
    return only


def select_cells(cells: Sequence[Cell], only: Mapping[str, Sequence[str]]) -> list[Cell]:
    """The cells whose parameters match every key of ``only`` (see the module docstring).

    Raises:
        ConfigError: a key no cell has, or a pattern that matches none of the key's values
            (naming the values there are), so a typo never runs an empty or wrong slice.
    """
    for key, patterns in only.items():
        values = sorted({_text(c.params[key]) for c in cells if key in c.params})
        if not values:
            keys = sorted({k for c in cells for k in c.params})
            raise ConfigError(
                f"--only {key}=...: no cell of this suite has the parameter {key!r}; "
                f"expected one of {keys}",
                input="only",
                value=key,
            )
        for pat in patterns:
            if not fnmatch.filter(values, pat):
                raise ConfigError(
                    f"--only {key}={pat}: matches none of the suite's values {values}",
                    input="only",
                    value=pat,
                )
    return [
        c
        for c in cells
        if all(
            key in c.params and any(fnmatch.fnmatchcase(_text(c.params[key]), p) for p in pats)
            for key, pats in only.items()
        )
    ]


def _command(command: str | None) -> str:
    return command or " ".join(shlex.quote(a) for a in sys.argv)


def _part(command: str | None) -> dict[str, Any]:
    """One part of a run: the call that started it or one that continued it.

    ``run.json``'s ``parts`` lists them, so a run continued by another command (``--only``
    slices, other workers) names every command that ran its cells.
    """
    return {
        "command": _command(command),
        "commit": _git("rev-parse", "HEAD"),
        "local_changes": bool(_git("status", "--porcelain", "--untracked-files=no")),
        "date": _now().isoformat(timespec="seconds"),
    }


def _update_expansion(
    folder: Path, head: dict[str, Any], cells: list[Cell], part: dict[str, Any]
) -> None:
    """Bring a resumed run's ``head`` (``run.json``) up to this code's expansion of its grid.

    The code that expands a grid can change between the parts of a run (a method that now
    applies to another plant, a grid point dropped): ``head``'s ``cells`` and ``keys`` then
    become this expansion's, with an entry in its ``expansions`` (the date and commit of
    ``part``, cells added and removed); the file of a finished cell that is no longer in the
    grid moves to ``superseded/`` (its line in ``superseded/README.txt`` says why), so that the
    counts and tables hold the suite's cells only. The caller writes ``head``.
    """
    ids = [c.id for c in cells]
    if head.get("cells") == ids:
        return
    old, new = set(head.get("cells", [])), set(ids)
    removed = sorted(old - new)
    date, commit = part["date"], part["commit"]
    moved = []
    for cid in removed:
        src = folder / "cells" / f"{cid}.json"
        if src.exists():
            (folder / "superseded").mkdir(exist_ok=True)
            os.replace(src, folder / "superseded" / f"{cid}.json")
            moved.append(cid)
    if moved:
        with open(folder / "superseded" / "README.txt", "a") as f:
            for cid in moved:
                f.write(f"{cid}.json: no longer in the suite's grid as expanded at {commit} "
                        f"({date}); moved here by reftraj bench on resume\n")  # fmt: skip
    head.setdefault("expansions", []).append(
        {"date": date, "commit": commit, "added": len(new - old), "removed": len(removed)}
    )
    head["cells"], head["keys"] = ids, [c.key for c in cells]


def trains(cell: Cell) -> bool:
    """Whether ``cell`` trains a policy (minutes to hours), not only computes motions (seconds)."""
    return cell.kind in ("learning", "generalization") or cell.params.get("method") == "rl"


def run_order(cells: list[Cell]) -> list[Cell]:
    """The order in which a run starts its cells: cheap first, then training, both by seed.

    The cells that compute motions come first, then the training cells; each group seed by
    seed (seed 0 of every task and method, then seed 1, ...), in the suite's order within a
    seed. A run stopped part way so holds whole seeds of every row rather than every seed of
    the first rows; the cell files, ``cells.csv`` and the tables keep the suite's order.
    """
    index = {c.id: i for i, c in enumerate(cells)}
    return sorted(cells, key=lambda c: (trains(c), int(c.params.get("seed", 0)), index[c.id]))


def read_rows(folder: str | Path) -> list[dict[str, Any]]:
    """Every finished cell's rows of the run folder, in the suite's cell order."""
    folder = Path(folder)
    rows: list[dict[str, Any]] = []
    order = _order(folder)
    files = sorted((folder / "cells").glob("*.json"), key=lambda p: order.get(p.stem, 1 << 30))
    for p in files:
        data = json.loads(p.read_text())
        rows.extend({"cell": data["id"], **r} for r in data["rows"])
    return rows


def _order(folder: Path) -> dict[str, int]:
    head = _is_run(folder) or {}
    return {cid: i for i, cid in enumerate(head.get("cells", []))}


def _csv(rows: list[dict[str, Any]]) -> str:
    cols: dict[str, None] = {}
    for r in rows:
        cols.update(dict.fromkeys(r))
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(cols), lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: "" if r.get(k) is None else r.get(k) for k in cols})
    return buf.getvalue()


def run_suite(
    name: str | Path,
    *,
    quick: bool = False,
    seeds: int | None = None,
    executor: str = "local",
    workers: int | None = None,
    address: str | None = None,
    out: str | Path = "bench",
    resume: str | Path | None = None,
    new: bool = False,
    command: str | None = None,
    only: Mapping[str, Sequence[str]] | None = None,
    report: bool = True,
    on_cell: Callable[[Cell, CellOutput | CellFailure, int, int], None] | None = None,
) -> SuiteRun:
    """Run (or continue) a suite; see the module docstring for the folder and resuming.

    Args:
        name: a shipped suite (``table1``, ...) or a suite file's path.
        quick: the suite's ``[quick]`` values.
        seeds: replace the suite's number of seeds.
        executor: ``"local"`` or ``"ray"`` (:func:`~reftraj.bench.suite.executors.run_cells`).
        workers: parallel cells (default: the cores).
        address: the Ray cluster's address.
        out: the folder that holds every suite's runs (``out/<suite>/<timestamp>``).
        resume: continue this run folder.
        new: start a new folder even if an unfinished run of the same configuration exists.
        command: the command line to record (default: this process's).
        only: run just this slice of the grid (:func:`select_cells`); the rest stays to do.
        report: write ``summary.md`` and the plots at the end.
        on_cell: called after each cell with (cell, output, cells done, total).

    Raises:
        ConfigError: a bad suite file, executor, ``only`` or resume folder (nothing is
            written).
    """
    suite = load_suite(name, quick=quick, seeds=seeds)
    cells = expand(suite)
    chosen = {c.id for c in select_cells(cells, only)} if only else None
    folder, resumed = _pick_folder(suite, Path(out), resume, new, len(cells))
    part = _part(command)  # this call: its command, code and date
    head = _is_run(folder) if resumed else None
    if head is not None:
        remove_orphan_temporaries(folder)
        for sub in ("cells", "artifacts", "failed"):
            if (folder / sub).is_dir():
                remove_orphan_temporaries(folder / sub)
        _update_expansion(folder, head, cells, part)
        head.setdefault("parts", []).append(part)
    else:
        head = {
            "format": BENCH_FORMAT,
            "suite": suite.name,
            "description": suite.description,
            "config": suite.to_dict(),
            "source": suite.source,
            "command": part["command"],
            "commit": part["commit"],
            "local_changes": part["local_changes"],
            "machine": _machine(),
            "date": part["date"],
            "executor": executor,
            "cells": [c.id for c in cells],
            "keys": [c.key for c in cells],
            "parts": [part],
        }
    atomic_write_text(folder / "run.json", json_dumps(head, indent=2))
    done = _done_ids(folder)
    # the code that runs this part (a resumed run may span commits: each cell names its own)
    commit = part["commit"]
    # a training cell checkpoints itself in work/<id>/ (where the executor shares this disk)
    shared = executor == "local" or address is None
    todo = run_order(
        [
            replace(c, work_dir=str(folder / "work" / c.id) if shared else None)
            for c in cells
            if c.id not in done and (chosen is None or c.id in chosen)
        ]
    )
    left_out = 0
    if chosen is not None:
        keep = done | chosen
        left_out = sum(c.id not in keep for c in cells)
    result = SuiteRun(
        folder,
        suite,
        len(cells),
        skipped=len(cells) - len(todo) - left_out,
        resumed=resumed,
        left_out=left_out,
    )
    for cell, output in run_cells(todo, executor, workers, address):
        if isinstance(output, CellFailure):
            result.failed[cell.key] = output.error
            atomic_write_text(
                folder / "failed" / f"{cell.id}.json",
                json_dumps({"id": cell.id, "key": cell.key, "params": cell.params,
                            "error": output.error, "trace": output.trace,
                            "date": _now().isoformat(timespec="seconds")}, indent=2),
            )  # fmt: skip
        else:
            names = []
            for art, data in output.artifacts.items():
                atomic_write_bytes(folder / "artifacts" / f"{cell.id}-{art}", data)
                names.append(f"{cell.id}-{art}")
            record = {
                "id": cell.id,
                "key": cell.key,
                "params": cell.params,
                "rows": output.rows,
                "artifacts": names,
                "date": _now().isoformat(timespec="seconds"),
                "commit": commit,
            }
            atomic_write_text(folder / "cells" / f"{cell.id}.json", json_dumps(record, indent=1))
            failed = folder / "failed" / f"{cell.id}.json"
            if failed.exists():
                os.unlink(failed)
            result.ran += 1
            shutil.rmtree(folder / "work" / cell.id, ignore_errors=True)
            atomic_write_text(folder / "cells.csv", _csv(read_rows(folder)))
        if on_cell is not None:
            on_cell(cell, output, result.skipped + result.ran, result.total)
    if not (folder / "cells.csv").exists():
        atomic_write_text(folder / "cells.csv", _csv(read_rows(folder)))
    if report:
        from reftraj.bench.suite.reporting import write_report

        write_report(folder)
    return result
