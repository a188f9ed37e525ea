"""The paper's training procedure (Algorithms 1 and 2) for any registered learner.

For each episode: start at the task's start (or, with probability p_reset, on the reference),
act with exploration until the goal is reached or 300 steps pass, store every transition, then
hand the episode to the learner (top-K buffer) and run as many gradient steps as the episode
had env steps. When an episode from the start reaches the goal without collision and beats the
reference's record, its path becomes the new reference (:func:`should_update_reference`). The
curriculum advances with every goal reached.

The loop, not the env, owns what carries over between episodes (the env is episode-stateless):
its :class:`~reftraj.learners.schedule.EpisodeSchedule` draws each episode's start, runs the
curriculum and holds the references, and passes them to the env through ``reset(options=...)``.
So ``train`` takes a :class:`~reftraj.env.ReachEnv` or any Gymnasium wrapper of one that keeps
its Box spaces (``gymnasium.make(id)``, ``TimeLimit``, ``RecordEpisodeStatistics``) and gives
the same run on either.

Runs are reproducible: the learner and the loop draw only from generators seeded by
``TrainConfig.seed``. A checkpoint (written atomically at episode boundaries, every
``checkpoint_every`` steps and every ``checkpoint_seconds`` of wall time, at the end, and on
Ctrl-C or SIGTERM) resumes a run so that it continues exactly as the uninterrupted run would;
how often checkpoints are written does not change the numbers. A checkpoint is verified (content
hash, configuration, task identity, every field) before anything is changed, and training stops
with :class:`~reftraj.errors.TrainingDivergedError` when a loss or the learner's state becomes
non-finite, never writing a non-finite checkpoint.
"""

from __future__ import annotations

import csv
import hashlib
import io
import math
import signal
import sys
import time
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path as FsPath
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from reftraj._diff import describe_differences, differences
from reftraj._io import atomic_write_text, json_dumps, remove_orphan_temporaries
from reftraj.env.curriculum import Curriculum, CurriculumConfig
from reftraj.env.reach import EnvConfig, ReachEnv
from reftraj.errors import CheckpointError, ConfigError, ReftrajError, TrainingDivergedError
from reftraj.learners._state import check_state
from reftraj.learners.checkpoint import load_checkpoint, save_checkpoint
from reftraj.learners.protocol import Episode, Learner, Policy, make_learner
from reftraj.learners.schedule import EpisodeSchedule, ReferenceRecord, should_update_reference
from reftraj.planning.path import Path
from reftraj.tasks.task import Task

__all__ = [
    "RESUME_FREE_KEYS",
    "VARIANTS",
    "EpisodeSchedule",
    "ReferenceRecord",
    "TrainConfig",
    "TrainResult",
    "evaluate_policy",
    "make_env_for_task",
    "should_update_reference",
    "task_identity",
    "train",
    "variant",
]

CHECKPOINT_KIND = "train"
#: The files train() writes in its out_dir (their orphan temporaries are removed on a start).
_OUT_FILES = ("checkpoint.pt", "log.jsonl", "log.csv", "eval.jsonl")


#: TrainConfig fields that cannot change the numbers of a run: they may differ on resume.
RESUME_FREE_KEYS: tuple[str, ...] = (
    "progress",
    "max_wall_time",
    "checkpoint_every",
    "checkpoint_seconds",
)


@dataclass(frozen=True)
class TrainConfig:
    """Settings of a training run.

    Attributes:
        total_steps: env steps of training (the paper trains at most 1e6).
        max_wall_time: stop at the first episode boundary after this many seconds (None: no
            limit). A run stopped by time is not reproducible step for step; one stopped by steps
            is.
        learner: registered learner name.
        learner_options: keyword arguments of the learner's config (e.g. ``{"bc_weight": 2}``).
        env: the environment settings (reward weights, curriculum, p_reset, ...).
        update_reference: replace the reference by better episodes (self-imitation of paths).
        eval_every: greedy evaluation every this many env steps (0: only at the end). An
            evaluation is one rollout per goal (~10 ms each); the best evaluated policy among
            those trained after the curriculum finished (collision penalty fully applied) is kept
            (:attr:`TrainResult.best_policy`), since TD3's greedy policy can fluctuate between
            evaluations; on an executable plant "best" is the fastest verified motion (handed
            over to the finisher, rest to rest within the limits, see :func:`evaluate_policy`).
        eval_max_steps: step budget of an evaluation rollout.
        checkpoint_every: checkpoint every this many env steps (0: only at the end).
        checkpoint_seconds: also checkpoint at the first episode boundary after this many
            seconds of wall time since the last checkpoint (or the start) (None: by steps
            alone). Neither cadence changes the numbers of the run; a kill -9 loses at most the
            work since the last checkpoint.
        seed: the one seed of the run.
        progress: show a progress bar (tqdm when installed, else a line per evaluation).
    """

    total_steps: int = 200_000
    max_wall_time: float | None = None
    learner: str = "td3"
    learner_options: Mapping[str, Any] = field(default_factory=dict)
    env: EnvConfig = field(default_factory=EnvConfig)
    update_reference: bool = True
    eval_every: int = 2_000
    eval_max_steps: int = 300
    checkpoint_every: int = 50_000
    checkpoint_seconds: float | None = 60.0
    seed: int = 0
    progress: bool = False

    def __post_init__(self) -> None:
        for name in ("total_steps", "eval_max_steps"):
            if int(getattr(self, name)) < 1:
                raise ConfigError(f"{name} must be >= 1, got {getattr(self, name)}", input=name)
        for name in ("eval_every", "checkpoint_every"):
            if int(getattr(self, name)) < 0:
                raise ConfigError(f"{name} must be >= 0, got {getattr(self, name)}", input=name)
        if self.checkpoint_seconds is not None and not self.checkpoint_seconds > 0:
            raise ConfigError(
                f"checkpoint_seconds must be > 0 [s] or None, got {self.checkpoint_seconds}",
                input="checkpoint_seconds",
            )
        if self.max_wall_time is not None and not self.max_wall_time > 0:
            raise ConfigError(
                f"max_wall_time must be > 0 [s], got {self.max_wall_time}", input="max_wall_time"
            )

    def to_dict(self) -> dict[str, Any]:
        """The configuration as a plain dict (what ``config.json`` and checkpoints store)."""
        d = asdict(self)
        d["learner_options"] = dict(self.learner_options)
        return d


# ---------------------------------------------------------------------------- named variants
def _no_reference(c: TrainConfig) -> TrainConfig:
    w = replace(c.env.reward, w7=0.0, w8=0.0)
    return replace(c, env=replace(c.env, reward=w, p_reset=0.0), update_reference=False)


def _reference(c: TrainConfig) -> TrainConfig:
    return replace(c, update_reference=False)


def _full(c: TrainConfig) -> TrainConfig:
    return c


def _no_curriculum(c: TrainConfig) -> TrainConfig:
    return replace(c, env=replace(c.env, curriculum=CurriculumConfig(enabled=False)))


def _no_self_imitation(c: TrainConfig) -> TrainConfig:
    return replace(c, learner_options={**c.learner_options, "self_imitation": False})


def _plain_td3(c: TrainConfig) -> TrainConfig:
    c = _no_self_imitation(_no_curriculum(_no_reference(c)))
    return replace(c, learner_options={**c.learner_options, "prioritized": False})


#: The paper's comparisons: name -> transformation of a base config.
VARIANTS: dict[str, Callable[[TrainConfig], TrainConfig]] = {
    "full": _full,  # reference + updates + curriculum + self-imitation + PER
    "no-reference": _no_reference,  # w7 = w8 = 0, no resets to / updates of the reference
    "reference": _reference,  # reference reward and resets, the reference never updated
    "no-curriculum": _no_curriculum,
    "no-self-imitation": _no_self_imitation,
    "plain-td3": _plain_td3,  # none of the paper's additions
}


def variant(name: str, base: TrainConfig | None = None) -> TrainConfig:
    """The named configuration of the paper's comparisons, built on ``base``."""
    from reftraj.errors import UnknownNameError

    fn = VARIANTS.get(name)
    if fn is None:
        raise UnknownNameError("variant", name, list(VARIANTS), input="variant")
    return fn(base or TrainConfig())


# ---------------------------------------------------------------------------- evaluation
def evaluate_policy(
    learner: Learner, tasks: list[Task], max_steps: int, plant: str | None = None
) -> dict[str, float]:
    """Greedy rollouts of the learner's policy on each task.

    Greedy rollouts (no exploration) of the learner's policy on each task, final goal
    radius, on ``plant`` (default: the policy's own, i.e. the training env's).

    Two yardsticks. The paper's: success rate (goal radius reached without collision), mean time
    to goal [s] of the successes, mean max acceleration. The executable one: the policy handed
    over to the finisher (:func:`~reftraj.control.finisher.finish`, Ruckig to rest at the goal)
    and the whole motion checked by the independent verifier: ``eval_verified`` (fraction of
    tasks whose motion passed) and ``eval_time_to_rest`` [s] (mean over the verified ones).
    On the velocity plant (the paper's, which does not limit acceleration) only the paper's
    yardstick is computed (``eval_verified`` is NaN).
    """
    from reftraj.control.finisher import finish
    from reftraj.errors import PlanningError
    from reftraj.metrics import metrics
    from reftraj.rollout import rollout

    pol = learner.policy()
    plant = plant or str(getattr(pol, "plant", "acceleration"))
    ok, reached, verified = 0, 0, 0
    times: list[float] = []
    accs: list[float] = []
    rest: list[float] = []
    for t in tasks:
        r = rollout(pol, t, max_steps=max_steps, plant=plant)
        m = metrics(r, t, clearance_stride=None, verify=False)
        reached += int(m.reached)
        if m.reached_clean and m.time_to_goal is not None:
            ok += 1
            times.append(m.time_to_goal)
            accs.append(m.max_acceleration)
            if plant == "velocity":
                continue
            try:
                fin = finish(pol, t, plant=plant, max_steps=max_steps)
            except PlanningError:
                continue
            r2 = rollout(
                fin.controller,
                t,
                max_steps=max_steps + 2000,
                plant=plant,
                stop_on_goal=False,
                stop_at_rest=True,
            )
            m2 = metrics(r2, t, clearance_stride=None)
            if m2.success and m2.time_to_rest is not None:
                verified += 1
                rest.append(m2.time_to_rest)
    return {
        "eval_success": ok / len(tasks),
        "eval_reached": reached / len(tasks),
        "eval_time_to_goal": float(np.mean(times)) if times else math.nan,
        "eval_max_acceleration": float(np.mean(accs)) if accs else math.nan,
        "eval_verified": math.nan if plant == "velocity" else verified / len(tasks),
        "eval_time_to_rest": float(np.mean(rest)) if rest else math.nan,
    }


def _better(ev: dict[str, Any], best: dict[str, Any] | None) -> bool:
    """Whether evaluation ``ev`` beats ``best``.

    On an executable plant: more verified motions (rest to rest within the limits, collision-free),
    then a shorter time to rest, then the paper's success rate and time to goal. On the velocity
    plant (``eval_verified`` NaN): higher success rate, then shorter time to goal, then lower
    maximum acceleration.
    """
    if best is None:
        return True

    def fin(x: float) -> float:
        return x if math.isfinite(x) else math.inf

    def key(e: dict[str, Any]) -> tuple[float, ...]:
        v = e.get("eval_verified", math.nan)
        executable = (-v, fin(e.get("eval_time_to_rest", math.nan))) if math.isfinite(v) else ()
        return (
            *executable,
            -e["eval_success"],
            fin(e["eval_time_to_goal"]),
            fin(e["eval_max_acceleration"]),
        )

    return key(ev) < key(best)


# ---------------------------------------------------------------------------- the loop
@dataclass
class TrainResult:
    """What a run produced.

    Attributes:
        learner: the trained learner (its ``policy()`` is a Controller).
        env: the training env, as given (a ReachEnv or a wrapper of one).
        schedule: the loop's episode state at the end: the curriculum
            (:attr:`curriculum`), the references (:attr:`references`) and their records.
        history: one dict per episode (step, return, success, time to goal, curriculum, losses).
        evaluations: one dict per evaluation.
        steps: env steps done.
        interrupted: stopped by Ctrl-C (a checkpoint was written when ``out_dir`` was given).
        checkpoint: path of the last checkpoint, if any.
        best_policy: snapshot of the policy of the best evaluation (see :meth:`policy`).
        best_evaluation: that evaluation.
        best_policy_state: the learner's ``policy_state()`` of that policy, for learners that
            have one (what a policy file holds; it also survives a resume).
        checkpoints: checkpoints written by this call.
        removed_temporaries: orphan temporary files (of a write killed mid-way) removed from
            ``out_dir`` when the run started.
    """

    learner: Learner
    env: gym.Env[Any, Any]
    schedule: EpisodeSchedule
    history: list[dict[str, Any]]
    evaluations: list[dict[str, Any]]
    steps: int
    interrupted: bool = False
    checkpoint: FsPath | None = None
    wall_time: float = 0.0
    best_policy: Policy | None = None
    best_evaluation: dict[str, Any] | None = None
    best_policy_state: dict[str, Any] | None = None
    checkpoints: int = 0
    removed_temporaries: list[FsPath] = field(default_factory=list)

    def policy(self) -> Policy:
        """The best evaluated policy, or the final one.

        The best evaluated policy (on an executable plant: the fastest verified one, rest to
        rest within the limits; on the velocity plant: success rate first, then time to goal,
        then maximum acceleration), or the final one when no evaluation kept a snapshot.
        """
        return self.best_policy if self.best_policy is not None else self.learner.policy()

    @property
    def curriculum(self) -> Curriculum:
        """The curriculum at the end of the run (goals reached, radius, weights)."""
        return self.schedule.curriculum

    @property
    def references(self) -> list[Path]:
        """The reference of each goal at the end of the run (self-imitation updates them)."""
        return list(self.schedule.references)


def make_env_for_task(task: Task, reference: Path, config: TrainConfig) -> ReachEnv:
    """The training env of a single-goal run."""
    return ReachEnv(task, reference, config.env)


def _reach_env(env: Any) -> ReachEnv:
    """The ReachEnv inside ``env`` (itself or a wrapper of one), or a ConfigError."""
    base = getattr(env, "unwrapped", None)
    if not isinstance(base, ReachEnv):
        raise ConfigError(
            f"train needs a ReachEnv or a Gymnasium wrapper of one, got {type(env).__name__}"
            + (f" around {type(base).__name__}" if base is not None and base is not env else ""),
            input="env",
        )
    space = env.observation_space
    if not isinstance(space, gym.spaces.Box) or space.shape != base.observation_space.shape:
        raise ConfigError(
            f"train needs the ReachEnv's flat observations (a Box of shape "
            f"{base.observation_space.shape}), got {space}",
            input="env",
        )
    return base


def task_identity(env: gym.Env[Any, Any]) -> dict[str, Any]:
    """What makes a training env's task.

    The robot (name, joints, limits), the scene (every obstacle's shape and pose, by name), the
    start, the goals, goal radius and collision margin, the plant, and the SHA-256 of each goal's
    reference (as the env holds it now: call this before training changes them). A checkpoint stores
    it; a resume against an env whose identity differs is refused, naming the differing keys.

    Args:
        env: a ReachEnv or a wrapper of one.

    Returns:
        A nested dict of plain values (lists, floats, strings).
    """
    env = _reach_env(env)
    task = env.task
    robot = task.robot
    scene = task.scene.to_dict(base_dir="/")  # mesh paths absolute: independent of the cwd
    obstacles = {str(o.pop("name")): o for o in scene["obstacle"]}
    refs = [
        hashlib.sha256(
            np.ascontiguousarray(env.reference(k).waypoints, dtype=np.float64).tobytes()
        ).hexdigest()
        for k in range(len(env.goals))
    ]
    return {
        "robot": {
            "name": robot.name,
            "joints": list(robot.joint_names),
            "limits": robot.limits.to_dict(),
        },
        "scene": {"name": scene["name"], "obstacles": obstacles},
        "start": np.asarray(task.start, dtype=float).tolist(),
        "goals": [np.asarray(g, dtype=float).tolist() for g in env.goals],
        "goal_radius": float(task.goal_radius),
        "margin": float(task.margin),
        "plant": env.config.plant,
        "references_sha256": refs,
    }


#: Signals that stop a run at the next episode boundary with a checkpoint.
_STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


@contextmanager
def _stop_flag() -> Iterator[dict[str, bool]]:
    """Turn SIGINT and SIGTERM into a request to stop at the next episode boundary.

    Turn SIGINT (Ctrl-C) and SIGTERM into a request to stop at the next episode boundary; a
    second signal restores the previous handlers and acts at once (KeyboardInterrupt for
    SIGINT, the previous disposition for SIGTERM). The previous handlers are restored on exit.
    """
    flag = {"stop": False}
    previous: dict[int, Any] = {}

    def restore() -> None:
        for sig, old in previous.items():
            signal.signal(sig, old)
        previous.clear()

    def handler(signum: int, frame: Any) -> None:
        if flag["stop"]:  # a second signal: give up at once
            restore()
            if signum == signal.SIGINT:
                raise KeyboardInterrupt
            signal.raise_signal(signum)
            return
        flag["stop"] = True

    try:
        for sig in _STOP_SIGNALS:
            old = signal.getsignal(sig)
            signal.signal(sig, handler)
            previous[sig] = old
    except ValueError:  # not in the main thread: no handlers
        restore()
    try:
        yield flag
    finally:
        restore()


class _Progress:
    def __init__(self, total: int, enabled: bool, initial: int) -> None:
        self.bar: Any = None
        self.enabled = enabled
        if enabled:
            try:
                from tqdm import tqdm

                self.bar = tqdm(total=total, initial=initial, unit="step", dynamic_ncols=True)
            except ImportError:
                self.bar = None

    def update(self, n: int, **postfix: Any) -> None:
        if self.bar is not None:
            self.bar.update(n)
            if postfix:
                self.bar.set_postfix(postfix, refresh=False)

    def line(self, text: str) -> None:
        if self.enabled and self.bar is None:
            print(text, file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


_W = "train"  # the owner named in checkpoint messages


def _rows(state: Any, key: str) -> list[dict[str, Any]]:
    """``state[key]``: a list of dicts (the history, the evaluations)."""
    value = state[key]
    if not isinstance(value, list):
        got = type(value).__name__
    else:
        wrong = [i for i, r in enumerate(value) if not isinstance(r, dict)]
        if not wrong:
            return list(value)
        got = f"a {type(value[wrong[0]]).__name__} at index {wrong[0]}"
    raise CheckpointError(
        f"train checkpoint key {key!r} must be a list of dicts (one per row), got {got}",
        input=key,
    )


def _optional_dict(state: Any, key: str) -> dict[str, Any] | None:
    value = state[key]
    if value is not None and not isinstance(value, dict):
        raise CheckpointError(
            f"train checkpoint key {key!r} must be a dict or None, got {type(value).__name__}",
            input=key,
        )
    return value


def _check_fields(state: Any) -> None:
    """Check that the checkpoint's fields have the types and shapes train() writes.

    The checkpoint's fields have the types and shapes train() writes (the learner's state,
    the config, the task, the rows and the schedule are checked by their own readers).
    """
    template = {
        "config": None,
        "task": None,
        "learner": None,
        "schedule": None,
        "steps": 0,
        "episodes": 0,
        "history": None,
        "evaluations": None,
        "elapsed": 0.0,
        "best_evaluation": None,
        "best_policy": None,
    }
    opaque = tuple(k for k, v in template.items() if v is None)
    check_state(state, template, _W, opaque=opaque)


def _check_same_run(
    path: FsPath, state: Any, config: dict[str, Any], identity: dict[str, Any]
) -> None:
    """Refuse a checkpoint of another configuration or of another task.

    Refuse a checkpoint of another configuration (but for :data:`RESUME_FREE_KEYS`) or of
    another task, naming the differing keys with their old -> new values.
    """
    for key, new, ignore, what in (
        ("config", config, RESUME_FREE_KEYS, "configuration"),
        ("task", identity, (), "task"),
    ):
        old = state.get(key)
        if not isinstance(old, dict):
            raise CheckpointError(
                f"train checkpoint key {key!r} must be a dict, got {type(old).__name__}",
                input=key,
            )
        diff = differences(old, new, ignore)
        if diff:
            raise CheckpointError(
                f"checkpoint {path} was written by a run with another {what}; it differs in "
                f"{', '.join(diff)} ({describe_differences(old, new, diff)}, checkpoint -> now)",
                input=key,
                value=diff,
            )


def _first_non_finite(obj: Any, prefix: str) -> str | None:
    """The dotted key of the first non-finite float (number, tensor, array) inside ``obj``."""
    if isinstance(obj, torch.Tensor):
        ok = not obj.dtype.is_floating_point or bool(torch.isfinite(obj).all())
        return None if ok else prefix
    if isinstance(obj, np.ndarray):
        ok = obj.dtype.kind not in "fc" or bool(np.isfinite(obj).all())
        return None if ok else prefix
    if isinstance(obj, float):
        return None if math.isfinite(obj) else prefix
    if isinstance(obj, dict):
        items: Any = obj.items()
    elif isinstance(obj, list | tuple):
        items = enumerate(obj)
    else:
        return None
    for k, v in items:
        bad = _first_non_finite(v, f"{prefix}.{k}")
        if bad is not None:
            return bad
    return None


def _write_logs(
    out: FsPath, history: list[dict[str, Any]], evaluations: list[dict[str, Any]]
) -> None:
    atomic_write_text(out / "log.jsonl", "".join(json_dumps(r) + "\n" for r in history))
    atomic_write_text(out / "eval.jsonl", "".join(json_dumps(r) + "\n" for r in evaluations))
    if history:
        keys = sorted({k for r in history for k in r})
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=keys)
        w.writeheader()
        w.writerows(history)
        atomic_write_text(out / "log.csv", buf.getvalue())


def train(
    env: gym.Env[Any, Any],
    config: TrainConfig | None = None,
    out_dir: str | FsPath | None = None,
    resume: bool = False,
    stop_after_steps: int | None = None,
    eval_tasks: list[Task] | None = None,
) -> TrainResult:
    """Train a learner on ``env`` (Algorithms 1 and 2 of the paper).

    Args:
        env: the training env (task, reference(s), env settings): a ReachEnv or a Gymnasium
            wrapper of one that keeps its flat Box observations (``gymnasium.make(id)``,
            ``TimeLimit``, ``RecordEpisodeStatistics``, ...). Its config should be
            ``config.env`` (use :func:`make_env_for_task`). ``train`` drives it through
            ``reset(seed=..., options=...)`` and ``step`` alone: the loop's
            :class:`~reftraj.learners.schedule.EpisodeSchedule` passes each episode's start,
            reference, goal radius and weights as reset options.
        config: run settings.
        out_dir: folder for ``checkpoint.pt``, ``log.jsonl``, ``log.csv`` and ``eval.jsonl``
            (None: nothing is written). Orphan temporary files of these (left by a write killed
            mid-way) are removed when the run starts.
        resume: continue from ``out_dir/checkpoint.pt`` (same config but for
            :data:`RESUME_FREE_KEYS`, same task); the run then continues exactly as the
            uninterrupted one would.
        stop_after_steps: stop (and checkpoint) at the first episode boundary after this many
            steps, as an interruption would - for tests and staged runs.
        eval_tasks: tasks of the greedy evaluations; default: the env's task with each of its
            goals.

    Returns:
        The learner, the env, the schedule (curriculum and references at the end), the
        per-episode history and the evaluations. Ctrl-C or SIGTERM stops the run at the next
        episode boundary with a checkpoint (``interrupted``).

    Raises:
        ConfigError: ``env`` is not a ReachEnv or a wrapper of one with its flat observations.
        CheckpointError: ``resume`` without a valid checkpoint: missing, corrupted (its content
            hash does not match), of another configuration or task (the message names the
            differing keys), or with a malformed field (named). Nothing is overwritten and
            ``env`` is never changed by a resume.
        TrainingDivergedError: a loss returned by ``learner.update`` is infinite, or NaN while
            the learner's state holds a non-finite number, or the learner's state is non-finite
            when a checkpoint is due; no checkpoint is written from then on (the last one on
            disk is the last good one).
    """
    cfg = config or TrainConfig()
    out = FsPath(out_dir) if out_dir is not None else None
    base = _reach_env(env)
    identity = task_identity(base)  # the references given at construction
    learner = make_learner(cfg.learner, env, cfg.seed, **dict(cfg.learner_options))
    history: list[dict[str, Any]] = []
    evaluations: list[dict[str, Any]] = []
    schedule = EpisodeSchedule(base, cfg.seed, cfg.update_reference)
    best_eval: dict[str, Any] | None = None
    best_policy: Policy | None = None
    best_state: Any = None
    policy_state = getattr(learner, "policy_state", None)  # optional: snapshots survive resumes
    policy_from_state = getattr(learner, "policy_from_state", None)
    steps = episodes = 0
    elapsed0 = 0.0
    if eval_tasks is None:
        eval_tasks = [
            base.task if k == 0 and len(base.goals) == 1 else base.task.with_goal(g)
            for k, g in enumerate(base.goals)
        ]
    ckpt_path = out / "checkpoint.pt" if out is not None else None
    if resume:
        if ckpt_path is None:
            raise CheckpointError("resume needs out_dir", input="out_dir")
        state = load_checkpoint(ckpt_path, CHECKPOINT_KIND)
        if "task" not in state:
            raise CheckpointError(
                f"checkpoint {ckpt_path} holds no task identity (written by an older reftraj); "
                "it cannot be checked against this task and is not resumed",
                input="task",
            )
        try:  # every refusal names the file and the field
            _check_same_run(ckpt_path, state, cfg.to_dict(), identity)
            _check_fields(state)
            resumed = EpisodeSchedule(base, cfg.seed, cfg.update_reference)
            resumed.load_state_dict(state["schedule"], _W, "schedule")
            steps, episodes = int(state["steps"]), int(state["episodes"])
            elapsed0 = float(state["elapsed"])
            history, evaluations = _rows(state, "history"), _rows(state, "evaluations")
            best_eval = _optional_dict(state, "best_evaluation")
            best_state = _optional_dict(state, "best_policy")
            try:
                learner.load_state_dict(state["learner"])
            except CheckpointError as exc:
                raise CheckpointError(
                    f"the learner's state: {exc}", input=f"learner.{exc.input}"
                ) from exc
            except (KeyError, TypeError, ValueError, AttributeError, RuntimeError) as exc:
                raise CheckpointError(
                    f"the learner's state is malformed: {exc}", input="learner"
                ) from exc
            if best_state is not None and policy_from_state is not None:
                try:
                    best_policy = policy_from_state(best_state)
                except (ReftrajError, KeyError, TypeError, ValueError, RuntimeError) as exc:
                    raise CheckpointError(
                        f"train checkpoint key 'best_policy' is malformed: {exc}",
                        input="best_policy",
                    ) from exc
            schedule = resumed
        except CheckpointError as exc:
            if str(ckpt_path) in str(exc):
                raise
            raise CheckpointError(
                f"checkpoint {ckpt_path}: {exc}", input=exc.input, value=exc.value
            ) from exc
    # the env's own generator is seeded once (nothing the loop passes depends on it)
    obs, reset_info = env.reset(seed=None if resume else cfg.seed, options=schedule.options())
    removed: list[FsPath] = []
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        removed = remove_orphan_temporaries(out, _OUT_FILES)
    n_checkpoints = 0
    t_ckpt = 0.0  # time of the last checkpoint (or the start)

    def diverged(quantity: str, what: str) -> TrainingDivergedError:
        if ckpt_path is None:
            kept = ""
        elif n_checkpoints or resume:
            kept = f"; the last good checkpoint (not overwritten) is {ckpt_path}"
        else:
            kept = "; no checkpoint was written"
        return TrainingDivergedError(
            f"training diverged at step {steps}: {what}{kept}", step=steps, quantity=quantity
        )

    def check_losses(losses: dict[str, float]) -> None:
        """Whether a loss value means the learner diverged.

        inf: diverged; NaN: diverged when the learner's state is non-finite too (a learner
        reports NaN for a loss of a kind of step that did not run, e.g. TD3's delayed actor).
        """
        bad = [k for k, v in losses.items() if not math.isfinite(v)]
        if not bad:
            return
        infinite = [k for k in bad if math.isinf(losses[k])]
        if infinite:
            k = infinite[0]
            raise diverged(k, f"the loss {k} returned by the learner's update is {losses[k]}")
        where = _first_non_finite(learner.state_dict(), "learner")
        if where is not None:
            raise diverged(
                bad[0], f"the loss {bad[0]} is NaN and {where} in the learner's state is not finite"
            )

    def checkpoint() -> None:
        nonlocal n_checkpoints, t_ckpt
        learner_state = learner.state_dict()
        where = _first_non_finite(learner_state, "learner")
        if where is not None:  # never written: the checkpoint on disk stays the last good one
            raise diverged(where, f"{where} in the learner's state is NaN or infinite")
        t_ckpt = time.perf_counter()
        if ckpt_path is None:
            return
        state = {
            "config": cfg.to_dict(),
            "task": identity,
            "learner": learner_state,
            "schedule": schedule.state_dict(),
            "steps": steps,
            "episodes": episodes,
            "history": history,
            "evaluations": evaluations,
            "elapsed": elapsed0 + time.perf_counter() - t_start,
            "best_evaluation": best_eval,
            "best_policy": best_state,
        }
        save_checkpoint(ckpt_path, CHECKPOINT_KIND, state)
        _write_logs(ckpt_path.parent, history, evaluations)
        n_checkpoints += 1

    t_start = t_ckpt = time.perf_counter()
    next_eval = (steps // cfg.eval_every + 1) * cfg.eval_every if cfg.eval_every else math.inf
    next_ckpt = (
        (steps // cfg.checkpoint_every + 1) * cfg.checkpoint_every
        if cfg.checkpoint_every
        else math.inf
    )
    bar = _Progress(cfg.total_steps, cfg.progress, steps)
    interrupted = False
    n_obs = env.observation_space.shape[0]  # type: ignore[index]
    n_act = env.action_space.shape[0]  # type: ignore[index]
    longest = base.config.max_steps  # the env's own limit (a TimeLimit may end episodes sooner)
    obs_buf = np.zeros((longest + 1, n_obs), dtype=np.float32)
    act_buf = np.zeros((longest, n_act), dtype=np.float32)
    rew_buf = np.zeros(longest)
    with _stop_flag() as flag:
        try:
            while steps < cfg.total_steps:
                from_start = not reset_info["from_reference"]
                goal_index = int(reset_info["goal_index"])
                obs_buf[0] = obs
                t = 0
                terminated = truncated = False
                info: dict[str, Any] = {}
                while not (terminated or truncated):
                    action = learner.act(obs, explore=True)
                    next_obs, r, terminated, truncated, info = env.step(action)
                    reward = float(r)
                    learner.observe(obs, action, reward, next_obs, terminated)
                    act_buf[t] = action
                    rew_buf[t] = reward
                    t += 1
                    obs_buf[t] = next_obs
                    obs = next_obs
                steps += t
                episodes += 1
                ep = Episode(
                    obs_buf[: t + 1].copy(),
                    act_buf[:t].copy(),
                    rew_buf[:t].copy(),
                    terminated=bool(terminated),
                    reached=bool(info.get("reached", terminated)),
                    collided=bool(info["episode_collision"]),
                    from_start=from_start,
                    goal_index=goal_index,
                )
                learner.end_episode(ep)
                try:
                    raw = learner.update(t)
                except ReftrajError as exc:  # e.g. a buffer refusing non-finite TD errors
                    where = _first_non_finite(learner.state_dict(), "learner")
                    if where is None:
                        raise
                    raise diverged(
                        where, f"the learner's update failed ({exc}); {where} is not finite"
                    ) from exc
                losses = {k: float(v) for k, v in raw.items()}
                check_losses(losses)
                updated = schedule.end_episode(ep, info)
                row = {
                    "episode": episodes,
                    "step": steps,
                    "return": ep.episode_return,
                    "length": ep.length,
                    "reached": ep.reached,
                    "collided": ep.collided,
                    "success": ep.clean_success,
                    "from_start": from_start,
                    "goal_index": goal_index,
                    "time_to_goal": ep.length * cfg.env.dt if ep.reached else None,
                    "goals_reached": schedule.curriculum.goals_reached,
                    "goal_radius": schedule.goal_radius,
                    "collision_weight": schedule.collision_weight,
                    "reference_updated": updated,
                    **losses,
                }
                history.append(row)
                bar.update(
                    t, ret=f"{ep.episode_return:.1f}", goals=schedule.curriculum.goals_reached
                )
                done = steps >= cfg.total_steps
                if steps >= next_eval or done:
                    ev = {
                        "step": steps,
                        "episode": episodes,
                        "curriculum_finished": schedule.curriculum.finished,
                        **evaluate_policy(learner, eval_tasks, cfg.eval_max_steps),
                    }
                    evaluations.append(ev)
                    # only policies trained with the collision penalty fully applied compete
                    if ev["curriculum_finished"] and _better(ev, best_eval):
                        best_eval = ev
                        best_policy = learner.policy()
                        best_state = policy_state() if policy_state is not None else None
                    next_eval = (
                        (steps // cfg.eval_every + 1) * cfg.eval_every
                        if cfg.eval_every
                        else math.inf
                    )
                    bar.line(
                        f"step {steps}: success {ev['eval_success']:.2f}, time to goal "
                        f"{ev['eval_time_to_goal']:.3f} s, verified {ev['eval_verified']:.2f}, "
                        f"time to rest {ev['eval_time_to_rest']:.3f} s, goals reached "
                        f"{schedule.curriculum.goals_reached}"
                    )
                now = time.perf_counter()
                stop_time = cfg.max_wall_time is not None and now - t_start + elapsed0 > (
                    cfg.max_wall_time
                )
                stop_here = stop_after_steps is not None and steps >= stop_after_steps
                if flag["stop"]:
                    interrupted = True
                due_time = (
                    cfg.checkpoint_seconds is not None and now - t_ckpt >= cfg.checkpoint_seconds
                )
                if steps >= next_ckpt or due_time or done or interrupted or stop_here or stop_time:
                    checkpoint()
                    next_ckpt = (
                        (steps // cfg.checkpoint_every + 1) * cfg.checkpoint_every
                        if cfg.checkpoint_every
                        else math.inf
                    )
                if interrupted or stop_here or stop_time:
                    break
                obs, reset_info = env.reset(options=schedule.options())
        finally:
            bar.close()
    return TrainResult(
        learner,
        env,
        schedule,
        history,
        evaluations,
        steps,
        interrupted,
        ckpt_path if ckpt_path and ckpt_path.exists() else None,
        wall_time=elapsed0 + time.perf_counter() - t_start,
        best_policy=best_policy,
        best_evaluation=best_eval,
        best_policy_state=best_state,
        checkpoints=n_checkpoints,
        removed_temporaries=removed,
    )
