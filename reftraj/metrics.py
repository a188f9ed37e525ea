"""Metrics of a rollout: time to rest and to goal, limit ratios, collisions, clearance, verdict.

Every method (learned policy, PID tracker, trajectory player) is scored by the same function on
the same :class:`~reftraj.rollout.Rollout`, so the numbers are comparable.

Two times. The *executable* one, ``time_to_rest``: when the robot came to rest exactly at the
goal, and ``verified``: the independent verifier (:func:`reftraj.verify.verify`) passed the whole
executed motion (rest to rest, within the limits of the plant's constraint set, collision-free
along the whole motion). ``success`` means exactly that. The *paper's* one, ``time_to_goal``: the
first entry into the goal radius (``reached_clean``: reached without collision, what the paper
counts as success, whatever the accelerations and the speed at the goal).

Limit ratios (``acceleration_ratio``, ``jerk_ratio``, ``velocity_ratio``) are the verifier's:
max |x_i| / limit_i over the whole motion and every joint, from the positions' finite
differences.

Which samples count. Let K be the rollout's number of steps and ``E = reached_step`` if the goal
was reached, else ``E = K``. The *motion window* is samples ``1 .. E``: the accelerations and
jerks of those samples enter the acceleration and jerk statistics (sample ``k``'s acceleration is
``(qd_k - qd_{k-1}) / dt``; the first step from rest, sample 1, counts, and so does its jerk
``qdd_1 / dt``), the velocities of those samples enter ``max_velocity_ratio``. Positions ``0 ..
E`` give the path length, the executed-path time bound and the clearance. Collisions and
position-limit hits are counted over the whole rollout (samples 1 .. K), since a collision after
the goal was reached is still a collision. With ``E = 0`` (start already within the goal radius)
the statistics over the empty window are 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from reftraj._validate import check_nq
from reftraj.errors import ConfigError
from reftraj.planning.path import Path

if TYPE_CHECKING:
    from reftraj.collision import CollisionChecker
    from reftraj.rollout import Rollout
    from reftraj.tasks.task import Task
    from reftraj.verify import Verdict

__all__ = ["Metrics", "metrics"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Metrics:
    """Scores of one rollout (see the module docstring for which samples count).

    Attributes:
        task_name: the task.
        steps: simulator steps K of the rollout.
        reached: the goal radius was reached.
        time_to_goal: ``reached_step * dt`` [s], None if not reached.
        success: the motion is executable: the verifier passed it (rest to rest at the goal,
            within the plant's limits, collision-free along the whole motion).
        n_collisions: samples in collision (whole rollout).
        first_collision: first sample in collision, None if none.
        limit_hits: samples where a joint was clamped at a position limit (whole rollout).
        max_acceleration: max over the window and all joints of |qdd| [rad/s^2].
        max_acceleration_joint: per joint max |qdd| [rad/s^2], shape (nq,).
        max_acceleration_ratio: max over joints of max |qdd_i| / acceleration limit_i [-].
        rms_acceleration: sqrt(mean of qdd^2 over the window and all joints) [rad/s^2].
        rms_acceleration_joint: per joint RMS acceleration [rad/s^2], shape (nq,).
        max_jerk: max |jerk| over the window and joints [rad/s^3].
        rms_jerk: sqrt(mean of jerk^2 over the window and all joints) [rad/s^3].
        max_velocity_ratio: max over the window and joints of |qd_i| / velocity limit_i [-].
        path_length: Euclidean joint-space length of positions 0..E [rad].
        min_clearance: minimum robot-scene signed distance over positions 0..E [m]
            (every ``clearance_stride``-th sample and the last); None when not computed.
        clearance_stride: the stride used, None when clearance was skipped.
        velocity_bound_line: velocity-only time bound of the straight start-goal line [s]
            (``task.time_bound()``).
        velocity_bound_path: velocity-only time bound [s] of the given reference path, or of
            the executed positions 0..E when no reference was given.
        reach_bound: shortest time [s] in which any controller can get from rest at the start
            to within the goal radius, obstacles ignored, velocity limits only
            (:func:`~reftraj.tasks.reach_time_bound`).
        reach_bound_acc: the same within the robot's acceleration limits [s].
        plant: the simulator plant of the rollout.
        reached_clean: the goal radius was reached and nothing collided (the paper's success).
        time_to_rest: when the robot arrived at the goal to stay there at rest [s] (the
            verifier's count when verified, else the rollout's), None if it did not.
        verified: the verifier passed the whole motion (None when not verified).
        verdict: the verifier's :class:`~reftraj.verify.Verdict` (None when skipped).
        velocity_ratio, acceleration_ratio, jerk_ratio: max |x_i| / limit_i over the whole
            motion and all joints (the verifier's; NaN when not verified).
        n_violations: limit, collision and rest violations the verifier counted (0 when not
            verified).
        rest_bound: shortest time [s] from rest to rest at the goal within the velocity and
            acceleration limits, obstacles ignored (:func:`~reftraj.tasks.rest_time_bound`).
        clearance_bound: the verifier's certified lower bound [m] on the robot-scene clearance
            along the whole motion, between the samples too (None when not verified).
    """

    task_name: str
    steps: int
    reached: bool
    time_to_goal: float | None
    success: bool
    n_collisions: int
    first_collision: int | None
    limit_hits: int
    max_acceleration: float
    max_acceleration_joint: FloatArray
    max_acceleration_ratio: float
    rms_acceleration: float
    rms_acceleration_joint: FloatArray
    max_jerk: float
    rms_jerk: float
    max_velocity_ratio: float
    path_length: float
    min_clearance: float | None
    clearance_stride: int | None
    velocity_bound_line: float
    velocity_bound_path: float
    reach_bound: float
    reach_bound_acc: float
    plant: str = "acceleration"
    reached_clean: bool = False
    time_to_rest: float | None = None
    verified: bool | None = None
    verdict: Verdict | None = None
    velocity_ratio: float = math.nan
    acceleration_ratio: float = math.nan
    jerk_ratio: float = math.nan
    n_violations: int = 0
    rest_bound: float = math.nan
    clearance_bound: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """Plain-python values (arrays as lists, None kept), e.g. for JSON or tables."""
        out: dict[str, Any] = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, np.ndarray):
                v = v.tolist()
            elif f.name == "verdict" and v is not None:
                v = v.to_dict()
            out[f.name] = v
        return out


def metrics(
    rollout: Rollout,
    task: Task,
    checker: CollisionChecker | None = None,
    reference: Path | None = None,
    clearance_stride: int | None = 1,
    verify: bool = True,
) -> Metrics:
    """Score a rollout.

    Args:
        rollout: the rollout, from :func:`reftraj.rollout.rollout` or built by hand.
        task: its task (goal, robot limits, the straight-line bound).
        checker: collision checker for the clearance; default ``task.checker``.
        reference: path [rad] whose velocity-only time bound is reported as
            ``velocity_bound_path``; None uses the executed positions.
        clearance_stride: compute the clearance at every ``stride``-th position of 0..E (the
            last always included); 1 (default) checks every sample (one distance query
            each); None skips it (``min_clearance`` is None).
        verify: run the independent verifier on the whole motion (judged by the rollout's
            plant's constraint set); False skips it (``verdict`` None, ``success`` False), for
            cheap screening such as PID tuning trials.

    Raises:
        ConfigError: a rollout, reference or stride that does not fit.
    """
    traj = rollout.trajectory
    lim = task.robot.limits
    check_nq(task.robot.nq, traj.nq, "rollout", task)
    if reference is not None:
        if not isinstance(reference, Path):
            raise ConfigError("reference must be a Path or None", input="reference")
        check_nq(task.robot.nq, reference.nq, "reference", task)
    if clearance_stride is not None and (
        isinstance(clearance_stride, bool)
        or not isinstance(clearance_stride, int | np.integer)
        or clearance_stride < 1
    ):
        raise ConfigError(
            f"clearance_stride must be an int >= 1 or None, got {clearance_stride!r}",
            input="clearance_stride",
            value=clearance_stride,
        )
    k_last = len(traj) - 1
    reached = rollout.reached_step
    if reached is not None and not (0 <= reached <= k_last):
        raise ConfigError(
            f"reached_step {reached} is outside the rollout's samples 0..{k_last}",
            input="reached_step",
            value=reached,
        )
    end = k_last if reached is None else int(reached)
    q = traj.q[: end + 1]
    acc = traj.qdd[1 : end + 1]
    jerk = traj.jerk[1 : end + 1]
    vel = traj.qd[1 : end + 1]
    n = traj.nq
    if end > 0:
        abs_acc = np.abs(acc)
        max_acc_j = abs_acc.max(axis=0)
        rms_acc_j = np.sqrt(np.mean(acc * acc, axis=0))
        rms_acc = float(np.sqrt(np.mean(acc * acc)))
        max_jerk = float(np.abs(jerk).max())
        rms_jerk = float(np.sqrt(np.mean(jerk * jerk)))
        max_vel_ratio = float(np.max(np.abs(vel) / lim.velocity))
        path_length = float(np.linalg.norm(np.diff(q, axis=0), axis=1).sum())
        executed_bound = Path(q).time_bound(lim.velocity)
    else:
        max_acc_j = np.zeros(n)
        rms_acc_j = np.zeros(n)
        rms_acc = max_jerk = rms_jerk = max_vel_ratio = path_length = executed_bound = 0.0
    min_clear: float | None = None
    if clearance_stride is not None:
        chk = checker if checker is not None else task.checker
        idx = np.unique(np.append(np.arange(0, end + 1, int(clearance_stride)), end))
        min_clear = float(min(chk.clearance(q[i]) for i in idx))
    collisions = np.asarray(rollout.collisions)
    reached_clean = reached is not None and collisions.size == 0
    verdict = None
    if verify:
        from reftraj.verify import verify as _verify

        verdict = _verify(traj, task, plant=rollout.plant, checker=checker)
    max_acc_j.setflags(write=False)
    rms_acc_j.setflags(write=False)
    return Metrics(
        task_name=task.name,
        steps=k_last,
        reached=reached is not None,
        time_to_goal=None if reached is None else reached * traj.dt,
        success=verdict is not None and verdict.ok,
        n_collisions=int(collisions.size),
        first_collision=int(collisions.min()) if collisions.size else None,
        limit_hits=int(np.asarray(rollout.limit_hits).size),
        max_acceleration=float(max_acc_j.max()),
        max_acceleration_joint=max_acc_j,
        max_acceleration_ratio=float(np.max(max_acc_j / lim.acceleration)),
        rms_acceleration=rms_acc,
        rms_acceleration_joint=rms_acc_j,
        max_jerk=max_jerk,
        rms_jerk=rms_jerk,
        max_velocity_ratio=max_vel_ratio,
        path_length=path_length,
        min_clearance=min_clear,
        clearance_stride=None if clearance_stride is None else int(clearance_stride),
        velocity_bound_line=task.time_bound(),
        velocity_bound_path=(
            reference.time_bound(lim.velocity) if reference is not None else executed_bound
        ),
        reach_bound=task.reach_time_bound(traj.dt),
        reach_bound_acc=task.reach_time_bound(traj.dt, acceleration_limited=True),
        plant=rollout.plant,
        reached_clean=reached_clean,
        time_to_rest=rollout.time_to_rest if verdict is None else verdict.time_to_rest,
        verified=None if verdict is None else verdict.ok,
        verdict=verdict,
        velocity_ratio=math.nan if verdict is None else verdict.ratios["velocity"],
        acceleration_ratio=math.nan if verdict is None else verdict.ratios["acceleration"],
        jerk_ratio=math.nan if verdict is None else verdict.ratios["jerk"],
        n_violations=0 if verdict is None else int(sum(verdict.violations.values())),
        rest_bound=task.rest_time_bound(traj.dt),
        clearance_bound=None if verdict is None else verdict.min_clearance_bound,
    )
