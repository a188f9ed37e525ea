"""The frontier: time to rest at the goal against an acceleration cap, per method.

Run: ``python benchmarks/frontier.py [--tasks bookshelf-1] [--caps 0.25 0.5 1 2 4]
[--seed 0] [--rl] [--budget 300000] [--max-time 600] [--jobs 2] [--out benchmarks/results]``.

For each task and cap c, the robot's acceleration limits (and, with them, the jerk limits) are
multiplied by c (``Task.with_limits``; c = 1 is the arm's published limits) and every method
runs on the acceleration plant under those limits, through the same rollout and the same
independent verifier:

* ``ruckig-stop`` / ``ruckig-blend``: the RRT + shortcut path time-parameterized by Ruckig with
  the capped acceleration and jerk limits (the jerk limit binds: a smoother motion than the plant
  asks for);
* ``ruckig-stop-nojerk`` / ``ruckig-blend-nojerk``: the same with a jerk limit high enough not
  to bind (acceleration / 0.5 ms): the same constraint set as the acceleration plant's, so the
  fair comparison with the PID and the RL policy, which the plant does not jerk-limit;
* ``pid``: the PID tuned within the cap on the acceleration plant, handed over to the finisher;
* ``rl`` (with ``--rl``): the TD3 variant trained under the cap on the acceleration plant
  (``--budget`` env steps), its kept (fastest verified) policy handed over to the finisher;
* ``bound``: the obstacle-free rest-to-rest bound within the capped limits
  (``reftraj.tasks.rest_time_bound``): no method can be faster.

A method is better only where its curve lies below the others'. Writes ``frontier_<tasks>.md``
(a table, with the constraint set of each number) and ``frontier_<tasks>.png`` (the curves) and
``.jsonl`` rows, each stamped with the command, the commit and the date.
"""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path as FsPath
from typing import Any

sys.path.insert(0, str(FsPath(__file__).resolve().parents[1]))

CAPS = (0.25, 0.5, 1.0, 2.0, 4.0)
#: Without a binding jerk limit: the acceleration ramps to its cap in this time [s].
NOJERK_RAMP = 5e-4
METHODS = (
    "ruckig-stop",
    "ruckig-blend",
    "ruckig-stop-nojerk",
    "ruckig-blend-nojerk",
    "pid",
    "rl",
)
CONSTRAINTS = {
    "ruckig-stop": "pos + vel + acc + jerk",
    "ruckig-blend": "pos + vel + acc + jerk",
    "ruckig-stop-nojerk": "pos + vel + acc (jerk not binding)",
    "ruckig-blend-nojerk": "pos + vel + acc (jerk not binding)",
    "pid": "pos + vel + acc (acceleration plant)",
    "rl": "pos + vel + acc (acceleration plant)",
    "bound": "pos + vel + acc, obstacles ignored",
}


def capped_task(task_name: str, cap: float, jerk_ramp: float | None = None) -> Any:
    """The task with acceleration (and jerk) limits multiplied by ``cap``; with ``jerk_ramp``
    the jerk limit is instead ``acceleration / jerk_ramp``."""
    from reftraj.tasks import make_task

    task = make_task(task_name)
    lim = task.robot.limits.scaled(acceleration=cap, jerk=cap)
    if jerk_ramp is not None:
        lim = lim.with_values(jerk=lim.acceleration / jerk_ramp)
    return task.with_limits(lim)


def _row(method: str, task_name: str, cap: float, res: Any, bound: float) -> dict[str, Any]:
    m = res.metrics
    ok = m is not None and m.success
    return {
        "task": task_name,
        "cap": cap,
        "method": method,
        "constraints": CONSTRAINTS[method],
        "verified": ok,
        "time_to_rest": m.time_to_rest if ok else None,
        "ratio_to_bound": (m.time_to_rest / bound) if ok and m.time_to_rest else None,
        "acceleration_ratio": None if m is None else m.acceleration_ratio,
        "jerk_ratio": None if m is None else m.jerk_ratio,
        "error": res.details.get("error")
        if m is None
        else (None if ok else m.verdict.summary() if m.verdict is not None else None),
    }


def run_cap(
    task_name: str,
    cap: float,
    seed: int,
    rl: bool,
    budget: int,
    max_time: float | None,
) -> list[dict[str, Any]]:
    """Every method on one task under one cap."""
    import numpy as np
    import torch

    torch.set_num_threads(1)
    from reftraj.bench.methods import evaluate_policy_method, run_baseline
    from reftraj.planning.reference import plan_reference

    task = capped_task(task_name, cap)
    ref = plan_reference(task, np.random.default_rng(seed))
    bound = task.rest_time_bound(0.0035)
    rows = [
        {
            "task": task_name,
            "cap": cap,
            "method": "bound",
            "constraints": CONSTRAINTS["bound"],
            "verified": None,
            "time_to_rest": bound,
            "ratio_to_bound": 1.0,
        }
    ]
    for method, base in (("ruckig-stop", "rrt-ruckig-stop"), ("ruckig-blend", "rrt-ruckig-blend")):
        rows.append(_row(method, task_name, cap, run_baseline(base, task, ref.path), bound))
        free = capped_task(task_name, cap, jerk_ramp=NOJERK_RAMP)
        res = run_baseline(base, free, ref.path)
        # judged on the acceleration plant's constraint set (no jerk limit) of the capped task
        rows.append(_row(f"{method}-nojerk", task_name, cap, res, bound))
    rows.append(_row("pid", task_name, cap, run_baseline("rrt-pid", task, ref.path), bound))
    if rl:
        from dataclasses import replace

        from reftraj.learners.train import TrainConfig, make_env_for_task, train, variant

        base_cfg = TrainConfig(total_steps=budget, seed=seed, max_wall_time=max_time)
        cfg = variant("full", replace(base_cfg, env=replace(base_cfg.env, plant="acceleration")))
        res = train(make_env_for_task(task, ref.path, cfg), cfg)
        ev = evaluate_policy_method(res.policy(), task, "rl", reference=ref.path)
        row = _row("rl", task_name, cap, ev, bound)
        row.update(steps=res.steps, wall_time=res.wall_time)
        rows.append(row)
    return rows


def _plot(rows: list[dict[str, Any]], path: FsPath, task_name: str) -> bool:
    """The frontier of one task as a PNG (``reftraj.viz.plot_frontier``); False where it cannot
    be drawn (no matplotlib, or no verified motion of the task)."""
    from reftraj.errors import ConfigError
    from reftraj.viz import plot_frontier

    try:
        plot_frontier(rows, task_name, path=path)
    except ConfigError as exc:  # matplotlib missing, or nothing verified
        print(f"no frontier plot of {task_name}: {exc}", file=sys.stderr)
        return False
    return True


def main(argv: list[str] | None = None) -> int:
    from reftraj.run import provenance

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tasks", nargs="*", default=["bookshelf-1"])
    ap.add_argument("--caps", nargs="*", type=float, default=list(CAPS))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--rl", action="store_true", help="also train the RL policy under each cap")
    ap.add_argument("--budget", type=int, default=300_000)
    ap.add_argument("--max-time", type=float, default=600.0)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--tag", default="")
    ap.add_argument("--out", default=str(FsPath(__file__).resolve().parent / "results"))
    args = ap.parse_args(argv)
    stamp = provenance()
    out = FsPath(args.out)
    out.mkdir(parents=True, exist_ok=True)
    names = "_".join(args.tasks) if len(args.tasks) <= 2 else f"{len(args.tasks)}tasks"
    stem = "frontier_" + names + (f"_{args.tag}" if args.tag else "")
    rows: list[dict[str, Any]] = []
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        futs = [
            pool.submit(run_cap, t, c, args.seed, args.rl, args.budget, args.max_time)
            for t in args.tasks
            for c in args.caps
        ]
        for fut in futs:
            for row in fut.result():
                row = {**row, **stamp}
                rows.append(row)
                with (out / f"{stem}.jsonl").open("a") as fh:
                    fh.write(json.dumps(row) + "\n")
                print(row["task"], row["cap"], row["method"], row["time_to_rest"], flush=True)
    methods = ["bound", *[m for m in METHODS if any(r["method"] == m for r in rows)]]
    lines = [
        "# Frontier: time to rest at the goal [s] against the acceleration cap",
        "",
        f"Made by `{stamp['command']}` at commit {stamp['commit']} on {stamp['date']}. "
        "Acceleration plant; the cap multiplies the published acceleration limits (and the jerk "
        "limits). Verified motions only ('-': none verified; the .jsonl says why).",
        "",
        "Constraint set of each column: "
        + "; ".join(f"{m}: {CONSTRAINTS[m]}" for m in methods)
        + ".",
        "",
    ]
    for task in args.tasks:
        lines += [
            f"## {task}",
            "",
            "| cap | " + " | ".join(methods) + " |",
            "|---|" + "---|" * len(methods),
        ]
        for cap in args.caps:
            cells = []
            for m in methods:
                r = next(
                    (x for x in rows if x["task"] == task and x["cap"] == cap and x["method"] == m),
                    None,
                )
                t = None if r is None else r["time_to_rest"]
                cells.append("-" if t is None else f"{t:.4f}")
            lines.append(f"| {cap:g} | " + " | ".join(cells) + " |")
        png = out / f"{stem}_{task}.png"
        if len(args.caps) > 1 and _plot(rows, png, task):
            lines += ["", f"![{task}]({png.name})"]
        lines.append("")
    (out / f"{stem}.md").write_text("\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
