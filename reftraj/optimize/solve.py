"""Starts, warm starts, active collision constraints and verification of the optimizer.

One start (:func:`optimize`): from an initial motion (a Ruckig trajectory along a reference path,
a learnt rollout, any :class:`~reftraj.timing.trajectory.Trajectory` from the start to the goal),
the knots are interpolated, the ball pairs closer than ``activation`` at the evaluation points
become constraints there, IPOPT solves, and the pairs that came close in the solution are added
for another round (at most ``rounds``), from the same warm start. The solution is
played on the control grid (:meth:`~reftraj.optimize.problem.Knots.to_trajectory`) and judged by
:func:`~reftraj.verify.verify` (exact Coal geometry, certified continuous collision): whatever
the NLP believes, only a verified motion counts.

Several starts (:func:`optimal_motion`): on the acceleration plant, first the motions that attain
the obstacle-free lower bound on the time to rest (:mod:`~reftraj.optimize.direct`; one that
verifies is the optimum and ends the search before any NLP is built); then one per RRT seed (RRT +
shortcut, then Ruckig blend, as the ``rrt-ruckig-blend`` baseline builds it) and any given initial
motions; the result is the fastest verified motion among the optimized ones *and* the initial
motions themselves, so it is never slower than a verified motion it started from. With
``share_best`` (the default) the starts share the fastest time verified so far (across the
processes with ``jobs``): a start whose round is not verified and no faster ends there instead of
running more rounds, when the next round would go on from that round's solution (a shallow
miss; after a deep one the next round starts again from the warm start, and runs); and once a
motion at the lower bound is verified the remaining starts are skipped (``config.direct``).
"""

from __future__ import annotations

import itertools
import math
import multiprocessing as mp
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from reftraj.errors import CollisionModelError, ConfigError, PlanningError, TaskError
from reftraj.learners._state import check_int
from reftraj.optimize.direct import bound_motions, rest_bound, sampled_bound_motions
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

#: Plants whose constraint sets the optimizer's motions satisfy ("jerk": with the jerk-limited
#: transcription, :class:`MinTimeProblem` ``jerk=True``).
SUPPORTED_PLANTS = ("velocity", "acceleration", "jerk")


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
        cpu_time: CPU seconds of this start's process (the same work as ``solve_time``; on a
            shared machine the figure that does not depend on the load).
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
    cpu_time: float = 0.0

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
            "cpu_time": self.cpu_time,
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
        cpu_time: CPU seconds of all starts (planning included; summed over the processes
            when the starts ran in parallel).
        jobs: processes the starts ran in.
        bound: the obstacle-free lower bound on the time to rest [s] on this plant
            (:func:`~reftraj.optimize.direct.rest_bound`; None: the plant has none).
        bound_motions: how many motions at that bound were tried before the starts (the
            four of :func:`~reftraj.optimize.direct.bound_motions`, then up to
            ``config.bound_samples(bound)`` sampled ones; 0 with ``config.direct`` False).
    """

    task: str
    plant: str
    trajectory: Trajectory | None = field(repr=False)
    time: float | None
    source: str
    starts: tuple[StartResult, ...]
    solve_time: float
    cpu_time: float = 0.0
    jobs: int = 1
    bound: float | None = None
    bound_motions: int = 0

    @property
    def n_verified(self) -> int:
        """Starts whose optimized motion passed the verifier."""
        return sum(s.verified for s in self.starts)

    @property
    def optimized(self) -> bool:
        """Whether the kept motion is not an initial motion (IPOPT's solution, a bound motion)."""
        return self.trajectory is not None and not self.source.endswith(", initial")

    @property
    def at_bound(self) -> bool:
        """Whether the kept motion attains the lower bound: it is provably the optimum."""
        return self.time is not None and self.bound is not None and self.time <= self.bound + _AT

    def summary(self) -> dict[str, Any]:
        """JSON-ready facts: time, source, optimized, solve time, verified starts, each start."""
        return {
            "task": self.task,
            "plant": self.plant,
            "time": self.time,
            "source": self.source,
            "optimized": self.optimized,
            "bound": self.bound,
            "at_bound": self.at_bound,
            "bound_motions": self.bound_motions,
            "solve_time": self.solve_time,
            "cpu_time": self.cpu_time,
            "jobs": self.jobs,
            "starts": len(self.starts),
            "verified_starts": self.n_verified,
            "per_start": [s.row() for s in self.starts],
        }


def _check_plant(plant: str, problem: MinTimeProblem | None = None) -> None:
    if plant not in SUPPORTED_PLANTS:
        raise ConfigError(
            f"plant must be one of {', '.join(SUPPORTED_PLANTS)}, got {plant!r}",
            input="plant",
            value=plant,
        )
    if problem is not None and problem.jerk != (plant == "jerk"):
        raise ConfigError(
            f"problem was built with jerk={problem.jerk}, which does not fit the plant "
            f"{plant!r} (expected jerk={plant == 'jerk'})",
            input="problem",
            value=plant,
        )


def _check_endpoints(problem: MinTimeProblem) -> None:
    """Check that start and goal satisfy the NLP's own collision constraints.

    Else no motion can. A TaskError names the closest pair; a CollisionModelError when that
    pair has a robot geometry covered by the balls around its convex pieces (a convex hull, box
    or cylinder, :mod:`~reftraj.optimize.cover`: the cover, which reaches up to ~3 cm beyond a
    flat face, not the margins, is what does not fit there).
    """
    task = problem.task
    for what, q in (("start", task.start), ("goal", task.goal)):
        c = problem.clearances(q[None])[0]
        k = int(np.argmin(c)) if c.size else -1
        if k < 0 or c[k] >= 0.0:
            continue
        enclosed = [g for g in problem.pair_geometries(k) if problem.spheres.enclosed[g]]
        if enclosed:
            name = problem.spheres.geometry_names[enclosed[0]]
            raise CollisionModelError(
                f"task {task.name!r}: at the {what}, the balls the optimizer covers robot "
                f"geometry {name!r} with (a convex hull, box or cylinder) are "
                f"{-1000 * c[k]:.1f} mm inside its margin ({problem.pair_name(k)}): the "
                "optimizer cannot express this robot closely enough here (model the link with "
                "capsules, or give it more room)",
                input=name,
                value=float(c[k]),
            )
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
_AT = 1e-9  # [s] a time to rest this close to the lower bound attains it
_APART = 1e-7  # [m] a pair this far inside its margin at a solution counts as violated


def _near(problem: MinTimeProblem, qs: np.ndarray, within: float) -> dict[int, np.ndarray]:
    """Row of ``qs`` -> the ball pairs whose clearance there is below ``within`` [m]."""
    c = problem.clearances(qs)
    return {p: np.flatnonzero(row < within) for p, row in enumerate(c)}


def _add_swept(
    problem: MinTimeProblem,
    active: dict[int, np.ndarray],
    p0: np.ndarray,
    p1: np.ndarray,
    within: float,
) -> bool:
    """Add to ``active`` the pairs closer than ``within`` [m] anywhere between two motions.

    ``p0``, ``p1``: the configurations of the evaluation points (P, nq) of two motions; the
    pairs are looked for at blends of the two. Returns whether any pair was added.
    """
    added = False
    for s in _BLENDS:
        added |= _merge(active, _near(problem, p0 + s * (p1 - p0), within))
    return added


def _active(problem: MinTimeProblem, knots: Knots, within: float) -> dict[int, np.ndarray]:
    """Evaluation point -> ball pairs with clearance below ``within`` [m]."""
    return _near(problem, knots.positions(problem.evaluation_points(knots.n)), within)


def _played_inside(
    problem: MinTimeProblem, knots: Knots, traj: Trajectory
) -> tuple[dict[int, np.ndarray], float]:
    """The ball pairs inside their margin on the played motion, at the evaluation points.

    ``traj``: ``knots`` as played (:meth:`Knots.to_trajectory`). Each control-grid sample lies
    at a solution time ``k T / K``; the pairs inside their margin there are given to the
    evaluation points on either side of it and one beyond each (the motion of the next round
    moves a little in time). Returns ``{point: pairs}`` and the smallest clearance [m] on the
    grid.
    """
    c = problem.clearances(traj.q)
    m = problem.config.samples_per_segment
    last = knots.n * m  # index of the last evaluation point
    k_last = max(traj.q.shape[0] - 1, 1)
    out: dict[int, np.ndarray] = {}
    for k in np.flatnonzero((c < -_APART).any(axis=1)):
        u = k / k_last * last  # the sample's place among the evaluation points
        pairs = np.flatnonzero(c[k] < -_APART)
        for p in range(max(math.floor(u) - 1, 0), min(math.ceil(u) + 1, last) + 1):
            out[p] = np.union1d(out.get(p, pairs[:0]), pairs)
    return out, float(np.min(c, initial=np.inf))


def _merge(active: dict[int, np.ndarray], found: dict[int, np.ndarray]) -> bool:
    """Add ``found``'s (point, pairs) to ``active``; whether any was new."""
    added = False
    for p, idx in found.items():
        extra = np.setdiff1d(idx, active[p])
        if extra.size:
            active[p] = np.union1d(active[p], extra)
            added = True
    return added


def optimize(
    task: Task,
    initial: Trajectory,
    config: OptimizeConfig | None = None,
    *,
    plant: str = DEFAULT_PLANT,
    source: str = "initial",
    problem: MinTimeProblem | None = None,
    known_best: Callable[[], float] | None = None,
) -> StartResult:
    """Optimize one initial motion into a minimum-time rest-to-rest motion (module notes).

    Args:
        task: the task.
        initial: a motion from ``task.start`` to ``task.goal`` sampled at ``config.dt``.
        config: settings (default :class:`OptimizeConfig()`).
        plant: the plant to verify for (:data:`SUPPORTED_PLANTS`; ``"jerk"`` optimizes with
            the jerk-limited transcription).
        source: a label for the start.
        problem: a :class:`MinTimeProblem` of this task to reuse (built otherwise).
        known_best: the fastest time to rest [s] verified elsewhere so far (e.g. by other
            starts; ``inf``: none), read after each round; with ``config.share_best`` a round
            whose motion is not verified and not faster than it, or than the initial motion
            if that is verified, ends the start (its status says so).

    Returns:
        The start's result; IPOPT not converging is a result (its status named), not an error.

    Raises:
        ConfigError: a bad initial motion or plant.
        TaskError: the start or goal is infeasible for the optimizer's collision model.
        CollisionModelError: a shape the optimizer cannot express.
    """
    cfg = config or OptimizeConfig()
    _check_plant(plant, problem)
    _check_initial(task, initial, cfg.dt)
    t0, c0 = time.perf_counter(), time.process_time()
    prob = problem if problem is not None else MinTimeProblem(task, cfg, jerk=plant == "jerk")
    _check_endpoints(prob)
    v0 = verify(initial, task, plant, clearance=False)
    t_init = _time(v0, initial)
    n = cfg.n_segments(initial.duration, prob.jerk)
    guess = knots_from_trajectory(initial, n, jerk=prob.jerk)
    h_max = 1.5 * max(initial.duration, cfg.dt) / n
    active = _active(prob, guess, cfg.activation)
    status, iters, rounds, n_con = "not solved", 0, 0, 0
    best: tuple[float, Trajectory] | None = None
    last: tuple[Trajectory, Verdict] | None = None
    points = prob.evaluation_points(n)
    budget, start = cfg.rounds, guess
    bound = rest_bound(task, plant, cfg.dt)
    while rounds < budget:
        shared = math.inf if known_best is None else known_best()
        if _bound_reached(bound, cfg, min(t_init if v0.ok else math.inf, shared)):
            status = "skipped: a motion at the lower bound is verified"
            break
        rounds += 1
        new, status, _ok, it = prob.solve(start, active, h_max)
        iters += it
        n_con = sum(a.size for a in active.values())
        if not np.all(np.isfinite(new.q)):
            break
        traj = new.to_trajectory(task.start, task.goal, cfg.dt)
        v = verify(traj, task, plant, clearance=False)
        last = (traj, v)
        if v.ok and (best is None or _time(v, traj) < best[0]):
            best = (_time(v, traj), traj)
        # a verified motion ends the start: more rounds only add constraints (their optimum
        # is no faster near this one) and each costs a build and a solve; so does a solution
        # that keeps every ball pair apart at every evaluation point and on the played grid
        # (a KKT point of the NLP with all the pairs: the others are inactive there)
        p0, p1 = start.positions(points), new.positions(points)
        c1 = prob.clearances(p1)
        played, c_grid = _played_inside(prob, new, traj)
        depth = -min(float(np.min(c1, initial=np.inf)), c_grid)
        if v.ok or depth <= _APART:
            break
        # a next round that goes on from this solution only adds constraints there: it is not
        # expected to be faster, so one no faster than a verified motion ends the start. After
        # a deep miss the next round starts again from the warm start with the pairs found, a
        # different solve of a nonconvex problem whose optimum this round does not bound
        # (bookshelf-6, RRT seed 4: round 1 at 2.275 s, through a board; round 3 verified at
        # 0.350 s, from a 1.827 s start)
        deep = depth > cfg.restart_depth
        if cfg.share_best and not deep and rounds < cfg.rounds + cfg.extra_rounds:
            floor = min(
                t_init if v0.ok else math.inf, math.inf if known_best is None else known_best()
            )
            t_round = _time(v, traj)
            if t_round >= floor - 1e-9:
                status += (
                    f" (start ended: round {rounds} not verified at {t_round:.4f} s, no faster "
                    f"than {floor:.4f} s verified)"
                )
                break
        # else the pairs that come close anywhere between the start of the round and its
        # solution (not only at the solution: a solve that cut through an obstacle is redone
        # from the same start with those pairs, instead of being pushed out from inside), and
        # those inside their margin on the played motion; pairs found inside their margin
        # that were not constrained there earn the start another round (up to extra_rounds)
        inside = {p: np.flatnonzero(row < -_APART) for p, row in enumerate(c1)}
        for p, idx in played.items():
            inside[p] = np.union1d(inside[p], idx)
        fresh = any(np.setdiff1d(idx, active[p]).size for p, idx in inside.items())
        added = _add_swept(prob, active, p0, p1, 0.5 * cfg.activation)
        added |= _merge(active, played)
        if not added:
            break
        if fresh and rounds == budget and budget < cfg.rounds + cfg.extra_rounds:
            budget += 1
        # a shallow miss goes on from the solution (or from IPOPT's iterate, when it stopped
        # at its CPU or iteration limit); a deeper one starts again from the warm start with
        # the pairs found (going on from a deep iterate after a limit stop was measured on
        # ur5-bookshelf-1: 1.2 s at the stop, 2.1 s and unverified after one more round)
        start = guess if deep else new
    elapsed, cpu = time.perf_counter() - t0, time.process_time() - c0
    if best is not None:
        return StartResult(
            source, t_init, v0.ok, best[0], True, status, rounds, iters, n_con, elapsed,
            None, best[1], initial, cpu,
        )  # fmt: skip
    if last is None:
        return StartResult(
            source, t_init, v0.ok, None, False, status, rounds, iters, n_con, elapsed,
            None, None, initial, cpu,
        )  # fmt: skip
    traj, v = last
    fv = None if v.first_violation is None else v.first_violation.message
    return StartResult(
        source, t_init, v0.ok, _time(v, traj), False, status, rounds, iters, n_con, elapsed,
        fv, traj, initial, cpu,
    )  # fmt: skip


def _bound_reached(bound: float | None, cfg: OptimizeConfig, verified: float) -> bool:
    """Whether a ``verified`` time to rest [s] attains the lower ``bound`` (with ``cfg.direct``).

    ``bound`` None: the plant has no bound.
    """
    return cfg.direct and bound is not None and verified <= bound + _AT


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


#: What the worker processes of :func:`optimal_motion` inherit (set before they fork: a Task
#: does not pickle): task, config, plant, mode, problem, best (the shared :class:`_Best`).
_FORKED: dict[str, Any] = {}


class _Best:
    """The fastest time to rest [s] verified so far by the starts, in shared memory.

    Created before the worker processes fork, so that they all read and lower the same value.
    """

    def __init__(self, ctx: Any) -> None:
        self._value = ctx.Value("d", math.inf)

    def get(self) -> float:
        """The fastest verified time so far (``inf``: none)."""
        return float(self._value.value)

    def lower(self, t: float) -> None:
        """Lower the value to ``t`` [s], a verified time, if it is faster."""
        with self._value.get_lock():
            self._value.value = min(self._value.value, t)

    def offer(self, res: StartResult) -> None:
        """Lower the value to ``res``'s verified times (optimized or initial)."""
        for ok, t in ((res.verified, res.time), (res.initial_verified, res.initial_time)):
            if ok and t is not None:
                self.lower(t)


def _run_start(job: tuple[str, int | Trajectory, str]) -> StartResult:
    """One start of :func:`optimal_motion` with what :data:`_FORKED` holds.

    ``job``: ``("seed", seed, source)`` (planned here) or ``("initial", motion, source)``.
    """
    task, cfg, plant, mode, prob, bound = (
        _FORKED[k] for k in ("task", "cfg", "plant", "mode", "prob", "bound")
    )
    best: _Best = _FORKED["best"]
    kind, what, src = job
    if kind == "initial":
        assert isinstance(what, Trajectory)
        res = optimize(task, what, cfg, plant=plant, source=src, problem=prob, known_best=best.get)
        best.offer(res)
        return res
    t1, c1 = time.perf_counter(), time.process_time()
    if _bound_reached(bound, cfg, best.get()):
        skipped = "skipped: a motion at the lower bound is verified"
        return StartResult(src, None, False, None, False, skipped, 0, 0, 0, 0.0)
    try:
        init = ruckig_start(task, int(what), mode, cfg.dt)  # type: ignore[arg-type]
    except PlanningError as exc:
        return StartResult(
            src, None, False, None, False, f"no start: {exc}", 0, 0, 0,
            time.perf_counter() - t1, cpu_time=time.process_time() - c1,
        )  # fmt: skip
    res = optimize(task, init, cfg, plant=plant, source=src, problem=prob, known_best=best.get)
    best.offer(res)
    # planning included
    return replace(res, solve_time=time.perf_counter() - t1, cpu_time=time.process_time() - c1)


def optimal_motion(
    task: Task,
    seeds: Sequence[int] = (0, 1, 2),
    initial: Sequence[Trajectory] = (),
    config: OptimizeConfig | None = None,
    *,
    plant: str = DEFAULT_PLANT,
    mode: str = "blend",
    jobs: int = 1,
) -> OptimumResult:
    """The fastest verified rest-to-rest motion over several starts (module notes).

    Args:
        task: the task.
        seeds: RRT seeds; each gives a Ruckig (``mode``) motion along its shortcut path.
        initial: more initial motions (e.g. a learnt policy's verified rollout).
        config: settings (default :class:`OptimizeConfig()`).
        plant: the plant to verify for (:data:`SUPPORTED_PLANTS`; ``"jerk"`` optimizes with
            the jerk-limited transcription).
        mode: Ruckig's timing mode of the seeded starts (``"blend"`` or ``"stop"``).
        jobs: run the starts (planning included) in this many forked processes, >= 1 (the
            same motion is kept; with ``config.share_best``, which starts end after a round
            that another start's verified time made pointless can depend on the order the
            processes finish in; 1, or no ``fork`` start method: in this process, in order).

    Returns:
        The result: ``trajectory`` None when no motion, optimized or initial, was verified
        (each start's status says why).

    Raises:
        ConfigError, TaskError, CollisionModelError: as :func:`optimize`.
    """
    cfg = config or OptimizeConfig()
    _check_plant(plant)
    jobs = check_int(jobs, "jobs", 1)
    t0, c0 = time.perf_counter(), time.process_time()
    bound = rest_bound(task, plant, cfg.dt)
    # the bound motions: one that verifies at the bound is the optimum (no NLP built); one
    # that verifies slower (the straight line, when two joints limit) competes as a motion
    found: list[tuple[float, str, Trajectory]] = []
    motions = bound_motions(task, cfg.dt) if cfg.direct and bound is not None else ()
    tried = 0
    samples = cfg.bound_samples(bound) if motions and bound is not None else 0
    for name, motion in itertools.chain(motions, sampled_bound_motions(task, samples, cfg.dt)):
        tried += 1
        if task.checker.any_in_collision(motion.q[::4]):  # a cheap screen before the judge
            continue
        v = verify(motion, task, plant, clearance=False)
        if not v.ok:
            continue
        found.append((_time(v, motion), f"bound motion {name}", motion))
        if bound is not None and found[-1][0] <= bound + _AT:
            return OptimumResult(
                task.name, plant, motion, found[-1][0], found[-1][1], (),
                time.perf_counter() - t0, time.process_time() - c0, 1, bound, tried,
            )  # fmt: skip
    prob = MinTimeProblem(task, cfg, jerk=plant == "jerk")
    _check_endpoints(prob)
    work: list[tuple[str, int | Trajectory, str]] = [
        ("seed", int(seed), f"rrt-ruckig-{mode} seed {seed}") for seed in seeds
    ]
    work += [("initial", init, f"initial {i}") for i, init in enumerate(initial)]
    if cfg.direct_start and motions:
        work.insert(0, ("initial", dict(motions)["sync"], "bound motion sync"))
    fork = "fork" in mp.get_all_start_methods()
    ctx = mp.get_context("fork" if fork else None)
    shared = _Best(ctx)
    for t_found, _, _ in found:
        shared.lower(t_found)
    _FORKED.update(task=task, cfg=cfg, plant=plant, mode=mode, prob=prob, bound=bound, best=shared)
    try:
        jobs = min(jobs, len(work)) if fork else 1
        if jobs > 1:
            with ProcessPoolExecutor(max_workers=jobs, mp_context=ctx) as ex:
                starts = list(ex.map(_run_start, work))
        else:
            starts = [_run_start(job) for job in work]
    finally:
        _FORKED.clear()
    best: tuple[float, str, Trajectory] | None = min(found, key=lambda f: f[0], default=None)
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
        (time.process_time() - c0) + (sum(s.cpu_time for s in starts) if jobs > 1 else 0.0),
        max(jobs, 1),
        bound,
        tried,
    )
