"""The plants' compiled kernels (numba, :mod:`reftraj._jit`).

The acceleration kernel has a numpy twin in :class:`~reftraj.plants.classes.AccelerationPlant`
(the same values); the jerk kernel runs uncompiled (:func:`_python`) where numba is disabled.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from reftraj import _jit
from reftraj.plants._common import (
    _BISECT,
    _REL_TOL,
    _WINDOW_TOL,
    BoolArray,
    FloatArray,
)

__all__: list[str] = []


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


def _python(fn: Callable[..., int]) -> Callable[..., int]:
    """The plain-Python function behind a numba dispatcher (``fn`` itself without numba)."""
    py: Callable[..., int] = getattr(fn, "py_func", fn)
    return py


@_jit.njit
def _ramp(a: float, jd: float, dt: float) -> float:
    """Velocity gained after this step while an acceleration ``a`` ramps down to zero.

    The ramp runs at the jerk limit: dt * sum_{k >= 1} max(a - k j dt, 0); 0 for a <= 0.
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

    By bisection: the predicate ``mode`` is monotone and holds on the ``near`` side; the result
    is ``far`` when it holds there, ``near`` when it holds nowhere. With ``near`` the lower end
    this is the largest acceptable value of a decreasing predicate, with ``near`` the upper end
    the smallest of an increasing one.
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
