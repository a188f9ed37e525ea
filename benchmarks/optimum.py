"""The optimum as a yardstick: time-optimal rest-to-rest motions on the paper's and own tasks.

Run: ``python benchmarks/optimum.py [--tasks ...] [--seeds 0 1 2] [--jobs 2]
[--plant acceleration|jerk] [--tag T]``.

For every task, one after the other: the optimizer (:func:`reftraj.optimize.optimal_motion`,
its starts in ``--jobs`` processes) from the Ruckig (blend) motion of each RRT seed; the
fastest verified motion, its solve time (wall and CPU seconds, planning included), how many
starts were verified; beside it Ruckig (stop, blend) along the seed-0 path (rerun here, on the
same plant), the obstacle-free rest-to-rest bound, and on the acceleration plant the PID and
learnt-policy figures of seed 0 quoted from ``benchmarks/results/summary_acceleration.md`` (the
previous session's runs). The default tasks are the 7 paper tasks and the UR5 / Panda
bookshelf tasks that are registered (the table says which were not). Writes
``benchmarks/results/optimum_<tag>.jsonl`` (one row per task, stamped) and ``.md``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path as FsPath
from typing import Any

RESULTS = FsPath(__file__).resolve().parent / "results"
SUMMARY = RESULTS / "summary_acceleration.md"
PAPER_TASKS = [f"bookshelf-{i}" for i in range(1, 7)] + ["open-computer"]
ARM_TASKS = [f"{arm}-bookshelf-{i}" for arm in ("ur5", "panda") for i in range(1, 4)]


def _quoted() -> dict[str, dict[str, str]]:
    """Seed-0 rows of the learning summary: task -> {"rl": ..., "pid": ...} as printed."""
    out: dict[str, dict[str, str]] = {}
    if not SUMMARY.is_file():
        return out
    for line in SUMMARY.read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) >= 6 and cells[2] == "0" and cells[0] not in out:
            out[cells[0]] = {"rl": cells[4], "pid": cells[5]}
    return out


def _one(name: str, seeds: list[int], jobs: int, plant: str, pid: bool = False) -> dict[str, Any]:
    import numpy as np

    from reftraj.bench.methods import run_baseline
    from reftraj.errors import ReftrajError
    from reftraj.optimize import MinTimeProblem, optimal_motion
    from reftraj.planning.reference import plan_reference
    from reftraj.tasks import make_task

    task = make_task(name)
    ref = plan_reference(task, np.random.default_rng(seeds[0]))
    ruckig = {}
    methods = ["rrt-ruckig-stop", "rrt-ruckig-blend"] + (["rrt-pid"] if pid else [])
    for m in methods:
        r = run_baseline(m, task, ref.path, plant=plant)
        ruckig[m] = r.metrics.time_to_rest if r.success and r.metrics else None
    try:
        prob = MinTimeProblem(task, jerk=plant == "jerk")
        res = optimal_motion(task, seeds=seeds, plant=plant, jobs=jobs)
    except ReftrajError as exc:  # e.g. a start the optimizer's cover cannot keep apart
        return {"task": name, "rest_bound": task.rest_time_bound(0.0035), "error": str(exc)}
    return {
        "task": name,
        "rest_bound": task.rest_time_bound(0.0035),
        "ruckig_stop": ruckig["rrt-ruckig-stop"],
        "ruckig_blend": ruckig["rrt-ruckig-blend"],
        "pid": ruckig.get("rrt-pid"),
        "balls": len(prob.spheres),
        **res.summary(),
    }


def _f(x: float | None) -> str:
    return "-" if x is None else f"{x:.4f}"


def main(argv: list[str] | None = None) -> int:
    from reftraj.run import provenance
    from reftraj.tasks import available_tasks

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    registered = set(available_tasks())
    default = [t for t in PAPER_TASKS + ARM_TASKS if t in registered]
    parser.add_argument("--tasks", nargs="*", default=default)
    parser.add_argument("--seeds", nargs="*", type=int, default=[0, 1, 2])
    parser.add_argument("--jobs", type=int, default=2, help="processes per task (its starts)")
    parser.add_argument("--plant", default="acceleration", choices=["acceleration", "jerk"])
    parser.add_argument("--tag", default="7tasks")
    args = parser.parse_args(argv)
    stamp = provenance()
    quoted = _quoted() if args.plant == "acceleration" else {}
    # the PID is rerun here (seed-0 path) for the tasks the learning summary does not quote
    rows = [
        _one(name, args.seeds, args.jobs, args.plant, pid=name not in quoted) for name in args.tasks
    ]
    RESULTS.mkdir(parents=True, exist_ok=True)
    jl = RESULTS / f"optimum_{args.tag}.jsonl"
    with jl.open("w") as fh:
        for r in rows:
            fh.write(json.dumps({**r, **stamp}) + "\n")
    md = [
        "# The optimum: time to rest at the goal [s] (ratio to the obstacle-free bound), "
        f"{args.plant} plant",
        "",
        f"Made by `{stamp['command']}` at commit {stamp['commit']} on {stamp['date']}.",
        "",
        "Optimal: the fastest verified motion of `reftraj.optimize.optimal_motion` over the RRT "
        f"seeds {args.seeds} (each a Ruckig-blend warm start); solve time = all starts, "
        f"planning included, in {args.jobs} processes on the shared 2-core machine: wall "
        "seconds (they depend on the other users' load) and CPU seconds (summed over the "
        "processes; they do not). Ruckig: along the seed-"
        f"{args.seeds[0]} path, rerun here. PID and RL (seed 0): quoted from "
        "`benchmarks/results/summary_acceleration.md` (the previous session's runs; '-': not "
        "verified), or where it has none (the UR5 / Panda tasks) the `rrt-pid` baseline rerun "
        "here along the seed-0 path (no '(quoted)' mark). RL / optimal: how far the learnt "
        "policy is from the optimum. Balls: the optimizer's covering balls of the robot.",
        "",
        f"| task | bound{' (no jerk limit)' if args.plant == 'jerk' else ''} | optimal | Ruckig stop | Ruckig blend | PID | RL (quoted) | "
        "RL / optimal | verified starts | solve time [s] | CPU [s] | balls | kept |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        if "error" in r:
            md.append(f"| {r['task']} | {r['rest_bound']:.4f} | not solved: {r['error']} |")
            continue
        b, t = r["rest_bound"], r["time"]
        q = quoted.get(r["task"], {})
        if "pid" not in q and r.get("pid") is not None:
            q = {**q, "pid": f"{r['pid']:.4f} (rerun)"}
        rl = q.get("rl", "-")
        gap = "-"
        if t and rl not in ("-", ""):
            gap = f"{float(rl.split()[0]) / t:.2f}"
        opt = "-" if t is None else f"{t:.4f} ({t / b:.2f})"
        md.append(
            f"| {r['task']} | {b:.4f} | {opt} | {_f(r['ruckig_stop'])} | "
            f"{_f(r['ruckig_blend'])} | {q.get('pid', '-')} | {rl} | {gap} | "
            f"{r['verified_starts']}/{r['starts']} | {r['solve_time']:.1f} | "
            f"{r['cpu_time']:.1f} | {r.get('balls', '-')} | {r['source']} |"
        )
    missing = [t for t in ARM_TASKS if t not in registered]
    md += [""]
    if missing:
        md += [f"Not registered when this ran, so not benchmarked: {', '.join(missing)}.", ""]
    (RESULTS / f"optimum_{args.tag}.md").write_text("\n".join(md))
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main())
