"""Allowed collisions: the optimizer keeps apart exactly the pairs the task's checker checks."""

from __future__ import annotations

import numpy as np
import pytest

from reftraj.errors import CollisionModelError, TaskError
from reftraj.optimize import MinTimeProblem, optimize
from reftraj.planning.path import Path
from reftraj.scene import Box, Obstacle, Pose, Scene
from reftraj.tasks.task import Task
from reftraj.timing.ruckig import TimingConfig, time_parameterize

DT = 0.0035
#: a table whose top (z = 0.13 m) cuts into the base and the first link of the Melfa arm
TABLE = Scene([Obstacle("table", Box((1.0, 1.0, 0.2)), Pose([0.0, 0.0, 0.03]))])


def _pairs_with_table(prob: MinTimeProblem) -> set[str]:
    """Robot geometries the NLP keeps apart from the table."""
    p, s = prob.pairs, prob.spheres
    names = {
        s.geometry_names[s.geometry[b]]
        for b, o in zip(p.scene_ball, p.scene_obstacle, strict=True)
        if prob.primitives[o].name == "scene/table"
    }
    return names


def test_allowed_pairs_are_skipped_and_the_rest_kept(bookshelf2: Task) -> None:
    robot = bookshelf2.robot
    with pytest.raises(CollisionModelError, match="table"):  # the base touches it: refused
        _ = Task("table", robot, TABLE, bookshelf2.start, bookshelf2.goal).checker
    with pytest.raises(TaskError, match="link1_0 <-> table"):  # and so does the first link
        base_only = [("base_link", "table")]
        _ = Task(
            "t", robot, TABLE, bookshelf2.start, bookshelf2.goal, allowed_collisions=base_only
        ).checker
    allowed = [("base_link", "table"), ("link1", "table")]
    task = Task(
        "table", robot, TABLE, bookshelf2.start, bookshelf2.goal, allowed_collisions=allowed
    )
    prob = MinTimeProblem(task)
    kept = _pairs_with_table(prob)
    assert "link1_0" not in kept and "base_link_0" not in kept  # allowed: no constraint
    assert {"link2_0", "link4_0", "tool_0"} <= kept  # the other moving links: kept apart
    path = Path(np.stack([task.start, task.goal]))
    init = time_parameterize(path, robot.limits, TimingConfig(mode="stop")).trajectory
    res = optimize(task, init, problem=prob)  # link1 inside the table is no infeasible start
    assert res.verified, res.first_violation
    assert res.time is not None and res.time <= 1.01 * task.rest_time_bound(DT)
