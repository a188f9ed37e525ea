"""Per-step cost of each simulator plant (reported, not asserted).

Run: ``python benchmarks/perf_plants.py`` (``--quick`` for a short run). For every plant, on
BookShelf task 2's robot, prints the median time of ``KinematicSim.step``

* without a collision checker (the plant and the step's bookkeeping alone), and
* with the task's checker, against the collision call the step contains (the checker's
  ``motion_function`` where it has one, else ``collision_function``) on the same motions,
  so that ``step - check`` is the simulator's overhead over the collision query,

with the compiled kernels (numba) and with the numpy path (``REFTRAJ_NO_JIT=1``; the jerk
plant's fallback is plain Python and timed on fewer steps). Commands: random velocities up to
the limits, each held for 20 steps on average, replayed from the task's start every 512
steps. Timings are medians of interleaved repeats.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _timing import interleaved_us

from reftraj import Task, make_task
from reftraj.sim import PLANTS, KinematicSim


def commands(nq: int, vmax: np.ndarray, m: int, rng: np.random.Generator) -> np.ndarray:
    out = np.empty((m, nq))
    cmd = np.zeros(nq)
    for k in range(m):
        if rng.random() < 0.05:
            cmd = rng.uniform(-1.0, 1.0, nq) * vmax
        out[k] = cmd
    return out


def bench(n: int, no_jit: bool) -> dict[str, dict[str, float]]:
    os.environ["REFTRAJ_NO_JIT"] = "1" if no_jit else "0"
    task = make_task("bookshelf-2")
    robot, checker = task.robot, task.checker
    m = 512
    cmds = commands(robot.nq, robot.limits.velocity, m, np.random.default_rng(1))
    motion = getattr(checker, "motion_function", None)
    if motion is not None:
        f = motion()

        def call(a: np.ndarray, b: np.ndarray) -> bool:
            return bool(f(a, b))

    else:
        g = checker.collision_function()

        def call(a: np.ndarray, b: np.ndarray) -> bool:
            return bool(g(b))

    results: dict[str, dict[str, float]] = {}
    for plant in PLANTS:
        slow = no_jit and plant == "jerk"
        fns = timed(task, plant, cmds, call)
        results[plant] = interleaved_us(fns, n=max(n // 100, 50) if slow else n, repeats=5)
    return results


def timed(
    task: Task,
    plant: str,
    cmds: np.ndarray,
    call: Callable[[np.ndarray, np.ndarray], bool],
) -> dict[str, Callable[[], object]]:
    """The three timed calls for one plant: step with the checker, the collision call alone on
    the same motions, step without a checker."""
    m = len(cmds)
    sim = KinematicSim(task.robot, task.checker, plant=plant)
    free = KinematicSim(task.robot, None, plant=plant)
    sim.reset(task.start)
    visited = [sim.q.copy()]
    for c in cmds:
        sim.step(c)
        visited.append(sim.q.copy())
    state = {"k": 0, "j": 0, "i": 0}

    def step() -> None:
        k = state["k"] = (state["k"] + 1) % m
        if k == 0:
            sim.reset(task.start)
        sim.step(cmds[k])

    def check() -> bool:
        j = state["j"] = (state["j"] + 1) % m
        return call(visited[j], visited[j + 1])

    def step_free() -> None:
        i = state["i"] = (state["i"] + 1) % m
        if i == 0:
            free.reset(task.start)
        free.step(cmds[i])

    return {"step": step, "check": check, "step_no_checker": step_free}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    n = 2000 if args.quick else 20000
    print(f"{'plant':<14}{'path':<8}{'step':>9}{'check':>9}{'overhead':>10}{'no checker':>12}")
    for no_jit in (False, True):
        for plant, t in bench(n, no_jit).items():
            print(
                f"{plant:<14}{'numpy' if no_jit else 'jit':<8}{t['step']:>8.2f} {t['check']:>8.2f} "
                f"{t['step'] - t['check']:>9.2f} {t['step_no_checker']:>11.2f}   [us]"
            )


if __name__ == "__main__":
    main()
