"""Our RRT-Connect (+ shortcutting) against OMPL's RRTConnect on the seven paper tasks.

Both planners use the same collision checker: OMPL gets it as its state validity checker and as
its motion validator (``checker.segment_free``, i.e. every segment checked at the checker's
resolution, exactly as our planner's returned paths are), and the same step (OMPL's "range").
Ours additionally returns the straight segment when it is free (BookShelf 1, OpenComputer) and
grows its trees with lazy, coarser edge checks (see ``reftraj.planning.rrt``).

Usage (from the repository root)::

    python benchmarks/ompl_compare.py [--seeds 20] [--time-limit 5] [--threads N] [--no-ompl]
                                      [--refine N] [--tasks bookshelf-1,...]

Prints, per task, median and 95th percentile of our planning, shortcut and total times, the
path lengths before and after shortcutting, OMPL's planning time and path length, and the ratio
of our planning time to OMPL's. Needs the ``ompl`` package (``pip install ompl``, the ``ompl``
extra) for the OMPL columns.
"""

from __future__ import annotations

import argparse
import gc
import time
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from reftraj.collision import CollisionChecker
from reftraj.errors import PlanningError
from reftraj.limits import as_vector
from reftraj.planning import Path, RRTConfig, ShortcutConfig, plan, shortcut
from reftraj.tasks import available_tasks, make_task

if TYPE_CHECKING:
    from reftraj.tasks import Task

TASKS = available_tasks()


def quiet_seeded(seed: int = 1) -> None:
    """OMPL's log set to warnings and its RNG seeded (before its first plan in the process:
    later, OMPL logs an error and keeps its seed).

    Raises:
        ImportError: the ``ompl`` package is not installed.
    """
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_WARN)
    ou.RNG.setSeed(seed)


def plan_ompl(
    checker: CollisionChecker,
    start: ArrayLike,
    goal: ArrayLike,
    time_limit: float,
    *,
    step_size: float = RRTConfig().step_size,
) -> Path | None:
    """Plan with OMPL's RRTConnect using our checker; None when no exact solution was found.

    See :func:`plan_ompl_timed` for the arguments.
    """
    return plan_ompl_timed(checker, start, goal, time_limit, step_size=step_size)[0]


def plan_ompl_timed(
    checker: CollisionChecker,
    start: ArrayLike,
    goal: ArrayLike,
    time_limit: float,
    *,
    step_size: float = RRTConfig().step_size,
) -> tuple[Path | None, float]:
    """Plan with OMPL's RRTConnect using our checker; also OMPL's own solve time [s]
    (``getLastPlanComputationTime``, without building the space and the planner).

    Args:
        checker: our collision checker; its robot's position limits bound the state space.
        start: start joint positions [rad], shape (nq,).
        goal: goal joint positions [rad], shape (nq,).
        time_limit: OMPL's planning time limit [s].
        step_size: RRTConnect's range [rad] (default: our planner's default step).

    Returns:
        The raw (not simplified) path, start and goal exact, or None; and the solve time [s].

    Raises:
        ImportError: the ``ompl`` package is not installed.
    """
    from ompl import base as ob
    from ompl import geometric as og

    nq = checker.robot.nq
    q0, q1 = as_vector(start, nq, "start"), as_vector(goal, nq, "goal")
    lower, upper = checker.robot.limits.lower, checker.robot.limits.upper
    space = ob.RealVectorStateSpace(nq)
    bounds = ob.RealVectorBounds(nq)
    for i in range(nq):
        bounds.setLow(i, float(lower[i]))
        bounds.setHigh(i, float(upper[i]))
    space.setBounds(bounds)
    setup = og.SimpleSetup(space)
    si = setup.getSpaceInformation()

    def to_array(state: object) -> np.ndarray:
        return np.fromiter((state[i] for i in range(nq)), float, nq)  # type: ignore[index]

    def valid(state: object) -> bool:
        return not checker.collides_unchecked(to_array(state))

    class MotionValidator(ob.MotionValidator):
        def checkMotion(self, s1: object, s2: object) -> bool:
            return checker.segment_free(to_array(s1), to_array(s2))

    setup.setStateValidityChecker(valid)
    validator = MotionValidator(si)
    si.setMotionValidator(validator)
    s_start, s_goal = space.allocState(), space.allocState()
    for i in range(nq):
        s_start[i] = float(q0[i])
        s_goal[i] = float(q1[i])
    setup.setStartAndGoalStates(s_start, s_goal)
    planner = og.RRTConnect(si)
    planner.setRange(float(step_size))
    setup.setPlanner(planner)
    solved = setup.solve(float(time_limit))
    solve_time = float(setup.getLastPlanComputationTime())
    path = None
    if solved and setup.haveExactSolutionPath():
        sol = setup.getSolutionPath()
        path = Path(np.array([to_array(sol.getState(k)) for k in range(sol.getStateCount())]))
    del setup, planner, validator, si, space
    gc.collect()
    return path, solve_time


def _stats(values: list[float]) -> tuple[float, float]:
    arr = np.asarray(values, dtype=float)
    return float(np.median(arr)), float(np.percentile(arr, 95))


def _bench_task(
    task: Task,
    checker: CollisionChecker,
    seeds: int,
    time_limit: float,
    ompl: bool,
    refine: int = 0,
) -> tuple[dict[str, list[float]], int, int]:
    rrt_cfg = RRTConfig(max_time=time_limit)
    sc_cfg = ShortcutConfig(refine=refine)
    row: dict[str, list[float]] = {
        k: []
        for k in ("plan", "short", "total", "len0", "len1", "n0", "n1", "ompl", "osolve", "olen")
    }
    fails = 0
    checker.in_collision_batch(np.tile(task.start, (4, 1)))  # build the thread pool first
    for seed in range(seeds):
        rng = np.random.default_rng(seed)
        try:
            res = plan(checker, task.start, task.goal, rng, rrt_cfg)
        except PlanningError:
            fails += 1
            continue
        t0 = time.perf_counter()
        short = shortcut(res.path, checker, rng, sc_cfg, input_free=True)
        t_short = time.perf_counter() - t0
        assert checker.path_free(short)
        row["plan"].append(res.planning_time)
        row["short"].append(t_short)
        row["total"].append(res.planning_time + t_short)
        row["len0"].append(res.path.length())
        row["len1"].append(short.length())
        row["n0"].append(len(res.path))
        row["n1"].append(len(short))
    ompl_fails = 0
    if ompl:
        for _ in range(seeds):
            t0 = time.perf_counter()
            p, solve_time = plan_ompl_timed(checker, task.start, task.goal, time_limit)
            if p is None:
                ompl_fails += 1
                continue
            assert checker.path_free(p)
            row["ompl"].append(time.perf_counter() - t0)
            row["osolve"].append(solve_time)
            row["olen"].append(p.length())
    return row, fails, ompl_fails


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--time-limit", type=float, default=5.0, help="[s] per plan")
    parser.add_argument("--threads", type=int, default=None, help="checker threads")
    parser.add_argument("--no-ompl", action="store_true")
    parser.add_argument("--refine", type=int, default=0, help="ShortcutConfig.refine")
    parser.add_argument("--tasks", default=",".join(TASKS))
    args = parser.parse_args(argv)
    ompl = not args.no_ompl
    if ompl:
        quiet_seeded()
    print(
        "| task | ours plan med / p95 [ms] | shortcut med [ms] | ours total med / p95 [ms] "
        "| length raw -> short [rad] | waypoints raw -> short | fails "
        "| OMPL call med / p95 [ms] | OMPL solve med [ms] | OMPL length [rad] | OMPL fails "
        "| ours plan / OMPL call | ours plan / OMPL solve |"
    )
    print("|---" * 13 + "|")
    for name in args.tasks.split(","):
        task = make_task(name)
        checker = (
            task.checker
            if args.threads is None
            else CollisionChecker(
                task.robot,
                task.scene,
                margin=task.margin,
                n_threads=args.threads,
                allowed=task.allowed_collisions,
            )
        )
        row, fails, ofails = _bench_task(
            task, checker, args.seeds, args.time_limit, ompl, args.refine
        )
        p_med, p95 = _stats(row["plan"])
        t_med, t95 = _stats(row["total"])
        s_med, _ = _stats(row["short"])
        cells = [
            name,
            f"{p_med * 1e3:.2f} / {p95 * 1e3:.2f}",
            f"{s_med * 1e3:.2f}",
            f"{t_med * 1e3:.2f} / {t95 * 1e3:.2f}",
            f"{np.median(row['len0']):.2f} -> {np.median(row['len1']):.2f}",
            f"{np.median(row['n0']):.0f} -> {np.median(row['n1']):.0f}",
            str(fails),
        ]
        if ompl and row["ompl"]:
            o_med, o95 = _stats(row["ompl"])
            os_med, _ = _stats(row["osolve"])
            cells += [
                f"{o_med * 1e3:.2f} / {o95 * 1e3:.2f}",
                f"{os_med * 1e3:.2f}",
                f"{np.median(row['olen']):.2f}",
                str(ofails),
                f"{p_med / o_med:.2f}",
                f"{p_med / os_med:.2f}",
            ]
        else:
            cells += ["-", "-", "-", str(ofails) if ompl else "-", "-", "-"]
        print("| " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
