"""A sum tree over non-negative priorities, searched and updated by compiled kernels.

:class:`SumTree` is what :class:`~reftraj.learners.replay.PrioritizedReplay` samples through.
It is a complete ``fanout``-ary tree (``fanout = 2`` is the classic binary sum tree) whose every
internal node is the sum of its children, added up in order, recomputed from them after each
write (never patched with deltas, so no rounding drift accumulates, and a tree rebuilt from its
leaves is the same tree bit for bit: what a resumed run relies on). The top level (at most
``top_size`` nodes) is searched through its prefix sums; each lower level is one scan of a
node's ``fanout`` children. The default (``fanout = 32``, ``top_size = 4096``) needs one such
step below a 3125-node top for a 1e5-transition buffer, instead of 17 binary steps.

The descent, the writes and the rebuild are numba kernels (:mod:`reftraj._jit`; numba is a
dependency of the learner). The public methods check their input; :meth:`SumTree.assign`,
:meth:`SumTree.set` and :meth:`SumTree.search` are the unchecked fast paths of the replay buffer,
documented with what their caller guarantees.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from reftraj import _jit
from reftraj.errors import ConfigError
from reftraj.learners._state import F64, I64, check_int

__all__ = ["SumTree"]


class SumTree:
    """Sum tree over ``capacity`` non-negative priorities.

    Leaves are the priorities; every internal node is the sum of its ``fanout`` children.
    The tree has ``depth`` levels below its top; the top level (at most ``top_size`` nodes)
    is searched through its prefix sums. Levels are padded with zero leaves, which are never
    returned by :meth:`find`.

    Args:
        capacity: number of leaves.
        fanout: children per internal node (2 = binary tree); 32 is fastest for batch 100 on
            a 1e5 tree.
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
        # all levels in one array, walked by the kernels through the level offsets
        self._offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        n_nodes = int(self._offsets[-1])
        raw = np.zeros(n_nodes + 8, dtype=np.float64)  # the nodes start on a 64-byte line
        start = (-raw.ctypes.data % 64) // 8
        self._nodes = raw[start : start + n_nodes]
        self._leaves = self._nodes[: sizes[0]]
        self._top = self._nodes[self._offsets[-2] :]
        self._excl = np.zeros(len(self._top) + 1)  # [0, cumsum(top)]
        self._dirty = False
        self._max = 0.0
        self._one_i = np.zeros(1, dtype=np.int64)
        self._one_p = np.zeros(1)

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
        """Descent steps below the top level (0: the leaves are the top)."""
        return len(self._offsets) - 2

    @property
    def total(self) -> float:
        """Sum of all priorities."""
        return float(self.prefix_sums()[-1])

    @property
    def max_priority(self) -> float:
        """Largest priority ever stored (0 before the first write); never decreases.

        A value overwritten within the same :meth:`update` batch was never stored.
        """
        return self._max

    def levels(self) -> tuple[F64, ...]:
        """Read-only views of the node arrays, leaves first, top last (padding included)."""
        out = []
        for lo, hi in zip(self._offsets[:-1], self._offsets[1:], strict=True):
            v = self._nodes[lo:hi].view()
            v.flags.writeable = False
            out.append(v)
        return tuple(out)

    def prefix_sums(self) -> F64:
        """The exclusive prefix sums of the top level, then the total.

        ``[0, cumsum(top)]``, read only; refreshed after writes.
        """
        if self._dirty:
            _cumsum_kernel(self._top, self._excl)
            self._dirty = False
        return self._excl

    # -- queries ------------------------------------------------------------------------------

    def _indices(self, indices: ArrayLike, name: str = "indices") -> I64:
        idx = np.asarray(indices)
        if idx.ndim != 1 or (idx.size and idx.dtype.kind not in "iu"):
            raise ConfigError(
                f"{name} must be a 1-D integer array, got shape {idx.shape} dtype {idx.dtype}",
                input=name,
            )
        idx = np.ascontiguousarray(idx, dtype=np.int64)
        if idx.size and (idx.min() < 0 or idx.max() >= self._capacity):
            raise ConfigError(
                f"{name} must lie in [0, {self._capacity}), got range [{idx.min()}, {idx.max()}]",
                input=name,
            )
        return idx

    def leaves(self, indices: ArrayLike) -> F64:
        """Priorities at ``indices`` (shape (K,)); a new array."""
        return self._leaves.take(self._indices(indices))

    def leaf_values(self, n: int) -> F64:
        """The first ``n`` priorities (shape (n,)); a copy."""
        return self._leaves[:n].copy()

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
        pre = np.array(prefix, dtype=np.float64)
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
        j, p = np.empty(pre.size, dtype=np.int64), np.empty(pre.size)
        self.search(pre, j, p, stratified=False)
        return j

    def search(self, u: F64, out_j: I64, out_p: F64, stratified: bool = True) -> None:
        """Unchecked :meth:`find` into ``out_j`` (leaves) and ``out_p`` (their priorities).

        With ``stratified``, ``u`` holds ``b`` uniform draws in [0, 1) and is overwritten
        with the prefixes ``(u_i + i) * total / b`` (one in each of ``b`` equal segments of
        the total: prioritized replay's stratified sampling); otherwise ``u`` holds the
        prefixes. The caller guarantees a positive total and prefixes in [0, total]. A query
        that rounding steers onto an empty leaf is redone by an exact scan of the leaves.
        """
        excl = self.prefix_sums()
        nodes, offsets, fanout = self._nodes, self._offsets, self._fanout
        if not _descend_kernel(nodes, offsets, fanout, excl, u, stratified, out_j, out_p):
            bad = out_p <= 0.0
            cum = np.cumsum(self._leaves)
            last = int(np.flatnonzero(self._leaves)[-1])
            out_j[bad] = np.minimum(np.searchsorted(cum, u[bad], side="right"), last)
            out_p[bad] = self._leaves.take(out_j[bad])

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
        p = np.ascontiguousarray(priorities, dtype=np.float64)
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
        self.assign(idx, p)

    def assign(self, idx: I64, p: F64) -> bool:
        """Unchecked :meth:`update` of priorities ``p`` at ``idx``.

        ``idx`` is int64, in range, and may repeat (the last write wins); ``p`` is float64, >= 0
        where finite. Returns False, changing nothing, if some priority is NaN or infinite (the
        caller raises).
        """
        m = _assign_kernel(self._nodes, self._offsets, self._fanout, idx, p)
        if m != m:  # NaN: some priority was not finite
            return False
        if m > self._max:
            self._max = float(m)
        self._dirty = True
        return True

    def set(self, i: int, p: float) -> None:
        """Unchecked update of one leaf ``i`` (in range) to ``p`` (finite, >= 0)."""
        self._one_i[0], self._one_p[0] = i, p
        self.assign(self._one_i, self._one_p)

    def restore(self, leaves: F64) -> None:
        """Reset the leaves to ``leaves`` and recompute the tree.

        Reset: the first ``len(leaves)`` leaves := ``leaves`` (finite, > 0; the caller
        checks), the rest 0, every internal node recomputed; the maximum becomes
        ``leaves.max()`` (0 if empty).
        """
        self._leaves[:] = 0.0
        self._leaves[: leaves.size] = leaves
        _rebuild_kernel(self._nodes, self._offsets, self._fanout)
        self._dirty = True
        self._max = float(leaves.max()) if leaves.size else 0.0


@_jit.njit
def _cumsum_kernel(top: F64, excl: F64) -> None:  # pragma: no cover - compiled
    """``excl[1:] = cumsum(top)``, in order; ``excl[0]`` stays 0."""
    s = 0.0
    for i in range(top.shape[0]):
        s += top[i]
        excl[i + 1] = s


@_jit.njit
def _node_sum(nodes: F64, base: int, fanout: int) -> float:  # pragma: no cover - compiled
    """``sum(nodes[base : base + fanout])``, added in order (every node's one summation)."""
    s = 0.0
    for k in range(fanout):
        s += nodes[base + k]
    return s


@_jit.njit
def _assign_kernel(
    nodes: F64, offsets: I64, fanout: int, idx: I64, p: F64
) -> float:  # pragma: no cover - compiled
    """Write ``leaves[idx] = p`` in order, recomputing ancestors; return the largest value.

    With repeated indices the last write wins. The largest value kept is returned; NaN, and
    nothing written, if some ``p`` is NaN or infinite.
    """
    n = idx.shape[0]
    for i in range(n):
        if not np.isfinite(p[i]):
            return np.nan
    depth = offsets.shape[0] - 2
    for i in range(n):
        j = idx[i]
        nodes[j] = p[i]
        for lvl in range(depth):  # the parent of node j of level lvl is node j // fanout
            j //= fanout
            nodes[offsets[lvl + 1] + j] = _node_sum(nodes, offsets[lvl] + j * fanout, fanout)
    m = 0.0
    for i in range(n):
        v = nodes[idx[i]]
        if v > m:
            m = v
    return m


@_jit.njit
def _rebuild_kernel(nodes: F64, offsets: I64, fanout: int) -> None:  # pragma: no cover
    """Recompute every internal node from its children, bottom up.

    Each node becomes the sum of its ``fanout`` children, as :func:`_assign_kernel` keeps the
    ancestors of a written leaf; for a reset that writes all leaves at once.
    """
    for lvl in range(offsets.shape[0] - 2):
        lo, up = offsets[lvl], offsets[lvl + 1]
        for j in range(offsets[lvl + 2] - up):
            nodes[up + j] = _node_sum(nodes, lo + j * fanout, fanout)


@_jit.njit
def _descend_kernel(
    nodes: F64,
    offsets: I64,
    fanout: int,
    excl: F64,
    prefix: F64,
    stratified: bool,
    out_j: I64,
    out_v: F64,
) -> bool:  # pragma: no cover - compiled
    """For each prefix sum, the leaf index and its priority.

    Written to ``out_j`` and ``out_v``: a search of the top's prefix sums ``excl``, then per
    level the last child whose exclusive prefix sum (added in order) is <= the residual. With
    ``stratified`` the prefixes are first made ``(u_i + i) * total / b`` from the uniforms
    ``u`` in ``prefix``. Sorted prefixes are searched by scanning on from the previous answer,
    others by bisection. Returns False if some leaf found is empty (rounding at an interval's
    edge).
    """
    n_top = excl.shape[0] - 1
    depth = offsets.shape[0] - 2
    nq = prefix.shape[0]
    if stratified:
        scale = excl[n_top] / nq
        for i in range(nq):
            prefix[i] = (prefix[i] + i) * scale
    lo = 0  # the number of excl[1:] <= x (searchsorted side="right")
    last = -np.inf
    for q in range(nq):
        x = prefix[q]
        if x >= last:  # sorted queries (stratified sampling): scan on from the last answer
            while lo < n_top and excl[lo + 1] <= x:
                lo += 1
        else:  # binary search
            lo = 0
            hi = n_top
            while lo < hi:
                mid = (lo + hi) >> 1
                if excl[mid + 1] <= x:
                    lo = mid + 1
                else:
                    hi = mid
        last = x
        j = min(lo, n_top - 1)
        out_j[q] = j
        out_v[q] = x - excl[j]  # the residual inside node j
    touch = 0.0
    for lvl in range(depth - 1, -1, -1):
        off = offsets[lvl]
        for q in range(nq):  # touch the children first (loads only: their cache misses overlap)
            base = off + out_j[q] * fanout
            for k in range(0, fanout, 8):
                touch += nodes[base + k]
        for q in range(nq):
            base = off + out_j[q] * fanout
            r = out_v[q]
            ex = 0.0  # exclusive prefix sum before child k
            chosen = 0.0  # ... before the chosen child
            c = fanout - 1
            for k in range(fanout):
                if ex > r:
                    c = k - 1
                    break
                chosen = ex
                ex += nodes[base + k]
            out_v[q] = r - chosen
            out_j[q] = out_j[q] * fanout + c
    ok = touch >= 0.0  # (always true; keeps the touching loads)
    for q in range(nq):
        v = nodes[out_j[q]]
        out_v[q] = v
        if not v > 0.0:
            ok = False
    return ok
