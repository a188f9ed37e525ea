"""Tests for reftraj.cli: the ``reftraj tasks`` and ``reftraj replay`` commands."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from paper_facts import TIME_BOUNDS

from reftraj.cli import build_parser, main
from reftraj.planning.path import Path as JointPath
from reftraj.run import RUN_FORMAT
from reftraj.tasks import Task, available_tasks
from reftraj.timing.ruckig import time_parameterize

ROOT = Path(__file__).resolve().parent.parent
HAS_MESHCAT = importlib.util.find_spec("meshcat") is not None


def test_tasks_table_has_a_row_per_task(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["tasks"]) == 0
    out, err = capsys.readouterr()
    assert err == ""
    rows = {line.split()[0]: line.split() for line in out.splitlines() if line.strip()}
    assert set(TIME_BOUNDS) <= set(rows)
    assert set(available_tasks()) <= set(rows)
    for name, bound in TIME_BOUNDS.items():
        cells = rows[name]
        assert cells[1] == "melfa_rv4frl"
        assert cells.count("valid") == 2  # start and goal
        assert float(cells[-1]) == pytest.approx(bound, abs=1e-3)
    assert rows["bookshelf-2"][-2] == "collides"
    # the obstacle and self clearances apart, each with its closest pair
    assert "obst[mm]" in out and "self[mm]" in out
    assert "closest: start link1_0 <-> floor, self link1_0 <-> link4_0" in out


def test_tasks_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["tasks", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert [row["name"] for row in data] == list(available_tasks())
    for row in data:
        assert row["start_valid"] is True and row["goal_valid"] is True
        assert row["start_clearance"] > 0 and row["goal_clearance"] > 0
        if row["name"] in TIME_BOUNDS:  # the paper's tasks (FACTS.md); the others have none
            assert row["time_bound"] == pytest.approx(TIME_BOUNDS[row["name"]], abs=1e-3)


def test_tasks_subset(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["tasks", "--json", "bookshelf-3", "open-computer"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert [row["name"] for row in data] == ["bookshelf-3", "open-computer"]


def test_unknown_task_name_fails_with_an_error(capsys: pytest.CaptureFixture[str]) -> None:
    status = main(["tasks", "no-such-task"])
    out, err = capsys.readouterr()
    assert status != 0
    assert "no-such-task" in err
    assert "bookshelf-1" in err  # the valid names are listed
    assert "no-such-task" not in out


def test_unknown_name_among_valid_ones(capsys: pytest.CaptureFixture[str]) -> None:
    status = main(["tasks", "--json", "bookshelf-1", "nope"])
    captured = capsys.readouterr()
    assert status != 0
    assert "nope" in captured.err
    assert [row["name"] for row in json.loads(captured.out)] == ["bookshelf-1"]


def test_no_subcommand_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main([])
    assert exc.value.code != 0
    assert "usage" in capsys.readouterr().err


def test_parser_prog() -> None:
    assert build_parser().prog == "reftraj"


# ----------------------------------------------------------------------------- reftraj replay


def _run_folder(root: Path, task: Task) -> Path:
    """A run folder as `reftraj run` leaves it, as far as the replay reads it: config.json (the
    run format, the task) and one executed motion in trajectories/."""
    run = root / "run"
    (run / "trajectories").mkdir(parents=True)
    (run / "config.json").write_text(json.dumps({"format": RUN_FORMAT, "task": task.name}))
    path = JointPath(np.stack([task.start, task.goal]))
    traj = time_parameterize(path, task.robot.limits, checker=task.checker).trajectory
    traj.save(run / "trajectories" / "rrt-ruckig-blend.npz")
    return run


@pytest.mark.skipif(not HAS_MESHCAT, reason="meshcat (viz extra) is not installed")
def test_replay_writes_the_replay(
    tasks: dict[str, Task], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = _run_folder(tmp_path, tasks["bookshelf-1"])
    assert main(["replay", str(run)]) == 0
    assert capsys.readouterr().out.strip() == f"replay written to {run / 'replay.html'}"
    page = (run / "replay.html").read_text()
    assert "rrt-ruckig-blend" in page and "bookshelf-1" in page
    other = tmp_path / "elsewhere" / "r.html"
    assert main(["replay", str(run), "--out", str(other)]) == 0
    assert other.is_file() and f"{other}" in capsys.readouterr().out


@pytest.mark.skipif(not HAS_MESHCAT, reason="meshcat (viz extra) is not installed")
def test_replay_open_starts_the_browser(tasks: dict[str, Task], tmp_path: Path) -> None:
    """--open hands the file's URL to the user's browser (here $BROWSER: a script that records
    it)."""
    run = _run_folder(tmp_path, tasks["bookshelf-1"])
    seen = tmp_path / "opened.txt"
    browser = tmp_path / "browser"
    browser.write_text(f'#!/bin/sh\necho "$1" > {seen}\n')
    browser.chmod(0o755)
    env = {**os.environ, "BROWSER": str(browser), "PYTHONPATH": str(ROOT)}
    res = subprocess.run(
        [sys.executable, "-m", "reftraj.cli", "replay", str(run), "--open"],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    assert res.returncode == 0, res.stderr
    assert seen.read_text().strip() == (run / "replay.html").resolve().as_uri()


def test_replay_errors_are_one_line(
    tasks: dict[str, Task], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["replay", str(tmp_path / "missing")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "is not a reftraj run folder" in err
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "config.json").write_text('{"task": "bookshelf-1"}')  # not reftraj's
    assert main(["replay", str(tmp_path / "other")]) == 2
    assert "is not a reftraj run folder" in capsys.readouterr().err
    run = _run_folder(tmp_path, tasks["bookshelf-1"])
    (run / "trajectories" / "rrt-ruckig-blend.npz").unlink()
    assert main(["replay", str(run)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "holds no <method>.npz trajectory" in err
    assert not (run / "replay.html").exists()
