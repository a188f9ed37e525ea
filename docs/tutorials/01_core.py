"""Tutorial 1: the kinematic core - robot, scene, collision checks and the simulator.

Run: ``python docs/tutorials/01_core.py``. The tests run every tutorial.
"""

import tempfile
from pathlib import Path

import numpy as np

import reftraj

# A robot: the bundled MELFA RV-4FRL (or "ur5", "panda", ... or Robot.from_urdf(...)).
robot = reftraj.Robot.load("melfa_rv4frl")
print(robot)
print("velocity limits [rad/s]:", robot.limits.velocity.round(2))

# A scene: obstacles with poses. Save and load it in the project's TOML format.
scene = reftraj.Scene(name="demo")
scene.add_box("table", size=(1.0, 0.6, 0.04), position=(0.0, -0.55, 0.2))
scene.add_cylinder("post", radius=0.03, length=0.5, position=(0.3, -0.45, 0.45))
with tempfile.TemporaryDirectory() as tmp:
    path = Path(tmp) / "demo.toml"
    scene.to_file(path)
    print(path.read_text().splitlines()[0:4])
    assert reftraj.Scene.from_file(path) == scene

# Collision checks: self-collision (SRDF pairs disabled) plus robot vs scene, with a margin.
checker = reftraj.CollisionChecker(robot, scene, margin=0.01)
q = robot.from_degrees([0, 8, 131, 0, 41, 180])  # the paper's start pose
print("in collision:", checker.in_collision(q), " clearance [m]:", round(checker.clearance(q), 3))
qs = robot.random_configurations(np.random.default_rng(0), 1000)
print("random configurations in collision:", int(checker.in_collision_batch(qs).sum()), "of 1000")

# The paper's tasks come from a registry; every task validates its start and goal.
task = reftraj.make_task("bookshelf-2")
print(task, "straight line free:", task.checker.segment_free(task.start, task.goal))
print(f"velocity-only time bound: {task.time_bound():.3f} s")

# The simulator: velocity commands at dt = 3.5 ms, clipped to the limits.
sim = reftraj.KinematicSim(task.robot, task.checker)
sim.reset(task.start)
for _ in range(20):
    info = sim.step(0.5 * (task.goal - sim.q) / 0.07)  # a crude proportional step
print("after 20 steps:", np.round(sim.q, 3), "collision:", info.collision)
try:
    sim.step(np.array([np.nan, 0, 0, 0, 0, 0]))
except reftraj.CommandError as exc:
    print("bad command refused:", exc)
