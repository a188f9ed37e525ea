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
(``fanout = 2``); with the compiled kernels below, about half of that.

The public methods check their input; the underscored ``_find``, ``_update``, ``_set_one`` and
``_restore`` are the unchecked fast paths the replay buffer calls.

Where numba is installed (:mod:`reftraj._jit`), the descent (of :meth:`SumTree.find` and of
the replay buffer's stratified sampling) and, in :meth:`SumTree.update`, the leaf writes, the
gathering of the parents' children and the scattering of their sums run as compiled kernels,
with the NumPy path's results bit for bit (the tests compare the two): the top's prefix sums
are sequential, like ``np.cumsum``; a node's children's exclusive prefix sums are sequential
sums, which is what the NumPy path's matmul by a strict upper triangle of ones computes (its
products by 0 and 1 are exact and a BLAS gemm accumulates along the inner dimension in order);
the parents are recomputed by the same BLAS row sums of the same rows in the same order in
both paths (a BLAS row sum depends on the matrix the row is part of). The descent first only
reads the children blocks it will scan (random places in the leaves), so that their cache
misses overlap instead of coming one after another.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from reftraj import _jit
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
        # all levels in one array (the compiled kernels walk it through the level offsets)
        self._offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        n_nodes = int(self._offsets[-1])
        raw = np.zeros(n_nodes + 8, dtype=np.float64)  # the nodes start on a 64-byte line
        start = (-raw.ctypes.data % 64) // 8
        self._nodes = raw[start : start + n_nodes]
        self._levels: list[F64] = [
            self._nodes[self._offsets[i] : self._offsets[i + 1]] for i in range(len(sizes))
        ]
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
        self._jit = _jit.enabled()
        # the compiled update's buffers: parents, their children's rows and the rows' sums
        self._parents = np.zeros(0, dtype=np.int64)
        self._rows = np.zeros((0, 0))
        self._sums = np.zeros(0)
        self._level_starts = [int(x) for x in self._offsets]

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
            if self._jit:
                _cumsum_kernel(self._top, self._top_excl)
            else:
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
        if self._jit:
            j = np.empty(prefix.shape[0], dtype=np.int64)
            values = np.empty(prefix.shape[0], dtype=np.float64)
            if not self._descend(excl, prefix, j, values):
                j, values = self._repair(prefix, j, values)
            return j, values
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

    def _descend(self, excl: F64, prefix: F64, out_j: I64, out_v: F64) -> bool:
        """The compiled descent (``excl`` = :meth:`_prefix`): leaves and priorities into the
        outputs; False if some leaf found is empty (then :meth:`_repair` them)."""
        return bool(
            _descend_kernel(self._nodes, self._offsets, self._fanout, excl, prefix, out_j, out_v)
        )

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
        if self._jit and self._update_jit(idx, p, unique, pmax) == 0:
            return
        self._update_numpy(idx, p, unique, pmax)

    def _update_finite(self, idx: I64, p: F64) -> bool:
        """Unchecked :meth:`update` (``idx`` in range, may repeat) of priorities that may hold
        NaN or infinities: then nothing changes and the result is False (the caller raises)."""
        if idx.size == 0:
            return True
        if self._jit:
            code = self._update_jit(idx, p, False, None)
            if code != 1:
                return code == 0
        m = p.max()
        if not np.isfinite(m):
            return False
        self._update_numpy(idx, p, False, m)
        return True

    def _update_numpy(self, idx: I64, p: F64, unique: bool, pmax: float | None) -> None:
        if not unique and idx.size > 1:
            kept, p = _last_writes(idx, p)
            if kept is not idx:  # some writes were overwritten within the batch
                idx, pmax = kept, None
        self._leaves[idx] = p
        m = p.max() if pmax is None else pmax
        if m > self._max:
            self._max = float(m)
        self._update_parents(idx)

    def _update_jit(self, idx: I64, p: F64, unique: bool, pmax: float | None) -> int:
        """The compiled update (``idx`` not empty): returns 0 when done (the top's prefix sums
        included); 1 when ``idx`` repeats an index (nothing written: the NumPy path drops the
        overwritten values); 2 when max(p) is NaN or infinite (nothing written). Each level of
        parents is recomputed by the NumPy path's BLAS row sums over the same rows in the same
        order (a row sum depends on the matrix it is part of), gathered and scattered by the
        kernels."""
        n = idx.size
        if self._parents.size < n:
            size = max(n, 2 * self._parents.size)
            self._parents = np.zeros(size, dtype=np.int64)
            self._rows = np.zeros((size, self._fanout) if self._blocks else (0, 0))
            self._sums = np.zeros(size)
        parents, rows = self._parents[:n], self._rows[:n]
        shift = self._shift if self._pow2 else -1
        code, m = _set_leaves_kernel(
            self._leaves, idx, p, not unique, self._fanout, shift, parents, rows
        )
        if code:
            return int(code)
        if pmax is not None:
            m = pmax
        if m > self._max:
            self._max = float(m)
        depth = len(self._blocks)
        sums = self._sums[:n]
        for i in range(depth):
            np.dot(rows, self._ones, out=sums)  # BLAS row sums, as in _update_parents
            start, gather = self._level_starts[i + 1], i + 1 < depth
            _scatter_kernel(
                self._nodes, start, parents, sums, self._fanout, shift, gather, rows, self._top_excl
            )
        self._dirty = depth == 0  # else the kernel has redone the top's prefix sums
        return 0

    def _update_parents(self, idx: I64) -> None:
        """Recompute every ancestor of the leaves ``idx`` from its children (repeats are
        harmless: the same value is written twice)."""
        j = idx
        for i, blocks in enumerate(self._blocks):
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


@_jit.njit
def _cumsum_kernel(top: F64, excl: F64) -> None:  # pragma: no cover - compiled
    """``excl[1:] = np.cumsum(top)`` (sequential, like ``np.cumsum``); ``excl[0]`` stays 0."""
    s = 0.0
    for i in range(top.shape[0]):
        s += top[i]
        excl[i + 1] = s


@_jit.njit
def _descend_kernel(
    nodes: F64, offsets: I64, fanout: int, excl: F64, prefix: F64, out_j: I64, out_v: F64
) -> bool:  # pragma: no cover - compiled
    """Compiled :meth:`SumTree._find` without the repair: for each prefix sum the leaf index
    (``out_j``) and its priority (``out_v``), by the NumPy path's arithmetic (a binary search
    of the top's prefix sums ``excl``, then per level the last child whose sequential
    exclusive prefix sum is <= the residual). Sorted prefixes (as stratified sampling draws them)
    are searched by scanning on from the previous answer, others by bisection (the same answer).
    Returns False if some leaf found is empty."""
    n_top = excl.shape[0] - 1
    depth = offsets.shape[0] - 2
    nq = prefix.shape[0]
    lo = 0  # searchsorted(excl[1:], x, side="right"): the number of excl[1:] <= x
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
        for q in range(nq):  # touch the children (loads only: their cache misses overlap)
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


@_jit.njit
def _set_leaves_kernel(
    leaves: F64,
    idx: I64,
    p: F64,
    check_repeats: bool,
    fanout: int,
    shift: int,
    parents: I64,
    rows: F64,
) -> tuple[int, float]:  # pragma: no cover - compiled
    """``leaves[idx] = p``, ``parents = idx // fanout`` (``shift`` >= 0: by that shift) and,
    if ``rows`` has rows, ``rows[i] = the children of parents[i]`` (after all writes); returns
    (0, max(p)). Writes nothing and returns (2, max) when max(p) is NaN or infinite, (1, max)
    when ``check_repeats`` and ``idx`` is not strictly increasing."""
    n = idx.shape[0]
    m = -np.inf
    for i in range(n):
        v = p[i]
        if v != v:
            return 2, v
        if v > m:
            m = v
    if not np.isfinite(m):
        return 2, m
    if check_repeats:
        for i in range(1, n):
            if idx[i] <= idx[i - 1]:
                return 1, m
    for i in range(n):
        leaves[idx[i]] = p[i]
        parents[i] = idx[i] >> shift if shift >= 0 else idx[i] // fanout
    if rows.shape[0]:
        for i in range(n):
            base = parents[i] * fanout
            for k in range(fanout):
                rows[i, k] = leaves[base + k]
    return 0, m


@_jit.njit
def _scatter_kernel(
    nodes: F64,
    start: int,
    parents: I64,
    sums: F64,
    fanout: int,
    shift: int,
    gather: bool,
    rows: F64,
    excl: F64,
) -> None:  # pragma: no cover - compiled
    """``level[parents] = sums`` for the level at ``nodes[start:]`` (repeats: the last write
    wins). Then with ``gather``: ``parents //= fanout`` and ``rows`` = the new parents'
    children (this level's nodes), for the next level's row sums; without (this level is the
    top): its prefix sums into ``excl[1:]`` (sequential, like ``np.cumsum``)."""
    n = parents.shape[0]
    for i in range(n):
        nodes[start + parents[i]] = sums[i]
    if gather:
        for i in range(n):
            parents[i] = parents[i] >> shift if shift >= 0 else parents[i] // fanout
            base = start + parents[i] * fanout
            for k in range(fanout):
                rows[i, k] = nodes[base + k]
    else:
        s = 0.0
        for t in range(excl.shape[0] - 1):
            s += nodes[start + t]
            excl[t + 1] = s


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
