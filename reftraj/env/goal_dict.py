"""Dict observations for goal-relabelling learners (HER), as Gymnasium-Robotics' ``GoalEnv``.

:class:`GoalDictWrapper` turns a :class:`~reftraj.env.ReachEnv` into the interface that
Stable-Baselines3's ``HerReplayBuffer`` (and other HER implementations) expect:

* observations ``{"observation": [q, qd], "achieved_goal": q, "desired_goal": goal}``, each
  normalised like the env's flat observation (positions by the position limits, speeds by the
  velocity limits, to [-1, 1]), float32;
* ``compute_reward(achieved_goal, desired_goal, info)``, vectorized over a batch (arrays of
  shape (B, nq) and a sequence of B info dicts, or one dict), which gives back exactly the env's
  reward for the goal the step was taken with and the relabelled reward for any other goal.

How a reward is relabelled. Only two terms of r = f + h depend on the goal: w1 d_goal and
w2 I_goal (with the goal radius of the step). The others (collision, limits, accelerations, the
step cost and the reference-path terms) are stored per step in ``info["r_goal_free"]``, and
``compute_reward`` adds the recomputed goal terms to them. The reference-path terms stay those
of the env's reference: a relabelled goal has no reference of its own (set ``w7 = w8 = 0`` for a
reward that is all about the goal).

With Stable-Baselines3 (the ``dev`` extra, not a dependency; ``docs/environment.md``)::

    from stable_baselines3 import TD3, HerReplayBuffer

    from reftraj.env import GoalDictWrapper, make_reach_env

    env = GoalDictWrapper(make_reach_env("bookshelf-1"))
    model = TD3(
        "MultiInputPolicy",
        env,
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs=dict(copy_info_dict=True),  # the infos carry the goal-free reward
        learning_starts=env.unwrapped.config.max_steps,  # HER samples finished episodes only
        seed=0,
    )
    model.learn(total_timesteps=100_000)

``learning_starts`` must exceed the longest episode (300 steps): HER relabels with goals
achieved later in an episode, so its buffer cannot be sampled before one has ended (SB3's
default, 100, stops with a RuntimeError). ``tests/test_sb3.py`` runs this snippet
(stable-baselines3 2.9.2).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, cast

import gymnasium as gym
import numpy as np
from numpy.typing import ArrayLike, NDArray

from reftraj.env.reach import ReachEnv
from reftraj.errors import ConfigError

__all__ = ["GoalDictWrapper"]

FloatArray = NDArray[np.float64]


class GoalDictWrapper(gym.Wrapper[dict[str, NDArray[np.float32]], NDArray[np.float32], Any, Any]):
    """Dict-observation (``GoalEnv``-style) view of a :class:`ReachEnv`.

    Args:
        env: a ReachEnv, or an env made by ``gymnasium.make`` around one.

    Raises:
        ConfigError: ``env`` is not (a wrapper of) a ReachEnv.
    """

    def __init__(self, env: gym.Env[Any, Any]) -> None:
        super().__init__(env)
        base = env.unwrapped
        if not isinstance(base, ReachEnv):
            raise ConfigError(
                f"GoalDictWrapper needs a ReachEnv, got {type(base).__name__}", input="env"
            )
        self._reach = base
        self._codec = codec = base.codec  # the env's scaling of positions, speeds and goals
        n = codec.nq
        self._n = n
        self._state_dim = state_dim = codec.state_dim
        box = gym.spaces.Box
        self.observation_space = gym.spaces.Dict(  # type: ignore[assignment]
            {
                "observation": box(-1.0, 1.0, shape=(state_dim,), dtype=np.float32),
                "achieved_goal": box(-1.0, 1.0, shape=(n,), dtype=np.float32),
                "desired_goal": box(-1.0, 1.0, shape=(n,), dtype=np.float32),
            }
        )
        w = base.config.reward
        self._w1, self._w2 = w.w1, w.w2

    def _dict_obs(self, flat: NDArray[np.float32]) -> dict[str, NDArray[np.float32]]:
        n = self._n
        goal = self._codec.positions(self._reach.goal).astype(np.float32)
        return {
            "observation": flat[: self._state_dim].copy(),
            "achieved_goal": flat[:n].copy(),
            "desired_goal": goal,
        }

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, NDArray[np.float32]], dict[str, Any]]:
        """As :meth:`ReachEnv.reset`, with a dict observation."""
        flat, info = self.env.reset(seed=seed, options=options)
        return self._dict_obs(np.asarray(flat, dtype=np.float32)), info

    def step(
        self, action: ArrayLike
    ) -> tuple[dict[str, NDArray[np.float32]], float, bool, bool, dict[str, Any]]:
        """As :meth:`ReachEnv.step`, with a dict observation.

        ``info`` also carries ``r_goal_free`` (the reward less its goal terms) and ``goal_radius``
        (of this step).

        Raises:
            CommandError, ConfigError: as :meth:`ReachEnv.step` (a bad action, or a step after
                the episode ended); nothing changes.
        """
        flat, r, terminated, truncated, info = self.env.step(
            cast("NDArray[np.float32]", action)  # any array-like: ReachEnv.step checks it
        )
        reward = float(r)
        info["r_goal_free"] = reward - info["r_goal_distance"] - info["r_goal"]
        info["goal_radius"] = self._reach.goal_radius
        return (
            self._dict_obs(np.asarray(flat, dtype=np.float32)),
            reward,
            bool(terminated),
            bool(truncated),
            info,
        )

    def compute_reward(
        self,
        achieved_goal: ArrayLike,
        desired_goal: ArrayLike,
        info: Mapping[str, Any] | Sequence[Mapping[str, Any]] | NDArray[Any],
    ) -> FloatArray | float:
        """The reward of a step for another goal (HER relabelling).

        Args:
            achieved_goal: normalised configurations after the steps, shape (nq,) or (B, nq).
            desired_goal: normalised goals, the same shape.
            info: the steps' info dicts: one dict, or B of them (a list or object array).

        Returns:
            The rewards, shape (B,), or a float for one step.

        Raises:
            ConfigError: shapes that do not match, or an info without ``r_goal_free`` (not from
                this wrapper's :meth:`step`).
        """
        try:
            ag = np.asarray(achieved_goal, dtype=np.float64)
            dg = np.asarray(desired_goal, dtype=np.float64)
        except (TypeError, ValueError, OverflowError) as exc:
            raise ConfigError(
                f"achieved_goal and desired_goal must be real numbers, shape ({self._n},) or "
                f"(B, {self._n}) ({exc})",
                input="achieved_goal",
            ) from None
        if ag.shape != dg.shape or ag.shape[-1:] != (self._n,) or ag.ndim > 2:
            raise ConfigError(
                f"achieved_goal and desired_goal must both have shape ({self._n},) or "
                f"(B, {self._n}), got {ag.shape} and {dg.shape}",
                input="achieved_goal",
            )
        single = ag.ndim == 1
        infos = [info] if isinstance(info, Mapping) else list(info)
        b = 1 if single else ag.shape[0]
        if len(infos) != b:
            raise ConfigError(f"info must hold {b} dicts, got {len(infos)}", input="info")
        try:
            rest = np.array([float(i["r_goal_free"]) for i in infos])
            radius = np.array([float(i["goal_radius"]) for i in infos])
        except (KeyError, TypeError) as exc:
            raise ConfigError(
                "info must come from GoalDictWrapper.step (keys r_goal_free, goal_radius); "
                "with Stable-Baselines3 pass replay_buffer_kwargs=dict(copy_info_dict=True) "
                "to HerReplayBuffer",
                input="info",
            ) from exc
        diff = self._codec.position_deltas_from((ag - dg).reshape(b, self._n))  # [rad]
        d = np.sqrt(np.einsum("ij,ij->i", diff, diff))
        r = self._w1 * d + np.where(d <= radius, self._w2, 0.0) + rest
        return float(r[0]) if single else r
