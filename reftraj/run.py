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

import os
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path as FsPath
from typing import TYPE_CHECKING, Any

import numpy as np

from reftraj._io import atomic_write_bytes, atomic_write_text, json_dumps
from reftraj.errors import CollisionModelError, ConfigError
from reftraj.run_folder import (
    RUN_FORMAT,
    _accept_out_dir,
    _check_writable,
    _run_config,
    is_run_folder,
    package_version,
    resume_command,
)
from reftraj.run_folder import RUN_FORMAT_VERSION as RUN_FORMAT_VERSION
from reftraj.run_folder import _resume_free_keys as _resume_free_keys
from reftraj.run_report import (
    _write_report,
    _write_trajectories,
    _write_views,
)
from reftraj.run_report import provenance as provenance
from reftraj.tasks import Task, TaskFile, available_tasks, resolve_task

if TYPE_CHECKING:  # the learners import torch: loaded when a run starts, not for ``--help``
    from reftraj.bench.methods import MethodResult
    from reftraj.env import ReachEnv
    from reftraj.learners.train import TrainConfig, TrainResult
    from reftraj.planning import Path
    from reftraj.tasks.taskfile import EpisodeSettings

__all__ = [
    "DEFAULT_BUDGET",
    "DEFAULT_BUDGET_DURATION",
    "RUN_FORMAT",
    "RunReport",
    "is_run_folder",
    "package_version",
    "resume_command",
    "run_settings",
    "run_task",
    "training_config",
    "training_env",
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
    task: str | os.PathLike[str] | Task | TaskFile,
    out_dir: str | FsPath,
    budget: int | None = None,
    seed: int | None = None,
    resume: bool = False,
    variant_name: str = "full",
    progress: bool = True,
    baselines: tuple[str, ...] | None = None,
    max_wall_time: float | None = None,
    plant: str | None = None,
    paper_table: bool = True,
    checkpoint_every: int | None = None,
    checkpoint_seconds: float | None = None,
    force: bool = False,
    optimum: bool = True,
    *,
    overrides: Mapping[str, Mapping[str, Any]] | None = None,
    episode_steps: int | str | None = None,
) -> RunReport:
    """Run the main job for one task (see the module docstring).

    Every argument and the folder (a resume's settings too) are checked before anything is
    written or planned.
    Settings come, each overriding the one before, from the defaults, the task file (``plant``,
    ``[episode]``, ``[training.*]``), ``overrides`` and the explicit arguments.

    Args:
        task: a registered task name (``reftraj tasks`` lists them), the path of a task file
            (:mod:`reftraj.tasks.taskfile`), a :class:`~reftraj.tasks.Task` (the env's default
            episode length, no overrides) or a :class:`~reftraj.tasks.TaskFile`.
        out_dir: the run folder: missing or empty, or a run folder with ``resume`` (see the
            module docstring; ``force`` writes into any folder).
        budget: training env steps, >= 1; None: the task file's ``[training.train]
            total_steps``, else :data:`DEFAULT_BUDGET`.
        seed: the one seed (planner, env, learner), 0 <= seed < 2**64; None: the task file's
            ``[training.train] seed``, else 0.
        resume: continue the interrupted run in ``out_dir``; its ``config.json`` must match
            these settings (the task file's content included) except the keys that cannot change
            the numbers.
        variant_name: one of :data:`reftraj.learners.train.VARIANTS`.
        progress: show progress.
        baselines: which baselines to evaluate (default: those of the plant,
            :func:`reftraj.bench.methods.baselines_for`).
        max_wall_time: stop training after this many seconds [s] (then evaluate what was learnt).
        plant: the simulator plant of training and evaluation (:data:`reftraj.sim.PLANTS`);
            None: the task file's ``plant``, else :data:`reftraj.sim.DEFAULT_PLANT`.
        paper_table: also evaluate the baselines as the paper did (velocity plant, until the
            goal radius) for the report's second table.
        checkpoint_every: checkpoint every this many env steps (None: the
            :class:`~reftraj.learners.train.TrainConfig` default; 0: by time and at the end only).
        checkpoint_seconds: also checkpoint after this many seconds of wall time [s] since the
            last one (None: the TrainConfig default, about once a minute; 0: by steps only).
        force: write into ``out_dir`` even if it holds files that are not a reftraj run, or a
            run (started afresh; without ``resume``).
        optimum: on the acceleration and jerk plants, also compute the time-optimal motion
            around the obstacles (``"optimal"``, :mod:`reftraj.optimize`, warm-started from
            Ruckig along the reference; seconds on BookShelf 1-3, tens of seconds on 4-6) as the
            report's yardstick, beside ``baselines``. Ignored on the velocity plant.
        overrides: training settings by section and field, as a task file's ``[training.*]``
            (:func:`reftraj.tasks.taskfile.apply_overrides`), applied over the task file's.
        episode_steps: the episode length [steps] or ``"auto"``, instead of the task file's
            ``[episode] steps`` (a length that cannot fit the reference's Ruckig time warns,
            :class:`~reftraj.env.episode_length.EpisodeLengthWarning`; ``"auto"`` is
            ``EnvConfig(max_steps=None)``, derived by the env from the reference).

    Raises:
        ConfigError: a bad argument or override, or ``out_dir`` refused (not a folder, not
            writable, holds another run or other files, or differs from the run to resume);
            nothing was written.
        TaskError: a bad task file (the message names the file and the key).
        UnknownNameError: an unknown task, variant or plant.
        CheckpointError: the checkpoint to resume is missing, corrupted or another run's.
    """
    from reftraj.bench.methods import (
        OPTIMAL,
        baselines_for,
        evaluate_policy_method,
        run_baseline,
    )
    from reftraj.learners.checkpoint import save_policy
    from reftraj.learners.train import train, variant
    from reftraj.planning.reference import plan_reference
    from reftraj.tasks.taskfile import EpisodeSettings

    tf = resolve_task(task)
    spec = _task_spec(task, tf)
    base = run_settings(
        tf,
        overrides=overrides,
        budget=budget,
        seed=seed,
        plant=plant,
        progress=progress,
        max_wall_time=max_wall_time,
        checkpoint_every=checkpoint_every,
        checkpoint_seconds=checkpoint_seconds,
    )
    plant = base.env.plant
    budget, seed = base.total_steps, base.seed
    episode = tf.episode
    if episode_steps is not None:
        episode = EpisodeSettings(episode_steps, episode.factor)
    methods = baselines if baselines is not None else baselines_for(plant)
    if optimum and plant in ("acceleration", "jerk") and OPTIMAL not in methods:
        methods = (*methods, OPTIMAL)
    variant(variant_name, base)  # an unknown variant is refused before anything is written
    task_obj = tf.task
    out = FsPath(out_dir)
    cfg = training_config(tf, base, variant_name, overrides=overrides, episode=episode)
    config = _run_config(
        task_obj.name, seed, variant_name, plant, cfg, task_file=tf.record() if tf.text else None
    )
    _accept_out_dir(out, config if resume else {}, resume=resume, force=force)
    _check_writable(out)

    t0 = time.perf_counter()
    ref = plan_reference(task_obj, np.random.default_rng(seed))
    plan_time = time.perf_counter() - t0
    again = resume_command(
        spec,
        out,
        seed=seed,
        budget=budget,
        variant_name=variant_name,
        plant=plant,
        progress=progress,
        max_wall_time=max_wall_time,
        checkpoint_every=checkpoint_every,
        checkpoint_seconds=checkpoint_seconds,
        episode_steps=episode_steps,
    )

    env = training_env(tf, ref.path, cfg, seed)
    config_text = json_dumps(config, indent=2)
    if not resume:  # marks the folder as a run before the first checkpoint
        atomic_write_text(out / "config.json", config_text)
    result = train(env, cfg, out / "train", resume=resume)
    if resume:  # the checkpoint accepted this configuration: record the new free settings
        atomic_write_text(out / "config.json", config_text)
    if result.interrupted:
        atomic_write_text(
            out / "report.md",
            f"# {task_obj.name}: interrupted at step {result.steps} of {budget}\n\n"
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
        save_policy(
            out / "policy.pt",
            cfg.learner,
            policy_state,
            action_repeat=cfg.env.action_repeat,
            residual=result.env.unwrapped.residual_spec(),  # type: ignore[attr-defined]
        )
    results: list[MethodResult] = []
    notes: list[str] = []
    for m in methods:
        try:
            results.append(run_baseline(m, task_obj, ref.path, plant=plant))
        except CollisionModelError as exc:
            if m != OPTIMAL:
                raise
            # a robot the optimizer cannot express here (names the geometry): the run goes on
            notes.append(f"No time-optimal yardstick (`optimal`) for this robot: {exc}.")
    rl = evaluate_policy_method(
        result.policy(),
        task_obj,
        f"rl-{variant_name}",
        reference=ref.path,
        details={"steps": result.steps, "wall_time": result.wall_time},
        plant=plant,
    )
    results.insert(0, rl)
    paper: list[MethodResult] = []
    if paper_table:
        paper = [
            run_baseline(m, task_obj, ref.path, plant="velocity", paper=True)
            for m in baselines_for("velocity")
        ]
    report = RunReport(out, results, result, False, paper=paper, resume_command=again)
    _write_trajectories(out, task_obj, results)
    views = _write_views(out, results)
    _write_report(out, task_obj, seed, budget, ref, plan_time, cfg, report, views, notes)
    return report


def run_settings(
    tf: TaskFile,
    *,
    overrides: Mapping[str, Mapping[str, Any]] | None,
    budget: int | None,
    seed: int | None,
    plant: str | None,
    progress: bool,
    max_wall_time: float | None,
    checkpoint_every: int | None,
    checkpoint_seconds: float | None,
) -> TrainConfig:
    """The run's training settings, each source over the one before.

    :data:`DEFAULT_BUDGET` and the TrainConfig defaults, the task file (``plant``,
    ``[training.*]``), ``overrides``, then the explicit arguments that are not None
    (``progress`` always).
    """
    from dataclasses import replace

    from reftraj.learners._state import check_int
    from reftraj.learners.train import TrainConfig
    from reftraj.tasks.taskfile import apply_overrides

    base = tf.train_config(TrainConfig(total_steps=DEFAULT_BUDGET))
    if overrides is not None:
        base = apply_overrides(base, overrides, source="run_task overrides")
    if budget is not None:
        base = replace(base, total_steps=check_int(budget, "budget", 1))
    if seed is not None:
        base = replace(base, seed=check_int(seed, "seed", 0))
    if base.seed >= _SEED_END:
        raise ConfigError(f"seed must be < 2**64, got {base.seed}", input="seed", value=base.seed)
    base = replace(base, progress=progress)
    if max_wall_time is not None:
        base = replace(base, max_wall_time=max_wall_time)
    if checkpoint_every is not None:
        base = replace(base, checkpoint_every=check_int(checkpoint_every, "checkpoint_every", 0))
    if checkpoint_seconds is not None:
        base = replace(base, checkpoint_seconds=checkpoint_seconds or None)
    if plant is not None:
        base = replace(base, env=replace(base.env, plant=plant))
    return base


def training_config(
    tf: TaskFile,
    base: TrainConfig,
    variant_name: str = "full",
    *,
    overrides: Mapping[str, Mapping[str, Any]] | None = None,
    episode: EpisodeSettings | None = None,
) -> TrainConfig:
    """The training settings of a run of ``tf`` (what :func:`run_task` trains).

    ``base`` (the run's settings) with the episode length of the task file's ``[episode]`` (or
    ``episode``: ``"auto"`` is ``max_steps=None``, the env derives the length from its
    references), evaluation rollouts as long as a set episode unless the file or ``overrides``
    set ``eval_max_steps`` (train() makes them as long as a derived one), goal-conditioned when
    the file has a goal region, then the variant. Needs no reference: a resume is checked
    before one is planned. ``reftraj bench`` trains its cells with it.
    """
    from dataclasses import replace

    from reftraj.learners.train import variant

    episode = episode if episode is not None else tf.episode
    base = replace(base, env=replace(base.env, **episode.env_settings()))
    if episode.steps != "auto" and "eval_max_steps" not in _train_fields_set(tf, overrides):
        base = replace(base, eval_max_steps=int(episode.steps))
    if tf.goal_region is not None and tf.goal_count > 0:  # goal-conditioned training
        base = replace(base, env=replace(base.env, goal_conditioned=True))
    return variant(variant_name, base)


def _task_spec(task: str | os.PathLike[str] | Task | TaskFile, tf: TaskFile) -> str:
    """What ``reftraj run`` is given to run this task again: the name or the task file's path."""
    if isinstance(task, str) and task in available_tasks():
        return task
    if isinstance(task, str | os.PathLike):
        return os.fspath(task)
    return str(tf.source) if tf.source is not None else tf.task.name


def training_env(tf: TaskFile, reference: Path, cfg: TrainConfig, seed: int) -> ReachEnv:
    """The training env: the task's goal, plus the goal region's goals when the file has one.

    With a ``[goal.region]`` (``count`` > 0), the goals :meth:`TaskFile.goal_set` draws (IK,
    collision-free; unreachable targets left out) join the task's goal, each with its own
    reference planned from ``seed``; the env is goal-conditioned (``cfg.env`` says so).
    """
    from reftraj.env import ReachEnv
    from reftraj.env.episode_length import check_episode_steps
    from reftraj.learners.train import make_env_for_task
    from reftraj.planning.reference import plan_reference

    if not cfg.env.goal_conditioned:
        return make_env_for_task(tf.task, reference, cfg)  # warns if a set length cannot fit
    c = cfg.env
    if c.max_steps is not None:
        check_episode_steps(tf.task, reference, c.max_steps * c.action_repeat, dt=c.dt)
    rng = np.random.default_rng(seed)
    goals = [(tf.task.goal, reference)]
    goals += [(t.goal, plan_reference(t, rng).path) for t in tf.goal_set().tasks()]
    return ReachEnv(tf.task, config=cfg.env, goals=goals)


def _train_fields_set(tf: TaskFile, overrides: Mapping[str, Mapping[str, Any]] | None) -> set[str]:
    """The ``[training.train]`` fields the task file or ``overrides`` set."""
    out = set(tf.overrides.get("train", {}))
    if overrides is not None:
        out |= set(overrides.get("train", {}))
    return out
