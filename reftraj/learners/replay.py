"""Replay buffers: uniform, prioritized (sum tree) and the top-K episode buffers.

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
  et al.'s Algorithm 1), so the largest weight of every batch is 1.
* :class:`SumTree` holds the priorities. It is a complete ``fanout``-ary tree (``fanout = 2``
  is the classic binary sum tree) whose every internal node is the sum of its children,
  recomputed from them after each batch of updates (never patched with deltas, so no rounding
  drift accumulates). The top level (at most ``top_size`` nodes) is searched with a prefix-sum
  array and ``np.searchsorted``; each lower level is one vectorized step over the whole
  query batch. The default (``fanout = 32``, ``top_size = 4096``) needs one descent step
  (a 100 x 32 gather, a matmul for the children's prefix sums and a compare) below a
  3125-node top for a 1e5-transition buffer, instead of 17 binary steps: on the 2-core
  development machine ``sample(100)`` + ``update_priorities`` from a full 1e5 buffer take
  ~65 us together (median of 1000), against ~150 us for the binary tree (``fanout = 2``).
* :class:`TopKEpisodes` keeps the K best clean successes (reached the goal, never collided),
  ranked by return, for the behaviour-cloning loss of the paper (Ota et al. 2019, K = 5);
  :class:`GoalTopK` keeps one such buffer per training goal (K = 2) and is ready once 20% of
  its slots are filled.

Every buffer draws its randomness from the ``numpy.random.Generator`` it is given, and its
``state_dict`` carries that generator's state, so a restored buffer produces the same future
samples as the original. ``load_state_dict`` validates the whole dict before changing
anything and raises :class:`~reftraj.errors.CheckpointError` naming the offending key.

Hot paths (``add``, ``sample``, ``update_priorities``) check shapes and scalars but not
every array entry for NaN; ``add_batch`` and ``TopKEpisodes.offer`` check everything.
"""

from __future__ import annotations

import bisect
import math
import operator
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from reftraj.errors import CheckpointError, ConfigError
from reftraj.learners.protocol import Episode

__all__ = [
    "Batch",
    "GoalTopK",
    "PrioritizedReplay",
    "SumTree",
    "TopKEpisodes",
    "UniformReplay",
]

F32 = NDArray[np.float32]
F64 = NDArray[np.float64]
I64 = NDArray[np.int64]


# --------------------------------------------------------------------------------------------
# validation helpers


def _int(value: Any, name: str, minimum: int = 1) -> int:
    """``value`` as an int >= ``minimum``, or a ConfigError naming ``name``."""
    if isinstance(value, bool):
        raise ConfigError(f"{name} must be an integer, got {value!r}", input=name, value=value)
    try:
        ivalue = operator.index(value)
    except TypeError:
        raise ConfigError(
            f"{name} must be an integer, got {value!r}", input=name, value=value
        ) from None
    if ivalue < minimum:
        raise ConfigError(f"{name} must be >= {minimum}, got {ivalue}", input=name, value=value)
    return ivalue


def _float(value: Any, name: str) -> float:
    """``value`` as a finite float, or a ConfigError naming ``name``."""
    try:
        fvalue = float(value)
    except (TypeError, ValueError):
        raise ConfigError(
            f"{name} must be a number, got {value!r}", input=name, value=value
        ) from None
    if not math.isfinite(fvalue):
        raise ConfigError(f"{name} must be finite, got {value!r}", input=name, value=value)
    return fvalue


def _generator(rng: Any, name: str = "rng") -> np.random.Generator:
    if not isinstance(rng, np.random.Generator):
        raise ConfigError(
            f"{name} must be a numpy.random.Generator (e.g. np.random.default_rng(seed)), "
            f"got {type(rng).__name__}",
            input=name,
        )
    return rng


def _array(value: ArrayLike, name: str, shape: tuple[int, ...], dtype: type) -> NDArray[Any]:
    """``value`` as an array of ``dtype`` and exactly ``shape``, finite, or a ConfigError."""
    try:
        arr: NDArray[Any] = np.asarray(value, dtype=dtype)
    except (TypeError, ValueError):
        raise ConfigError(
            f"{name} must be numeric, got {type(value).__name__}", input=name
        ) from None
    if arr.shape != shape:
        raise ConfigError(
            f"{name} must have shape {shape}, got shape {arr.shape}", input=name, value=arr.shape
        )
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"{name} must be finite (no NaN or inf)", input=name)
    return arr


def _check_batch_size(batch_size: Any) -> int:
    return _int(batch_size, "batch_size", 1)


def _rng_state_check(rng: np.random.Generator, state: Any, key: str) -> None:
    """Raise CheckpointError unless ``state`` can be loaded into ``rng``'s bit generator."""
    probe = type(rng.bit_generator)()
    try:
        probe.state = state
    except (TypeError, ValueError, KeyError) as exc:
        raise CheckpointError(
            f"checkpoint key {key!r} is not a valid {type(rng.bit_generator).__name__} state: "
            f"{exc}",
            input=key,
        ) from exc


def _ckpt_get(state: Any, key: str, where: str) -> Any:
    if not isinstance(state, dict):
        raise CheckpointError(
            f"{where} state must be a dict, got {type(state).__name__}", input=where
        )
    if key not in state:
        raise CheckpointError(
            f"{where} checkpoint is missing key {key!r} (has {sorted(state)})", input=key
        )
    return state[key]


def _ckpt_int(state: Any, key: str, where: str, expected: int | None = None, lo: int = 0) -> int:
    value = _ckpt_get(state, key, where)
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise CheckpointError(
            f"{where} checkpoint key {key!r} must be an integer, got {value!r}", input=key
        )
    value = int(value)
    if expected is not None and value != expected:
        raise CheckpointError(
            f"{where} checkpoint key {key!r} is {value}, this buffer has {expected}", input=key
        )
    if value < lo:
        raise CheckpointError(
            f"{where} checkpoint key {key!r} must be >= {lo}, got {value}", input=key
        )
    return value


def _ckpt_float(state: Any, key: str, where: str) -> float:
    value = _ckpt_get(state, key, where)
    try:
        fvalue = float(value)
    except (TypeError, ValueError):
        raise CheckpointError(
            f"{where} checkpoint key {key!r} must be a number, got {value!r}", input=key
        ) from None
    if not math.isfinite(fvalue):
        raise CheckpointError(f"{where} checkpoint key {key!r} must be finite", input=key)
    return fvalue


def _ckpt_array(
    state: Any, key: str, where: str, shape: tuple[int, ...], dtype: type
) -> NDArray[Any]:
    value = _ckpt_get(state, key, where)
    if not isinstance(value, np.ndarray):
        raise CheckpointError(
            f"{where} checkpoint key {key!r} must be a numpy array, got {type(value).__name__}",
            input=key,
        )
    if value.shape != shape:
        raise CheckpointError(
            f"{where} checkpoint key {key!r} has shape {value.shape}, expected {shape}",
            input=key,
        )
    try:
        arr: NDArray[Any] = value.astype(dtype, copy=True)
    except (TypeError, ValueError):
        raise CheckpointError(
            f"{where} checkpoint key {key!r} has dtype {value.dtype}, expected {np.dtype(dtype)}",
            input=key,
        ) from None
    if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
        raise CheckpointError(f"{where} checkpoint key {key!r} contains NaN or inf", input=key)
    return arr


# --------------------------------------------------------------------------------------------
# batches and the uniform ring buffer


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
        self._capacity = _int(capacity, "capacity")
        self.obs_dim = _int(obs_dim, "obs_dim")
        self.act_dim = _int(act_dim, "act_dim")
        self._rng = _generator(rng)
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
        o = _array(obs, "obs", (n, self.obs_dim), np.float32)
        a = _array(actions, "actions", (n, self.act_dim), np.float32)
        r = _array(rewards, "rewards", (n,), np.float32)
        no = _array(next_obs, "next_obs", (n, self.obs_dim), np.float32)
        d = (_array(dones, "dones", (n,), np.float64) != 0).astype(np.float32)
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
            batch_size = _check_batch_size(batch_size)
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

    def sample(self, batch_size: int) -> Batch:
        """Draw ``batch_size`` transitions uniformly with replacement.

        Returns:
            A :class:`Batch` with all weights 1.

        Raises:
            ConfigError: ``batch_size`` is not a positive integer, or the buffer is empty.
        """
        b = self._check_sample(batch_size)
        idx = self._rng.integers(0, self._size, size=b)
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
        _ckpt_int(state, "capacity", w, self._capacity)
        _ckpt_int(state, "obs_dim", w, self.obs_dim)
        _ckpt_int(state, "act_dim", w, self.act_dim)
        size = _ckpt_int(state, "size", w)
        if size > self._capacity:
            raise CheckpointError(
                f"{w} checkpoint key 'size' is {size}, more than the capacity {self._capacity}",
                input="size",
            )
        pos = _ckpt_int(state, "pos", w)
        expected_pos = size % self._capacity if size < self._capacity else None
        if pos >= self._capacity or (expected_pos is not None and pos != expected_pos):
            raise CheckpointError(
                f"{w} checkpoint key 'pos' is {pos}, inconsistent with size {size} and "
                f"capacity {self._capacity}",
                input="pos",
            )
        out: dict[str, Any] = {"size": size, "pos": pos}
        out["obs"] = _ckpt_array(state, "obs", w, (size, self.obs_dim), np.float32)
        out["actions"] = _ckpt_array(state, "actions", w, (size, self.act_dim), np.float32)
        out["rewards"] = _ckpt_array(state, "rewards", w, (size,), np.float32)
        out["next_obs"] = _ckpt_array(state, "next_obs", w, (size, self.obs_dim), np.float32)
        out["dones"] = _ckpt_array(state, "dones", w, (size,), np.float32)
        rng_state = _ckpt_get(state, "rng", w)
        _rng_state_check(self._rng, rng_state, "rng")
        out["rng"] = rng_state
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
# sum tree


class SumTree:
    """Sum tree over ``capacity`` non-negative priorities, vectorized over query batches.

    Leaves are the priorities; every internal node is the sum of its ``fanout`` children.
    The tree has ``depth`` levels below its top; the top level (at most ``top_size`` nodes)
    is searched through its prefix sums. Levels are padded with zero leaves, which are never
    returned by :meth:`find`.

    Args:
        capacity: number of leaves.
        fanout: children per internal node (2 = binary tree). Larger fanouts mean fewer,
            wider vectorized steps; 32 is fastest for batch 100 on a 1e5 tree.
        top_size: the largest level searched directly with prefix sums.

    Raises:
        ConfigError: ``capacity`` < 1, ``fanout`` < 2 or ``top_size`` < 1.
    """

    def __init__(self, capacity: int, fanout: int = 32, top_size: int = 4096) -> None:
        self._capacity = _int(capacity, "capacity")
        g = self._fanout = _int(fanout, "fanout", 2)
        _int(top_size, "top_size")
        # Number of nodes per level, bottom (leaves) first, before padding.
        counts = [self._capacity]
        while counts[-1] > top_size:
            counts.append(-(-counts[-1] // g))
        # Pad from the top down so that level i has exactly fanout * len(level i + 1) nodes.
        sizes = [counts[-1]]
        for _ in counts[:-1]:
            sizes.append(sizes[-1] * g)
        sizes.reverse()
        self._levels: list[F64] = [np.zeros(n, dtype=np.float64) for n in sizes]
        self._leaves = self._levels[0]
        self._top = self._levels[-1]
        # blocks[i] views level i as rows of siblings: row j = the children of node j of level i+1
        self._blocks = [lv.reshape(-1, g) for lv in self._levels[:-1]]
        self._ustrict = np.triu(np.ones((g, g)), k=1)  # exclusive prefix sums by matmul
        self._ones = np.ones(g)
        self._pow2 = g & (g - 1) == 0
        self._shift = g.bit_length() - 1
        self._top_excl = np.zeros(len(self._top) + 1)  # [0, cumsum(top)]
        self._dirty = False
        self._max = 0.0
        self._row_offsets: dict[int, I64] = {}

    # -- properties ---------------------------------------------------------------------------

    @property
    def capacity(self) -> int:
        """Number of (real, unpadded) leaves."""
        return self._capacity

    @property
    def fanout(self) -> int:
        """Children per internal node."""
        return self._fanout

    @property
    def depth(self) -> int:
        """Vectorized descent steps below the top level (0: the leaves are the top)."""
        return len(self._levels) - 1

    @property
    def total(self) -> float:
        """Sum of all priorities."""
        return float(self._prefix()[-1])

    @property
    def max_priority(self) -> float:
        """Largest priority ever stored (0 before the first write); never decreases.

        A value overwritten within the same :meth:`update` batch was never stored.
        """
        return self._max

    def levels(self) -> tuple[F64, ...]:
        """Read-only views of the node arrays, leaves first, top last (padding included)."""
        out = []
        for lv in self._levels:
            v = lv.view()
            v.flags.writeable = False
            out.append(v)
        return tuple(out)

    # -- queries ------------------------------------------------------------------------------

    def _indices(self, indices: ArrayLike, name: str = "indices") -> I64:
        idx = np.asarray(indices)
        if idx.ndim != 1 or (idx.size and idx.dtype.kind not in "iu"):
            raise ConfigError(
                f"{name} must be a 1-D integer array, got shape {idx.shape} dtype {idx.dtype}",
                input=name,
            )
        idx = idx.astype(np.int64, copy=False)
        if idx.size and (idx.min() < 0 or idx.max() >= self._capacity):
            raise ConfigError(
                f"{name} must lie in [0, {self._capacity}), got range [{idx.min()}, {idx.max()}]",
                input=name,
            )
        return idx

    def leaves(self, indices: ArrayLike) -> F64:
        """Priorities at ``indices`` (shape (K,)); a new array."""
        return self._leaves.take(self._indices(indices))

    def _prefix(self) -> F64:
        """[0, cumsum(top)]: exclusive prefix sums of the top level plus the total."""
        if self._dirty:
            np.cumsum(self._top, out=self._top_excl[1:])
            self._dirty = False
        return self._top_excl

    def find(self, prefix: ArrayLike) -> I64:
        """Leaf indices whose cumulative-priority interval contains each prefix sum.

        Leaf ``i`` covers ``[sum(p[:i]), sum(p[:i + 1]))``; a zero-priority leaf covers an
        empty interval and is never returned (a prefix equal to the total gives the last
        leaf with positive priority).

        Args:
            prefix: cumulative priorities, shape (K,), each in [0, total].

        Returns:
            Leaf indices, shape (K,), int64.

        Raises:
            ConfigError: the tree is empty (total 0) or a prefix is outside [0, total].
        """
        pre = np.asarray(prefix, dtype=np.float64)
        if pre.ndim != 1:
            raise ConfigError(f"prefix must be 1-D, got shape {pre.shape}", input="prefix")
        total = self.total
        if total <= 0.0:
            raise ConfigError("cannot search an empty sum tree (total priority 0)", input="prefix")
        if pre.size and not (pre.min() >= 0.0 and pre.max() <= total):
            raise ConfigError(
                f"prefix sums must lie in [0, total = {total}], got range "
                f"[{pre.min()}, {pre.max()}]",
                input="prefix",
            )
        return self._find(pre)[0]

    def _find(self, prefix: F64) -> tuple[I64, F64]:
        """Unchecked :meth:`find` (prefix finite, >= 0, total > 0); also returns the leaves."""
        excl = self._prefix()
        top = self._top
        j = np.searchsorted(excl[1:], prefix, side="right")  # excl[j] <= prefix < excl[j + 1]
        np.minimum(j, len(top) - 1, out=j)
        r = prefix - excl.take(j)  # residual inside node j
        if len(self._blocks):
            k = len(prefix)
            offsets = self._row_offsets.get(k)
            if offsets is None:
                offsets = self._row_offsets[k] = np.arange(k, dtype=np.int64) * self._fanout
            g = self._fanout
            for blocks in reversed(self._blocks):
                children = blocks.take(j, axis=0)  # (K, fanout)
                ex = children @ self._ustrict  # exclusive prefix sums of the children
                # The child is the last one whose exclusive sum is <= r: one before the first
                # that exceeds r. argmax is 0 only if none does (ex[:, 0] = 0 <= r), and then
                # c = -1 wraps to the last child.
                c = (ex > r[:, None]).argmax(axis=1)
                c -= 1
                if self._pow2:
                    c &= g - 1
                else:
                    c %= g
                r -= ex.take(offsets + c)
                j *= g
                j += c
        values = self._leaves.take(j)
        if not values.min() > 0.0:  # rounding at an interval's edge picked an empty leaf
            j, values = self._repair(prefix, j, values)
        return j, values

    def _repair(self, prefix: F64, j: I64, values: F64) -> tuple[I64, F64]:
        """Redo the queries that landed on zero-priority leaves with one exact prefix scan."""
        bad = values <= 0.0
        cum = np.cumsum(self._leaves)
        last = int(np.flatnonzero(self._leaves)[-1])
        fixed = np.minimum(np.searchsorted(cum, prefix[bad], side="right"), last)
        j = j.copy()
        j[bad] = fixed
        return j, self._leaves.take(j)

    # -- updates ------------------------------------------------------------------------------

    def update(self, indices: ArrayLike, priorities: ArrayLike) -> None:
        """Set the priorities of ``indices``; repeated indices: the last write wins.

        Every ancestor of a changed leaf is recomputed from its children afterwards.

        Args:
            indices: leaf indices, shape (K,), in [0, capacity).
            priorities: new priorities, shape (K,), finite and >= 0.

        Raises:
            ConfigError: bad shapes, indices out of range, negative or non-finite priorities.
        """
        idx = self._indices(indices)
        p = np.asarray(priorities, dtype=np.float64)
        if p.shape != idx.shape:
            raise ConfigError(
                f"priorities must have shape {idx.shape} (like indices), got {p.shape}",
                input="priorities",
            )
        if p.size and not (p.min() >= 0.0 and np.isfinite(p.max())):
            raise ConfigError(
                f"priorities must be finite and >= 0, got range [{p.min()}, {p.max()}]",
                input="priorities",
            )
        self._update(idx, p, unique=False)

    def _update(self, idx: I64, p: F64, unique: bool, pmax: float | None = None) -> None:
        """Unchecked update; ``unique`` promises that ``idx`` has no repeats, ``pmax`` = max(p)."""
        if idx.size == 0:
            return
        if not unique and idx.size > 1:
            kept, p = _last_writes(idx, p)
            if kept is not idx:  # some writes were overwritten within the batch
                idx, pmax = kept, None
        self._leaves[idx] = p
        m = p.max() if pmax is None else pmax
        if m > self._max:
            self._max = float(m)
        j = idx
        for i, blocks in enumerate(self._blocks):
            # parents (repeats are harmless: the same value is written twice)
            j = j >> self._shift if self._pow2 else j // self._fanout
            self._levels[i + 1][j] = blocks.take(j, axis=0).dot(self._ones)  # BLAS row sums
        self._dirty = True

    def _set_one(self, i: int, p: float) -> None:
        """Unchecked update of a single leaf (scalar fast path)."""
        self._leaves[i] = p
        if p > self._max:
            self._max = float(p)
        g = self._fanout
        for lvl, blocks in enumerate(self._blocks):
            i //= g
            self._levels[lvl + 1][i] = blocks[i].dot(self._ones)
        self._dirty = True

    def _rebuild(self) -> None:
        """Recompute every internal node from the leaves."""
        for i, blocks in enumerate(self._blocks):
            self._levels[i + 1][:] = blocks.dot(self._ones)
        self._dirty = True


def _last_writes(idx: I64, p: F64) -> tuple[I64, F64]:
    """Drop all but the last occurrence of each repeated index."""
    if np.diff(idx).min() > 0:  # strictly increasing (sampled batches usually are): no repeats
        return idx, p
    order = np.argsort(idx, kind="stable")
    s = idx.take(order)
    keep = np.empty(s.size, dtype=bool)
    keep[-1] = True
    np.not_equal(s[1:], s[:-1], out=keep[:-1])
    if keep.all():
        return idx, p
    o = order[keep]  # stable sort: the last of each run is the last write
    return idx.take(o), p.take(o)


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
        alpha = _float(alpha, "alpha")
        if alpha < 0.0:
            raise ConfigError(f"alpha must be >= 0, got {alpha}", input="alpha", value=alpha)
        eps = _float(eps, "eps")
        if eps <= 0.0:
            raise ConfigError(f"eps must be > 0, got {eps}", input="eps", value=eps)
        self._alpha = alpha
        self._eps = eps
        self.beta = beta
        self._tree = SumTree(self._capacity)
        self._max_priority = 1.0  # Schaul et al.: p_1 = 1, then the largest priority seen
        self._strata = np.arange(1 << 10, dtype=np.float64)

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
        v = _float(value, "beta")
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
        if b > self._strata.size:
            self._strata = np.arange(b, dtype=np.float64)
        tree = self._tree
        if not tree.total > 0.0:  # only if (|td| + eps) ** alpha underflowed everywhere
            raise ConfigError("all priorities are 0; cannot sample", input="batch_size")
        prefix = self._rng.random(b)
        prefix += self._strata[:b]
        prefix *= tree.total / b
        idx, p = tree._find(prefix)
        w = np.divide(p.min(), p)
        if self._beta != 1.0:
            np.power(w, self._beta, out=w)
        return self._gather(idx, w.astype(np.float32))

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
        if self._tree._max > self._max_priority:
            self._max_priority = self._tree._max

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
            theirs = _ckpt_float(state, key, w)
            if theirs != mine:
                raise CheckpointError(
                    f"{w} checkpoint key {key!r} is {theirs}, this buffer has {mine}", input=key
                )
        beta = _ckpt_float(state, "beta", w)
        if not 0.0 <= beta <= 1.0:
            raise CheckpointError(
                f"{w} checkpoint key 'beta' is {beta}, not in [0, 1]", input="beta"
            )
        maxp = _ckpt_float(state, "max_priority", w)
        if maxp <= 0.0:
            raise CheckpointError(
                f"{w} checkpoint key 'max_priority' must be > 0, got {maxp}", input="max_priority"
            )
        pri = _ckpt_array(state, "priorities", w, (v["size"],), np.float64)
        if pri.size and not pri.min() > 0.0:
            raise CheckpointError(
                f"{w} checkpoint key 'priorities' must be > 0, got min {pri.min()}",
                input="priorities",
            )
        self._apply_state(v)
        self._tree._leaves[:] = 0.0
        self._tree._leaves[: v["size"]] = pri
        self._tree._rebuild()
        self._tree._max = float(pri.max()) if pri.size else 0.0
        self._max_priority = maxp
        self._beta = beta


# --------------------------------------------------------------------------------------------
# top-K episodes


class TopKEpisodes:
    """The K best clean successes, by return, for behaviour cloning (self-imitation).

    An offered episode is accepted if it reached the goal without any collision, has at least
    one transition, and either the buffer holds fewer than ``k`` episodes or its return beats
    the worst stored return (which it then replaces). Ties keep the older episode: an equal
    return is rejected, and among equally worst stored episodes the newest is replaced.

    Args:
        k: number of episodes kept (the paper uses 5).
        obs_dim: observation size.
        act_dim: action size.
        rng: the generator samples are drawn from.

    Raises:
        ConfigError: a size is not a positive integer or ``rng`` is not a Generator.
    """

    def __init__(self, k: int, obs_dim: int, act_dim: int, rng: np.random.Generator) -> None:
        self.k = _int(k, "k")
        self.obs_dim = _int(obs_dim, "obs_dim")
        self.act_dim = _int(act_dim, "act_dim")
        self._rng = _generator(rng)
        # Kept sorted best first; sort key (-return, age) so that ties put the older first.
        self._keys: list[tuple[float, int]] = []
        self._obs: list[F32] = []
        self._act: list[F32] = []
        self._counter = 0  # age stamp of the next accepted episode
        self._cache: tuple[F32, F32] | None = None

    def __len__(self) -> int:
        return len(self._keys)

    @property
    def ready(self) -> bool:
        """True once ``k`` episodes are stored."""
        return len(self._keys) == self.k

    @property
    def worst_return(self) -> float:
        """Lowest stored return (-inf while empty)."""
        return -self._keys[-1][0] if self._keys else -math.inf

    @property
    def n_transitions(self) -> int:
        """Stored (obs, action) pairs over all episodes."""
        return sum(a.shape[0] for a in self._act)

    def returns(self) -> list[float]:
        """Stored returns, best first (ties: older first)."""
        return [-key[0] for key in self._keys]

    def _check(self, episode: Episode) -> float:
        if not isinstance(episode, Episode):
            raise ConfigError(
                f"episode must be an Episode, got {type(episode).__name__}", input="episode"
            )
        t = np.shape(episode.actions)[0] if np.ndim(episode.actions) == 2 else -1
        if t < 0 or np.shape(episode.actions) != (t, self.act_dim):
            raise ConfigError(
                f"episode.actions must have shape (T, {self.act_dim}), got "
                f"{np.shape(episode.actions)}",
                input="episode.actions",
            )
        if np.shape(episode.observations) != (t + 1, self.obs_dim):
            raise ConfigError(
                f"episode.observations must have shape ({t + 1}, {self.obs_dim}) (T + 1 rows), "
                f"got {np.shape(episode.observations)}",
                input="episode.observations",
            )
        if np.shape(episode.rewards) != (t,):
            raise ConfigError(
                f"episode.rewards must have shape ({t},), got {np.shape(episode.rewards)}",
                input="episode.rewards",
            )
        ret = episode.episode_return
        if not math.isfinite(ret):
            raise ConfigError(
                f"episode.rewards must sum to a finite return, got {ret}",
                input="episode.rewards",
                value=ret,
            )
        return ret

    def offer(self, episode: Episode) -> bool:
        """Offer a finished episode; returns True if it was stored.

        Raises:
            ConfigError: the episode's arrays have the wrong shapes or its return is not finite.
        """
        ret = self._check(episode)
        if not episode.clean_success or episode.length == 0:
            return False
        if len(self._keys) >= self.k and ret <= self.worst_return:
            return False
        t = episode.length
        obs = np.array(episode.observations[:t], dtype=np.float32)
        act = np.array(episode.actions, dtype=np.float32)
        if not (np.all(np.isfinite(obs)) and np.all(np.isfinite(act))):
            raise ConfigError("episode observations and actions must be finite", input="episode")
        if len(self._keys) >= self.k:
            # Remove the worst; the list's last entry is the newest among the equally worst.
            self._keys.pop()
            self._obs.pop()
            self._act.pop()
        key = (-ret, self._counter)
        self._counter += 1
        pos = bisect.bisect_right(self._keys, key)
        self._keys.insert(pos, key)
        self._obs.insert(pos, obs)
        self._act.insert(pos, act)
        self._cache = None
        return True

    def _arrays(self) -> tuple[F32, F32]:
        if self._cache is None:
            if self._obs:
                self._cache = (np.concatenate(self._obs), np.concatenate(self._act))
            else:
                self._cache = (
                    np.zeros((0, self.obs_dim), dtype=np.float32),
                    np.zeros((0, self.act_dim), dtype=np.float32),
                )
        return self._cache

    def sample(self, batch_size: int) -> tuple[F32, F32]:
        """Draw (obs[t], action[t]) pairs uniformly over all stored transitions.

        Returns:
            ``(obs (B, obs_dim), actions (B, act_dim))``, float32.

        Raises:
            ConfigError: ``batch_size`` is not a positive integer, or the buffer is empty.
        """
        b = _check_batch_size(batch_size)
        obs, act = self._arrays()
        if obs.shape[0] == 0:
            raise ConfigError(
                "cannot sample from an empty top-K buffer; check `ready` first",
                input="batch_size",
                value=b,
            )
        idx = self._rng.integers(0, obs.shape[0], size=b)
        return obs.take(idx, axis=0), act.take(idx, axis=0)

    _KIND = "TopKEpisodes"

    def state_dict(self) -> dict[str, Any]:
        """Stored episodes (concatenated, best first), their returns and ages, and the rng."""
        obs, act = self._arrays()
        return {
            "k": self.k,
            "obs_dim": self.obs_dim,
            "act_dim": self.act_dim,
            "observations": obs.copy(),
            "actions": act.copy(),
            "lengths": np.array([a.shape[0] for a in self._act], dtype=np.int64),
            "returns": np.array(self.returns(), dtype=np.float64),
            "ages": np.array([key[1] for key in self._keys], dtype=np.int64),
            "counter": self._counter,
            "rng": self._rng.bit_generator.state,
        }

    def _validate_state(self, state: dict[str, Any]) -> dict[str, Any]:
        w = self._KIND
        _ckpt_int(state, "k", w, self.k)
        _ckpt_int(state, "obs_dim", w, self.obs_dim)
        _ckpt_int(state, "act_dim", w, self.act_dim)
        lengths_raw = _ckpt_get(state, "lengths", w)
        n = int(np.shape(lengths_raw)[0]) if np.ndim(lengths_raw) == 1 else -1
        if n < 0 or n > self.k:
            raise CheckpointError(
                f"{w} checkpoint key 'lengths' must have shape (n,) with n <= {self.k}, got "
                f"{np.shape(lengths_raw)}",
                input="lengths",
            )
        lengths = _ckpt_array(state, "lengths", w, (n,), np.int64)
        if n and lengths.min() < 1:
            raise CheckpointError(f"{w} checkpoint key 'lengths' must be >= 1", input="lengths")
        total = int(lengths.sum())
        for key in ("observations", "actions"):
            rows = np.shape(_ckpt_get(state, key, w))[:1]
            if rows != (total,):
                raise CheckpointError(
                    f"{w} checkpoint key {key!r} has {rows[0] if rows else 'no'} rows, but the "
                    f"episode 'lengths' add up to {total}",
                    input=key,
                )
        obs = _ckpt_array(state, "observations", w, (total, self.obs_dim), np.float32)
        act = _ckpt_array(state, "actions", w, (total, self.act_dim), np.float32)
        returns = _ckpt_array(state, "returns", w, (n,), np.float64)
        ages = _ckpt_array(state, "ages", w, (n,), np.int64)
        counter = _ckpt_int(state, "counter", w)
        keys = [(-float(r), int(a)) for r, a in zip(returns, ages, strict=True)]
        if keys != sorted(keys) or len(set(ages.tolist())) != n or (n and counter <= ages.max()):
            raise CheckpointError(
                f"{w} checkpoint keys 'returns'/'ages'/'counter' are inconsistent (episodes "
                "must be sorted best first with distinct ages below counter)",
                input="returns",
            )
        rng_state = _ckpt_get(state, "rng", w)
        _rng_state_check(self._rng, rng_state, "rng")
        split = np.cumsum(lengths)[:-1]
        return {
            "keys": keys,
            "obs": list(np.split(obs, split)) if n else [],
            "act": list(np.split(act, split)) if n else [],
            "counter": counter,
            "rng": rng_state,
        }

    def _apply_state(self, v: dict[str, Any], rng: bool = True) -> None:
        self._keys = v["keys"]
        self._obs = v["obs"]
        self._act = v["act"]
        self._counter = v["counter"]
        self._cache = None
        if rng:
            self._rng.bit_generator.state = v["rng"]

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` output (validated first; nothing changes on error).

        Raises:
            CheckpointError: a key is missing or malformed; the message names it.
        """
        self._apply_state(self._validate_state(state))


class GoalTopK:
    """One :class:`TopKEpisodes` per goal, for goal-conditioned training.

    Args:
        n_goals: number of training goals (``Episode.goal_index`` in [0, n_goals)).
        k: episodes kept per goal (the paper uses 2).
        obs_dim: observation size.
        act_dim: action size.
        rng: the generator samples are drawn from (shared by the per-goal buffers).
        min_fill: fraction in (0, 1] of the ``n_goals * k`` slots that must be filled before
            :attr:`ready` (the paper: 20%).

    Raises:
        ConfigError: any argument out of range.
    """

    _KIND = "GoalTopK"

    def __init__(
        self,
        n_goals: int,
        k: int = 2,
        obs_dim: int | None = None,
        act_dim: int | None = None,
        rng: np.random.Generator | None = None,
        min_fill: float = 0.2,
    ) -> None:
        self.n_goals = _int(n_goals, "n_goals")
        self.k = _int(k, "k")
        for name, value in (("obs_dim", obs_dim), ("act_dim", act_dim), ("rng", rng)):
            if value is None:
                raise ConfigError(f"GoalTopK needs {name}", input=name)
        assert obs_dim is not None and act_dim is not None and rng is not None
        self._rng = _generator(rng)
        fill = _float(min_fill, "min_fill")
        if not 0.0 < fill <= 1.0:
            raise ConfigError(f"min_fill must be in (0, 1], got {fill}", input="min_fill")
        self.min_fill = fill
        self.buffers = [
            TopKEpisodes(self.k, obs_dim, act_dim, self._rng) for _ in range(self.n_goals)
        ]
        self.obs_dim = self.buffers[0].obs_dim
        self.act_dim = self.buffers[0].act_dim
        # Episodes needed: ceil(min_fill * slots), with a little slack for 0.2 * 10 = 2.0000...
        self.required = max(1, math.ceil(fill * self.n_goals * self.k - 1e-9))
        self._cache: tuple[F32, F32] | None = None

    def __len__(self) -> int:
        return sum(len(b) for b in self.buffers)

    @property
    def ready(self) -> bool:
        """True once at least ``min_fill`` of the ``n_goals * k`` slots hold episodes."""
        return len(self) >= self.required

    def offer(self, episode: Episode) -> bool:
        """Offer an episode to the buffer of its ``goal_index``; True if stored.

        Raises:
            ConfigError: ``goal_index`` outside [0, n_goals), or a malformed episode.
        """
        g = getattr(episode, "goal_index", None)
        if isinstance(g, bool) or not isinstance(g, int | np.integer) or not 0 <= g < self.n_goals:
            raise ConfigError(
                f"episode.goal_index must be an integer in [0, {self.n_goals}), got {g!r}",
                input="episode.goal_index",
                value=g,
            )
        accepted = self.buffers[int(g)].offer(episode)
        if accepted:
            self._cache = None
        return accepted

    def sample(self, batch_size: int) -> tuple[F32, F32]:
        """Draw (obs, action) pairs uniformly over the transitions of all goals' episodes.

        Raises:
            ConfigError: ``batch_size`` is not a positive integer, or nothing is stored.
        """
        b = _check_batch_size(batch_size)
        if self._cache is None:
            parts = [buf._arrays() for buf in self.buffers]
            self._cache = (
                np.concatenate([p[0] for p in parts]),
                np.concatenate([p[1] for p in parts]),
            )
        obs, act = self._cache
        if obs.shape[0] == 0:
            raise ConfigError(
                "cannot sample from an empty goal top-K buffer; check `ready` first",
                input="batch_size",
                value=b,
            )
        idx = self._rng.integers(0, obs.shape[0], size=b)
        return obs.take(idx, axis=0), act.take(idx, axis=0)

    def state_dict(self) -> dict[str, Any]:
        """The per-goal buffers' states and the shared rng state."""
        return {
            "n_goals": self.n_goals,
            "k": self.k,
            "buffers": [b.state_dict() for b in self.buffers],
            "rng": self._rng.bit_generator.state,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` output (validated first; nothing changes on error).

        Raises:
            CheckpointError: a key is missing or malformed; the message names it.
        """
        w = self._KIND
        _ckpt_int(state, "n_goals", w, self.n_goals)
        _ckpt_int(state, "k", w, self.k)
        subs = _ckpt_get(state, "buffers", w)
        if not isinstance(subs, list | tuple) or len(subs) != self.n_goals:
            raise CheckpointError(
                f"{w} checkpoint key 'buffers' must be a list of {self.n_goals} buffer states",
                input="buffers",
            )
        values = []
        for i, (buf, sub) in enumerate(zip(self.buffers, subs, strict=True)):
            try:
                values.append(buf._validate_state(sub))
            except CheckpointError as exc:
                raise CheckpointError(
                    f"{w} checkpoint key 'buffers[{i}]': {exc}", input=f"buffers[{i}].{exc.input}"
                ) from exc
        rng_state = _ckpt_get(state, "rng", w)
        _rng_state_check(self._rng, rng_state, "rng")
        for buf, v in zip(self.buffers, values, strict=True):
            buf._apply_state(v, rng=False)
        self._rng.bit_generator.state = rng_state
        self._cache = None
