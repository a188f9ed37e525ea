"""Cells: the units of work of a suite, and the function that runs each kind.

A :class:`Cell` is one point of a suite's grid with one seed (``task=bookshelf-1, method=rl,
plant=acceleration, seed=3``). :func:`run_cell` runs it in a fresh state: it seeds Python's,
NumPy's and torch's global generators from the cell's key and uses one torch thread, and every
random draw of the work itself comes from generators seeded by the cell's ``seed`` (the
planner's, the learner's), so a cell gives the same numbers on any executor, in any order,
alone or beside others; only the timing columns (:data:`TIMING_COLUMNS`) differ.

A cell returns a :class:`CellOutput`: its rows (one per evaluation: flat dicts of numbers,
strings, booleans and None) and its artifacts (file name -> bytes, e.g. a trajectory's
accelerations for the Figure 5 plot), which the run writes into its folder.
"""

from __future__ import annotations

import contextvars
import hashlib
import io
import itertools
import json
import math
import random
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path as FsPath
from typing import Any

import numpy as np

from reftraj.bench.suite.config import SuiteConfig
from reftraj.errors import ConfigError

__all__ = ["TIMING_COLUMNS", "Cell", "CellOutput", "expand", "run_cell"]

#: Columns that measure time on the machine or how the run went (they differ between runs;
#: every other column of a cell's rows is the same for the same key).
TIMING_COLUMNS = frozenset(
    {
        "setup_time",
        "wall_time",
        "steps_per_s",
        "cell_time",
        "ours",
        "reference",
        "ratio",
        "resumed_training",
    }
)

#: The running cell's work folder (:attr:`Cell.work_dir`), for its training's checkpoints.
_WORK: contextvars.ContextVar[str | None] = contextvars.ContextVar("work_dir", default=None)

#: Grid key -> the cell parameter it gives (``tasks = [...]`` gives each cell a ``task``).
_PARAM = {
    "tasks": "task",
    "methods": "method",
    "plants": "plant",
    "variants": "variant",
    "cases": "case",
    "caps": "cap",
    "measures": "measure",
}


@dataclass(frozen=True)
class Cell:
    """One unit of work: a grid point with one seed.

    Attributes:
        kind: the suite's kind (which function runs it).
        params: parameter -> value (``task``, ``method``, ``plant``, ``seed``, ...).
        settings: the suite's settings (budgets), the same for every cell of a run.
        work_dir: where the cell's training checkpoints itself (None: nowhere); a cell stopped
            mid-training continues from its checkpoint there when it runs again. Not part of
            the key.
    """

    kind: str
    params: dict[str, Any]
    settings: dict[str, Any] = field(default_factory=dict)
    work_dir: str | None = field(default=None, compare=False)

    @property
    def key(self) -> str:
        """``task=bookshelf-1,method=rl,seed=0``: the parameters sorted, the cell's identity."""
        return ",".join(f"{k}={_text(v)}" for k, v in sorted(self.params.items()))

    @property
    def id(self) -> str:
        """A file-name-safe id of the key: 16 hex digits of its SHA-256."""
        return hashlib.sha256(self.key.encode()).hexdigest()[:16]

    def seed_globals(self) -> None:
        """Seed Python's, NumPy's and torch's global generators from the key."""
        s = int(hashlib.sha256(self.key.encode()).hexdigest()[:8], 16)
        random.seed(s)
        np.random.seed(s)  # noqa: NPY002 - the legacy global generator, for libraries using it
        try:
            import torch
        except ImportError:  # pragma: no cover - torch is a dependency
            return
        torch.manual_seed(s)
        torch.set_num_threads(1)


@dataclass
class CellOutput:
    """What a cell produced: its rows and its artifacts (file name -> bytes)."""

    rows: list[dict[str, Any]]
    artifacts: dict[str, bytes] = field(default_factory=dict)


def _text(v: Any) -> str:
    return json.dumps(v, separators=(",", ":")) if isinstance(v, list | dict) else str(v)


def _applies(kind: str, p: dict[str, Any]) -> bool:
    """Whether a grid point is meaningful (e.g. the unlimited PID only on the velocity plant)."""
    if kind != "methods":
        return True
    from reftraj.bench.methods import OPTIMAL, baselines_for

    m, plant = p["method"], p["plant"]
    if m == OPTIMAL:
        return plant != "velocity"
    if m == "rl":
        return True
    return m in baselines_for(plant)


def _known(suite: SuiteConfig) -> dict[str, list[Any]]:
    """Grid key -> the values it accepts (for this suite's kind)."""
    from reftraj.bench.methods import BASELINES, OPTIMAL
    from reftraj.bench.suite.perf import MEASURES
    from reftraj.learners.train_config import VARIANTS
    from reftraj.sim import PLANTS
    from reftraj.tasks import available_tasks

    methods = [*BASELINES, OPTIMAL, "rl"]
    return {
        "tasks": list(available_tasks()),
        "methods": ["bound", *_FRONTIER] if suite.kind == "frontier" else methods,
        "plants": list(PLANTS),
        "variants": list(VARIANTS),
        "measures": sorted(MEASURES),
    }


def _check(suite: SuiteConfig) -> None:
    """Refuse a grid value no cell could run (before anything is written)."""
    known = _known(suite)
    where = f"suite file {suite.source}" + (" ([quick] values)" if suite.quick else "")
    for key, values in suite.grid.items():
        for v in values:
            if key == "cases":
                try:
                    _case(v)
                except ConfigError as exc:
                    raise ConfigError(f"{where}: grid.cases: {exc}", input="grid.cases") from exc
            elif key == "caps":
                if isinstance(v, bool) or not isinstance(v, int | float) or not v > 0:
                    raise ConfigError(
                        f"{where}: grid.caps must hold numbers > 0, got {v!r}", input="grid.caps"
                    )
            elif v not in known[key]:
                raise ConfigError(
                    f"{where}: grid.{key} has {v!r}; expected one of {known[key]}",
                    input=f"grid.{key}",
                    value=v,
                )
    for key in ("plant", "task"):
        v = suite.settings.get(key)
        options = known["plants" if key == "plant" else "tasks"]
        if v is not None and v not in options:
            raise ConfigError(
                f"{where}: settings.{key} is {v!r}; expected one of {options}",
                input=f"settings.{key}",
                value=v,
            )


def expand(suite: SuiteConfig) -> list[Cell]:
    """The cells of ``suite``: the product of its grid with its seeds, in file order.

    Raises:
        ConfigError: a grid value no cell could run (an unknown task, method, plant, variant or
            measure, a malformed case or cap), naming the file and the key.
    """
    _check(suite)
    keys = list(suite.grid)
    cells = []
    for values in itertools.product(*(suite.grid[k] for k in keys)):
        p = {_PARAM[k]: v for k, v in zip(keys, values, strict=True)}
        if not _applies(suite.kind, p):
            continue
        for seed in range(suite.seeds):
            cells.append(Cell(suite.kind, {**p, "seed": seed}, dict(suite.settings)))
    return cells


def run_cell(cell: Cell) -> CellOutput:
    """Run one cell in a fresh state (see the module docstring) and return its output.

    Every row gets the cell's parameters and ``cell_time`` (seconds the cell took).
    """
    cell.seed_globals()
    fn = _KINDS.get(cell.kind)
    if fn is None:
        raise ConfigError(f"unknown cell kind {cell.kind!r}", input="kind", value=cell.kind)
    t0 = time.perf_counter()
    token = _WORK.set(cell.work_dir)
    try:
        out = fn(cell.params, cell.settings)
    finally:
        _WORK.reset(token)
    dt = time.perf_counter() - t0
    out.rows = [{**cell.params, **_flat(r), "cell_time": dt} for r in out.rows]
    return out


def _flat(row: dict[str, Any]) -> dict[str, Any]:
    """A row as CSV-ready values: nested values as JSON text, numpy scalars as Python ones."""
    out: dict[str, Any] = {}
    for k, v in row.items():
        if isinstance(v, np.generic):
            v = v.item()
        if isinstance(v, dict | list | tuple):
            v = json.dumps(v, default=str, separators=(",", ":"))
        out[k] = v
    return out


# ---------------------------------------------------------------------------- shared steps
def _train_config(s: dict[str, Any], seed: int, plant: str, variant_name: str = "full") -> Any:
    from dataclasses import replace

    from reftraj.learners.train import TrainConfig, variant

    base = TrainConfig(
        total_steps=int(s["train_steps"]),
        seed=seed,
        max_wall_time=float(s["max_time"]) or None,
        eval_every=int(s["eval_every"]),  # checkpoints: TrainConfig's cadence (a minute)
    )
    return variant(variant_name, replace(base, env=replace(base.env, plant=plant)))


def _train(
    task: Any, path: Any, s: dict[str, Any], seed: int, plant: str, variant_name: str
) -> tuple[Any, bool]:
    """Train ``variant_name`` on ``task`` along ``path`` (see :func:`_run_training`).

    As ``reftraj run`` trains it (:func:`reftraj.run.training_config`): the task file's
    settings (episode length, ``[training.*]``, a goal region) under the suite's budget, seed,
    plant, wall-time limit and evaluation cadence.
    """
    from dataclasses import replace

    from reftraj.run import _settings, _training_env, training_config
    from reftraj.tasks import available_tasks, resolve_task

    # the registered task's file (its settings), holding the very task the cell evaluates on
    # (the frontier's has capped limits)
    tf = replace(resolve_task(task.name if task.name in available_tasks() else task), task=task)
    base = _settings(
        tf,
        overrides=None,
        budget=int(s["train_steps"]),
        seed=seed,
        plant=plant,
        progress=False,
        max_wall_time=float(s["max_time"]) or None,
        checkpoint_every=None,
        checkpoint_seconds=None,
    )
    cfg = training_config(tf, replace(base, eval_every=int(s["eval_every"])), variant_name)
    return _run_training(_training_env(tf, path, cfg, seed), cfg)


def _run_training(env: Any, cfg: Any) -> tuple[Any, bool]:
    """Train in the cell's work folder, continuing its checkpoint when there is one.

    Returns the TrainResult and whether it continued a checkpoint.

    Training turns Ctrl-C and SIGTERM into a stop at the next episode boundary (with a
    checkpoint); a cell must not record such a run as finished, so the interruption goes on as a
    KeyboardInterrupt, and the cell continues from the checkpoint when it runs again. A
    checkpoint that cannot be resumed (corrupted, another configuration) is dropped.
    """
    from reftraj.errors import CheckpointError
    from reftraj.learners.train import train

    work = _WORK.get()
    resume = False
    if work is None:
        res = train(env, cfg)
    else:
        resume = (FsPath(work) / "checkpoint.pt").is_file()
        try:
            res = train(env, cfg, work, resume=resume)
        except CheckpointError:
            if not resume:
                raise
            shutil.rmtree(work, ignore_errors=True)
            resume = False
            res = train(env, cfg, work)
    if res.interrupted:
        raise KeyboardInterrupt(f"training interrupted at step {res.steps}")
    return res, resume


def _method(
    method: str, task: Any, path: Any, s: dict[str, Any], seed: int, plant: str
) -> tuple[Any, dict[str, Any]]:
    """Run ``method`` (a baseline, ``optimal`` or ``rl``) on ``plant``: its MethodResult, facts."""
    from reftraj.bench.methods import evaluate_policy_method, run_baseline

    paper = plant == "velocity"
    steps = int(s.get("max_steps", 1000))  # the rollout's step budget
    if method != "rl":
        return run_baseline(method, task, path, steps, plant=plant, paper=paper), {}
    res, resumed = _train(task, path, s, seed, plant, "full")
    facts = {
        "train_steps": res.steps,
        "wall_time": res.wall_time,
        "resumed_training": resumed,
    }
    ev = evaluate_policy_method(
        res.policy(), task, "rl", path, steps, details=facts, plant=plant, paper=paper
    )
    return ev, facts


def _reference(task_name: str, seed: int) -> tuple[Any, Any]:
    from reftraj.planning.reference import plan_reference
    from reftraj.tasks import make_task

    task = make_task(task_name)
    return task, plan_reference(task, np.random.default_rng(seed)).path


# ---------------------------------------------------------------------------- the kinds
def _methods(p: dict[str, Any], s: dict[str, Any]) -> CellOutput:
    """Table I: one method on one task and plant (the paper's yardstick on the velocity plant)."""
    task, path = _reference(p["task"], p["seed"])
    res, facts = _method(p["method"], task, path, s, p["seed"], p["plant"])
    row = {**res.row(), **facts, "yardstick": "paper" if p["plant"] == "velocity" else "rest"}
    row["rest_bound"] = task.rest_time_bound(0.0035)
    row["reference_waypoints"] = len(path)
    return CellOutput([row])


def _learning(p: dict[str, Any], s: dict[str, Any]) -> CellOutput:
    """Figures 3 and 6: one training run's curve (a row per evaluation) and its final result."""
    from reftraj.bench.methods import evaluate_policy_method

    task, path = _reference(p["task"], p["seed"])
    plant = str(s["plant"])
    res, resumed = _train(task, path, s, p["seed"], plant, p["variant"])
    rows: list[dict[str, Any]] = []
    hist = res.history
    k = 0
    for i, ev in enumerate(res.evaluations):
        window = []
        while k < len(hist) and hist[k]["step"] <= ev["step"]:
            window.append(hist[k])
            k += 1
        rows.append(
            {
                "row": "curve",
                "evaluation": i,
                "step": ev["step"],
                "episodes": len(window),
                "return_no_reference": _mean([h.get("return_no_reference") for h in window]),
                "return": _mean([h.get("return") for h in window]),
                **{
                    m: ev.get(m)
                    for m in (
                        "eval_success",
                        "eval_verified",
                        "eval_time_to_goal",
                        "eval_time_to_rest",
                    )
                },
                "goals_reached": window[-1]["goals_reached"] if window else None,
            }
        )
    fin = evaluate_policy_method(res.policy(), task, p["variant"], reference=path, plant=plant)
    rows.append(
        {
            "row": "final",
            "step": res.steps,
            **fin.row(),
            "method": p["variant"],
            "wall_time": res.wall_time,
            "resumed_training": resumed,
        }
    )
    return CellOutput(rows)


def _mean(values: list[Any]) -> float | None:
    xs = [float(v) for v in values if v is not None and math.isfinite(float(v))]
    return sum(xs) / len(xs) if xs else None


def _profiles(p: dict[str, Any], s: dict[str, Any]) -> CellOutput:
    """Figure 5: one method's motion; its per-joint accelerations as an artifact."""
    task, path = _reference(p["task"], p["seed"])
    plant = str(s["plant"])
    res, facts = _method(p["method"], task, path, s, p["seed"], plant)
    row = {**res.row(), **facts}
    arts = {}
    traj = res.trajectory
    if traj is not None:
        buf = io.BytesIO()
        np.savez(buf, q=traj.q, qd=traj.qd, qdd=traj.qdd, jerk=traj.jerk, dt=traj.dt)
        arts["trajectory.npz"] = buf.getvalue()
        lim = task.robot.limits.acceleration
        row["max_acceleration_ratio_per_joint"] = [
            float(x) for x in np.max(np.abs(traj.qdd), axis=0) / lim
        ]
    return CellOutput([row], arts)


def _case(value: Any) -> tuple[float, float, int]:
    if (
        not isinstance(value, list)
        or len(value) != 3
        or not all(isinstance(x, int | float) and not isinstance(x, bool) for x in value)
    ):
        raise ConfigError(
            f"a generalization case is [width_mm, height_mm, n_train], got {value!r}",
            input="grid.cases",
            value=value,
        )
    return float(value[0]), float(value[1]), int(value[2])


def _generalization(p: dict[str, Any], s: dict[str, Any]) -> CellOutput:
    """Table II: train on N goals of a W x H rectangle, count train / test successes.

    Test goals farther than the goal radius from the nominal goal (outside its success ball,
    where reaching the nominal goal would count as reaching them) are counted apart.
    """
    from reftraj.bench.methods import evaluate_policy_method
    from reftraj.env import make_goal_env
    from reftraj.metrics import metrics
    from reftraj.rollout import rollout
    from reftraj.tasks import GoalRegion, make_task, sample_goals

    width, height, n_train = _case(p["case"])
    seed, plant = int(p["seed"]), str(s["plant"])
    cfg = _train_config(s, seed, plant)
    env = make_goal_env(
        str(s["task"]), width, height, n_train, goal_seed=seed, reference_seed=seed,
        config=cfg.env,
    )  # fmt: skip
    from dataclasses import replace

    cfg = replace(cfg, env=env.config)
    res, resumed = _run_training(env, cfg)
    policy = res.policy()
    base = make_task(str(s["task"]))
    test = sample_goals(
        base, int(s["n_test"]), np.random.default_rng(10_000 + seed), GoalRegion(width, height)
    )
    radius = base.goal_radius

    def judge(tasks: list[Any]) -> list[tuple[bool, bool, bool]]:
        out = []
        for t in tasks:
            m = metrics(rollout(policy, t, max_steps=300), t, clearance_stride=None)
            ok = plant != "velocity" and evaluate_policy_method(policy, t, "rl").success
            outside = float(np.linalg.norm(t.goal - base.goal)) > radius
            out.append((bool(m.reached_clean), bool(ok), outside))
        return out

    tr = judge([base.with_goal(g) for g in env.goals])
    te = judge(test.tasks())
    far = [x for x in te if x[2]]
    row = {
        "width_mm": width,
        "height_mm": height,
        "n_train": n_train,
        "train_goals": len(tr),
        "train_reached": sum(x[0] for x in tr),
        "train_executable": sum(x[1] for x in tr),
        "test_goals": len(te),
        "test_reached": sum(x[0] for x in te),
        "test_executable": sum(x[1] for x in te),
        "test_unreachable_ik": len(test.unreachable),
        "test_outside_ball": len(far),
        "test_outside_reached": sum(x[0] for x in far),
        "test_outside_executable": sum(x[1] for x in far),
        "goal_radius": radius,
        "train_steps": res.steps,
        "wall_time": res.wall_time,
        "resumed_training": resumed,
    }
    return CellOutput([row])


#: Without a binding jerk limit, the acceleration ramps to its cap in this time [s].
_NOJERK_RAMP = 5e-4
_FRONTIER = {
    "ruckig-stop": ("rrt-ruckig-stop", False),
    "ruckig-blend": ("rrt-ruckig-blend", False),
    "ruckig-stop-nojerk": ("rrt-ruckig-stop", True),
    "ruckig-blend-nojerk": ("rrt-ruckig-blend", True),
    "pid": ("rrt-pid", False),
    "optimal": ("optimal", False),
    "rl": ("rl", False),
}


def _frontier(p: dict[str, Any], s: dict[str, Any]) -> CellOutput:
    """The frontier: one method under one acceleration cap (limits x cap) on one task."""
    from reftraj.planning.reference import plan_reference
    from reftraj.tasks import make_task

    method, cap = str(p["method"]), float(p["cap"])
    base = make_task(p["task"])
    lim = base.robot.limits.scaled(acceleration=cap, jerk=cap)
    task = base.with_limits(lim)
    bound = task.rest_time_bound(0.0035)
    head = {"method": method, "cap": cap, "rest_bound": bound}
    if method == "bound":
        return CellOutput([{**head, "verified": None, "time_to_rest": bound, "ratio_to_bound": 1}])
    if method not in _FRONTIER:
        raise ConfigError(
            f"unknown frontier method {method!r}: expected one of {['bound', *_FRONTIER]}",
            input="grid.methods",
            value=method,
        )
    name, nojerk = _FRONTIER[method]
    path = plan_reference(task, np.random.default_rng(p["seed"])).path
    run_task = (
        task.with_limits(lim.with_values(jerk=lim.acceleration / _NOJERK_RAMP)) if nojerk else task
    )
    res, facts = _method(name, run_task, path, s, p["seed"], "acceleration")
    m = res.metrics
    ok = m is not None and m.success
    t = m.time_to_rest if ok else None
    row = {
        **head,
        **facts,
        "verified": ok,
        "time_to_rest": t,
        "ratio_to_bound": t / bound if t else None,
        "acceleration_ratio": None if m is None else m.acceleration_ratio,
        "jerk_ratio": None if m is None else m.jerk_ratio,
        "error": res.details.get("error"),
    }
    return CellOutput([row])


def _perf(p: dict[str, Any], s: dict[str, Any]) -> CellOutput:
    from reftraj.bench.suite.perf import measure

    return CellOutput(measure(str(p["measure"]), s))


_KINDS: dict[str, Callable[[dict[str, Any], dict[str, Any]], CellOutput]] = {
    "methods": _methods,
    "learning": _learning,
    "profiles": _profiles,
    "generalization": _generalization,
    "frontier": _frontier,
    "perf": _perf,
}
