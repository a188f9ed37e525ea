"""The PID baseline adapts to the robot and the path (issue #10).

The tuning grid of :func:`reftraj.bench.pid_tuning.tune_pid` used to be fixed (kp 5 to 285 /s,
1000 steps): on a UR5 path that needs more than 3.5 s no trial could finish, and on an arm whose
acceleration limits are low next to its speed every trial asked too much acceleration; both
failures said only that no trial reached the goal "within 1000 steps".
"""

from __future__ import annotations

import numpy as np
import pytest

from reftraj import Path, Robot, Scene, Task
from reftraj.bench.pid_tuning import (
    KP_FACTORS,
    PIDTuneConfig,
    auto_kp_grid,
    auto_max_steps,
    tune_pid,
)
from reftraj.errors import PlanningError
from reftraj.sim import DEFAULT_DT

VEL = "velocity"
#: a small budget: the grid, two pattern-search iterations
SMALL = {"refine_iterations": 2, "random_trials": 0, "max_trials": 80}


@pytest.fixture(scope="module")
def slow_ur5(ur5: Robot) -> Robot:
    """The UR5 with a slow-arm limits set: full speed in 1 s, full acceleration in 0.1 s."""
    acc = ur5.limits.velocity / 1.0
    return ur5.with_limits(ur5.limits.with_values(acceleration=acc, jerk=acc / 0.1))


def free_task(robot: Robot, start: list[float], goal: list[float]) -> tuple[Task, Path]:
    task = Task("free", robot, Scene([]), np.array(start), np.array(goal))
    path = Path([task.start, task.goal])
    assert task.checker.path_free(path)
    return task, path


def test_default_grid_scales_with_the_limits(ur5: Robot, slow_ur5: Robot, melfa: Robot) -> None:
    assert auto_kp_grid(ur5.limits, DEFAULT_DT) == pytest.approx(
        sorted({min(5.0 * f, 1 / DEFAULT_DT) for f in KP_FACTORS} | {140.0, 200.0})
    )  # the defaults: a = v / 0.2 s (session 4's fixed gains are among them)
    assert auto_kp_grid(slow_ur5.limits, DEFAULT_DT) == pytest.approx(
        sorted({*KP_FACTORS, 5.0, 10.0, 20.0})
    )  # and join the scaled ones within their range
    melfa_grid = auto_kp_grid(melfa.limits, DEFAULT_DT)
    assert (
        melfa_grid[0] == pytest.approx(0.25 * 22.5, rel=2e-3) and melfa_grid[-1] == 1 / DEFAULT_DT
    )
    # the budget grows with the path and the settling at the acceleration limit
    short, long = Path(np.zeros((2, 6))), Path([np.zeros(6), np.full(6, 3.0)])
    speeds = PIDTuneConfig().speed_grid
    assert auto_max_steps(short, ur5.limits, speeds, DEFAULT_DT, 0.01) == 1000
    steps = auto_max_steps(long, ur5.limits, speeds, DEFAULT_DT, 0.01)
    assert steps * DEFAULT_DT > 3.0 / 3.15 / 0.4  # the reference at speed 0.4 fits


def test_ur5_long_path_is_tuned(ur5: Robot) -> None:
    # 12 rad on the first joint: 3.8 s at full speed, more than the old 1000-step budget
    task, path = free_task(
        ur5, [-6.0, -1.2, 1.2, -1.57, -1.57, 0.0], [6.0, -1.2, 1.2, -1.57, -1.57, 0.0]
    )
    cfg = PIDTuneConfig(
        max_acceleration_ratio=1.0,
        speed_grid=(1.0,),
        feedforward=(False,),
        refine_iterations=0,
        random_trials=0,
    )
    res = tune_pid(task, path, cfg, plant=VEL)
    assert res.metrics.reached_clean and res.metrics.max_acceleration_ratio <= 1.0 + 1e-9
    assert res.time_to_goal > 1000 * DEFAULT_DT


def test_slow_arm_is_tuned_within_its_acceleration_limits(slow_ur5: Robot) -> None:
    task, path = free_task(
        slow_ur5, [0.0, -1.2, 1.2, -1.57, -1.57, 0.0], [1.0, -1.5, 1.5, -1.2, -1.57, 0.5]
    )
    res = tune_pid(task, path, PIDTuneConfig(max_acceleration_ratio=1.0, **SMALL), plant=VEL)
    assert res.metrics.reached_clean
    assert res.metrics.max_acceleration_ratio <= 1.0 + 1e-9
    assert res.config.kp <= 1.0 + 1e-9  # a gain the old grid (>= 5 / s) did not have


def test_failure_names_the_acceleration_limit(slow_ur5: Robot) -> None:
    task, path = free_task(
        slow_ur5, [0.0, -1.2, 1.2, -1.57, -1.57, 0.0], [1.0, -1.5, 1.5, -1.2, -1.57, 0.5]
    )
    stiff = PIDTuneConfig(
        max_acceleration_ratio=1.0, kp_grid=(5.0, 40.0), speed_grid=(0.4, 1.0), **SMALL
    )
    with pytest.raises(PlanningError) as err:
        tune_pid(task, path, stiff, plant=VEL)
    msg = str(err.value)
    assert "reached the goal but exceeded max_acceleration_ratio=1.0" in msg, msg
    assert "kp=5 speed=0.4 feedforward=False, asked 2 x the acceleration limit" in msg, msg
    assert "within 1000 steps" not in msg


def test_failure_names_the_step_budget(ur5: Robot) -> None:
    task, path = free_task(
        ur5, [-4.7, -1.2, 1.2, -1.57, -1.57, 0.0], [4.7, -1.2, 1.2, -1.57, -1.57, 0.0]
    )
    short = PIDTuneConfig(max_steps=300, kp_grid=(20.0,), speed_grid=(1.0,), **SMALL)
    with pytest.raises(PlanningError, match=r"did not reach the goal radius within max_steps=300 "
                       r"\(the reference alone takes 2.98 s at speed 1\)"):  # fmt: skip
        tune_pid(task, path, short, plant=VEL)
