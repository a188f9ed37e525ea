"""KinematicSim: a kinematic simulator under joint-velocity commands, through a plant.

The robot is position-controlled at a fixed period ``dt`` (the paper's MELFA controller takes a
position command every 3.5 ms), so the control input is a joint-velocity command for one
period. A **plant** (:mod:`reftraj.plants`) decides how the command becomes the next state:
``"velocity"`` (the paper's: applied exactly, clipped to the velocity limits),
``"acceleration"`` (the default: the velocity follows the command within the acceleration
limits and brakes before the position limits) or ``"jerk"`` (also jerk-limited; feasible
commands are tracked exactly). All share one discrete model: ``qd[k] = (q[k] - q[k-1]) / dt``
is the velocity held during step k, ``qdd[k] = (qd[k] - qd[k-1]) / dt`` its acceleration.

One step:

1. validates the command (shape (nq,), finite) - a bad one raises and leaves the state as it was;
2. the plant picks the step's velocity, integrates ``q_next = q + qd * dt`` and clamps each
   joint into its position limits (the velocity actually realised is then
   ``(q_next - q) / dt``; the braking plants never get there from a state they reached);
3. checks the step's straight motion ``q -> q_next`` for collision (the checker's certified
   continuous ``motion_function``) and reports what happened: collision, which joints' commands
   were not applied exactly or hit a position limit, and the step's joint acceleration.

What a collision does is the ``on_collision`` setting: ``"pass"`` (default) moves into it and
reports it, as the paper's simulator and the learning environment need; ``"block"`` refuses the
motion: the robot stays where it was, at rest (an emergency stop, beyond every limit; the plant
restarts from rest).

Hot path: a step allocates no arrays; the returned :class:`StepInfo` holds views that the next
step overwrites (copy what you keep).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from reftraj._validate import real_vector
from reftraj.errors import CommandError, ConfigError
from reftraj.limits import as_real
from reftraj.plants import DEFAULT_PLANT, PLANTS, Plant, make_plant

if TYPE_CHECKING:
    from reftraj.collision import CollisionChecker
    from reftraj.robot import Robot

__all__ = ["DEFAULT_DT", "DEFAULT_PLANT", "PLANTS", "KinematicSim", "StepInfo"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: Control period of the MELFA controller in the paper [s].
DEFAULT_DT = 0.0035

_F64 = np.dtype(np.float64)


@dataclass
class StepInfo:
    """What one simulator step did. Arrays are views overwritten by the next step.

    Attributes:
        collision: the step's motion collides (within the checker's margins).
        limit_hit: some joint was clamped at a position limit.
        limit_joints: which joints were clamped, shape (nq,).
        clipped: which joints' commands were not applied exactly (whatever limited them:
            velocity, acceleration or jerk limit, braking, clamping), shape (nq,).
        acceleration: the step's discrete joint acceleration, (qd_new - qd_old) / dt
            [rad/s^2], shape (nq,).
        blocked: the motion was refused because of a collision (``on_collision="block"``).
    """

    collision: bool
    limit_hit: bool
    limit_joints: BoolArray
    clipped: BoolArray
    acceleration: FloatArray
    blocked: bool = False


class KinematicSim:
    """Kinematic simulator of one robot under joint-velocity commands.

    Args:
        robot: the robot (its limits are enforced).
        checker: collision checker for the robot in its scene; None skips collision checks.
        dt: control period [s], > 0.
        on_collision: ``"pass"`` (move and report) or ``"block"`` (stay, at rest, and report).
        plant: one of :data:`PLANTS` (see :mod:`reftraj.plants`).

    Attributes:
        q: current joint positions [rad], shape (nq,) (read-only view).
        qd: last executed joint velocities [rad/s], shape (nq,) (read-only view).
        qdd: last discrete joint accelerations [rad/s^2], shape (nq,) (read-only view).
        plant: the plant's name.
        plant_model: the plant object.
        t: simulated time since the last reset [s].
        steps: steps since the last reset.
    """

    def __init__(
        self,
        robot: Robot,
        checker: CollisionChecker | None = None,
        dt: float = DEFAULT_DT,
        on_collision: str = "pass",
        plant: str = DEFAULT_PLANT,
    ) -> None:
        if not as_real(dt, "dt") > 0.0:
            raise ConfigError(f"dt must be a finite number > 0 [s], got {dt}", input="dt", value=dt)
        if on_collision not in ("pass", "block"):
            raise ConfigError(
                f"on_collision must be 'pass' or 'block', got {on_collision!r}",
                input="on_collision",
                value=on_collision,
            )
        if checker is not None and checker.robot is not robot:
            raise ConfigError("checker was built for another robot", input="checker")
        self.robot = robot
        self.checker = checker
        self.dt = float(dt)
        self.on_collision = on_collision
        self.plant_model: Plant = make_plant(plant, robot.limits, self.dt)
        self.plant: str = self.plant_model.name
        lim = robot.limits
        n = robot.nq
        self._n = n
        self._shape = (n,)
        self._inv_dt = 1.0 / self.dt
        self._block = on_collision == "block"
        self._vmax = lim.velocity
        self._q = np.zeros(n)
        self._qd = np.zeros(n)
        self._acc = np.zeros(n)
        self._clipped = np.zeros(n, dtype=bool)
        self._limit = np.zeros(n, dtype=bool)
        # the certified continuous check of the step's straight motion, f(q_from, q_to)
        self._motion: Callable[[FloatArray, FloatArray], bool] | None = (
            checker.motion_function() if checker is not None else None
        )
        self._collides = checker.collision_function() if checker is not None else None
        self._info = StepInfo(False, False, self._limit, self._clipped, self._acc)
        q_next, qd_next = np.zeros(n), np.zeros(n)
        # read-only views of the state buffers (q and qd rotate every step), made once
        self._ro = {}
        for buf in (self._q, self._qd, q_next, qd_next, self._acc):
            v = buf.view()
            v.flags.writeable = False
            self._ro[id(buf)] = v
        # (q, q_next, qd_next, qd, ...), rotated every step
        self._bufs = (
            self._q,
            q_next,
            qd_next,
            self._qd,
            self._acc,
            self._clipped,
            self._limit,
            self._info,
            self.plant_model.advance,
        )
        b = self._bufs
        self._bufs_next = (b[1], b[0], b[3], b[2], *b[4:])
        self.steps = 0
        self.reset(np.clip(np.zeros(n), lim.lower, lim.upper))

    @property
    def t(self) -> float:
        """Simulated time since the last reset [s]."""
        return self.steps * self.dt

    @property
    def q(self) -> FloatArray:
        """Joint positions [rad], shape (nq,) (a read-only view)."""
        return self._ro[id(self._q)]

    @property
    def qd(self) -> FloatArray:
        """Joint velocities [rad/s], shape (nq,) (a read-only view)."""
        return self._ro[id(self._qd)]

    @property
    def qdd(self) -> FloatArray:
        """Acceleration of the last step [rad/s^2], shape (nq,) (a read-only view)."""
        return self._ro[id(self._acc)]

    def reset(
        self, q: ArrayLike, qd: ArrayLike | None = None, qdd: ArrayLike | None = None
    ) -> None:
        """Set the state.

        ``q`` [rad] must lie inside the position limits, ``qd`` [rad/s] (default zero) inside the
        velocity limits, ``qdd`` [rad/s^2] (default zero; the last step's acceleration, which the
        jerk plant continues from) inside the acceleration limits on the acceleration and jerk
        plants. A state that cannot stop before a position limit is accepted: the next steps brake
        as hard as the plant allows and clamp the joint at the limit if it still gets there
        (``StepInfo.limit_hit``).

        Raises:
            CommandError: wrong shape, NaN, or outside the limits (the state is left as it was).
        """
        n = self._n
        qa = real_vector(q, n, "q")
        qda = np.zeros(n) if qd is None else real_vector(qd, n, "qd")
        qdda = np.zeros(n) if qdd is None else real_vector(qdd, n, "qdd")
        bad = self.robot.limits.violations(qa)
        if bad:
            raise CommandError(
                f"q is outside the position limits: {'; '.join(bad)}", input="q", value=qa.tolist()
            )
        lim = self.robot.limits
        for kind, x, name in (("velocity", qda, "qd"), ("acceleration", qdda, "qdd")):
            if kind == "acceleration" and self.plant == "velocity":
                continue  # the velocity plant takes any acceleration
            msg = lim.excess(kind, x, name)
            if msg is not None:
                raise CommandError(
                    f"{msg} ({self.plant!r} plant)", input=name, value=np.asarray(x).tolist()
                )
        self._q[:] = qa
        self._qd[:] = qda
        self._acc[:] = qdda
        self.plant_model.reset(qdda)
        self.steps = 0

    def in_collision(self) -> bool:
        """Whether the current configuration is in collision (False without a checker)."""
        return bool(self._collides(self._q)) if self._collides is not None else False

    def step(self, command: ArrayLike) -> StepInfo:
        """Advance one period under a joint-velocity command.

        Args:
            command: joint velocities [rad/s], shape (nq,); the plant decides how much of it
                is applied (all of it, clipped to the velocity limits, on the velocity plant).

        Returns:
            What the step did (views valid until the next step).

        Raises:
            CommandError: the command has the wrong shape or a NaN/infinite entry; the state
                is left untouched.
        """
        cmd = command
        # fast path: a float64 ndarray of the right shape (its finiteness is the plant's check;
        # the identity test is the cheap one, equality catches unpickled float64 dtypes)
        if not (
            type(cmd) is np.ndarray
            and (cmd.dtype is _F64 or cmd.dtype == _F64)
            and cmd.shape == self._shape
        ):
            cmd = real_vector(command, self._n, "command")
        q, qn, qd_new, qd_old, acc, clipped, lim, info, advance = self._bufs
        res = advance(q, qd_old, cmd, qn, qd_new, acc, clipped, lim)
        if res < 0:
            raise CommandError(
                f"command must be finite, got {cmd.tolist()}", input="command", value=cmd.tolist()
            )
        info.limit_hit = res > 0
        collision = self._motion(q, qn) if self._motion is not None else False
        info.collision = collision
        info.blocked = collision and self._block
        if info.blocked:
            qd_new[:] = 0.0
            qn[:] = q
            np.subtract(qd_new, qd_old, out=acc)  # the stop's acceleration = -qd / dt
            acc *= self._inv_dt
            self.plant_model.stop()
        # the new state becomes current; the old buffers take the next step's results
        self._q, self._qd = qn, qd_new
        self._bufs, self._bufs_next = self._bufs_next, self._bufs  # the rotation alternates
        self.steps += 1
        return info

    def state(self) -> tuple[FloatArray, FloatArray]:
        """Copies of (q [rad], qd [rad/s]), each of shape (nq,)."""
        return self._q.copy(), self._qd.copy()
