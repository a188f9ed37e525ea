"""Tests for reftraj.tasks: the registered tasks (FACTS.md's numbers) and Task validation."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from paper_facts import TASK_NAMES, TIME_BOUNDS

from reftraj.collision import interpolate_segment
from reftraj.errors import TaskError, UnknownNameError
from reftraj.robot import Robot
from reftraj.scene import Scene
from reftraj.tasks import (
    BOOKSHELF_GOALS_DEG,
    BOOKSHELF_START_DEG,
    DEFAULT_GOAL_RADIUS,
    OPEN_COMPUTER_GOAL_DEG,
    OPEN_COMPUTER_START_DEG,
    Task,
    available_tasks,
    make_task,
    velocity_time_bound,
)

#: FACTS.md: velocity-only lower bound on the time to reach each goal [s], to 1 ms.
#: FACTS.md's joint speed limits [deg/s].
SPEED_DEG = np.array([420.0, 336.0, 250.0, 540.0, 623.0, 720.0])


def naive_collides(task: Task, q: np.ndarray) -> bool:
    """All-pairs Pinocchio check of the task checker's model (margin 0, GJK+EPA)."""
    c = task.checker
    gd = pin.GeometryData(c.geom_model)
    for req in gd.collisionRequests:
        req.enable_contact = True
    return bool(
        pin.computeCollisions(
            task.robot.model, c.robot.model.createData(), c.geom_model, gd, q, True
        )
    )


# ------------------------------------------------------------------------------- registry


def test_registered_names() -> None:
    # the paper's tasks first; our own family follows (tests/test_own_tasks.py)
    assert list(available_tasks())[: len(TASK_NAMES)] == list(TASK_NAMES)


def test_unknown_task_name_lists_valid_names() -> None:
    with pytest.raises(UnknownNameError) as err:
        make_task("bookshelf-7")
    for name in TASK_NAMES:
        assert name in str(err.value)
    assert err.value.valid == tuple(sorted(available_tasks()))


def test_make_task_builds_a_new_task_each_call() -> None:
    a, b = make_task("bookshelf-1"), make_task("bookshelf-1")
    assert a is not b and a.scene is not b.scene
    assert a.robot is b.robot  # loaded once per process


def test_task_angles_are_the_papers(tasks: dict[str, Task]) -> None:
    for k in range(1, 7):
        t = tasks[f"bookshelf-{k}"]
        np.testing.assert_allclose(np.degrees(t.start), BOOKSHELF_START_DEG, atol=1e-12)
        np.testing.assert_allclose(np.degrees(t.goal), BOOKSHELF_GOALS_DEG[k], atol=1e-12)
    oc = tasks["open-computer"]
    np.testing.assert_allclose(np.degrees(oc.start), OPEN_COMPUTER_START_DEG, atol=1e-12)
    np.testing.assert_allclose(np.degrees(oc.goal), OPEN_COMPUTER_GOAL_DEG, atol=1e-12)
    assert np.degrees(tasks["bookshelf-2"].goal)[0] == pytest.approx(-52.0)
    assert BOOKSHELF_START_DEG == (0.0, 8.0, 131.0, 0.0, 41.0, 180.0)


@pytest.mark.parametrize("name", TASK_NAMES)
def test_start_and_goal_are_valid(tasks: dict[str, Task], name: str) -> None:
    t = tasks[name]
    assert t.robot.name == "melfa_rv4frl"
    assert t.goal_radius == DEFAULT_GOAL_RADIUS == 0.26
    for q in (t.start, t.goal):
        assert t.robot.limits.within(q)
        assert not naive_collides(t, q)
        assert t.checker.is_valid(q)
        assert t.checker.distance(q).distance > 0.0


def test_straight_line_collides_for_most_bookshelf_tasks(tasks: dict[str, Task]) -> None:
    """FACTS.md: the straight joint-space line from the start collides for five of six goals
    (the brief asks for at least four). Checked naively, 0.005 rad apart."""
    blocked = []
    for k in range(1, 7):
        t = tasks[f"bookshelf-{k}"]
        line = interpolate_segment(t.start, t.goal, 0.005)
        hit = any(naive_collides(t, q) for q in line)
        assert hit == (not t.checker.segment_free(t.start, t.goal)), t.name
        blocked.append(hit)
    assert sum(blocked) >= 4, blocked


@pytest.mark.parametrize("name", TASK_NAMES)
def test_velocity_time_bounds(tasks: dict[str, Task], name: str) -> None:
    t = tasks[name]
    assert t.time_bound() == pytest.approx(TIME_BOUNDS[name], abs=1e-3)
    # the same bound from the typed degrees and FACTS.md's speeds
    start = np.asarray(OPEN_COMPUTER_START_DEG if name == "open-computer" else BOOKSHELF_START_DEG)
    goal = np.degrees(t.goal)
    assert np.max(np.abs(goal - start) / SPEED_DEG) == pytest.approx(TIME_BOUNDS[name], abs=1e-3)


def test_velocity_time_bound_function() -> None:
    assert velocity_time_bound([0, 0], [1.0, -3.0], [2.0, 2.0]) == pytest.approx(1.5)
    assert velocity_time_bound([0, 0], [0, 0], [1, 1]) == 0.0


def test_summary(tasks: dict[str, Task]) -> None:
    s = tasks["bookshelf-2"].summary()
    assert s["name"] == "bookshelf-2" and s["robot"] == "melfa_rv4frl"
    assert s["start_valid"] and s["goal_valid"]
    assert s["start_clearance"] > 0 and s["goal_clearance"] > 0
    assert s["line_free"] is False
    assert s["time_bound"] == pytest.approx(0.248, abs=1e-3)
    assert s["obstacles"] == len(tasks["bookshelf-2"].scene)


def test_summary_reports_obstacle_and_self_clearance_apart(ur5: Robot) -> None:
    # a box 2 m away: the robot-obstacle clearance is ~2 m, the self clearance much smaller
    scene = Scene(name="far")
    scene.add_box("far_box", (0.1, 0.1, 0.1), (2.0, 0.0, 0.5))
    up = np.array([0.0, -np.pi / 2, 0.0, -np.pi / 2, 0.0, 0.0])
    task = Task("far", ur5, scene, up, up)
    s = task.summary()
    scene_d = task.checker.distance(up, kind="scene")
    self_d = task.checker.distance(up, kind="self")
    assert self_d.distance < 1.0 < 1.5 < scene_d.distance
    assert s["start_clearance"] == scene_d.distance and s["start_closest"] == scene_d.pair
    assert s["start_closest"][1] == "far_box"
    assert s["start_self_clearance"] == self_d.distance
    assert s["start_self_closest"] == self_d.pair and self_d.kind == "self"
    assert s["goal_self_clearance"] == self_d.distance


# ----------------------------------------------------------------------------- validation


def scene_with_box_at_tcp(task: Task, q: np.ndarray) -> Scene:
    """A copy of the task's scene with a 4 cm box around the tcp (tool tip) of ``q``."""
    scene = task.scene.copy()
    scene.add_box("intruder", (0.04, 0.04, 0.04), task.robot.frame_position(q))
    return scene


@pytest.mark.parametrize("which", ["start", "goal"])
def test_outside_limits_is_refused(bookshelf2: Task, which: str) -> None:
    q = np.array(getattr(bookshelf2, which))
    q[2] = -0.05  # J3 lower limit is 0
    kwargs = {"start": bookshelf2.start, "goal": bookshelf2.goal, which: q}
    with pytest.raises(TaskError, match=rf"{which} is outside the joint limits.*J3") as err:
        Task("t", bookshelf2.robot, bookshelf2.scene, **kwargs)
    assert err.value.input == which


@pytest.mark.parametrize("which", ["start", "goal"])
def test_in_collision_is_refused(bookshelf2: Task, which: str) -> None:
    q = getattr(bookshelf2, which)
    scene = scene_with_box_at_tcp(bookshelf2, q)
    with pytest.raises(TaskError, match=rf"{which} is in collision.*intruder") as err:
        Task("t", bookshelf2.robot, scene, bookshelf2.start, bookshelf2.goal)
    assert err.value.input == which


@pytest.mark.parametrize("which", ["start", "goal"])
@pytest.mark.parametrize("bad", [np.zeros(5), np.zeros((2, 6)), [0.0, 0.1, 0.2, 0.0, math.nan, 0]])
def test_wrong_shape_or_nan_is_refused(bookshelf2: Task, which: str, bad: object) -> None:
    kwargs = {"start": bookshelf2.start, "goal": bookshelf2.goal, which: bad}
    with pytest.raises(TaskError, match=which) as err:
        Task("t", bookshelf2.robot, bookshelf2.scene, **kwargs)  # type: ignore[arg-type]
    assert err.value.input == which


def test_from_degrees_wrong_shape(bookshelf2: Task) -> None:
    with pytest.raises(TaskError, match="start_deg"):
        Task.from_degrees("t", bookshelf2.robot, bookshelf2.scene, [0, 1], BOOKSHELF_START_DEG)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"goal_radius": -0.1}, "goal_radius must be > 0"),
        ({"goal_radius": 0.0}, "goal_radius must be > 0"),
        ({"goal_radius": math.nan}, "goal_radius must be > 0"),
        ({"margin": -0.01}, "margin must be >= 0"),
        ({"margin": math.inf}, "margin must be >= 0"),
    ],
)
def test_bad_radius_or_margin(bookshelf2: Task, kwargs: dict[str, float], match: str) -> None:
    with pytest.raises(TaskError, match=match) as err:
        Task("t", bookshelf2.robot, bookshelf2.scene, bookshelf2.start, bookshelf2.goal, **kwargs)
    assert err.value.input == next(iter(kwargs))


def test_margin_is_used_by_the_checker(bookshelf2: Task) -> None:
    t = Task(
        "t", bookshelf2.robot, bookshelf2.scene, bookshelf2.start, bookshelf2.goal, margin=0.01
    )
    assert t.checker.margin == 0.01
    # the goal clears the shelves by ~5 cm (FACTS.md: ~45 mm), so a 10 cm margin refuses it
    with pytest.raises(TaskError, match="goal is in collision"):
        Task("t", bookshelf2.robot, bookshelf2.scene, bookshelf2.start, bookshelf2.goal, margin=0.1)


def test_start_and_goal_are_read_only(bookshelf2: Task) -> None:
    with pytest.raises(ValueError):
        bookshelf2.start[0] = 1.0
    with pytest.raises(ValueError):
        bookshelf2.goal[0] = 1.0


def test_with_goal(tasks: dict[str, Task]) -> None:
    bs2 = tasks["bookshelf-2"]
    other_goal = tasks["bookshelf-5"].goal
    t = bs2.with_goal(other_goal, name="bs2-to-mr")
    assert t.name == "bs2-to-mr"
    np.testing.assert_array_equal(t.goal, other_goal)
    np.testing.assert_array_equal(t.start, bs2.start)
    assert t.robot is bs2.robot and t.scene is bs2.scene
    assert (t.goal_radius, t.margin) == (bs2.goal_radius, bs2.margin)
    np.testing.assert_array_equal(bs2.goal, np.radians(BOOKSHELF_GOALS_DEG[2]))  # unchanged
    assert bs2.with_goal(other_goal).name == bs2.name
    bad = np.array(other_goal)
    bad[1] = 3.0  # J2 upper limit is 2.094
    with pytest.raises(TaskError, match="goal is outside the joint limits"):
        bs2.with_goal(bad)
    with pytest.raises(TaskError, match="goal"):
        bs2.with_goal([1.0, 2.0])


def test_reached(bookshelf2: Task) -> None:
    g = bookshelf2.goal
    r = bookshelf2.goal_radius
    d = np.array([1.0, -2.0, 0.5, 0.0, 1.0, 3.0])
    d /= np.linalg.norm(d)
    assert bookshelf2.reached(g)
    assert bookshelf2.reached(g + 0.99 * r * d)
    assert not bookshelf2.reached(g + 1.01 * r * d)
    assert not bookshelf2.reached(bookshelf2.start)


def test_checker_is_cached_and_rebuilt_when_stale(bookshelf2: Task) -> None:
    t = Task("t", bookshelf2.robot, bookshelf2.scene.copy(), bookshelf2.start, bookshelf2.goal)
    c = t.checker
    assert t.checker is c
    t.scene.add_box("far", (0.1, 0.1, 0.1), (1.5, 1.5, 1.0))
    assert c.stale
    assert t.checker is not c and not t.checker.stale


def test_rest_time_bound_is_tight_for_one_joint() -> None:
    from reftraj.tasks import rest_time_bound

    v, a, dt = np.array([2.0]), np.array([20.0]), 0.01
    # 1 rad: ramp 10 steps to 2 rad/s, cruise, ramp down, rest step; brute force over K
    t = rest_time_bound([0.0], [1.0], v, a, dt)
    k = round(t / dt) + 1  # arrival at sample k - 1, held still at sample k
    prof = [min(2.0, j * 20.0 * dt, (k - j) * 20.0 * dt) for j in range(1, k + 1)]
    assert sum(prof) * dt >= 1.0 - 1e-12
    shorter = [min(2.0, j * 20.0 * dt, (k - 1 - j) * 20.0 * dt) for j in range(1, k)]
    assert sum(shorter) * dt < 1.0
    assert rest_time_bound([0.0], [0.0], v, a, dt) == 0.0


def test_rest_bound_exceeds_reach_bounds(tasks: dict[str, Task]) -> None:
    for t in tasks.values():
        assert t.rest_time_bound(0.0035) > t.reach_time_bound(0.0035, acceleration_limited=True)


def test_with_limits_scales_the_bounds(tasks: dict[str, Task]) -> None:
    t = tasks["bookshelf-1"]
    slow = t.with_limits(t.robot.limits.scaled(acceleration=0.25))
    assert slow.robot is not t.robot and slow.scene is t.scene
    np.testing.assert_allclose(slow.robot.limits.acceleration, 0.25 * t.robot.limits.acceleration)
    np.testing.assert_array_equal(slow.goal, t.goal)
    assert slow.rest_time_bound(0.0035) > t.rest_time_bound(0.0035)
    assert t.robot.limits.acceleration[0] == pytest.approx(164.9)  # the original is untouched
