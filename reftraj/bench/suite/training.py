"""The steps the cells share: a training run in the cell's work folder, a method on a task.

A training cell trains as ``reftraj run`` does (the task file's settings under the suite's
budget, seed and plant) and checkpoints itself in the cell's work folder (:data:`WORK`, set by
:func:`~reftraj.bench.suite.cells.run_cell`), so a cell stopped mid-training continues from its
checkpoint when it runs again.
"""

from __future__ import annotations

import contextvars
import shutil
from pathlib import Path as FsPath
from typing import Any

import numpy as np

__all__ = ["WORK", "run_method", "run_training", "task_and_reference", "train_config", "train_on"]

#: The running cell's work folder (:attr:`Cell.work_dir`), for its training's checkpoints.
WORK: contextvars.ContextVar[str | None] = contextvars.ContextVar("work_dir", default=None)


def train_config(s: dict[str, Any], seed: int, plant: str, variant_name: str = "full") -> Any:
    """The TrainConfig of ``variant_name`` under the suite's budget, ``seed`` and ``plant``."""
    from dataclasses import replace

    from reftraj.learners.train import TrainConfig, variant

    base = TrainConfig(
        total_steps=int(s["train_steps"]),
        seed=seed,
        max_wall_time=float(s["max_time"]) or None,
        eval_every=int(s["eval_every"]),  # checkpoints: TrainConfig's cadence (a minute)
    )
    return variant(variant_name, replace(base, env=replace(base.env, plant=plant)))


def train_on(
    task: Any, path: Any, s: dict[str, Any], seed: int, plant: str, variant_name: str
) -> tuple[Any, bool]:
    """Train ``variant_name`` on ``task`` along ``path`` (see :func:`run_training`).

    As ``reftraj run`` trains it (:func:`reftraj.run.training_config`): the task file's
    settings (episode length, ``[training.*]``, a goal region) under the suite's budget, seed,
    plant, wall-time limit and evaluation cadence.
    """
    from dataclasses import replace

    from reftraj.run import run_settings, training_config, training_env
    from reftraj.tasks import available_tasks, resolve_task

    # the registered task's file (its settings), holding the very task the cell evaluates on
    # (the frontier's has capped limits)
    tf = replace(resolve_task(task.name if task.name in available_tasks() else task), task=task)
    base = run_settings(
        tf,
        overrides=None,
        budget=int(s["train_steps"]),
        seed=seed,
        plant=plant,
        progress=False,
        max_wall_time=float(s["max_time"]) or None,
        checkpoint_every=None,
        checkpoint_seconds=None,
    )
    cfg = training_config(tf, replace(base, eval_every=int(s["eval_every"])), variant_name)
    return run_training(training_env(tf, path, cfg, seed), cfg)


def run_training(env: Any, cfg: Any) -> tuple[Any, bool]:
    """Train in the cell's work folder, continuing its checkpoint when there is one.

    Returns the TrainResult and whether it continued a checkpoint.

    Training turns Ctrl-C and SIGTERM into a stop at the next episode boundary (with a
    checkpoint); a cell must not record such a run as finished, so the interruption goes on as a
    KeyboardInterrupt, and the cell continues from the checkpoint when it runs again. A
    checkpoint that cannot be resumed (corrupted, another configuration) is dropped.
    """
    from reftraj.errors import CheckpointError
    from reftraj.learners.train import train

    work = WORK.get()
    resume = False
    if work is None:
        res = train(env, cfg)
    else:
        resume = (FsPath(work) / "checkpoint.pt").is_file()
        try:
            res = train(env, cfg, work, resume=resume)
        except CheckpointError:
            if not resume:
                raise
            shutil.rmtree(work, ignore_errors=True)
            resume = False
            res = train(env, cfg, work)
    if res.interrupted:
        raise KeyboardInterrupt(f"training interrupted at step {res.steps}")
    return res, resume


def run_method(
    method: str, task: Any, path: Any, s: dict[str, Any], seed: int, plant: str
) -> tuple[Any, dict[str, Any]]:
    """Run ``method`` (a baseline, ``optimal`` or ``rl``) on ``plant``: its MethodResult, facts."""
    from reftraj.bench.methods import evaluate_policy_method, run_baseline

    paper = plant == "velocity"
    steps = int(s.get("max_steps", 1000))  # the rollout's step budget
    if method != "rl":
        res = run_baseline(method, task, path, steps, plant=plant, paper=paper)
        if method != "optimal":
            return res, {}
        return res, {  # OptimumResult.summary(): optimized, or the Ruckig start returned
            "optimized": res.details.get("optimized"),
            "optimum_at_bound": res.details.get("at_bound"),
            "optimum_source": res.details.get("source"),
            "optimum_cpu_time": res.details.get("cpu_time"),
        }
    res, resumed = train_on(task, path, s, seed, plant, "full")
    facts = {
        "train_steps": res.steps,
        "wall_time": res.wall_time,
        "resumed_training": resumed,
    }
    ev = evaluate_policy_method(
        res.policy(), task, "rl", path, steps, details=facts, plant=plant, paper=paper
    )
    return ev, facts


def task_and_reference(task_name: str, seed: int) -> tuple[Any, Any]:
    """The registered task ``task_name`` and its reference path planned with ``seed``."""
    from reftraj.planning.reference import plan_reference
    from reftraj.tasks import make_task

    task = make_task(task_name)
    return task, plan_reference(task, np.random.default_rng(seed)).path
