"""Tutorial 5: goal-conditioned training and generalization to goals it never saw.

The paper's Table II: draw Cartesian targets in a rectangle inside BookShelf task 2's cube,
turn each into a joint goal by inverse kinematics (a :class:`reftraj.GoalSet`), plan one
reference path per goal, train one goal-conditioned policy on all of them (the observation
carries the goal), then count how many training goals and how many fresh test goals its greedy
policy reaches. ``benchmarks/generalization.py`` is the full-size version (300k steps).

Run: ``python docs/tutorials/05_goals.py`` (60k steps: a few minutes; the tests run it in
quick mode, 2k steps).
"""

import os
from dataclasses import replace

import numpy as np

import reftraj
from reftraj.bench import evaluate_policy_method
from reftraj.env import ReachEnv
from reftraj.learners import TrainConfig, train, variant
from reftraj.planning.reference import plan_reference

quick = bool(os.environ.get("REFTRAJ_TUTORIAL_QUICK"))
base = reftraj.make_task("bookshelf-2")

# 1. Goals: targets drawn uniformly in a 100 x 100 mm rectangle centred on the task's goal TCP
#    (by default the horizontal plane through it: across the cube and into it), each turned
#    into a joint goal by IK that keeps the goal's tool rotation, inside the joint limits and
#    collision-free. Targets IK cannot reach are kept aside, not silently dropped.
region = reftraj.GoalRegion(width_mm=100, height_mm=100)
n_train = 3 if quick else 10
goal_set = reftraj.sample_goals(base, n_train, np.random.default_rng(0), region)
print(f"{len(goal_set.goals)} of {len(goal_set)} targets became goals")
centre = region.resolve_center(base)
for target in goal_set.targets:
    print("  target offset from the goal TCP [mm]:", np.round(1000 * (target - centre)))

# 2. One reference path per goal, and a goal-conditioned env: each reset draws one of the
#    goals (or options={"goal_index": k}), and the observation ends with that goal.
rng = np.random.default_rng(0)
train_tasks = goal_set.tasks()
goals = [(t.goal, plan_reference(t, rng).path) for t in train_tasks]
env_cfg = reftraj.EnvConfig(goal_conditioned=True)
env = ReachEnv(base, config=env_cfg, goals=goals)
obs, _ = env.reset(seed=0, options={"goal_index": 1})
print("observation:", obs.shape, "- its last", base.robot.nq, "entries are the goal")
print("episode goal index:", env.goal_index)

# 3. Train the paper's full variant on all goals at once (one top-K buffer per goal).
cfg = variant("full", TrainConfig(total_steps=2000 if quick else 60000, seed=0, eval_every=0))
cfg = replace(cfg, env=env.config)
result = train(env, cfg)
policy = result.policy()
print(f"trained {result.steps} steps, {len(result.history)} episodes")

# 4. Generalization: the same policy on the training goals and on fresh goals from the same
#    rectangle. Two counts: the paper's (the goal radius reached without collision, the
#    velocity-plant yardstick) and the executable one (handed over to the finisher, verified
#    rest to rest within the limits, collision-free).
test_set = reftraj.sample_goals(base, 3 if quick else 10, np.random.default_rng(1), region)


def count(tasks: list[reftraj.Task]) -> tuple[int, int]:
    reached = sum(
        reftraj.metrics(reftraj.rollout(policy, t, max_steps=300), t).reached_clean for t in tasks
    )
    verified = sum(evaluate_policy_method(policy, t, "rl").success for t in tasks)
    return reached, verified


for name, tasks in (("training goals", train_tasks), ("test goals", test_set.tasks())):
    reached, verified = count(tasks)
    print(f"{name}: reached {reached}/{len(tasks)}, verified {verified}/{len(tasks)}")
# With this tutorial's budget expect few or none: the paper's counts (10/10 train, 49/50 test
# on its velocity plant) need the 300k steps of benchmarks/generalization.py; see
# docs/learning.md for what it measured on the acceleration plant.
