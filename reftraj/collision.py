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
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import coal
import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from reftraj.errors import CollisionModelError, ConfigError
from reftraj.limits import as_vector

if TYPE_CHECKING:
    from reftraj.robot import Robot
    from reftraj.scene import Scene

__all__ = ["CollisionChecker", "Distance", "interpolate_segment"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: Default edge-checking resolution: the largest joint-space step [rad] (Euclidean norm) between
#: two checked configurations of a segment.
DEFAULT_RESOLUTION = 0.01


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
        resolution: default edge-checking resolution [rad] of :meth:`segment_free`, > 0.
        n_threads: threads of the batch checks (default 1). More threads speed up large batches
            on an idle machine (~1.7x with 2 on 2 cores), but stall badly when other processes
            compete for the cores (a thread waits milliseconds for its partner), so the default
            is one.

    Raises:
        ConfigError: negative margin, non-positive resolution or thread count.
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
        self._margins = margins
        self.data = model.createData()
        self.geom_data = self._new_geom_data()
        self._manager = pin.TreeBroadPhaseManager_SSaPCollisionManager(model, gm, self.geom_data)
        self._pool: Any = None  # built on first batch call
        self._dist_data = model.createData()
        self._dist_geom_data = self._new_geom_data()

    def _new_geom_data(self) -> pin.GeometryData:
        """Geometry data with the pair margins set and placements computed (at the middle of
        the joint ranges): a broad phase built on uninitialised placements can fail."""
        gd = pin.GeometryData(self.geom_model)
        for req, m in zip(gd.collisionRequests, self._margins, strict=True):
            req.security_margin = m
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
        """Whether the straight joint-space segment q0 -> q1 is collision-free.

        Configurations at most ``resolution`` apart (Euclidean, [rad]) are checked, the ends
        included, the middle first (bisection order).
        """
        a, b = self._q(q0, "q0"), self._q(q1, "q1")
        res = self._resolution(resolution)
        pts = interpolate_segment(a, b, res)
        return not self.any_in_collision(pts[_bisection_order(len(pts))])

    def path_free(self, path: Any, resolution: float | None = None) -> bool:
        """Whether a piecewise-linear path is collision-free at ``resolution``.

        Args:
            path: waypoints of shape (N, nq) (an array, or an object with ``waypoints``).
        """
        return self.first_collision(path, resolution) is None

    def first_collision(self, path: Any, resolution: float | None = None) -> int | None:
        """Index of the first segment of ``path`` that collides (segment k joins waypoints k and
        k+1; a single colliding waypoint counts as segment 0), or None when the path is free."""
        wps = self._batch_array(getattr(path, "waypoints", path), "path")
        if wps.shape[0] == 0:
            raise ConfigError("path has no waypoint", input="path")
        res = self._resolution(resolution)
        if wps.shape[0] == 1:
            return 0 if self.collides_unchecked(wps[0]) else None
        segments = [interpolate_segment(wps[k], wps[k + 1], res) for k in range(len(wps) - 1)]
        owners = np.concatenate([np.full(len(s), k) for k, s in enumerate(segments)])
        hits = self.in_collision_batch(np.concatenate(segments))
        if not hits.any():
            return None
        return int(owners[int(np.argmax(hits))])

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
