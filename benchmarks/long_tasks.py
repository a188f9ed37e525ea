"""Long tasks: does the learner solve a task whose reference is long (>= 7 rad, >= 2 s)?

Run: ``python benchmarks/long_tasks.py --curriculum paper --seeds 0 [--budget 300000]
[--action-repeat 1] [--factor 2] [--max-steps N] [--residual S [--residual-speed V]]
[--demonstrations N] [--goal-distance joint|reference] [--out benchmarks/results]``.

The task (built here, in code): the UR5 (``Robot.load("ur5")``) in front of the paper's
bookcase (:func:`reftraj.tasks.bookshelf.bookshelf_scene`, which the UR5 reaches where it
stands), from the tool inside the top-left cube to the tool inside the middle-right cube. The
straight joint line collides; the reference (RRT + shortcut, seed 0) is 8.2 rad long and its
Ruckig motion takes 2.46 s (703 steps of 3.5 ms: the paper's 300-step episode cannot fit it).
Both configurations have >= 19 mm of clearance.

For every seed: train the full variant on the acceleration plant with the chosen curriculum
(``paper``: the paper's; ``reference``: goals along the reference, collisions never free), the
chosen action repeat and episode length (default: from the reference, ``factor`` x its Ruckig
time), then evaluate the kept policy handed over to the finisher beside the PID and Ruckig on the
same reference, the CasADi optimum (``optimal``, not tied to the reference) and, with
``--residual``, the residual's follower alone, all judged by the verifier. Appends a row per run to ``long_tasks.jsonl`` and
writes ``long_tasks.md`` from all rows (command, commit and date in each row).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path as FsPath
from typing import Any

sys.path.insert(0, str(FsPath(__file__).resolve().parents[1]))

BASELINES = ("rrt-pid", "rrt-ruckig-stop", "rrt-ruckig-blend", "optimal")
#: the top-left and the middle-right cube of the bookcase, the UR5's tool0 ~5-8 cm inside [rad]
UR5_TOP_LEFT = (-2.339, -1.722, 1.646, -2.465, -1.026, -0.496)
UR5_MIDDLE_RIGHT = (-1.193, -1.441, 1.674, -1.55, 3.119, 0.429)


def ur5_long_task() -> Any:
    """The UR5 in front of the bookcase, top-left cube to middle-right cube (a long reference)."""
    import numpy as np

    from reftraj import Robot
    from reftraj.tasks.bookshelf import bookshelf_scene
    from reftraj.tasks.task import Task

    return Task(
        "ur5-bookshelf-long",
        Robot.load("ur5"),
        bookshelf_scene(),
        np.array(UR5_TOP_LEFT),
        np.array(UR5_MIDDLE_RIGHT),
        description="UR5, bookcase top-left cube to middle-right cube (8 rad, 2.5 s reference)",
    )


def run_one(args: argparse.Namespace, seed: int) -> dict[str, Any]:
    from dataclasses import asdict, replace

    import numpy as np
    import torch

    torch.set_num_threads(1)
    from reftraj.bench.methods import evaluate_policy_method, run_baseline
    from reftraj.env.episode_length import reference_time
    from reftraj.learners.train import TrainConfig, make_env_for_task, train, variant
    from reftraj.planning.reference import plan_reference

    task = ur5_long_task()
    ref = plan_reference(task, np.random.default_rng(seed))
    base = TrainConfig(
        total_steps=args.budget,
        seed=seed,
        eval_every=args.eval_every,
        max_wall_time=args.max_time,
        demonstrations=args.demonstrations,
    )
    env_kw: dict[str, Any] = {
        "plant": "acceleration",
        "max_steps": args.max_steps,
        "episode_factor": args.factor,
    }
    if args.action_repeat != 1:
        env_kw["action_repeat"] = args.action_repeat
    if args.residual > 0.0:
        env_kw.update(
            residual=args.residual,
            residual_speed=args.residual_speed,
            residual_lookahead=args.residual_lookahead,
        )
    env_cfg = replace(base.env, **env_kw)
    if args.curriculum != "paper":
        from reftraj.env.curriculum import CurriculumConfig

        env_cfg = replace(env_cfg, curriculum=CurriculumConfig(kind=args.curriculum))
    if args.goal_distance != "joint":
        env_cfg = replace(env_cfg, reward=replace(env_cfg.reward, goal_distance=args.goal_distance))
    cfg = variant("full", replace(base, env=env_cfg))
    env = make_env_for_task(task, ref.path, cfg)
    t0 = time.perf_counter()
    out_dir = None if args.log_dir is None else FsPath(args.log_dir) / f"seed{seed}"
    res = train(env, cfg, out_dir=out_dir)
    wall = time.perf_counter() - t0
    rl = evaluate_policy_method(res.policy(), task, "rl", reference=ref.path, max_steps=3000)
    others = {n: run_baseline(n, task, ref.path, max_steps=3000) for n in BASELINES}
    spec = env.unwrapped.residual_spec()
    if spec is not None:  # the residual's follower alone (a zero correction), same finisher
        others["follower"] = evaluate_policy_method(
            spec.follower(), task, "follower", ref.path, max_steps=3000
        )
    hist = res.history
    row: dict[str, Any] = {
        "task": task.name,
        "seed": seed,
        "curriculum": args.curriculum,
        "curriculum_config": asdict(cfg.env.curriculum),
        "goal_distance": cfg.env.reward.goal_distance,
        "demonstrations": cfg.demonstrations,
        "residual": cfg.env.residual,
        "residual_speed": cfg.env.residual_speed,
        "residual_lookahead": cfg.env.residual_lookahead,
        "interrupted": res.interrupted,
        "action_repeat": args.action_repeat,
        "gamma": getattr(getattr(res.learner, "config", None), "gamma", None),
        "episode_factor": args.factor,
        "max_steps": env.max_steps,
        "reference_length": float(
            np.linalg.norm(np.diff(ref.path.waypoints, axis=0), axis=1).sum()
        ),
        "reference_ruckig_time": reference_time(task, ref.path),
        "steps": res.steps,
        "wall_time": wall,
        "episodes": len(hist),
        "goals_reached": sum(1 for h in hist if h["reached"]),
        "clean_successes": sum(1 for h in hist if h["success"]),
        "clean_from_start": sum(1 for h in hist if h["success"] and h["from_start"]),
        "curriculum_finished": res.curriculum.finished,
        "furthest_goal": max((h.get("goal_fraction", 1.0) for h in hist), default=None),
        # where the goal lay along the reference, at the first episode past every 25k steps
        "goal_fraction_trace": [
            (h["step"], h["goal_fraction"])
            for i, h in enumerate(hist)
            if "goal_fraction" in h
            and (i == 0 or h["step"] // 25_000 > hist[i - 1]["step"] // 25_000)
        ],
        "evals_success": sum(1 for e in res.evaluations if e["eval_success"] > 0),
        "evals_verified": sum(1 for e in res.evaluations if e.get("eval_verified") == 1.0),
        "first_verified_step": next(
            (e["step"] for e in res.evaluations if e.get("eval_verified") == 1.0), None
        ),
        "rest_bound": task.rest_time_bound(0.0035),
    }
    for key, r in (("rl", rl), *others.items()):
        m = r.metrics
        row[f"{key}_verified"] = bool(m is not None and m.success)
        row[f"{key}_time_to_rest"] = m.time_to_rest if m is not None and m.success else None
        row[f"{key}_error"] = r.details.get("error")
    return {**row, "evaluations": res.evaluations}


def _f(x: Any, digits: int = 3) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


def _retreat(row: dict[str, Any]) -> str:
    """The retreat rate of a curriculum along the reference (rows made before it existed: 0)."""
    if row["curriculum"] != "reference":
        return "-"
    return f"{(row.get('curriculum_config') or {}).get('retreat_rate', 0.0):g}"


def _residual(row: dict[str, Any]) -> str:
    """The residual scale and its follower's speed (rows made before it existed: none)."""
    s = row.get("residual") or 0.0
    return "-" if s <= 0.0 else f"{s:g} ({row['residual_speed']:g})"


def render(rows: list[dict[str, Any]], out: FsPath) -> None:
    lines = [
        "# Long tasks: the UR5 bookcase task, reference >= 7 rad and >= 2 s",
        "",
        "Made by `benchmarks/long_tasks.py` (each row: its command, commit and date in "
        "`long_tasks.jsonl`). Acceleration plant, full variant. Time to rest [s] of verified "
        "motions (rest to rest within the limits, collision-free); '-': not verified.",
        "",
        "| curriculum (retreat rate) | goal distance | demos | residual (follower speed) | repeat "
        "| gamma | episode [steps] | seed | "
        "steps | wall [s] | goals reached | clean successes (from start) | furthest goal | "
        "curriculum finished | evals verified | RL | follower alone | PID | Ruckig stop "
        "| Ruckig blend | optimum | bound | reference [rad] / Ruckig [s] |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['curriculum']} ({_retreat(r)}) | {r.get('goal_distance', 'joint')} "
            f"| {r.get('demonstrations', 0)} | {_residual(r)} "
            f"| {r['action_repeat']} | {r.get('gamma', 0.9):g} "
            f"| {r['max_steps']} | {r['seed']} | "
            f"{r['steps']} | {r['wall_time']:.0f} | {r['goals_reached']} | "
            f"{r['clean_successes']} ({r['clean_from_start']}) | "
            f"{_f(r.get('furthest_goal'), 2)} | {r['curriculum_finished']} | "
            f"{r['evals_verified']}/{len(r['evaluations'])} | {_f(r['rl_time_to_rest'])} | "
            f"{_f(r.get('follower_time_to_rest'))} | "
            f"{_f(r['rrt-pid_time_to_rest'])} | {_f(r['rrt-ruckig-stop_time_to_rest'])} | "
            f"{_f(r['rrt-ruckig-blend_time_to_rest'])} | {_f(r.get('optimal_time_to_rest'))} "
            f"| {r['rest_bound']:.3f} | "
            f"{r['reference_length']:.2f} / {r['reference_ruckig_time']:.3f} |"
        )
    (out / "long_tasks.md").write_text("\n".join(lines) + "\n")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--curriculum", default="paper", choices=["paper", "reference"])
    ap.add_argument("--seeds", nargs="*", type=int, default=[0])
    ap.add_argument("--budget", type=int, default=300_000)
    ap.add_argument("--max-time", type=float, default=None)
    ap.add_argument("--action-repeat", type=int, default=1)
    ap.add_argument("--goal-distance", default="joint", choices=["joint", "reference"])
    ap.add_argument("--demonstrations", type=int, default=0, help="TrainConfig.demonstrations")
    ap.add_argument("--residual", type=float, default=0.0, help="EnvConfig.residual (0: off)")
    ap.add_argument("--residual-speed", type=float, default=0.7, help="EnvConfig.residual_speed")
    ap.add_argument(
        "--residual-lookahead", type=float, default=0.3, help="EnvConfig.residual_lookahead [rad]"
    )
    ap.add_argument("--factor", type=float, default=2.0)
    ap.add_argument("--max-steps", type=int, default=None, help="default: from the reference")
    ap.add_argument("--eval-every", type=int, default=10_000)
    ap.add_argument("--render", action="store_true", help="only rewrite the table")
    ap.add_argument("--log-dir", default=None, help="train's out_dir (logs, checkpoints)")
    ap.add_argument("--out", default=str(FsPath(__file__).resolve().parent / "results"))
    args = ap.parse_args(argv)
    from reftraj.run import provenance

    out = FsPath(args.out)
    out.mkdir(parents=True, exist_ok=True)
    jsonl = out / "long_tasks.jsonl"
    if not args.render:
        stamp = {**provenance(), "command": " ".join(["benchmarks/long_tasks.py", *sys.argv[1:]])}
        for seed in args.seeds:
            row = {**run_one(args, seed), **stamp}
            with jsonl.open("a") as fh:
                fh.write(json.dumps(row) + "\n")
            print(
                f"{row['curriculum']} repeat {row['action_repeat']} seed {seed}: RL verified "
                f"{row['rl_verified']} ({row['rl_time_to_rest']} s; Ruckig blend "
                f"{row['rrt-ruckig-blend_time_to_rest']}), goals {row['goals_reached']}, clean "
                f"{row['clean_successes']}, {row['steps']} steps in {row['wall_time']:.0f} s",
                flush=True,
            )
    rows = [json.loads(line) for line in jsonl.read_text().splitlines() if line.strip()]
    render(rows, out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
