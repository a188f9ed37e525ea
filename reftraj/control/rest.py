"""Ruckig to rest: from any state, a time-optimal motion to the exact goal at rest, in limits.

A controller (a trained policy, the PID tracker, anything implementing
:class:`~reftraj.control.controller.Controller`) drives the robot towards the goal; at a switch
step a *finisher* takes over: a time-optimal Ruckig motion from the current state to the exact
goal at rest, checked for collision along the whole motion and played as velocity commands.

Discrete model (the one the simulator's plants and the verifier use): sample k has ``q[k]``;
``qd[k] = (q[k] - q[k-1]) / dt`` is the velocity held during step k; ``qdd[k] = (qd[k] -
qd[k-1]) / dt``; ``jerk[k] = (qdd[k] - qdd[k-1]) / dt``.

The hand-over. At the switch the robot is at ``q`` having held ``v_h = qd[0]`` during the last
step, whose discrete acceleration and jerk were ``a_h = qdd[0]`` and ``j_h = jerk[0]``. Ruckig
starts from

    q(0) = q,   v(0) = v_h + a_h dt / 2 + j_h dt^2 / 3,   a(0) = a_h + j_h dt

(clipped into the velocity and acceleration limits): the state at the last sample of the
constant-jerk motion whose samples have exactly these differences (for a cubic ``q(t)``,
``qd[0] = v - a dt / 2 + j dt^2 / 6``, ``qdd[0] = a - j dt``, ``jerk[0] = j``). A sampled
jerk-limited motion is thus continued by Ruckig where it would have gone, and its samples
``q(k dt)`` continue the discrete history smoothly. With Ruckig within ``|v| <= v_max``,
``|a| <= a_max``, ``|j| <= j_max``:

* every later finite difference is a weighted mean of the continuous quantity (``qd[k]`` of v
  over one step, ``qdd[k]`` of a over two steps, ``jerk[k]`` of j over three), so it lies within
  the same limit;
* without a jerk limit the history's jerk is not used (``j_h = 0``: an acceleration plant's
  discrete acceleration jumps between its limits): then ``qdd[1] = a_h / 2 + W[a] / 2`` with
  ``W`` a weighted mean of ``a`` over the first step, so ``|qdd[1]| <= a_max`` whenever
  ``|a_h| <= a_max``; with ``j_h = 0`` also ``|jerk[1]| <= j_max / 6`` and ``|jerk[2]| <=
  5 j_max / 6`` (integrals of j against positive kernels of mass dt / 6 and 5 dt / 6).

A clipped ``v(0)`` (the history at full speed and still accelerating) or a history whose jerk
changed over its last steps can break these bounds;
:func:`ruckig_to_rest` therefore checks every finite difference across the junction and raises
:class:`~reftraj.errors.PlanningError` when one breaks a limit. Ruckig ignores position limits:
the samples are checked too.

Plants that limit acceleration but not jerk get a jerk high enough not to bind
(``jerk_limited=False``: ``j = a_max / (jerk_ramp * dt)``, the acceleration ramps to its limit in
``jerk_ramp`` of a period); the jerk differences are then neither limited nor checked.

At the end, the goal is reached at ``T = n dt`` (Ruckig's duration, a multiple of dt with
``DurationDiscretization.Discrete``), exactly (the last sample is set to the goal), and one
more sample holds it, so the velocity held during the last step is 0: the robot is at rest
(what :func:`reftraj.rollout.rollout` calls ``rest_step``).

:class:`~reftraj.control.handover.Handover` plays such a motion after an inner controller;
:func:`~reftraj.control.finisher.finish` chooses the switch step.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
import ruckig
from numpy.typing import ArrayLike, NDArray

from reftraj.errors import ConfigError, PlanningError
from reftraj.limits import as_vector
from reftraj.sim import DEFAULT_DT
from reftraj.timing.trajectory import Trajectory

if TYPE_CHECKING:
    from reftraj.limits import Limits


FloatArray = NDArray[np.float64]

#: Without a jerk limit, the acceleration may ramp from 0 to its limit in this fraction of a
#: control period (``j = a_max / (DEFAULT_JERK_RAMP * dt)``): high enough not to bind.
DEFAULT_JERK_RAMP = 0.1
_TOL = 1e-6  # relative tolerance on the derivative limits
_POS_TOL = 1e-9  # [rad] on the position limits
#: Ruckig plans within the limits shrunk by this relative margin, so that the finite
#: differences of its samples lie strictly inside them (a plant's exactness window, a verifier
#: without tolerance) despite rounding.
_PLAN_MARGIN = 1e-6
_OK = (ruckig.Result.Working, ruckig.Result.Finished)
#: Jerk-limited hand-over: the history's last jerk is extrapolated with these factors (1: the
#: constant-jerk continuation; smaller: the jerk may have changed within the last steps); the
#: fastest motion that keeps every limit is kept.
_JERK_HYPOTHESES = (1.0, 0.5, 0.0)


def check_scale(value: float, name: str) -> float:
    """``value`` as a float in (0, 1] (a limit scale), else ConfigError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not 0.0 < value <= 1.0:
        raise ConfigError(f"{name} must be in (0, 1], got {value!r}", input=name, value=value)
    return float(value)


def check_rest_options(dt: Any, jerk_limited: Any, jerk_ramp: Any) -> tuple[float, bool, float]:
    """Validated (dt [s] > 0, jerk_limited, jerk_ramp [periods] > 0), else ConfigError."""
    if isinstance(dt, bool) or not (isinstance(dt, int | float) and math.isfinite(dt) and dt > 0):
        raise ConfigError(f"dt must be > 0 [s], got {dt!r}", input="dt", value=dt)
    if not isinstance(jerk_limited, bool | np.bool_):
        raise ConfigError(
            f"jerk_limited must be a bool, got {jerk_limited!r}",
            input="jerk_limited",
            value=jerk_limited,
        )
    if isinstance(jerk_ramp, bool) or not (
        isinstance(jerk_ramp, int | float) and math.isfinite(jerk_ramp) and jerk_ramp > 0
    ):
        raise ConfigError(
            f"jerk_ramp must be > 0 [periods], got {jerk_ramp!r}",
            input="jerk_ramp",
            value=jerk_ramp,
        )
    return float(dt), bool(jerk_limited), float(jerk_ramp)


class RestPlanner:
    """Reusable Ruckig calculator of rest-to-goal motions for one set of limits.

    Args:
        limits: the robot's limits (judged as given; Ruckig plans within the scaled ones).
        dt: control period [s], > 0.
        jerk_limited: plan and check within ``limits.jerk``; False: a jerk that does not bind
            (see ``jerk_ramp``) and no jerk check.
        velocity_scale: fraction of the velocity limits Ruckig plans with, in (0, 1].
        acceleration_scale: fraction of the acceleration limits Ruckig plans with, in (0, 1].
        jerk_ramp: without a jerk limit, the acceleration ramps to its limit in this fraction of
            a period, > 0.

    Raises:
        ConfigError: a value out of range.
    """

    def __init__(
        self,
        limits: Limits,
        dt: float = DEFAULT_DT,
        *,
        jerk_limited: bool = True,
        velocity_scale: float = 1.0,
        acceleration_scale: float = 1.0,
        jerk_ramp: float = DEFAULT_JERK_RAMP,
    ) -> None:
        dt, jerk_limited, jerk_ramp = check_rest_options(dt, jerk_limited, jerk_ramp)
        self.limits = limits
        self.dt = dt
        self.jerk_limited = jerk_limited
        self.velocity_scale = check_scale(velocity_scale, "velocity_scale")
        self.acceleration_scale = check_scale(acceleration_scale, "acceleration_scale")
        self.jerk_ramp = jerk_ramp
        n = limits.n
        shrink = 1.0 - _PLAN_MARGIN
        self._v = limits.velocity * (self.velocity_scale * shrink)
        self._a = limits.acceleration * (self.acceleration_scale * shrink)
        self._j = (
            limits.jerk * shrink if self.jerk_limited else self._a / (self.jerk_ramp * self.dt)
        )
        self._otg = ruckig.Ruckig(n, self.dt)
        self._inp = ruckig.InputParameter(n)
        self._traj = ruckig.Trajectory(n)
        inp = self._inp
        inp.synchronization = ruckig.Synchronization.Time
        inp.duration_discretization = ruckig.DurationDiscretization.Discrete
        inp.max_velocity = self._v.tolist()
        inp.max_acceleration = self._a.tolist()
        inp.max_jerk = self._j.tolist()
        inp.target_velocity = [0.0] * n
        inp.target_acceleration = [0.0] * n

    def _state(
        self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike, goal: ArrayLike, jerk: ArrayLike | None
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        n = self.limits.n
        qa = as_vector(q, n, "q")
        qda = as_vector(qd, n, "qd")
        qdda = as_vector(qdd, n, "qdd")
        ga = as_vector(goal, n, "goal")
        ja = np.zeros(n) if jerk is None else as_vector(jerk, n, "jerk")
        for name, x in (("q", qa), ("goal", ga)):
            bad = self.limits.violations(x, tol=_POS_TOL)
            if bad:
                raise ConfigError(
                    f"{name} is outside the position limits: {'; '.join(bad)}", input=name
                )
        msg = self.limits.excess("velocity", qda, "qd", rtol=_TOL)
        if msg is not None:
            raise ConfigError(msg, input="qd", value=qda.tolist())
        return qa, qda, qdda, ga, ja

    def initial_state(
        self, qd: FloatArray, qdd: FloatArray, jerk: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """Ruckig's initial velocity and acceleration for the last step's history.

        Both [rad/s] and [rad/s^2], shape (nq,), from the discrete history (qd, qdd, jerk) of the
        last step (see the module docstring): the jerk is used only when jerk-limited; both are
        clipped into the planning limits, and the acceleration so that the velocity it still adds
        before it can be ramped to zero, ``a^2 / (2 j)``, stays within the velocity limit.
        """
        dt = self.dt
        j = jerk if self.jerk_limited else np.zeros_like(jerk)
        v0 = np.clip(qd + 0.5 * dt * qdd + j * (dt * dt / 3.0), -self._v, self._v)
        a0 = np.clip(qdd + j * dt, -self._a, self._a)
        room = np.sqrt(2.0 * self._j * np.maximum(self._v - np.sign(a0) * v0, 0.0))
        return v0, np.clip(a0, -room, room)

    def _calculate(
        self, q: FloatArray, qd: FloatArray, qdd: FloatArray, goal: FloatArray, jerk: FloatArray
    ) -> str:
        """Run Ruckig from the hand-over state; returns '' on success, else the reason."""
        v0, a0 = self.initial_state(qd, qdd, jerk)
        inp = self._inp
        inp.current_position = q.tolist()
        inp.current_velocity = v0.tolist()
        inp.current_acceleration = a0.tolist()
        inp.target_position = goal.tolist()
        try:
            result = self._otg.calculate(inp, self._traj)
        except (ruckig.RuckigError, ValueError) as exc:  # ValueError: a code the enum lacks
            return f"Ruckig failed ({type(exc).__name__}: {str(exc).strip().splitlines()[0]})"
        if result not in _OK:
            return f"Ruckig failed ({result.name})"
        return ""

    def _solutions(
        self, q: FloatArray, qd: FloatArray, qdd: FloatArray, goal: FloatArray, jerk: FloatArray
    ) -> tuple[list[tuple[float, float]], str]:
        """(duration, jerk factor) of every initial-state hypothesis Ruckig solves.

        Shortest first, and the reason of the last failure.
        """
        out, why = [], ""
        for c in _JERK_HYPOTHESES if self.jerk_limited else (0.0,):
            why_c = self._calculate(q, qd, qdd, goal, c * jerk)
            if why_c:
                why = why_c
            else:
                out.append((float(self._traj.duration), c))
        out.sort()
        return out, why

    def duration(
        self,
        q: ArrayLike,
        qd: ArrayLike,
        qdd: ArrayLike,
        goal: ArrayLike,
        jerk: ArrayLike | None = None,
    ) -> float | None:
        """Ruckig's shortest duration [s] from the hand-over state to the goal at rest, or None.

        A multiple of dt, the shortest over the initial-state hypotheses; None when Ruckig finds
        no motion. Arguments as in :func:`ruckig_to_rest`. No limit checks, so :meth:`plan` may
        return a longer motion (never a shorter one).
        """
        sols, _ = self._solutions(*self._state(q, qd, qdd, goal, jerk))
        return sols[0][0] if sols else None

    def plan(
        self,
        q: ArrayLike,
        qd: ArrayLike,
        qdd: ArrayLike,
        goal: ArrayLike,
        jerk: ArrayLike | None = None,
    ) -> Trajectory:
        """The motion to rest at ``goal``; see :func:`ruckig_to_rest`."""
        qa, qda, qdda, ga, ja = state = self._state(q, qd, qdd, goal, jerk)
        sols, why = self._solutions(*state)
        if not sols:
            raise PlanningError(
                f"{why} from q={np.round(qa, 6).tolist()} qd={np.round(qda, 6).tolist()} to "
                f"goal={np.round(ga, 6).tolist()}",
                input="q",
                value=why,
            )
        error: PlanningError | None = None
        for _, c in sols:
            self._calculate(qa, qda, qdda, ga, c * ja)
            n_steps = round(self._traj.duration / self.dt)
            at = self._traj.at_time
            pos = np.empty((n_steps + 2, len(qa)))
            pos[0] = qa
            for k in range(1, n_steps):
                pos[k] = at(k * self.dt)[0]
            pos[n_steps:] = ga  # the goal exactly, held one more step (at rest)
            try:
                return self._checked(pos, qda, qdda, ja)
            except PlanningError as exc:
                error = error or exc
        assert error is not None
        raise error

    def _checked(
        self, pos: FloatArray, qd0: FloatArray, qdd0: FloatArray, jerk0: FloatArray
    ) -> Trajectory:
        """Finite differences continuing the history (qd0, qdd0, jerk0), checked against the limits.

        The history is the state at sample 0; the limits are checked from sample 1 on, and the
        first violation is a PlanningError naming it.
        """
        dt, lim = self.dt, self.limits
        qd = np.empty_like(pos)
        qd[0] = qd0
        qd[1:] = np.diff(pos, axis=0) / dt
        qdd = np.empty_like(pos)
        qdd[0] = qdd0
        qdd[1:] = np.diff(qd, axis=0) / dt
        jerk = np.empty_like(pos)
        jerk[0] = jerk0
        jerk[1:] = np.diff(qdd, axis=0) / dt
        checks: list[tuple[str, FloatArray, FloatArray, str]] = [
            ("velocity", qd, lim.velocity, "rad/s"),
            ("acceleration", qdd, lim.acceleration, "rad/s^2"),
        ]
        if self.jerk_limited:
            checks.append(("jerk", jerk, lim.jerk, "rad/s^3"))
        for kind, x, bound, unit in checks:
            mask = np.abs(x[1:]) > bound * (1 + _TOL)
            if mask.any():
                k, j = (int(v) for v in np.argwhere(mask)[0])
                raise PlanningError(
                    f"the motion to rest breaks the {kind} limit of joint {lim.names[j]!r} at "
                    f"sample {k + 1} (t = {(k + 1) * dt:.4f} s after the hand-over): "
                    f"{x[k + 1, j]:.6g} {unit}, limit {bound[j]:.6g}",
                    input="qd",
                    value=kind,
                )
        out = (pos < lim.lower - _POS_TOL) | (pos > lim.upper + _POS_TOL)
        if out.any():
            k, j = (int(v) for v in np.argwhere(out)[0])
            raise PlanningError(
                f"the motion to rest leaves the position limits of joint {lim.names[j]!r} at "
                f"sample {k} (t = {k * dt:.4f} s after the hand-over): {pos[k, j]:.6g} rad, "
                f"limits [{lim.lower[j]:.6g}, {lim.upper[j]:.6g}]",
                input="goal",
                value="position",
            )
        return Trajectory(pos, qd, qdd, jerk, dt)


def ruckig_to_rest(
    q: ArrayLike,
    qd: ArrayLike,
    qdd: ArrayLike,
    goal: ArrayLike,
    limits: Limits,
    dt: float = DEFAULT_DT,
    *,
    jerk_limited: bool = True,
    velocity_scale: float = 1.0,
    acceleration_scale: float = 1.0,
    jerk_ramp: float = DEFAULT_JERK_RAMP,
    jerk: ArrayLike | None = None,
) -> Trajectory:
    """Time-optimal motion from a moving state to ``goal`` at rest, sampled every ``dt``.

    Args:
        q: current positions [rad], shape (nq,), within the position limits.
        qd: velocity held during the last step, ``(q - q_prev) / dt`` [rad/s], shape (nq,),
            within the velocity limits.
        qdd: discrete acceleration of the last step [rad/s^2], shape (nq,).
        goal: target positions [rad], shape (nq,), within the position limits.
        limits: the robot's limits; every finite difference is checked against them.
        dt: control period [s].
        jerk_limited: plan within and check ``limits.jerk`` (a jerk-limited plant); False gives
            Ruckig a jerk that does not bind (``acceleration / (jerk_ramp * dt)``).
        velocity_scale: fraction of the velocity limits Ruckig plans with.
        acceleration_scale: fraction of the acceleration limits Ruckig plans with.
        jerk_ramp: see :class:`RestPlanner`.
        jerk: discrete jerk of the last step [rad/s^3], shape (nq,); used (where jerk-limited)
            to extrapolate the history's acceleration into Ruckig's initial state. None: 0.

    Returns:
        ``M = n + 2`` samples: sample 0 is the given state (``qd[0] = qd``, ``qdd[0] = qdd``,
        ``jerk[0] = jerk``), samples ``n`` and ``n + 1``
        are exactly ``goal`` (reached at ``T = n dt``, then at rest); ``qd``, ``qdd``, ``jerk``
        are the backward differences of the positions from sample 1 on, all within the limits
        (jerk where ``jerk_limited``), the junction with the given history included.

    Raises:
        ConfigError: bad shapes or values, ``q`` or ``goal`` outside the position limits, ``qd``
            beyond the velocity limits.
        PlanningError: Ruckig finds no motion, or a sample breaks a limit (a position limit, or
            a finite difference across the junction); the message names joint and sample.
    """
    planner = RestPlanner(
        limits,
        dt,
        jerk_limited=jerk_limited,
        velocity_scale=velocity_scale,
        acceleration_scale=acceleration_scale,
        jerk_ramp=jerk_ramp,
    )
    return planner.plan(q, qd, qdd, goal, jerk)


# ------------------------------------------------------------------------------ hand-over
