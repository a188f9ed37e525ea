"""Learning benchmark: does the full TD3 variant learn an executable motion, within the budget?

Run: ``python benchmarks/learning.py [--tasks bookshelf-1] [--seeds 0 1 2 3 4]
[--budget 300000] [--max-time 600] [--variant full] [--plant acceleration] [--jobs 2]
[--reward w9=-1e-3] [--tag NAME] [--out benchmarks/results]``.

``--tasks`` takes registered names or task files (a file's ``[episode]`` length is used, as
``reftraj run`` uses it; the registered paper tasks have the paper's 300 steps, the default).
For every task and seed: plan the reference with that seed, train (``reftraj.learners.train``)
on the plant (default ``acceleration``: the arm's published acceleration limits enforced), then
evaluate the kept policy (the fastest verified one) handed over to the finisher (Ruckig to rest
at the goal), beside the baselines on the same reference and plant: the PID tuned within the
limits (with the same finisher) and Ruckig (stop, blend). Every motion is judged by the
independent verifier; the yardstick is the time to rest at the goal, also as a ratio to the
obstacle-free rest-to-rest bound. Prints a row per run and writes ``learning_<task>_<stem>.md``
and ``.jsonl`` (rows are appended as runs finish, so a long run reports as it goes); each file
records the command, the commit and the date.

The issue's targets (acceleration plant, published limits): BookShelf 1, 5/5 seeds, <= 300k env
steps, kept policy verified with 0 violations and its time to rest <= RRT + shortcut + Ruckig
(blend); on the other tasks RL <= Ruckig on at least 5 of the 7 tasks.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path as FsPath
from typing import Any

BASELINES = ("rrt-pid", "rrt-ruckig-stop", "rrt-ruckig-blend")


def run_one(
    task_name: str,
    seed: int,
    budget: int,
    max_time: float | None,
    variant_name: str,
    eval_every: int = 10_000,
    reward: dict[str, float] | None = None,
    plant: str = "acceleration",
    arrival_speed: float | None = None,
    overrides: dict[str, dict[str, Any]] | None = None,
) -> dict[str, Any]:
    from dataclasses import replace

    import numpy as np
    import torch

    torch.set_num_threads(1)
    from reftraj.bench.methods import evaluate_policy_method, run_baseline
    from reftraj.learners.train import TrainConfig, make_env_for_task, train, variant
    from reftraj.planning.reference import plan_reference
    from reftraj.tasks import resolve_task

    tf = resolve_task(task_name)  # a registered name or a task file; its episode length
    task = tf.task
    ref = plan_reference(task, np.random.default_rng(seed))
    base = TrainConfig(total_steps=budget, seed=seed, max_wall_time=max_time, eval_every=eval_every)
    env_cfg = replace(
        base.env, plant=plant, arrival_speed=arrival_speed, **tf.episode.env_settings()
    )
    if reward:
        env_cfg = replace(env_cfg, reward=replace(env_cfg.reward, **reward))
    cfg = variant(variant_name, replace(base, env=env_cfg))
    if overrides:
        from reftraj.tasks.taskfile_overrides import apply_overrides

        cfg = apply_overrides(cfg, overrides, source="--set")
    env = make_env_for_task(task, ref.path, cfg)
    t0 = time.perf_counter()
    res = train(env, cfg)
    wall = time.perf_counter() - t0
    rl = evaluate_policy_method(res.policy(), task, "rl", reference=ref.path, plant=plant)
    others = {name: run_baseline(name, task, ref.path, plant=plant) for name in BASELINES}
    first = next(
        (e["step"] for e in res.evaluations if e.get("eval_verified") == 1.0 and e["step"] > 0),
        None,
    )
    row: dict[str, Any] = {
        "task": task.name,
        "seed": seed,
        "variant": variant_name,
        "plant": plant,
        "arrival_speed": arrival_speed,
        "reward": {k: getattr(cfg.env.reward, k) for k in ("w5", "w9")},
        "overrides": overrides or {},
        "steps": res.steps,
        "wall_time": wall,
        "steps_per_s": res.steps / wall,
        "curriculum_goals": res.curriculum.goals_reached,
        "curriculum_finished": res.curriculum.finished,
        "rest_bound": task.rest_time_bound(0.0035),
        "first_verified_step": first,
    }
    for key, r in (("rl", rl), *((n, o) for n, o in others.items())):
        m = r.metrics
        row[f"{key}_verified"] = bool(m is not None and m.success)
        row[f"{key}_time_to_rest"] = m.time_to_rest if m is not None and m.success else None
        row[f"{key}_time_to_goal"] = m.time_to_goal if m is not None else None
        row[f"{key}_acceleration_ratio"] = m.acceleration_ratio if m is not None else None
        row[f"{key}_jerk_ratio"] = m.jerk_ratio if m is not None else None
        row[f"{key}_violations"] = m.n_violations if m is not None else None
        row[f"{key}_min_clearance"] = m.min_clearance if m is not None else None
        row[f"{key}_error"] = r.details.get("error")
        fin = r.details.get("finisher") or {}
        row[f"{key}_switch_step"] = fin.get("switch_step")
        row[f"{key}_entry_time_to_rest"] = fin.get("entry_time_to_rest")
    t_rl = row["rl_time_to_rest"]
    for name in BASELINES:
        t_b = row[f"{name}_time_to_rest"]
        row[f"rl_le_{name}"] = bool(t_rl is not None and (t_b is None or t_rl <= t_b + 1e-9))
    return {**row, "evaluations": res.evaluations}


def _names(tasks: list[str]) -> list[str]:
    """The task names of ``--tasks`` (a task file's own name; the rows and files use it)."""
    from reftraj.tasks import resolve_task

    return [resolve_task(t).task.name for t in tasks]


def _f(x: Any, digits: int = 3) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tasks", nargs="*", default=["bookshelf-1"])
    ap.add_argument("--seeds", nargs="*", type=int, default=[0, 1, 2, 3, 4])
    ap.add_argument("--budget", type=int, default=300_000)
    ap.add_argument("--max-time", type=float, default=600.0)
    ap.add_argument("--variant", default="full")
    ap.add_argument("--plant", default="acceleration", choices=["acceleration", "velocity", "jerk"])
    ap.add_argument(
        "--arrival-speed",
        type=float,
        default=None,
        help="EnvConfig.arrival_speed: the goal counts only below this fraction of the speed "
        "limits (the agent learns to arrive slowly); default None, the paper's",
    )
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
    ap.add_argument(
        "--set",
        nargs="*",
        default=[],
        metavar="SECTION.FIELD=VALUE",
        help="any training setting, as a task file's [training.<section>] sets it (sections env, "
        "reward, curriculum, td3, train; VALUE a TOML value), e.g. td3.gamma=0.98 "
        "env.action_repeat=4 curriculum.kind='\"reference\"'",
    )
    ap.add_argument("--tag", default="", help="suffix of the result file names")
    ap.add_argument(
        "--render",
        action="store_true",
        help="train nothing: only write the tables again from the rows already in the files",
    )
    ap.add_argument("--out", default=str(FsPath(__file__).resolve().parent / "results"))
    args = ap.parse_args(argv)
    reward: dict[str, float] = {}
    for item in args.reward:
        key, sep, value = item.partition("=")
        if not sep:
            ap.error(f"--reward expects W=VALUE, got {item!r}")
        reward[key] = float(value)
    from reftraj.tasks.taskfile_overrides import parse_override_items

    overrides = parse_override_items(args.set)
    stem = f"{args.variant}_{args.plant}" + (f"_{args.tag}" if args.tag else "")
    if args.arrival_speed is not None:
        stem += f"_arrival{args.arrival_speed:g}"
    sys.path.insert(0, str(FsPath(__file__).resolve().parents[1]))
    from reftraj.run import provenance

    stamp = provenance()
    out = FsPath(args.out)
    out.mkdir(parents=True, exist_ok=True)
    jobs = [] if args.render else [(t, s) for t in args.tasks for s in args.seeds]
    rows: list[dict[str, Any]] = []
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        futs = {
            pool.submit(
                run_one,
                t,
                s,
                args.budget,
                args.max_time,
                args.variant,
                args.eval_every,
                reward,
                args.plant,
                args.arrival_speed,
                overrides,
            ): (
                t,
                s,
            )
            for t, s in jobs
        }
        for fut in futs:
            row = {**fut.result(), **stamp}
            rows.append(row)
            with (out / f"learning_{row['task']}_{stem}.jsonl").open("a") as fh:
                fh.write(json.dumps(row) + "\n")
            print(
                f"{row['task']} seed {row['seed']} ({row['plant']}): RL verified "
                f"{row['rl_verified']}, time to rest {row['rl_time_to_rest']} s (PID "
                f"{row['rrt-pid_time_to_rest']}, Ruckig stop {row['rrt-ruckig-stop_time_to_rest']},"
                f" blend {row['rrt-ruckig-blend_time_to_rest']}; bound {row['rest_bound']:.4f}), "
                f"{row['steps']} steps in {row['wall_time']:.0f} s, curriculum "
                f"{row['curriculum_goals']} goals",
                flush=True,
            )
    for task in _names(args.tasks):
        # every row of the result file (runs of other seeds appended earlier included), so
        # seeds run as separate invocations still give one table
        path = out / f"learning_{task}_{stem}.jsonl"
        rs = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
        rs.sort(key=lambda r: r["seed"])
        bound = rs[0]["rest_bound"] if rs else float("nan")
        lines = [
            f"# Learning: {task}, variant {args.variant}, plant {args.plant} {reward or ''}"
            f"{overrides or ''}, "
            f"budget {args.budget} steps / {args.max_time} s",
            "",
            "Made by: "
            + "; ".join(
                sorted({f"`{r['command']}` at commit {r['commit']} on {r['date']}" for r in rs})
            )
            + ".",
            "",
            "Time to rest at the goal [s] of verified motions (rest to rest, within the plant's "
            "limits, collision-free along the whole motion), and its ratio to the obstacle-free "
            f"rest-to-rest bound {bound:.4f} s. '-': not verified (reason in the .jsonl).",
            "",
            "| seed | RL | RL / bound | PID | Ruckig stop | Ruckig blend | RL <= blend | RL max acc / limit "
            "| RL max jerk / limit | RL clearance [mm] | time to goal radius RL / PID [s] "
            "| RL switch step (goal-ball-entry rule [s]) | steps "
            "| wall [s] | steps/s | curriculum goals | first verified eval step |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for r in rs:
            t = r["rl_time_to_rest"]
            clear = r["rl_min_clearance"]
            lines.append(
                f"| {r['seed']} | {_f(t, 4)} | {_f(None if t is None else t / bound, 2)} | "
                f"{_f(r['rrt-pid_time_to_rest'], 4)} | {_f(r['rrt-ruckig-stop_time_to_rest'], 4)} | "
                f"{_f(r['rrt-ruckig-blend_time_to_rest'], 4)} | {r['rl_le_rrt-ruckig-blend']} | "
                f"{_f(r['rl_acceleration_ratio'], 2)} | {_f(r['rl_jerk_ratio'], 2)} | "
                f"{_f(None if clear is None else 1000 * clear, 1)} | {_f(r['rl_time_to_goal'])} / "
                f"{_f(r['rrt-pid_time_to_goal'])} | {r['rl_switch_step']} "
                f"({_f(r['rl_entry_time_to_rest'])}) | {r['steps']} | {r['wall_time']:.0f} | "
                f"{r['steps_per_s']:.0f} | {r['curriculum_goals']} | {r['first_verified_step']} |"
            )
        ok = sum(r["rl_verified"] and r["rl_violations"] == 0 for r in rs)
        lines += ["", f"{ok}/{len(rs)} seeds: kept policy verified with 0 violations."]
        for name in BASELINES:
            n = sum(r[f"rl_le_{name}"] for r in rs)
            lines.append(f"RL time to rest <= {name}: {n}/{len(rs)} seeds.")
        text = "\n".join(lines) + "\n"
        (out / f"learning_{task}_{stem}.md").write_text(text)
        print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
