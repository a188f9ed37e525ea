"""Replay buffers of transitions: uniform and prioritized.

* :class:`UniformReplay` is a preallocated ring buffer of transitions (float32 arrays, the
  oldest transition is overwritten once it is full); :meth:`UniformReplay.sample` draws a
  :class:`Batch` uniformly with replacement.
* :class:`PrioritizedReplay` is the proportional variant of prioritized experience replay
  (Schaul et al. 2015, "Prioritized Experience Replay"): transition ``i`` is drawn with
  probability ``P(i) = p_i / sum_j p_j`` where the stored priority is
  ``p_i = (|delta_i| + eps) ** alpha``; new transitions get the largest priority seen so far
  (1 before the first update), so every transition is replayed at least once in expectation.
  Batches are drawn by stratified sampling (the total priority is split into ``batch_size``
  equal segments, one uniform draw in each) and carry importance-sampling weights
  ``w_i = (N P(i)) ** -beta / max_j w_j``, the maximum taken over the batch (as in Schaul
  et al.'s Algorithm 1), so the largest weight of every batch is 1. The priorities live in a
  :class:`~reftraj.learners.sumtree.SumTree`.

The top-K episode buffers of self-imitation are in :mod:`reftraj.learners.topk`.

Every buffer draws its randomness from the ``numpy.random.Generator`` it is given, and its
``state_dict`` carries that generator's state, so a restored buffer produces the same future
samples as the original. ``load_state_dict`` validates the whole dict before changing
anything and raises :class:`~reftraj.errors.CheckpointError` naming the offending key.

Hot paths (``add``, ``sample``, ``update_priorities``) check shapes and scalars but not
every array entry for NaN; ``add_batch`` checks everything. The learner samples through
:meth:`UniformReplay.draw` (the randomness of many minibatches in one generator call),
:meth:`UniformReplay.slots` (the slots and importance weights those draws select now) and
:meth:`UniformReplay.update_from_td`, which both buffers implement, so that its update loop
treats them alike; prioritized sampling and the priority update are numba kernels.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from reftraj import _jit
from reftraj.errors import CheckpointError, ConfigError
from reftraj.learners._state import (
    F32,
    F64,
    I64,
    check_array,
    check_batch_size,
    check_float,
    check_generator,
    check_int,
    check_state,
)
from reftraj.learners.sumtree import SumTree

__all__ = ["Batch", "PrioritizedReplay", "UniformReplay"]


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

        The :class:`Batch` of the slots ``indices`` (int64, filled slots; unchecked) with
        the importance weights ``weights`` (shape like ``indices``).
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

        The storage arrays ``(obs, actions, rewards, next_obs, dones)`` over the whole
        capacity (rows past ``len(self)`` are zero), for a learner that gathers the rows of
        :meth:`slots` itself; read only.
        """
        return self._obs, self._actions, self._rewards, self._next_obs, self._dones

    def draw(self, n: int) -> Any:
        """The randomness of ``n`` sampled slots in one generator call (unchecked).

        Unchecked (``n`` >= 1, buffer not empty): the randomness of ``n`` sampled slots in
        one generator call, for :meth:`slots` in chunks of the batch size: here the slots
        themselves, uniform in ``[0, len(self))``, shape (n,), int64. ``sample(b)`` is
        ``gather(*slots(draw(b)))``.
        """
        return self._rng.integers(0, self._size, size=n)

    def slots(self, draws: Any, out: tuple[I64, F64] | None = None) -> tuple[I64, F64]:
        """The slots and the importance weights that ``draws`` select.

        The slots and the importance weights (float64, here all 1) that ``draws`` (a slice
        of :meth:`draw`'s output, shape (b,)) select from the buffer as it is now. ``out`` is
        for :class:`PrioritizedReplay` (ignored here).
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


# --------------------------------------------------------------------------------------------
# prioritized replay


class PrioritizedReplay(UniformReplay):
    """Proportional prioritized replay (Schaul et al. 2015) on a :class:`SumTree`.

    Args:
        capacity: number of transitions kept (ring buffer; the tree leaf follows the slot).
        obs_dim: observation size.
        act_dim: action size.
        rng: the generator every sample is drawn from.
        alpha: priority exponent, >= 0 (0 = uniform); the paper uses 0.6.
        beta: importance-sampling exponent in [0, 1] (1 = full correction); the paper uses
            0.4. May be changed later (e.g. annealed) through :attr:`beta`.
        eps: added to |TD error| so that no transition has zero priority, > 0.

    Raises:
        ConfigError: any argument out of range.
    """

    _KIND = "PrioritizedReplay"

    def __init__(
        self,
        capacity: int,
        obs_dim: int,
        act_dim: int,
        rng: np.random.Generator,
        alpha: float = 0.6,
        beta: float = 0.4,
        eps: float = 1e-6,
    ) -> None:
        super().__init__(capacity, obs_dim, act_dim, rng)
        alpha = check_float(alpha, "alpha")
        if alpha < 0.0:
            raise ConfigError(f"alpha must be >= 0, got {alpha}", input="alpha", value=alpha)
        eps = check_float(eps, "eps")
        if eps <= 0.0:
            raise ConfigError(f"eps must be > 0, got {eps}", input="eps", value=eps)
        self._alpha = alpha
        self._eps = eps
        self.beta = beta
        self._tree = SumTree(self._capacity)
        self._max_priority = 1.0  # Schaul et al.: p_1 = 1, then the largest priority seen
        self._pbuf = np.zeros(0, dtype=np.float64)  # the priorities of update_from_td

    @property
    def alpha(self) -> float:
        """Priority exponent."""
        return self._alpha

    @property
    def eps(self) -> float:
        """Added to |TD error| before the exponent."""
        return self._eps

    @property
    def beta(self) -> float:
        """Importance-sampling exponent in [0, 1]."""
        return self._beta

    @beta.setter
    def beta(self, value: float) -> None:
        v = check_float(value, "beta")
        if not 0.0 <= v <= 1.0:
            raise ConfigError(f"beta must be in [0, 1], got {v}", input="beta", value=v)
        self._beta = v

    @property
    def max_priority(self) -> float:
        """Priority given to new transitions: max(1, largest stored priority so far)."""
        return self._max_priority

    @property
    def tree(self) -> SumTree:
        """The sum tree of stored priorities ``(|td| + eps) ** alpha`` (do not modify)."""
        return self._tree

    def priorities(self) -> F64:
        """Stored priorities of the filled slots, shape (len(self),); a copy."""
        return self._tree.leaf_values(self._size)

    def _added_one(self, slot: int) -> None:
        self._tree.set(slot, self._max_priority)

    def _added_many(self, slots: I64) -> None:
        self._tree.assign(slots.astype(np.int64), np.full(slots.size, self._max_priority))

    def sample(self, batch_size: int) -> Batch:
        """Draw ``batch_size`` transitions with probability proportional to their priority.

        Stratified: the total priority is split into ``batch_size`` equal segments and one
        prefix sum is drawn uniformly in each. The weights are
        ``(p_min / p_i) ** beta`` = ``(N P(i)) ** -beta / max_j (N P(j)) ** -beta`` over the
        batch.

        Returns:
            A :class:`Batch` whose ``indices`` go back to :meth:`update_priorities`.

        Raises:
            ConfigError: ``batch_size`` is not a positive integer, or the buffer is empty.
        """
        return super().sample(batch_size)

    def draw(self, n: int) -> Any:
        """The uniform draws of ``n`` sampled slots in one generator call (unchecked).

        Unchecked (``n`` >= 1): the uniform draws in [0, 1) of ``n`` sampled slots, float64,
        shape (n,), in one generator call; :meth:`slots` turns a batch's share of them into
        slots with the priorities of that moment.
        """
        return self._rng.random(n)

    def slots(self, draws: Any, out: tuple[I64, F64] | None = None) -> tuple[I64, F64]:
        """The slots and importance weights that the uniform ``draws`` select.

        The slots and importance weights (float64; :meth:`sample` rounds them to float32)
        that the uniform ``draws`` (shape (b,), overwritten) select by stratified sampling
        from the current priorities. ``out``: arrays of shape (b,) to write them into (new
        arrays otherwise).

        Raises:
            ConfigError: all priorities are 0 (only if ``(|td| + eps) ** alpha`` underflowed
                everywhere).
        """
        tree = self._tree
        if not tree.total > 0.0:
            raise ConfigError("all priorities are 0; cannot sample", input="batch_size")
        b = draws.shape[0]
        idx, w = out if out is not None else (np.empty(b, np.int64), np.empty(b, np.float64))
        tree.search(draws, idx, w)
        _weights_kernel(w, self._beta)
        return idx, w

    def update_priorities(self, indices: ArrayLike, td_errors: ArrayLike) -> None:
        """Set the priorities of sampled transitions from their new TD errors.

        Stored priority ``(|td| + eps) ** alpha``; the priority of new transitions becomes the
        largest stored so far. Repeated indices: the last one wins.

        Args:
            indices: ``Batch.indices`` of the sampled transitions, shape (K,).
            td_errors: their TD errors, shape (K,), finite.

        Raises:
            ConfigError: shapes differ, an index is not a filled slot, or a TD error is not
                finite.
        """
        idx = np.asarray(indices)
        if idx.dtype != np.int64:
            if idx.size and idx.dtype.kind not in "iu":
                raise ConfigError(
                    f"indices must be integers, got dtype {idx.dtype}", input="indices"
                )
            idx = idx.astype(np.int64)
        td = np.asarray(td_errors, dtype=np.float64)
        if idx.ndim != 1 or td.shape != idx.shape:
            raise ConfigError(
                f"indices and td_errors must be 1-D of equal length, got shapes {idx.shape} "
                f"and {td.shape}",
                input="td_errors",
            )
        if idx.size == 0:
            return
        # One unsigned max checks 0 <= idx < size (negative indices wrap to huge values).
        if not int(np.ascontiguousarray(idx).view(np.uint64).max()) < self._size:
            raise ConfigError(
                f"indices must be filled slots in [0, {self._size}), got range "
                f"[{idx.min()}, {idx.max()}]",
                input="indices",
            )
        self.update_from_td(idx, td[None, :])

    def update_from_td(self, indices: I64, td: Any) -> None:
        """Unchecked :meth:`update_priorities` from TD errors.

        Unchecked :meth:`update_priorities` for sampled ``indices`` (shape (B,), filled
        slots) with the TD error ``max_k |td[k, i]|`` of ``td`` (shape (K, B), float32 or
        float64; e.g. the twin critics' errors): the same as
        ``update_priorities(indices, np.abs(td).max(axis=0))``.

        Raises:
            ConfigError: a TD error (or a priority) is not finite; nothing changes then.
        """
        b = indices.size
        if self._pbuf.size < b:
            self._pbuf = np.zeros(b, dtype=np.float64)
        p = self._pbuf[:b]
        ok = _priorities_kernel(td, self._eps, self._alpha, p) and self._tree.assign(indices, p)
        if not ok:
            raise ConfigError("td_errors must be finite (no NaN or inf)", input="td_errors")
        if self._tree.max_priority > self._max_priority:
            self._max_priority = self._tree.max_priority

    def state_dict(self) -> dict[str, Any]:
        """As :meth:`UniformReplay.state_dict`, plus the priorities and hyperparameters."""
        d = super().state_dict()
        d["priorities"] = self.priorities()
        d["max_priority"] = self._max_priority
        d["alpha"] = self._alpha
        d["beta"] = self._beta
        d["eps"] = self._eps
        return d

    _EQUAL = (*UniformReplay._EQUAL, "alpha", "eps")
    _ROWS = (*UniformReplay._ROWS, "priorities")

    def _like(self) -> PrioritizedReplay:
        rng = np.random.Generator(type(self._rng.bit_generator)())
        return PrioritizedReplay(
            self._capacity, self.obs_dim, self.act_dim, rng, self._alpha, self._beta, self._eps
        )

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` output; ``beta`` is restored (it may be annealed).

        Raises:
            CheckpointError: as :meth:`UniformReplay.load_state_dict`; also when the saved
                ``alpha`` or ``eps`` differ from this buffer's (the priorities would mean
                something else) or a priority is not positive.
        """
        w = self._KIND
        self._check_state(state)
        for key, ok, want in (
            ("beta", 0.0 <= state["beta"] <= 1.0, "in [0, 1]"),
            ("max_priority", state["max_priority"] > 0.0, "> 0"),
            ("priorities", not (state["priorities"] <= 0.0).any(), "> 0"),
        ):
            if not ok:
                raise CheckpointError(f"{w} checkpoint key {key!r} must be {want}", input=key)
        self._apply_state(state)
        self._tree.restore(state["priorities"].astype(np.float64))
        self._max_priority = float(state["max_priority"])
        self._beta = float(state["beta"])


@_jit.njit
def _weights_kernel(p: F64, beta: float) -> None:  # pragma: no cover - compiled
    """The importance weights of a batch whose priorities are ``p``, in place.

    ``(min(p) / p) ** beta``.
    """
    pmin = p[0]
    for i in range(1, p.shape[0]):
        if p[i] < pmin:
            pmin = p[i]
    for i in range(p.shape[0]):
        p[i] = (pmin / p[i]) ** beta


@_jit.njit
def _priorities_kernel(td: Any, eps: float, alpha: float, out: F64) -> bool:  # pragma: no cover
    """Priorities from TD errors; False if some ``td`` is not finite.

    ``out[i] = (max_k |td[k, i]| + eps) ** alpha`` in float64; False if some ``td`` is not
    finite.
    """
    for i in range(td.shape[1]):
        m = 0.0
        for k in range(td.shape[0]):
            v = np.float64(td[k, i])
            if not np.isfinite(v):
                return False
            v = abs(v)
            if v > m:
                m = v
        out[i] = (m + eps) ** alpha
    return True
