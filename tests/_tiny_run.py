"""One tiny ``reftraj run`` (bookshelf-1, 600 env steps) shared by the test files that read a
run folder (test_run.py, test_report_html.py): made once per test process, on first use."""

from __future__ import annotations

from pathlib import Path

import pytest

from reftraj.run import RunReport, run_task

_made: list[tuple[Path, RunReport]] = []


def tiny_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, RunReport]:
    """(the run folder, what run_task returned) of the shared tiny run: budget 600, seed 0,
    baselines Ruckig stop and PID, with the optimum and the paper's table. Treat it as
    read-only: copy the folder to change it."""
    if not _made:
        out = tmp_path_factory.mktemp("run") / "bs1"
        rep = run_task(
            "bookshelf-1",
            out,
            budget=600,
            seed=0,
            progress=False,
            baselines=("rrt-ruckig-stop", "rrt-pid"),
        )
        _made.append((out, rep))
    return _made[0]
