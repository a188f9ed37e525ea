"""Proportional prioritized replay (Schaul et al. 2015) on a sum tree, and its numba kernels.

:mod:`reftraj.learners.replay` describes the priorities, the stratified sampling and the
importance weights.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from reftraj import _jit
from reftraj.errors import CheckpointError, ConfigError
from reftraj.learners._state import F64, I64, check_float
from reftraj.learners.replay_uniform import Batch, UniformReplay
from reftraj.learners.sumtree import SumTree

__all__ = ["PrioritizedReplay"]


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

        Unchecked: ``n`` >= 1. The draws are in [0, 1), float64, shape (n,); :meth:`slots` turns a
        batch's share of them into slots with the priorities of that moment.
        """
        return self._rng.random(n)

    def slots(self, draws: Any, out: tuple[I64, F64] | None = None) -> tuple[I64, F64]:
        """The slots and importance weights that the uniform ``draws`` select.

        Stratified sampling from the current priorities; ``draws`` has shape (b,) and is
        overwritten. The weights are float64 (:meth:`sample` rounds them to float32). ``out``:
        arrays of shape (b,) to write them into (new arrays otherwise).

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

    ``out[i] = (max_k |td[k, i]| + eps) ** alpha``, in float64.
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
