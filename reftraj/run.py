"""The main job: plan, train, evaluate against the baselines, write a report folder.

``reftraj run bookshelf-1`` (or :func:`run_task`) does, for one task:

1. plan the reference: RRT-Connect + shortcutting, seeded;
2. train the paper's full TD3 variant on it for ``budget`` env steps (checkpointed; Ctrl-C
   leaves a resumable checkpoint, ``--resume`` continues it exactly);
3. evaluate the greedy policy and the baselines (tuned PID, Ruckig stop/blend, unlimited PID)
   through the same ``rollout`` and ``metrics``;
4. write ``out/report.md`` (the table), ``out/results.json``, ``out/reference.npy``,
   ``out/policy.pt`` (the evaluated policy; ``reftraj.learners.load_policy`` reads it),
   ``out/train/`` (checkpoint with the trained policy, ``log.jsonl``, ``log.csv``,
   ``eval.jsonl``) and ``out/config.json``.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path as FsPath
from typing import Any

import numpy as np

from reftraj._io import atomic_write_bytes, atomic_write_text
from reftraj.bench.methods import BASELINES, MethodResult, evaluate, results_table, run_baseline
from reftraj.errors import ConfigError
from reftraj.learners.checkpoint import save_policy
from reftraj.learners.train import TrainConfig, TrainResult, make_env_for_task, train, variant
from reftraj.planning.reference import plan_reference
from reftraj.tasks import make_task

__all__ = ["DEFAULT_BUDGET", "RunReport", "run_task"]

#: Default training budget [env steps] of the main job: 300k steps took 320-390 s per seed on
#: BookShelf task 1 on a 2-core machine, two seeds at a time (benchmarks/learning.py), and every
#: seed's greedy policy reached the goal without collision.
DEFAULT_BUDGET = 300_000


@dataclass
class RunReport:
    """What :func:`run_task` produced."""

    out_dir: FsPath
    results: list[MethodResult]
    train: TrainResult
    interrupted: bool

    @property
    def markdown(self) -> str:
        return (self.out_dir / "report.md").read_text()


def run_task(
    task_name: str,
    out_dir: str | FsPath,
    budget: int = DEFAULT_BUDGET,
    seed: int = 0,
    resume: bool = False,
    variant_name: str = "full",
    progress: bool = True,
    baselines: tuple[str, ...] = BASELINES,
    max_wall_time: float | None = None,
) -> RunReport:
    """Run the main job for one registered task (see the module docstring).

    Args:
        task_name: a registered task (``reftraj tasks`` lists them).
        out_dir: the report folder (created; an existing run there is resumed only with
            ``resume``).
        budget: training env steps, >= 1.
        seed: the one seed (planner, env, learner).
        resume: continue an interrupted run in ``out_dir``.
        variant_name: one of :data:`reftraj.learners.train.VARIANTS`.
        progress: show progress.
        baselines: which baselines to evaluate.
        max_wall_time: stop training after this many seconds (then evaluate what was learnt).
    """
    if budget < 1:
        raise ConfigError(
            f"budget must be >= 1 env step, got {budget}", input="budget", value=budget
        )
    out = FsPath(out_dir)
    if (
        out.exists()
        and any(out.iterdir())
        and not resume
        and (out / "train" / "checkpoint.pt").exists()
    ):
        raise ConfigError(
            f"{out} already holds a run; pass resume=True (--resume) to continue it or choose "
            "another folder",
            input="out_dir",
        )
    cfg = variant(
        variant_name,
        TrainConfig(total_steps=budget, seed=seed, progress=progress, max_wall_time=max_wall_time),
    )
    task = make_task(task_name)
    t0 = time.perf_counter()
    ref = plan_reference(task, np.random.default_rng(seed))
    plan_time = time.perf_counter() - t0
    env = make_env_for_task(task, ref.path, cfg)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(
        out / "config.json",
        json.dumps(
            {"task": task_name, "seed": seed, "variant": variant_name, "train": cfg.to_dict()},
            indent=2,
            default=str,
        ),
    )
    result = train(env, cfg, out / "train", resume=resume)
    if result.interrupted:
        atomic_write_text(
            out / "report.md",
            f"# {task_name}: interrupted at step {result.steps} of {budget}\n\n"
            f"Resume with `reftraj run {task_name} --out {out} --seed {seed} --budget {budget} "
            "--resume`.\n",
        )
        return RunReport(out, [], result, True)
    import io

    buf = io.BytesIO()
    np.save(buf, ref.path.waypoints)
    atomic_write_bytes(out / "reference.npy", buf.getvalue())
    policy_state = result.best_policy_state
    if policy_state is None and hasattr(result.learner, "policy_state"):
        policy_state = result.learner.policy_state()
    if policy_state is not None:
        save_policy(out / "policy.pt", cfg.learner, policy_state)
    results = [run_baseline(m, task, ref.path) for m in baselines]
    rl = evaluate(
        result.policy(),
        task,
        f"rl-{variant_name}",
        reference=ref.path,
        details={"steps": result.steps, "wall_time": result.wall_time},
    )
    results.insert(0, rl)
    _write_report(out, task_name, seed, budget, ref, plan_time, cfg, result, results)
    return RunReport(out, results, result, False)


def _write_report(
    out: FsPath,
    task_name: str,
    seed: int,
    budget: int,
    ref: Any,
    plan_time: float,
    cfg: TrainConfig,
    result: TrainResult,
    results: list[MethodResult],
) -> None:
    hist = result.history
    succ = [h for h in hist if h["success"]]
    last = result.evaluations[-1] if result.evaluations else {}
    lines = [
        f"# reftraj run: {task_name}",
        "",
        f"Seed {seed}; training budget {budget} env steps, done {result.steps} in "
        f"{result.wall_time:.0f} s ({result.steps / max(result.wall_time, 1e-9):.0f} steps/s, "
        "updates included).",
        "",
        f"Reference: RRT-Connect + shortcut, {len(ref.path)} waypoints, length "
        f"{ref.path.length():.3f} rad (before shortcutting {ref.raw_path.length():.3f} rad), "
        f"planned in {1000 * plan_time:.1f} ms.",
        "",
        f"Training: {len(hist)} episodes, {len(succ)} reached the goal without collision; "
        f"curriculum at {result.env.curriculum.goals_reached} goals (radius "
        f"{result.env.goal_radius:.3f} rad, collision weight {result.env.collision_weight:.1f}).",
        f"Last greedy evaluation: success {last.get('eval_success', math.nan):.2f}, time to goal "
        f"{last.get('eval_time_to_goal', math.nan):.3f} s.",
        "",
        "## Methods (same simulator, same metrics; goal radius "
        f"{make_task(task_name).goal_radius} rad)",
        "",
        results_table(results),
        "Time to goal: first step within the goal radius. Accelerations over the steps up to the "
        "goal. rrt-pid is tuned within the robot's acceleration limits; rrt-pid-unlimited is not.",
        "",
        "Files: `policy.pt` (the evaluated policy: `reftraj.learners.load_policy`), "
        "`train/checkpoint.pt` (full training state), `train/log.csv`, "
        "`train/log.jsonl`, `train/eval.jsonl`, `reference.npy`, `results.json`, `config.json`.",
        "",
    ]
    atomic_write_text(out / "report.md", "\n".join(lines))
    payload = [{**r.row(), "details": r.details} for r in results]
    atomic_write_text(out / "results.json", json.dumps(payload, indent=2, default=_json_default))


def _json_default(x: Any) -> Any:
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    return str(x)
