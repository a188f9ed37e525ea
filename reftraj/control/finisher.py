"""The finisher: every motion ends exactly at the goal, at rest, within the limits.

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

:func:`finish` chooses the switch step: it rolls the controller out once, computes the Ruckig
duration from every state of the rollout, and keeps the earliest total time ``k dt + T_k`` whose
finisher is collision-free, within the position limits and continues the history within the
limits, and whose inner part up to ``k`` was collision-free.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import ruckig
from numpy.typing import ArrayLike, NDArray

from reftraj._validate import check_nq
from reftraj.control.controller import Controller
from reftraj.errors import ConfigError, PlanningError
from reftraj.limits import as_vector
from reftraj.sim import DEFAULT_DT
from reftraj.timing.trajectory import Trajectory

if TYPE_CHECKING:
    from reftraj.collision import CollisionChecker
    from reftraj.limits import Limits
    from reftraj.rollout import Rollout
    from reftraj.sim import KinematicSim
    from reftraj.tasks.task import Task

__all__ = [
    "DEFAULT_JERK_RAMP",
    "FinishResult",
    "Handover",
    "RestPlanner",
    "SwitchRule",
    "finish",
    "ruckig_to_rest",
]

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

#: A switch rule: ``rule(step, q, qd, task) -> bool`` (True: hand over now). ``step`` counts the
#: controller's act calls since reset (0 = at the start), ``q`` [rad] and ``qd`` [rad/s] are the
#: state given to act.
SwitchRule = Callable[[int, FloatArray, FloatArray, "Task"], bool]


def _scale(value: float, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not 0.0 < value <= 1.0:
        raise ConfigError(f"{name} must be in (0, 1], got {value!r}", input=name, value=value)
    return float(value)


def _check_options(dt: Any, jerk_limited: Any, jerk_ramp: Any) -> tuple[float, bool, float]:
    """Validated (dt, jerk_limited, jerk_ramp)."""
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
        dt, jerk_limited, jerk_ramp = _check_options(dt, jerk_limited, jerk_ramp)
        self.limits = limits
        self.dt = dt
        self.jerk_limited = jerk_limited
        self.velocity_scale = _scale(velocity_scale, "velocity_scale")
        self.acceleration_scale = _scale(acceleration_scale, "acceleration_scale")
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
        """Ruckig's initial velocity [rad/s] and acceleration [rad/s^2], shape (nq,) each, for
        the discrete history (qd, qdd, jerk) of the last step (see the module docstring): the
        jerk is used only when jerk-limited; both are clipped into the planning limits, and
        the acceleration so that the velocity it still adds before it can be ramped to zero,
        ``a^2 / (2 j)``, stays within the velocity limit."""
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
        """(duration, jerk factor) of every initial-state hypothesis Ruckig solves, shortest
        first, and the reason of the last failure."""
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
        """Ruckig's shortest duration [s] (a multiple of dt) from the hand-over state to the
        goal at rest, over the initial-state hypotheses; None when Ruckig finds no motion.
        Arguments as in :func:`ruckig_to_rest`; no limit checks, so :meth:`plan` may return a
        longer motion (never a shorter one)."""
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
        """Finite differences continuing the history (qd0, qdd0, jerk0) at sample 0, checked
        against the limits from sample 1 on (PlanningError naming the first violation)."""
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

_FAILURE_MODES = ("retry", "raise")


def _goal_ball(step: int, q: FloatArray, qd: FloatArray, task: Task) -> bool:
    """Switch rule ``"goal_ball"``: hand over at the first state within the goal radius."""
    d = q - task.goal
    return float(d @ d) <= task.goal_radius**2


class Handover:
    """A controller that hands over to a finisher: ``inner`` until the switch, then a Ruckig
    motion to the goal at rest (see the module docstring), played as velocity commands.

    Before the switch the command is ``inner.act(q, qd)``. At the first step the switch rule
    accepts, the finisher is planned by :class:`RestPlanner` from the current state (the
    velocity, acceleration and jerk of the last step are the backward differences of the positions
    this controller was given, from rest at ``task.start``) and, with ``check_collision``,
    checked with ``task.checker.path_free`` along all its samples. Then at step ``s + i`` the
    command is ``(finisher.q[i + 1] - q) / dt``, as :class:`~reftraj.control.player.
    TrajectoryPlayer` plays, and after the last sample ``(goal - q) / dt`` (0 at the goal). On
    the acceleration (and jerk) plant these commands lie within the acceleration (and jerk)
    window, so they are applied exactly.

    Args:
        inner: the controller that drives the robot before the switch.
        switch: when to hand over: an int (at that step, 0 = the start), ``"goal_ball"`` (at
            the first state within the task's goal radius) or a :data:`SwitchRule`.
        limits: the limits to plan and check with; None uses the task robot's.
        dt: control period [s]; must equal ``inner.dt`` where the inner controller has one.
        jerk_limited: see :class:`RestPlanner`.
        velocity_scale: see :class:`RestPlanner`.
        acceleration_scale: see :class:`RestPlanner`.
        jerk_ramp: see :class:`RestPlanner`.
        check_collision: plan only finishers whose whole motion is collision-free.
        on_failure: when no valid finisher starts at an accepted step: ``"retry"`` (keep the
            inner controller's command and try again at the next step) or ``"raise"``
            (PlanningError).

    Attributes:
        switch_step: the step the finisher took over in the current episode, None before.
        finisher: the finisher's trajectory (sample 0 = the state at the switch), None before.
        failures: accepted steps of the current episode at which no valid finisher was found.
        last_failure: why the last one failed ('' if none).

    Raises:
        ConfigError: bad arguments; at :meth:`reset`, a task whose robot does not fit.
    """

    def __init__(
        self,
        inner: Controller,
        switch: int | str | SwitchRule = "goal_ball",
        *,
        limits: Limits | None = None,
        dt: float | None = None,
        jerk_limited: bool = True,
        velocity_scale: float = 1.0,
        acceleration_scale: float = 1.0,
        jerk_ramp: float = DEFAULT_JERK_RAMP,
        check_collision: bool = True,
        on_failure: str = "retry",
    ) -> None:
        if not isinstance(inner, Controller):
            raise ConfigError(
                f"inner must implement reset(task) and act(q, qd), got {type(inner).__name__}",
                input="inner",
            )
        inner_dt = getattr(inner, "dt", None)
        if dt is None:
            dt = float(inner_dt) if inner_dt is not None else DEFAULT_DT
        dt, _, _ = _check_options(dt, jerk_limited, jerk_ramp)
        if inner_dt is not None and not np.isclose(float(inner_dt), dt, rtol=1e-9, atol=0.0):
            raise ConfigError(
                f"dt {dt} s differs from the inner controller's {inner_dt} s", input="dt", value=dt
            )
        self.inner = inner
        if hasattr(inner, "plant"):  # rollout builds its simulator for the controller's plant
            self.plant = inner.plant
        self._rule = self._make_rule(switch)
        self.switch = switch
        if on_failure not in _FAILURE_MODES:
            raise ConfigError(
                f"on_failure must be one of {_FAILURE_MODES}, got {on_failure!r}",
                input="on_failure",
                value=on_failure,
            )
        self.on_failure = on_failure
        self.check_collision = bool(check_collision)
        self._options: dict[str, Any] = {
            "jerk_limited": jerk_limited,
            "velocity_scale": velocity_scale,
            "acceleration_scale": acceleration_scale,
            "jerk_ramp": jerk_ramp,
        }
        _scale(velocity_scale, "velocity_scale")
        _scale(acceleration_scale, "acceleration_scale")
        self._limits = limits
        self._planner: RestPlanner | None = None
        if limits is not None:
            self._planner = RestPlanner(limits, dt, **self._options)
        self.dt = dt
        self._inv_dt = 1.0 / self.dt
        self._task: Task | None = None
        self.switch_step: int | None = None
        self.finisher: Trajectory | None = None
        self.failures = 0
        self.last_failure = ""
        self._k = 0  # act calls since reset
        self._i = 0  # finisher sample reached
        self._n = 0
        self._fq: FloatArray = np.zeros((1, 1))
        self._q_prev = np.zeros(0)
        self._v = np.zeros(0)
        self._v_prev = np.zeros(0)
        self._a = np.zeros(0)
        self._a_prev = np.zeros(0)
        self._j = np.zeros(0)
        self._cmd = np.zeros(0)

    @staticmethod
    def _make_rule(switch: int | str | SwitchRule) -> SwitchRule:
        if isinstance(switch, bool):
            pass
        elif isinstance(switch, int | np.integer):
            if switch < 0:
                raise ConfigError(f"switch step must be >= 0, got {switch}", input="switch")
            at = int(switch)
            return lambda step, q, qd, task: step >= at
        elif switch == "goal_ball":
            return _goal_ball
        elif callable(switch) and not isinstance(switch, str):
            return switch
        raise ConfigError(
            f"switch must be a step (int >= 0), 'goal_ball' or a callable rule(step, q, qd, "
            f"task) -> bool, got {switch!r}",
            input="switch",
            value=switch,
        )

    def reset(self, task: Task) -> None:
        """Start an episode: reset the inner controller, forget the finisher."""
        if self._limits is not None:
            check_nq(task.robot.nq, self._limits.n, "limits", task)
        self.inner.reset(task)
        if self._planner is None or (
            self._limits is None and self._planner.limits is not task.robot.limits
        ):
            self._planner = RestPlanner(task.robot.limits, self.dt, **self._options)
        n = task.robot.nq
        self._task = task
        self._q_prev = np.array(task.start, dtype=np.float64)
        self._v = np.zeros(n)
        self._v_prev = np.zeros(n)
        self._a = np.zeros(n)
        self._a_prev = np.zeros(n)
        self._j = np.zeros(n)
        self._cmd = np.zeros(n)
        self.switch_step = None
        self.finisher = None
        self.failures = 0
        self.last_failure = ""
        self._k = 0

    def _try_switch(self, q: FloatArray) -> bool:
        task, planner = self._task, self._planner
        assert task is not None and planner is not None
        try:
            traj = planner.plan(q, self._v, self._a, task.goal, self._j)
            if self.check_collision and not task.checker.path_free(traj.q):
                raise PlanningError(
                    f"collision along the motion to rest from step {self._k}", input="switch"
                )
        except (PlanningError, ConfigError) as exc:
            self.failures += 1
            self.last_failure = str(exc)
            if self.on_failure == "raise":
                if isinstance(exc, PlanningError):
                    raise
                raise PlanningError(str(exc), input="switch", value=self._k) from exc
            return False
        self.finisher = traj
        self.switch_step = self._k
        self._fq = traj.q
        self._n = len(traj) - 1
        self._i = 0
        return True

    def act(self, q: FloatArray, qd: FloatArray) -> FloatArray:
        """Velocity command [rad/s], shape (nq,): the inner controller's before the switch, the
        finisher's after. Returns the inner controller's array or an internal buffer."""
        task = self._task
        if task is None:
            raise ConfigError("call reset(task) before act()", input="reset")
        v, a, j = self._v, self._a, self._j
        np.subtract(q, self._q_prev, out=v)
        v *= self._inv_dt
        np.subtract(v, self._v_prev, out=a)
        a *= self._inv_dt
        np.subtract(a, self._a_prev, out=j)
        j *= self._inv_dt
        self._q_prev[:] = q
        self._v_prev[:] = v
        self._a_prev[:] = a
        if self.switch_step is None and not (
            self._rule(self._k, q, qd, task) and self._try_switch(q)
        ):
            self._k += 1
            return self.inner.act(q, qd)
        self._i = i = min(self._i + 1, self._n)
        np.subtract(self._fq[i], q, out=self._cmd)
        self._cmd *= self._inv_dt
        self._k += 1
        return self._cmd

    def __repr__(self) -> str:
        return (
            f"Handover({self.inner!r}, switch={self.switch!r}, "
            f"jerk_limited={self._options['jerk_limited']})"
        )


# ------------------------------------------------------------------------ the switch search


@dataclass(frozen=True, eq=False)
class FinishResult:
    """What :func:`finish` chose.

    Attributes:
        controller: a :class:`Handover` that reproduces the chosen motion: the inner controller
            until ``switch_step``, then the finisher (run it with the same plant).
        switch_step: the step at which the finisher takes over.
        time_to_rest: ``switch_step dt + T`` [s], with ``T`` the finisher's duration: the
            arrival at the goal, where the robot stays at rest (the trajectory holds it one
            more sample), as :attr:`reftraj.rollout.Rollout.time_to_rest` and the verifier
            count it.
        arrival_time: the same (kept for callers that name it so).
        candidates: switch steps for which Ruckig found a motion to rest.
        candidates_tried: how many of them were checked (limits, collisions) before one passed,
            in increasing total time.
        entry_step: the inner controller's first sample within the goal radius, None if never.
        entry_time_to_rest: ``time_to_rest`` of the rule "switch at the goal-ball entry" (for
            comparison), None when the goal was not reached or that finisher fails.
        entry_failure: why the goal-ball-entry finisher fails ('' if it does not).
        trajectory: the expected motion, from ``task.start`` at rest to the goal at rest
            (positions; velocities etc. are backward differences, from rest before sample 0).
        inner: the inner controller's rollout the search used.
        replay: the rollout of ``controller`` (None when ``replay=False``).
        tracking_error: largest ``|q|`` difference [rad] between ``replay`` and ``trajectory``
            (0 when the plant executes the commands exactly; None without a replay).
        jerk_limited: whether the finisher was planned and checked within the jerk limits.
    """

    controller: Handover
    switch_step: int
    time_to_rest: float
    arrival_time: float
    candidates: int
    candidates_tried: int
    entry_step: int | None
    entry_time_to_rest: float | None
    entry_failure: str
    trajectory: Trajectory
    inner: Rollout
    replay: Rollout | None
    tracking_error: float | None
    jerk_limited: bool

    def summary(self) -> dict[str, Any]:
        """The scalar results as a plain dict (e.g. for a report)."""
        return {
            "switch_step": self.switch_step,
            "time_to_rest": self.time_to_rest,
            "arrival_time": self.arrival_time,
            "candidates": self.candidates,
            "candidates_tried": self.candidates_tried,
            "entry_step": self.entry_step,
            "entry_time_to_rest": self.entry_time_to_rest,
            "entry_failure": self.entry_failure,
            "tracking_error": self.tracking_error,
            "jerk_limited": self.jerk_limited,
        }


def _check_finisher(
    planner: RestPlanner,
    checker: CollisionChecker,
    k: int,
    history: Trajectory,
    goal: FloatArray,
) -> Trajectory | str:
    """The finisher from sample k of ``history`` or why there is none."""
    try:
        traj = planner.plan(history.q[k], history.qd[k], history.qdd[k], goal, history.jerk[k])
    except (PlanningError, ConfigError) as exc:
        return str(exc)
    if not checker.path_free(traj.q):
        return f"collision along the motion to rest from step {k}"
    return traj


def finish(
    controller: Controller,
    task: Task,
    *,
    sim: KinematicSim | None = None,
    plant: str | None = None,
    max_steps: int = 1000,
    stop_on_goal: bool = False,
    jerk_limited: bool | None = None,
    velocity_scale: float = 1.0,
    acceleration_scale: float = 1.0,
    jerk_ramp: float = DEFAULT_JERK_RAMP,
    min_step: int = 0,
    search_radius: float | None = None,
    max_candidates: int | None = None,
    replay: bool = True,
) -> FinishResult:
    """Choose when ``controller`` hands over to the finisher, for the earliest rest at the goal.

    The controller is rolled out once (:func:`reftraj.rollout.rollout`). Every sample ``k``
    from ``min_step`` to the last one (the goal-ball entry with ``stop_on_goal``, else the end
    of the rollout), before the rollout's first collision and within ``search_radius`` of the
    goal (by default the task's goal radius: the controller must itself bring the robot into
    the goal ball - around the obstacles - and the finisher only stops it there; a larger
    radius lets the finisher replace more of the controller's motion, ``math.inf`` all of it),
    is a candidate; Ruckig gives its duration ``T_k`` from the state
    at ``k`` (velocity, acceleration, jerk: backward differences of the rollout's positions).
    Candidates are tried in increasing total time ``k dt + T_k`` (ties: earlier k first), and the
    fastest whose finisher stays within the limits (positions, and every finite difference across
    the hand-over) and is collision-free along its whole motion (``task.checker.path_free``) is
    kept (the search stops at the first candidate whose estimate is no faster than the best
    found: a checked motion may take longer than Ruckig's estimate, never less). The goal-ball
    entry is one of the candidates, so the result is never slower than the rule "switch at the
    goal-ball entry", which is evaluated too, for comparison.

    Args:
        controller: the inner controller; it must be deterministic (the returned Handover
            replays it).
        task: the task.
        sim: the simulator (its plant decides how commands are executed); None lets
            :func:`~reftraj.rollout.rollout` build one (for ``plant``).
        plant: the plant of a simulator built here (None: rollout's default); with ``sim``,
            None or its plant.
        max_steps: the inner rollout's step budget.
        stop_on_goal: end the inner rollout at the goal-ball entry (the last candidate); by
            default the later steps inside the ball are candidates too.
        jerk_limited: plan and check within the jerk limits; None: when the plant is
            ``"jerk"``.
        velocity_scale: see :class:`RestPlanner`.
        acceleration_scale: see :class:`RestPlanner`.
        jerk_ramp: see :class:`RestPlanner`.
        min_step: the first candidate step, >= 0.
        search_radius: only states within this joint-space distance [rad] of the goal are
            candidates; None: the task's goal radius; ``math.inf``: every state.
        max_candidates: check at most this many candidates (the fastest ones); None: all.
        replay: roll the returned controller out and report how closely it reproduces the
            expected motion.

    Returns:
        The :class:`FinishResult`.

    Raises:
        ConfigError: bad arguments (those of rollout included).
        PlanningError: no candidate works; the message says how many were tried and why they
            failed.
    """
    from reftraj.rollout import rollout

    for name, val, low in (("min_step", min_step, 0), ("max_candidates", max_candidates, 1)):
        if name == "max_candidates" and val is None:
            continue
        if isinstance(val, bool) or not isinstance(val, int | np.integer) or val < low:
            raise ConfigError(f"{name} must be an int >= {low}, got {val!r}", input=name, value=val)
    if search_radius is None:
        search_radius = float(task.goal_radius)
    if isinstance(search_radius, bool) or not (
        isinstance(search_radius, int | float) and search_radius > 0
    ):
        raise ConfigError(
            f"search_radius must be None or > 0 [rad], got {search_radius!r}",
            input="search_radius",
            value=search_radius,
        )
    kwargs: dict[str, Any] = {} if plant is None else {"plant": plant}
    inner = rollout(
        controller, task, sim=sim, max_steps=max_steps, stop_on_goal=stop_on_goal, **kwargs
    )
    used_plant = getattr(inner, "plant", None) or getattr(sim, "plant", None)
    if jerk_limited is None:
        jerk_limited = used_plant == "jerk"
    dt = inner.dt
    planner = RestPlanner(
        task.robot.limits,
        dt,
        jerk_limited=jerk_limited,
        velocity_scale=velocity_scale,
        acceleration_scale=acceleration_scale,
        jerk_ramp=jerk_ramp,
    )
    history = Trajectory.from_positions(inner.trajectory.q, dt)
    goal = np.asarray(task.goal, dtype=np.float64)
    last = len(history) - 1
    if len(inner.collisions):
        last = min(last, int(inner.collisions[0]) - 1)
    steps = np.arange(min_step, last + 1)
    if math.isfinite(search_radius) and len(steps):
        dist = np.linalg.norm(history.q[steps] - goal, axis=1)
        steps = steps[dist <= search_radius]
    totals: list[tuple[float, int]] = []
    for k in steps.tolist():
        try:
            dur = planner.duration(
                history.q[k], history.qd[k], history.qdd[k], goal, history.jerk[k]
            )
        except ConfigError:
            dur = None
        if dur is not None:
            totals.append((k * dt + dur, k))
    totals.sort()
    checked: dict[int, Trajectory | str] = {}
    chosen: tuple[int, Trajectory] | None = None
    limit = len(totals) if max_candidates is None else min(len(totals), int(max_candidates))
    best = math.inf
    for estimate, k in totals[:limit]:
        if estimate >= best - 1e-12:  # estimates never exceed the actual times
            break
        res = checked[k] = _check_finisher(planner, task.checker, k, history, goal)
        if isinstance(res, Trajectory) and k * dt + res.duration - dt < best - 1e-12:
            chosen, best = (k, res), k * dt + res.duration - dt
    tried = len(checked)
    entry = inner.reached_step
    entry_time: float | None = None
    entry_failure = ""
    if entry is not None:
        found = checked.get(entry)
        if found is not None:
            res = found
        else:
            if entry > last:
                res = f"the inner rollout collides at sample {int(inner.collisions[0])}"
            else:
                res = _check_finisher(planner, task.checker, entry, history, goal)
        if isinstance(res, Trajectory):
            entry_time = (entry + len(res) - 2) * dt
        else:
            entry_failure = res
    if chosen is None:
        reasons: dict[str, int] = {}
        for res in checked.values():
            key = str(res).split(" from ")[0].split(" at sample")[0] if isinstance(res, str) else ""
            reasons[key] = reasons.get(key, 0) + 1
        if not len(steps):
            closest = float(np.min(np.linalg.norm(history.q[: last + 1] - goal, axis=1)))
            where = (
                f"before its first collision (sample {int(inner.collisions[0])})"
                if len(inner.collisions)
                else f"in {len(history) - 1} steps"
            )
            raise PlanningError(
                f"no switch step on task {task.name!r}: the controller never came within the "
                f"search radius {search_radius:.3f} rad of the goal {where} (closest "
                f"{closest:.3f} rad)",
                input="controller",
                value=closest,
            )
        raise PlanningError(
            f"no switch step gives a valid motion to rest on task {task.name!r}: "
            f"{len(steps)} candidate steps, {len(totals)} with a Ruckig solution, "
            f"{len(checked)} checked ({'; '.join(f'{n}x {r}' for r, n in reasons.items())})",
            input="controller",
            value=len(checked),
        )
    k, fin = chosen
    handover = Handover(
        controller,
        switch=k,
        dt=dt,
        jerk_limited=jerk_limited,
        velocity_scale=velocity_scale,
        acceleration_scale=acceleration_scale,
        jerk_ramp=jerk_ramp,
        check_collision=True,
        on_failure="raise",
    )
    expected = Trajectory.from_positions(np.concatenate([history.q[: k + 1], fin.q[1:]]), dt)
    replayed: Rollout | None = None
    err: float | None = None
    if replay:
        replayed = rollout(
            handover, task, sim=sim, max_steps=len(expected) - 1, stop_on_goal=False, **kwargs
        )
        qr = replayed.trajectory.q
        err = float(np.max(np.abs(qr - expected.q))) if len(qr) == len(expected) else math.inf
    return FinishResult(
        controller=handover,
        switch_step=k,
        time_to_rest=(len(expected) - 2) * dt,
        arrival_time=(len(expected) - 2) * dt,
        candidates=len(totals),
        candidates_tried=tried,
        entry_step=entry,
        entry_time_to_rest=entry_time,
        entry_failure=entry_failure,
        trajectory=expected,
        inner=inner,
        replay=replayed,
        tracking_error=err,
        jerk_limited=bool(jerk_limited),
    )
