"""The plant classes: velocity, acceleration (with its numpy path) and jerk.

See :mod:`reftraj.plants` for the model each enforces and the proofs.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from reftraj import _jit
from reftraj.plants._common import LIMIT_MARGIN, BoolArray, FloatArray
from reftraj.plants.kernels import _acceleration_kernel, _jerk_kernel, _python

if TYPE_CHECKING:
    from reftraj.limits import Limits

__all__ = ["AccelerationPlant", "JerkPlant", "VelocityPlant"]


# ------------------------------------------------------------------------------ velocity


class VelocityPlant:
    """The paper's plant: the command, clipped to the velocity limits, is applied exactly.

    Skips the position-limit checks for as many steps as no joint can reach a limit at full
    speed (recomputed whenever the count runs out).
    """

    name = "velocity"

    def __init__(self, limits: Limits, dt: float) -> None:
        self.dt = float(dt)
        self._inv_dt = 1.0 / self.dt
        self._lower = limits.lower
        self._upper = limits.upper
        self._vmax = limits.velocity
        self._vmin = -limits.velocity
        self._inv_vdt = 1.0 / (limits.velocity * self.dt)  # steps per rad at full speed
        self._tmp = np.zeros(limits.n, dtype=bool)
        self._safe_steps = 0

    def reset(self, qdd: FloatArray) -> None:
        """Start again from a state whose last acceleration is ``qdd`` (see :class:`Plant`)."""
        self._safe_steps = 0

    def stop(self) -> None:
        """The simulator stopped the robot dead: restart at rest (see :class:`Plant`)."""
        self._safe_steps = 0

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
        """One step (see :meth:`Plant.advance`)."""
        np.minimum(cmd, self._vmax, out=qd_out)
        np.maximum(qd_out, self._vmin, out=qd_out)
        # clipped: entries changed by the clip; NaN != NaN and inf gets clipped, so a
        # non-finite command always shows up here and is checked only then
        np.not_equal(cmd, qd_out, out=clipped)
        if np.count_nonzero(clipped) and not np.isfinite(cmd).all():
            return -1
        np.multiply(qd_out, self.dt, out=q_out)  # q_next = clamp(q + qd * dt)
        q_out += q
        if self._safe_steps > 0:
            # every joint was farther from its limits than this many steps at full speed can
            # go, so no limit can be reached yet (limit is all False since the last check)
            self._safe_steps -= 1
            hit = False
        else:
            tmp = self._tmp
            np.less(q_out, self._lower, out=limit)
            np.greater(q_out, self._upper, out=tmp)
            hit = bool(np.count_nonzero(limit) or np.count_nonzero(tmp))
            if hit:
                np.logical_or(limit, tmp, out=limit)
                np.minimum(q_out, self._upper, out=q_out)
                np.maximum(q_out, self._lower, out=q_out)
                np.subtract(q_out, q, out=qd_out)
                qd_out *= self._inv_dt
                clipped |= limit
            else:
                self._safe_steps = self._steps_to_limit(q_out)
        np.subtract(qd_out, qd, out=qdd_out)
        qdd_out *= self._inv_dt
        return 1 if hit else 0

    def _steps_to_limit(self, q: FloatArray) -> int:
        """Steps that certainly cannot reach a position limit from ``q``.

        Each joint moves at most v_max * dt per step; one step less for rounding; 0 means
        check every step.
        """
        margin = np.minimum(q - self._lower, self._upper - q) * self._inv_vdt
        return max(int(margin.min()) - 1, 0)


# -------------------------------------------------------------------------- acceleration


class AccelerationPlant:
    """Velocity follows the command within ``+-a_max dt`` per step.

    Braked near the position limits (see the module docstring for the cap and its proof).

    Uses the compiled kernel where numba is enabled at construction, numpy otherwise.
    """

    name = "acceleration"

    def __init__(self, limits: Limits, dt: float) -> None:
        self.dt = dt = float(dt)
        a = limits.acceleration
        # rows: lower, upper, lower + margin, upper - margin, v_max, a_max, a_max dt, 2 / a_max,
        # -v_max
        self._c = np.ascontiguousarray(
            np.vstack(
                [
                    limits.lower,
                    limits.upper,
                    limits.lower + LIMIT_MARGIN,
                    limits.upper - LIMIT_MARGIN,
                    limits.velocity,
                    a,
                    a * dt,
                    2.0 / a,
                    -limits.velocity,
                ]
            )
        )
        self._c.setflags(write=False)
        n = limits.n
        self._w = np.zeros((5, n))  # numpy path scratch
        self._wb = np.zeros(n, dtype=bool)
        self._jit = _jit.enabled()
        # numpy path: the braking caps bind only within v_max dt + v_max^2 / (2 a_max) of a
        # limit; while every joint is farther, the caps and the clamp are skipped (same values)
        self._zone = limits.velocity * dt + limits.velocity**2 / (2.0 * a) + LIMIT_MARGIN
        self._inv_vdt = 1.0 / (limits.velocity * dt)
        self._safe_steps = 0

    def reset(self, qdd: FloatArray) -> None:
        """Start again from a state whose last acceleration is ``qdd`` (see :class:`Plant`)."""
        self._safe_steps = 0

    def stop(self) -> None:
        """The simulator stopped the robot dead: restart at rest (see :class:`Plant`)."""
        self._safe_steps = 0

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
        """One step (see :meth:`Plant.advance`)."""
        if self._jit:
            return int(
                _acceleration_kernel(
                    q, qd, cmd, q_out, qd_out, qdd_out, clipped, limit, self._c, self.dt
                )
            )
        return self._advance_numpy(q, qd, cmd, q_out, qd_out, qdd_out, clipped, limit)

    def _advance_numpy(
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
        """The kernel's arithmetic with numpy, in the same order (same values)."""
        lower_x, upper_x, lower, upper, vmax, _amax, adt, two_over_a, vmin = self._c
        dt = self.dt
        hi, lo, cap, t, d = self._w
        if self._safe_steps > 0:
            # no joint can be within braking distance of a limit yet: the window alone
            self._safe_steps -= 1
            np.add(qd, adt, out=hi)
            np.minimum(hi, vmax, out=hi)
            np.subtract(qd, adt, out=lo)
            np.maximum(lo, vmin, out=lo)
            np.minimum(cmd, hi, out=qd_out)
            np.maximum(qd_out, lo, out=qd_out)
            np.not_equal(cmd, qd_out, out=clipped)
            if np.count_nonzero(clipped) and not np.isfinite(cmd).all():
                self._safe_steps += 1
                return -1
            np.multiply(qd_out, dt, out=q_out)
            q_out += q
            np.subtract(qd_out, qd, out=qdd_out)
            qdd_out /= dt
            return 0  # limit is all False since the last full step
        dt2 = dt * dt
        # window: hi = min(qd + a dt, v_max, max(cap_up, qd - a dt)), lo mirrored; the caps
        # never override the acceleration window, so lo <= hi always
        np.subtract(qd, adt, out=t)
        # upper cap: the root of v dt + v^2 / (2a) = d, d = max(upper - q, 0), written
        # 2 d / (dt + sqrt(dt^2 + 2 d / a)) (no cancellation when d is small)
        np.subtract(upper, q, out=d)
        np.maximum(d, 0.0, out=d)
        np.multiply(d, two_over_a, out=cap)
        cap += dt2
        np.sqrt(cap, out=cap)
        cap += dt
        np.divide(d, cap, out=cap)
        cap *= 2.0
        np.maximum(cap, t, out=cap)
        np.add(qd, adt, out=hi)
        np.minimum(hi, vmax, out=hi)
        np.minimum(hi, cap, out=hi)
        # lower cap (-cap_low), combined with qd + a dt
        np.subtract(q, lower, out=d)
        np.maximum(d, 0.0, out=d)
        np.multiply(d, two_over_a, out=lo)
        lo += dt2
        np.sqrt(lo, out=lo)
        lo += dt
        np.divide(d, lo, out=lo)
        lo *= -2.0
        np.add(qd, adt, out=cap)  # reuse: qd + a dt
        np.minimum(lo, cap, out=lo)
        np.maximum(lo, t, out=lo)
        np.maximum(lo, vmin, out=lo)
        # qd_next = clip(cmd, lo, hi)
        np.minimum(cmd, hi, out=qd_out)
        np.maximum(qd_out, lo, out=qd_out)
        np.not_equal(cmd, qd_out, out=clipped)
        if np.count_nonzero(clipped) and not np.isfinite(cmd).all():
            return -1
        np.multiply(qd_out, dt, out=q_out)
        q_out += q
        tmp = self._wb
        np.less(q_out, lower_x, out=limit)
        np.greater(q_out, upper_x, out=tmp)
        hit = bool(np.count_nonzero(limit) or np.count_nonzero(tmp))
        if hit:
            np.logical_or(limit, tmp, out=limit)
            np.minimum(q_out, upper_x, out=q_out)
            np.maximum(q_out, lower_x, out=q_out)
            np.subtract(q_out, q, out=qd_out, where=limit)  # the clamped joints only
            np.divide(qd_out, dt, out=qd_out, where=limit)
            clipped |= limit
        else:
            self._safe_steps = self._steps_to_zone(q_out)
        np.subtract(qd_out, qd, out=qdd_out)
        qdd_out /= dt
        return 1 if hit else 0

    def _steps_to_zone(self, q: FloatArray) -> int:
        """Steps from ``q`` during which no joint can come within braking distance of a limit.

        Each joint moves at most v_max dt per step; one step less for rounding.
        """
        margin = (np.minimum(q - self._c[0], self._c[1] - q) - self._zone) * self._inv_vdt
        return max(int(margin.min()) - 1, 0)


# ---------------------------------------------------------------------------------- jerk


class JerkPlant:
    """Jerk-limited servo with exact tracking of feasible commands (see the module docstring).

    State beyond (q, qd): each joint's last acceleration and last command. Uses the compiled
    kernel where numba is enabled at construction, else the same code in plain Python (slow).
    """

    name = "jerk"

    def __init__(self, limits: Limits, dt: float) -> None:
        self.dt = dt = float(dt)
        # rows: lower, upper, lower + margin, upper - margin, v_max, a_max, j_max dt
        self._c = np.ascontiguousarray(
            np.vstack(
                [
                    limits.lower,
                    limits.upper,
                    limits.lower + LIMIT_MARGIN,
                    limits.upper - LIMIT_MARGIN,
                    limits.velocity,
                    limits.acceleration,
                    limits.jerk * dt,
                ]
            )
        )
        self._c.setflags(write=False)
        # rows: last acceleration [rad/s^2], last command [rad/s] (NaN: none yet)
        self._state = np.zeros((2, limits.n))
        self._state[1] = np.nan
        self._kernel: Callable[..., int] = _jerk_kernel if _jit.enabled() else _python(_jerk_kernel)

    @property
    def acceleration(self) -> FloatArray:
        """The acceleration the next step's jerk window is centred on [rad/s^2].

        Shape (nq,) (a copy).
        """
        return self._state[0].copy()

    def reset(self, qdd: FloatArray) -> None:
        """Start again from a state whose last acceleration is ``qdd`` (see :class:`Plant`)."""
        self._state[0] = qdd
        self._state[1] = np.nan

    def stop(self) -> None:
        """The simulator stopped the robot dead: restart at rest (see :class:`Plant`)."""
        self.reset(np.zeros(self._state.shape[1]))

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
        """One step (see :meth:`Plant.advance`)."""
        return int(
            self._kernel(
                q, qd, cmd, q_out, qd_out, qdd_out, clipped, limit, self._state, self._c, self.dt
            )
        )
