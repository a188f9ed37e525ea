"""The :class:`CollisionChecker` of one robot in one scene.

Construction (the merged geometry model, :mod:`reftraj.collision.model`), the configuration
queries (collision, distances, clearance, batches) and the settings; the segment, path and
continuous motion queries come from its base :class:`~reftraj.collision.motion.MotionQueries`.
Also :class:`Distance`, :func:`interpolate_segment` and the default settings.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from reftraj.collision.certify import MotionCertifier
from reftraj.collision.model import build_pair_model, new_geom_data
from reftraj.collision.motion import MotionQueries
from reftraj.collision.reach import joint_reach, pair_reach
from reftraj.errors import ConfigError

if TYPE_CHECKING:
    from reftraj.robot import Robot
    from reftraj.scene import Scene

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


class CollisionChecker(MotionQueries):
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
        pm = build_pair_model(robot, self.scene, allowed)
        gm, pairs = pm.geom_model, pm.pairs
        self.geom_model = gm
        self.pair_names: tuple[tuple[str, str], ...] = pm.pair_names
        self.pair_kinds: tuple[str, ...] = pm.pair_kinds
        self._pairs: tuple[tuple[int, int], ...] = pairs
        self._allowed = pm.allowed
        margins = [self.self_margin if k == "self" else self.margin for k in pm.pair_kinds]
        self._margins = np.asarray(margins, dtype=float)
        self.data = model.createData()
        self.geom_data = self._new_geom_data()
        self._manager = pin.TreeBroadPhaseManager_SSaPCollisionManager(model, gm, self.geom_data)
        self._pool: Any = None  # built on first batch call
        self._dist_data = model.createData()
        self._dist_geom_data = self._new_geom_data()
        # reach bounds, per-pair motion bounds and the (lazily built) margin levels of the
        # continuous checks (reftraj.collision.certify)
        reach, why = joint_reach(robot, gm, pm.n_robot)
        self.joint_reach = reach
        self._reach_error = why
        p_reach = None if reach is None else pair_reach(model, gm, reach, list(pairs), pm.n_robot)
        self._certifier = MotionCertifier(
            model,
            gm,
            self._margins,
            p_reach,
            np.asarray(robot.limits.velocity, dtype=float),
            self.dt,
            self.tolerance,
            self.n_threads,
            self.data,
            self._manager,
            self._new_geom_data,
            self._get_pool,
        )
        self.step_bound = self._certifier.step_bound

    def _new_geom_data(self, margins: FloatArray | None = None) -> pin.GeometryData:
        """Geometry data with the pair margins (default: the base ones) set, placed."""
        m = self._margins if margins is None else margins
        return new_geom_data(self.robot, self.geom_model, m)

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

        No input validation, no attribute lookups: for hot loops such as the simulator's step.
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

    def __repr__(self) -> str:
        n_obs = len(self.scene) if self.scene is not None else 0
        return (
            f"CollisionChecker(robot={self.robot.name!r}, obstacles={n_obs}, pairs={self.n_pairs}, "
            f"margin={self.margin})"
        )
