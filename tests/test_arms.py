"""Every arm loaded by name plans and runs the baselines to rest, verified (issue #10).

For each name of :func:`available_robots`: a scene with one box placed where the tcp passes
halfway along the straight joint-space line between two random collision-free configurations
(so the planner must go around it when the line collides), the reference of our RRT-Connect
with shortcutting, then Ruckig (stop at each waypoint) and the tuned PID handed to the
finisher, each rolled out on the default (acceleration) plant to rest at the goal and passed by
the verifier. The budgets are small: this checks that every arm works, not how well.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from reftraj import Box, CollisionChecker, Obstacle, Pose, Robot, Scene, Task, available_robots
from reftraj.bench import evaluate, run_baseline
from reftraj.bench.pid_tuning import PIDTuneConfig, tune_pid
from reftraj.control import PIDTracker, finish
from reftraj.errors import TaskError
from reftraj.planning.reference import ReferenceConfig, plan_reference
from reftraj.planning.rrt import RRTConfig
from reftraj.sim import DEFAULT_DT

#: Arms whose loading alone takes seconds: run with ``-m slow``.
SLOW = {"so101": "its collision meshes are its 200,000-vertex visual meshes (7 s to load)"}
#: The tuned PID's small budget: the gains of the default grid at two speeds, no refinement.
TUNE = PIDTuneConfig(
    speed_grid=(1.0, 0.5), feedforward=(True,), refine_iterations=0, random_trials=0
)


def one_box_task(robot: Robot, rng: np.random.Generator) -> Task:
    """Start and goal 0.7 rad apart, free of self-collision and of a box across their line."""
    checker = CollisionChecker(robot)
    fallback = None
    for _ in range(200):
        start = robot.random_configuration(rng)
        step = rng.normal(size=robot.nq)
        goal = start + 0.7 * step / np.linalg.norm(step)
        goal = np.clip(goal, robot.limits.lower, robot.limits.upper)
        if checker.in_collision(start) or checker.in_collision(goal):
            continue
        a, b = robot.frame_position(start), robot.frame_position(goal)
        size = float(np.clip(0.3 * np.linalg.norm(a - b), 0.02, 0.12))
        middle = robot.frame_position((start + goal) / 2.0)
        scene = Scene([Obstacle("box", Box((size, size, size)), Pose(middle))])
        try:
            task = Task("one-box", robot, scene, start, goal)
        except TaskError:  # start or goal touches the box: draw again
            continue
        if task.checker.distance(goal, kind="scene").distance < size / 2:
            continue  # room to stop: the finisher brings the arm to rest around the goal
        if not task.checker.segment_free(start, goal):
            return task  # the box is in the way
        fallback = fallback or task
    assert fallback is not None, f"{robot.name}: no two free configurations in 200 draws"
    return fallback


@pytest.mark.parametrize(
    "name",
    [pytest.param(n, marks=pytest.mark.slow) if n in SLOW else n for n in available_robots()],
)
def test_arm_by_name_plans_and_runs_the_baselines_to_rest(name: str) -> None:
    robot = Robot.load(name)
    assert robot.model.existFrame(robot.tcp_frame)
    assert not set(robot.locked) & set(robot.joint_names)
    rng = np.random.default_rng(0)
    task = one_box_task(robot, rng)
    cfg = ReferenceConfig(rrt=RRTConfig(max_time=3.0))
    path = plan_reference(task, rng, cfg).path
    assert task.checker.path_free(path)
    budget = math.ceil(3.0 * path.time_bound(robot.limits.velocity) / DEFAULT_DT) + 1500

    ruckig = run_baseline("rrt-ruckig-stop", task, path, max_steps=budget)
    assert ruckig.success, ruckig.row()

    # the default grid for the slow arm: so101's published limits (10 rad/s) leave its PID at
    # half speed too close to the box on this path; the library's default grid finds slower gains
    tuned = tune_pid(task, path, PIDTuneConfig() if name in SLOW else TUNE)
    assert tuned.metrics.reached_clean
    steps = math.ceil(tuned.time_to_goal / DEFAULT_DT) + 1000
    fin = finish(PIDTracker(path, tuned.config), task, max_steps=steps)
    pid = evaluate(fin.controller, task, "rrt-pid", path, max_steps=budget + steps)
    assert pid.success, pid.row()


def test_arm_details_as_documented() -> None:
    """docs/robots.md's table: continuous joints limited, grippers locked, tcp frames."""
    kinova = Robot.load("kinova")  # three continuous joints, limited to the URDF's +-2 pi
    np.testing.assert_allclose(kinova.limits.upper[[0, 3, 5]], 2 * np.pi)
    assert kinova.model.nq == kinova.model.nv == 6
    assert Robot.load("z1").locked == {"jointGripper": 0.0}
    so100 = Robot.load("so100")  # its gripper joint shares its name with a link
    assert so100.locked == {"gripper": 0.0} and "gripper" not in so100.joint_names
    left = Robot.load("baxter_left")
    assert left.tcp_frame == "left_gripper" and left.joint_names[0] == "left_s0"
    assert {"right_s0", "head_pan", "l_gripper_l_finger_joint"} <= set(left.locked)
