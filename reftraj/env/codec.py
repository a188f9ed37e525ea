"""The observation and action scaling of :class:`~reftraj.env.ReachEnv`, in one place.

An observation is ``[q, qd, (qdd), (goal)]`` normalised to [-1, 1]: joint positions by the
position limits (``(q - mid) / half_range``), speeds by the velocity limits, accelerations (on
the jerk plant, whose state includes them) by the acceleration limits, and the goal (when
goal-conditioned) like the positions. An action in [-1, 1]^nq is a velocity command scaled by
the velocity limits. The env, :class:`~reftraj.learners.Policy` (which rebuilds the observation
from a state outside the env) and :class:`~reftraj.env.GoalDictWrapper` (which relabels goals)
all use this one :class:`ObservationCodec`, so that they cannot drift apart.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from reftraj.limits import Limits

__all__ = ["ObservationCodec"]

FloatArray = NDArray[np.float64]


class ObservationCodec:
    """Normalise states and goals into observations, and actions into velocity commands.

    Args:
        limits: the robot's joint limits (positions [rad], velocities [rad/s], accelerations
            [rad/s^2]).
        acceleration: the observation carries the joint accelerations (the jerk plant's state).
        goal_conditioned: the observation ends with the goal.

    Attributes:
        nq: joints.
        state_dim: length of the state part, ``2 nq`` (``3 nq`` with ``acceleration``).
        size: length of an observation (``state_dim``, plus ``nq`` when goal-conditioned).
    """

    def __init__(
        self, limits: Limits, *, acceleration: bool = False, goal_conditioned: bool = False
    ) -> None:
        self.nq = n = int(limits.lower.shape[0])
        self.acceleration = bool(acceleration)
        self.goal_conditioned = bool(goal_conditioned)
        self.state_dim = (3 if self.acceleration else 2) * n
        self.size = self.state_dim + (n if self.goal_conditioned else 0)
        self.q_mid: FloatArray = 0.5 * (limits.upper + limits.lower)
        self.q_half: FloatArray = 0.5 * (limits.upper - limits.lower)
        self.v_max: FloatArray = limits.velocity.copy()
        self._inv_half = 1.0 / self.q_half
        self._inv_v = 1.0 / self.v_max
        self._inv_a = 1.0 / limits.acceleration

    # ------------------------------------------------------------------ observations
    def positions(self, q: ArrayLike, out: FloatArray | None = None) -> FloatArray:
        """Joint positions [rad] (..., nq) -> their [-1, 1] scale (float64)."""
        d = np.subtract(np.asarray(q, dtype=np.float64), self.q_mid, out=out)
        return np.multiply(d, self._inv_half, out=d)

    def positions_from(self, x: ArrayLike) -> FloatArray:
        """The inverse of :meth:`positions`: normalised positions -> joint positions [rad]."""
        return np.asarray(x, dtype=np.float64) * self.q_half + self.q_mid

    def position_deltas_from(self, dx: ArrayLike) -> FloatArray:
        """Differences of normalised positions (..., nq) -> differences of angles [rad]."""
        return np.asarray(dx, dtype=np.float64) * self.q_half

    def state(
        self, q: FloatArray, qd: FloatArray, qdd: FloatArray | None, out: FloatArray
    ) -> FloatArray:
        """Write the state part of an observation into ``out[:state_dim]``.

        float64, no allocation: ``q`` [rad], ``qd`` [rad/s] and, with ``acceleration``, ``qdd``
        [rad/s^2], each of shape (nq,). Returns ``out``.
        """
        n = self.nq
        self.positions(q, out=out[:n])
        np.multiply(qd, self._inv_v, out=out[n : 2 * n])
        if self.acceleration:
            assert qdd is not None, "an observation with accelerations needs qdd"
            np.multiply(qdd, self._inv_a, out=out[2 * n : 3 * n])
        return out

    def goal(self, goal: ArrayLike, out: FloatArray) -> FloatArray:
        """Write the goal part (``out[state_dim:]``) of a goal-conditioned observation.

        The goal [rad] (nq,) normalised like the positions. Returns ``out``.
        """
        self.positions(goal, out=out[self.state_dim :])
        return out

    def empty(self) -> FloatArray:
        """A float64 work buffer for one observation, shape (size,)."""
        return np.zeros(self.size)

    # ------------------------------------------------------------------ actions
    def command(self, action: ArrayLike, out: FloatArray | None = None) -> FloatArray:
        """Action in [-1, 1]^nq -> joint velocity command [rad/s].

        ``action * v_max``; the simulator clips it to the limits, which is clipping the action
        to [-1, 1].
        """
        return np.multiply(action, self.v_max, out=out)
