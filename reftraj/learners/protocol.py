"""What a learner implements to plug into reftraj's training loop, and the registry of learners.

A learner sees observations and actions as the :class:`~reftraj.env.ReachEnv` defines them
(normalised to [-1, 1]) and produces a :class:`Policy`, which is a
:class:`~reftraj.control.Controller`: a trained policy runs through the same ``rollout`` and
``metrics`` as the baselines.

Writing a new learner needs no change outside its own module: implement :class:`Learner` and
call :func:`register_learner` (see ``docs/tutorials`` for a random-search learner).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from reftraj.env.codec import ObservationCodec
from reftraj.errors import ConfigError, UnknownNameError
from reftraj.sim import DEFAULT_DT, DEFAULT_PLANT

if TYPE_CHECKING:
    import gymnasium as gym

    from reftraj.tasks.task import Task

__all__ = [
    "Episode",
    "Learner",
    "Policy",
    "available_learners",
    "make_learner",
    "policy_loader",
    "register_learner",
    "register_policy_loader",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Episode:
    """One finished episode, as the training loop hands it to the learner.

    Attributes:
        observations: shape (T + 1, obs_dim), float32, the last one after the last action.
        actions: shape (T, act_dim), float32, in [-1, 1].
        rewards: shape (T,).
        terminated: whether the episode ended by reaching the goal (not truncated).
        reached: reached the goal (same as terminated for ReachEnv).
        collided: some step collided.
        from_start: the episode started at the task's start (not reset to the reference).
        goal_index: which goal of a goal set.
    """

    observations: NDArray[np.float32]
    actions: NDArray[np.float32]
    rewards: FloatArray
    terminated: bool
    reached: bool
    collided: bool
    from_start: bool = True
    goal_index: int = 0

    @property
    def length(self) -> int:
        """Number of steps of the episode."""
        return int(self.actions.shape[0])

    @property
    def episode_return(self) -> float:
        """Sum of the episode's rewards (undiscounted)."""
        return float(np.sum(self.rewards))

    @property
    def clean_success(self) -> bool:
        """Reached the goal without any collision."""
        return self.reached and not self.collided


@runtime_checkable
class Learner(Protocol):
    """The protocol of an off-policy learner driven by :func:`reftraj.learners.train.train`."""

    def act(self, observation: NDArray[np.float32], explore: bool) -> NDArray[np.float32]:
        """Action in [-1, 1]^act_dim for one observation; ``explore`` adds exploration."""
        ...

    def observe(
        self,
        observation: NDArray[np.float32],
        action: NDArray[np.float32],
        reward: float,
        next_observation: NDArray[np.float32],
        terminated: bool,
    ) -> None:
        """Store one transition (``terminated`` = no bootstrapping from next_observation)."""
        ...

    def end_episode(self, episode: Episode) -> None:
        """Called once per finished episode (e.g. to update a top-K buffer)."""
        ...

    def update(self, n_steps: int) -> dict[str, float]:
        """Run ``n_steps`` gradient steps (or whatever 'update' means); returns mean losses.

        One entry per kind of step that ran (a kind that did not run, e.g. TD3's delayed actor
        step, is left out); a non-finite value means the learner diverged and stops training.
        """
        ...

    def policy(self) -> Policy:
        """The current greedy policy."""
        ...

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to resume exactly: weights, optimisers, buffers, generators."""
        ...

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` output."""
        ...


class Policy:
    """A greedy policy as a :class:`~reftraj.control.Controller` of joint velocities.

    Wraps a function from the env's observation to its action; ``act(q, qd)`` builds the
    observation exactly as :class:`~reftraj.env.ReachEnv` does (same normalisation, the task's
    goal when goal-conditioned) and scales the action to the velocity limits.

    Args:
        act_fn: observation (obs_dim,) float32 -> action (act_dim,) in [-1, 1].
        goal_conditioned: append the goal to the observation.
        name: label for reports.
        observe_acceleration: the observation carries the joint accelerations over their limits
            (an env on the jerk plant); the policy computes them as the env's plant reports them,
            ``(qd - qd_previous) / dt``, from the velocities it is given.
        dt: control period [s] (used with ``observe_acceleration``).
        plant: the simulator plant the policy was trained on (:data:`reftraj.sim.PLANTS`);
            evaluations run it on that plant.
    """

    def __init__(
        self,
        act_fn: Callable[[NDArray[np.float32]], NDArray[np.float32]],
        goal_conditioned: bool = False,
        name: str = "policy",
        observe_acceleration: bool = False,
        dt: float = DEFAULT_DT,
        plant: str = DEFAULT_PLANT,
    ) -> None:
        self.act_fn = act_fn
        self.goal_conditioned = goal_conditioned
        self.name = name
        self.observe_acceleration = bool(observe_acceleration)
        self.dt = float(dt)
        self.plant = plant
        self._codec: ObservationCodec | None = None
        self._obs: FloatArray | None = None  # float64 work buffer of one observation
        self._qd_prev: FloatArray | None = None
        self._qdd: FloatArray | None = None

    def reset(self, task: Task) -> None:
        """Prepare for an episode of ``task`` (its limits and goal)."""
        codec = ObservationCodec(
            task.robot.limits,
            acceleration=self.observe_acceleration,
            goal_conditioned=self.goal_conditioned,
        )
        self._codec = codec
        self._obs = codec.empty()
        if self.goal_conditioned:
            codec.goal(task.goal, out=self._obs)
        self._qd_prev = np.zeros(task.robot.nq)
        self._qdd = np.zeros(task.robot.nq)

    def observation(self, q: FloatArray, qd: FloatArray) -> NDArray[np.float32]:
        """The env's observation for state (q [rad], qd [rad/s]).

        Encoded by the env's :class:`~reftraj.env.codec.ObservationCodec` and clipped to [-1, 1],
        float32; with ``observe_acceleration`` each call also advances the previous-velocity
        record.

        Raises:
            ConfigError: :meth:`reset` was not called first.
        """
        codec, obs = self._codec, self._obs
        if codec is None or obs is None:
            raise ConfigError(
                f"Policy {self.name!r} has no task: call reset(task) before observation() or "
                "act() (the observation is encoded with the task's limits and goal)",
                input="reset",
            )
        qdd = None
        if self.observe_acceleration:
            assert self._qd_prev is not None and self._qdd is not None
            qdd = self._qdd
            np.divide(np.subtract(qd, self._qd_prev, out=qdd), self.dt, out=qdd)
            self._qd_prev[:] = qd
        codec.state(np.asarray(q, dtype=np.float64), np.asarray(qd, dtype=np.float64), qdd, obs)
        return np.clip(obs, -1.0, 1.0).astype(np.float32)

    def action(self, q: FloatArray, qd: FloatArray) -> FloatArray:
        """The env's action (nq,) for state (q [rad], qd [rad/s]), clipped to [-1, 1]."""
        a = np.asarray(self.act_fn(self.observation(q, qd)), dtype=np.float64)
        return np.clip(a, -1.0, 1.0)

    def act(self, q: FloatArray, qd: FloatArray) -> FloatArray:
        """Joint-velocity command [rad/s], shape (nq,): :meth:`action` times the limits."""
        a = self.action(q, qd)
        assert self._codec is not None
        return self._codec.command(a)


_LEARNERS: dict[str, Callable[..., Learner]] = {}
_POLICY_LOADERS: dict[str, Callable[[dict[str, Any]], Policy]] = {}


def register_policy_loader(name: str, loader: Callable[[dict[str, Any]], Policy]) -> None:
    """Register how to rebuild a :class:`Policy` of learner ``name`` from its state.

    ``loader`` takes what the learner's ``policy_state()`` returns (what policy files and
    best-policy snapshots hold); a second registration under ``name`` replaces the first.
    """
    _POLICY_LOADERS[name] = loader


def policy_loader(name: str) -> Callable[[dict[str, Any]], Policy]:
    """The registered policy loader of learner ``name`` (UnknownNameError listing the known)."""
    fn = _POLICY_LOADERS.get(name)
    if fn is None:
        raise UnknownNameError("policy loader", name, list(_POLICY_LOADERS), input="learner")
    return fn


def register_learner(
    name: str, factory: Callable[..., Learner], *, overwrite: bool = False
) -> None:
    """Register a learner factory ``factory(env, seed: int, **kwargs) -> Learner``.

    ``env`` is a :class:`~reftraj.env.ReachEnv` or a Gymnasium wrapper of one (its spaces are the
    wrapper's; ``env.unwrapped`` is the ReachEnv).

    Raises:
        ConfigError: ``name`` is registered already and ``overwrite`` is False.
    """
    if name in _LEARNERS and not overwrite:
        raise ConfigError(
            f"learner {name!r} is already registered; pass overwrite=True to replace it",
            input="name",
            value=name,
        )
    _LEARNERS[name] = factory


def available_learners() -> tuple[str, ...]:
    """Registered learner names."""
    return tuple(sorted(_LEARNERS))


def make_learner(name: str, env: gym.Env[Any, Any], seed: int = 0, **kwargs: Any) -> Learner:
    """Build a registered learner for ``env`` (a ReachEnv or a wrapper of one).

    Raises:
        UnknownNameError: unknown name; the message lists the registered ones.
    """
    factory = _LEARNERS.get(name)
    if factory is None:
        raise UnknownNameError("learner", name, list(_LEARNERS), input="name")
    return factory(env, seed, **kwargs)
