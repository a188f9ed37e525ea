"""The paper's training procedure (Algorithms 1 and 2) for any registered learner.

For each episode: start at the task's start (or, with probability p_reset, on the reference),
act with exploration until the goal is reached or 300 steps pass, store every transition, then
hand the episode to the learner (top-K buffer) and run as many gradient steps as the episode
had env steps. When an episode from the start reaches the goal without collision and beats the
reference's record, its path becomes the new reference (:func:`should_update_reference`). The
curriculum advances inside the env with every goal reached.

Runs are reproducible: the env, the learner and the loop draw only from generators seeded by
``TrainConfig.seed``. A checkpoint (written atomically at episode boundaries, every
``checkpoint_every`` steps, at the end, and on Ctrl-C) resumes a run so that it continues
exactly as the uninterrupted run would.
"""

from __future__ import annotations

import csv
import json
import math
import signal
import sys
import time
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path as FsPath
from typing import Any

import numpy as np

from reftraj._io import atomic_write_text
from reftraj.env.curriculum import CurriculumConfig
from reftraj.env.reach import EnvConfig, ReachEnv
from reftraj.errors import CheckpointError, ConfigError
from reftraj.learners.checkpoint import load_checkpoint, save_checkpoint
from reftraj.learners.protocol import Episode, Learner, Policy, make_learner
from reftraj.planning.path import Path
from reftraj.tasks.task import Task

__all__ = [
    "RESUME_FREE_KEYS",
    "VARIANTS",
    "ReferenceRecord",
    "TrainConfig",
    "TrainResult",
    "evaluate_policy",
    "make_env_for_task",
    "should_update_reference",
    "train",
    "variant",
]

CHECKPOINT_KIND = "train"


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
        checkpoint_seconds: also checkpoint when this many seconds of wall time have passed
            since the last checkpoint (None: by steps alone).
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


# ---------------------------------------------------------------------------- reference updates
@dataclass(frozen=True)
class ReferenceRecord:
    """The episode the current reference came from: steps, return, and the goal radius then
    in force (None: the planner's path, which any clean episode may replace)."""

    steps: int | None = None
    episode_return: float = -math.inf
    radius: float = math.inf


def should_update_reference(episode: Episode, record: ReferenceRecord, radius: float) -> bool:
    """The paper's rule: replace the reference by the episode's path when the episode started at
    the task's start, reached the goal without collision, took fewer steps and earned a higher
    return than the reference's episode.

    Returns earned under a larger goal radius (earlier in the curriculum) are not comparable: an
    episode that reached a tighter goal region than the record's replaces it when clean.
    """
    if not (episode.from_start and episode.clean_success):
        return False
    if record.steps is None or radius < record.radius:
        return True
    return episode.length < record.steps and episode.episode_return > record.episode_return


# ---------------------------------------------------------------------------- evaluation
def evaluate_policy(
    learner: Learner, tasks: list[Task], max_steps: int, plant: str | None = None
) -> dict[str, float]:
    """Greedy rollouts (no exploration) of the learner's policy on each task, final goal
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
    """Whether evaluation ``ev`` beats ``best``. On an executable plant: more verified motions
    (rest to rest within the limits, collision-free), then a shorter time to rest, then the
    paper's success rate and time to goal. On the velocity plant (``eval_verified`` NaN): higher
    success rate, then shorter time to goal, then lower maximum acceleration."""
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
        env: the training env (its references and curriculum as at the end).
        history: one dict per episode (step, return, success, time to goal, curriculum, losses).
        evaluations: one dict per evaluation.
        steps: env steps done.
        interrupted: stopped by Ctrl-C (a checkpoint was written when ``out_dir`` was given).
        checkpoint: path of the last checkpoint, if any.
        best_policy: snapshot of the policy of the best evaluation (see :meth:`policy`).
        best_evaluation: that evaluation.
        best_policy_state: the learner's ``policy_state()`` of that policy, for learners that
            have one (what a policy file holds; it also survives a resume).
    """

    learner: Learner
    env: ReachEnv
    history: list[dict[str, Any]]
    evaluations: list[dict[str, Any]]
    steps: int
    interrupted: bool = False
    checkpoint: FsPath | None = None
    wall_time: float = 0.0
    best_policy: Policy | None = None
    best_evaluation: dict[str, Any] | None = None
    best_policy_state: dict[str, Any] | None = None

    def policy(self) -> Policy:
        """The best evaluated policy (on an executable plant: the fastest verified one, rest to
        rest within the limits; on the velocity plant: success rate first, then time to goal,
        then maximum acceleration), or the final one when no evaluation kept a snapshot."""
        return self.best_policy if self.best_policy is not None else self.learner.policy()


def make_env_for_task(task: Task, reference: Path, config: TrainConfig) -> ReachEnv:
    """The training env of a single-goal run."""
    return ReachEnv(task, reference, config.env)


@contextmanager
def _sigint_flag() -> Iterator[dict[str, bool]]:
    flag = {"stop": False}
    try:
        previous = signal.getsignal(signal.SIGINT)

        def handler(signum: int, frame: Any) -> None:
            if flag["stop"]:  # a second Ctrl-C: give up at once
                signal.signal(signal.SIGINT, previous)
                raise KeyboardInterrupt
            flag["stop"] = True

        signal.signal(signal.SIGINT, handler)
        installed = True
    except ValueError:  # not in the main thread
        installed = False
    try:
        yield flag
    finally:
        if installed:
            signal.signal(signal.SIGINT, previous)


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


def _env_state(env: ReachEnv) -> dict[str, Any]:
    return {
        "np_random": env.np_random.bit_generator.state,
        "curriculum": env.curriculum.state_dict(),
        "references": [env.reference(k).waypoints.copy() for k in range(len(env.goals))],
    }


def _load_env_state(env: ReachEnv, state: dict[str, Any]) -> None:
    try:
        gen = np.random.Generator(np.random.PCG64())
        gen.bit_generator.state = state["np_random"]
        env.np_random = gen
        env.curriculum.load_state_dict(state["curriculum"])
        refs = state["references"]
        if len(refs) != len(env.goals):
            raise CheckpointError(
                f"checkpoint has {len(refs)} references, the env {len(env.goals)} goals",
                input="references",
            )
        for k, wp in enumerate(refs):
            env.set_reference(Path(np.asarray(wp)), k)
    except (KeyError, TypeError, ValueError) as exc:
        raise CheckpointError(f"checkpoint env state is malformed: {exc}", input="env") from exc


def _write_logs(
    out: FsPath, history: list[dict[str, Any]], evaluations: list[dict[str, Any]]
) -> None:
    atomic_write_text(out / "log.jsonl", "".join(json.dumps(r) + "\n" for r in history))
    atomic_write_text(out / "eval.jsonl", "".join(json.dumps(r) + "\n" for r in evaluations))
    if history:
        keys = sorted({k for r in history for k in r})
        import io

        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=keys)
        w.writeheader()
        w.writerows(history)
        atomic_write_text(out / "log.csv", buf.getvalue())


def train(
    env: ReachEnv,
    config: TrainConfig | None = None,
    out_dir: str | FsPath | None = None,
    resume: bool = False,
    stop_after_steps: int | None = None,
    eval_tasks: list[Task] | None = None,
) -> TrainResult:
    """Train a learner on ``env`` (Algorithms 1 and 2 of the paper).

    Args:
        env: the training env (task, reference(s), env settings). Its config should be
            ``config.env`` (use :func:`make_env_for_task`).
        config: run settings.
        out_dir: folder for ``checkpoint.pt``, ``log.jsonl``, ``log.csv`` and ``eval.jsonl``
            (None: nothing is written).
        resume: continue from ``out_dir/checkpoint.pt`` (same config); the run then continues
            exactly as the uninterrupted one would.
        stop_after_steps: stop (and checkpoint) at the first episode boundary after this many
            steps, as an interruption would - for tests and staged runs.
        eval_tasks: tasks of the greedy evaluations; default: the env's task with each of its
            goals.

    Returns:
        The learner, the env, the per-episode history and the evaluations.

    Raises:
        CheckpointError: ``resume`` without a valid checkpoint (nothing is overwritten).
    """
    cfg = config or TrainConfig()
    out = FsPath(out_dir) if out_dir is not None else None
    learner = make_learner(cfg.learner, env, cfg.seed, **dict(cfg.learner_options))
    history: list[dict[str, Any]] = []
    evaluations: list[dict[str, Any]] = []
    record = [ReferenceRecord() for _ in env.goals]
    best_eval: dict[str, Any] | None = None
    best_policy: Policy | None = None
    best_state: Any = None
    policy_state = getattr(learner, "policy_state", None)  # optional: snapshots survive resumes
    policy_from_state = getattr(learner, "policy_from_state", None)
    steps = episodes = 0
    elapsed0 = 0.0
    if eval_tasks is None:
        eval_tasks = [
            env.task if k == 0 and len(env.goals) == 1 else env.task.with_goal(g)
            for k, g in enumerate(env.goals)
        ]
    ckpt_path = out / "checkpoint.pt" if out is not None else None
    if resume:
        if ckpt_path is None:
            raise CheckpointError("resume needs out_dir", input="out_dir")
        state = load_checkpoint(ckpt_path, CHECKPOINT_KIND)
        try:
            if state["config"] != cfg.to_dict():
                raise CheckpointError(
                    f"checkpoint {ckpt_path} was written by a run with another configuration",
                    input=str(ckpt_path),
                )
            learner.load_state_dict(state["learner"])
            _load_env_state(env, state["env"])
            record = [ReferenceRecord(**r) for r in state["records"]]
            steps, episodes = int(state["steps"]), int(state["episodes"])
            history, evaluations = list(state["history"]), list(state["evaluations"])
            elapsed0 = float(state["elapsed"])
            best_eval = state.get("best_evaluation")
            best_state = state.get("best_policy")
            if best_state is not None and policy_from_state is not None:
                best_policy = policy_from_state(best_state)
        except KeyError as exc:
            raise CheckpointError(
                f"checkpoint {ckpt_path} lacks {exc}", input=str(ckpt_path)
            ) from exc
        obs, _ = env.reset()
    else:
        obs, _ = env.reset(seed=cfg.seed)
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)

    def checkpoint() -> None:
        if ckpt_path is None:
            return
        state = {
            "config": cfg.to_dict(),
            "learner": learner.state_dict(),
            "env": _env_state(env),
            "records": [asdict(r) for r in record],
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

    t_start = time.perf_counter()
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
    obs_buf = np.zeros((cfg.env.max_steps + 1, n_obs), dtype=np.float32)
    act_buf = np.zeros((cfg.env.max_steps, n_act), dtype=np.float32)
    rew_buf = np.zeros(cfg.env.max_steps)
    with _sigint_flag() as flag:
        while steps < cfg.total_steps:
            from_start = not env.started_from_reference
            goal_index = env.goal_index
            obs_buf[0] = obs
            t = 0
            terminated = truncated = False
            info: dict[str, Any] = {}
            while not (terminated or truncated):
                action = learner.act(obs, explore=True)
                next_obs, reward, terminated, truncated, info = env.step(action)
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
                collided=env.episode_collision,
                from_start=from_start,
                goal_index=goal_index,
            )
            learner.end_episode(ep)
            losses = learner.update(t)
            updated = False
            if cfg.update_reference and should_update_reference(
                ep, record[goal_index], env.goal_radius
            ):
                env.set_reference(env.episode_path(), goal_index)
                record[goal_index] = ReferenceRecord(ep.length, ep.episode_return, env.goal_radius)
                updated = True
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
                "goals_reached": env.curriculum.goals_reached,
                "goal_radius": env.goal_radius,
                "collision_weight": env.collision_weight,
                "reference_updated": updated,
                **{k: float(v) for k, v in losses.items()},
            }
            history.append(row)
            bar.update(t, ret=f"{ep.episode_return:.1f}", goals=env.curriculum.goals_reached)
            done = steps >= cfg.total_steps
            if steps >= next_eval or done:
                ev = {
                    "step": steps,
                    "episode": episodes,
                    "curriculum_finished": env.curriculum.finished,
                    **evaluate_policy(learner, eval_tasks, cfg.eval_max_steps),
                }
                evaluations.append(ev)
                # only policies trained with the collision penalty fully applied compete
                if ev["curriculum_finished"] and _better(ev, best_eval):
                    best_eval = ev
                    best_policy = learner.policy()
                    best_state = policy_state() if policy_state is not None else None
                next_eval = (
                    (steps // cfg.eval_every + 1) * cfg.eval_every if cfg.eval_every else math.inf
                )
                bar.line(
                    f"step {steps}: success {ev['eval_success']:.2f}, time to goal "
                    f"{ev['eval_time_to_goal']:.3f} s, verified {ev['eval_verified']:.2f}, "
                    f"time to rest {ev['eval_time_to_rest']:.3f} s, goals reached "
                    f"{env.curriculum.goals_reached}"
                )
            stop_time = (
                cfg.max_wall_time is not None
                and time.perf_counter() - t_start + elapsed0 > cfg.max_wall_time
            )
            stop_here = stop_after_steps is not None and steps >= stop_after_steps
            if flag["stop"]:
                interrupted = True
            if steps >= next_ckpt or done or interrupted or stop_here or stop_time:
                checkpoint()
                next_ckpt = (
                    (steps // cfg.checkpoint_every + 1) * cfg.checkpoint_every
                    if cfg.checkpoint_every
                    else math.inf
                )
            if interrupted or stop_here or stop_time:
                break
            obs, _ = env.reset()
    bar.close()
    return TrainResult(
        learner,
        env,
        history,
        evaluations,
        steps,
        interrupted,
        ckpt_path if ckpt_path and ckpt_path.exists() else None,
        wall_time=elapsed0 + time.perf_counter() - t_start,
        best_policy=best_policy,
        best_evaluation=best_eval,
        best_policy_state=best_state,
    )
