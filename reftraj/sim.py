"""KinematicSim: a velocity-controlled kinematic simulator with limits and collision reports.

The robot is position-controlled at a fixed period ``dt`` (the paper's MELFA controller takes a
position command every 3.5 ms), so the control input is a joint-velocity command held for one
period. One step:

1. validates the command (shape (nq,), finite) - a bad one raises and leaves the state as it was;
2. clips it per joint to the velocity limits;
3. integrates ``q_next = q + qd * dt`` and clamps each joint into its position limits (the
   velocity actually realised is then ``(q_next - q) / dt``);
4. checks ``q_next`` for collision and reports what happened: collision, which joints were
   clipped or hit a position limit, and the joint acceleration the step implied.

What a collision does is the ``on_collision`` setting: ``"pass"`` (default) moves into it and
reports it, as the paper's simulator and the learning environment need; ``"block"`` refuses the
motion: the robot stays where it was, at rest.

Hot path: a step allocates no arrays (but for the small margin computation that, every few
steps, tells for how many steps no joint can reach a position limit, so that the limit checks
can be skipped); the returned :class:`StepInfo` holds views that the next
step overwrites (copy what you keep).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from reftraj.errors import CommandError, ConfigError
from reftraj.limits import as_vector

if TYPE_CHECKING:
    from reftraj.collision import CollisionChecker
    from reftraj.robot import Robot

__all__ = ["DEFAULT_DT", "KinematicSim", "StepInfo"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: Control period of the MELFA controller in the paper [s].
DEFAULT_DT = 0.0035


@dataclass
class StepInfo:
    """What one simulator step did. Arrays are views overwritten by the next step.

    Attributes:
        collision: the new configuration is in collision (within the checker's margins).
        limit_hit: some joint was clamped at a position limit.
        limit_joints: which joints were clamped, shape (nq,).
        clipped: which joints' commands exceeded the velocity limit and were clipped, shape (nq,).
        acceleration: joint acceleration implied by the step, (qd_new - qd_old) / dt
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

    Attributes:
        q: current joint positions [rad], shape (nq,) (read-only view).
        qd: current joint velocities [rad/s], shape (nq,) (read-only view).
        t: simulated time since the last reset [s].
        steps: steps since the last reset.
    """

    def __init__(
        self,
        robot: Robot,
        checker: CollisionChecker | None = None,
        dt: float = DEFAULT_DT,
        on_collision: str = "pass",
    ) -> None:
        if not (np.isfinite(dt) and dt > 0.0):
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
        lim = robot.limits
        n = robot.nq
        self._n = n
        self._safe_steps = 0  # steps that cannot reach a position limit (see step)
        self._shape = (n,)
        self._inv_dt = 1.0 / self.dt
        self._block = on_collision == "block"
        self._lower = lim.lower
        self._upper = lim.upper
        self._vmax = lim.velocity
        self._vmin = -lim.velocity
        self._inv_vdt = 1.0 / (lim.velocity * self.dt)  # steps per rad at full speed
        self._q = np.zeros(n)
        self._qd = np.zeros(n)
        self._acc = np.zeros(n)
        self._clipped = np.zeros(n, dtype=bool)
        self._limit = np.zeros(n, dtype=bool)
        self._tmp = np.zeros(n, dtype=bool)
        self._collides = checker.collision_function() if checker is not None else None
        self._info = StepInfo(False, False, self._limit, self._clipped, self._acc)
        # (q, q_next, qd_next, qd, limits..., masks..., acceleration, info), rotated every step
        q_next, qd_next = np.zeros(n), np.zeros(n)
        # read-only views of the four state buffers (they rotate every step), made once
        self._ro = {}
        for buf in (self._q, self._qd, q_next, qd_next):
            v = buf.view()
            v.flags.writeable = False
            self._ro[id(buf)] = v
        self._bufs = (
            self._q,
            q_next,
            qd_next,
            self._qd,
            self._vmax,
            self._vmin,
            self._lower,
            self._upper,
            self._clipped,
            self._limit,
            self._tmp,
            self._acc,
            self._info,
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
        return self._ro[id(self._q)]

    @property
    def qd(self) -> FloatArray:
        return self._ro[id(self._qd)]

    def reset(self, q: ArrayLike, qd: ArrayLike | None = None) -> None:
        """Set the state. ``q`` [rad] must lie inside the position limits; ``qd`` [rad/s]
        (default zero) inside the velocity limits.

        Raises:
            CommandError: wrong shape, NaN, or outside the limits (the state is left as it was).
        """
        qa = self._vector(q, "q")
        qda = np.zeros(self._n) if qd is None else self._vector(qd, "qd")
        bad = self.robot.limits.violations(qa)
        if bad:
            raise CommandError(
                f"q is outside the position limits: {'; '.join(bad)}", input="q", value=qa.tolist()
            )
        over = np.flatnonzero(np.abs(qda) > self._vmax)
        if over.size:
            i = int(over[0])
            raise CommandError(
                f"qd of joint {self.robot.joint_names[i]!r} is {qda[i]} rad/s, beyond the velocity "
                f"limit {self._vmax[i]}",
                input="qd",
                value=qda.tolist(),
            )
        self._q[:] = qa
        self._qd[:] = qda
        self.steps = 0
        self._safe_steps = 0

    def _vector(self, value: ArrayLike, name: str) -> FloatArray:
        try:
            return as_vector(value, self._n, name)
        except ConfigError as exc:
            raise CommandError(str(exc), input=name, value=value) from None

    def in_collision(self) -> bool:
        """Whether the current configuration is in collision (False without a checker)."""
        return bool(self._collides(self._q)) if self._collides is not None else False

    def step(self, command: ArrayLike) -> StepInfo:
        """Advance one period under a joint-velocity command.

        Args:
            command: joint velocities [rad/s], shape (nq,); clipped to the velocity limits.

        Returns:
            What the step did (views valid until the next step).

        Raises:
            CommandError: the command has the wrong shape or a NaN/infinite entry; the state
                is left untouched.
        """
        if type(command) is np.ndarray:
            cmd = command
        else:
            try:
                cmd = np.asarray(command, dtype=np.float64)
            except (TypeError, ValueError):
                raise CommandError(
                    f"command must be numeric, shape ({self._n},), got {command!r}",
                    input="command",
                    value=command,
                ) from None
        if cmd.shape != self._shape:
            raise CommandError(
                f"command must have shape ({self._n},), got shape {np.shape(command)}",
                input="command",
                value=command,
            )
        q, qn, qd_new, qd_old, vmax, vmin, lower, upper, clipped, lim, tmp, acc, info = self._bufs
        np.minimum(cmd, vmax, out=qd_new)
        np.maximum(qd_new, vmin, out=qd_new)
        # clipped: entries changed by the clip; NaN != NaN and inf gets clipped, so a
        # non-finite command always shows up here and is checked only then
        np.not_equal(cmd, qd_new, out=clipped)
        if np.count_nonzero(clipped) and not np.isfinite(cmd).all():
            raise CommandError(
                f"command must be finite, got {cmd.tolist()}", input="command", value=cmd.tolist()
            )
        np.multiply(qd_new, self.dt, out=qn)  # q_next = clamp(q + qd * dt)
        qn += q
        if self._safe_steps > 0:
            # every joint was farther from its limits than this many steps at full speed can
            # go, so no limit can be reached yet (lim is all False since the last check)
            self._safe_steps -= 1
            hit = False
        else:
            np.less(qn, lower, out=lim)
            np.greater(qn, upper, out=tmp)
            hit = bool(np.count_nonzero(lim) or np.count_nonzero(tmp))
            if not hit:
                self._safe_steps = self._steps_to_limit(qn)
        info.limit_hit = hit
        if hit:
            np.logical_or(lim, tmp, out=lim)
            np.minimum(qn, upper, out=qn)
            np.maximum(qn, lower, out=qn)
            np.subtract(qn, q, out=qd_new)
            qd_new *= self._inv_dt
        collision = self._collides(qn) if self._collides is not None else False
        info.collision = collision
        info.blocked = collision and self._block
        if info.blocked:
            qd_new[:] = 0.0
            qn[:] = q
        np.subtract(qd_new, qd_old, out=acc)  # acceleration = (qd_new - qd) / dt
        acc *= self._inv_dt
        # the new state becomes current; the old buffers take the next step's results
        self._q, self._qd = qn, qd_new
        self._bufs, self._bufs_next = self._bufs_next, self._bufs  # the rotation alternates
        self.steps += 1
        return info

    def _steps_to_limit(self, q: FloatArray) -> int:
        """Steps that certainly cannot reach a position limit from ``q`` (each joint moves at
        most v_max * dt per step), less one for rounding; 0 means check every step."""
        margin = np.minimum(q - self._lower, self._upper - q) * self._inv_vdt
        return max(int(margin.min()) - 1, 0)

    def state(self) -> tuple[FloatArray, FloatArray]:
        """Copies of (q [rad], qd [rad/s]), each of shape (nq,)."""
        return self._q.copy(), self._qd.copy()
