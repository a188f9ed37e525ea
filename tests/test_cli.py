"""Tests for reftraj.cli: the ``reftraj tasks`` command."""

from __future__ import annotations

import json

import pytest
from paper_facts import TIME_BOUNDS

from reftraj.cli import build_parser, main
from reftraj.tasks import available_tasks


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


def test_tasks_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["tasks", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert [row["name"] for row in data] == list(available_tasks())
    for row in data:
        assert row["start_valid"] is True and row["goal_valid"] is True
        assert row["start_clearance"] > 0 and row["goal_clearance"] > 0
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
