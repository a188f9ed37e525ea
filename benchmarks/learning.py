"""Learning benchmark: does the full TD3 variant learn the task, within the budget?

Run: ``python benchmarks/learning.py [--tasks bookshelf-1] [--seeds 0 1 2 3 4]
[--budget 300000] [--max-time 600] [--variant full] [--jobs 2] [--reward w9=-1e-3]
[--tag NAME] [--out benchmarks/results]``.

For every task and seed: plan the reference with that seed, train (``reftraj.learners.train``),
then evaluate the greedy policy with the curriculum finished (goal radius 0.26 rad, collision
penalty -10) through ``rollout`` and ``metrics``, beside the tuned PID (within the acceleration
limits) on the same reference. Prints a row per run and writes ``learning_<task>.md`` and
``.jsonl`` (rows are appended as runs finish, so a long run reports as it goes).

The issue's target: on BookShelf task 1, 5 of 5 seeds reach the goal without collision, within
<= 300k env steps and <= 10 minutes each, faster than RRT+shortcut+PID and with a lower maximum
acceleration.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path as FsPath
from typing import Any


def frontier_acceleration(task: Any, time_to_goal: float, dt: float = 0.0035) -> float:
    """The smallest acceleration cap A [rad/s^2] (the same on every joint) under which some
    controller could reach the goal radius within ``time_to_goal`` (obstacles ignored;
    ``reftraj.tasks.reach_time_bound``): a method that took ``time_to_goal`` with a maximum
    acceleration close to this is near the best time/acceleration trade-off there is."""
    import numpy as np

    from reftraj.tasks import reach_time_bound

    lim = task.robot.limits

    def bound(a: float) -> float:
        return reach_time_bound(
            task.start, task.goal, task.goal_radius, lim.velocity, dt, np.full(task.robot.nq, a)
        )

    lo, hi = 1e-3, 1e6
    if bound(hi) > time_to_goal + 1e-9:
        return float("inf")
    for _ in range(60):  # bisection on log A
        mid = (lo * hi) ** 0.5
        if bound(mid) <= time_to_goal + 1e-9:
            hi = mid
        else:
            lo = mid
    return hi


def run_one(
    task_name: str,
    seed: int,
    budget: int,
    max_time: float | None,
    variant_name: str,
    eval_every: int = 10_000,
    reward: dict[str, float] | None = None,
) -> dict[str, Any]:
    from dataclasses import replace

    import numpy as np
    import torch

    torch.set_num_threads(1)
    from reftraj.bench.methods import evaluate, run_baseline
    from reftraj.learners.train import TrainConfig, make_env_for_task, train, variant
    from reftraj.planning.reference import plan_reference
    from reftraj.tasks import make_task

    task = make_task(task_name)
    ref = plan_reference(task, np.random.default_rng(seed))
    base = TrainConfig(total_steps=budget, seed=seed, max_wall_time=max_time, eval_every=eval_every)
    if reward:
        base = replace(base, env=replace(base.env, reward=replace(base.env.reward, **reward)))
    cfg = variant(variant_name, base)
    env = make_env_for_task(task, ref.path, cfg)
    t0 = time.perf_counter()
    res = train(env, cfg)
    wall = time.perf_counter() - t0
    rl = evaluate(res.policy(), task, "rl", reference=ref.path)
    pids = {name: run_baseline(name, task, ref.path) for name in ("rrt-pid", "rrt-pid-unlimited")}
    first = next(
        (e["step"] for e in res.evaluations if e["eval_success"] == 1.0 and e["step"] > 0), None
    )
    m = rl.metrics
    assert m is not None
    row: dict[str, Any] = {
        "task": task_name,
        "seed": seed,
        "variant": variant_name,
        "reward": {k: getattr(cfg.env.reward, k) for k in ("w5", "w9")},
        "steps": res.steps,
        "wall_time": wall,
        "steps_per_s": res.steps / wall,
        "curriculum_goals": res.env.curriculum.goals_reached,
        "curriculum_finished": res.env.curriculum.finished,
        "success": m.success,
        "time_to_goal": m.time_to_goal,
        "max_acceleration": m.max_acceleration,
        "rms_acceleration": m.rms_acceleration,
        "reach_bound": m.reach_bound,
        "frontier_acceleration": (
            frontier_acceleration(task, m.time_to_goal) if m.time_to_goal is not None else None
        ),
    }
    for name, pid in pids.items():
        key = "pid" if name == "rrt-pid" else "pid_unlimited"
        p = pid.metrics
        ok = p is not None and p.success
        row[f"{key}_time_to_goal"] = p.time_to_goal if ok else None
        row[f"{key}_max_acceleration"] = p.max_acceleration if ok else None
        row[f"{key}_frontier_acceleration"] = (
            frontier_acceleration(task, p.time_to_goal) if ok else None
        )
        row[f"faster_than_{key}"] = bool(
            m.success and ok and m.time_to_goal is not None and m.time_to_goal < p.time_to_goal
        )
        row[f"smoother_than_{key}"] = bool(
            m.success and ok and m.max_acceleration < p.max_acceleration
        )
    return {
        **row,
        "first_greedy_success_step": first,
        "evaluations": res.evaluations,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tasks", nargs="*", default=["bookshelf-1"])
    ap.add_argument("--seeds", nargs="*", type=int, default=[0, 1, 2, 3, 4])
    ap.add_argument("--budget", type=int, default=300_000)
    ap.add_argument("--max-time", type=float, default=600.0)
    ap.add_argument("--variant", default="full")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument(
        "--eval-every",
        type=int,
        default=10_000,
        help="greedy evaluations (best-policy candidates) every this many steps; the committed "
        "results used 10,000 (the main job uses TrainConfig's 2,000)",
    )
    ap.add_argument(
        "--reward",
        nargs="*",
        default=[],
        metavar="W=VALUE",
        help="reward weight overrides, e.g. w9=-1e-3 (RewardWeights fields)",
    )
    ap.add_argument("--tag", default="", help="suffix of the result file names")
    ap.add_argument("--out", default=str(FsPath(__file__).resolve().parent / "results"))
    args = ap.parse_args(argv)
    reward: dict[str, float] = {}
    for item in args.reward:
        key, sep, value = item.partition("=")
        if not sep:
            ap.error(f"--reward expects W=VALUE, got {item!r}")
        reward[key] = float(value)
    stem = args.variant + (f"_{args.tag}" if args.tag else "")
    out = FsPath(args.out)
    out.mkdir(parents=True, exist_ok=True)
    jobs = [(t, s) for t in args.tasks for s in args.seeds]
    rows: list[dict[str, Any]] = []
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        futs = {
            pool.submit(
                run_one, t, s, args.budget, args.max_time, args.variant, args.eval_every, reward
            ): (
                t,
                s,
            )
            for t, s in jobs
        }
        for fut in futs:
            row = fut.result()
            rows.append(row)
            with (out / f"learning_{row['task']}_{stem}.jsonl").open("a") as fh:
                fh.write(json.dumps(row) + "\n")
            print(
                f"{row['task']} seed {row['seed']}: success {row['success']}, time to goal "
                f"{row['time_to_goal']} s (PID {row['pid_time_to_goal']}, unlimited PID "
                f"{row['pid_unlimited_time_to_goal']}), max acc {row['max_acceleration']:.0f} "
                f"(PID {row['pid_max_acceleration']}, unlimited PID {row['pid_unlimited_max_acceleration']}), "
                f"{row['steps']} steps in {row['wall_time']:.0f} s, curriculum "
                f"{row['curriculum_goals']} goals",
                flush=True,
            )
    for task in args.tasks:
        rs = [r for r in rows if r["task"] == task]
        lines = [
            f"# Learning: {task}, variant {args.variant} {reward or ''}, budget {args.budget} steps / {args.max_time} s",
            "",
            "| seed | success | time to goal [s] | PID [s] | unlimited PID [s] | max acc | PID max acc | unlimited PID max acc | steps | wall [s] | steps/s | curriculum goals |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for r in rs:
            lines.append(
                f"| {r['seed']} | {r['success']} | {r['time_to_goal']} | {r['pid_time_to_goal']} | "
                f"{r['pid_unlimited_time_to_goal']} | {r['max_acceleration']:.0f} | "
                f"{r['pid_max_acceleration']} | {r['pid_unlimited_max_acceleration']} | {r['steps']} | "
                f"{r['wall_time']:.0f} | {r['steps_per_s']:.0f} | {r['curriculum_goals']} |"
            )
        ok = sum(r["success"] for r in rs)
        lines += [
            "",
            f"{ok}/{len(rs)} seeds reach the goal without collision (curriculum finished).",
        ]
        for key, label in (
            ("pid", "the PID tuned within the acceleration limits"),
            ("pid_unlimited", "the unlimited PID"),
        ):
            fast = sum(r[f"faster_than_{key}"] for r in rs)
            smooth = sum(r[f"smoother_than_{key}"] for r in rs)
            both = sum(r[f"faster_than_{key}"] and r[f"smoother_than_{key}"] for r in rs)
            lines.append(
                f"Against {label}: {fast}/{len(rs)} faster, {smooth}/{len(rs)} lower maximum "
                f"acceleration, {both}/{len(rs)} both."
            )
        lines += [
            "",
            "Trade-off frontier (obstacles ignored; `reach_time_bound`): the smallest acceleration "
            "cap under which any controller reaches the goal radius as fast as the method did, "
            f"and the velocity-only bound {rs[0]['reach_bound'] if rs else '-'} s:",
            "",
            "| seed | RL: max acc / needed | PID: max acc / needed | unlimited PID: max acc / needed |",
            "|---|---|---|---|",
        ]
        for r in rs:
            cells = []
            for key in ("", "pid_", "pid_unlimited_"):
                a, f = r[f"{key}max_acceleration"], r[f"{key}frontier_acceleration"]
                cells.append("-" if a is None or f is None else f"{a:.0f} / {f:.0f}")
            lines.append(f"| {r['seed']} | " + " | ".join(cells) + " |")
        text = "\n".join(lines) + "\n"
        (out / f"learning_{task}_{stem}.md").write_text(text)
        print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
