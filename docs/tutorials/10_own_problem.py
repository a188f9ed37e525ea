"""Tutorial 10: your own problem, end to end, from files: a scene, a task file, ``reftraj run``.

Run: ``python docs/tutorials/10_own_problem.py`` (a short budget; ``reftraj run task.toml``
trains for the full default budget). ``reftraj template task.toml`` writes a task file with every
key commented; this tutorial writes a small one by hand.
"""

import json
import os
import tempfile
from pathlib import Path

import numpy as np

import reftraj
from reftraj.bench import results_table
from reftraj.run import run_task

quick = bool(os.environ.get("REFTRAJ_TUTORIAL_QUICK"))
workdir = tempfile.TemporaryDirectory()  # removed when the script ends
folder = Path(workdir.name)

# 1. A scene another tool wrote: MoveIt PlanningScene YAML with list-style poses (robowflex,
#    MotionBenchMaker), in the frame of a cell whose origin is the robot base, turned by 90 deg.
(folder / "cell.yaml").write_text(
    """
name: cell
world:
  collision_objects:
    - id: crate
      header: {frame_id: world}
      primitives:
        - {type: box, dimensions: [0.2, 0.2, 0.3]}
      primitive_poses:
        - {position: [0.3, 0.45, 0.15], orientation: [0.0, 0.0, 0.0, 1.0]}
"""
)

# 2. The task file: the robot, the scene placed by a pose, a mounting table that touches the
#    robot's base (an allowed pair), the start in degrees, a Cartesian goal solved by inverse
#    kinematics (collision-free, seeded: the same file always gives the same goal), and the
#    episode length from the reference ("auto": 2 x its Ruckig time, at least 300 steps).
(folder / "task.toml").write_text(
    """
name = "ur5-crate"
description = "UR5 on its mounting table, reaching over a crate"
allowed_collisions = [["base_link", "table"]]

[robot]
name = "ur5"

[[scene]]
file = "cell.yaml"
rpy_deg = [0.0, 0.0, -90.0]      # the cell's frame in the robot base frame

[[obstacle]]
name = "table"
type = "box"
size = [1.0, 1.0, 0.05]
position = [0.0, 0.0, -0.025]    # its top touches the base

[start]
deg = [0.0, -90.0, 90.0, -90.0, -90.0, 0.0]

[goal]
xyz = [0.35, 0.35, 0.25]         # tool0 position [m]
rpy_deg = [180.0, 0.0, 0.0]      # tool pointing down

[episode]
steps = "auto"

[training.train]
eval_every = 500
"""
)

tf = reftraj.load_task_file(folder / "task.toml")
task = tf.task
print(f"task {task.name}: robot {task.robot.name}, obstacles {list(task.scene.names)}")
print(f"crate at {task.scene['crate'].pose.position.round(3).tolist()} (the cell turned -90 deg)")
print(f"allowed pairs: {task.allowed_collisions}")
print(f"goal [deg]: {np.degrees(task.goal).round(1).tolist()}")
tcp = task.robot.frame_position(task.goal)
print(f"goal tcp [m]: {tcp.round(3).tolist()}; start valid: {task.checker.is_valid(task.start)}")

# 3. The main job on it: plan, train, evaluate against the baselines, write the report. The
#    command line does the same: `reftraj run task.toml` (add --budget, --seed, --out).
out = folder / "run"
report = run_task(
    folder / "task.toml", out, budget=500 if quick else 60_000, progress=False, paper_table=False
)
print(results_table(report.results))
config = json.loads((out / "config.json").read_text())  # max_steps None: "auto"
print(
    f"episode length: {report.train.env.unwrapped.max_steps} steps (auto); task file sha256 "
    f"{config['task_file']['sha256'][:12]}... recorded for resume"
)
ruckig = next(r for r in report.results if r.method == "rrt-ruckig-blend")
assert ruckig.success and ruckig.metrics is not None
print(f"OK: Ruckig's motion is verified, {ruckig.metrics.time_to_rest:.3f} s to rest")
