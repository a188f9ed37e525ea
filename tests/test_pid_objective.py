"""The tuned PID baseline is tuned for what it is judged by: the time to rest at the goal.

Issue 10's scaled gain grid found the fastest gains to the goal radius on BookShelf 1 (0.2625 s)
and those take 0.3325 s to rest with the finisher, against 0.315 s for session 4's tuning: the
search now scores every trial by its entry step plus Ruckig's time to rest from there, and its
default grid also holds session 4's fixed gains within the scaled range.
"""

from __future__ import annotations

import numpy as np
import pytest

from reftraj.bench.methods import run_baseline
from reftraj.bench.pid_tuning import FIXED_KP_GRID, PIDTuneConfig, auto_kp_grid, tune_pid
from reftraj.errors import ConfigError
from reftraj.planning.reference import plan_reference
from reftraj.sim import DEFAULT_DT
from reftraj.tasks import make_task


@pytest.fixture(scope="module")
def bs1():
    task = make_task("bookshelf-1")
    return task, plan_reference(task, np.random.default_rng(0)).path


def test_bookshelf1_pid_to_rest_is_back_to_0315(bs1) -> None:
    task, path = bs1
    r = run_baseline("rrt-pid", task, path)
    assert r.success and r.metrics is not None
    assert r.metrics.time_to_rest <= 0.315 + 1e-9  # session 4's figure; 0.3325 with issue 10's
    est = r.details["finisher"]["entry_time_to_rest"]
    assert est == pytest.approx(0.315, abs=1e-9)  # the finisher switches at the entry here


def test_the_goal_objective_is_the_fastest_to_the_goal_radius(bs1) -> None:
    task, path = bs1
    goal = tune_pid(task, path, PIDTuneConfig(max_acceleration_ratio=1.0, objective="goal"))
    rest = tune_pid(task, path, PIDTuneConfig(max_acceleration_ratio=1.0))
    assert goal.rest_estimate is None and rest.rest_estimate is not None
    assert goal.time_to_goal < rest.time_to_goal < rest.rest_estimate
    with pytest.raises(ConfigError, match="objective must be one of"):
        PIDTuneConfig(objective="fast")


def test_the_default_grid_holds_the_fixed_gains_in_its_range(bs1) -> None:
    task, _ = bs1
    grid = auto_kp_grid(task.robot.limits, DEFAULT_DT)
    assert set(FIXED_KP_GRID) - set(grid) == {5.0}  # below 0.25 x 22.5 / s
    assert min(grid) == pytest.approx(0.25 * 22.5, rel=2e-3) and max(grid) == 1 / DEFAULT_DT
