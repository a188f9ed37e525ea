"""The PID tuner's default gain grid, measured: tuning time and tuned time to rest per task.

Run: ``python benchmarks/pid_grid.py [--tasks bookshelf-1 ...] [--seed 0] [--out FILE.jsonl]``.

For every task (default: all built-in tasks, the paper's 7 and our 6), plan the reference with
``--seed`` (RRT-Connect + shortcut, :func:`reftraj.planning.plan_reference`), then build the
``rrt-pid`` baseline (:func:`reftraj.bench.methods.run_baseline`: :func:`tune_pid` within the
acceleration limits on the acceleration plant, then the finisher to rest) and print one JSON row
per task: the kp grid used, the tuning's wall and CPU time, its trial count, the tuned PID's time
to the goal radius and the verified time to rest. Run it once per code version (e.g. with
``PYTHONPATH`` pointing at another checkout) to compare grids.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from reftraj.bench.pid_tuning import PIDTuneConfig, auto_kp_grid, tune_pid
from reftraj.control.pid import PIDConfig
from reftraj.planning.reference import plan_reference
from reftraj.tasks import available_tasks, make_task


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="*", default=list(available_tasks()))
    parser.add_argument("--seed", type=int, default=0, help="planner seed of the reference")
    parser.add_argument("--out", default=None, help="also append the rows to this JSONL file")
    parser.add_argument("--label", default="", help="a label stored in every row")
    args = parser.parse_args(argv)
    from reftraj.bench.methods import evaluate
    from reftraj.control.finisher import finish
    from reftraj.control.pid import PIDTracker
    from reftraj.sim import DEFAULT_PLANT

    for name in args.tasks:
        task = make_task(name)
        ref = plan_reference(task, np.random.default_rng(args.seed))
        w0, c0 = time.perf_counter(), time.process_time()
        tuned = tune_pid(task, ref.path, PIDTuneConfig(max_acceleration_ratio=1.0))
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
        steps = int(np.ceil(tuned.time_to_goal / tuned.config.dt)) + 1000
        fin = finish(PIDTracker(ref.path, tuned.config), task, plant=DEFAULT_PLANT, max_steps=steps)
        r = evaluate(fin.controller, task, "rrt-pid", ref.path, 1000, wall, {}, DEFAULT_PLANT)
        row = {
            "label": args.label,
            "task": name,
            "seed": args.seed,
            "kp_grid": [round(k, 3) for k in auto_kp_grid(task.robot.limits, PIDConfig().dt)],
            "tune_wall_s": round(wall, 2),
            "tune_cpu_s": round(cpu, 2),
            "trials": len(tuned.trials),
            "kp": round(float(np.mean(tuned.config.kp)), 3),
            "speed": round(tuned.config.speed, 4),
            "feedforward": tuned.config.feedforward,
            "time_to_goal": round(tuned.time_to_goal, 4),
            "rest_estimate": getattr(tuned, "rest_estimate", None),
            "time_to_rest": None if r.metrics is None or not r.success else r.metrics.time_to_rest,
        }
        line = json.dumps(row)
        print(line, flush=True)
        if args.out:
            with open(args.out, "a") as f:
                f.write(line + "\n")
    print("done", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
