"""Tutorial 3: plug in your own learner - no change outside this file.

A learner implements the small :class:`reftraj.learners.Learner` protocol (act, observe,
end_episode, update, policy, state_dict, load_state_dict) and is registered by name. Here: a
random-search linear policy (Mania et al. 2018, in its simplest form): perturb the weights
after every episode, keep the perturbation when the episode's return improved.

Run: ``python docs/tutorials/03_custom_learner.py``.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

import reftraj
from reftraj.learners import Episode, Policy, register_learner, train
from reftraj.learners.train import TrainConfig, make_env_for_task
from reftraj.planning.reference import plan_reference


class RandomSearch:
    """a = tanh(W @ [obs, 1]); W perturbed per episode, kept when the return improved."""

    def __init__(self, obs_dim: int, act_dim: int, seed: int, sigma: float = 0.05) -> None:
        self.rng = np.random.default_rng(seed)
        self.w = np.zeros((act_dim, obs_dim + 1))
        self.sigma = sigma
        self.best = -np.inf
        self.trial = self.w.copy()

    def _act(self, w: np.ndarray, obs: np.ndarray) -> np.ndarray:
        return np.tanh(w @ np.append(obs, 1.0)).astype(np.float32)

    def act(self, observation: np.ndarray, explore: bool) -> np.ndarray:
        return self._act(self.trial if explore else self.w, observation)

    def observe(self, observation, action, reward, next_observation, terminated) -> None:
        pass  # on-policy: only episode returns matter

    def end_episode(self, episode: Episode) -> None:
        if episode.episode_return > self.best:
            self.best, self.w = episode.episode_return, self.trial
        self.trial = self.w + self.sigma * self.rng.standard_normal(self.w.shape)

    def update(self, n_steps: int) -> dict[str, float]:
        return {"best_return": float(self.best)}

    def policy(self) -> Policy:
        w = self.w.copy()
        return Policy(lambda obs: self._act(w, obs), name="random-search")

    def state_dict(self) -> dict[str, Any]:
        return {
            "w": self.w,
            "trial": self.trial,
            "best": self.best,
            "rng": self.rng.bit_generator.state,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.w, self.trial, self.best = state["w"], state["trial"], state["best"]
        self.rng.bit_generator.state = state["rng"]


register_learner(
    "random-search",
    lambda env, seed, **kw: RandomSearch(
        env.observation_space.shape[0], env.action_space.shape[0], seed, **kw
    ),
)
assert isinstance(RandomSearch(12, 6, 0), reftraj.learners.Learner)  # satisfies the protocol

task = reftraj.make_task("bookshelf-1")
ref = plan_reference(task, np.random.default_rng(0))
steps = 3000 if os.environ.get("REFTRAJ_TUTORIAL_QUICK") else 30000
cfg = TrainConfig(total_steps=steps, learner="random-search", eval_every=0, seed=0)
result = train(make_env_for_task(task, ref.path, cfg), cfg)
print(f"{len(result.history)} episodes, best return {result.learner.best:.1f}")
print("greedy evaluation:", result.evaluations[-1])

# The trained policy is a Controller: it runs through the same rollout and metrics as the
# baselines.
m = reftraj.metrics(reftraj.rollout(result.learner.policy(), task, max_steps=300), task)
print(f"reached: {m.reached}, max acceleration {m.max_acceleration:.0f} rad/s^2")
