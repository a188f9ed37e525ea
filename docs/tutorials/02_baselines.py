"""Tutorial 2: a reference path and the two baselines, executable and verified.

Every motion runs on the default plant (``"acceleration"``: the arm's acceleration limits are
kept), ends at rest at the goal and is judged by the independent verifier.

Run: ``python docs/tutorials/02_baselines.py``.
"""

import numpy as np

import reftraj
from reftraj.bench import evaluate, results_table
from reftraj.bench.pid_tuning import PIDTuneConfig, tune_pid
from reftraj.control import PIDTracker, TrajectoryPlayer, finish
from reftraj.planning.reference import plan_reference

task = reftraj.make_task("bookshelf-2")

# 1. The reference: RRT-Connect from start to goal, then random shortcutting (seeded).
ref = plan_reference(task, np.random.default_rng(0))
print(
    f"reference: {len(ref.path)} waypoints, {ref.path.length():.2f} rad "
    f"(RRT gave {ref.raw_path.length():.2f} rad), planned in "
    f"{1000 * (ref.planning_time + ref.shortcut_time):.1f} ms"
)
assert task.checker.path_free(ref.path)

# 2. Ruckig: time-parameterize the path under velocity, acceleration and jerk limits.
timed = reftraj.time_parameterize(
    ref.path, task.robot.limits, reftraj.TimingConfig(mode="blend"), checker=task.checker
)
print(f"Ruckig (blend): {timed.trajectory.duration:.3f} s, {timed.fallbacks} fallbacks to stops")
assert timed.trajectory.limit_violations(task.robot.limits) == []

# 3. PID: tune gains and reference speed for the fastest collision-free run to the goal radius
#    on the acceleration plant, then hand over to the finisher: Ruckig from the PID's state to
#    the exact goal at rest, at the switch step that gives the shortest time to rest.
tuned = tune_pid(task, ref.path, PIDTuneConfig(max_acceleration_ratio=1.0, max_trials=120))
print("tuned PID:", tuned.config.to_dict())
finished = finish(PIDTracker(ref.path, tuned.config), task)
print(f"PID hands over at step {finished.switch_step}: time to rest {finished.time_to_rest:.4f} s")

# 4. Every controller goes through the same rollout, metrics and verifier.
results = [
    evaluate(finished.controller, task, "rrt-pid", reference=ref.path),
    evaluate(TrajectoryPlayer(timed.trajectory), task, "rrt-ruckig-blend", reference=ref.path),
]
print(results_table(results))
for r in results:
    assert r.metrics.success, (r.method, r.metrics.verdict.summary())

# 5. A motion as a file for a 3.5 ms position controller, and the verifier on it alone.
traj = results[0].trajectory
print(reftraj.verify(traj, task).summary())
