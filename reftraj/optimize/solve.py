"""Starts, warm starts, active collision constraints and verification of the optimizer.

One start (:func:`optimize`): from an initial motion (a Ruckig trajectory along a reference path,
a learnt rollout, any :class:`~reftraj.timing.trajectory.Trajectory` from the start to the goal),
the knots are interpolated, the ball pairs closer than ``activation`` at the evaluation points
become constraints there, IPOPT solves, and the pairs that came close in the solution are added
for another round (at most ``rounds``), warm-started from the last solution. The solution is
played on the control grid (:meth:`~reftraj.optimize.problem.Knots.to_trajectory`) and judged by
:func:`~reftraj.verify.verify` (exact Coal geometry, certified continuous collision): whatever
the NLP believes, only a verified motion counts.

Several starts (:func:`optimal_motion`): one per RRT seed (RRT + shortcut, then Ruckig blend,
as the ``rrt-ruckig-blend`` baseline builds it) and any given initial motions; the result is the
fastest verified motion among the optimized ones *and* the initial motions themselves, so it is
never slower than a verified motion it started from.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from reftraj.errors import ConfigError, PlanningError, TaskError
from reftraj.optimize.problem import (
    Knots,
    MinTimeProblem,
    OptimizeConfig,
    knots_from_trajectory,
)
from reftraj.sim import DEFAULT_PLANT
from reftraj.timing.trajectory import Trajectory
from reftraj.verify import Verdict, verify

if TYPE_CHECKING:
    from reftraj.tasks.task import Task

__all__ = [
    "SUPPORTED_PLANTS",
    "OptimumResult",
    "StartResult",
    "optimal_motion",
    "optimize",
    "ruckig_start",
]

#: Plants whose constraint sets the optimizer's motions satisfy (the jerk is not limited).
SUPPORTED_PLANTS = ("velocity", "acceleration")


@dataclass(frozen=True)
class StartResult:
    """One start of the optimizer.

    Attributes:
        source: where the initial motion came from (e.g. ``"rrt-ruckig-blend seed 0"``).
        initial_time: the initial motion's time to rest [s] (verified or not).
        initial_verified: whether the initial motion passed the verifier.
        time: the optimized motion's time to rest [s] as played (None: no solution).
        verified: whether the optimized motion passed the verifier.
        status: IPOPT's return status of the last round (or the reason there was none).
        rounds: active-set rounds run.
        iterations: IPOPT iterations over all rounds.
        constraints: collision constraints in the last round.
        solve_time: wall-clock seconds of this start (NLP building, solving, verifying).
        first_violation: the verifier's first violation of the optimized motion, if any.
        trajectory: the optimized motion (None: no solution).
        initial: the initial motion.
    """

    source: str
    initial_time: float | None
    initial_verified: bool
    time: float | None
    verified: bool
    status: str
    rounds: int
    iterations: int
    constraints: int
    solve_time: float
    first_violation: str | None = None
    trajectory: Trajectory | None = field(default=None, repr=False, compare=False)
    initial: Trajectory | None = field(default=None, repr=False, compare=False)

    def row(self) -> dict[str, Any]:
        """The scalar fields, JSON-ready."""
        return {
            "source": self.source,
            "initial_time": self.initial_time,
            "initial_verified": self.initial_verified,
            "time": self.time,
            "verified": self.verified,
            "status": self.status,
            "rounds": self.rounds,
            "iterations": self.iterations,
            "constraints": self.constraints,
            "solve_time": self.solve_time,
            "first_violation": self.first_violation,
        }


@dataclass(frozen=True)
class OptimumResult:
    """The fastest verified motion over all starts.

    Attributes:
        task: task name.
        plant: the plant the motions were verified for.
        trajectory: the fastest verified motion, optimized or initial (None: none verified).
        time: its time to rest [s] (None with it).
        source: which start gave it, and whether it is the optimized motion or the initial one.
        starts: every start, in order.
        solve_time: wall-clock seconds of all starts (reference planning included).
    """

    task: str
    plant: str
    trajectory: Trajectory | None = field(repr=False)
    time: float | None
    source: str
    starts: tuple[StartResult, ...]
    solve_time: float

    @property
    def n_verified(self) -> int:
        """Starts whose optimized motion passed the verifier."""
        return sum(s.verified for s in self.starts)

    @property
    def optimized(self) -> bool:
        """Whether the kept motion is an optimized one (not an initial motion)."""
        return self.source.endswith("optimized")

    def summary(self) -> dict[str, Any]:
        """JSON-ready facts: time, source, solve time, verified starts and every start's row."""
        return {
            "task": self.task,
            "plant": self.plant,
            "time": self.time,
            "source": self.source,
            "solve_time": self.solve_time,
            "starts": len(self.starts),
            "verified_starts": self.n_verified,
            "per_start": [s.row() for s in self.starts],
        }


def _check_plant(plant: str) -> None:
    if plant not in SUPPORTED_PLANTS:
        raise ConfigError(
            f"the optimizer makes motions for the plants {', '.join(SUPPORTED_PLANTS)}, got "
            f"{plant!r} (it does not limit the jerk)",
            input="plant",
            value=plant,
        )


def _check_endpoints(problem: MinTimeProblem) -> None:
    """Check that start and goal satisfy the NLP's own collision constraints.

    Start and goal must satisfy the NLP's own collision constraints (covering balls and the
    extra margin), else no motion can: a TaskError names the closest pair.
    """
    task = problem.task
    for what, q in (("start", task.start), ("goal", task.goal)):
        c = problem.clearances(q[None])[0]
        k = int(np.argmin(c)) if c.size else -1
        if k >= 0 and c[k] < 0.0:
            raise TaskError(
                f"task {task.name!r}: the {what} is infeasible for the optimizer: the covering "
                f"balls of {problem.pair_name(k)} are {-1000 * c[k]:.1f} mm inside the "
                f"optimizer's margin ({1000 * problem.config.margin:.1f} mm beyond the "
                "checker's, balls inflated by up to "
                f"{1000 * problem.config.inflation:.1f} mm); lower OptimizeConfig.margin or "
                "inflation",
                input=what,
                value=float(c[k]),
            )


def _check_initial(task: Task, initial: Trajectory, dt: float) -> None:
    if not isinstance(initial, Trajectory):
        raise ConfigError(
            f"initial must be a Trajectory, got {type(initial).__name__}", input="initial"
        )
    if initial.nq != task.robot.nq or abs(initial.dt - dt) > 1e-12:
        raise ConfigError(
            f"initial must have {task.robot.nq} joints and dt = {dt} s, got {initial.nq} "
            f"joints and dt = {initial.dt} s",
            input="initial",
        )
    for what, q, ref in (("start", initial.q[0], task.start), ("goal", initial.q[-1], task.goal)):
        err = float(np.max(np.abs(q - ref)))
        if err > 1e-6:
            raise ConfigError(
                f"initial must go from the task's start to its goal; its {what} is {err:.3g} "
                "rad away",
                input="initial",
                value=err,
            )


def _time(v: Verdict, traj: Trajectory) -> float:
    return v.time_to_rest if v.time_to_rest is not None else traj.duration


_BLENDS = (0.25, 0.5, 0.75, 1.0)


def _near(problem: MinTimeProblem, qs: np.ndarray, within: float) -> dict[int, np.ndarray]:
    """Row of ``qs`` -> the ball pairs whose clearance there is below ``within`` [m]."""
    c = problem.clearances(qs)
    return {p: np.flatnonzero(row < within) for p, row in enumerate(c)}


def _active(problem: MinTimeProblem, knots: Knots, within: float) -> dict[int, np.ndarray]:
    """Evaluation point -> ball pairs with clearance below ``within`` [m]."""
    return _near(problem, knots.positions(problem.evaluation_points(knots.n)), within)


def optimize(
    task: Task,
    initial: Trajectory,
    config: OptimizeConfig | None = None,
    *,
    plant: str = DEFAULT_PLANT,
    source: str = "initial",
    problem: MinTimeProblem | None = None,
) -> StartResult:
    """Optimize one initial motion into a minimum-time rest-to-rest motion (module notes).

    Args:
        task: the task.
        initial: a motion from ``task.start`` to ``task.goal`` sampled at ``config.dt``.
        config: settings (default :class:`OptimizeConfig()`).
        plant: the plant to verify for (``"acceleration"`` or ``"velocity"``).
        source: a label for the start.
        problem: a :class:`MinTimeProblem` of this task to reuse (built otherwise).

    Returns:
        The start's result; IPOPT not converging is a result (its status named), not an error.

    Raises:
        ConfigError: a bad initial motion or plant.
        TaskError: the start or goal is infeasible for the optimizer's collision model.
        CollisionModelError: a shape the optimizer cannot express.
    """
    cfg = config or OptimizeConfig()
    _check_plant(plant)
    _check_initial(task, initial, cfg.dt)
    t0 = time.perf_counter()
    prob = problem if problem is not None else MinTimeProblem(task, cfg)
    _check_endpoints(prob)
    v0 = verify(initial, task, plant, clearance=False)
    t_init = _time(v0, initial)
    n = cfg.n_segments(initial.duration)
    guess = knots_from_trajectory(initial, n)
    h_max = 1.5 * max(initial.duration, cfg.dt) / n
    active = _active(prob, guess, cfg.activation)
    status, iters, rounds, n_con = "not solved", 0, 0, 0
    best: tuple[float, Trajectory] | None = None
    last: tuple[Trajectory, Verdict] | None = None
    points = prob.evaluation_points(n)
    for rounds in range(1, cfg.rounds + 1):  # noqa: B007 - reported
        new, status, _ok, it = prob.solve(guess, active, h_max)
        iters += it
        n_con = sum(a.size for a in active.values())
        if not np.all(np.isfinite(new.q)):
            break
        traj = new.to_trajectory(task.start, task.goal, cfg.dt)
        v = verify(traj, task, plant, clearance=False)
        last = (traj, v)
        if v.ok and (best is None or _time(v, traj) < best[0]):
            best = (_time(v, traj), traj)
        # the pairs that come close anywhere between the start of the round and its solution
        # (not only at the solution: a solve that cut through an obstacle is redone from the
        # same start with those pairs, instead of being pushed out from inside)
        p0, p1 = guess.positions(points), new.positions(points)
        added = False
        for s in _BLENDS:
            near = _near(prob, p0 + s * (p1 - p0), 0.5 * cfg.activation)
            for p, idx in near.items():
                extra = np.setdiff1d(idx, active[p])
                if extra.size:
                    active[p] = np.union1d(active[p], extra)
                    added = True
        if not added:
            break
    elapsed = time.perf_counter() - t0
    if best is not None:
        return StartResult(
            source, t_init, v0.ok, best[0], True, status, rounds, iters, n_con, elapsed,
            None, best[1], initial,
        )  # fmt: skip
    if last is None:
        return StartResult(
            source, t_init, v0.ok, None, False, status, rounds, iters, n_con, elapsed,
            None, None, initial,
        )  # fmt: skip
    traj, v = last
    fv = None if v.first_violation is None else v.first_violation.message
    return StartResult(
        source, t_init, v0.ok, _time(v, traj), False, status, rounds, iters, n_con, elapsed,
        fv, traj, initial,
    )  # fmt: skip


def ruckig_start(task: Task, seed: int, mode: str = "blend", dt: float = 0.0035) -> Trajectory:
    """The initial motion of RRT seed ``seed``.

    RRT + shortcut (:func:`plan_reference` with ``numpy.random.default_rng(seed)``),
    time-parameterized by Ruckig in ``mode``, as the ``rrt-ruckig-*`` baselines build it.

    Raises:
        PlanningError: the planner or Ruckig failed.
    """
    from reftraj.planning.reference import plan_reference
    from reftraj.timing.ruckig import TimingConfig, time_parameterize

    ref = plan_reference(task, np.random.default_rng(seed))
    res = time_parameterize(
        ref.path, task.robot.limits, TimingConfig(mode=mode, dt=dt), checker=task.checker
    )
    return res.trajectory


def optimal_motion(
    task: Task,
    seeds: Sequence[int] = (0, 1, 2),
    initial: Sequence[Trajectory] = (),
    config: OptimizeConfig | None = None,
    *,
    plant: str = DEFAULT_PLANT,
    mode: str = "blend",
) -> OptimumResult:
    """The fastest verified rest-to-rest motion over several starts (module notes).

    Args:
        task: the task.
        seeds: RRT seeds; each gives a Ruckig (``mode``) motion along its shortcut path.
        initial: more initial motions (e.g. a learnt policy's verified rollout).
        config: settings (default :class:`OptimizeConfig()`).
        plant: the plant to verify for (``"acceleration"`` or ``"velocity"``).
        mode: Ruckig's timing mode of the seeded starts (``"blend"`` or ``"stop"``).

    Returns:
        The result: ``trajectory`` None when no motion, optimized or initial, was verified
        (each start's status says why).

    Raises:
        ConfigError, TaskError, CollisionModelError: as :func:`optimize`.
    """
    cfg = config or OptimizeConfig()
    _check_plant(plant)
    t0 = time.perf_counter()
    prob = MinTimeProblem(task, cfg)
    _check_endpoints(prob)
    starts: list[StartResult] = []
    for seed in seeds:
        src = f"rrt-ruckig-{mode} seed {seed}"
        t1 = time.perf_counter()
        try:
            init = ruckig_start(task, int(seed), mode, cfg.dt)
        except PlanningError as exc:
            starts.append(
                StartResult(src, None, False, None, False, f"no start: {exc}", 0, 0, 0,
                            time.perf_counter() - t1)
            )  # fmt: skip
            continue
        starts.append(optimize(task, init, cfg, plant=plant, source=src, problem=prob))
    for i, init in enumerate(initial):
        starts.append(optimize(task, init, cfg, plant=plant, source=f"initial {i}", problem=prob))
    best: tuple[float, str, Trajectory] | None = None
    for s in starts:
        for ok, t, traj, what in (
            (s.verified, s.time, s.trajectory, "optimized"),
            (s.initial_verified, s.initial_time, s.initial, "initial"),
        ):
            if ok and t is not None and traj is not None and (best is None or t < best[0]):
                best = (t, f"{s.source}, {what}", traj)
    return OptimumResult(
        task.name,
        plant,
        None if best is None else best[2],
        None if best is None else best[0],
        "none verified" if best is None else best[1],
        tuple(starts),
        time.perf_counter() - t0,
    )
