"""A sum tree over non-negative priorities, vectorized over query batches.

:class:`SumTree` is what :class:`~reftraj.learners.replay.PrioritizedReplay` samples through.
It is a complete ``fanout``-ary tree (``fanout = 2`` is the classic binary sum tree) whose every
internal node is the sum of its children, recomputed from them after each batch of updates
(never patched with deltas, so no rounding drift accumulates). The top level (at most
``top_size`` nodes) is searched with a prefix-sum array and ``np.searchsorted``; each lower
level is one vectorized step over the whole query batch. The default (``fanout = 32``,
``top_size = 4096``) needs one descent step (a 100 x 32 gather, a matmul for the children's
prefix sums and a compare) below a 3125-node top for a 1e5-transition buffer, instead of 17
binary steps: on the 2-core development machine ``sample(100)`` + ``update_priorities`` from a
full 1e5 buffer take ~65 us together (median of 1000), against ~150 us for the binary tree
(``fanout = 2``).

The public methods check their input; the underscored ``_find``, ``_update``, ``_set_one`` and
``_restore`` are the unchecked fast paths the replay buffer calls.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from reftraj.errors import ConfigError
from reftraj.learners._state import F64, I64, check_int

__all__ = ["SumTree"]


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
        self._capacity = check_int(capacity, "capacity")
        g = self._fanout = check_int(fanout, "fanout", 2)
        check_int(top_size, "top_size")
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

    def _restore(self, leaves: F64) -> None:
        """Unchecked reset: the first ``len(leaves)`` leaves := ``leaves`` (> 0), the rest 0;
        the maximum becomes ``leaves.max()`` (0 if empty)."""
        self._leaves[:] = 0.0
        self._leaves[: leaves.size] = leaves
        self._rebuild()
        self._max = float(leaves.max()) if leaves.size else 0.0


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
