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
every array entry for NaN; ``add_batch`` checks everything. The learner uses the unchecked
underscored fast paths (``_draw_indices``, ``_sample_weights``, ``_update_max_abs``); where
numba is installed (:mod:`reftraj._jit`) prioritized sampling and the priority update run as
compiled kernels with the NumPy path's results (the power ``x ** alpha`` / ``x ** beta``
stays NumPy's in both, as NumPy's vectorized ``power`` need not round like libm's ``pow``).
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
    ckpt_array,
    ckpt_float,
    ckpt_int,
    ckpt_rng,
)
from reftraj.learners.sumtree import SumTree, _descend_kernel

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
        self._ones: dict[int, F32] = {}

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

    def _gather(self, idx: I64, weights: F32) -> Batch:
        return Batch(
            obs=self._obs.take(idx, axis=0),
            actions=self._actions.take(idx, axis=0),
            rewards=self._rewards.take(idx),
            next_obs=self._next_obs.take(idx, axis=0),
            dones=self._dones.take(idx),
            weights=weights,
            indices=idx,
        )

    def _columns(self) -> tuple[F32, F32, F32, F32, F32]:
        """The storage arrays ``(obs, actions, rewards, next_obs, dones)`` over the whole
        capacity (rows past ``len(self)`` are zero); for the learner's gather (read only)."""
        return self._obs, self._actions, self._rewards, self._next_obs, self._dones

    def _draw_indices(self, n: int) -> I64:
        """Unchecked: the slots :meth:`sample` (``n``) would draw (buffer not empty)."""
        return self._rng.integers(0, self._size, size=n)

    def sample(self, batch_size: int) -> Batch:
        """Draw ``batch_size`` transitions uniformly with replacement.

        Returns:
            A :class:`Batch` with all weights 1.

        Raises:
            ConfigError: ``batch_size`` is not a positive integer, or the buffer is empty.
        """
        b = self._check_sample(batch_size)
        idx = self._draw_indices(b)
        return self._gather(idx, np.ones(b, dtype=np.float32))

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

    def _validate_state(self, state: dict[str, Any]) -> dict[str, Any]:
        """Check ``state`` fully; return the converted values (nothing is changed yet)."""
        w = self._KIND
        ckpt_int(state, "capacity", w, self._capacity)
        ckpt_int(state, "obs_dim", w, self.obs_dim)
        ckpt_int(state, "act_dim", w, self.act_dim)
        size = ckpt_int(state, "size", w)
        if size > self._capacity:
            raise CheckpointError(
                f"{w} checkpoint key 'size' is {size}, more than the capacity {self._capacity}",
                input="size",
            )
        pos = ckpt_int(state, "pos", w)
        expected_pos = size % self._capacity if size < self._capacity else None
        if pos >= self._capacity or (expected_pos is not None and pos != expected_pos):
            raise CheckpointError(
                f"{w} checkpoint key 'pos' is {pos}, inconsistent with size {size} and "
                f"capacity {self._capacity}",
                input="pos",
            )
        out: dict[str, Any] = {"size": size, "pos": pos}
        out["obs"] = ckpt_array(state, "obs", w, (size, self.obs_dim), np.float32)
        out["actions"] = ckpt_array(state, "actions", w, (size, self.act_dim), np.float32)
        out["rewards"] = ckpt_array(state, "rewards", w, (size,), np.float32)
        out["next_obs"] = ckpt_array(state, "next_obs", w, (size, self.obs_dim), np.float32)
        out["dones"] = ckpt_array(state, "dones", w, (size,), np.float32)
        out["rng"] = ckpt_rng(state, "rng", w, self._rng).bit_generator.state
        return out

    def _apply_state(self, v: dict[str, Any]) -> None:
        n = v["size"]
        for name in ("obs", "actions", "rewards", "next_obs", "dones"):
            arr = getattr(self, "_" + name)
            arr[:n] = v[name]
            arr[n:] = 0.0
        self._size = n
        self._pos = v["pos"]
        self._rng.bit_generator.state = v["rng"]

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` output (validated first; nothing changes on error).

        Raises:
            CheckpointError: a key is missing, has the wrong shape or type, or does not match
                this buffer's capacity and sizes; the message names the key.
        """
        self._apply_state(self._validate_state(state))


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
        self._strata = np.arange(1 << 10, dtype=np.float64)
        self._jit = _jit.enabled()
        self._pbuf = np.zeros(0, dtype=np.float64)  # priorities of the compiled update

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
        return self._tree._leaves[: self._size].copy()

    def _added_one(self, slot: int) -> None:
        self._tree._set_one(slot, self._max_priority)

    def _added_many(self, slots: I64) -> None:
        self._tree._update(slots, np.full(slots.size, self._max_priority), unique=True)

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
        b = self._check_sample(batch_size)
        idx, w = self._sample_weights(b)
        return self._gather(idx, w.astype(np.float32))

    def _draw_uniforms(self, n: int) -> F64:
        """Unchecked: the uniform draws of the next ``n / b`` calls ``_sample_weights(b)``, in
        one generator call (the same numbers), for ``_sample_weights(b, out, u)``."""
        return self._rng.random(n)

    def _sample_weights(
        self, b: int, out: tuple[I64, F64] | None = None, u: F64 | None = None
    ) -> tuple[I64, F64]:
        """Unchecked :meth:`sample` (``b`` >= 1, buffer not empty) without the gather: the
        slots and their importance-sampling weights (float64; :meth:`sample` rounds them to
        float32). ``out``: arrays of shape (b,) to write them into (new arrays otherwise);
        ``u``: this call's share of :meth:`_draw_uniforms` (overwritten), instead of drawing."""
        tree = self._tree
        excl = tree._prefix()
        if not excl[-1] > 0.0:  # only if (|td| + eps) ** alpha underflowed everywhere
            raise ConfigError("all priorities are 0; cannot sample", input="batch_size")
        prefix = self._rng.random(b) if u is None else u
        if self._jit:
            idx, w = out if out is not None else (np.empty(b, np.int64), np.empty(b, np.float64))
            if not _stratified_kernel(
                tree._nodes, tree._offsets, tree.fanout, excl, prefix, idx, w
            ):  # rounding landed on an empty leaf: w holds the leaves' priorities
                j, p = tree._repair(prefix, idx, w)
                idx[:] = j
                np.divide(p.min(), p, out=w)
        else:
            if b > self._strata.size:
                self._strata = np.arange(b, dtype=np.float64)
            prefix += self._strata[:b]
            prefix *= tree.total / b
            idx, p = tree._find(prefix)
            w = np.divide(p.min(), p)
            if out is not None:
                out[0][:] = idx
                out[1][:] = w
                idx, w = out
        if self._beta != 1.0:
            np.power(w, self._beta, out=w)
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
        p = np.abs(td)
        p += self._eps
        if self._alpha != 1.0:
            np.power(p, self._alpha, out=p)
        m = p.max()
        if not math.isfinite(m):
            raise ConfigError("td_errors must be finite (no NaN or inf)", input="td_errors")
        self._tree._update(idx, p, unique=False, pmax=m)
        if self._tree.max_priority > self._max_priority:
            self._max_priority = self._tree.max_priority

    def _update_max_abs(self, indices: I64, td: F32) -> None:
        """Unchecked :meth:`update_priorities` for sampled ``indices`` (shape (B,), filled
        slots) with the TD error ``max_k |td[k, i]|`` of ``td`` (shape (K, B), float32; e.g.
        twin critics' errors), as ``update_priorities(indices, np.abs(td).max(axis=0))``.

        Raises:
            ConfigError: a TD error (or a priority) is not finite; nothing changes then.
        """
        b = indices.size
        if self._jit:
            if self._pbuf.size < b:
                self._pbuf = np.zeros(b, dtype=np.float64)
            p = self._pbuf[:b]
            finite = _max_abs_kernel(td, self._eps, p)
        else:
            p = np.abs(td).max(axis=0).astype(np.float64)
            p += self._eps
            finite = True
        if finite and self._alpha != 1.0:
            np.power(p, self._alpha, out=p)
        if not (finite and self._tree._update_finite(indices, p)):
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

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` output; ``beta`` is restored (it may be annealed).

        Raises:
            CheckpointError: as :meth:`UniformReplay.load_state_dict`; also when the saved
                ``alpha`` or ``eps`` differ from this buffer's (the priorities would mean
                something else) or a priority is not positive.
        """
        w = self._KIND
        v = self._validate_state(state)
        for key, mine in (("alpha", self._alpha), ("eps", self._eps)):
            theirs = ckpt_float(state, key, w)
            if theirs != mine:
                raise CheckpointError(
                    f"{w} checkpoint key {key!r} is {theirs}, this buffer has {mine}", input=key
                )
        beta = ckpt_float(state, "beta", w)
        if not 0.0 <= beta <= 1.0:
            raise CheckpointError(
                f"{w} checkpoint key 'beta' is {beta}, not in [0, 1]", input="beta"
            )
        maxp = ckpt_float(state, "max_priority", w)
        if maxp <= 0.0:
            raise CheckpointError(
                f"{w} checkpoint key 'max_priority' must be > 0, got {maxp}", input="max_priority"
            )
        pri = ckpt_array(state, "priorities", w, (v["size"],), np.float64)
        if pri.size and not pri.min() > 0.0:
            raise CheckpointError(
                f"{w} checkpoint key 'priorities' must be > 0, got min {pri.min()}",
                input="priorities",
            )
        self._apply_state(v)
        self._tree._restore(pri)
        self._max_priority = maxp
        self._beta = beta


@_jit.njit
def _stratified_kernel(
    nodes: F64, offsets: I64, fanout: int, excl: F64, prefix: F64, out_j: I64, out_w: F64
) -> bool:  # pragma: no cover - compiled
    """Compiled stratified draw of :meth:`PrioritizedReplay._sample_weights`: ``prefix`` holds
    ``b`` uniform draws in [0, 1) and becomes ``(u_i + i) * total / b``; then the leaves
    (:func:`~reftraj.learners.sumtree._descend_kernel`) and the weights ``min(p) / p`` (before
    the power beta). Returns False, with the leaves' priorities in ``out_w``, if some leaf
    found is empty."""
    b = prefix.shape[0]
    scale = excl[excl.shape[0] - 1] / b
    for i in range(b):
        prefix[i] = (prefix[i] + i) * scale
    if not _descend_kernel(nodes, offsets, fanout, excl, prefix, out_j, out_w):
        return False
    pmin = out_w[0]
    for i in range(1, b):
        if out_w[i] < pmin:
            pmin = out_w[i]
    for i in range(b):
        out_w[i] = pmin / out_w[i]
    return True


@_jit.njit
def _max_abs_kernel(td: F32, eps: float, out: F64) -> bool:  # pragma: no cover - compiled
    """``out[i] = float64(max_k |td[k, i]|) + eps``; False if some ``td`` is not finite."""
    for i in range(td.shape[1]):
        m = np.float32(0.0)
        for k in range(td.shape[0]):
            v = td[k, i]
            if not np.isfinite(v):
                return False
            v = abs(v)
            if v > m:
                m = v
        out[i] = np.float64(m) + eps
    return True
