"""Edge checks and trees: :class:`SegmentChecker`, ``_Tree``."""

from __future__ import annotations

import math
from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from reftraj.collision import CollisionChecker

__all__ = ["SegmentChecker"]


FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]


@lru_cache(maxsize=1024)
def _check_order(n_points: int, skip_first: bool, skip_last: bool) -> IntArray:
    """Indices of a segment's ``n_points`` points in checking order.

    Known-free ends left out: the far end, the near end, then the interior coarse to fine (dyadic:
    index i comes at the level of the largest power of two dividing it), so a blocked segment is
    found early.
    """
    interior = np.arange(1, n_points - 1, dtype=np.intp)
    lowbit = interior & -interior
    interior = interior[np.argsort(-lowbit, kind="stable")]
    ends = [n_points - 1] if skip_first else [n_points - 1, 0]
    if skip_last:
        ends = [] if skip_first else [0]
    arr = np.concatenate([np.asarray(ends, dtype=np.intp), interior])
    arr.setflags(write=False)
    return arr


class SegmentChecker:
    """Checks straight joint-space segments, certified or sampled.

    Certified (the default) checks exactly as ``checker.path_free`` would; sampled is the
    lazy search's filter.

    Certified: the unknown end first on its own, then
    ``checker.segment_collides_unchecked(q0, q1, resolution)``, the routine of ``path_free``.
    Sampled: the points of :func:`~reftraj.collision.interpolate_segment` (``q0`` first, in path
    order), sent as one batch to ``checker.any_in_collision`` in bisection order; ends already
    known to be free are left out.

    Args:
        checker: the collision checker.
        resolution: certified: piece length [rad] of the check; sampled: largest step between
            checked configurations [rad]; > 0.
        certified: certify the whole segment (default) or sample it.
    """

    def __init__(
        self, checker: CollisionChecker, resolution: float, *, certified: bool = True
    ) -> None:
        self.checker = checker
        self.resolution = float(resolution)
        self.certified = certified
        self.checked = 0  # sampled configurations or certified segments (for profiling)

    def free(
        self, q0: FloatArray, q1: FloatArray, *, q0_free: bool = False, q1_free: bool = False
    ) -> bool:
        """Whether the segment q0 -> q1 (path order) is collision-free.

        An end not known to be free is checked first on its own (most blocked RRT extensions end
        in collision), then the remaining points as one batch.

        Args:
            q0: first end [rad], shape (nq,), float64, finite.
            q1: second end [rad], shape (nq,), float64, finite.
            q0_free: ``q0`` is known to be free (not checked again).
            q1_free: ``q1`` is known to be free (not checked again).
        """
        checker = self.checker
        if not q1_free:
            self.checked += 1
            if checker.collides_unchecked(q1):
                return False
        elif not q0_free:
            self.checked += 1
            if checker.collides_unchecked(q0):
                return False
        if self.certified:
            self.checked += 1
            return not checker.segment_collides_unchecked(q0, q1, self.resolution)
        pts = self.points(q0, q1)
        order = _check_order(len(pts), q0_free or q1_free, True)
        if order.size == 0:
            return True
        self.checked += order.size
        return not checker.any_in_collision(pts[order])

    def points(self, q0: FloatArray, q1: FloatArray) -> FloatArray:
        """The configurations :func:`~reftraj.collision.interpolate_segment` checks, bit for bit.

        Shape (M, nq); the ``linspace`` of each point count is cached.
        """
        d = q1 - q0
        length = math.sqrt(float(d.dot(d)))
        m = max(1, math.ceil(length / self.resolution))
        return q0 + _fractions(m) * d


@lru_cache(maxsize=1024)
def _fractions(m: int) -> FloatArray:
    s = np.linspace(0.0, 1.0, m + 1)[:, None]
    s.setflags(write=False)
    return s


class _Tree:
    """Nodes (shape (capacity, nq), grown by doubling) and parent indices of one search tree.

    ``verified[k]``: the edge from node k to its parent was checked at the fine resolution.
    Pruned nodes stay in the arrays with coordinates set to infinity, so that :meth:`nearest`
    never picks them again.
    """

    def __init__(self, root: FloatArray, capacity: int = 1024) -> None:
        self.q = np.empty((capacity, root.shape[0]))
        self.parent = np.empty(capacity, dtype=np.intp)
        self.verified = np.empty(capacity, dtype=bool)
        self.q[0] = root
        self.parent[0] = -1
        self.verified[0] = True
        self.n = 1

    def add(self, q: FloatArray, parent: int, verified: bool) -> int:
        if self.n == self.q.shape[0]:
            self.q = np.concatenate([self.q, np.empty_like(self.q)])
            self.parent = np.concatenate([self.parent, np.empty_like(self.parent)])
            self.verified = np.concatenate([self.verified, np.empty_like(self.verified)])
        k = self.n
        self.q[k] = q
        self.parent[k] = parent
        self.verified[k] = verified
        self.n += 1
        return k

    def nearest(self, q: FloatArray) -> int:
        d = self.q[: self.n] - q
        return int(np.argmin(np.einsum("ij,ij->i", d, d)))

    def branch(self, k: int) -> list[int]:
        """Node indices from node ``k`` back to the root."""
        idx = []
        while k >= 0:
            idx.append(k)
            k = int(self.parent[k])
        return idx

    def prune(self, k: int) -> None:
        """Remove node ``k`` and its descendants (children always come after their parent)."""
        dead = np.zeros(self.n, dtype=bool)
        dead[k] = True
        parent = self.parent[k + 1 : self.n]
        while True:  # one pass per tree level below k
            before = int(np.count_nonzero(dead))
            dead[k + 1 :] |= dead[parent]
            if int(np.count_nonzero(dead)) == before:
                break
        self.q[: self.n][dead] = np.inf
