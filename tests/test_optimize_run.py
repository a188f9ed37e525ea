"""``reftraj run --plant jerk`` measures every method against the jerk-limited optimum."""

from __future__ import annotations

from pathlib import Path

from reftraj.run import run_task


def test_run_on_the_jerk_plant_reports_the_optimum(tmp_path: Path) -> None:
    rep = run_task(
        "bookshelf-1",
        tmp_path / "run",
        budget=300,
        progress=False,
        baselines=("rrt-ruckig-stop",),
        paper_table=False,
        plant="jerk",
    )
    opt = next(r for r in rep.results if r.method == "optimal")
    stop = next(r for r in rep.results if r.method == "rrt-ruckig-stop")
    assert opt.success and opt.metrics is not None and stop.metrics is not None
    assert opt.metrics.verdict is not None and opt.metrics.verdict.ok
    assert opt.metrics.time_to_rest is not None and stop.metrics.time_to_rest is not None
    assert opt.metrics.time_to_rest <= stop.metrics.time_to_rest
    text = (tmp_path / "run" / "report.md").read_text()
    assert "Against the optimum" in text and "jerk on the jerk plant" in text
