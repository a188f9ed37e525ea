"""The finisher: every motion ends exactly at the goal, at rest, within the limits.

:func:`finish` chooses the switch step: it rolls the controller out once, computes the Ruckig
duration from every state of the rollout, and keeps the earliest total time ``k dt + T_k`` whose
finisher is collision-free, within the position limits and continues the history within the
limits, and whose inner part up to ``k`` was collision-free.

The motion to rest is :mod:`reftraj.control.rest`'s (:class:`RestPlanner`,
:func:`ruckig_to_rest`, the hand-over state and why it stays within the limits), played after
the inner controller by :mod:`reftraj.control.handover`'s :class:`Handover`; both are
re-exported here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from reftraj.control.controller import Controller
from reftraj.control.handover import Handover, SwitchRule
from reftraj.control.rest import DEFAULT_JERK_RAMP, RestPlanner, ruckig_to_rest
from reftraj.errors import ConfigError, PlanningError
from reftraj.timing.trajectory import Trajectory

if TYPE_CHECKING:
    from reftraj.collision import CollisionChecker
    from reftraj.rollout import Rollout
    from reftraj.sim import KinematicSim
    from reftraj.tasks.task import Task


FloatArray = NDArray[np.float64]


__all__ = [
    "DEFAULT_JERK_RAMP",
    "FinishResult",
    "Handover",
    "RestPlanner",
    "SwitchRule",
    "check_finisher",
    "finish",
    "ruckig_to_rest",
]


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


def check_finisher(
    planner: RestPlanner,
    checker: CollisionChecker,
    k: int,
    history: Trajectory,
    goal: FloatArray,
) -> Trajectory | str:
    """The finisher from sample k of ``history`` or why there is none.

    The motion to rest at ``goal`` [rad] that ``planner`` plans from sample ``k``'s state
    (within the limits across the hand-over), or the reason it fails: Ruckig finds none, a limit
    breaks, or it collides (``checker.path_free`` along its samples).
    """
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
        res = checked[k] = check_finisher(planner, task.checker, k, history, goal)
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
                res = check_finisher(planner, task.checker, entry, history, goal)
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
