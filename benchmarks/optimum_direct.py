"""The motions at the obstacle-free bound: which verify, and how the NLP does from one.

Run: ``python benchmarks/optimum_direct.py [--tasks ...] [--nlp] [--tag T]``.

For every task (default: every registered one), on the acceleration plant: each motion of
:func:`reftraj.optimize.direct.bound_motions` (line, sync, early, late) played and judged by
:func:`reftraj.verify.verify` (verified or the first violation, time to rest, CPU seconds);
with ``--nlp``, on the tasks where none verifies, one optimizer start
(:func:`reftraj.optimize.optimize`) from the ``"sync"`` motion beside one from the Ruckig (blend)
motion of RRT seed 0 (what ``OptimizeConfig(direct_start=True)`` adds to the seeded starts),
both in this process, one after the other: their verified times and CPU seconds. Writes
``benchmarks/results/optimum_direct<_tag>.jsonl`` (one row per task, stamped) and ``.md``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any

from _results import write_results

PLANT = "acceleration"


def _start(task: Any, init: Any, source: str) -> dict[str, Any]:
    from reftraj.optimize import optimize

    res = optimize(task, init, plant=PLANT, source=source)
    return {
        "time": res.time,
        "verified": res.verified,
        "status": res.status,
        "rounds": res.rounds,
        "iterations": res.iterations,
        "cpu_time": res.cpu_time,
    }


def _sampled(task: Any, bound: float, dt: float) -> dict[str, Any]:
    """The first of the default budget of sampled bound motions that verifies (as the optimizer
    tries them: screened by the checker at every fourth sample, then judged)."""
    from reftraj.optimize import OptimizeConfig
    from reftraj.optimize.direct import sampled_bound_motions
    from reftraj.verify import verify

    budget = OptimizeConfig().bound_samples(bound)
    c0 = time.process_time()
    for k, (_, traj) in enumerate(sampled_bound_motions(task, budget, dt)):
        if task.checker.any_in_collision(traj.q[::4]):
            continue
        v = verify(traj, task, PLANT, clearance=False)
        if v.ok:
            return {"budget": budget, "index": k, "time_to_rest": v.time_to_rest,
                    "cpu_time": time.process_time() - c0}  # fmt: skip
    return {"budget": budget, "index": None, "time_to_rest": None,
            "cpu_time": time.process_time() - c0}  # fmt: skip


def _one(name: str, nlp: bool) -> dict[str, Any]:
    from reftraj.optimize import ruckig_start
    from reftraj.optimize.direct import bound_motions, rest_bound
    from reftraj.tasks import make_task
    from reftraj.verify import verify

    task = make_task(name)
    dt = 0.0035
    row: dict[str, Any] = {"task": name, "bound": rest_bound(task, PLANT, dt), "motions": {}}
    for motion, traj in bound_motions(task, dt):
        c0 = time.process_time()
        v = verify(traj, task, PLANT, clearance=False)
        row["motions"][motion] = {
            "verified": v.ok,
            "time_to_rest": v.time_to_rest,
            "first_violation": None if v.first_violation is None else v.first_violation.message,
            "cpu_time": time.process_time() - c0,
        }
    if not any(m["verified"] for m in row["motions"].values()):
        row["sampled"] = _sampled(task, row["bound"], dt)
    if nlp and not any(m["verified"] for m in row["motions"].values()):
        row["from_sync"] = _start(task, dict(bound_motions(task, dt))["sync"], "sync")
        row["from_rrt0"] = _start(task, ruckig_start(task, 0, "blend", dt), "rrt seed 0")
    return row


def _s(r: dict[str, Any] | None) -> str:
    if r is None:
        return "-"
    if r["index"] is None:
        return f"none of {r['budget']} ({r['cpu_time']:.2f} CPU s)"
    return (
        f"sample {r['index']} of {r['budget']}: {r['time_to_rest']:.4f} ({r['cpu_time']:.2f} CPU s)"
    )


def _t(r: dict[str, Any] | None) -> str:
    if r is None:
        return "-"
    t = "-" if r["time"] is None else f"{r['time']:.4f}"
    return f"{t} {'verified' if r['verified'] else 'not verified'}, {r['cpu_time']:.1f} CPU s"


def main(argv: list[str] | None = None) -> int:
    from reftraj.run import provenance
    from reftraj.tasks import available_tasks

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="*", default=None)
    parser.add_argument("--nlp", action="store_true", help="optimize from the sync motion too")
    parser.add_argument("--tag", default="")
    args = parser.parse_args(argv)
    stamp = provenance()
    rows = []
    for name in args.tasks or list(available_tasks()):
        rows.append(_one(name, args.nlp))
        print(json.dumps(rows[-1]), flush=True)
    motions = list(rows[0]["motions"]) if rows else []
    md = [
        "# The motions at the obstacle-free bound (acceleration plant)",
        "",
        f"Made by `{stamp['command']}` at commit {stamp['commit']} on {stamp['date']}, on the "
        "shared 2-core machine (CPU seconds do not depend on its load).",
        "",
        "Each motion of `reftraj.optimize.direct.bound_motions` judged by `verify()`: its time "
        "to rest [s] if verified, else '-' (the first violation is in the .jsonl). 'sampled': "
        "where none of those verifies, the first of `sampled_bound_motions` (seed 0, the "
        "optimizer's default budget) that does, as the optimizer tries them. 'from sync' "
        "/ 'from RRT seed 0': one `optimize()` start from the sync motion / from the Ruckig "
        "(blend) motion of RRT seed 0, on the tasks where no bound motion verifies (with "
        "`--nlp`).",
        "",
        "| task | bound [s] | "
        + " | ".join(motions)
        + " | sampled (first verified of the budget) | from sync | from RRT seed 0 |",
        "|---|---|" + "---|" * len(motions) + "---|---|---|",
    ]
    for r in rows:
        cells = [
            f"{m['time_to_rest']:.4f}" if m["verified"] else "-" for m in r["motions"].values()
        ]
        md.append(
            f"| {r['task']} | {r['bound']:.4f} | "
            + " | ".join(cells)
            + f" | {_s(r.get('sampled'))} | {_t(r.get('from_sync'))} | {_t(r.get('from_rrt0'))} |"
        )
    write_results("optimum_direct", args.tag, rows, stamp, md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
