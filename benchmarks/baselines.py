"""The paper's Table I for our simulator, and planner statistics.

Run: ``python benchmarks/baselines.py [--seeds 20] [--tasks bookshelf-1 ...] [--out FILE]``.

For every task and planner seed: plan the reference (RRT-Connect + shortcut), then run each
baseline through the same ``rollout`` and ``metrics`` - RRT+shortcut+PID (tuned within the
acceleration limits; and unlimited), RRT+shortcut+Ruckig (stop at waypoints; blended) - and
report time to goal, max and RMS acceleration (mean and standard deviation over seeds) beside the
velocity-only bound of the straight line and of the planned path. Then the planner statistics:
success rate, median and p95 planning + shortcut time, path length before and after shortcutting;
and, when the ``ompl`` package is importable, the same queries with OMPL's RRTConnect using our
checker (``benchmarks/ompl_compare.py``), as our time / OMPL time.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path as FsPath

import numpy as np

from reftraj.bench.methods import baselines_for, run_baseline
from reftraj.errors import PlanningError
from reftraj.planning.reference import plan_reference
from reftraj.tasks import available_tasks, make_task


def _ms(x: list[float]) -> tuple[float, float]:
    return float(np.median(x)) * 1e3, float(np.percentile(x, 95)) * 1e3


def _mean_sd(x: list[float]) -> str:
    x = [v for v in x if v is not None and math.isfinite(v)]
    if not x:
        return "-"
    sd = statistics.stdev(x) if len(x) > 1 else 0.0
    return f"{statistics.fmean(x):.3f} ± {sd:.3f}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20, help="planner seeds per task (default 20)")
    parser.add_argument("--tasks", nargs="*", default=list(available_tasks()))
    parser.add_argument(
        "--plant", default="acceleration", choices=["acceleration", "velocity", "jerk"]
    )
    parser.add_argument("--methods", nargs="*", default=None, help="default: the plant's baselines")
    parser.add_argument("--out", default=None, help="also write the markdown here")
    args = parser.parse_args(argv)
    if args.methods is None:
        args.methods = list(baselines_for(args.plant))
    paper = args.plant == "velocity"  # the paper's yardstick: until the goal radius

    rows: dict[tuple[str, str], dict[str, list[float]]] = {}
    plan: dict[str, dict[str, list[float]]] = {}
    bounds: dict[str, tuple[float, list[float]]] = {}
    t_all = time.perf_counter()
    for name in args.tasks:
        task = make_task(name)
        p = plan.setdefault(name, {"time": [], "raw": [], "short": [], "fail": []})
        path_bounds = []
        for seed in range(args.seeds):
            try:
                ref = plan_reference(task, np.random.default_rng(seed))
            except PlanningError:
                p["fail"].append(seed)
                continue
            p["time"].append(ref.planning_time + ref.shortcut_time)
            p["raw"].append(ref.raw_path.length())
            p["short"].append(ref.path.length())
            path_bounds.append(ref.path.time_bound(task.robot.limits.velocity))
            for m in args.methods:
                r = run_baseline(m, task, ref.path, plant=args.plant, paper=paper)
                d = rows.setdefault((name, m), {"t": [], "amax": [], "arms": [], "ok": []})
                ok = r.metrics is not None and (r.metrics.reached_clean if paper else r.success)
                d["ok"].append(float(ok))
                if r.metrics is None:
                    continue
                if ok:
                    d["t"].append(r.metrics.time_to_goal if paper else r.metrics.time_to_rest)
                d["amax"].append(r.metrics.max_acceleration)
                d["arms"].append(r.metrics.rms_acceleration)
        bounds[name] = (task.time_bound(), path_bounds)
        print(f"{name}: done ({time.perf_counter() - t_all:.0f} s)", file=sys.stderr)

    from reftraj.run import provenance

    stamp = provenance()
    out = [f"# Baselines in the reftraj simulator ({args.seeds} planner seeds per task)", ""]
    what = (
        "Time to goal [s]: first entry into the goal radius (0.26 rad), the paper's yardstick on "
        "its velocity plant (not executable motions); success = reached without collision"
        if paper
        else f"Time to rest [s] at the goal of verified motions ({args.plant} plant: rest to rest, "
        "within the plant's limits, collision-free along the whole motion); success = verified"
    )
    out += [
        f"Made by `{stamp['command']}` at commit {stamp['commit']} on {stamp['date']}.",
        "",
        f"{what}; mean ± sd over seeds of the successful runs; max and RMS joint acceleration "
        "[rad/s^2] up to the goal radius. dt = 3.5 ms.",
        "",
        "| task | method | success | time [s] | max acc | RMS acc |",
        "|---|---|---|---|---|---|",
    ]
    for name in args.tasks:
        line, pb = bounds[name]
        out.append(f"| {name} | velocity-only bound, straight line | - | {line:.3f} | - | - |")
        out.append(f"| {name} | velocity-only bound, planned path | - | {_mean_sd(pb)} | - | - |")
        if not paper:
            rb = make_task(name).rest_time_bound(0.0035)
            out.append(
                f"| {name} | rest-to-rest bound (velocity + acceleration) | - | {rb:.4f} | - | - |"
            )
        for m in args.methods:
            d = rows.get((name, m))
            if d is None:
                continue
            out.append(
                f"| {name} | {m} | {statistics.fmean(d['ok']):.0%} | {_mean_sd(d['t'])} | "
                f"{_mean_sd(d['amax'])} | {_mean_sd(d['arms'])} |"
            )
    out += ["", "## Planner (RRT-Connect + shortcut)", ""]
    out += [
        "| task | success | median time [ms] | p95 time [ms] | length before [rad] | after [rad] |",
        "|---|---|---|---|---|---|",
    ]
    for name in args.tasks:
        p = plan[name]
        n = len(p["time"]) + len(p["fail"])
        med, p95 = _ms(p["time"]) if p["time"] else (math.nan, math.nan)
        out.append(
            f"| {name} | {len(p['time'])}/{n} | {med:.1f} | {p95:.1f} | "
            f"{_mean_sd(p['raw'])} | {_mean_sd(p['short'])} |"
        )
    text = "\n".join(out) + "\n"
    print(text)
    if args.out:
        FsPath(args.out).write_text(text)
    try:
        import ompl  # noqa: F401
    except ImportError:
        print("OMPL comparison skipped: the ompl package is not installed (pip install ompl)")
        return 0
    sys.path.insert(0, str(FsPath(__file__).resolve().parent))
    import ompl_compare

    print("## Our planner vs OMPL's RRTConnect with our checker (same process)\n")
    ompl_compare.main(["--seeds", str(args.seeds), "--tasks", ",".join(args.tasks)])
    return 0


if __name__ == "__main__":
    sys.exit(main())
