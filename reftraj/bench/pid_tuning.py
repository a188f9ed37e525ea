"""Tuning of the PID baseline per task: the paper's "fine-tuned" RRT + shortcut + PID.

:func:`tune_pid` searches the gains and the reference speed of a
:class:`~reftraj.control.pid.PIDTracker` for the fastest run that reaches the goal without
collision, to rest (by default: the finisher's motion from the goal-ball entry counted) or to
the goal radius: a coarse grid, then a pattern search around the best point. Every trial is a
:func:`reftraj.rollout.rollout` in the task's simulator, so this lives beside the benchmark
methods, not among the controllers.

By default the grid of gains and the step budget adapt to the robot and the path (see
:class:`PIDTuneConfig`): the gains scale with the robot's acceleration-to-velocity ratio, the
budget with the time the reference takes at the slowest grid speed. When no trial succeeds, the
error counts why each failed (collision, acceleration limit, step budget) and names the nearest
miss.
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
    from reftraj.limits import Limits
    from reftraj.metrics import Metrics
    from reftraj.planning.path import Path
    from reftraj.rollout import Rollout
    from reftraj.sim import KinematicSim
    from reftraj.tasks.task import Task

__all__ = [
    "FIXED_KP_GRID",
    "KP_FACTORS",
    "OBJECTIVES",
    "PIDTuneConfig",
    "TuneResult",
    "auto_kp_grid",
    "auto_max_steps",
    "tune_pid",
]

#: What :func:`tune_pid` minimizes: ``"rest"``, the time to rest at the goal when the finisher
#: takes over at the goal-ball entry (the executable baselines); ``"goal"``, the time to the
#: goal radius (the paper's yardstick).
OBJECTIVES = ("rest", "goal")

#: The default kp grid in units of the robot's smallest acceleration-to-velocity ratio
#: ``min_i a_i / v_i`` [1/s]: factors <= 1 keep a tracker without feed-forward within the
#: acceleration limits at any speed; the larger ones reach deadbeat (``1 / dt``) for the stiff
#: arms (the MELFA: 22.5 / s; the example-robot-data arms' defaults: 5 / s).
KP_FACTORS = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 28.0, 40.0, 57.0)

#: The fixed kp grid [1/s] of session 4 (before the grid scaled with the limits), kept in the
#: default grid where it falls within the scaled grid's range: on the MELFA it adds gains
#: between the scaled ones (BookShelf 2: 0.343 s to rest instead of 0.350).
FIXED_KP_GRID = (5.0, 10.0, 20.0, 40.0, 80.0, 140.0, 200.0, 285.0)

#: A trial's score: (steps, RMS acceleration [rad/s^2]); fewer steps first.
_Score = tuple[int, float]


def auto_kp_grid(limits: Limits, dt: float) -> tuple[float, ...]:
    """The default kp grid [1/s] of :class:`PIDTuneConfig` for a robot's ``limits``.

    :data:`KP_FACTORS` times ``min_i a_i / v_i``, capped at ``1 / dt`` (deadbeat; ``kp * dt >=
    2`` is unstable), and the gains of :data:`FIXED_KP_GRID` between the smallest and the largest
    of those; without repeats, ascending.
    """
    scale = float(np.min(limits.acceleration / limits.velocity))
    scaled = {min(f * scale, 1.0 / dt) for f in KP_FACTORS}
    lo, hi = min(scaled), max(scaled)
    return tuple(sorted(scaled | {k for k in FIXED_KP_GRID if lo <= k <= hi}))


def auto_max_steps(
    path: Path, limits: Limits, speeds: tuple[float, ...], dt: float, goal_radius: float
) -> int:
    """The default step budget of one :func:`tune_pid` trial, at least 1000.

    The reference's duration at the slowest of ``speeds`` plus the settling of a gain at the
    acceleration limit (``kp = min_i a_i / v_i``, no feed-forward): the lag ``speed v_i / kp``
    decays to the goal radius in ``ln(lag / goal_radius) / kp`` seconds; plus 0.5 s.
    """
    slow = min(speeds)
    duration = path.time_bound(limits.velocity) / slow
    kp = float(np.min(limits.acceleration / limits.velocity))
    lag = slow * float(np.max(limits.velocity)) / kp
    settle = math.log(max(lag / goal_radius, math.e)) / kp
    return max(1000, math.ceil((duration + settle + 0.5) / dt))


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
    limit). The search above minimizes the steps to the goal-ball entry (ties going to the lower
    RMS acceleration). With ``objective="rest"`` (default) the successful trials are also scored
    by the steps to the entry plus the steps Ruckig needs from the entry state to rest at the
    goal (the finisher's motion, :class:`~reftraj.control.rest.RestPlanner`, one call per
    trial; a trial that would become the best by that score has its motion to rest planned
    and checked as the finisher does, limits and collisions, and counts only if it passes),
    and a second pattern search, from the
    best trial by that score, minimizes it: the winner is the fastest to rest, what the rrt-pid
    baseline on an executable plant is judged by. The two disagree: on BookShelf 1 the fastest
    gains to the goal radius (0.2625 s) arrive faster and take longer to stop (0.3325 s to rest
    against 0.315 s). With ``objective="goal"`` the winner is the fastest to the goal radius
    (the paper's yardstick). Trials are cut when they collide or run past the running stage's
    incumbent.

    Args:
        base: untuned starting config; its integral_limit and dt are kept. Default PIDConfig().
        kp_grid: proportional gains [1/s] of the grid, each >= 0; ``kp * dt >= 2`` is unstable.
            None (default): :func:`auto_kp_grid`, :data:`KP_FACTORS` times the robot's
            smallest acceleration-to-velocity ratio ``min_i a_i / v_i`` [1/s], capped at
            ``1 / dt``. Without feed-forward, a gain ``kp`` asks joint i for about
            ``kp * speed * v_i`` of acceleration, so the grid always holds gains within the
            acceleration limits (factors <= 1) as well as stiff ones up to deadbeat.
        speed_grid: reference speeds of the grid, each in (0, 1].
        feedforward: feed-forward settings of the grid.
        refine_iterations: maximum pattern-search iterations, >= 0.
        random_trials: random perturbations when an rng is given, >= 0.
        max_trials: maximum rollouts in all, >= 1.
        max_steps: step budget of one rollout, >= 1; None (default): :func:`auto_max_steps`,
            enough for the reference at the slowest grid speed plus the settling of a gain
            within the acceleration limits, at least 1000.
        max_acceleration_ratio: reject trials with |qdd_i| > ratio * a_i on some joint
            (the velocity plant does not enforce acceleration limits; the acceleration plant
            keeps every trial within them); None accepts any.
        time_budget: wall-clock limit [s] of the search (makes the result depend on the
            machine); None: only the trial limits apply.
        objective: what is minimized, one of :data:`OBJECTIVES`: ``"rest"`` (default) or
            ``"goal"`` (see above).
    """

    base: PIDConfig | None = None
    kp_grid: tuple[float, ...] | None = None
    speed_grid: tuple[float, ...] = (0.4, 0.6, 0.8, 0.9, 1.0)
    feedforward: tuple[bool, ...] = (True, False)
    refine_iterations: int = 30
    random_trials: int = 16
    max_trials: int = 400
    max_steps: int | None = None
    max_acceleration_ratio: float | None = None
    time_budget: float | None = None
    objective: str = "rest"

    def __post_init__(self) -> None:
        if self.base is not None and not isinstance(self.base, PIDConfig):
            raise ConfigError("base must be a PIDConfig or None", input="base", value=self.base)
        try:
            kp = tuple(float(x) for x in self.kp_grid) if self.kp_grid is not None else None
            sp = tuple(float(x) for x in self.speed_grid)
        except (TypeError, ValueError) as exc:
            raise ConfigError(
                f"kp_grid and speed_grid must be sequences of numbers ({exc})", input="kp_grid"
            ) from None
        if kp is not None and (not kp or not all(math.isfinite(x) and x >= 0 for x in kp)):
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
            if v is None and name == "max_steps":
                continue
            if not (isinstance(v, int) and not isinstance(v, bool) and v >= low):
                what = " or None" if name == "max_steps" else ""
                raise ConfigError(
                    f"{name} must be an int >= {low}{what}, got {v!r}", input=name, value=v
                )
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
        if self.objective not in OBJECTIVES:
            raise ConfigError(
                f"objective must be one of {OBJECTIVES}, got {self.objective!r}",
                input="objective",
                value=self.objective,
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
        rest_estimate: with ``objective="rest"``, the winner's time to rest [s] by the search's
            score (goal-ball entry + the checked motion to rest from there: the finisher, which
            may also switch elsewhere, is never slower); None with ``"goal"``.
    """

    config: PIDConfig
    time_to_goal: float
    metrics: Metrics
    baseline_time: float | None
    trials: list[tuple[PIDConfig, Metrics]] = field(repr=False)
    wall_time: float = 0.0
    rest_estimate: float | None = None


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
    limits = task.robot.limits
    kp_grid = cfg.kp_grid if cfg.kp_grid is not None else auto_kp_grid(limits, base.dt)
    max_steps = cfg.max_steps
    if max_steps is None:
        max_steps = auto_max_steps(path, limits, cfg.speed_grid, base.dt, task.goal_radius)
    t0 = time.perf_counter()
    trials: list[tuple[PIDConfig, Metrics]] = []
    # key -> (score to the goal, score to rest, the step limit it ran with: None if not cut)
    seen: dict[tuple[Any, ...], tuple[_Score | None, _Score | None, int | None]] = {}
    best_goal: list[Any] = [None, None]  # [score (steps, rms_acc), config]
    best_rest: list[Any] = [None, None]
    phase = [best_goal]  # the incumbent of the running stage: its score cuts the trials
    acc_lim = np.asarray(limits.acceleration)
    failures = _Failures(limits.names, max_steps)
    rest = _RestSteps(task, sim) if cfg.objective == "rest" else None

    def out_of_budget() -> bool:
        if len(trials) >= cfg.max_trials:
            return True
        return cfg.time_budget is not None and time.perf_counter() - t0 > cfg.time_budget

    def evaluate(c: PIDConfig) -> _Score | None:
        key = (c.kp, c.ki, c.kd, round(c.speed, 9), c.feedforward)
        inc = phase[0][0]
        limit = max(1, max_steps if inc is None else min(max_steps, inc[0]))
        prev = seen.get(key)
        if prev is not None and (prev[2] is None or prev[2] >= limit):
            return prev[0] if phase[0] is best_goal else prev[1]
        if out_of_budget():
            return None
        ro = rollout(PIDTracker(path, c), task, sim=sim, max_steps=limit, stop_on_collision=True)
        m = metrics(ro, task, clearance_stride=None, verify=False)
        trials.append((c, m))
        ok = m.reached_clean
        ratio = m.max_acceleration_joint / acc_lim
        if ok and cfg.max_acceleration_ratio is not None:
            ok = bool(np.all(ratio <= cfg.max_acceleration_ratio))
        cut = not ok and limit < max_steps  # a cut trial is slower, not a failure
        if not ok and not cut:
            failures.add(c, m, ratio)
        to_goal = to_rest = None
        if ok:
            assert ro.reached_step is not None
            to_goal = (int(ro.reached_step), m.rms_acceleration)
            n_rest = None if rest is None else rest.total(ro)
            if (
                rest is not None
                and n_rest is not None
                and (best_rest[0] is None or _better((n_rest, m.rms_acceleration), best_rest[0]))
            ):  # a new incumbent: its motion to rest must be free (the finisher's check)
                n_rest = rest.total(ro, checked=True)
            to_rest = None if n_rest is None else (n_rest, m.rms_acceleration)
        seen[key] = (to_goal, to_rest, limit if cut else None)
        for score, inc_ in ((to_goal, best_goal), (to_rest, best_rest)):
            if score is not None and (inc_[0] is None or _better(score, inc_[0])):
                inc_[0], inc_[1] = score, c
        return to_goal if phase[0] is best_goal else to_rest

    base_score = evaluate(base)
    baseline_time = None if base_score is None else base_score[0] * base.dt
    for speed in sorted(cfg.speed_grid, reverse=True):
        for ff in cfg.feedforward:
            for kp in sorted(kp_grid, reverse=True):
                evaluate(replace(base, kp=kp, speed=speed, feedforward=ff))
    if best_goal[0] is None:
        raise PlanningError(
            f"tune_pid: none of {len(trials)} PID trials of task {task.name!r} succeeded: "
            + failures.describe(cfg.max_acceleration_ratio, path, limits, cfg.speed_grid),
            input="path",
        )
    _pattern_search(best_goal, evaluate, cfg, out_of_budget)
    if rng is not None:
        for _ in range(cfg.random_trials):
            if out_of_budget():
                break
            c = best_goal[1]
            kp0 = _scalar(c.kp)
            cand = replace(
                c,
                kp=float(kp0 * math.exp(rng.normal(0.0, 0.2))),
                speed=float(np.clip(c.speed + rng.normal(0.0, 0.03), 0.01, 1.0)),
            )
            evaluate(cand)
    best = best_goal
    if rest is not None and best_rest[0] is not None:
        phase[0] = best = best_rest
        _pattern_search(best_rest, evaluate, cfg, out_of_budget)
    win: PIDConfig = best[1]
    final = rollout(PIDTracker(path, win), task, sim=sim, max_steps=max_steps)
    m_final = metrics(final, task, reference=path)
    assert final.reached_step is not None
    return TuneResult(
        config=win,
        time_to_goal=final.reached_step * win.dt,
        metrics=m_final,
        baseline_time=baseline_time,
        trials=trials,
        wall_time=time.perf_counter() - t0,
        rest_estimate=None if best is best_goal else best[0][0] * win.dt,
    )


class _RestSteps:
    """The ``"rest"`` objective: steps to the goal-ball entry plus Ruckig's steps to rest there.

    The finisher's planner (:class:`~reftraj.control.rest.RestPlanner`, jerk-limited on the
    jerk plant as :func:`~reftraj.control.finisher.finish` plans it) from the entry state of a
    rollout stopped at the goal-ball entry.
    """

    def __init__(self, task: Task, sim: KinematicSim) -> None:
        from reftraj.control.rest import RestPlanner

        self.planner = RestPlanner(task.robot.limits, sim.dt, jerk_limited=sim.plant == "jerk")
        self.checker = task.checker
        self.goal = np.asarray(task.goal, dtype=np.float64)
        self.dt = sim.dt

    def total(self, ro: Rollout, checked: bool = False) -> int | None:
        """Entry step + steps to rest; None when Ruckig finds no motion from the entry.

        ``checked``: the motion is planned and checked as the finisher checks it (limits across
        the hand-over, collisions along it) and its own duration counted; None if it fails.
        """
        from reftraj.control.finisher import check_finisher
        from reftraj.timing.trajectory import Trajectory

        k = ro.reached_step
        assert k is not None
        h = Trajectory.from_positions(ro.trajectory.q[: k + 1], self.dt)
        if checked:
            motion = check_finisher(self.planner, self.checker, k, h, self.goal)
            if isinstance(motion, str):
                return None
            return k + round(motion.duration / self.dt) - 1  # its last sample holds the goal
        try:
            dur = self.planner.duration(h.q[k], h.qd[k], h.qdd[k], self.goal, h.jerk[k])
        except ConfigError:
            return None
        return None if dur is None else k + round(dur / self.dt)


class _Failures:
    """Why the trials of :func:`tune_pid` failed, for its error.

    Each failed trial collided, never reached the goal radius, or exceeded the acceleration
    limit (the nearest miss is kept).
    """

    def __init__(self, names: tuple[str, ...], max_steps: int) -> None:
        self.names = names
        self.max_steps = max_steps
        self.collided = 0
        self.unreached = 0
        self.over = 0
        self.nearest: tuple[float, int, PIDConfig] | None = None  # (ratio, joint, config)

    def add(self, c: PIDConfig, m: Metrics, ratio: np.ndarray) -> None:
        if m.n_collisions > 0:
            self.collided += 1
        elif not m.reached_clean:
            self.unreached += 1
        else:
            self.over += 1
            j = int(np.argmax(ratio))
            if self.nearest is None or ratio[j] < self.nearest[0]:
                self.nearest = (float(ratio[j]), j, c)

    def describe(
        self,
        cap: float | None,
        path: Path,
        limits: Limits,
        speeds: tuple[float, ...],
    ) -> str:
        parts = []
        if self.over:
            assert self.nearest is not None
            r, j, c = self.nearest
            parts.append(
                f"{self.over} reached the goal but exceeded max_acceleration_ratio={cap} (the "
                f"nearest miss, kp={_scalar(c.kp):.3g} speed={c.speed:.3g} "
                f"feedforward={c.feedforward}, asked {r:.3g} x the acceleration limit of joint "
                f"{self.names[j]!r}; feed-forward starts the reference at speed * v in one step, "
                "and without it kp * speed * v is asked: lower kp_grid, feedforward=(False,), "
                "a larger max_acceleration_ratio or the acceleration plant)"
            )
        if self.collided:
            parts.append(f"{self.collided} collided")
        if self.unreached:
            slow = min(speeds)
            duration = path.time_bound(limits.velocity) / slow
            parts.append(
                f"{self.unreached} did not reach the goal radius within max_steps="
                f"{self.max_steps} (the reference alone takes {duration:.3g} s at speed {slow:.3g})"
            )
        return "; ".join(parts) if parts else "the trial budget ran out before any trial ran"


def _better(a: _Score, b: _Score) -> bool:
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
