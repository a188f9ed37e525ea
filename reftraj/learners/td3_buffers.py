"""TD3's buffers: built from the configuration, and an update's random draws from them.

:class:`~reftraj.learners.td3.TD3` keeps a replay buffer (prioritized or uniform) and, when it
self-imitates, a top-K buffer of its best episodes (one per goal with several goals); the
functions here build them from a :class:`~reftraj.learners.td3_config.TD3Config`, for a new
learner and for a checkpoint being restored alike.

An update draws its random numbers :data:`CHUNK` minibatches per generator call (fewer calls,
the same numbers as drawing them step by step): :func:`minibatch_randomness` for the critic
steps, :func:`bc_minibatches` for the actor steps' behaviour cloning.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np

from reftraj.learners._state import F32, I64
from reftraj.learners.replay import PrioritizedReplay, UniformReplay
from reftraj.learners.td3_config import TD3Config
from reftraj.learners.topk import GoalTopK, TopKEpisodes

__all__ = ["CHUNK", "bc_minibatches", "minibatch_randomness", "new_replay", "new_top_k"]

#: Minibatches whose random numbers are drawn per generator call.
CHUNK = 16


def new_replay(
    config: TD3Config, obs_dim: int, act_dim: int, rng: np.random.Generator
) -> UniformReplay:
    """An empty replay buffer: prioritized (``config.per_*``) or uniform, drawing from ``rng``."""
    c = config
    if c.prioritized:
        return PrioritizedReplay(
            c.buffer_size, obs_dim, act_dim, rng, c.per_alpha, c.per_beta, c.per_eps
        )
    return UniformReplay(c.buffer_size, obs_dim, act_dim, rng)


def new_top_k(
    config: TD3Config, obs_dim: int, act_dim: int, rng: np.random.Generator
) -> TopKEpisodes | GoalTopK | None:
    """An empty top-K buffer, per goal when ``config.n_goals`` > 1; None without self-imitation."""
    c = config
    if not c.self_imitation:
        return None
    if c.n_goals > 1:
        return GoalTopK(c.n_goals, c.goal_top_k, obs_dim, act_dim, rng, c.goal_min_fill)
    return TopKEpisodes(c.top_k, obs_dim, act_dim, rng)


def minibatch_randomness(
    config: TD3Config, act_dim: int, rng: np.random.Generator, replay: UniformReplay, n: int
) -> Iterator[tuple[F32, Any]]:
    """The random numbers of ``n`` critic steps, in chunks of up to :data:`CHUNK` steps.

    Each chunk of ``k`` steps: the target-policy smoothing noise from ``rng``, clipped,
    (k, batch_size, act_dim) float32; and the replay's draws of ``k`` minibatches
    (:meth:`UniformReplay.draw <reftraj.learners.replay.UniformReplay.draw>`), which
    :meth:`~reftraj.learners.replay.UniformReplay.slots` turns into slots one batch at a time.
    """
    c = config
    done = 0
    while done < n:
        k = min(CHUNK, n - done)
        noise = rng.standard_normal((k, c.batch_size, act_dim), dtype=np.float32)
        noise *= c.policy_noise
        np.clip(noise, -c.noise_clip, c.noise_clip, out=noise)
        yield noise, replay.draw(k * c.batch_size)
        done += k


def bc_minibatches(
    top_k: TopKEpisodes | GoalTopK, batch_size: int, n: int
) -> Iterator[tuple[F32, F32, I64]]:
    """``n`` top-K minibatches ``(obs, actions, rows)``, drawn :data:`CHUNK` at a time.

    ``obs`` and ``actions`` are the buffer's stored arrays (read only), ``rows`` the
    ``batch_size`` drawn row indices of one minibatch.
    """
    done = 0
    while done < n:
        k = min(CHUNK, n - done)
        obs, act, rows = top_k.draw_rows(k * batch_size)
        for j in range(k):
            yield obs, act, rows[j * batch_size : (j + 1) * batch_size]
        done += k
