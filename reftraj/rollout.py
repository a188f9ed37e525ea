"""rollout: run any controller in the kinematic simulator and record what happened.

Sample ``k`` of a rollout is the state after ``k`` simulator steps: sample 0 is
``task.start`` at rest, and step ``k`` (``k = 0 .. K-1``) applies the controller's command for
sample ``k`` and produces sample ``k + 1``. Every per-step record (collision, position-limit
hit) is indexed by the sample it produced, so indices run from 1 to K.

The simulator's plant decides how commands are executed (``"acceleration"`` by default: the
velocity follows the command within the acceleration limits; ``"velocity"``: the paper's, applied
exactly; ``"jerk"``). A rollout records both ends of a motion: the first entry into the goal
radius (the paper's time to goal) and the first sample at rest exactly at the goal (the time to
rest, what an executable motion is judged by).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from reftraj.control.controller import Controller
from reftraj.errors import ConfigError
from reftraj.sim import DEFAULT_DT, DEFAULT_PLANT, KinematicSim
from reftraj.timing.trajectory import Trajectory

if TYPE_CHECKING:
    from reftraj.tasks.task import Task

__all__ = ["REST_TOLERANCE", "Rollout", "rollout"]

#: A sample is *at the goal* when every joint is within this distance of it [rad]; a step
#: *holds still* when it moves every joint by at most this much [rad].
REST_TOLERANCE = 1e-9

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]


@dataclass(frozen=True, eq=False)
class Rollout:
    """What a controller did in the simulator.

    Attributes:
        trajectory: the executed motion, K + 1 samples every ``dt``: ``q`` [rad] the simulated
            positions, ``qd`` [rad/s] the executed velocities (``qd[k] = (q[k] - q[k-1]) / dt``,
            ``qd[0] = 0``), ``qdd`` [rad/s^2] the accelerations the simulator reported
            (``qdd[0] = 0``), ``jerk`` [rad/s^3] backward differences of ``qdd`` (``jerk[0] =
            0``).
        reached_step: first sample k with ``||q_k - goal||_2 <= goal_radius``, None if never.
        collisions: samples (1..K) that are in collision, shape (n,), ascending.
        limit_hits: samples (1..K) where a joint was clamped at a position limit.
        commands: the controller's commands [rad/s] before the simulator's clipping, (K, nq).
        clipped: per joint, the number of steps whose command the simulator clipped to the
            velocity limit, shape (nq,).
        task_name: name of the task.
        plant: the simulator's plant.
        rest_step: the arrival at rest: the first sample from which the robot stayed exactly at
            the goal (see :data:`REST_TOLERANCE`) until the end, provided the last step held still
            there; None otherwise (never there, or still moving at the end).
    """

    trajectory: Trajectory
    reached_step: int | None
    collisions: IntArray
    limit_hits: IntArray
    commands: FloatArray
    clipped: IntArray
    task_name: str
    plant: str = DEFAULT_PLANT
    rest_step: int | None = None

    @property
    def dt(self) -> float:
        """Control period [s]."""
        return self.trajectory.dt

    @property
    def steps(self) -> int:
        """Number of simulator steps K."""
        return len(self.trajectory) - 1

    @property
    def reached(self) -> bool:
        """Whether the goal radius was reached."""
        return self.reached_step is not None

    @property
    def time_to_goal(self) -> float | None:
        """``reached_step * dt`` [s], None if the goal was not reached."""
        return None if self.reached_step is None else self.reached_step * self.dt

    @property
    def time_to_rest(self) -> float | None:
        """When the robot arrived at the goal to stay there at rest [s], or None.

        ``rest_step * dt``; None if it did not arrive.
        """
        return None if self.rest_step is None else self.rest_step * self.dt

    def __repr__(self) -> str:
        return (
            f"Rollout(task={self.task_name!r}, steps={self.steps}, reached_step="
            f"{self.reached_step}, rest_step={self.rest_step}, plant={self.plant!r}, "
            f"collisions={len(self.collisions)}, "
            f"limit_hits={len(self.limit_hits)})"
        )


def rollout(
    controller: Controller,
    task: Task,
    sim: KinematicSim | None = None,
    max_steps: int = 1000,
    stop_on_goal: bool = True,
    on_collision: str | None = None,
    stop_on_collision: bool = False,
    plant: str | None = None,
    stop_at_rest: bool = False,
) -> Rollout:
    """Run ``controller`` on ``task`` from ``task.start`` at rest.

    Each step calls ``controller.act(q, qd)`` (read-only arrays, valid for that call only),
    then ``sim.step(command)``, and records the new state, the simulator's acceleration and its
    collision and limit flags.

    Args:
        controller: anything implementing :class:`~reftraj.control.controller.Controller`;
            ``controller.reset(task)`` is called first. If it has a ``dt`` attribute, it must
            equal the simulator's.
        task: the task (start, goal, goal radius, robot, checker).
        sim: the simulator; None builds ``KinematicSim(task.robot, task.checker)`` with
            ``dt = 0.0035 s``. A given one must simulate the task's robot with a collision
            checker (normally ``task.checker``); it is reset to the task's start.
        max_steps: step budget, >= 1.
        stop_on_goal: stop at the first sample within the goal radius.
        on_collision: ``"pass"`` or ``"block"`` (see :class:`~reftraj.sim.KinematicSim`) for a
            simulator this function builds (default ``"pass"``); with a given ``sim``, None
            keeps its setting and a value must match it.
        stop_on_collision: stop at the first sample in collision (e.g. to cut failing trials).
        plant: the plant of a simulator this function builds: None takes the controller's
            ``plant`` attribute when it has one (a trained policy runs on the plant it was
            trained for), else :data:`reftraj.sim.DEFAULT_PLANT`; with a given ``sim``, a value
            must match its plant.
        stop_at_rest: stop once the robot is at rest at the goal: it arrived there and held
            still for one step (the trajectory then ends with that hold sample); what a motion
            that ends at the goal needs (``stop_on_goal`` should then be False).

    Returns:
        The :class:`Rollout` (K <= max_steps steps).

    Raises:
        ConfigError: bad max_steps, a controller, task or sim that is not one, a simulator
            for another robot or without a checker, mismatched dt or on_collision; whatever
            ``controller.reset`` raises.
        CommandError: the controller returned a command of the wrong shape or a NaN.
    """
    if not isinstance(controller, Controller):
        raise ConfigError(
            f"controller must implement reset(task) and act(q, qd), got "
            f"{type(controller).__name__}",
            input="controller",
        )
    from reftraj.tasks.task import Task

    if not isinstance(task, Task):
        raise ConfigError(f"task must be a Task, got {type(task).__name__}", input="task")
    if sim is not None and not isinstance(sim, KinematicSim):
        raise ConfigError(f"sim must be a KinematicSim, got {type(sim).__name__}", input="sim")
    if isinstance(max_steps, bool) or not isinstance(max_steps, int | np.integer) or max_steps < 1:
        raise ConfigError(
            f"max_steps must be an int >= 1, got {max_steps!r}", input="max_steps", value=max_steps
        )
    max_steps = int(max_steps)
    if on_collision not in (None, "pass", "block"):
        raise ConfigError(
            f"on_collision must be 'pass', 'block' or None, got {on_collision!r}",
            input="on_collision",
            value=on_collision,
        )
    if sim is None:
        if plant is None:
            plant = str(getattr(controller, "plant", DEFAULT_PLANT))
        sim = KinematicSim(
            task.robot, task.checker, DEFAULT_DT, on_collision or "pass", plant=plant
        )
    else:
        if sim.robot is not task.robot:
            raise ConfigError(
                f"sim simulates robot {sim.robot.name!r}, not task {task.name!r}'s robot",
                input="sim",
            )
        if sim.checker is None:
            raise ConfigError(
                "sim has no collision checker, so collisions would go unreported; build it "
                "with the task's checker",
                input="sim",
            )
        if plant is not None and plant != sim.plant:
            raise ConfigError(
                f"plant={plant!r} but the given sim uses {sim.plant!r}", input="plant", value=plant
            )
        if on_collision is not None and on_collision != sim.on_collision:
            raise ConfigError(
                f"on_collision={on_collision!r} but the given sim uses {sim.on_collision!r}",
                input="on_collision",
                value=on_collision,
            )
    dt = sim.dt
    cdt = getattr(controller, "dt", None)
    if cdt is not None and not np.isclose(float(cdt), dt, rtol=1e-9, atol=0.0):
        raise ConfigError(
            f"controller dt {cdt} s differs from the simulator's {dt} s",
            input="controller.dt",
            value=cdt,
        )
    controller.reset(task)
    sim.reset(task.start)

    n = task.robot.nq
    q_rec = np.zeros((max_steps + 1, n))
    qd_rec = np.zeros((max_steps + 1, n))
    qdd_rec = np.zeros((max_steps + 1, n))
    cmd_rec = np.zeros((max_steps, n))
    coll = np.zeros(max_steps + 1, dtype=bool)
    lim = np.zeros(max_steps + 1, dtype=bool)
    clipped = np.zeros(n, dtype=np.intp)
    q_rec[0] = sim.q
    q_ro = q_rec.view()
    q_ro.flags.writeable = False
    qd_ro = qd_rec.view()
    qd_ro.flags.writeable = False
    goal = task.goal
    r2 = task.goal_radius**2
    diff = np.zeros(n)

    def at_goal(q: FloatArray) -> bool:
        np.subtract(q, goal, out=diff)
        return float(diff @ diff) <= r2

    tol = REST_TOLERANCE

    def at_goal_exactly(k: int) -> bool:
        np.subtract(q_rec[k], goal, out=diff)
        return float(np.max(np.abs(diff))) <= tol

    reached: int | None = 0 if at_goal(q_rec[0]) else None
    # arrival: first sample from which the robot has stayed exactly at the goal
    arrival: int | None = 0 if at_goal_exactly(0) else None
    k = 0
    stopped_early = (reached is not None and stop_on_goal) or (arrival is not None and stop_at_rest)
    if not stopped_early:
        step = sim.step
        act = controller.act
        while k < max_steps:
            cmd = act(q_ro[k], qd_ro[k])
            info = step(cmd)  # validates the command's shape and values
            cmd_rec[k] = cmd
            k += 1
            q_rec[k] = sim.q
            qd_rec[k] = sim.qd
            qdd_rec[k] = info.acceleration
            clipped += info.clipped
            coll[k] = info.collision
            lim[k] = info.limit_hit
            if reached is None and at_goal(q_rec[k]):
                reached = k
                if stop_on_goal:
                    break
            if at_goal_exactly(k):
                if arrival is None:
                    arrival = k
                elif stop_at_rest and float(np.max(np.abs(qd_rec[k]))) * dt <= tol:
                    break  # held still at the goal for a step: at rest
            else:
                arrival = None
            if stop_on_collision and info.collision:
                break
    # at rest: arrived, and the last step held still (or nothing moved at all)
    rest = (
        arrival
        if arrival is not None
        and (k == 0 or (k > arrival and float(np.max(np.abs(qd_rec[k]))) * dt <= tol))
        else None
    )
    qdd = qdd_rec[: k + 1]
    jerk = np.zeros_like(qdd)
    jerk[1:] = np.diff(qdd, axis=0) / dt
    traj = Trajectory(q_rec[: k + 1].copy(), qd_rec[: k + 1].copy(), qdd.copy(), jerk, dt)
    records = (
        np.flatnonzero(coll[: k + 1]),
        np.flatnonzero(lim[: k + 1]),
        cmd_rec[:k].copy(),
        clipped,
    )
    for arr in records:
        arr.setflags(write=False)
    return Rollout(traj, reached, *records, task_name=task.name, plant=sim.plant, rest_step=rest)
