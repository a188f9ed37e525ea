"""The report writers of a run: trajectory files, plots and replay, ``report.md`` and provenance."""

from __future__ import annotations

import math
import shlex
from pathlib import Path as FsPath
from typing import TYPE_CHECKING, Any

from reftraj._io import atomic_write_text, json_dumps
from reftraj.run_folder import package_version

if TYPE_CHECKING:
    from reftraj.bench.methods import MethodResult
    from reftraj.learners.train import TrainConfig
    from reftraj.run import RunReport
    from reftraj.tasks import Task

__all__ = ["provenance"]


def _write_trajectories(out: FsPath, task: Task, results: list[MethodResult]) -> None:
    """Write the trajectory files of every method with a motion.

    ``trajectories/<method>.npz``, ``.csv`` and ``.verdict.json`` for every method with a
    motion; each file records the command, the commit and the date that made it.
    """
    folder = out / "trajectories"
    folder.mkdir(parents=True, exist_ok=True)
    stamp = provenance()
    for r in results:
        if r.trajectory is None or r.metrics is None:
            continue
        meta = {"method": r.method, "task": task.name, "plant": r.metrics.plant, **stamp}
        r.trajectory.save(folder / f"{r.method}.npz", metadata=meta)
        r.trajectory.write_csv(folder / f"{r.method}.csv", task.robot.joint_names)
        verdict = r.metrics.verdict.to_dict() if r.metrics.verdict is not None else None
        atomic_write_text(
            folder / f"{r.method}.verdict.json",
            json_dumps({**meta, "verdict": verdict}, indent=2),
        )


def provenance() -> dict[str, str]:
    """Provenance for result files.

    The command line, the git commit (or "unknown"), the package version and the UTC date,
    for result files.
    """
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
        "version": package_version(),
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
    }


def _verified_time(r: MethodResult) -> float | None:
    """The result's time to rest [s] when its motion is verified, else None."""
    m = r.metrics
    return m.time_to_rest if m is not None and m.success else None


def _optimum_gap(results: list[MethodResult]) -> list[str]:
    """Report lines: each verified method's time to rest over the optimum's (when verified)."""
    from reftraj.bench.methods import OPTIMAL

    t_opt = next((_verified_time(r) for r in results if r.method == OPTIMAL), None)
    if t_opt is None:
        return []
    parts = [
        f"{r.method} {t / t_opt:.2f}x"
        for r in results
        if r.method != OPTIMAL and (t := _verified_time(r)) is not None
    ]
    return [
        "",
        f"Against the optimum ({t_opt:.4f} s, the time-optimal verified motion around the "
        "obstacles, `reftraj.optimize`): "
        + (", ".join(parts) if parts else "no other method verified")
        + ". The optimum meets the plant's constraint set (position, velocity, acceleration, "
        "and jerk on the jerk plant); on the acceleration plant Ruckig's motions also keep the "
        "jerk limits, a stricter set.",
        "",
    ]


def _num(row: dict[str, Any], key: str, fmt: str, unit: str = "", missing: str = "-") -> str:
    """``row[key]`` formatted with its unit, or ``missing`` where it is absent or not finite."""
    x = row.get(key)
    if not isinstance(x, int | float) or not math.isfinite(x):
        return missing
    return f"{x:{fmt}}{unit}"


def _write_views(out: FsPath, results: list[MethodResult]) -> list[str]:
    """Write the run's plots and 3-D replay and return the report's section on them.

    Through :func:`reftraj.viz.write_run_views` (the ``viz`` extra); without it, or without
    trajectories, the section says what is missing and why.
    """
    import importlib.util

    from reftraj.errors import ReftrajError

    lines = ["## Plots and 3-D replay", ""]
    has_plots = importlib.util.find_spec("matplotlib") is not None
    has_replay = importlib.util.find_spec("meshcat") is not None
    written: dict[str, FsPath] = {}
    if not any((out / "trajectories").glob("*.npz")):
        return [*lines, "No method made a motion: nothing to plot or replay.", ""]
    try:
        if has_plots:
            from reftraj.viz import write_run_views

            written = write_run_views(out, replay=has_replay)
        elif has_replay:
            from reftraj.viz import replay_run

            written = {"replay": replay_run(out)}
    except ImportError as exc:  # a broken install of the extra
        has_plots = has_replay = False
        written = {}
        lines += [f"The viz extra could not be imported ({exc}).", ""]
    except ReftrajError as exc:
        return [*lines, f"The plots and the replay could not be drawn: {exc}", ""]
    shown = [r.method for r in results if r.trajectory is not None]
    absent = [r.method for r in results if r.trajectory is None]
    if written and absent:
        lines += [
            f"Shown: {', '.join(shown)}. Not shown: {', '.join(absent)} (no motion to show; "
            "the table says why).",
            "",
        ]
    if "replay" in written:
        lines += [
            "3-D replay: [replay.html](replay.html), the scene, the goal, the reference path "
            "and each method's arm in its colour, played together (tick the methods to "
            "compare, play or drag the time slider; drag to orbit, scroll to zoom). It opens "
            "offline in any browser; `reftraj replay` writes it again.",
            "",
        ]
    if "joint_profiles" in written:
        lines += [
            "![Joint positions, velocities and accelerations of each method's motion against "
            "the limits (dashed)](joint_profiles.png)",
            "",
        ]
    if "learning_curves" in written:
        lines += [
            "![Learning curves: the greedy policy's evaluations during training "
            "(train/eval.jsonl)](learning_curves.png)",
            "",
        ]
    elif has_plots:
        lines += ["No learning curve: `train/eval.jsonl` holds no greedy evaluation.", ""]
    missing = [
        what
        for what, ok in (
            ("the plots need matplotlib", has_plots),
            ("the 3-D replay needs meshcat", has_replay),
        )
        if not ok
    ]
    if missing:
        lines += [
            "Not drawn: "
            + " and ".join(missing)
            + " (the viz extra: `pip install 'reftraj[viz]'`); then `reftraj replay "
            f"{shlex.quote(str(out))}` writes the replay of this run.",
            "",
        ]
    return lines


def _write_report(
    out: FsPath,
    task: Task,
    seed: int,
    budget: int,
    ref: Any,
    plan_time: float,
    cfg: TrainConfig,
    report: RunReport,
    views: list[str],
    notes: list[str] | None = None,
) -> None:
    from reftraj.bench.methods import paper_table, results_table
    from reftraj.report_html import write_report_html

    result, results, paper = report.train, report.results, report.paper
    hist = result.history
    succ = [h for h in hist if h["success"]]
    last = result.evaluations[-1] if result.evaluations else {}
    lines = [
        f"# reftraj run: {task.name}",
        "",
        f"Seed {seed}; training budget {budget} env steps, done {result.steps} in "
        f"{result.wall_time:.0f} s ({result.steps / max(result.wall_time, 1e-9):.0f} steps/s, "
        "updates included).",
        "",
        f"Reference: RRT-Connect + shortcut, {len(ref.path)} waypoints, length "
        f"{ref.path.length():.3f} rad (before shortcutting {ref.raw_path.length():.3f} rad), "
        f"planned in {1000 * plan_time:.1f} ms.",
        "",
        f"Training: {len(hist)} episodes {_episode_length(result.env, cfg)}, {len(succ)} "
        "reached the goal without collision; "
        f"curriculum at {result.curriculum.goals_reached} goals (radius "
        f"{result.schedule.goal_radius:.3f} rad, collision weight "
        f"{result.schedule.collision_weight:.1f}).",
        f"Last greedy evaluation: verified {_num(last, 'eval_verified', '.2f')}, time to "
        f"rest {_num(last, 'eval_time_to_rest', '.3f', ' s', 'none (not verified)')}; paper's "
        f"success {_num(last, 'eval_success', '.2f')}, time to goal radius "
        f"{_num(last, 'eval_time_to_goal', '.3f', ' s', 'none (not reached)')}.",
        "",
        f"## Executable motions (plant `{cfg.env.plant}`, every motion checked by the "
        "independent verifier)",
        "",
        results_table(results),
        *_optimum_gap(results),
        *(f"{n}\n" for n in notes or ()),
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
            f"({task.goal_radius} rad). rrt-pid is tuned within the "
            "acceleration limits, rrt-pid-unlimited is not.",
            "",
            paper_table(paper),
        ]
    lines += views
    lines += [
        "Files: `report.html` (this report as one page), `trajectories/<method>.npz` / `.csv` "
        "(the executed motions, every 3.5 ms) and "
        "`<method>.verdict.json`, `policy.pt` (the evaluated policy: "
        "`reftraj.learners.load_policy`), `train/checkpoint.pt` (full training state), "
        "`train/log.csv`, `train/log.jsonl`, `train/eval.jsonl`, `reference.npy`, "
        "`results.json`, `config.json`.",
        "",
    ]
    atomic_write_text(out / "report.md", "\n".join(lines))
    write_report_html(out)
    atomic_write_text(out / "results.json", json_dumps(report.payload(), indent=2))


def _episode_length(env: Any, cfg: TrainConfig) -> str:
    """``"of up to N steps (T s; how)"``: the training env's episode length in force."""
    from reftraj.env.episode_length import MIN_EPISODE_STEPS

    c = cfg.env
    n, k = int(env.unwrapped.max_steps), c.action_repeat
    unit = "steps" if k == 1 else f"actions of {k} plant steps"
    least = f"at least {MIN_EPISODE_STEPS} steps"
    auto = f"{c.episode_factor:g} x the reference's Ruckig time, {least}"
    how = "set" if c.max_steps is not None else auto
    residual = (
        ""
        if c.residual <= 0.0
        else f", residual actions: {c.residual:g} x the learner's action added to a follower of "
        f"the reference at {c.residual_speed:g} of the velocity limits"
    )
    return f"of up to {n} {unit} ({n * k * c.dt:.2f} s; {how}{residual})"
