"""The main job: plan, train, evaluate against the baselines, write a report folder.

``reftraj run bookshelf-1`` (or :func:`run_task`) does, for one task:

1. plan the reference: RRT-Connect + shortcutting, seeded;
2. train the paper's full TD3 variant on it for ``budget`` env steps on the chosen plant
   (default ``"acceleration"``: the velocity follows the command within the arm's acceleration
   limits; checkpointed every ``checkpoint_every`` steps and ``checkpoint_seconds`` of wall
   time; Ctrl-C leaves a resumable checkpoint, ``--resume`` continues it exactly); the kept
   policy is the fastest *verified* one;
3. evaluate the greedy policy and the baselines (tuned PID, Ruckig stop/blend) through the same
   ``rollout``, ``metrics`` and independent verifier, every motion ending at rest at the goal
   (the policy and the PID hand over to the finisher, Ruckig to rest);
4. evaluate the baselines once more as the paper did (velocity plant, until the goal radius),
   for the second, labelled table;
5. write ``out/report.md`` (the executable table first, then the paper's, then the plots and
   the replay) and ``out/report.html`` (the same page standing alone, the plots embedded:
   :mod:`reftraj.report_html`); with the ``viz`` extra, the views of
   :func:`reftraj.viz.write_run_views` (``out/replay.html``: the 3-D replay of every method's
   motion in the scene, offline in a browser; ``out/joint_profiles.png``,
   ``out/learning_curves.png``); ``out/results.json``
   (every row with its verdict), ``out/trajectories/<method>.npz`` and ``.csv`` (the executed
   motion at the control rate, ready for a 3.5 ms position controller) and
   ``<method>.verdict.json``, ``out/reference.npy``, ``out/policy.pt`` (the evaluated policy;
   ``reftraj.learners.load_policy`` reads it), ``out/train/`` (checkpoint with the trained
   policy, ``log.jsonl``, ``log.csv``, ``eval.jsonl``) and ``out/config.json``. Every JSON file
   is strict JSON (a missing or non-finite number is ``null``).

Run folders. A folder is a reftraj *run folder* when its ``config.json`` is a JSON object whose
``"format"`` is :data:`RUN_FORMAT` (written before training starts). :func:`run_task` writes
only into a missing or empty folder, or into a run folder with ``resume`` (the run continues) or
``force``; a folder holding anything else is refused unless ``force`` (then the run's files
overwrite those of the same name; nothing else is touched). Every check comes before anything is
written: a refused resume (the folder's ``config.json`` differs from this run's settings, the
refusal names the keys with their old -> new values) leaves every file as it was. The settings
that cannot change the numbers (:data:`reftraj.learners.train.RESUME_FREE_KEYS` under
``train``: progress display, wall-time limit, checkpoint cadence; and ``reftraj_version``) may
differ on resume; the output paths are not part of the configuration.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import shlex
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path as FsPath
from typing import TYPE_CHECKING, Any

import numpy as np

from reftraj._diff import describe_differences, differences
from reftraj._io import atomic_write_bytes, atomic_write_text, json_dumps
from reftraj.errors import ConfigError
from reftraj.sim import DEFAULT_PLANT
from reftraj.tasks import make_task

if TYPE_CHECKING:  # the learners import torch: loaded when a run starts, not for ``--help``
    from reftraj.bench.methods import MethodResult
    from reftraj.learners.train import TrainConfig, TrainResult

__all__ = [
    "DEFAULT_BUDGET",
    "DEFAULT_BUDGET_DURATION",
    "RUN_FORMAT",
    "RunReport",
    "is_run_folder",
    "package_version",
    "resume_command",
    "run_task",
]

#: Default training budget [env steps] of the main job: 300k steps, the issue's budget for
#: BookShelf task 1 on the acceleration plant (the measured figures and how many seeds learn a
#: verified motion are in README.md).
DEFAULT_BUDGET = 300_000
#: How long training :data:`DEFAULT_BUDGET` steps takes: the one statement of it
#: (``reftraj run --help`` quotes it).
DEFAULT_BUDGET_DURATION = (
    "training alone takes about 4 minutes on 2 cores, longer when other jobs share them"
)

#: The ``"format"`` of a run folder's ``config.json``: what marks a folder as a reftraj run.
RUN_FORMAT = "reftraj-run"
#: Version of the run folder layout (``config.json["format_version"]``); a resume needs the same.
RUN_FORMAT_VERSION = 1
#: Largest seed + 1 (torch's generators take 64-bit seeds).
_SEED_END = 2**64


@dataclass
class RunReport:
    """What :func:`run_task` produced.

    Attributes:
        out_dir: the run folder.
        results: the executable table's rows (the learnt policy first); empty when interrupted.
        train: what training returned.
        interrupted: training was interrupted (Ctrl-C): nothing was evaluated, the folder holds
            a checkpoint and :attr:`resume_command` continues it.
        paper: the paper's-yardstick rows (empty without ``paper_table``).
        resume_command: the ``reftraj run ... --resume`` command line that continues this run
            (every setting that changes the numbers, shell-quoted).
    """

    out_dir: FsPath
    results: list[MethodResult]
    train: TrainResult
    interrupted: bool
    paper: list[MethodResult] = field(default_factory=list)
    resume_command: str = ""

    @property
    def markdown(self) -> str:
        """The text of the run's ``report.md``."""
        return (self.out_dir / "report.md").read_text()

    def payload(self) -> list[dict[str, Any]]:
        """The rows of ``results.json`` (JSON-ready: :func:`reftraj._io.json_dumps`)."""
        rows = [{**r.row(), "details": r.details} for r in self.results]
        return rows + [{**r.row(), "details": r.details, "yardstick": "paper"} for r in self.paper]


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
    checkpoint_every: int | None = None,
    checkpoint_seconds: float | None = None,
    force: bool = False,
    optimum: bool = True,
) -> RunReport:
    """Run the main job for one registered task (see the module docstring).

    Every argument and the folder are checked before anything is planned or written.

    Args:
        task_name: a registered task (``reftraj tasks`` lists them).
        out_dir: the run folder: missing or empty, or a run folder with ``resume`` (see the
            module docstring; ``force`` writes into any folder).
        budget: training env steps, >= 1.
        seed: the one seed (planner, env, learner), 0 <= seed < 2**64.
        resume: continue the interrupted run in ``out_dir``; its ``config.json`` must match
            these settings except the keys that cannot change the numbers.
        variant_name: one of :data:`reftraj.learners.train.VARIANTS`.
        progress: show progress.
        baselines: which baselines to evaluate (default: those of the plant,
            :func:`reftraj.bench.methods.baselines_for`).
        max_wall_time: stop training after this many seconds [s] (then evaluate what was learnt).
        plant: the simulator plant of training and evaluation (:data:`reftraj.sim.PLANTS`).
        paper_table: also evaluate the baselines as the paper did (velocity plant, until the
            goal radius) for the report's second table.
        checkpoint_every: checkpoint every this many env steps (None: the
            :class:`~reftraj.learners.train.TrainConfig` default; 0: by time and at the end only).
        checkpoint_seconds: also checkpoint after this many seconds of wall time [s] since the
            last one (None: the TrainConfig default, about once a minute; 0: by steps only).
        force: write into ``out_dir`` even if it holds files that are not a reftraj run, or a
            run (started afresh; without ``resume``).
        optimum: on the acceleration plant, also compute the time-optimal motion around the
            obstacles (``"optimal"``, :mod:`reftraj.optimize`, warm-started from Ruckig along the
            reference; a few seconds on BookShelf 1-3, about a minute on 4-6) as the report's
            yardstick, beside ``baselines``. Ignored on another plant.

    Raises:
        ConfigError: a bad argument, or ``out_dir`` refused (not a folder, not writable, holds
            another run or other files, or differs from the run to resume); nothing was written.
        UnknownNameError: an unknown task, variant or plant.
        CheckpointError: the checkpoint to resume is missing, corrupted or another run's.
    """
    from dataclasses import replace

    from reftraj.bench.methods import (
        OPTIMAL,
        baselines_for,
        evaluate_policy_method,
        run_baseline,
    )
    from reftraj.learners._state import check_int
    from reftraj.learners.checkpoint import save_policy
    from reftraj.learners.train import TrainConfig, make_env_for_task, train, variant
    from reftraj.planning.reference import plan_reference

    budget = check_int(budget, "budget", 1)
    seed = check_int(seed, "seed", 0)
    if seed >= _SEED_END:
        raise ConfigError(f"seed must be < 2**64, got {seed}", input="seed", value=seed)
    base = TrainConfig(
        total_steps=budget, seed=seed, progress=progress, max_wall_time=max_wall_time
    )
    if checkpoint_every is not None:
        base = replace(base, checkpoint_every=check_int(checkpoint_every, "checkpoint_every", 0))
    if checkpoint_seconds is not None:
        base = replace(base, checkpoint_seconds=checkpoint_seconds or None)
    base = replace(base, env=replace(base.env, plant=plant))
    cfg = variant(variant_name, base)
    methods = baselines if baselines is not None else baselines_for(plant)
    if optimum and plant == "acceleration" and OPTIMAL not in methods:
        methods = (*methods, OPTIMAL)
    task = make_task(task_name)
    out = FsPath(out_dir)
    config = _run_config(task_name, seed, variant_name, plant, cfg)
    _accept_out_dir(out, config, resume=resume, force=force)
    _check_writable(out)
    again = resume_command(
        task_name,
        out,
        seed=seed,
        budget=budget,
        variant_name=variant_name,
        plant=plant,
        progress=progress,
        max_wall_time=max_wall_time,
        checkpoint_every=checkpoint_every,
        checkpoint_seconds=checkpoint_seconds,
    )

    t0 = time.perf_counter()
    ref = plan_reference(task, np.random.default_rng(seed))
    plan_time = time.perf_counter() - t0
    env = make_env_for_task(task, ref.path, cfg)
    config_text = json_dumps(config, indent=2)
    if not resume:  # marks the folder as a run before the first checkpoint
        atomic_write_text(out / "config.json", config_text)
    result = train(env, cfg, out / "train", resume=resume)
    if resume:  # the checkpoint accepted this configuration: record the new free settings
        atomic_write_text(out / "config.json", config_text)
    if result.interrupted:
        atomic_write_text(
            out / "report.md",
            f"# {task_name}: interrupted at step {result.steps} of {budget}\n\n"
            f"Resume with `{again}`.\n",
        )
        return RunReport(out, [], result, True, resume_command=again)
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
    report = RunReport(out, results, result, False, paper=paper, resume_command=again)
    _write_trajectories(out, task_name, results)
    views = _write_views(out, results)
    _write_report(out, task_name, seed, budget, ref, plan_time, cfg, report, views)
    return report


def resume_command(
    task_name: str,
    out_dir: str | FsPath,
    *,
    seed: int,
    budget: int,
    variant_name: str,
    plant: str,
    progress: bool = True,
    max_wall_time: float | None = None,
    checkpoint_every: int | None = None,
    checkpoint_seconds: float | None = None,
) -> str:
    """The ``reftraj run`` command line that resumes the run with these settings.

    Every word shell-quoted (:func:`shlex.join`): the settings that change the numbers, and those
    given that cannot (progress, wall-time limit, checkpoint cadence) as they were.
    """
    words = ["reftraj", "run", task_name, f"--out={out_dir}", "--seed", str(seed)]
    words += ["--budget", str(budget), "--variant", variant_name, "--plant", plant]
    if not progress:
        words.append("--no-progress")
    if max_wall_time is not None:
        words += ["--max-time", repr(float(max_wall_time))]
    if checkpoint_every is not None:
        words += ["--checkpoint-every", str(checkpoint_every)]
    if checkpoint_seconds is not None:
        words += ["--checkpoint-seconds", repr(float(checkpoint_seconds))]
    return shlex.join([*words, "--resume"])


def is_run_folder(path: str | FsPath) -> bool:
    """Whether ``path`` is a reftraj run folder.

    Its ``config.json`` is a JSON object whose ``"format"`` is :data:`RUN_FORMAT`.
    """
    return _stored_config(FsPath(path)) is not None


def _stored_config(out: FsPath) -> dict[str, Any] | None:
    """The run configuration stored in ``out/config.json``, or None when ``out`` is no run."""
    try:
        data = json.loads((out / "config.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):  # missing, unreadable, not UTF-8, not JSON
        return None
    if isinstance(data, dict) and data.get("format") == RUN_FORMAT:
        return data
    return None


def _run_config(
    task_name: str, seed: int, variant_name: str, plant: str, cfg: TrainConfig
) -> dict[str, Any]:
    """The content of ``config.json``, as it reads back (JSON types: lists, None)."""
    config = {
        "format": RUN_FORMAT,
        "format_version": RUN_FORMAT_VERSION,
        "reftraj_version": package_version(),
        "task": task_name,
        "seed": seed,
        "variant": variant_name,
        "plant": plant,
        "train": cfg.to_dict(),
    }
    return dict(json.loads(json_dumps(config)))


def _accept_out_dir(out: FsPath, config: dict[str, Any], *, resume: bool, force: bool) -> None:
    """Refuse ``out`` (a ConfigError naming it) unless this run may write there; reads only."""
    if out.exists() and not out.is_dir():
        raise ConfigError(
            f"out_dir {out} is not a folder; choose a folder (missing, empty or a run folder)",
            input="out_dir",
            value=str(out),
        )
    try:
        entries = sorted(p.name for p in out.iterdir()) if out.is_dir() else []
    except OSError as exc:
        raise ConfigError(
            f"out_dir {out} cannot be read: {exc.strerror or exc}", input="out_dir", value=str(out)
        ) from exc
    stored = _stored_config(out) if entries else None
    if resume:
        if stored is None:
            raise ConfigError(
                f"out_dir {out} holds no reftraj run to resume (no config.json with format "
                f"{RUN_FORMAT!r}); drop --resume to start a run",
                input="out_dir",
                value=str(out),
            )
        keys = differences(stored, config, ignore=_resume_free_keys())
        if keys:
            raise ConfigError(
                f"cannot resume the run in {out}: its config.json differs from these settings "
                f"in {describe_differences(stored, config, keys)} (old -> new); resume with the "
                "run's settings (as printed when it stopped) or choose another folder",
                input="out_dir",
                value=keys,
            )
        return
    if not entries or force:
        return
    if stored is not None:
        raise ConfigError(
            f"out_dir {out} already holds a run; pass resume=True (--resume) to continue it, "
            "force=True (--force) to start afresh there, or choose another folder",
            input="out_dir",
            value=str(out),
        )
    shown = ", ".join(entries[:5]) + (f" and {len(entries) - 5} more" if len(entries) > 5 else "")
    raise ConfigError(
        f"out_dir {out} holds files that are not a reftraj run ({shown}); choose a new or "
        "empty folder, or pass force=True (--force) to write the run there (its files "
        "overwrite those of the same name)",
        input="out_dir",
        value=str(out),
    )


def _resume_free_keys() -> list[str]:
    """Dotted keys of ``config.json`` that may differ on resume (they cannot change numbers)."""
    from reftraj.learners.train import RESUME_FREE_KEYS

    return ["reftraj_version", *(f"train.{k}" for k in RESUME_FREE_KEYS)]


def _check_writable(out: FsPath) -> None:
    """Create ``out`` and a probe file in it (removed), or raise a ConfigError naming it."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".reftraj-probe.", dir=out)
        os.close(fd)
        with contextlib.suppress(FileNotFoundError):
            os.unlink(probe)
    except OSError as exc:
        raise ConfigError(
            f"out_dir {out} is not a writable folder: {exc.strerror or exc}",
            input="out_dir",
            value=str(out),
        ) from exc


def _write_trajectories(out: FsPath, task_name: str, results: list[MethodResult]) -> None:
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
        meta = {"method": r.method, "task": task_name, "plant": r.metrics.plant, **stamp}
        r.trajectory.save(folder / f"{r.method}.npz", metadata=meta)
        names = make_task(task_name).robot.joint_names
        r.trajectory.write_csv(folder / f"{r.method}.csv", names)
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


def package_version() -> str:
    """The installed reftraj's version (package metadata; else ``reftraj.__version__``)."""
    import importlib.metadata

    try:
        return importlib.metadata.version("reftraj")
    except importlib.metadata.PackageNotFoundError:
        import reftraj

        return str(getattr(reftraj, "__version__", "unknown"))


def _optimum_gap(results: list[MethodResult]) -> list[str]:
    """Report lines: each verified method's time to rest over the optimum's (when verified)."""
    opt = next((r for r in results if r.method == "optimal"), None)
    t_opt = opt.metrics.time_to_rest if opt is not None and opt.metrics is not None else None
    if opt is None or t_opt is None or not opt.metrics.success:  # type: ignore[union-attr]
        return []
    parts = [
        f"{r.method} {r.metrics.time_to_rest / t_opt:.2f}x"
        for r in results
        if r.method != "optimal"
        and r.metrics is not None
        and r.metrics.success
        and r.metrics.time_to_rest is not None
    ]
    return [
        "",
        f"Against the optimum ({t_opt:.4f} s, the time-optimal verified motion around the "
        "obstacles, `reftraj.optimize`): "
        + (", ".join(parts) if parts else "no other method verified")
        + ".",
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

    Write the run's plots and 3-D replay (:func:`reftraj.viz.write_run_views`, the ``viz``
    extra) and return the report's section that shows them, or says what is missing and why.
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
    task_name: str,
    seed: int,
    budget: int,
    ref: Any,
    plan_time: float,
    cfg: TrainConfig,
    report: RunReport,
    views: list[str],
) -> None:
    from reftraj.bench.methods import paper_table, results_table
    from reftraj.report_html import write_report_html

    result, results, paper = report.train, report.results, report.paper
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
