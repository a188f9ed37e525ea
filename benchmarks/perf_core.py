"""Speed of the kinematic core on the BookShelf scene, against the raw library calls.

Run: ``python benchmarks/perf_core.py`` (add ``--quick`` for a short run). Prints, in one run:

* ``in_collision`` (broad phase, validation included) against the raw all-pairs
  ``pinocchio.computeCollisions`` on the same models and margins (target ratio <= 1.5), for
  collision-free task configurations and for uniformly random ones;
* the continuous (certified) step check ``checker.motion_function()`` against the end-point
  check ``collision_function()`` on the steps of a random-command episode (both BookShelf
  scenes' steps), with the share of steps that needed more than one query;
* ``KinematicSim.step`` against the collision check it contains (target: <= check + 5 us);
* ``ReachEnv.step`` (collision check and reward included) against ``in_collision`` alone
  (issue 9's target with continuous checking on: overhead <= 20 us median), median over 100k
  steps;
* batch collision throughput on 1 and 2 threads (target >= 200,000 configurations/s on 2),
  against the plain ``GeometryPool`` batch call;
* inverse kinematics time per target on BookShelf task 2 (target <= 20 ms).

Timings are medians of interleaved repeats, so a change of machine load hits all alike.
"""

from __future__ import annotations

import argparse
import itertools
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _timing import interleaved_us

from reftraj import KinematicSim, make_task
from reftraj.collision import CollisionChecker


def bench_collision(n: int) -> dict[str, float]:
    task = make_task("bookshelf-2")
    robot, checker = task.robot, task.checker
    model = robot.model
    data = model.createData()
    gd = checker._new_geom_data()  # same margins as the checker
    free = [task.start, task.goal, *[make_task(f"bookshelf-{k}").goal for k in (1, 3, 4, 6)]]
    rng = np.random.default_rng(0)
    rand = robot.random_configurations(rng, 512)
    out: dict[str, float] = {}
    for label, qs in (("free", free), ("random", list(rand))):
        it = iter(range(10**9))
        m = len(qs)

        def ours(qs=qs, it=it, m=m) -> bool:
            return checker.in_collision(qs[next(it) % m])

        it2 = iter(range(10**9))

        def raw(qs=qs, it2=it2, m=m) -> bool:
            return pin.computeCollisions(
                model, data, checker.geom_model, gd, qs[next(it2) % m], True
            )

        t = interleaved_us({"ours": ours, "raw": raw}, n=n)
        out[f"{label}_ours"], out[f"{label}_raw"] = t["ours"], t["raw"]
    out["pairs"] = checker.n_pairs
    return out


def bench_motion(n: int) -> dict[str, float]:
    """Certified step check vs end-point check on the steps of a random-command episode of the
    velocity plant (full-speed-bounded steps from the BookShelf start), medians [us]."""
    task = make_task("bookshelf-2")
    checker = task.checker
    sim = KinematicSim(task.robot, None, plant="velocity")
    rng = np.random.default_rng(5)
    m = 512
    cmds = rng.uniform(-1.0, 1.0, size=(m, task.robot.nq)) * task.robot.limits.velocity
    sim.reset(task.start)
    visited = [sim.q.copy()]
    for c in cmds:
        sim.step(c)
        visited.append(sim.q.copy())
    motion = checker.motion_function()
    collides = checker.collision_function()
    pairs = list(itertools.pairwise(visited))
    state = {"a": 0, "b": 0}

    def step_check() -> bool:
        k = state["a"] = (state["a"] + 1) % m
        return motion(*pairs[k])

    def end_check() -> bool:
        k = state["b"] = (state["b"] + 1) % m
        return collides(pairs[k][1])

    out = interleaved_us({"motion": step_check, "end": end_check}, n=n)
    count = {"n": 0}
    raw = pin.computeCollisions

    def counting(*args: object) -> bool:
        count["n"] += 1
        return bool(raw(*args))

    pin.computeCollisions = counting  # the slow path looks it up at call time
    try:
        slow = 0
        for a, b in pairs:
            count["n"] = 0
            res = motion(a, b)
            slow += bool(res) or count["n"] > 0
    finally:
        pin.computeCollisions = raw
    out["slow_share"] = slow / m
    return out


def bench_sim(n: int) -> dict[str, float]:
    task = make_task("bookshelf-2")
    checker = task.checker
    sim = KinematicSim(task.robot, checker)
    rng = np.random.default_rng(1)
    m = 512  # an episode of random commands from the start, replayed
    cmds = rng.normal(0.0, 0.5, size=(m, task.robot.nq))
    sim.reset(task.start)
    visited = []
    for c in cmds:
        sim.step(c)
        visited.append(sim.q.copy())
    sim_free = KinematicSim(task.robot, None)
    state = {"k": 0, "j": 0, "i": 0}

    def step() -> None:
        k = state["k"] = (state["k"] + 1) % m
        if k == 0:
            sim.reset(task.start)
        sim.step(cmds[k])

    collides = checker.collision_function()  # the very call the step makes

    def check() -> bool:
        j = state["j"] = (state["j"] + 1) % m
        return collides(visited[j])

    def step_no_checker() -> None:
        i = state["i"] = (state["i"] + 1) % m
        if i == 0:
            sim_free.reset(task.start)
        sim_free.step(cmds[i])

    return interleaved_us({"step": step, "check": check, "step_no_checker": step_no_checker}, n=n)


def bench_env(n: int, task_name: str = "bookshelf-2") -> dict[str, float]:
    """ReachEnv.step (sim step on the default acceleration plant + continuous collision check +
    reward with the reference terms + info) against the collision check alone, median over
    ``n`` steps of random actions; with the compiled kernels (numba, when installed) and with
    the numpy path (``REFTRAJ_NO_JIT=1``) in the same run."""
    import os

    from reftraj import _jit
    from reftraj.env import EnvConfig, ReachEnv
    from reftraj.planning.reference import plan_reference

    task = make_task(task_name)
    ref = plan_reference(task, np.random.default_rng(0))
    envs = {}
    for name, no_jit in (("env_step", False), ("env_step_numpy", True)):
        if no_jit:
            os.environ["REFTRAJ_NO_JIT"] = "1"
        try:
            envs[name] = ReachEnv(task, ref.path, EnvConfig())
        finally:
            os.environ.pop("REFTRAJ_NO_JIT", None)
    if not _jit.available():
        envs.pop("env_step_numpy")  # the same path twice
    rng = np.random.default_rng(4)
    m = 4096
    acts = rng.uniform(-0.3, 0.3, size=(m, task.robot.nq)).astype(np.float32)
    env = envs["env_step"]
    env.reset(seed=0)
    visited = []
    for a in acts[:512]:
        _, _, te, tr, _ = env.step(a)
        visited.append(env.sim.q.copy())
        if te or tr:
            env.reset()
    checker = task.checker
    fns = {}
    for name, e in envs.items():
        e.reset(seed=0)
        state = {"k": 0}

        def step(e=e, state=state) -> None:
            k = state["k"] = (state["k"] + 1) % m
            _, _, te, tr, _ = e.step(acts[k])
            if te or tr:
                e.reset()

        fns[name] = step
    state_c = {"j": 0}

    def check() -> bool:
        j = state_c["j"] = (state_c["j"] + 1) % 512
        return checker.in_collision(visited[j])

    fns["in_collision"] = check
    return interleaved_us(fns, n=n // 7, repeats=7)


def bench_batch(n_configs: int) -> dict[str, float]:
    task = make_task("bookshelf-2")
    robot = task.robot
    rng = np.random.default_rng(2)
    qs = robot.random_configurations(rng, n_configs)
    out: dict[str, float] = {}
    for threads in (1, 2):
        checker = CollisionChecker(
            robot, task.scene, n_threads=threads, allowed=task.allowed_collisions
        )
        checker.in_collision_batch(qs[:100])  # build the pool
        pool = pin.GeometryPool(robot.model, checker.geom_model, threads)
        qt = np.asfortranarray(qs.T)
        ours, plain = [], []
        for _ in range(5):
            t0 = time.perf_counter()
            res = checker.in_collision_batch(qs)
            ours.append(n_configs / (time.perf_counter() - t0))
            t0 = time.perf_counter()
            ref = pin.computeCollisionsInParallel(threads, pool, qt, True, False)
            plain.append(n_configs / (time.perf_counter() - t0))
        assert np.array_equal(res, np.asarray(ref, dtype=bool)), "batch results disagree"
        out[f"ours_{threads}"] = statistics.median(ours)
        out[f"geometry_pool_{threads}"] = statistics.median(plain)
    out["collision_fraction"] = float(res.mean())
    return out


def bench_timing(n: int) -> dict[str, float]:
    """Ruckig time-parameterization (blend, verified against the checker) of BookShelf task 2's
    reference, median per path [ms]."""
    from reftraj.planning.reference import plan_reference
    from reftraj.timing import TimingConfig, time_parameterize

    task = make_task("bookshelf-2")
    path = plan_reference(task, np.random.default_rng(0)).path
    out = {}
    for mode in ("stop", "blend"):
        cfg = TimingConfig(mode=mode)
        time_parameterize(path, task.robot.limits, cfg, checker=task.checker)  # warm up
        times = []
        for _ in range(n):
            t0 = time.perf_counter()
            time_parameterize(path, task.robot.limits, cfg, checker=task.checker)
            times.append((time.perf_counter() - t0) * 1e3)
        out[mode] = statistics.median(times)
    out["waypoints"] = len(path)
    return out


def bench_ik(n: int) -> dict[str, float] | None:
    try:
        from reftraj.ik import IKSolver
    except ImportError:
        return None
    task = make_task("bookshelf-2")
    robot = task.robot
    solver = IKSolver(robot, checker=task.checker)
    goal_pose = robot.frame_pose(task.goal)
    rng = np.random.default_rng(3)
    times, ok, err = [], 0, []
    for _ in range(n):
        target = goal_pose.translation + rng.uniform(-0.05, 0.05, 3) * np.array([1.0, 0.0, 1.0])
        t0 = time.perf_counter()
        res = solver.solve(target, goal_pose.rotation, q_seed=task.goal, rng=rng)
        times.append((time.perf_counter() - t0) * 1e3)
        ok += int(res.success)
        err.append(res.position_error)
    return {
        "median_ms": statistics.median(times),
        "p95_ms": float(np.percentile(times, 95)),
        "success": ok / n,
        "max_error_mm": 1e3 * max(err),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repetitions")
    args = parser.parse_args(argv)
    n = 3000 if args.quick else 20000
    from reftraj.run import provenance

    stamp = provenance()
    print(f"# {stamp['command']} at commit {stamp['commit']} on {stamp['date']}")

    c = bench_collision(n)
    print(f"collision check, BookShelf scene ({c['pairs']} pairs), per call [us]:")
    for label in ("free", "random"):
        ours, raw = c[f"{label}_ours"], c[f"{label}_raw"]
        print(
            f"  {label:<7} in_collision {ours:6.2f}   raw computeCollisions {raw:6.2f}   "
            f"ratio {ours / raw:4.2f}  (target <= 1.5)"
        )
    mo = bench_motion(n)
    print("continuous step check (certified, motion_function) per call [us]:")
    print(
        f"  motion {mo['motion']:6.2f}   end-point check {mo['end']:6.2f}   overhead "
        f"{mo['motion'] - mo['end']:5.2f}   steps needing more than one query "
        f"{mo['slow_share']:.1%}"
    )
    s = bench_sim(n)
    print("KinematicSim.step per call [us]:")
    print(
        f"  step {s['step']:6.2f}   its collision check {s['check']:6.2f}   "
        f"overhead {s['step'] - s['check']:5.2f}  (target <= 5)   step without checker "
        f"{s['step_no_checker']:5.2f}"
    )
    print(
        "ReachEnv.step per call [us] (acceleration plant + continuous collision + reward + info), "
        "target: overhead over in_collision <= 20 us median:"
    )
    for k in range(1, 7):
        e = bench_env(7000 if args.quick else 35000, f"bookshelf-{k}")
        line = (
            f"  bookshelf-{k}: env.step {e['env_step']:6.2f}   in_collision "
            f"{e['in_collision']:6.2f}   overhead {e['env_step'] - e['in_collision']:5.2f}   "
            f"{1e6 / e['env_step']:,.0f} steps/s per core"
        )
        if "env_step_numpy" in e:
            line += (
                f"   | numpy path (REFTRAJ_NO_JIT=1): env.step {e['env_step_numpy']:6.2f}, "
                f"overhead {e['env_step_numpy'] - e['in_collision']:5.2f}"
            )
        print(line)
    b = bench_batch(20000 if args.quick else 100000)
    print(
        "batch collision throughput [configurations/s] "
        f"(random, {b['collision_fraction']:.0%} colliding):"
    )
    for th in (1, 2):
        print(
            f"  {th} thread(s): ours {b[f'ours_{th}']:10,.0f}   plain GeometryPool "
            f"{b[f'geometry_pool_{th}']:10,.0f}" + ("   (target >= 200,000)" if th == 2 else "")
        )
    tp = bench_timing(5 if args.quick else 30)
    print(
        f"Ruckig time-parameterization, BookShelf 2 reference ({tp['waypoints']} waypoints), per "
        f"path: stop {tp['stop']:.2f} ms, blend (checked) {tp['blend']:.2f} ms"
    )
    ik = bench_ik(20 if args.quick else 100)
    if ik is None:
        print("inverse kinematics: reftraj.ik not available")
    else:
        print(
            f"inverse kinematics, BookShelf 2 targets: median {ik['median_ms']:.2f} ms, p95 "
            f"{ik['p95_ms']:.2f} ms (target <= 20), success {ik['success']:.0%}, max error "
            f"{ik['max_error_mm']:.3f} mm"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
