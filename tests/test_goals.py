"""Tests of reftraj.tasks.goals: goal perturbation on BookShelf task 2 (paper Table II).

Every sampled goal is checked independently of the sampler: joint limits, collision with the
task's checker, TCP within 1 mm of its target (Pinocchio FK), target inside the rectangle, tool
rotation kept within 1e-3 rad.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from reftraj.errors import ConfigError
from reftraj.ik import IKConfig, IKSolver
from reftraj.robot import Robot
from reftraj.tasks import Task
from reftraj.tasks.goals import GoalRegion, GoalSample, GoalSet, sample_goals

MM = 1e-3


@pytest.fixture(scope="module")
def task(bookshelf2):
    return bookshelf2  # the session's BookShelf task 2 (conftest), read-only here


@pytest.fixture(scope="module")
def goal_pose(task):
    m = task.robot.frame_pose(task.goal)
    return np.array(m.translation), np.array(m.rotation)


@pytest.fixture(scope="module")
def goals_100(task):
    return sample_goals(task, 10, np.random.default_rng(0), GoalRegion(100, 100))


def test_default_region():
    r = GoalRegion()
    assert (r.width_mm, r.height_mm) == (100, 100)
    assert r.center is None
    np.testing.assert_array_equal(r.unit_axes, [[1, 0, 0], [0, 1, 0]])


def test_bookshelf2_100x100x10(task, goal_pose, goals_100):
    gs = goals_100
    assert isinstance(gs, GoalSet) and len(gs) == 10 and gs.base_task is task
    assert gs.goals.shape == (10, task.robot.nq)
    assert gs.unreachable == []
    assert gs.success_rate == 1.0
    centre, rot = goal_pose
    # the default plane is horizontal, through the goal (tool axis -y lies in it)
    assert rot[:, 2] @ np.array([0.0, -1.0, 0.0]) > 0.999
    for s in gs.samples:
        assert isinstance(s, GoalSample) and s.success and s.q is not None
        d = s.target - centre
        assert abs(d[0]) <= 0.05 + 1e-12 and abs(d[1]) <= 0.05 + 1e-12 and abs(d[2]) < 1e-12
        assert task.robot.limits.within(s.q)
        assert not task.checker.in_collision(s.q)
        m = task.robot.frame_pose(s.q)
        assert np.linalg.norm(m.translation - s.target) <= 1 * MM
        assert np.linalg.norm(pin.log3(rot.T @ m.rotation)) <= 1e-3
    # targets spread over the rectangle (not all at the centre)
    assert np.ptp(gs.targets[:, 0]) > 0.03 and np.ptp(gs.targets[:, 1]) > 0.03


def test_tasks_from_goals(task, goals_100):
    tasks = goals_100.tasks()
    assert len(tasks) == 10
    for k, (t, q) in enumerate(zip(tasks, goals_100.goals, strict=True)):
        assert isinstance(t, Task)
        assert t.name == f"bookshelf-2/goal-{k}"
        np.testing.assert_array_equal(t.goal, q)
        np.testing.assert_array_equal(t.start, task.start)
        assert t.robot is task.robot


def test_same_seed_same_goals(task, goals_100):
    again = sample_goals(task, 10, np.random.default_rng(0), GoalRegion(100, 100))
    assert np.array_equal(again.goals, goals_100.goals)
    assert np.array_equal(again.targets, goals_100.targets)
    other = sample_goals(task, 10, np.random.default_rng(1), GoalRegion(100, 100))
    assert not np.array_equal(other.targets, goals_100.targets)


def test_far_region_reports_unreachable(task):
    gs = sample_goals(task, 4, np.random.default_rng(0), GoalRegion(100, 100, center=(2, 0, 0.4)))
    assert len(gs.samples) == 4
    assert len(gs.unreachable) == 4
    assert gs.goals.shape == (0, task.robot.nq)
    assert gs.tasks() == []
    for s in gs.unreachable:
        assert s.q is None and not s.success
        assert "unreachable" in s.message
        assert s.position_error > 1.0


def test_colliding_region_reports_samples(task, goal_pose):
    # a flat rectangle on the board above the cube (z = 0.5 m): reachable, but in collision
    centre = goal_pose[0].copy()
    centre[2] = 0.5
    solver = IKSolver(task.robot, config=IKConfig(restarts=1), checker=task.checker)
    gs = sample_goals(task, 3, np.random.default_rng(0), GoalRegion(20, 0, center=centre), solver)
    assert len(gs.unreachable) == 3
    assert all("collide" in s.message for s in gs.unreachable)


def test_large_region_accounts_for_every_sample(task):
    gs = sample_goals(task, 12, np.random.default_rng(3), GoalRegion(200, 200))
    ok = [s for s in gs.samples if s.success]
    assert len(ok) + len(gs.unreachable) == 12
    assert len(gs.goals) == len(ok) == len(gs.tasks())
    for s in gs.unreachable:
        assert s.message and s.q is None
    for s in ok:
        assert task.checker.is_valid(s.q)


def test_zero_size_region_and_custom_axes(task, goal_pose):
    centre = goal_pose[0] + np.array([0.01, 0.0, 0.0])
    gs = sample_goals(task, 2, np.random.default_rng(0), GoalRegion(0, 0, center=centre))
    np.testing.assert_allclose(gs.targets, np.stack([centre, centre]), atol=1e-15)
    r = GoalRegion(40, 20, center=tuple(centre), axes=((0, 2, 0), (0, 0, -1)))
    pts = r.points(centre, np.random.default_rng(0).uniform(-0.5, 0.5, (50, 2)))
    assert np.all(np.abs(pts[:, 0] - centre[0]) < 1e-15)
    assert np.all(np.abs(pts[:, 1] - centre[1]) <= 0.02 + 1e-12)
    assert np.all(np.abs(pts[:, 2] - centre[2]) <= 0.01 + 1e-12)
    assert all(r.contains(centre, p) for p in pts)
    assert not r.contains(centre, centre + np.array([0.0, 0.03, 0.0]))
    assert not r.contains(centre, centre + np.array([0.001, 0.0, 0.0]))  # off the plane


def test_empty_sample(task):
    gs = sample_goals(task, 0, np.random.default_rng(0))
    assert len(gs) == 0 and gs.goals.shape == (0, 6) and gs.targets.shape == (0, 3)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"width_mm": -1.0}, "width_mm"),
        ({"height_mm": float("nan")}, "height_mm"),
        ({"width_mm": "wide"}, "width_mm"),
        ({"center": (0.0, 1.0)}, "center"),
        ({"center": (0.0, np.nan, 1.0)}, "center"),
        ({"axes": ((1, 0, 0), (1, 0, 0.1))}, "axes"),
        ({"axes": ((0, 0, 0), (0, 0, 1))}, "axes"),
        ({"axes": ((1, 0, 0),)}, "axes"),
        ({"axes": ((1, 0), (0, 1))}, "axes[0]"),
    ],
)
def test_region_validation(kwargs, name):
    with pytest.raises(ConfigError) as exc:
        GoalRegion(**kwargs)
    assert exc.value.input == name


def test_sample_goals_bad_arguments(task):
    rng = np.random.default_rng(0)
    with pytest.raises(ConfigError, match="n must"):
        sample_goals(task, -1, rng)
    with pytest.raises(ConfigError, match="n must"):
        sample_goals(task, 2.5, rng)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="rng"):
        sample_goals(task, 2, 0)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="solver"):
        sample_goals(task, 2, rng, solver=IKSolver(Robot.load("ur5")))
