"""The main job (reftraj.run.run_task) end to end on a tiny budget: report, trajectories,
verdicts."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from _tiny_run import tiny_run  # tests/_tiny_run.py, beside this file

from reftraj.cli import build_parser
from reftraj.run import run_task
from reftraj.timing.trajectory import Trajectory


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    return tiny_run(tmp_path_factory)  # shared with test_report_html.py


def test_report_leads_with_the_executable_table(report) -> None:  # type: ignore[no-untyped-def]
    out, rep = report
    text = (out / "report.md").read_text()
    exe = text.index("## Executable motions (plant `acceleration`")
    paper = text.index("## The paper's yardstick (velocity plant")
    assert exe < paper
    assert "| time to rest [s] |" in text[exe:paper]
    # the untrained policy cannot be finished: a failed row, never a success
    rl = next(r for r in rep.results if r.method == "rl-full")
    assert not rl.success
    ok = next(r for r in rep.results if r.method == "rrt-ruckig-stop")
    assert ok.success and ok.metrics is not None and ok.metrics.verdict is not None
    rows = json.loads((out / "results.json").read_text())
    assert {r["method"] for r in rows if r.get("yardstick") == "paper"} >= {"rrt-pid-unlimited"}
    exe_rows = [r for r in rows if r.get("yardstick") != "paper"]
    assert all(r["success"] == bool(r.get("verified")) for r in exe_rows)
    assert json.loads((out / "config.json").read_text())["plant"] == "acceleration"


def test_report_measures_against_the_optimum(report) -> None:  # type: ignore[no-untyped-def]
    out, rep = report
    opt = next(r for r in rep.results if r.method == "optimal")
    stop = next(r for r in rep.results if r.method == "rrt-ruckig-stop")
    assert opt.success and opt.metrics is not None and stop.metrics is not None
    assert opt.metrics.time_to_rest is not None and stop.metrics.time_to_rest is not None
    assert opt.metrics.rest_bound <= opt.metrics.time_to_rest <= stop.metrics.time_to_rest
    text = (out / "report.md").read_text()
    ratio = stop.metrics.time_to_rest / opt.metrics.time_to_rest
    assert f"rrt-ruckig-stop {ratio:.2f}x" in text
    assert (out / "trajectories" / "optimal.npz").exists()


def test_no_optimum_on_request(tmp_path: Path) -> None:
    rep = run_task(
        "bookshelf-1",
        tmp_path / "run",
        budget=300,
        progress=False,
        baselines=("rrt-ruckig-stop",),
        paper_table=False,
        optimum=False,
    )
    assert [r.method for r in rep.results] == ["rl-full", "rrt-ruckig-stop"]
    assert "Against the optimum" not in (tmp_path / "run" / "report.md").read_text()


def test_trajectories_and_verdicts_are_written(report) -> None:  # type: ignore[no-untyped-def]
    out, rep = report
    folder = Path(out) / "trajectories"
    for r in rep.results:
        if r.trajectory is None:
            assert not (folder / f"{r.method}.npz").exists()
            continue
        loaded = Trajectory.load(folder / f"{r.method}.npz")
        np.testing.assert_array_equal(loaded.q, r.trajectory.q)
        meta = Trajectory.load_metadata(folder / f"{r.method}.npz")
        assert meta["method"] == r.method and meta["plant"] == "acceleration"
        assert {"commit", "date", "command"} <= set(meta)
        csv = Trajectory.read_csv(folder / f"{r.method}.csv")
        np.testing.assert_array_equal(csv.q, r.trajectory.q)
        verdict = json.loads((folder / f"{r.method}.verdict.json").read_text())
        assert verdict["verdict"]["ok"] == r.success


def test_cli_plant_option() -> None:
    args = build_parser().parse_args(["run", "bookshelf-1", "--plant", "velocity"])
    assert args.plant == "velocity"
    # no --plant: the task file's plant, else the run's default (acceleration, in config.json)
    assert build_parser().parse_args(["run", "bookshelf-1"]).plant is None
    with pytest.raises(SystemExit):
        build_parser().parse_args(["run", "bookshelf-1", "--plant", "torque"])
