"""The :class:`Handover`: an inner controller until a switch step, then Ruckig to rest.

The hand-over state and why the motion continues the history within the limits are described
in :mod:`reftraj.control.rest`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from reftraj._validate import check_nq
from reftraj.control.controller import Controller
from reftraj.control.rest import DEFAULT_JERK_RAMP, RestPlanner, check_rest_options, check_scale
from reftraj.errors import ConfigError, PlanningError
from reftraj.sim import DEFAULT_DT
from reftraj.timing.trajectory import Trajectory

if TYPE_CHECKING:
    from reftraj.limits import Limits
    from reftraj.tasks.task import Task


FloatArray = NDArray[np.float64]


#: A switch rule: ``rule(step, q, qd, task) -> bool`` (True: hand over now). ``step`` counts the
#: controller's act calls since reset (0 = at the start), ``q`` [rad] and ``qd`` [rad/s] are the
#: state given to act.
SwitchRule = Callable[[int, FloatArray, FloatArray, "Task"], bool]


_FAILURE_MODES = ("retry", "raise")


def _goal_ball(step: int, q: FloatArray, qd: FloatArray, task: Task) -> bool:
    """Switch rule ``"goal_ball"``: hand over at the first state within the goal radius."""
    d = q - task.goal
    return float(d @ d) <= task.goal_radius**2


class Handover:
    """A controller that hands over to a Ruckig finisher.

    ``inner`` drives until the switch, then a Ruckig motion to the goal at rest (see the
    module docstring) is played as velocity commands.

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
        dt, _, _ = check_rest_options(dt, jerk_limited, jerk_ramp)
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
        check_scale(velocity_scale, "velocity_scale")
        check_scale(acceleration_scale, "acceleration_scale")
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
        """Velocity command [rad/s], shape (nq,).

        The inner controller's before the switch, the finisher's after. Returns the inner
        controller's array or an internal buffer.
        """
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
