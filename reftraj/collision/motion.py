"""Segment, path and continuous motion queries of the :class:`CollisionChecker`.

:class:`MotionQueries` is the part of :class:`~reftraj.collision.CollisionChecker` that checks
motions rather than configurations: straight segments and piecewise-linear paths cut into pieces
of at most ``resolution`` (planning), and single straight motions (the simulator's step), all
certified by the checker's :class:`~reftraj.collision.certify.MotionCertifier`
(:mod:`reftraj.collision.certify`), with the motion bounds the certificate rests on. It also
holds the input validation the checker's other queries share.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from reftraj.errors import CollisionModelError, ConfigError
from reftraj.limits import as_vector

if TYPE_CHECKING:
    from reftraj.collision.certify import MotionCertifier

__all__ = ["MotionQueries"]

FloatArray = NDArray[np.float64]


class MotionQueries:
    """Motion queries and input validation of a collision checker (a base of CollisionChecker).

    The checker sets the attributes declared here at construction.
    """

    resolution: float
    joint_reach: FloatArray | None
    step_bound: FloatArray | None
    _nq: int
    _certifier: MotionCertifier
    _reach_error: str | None

    if TYPE_CHECKING:

        def collides_unchecked(self, q: FloatArray) -> bool:
            """Whether ``q`` collides, without input validation (the checker's)."""

    # ------------------------------------------------------------------ input validation
    def _q(self, q: ArrayLike, name: str = "q") -> FloatArray:
        try:
            arr = np.asarray(q, dtype=np.float64)
        except (TypeError, ValueError):
            return as_vector(q, self._nq, name)  # raises the precise error
        if arr.shape != (self._nq,) or not np.isfinite(arr).all():
            return as_vector(q, self._nq, name)
        return arr

    def _batch_array(self, qs: ArrayLike, name: str) -> FloatArray:
        arr = np.asarray(qs, dtype=np.float64)
        if arr.ndim != 2 or arr.shape[1] != self._nq:
            raise ConfigError(
                f"{name} must have shape (N, {self._nq}), got {arr.shape}", input=name
            )
        if not np.isfinite(arr).all():
            raise ConfigError(f"{name} contains NaN or infinite entries", input=name)
        return arr

    # ------------------------------------------------------------------ segments and paths
    def segment_free(self, q0: ArrayLike, q1: ArrayLike, resolution: float | None = None) -> bool:
        """Whether the straight joint-space segment q0 -> q1 is certified collision-free.

        Every configuration on it counts, the ends included (:mod:`reftraj.collision.certify`).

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

        The caller passes float64 arrays of shape (nq,), finite, and a resolution > 0: the
        planners, which check edges exactly as :meth:`path_free` does through it.
        """
        self._require_reach()
        return self._certifier.segment_collides(q0, q1, resolution)

    def path_free(self, path: Any, resolution: float | None = None) -> bool:
        """Whether a piecewise-linear path is certified collision-free.

        Every segment counts, along its whole length (:mod:`reftraj.collision.certify`).

        Args:
            path: waypoints of shape (N, nq) (an array, or an object with ``waypoints``).
            resolution: length [rad] of the first pieces (cost, not answer); None: the
                checker's :attr:`resolution`.
        """
        return self.first_collision(path, resolution) is None

    def first_collision(self, path: Any, resolution: float | None = None) -> int | None:
        """Index of the first segment of ``path`` that is not certified free, or None.

        Segment k joins waypoints k and k+1; a path of a single colliding waypoint gives 0.
        None when the path is free. Same arguments as :meth:`path_free`.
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

        The segments are independent; each is checked as :meth:`segment_free` does, all in one
        batch. None when all are free.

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

        True when the straight joint-space motion q_from -> q_to collides or cannot be
        certified free (:mod:`reftraj.collision.certify`), False when every configuration on it
        is free.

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

        :meth:`motion_function` with input validation (``q0``, ``q1``: joint positions [rad],
        shape (nq,)).
        """
        a, b = self._q(q0, "q0"), self._q(q1, "q1")
        if self.collides_unchecked(a):
            return False
        return not self.motion_function()(a, b)

    def pair_motion_bounds(self, dq: ArrayLike) -> FloatArray:
        """Per pair, a bound [m] on the change of distance along a straight motion by ``dq``.

        Shape (n_pairs,), in :attr:`pair_names` order; ``dq`` is a joint displacement [rad],
        shape (nq,). Obstacle pairs: ``b_g(dq)``; self pairs: both geometries' bounds over the
        joints below their common ancestor.
        """
        self._require_reach()
        d = np.abs(self._q(dq, "dq"))
        return d @ self._certifier.pair_reach

    def motion_bound(self, dq: ArrayLike) -> float:
        """Bound [m] on how far any point of the robot moves along a straight motion by ``dq``.

        ``max_g sum_j |dq_j| R[j, g]`` for the joint displacement ``dq`` [rad], shape (nq,).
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
