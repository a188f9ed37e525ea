"""Certified continuous collision checks.

The checker's ``motion_function``, ``motion_free``, ``segment_free``, ``path_free`` and
``first_collision`` (:class:`~reftraj.collision.CollisionChecker`) report a straight joint-space
motion free only when *every* configuration on it is free: certified, not sampled. The
certificate:

1. *Reach.* For each joint ``j`` and robot geometry ``g``, ``R[j, g]`` [m] bounds the distance of
   any point of ``g`` from joint ``j``'s axis over all configurations (prismatic joint: 1). With
   the chain ``j -> k1 -> ... -> i`` (``i`` = g's parent joint), by the triangle inequality and
   because rotations keep lengths: ``R[j, g] = |P_j t_k1| + |t_k2| + ... + |t_i| + max_w |w| +
   r`` where ``t_k`` are the joint-placement translations (``t_k1`` is fixed in joint ``j``'s
   frame, so only its part ``P_j t_k1`` perpendicular to the axis counts), prismatic joints below
   ``j`` add their largest ``|q|``, and ``g`` lies in the convex hull of the points ``w`` (in its
   parent joint's frame: capsule ends, sphere centre, box / AABB corners) grown by ``r`` (the
   capsule or sphere radius, plus Coal's swept-sphere radius). For ``j == i`` the bound is
   ``max_w |P_j w| + r``. ``R`` is computed once, at construction
   (:func:`~reftraj.collision.reach.joint_reach`).
2. *Motion bound.* Along ``q(t) = q0 + t dq``, a point ``p`` of ``g`` moves with speed
   ``|sum_j dq_j a_j x (p - o_j)| <= sum_j |dq_j| R[j, g]``, so it stays within ``b_g(dq) =
   sum_j |dq_j| R[j, g]`` of where it is at any other instant. For a self pair only the joints
   below the deepest common ancestor of the two geometries count (the joints above move both
   rigidly), on both chains. The checker's ``pair_motion_bounds`` gives the per-pair
   bound, ``motion_bound`` the largest one over the robot.
3. *One query per piece.* If the configuration ``c`` at the *middle* of a piece ``a -> b`` is
   free with every pair's margin raised by the bound of the half piece ``(b - a) / 2``, every
   configuration of the piece is free with the base margins (each point is within that bound of
   its position at ``c``). The middle halves the margin an end point would need.
4. *Levels.* Setting ~70 margins per query from Python is too slow, so the margins are
   precomputed in levels: with the full-speed step bound ``B = b(v_max dt)`` per pair (``dt`` the
   checker's control period, default :data:`DEFAULT_DT`), level ``k`` uses margins
   ``base + B 2^(-k/2)`` (two levels per halving), with one ``GeometryData`` + broad-phase
   manager (single queries) and one pool (batches) per level, each built when first used. A
   piece whose half ``h`` has ``s = max_p (|h| @ P)_p / B_p <= 2^(-k/2)`` (the fraction of a
   full-speed step that bounds it for every pair ``p``; ``s <= max_j |h_j| / (v_j dt)``) is
   certified by one query at level ``k``; the finest such level is used. A full-speed simulator
   step has ``s <= 1/2``: one broad-phase query at level 2 or finer.
5. *Refinement.* A piece that fails its level query is split in two halves, each checked at its
   own (finer) level, and so on; in the first round the failing middles are also checked
   exactly (base margins: a collision ends the check early). Levels stop at the finest ``K``
   whose largest margin increment is at most ``tolerance`` (default 0.1 mm): a piece that still
   fails there counts as a collision. This is conservative: a motion reported free is free; a
   free motion that comes closer than about ``tolerance`` to a collision (beyond the base
   margins) may be reported colliding.

Long segments (planning) are first cut into equal pieces at most ``resolution`` [rad] long
(Euclidean joint norm; shorter where needed so that ``s <= 1``), whose middles are checked at
their level in one batch per level; only the failing pieces are refined. A single segment is
first probed exactly at every fourth piece middle (stopping at the first collision), which
rejects most blocked segments early and cannot change an answer. So ``resolution`` sets
the cost of a check, not its answer (answers can differ only for motions within ``tolerance``
of a collision). The answer trusts Coal's margin
test (its GJK/EPA tolerances, ~1e-6 m), as every check does.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from reftraj import _jit

if TYPE_CHECKING:
    pass

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.intp]

# Relative slack of the level margins over the bound they certify, so that rounding in the
# step fraction s never makes a certificate unsound.
_SLACK = 1e-9

# Batches of at most this many configurations go through single broad-phase queries instead
# of the thread pool.
_SMALL_BATCH = 2

# A single segment cut into more pieces than this is first probed exactly at every
# _PROBE_STRIDE-th piece middle (see MotionCertifier.segment_collides).
_PROBE_STRIDE = 4

# Margin levels per halving of the margin (L): level k has margins base + B 2^(-k/L). Two
# waste less margin than one (the needed bound is rounded up by at most sqrt(2), not 2).
_LEVELS_PER_OCTAVE = 2

# Refinement rounds that check the middles of failing pieces exactly (an early exit for
# motions that do collide; later rounds only refine).
_EXACT_ROUNDS = 1


@_jit.njit
def half_step_kernel(
    q_from: FloatArray, q_to: FloatArray, unit: FloatArray, mid: FloatArray, absd: FloatArray
) -> float:
    """Write the middle of the motion q_from -> q_to into ``mid``; return its half-step fraction.

    The fraction of a full-speed step that bounds the half motion is
    ``max_p sum_j |q_to_j - q_from_j| unit[j, p] / 2`` (compiled path; ``absd`` is scratch of
    shape (nq,)).
    """
    n = q_from.shape[0]
    for j in range(n):
        d = q_to[j] - q_from[j]
        mid[j] = q_from[j] + 0.5 * d
        absd[j] = abs(d)
    s = 0.0
    for p in range(unit.shape[1]):
        acc = 0.0
        for j in range(n):
            acc += absd[j] * unit[j, p]
        if acc > s:
            s = acc
    return 0.5 * s


def half_step_numpy(
    q_from: FloatArray,
    q_to: FloatArray,
    unit: FloatArray,
    mid: FloatArray,
    absd: FloatArray,
    acc: FloatArray,
) -> float:
    """:func:`half_step_kernel` in numpy.

    :func:`half_step_kernel` in numpy (the reference and the fallback); ``acc`` is scratch
    of shape (n_pairs,).
    """
    np.subtract(q_to, q_from, out=absd)
    np.multiply(absd, 0.5, out=mid)
    mid += q_from
    np.abs(absd, out=absd)
    np.dot(absd, unit, out=acc)
    return 0.5 * float(acc.max()) if acc.size else 0.0


@functools.lru_cache(maxsize=256)
def bisection_order(m: int) -> NDArray[np.intp]:
    """Indices 0..m-1 ordered ends first, then midpoints of ever finer halves.

    Checking a segment in this order finds a collision in its middle early.
    """
    if m <= 2:
        return np.arange(m)
    order = [0, m - 1]
    seen = np.zeros(m, dtype=bool)
    seen[[0, m - 1]] = True
    queue = [(0, m - 1)]
    while queue:
        nxt = []
        for lo, hi in queue:
            if hi - lo < 2:
                continue
            mid = (lo + hi) // 2
            if not seen[mid]:
                seen[mid] = True
                order.append(mid)
            nxt += [(lo, mid), (mid, hi)]
        queue = nxt
    out = np.asarray(order, dtype=np.intp)
    out.setflags(write=False)  # cached: shared between calls
    return out


class MotionCertifier:
    """The margin levels of one checker's pairs and the certified motion checks on them.

    Every method here is unchecked: the :class:`~reftraj.collision.CollisionChecker` that owns
    it validates the input and that its robot is supported (``pair_reach`` not None).

    Args:
        model: the robot's Pinocchio model.
        geom_model: the checker's geometry model (robot + obstacles, with its pairs).
        margins: base margin per pair [m], shape (n_pairs,).
        pair_reach: ``P[j, p]`` from :func:`~reftraj.collision.reach.pair_reach`, shape
            (nq, n_pairs), or None when the robot is not supported (no levels but the exact one).
        velocity: joint velocity limits [rad/s], shape (nq,).
        dt: control period [s] the levels are scaled to.
        tolerance: certification tolerance [m]: the largest margin increment of the finest level.
        n_threads: threads of the batch queries.
        data: the checker's Pinocchio ``Data`` (shared: queries are not thread-safe).
        manager: the checker's broad-phase manager with the base margins (the exact level).
        new_geom_data: ``f(margins) -> GeometryData`` with those pair margins set (None: base).
        exact_pool: ``f() -> pool`` of the checker's batch queries with the base margins.

    Attributes:
        pair_reach: ``P``, shape (nq, n_pairs) [m], read-only (zeros when unsupported).
        step_bound: per pair, shape (n_pairs,) [m]: ``B = (v_max dt) @ P``, the bound of one
            full-speed step; None when unsupported.
        unit: ``P / B``, shape (nq, n_pairs): ``|dq| @ unit`` is the fraction of a full-speed
            step that bounds the motion ``dq`` for every pair (<= ``max_j |dq_j| / (v_j dt)``).
        finest: the finest level ``K`` (levels 0..K have raised margins; K + 1 is exact).
    """

    def __init__(
        self,
        model: pin.Model,
        geom_model: pin.GeometryModel,
        margins: FloatArray,
        pair_reach: FloatArray | None,
        velocity: FloatArray,
        dt: float,
        tolerance: float,
        n_threads: int,
        data: pin.Data,
        manager: Any,
        new_geom_data: Callable[[FloatArray | None], pin.GeometryData],
        exact_pool: Callable[[], Any],
    ) -> None:
        self.model, self.geom_model, self.data = model, geom_model, data
        self.n_threads = n_threads
        self._margins = margins
        self._manager = manager
        self._new_geom_data = new_geom_data
        self._exact_pool = exact_pool
        nq, n_pairs = model.nq, margins.shape[0]
        self.nq, self.n_pairs = nq, n_pairs
        self.step_bound: FloatArray | None = None
        self.finest = 0
        self.unit = np.zeros((nq, n_pairs))
        self.pair_reach = np.zeros((nq, n_pairs)) if pair_reach is None else pair_reach
        if pair_reach is not None:
            self.step_bound = (velocity * dt) @ self.pair_reach
            self.step_bound.setflags(write=False)
            moves = self.step_bound > 0.0  # else the pair never moves apart
            self.unit[:, moves] = self.pair_reach[:, moves] / self.step_bound[moves]
            top = float(self.step_bound.max()) if self.step_bound.size else 0.0
            if top > tolerance:
                self.finest = math.ceil(_LEVELS_PER_OCTAVE * math.log2(top / tolerance))
        self.pair_reach.setflags(write=False)
        self.unit.setflags(write=False)
        # level k in 0..finest: margins base + step_bound 2^(-k/L); finest + 1: base (exact)
        n = self.finest + 2
        self._level_gd: list[Any] = [None] * n
        self._level_mgr: list[Any] = [None] * n
        self._level_pool: list[Any] = [None] * n
        self._level_mgr[-1] = manager

    def level_margins(self, level: int) -> FloatArray:
        """Pair margins [m] of level ``level``, shape (n_pairs,).

        Pair margins [m] of level ``level`` in 0..finest, shape (n_pairs,): ``base +
        step_bound 2^(-level/L)`` (with a relative slack of 1e-9 against rounding).
        """
        assert self.step_bound is not None
        scale = 2.0 ** (-level / _LEVELS_PER_OCTAVE) * (1.0 + _SLACK)
        return self._margins + self.step_bound * scale

    def motion_function(self) -> Callable[[FloatArray, FloatArray], bool]:
        """The checker's motion function ``f(q_from, q_to) -> bool``.

        The checker's :meth:`~reftraj.collision.CollisionChecker.motion_function`: ``f(q_from,
        q_to) -> bool``, True when the motion collides or cannot be certified free (steps 3-5).
        """
        compute, model, data = pin.computeCollisions, self.model, self.data
        managers, level_manager, slow = self._level_mgr, self._level_manager, self._motion_slow
        unit, finest, log2 = self.unit, self.finest, math.log2
        neg_l = -float(_LEVELS_PER_OCTAVE)
        mid, absd = np.zeros(self.nq), np.zeros(self.nq)
        exact = finest + 1
        if _jit.enabled():
            kernel = half_step_kernel

            def half(q_from: FloatArray, q_to: FloatArray) -> float:
                return float(kernel(q_from, q_to, unit, mid, absd))

            half(mid, mid)  # compile now, not in the first step
        else:
            acc = np.zeros(self.n_pairs)

            def half(q_from: FloatArray, q_to: FloatArray) -> float:
                return half_step_numpy(q_from, q_to, unit, mid, absd, acc)

        def collides(q_from: FloatArray, q_to: FloatArray) -> bool:
            s = half(q_from, q_to)
            if s > 0.0:
                if s > 1.0:  # more than two full-speed steps: cut into pieces
                    return slow(q_from, q_to)
                k = int(neg_l * log2(s))  # the finest level k with 2^(-k/L) >= s
                if k > finest:
                    k = finest
            else:
                k = exact
            mgr = managers[k]
            if mgr is None:
                mgr = level_manager(k)
            if not compute(model, data, mgr, mid, True):
                return False
            return slow(q_from, q_to)

        return collides

    def _level_geom(self, k: int) -> pin.GeometryData:
        """The geometry data of level ``k`` in 0..finest, built on first use."""
        if self._level_gd[k] is None:
            self._level_gd[k] = self._new_geom_data(self.level_margins(k))
        return self._level_gd[k]

    def _level_manager(self, k: int) -> Any:
        """The broad-phase manager of level ``k`` (finest + 1: exact), built on first use."""
        if self._level_mgr[k] is None:
            self._level_mgr[k] = pin.TreeBroadPhaseManager_SSaPCollisionManager(
                self.model, self.geom_model, self._level_geom(k)
            )
        return self._level_mgr[k]

    def _level_pool_of(self, k: int) -> Any:
        """The batch pool of level ``k`` (finest + 1: the exact one), built on first use."""
        if k == self.finest + 1:
            return self._exact_pool()
        if self._level_pool[k] is None:
            pool = pin.TreeBroadPhaseManagerPool_DynamicAABBTreeCollisionManager(
                self.model, self.geom_model, self.n_threads
            )
            pool.update(self._new_geom_data(self.level_margins(k)))
            self._level_pool[k] = pool
        return self._level_pool[k]

    def _check_level(self, k: int, qs: FloatArray) -> BoolArray:
        """Collision status at level ``k`` of each row of ``qs``.

        Collision status at level ``k`` (``finest + 1``: base margins) of each row of
        ``qs`` (shape (M, nq)).
        """
        if qs.shape[0] <= _SMALL_BATCH:
            mgr = self._level_manager(k)
            model, data = self.model, self.data
            return np.array([pin.computeCollisions(model, data, mgr, q, True) for q in qs], bool)
        res = pin.computeCollisionsInParallel(
            self.n_threads, self._level_pool_of(k), np.asfortranarray(qs.T), True, False
        )
        return np.asarray(res, dtype=bool)

    def _fractions(self, d: FloatArray) -> FloatArray:
        """Per piece, the fraction of a full-speed step that bounds half the piece, shape (M,).

        Per row of the piece displacements ``d`` (shape (M, nq)): the fraction of a
        full-speed step that bounds half the piece for every pair, shape (M,).
        """
        if self.n_pairs == 0:
            return np.zeros(d.shape[0])
        return 0.5 * (np.abs(d) @ self.unit).max(axis=1)

    def _levels(self, half_s: FloatArray) -> IntArray:
        """Finest margin level for each half-piece fraction ``s``.

        Finest level k <= finest with 2^(-k/L) >= s for each half-piece fraction ``s`` in
        [0, 1]; the exact level (finest + 1) where s == 0.
        """
        moving = half_s > 0.0
        k = np.full(half_s.shape, self.finest + 1, dtype=np.intp)
        # pieces are cut to s <= 1 (up to rounding, which the levels' slack covers)
        lev = np.floor(-_LEVELS_PER_OCTAVE * np.log2(half_s[moving]))
        k[moving] = np.clip(lev, 0, self.finest)
        return k

    def first_pieces(
        self, q0s: FloatArray, q1s: FloatArray, resolution: float
    ) -> tuple[FloatArray, FloatArray, IntArray]:
        """Cut each segment ``q0s[k] -> q1s[k]`` into short pieces.

        The pieces of a segment are equal, at most ``resolution`` long and at most two
        full-speed steps. Returns (piece starts, piece ends, owner segment).
        """
        d = q1s - q0s
        length = np.sqrt(np.einsum("ij,ij->i", d, d))
        half_s = self._fractions(d)
        m = np.maximum(np.ceil(length / resolution), np.ceil(half_s))
        m = np.maximum(m, 1).astype(np.intp)
        owner = np.repeat(np.arange(len(m)), m)
        first = np.cumsum(m) - m
        i = np.arange(owner.size) - first[owner]
        f0 = (i / m[owner])[:, None]
        f1 = ((i + 1) / m[owner])[:, None]
        return q0s[owner] + f0 * d[owner], q0s[owner] + f1 * d[owner], owner

    def resolve(self, a: FloatArray, b: FloatArray, owner: IntArray) -> int | None:
        """Certify the pieces ``a[i] -> b[i]``; return the smallest failing owner, or None.

        Certify the pieces ``a[i] -> b[i]`` (each at most two full-speed steps) of owners
        ``owner[i]``; the smallest owner with a piece that collides or cannot be certified, or
        None (steps 3-5 above).
        """
        worst = np.iinfo(np.intp).max
        found = worst
        exact = self.finest + 1
        exact_rounds = _EXACT_ROUNDS
        while a.shape[0]:
            d = b - a
            mid = a + 0.5 * d
            lev = self._levels(self._fractions(d))
            fail = np.zeros(a.shape[0], dtype=bool)
            for k in np.unique(lev):
                sel = np.flatnonzero(lev == k)
                fail[sel] = self._check_level(int(k), mid[sel])
            fail &= owner < found
            if not fail.any():
                break
            stuck = fail & (lev >= self.finest)  # uncertified at the tolerance: a collision
            if stuck.any():
                found = min(found, int(owner[stuck].min()))
            todo = np.flatnonzero(fail & ~stuck & (owner < found))
            if todo.size == 0:
                break
            if exact_rounds > 0:
                exact_rounds -= 1
                hit = self._check_level(exact, mid[todo])
                if hit.any():
                    found = min(found, int(owner[todo[hit]].min()))
                    todo = todo[~hit & (owner[todo] < found)]
            a = np.concatenate([a[todo], mid[todo]])
            b = np.concatenate([mid[todo], b[todo]])
            owner = np.concatenate([owner[todo], owner[todo]])
        return None if found == worst else found

    def _motion_slow(self, q_from: FloatArray, q_to: FloatArray) -> bool:
        """The motion check past its first query: the end exactly, then the pieces."""
        if pin.computeCollisions(self.model, self.data, self._manager, q_to, True):
            return True
        pieces = self.first_pieces(q_from[None], q_to[None], math.inf)
        return self.resolve(*pieces) is not None

    def segment_collides(self, q0: FloatArray, q1: FloatArray, resolution: float) -> bool:
        """Whether the segment q0 -> q1 collides or cannot be certified free.

        ``q0``, ``q1``: float64, shape (nq,), finite. The segment is cut first into pieces at
        most ``resolution`` [rad] long (> 0).
        """
        a, b, owner = self.first_pieces(q0[None], q1[None], resolution)
        if a.shape[0] > _PROBE_STRIDE:
            # A quick exact probe, every _PROBE_STRIDE-th piece middle in bisection order,
            # stopping at the first collision: most blocked segments end here. It cannot change
            # the answer (a configuration in collision is never certified free).
            probe = 0.5 * (
                a[_PROBE_STRIDE // 2 :: _PROBE_STRIDE] + b[_PROBE_STRIDE // 2 :: _PROBE_STRIDE]
            )
            probe = probe[bisection_order(probe.shape[0])]
            res = pin.computeCollisionsInParallel(
                self.n_threads, self._exact_pool(), np.asfortranarray(probe.T), True, True
            )
            if np.any(res):
                return True
        return self.resolve(a, b, owner) is not None
