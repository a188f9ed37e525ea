"""The paper's Table II: generalization of a goal-conditioned policy to goal perturbations.

Run: ``python benchmarks/generalization.py [--width 100 --height 100 --n-train 10]
[--n-test 50] [--budget 300000] [--seed 0]``.

Train the full TD3 variant, goal-conditioned, on ``n-train`` goals sampled by inverse kinematics
in a W x H mm rectangle in BookShelf task 2's cube (one reference path per goal, one top-K buffer
per goal with K = 2), then count how many of the training goals and of ``n-test`` fresh goals from
the same rectangle the greedy policy reaches without collision (goal radius 0.26 rad: the paper's
count) and how many of those motions, handed over to the finisher, are executable (verified rest
to rest within the plant's limits, collision-free). Plant: ``--plant`` (default acceleration).
Paper (velocity plant): (100, 100, 10): train 10/10, test 49/50; (200, 200, 50): train 49/50,
test 45/50.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace

import numpy as np


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--width", type=float, default=100.0)
    ap.add_argument("--height", type=float, default=100.0)
    ap.add_argument("--n-train", type=int, default=10)
    ap.add_argument("--n-test", type=int, default=50)
    ap.add_argument("--budget", type=int, default=300_000)
    ap.add_argument("--max-time", type=float, default=None)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--plant", default="acceleration", choices=["acceleration", "velocity", "jerk"])
    args = ap.parse_args(argv)

    import torch

    torch.set_num_threads(1)
    from reftraj.env import make_goal_env
    from reftraj.learners import TrainConfig, train, variant
    from reftraj.metrics import metrics
    from reftraj.rollout import rollout
    from reftraj.tasks import GoalRegion, make_task, sample_goals

    base_cfg = TrainConfig(total_steps=args.budget, seed=args.seed, max_wall_time=args.max_time)
    cfg = variant("full", replace(base_cfg, env=replace(base_cfg.env, plant=args.plant)))
    env = make_goal_env(
        "bookshelf-2",
        args.width,
        args.height,
        args.n_train,
        goal_seed=args.seed,
        reference_seed=args.seed,
        config=cfg.env,
    )
    cfg = replace(cfg, env=env.config)
    t0 = time.perf_counter()
    res = train(env, cfg)
    wall = time.perf_counter() - t0
    policy = res.policy()
    base = make_task("bookshelf-2")
    test = sample_goals(
        base,
        args.n_test,
        np.random.default_rng(10_000 + args.seed),
        GoalRegion(args.width, args.height),
    )
    train_tasks = [base.with_goal(g) for g in env.goals]

    from reftraj.bench.methods import evaluate_policy_method

    def count(tasks: list) -> tuple[int, int]:
        paper = sum(
            metrics(rollout(policy, t, max_steps=300), t, clearance_stride=None).reached_clean
            for t in tasks
        )
        if args.plant == "velocity":
            return paper, 0
        executable = sum(evaluate_policy_method(policy, t, "rl").success for t in tasks)
        return paper, executable

    (n_tr, x_tr), (n_te, x_te) = count(train_tasks), count(test.tasks())
    n_test_goals = len(test.goals)
    print(
        f"# Goal generalization, BookShelf task 2, ({args.width:.0f}, {args.height:.0f}, {args.n_train})\n"
    )
    print(
        f"{res.steps} env steps in {wall:.0f} s; curriculum {res.curriculum.goals_reached} goals; "
        f"{len(test.unreachable)} of {args.n_test} test targets unreachable by IK (left out)\n"
    )
    print("| | train | test | overall |")
    print("|---|---|---|---|")
    print(
        f"| reached without collision (the paper's count) | {n_tr}/{len(train_tasks)} | {n_te}/{n_test_goals} | {n_tr + n_te}/{len(train_tasks) + n_test_goals} |"
    )
    if args.plant != "velocity":
        print(
            f"| executable (finisher + verifier, {args.plant} plant) | {x_tr}/{len(train_tasks)} | {x_te}/{n_test_goals} | {x_tr + x_te}/{len(train_tasks) + n_test_goals} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
