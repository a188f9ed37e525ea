"""The main job: plan, train, evaluate against the baselines, write a report folder.

``reftraj run bookshelf-1`` (or :func:`run_task`) does, for one task:

1. plan the reference: RRT-Connect + shortcutting, seeded;
2. train the paper's full TD3 variant on it for ``budget`` env steps on the chosen plant
   (default ``"acceleration"``: the velocity follows the command within the arm's acceleration
   limits; checkpointed; Ctrl-C leaves a resumable checkpoint, ``--resume`` continues it
   exactly); the kept policy is the fastest *verified* one;
3. evaluate the greedy policy and the baselines (tuned PID, Ruckig stop/blend) through the same
   ``rollout``, ``metrics`` and independent verifier, every motion ending at rest at the goal
   (the policy and the PID hand over to the finisher, Ruckig to rest);
4. evaluate the baselines once more as the paper did (velocity plant, until the goal radius),
   for the second, labelled table;
5. write ``out/report.md`` (the executable table first, then the paper's), ``out/results.json``
   (every row with its verdict), ``out/trajectories/<method>.npz`` and ``.csv`` (the executed
   motion at the control rate, ready for a 3.5 ms position controller) and
   ``<method>.verdict.json``, ``out/reference.npy``, ``out/policy.pt`` (the evaluated policy;
   ``reftraj.learners.load_policy`` reads it), ``out/train/`` (checkpoint with the trained
   policy, ``log.jsonl``, ``log.csv``, ``eval.jsonl``) and ``out/config.json``.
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
from reftraj.bench.methods import (
    MethodResult,
    baselines_for,
    evaluate_policy_method,
    paper_table,
    results_table,
    run_baseline,
)
from reftraj.errors import ConfigError
from reftraj.learners.checkpoint import save_policy
from reftraj.learners.train import TrainConfig, TrainResult, make_env_for_task, train, variant
from reftraj.planning.reference import plan_reference
from reftraj.sim import DEFAULT_PLANT
from reftraj.tasks import make_task

__all__ = ["DEFAULT_BUDGET", "RunReport", "run_task"]

#: Default training budget [env steps] of the main job: 300k steps, the issue's budget for
#: BookShelf task 1 on the acceleration plant (training alone takes about 5-7 minutes on 2 cores;
#: the measured figures and how many seeds learn a verified motion are in README.md).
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
    baselines: tuple[str, ...] | None = None,
    max_wall_time: float | None = None,
    plant: str = DEFAULT_PLANT,
    paper_table: bool = True,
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
        baselines: which baselines to evaluate (default: those of the plant,
            :func:`reftraj.bench.methods.baselines_for`).
        max_wall_time: stop training after this many seconds (then evaluate what was learnt).
        plant: the simulator plant of training and evaluation (:data:`reftraj.sim.PLANTS`).
        paper_table: also evaluate the baselines as the paper did (velocity plant, until the
            goal radius) for the report's second table.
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
    from dataclasses import replace

    base = TrainConfig(
        total_steps=budget, seed=seed, progress=progress, max_wall_time=max_wall_time
    )
    base = replace(base, env=replace(base.env, plant=plant))
    cfg = variant(variant_name, base)
    methods = baselines if baselines is not None else baselines_for(plant)
    task = make_task(task_name)
    t0 = time.perf_counter()
    ref = plan_reference(task, np.random.default_rng(seed))
    plan_time = time.perf_counter() - t0
    env = make_env_for_task(task, ref.path, cfg)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(
        out / "config.json",
        json.dumps(
            {
                "task": task_name,
                "seed": seed,
                "variant": variant_name,
                "plant": plant,
                "train": cfg.to_dict(),
            },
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
            f"--plant {plant} --resume`.\n",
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
    results = [run_baseline(m, task, ref.path, plant=plant) for m in methods]
    rl = evaluate_policy_method(
        result.policy(),
        task,
        f"rl-{variant_name}",
        reference=ref.path,
        details={"steps": result.steps, "wall_time": result.wall_time},
        plant=plant,
    )
    results.insert(0, rl)
    paper: list[MethodResult] = []
    if paper_table:
        paper = [
            run_baseline(m, task, ref.path, plant="velocity", paper=True)
            for m in baselines_for("velocity")
        ]
    _write_trajectories(out, task_name, results)
    _write_report(out, task_name, seed, budget, ref, plan_time, cfg, result, results, paper)
    return RunReport(out, results, result, False)


def _write_trajectories(out: FsPath, task_name: str, results: list[MethodResult]) -> None:
    """``trajectories/<method>.npz``, ``.csv`` and ``.verdict.json`` for every method with a
    motion; each file records the command, the commit and the date that made it."""
    folder = out / "trajectories"
    folder.mkdir(parents=True, exist_ok=True)
    stamp = provenance()
    for r in results:
        if r.trajectory is None or r.metrics is None:
            continue
        meta = {"method": r.method, "task": task_name, "plant": r.metrics.plant, **stamp}
        r.trajectory.save(folder / f"{r.method}.npz", metadata=meta)
        names = make_task(task_name).robot.joint_names
        r.trajectory.write_csv(folder / f"{r.method}.csv", names)
        verdict = r.metrics.verdict.to_dict() if r.metrics.verdict is not None else None
        atomic_write_text(
            folder / f"{r.method}.verdict.json",
            json.dumps({**meta, "verdict": verdict}, indent=2, default=_json_default),
        )


def provenance() -> dict[str, str]:
    """The command line, the git commit (or "unknown") and the UTC date, for result files."""
    import datetime
    import subprocess
    import sys

    try:
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            check=True,
            cwd=FsPath(__file__).parent,
            timeout=10,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        commit = "unknown"
    return {
        "command": " ".join(sys.argv),
        "commit": commit,
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
    }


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
    paper: list[MethodResult],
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
        f"Last greedy evaluation: verified {last.get('eval_verified', math.nan):.2f}, time to "
        f"rest {last.get('eval_time_to_rest', math.nan):.3f} s; paper's success "
        f"{last.get('eval_success', math.nan):.2f}, time to goal radius "
        f"{last.get('eval_time_to_goal', math.nan):.3f} s.",
        "",
        f"## Executable motions (plant `{cfg.env.plant}`, every motion checked by the "
        "independent verifier)",
        "",
        results_table(results),
        "Verified: rest to rest, start and goal exact, within the limits of the plant's "
        "constraint set (velocity plant: position and velocity; acceleration plant: also "
        "acceleration; jerk plant: also jerk), collision-free along the whole motion "
        "(certified between samples). Time to rest: the first sample from which the robot "
        "stays at rest exactly at the goal; rest bound: the shortest rest-to-rest time within "
        "the velocity and acceleration limits, obstacles ignored. Limit ratios: max |x_i| / "
        "limit_i over the whole motion, from the positions' finite differences. The learnt "
        "policy and the PID hand over to the finisher (Ruckig to rest at the goal); Ruckig "
        "plans to rest itself.",
        "",
    ]
    if paper:
        lines += [
            "## The paper's yardstick (velocity plant, until the goal radius)",
            "",
            "Not executable motions: the paper's simulator applies every velocity command "
            "exactly, so these motions need not respect the acceleration limits and do not stop "
            "at the goal; the time is the first entry into the goal radius "
            f"({make_task(task_name).goal_radius} rad). rrt-pid is tuned within the "
            "acceleration limits, rrt-pid-unlimited is not.",
            "",
            paper_table(paper),
        ]
    lines += [
        "Files: `trajectories/<method>.npz` / `.csv` (the executed motions, every 3.5 ms) and "
        "`<method>.verdict.json`, `policy.pt` (the evaluated policy: "
        "`reftraj.learners.load_policy`), `train/checkpoint.pt` (full training state), "
        "`train/log.csv`, `train/log.jsonl`, `train/eval.jsonl`, `reference.npy`, "
        "`results.json`, `config.json`.",
        "",
    ]
    atomic_write_text(out / "report.md", "\n".join(lines))
    payload = [{**r.row(), "details": r.details} for r in results]
    payload += [{**r.row(), "details": r.details, "yardstick": "paper"} for r in paper]
    atomic_write_text(out / "results.json", json.dumps(payload, indent=2, default=_json_default))


def _json_default(x: Any) -> Any:
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    return str(x)
