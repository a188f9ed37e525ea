"""The :class:`CollisionChecker` of one robot in one scene.

The :class:`CollisionChecker`: point, distance, batch and certified motion queries of one
robot in one scene.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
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
from reftraj.collision.allowed import AllowedPairs, resolve_allowed
from reftraj.collision.certify import MotionCertifier
from reftraj.collision.reach import joint_reach, pair_reach

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.intp]


#: Default length [rad] (Euclidean joint-space norm) of the pieces a segment is first cut into
#: by the certified segment checks (a cost setting, not an accuracy one: see
#: :mod:`reftraj.collision.certify`).
DEFAULT_RESOLUTION = 0.1

#: Default control period [s] the margin levels of the continuous checks are scaled to. The same
#: value as ``reftraj.sim.DEFAULT_DT``, duplicated here because the simulator builds on this
#: module (a test keeps the two equal).
DEFAULT_DT = 0.0035

#: Default certification tolerance [m]: the largest margin increment of the finest level; a piece
#: of motion not certified there counts as a collision.
DEFAULT_TOLERANCE = 1e-4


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
            check, not its answer (see :mod:`reftraj.collision.certify`). Default 0.1.
        n_threads: threads of the batch checks (default 1). More threads speed up large batches
            on an idle machine but stall when other processes compete for the cores (see
            docs/architecture.md, "Collision checking").
        dt: control period [s], > 0, that sets the margin levels of the continuous checks: a
            step of at most ``v_max * dt`` per joint is certified by one query. Default
            :data:`DEFAULT_DT` (the simulator's).
        tolerance: certification tolerance [m], > 0: a piece of motion that is not certified
            with margin increments of at most this much counts as a collision. Default 1e-4.
        allowed: allowed-collision pairs, never checked: ``(robot link, obstacle)`` or
            ``(robot link, robot link)`` names (:mod:`reftraj.collision.allowed`). A robot link
            is the frame its collision geometries are attached to (e.g. ``"base_link"``). They
            leave every query (collisions, distances, clearance, the continuous checks) and the
            fixed-base check at construction.

    Attributes:
        allowed: the allowed pairs, normalised (``(link, obstacle)``, or two links in
            alphabetical order) and sorted.
        joint_reach: ``R[j, g]``, shape (nq, n_robot_geometries) [m, or 1 for a prismatic
            joint]: bound on the distance of any point of robot geometry ``g`` from joint
            ``j``'s axis over all configurations (see :mod:`reftraj.collision.certify`); None
            when the robot has a joint the continuous checks do not support (then they raise).
        step_bound: per pair (:attr:`pair_names` order), shape (n_pairs,) [m]: bound on how far
            the pair's geometries can move relative to each other in one full-speed step
            (``v_max * dt`` on every joint); None with :attr:`joint_reach`.

    Raises:
        ConfigError: negative margin; non-positive resolution, thread count, dt or tolerance;
            an allowed pair with an unknown name (the valid ones are listed).
        CollisionModelError: the fixed base of the robot collides with an obstacle (and the
            pair is not allowed).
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
        allowed: Sequence[tuple[str, str]] = (),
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
        self._build(allowed)

    # ------------------------------------------------------------------ construction
    def _build(self, allowed: Sequence[tuple[str, str]]) -> None:
        robot, model = self.robot, self.robot.model
        gm = robot.collision_model.copy()
        n_robot = gm.ngeoms
        self_pairs = [(p.first, p.second) for p in gm.collisionPairs]
        robot_geoms = gm.geometryObjects[:n_robot]
        gm.removeAllCollisionPairs()
        obstacle_names: list[str] = []
        if self.scene is not None:
            for obs in self.scene:
                obj = pin.GeometryObject(
                    f"scene/{obs.name}", 0, 0, obs.pose.to_se3(), obs.shape.to_coal()
                )
                gm.addGeometryObject(obj)
                obstacle_names.append(obs.name)
        names = [g.name for g in robot_geoms] + obstacle_names
        links = [model.frames[g.parentFrame].name for g in robot_geoms]
        ok = resolve_allowed(allowed, links, names[:n_robot], obstacle_names)
        self._allowed: AllowedPairs = ok
        moving = [i for i in range(n_robot) if gm.geometryObjects[i].parentJoint != 0]
        fixed = [i for i in range(n_robot) if gm.geometryObjects[i].parentJoint == 0]
        n_total = n_robot + len(obstacle_names)
        self._check_fixed_base(gm, fixed, range(n_robot, n_total), names)
        pairs = [(a, b) for a, b in self_pairs if not ok.allows(a, b)]
        pairs += [(i, j) for i in moving for j in range(n_robot, n_total) if not ok.allows(i, j)]
        for a, b in pairs:
            gm.addCollisionPair(pin.CollisionPair(a, b))
        kinds = ["self" if b < n_robot else "scene" for _, b in pairs]
        margins = [self.self_margin if k == "self" else self.margin for k in kinds]
        self.geom_model = gm
        self.pair_names: tuple[tuple[str, str], ...] = tuple((names[a], names[b]) for a, b in pairs)
        self.pair_kinds: tuple[str, ...] = tuple(kinds)
        self._pairs: tuple[tuple[int, int], ...] = tuple(pairs)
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
        """Bounds and margin levels of the continuous checks.

        Reach bounds, per-pair motion bounds and the (lazily built) margin levels of the
        continuous checks (:mod:`reftraj.collision.certify`).
        """
        reach, why = joint_reach(self.robot, gm, n_robot)
        self.joint_reach: FloatArray | None = reach
        self._reach_error = why
        model = self.robot.model
        p_reach = None if reach is None else pair_reach(model, gm, reach, pairs, n_robot)
        self._certifier = MotionCertifier(
            model,
            gm,
            self._margins,
            p_reach,
            np.asarray(self.robot.limits.velocity, dtype=float),
            self.dt,
            self.tolerance,
            self.n_threads,
            self.data,
            self._manager,
            self._new_geom_data,
            self._get_pool,
        )
        self.step_bound: FloatArray | None = self._certifier.step_bound

    def _new_geom_data(self, margins: FloatArray | None = None) -> pin.GeometryData:
        """Geometry data with the pair margins set and placements computed.

        Geometry data with the pair margins (default: the base ones) set and placements
        computed (at the middle of the joint ranges): a broad phase built on uninitialised
        placements can fail.
        """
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
                if self._allowed.allows(i, j):
                    continue
                gj = gm.geometryObjects[j]
                req, res = coal.CollisionRequest(), coal.CollisionResult()
                if coal.collide(gi.geometry, gi.placement, gj.geometry, gj.placement, req, res):
                    link = self.robot.model.frames[gi.parentFrame].name
                    raise CollisionModelError(
                        f"the robot's fixed base geometry {names[i]!r} (link {link!r}) collides "
                        f"with obstacle {names[j]!r}; move the obstacle or the robot, or allow "
                        f"the pair: allowed=[({link!r}, {names[j]!r})]",
                        input=names[j],
                    )

    @property
    def allowed(self) -> tuple[tuple[str, str], ...]:
        """The allowed-collision pairs, normalised and sorted (see the class docstring)."""
        return self._allowed.names

    def checked_pairs(self) -> tuple[tuple[int, int], ...]:
        """The geometry pairs every query checks, as indices into :attr:`geom_model`.

        In :attr:`pair_names` order: a robot geometry first (index < the robot's
        ``collision_model.ngeoms``), then a robot geometry (self pair) or an obstacle (index
        ``ngeoms + k`` for the scene's k-th obstacle). Allowed pairs and fixed-base pairs are
        left out. Anything that rebuilds the checker's constraints (the optimizer's distance
        constraints) must use exactly these pairs.
        """
        return self._pairs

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
        """:meth:`in_collision` without input validation.

        For callers that validated ``q`` (float64, shape (nq,), finite) themselves, e.g. the
        simulator's step.
        """
        return bool(pin.computeCollisions(self.robot.model, self.data, self._manager, q, True))

    def collision_function(self) -> Callable[[FloatArray], bool]:
        """A fast callable ``f(q) -> bool`` equivalent to :meth:`collides_unchecked`.

        A fast callable ``f(q) -> bool`` equivalent to :meth:`collides_unchecked` (no input
        validation, no attribute lookups), for hot loops such as the simulator's step.
        """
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
        """Signed distance [m] of every checked pair at ``q``, shape (n_pairs,).

        In :attr:`pair_names` order (margins not subtracted).
        """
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
        """Whether the straight joint-space segment q0 -> q1 is certified collision-free.

        Whether the whole straight joint-space segment q0 -> q1 is collision-free, certified
        (:mod:`reftraj.collision.certify`; the ends included).

        Args:
            q0: first end [rad], shape (nq,).
            q1: second end [rad], shape (nq,).
            resolution: length [rad] of the first pieces (cost, not answer); None: the
                checker's :attr:`resolution`.
        """
        a, b = self._q(q0, "q0"), self._q(q1, "q1")
        return not self.segment_collides_unchecked(a, b, self._resolution(resolution))

    def segment_collides_unchecked(self, q0: FloatArray, q1: FloatArray, resolution: float) -> bool:
        """``not segment_free(q0, q1, resolution)`` without input validation.

        ``not segment_free(q0, q1, resolution)`` without input validation (float64 arrays of
        shape (nq,), finite; resolution > 0), for the planners, which check edges exactly as
        :meth:`path_free` does through it.
        """
        self._require_reach()
        return self._certifier.segment_collides(q0, q1, resolution)

    def path_free(self, path: Any, resolution: float | None = None) -> bool:
        """Whether a piecewise-linear path is certified collision-free.

        Whether a piecewise-linear path is collision-free along all of its segments,
        certified (:mod:`reftraj.collision.certify`).

        Args:
            path: waypoints of shape (N, nq) (an array, or an object with ``waypoints``).
            resolution: length [rad] of the first pieces (cost, not answer); None: the
                checker's :attr:`resolution`.
        """
        return self.first_collision(path, resolution) is None

    def first_collision(self, path: Any, resolution: float | None = None) -> int | None:
        """Index of the first segment of ``path`` that is not certified free, or None.

        Index of the first segment of ``path`` that is not certified free (segment k joins
        waypoints k and k+1; a single colliding waypoint counts as segment 0), or None when the
        path is free. Same arguments as :meth:`path_free`.
        """
        wps = self._batch_array(getattr(path, "waypoints", path), "path")
        if wps.shape[0] == 0:
            raise ConfigError("path has no waypoint", input="path")
        res = self._resolution(resolution)
        if wps.shape[0] == 1:
            return 0 if self.collides_unchecked(wps[0]) else None
        self._require_reach()
        return self._certifier.resolve(*self._certifier.first_pieces(wps[:-1], wps[1:], res))

    def first_colliding_segment(
        self, q0s: ArrayLike, q1s: ArrayLike, resolution: float | None = None
    ) -> int | None:
        """Index of the first of the segments ``q0s[k] -> q1s[k]`` not certified free, or None.

        Index k of the first of the independent segments ``q0s[k] -> q1s[k]`` that is not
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
        return self._certifier.resolve(*self._certifier.first_pieces(a, b, res))

    # ------------------------------------------------------------------ continuous checks
    def motion_function(self) -> Callable[[FloatArray, FloatArray], bool]:
        """A fast callable ``f(q_from, q_to) -> bool``: whether the motion is not certified free.

        A fast callable ``f(q_from, q_to) -> bool``: True when the straight joint-space
        motion q_from -> q_to collides or cannot be certified free
        (:mod:`reftraj.collision.certify`), False when every configuration on it is free.

        For the simulator's step: no input validation (float64 arrays of shape (nq,), finite),
        and ``q_from`` is not checked on its own (the caller knows its status; it is covered by
        the certificate of a free answer all the same). A step of at most ``v_max * dt`` per
        joint far from obstacles costs one broad-phase query at the middle of the step.

        Raises:
            CollisionModelError: the robot has a joint the continuous checks do not support.
        """
        self._require_reach()
        return self._certifier.motion_function()

    def motion_free(self, q0: ArrayLike, q1: ArrayLike) -> bool:
        """Whether the straight motion q0 -> q1 is collision-free, both ends included.

        Whether the whole straight motion q0 -> q1 (joint positions [rad], shape (nq,)) is
        collision-free, both ends included: :meth:`motion_function` with input validation.
        """
        a, b = self._q(q0, "q0"), self._q(q1, "q1")
        if self.collides_unchecked(a):
            return False
        return not self.motion_function()(a, b)

    def pair_motion_bounds(self, dq: ArrayLike) -> FloatArray:
        """Per pair, a bound [m] on the change of distance along a straight motion by ``dq``.

        Per pair (:attr:`pair_names` order), shape (n_pairs,) [m]: bound on how much the
        distance between the pair's geometries can change along a straight motion by ``dq``
        (joint displacement [rad], shape (nq,)). Obstacle pairs: ``b_g(dq)``; self pairs:
        both geometries' bounds over the joints below their common ancestor.
        """
        self._require_reach()
        d = np.abs(self._q(dq, "dq"))
        return d @ self._certifier.pair_reach

    def motion_bound(self, dq: ArrayLike) -> float:
        """Bound [m] on how far any point of the robot moves along a straight motion by ``dq``.

        Bound [m] on how far any point of the robot moves along a straight joint-space
        motion by ``dq`` (joint displacement [rad], shape (nq,)): ``max_g sum_j |dq_j| R[j,
        g]``.
        """
        self._require_reach()
        d = np.abs(self._q(dq, "dq"))
        reach = self.joint_reach
        assert reach is not None
        return float((d @ reach).max()) if reach.size else 0.0

    @property
    def n_levels(self) -> int:
        """Number of margin levels of the continuous checks (the exact level not counted)."""
        return self._certifier.finest + 1

    def level_margins(self, level: int) -> FloatArray:
        """Pair margins [m] of a level, shape (n_pairs,): ``base + step_bound 2^-level``."""
        if not (0 <= level <= self._certifier.finest):
            raise ConfigError(
                f"level must be in 0..{self._certifier.finest}, got {level}",
                input="level",
                value=level,
            )
        self._require_reach()
        assert self.step_bound is not None
        return self._certifier.level_margins(level)

    def _require_reach(self) -> None:
        """Raise CollisionModelError when the robot has a joint the continuous checks lack."""
        if self._reach_error is not None:
            raise CollisionModelError(self._reach_error, input="robot")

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
