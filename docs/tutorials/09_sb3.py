"""Tutorial 9: Stable-Baselines3 on reftraj's environments (an optional extra).

reftraj's envs are plain Gymnasium envs, so any library that trains on Gymnasium trains on
them. This tutorial trains Stable-Baselines3's TD3 on the flat observation of BookShelf task 1,
and TD3 + HER (hindsight experience replay) on the dict observation of
:class:`reftraj.env.GoalDictWrapper`, then runs each greedy policy for one episode. Neither is
the paper's TD3 variant (`reftraj.learners` trains that one, with the reference path, the
curriculum and the hand-over to the finisher); this is how to compare your favourite library
on the same simulator. Needs ``pip install stable-baselines3`` (in the ``dev`` extra).

Run: ``python docs/tutorials/09_sb3.py`` (20k steps each: a few minutes; the tests run it in
quick mode, 400 steps each).
"""

import os

import numpy as np
from stable_baselines3 import TD3, HerReplayBuffer

from reftraj.env import GoalDictWrapper, make_reach_env

quick = bool(os.environ.get("REFTRAJ_TUTORIAL_QUICK"))
steps = 400 if quick else 20_000


def greedy_episode(model, env) -> tuple[bool, bool, int]:  # type: ignore[no-untyped-def]
    """One greedy episode: (reached the goal, collided on the way, steps)."""
    obs, _ = env.reset(seed=123)
    collided, n = False, 0
    while True:
        action, _ = model.predict(obs, deterministic=True)
        obs, _, terminated, truncated, info = env.step(action)
        collided |= bool(info["collision"])
        n += 1
        if terminated or truncated:
            return bool(terminated), collided, n


# 1. Plain TD3 on the flat observation (joint positions and velocities, scaled to [-1, 1]).
env = make_reach_env("bookshelf-1")
model = TD3("MlpPolicy", env, seed=0, learning_starts=200, verbose=0)
model.learn(total_timesteps=steps)
reached, collided, n = greedy_episode(model, env)
print(
    f"SB3 TD3, {steps} steps: greedy episode reached the goal {reached}, collided {collided}, "
    f"{n} steps"
)

# 2. TD3 + HER on the dict observation: HER relabels each step with goals the arm reached
#    later in its episode; the infos carry the reward without its goal terms, so HER needs
#    copy_info_dict, and learning_starts above the episode length (300 steps).
genv = GoalDictWrapper(make_reach_env("bookshelf-1"))
her = TD3(
    "MultiInputPolicy",
    genv,
    replay_buffer_class=HerReplayBuffer,
    replay_buffer_kwargs=dict(copy_info_dict=True),
    learning_starts=genv.unwrapped.config.max_steps,
    seed=0,
    verbose=0,
)
her.learn(total_timesteps=steps)
reached, collided, n = greedy_episode(her, genv)
print(
    f"SB3 TD3 + HER, {steps} steps: greedy episode reached the goal {reached}, "
    f"collided {collided}, {n} steps"
)
obs, _ = genv.reset(seed=0)
print("dict observation keys:", sorted(obs), "goal shape", np.shape(obs["desired_goal"]))
print("Neither run is the paper's method; `reftraj run bookshelf-1` trains that one.")
