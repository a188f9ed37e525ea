"""The ``perf`` suite's measurements: the code's speed beside its reference, in the same cell.

Each measurement times ours and its reference interleaved in the same process, so a change of
machine load hits both alike, and returns rows ``{quantity, unit, ours, reference_name,
reference, ratio}`` (ratio = ours / reference; for a throughput, reference / ours, so that a
ratio below 1 always means ours is faster). The measurements reuse ``benchmarks/perf_core.py``
and ``benchmarks/perf_learner.py`` (loaded from the source checkout):

* ``collision``: ``CollisionChecker.in_collision`` against the raw all-pairs
  ``pinocchio.computeCollisions``, on free and on random configurations;
* ``env_step``: ``ReachEnv.step`` against the collision check alone;
* ``planning``: RRT-Connect + shortcutting (``plan_reference``) against pyroboplan's
  RRT-Connect on the same problem (where installed), and our RRT-Connect alone against OMPL's
  with our checker (its solve time; where installed); the references' names carry their
  installed versions;
* ``ruckig``: Ruckig time-parameterization, blend against stop;
* ``td3_update``: our TD3 gradient step against the naive autograd step and Stable-Baselines3's
  TD3 ``train`` step (same network sizes and batch, where installed);
* ``training``: env steps per second of training (act + env step + updates) against
  Stable-Baselines3's TD3 ``learn`` on the same env.
"""

from __future__ import annotations

import importlib.util
import statistics
import sys
import time
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from reftraj.bench.suite.cells import CellOutput
from reftraj.errors import ConfigError

__all__ = ["MEASURES", "measure", "perf_cell"]

_BENCH = Path(__file__).resolve().parents[3] / "benchmarks"


def _bench_module(name: str) -> ModuleType:
    """``benchmarks/<name>.py`` of the source checkout as a module."""
    if name in sys.modules:
        return sys.modules[name]
    path = _BENCH / f"{name}.py"
    if not path.is_file():
        raise ConfigError(
            f"the perf suite needs {path} (a source checkout of reftraj)", input="measure"
        )
    if str(_BENCH) not in sys.path:
        sys.path.insert(0, str(_BENCH))
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


def _row(
    quantity: str,
    unit: str,
    ours: float,
    ref_name: str | None,
    ref: float | None,
    faster_low: bool = True,
) -> dict[str, Any]:
    ratio = None
    if ref:
        ratio = ours / ref if faster_low else ref / ours
    return {
        "quantity": quantity,
        "unit": unit,
        "ours": ours,
        "reference_name": ref_name,
        "reference": ref,
        "ratio": ratio,
    }


def _collision(s: dict[str, Any]) -> list[dict[str, Any]]:
    t = _bench_module("perf_core").bench_collision(int(s["n"]))
    return [
        _row(
            f"in_collision ({k})",
            "us",
            t[f"{k}_ours"],
            f"{_lib('pinocchio', 'pin')} computeCollisions",
            t[f"{k}_raw"],
        )
        for k in ("free", "random")
    ]


def _env_step(s: dict[str, Any]) -> list[dict[str, Any]]:
    t = _bench_module("perf_core").bench_env(int(s["n"]))
    return [_row("ReachEnv.step", "us", t["env_step"], "in_collision alone", t["in_collision"])]


def _ruckig(s: dict[str, Any]) -> list[dict[str, Any]]:
    t = _bench_module("perf_core").bench_timing(max(int(s["repeats"]), 1))
    return [_row("Ruckig blend (BookShelf 2 path)", "ms", t["blend"], "Ruckig stop", t["stop"])]


def _planning(s: dict[str, Any]) -> list[dict[str, Any]]:
    from reftraj.planning.reference import plan_reference
    from reftraj.tasks import make_task

    task = make_task("bookshelf-2")
    n = max(int(s["plans"]), 1)
    total, rrt = [], []
    for k in range(n):
        t0 = time.perf_counter()
        ref = plan_reference(task, np.random.default_rng(k))
        total.append((time.perf_counter() - t0) * 1e3)
        rrt.append(ref.planning_time * 1e3)
    rows = []
    ref_ms = _pyroboplan_ms(task, n)
    name = f"{_lib('pyroboplan', 'pyroboplan')} RRT-Connect"
    rows.append(_row("RRT-Connect + shortcut", "ms", statistics.median(total), name, ref_ms))
    ompl_ms = _ompl_ms(task, n)
    if ompl_ms is not None:
        # planner against planner: our RRT-Connect alone (no shortcutting) against OMPL's
        # solve time (getLastPlanComputationTime: without building its space and planner)
        name = f"{_lib('OMPL', 'ompl')} RRT-Connect, our checker (solve)"
        rows.append(_row("RRT-Connect (no shortcut)", "ms", statistics.median(rrt), name, ompl_ms))
    return rows


def _lib(label: str, dist: str) -> str:
    """``label`` and the installed version of the distribution ``dist`` (a reference's name)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return f"{label} {version(dist)}"
    except PackageNotFoundError:
        return label


def _ompl_ms(task: Any, n: int) -> float | None:
    """Median solve time [ms] of OMPL's RRT-Connect with our checker on ``task``; None if missing.

    The same checker as state validity checker and motion validator, the same step
    (``benchmarks/ompl_compare.py``); OMPL's log is set to warnings and its RNG seeded.
    """
    if importlib.util.find_spec("ompl") is None:
        return None
    cmp = _bench_module("ompl_compare")
    cmp.quiet_seeded()
    times = []
    for _ in range(n):
        path, solve = cmp.plan_ompl_timed(task.checker, task.start, task.goal, 5.0)
        if path is not None:
            times.append(solve * 1e3)
    return statistics.median(times) if times else None


def _pyroboplan_ms(task: Any, n: int) -> float | None:
    """Median time [ms] of pyroboplan's RRT-Connect on ``task``'s models; None if missing."""
    if importlib.util.find_spec("pyroboplan") is None:
        return None
    try:
        from pyroboplan.planning.rrt import RRTPlanner, RRTPlannerOptions
    except ImportError:
        return None
    robot = task.robot
    checker = task.checker
    times = []
    for k in range(n):
        opts = RRTPlannerOptions(
            bidirectional_rrt=True, max_planning_time=5.0, rrt_connect=True, rng_seed=k
        )
        planner = RRTPlanner(robot.model, checker.geom_model, options=opts)
        t0 = time.perf_counter()
        planner.plan(np.asarray(task.start), np.asarray(task.goal))
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times)


def _td3_update(s: dict[str, Any]) -> list[dict[str, Any]]:
    import torch

    import reftraj.learners.td3 as ours

    pl = _bench_module("perf_learner")
    torch.set_num_threads(1)
    n, repeats = max(int(s["update_steps"]), 1), max(int(s["repeats"]), 1)
    kw = pl._variant(False)
    runs: dict[str, Any] = {"ours": pl._learner_step(ours, kw), "naive": pl._naive_step(kw)}
    sb3 = _sb3_step(ours.TD3Config(**kw))
    if sb3 is not None:
        runs["sb3"] = sb3
    for fn in runs.values():
        fn(5)  # warm up (and compile)
    steps = {k: (lambda fn=fn: fn(1)) for k, fn in runs.items()}  # one gradient step a call
    us = _bench_module("_timing").interleaved_us(steps, n=n, repeats=repeats)
    med = {k: v / 1e3 for k, v in us.items()}
    rows = [
        _row("TD3 gradient step (plain)", "ms", med["ours"], "naive autograd step", med["naive"])
    ]
    if "sb3" in med:
        rows.append(
            _row(
                "TD3 gradient step (plain)",
                "ms",
                med["ours"],
                f"{_lib('Stable-Baselines3', 'stable-baselines3')} TD3.train",
                med["sb3"],
            )
        )
    return rows


def _sb3_model(cfg: Any, learning_starts: int = 0) -> Any:
    """SB3's TD3 on BookShelf 1 with our network sizes, batch and learning rate; None if missing.

    ``learning_starts``: env steps before its first gradient step.
    """
    if importlib.util.find_spec("stable_baselines3") is None:
        return None
    import gymnasium
    from stable_baselines3 import TD3

    import reftraj  # noqa: F401  (registers the envs)

    env = gymnasium.make("reftraj/BookShelf-1-v0")
    hidden = list(getattr(cfg, "hidden", (256, 256)))
    return TD3(
        "MlpPolicy",
        env,
        batch_size=int(cfg.batch_size),
        learning_rate=float(getattr(cfg, "actor_lr", 3e-4)),
        policy_kwargs={"net_arch": hidden},
        learning_starts=learning_starts,
        seed=0,
        device="cpu",
        verbose=0,
    )


def _sb3_step(cfg: Any) -> Any:
    batch = int(cfg.batch_size)
    model = _sb3_model(cfg, learning_starts=batch)
    if model is None:
        return None
    # fills the buffer with a batch and sets the model up: one gradient step, not one per step
    model.learn(total_timesteps=batch + 1)

    def run(n: int) -> None:
        model.train(gradient_steps=n, batch_size=int(cfg.batch_size))

    return run


def _training(s: dict[str, Any]) -> list[dict[str, Any]]:
    import torch

    import reftraj.learners.td3 as ours

    torch.set_num_threads(1)
    steps = max(int(s["env_steps"]), 1)
    t = _bench_module("perf_learner").bench_training(ours, steps)
    model = _sb3_model(ours.TD3Config())
    ref = None
    if model is not None:
        t0 = time.perf_counter()
        model.learn(total_timesteps=steps)
        ref = steps / (time.perf_counter() - t0)
    return [
        _row(
            "training throughput (BookShelf 1)", "env steps/s", t["steps_per_s"],
            f"{_lib('Stable-Baselines3', 'stable-baselines3')} TD3.learn", ref, faster_low=False,
        )
    ]  # fmt: skip


#: measure name -> function of the settings returning its rows.
MEASURES = {
    "collision": _collision,
    "env_step": _env_step,
    "planning": _planning,
    "ruckig": _ruckig,
    "td3_update": _td3_update,
    "training": _training,
}


def measure(name: str, settings: dict[str, Any]) -> list[dict[str, Any]]:
    """Run the measurement ``name`` (a key of :data:`MEASURES`) with the suite's settings."""
    fn = MEASURES.get(name)
    if fn is None:
        raise ConfigError(
            f"unknown perf measure {name!r}: expected one of {sorted(MEASURES)}",
            input="grid.measures",
            value=name,
        )
    return fn(settings)


def perf_cell(p: dict[str, Any], s: dict[str, Any]) -> CellOutput:
    """The ``perf`` suite's cell: the measurement ``p["measure"]`` (:func:`measure`)."""
    return CellOutput(measure(str(p["measure"]), s))
