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

import math
import time
from dataclasses import dataclass, field
from pathlib import Path as FsPath
from typing import Any

import gymnasium as gym
import numpy as np

from reftraj._io import remove_orphan_temporaries
from reftraj.env.curriculum import Curriculum
from reftraj.env.episode_length import check_episode_steps
from reftraj.env.reach import ReachEnv
from reftraj.errors import CheckpointError, ConfigError, ReftrajError, TrainingDivergedError
from reftraj.learners._train_controls import _Progress, _stop_flag
from reftraj.learners.checkpoint import load_checkpoint, save_checkpoint
from reftraj.learners.demos import ReferenceFollower
from reftraj.learners.evaluation import _better, competes, evaluate_policy
from reftraj.learners.protocol import Episode, Learner, Policy, make_learner
from reftraj.learners.schedule import EpisodeSchedule, ReferenceRecord, should_update_reference
from reftraj.learners.train_config import RESUME_FREE_KEYS, VARIANTS, TrainConfig, variant
from reftraj.learners.train_state import (
    _OUT_FILES,
    _W,
    CHECKPOINT_KIND,
    _check_fields,
    _check_same_run,
    _first_non_finite,
    _optional_dict,
    _reach_env,
    _rows,
    _write_logs,
    task_identity,
)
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


# ---------------------------------------------------------------------------- the loop
@dataclass
class TrainResult:
    """What a run produced.

    Attributes:
        learner: the trained learner (its ``policy()`` is a Controller).
        env: the training env, as given (a ReachEnv or a wrapper of one).
        schedule: the loop's episode state at the end: the curriculum
            (:attr:`curriculum`), the references (:attr:`references`) and their records.
        history: one dict per episode (step, return, return_no_reference: the return without
            the reference terms w7 and w8, success, time to goal, curriculum, losses).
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
        if self.best_policy is not None:
            return self.best_policy
        return _reach_env(self.env).as_trained(self.learner.policy())

    @property
    def curriculum(self) -> Curriculum:
        """The curriculum at the end of the run (goals reached, radius, weights)."""
        return self.schedule.curriculum

    @property
    def references(self) -> list[Path]:
        """The reference of each goal at the end of the run (self-imitation updates them)."""
        return list(self.schedule.references)


def make_env_for_task(task: Task, reference: Path, config: TrainConfig) -> ReachEnv:
    """The training env of a single-goal run.

    With a set ``config.env.max_steps`` that cannot fit the reference's Ruckig time, warns
    (:class:`~reftraj.env.episode_length.EpisodeLengthWarning`); ``max_steps=None`` derives the
    length from the reference (:func:`~reftraj.env.episode_length.episode_steps_for`).
    """
    env = ReachEnv(task, reference, config.env)
    c = config.env
    if c.max_steps is not None:
        check_episode_steps(task, env.reference(), c.max_steps * c.action_repeat, dt=c.dt)
    return env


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
        TrainingDivergedError: a loss returned by ``learner.update`` is NaN or infinite, or
            the learner's state is non-finite when a checkpoint is due or after an update
            failed; no checkpoint is written from then on (the last one on disk is the last
            good one).
    """
    cfg = config or TrainConfig()
    out = FsPath(out_dir) if out_dir is not None else None
    base = _reach_env(env)
    if cfg.demonstrations and base.config.residual > 0.0:
        raise ConfigError(
            f"demonstrations = {cfg.demonstrations} with a residual env (EnvConfig.residual = "
            f"{base.config.residual}): its zero action already follows the reference; set one "
            "of them to 0",
            input="demonstrations",
            value=cfg.demonstrations,
        )
    identity = task_identity(base)  # the references given at construction
    repeat = base.config.action_repeat  # a policy holds its commands as the env did
    residual = base.residual_spec()  # and adds its actions to the env's follower (if any)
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
                    best_policy = base.as_trained(policy_from_state(best_state))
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
        """Raise when a loss is NaN or infinite (the learner reports only steps that ran)."""
        bad = next((k for k, v in losses.items() if not math.isfinite(v)), None)
        if bad is not None:
            raise diverged(bad, f"the loss {bad} returned by the learner's update is {losses[bad]}")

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
    longest = base.max_steps  # the env's own limit (a TimeLimit may end episodes sooner)
    # a long task's evaluation fits its episodes (in plant steps: an action holds `repeat`)
    eval_steps = max(cfg.eval_max_steps, longest * repeat)
    along = cfg.env.curriculum.enabled and cfg.env.curriculum.kind == "reference"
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
                free = 0.0  # the return without the reference terms (the paper's Fig. 3 metric)
                demo = episodes < cfg.demonstrations  # driven along the reference (demos.py)
                if demo:
                    follower = ReferenceFollower(
                        base, cfg.demo_speeds[episodes % len(cfg.demo_speeds)]
                    )
                    follower.reset()
                while not (terminated or truncated):
                    action = follower.act() if demo else learner.act(obs, explore=True)
                    next_obs, r, terminated, truncated, info = env.step(action)
                    reward = float(r)
                    free += reward - info.get("r_path_distance", 0.0) - info.get("r_progress", 0.0)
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
                updated = schedule.end_episode(ep, info, count=not demo)
                row = {
                    "episode": episodes,
                    "step": steps,
                    "return": ep.episode_return,
                    "return_no_reference": free,
                    "length": ep.length,
                    "reached": ep.reached,
                    "collided": ep.collided,
                    "success": ep.clean_success,
                    "from_start": from_start,
                    "goal_index": goal_index,
                    "time_to_goal": base.episode_plant_steps * cfg.env.dt if ep.reached else None,
                    "goals_reached": schedule.curriculum.goals_reached,
                    "goal_radius": schedule.goal_radius,
                    "collision_weight": schedule.collision_weight,
                    "reference_updated": updated,
                    "demonstration": demo,
                    **losses,
                }
                if along:  # the curriculum along the reference: where the goal lies now
                    row["goal_fraction"] = schedule.curriculum.goal_fraction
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
                        **evaluate_policy(
                            learner, eval_tasks, eval_steps, action_repeat=repeat, residual=residual
                        ),
                    }
                    evaluations.append(ev)
                    if competes(ev) and _better(ev, best_eval):
                        best_eval = ev
                        best_policy = base.as_trained(learner.policy())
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
