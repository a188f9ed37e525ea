"""The optimizer's solve time: the settings before and now, in the same process, on the 7 tasks.

Run: ``python benchmarks/optimum_speed.py [--tasks ...] [--seeds 0 1 2] [--jobs 2]
[--before session5|nodirect] [--tag T]``.

For every task, one after the other and in the same process: :func:`reftraj.optimize.
optimal_motion` with the settings before (``--before``: ``session5``, the default,
``OptimizeConfig(rounds=3, extra_rounds=0, restart_depth=0.0, share_best=False,
chain_rule=False, direct=False)``; ``nodirect``: today's defaults without the bound motions,
``direct=False``) and with the defaults now, each with the Ruckig (blend) starts of the RRT
seeds in ``--jobs`` processes. Per task: both optimal times (the verified time to rest)
and their ratio, wall and CPU seconds (planning included, summed over the processes), rounds and
IPOPT iterations over the starts, and the wall time on ``--jobs`` free cores: the parent's own
CPU seconds (bound motions, building the NLP) plus the starts' (each start's CPU seconds handed,
in order, to the first free process: what ``ProcessPoolExecutor.map`` does). The machine is shared: the CPU seconds are the figures that do
not depend on the load (``uptime``'s load is recorded before and after). Writes
``benchmarks/results/optimum_speed<_tag>.jsonl`` (one row per task and setting, stamped) and
``.md``.
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import Any

from _results import write_results

PAPER_TASKS = [f"bookshelf-{i}" for i in range(1, 7)] + ["open-computer"]
BEFORE: dict[str, dict[str, Any]] = {
    "session5": {
        "rounds": 3,
        "extra_rounds": 0,
        "restart_depth": 0.0,
        "share_best": False,
        "chain_rule": False,
        "direct": False,
    },
    "nodirect": {"direct": False},
}
SETTINGS = ("before", "now")


def free_wall(cpu: list[float], jobs: int) -> float:
    """Seconds ``cpu`` (per start, in order) take in ``jobs`` processes on free cores."""
    load = [0.0] * max(1, jobs)
    for c in cpu:
        k = load.index(min(load))
        load[k] += c
    return max(load)


def _one(name: str, config: dict[str, Any], seeds: list[int], jobs: int) -> dict[str, Any]:
    from reftraj.optimize import OptimizeConfig, optimal_motion
    from reftraj.tasks import make_task

    task = make_task(name)
    res = optimal_motion(task, seeds=seeds, config=OptimizeConfig(**config), jobs=jobs)
    starts = res.starts
    own = res.cpu_time - sum(s.cpu_time for s in starts)  # the parent's (with jobs 1: the rest)
    return {
        "task": name,
        "config": config,
        "rounds": sum(s.rounds for s in starts),
        "iterations": sum(s.iterations for s in starts),
        "free_wall": own + free_wall([s.cpu_time for s in starts], jobs),
        **res.summary(),
    }


def _f(x: float | None) -> str:
    return "-" if x is None else f"{x:.4f}"


def _load() -> str:
    return " / ".join(f"{x:.1f}" for x in os.getloadavg())


def main(argv: list[str] | None = None) -> int:
    from reftraj.run import provenance

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="*", default=PAPER_TASKS)
    parser.add_argument("--seeds", nargs="*", type=int, default=[0, 1, 2])
    parser.add_argument("--jobs", type=int, default=2, help="processes per task (its starts)")
    parser.add_argument("--before", choices=sorted(BEFORE), default="session5")
    parser.add_argument("--tag", default="")
    args = parser.parse_args(argv)
    stamp = provenance()
    load0 = _load()
    rows = []
    for name in args.tasks:
        for setting, config in zip(SETTINGS, (BEFORE[args.before], {}), strict=True):
            rows.append({"setting": setting, **_one(name, config, args.seeds, args.jobs)})
            r = rows[-1]
            print(
                f"{name} {setting}: {r['time']} s, {r['cpu_time']:.1f} CPU s, "
                f"{r['solve_time']:.1f} wall s, load {_load()}",
                flush=True,
            )
    load1 = _load()
    md = [
        "# The optimizer's solve time: settings before and now (same process)",
        "",
        f"Made by `{stamp['command']}` at commit {stamp['commit']} on {stamp['date']}; load "
        f"average (1 / 5 / 15 min) {load0} before, {load1} after, on the shared 2-core machine.",
        "",
        f"Before (`--before {args.before}`): `OptimizeConfig("
        + ", ".join(f"{k}={v}" for k, v in BEFORE[args.before].items())
        + ")`; now: the defaults (`rounds=2`, `extra_rounds=3`, `restart_depth=0.02`, "
        "`share_best=True`, `chain_rule=True`, `direct=True`). Each: "
        f"`optimal_motion(task, seeds={args.seeds}, jobs={args.jobs})`,"
        " Ruckig-blend warm starts, planning included. CPU: seconds summed over the processes "
        "(independent of the load); wall: as measured here (it depends on the load); free: the "
        f"wall seconds on {args.jobs} free cores estimated from the CPU seconds: the parent's "
        "own (bound motions, building the NLP) plus the starts' (handed in order to the first "
        "free process). Rounds and iterations: summed over "
        "the starts.",
        "",
        "| task | optimal before [s] | optimal now [s] | now / before | CPU before | CPU now | "
        "CPU ratio | free wall before | free wall now | wall before | wall now | rounds | "
        "iterations | verified starts | kept now |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name in args.tasks:
        b, n = (next(r for r in rows if r["task"] == name and r["setting"] == s) for s in SETTINGS)
        ratio = "-" if b["time"] is None or n["time"] is None else f"{n['time'] / b['time']:.4f}"
        md.append(
            f"| {name} | {_f(b['time'])} | {_f(n['time'])} | {ratio} | "
            f"{b['cpu_time']:.1f} | {n['cpu_time']:.1f} | {b['cpu_time'] / n['cpu_time']:.2f} | "
            f"{b['free_wall']:.1f} | {n['free_wall']:.1f} | {b['solve_time']:.1f} | "
            f"{n['solve_time']:.1f} | {b['rounds']} -> {n['rounds']} | "
            f"{b['iterations']} -> {n['iterations']} | {b['verified_starts']}/{b['starts']} -> "
            f"{n['verified_starts']}/{n['starts']} | {n['source']} |"
        )
    stamped = [{**r, "load": [load0, load1]} for r in rows]
    write_results("optimum_speed", args.tag, stamped, stamp, md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
