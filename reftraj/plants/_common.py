"""What every plant shares: the names, the margins and tolerances, the :class:`Plant` protocol."""

from __future__ import annotations

from typing import Protocol

import numpy as np
from numpy.typing import NDArray

__all__ = ["DEFAULT_PLANT", "LIMIT_MARGIN", "PLANTS", "BoolArray", "FloatArray", "Plant"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: The plant names, in order of the constraint sets they enforce.
PLANTS = ("velocity", "acceleration", "jerk")
#: The plant used everywhere unless one is named.
DEFAULT_PLANT = "acceleration"

#: Position margin kept from every limit by the braking plants [rad or m]: keeps rounding from
#: ever pushing a braked joint past its limit (far below the a_max dt^2 / 2 the proof spares).
LIMIT_MARGIN = 1e-9
_BISECT = 48  # bisection steps on the acceleration (width 2 j dt / 2^48)
_REL_TOL = 1e-12  # relative slack on the velocity-limit and overshoot tests (rounding)
#: Slack of the jerk plant's exact-tracking test, as a fraction of j_max dt: a planned motion's
#: finite-difference jerk lands on its limit up to rounding (~1e-11 of it), and a command is
#: still applied exactly there (the jerk it implies exceeds j_max by 1e-9 of it at most).
_WINDOW_TOL = 1e-9


class Plant(Protocol):
    """What the simulator needs from a plant.

    Attributes:
        name: one of :data:`PLANTS`.
    """

    name: str

    def reset(self, qdd: FloatArray) -> None:
        """Start again from a state whose last acceleration is ``qdd`` [rad/s^2], shape (nq,)."""

    def stop(self) -> None:
        """The simulator stopped the robot dead (a blocked step): restart at rest."""

    def advance(
        self,
        q: FloatArray,
        qd: FloatArray,
        cmd: FloatArray,
        q_out: FloatArray,
        qd_out: FloatArray,
        qdd_out: FloatArray,
        clipped: BoolArray,
        limit: BoolArray,
    ) -> int:
        """One step from (q [rad], qd [rad/s]) under ``cmd`` [rad/s].

        All of shape (nq,); (q, qd) is the state the previous call produced, or the one given to
        :meth:`reset` (plants may keep state between calls).

        Writes the next positions, velocities and the step's acceleration [rad/s^2] into the
        ``*_out`` buffers, the joints whose command was not applied exactly into ``clipped`` and
        those clamped at a position limit into ``limit``.

        Returns:
            -1 if ``cmd`` has a non-finite entry (the state buffers ``q``, ``qd`` and the plant's
            own state are untouched), 1 if some joint was clamped at a position limit, else 0.
        """
        ...
