"""Tuning of the PID baseline per task: the paper's "fine-tuned" RRT + shortcut + PID.

:func:`tune_pid` searches the gains and the reference speed of a
:class:`~reftraj.control.pid.PIDTracker` for the fastest run that reaches the goal without
collision: a coarse grid, then a pattern search around the best point. Every trial is a
:func:`reftraj.rollout.rollout` in the task's simulator, so this lives beside the benchmark
methods, not among the controllers.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from reftraj._validate import check_nq
from reftraj.control.pid import Gain, PIDConfig, PIDTracker
from reftraj.errors import ConfigError, PlanningError

if TYPE_CHECKING:
    from reftraj.metrics import Metrics
    from reftraj.planning.path import Path
    from reftraj.sim import KinematicSim
    from reftraj.tasks.task import Task

__all__ = ["PIDTuneConfig", "TuneResult", "tune_pid"]


@dataclass(frozen=True)
class PIDTuneConfig:
    """Search space and budget of :func:`tune_pid`.

    The search evaluates the untuned ``base`` config, then the grid ``kp_grid x speed_grid x
    feedforward`` (with ``base``'s ki, kd), then a pattern search around the best point over
    (kp, speed, ki, kd): each iteration tries kp times/divided by a factor (1.5 at first),
    speed plus/minus a step (0.1 at first), ki and kd doubled, halved or zeroed (or switched on
    at ``kp^2 / 16`` and ``0.1``), moves to the best improvement, and otherwise shrinks the
    steps (factors to their square root, the speed step halved) until the speed step is below
    0.01. With an ``rng`` given, ``random_trials`` log-normal perturbations of the incumbent
    follow. Gains are tuned as scalars (the same on every joint: the reference already scales
    each joint by its velocity limit).

    A trial is successful when it reaches the goal radius without any collision (and, with
    ``max_acceleration_ratio``, without any joint exceeding that multiple of its acceleration
    limit); the fastest (fewest steps) successful trial wins, ties going to the lower RMS
    acceleration. Trials are cut when they collide or run past the incumbent's step count.

    Args:
        base: untuned starting config; its integral_limit and dt are kept. Default PIDConfig().
        kp_grid: proportional gains [1/s] of the grid, each >= 0; the default tops out near
            ``1 / dt`` (deadbeat for dt = 3.5 ms); ``kp * dt >= 2`` is unstable.
        speed_grid: reference speeds of the grid, each in (0, 1].
        feedforward: feed-forward settings of the grid.
        refine_iterations: maximum pattern-search iterations, >= 0.
        random_trials: random perturbations when an rng is given, >= 0.
        max_trials: maximum rollouts in all, >= 1.
        max_steps: step budget of one rollout, >= 1.
        max_acceleration_ratio: reject trials with |qdd_i| > ratio * a_i on some joint
            (the velocity plant does not enforce acceleration limits; the acceleration plant
            keeps every trial within them); None accepts any.
        time_budget: wall-clock limit [s] of the search (makes the result depend on the
            machine); None: only the trial limits apply.
    """

    base: PIDConfig | None = None
    kp_grid: tuple[float, ...] = (5.0, 10.0, 20.0, 40.0, 80.0, 140.0, 200.0, 285.0)
    speed_grid: tuple[float, ...] = (0.4, 0.6, 0.8, 0.9, 1.0)
    feedforward: tuple[bool, ...] = (True, False)
    refine_iterations: int = 30
    random_trials: int = 16
    max_trials: int = 400
    max_steps: int = 1000
    max_acceleration_ratio: float | None = None
    time_budget: float | None = None

    def __post_init__(self) -> None:
        if self.base is not None and not isinstance(self.base, PIDConfig):
            raise ConfigError("base must be a PIDConfig or None", input="base", value=self.base)
        try:
            kp = tuple(float(x) for x in self.kp_grid)
            sp = tuple(float(x) for x in self.speed_grid)
        except (TypeError, ValueError) as exc:
            raise ConfigError(
                f"kp_grid and speed_grid must be sequences of numbers ({exc})", input="kp_grid"
            ) from None
        if not kp or not all(math.isfinite(x) and x >= 0 for x in kp):
            raise ConfigError(
                f"kp_grid must be non-empty, finite, >= 0; got {self.kp_grid!r}", input="kp_grid"
            )
        if not sp or not all(0.0 < x <= 1.0 for x in sp):
            raise ConfigError(
                f"speed_grid entries must be in (0, 1], got {self.speed_grid!r}",
                input="speed_grid",
            )
        ff = tuple(bool(x) for x in self.feedforward)
        if not ff:
            raise ConfigError("feedforward must list at least one setting", input="feedforward")
        object.__setattr__(self, "kp_grid", kp)
        object.__setattr__(self, "speed_grid", sp)
        object.__setattr__(self, "feedforward", ff)
        for name, low in (
            ("refine_iterations", 0),
            ("random_trials", 0),
            ("max_trials", 1),
            ("max_steps", 1),
        ):
            v = getattr(self, name)
            if not (isinstance(v, int) and not isinstance(v, bool) and v >= low):
                raise ConfigError(f"{name} must be an int >= {low}, got {v!r}", input=name, value=v)
        r = self.max_acceleration_ratio
        if r is not None and not (math.isfinite(r) and r > 0):
            raise ConfigError(
                f"max_acceleration_ratio must be > 0 or None, got {r!r}",
                input="max_acceleration_ratio",
            )
        b = self.time_budget
        if b is not None and not (math.isfinite(b) and b > 0):
            raise ConfigError(
                f"time_budget must be > 0 [s] or None, got {b!r}", input="time_budget"
            )


@dataclass(frozen=True)
class TuneResult:
    """Outcome of :func:`tune_pid`.

    Attributes:
        config: the winning gains and speed.
        time_to_goal: its time to reach the goal [s].
        metrics: its full metrics (clearance included).
        baseline_time: time to goal [s] of the untuned base config (None if it failed).
        trials: every evaluated (config, metrics) in order; trial metrics skip the clearance
            (None), and those of cut trials describe the cut rollout.
        wall_time: seconds the search took.
    """

    config: PIDConfig
    time_to_goal: float
    metrics: Metrics
    baseline_time: float | None
    trials: list[tuple[PIDConfig, Metrics]] = field(repr=False)
    wall_time: float = 0.0


def tune_pid(
    task: Task,
    path: Path,
    config: PIDTuneConfig | None = None,
    rng: np.random.Generator | None = None,
    sim: KinematicSim | None = None,
    plant: str | None = None,
) -> TuneResult:
    """Search PID gains and reference speed for the fastest collision-free run to the goal.

    Args:
        task: the task (start, goal, goal radius, robot, checker).
        path: the reference path [rad], shape (N, nq), from the start to the goal.
        config: search space and budget (see :class:`PIDTuneConfig`).
        rng: enables the final random perturbations; None keeps the search deterministic.
        sim: simulator to reuse (built from the task if None).
        plant: the plant of a simulator built here (default
            :data:`reftraj.sim.DEFAULT_PLANT`, the acceleration-limited one); with a ``sim``,
            None or its plant.

    Returns:
        The best configuration, its time and metrics, and every trial.

    Raises:
        ConfigError: bad config or a path that does not fit the task.
        PlanningError: no trial reached the goal without collision.
    """
    from reftraj.metrics import metrics
    from reftraj.rollout import rollout
    from reftraj.sim import DEFAULT_PLANT, KinematicSim

    cfg = config if config is not None else PIDTuneConfig()
    if not isinstance(cfg, PIDTuneConfig):
        raise ConfigError("config must be a PIDTuneConfig", input="config", value=cfg)
    check_nq(task.robot.nq, path.nq, "path", task)
    base = cfg.base if cfg.base is not None else PIDConfig()
    if sim is None:
        sim = KinematicSim(task.robot, task.checker, dt=base.dt, plant=plant or DEFAULT_PLANT)
    elif plant is not None and plant != sim.plant:
        raise ConfigError(
            f"plant={plant!r} but the given sim uses {sim.plant!r}", input="plant", value=plant
        )
    t0 = time.perf_counter()
    trials: list[tuple[PIDConfig, Metrics]] = []
    seen: dict[tuple[Any, ...], tuple[int, float] | None] = {}
    best: list[Any] = [None, None]  # [score (steps, rms_acc), config]
    acc_lim = np.asarray(task.robot.limits.acceleration)

    def out_of_budget() -> bool:
        if len(trials) >= cfg.max_trials:
            return True
        return cfg.time_budget is not None and time.perf_counter() - t0 > cfg.time_budget

    def evaluate(c: PIDConfig) -> tuple[int, float] | None:
        key = (c.kp, c.ki, c.kd, round(c.speed, 9), c.feedforward)
        if key in seen:
            return seen[key]
        if out_of_budget():
            return None
        limit = cfg.max_steps if best[0] is None else min(cfg.max_steps, best[0][0])
        limit = max(limit, 1)
        ro = rollout(PIDTracker(path, c), task, sim=sim, max_steps=limit, stop_on_collision=True)
        m = metrics(ro, task, clearance_stride=None, verify=False)
        trials.append((c, m))
        ok = m.reached_clean
        if ok and cfg.max_acceleration_ratio is not None:
            ok = bool(np.all(m.max_acceleration_joint <= cfg.max_acceleration_ratio * acc_lim))
        score = (int(ro.reached_step), m.rms_acceleration) if ok else None  # type: ignore[arg-type]
        seen[key] = score
        if score is not None and (best[0] is None or _better(score, best[0])):
            best[0], best[1] = score, c
        return score

    base_score = evaluate(base)
    baseline_time = None if base_score is None else base_score[0] * base.dt
    for speed in sorted(cfg.speed_grid, reverse=True):
        for ff in cfg.feedforward:
            for kp in sorted(cfg.kp_grid, reverse=True):
                evaluate(replace(base, kp=kp, speed=speed, feedforward=ff))
    if best[0] is None:
        raise PlanningError(
            f"tune_pid: none of {len(trials)} PID trials reached the goal of task {task.name!r} "
            f"without collision within {cfg.max_steps} steps",
            input="path",
        )
    _pattern_search(best, evaluate, cfg, out_of_budget)
    if rng is not None:
        for _ in range(cfg.random_trials):
            if out_of_budget():
                break
            c = best[1]
            kp0 = _scalar(c.kp)
            cand = replace(
                c,
                kp=float(kp0 * math.exp(rng.normal(0.0, 0.2))),
                speed=float(np.clip(c.speed + rng.normal(0.0, 0.03), 0.01, 1.0)),
            )
            evaluate(cand)
    win: PIDConfig = best[1]
    final = rollout(PIDTracker(path, win), task, sim=sim, max_steps=cfg.max_steps)
    m_final = metrics(final, task, reference=path)
    assert final.reached_step is not None
    return TuneResult(
        config=win,
        time_to_goal=final.reached_step * win.dt,
        metrics=m_final,
        baseline_time=baseline_time,
        trials=trials,
        wall_time=time.perf_counter() - t0,
    )


def _better(a: tuple[int, float], b: tuple[int, float]) -> bool:
    """Fewer steps wins; at equal steps a lower RMS acceleration, by more than rounding."""
    return a[0] < b[0] or (a[0] == b[0] and a[1] < b[1] * (1.0 - 1e-9))


def _scalar(g: Gain) -> float:
    return float(np.mean(g)) if isinstance(g, tuple) else float(g)


def _pattern_search(
    best: list[Any],
    evaluate: Any,
    cfg: PIDTuneConfig,
    out_of_budget: Any,
) -> None:
    """Best-improvement pattern search around ``best[1]`` (updated in place by ``evaluate``)."""
    f_kp, d_speed, f_ki, f_kd = 1.5, 0.1, 2.0, 2.0
    for _ in range(cfg.refine_iterations):
        if out_of_budget() or d_speed < 0.01:
            return
        c: PIDConfig = best[1]
        kp, ki, kd = _scalar(c.kp), _scalar(c.ki), _scalar(c.kd)
        cands: list[PIDConfig] = [
            replace(c, kp=kp * f_kp),
            replace(c, kp=kp / f_kp),
            replace(c, speed=min(1.0, c.speed + d_speed)),
            replace(c, speed=max(0.01, c.speed - d_speed)),
        ]
        cands += (
            [replace(c, ki=ki * f_ki), replace(c, ki=ki / f_ki), replace(c, ki=0.0)]
            if ki > 0
            else [replace(c, ki=kp * kp / 16.0)]
        )
        cands += (
            [replace(c, kd=kd * f_kd), replace(c, kd=kd / f_kd), replace(c, kd=0.0)]
            if kd > 0
            else [replace(c, kd=0.1)]
        )
        for cand in cands:
            evaluate(cand)
        if best[1] is c:  # no improvement: refine the steps
            f_kp, f_ki, f_kd, d_speed = (
                math.sqrt(f_kp),
                math.sqrt(f_ki),
                math.sqrt(f_kd),
                d_speed / 2.0,
            )
