"""Tutorial 4: train the paper's TD3 variant, stop, resume, and compare with the baselines.

Run: ``python docs/tutorials/04_training.py`` (a short budget; the main job ``reftraj run
bookshelf-1`` trains for the full default budget).
"""

import os
import tempfile

import numpy as np

import reftraj
from reftraj.bench import evaluate_policy_method, results_table, run_baseline
from reftraj.learners import TrainConfig, make_env_for_task, train, variant
from reftraj.planning.reference import plan_reference

quick = bool(os.environ.get("REFTRAJ_TUTORIAL_QUICK"))
task = reftraj.make_task("bookshelf-1")
ref = plan_reference(task, np.random.default_rng(0))

# The paper's full variant: reference reward and resets, reference updates, curriculum,
# prioritized replay, top-K self-imitation with the Q-filtered BC loss.
cfg = variant("full", TrainConfig(total_steps=2000 if quick else 60000, seed=0, eval_every=0))

with tempfile.TemporaryDirectory() as out:
    # Train part of the budget, as if interrupted (Ctrl-C does the same) ...
    part = train(make_env_for_task(task, ref.path, cfg), cfg, out_dir=out, stop_after_steps=1000)
    print(f"stopped at step {part.steps}; checkpoint: {part.checkpoint}")
    # ... then resume: the run continues exactly as an uninterrupted one would.
    result = train(make_env_for_task(task, ref.path, cfg), cfg, out_dir=out, resume=True)
    print(f"finished at step {result.steps}; {len(result.history)} episodes")
    print("log columns:", sorted(result.history[-1])[:8], "...")

# The trained policy is a Controller: handed over to the finisher (Ruckig to rest at the goal,
# inside the goal ball), it goes through the same rollout, metrics and verifier as the
# baselines. This tutorial's budget (2k steps in quick mode, 60k in full) is far below the main
# job's 300k, so expect the policy not to be verified yet: the last line says why (at 60k steps
# it collides with the bookcase). ``reftraj run bookshelf-1`` evaluates the greedy policy as it
# trains and keeps the fastest verified one (see README.md for the seeds that learn).
rows = [
    evaluate_policy_method(result.policy(), task, "rl-full", reference=ref.path),
    run_baseline("rrt-ruckig-blend", task, ref.path),
]
print(results_table(rows))
assert rows[1].success  # Ruckig's motion is verified


# Say it plainly: is the trained policy's motion verified, and if not, why? The policy alone
# (no finisher) shows whether it collides or misses the goal ball.
rl = rows[0]
if rl.success and rl.metrics is not None:
    print(f"The trained policy is verified: at rest at the goal after {rl.metrics.time_to_rest} s.")
else:
    run = reftraj.rollout(result.policy(), task, max_steps=300)
    alone = reftraj.metrics(run, task)
    if alone.n_collisions and alone.first_collision is not None:
        t = alone.first_collision * run.dt
        n = alone.n_collisions
        why = f"it collides with the bookcase (first at {t:.3f} s; {n} samples in collision)"
    elif not alone.reached:
        why = "it does not reach the goal ball within 300 steps"
    else:
        why = rl.details.get("error") or (rl.metrics and rl.metrics.verdict.summary())
    print(f"The trained policy is NOT verified: {why}.")
