"""Collision checking of a robot against itself and a scene, through Pinocchio and Coal.

:class:`CollisionChecker` merges the robot's collision geometry and the scene's obstacles into
one Pinocchio ``GeometryModel`` with these pairs:

* the robot's self-collision pairs left after its SRDF (checked with ``self_margin``), and
* every moving robot geometry against every obstacle (checked with ``margin``).

Robot geometry attached to the fixed base never moves, so its pairs with obstacles are
checked once, at construction (a fixed base that already collides is an error), and left out
of every later query.

Single queries go through a per-joint broad phase (Pinocchio's ``TreeBroadPhaseManager`` over
Coal's ``SSaPCollisionManager``), which skips pairs whose bounding boxes are apart; batches go
through ``computeCollisionsInParallel`` on a pool of broad-phase managers, one per thread. Both
answer exactly as the naive all-pairs ``pinocchio.computeCollisions`` does (tested), only faster.

The checker takes a snapshot of the scene: after the scene changes (``scene.revision``), build a
new checker (``checker.stale`` tells).

Continuous (certified) checks
-----------------------------
:meth:`CollisionChecker.motion_function`, :meth:`~CollisionChecker.motion_free`,
:meth:`~CollisionChecker.segment_free`, :meth:`~CollisionChecker.path_free` and
:meth:`~CollisionChecker.first_collision` report a straight joint-space motion free only when
*every* configuration on it is free: certified, not sampled. The certificate:

1. *Reach.* For each joint ``j`` and robot geometry ``g``, ``R[j, g]`` [m] bounds the distance of
   any point of ``g`` from joint ``j``'s axis over all configurations (prismatic joint: 1). With
   the chain ``j -> k1 -> ... -> i`` (``i`` = g's parent joint), by the triangle inequality and
   because rotations keep lengths: ``R[j, g] = |P_j t_k1| + |t_k2| + ... + |t_i| + max_w |w| +
   r`` where ``t_k`` are the joint-placement translations (``t_k1`` is fixed in joint ``j``'s
   frame, so only its part ``P_j t_k1`` perpendicular to the axis counts), prismatic joints below
   ``j`` add their largest ``|q|``, and ``g`` lies in the convex hull of the points ``w`` (in its
   parent joint's frame: capsule ends, sphere centre, box / AABB corners) grown by ``r`` (the
   capsule or sphere radius, plus Coal's swept-sphere radius). For ``j == i`` the bound is
   ``max_w |P_j w| + r``. ``R`` is computed once, at construction (:attr:`joint_reach`).
2. *Motion bound.* Along ``q(t) = q0 + t dq``, a point ``p`` of ``g`` moves with speed
   ``|sum_j dq_j a_j x (p - o_j)| <= sum_j |dq_j| R[j, g]``, so it stays within ``b_g(dq) =
   sum_j |dq_j| R[j, g]`` of where it is at any other instant. For a self pair only the joints
   below the deepest common ancestor of the two geometries count (the joints above move both
   rigidly), on both chains. :meth:`~CollisionChecker.pair_motion_bounds` gives the per-pair
   bound, :meth:`~CollisionChecker.motion_bound` the largest one over the robot.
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
rejects most blocked segments early and cannot change an answer. So ``resolution`` now sets
the cost of a check, not its answer (answers can differ only for motions within ``tolerance``
of a collision); the default 0.1 rad needed the fewest queries on BookShelf 1-6 planning
(0.01, the old sampling resolution, about twice as many). The answer trusts Coal's margin
test (its GJK/EPA tolerances, ~1e-6 m), as every check does.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import coal
import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from reftraj import _jit
from reftraj.errors import CollisionModelError, ConfigError
from reftraj.limits import as_vector

if TYPE_CHECKING:
    from reftraj.robot import Robot
    from reftraj.scene import Scene

__all__ = [
    "DEFAULT_DT",
    "DEFAULT_RESOLUTION",
    "DEFAULT_TOLERANCE",
    "CollisionChecker",
    "Distance",
    "interpolate_segment",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.intp]

#: Default length [rad] (Euclidean joint-space norm) of the pieces a segment is first cut into
#: by the certified segment checks (a cost setting, not an accuracy one: see the module notes).
DEFAULT_RESOLUTION = 0.1

#: Default control period [s] the margin levels of the continuous checks are scaled to. The same
#: value as ``reftraj.sim.DEFAULT_DT``, duplicated here because the simulator builds on this
#: module (a test keeps the two equal).
DEFAULT_DT = 0.0035

#: Default certification tolerance [m]: the largest margin increment of the finest level; a piece
#: of motion not certified there counts as a collision.
DEFAULT_TOLERANCE = 1e-4

# Relative slack of the level margins over the bound they certify, so that rounding in the
# step fraction s never makes a certificate unsound.
_SLACK = 1e-9

# Batches of at most this many configurations go through single broad-phase queries instead
# of the thread pool.
_SMALL_BATCH = 2

# A single segment cut into more pieces than this is first probed exactly at every
# _PROBE_STRIDE-th piece middle (see segment_collides_unchecked).
_PROBE_STRIDE = 4

# Margin levels per halving of the margin (L): level k has margins base + B 2^(-k/L). Two
# waste less margin than one (the needed bound is rounded up by at most sqrt(2), not 2).
_LEVELS_PER_OCTAVE = 2

# Refinement rounds that check the middles of failing pieces exactly (an early exit for
# motions that do collide; later rounds only refine: fewer queries, measured on BookShelf 1-6).
_EXACT_ROUNDS = 1

_REVOLUTE_AXES = {"JointModelRX": 0, "JointModelRY": 1, "JointModelRZ": 2}
_PRISMATIC_AXES = {"JointModelPX": 0, "JointModelPY": 1, "JointModelPZ": 2}


@dataclass(frozen=True)
class Distance:
    """Result of a distance query.

    Attributes:
        distance: signed minimum distance over the checked pairs [m]; negative = penetration.
        pair: names of the two geometries that realise it (robot geometry first).
        kind: ``"scene"`` for robot-vs-obstacle, ``"self"`` for robot-vs-robot.
    """

    distance: float
    pair: tuple[str, str]
    kind: str


def interpolate_segment(q0: FloatArray, q1: FloatArray, resolution: float) -> FloatArray:
    """Configurations along the straight segment q0 -> q1, ends included, shape (M, nq).

    Consecutive configurations are at most ``resolution`` apart (Euclidean joint-space norm).
    """
    length = float(np.linalg.norm(q1 - q0))
    m = max(1, int(np.ceil(length / resolution)))
    s = np.linspace(0.0, 1.0, m + 1)[:, None]
    return q0 + s * (q1 - q0)


@_jit.njit
def _half_step_kernel(
    q_from: FloatArray, q_to: FloatArray, unit: FloatArray, mid: FloatArray, absd: FloatArray
) -> float:
    """Write the middle of the motion q_from -> q_to into ``mid`` and return the fraction of a
    full-speed step that bounds its half: ``max_p sum_j |q_to_j - q_from_j| unit[j, p] / 2``
    (compiled path; ``absd`` is scratch of shape (nq,))."""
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


def _half_step_numpy(
    q_from: FloatArray,
    q_to: FloatArray,
    unit: FloatArray,
    mid: FloatArray,
    absd: FloatArray,
    acc: FloatArray,
) -> float:
    """:func:`_half_step_kernel` in numpy (the reference and the fallback); ``acc`` is scratch
    of shape (n_pairs,)."""
    np.subtract(q_to, q_from, out=absd)
    np.multiply(absd, 0.5, out=mid)
    mid += q_from
    np.abs(absd, out=absd)
    np.dot(absd, unit, out=acc)
    return 0.5 * float(acc.max()) if acc.size else 0.0


def _hull_points(obj: pin.GeometryObject) -> tuple[FloatArray, float]:
    """Points (in the parent joint's frame, shape (P, 3)) and a radius [m] such that the
    geometry lies in their convex hull grown by the radius: capsule ends, sphere centre, or
    the corners of the shape's local bounding box."""
    shape = obj.geometry
    swept = float(shape.getSweptSphereRadius())
    if isinstance(shape, coal.Capsule):
        h = float(shape.halfLength)
        local = np.array([[0.0, 0.0, -h], [0.0, 0.0, h]])
        radius = float(shape.radius) + swept
    elif isinstance(shape, coal.Sphere):
        local = np.zeros((1, 3))
        radius = float(shape.radius) + swept
    else:
        shape.computeLocalAABB()
        lo = np.asarray(shape.aabb_local.min_, dtype=float)
        hi = np.asarray(shape.aabb_local.max_, dtype=float)
        local = np.array([[(lo, hi)[(c >> i) & 1][i] for i in range(3)] for c in range(8)])
        radius = swept
    rot = np.asarray(obj.placement.rotation)
    return local @ rot.T + np.asarray(obj.placement.translation), radius


def _chain(model: pin.Model, joint: int) -> BoolArray:
    """Mask over the configuration indices, shape (nq,): ``joint`` and its ancestors."""
    mask = np.zeros(model.nq, dtype=bool)
    while joint > 0:
        jm = model.joints[joint]
        mask[jm.idx_q : jm.idx_q + jm.nq] = True
        joint = model.parents[joint]
    return mask


def _joint_reach(
    robot: Robot, gm: pin.GeometryModel, n_robot: int
) -> tuple[FloatArray | None, str | None]:
    """``R[j, g]`` (module notes), shape (nq, n_robot), or None and the reason when a joint is
    not a one-dof revolute or prismatic one (or a prismatic joint has an infinite limit)."""
    model = robot.model
    lower = np.asarray(robot.limits.lower, dtype=float)
    upper = np.asarray(robot.limits.upper, dtype=float)
    axis: dict[int, FloatArray] = {}
    prismatic: dict[int, float] = {}  # joint -> largest |q| [m]
    for j in range(1, model.njoints):
        jm = model.joints[j]
        name = jm.shortname()
        if jm.nq == 1 and jm.nv == 1 and name in _REVOLUTE_AXES:
            axis[j] = np.eye(3)[_REVOLUTE_AXES[name]]
        elif jm.nq == 1 and jm.nv == 1 and name == "JointModelRevoluteUnaligned":
            a = np.asarray(jm.extract().axis, dtype=float)
            axis[j] = a / np.linalg.norm(a)
        elif (
            jm.nq == 1
            and jm.nv == 1
            and (name in _PRISMATIC_AXES or name == "JointModelPrismaticUnaligned")
        ):
            reach = max(abs(lower[jm.idx_q]), abs(upper[jm.idx_q]))
            if not np.isfinite(reach):
                return None, f"prismatic joint {model.names[j]!r} has an infinite position limit"
            prismatic[j] = float(reach)
        else:
            return None, (
                f"joint {model.names[j]!r} is a {name} (nq={jm.nq}); the continuous collision "
                "checks support one-dof revolute and prismatic joints only"
            )
    reach = np.zeros((model.nq, n_robot))
    for g in range(n_robot):
        obj = gm.geometryObjects[g]
        i = int(obj.parentJoint)
        if i == 0:
            continue  # fixed: never moves
        pts, radius = _hull_points(obj)
        dist = float(np.linalg.norm(pts, axis=1).max()) + radius  # >= |p - o_i| for p in g
        if i in axis:
            a = axis[i]
            perp = pts - np.outer(pts @ a, a)
            reach[model.joints[i].idx_q, g] = float(np.linalg.norm(perp, axis=1).max()) + radius
        else:
            reach[model.joints[i].idx_q, g] = 1.0
        child, j = i, int(model.parents[i])
        while j > 0:
            t = np.asarray(model.jointPlacements[child].translation, dtype=float)
            slide = prismatic.get(child, 0.0)
            if j in axis:
                a = axis[j]
                perp_t = float(np.linalg.norm(t - (t @ a) * a))
                reach[model.joints[j].idx_q, g] = perp_t + slide + dist
            else:
                reach[model.joints[j].idx_q, g] = 1.0
            dist += float(np.linalg.norm(t)) + slide  # now >= |p - o_j|
            child, j = j, int(model.parents[j])
    reach.setflags(write=False)
    return reach, None


@functools.lru_cache(maxsize=256)
def _bisection_order(m: int) -> NDArray[np.intp]:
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


class CollisionChecker:
    """Self-collision and robot-vs-scene checks for one robot in one scene.

    Args:
        robot: the robot.
        scene: the obstacles (may be None or empty: self-collision only).
        margin: security margin [m] for robot-vs-obstacle pairs, >= 0: a pair closer than this
            counts as a collision.
        self_margin: security margin [m] for self-collision pairs, >= 0.
        resolution: default length [rad] (Euclidean joint-space norm) of the pieces the
            certified segment checks (:meth:`segment_free`, :meth:`path_free`,
            :meth:`first_collision`) first cut a segment into, > 0. It sets the cost of a
            check, not its answer (see the module notes). Default 0.1.
        n_threads: threads of the batch checks (default 1). More threads speed up large batches
            on an idle machine (~1.7x with 2 on 2 cores), but stall badly when other processes
            compete for the cores (a thread waits milliseconds for its partner), so the default
            is one.
        dt: control period [s], > 0, that sets the margin levels of the continuous checks: a
            step of at most ``v_max * dt`` per joint is certified by one query. Default
            :data:`DEFAULT_DT` (the simulator's).
        tolerance: certification tolerance [m], > 0: a piece of motion that is not certified
            with margin increments of at most this much counts as a collision. Default 1e-4.

    Attributes:
        joint_reach: ``R[j, g]``, shape (nq, n_robot_geometries) [m, or 1 for a prismatic
            joint]: bound on the distance of any point of robot geometry ``g`` from joint
            ``j``'s axis over all configurations (see the module notes); None when the robot
            has a joint the continuous checks do not support (then they raise).
        step_bound: per pair (:attr:`pair_names` order), shape (n_pairs,) [m]: bound on how far
            the pair's geometries can move relative to each other in one full-speed step
            (``v_max * dt`` on every joint); None with :attr:`joint_reach`.

    Raises:
        ConfigError: negative margin; non-positive resolution, thread count, dt or tolerance.
        CollisionModelError: the fixed base of the robot collides with an obstacle.
    """

    def __init__(
        self,
        robot: Robot,
        scene: Scene | None = None,
        margin: float = 0.0,
        self_margin: float = 0.0,
        resolution: float = DEFAULT_RESOLUTION,
        n_threads: int | None = None,
        dt: float = DEFAULT_DT,
        tolerance: float = DEFAULT_TOLERANCE,
    ) -> None:
        for name, val in (("margin", margin), ("self_margin", self_margin)):
            if not (np.isfinite(val) and val >= 0.0):
                raise ConfigError(
                    f"{name} must be a finite number >= 0 [m], got {val}", input=name, value=val
                )
        if not (np.isfinite(resolution) and resolution > 0.0):
            raise ConfigError(
                f"resolution must be > 0 [rad], got {resolution}",
                input="resolution",
                value=resolution,
            )
        for name, val, unit in (("dt", dt, "s"), ("tolerance", tolerance, "m")):
            if not (np.isfinite(val) and val > 0.0):
                raise ConfigError(
                    f"{name} must be a finite number > 0 [{unit}], got {val}", input=name, value=val
                )
        if n_threads is None:
            n_threads = 1
        if int(n_threads) < 1:
            raise ConfigError(
                f"n_threads must be >= 1, got {n_threads}", input="n_threads", value=n_threads
            )
        self.robot = robot
        self.scene = scene
        self.margin = float(margin)
        self.self_margin = float(self_margin)
        self.resolution = float(resolution)
        self.n_threads = int(n_threads)
        self.dt = float(dt)
        self.tolerance = float(tolerance)
        self._scene_revision = scene.revision if scene is not None else 0
        self._nq = robot.nq
        self._build()

    # ------------------------------------------------------------------ construction
    def _build(self) -> None:
        robot, model = self.robot, self.robot.model
        gm = robot.collision_model.copy()
        n_robot = gm.ngeoms
        self_pairs = [(p.first, p.second) for p in gm.collisionPairs]
        gm.removeAllCollisionPairs()
        obstacle_names: list[str] = []
        if self.scene is not None:
            for obs in self.scene:
                obj = pin.GeometryObject(
                    f"scene/{obs.name}", 0, 0, obs.pose.to_se3(), obs.shape.to_coal()
                )
                gm.addGeometryObject(obj)
                obstacle_names.append(obs.name)
        names = [g.name for g in gm.geometryObjects[:n_robot]] + obstacle_names
        moving = [i for i in range(n_robot) if gm.geometryObjects[i].parentJoint != 0]
        fixed = [i for i in range(n_robot) if gm.geometryObjects[i].parentJoint == 0]
        n_total = n_robot + len(obstacle_names)
        self._check_fixed_base(gm, fixed, range(n_robot, n_total), names)
        pairs = list(self_pairs)
        pairs += [(i, j) for i in moving for j in range(n_robot, n_total)]
        for a, b in pairs:
            gm.addCollisionPair(pin.CollisionPair(a, b))
        kinds = ["self" if b < n_robot else "scene" for _, b in pairs]
        margins = [self.self_margin if k == "self" else self.margin for k in kinds]
        self.geom_model = gm
        self.pair_names: tuple[tuple[str, str], ...] = tuple((names[a], names[b]) for a, b in pairs)
        self.pair_kinds: tuple[str, ...] = tuple(kinds)
        self._margins = np.asarray(margins, dtype=float)
        self.data = model.createData()
        self.geom_data = self._new_geom_data()
        self._manager = pin.TreeBroadPhaseManager_SSaPCollisionManager(model, gm, self.geom_data)
        self._pool: Any = None  # built on first batch call
        self._dist_data = model.createData()
        self._dist_geom_data = self._new_geom_data()
        self._build_levels(gm, n_robot, pairs)

    def _build_levels(
        self, gm: pin.GeometryModel, n_robot: int, pairs: list[tuple[int, int]]
    ) -> None:
        """Reach bounds, per-pair motion bounds and the (lazily built) margin levels of the
        continuous checks (module notes)."""
        reach, why = _joint_reach(self.robot, gm, n_robot)
        self.joint_reach: FloatArray | None = reach
        self._reach_error = why
        self.step_bound: FloatArray | None = None
        self._pair_reach = np.zeros((self._nq, len(pairs)))
        self._finest = 0
        vel = np.asarray(self.robot.limits.velocity, dtype=float)
        # _unit[j, p] = P[j, p] / B[p]: |dq| @ _unit is the fraction of a full-speed step that
        # bounds the motion dq for every pair (<= max_j |dq_j| / (v_j dt))
        self._unit = np.zeros((self._nq, len(pairs)))
        if reach is not None:
            chains = [
                _chain(self.robot.model, gm.geometryObjects[g].parentJoint) for g in range(n_robot)
            ]
            for p, (a, b) in enumerate(pairs):
                if b >= n_robot:  # robot vs obstacle
                    self._pair_reach[:, p] = reach[:, a]
                    continue
                below_common = ~(chains[a] & chains[b])  # joints moving the two apart
                self._pair_reach[:, p] = (reach[:, a] + reach[:, b]) * below_common
            self.step_bound = (vel * self.dt) @ self._pair_reach
            self.step_bound.setflags(write=False)
            moves = self.step_bound > 0.0  # else the pair never moves apart
            self._unit[:, moves] = self._pair_reach[:, moves] / self.step_bound[moves]
            top = float(self.step_bound.max()) if self.step_bound.size else 0.0
            if top > self.tolerance:
                self._finest = math.ceil(_LEVELS_PER_OCTAVE * math.log2(top / self.tolerance))
        self._pair_reach.setflags(write=False)
        self._unit.setflags(write=False)
        # level k in 0..finest: margins base + step_bound 2^(-k/L); finest + 1: base (exact)
        n = self._finest + 2
        self._level_gd: list[Any] = [None] * n
        self._level_mgr: list[Any] = [None] * n
        self._level_pool: list[Any] = [None] * n
        self._level_gd[-1], self._level_mgr[-1] = self.geom_data, self._manager

    def _new_geom_data(self, margins: FloatArray | None = None) -> pin.GeometryData:
        """Geometry data with the pair margins (default: the base ones) set and placements
        computed (at the middle of the joint ranges): a broad phase built on uninitialised
        placements can fail."""
        gd = pin.GeometryData(self.geom_model)
        margins = self._margins if margins is None else margins
        for req, m in zip(gd.collisionRequests, margins, strict=True):
            req.security_margin = float(m)
            # Coal 3.0's GJK-only path (Pinocchio's default enable_contact=False) misses some
            # deep capsule-box penetrations (tests/test_collision.py); GJK+EPA does not.
            req.enable_contact = True
        lim = self.robot.limits
        q_mid = 0.5 * (lim.lower + lim.upper)
        pin.updateGeometryPlacements(
            self.robot.model, self.robot.model.createData(), self.geom_model, gd, q_mid
        )
        return gd

    def _check_fixed_base(
        self, gm: pin.GeometryModel, fixed: list[int], obstacles: Iterable[int], names: list[str]
    ) -> None:
        for i in fixed:
            gi = gm.geometryObjects[i]
            for j in obstacles:
                gj = gm.geometryObjects[j]
                req, res = coal.CollisionRequest(), coal.CollisionResult()
                if coal.collide(gi.geometry, gi.placement, gj.geometry, gj.placement, req, res):
                    raise CollisionModelError(
                        f"the robot's fixed base geometry {names[i]!r} collides with obstacle "
                        f"{names[j]!r}; move the obstacle or the robot",
                        input=names[j],
                    )

    @property
    def n_pairs(self) -> int:
        """Number of geometry pairs checked per query."""
        return len(self.pair_names)

    @property
    def stale(self) -> bool:
        """True when the scene changed after this checker was built (build a new checker)."""
        return self.scene is not None and self.scene.revision != self._scene_revision

    # ------------------------------------------------------------------ single queries
    def _q(self, q: ArrayLike, name: str = "q") -> FloatArray:
        try:
            arr = np.asarray(q, dtype=np.float64)
        except (TypeError, ValueError):
            return as_vector(q, self._nq, name)  # raises the precise error
        if arr.shape != (self._nq,) or not np.isfinite(arr).all():
            return as_vector(q, self._nq, name)
        return arr

    def in_collision(self, q: ArrayLike) -> bool:
        """Whether configuration ``q`` (joint positions [rad], shape (nq,)) is in collision.

        Position limits are not checked here (see :meth:`is_valid`).
        """
        return bool(
            pin.computeCollisions(self.robot.model, self.data, self._manager, self._q(q), True)
        )

    def collides_unchecked(self, q: FloatArray) -> bool:
        """:meth:`in_collision` without input validation, for callers that validated ``q``
        (float64, shape (nq,), finite) themselves, e.g. the simulator's step."""
        return bool(pin.computeCollisions(self.robot.model, self.data, self._manager, q, True))

    def collision_function(self) -> Callable[[FloatArray], bool]:
        """A fast callable ``f(q) -> bool`` equivalent to :meth:`collides_unchecked` (no input
        validation, no attribute lookups), for hot loops such as the simulator's step."""
        compute, model, data, manager = (
            pin.computeCollisions,
            self.robot.model,
            self.data,
            self._manager,
        )

        def collides(q: FloatArray) -> bool:
            return bool(compute(model, data, manager, q, True))

        return collides

    def is_valid(self, q: ArrayLike) -> bool:
        """Inside the position limits and collision-free."""
        qa = self._q(q)
        return self.robot.limits.within(qa) and not self.collides_unchecked(qa)

    def colliding_pairs(self, q: ArrayLike) -> list[tuple[str, str]]:
        """All pairs in collision (within their margin) at ``q``; empty when free."""
        qa = self._q(q)
        gd = self._dist_geom_data
        pin.computeCollisions(self.robot.model, self._dist_data, self.geom_model, gd, qa, False)
        return [
            self.pair_names[k] for k, res in enumerate(gd.collisionResults) if res.isCollision()
        ]

    def distances(self, q: ArrayLike) -> FloatArray:
        """Signed distance [m] of every checked pair at ``q``, shape (n_pairs,), in
        :attr:`pair_names` order (margins not subtracted)."""
        qa = self._q(q)
        gd = self._dist_geom_data
        pin.computeDistances(self.robot.model, self._dist_data, self.geom_model, gd, qa)
        return np.fromiter((r.min_distance for r in gd.distanceResults), float, self.n_pairs)

    def distance(self, q: ArrayLike, kind: str | None = None) -> Distance:
        """Minimum signed distance at ``q`` and the pair that realises it.

        Args:
            q: joint positions [rad], shape (nq,).
            kind: ``"scene"`` or ``"self"`` to restrict the pairs, None for all.
        """
        if kind not in (None, "scene", "self"):
            raise ConfigError(
                f"kind must be None, 'scene' or 'self', got {kind!r}", input="kind", value=kind
            )
        d = self.distances(q)
        if kind is not None:
            mask = np.fromiter((k == kind for k in self.pair_kinds), bool, self.n_pairs)
            d = np.where(mask, d, np.inf)
        if self.n_pairs == 0 or not np.isfinite(d).any():
            return Distance(float("inf"), ("", ""), kind or "")
        k = int(np.argmin(d))
        return Distance(float(d[k]), self.pair_names[k], self.pair_kinds[k])

    def clearance(self, q: ArrayLike) -> float:
        """Minimum signed distance [m] between the robot and the obstacles at ``q``."""
        return self.distance(q, kind="scene").distance

    # ------------------------------------------------------------------ batches, segments
    def _get_pool(self) -> Any:
        if self._pool is None:
            pool = pin.TreeBroadPhaseManagerPool_DynamicAABBTreeCollisionManager(
                self.robot.model, self.geom_model, self.n_threads
            )
            pool.update(self._new_geom_data())  # every thread's copy gets the margins
            self._pool = pool
        return self._pool

    def _batch_array(self, qs: ArrayLike, name: str) -> FloatArray:
        arr = np.asarray(qs, dtype=np.float64)
        if arr.ndim != 2 or arr.shape[1] != self._nq:
            raise ConfigError(
                f"{name} must have shape (N, {self._nq}), got {arr.shape}", input=name
            )
        if not np.isfinite(arr).all():
            raise ConfigError(f"{name} contains NaN or infinite entries", input=name)
        return arr

    def in_collision_batch(self, qs: ArrayLike) -> BoolArray:
        """Collision status of many configurations at once, in C++ threads.

        Args:
            qs: configurations [rad], shape (N, nq).

        Returns:
            Boolean array of shape (N,), True where in collision.
        """
        arr = self._batch_array(qs, "qs")
        if arr.shape[0] == 0:
            return np.zeros(0, dtype=bool)
        res = pin.computeCollisionsInParallel(
            self.n_threads, self._get_pool(), np.asfortranarray(arr.T), True, False
        )
        return np.asarray(res, dtype=bool)

    def any_in_collision(self, qs: ArrayLike) -> bool:
        """Whether any of the configurations (shape (N, nq)) collides; stops at the first."""
        arr = self._batch_array(qs, "qs")
        if arr.shape[0] == 0:
            return False
        if arr.shape[0] <= 4:
            return any(self.collides_unchecked(q) for q in arr)
        res = pin.computeCollisionsInParallel(
            self.n_threads, self._get_pool(), np.asfortranarray(arr.T), True, True
        )
        return bool(np.any(res))

    def segment_free(self, q0: ArrayLike, q1: ArrayLike, resolution: float | None = None) -> bool:
        """Whether the whole straight joint-space segment q0 -> q1 is collision-free, certified
        (module notes; the ends included).

        Args:
            q0: first end [rad], shape (nq,).
            q1: second end [rad], shape (nq,).
            resolution: length [rad] of the first pieces (cost, not answer); None: the
                checker's :attr:`resolution`.
        """
        a, b = self._q(q0, "q0"), self._q(q1, "q1")
        return not self.segment_collides_unchecked(a, b, self._resolution(resolution))

    def segment_collides_unchecked(self, q0: FloatArray, q1: FloatArray, resolution: float) -> bool:
        """``not segment_free(q0, q1, resolution)`` without input validation (float64 arrays of
        shape (nq,), finite; resolution > 0), for the planners, which check edges exactly as
        :meth:`path_free` does through it."""
        self._require_reach()
        a, b, owner = self._first_pieces(q0[None], q1[None], resolution)
        if a.shape[0] > _PROBE_STRIDE:
            # A quick exact probe, every _PROBE_STRIDE-th piece middle in bisection order,
            # stopping at the first collision: most blocked segments end here. It cannot change
            # the answer (a configuration in collision is never certified free).
            probe = 0.5 * (
                a[_PROBE_STRIDE // 2 :: _PROBE_STRIDE] + b[_PROBE_STRIDE // 2 :: _PROBE_STRIDE]
            )
            probe = probe[_bisection_order(probe.shape[0])]
            res = pin.computeCollisionsInParallel(
                self.n_threads, self._get_pool(), np.asfortranarray(probe.T), True, True
            )
            if np.any(res):
                return True
        return self._resolve(a, b, owner) is not None

    def path_free(self, path: Any, resolution: float | None = None) -> bool:
        """Whether a piecewise-linear path is collision-free along all of its segments,
        certified (module notes).

        Args:
            path: waypoints of shape (N, nq) (an array, or an object with ``waypoints``).
            resolution: length [rad] of the first pieces (cost, not answer); None: the
                checker's :attr:`resolution`.
        """
        return self.first_collision(path, resolution) is None

    def first_collision(self, path: Any, resolution: float | None = None) -> int | None:
        """Index of the first segment of ``path`` that is not certified free (segment k joins
        waypoints k and k+1; a single colliding waypoint counts as segment 0), or None when the
        path is free. Same arguments as :meth:`path_free`."""
        wps = self._batch_array(getattr(path, "waypoints", path), "path")
        if wps.shape[0] == 0:
            raise ConfigError("path has no waypoint", input="path")
        res = self._resolution(resolution)
        if wps.shape[0] == 1:
            return 0 if self.collides_unchecked(wps[0]) else None
        self._require_reach()
        return self._resolve(*self._first_pieces(wps[:-1], wps[1:], res))

    def first_colliding_segment(
        self, q0s: ArrayLike, q1s: ArrayLike, resolution: float | None = None
    ) -> int | None:
        """Index k of the first of the independent segments ``q0s[k] -> q1s[k]`` that is not
        certified free, or None when all are free; checked as :meth:`segment_free` does, in
        one batch.

        Args:
            q0s: first ends [rad], shape (S, nq).
            q1s: second ends [rad], shape (S, nq).
            resolution: length [rad] of the first pieces; None: the checker's.
        """
        a, b = self._batch_array(q0s, "q0s"), self._batch_array(q1s, "q1s")
        if a.shape != b.shape:
            raise ConfigError(
                f"q0s and q1s must have the same shape, got {a.shape} and {b.shape}", input="q1s"
            )
        res = self._resolution(resolution)
        if a.shape[0] == 0:
            return None
        self._require_reach()
        return self._resolve(*self._first_pieces(a, b, res))

    # ------------------------------------------------------------------ continuous checks
    def motion_function(self) -> Callable[[FloatArray, FloatArray], bool]:
        """A fast callable ``f(q_from, q_to) -> bool``: True when the straight joint-space
        motion q_from -> q_to collides or cannot be certified free (module notes), False when
        every configuration on it is free.

        For the simulator's step: no input validation (float64 arrays of shape (nq,), finite),
        and ``q_from`` is not checked on its own (the caller knows its status; it is covered by
        the certificate of a free answer all the same). A step of at most ``v_max * dt`` per
        joint far from obstacles costs one broad-phase query at the middle of the step.

        Raises:
            CollisionModelError: the robot has a joint the continuous checks do not support.
        """
        self._require_reach()
        compute, model, data = pin.computeCollisions, self.robot.model, self.data
        managers, level_manager, slow = self._level_mgr, self._level_manager, self._motion_slow
        unit, finest, log2 = self._unit, self._finest, math.log2
        neg_l = -float(_LEVELS_PER_OCTAVE)
        mid, absd = np.zeros(self._nq), np.zeros(self._nq)
        exact = finest + 1
        if _jit.enabled():
            kernel = _half_step_kernel

            def half(q_from: FloatArray, q_to: FloatArray) -> float:
                return float(kernel(q_from, q_to, unit, mid, absd))

            half(mid, mid)  # compile now, not in the first step
        else:
            acc = np.zeros(self.n_pairs)

            def half(q_from: FloatArray, q_to: FloatArray) -> float:
                return _half_step_numpy(q_from, q_to, unit, mid, absd, acc)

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

    def motion_free(self, q0: ArrayLike, q1: ArrayLike) -> bool:
        """Whether the whole straight motion q0 -> q1 (joint positions [rad], shape (nq,)) is
        collision-free, both ends included: :meth:`motion_function` with input validation."""
        a, b = self._q(q0, "q0"), self._q(q1, "q1")
        if self.collides_unchecked(a):
            return False
        return not self.motion_function()(a, b)

    def pair_motion_bounds(self, dq: ArrayLike) -> FloatArray:
        """Per pair (:attr:`pair_names` order), shape (n_pairs,) [m]: bound on how much the
        distance between the pair's geometries can change along a straight motion by ``dq``
        (joint displacement [rad], shape (nq,)). Obstacle pairs: ``b_g(dq)``; self pairs:
        both geometries' bounds over the joints below their common ancestor."""
        self._require_reach()
        d = np.abs(self._q(dq, "dq"))
        return d @ self._pair_reach

    def motion_bound(self, dq: ArrayLike) -> float:
        """Bound [m] on how far any point of the robot moves along a straight joint-space
        motion by ``dq`` (joint displacement [rad], shape (nq,)): ``max_g sum_j |dq_j| R[j,
        g]``."""
        self._require_reach()
        d = np.abs(self._q(dq, "dq"))
        reach = self.joint_reach
        assert reach is not None
        return float((d @ reach).max()) if reach.size else 0.0

    @property
    def n_levels(self) -> int:
        """Number of margin levels of the continuous checks (the exact level not counted)."""
        return self._finest + 1

    def level_margins(self, level: int) -> FloatArray:
        """Pair margins [m] of a level, shape (n_pairs,): ``base + step_bound 2^-level``."""
        if not (0 <= level <= self._finest):
            raise ConfigError(
                f"level must be in 0..{self._finest}, got {level}", input="level", value=level
            )
        self._require_reach()
        assert self.step_bound is not None
        scale = 2.0 ** (-level / _LEVELS_PER_OCTAVE) * (1.0 + _SLACK)
        return self._margins + self.step_bound * scale

    def _require_reach(self) -> None:
        if self._reach_error is not None:
            raise CollisionModelError(self._reach_error, input="robot")

    def _level_geom(self, k: int) -> pin.GeometryData:
        if self._level_gd[k] is None:
            self._level_gd[k] = self._new_geom_data(self.level_margins(k))
        return self._level_gd[k]

    def _level_manager(self, k: int) -> Any:
        if self._level_mgr[k] is None:
            self._level_mgr[k] = pin.TreeBroadPhaseManager_SSaPCollisionManager(
                self.robot.model, self.geom_model, self._level_geom(k)
            )
        return self._level_mgr[k]

    def _level_pool_of(self, k: int) -> Any:
        if k == self._finest + 1:
            return self._get_pool()
        if self._level_pool[k] is None:
            pool = pin.TreeBroadPhaseManagerPool_DynamicAABBTreeCollisionManager(
                self.robot.model, self.geom_model, self.n_threads
            )
            pool.update(self._new_geom_data(self.level_margins(k)))
            self._level_pool[k] = pool
        return self._level_pool[k]

    def _check_level(self, k: int, qs: FloatArray) -> BoolArray:
        """Collision status at level ``k`` (``finest + 1``: base margins) of each row of
        ``qs`` (shape (M, nq))."""
        if qs.shape[0] <= _SMALL_BATCH:
            mgr = self._level_manager(k)
            model, data = self.robot.model, self.data
            return np.array([pin.computeCollisions(model, data, mgr, q, True) for q in qs], bool)
        res = pin.computeCollisionsInParallel(
            self.n_threads, self._level_pool_of(k), np.asfortranarray(qs.T), True, False
        )
        return np.asarray(res, dtype=bool)

    def _fractions(self, d: FloatArray) -> FloatArray:
        """Per row of the piece displacements ``d`` (shape (M, nq)): the fraction of a
        full-speed step that bounds half the piece for every pair, shape (M,)."""
        if self.n_pairs == 0:
            return np.zeros(d.shape[0])
        return 0.5 * (np.abs(d) @ self._unit).max(axis=1)

    def _levels(self, half_s: FloatArray) -> IntArray:
        """Finest level k <= finest with 2^(-k/L) >= s for each half-piece fraction ``s`` in
        [0, 1]; the exact level (finest + 1) where s == 0."""
        moving = half_s > 0.0
        k = np.full(half_s.shape, self._finest + 1, dtype=np.intp)
        # pieces are cut to s <= 1 (up to rounding, which the levels' slack covers)
        lev = np.floor(-_LEVELS_PER_OCTAVE * np.log2(half_s[moving]))
        k[moving] = np.clip(lev, 0, self._finest)
        return k

    def _first_pieces(
        self, q0s: FloatArray, q1s: FloatArray, resolution: float
    ) -> tuple[FloatArray, FloatArray, IntArray]:
        """Cut each segment ``q0s[k] -> q1s[k]`` into equal pieces at most ``resolution``
        long and at most two full-speed steps: (piece starts, piece ends, owner segment)."""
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

    def _resolve(self, a: FloatArray, b: FloatArray, owner: IntArray) -> int | None:
        """Certify the pieces ``a[i] -> b[i]`` (each at most two full-speed steps) of owners
        ``owner[i]``; the smallest owner with a piece that collides or cannot be certified, or
        None (module notes, steps 3-5)."""
        worst = np.iinfo(np.intp).max
        found = worst
        exact = self._finest + 1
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
            stuck = fail & (lev >= self._finest)  # uncertified at the tolerance: a collision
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
        if pin.computeCollisions(self.robot.model, self.data, self._manager, q_to, True):
            return True
        pieces = self._first_pieces(q_from[None], q_to[None], math.inf)
        return self._resolve(*pieces) is not None

    def _resolution(self, resolution: float | None) -> float:
        if resolution is None:
            return self.resolution
        if not (np.isfinite(resolution) and resolution > 0.0):
            raise ConfigError(
                f"resolution must be > 0 [rad], got {resolution}",
                input="resolution",
                value=resolution,
            )
        return float(resolution)

    def __repr__(self) -> str:
        n_obs = len(self.scene) if self.scene is not None else 0
        return (
            f"CollisionChecker(robot={self.robot.name!r}, obstacles={n_obs}, pairs={self.n_pairs}, "
            f"margin={self.margin})"
        )
