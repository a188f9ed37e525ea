"""The simulator's plants: how a joint-velocity command becomes the next joint state.

:class:`~reftraj.sim.KinematicSim` holds one plant. Every plant shares one discrete model (the
independent verifier checks exactly this one): sample k has the positions ``q[k]``;
``qd[k] = (q[k] - q[k-1]) / dt`` is the velocity held during step k,
``qdd[k] = (qd[k] - qd[k-1]) / dt`` the step's acceleration and
``jerk[k] = (qdd[k] - qdd[k-1]) / dt`` its jerk. A plant picks ``qd[k]`` from the command and
the state, integrates ``q[k] = q[k-1] + qd[k] dt`` and clamps ``q[k]`` into the position limits
(reported as a limit hit; the realised velocity is then ``(q[k] - q[k-1]) / dt``).

``velocity`` (the paper's plant)
    The command, clipped to the velocity limits, is applied exactly.

``acceleration`` (the default)
    Each joint's velocity moves toward the command by at most ``a_max dt`` per step, within
    ``+-v_max``, and is braked near the position limits: ``qd[k]`` is capped so that
    ``q[k] + qd[k] dt + qd[k]^2 / (2 a_max)`` stays inside the limit (the stopping distance from
    ``v`` with velocity decrements ``a_max dt`` per step is at most ``v^2 / (2 a_max)``). The cap
    never leaves the acceleration window empty: from a capped ``v``, ``v - a_max dt`` satisfies
    the next step's cap with ``a_max dt^2 / 2`` to spare (expand
    ``q + v dt + (v - a dt) dt + (v - a dt)^2 / (2a) = q + v dt + v^2/(2a) - a dt^2/2``). So from
    every state the plant reaches, each joint can stop inside its limits with
    ``|qdd| <= a_max``, and it never hits a limit. A state that cannot stop in time (one given to
    ``reset``) gets the strongest braking the window allows, and the joint is clamped at the
    limit (a limit hit) if it still gets there.

``jerk``
    A jerk-limited servo with exact tracking of feasible commands. Per joint, with the last
    acceleration ``a``, the next one must lie in the window
    ``[max(a - j dt, -a_max), min(a + j dt, a_max)]`` and keep two hard conditions, checked by
    simulating the discrete ramp from the new state:

    * velocity: ramping the acceleration to zero at the jerk limit keeps ``|qd| <= v_max``;
    * position: braking to rest keeps the joint inside its position limits. The braking ramp
      takes, each step, the strongest deceleration in the jerk window (down to ``-a_max``) that
      still lets the acceleration return to zero as the velocity reaches zero (closed form in
      ``_rest_floor``), so the joint comes to rest at the limit instead of bouncing off it
      (and the same upwards for the lower limit).

    Both hold again after the ramp's first step whenever they held before (the ramp from the
    next state is the rest of the same ramp), so the plant stays feasible step after step. The
    command asks for ``a_cmd = (cmd - qd) / dt``. If ``a_cmd`` lies in the window (to a rounding
    slack of 1e-9 j dt) and keeps the hard conditions, the command is applied exactly
    (``qd[k] = cmd``), so a trajectory planned within the limits and played as velocity
    commands is tracked exactly - unless the command equals the previous step's (a held
    set-point) and applying it would make the velocity overshoot it afterwards. Otherwise the
    plant takes the acceleration closest to ``a_cmd`` among those that keep the hard conditions
    (bounds found by bisection on the acceleration, the conditions being monotone in it) and,
    among those, that still let the velocity reach the command without overshooting it
    (ramping the acceleration to zero at the jerk limit does not carry the velocity past the
    command), as far as the hard conditions allow. A state that breaks the hard conditions (a
    reset one) gets the strongest correction the window allows and is clamped at a position
    limit if it still gets there.

Hot path: the acceleration plant runs as one compiled kernel (numba, :mod:`reftraj._jit`) with
a numpy fallback giving the same values; the jerk plant's kernel has a pure-Python fallback
(the same code uncompiled, slow: install numba for it). No plant allocates per step (the
numpy paths but for a small margin computation every few steps).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Protocol

import numpy as np
from numpy.typing import NDArray

from reftraj import _jit
from reftraj.errors import ConfigError

if TYPE_CHECKING:
    from reftraj.limits import Limits

__all__ = [
    "DEFAULT_PLANT",
    "PLANTS",
    "AccelerationPlant",
    "JerkPlant",
    "Plant",
    "VelocityPlant",
    "make_plant",
]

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


def make_plant(name: str, limits: Limits, dt: float) -> Plant:
    """The plant called ``name`` for a robot with these limits and control period [s].

    Raises:
        ConfigError: ``name`` is not one of :data:`PLANTS`.
    """
    factory = _REGISTRY.get(name) if isinstance(name, str) else None
    if factory is None:
        raise ConfigError(
            f"plant must be one of {', '.join(repr(p) for p in PLANTS)}, got {name!r}",
            input="plant",
            value=name,
        )
    return factory(limits, dt)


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

        Steps that certainly cannot reach a position limit from ``q`` (each joint moves at
        most v_max * dt per step), less one for rounding; 0 means check every step.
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

        Steps from ``q`` during which no joint can come within braking distance of a limit
        (each moves at most v_max dt per step), less one for rounding.
        """
        margin = (np.minimum(q - self._c[0], self._c[1] - q) - self._zone) * self._inv_vdt
        return max(int(margin.min()) - 1, 0)


@_jit.njit
def _acceleration_kernel(
    q: FloatArray,
    qd: FloatArray,
    cmd: FloatArray,
    q_out: FloatArray,
    qd_out: FloatArray,
    qdd_out: FloatArray,
    clipped: BoolArray,
    limit: BoolArray,
    c: FloatArray,
    dt: float,
) -> int:
    """Compiled :meth:`AccelerationPlant.advance` (``c``: the plant's constant rows)."""
    n = q.shape[0]
    for i in range(n):
        if not math.isfinite(cmd[i]):
            return -1
    hit = 0
    dt2 = dt * dt
    for i in range(n):
        lower_x = c[0, i]
        upper_x = c[1, i]
        vmax = c[4, i]
        adt = c[6, i]
        two_over_a = c[7, i]
        v0 = qd[i]
        down = v0 - adt
        up = v0 + adt
        d = c[3, i] - q[i]
        if d < 0.0:
            d = 0.0
        cap = d / (math.sqrt(d * two_over_a + dt2) + dt) * 2.0
        if cap < down:
            cap = down
        hi = up
        if hi > vmax:
            hi = vmax
        if hi > cap:
            hi = cap
        d = q[i] - c[2, i]
        if d < 0.0:
            d = 0.0
        cap = d / (math.sqrt(d * two_over_a + dt2) + dt) * -2.0
        if cap > up:
            cap = up
        lo = down
        if lo < cap:
            lo = cap
        if lo < -vmax:
            lo = -vmax
        v = cmd[i]
        if v > hi:
            v = hi
        if v < lo:
            v = lo
        qn = q[i] + v * dt
        lim = False
        if qn < lower_x:
            qn = lower_x
            lim = True
        elif qn > upper_x:
            qn = upper_x
            lim = True
        if lim:
            v = (qn - q[i]) / dt
            hit = 1
        limit[i] = lim
        clipped[i] = lim or v != cmd[i]
        q_out[i] = qn
        qd_out[i] = v
        qdd_out[i] = (v - v0) / dt
    return hit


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


def _python(fn: Callable[..., int]) -> Callable[..., int]:
    """The plain-Python function behind a numba dispatcher (``fn`` itself without numba)."""
    py: Callable[..., int] = getattr(fn, "py_func", fn)
    return py


@_jit.njit
def _ramp(a: float, jd: float, dt: float) -> float:
    """Velocity gained after this step while an acceleration ``a`` ramps down to zero.

    Velocity gained after this step while an acceleration ``a`` > 0 ramps down to zero at
    the jerk limit: dt * sum_{k >= 1} max(a - k j dt, 0) (0 for a <= 0).
    """
    if a <= 0.0:
        return 0.0
    m = math.floor(a / jd)
    return dt * (m * a - jd * m * (m + 1.0) * 0.5)


@_jit.njit
def _rest_floor(v: float, jd: float, dt: float, amax: float) -> float:
    """The strongest deceleration for the next step from a velocity ``v`` >= 0.

    The strongest deceleration (>= -a_max) for the next step from a velocity ``v`` >= 0 that
    still lets the acceleration ramp back to zero at the jerk limit without the velocity going
    below zero: the smallest a with ``v + a dt - ramp(-a) >= 0``. With x = -a,
    h(x) = x dt + ramp(x) = dt ((m + 1) x - j dt m (m + 1) / 2) on x in [m j dt, (m+1) j dt),
    so the root is x = v / ((m + 1) dt) + j dt m / 2 with the largest m for which
    h(m j dt) = dt j dt m (m + 1) / 2 <= v.
    """
    if v <= 0.0:
        return 0.0
    m = math.floor((math.sqrt(1.0 + 8.0 * v / (dt * jd)) - 1.0) * 0.5)
    x = v / ((m + 1.0) * dt) + jd * m * 0.5
    return -x if x < amax else -amax


@_jit.njit
def _upper_ok(
    q: float, v: float, a: float, vmax: float, amax: float, jd: float, dt: float, upper: float
) -> bool:
    """Whether the step with acceleration ``a`` from (q, v) keeps the upper hard conditions.

    Ramping ``a`` to zero keeps v <= v_max, and braking at the jerk limit to rest (each step the
    strongest deceleration in the jerk window, down to -a_max, that still lets the acceleration
    return to zero as the velocity reaches zero: :func:`_rest_floor`) stops the joint at or below
    ``upper``. Decreasing in ``a``.
    """
    v1 = v + a * dt
    peak = v1 + _ramp(a, jd, dt)
    if peak > vmax * (1.0 + _REL_TOL):
        return False
    q1 = q + v1 * dt
    if q1 > upper:
        return False
    if peak <= 0.0:
        return True  # the velocity never turns positive: q never rises
    # the braking lasts at most n steps, at most peak dt each
    n = 2.0 * (abs(a) + amax) / jd + peak / (amax * dt) + 5.0
    if upper - q1 > peak * dt * n:
        return True
    stopped = _REL_TOL * vmax
    qq = q1
    vv = v1
    aa = a
    for _ in range(int(n) + 2):
        an = aa - jd
        if an < -amax:
            an = -amax
        floor = _rest_floor(vv, jd, dt, amax)
        if an < floor:
            an = floor
        if an > aa + jd:
            an = aa + jd
        aa = an
        vv += aa * dt
        if vv <= stopped:
            return True
        qq += vv * dt
        if qq > upper:
            return False
    return False  # pragma: no cover - the bound above is never exceeded


@_jit.njit
def _ok(
    mode: int,
    q: float,
    v: float,
    a: float,
    target: float,
    vmax: float,
    amax: float,
    jd: float,
    dt: float,
    lower: float,
    upper: float,
) -> bool:
    """The plant's predicates on the next acceleration ``a``.

    0 the upper hard conditions (decreasing in a), 1 the lower ones (increasing), 2 no overshoot of
    ``target`` from below (decreasing), 3 no overshoot from above (increasing).
    """
    if mode == 0:
        return _upper_ok(q, v, a, vmax, amax, jd, dt, upper)
    if mode == 1:
        return _upper_ok(-q, -v, -a, vmax, amax, jd, dt, -lower)
    tol = _REL_TOL * vmax
    if mode == 2:
        return v + a * dt + _ramp(a, jd, dt) <= target + tol
    return -v - a * dt + _ramp(-a, jd, dt) <= -target + tol


@_jit.njit
def _extreme_ok(
    mode: int,
    near: float,
    far: float,
    q: float,
    v: float,
    target: float,
    vmax: float,
    amax: float,
    jd: float,
    dt: float,
    lower: float,
    upper: float,
) -> float:
    """The acceleration between ``near`` and ``far`` farthest from ``near`` satisfying ``mode``.

    The acceleration between ``near`` and ``far`` farthest from ``near`` that satisfies the
    predicate ``mode``, which is monotone and holds on the ``near`` side (bisection): ``far``
    when it holds there, ``near`` when it holds nowhere. With ``near`` the lower end this is the
    largest acceptable value of a decreasing predicate, with ``near`` the upper end the smallest
    of an increasing one.
    """
    if _ok(mode, q, v, far, target, vmax, amax, jd, dt, lower, upper):
        return far
    if not _ok(mode, q, v, near, target, vmax, amax, jd, dt, lower, upper):
        return near
    good, bad = near, far
    for _ in range(_BISECT):
        mid = 0.5 * (good + bad)
        if mid == good or mid == bad:  # noqa: SIM109 (numba: plain comparisons)
            break
        if _ok(mode, q, v, mid, target, vmax, amax, jd, dt, lower, upper):
            good = mid
        else:
            bad = mid
    return good


@_jit.njit
def _jerk_kernel(
    q: FloatArray,
    qd: FloatArray,
    cmd: FloatArray,
    q_out: FloatArray,
    qd_out: FloatArray,
    qdd_out: FloatArray,
    clipped: BoolArray,
    limit: BoolArray,
    state: FloatArray,
    c: FloatArray,
    dt: float,
) -> int:
    """:meth:`JerkPlant.advance` as a kernel.

    :meth:`JerkPlant.advance` (``state``: last accelerations and commands, updated;
    ``c``: the plant's constant rows).
    """
    n = q.shape[0]
    for i in range(n):
        if not math.isfinite(cmd[i]):
            return -1
    hit = 0
    for i in range(n):
        lower_x = c[0, i]
        upper_x = c[1, i]
        lower = c[2, i]
        upper = c[3, i]
        vmax = c[4, i]
        amax = c[5, i]
        jd = c[6, i]
        x = q[i]
        v = qd[i]
        a = min(max(state[0, i], -amax), amax)
        lo = max(a - jd, -amax)
        hi = min(a + jd, amax)
        raw = cmd[i]
        target = min(max(raw, -vmax), vmax)
        a_cmd = (target - v) / dt
        slack = _WINDOW_TOL * jd  # rounding of a planned motion's finite differences
        exact = False
        if (
            lo - slack <= a_cmd <= hi + slack
            and _ok(0, x, v, a_cmd, target, vmax, amax, jd, dt, lower, upper)
            and _ok(1, x, v, a_cmd, target, vmax, amax, jd, dt, lower, upper)
        ):
            if raw != state[1, i] or target == v:
                exact = True  # a new command: a sample of a planned motion, tracked exactly
            else:  # a held set-point: only if the velocity will not overshoot it
                mode = 2 if target > v else 3
                exact = _ok(mode, x, v, a_cmd, target, vmax, amax, jd, dt, lower, upper)
        if exact:
            vn = target
        else:
            a_up = _extreme_ok(0, lo, hi, x, v, target, vmax, amax, jd, dt, lower, upper)
            a_dn = _extreme_ok(1, hi, lo, x, v, target, vmax, amax, jd, dt, lower, upper)
            if a_dn > a_up:  # no acceleration keeps both: brake against the motion
                an = a_up if v > 0.0 else a_dn
            else:
                an = min(max(a_cmd, a_dn), a_up)
                if target > v:
                    an = _extreme_ok(2, a_dn, an, x, v, target, vmax, amax, jd, dt, lower, upper)
                elif target < v:
                    an = _extreme_ok(3, a_up, an, x, v, target, vmax, amax, jd, dt, lower, upper)
            vn = min(max(v + an * dt, -vmax), vmax)
        qn = x + vn * dt
        lim = False
        if qn < lower_x:
            qn = lower_x
            lim = True
        elif qn > upper_x:
            qn = upper_x
            lim = True
        if lim:
            vn = (qn - x) / dt
            hit = 1
        limit[i] = lim
        clipped[i] = lim or vn != raw
        q_out[i] = qn
        qd_out[i] = vn
        acc = (vn - v) / dt
        qdd_out[i] = acc
        state[0, i] = acc
        state[1, i] = raw
    return hit


_REGISTRY: dict[str, Callable[[Limits, float], Plant]] = {
    "velocity": VelocityPlant,
    "acceleration": AccelerationPlant,
    "jerk": JerkPlant,
}
