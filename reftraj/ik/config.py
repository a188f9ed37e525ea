"""Settings and outcome of an inverse-kinematics solve: :class:`IKConfig`, :class:`IKResult`."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from reftraj.errors import ConfigError

if TYPE_CHECKING:
    pass

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class IKConfig:
    """Settings of :class:`IKSolver`.

    Attributes:
        position_tolerance: a solution is accepted when ``||p(q) - p*|| <= position_tolerance``
            [m], > 0. Default 1e-4 m (0.1 mm).
        orientation_weight: weight [m/rad] of the rotation error angle against the position
            error in the objective, when a target rotation is given (0.1: 1 rad of rotation
            error costs as much as 0.1 m of position error), > 0.
        orientation_tolerance: largest accepted rotation error angle [rad] when a target rotation
            is given, > 0. Default 1e-3 rad.
        joint_margin: solutions stay this far inside the position limits [rad or m], >= 0 and
            less than half of every joint's range. Default 1e-3.
        regularization: weight [m^2/rad^2] of ``||q - q_seed||^2`` in IPOPT's objective, >= 0;
            it selects the solution nearest the seed among equally good ones. Its small bias is
            removed by the damped-least-squares polish. Default 1e-3.
        max_iterations: IPOPT iteration limit per attempt, >= 1. Default 100.
        collision_free: reject solutions in collision. Only effective when the solver has a
            checker. Default True.
        restarts: additional attempts from random seeds (drawn from the ``rng`` given to
            :meth:`IKSolver.solve`) when the seed's attempt fails or collides, >= 0. Default 5.

    Raises:
        ConfigError: a value out of range; the message names it.
    """

    position_tolerance: float = 1e-4
    orientation_weight: float = 0.1
    orientation_tolerance: float = 1e-3
    joint_margin: float = 1e-3
    regularization: float = 1e-3
    max_iterations: int = 100
    collision_free: bool = True
    restarts: int = 5

    def __post_init__(self) -> None:
        positive = ("position_tolerance", "orientation_tolerance", "orientation_weight")
        nonneg = ("joint_margin", "regularization")
        for name in positive + nonneg:
            val = getattr(self, name)
            if isinstance(val, bool) or not isinstance(val, int | float):
                raise ConfigError(
                    f"IKConfig.{name} must be a number, got {val!r}", input=name, value=val
                )
            ok = math.isfinite(val) and (val > 0 if name in positive else val >= 0)
            if not ok:
                bound = "> 0" if name in positive else ">= 0"
                raise ConfigError(
                    f"IKConfig.{name} must be finite and {bound}, got {val}", input=name, value=val
                )
        for name, lo in (("max_iterations", 1), ("restarts", 0)):
            val = getattr(self, name)
            if isinstance(val, bool) or not isinstance(val, int | np.integer) or val < lo:
                raise ConfigError(
                    f"IKConfig.{name} must be an integer >= {lo}, got {val!r}",
                    input=name,
                    value=val,
                )
        if not isinstance(self.collision_free, bool | np.bool_):
            raise ConfigError(
                f"IKConfig.collision_free must be a bool, got {self.collision_free!r}",
                input="collision_free",
                value=self.collision_free,
            )


@dataclass(frozen=True, eq=False)
class IKResult:
    """Outcome of one inverse-kinematics solve.

    Attributes:
        q: joint positions [rad or m], shape (nq,): the accepted solution, or the best attempt
            (smallest error, collision-free ones first) when ``success`` is False (the seed when
            the target lies beyond the arm's reach and no attempt was made). Always inside the
            position limits shrunk by ``joint_margin``.
        success: the target was reached within the tolerances (and, with a checker and
            ``collision_free``, q is collision-free).
        position_error: ``||p(q) - p*||`` [m].
        orientation_error: rotation error angle [rad] between R(q) and the target rotation;
            0.0 when no target rotation was given.
        iterations: IPOPT plus damped-least-squares iterations, summed over all attempts.
        message: what happened, in words (why it failed, when it did; it names the colliding
            pairs when solutions collide).
        collisions: when attempts reached the target but collided, the geometry pairs (robot
            geometry first, then a robot geometry or an obstacle) in collision at those
            solutions, the most frequent first; empty otherwise.
    """

    q: FloatArray
    success: bool
    position_error: float
    orientation_error: float
    iterations: int
    message: str
    collisions: tuple[tuple[str, str], ...] = ()
