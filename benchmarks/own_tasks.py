"""Our own task family (UR5 and Panda in front of our bookshelf): planning and RL, measured.

Run: ``python benchmarks/own_tasks.py [--part planning|rl|all] [--seeds N] [--first-seed K]
[--quick] [--time-limit 10] [--budget 1000000] [--tasks ur5-bookshelf-1,...] [--out benchmarks/results]``.

Planning (``--part planning``): for every task and seed ``0 .. N-1`` (default 20), our RRT-Connect
+ shortcutting (:func:`reftraj.planning.plan_reference`) beside pyroboplan's RRT-Connect
(``RRTPlanner`` with ``rrt_connect`` and ``bidirectional_rrt``) + its shortcutting
(``shortcut_path``), on the same problem: the same Pinocchio model and the same collision model
(the robot's geometries with the scene's obstacles added as ``GeometryObject`` s and the same
collision pairs, the task's allowed pair left out: the task checker's ``geom_model``), the same
extension step (1 rad), the same shortcut budget (200 attempts) and the same time limit. Every
returned path of either planner is checked with our checker (certified continuous segment
checks); a pyroboplan path that collides counts as a failure and is reported separately
(pyroboplan checks its segments at discrete 0.05 rad samples). Times are wall-clock, planning +
shortcutting, median and 90th percentile over the successful seeds.

RL (``--part rl``): per task and seed (default 3 seeds), the reference planned with that seed,
then the full TD3 variant trained on the acceleration plant within ``--budget`` env steps
(default 1M), its kept policy handed over to the finisher and judged by the verifier beside the
PID tuned within the limits and Ruckig on the same reference: verified greedy success and time
to rest. The task file's settings apply (its episode length, by default a multiple of the
reference's Ruckig time, and its ``[training.*]`` overrides), then ``--set SECTION.FIELD=VALUE``
(the same overrides, TOML values, e.g. ``--set curriculum.kind='"reference"'``). ``--quick``:
3 seeds for planning, 1 seed and 20k steps for RL (a smoke run).

Writes ``own_tasks_<part>.md`` and ``.jsonl`` in ``--out`` (default ``benchmarks/results``),
every row stamped with the command, the commit and the date. The pyroboplan columns need
pyroboplan, installed without its dependencies (``pip install --no-deps pyroboplan==1.3.1``: its
metadata pins ``pin==4.0.0`` and requires Drake, which its RRT does not use; the RRT needs
Pinocchio, NumPy and meshcat); without it they are left out.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import statistics
import sys
import time
from pathlib import Path as FsPath
from typing import TYPE_CHECKING, Any

import numpy as np

sys.path.insert(0, str(FsPath(__file__).resolve().parent))

if TYPE_CHECKING:
    from reftraj.tasks import Task

TASKS = tuple(f"{arm}-bookshelf-{k}" for arm in ("ur5", "panda") for k in (1, 2, 3))
BASELINES = ("rrt-pid", "rrt-ruckig-stop", "rrt-ruckig-blend")
STEP = 1.0  # extension step of both planners [rad] (our RRTConfig default)
SHORTCUTS = 200  # shortcut attempts of both planners (our ShortcutConfig default)
PLANT = "acceleration"  # the RL part's plant
PYROBOPLAN_RESOLUTION = 0.05  # pyroboplan's discrete segment-check step [rad] (its default)


def own_task(name: str) -> Task:
    """A task of the family by name (a registered task file of ``reftraj/tasks/data``)."""
    from reftraj.tasks import make_task

    return make_task(name)


# ------------------------------------------------------------------------------ planning
def _path_length(waypoints: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(waypoints, axis=0), axis=1).sum())


def plan_ours(task: Task, seed: int, time_limit: float) -> dict[str, Any]:
    """Our RRT-Connect + shortcut on ``task`` with ``seed``; success, times [s], length [rad]."""
    from reftraj.errors import PlanningError
    from reftraj.planning import ReferenceConfig, RRTConfig, plan_reference

    cfg = ReferenceConfig(rrt=RRTConfig(step_size=STEP, max_time=time_limit))
    t0 = time.perf_counter()
    try:
        ref = plan_reference(task, np.random.default_rng(seed), cfg)
    except PlanningError as exc:
        return {"found": False, "time": time.perf_counter() - t0, "error": str(exc)}
    wall = time.perf_counter() - t0
    wp = ref.path.waypoints
    return {
        "found": True,
        "time": wall,
        "planning_time": ref.planning_time,
        "shortcut_time": ref.shortcut_time,
        "length": _path_length(wp),
        "free": task.checker.path_free(wp),
    }


def pyroboplan_models(task: Task) -> tuple[Any, Any]:
    """pyroboplan's inputs for ``task``: the robot's Pinocchio model and the collision model.

    The collision model is the task checker's: the robot's collision geometries, the scene's
    obstacles added as ``GeometryObject`` s on the universe joint, the robot's self-collision
    pairs and every moving geometry against every obstacle, the task's allowed pairs left out.
    """
    return task.robot.model, task.checker.geom_model


def plan_pyroboplan(
    task: Task, models: tuple[Any, Any], seed: int, time_limit: float
) -> dict[str, Any]:
    """pyroboplan's RRT-Connect + its shortcutting; the path checked with our checker."""
    from pyroboplan.planning.path_shortcutting import shortcut_path
    from pyroboplan.planning.rrt import RRTPlanner, RRTPlannerOptions

    model, collision_model = models
    options = RRTPlannerOptions(
        max_step_size=PYROBOPLAN_RESOLUTION,
        max_connection_dist=STEP,
        rrt_connect=True,
        bidirectional_rrt=True,
        max_planning_time=time_limit,
        rng_seed=seed,  # pyroboplan seeds numpy's global generator
        fast_return=True,
    )
    planner = RRTPlanner(model, collision_model, options=options)
    with contextlib.redirect_stdout(io.StringIO()):  # pyroboplan prints its progress
        t0 = time.perf_counter()
        path = planner.plan(np.array(task.start), np.array(task.goal))
        t_plan = time.perf_counter() - t0
        if not path:
            return {"found": False, "time": t_plan}
        t1 = time.perf_counter()
        short = shortcut_path(
            model, collision_model, path, max_iters=SHORTCUTS, max_step_size=PYROBOPLAN_RESOLUTION
        )
        t_short = time.perf_counter() - t1
    wp = np.array(short, dtype=float)
    return {
        "found": True,
        "time": t_plan + t_short,
        "planning_time": t_plan,
        "shortcut_time": t_short,
        "length": _path_length(wp),
        "free": task.checker.path_free(wp),
        "raw_free": task.checker.path_free(np.array(path, dtype=float)),
    }


def _stats(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Success (found and collision-free), colliding paths, median / p90 time [s], length."""
    ok = [r for r in rows if r["found"] and r["free"]]
    times = [r["time"] for r in ok]
    found = [r["time"] for r in rows if r["found"]]
    return {
        "runs": len(rows),
        "success": len(ok),
        "colliding": sum(1 for r in rows if r["found"] and not r["free"]),
        "not_found": sum(1 for r in rows if not r["found"]),
        # pyroboplan only: the planner's path before its shortcutting collides
        "raw_colliding": sum(1 for r in rows if r["found"] and not r.get("raw_free", True)),
        "median_time": statistics.median(times) if times else None,
        "p90_time": float(np.percentile(times, 90)) if times else None,
        "found_median_time": statistics.median(found) if found else None,
        "median_length": statistics.median(r["length"] for r in ok) if ok else None,
    }


def planning_part(
    tasks: list[str], seeds: int, time_limit: float, with_pyroboplan: bool
) -> list[dict[str, Any]]:
    """One row per task and planner, with every attempt in ``attempts``."""
    rows = []
    for name in tasks:
        task = own_task(name)
        models = pyroboplan_models(task) if with_pyroboplan else None
        runs: dict[str, list[dict[str, Any]]] = {"reftraj": [], "pyroboplan": []}
        for seed in range(seeds):
            runs["reftraj"].append({"seed": seed, **plan_ours(task, seed, time_limit)})
            if models is not None:
                runs["pyroboplan"].append(
                    {"seed": seed, **plan_pyroboplan(task, models, seed, time_limit)}
                )
        for planner, attempts in runs.items():
            if not attempts:
                continue
            row = {"task": name, "planner": planner, "time_limit": time_limit, **_stats(attempts)}
            rows.append({**row, "attempts": attempts})
            print(
                f"{name} {planner}: {row['success']}/{row['runs']} ({row['colliding']} "
                f"colliding), median {_f(row['median_time'])} s, p90 {_f(row['p90_time'])} s",
                flush=True,
            )
    return rows


# ------------------------------------------------------------------------------------ RL
def rl_one(
    name: str, seed: int, budget: int, overrides: dict[str, dict[str, Any]], eval_every: int
) -> dict[str, Any]:
    """Train the full variant on ``name`` with ``seed``; RL, PID and Ruckig, verified.

    The task file's settings apply (its episode length, by default ``factor`` times the
    reference's Ruckig time, and its ``[training.*]`` overrides), then ``overrides``.
    """
    from dataclasses import asdict, replace

    import torch

    from reftraj.bench.methods import evaluate_policy_method, run_baseline
    from reftraj.learners.train import TrainConfig, make_env_for_task, train, variant
    from reftraj.planning import plan_reference
    from reftraj.tasks import episode_steps_for, make_task_file
    from reftraj.tasks.taskfile import apply_overrides

    torch.set_num_threads(1)
    tf = make_task_file(name)
    task = tf.task
    ref = plan_reference(task, np.random.default_rng(seed))
    base = TrainConfig(total_steps=budget, seed=seed, eval_every=eval_every)
    cfg = tf.train_config(replace(base, env=replace(base.env, plant=PLANT)))
    cfg = apply_overrides(cfg, overrides, source="--set")
    steps = tf.episode.steps
    if steps == "auto":  # in plant steps; an action holds action_repeat of them (rounded up)
        plant_steps = episode_steps_for(task, ref.path, PLANT, tf.episode.factor)
        steps = -(-plant_steps // cfg.env.action_repeat)
    cfg = variant("full", replace(cfg, env=replace(cfg.env, max_steps=int(steps))))
    max_steps = max(1000, 3 * int(cfg.env.max_steps))
    t0 = time.perf_counter()
    res = train(make_env_for_task(task, ref.path, cfg), cfg)
    wall = time.perf_counter() - t0
    results = {"rl": evaluate_policy_method(res.policy(), task, "rl", ref.path, max_steps)}
    for method in BASELINES:
        results[method] = run_baseline(method, task, ref.path, max_steps=max_steps, plant=PLANT)
    spec = res.env.unwrapped.residual_spec()
    if spec is not None:  # the residual's follower alone (a zero correction), same finisher
        results["follower"] = evaluate_policy_method(
            spec.follower(PLANT), task, "follower", ref.path, max_steps
        )
    row: dict[str, Any] = {
        "task": name,
        "seed": seed,
        "budget": budget,
        "episode_steps": int(cfg.env.max_steps),
        "overrides": overrides,
        "curriculum": asdict(cfg.env.curriculum),
        "steps": res.steps,
        "wall_time": wall,
        "reference_length": _path_length(ref.path.waypoints),
        "rest_bound": task.rest_time_bound(cfg.env.dt),
        "curriculum_goals": res.curriculum.goals_reached,
        "curriculum_finished": res.curriculum.finished,
        "evaluations": res.evaluations,
    }
    for key, r in results.items():
        m = r.metrics
        row[f"{key}_verified"] = bool(m is not None and m.success)
        row[f"{key}_time_to_rest"] = m.time_to_rest if m is not None and m.success else None
        row[f"{key}_error"] = r.details.get("error")
    return row


def rl_part(
    tasks: list[str],
    seeds: int,
    budget: int,
    overrides: dict[str, dict[str, Any]],
    first_seed: int = 0,
) -> list[dict[str, Any]]:
    rows = []
    eval_every = max(1000, min(10_000, budget // 10))
    for name in tasks:
        for seed in range(first_seed, first_seed + seeds):
            row = rl_one(name, seed, budget, overrides, eval_every)
            rows.append(row)
            print(
                f"{name} seed {seed}: RL verified {row['rl_verified']} "
                f"({_f(row['rl_time_to_rest'])} s), PID {_f(row['rrt-pid_time_to_rest'])} s, "
                f"Ruckig blend {_f(row['rrt-ruckig-blend_time_to_rest'])} s, "
                f"{row['steps']} steps in {row['wall_time']:.0f} s",
                flush=True,
            )
    return rows


# -------------------------------------------------------------------------------- output
def _f(x: Any, digits: int = 3) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


#: explanation and columns of the planning table
_PLANNING = (
    (
        "Same model, same collision model (the task's allowed pair left out), same 1 rad step, "
        "200 shortcut attempts each, the same time limit per attempt. Success: a path found and "
        "certified collision-free by our checker (continuous segment checks); colliding: a path "
        "returned that our checker finds in collision (counted as a failure). Times: wall-clock "
        "planning + shortcutting over the successful seeds [s]. In brackets: pyroboplan's "
        "paths that collide before its shortcutting. Found median: over every returned path, "
        "colliding ones included. Why pyroboplan's shortcut paths collide: pyroboplan 1.3.1's "
        "`shortcut_path`, after checking the shortcut q_low -> q_high, keeps `path[:i_low] + "
        "path[i_high - 1:]` with q_high written at `i_high - 1`, dropping q_low: the spliced "
        "segment from the vertex before q_low to q_high is never checked (its own discrete check "
        "finds it colliding)."
    ),
    (
        "task | planner | success | colliding (before shortcut) | not found | "
        "median [s] | p90 [s] | found median [s] | median length [rad]"
    ),
)
#: explanation and columns of the RL table
_RL = (
    (
        "Full variant; time to rest at the goal [s] of verified motions (rest to rest within the "
        "plant's limits, collision-free along the whole motion); '-': not verified (the reason "
        "is in the .jsonl). Follower alone: with residual actions (`--set env.residual=S`), the "
        "residual's follower of the reference with a zero correction, same finisher. Bound: the "
        "obstacle-free rest-to-rest bound."
    ),
    (
        "task | seed | steps | episode | RL | PID | Ruckig stop | Ruckig blend | follower alone "
        "| bound | reference [rad] | curriculum goals | wall [s]"
    ),
)


def _row(cells: list[Any]) -> str:
    return "| " + " | ".join(str(c) for c in cells) + " |"


def _header(title: str, stamp: dict[str, str], text: str, columns: str) -> list[str]:
    """Title, provenance, the explanation and the table's header rows (``columns``: "a | b")."""
    made = f"Made by `{stamp['command']}` at commit {stamp['commit']} on {stamp['date']}"
    made += f" (machine: {stamp['machine']})." if "machine" in stamp else "."
    rule = "|---" * (columns.count("|") + 1) + "|"
    return [f"# Own tasks: {title}", "", made, "", text, "", _row([columns]), rule]


def planning_markdown(rows: list[dict[str, Any]], stamp: dict[str, str]) -> str:
    lines = _header("planning, our RRT-Connect + shortcut beside pyroboplan's", stamp, *_PLANNING)
    for r in rows:
        counts = [f"{r['success']}/{r['runs']}", f"{r['colliding']} ({r['raw_colliding']})"]
        times = [_f(r[k]) for k in ("median_time", "p90_time", "found_median_time")]
        cells = [
            r["task"],
            r["planner"],
            *counts,
            r["not_found"],
            *times,
            _f(r["median_length"], 2),
        ]
        lines.append(_row(cells))
    ours = {r["task"]: r for r in rows if r["planner"] == "reftraj"}
    theirs = {r["task"]: r for r in rows if r["planner"] == "pyroboplan"}
    ratios = [
        theirs[t]["median_time"] / ours[t]["median_time"]
        for t in ours
        if t in theirs and theirs[t]["median_time"] and ours[t]["median_time"]
    ]
    if ratios:
        lines += [
            "",
            f"pyroboplan's median time / ours: {min(ratios):.0f}x to {max(ratios):.0f}x "
            f"(tasks where both succeeded at least once).",
        ]
    return "\n".join(lines) + "\n"


def rl_markdown(rows: list[dict[str, Any]], stamp: dict[str, str]) -> str:
    lines = _header("RL on the acceleration plant beside the PID and Ruckig", stamp, *_RL)
    for r in rows:
        times = [_f(r.get(f"{k}_time_to_rest")) for k in ("rl", *BASELINES, "follower")]
        sizes = [_f(r["rest_bound"]), _f(r["reference_length"], 2), r["curriculum_goals"]]
        cells = [r["task"], r["seed"], r["steps"], r["episode_steps"], *times, *sizes]
        lines.append(_row([*cells, _f(r["wall_time"], 0)]))
    n_ok = sum(1 for r in rows if r["rl_verified"])
    lines += ["", f"RL verified: {n_ok}/{len(rows)} runs."]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--part", choices=["planning", "rl", "all"], default="all")
    ap.add_argument("--quick", action="store_true", help="a smoke run (few seeds, 20k RL steps)")
    ap.add_argument("--seeds", type=int, default=None, help="planning 20, RL 3 (quick: 3, 1)")
    ap.add_argument("--first-seed", type=int, default=0, help="RL seeds first .. first + N - 1")
    ap.add_argument("--time-limit", type=float, default=10.0, help="per planning attempt [s]")
    ap.add_argument("--budget", type=int, default=None, help="RL env steps (quick: 20000)")
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="SECTION.FIELD=VALUE",
        help="a training override as in a task file's [training.SECTION] (e.g. curriculum.kind="
        "'\"reference\"'); repeatable",
    )
    ap.add_argument("--tasks", default=",".join(TASKS))
    ap.add_argument("--no-pyroboplan", action="store_true")
    ap.add_argument(
        "--render", action="store_true", help="only rewrite the .md files from the .jsonl ones"
    )
    ap.add_argument("--out", type=FsPath, default=FsPath(__file__).resolve().parent / "results")
    args = ap.parse_args(argv)
    from reftraj.run_report import provenance
    from reftraj.tasks.taskfile_overrides import parse_override_items

    load = os.getloadavg()[0]
    stamp = {
        **provenance(),
        "machine": f"load average {load:.1f} on {os.cpu_count()} cores at the start",
    }
    tasks = [t for t in args.tasks.split(",") if t]
    unknown = sorted(set(tasks) - set(TASKS))
    if unknown:
        raise SystemExit(f"unknown tasks {unknown}; the family is {', '.join(TASKS)}")
    args.out.mkdir(parents=True, exist_ok=True)
    suffix = "_quick" if args.quick else ""
    if args.render:
        for part, render in (("planning", planning_markdown), ("rl", rl_markdown)):
            stem = args.out / f"own_tasks_{part}{suffix}"
            if stem.with_suffix(".jsonl").is_file():
                lines = stem.with_suffix(".jsonl").read_text().splitlines()
                rows = [json.loads(line) for line in lines if line.strip()]
                stem.with_suffix(".md").write_text(render(rows, rows[0]))
        return 0
    if args.part in ("planning", "all"):
        with_pyroboplan = not args.no_pyroboplan
        if with_pyroboplan:
            try:
                import pyroboplan.planning.rrt  # noqa: F401
            except ImportError:
                print("pyroboplan is not installed: its columns are left out", file=sys.stderr)
                with_pyroboplan = False
        seeds = args.seeds or (3 if args.quick else 20)
        rows = planning_part(tasks, seeds, args.time_limit, with_pyroboplan)
        _write(args.out / f"own_tasks_planning{suffix}", rows, stamp, planning_markdown)
    if args.part in ("rl", "all"):
        seeds = args.seeds or (1 if args.quick else 3)
        budget = args.budget or (20_000 if args.quick else 1_000_000)
        rows = rl_part(tasks, seeds, budget, parse_override_items(args.set), args.first_seed)
        _write(args.out / f"own_tasks_rl{suffix}", rows, stamp, rl_markdown)
    return 0


def _write(stem: FsPath, rows: list[dict[str, Any]], stamp: dict[str, str], render: Any) -> None:
    from reftraj._io import json_dumps

    with stem.with_suffix(".jsonl").open("w") as fh:
        for row in rows:
            fh.write(json_dumps({**row, **stamp}) + "\n")
    stem.with_suffix(".md").write_text(render(rows, stamp))
    print("wrote", stem.with_suffix(".md"))


if __name__ == "__main__":
    raise SystemExit(main())
