"""The jerk-limited optimizer: the free-space optimum, around the shelf, on the jerk plant."""

from __future__ import annotations

import numpy as np
import pytest

from reftraj.optimize import optimal_motion, optimize, ruckig_start
from reftraj.planning.path import Path
from reftraj.scene import Scene
from reftraj.tasks.task import Task
from reftraj.timing.ruckig import TimingConfig, time_parameterize
from reftraj.verify import verify


@pytest.fixture(scope="module")
def free_task(bookshelf2: Task) -> Task:
    return Task("free", bookshelf2.robot, Scene(), bookshelf2.start, bookshelf2.goal)


def test_free_space_matches_the_jerk_limited_bound(free_task: Task) -> None:
    """Ruckig's straight line is the jerk-limited rest-to-rest optimum; the optimizer meets it."""
    path = Path(np.stack([free_task.start, free_task.goal]))
    lim = free_task.robot.limits
    line = time_parameterize(path, lim, TimingConfig(mode="stop")).trajectory
    bound = verify(line, free_task, "jerk").time_to_rest
    assert bound is not None
    res = optimize(free_task, line, plant="jerk")
    assert res.verified, res.first_violation
    assert res.time is not None
    assert 0.99 * bound <= res.time <= bound + 1e-9  # within 1 %, never above


def test_goes_around_the_shelf_within_the_jerk_limits(bookshelf2: Task) -> None:
    task = bookshelf2
    init = ruckig_start(task, seed=0)
    res = optimal_motion(task, seeds=(), initial=[init], plant="jerk")
    assert res.trajectory is not None and res.optimized and res.plant == "jerk"
    v = verify(res.trajectory, task, "jerk")
    assert v.ok, v.first_violation
    for kind in ("position", "velocity", "acceleration", "jerk"):
        assert v.ratios[kind] <= 1.0 + 1e-6, kind
    t_init = res.starts[0].initial_time
    assert res.time is not None and t_init is not None
    assert res.time < 0.9 * t_init  # much faster than the Ruckig motion it started from
