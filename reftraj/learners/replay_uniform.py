"""The uniform replay buffer: a ring buffer of transitions and the minibatch it samples.

:class:`UniformReplay` preallocates float32 arrays, overwrites the oldest transition once it is
full, and draws a :class:`Batch` uniformly with replacement; :mod:`reftraj.learners.replay`
describes both buffers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from reftraj.errors import CheckpointError, ConfigError
from reftraj.learners._state import (
    F32,
    F64,
    I64,
    check_array,
    check_batch_size,
    check_generator,
    check_int,
    check_state,
)

__all__ = ["Batch", "UniformReplay"]


@dataclass(frozen=True)
class Batch:
    """A minibatch of transitions.

    Attributes:
        obs: observations, shape (B, obs_dim), float32.
        actions: actions, shape (B, act_dim), float32.
        rewards: rewards, shape (B,), float32.
        next_obs: next observations, shape (B, obs_dim), float32.
        dones: 1.0 where the transition terminated the episode (no bootstrapping from
            ``next_obs``), else 0.0; shape (B,), float32.
        weights: importance-sampling weights, shape (B,), float32 (all ones for uniform
            replay; in (0, 1] with maximum 1 for prioritized replay).
        indices: buffer slots of the transitions, shape (B,), int64; pass them back to
            ``update_priorities``.
    """

    obs: F32
    actions: F32
    rewards: F32
    next_obs: F32
    dones: F32
    weights: F32
    indices: I64


class UniformReplay:
    """Ring buffer of transitions, sampled uniformly with replacement.

    Args:
        capacity: number of transitions kept; once full the oldest one is overwritten.
        obs_dim: observation size.
        act_dim: action size.
        rng: the generator every sample is drawn from (its state is saved by
            :meth:`state_dict`).

    Raises:
        ConfigError: a size is not a positive integer or ``rng`` is not a Generator.
    """

    def __init__(self, capacity: int, obs_dim: int, act_dim: int, rng: np.random.Generator) -> None:
        self._capacity = check_int(capacity, "capacity")
        self.obs_dim = check_int(obs_dim, "obs_dim")
        self.act_dim = check_int(act_dim, "act_dim")
        self._rng = check_generator(rng)
        n = self._capacity
        self._obs = np.zeros((n, self.obs_dim), dtype=np.float32)
        self._actions = np.zeros((n, self.act_dim), dtype=np.float32)
        self._rewards = np.zeros(n, dtype=np.float32)
        self._next_obs = np.zeros((n, self.obs_dim), dtype=np.float32)
        self._dones = np.zeros(n, dtype=np.float32)
        self._size = 0
        self._pos = 0  # next slot to write
        self._ones: dict[int, F64] = {}

    # -- properties ---------------------------------------------------------------------------

    @property
    def capacity(self) -> int:
        """Maximum number of transitions kept."""
        return self._capacity

    @property
    def rng(self) -> np.random.Generator:
        """The generator samples are drawn from."""
        return self._rng

    def __len__(self) -> int:
        return self._size

    # -- adding -------------------------------------------------------------------------------

    def add(
        self,
        obs: ArrayLike,
        action: ArrayLike,
        reward: float,
        next_obs: ArrayLike,
        done: bool | float,
    ) -> None:
        """Store one transition, overwriting the oldest one when the buffer is full.

        Args:
            obs: observation, shape (obs_dim,).
            action: action, shape (act_dim,).
            reward: scalar reward (finite).
            next_obs: observation after the action, shape (obs_dim,).
            done: True (or 1.0) if the episode terminated here (no bootstrapping).

        Raises:
            ConfigError: wrong shape or a non-finite reward.
        """
        if np.shape(obs) != (self.obs_dim,):
            raise ConfigError(
                f"obs must have shape ({self.obs_dim},), got {np.shape(obs)}", input="obs"
            )
        if np.shape(next_obs) != (self.obs_dim,):
            raise ConfigError(
                f"next_obs must have shape ({self.obs_dim},), got {np.shape(next_obs)}",
                input="next_obs",
            )
        if np.shape(action) != (self.act_dim,):
            raise ConfigError(
                f"action must have shape ({self.act_dim},), got {np.shape(action)}",
                input="action",
            )
        r = float(reward)
        if not math.isfinite(r):
            raise ConfigError(f"reward must be finite, got {reward!r}", input="reward", value=r)
        i = self._pos
        self._obs[i] = obs
        self._actions[i] = action
        self._rewards[i] = r
        self._next_obs[i] = next_obs
        self._dones[i] = 1.0 if done else 0.0
        self._pos = (i + 1) % self._capacity
        if self._size < self._capacity:
            self._size += 1
        self._added_one(i)

    def add_batch(
        self,
        obs: ArrayLike,
        actions: ArrayLike,
        rewards: ArrayLike,
        next_obs: ArrayLike,
        dones: ArrayLike,
    ) -> None:
        """Store N transitions at once (e.g. a finished episode), oldest first.

        If N exceeds the capacity only the last ``capacity`` transitions are kept, as if they
        had been added one by one.

        Args:
            obs: shape (N, obs_dim).
            actions: shape (N, act_dim).
            rewards: shape (N,).
            next_obs: shape (N, obs_dim).
            dones: shape (N,), truthy where the episode terminated.

        Raises:
            ConfigError: inconsistent shapes or non-finite values.
        """
        n = int(np.shape(rewards)[0]) if np.ndim(rewards) == 1 else -1
        if n < 0:
            raise ConfigError(
                f"rewards must have shape (N,), got {np.shape(rewards)}", input="rewards"
            )
        o = check_array(obs, "obs", (n, self.obs_dim), np.float32)
        a = check_array(actions, "actions", (n, self.act_dim), np.float32)
        r = check_array(rewards, "rewards", (n,), np.float32)
        no = check_array(next_obs, "next_obs", (n, self.obs_dim), np.float32)
        d = (check_array(dones, "dones", (n,), np.float64) != 0).astype(np.float32)
        if n == 0:
            return
        cap = self._capacity
        skip = max(0, n - cap)  # the first `skip` rows would be overwritten within the batch
        slots = (self._pos + skip + np.arange(n - skip)) % cap
        self._obs[slots] = o[skip:]
        self._actions[slots] = a[skip:]
        self._rewards[slots] = r[skip:]
        self._next_obs[slots] = no[skip:]
        self._dones[slots] = d[skip:]
        self._pos = (self._pos + n) % cap
        self._size = min(cap, self._size + n)
        self._added_many(slots)

    def _added_one(self, slot: int) -> None:
        """Hook: one transition was written to ``slot``."""

    def _added_many(self, slots: I64) -> None:
        """Hook: transitions were written to the (distinct) ``slots``."""

    # -- sampling -----------------------------------------------------------------------------

    def _check_sample(self, batch_size: int) -> int:
        if type(batch_size) is not int or batch_size <= 0:
            batch_size = check_batch_size(batch_size)
        if self._size == 0:
            raise ConfigError(
                "cannot sample from an empty replay buffer; add transitions first",
                input="batch_size",
                value=batch_size,
            )
        return batch_size

    def gather(self, indices: I64, weights: F32) -> Batch:
        """The :class:`Batch` of the slots ``indices`` with the importance weights ``weights``.

        ``indices`` are int64 filled slots, unchecked; ``weights`` has the shape of ``indices``.
        """
        return Batch(
            obs=self._obs.take(indices, axis=0),
            actions=self._actions.take(indices, axis=0),
            rewards=self._rewards.take(indices),
            next_obs=self._next_obs.take(indices, axis=0),
            dones=self._dones.take(indices),
            weights=weights,
            indices=indices,
        )

    def columns(self) -> tuple[F32, F32, F32, F32, F32]:
        """The storage arrays over the whole capacity (read only).

        ``(obs, actions, rewards, next_obs, dones)``; rows past ``len(self)`` are zero. For a
        learner that gathers the rows of :meth:`slots` itself.
        """
        return self._obs, self._actions, self._rewards, self._next_obs, self._dones

    def draw(self, n: int) -> Any:
        """The randomness of ``n`` sampled slots in one generator call (unchecked).

        Unchecked: ``n`` >= 1 and the buffer not empty. :meth:`slots` takes it in chunks of the
        batch size; here it is the slots themselves, uniform in ``[0, len(self))``, shape (n,),
        int64. ``sample(b)`` is ``gather(*slots(draw(b)))``.
        """
        return self._rng.integers(0, self._size, size=n)

    def slots(self, draws: Any, out: tuple[I64, F64] | None = None) -> tuple[I64, F64]:
        """The slots and the importance weights that ``draws`` select.

        ``draws`` is a slice of :meth:`draw`'s output, shape (b,); the slots are taken from the
        buffer as it is now and the weights are float64, here all 1. ``out`` is for
        :class:`PrioritizedReplay` (ignored here).
        """
        b = draws.shape[0]
        ones = self._ones.get(b)
        if ones is None:
            ones = self._ones[b] = np.ones(b)
        return draws, ones

    def sample(self, batch_size: int) -> Batch:
        """Draw ``batch_size`` transitions (uniformly with replacement here).

        Returns:
            A :class:`Batch`; its ``weights`` are all 1 for uniform replay.

        Raises:
            ConfigError: ``batch_size`` is not a positive integer, or the buffer is empty.
        """
        idx, w = self.slots(self.draw(self._check_sample(batch_size)))
        return self.gather(idx, w.astype(np.float32))

    def update_from_td(self, indices: I64, td: F32) -> None:
        """Unchecked :meth:`update_priorities` from TD errors (no-op here).

        Unchecked :meth:`update_priorities` of sampled ``indices`` with the TD error
        ``max_k |td[k, i]|`` of ``td`` (shape (K, B), float32: the twin critics' errors).
        No-op here.
        """

    def update_priorities(self, indices: ArrayLike, td_errors: ArrayLike) -> None:
        """No-op (uniform replay has no priorities); present so learners need not care."""

    # -- checkpoints --------------------------------------------------------------------------

    _KIND = "UniformReplay"

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to resume: the stored transitions, the ring position and the rng.

        Only the filled part of the arrays is saved (shape (len(self), ...)).
        """
        n = self._size
        return {
            "capacity": self._capacity,
            "obs_dim": self.obs_dim,
            "act_dim": self.act_dim,
            "size": n,
            "pos": self._pos,
            "obs": self._obs[:n].copy(),
            "actions": self._actions[:n].copy(),
            "rewards": self._rewards[:n].copy(),
            "next_obs": self._next_obs[:n].copy(),
            "dones": self._dones[:n].copy(),
            "rng": self._rng.bit_generator.state,
        }

    _EQUAL: tuple[str, ...] = ("capacity", "obs_dim", "act_dim")
    _ROWS: tuple[str, ...] = ("obs", "actions", "rewards", "next_obs", "dones")

    def _like(self) -> UniformReplay:
        """A fresh, empty buffer with this one's settings (its state is the template)."""
        rng = np.random.Generator(type(self._rng.bit_generator)())
        return UniformReplay(self._capacity, self.obs_dim, self.act_dim, rng)

    def _check_state(self, state: dict[str, Any]) -> None:
        """Check ``state`` fully against a fresh buffer's own (nothing is changed)."""
        w = self._KIND
        check_state(state, self._like().state_dict(), w, equal=self._EQUAL)
        size, pos, cap = state["size"], state["pos"], self._capacity
        if size > cap:
            raise CheckpointError(
                f"{w} checkpoint key 'size' is {size}, more than the capacity {cap}",
                input="size",
            )
        if pos >= cap or (size < cap and pos != size):
            raise CheckpointError(
                f"{w} checkpoint key 'pos' is {pos}, inconsistent with size {size} and "
                f"capacity {cap}",
                input="pos",
            )
        for key in self._ROWS:
            if state[key].shape[0] != size:
                raise CheckpointError(
                    f"{w} checkpoint key {key!r} has {state[key].shape[0]} rows, expected "
                    f"the size {size}",
                    input=key,
                )

    def _apply_state(self, state: dict[str, Any]) -> None:
        n = state["size"]
        for name in ("obs", "actions", "rewards", "next_obs", "dones"):
            arr = getattr(self, "_" + name)
            arr[:n] = state[name]
            arr[n:] = 0.0
        self._size = n
        self._pos = int(state["pos"])
        self._rng.bit_generator.state = state["rng"]

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` output (validated first; nothing changes on error).

        Raises:
            CheckpointError: a key is missing, unexpected, has the wrong shape or type, or
                does not match this buffer's capacity and sizes; the message names the key.
        """
        self._check_state(state)
        self._apply_state(state)
