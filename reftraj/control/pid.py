"""PID tracking of a joint-space path: the paper's "RRT + shortcut + PID" baseline.

A reference point moves along the path at a constant fraction ``speed`` of the joint velocity
limits (the velocity-only time parameterization, slowed down): segment ``k`` from waypoint
``w_k`` to ``w_{k+1}`` takes ``T_k = max_i |w_{k+1,i} - w_{k,i}| / (speed * v_i)`` seconds and
is traversed at constant velocity, then the reference holds the last waypoint. At step ``k``
(time ``t_k = k * dt``) the tracker commands, per joint,

    u_k = ff_k + kp * e_k + ki * I_k + kd * (e_k - e_{k-1}) / dt,   e_k = r(t_k) - q_k,

with ``I_k = clip(I_{k-1} + e_k * dt, -integral_limit, integral_limit)`` (anti-windup clamp),
``e_{-1} = e_0`` (no derivative kick) and the optional feed-forward
``ff_k = (r(t_{k+1}) - r(t_k)) / dt`` (the reference's mean velocity over the coming step), and
clips ``u_k`` to the velocity limits. With feed-forward and a perfect start the tracker follows
the reference exactly; without it, it lags by about ``velocity / kp``.

:func:`tune_pid` searches the gains and the reference speed per task for the fastest run that
reaches the goal without collision: a coarse grid, then a pattern search around the best point.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from reftraj.control.controller import check_nq
from reftraj.errors import ConfigError, PlanningError
from reftraj.sim import DEFAULT_DT

if TYPE_CHECKING:
    from reftraj.metrics import Metrics
    from reftraj.planning.path import Path
    from reftraj.sim import KinematicSim
    from reftraj.tasks.task import Task

__all__ = [
    "PIDConfig",
    "PIDTracker",
    "PIDTuneConfig",
    "TuneResult",
    "reference_samples",
    "tune_pid",
]

FloatArray = NDArray[np.float64]
Gain = float | tuple[float, ...]


def _gain(value: Any, name: str) -> Gain:
    """Validate a gain: a finite scalar >= 0 or a non-empty sequence of them."""
    arr = np.asarray(value, dtype=np.float64) if _numeric(value) else None
    if arr is None or arr.ndim > 1 or (arr.ndim == 1 and arr.size == 0):
        raise ConfigError(
            f"{name} must be a number >= 0 or a sequence of them (one per joint), got {value!r}",
            input=name,
            value=value,
        )
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ConfigError(
            f"{name} must be finite and >= 0, got {arr.tolist()}", input=name, value=value
        )
    return float(arr) if arr.ndim == 0 else tuple(float(x) for x in arr)


def _numeric(value: Any) -> bool:
    if isinstance(value, bool):
        return False
    try:
        np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        return False
    return True


@dataclass(frozen=True)
class PIDConfig:
    """Gains and reference speed of a :class:`PIDTracker`.

    Args:
        kp: proportional gain [1/s], a scalar or one value per joint, >= 0.
        ki: integral gain [1/s^2], scalar or per joint, >= 0.
        kd: derivative gain [-] (multiplies the error rate [rad/s]), scalar or per joint, >= 0.
        speed: reference speed as a fraction of the velocity limits, in (0, 1].
        feedforward: add the reference velocity to the command.
        integral_limit: clamp of each joint's error integral [rad s], > 0 (inf allowed).
        dt: control period [s], > 0; must equal the simulator's.

    Raises:
        ConfigError: any value out of range.
    """

    kp: Gain = 40.0
    ki: Gain = 0.0
    kd: Gain = 0.0
    speed: float = 0.5
    feedforward: bool = True
    integral_limit: float = 0.1
    dt: float = DEFAULT_DT

    def __post_init__(self) -> None:
        for name in ("kp", "ki", "kd"):
            object.__setattr__(self, name, _gain(getattr(self, name), name))
        if not (isinstance(self.speed, int | float) and 0.0 < self.speed <= 1.0):
            raise ConfigError(
                f"speed must be a fraction of the velocity limits in (0, 1], got {self.speed!r}",
                input="speed",
                value=self.speed,
            )
        object.__setattr__(self, "speed", float(self.speed))
        if not isinstance(self.feedforward, bool | np.bool_):
            raise ConfigError(
                f"feedforward must be a bool, got {self.feedforward!r}",
                input="feedforward",
                value=self.feedforward,
            )
        object.__setattr__(self, "feedforward", bool(self.feedforward))
        lim = self.integral_limit
        if not (isinstance(lim, int | float) and not math.isnan(lim) and lim > 0):
            raise ConfigError(
                f"integral_limit must be > 0 [rad s], got {lim!r}",
                input="integral_limit",
                value=lim,
            )
        if not (isinstance(self.dt, int | float) and math.isfinite(self.dt) and self.dt > 0):
            raise ConfigError(f"dt must be > 0 [s], got {self.dt!r}", input="dt", value=self.dt)

    def gains(self, nq: int) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(kp, ki, kd) as arrays of shape (nq,).

        Raises:
            ConfigError: a per-joint gain has a length other than ``nq``.
        """
        out = []
        for name in ("kp", "ki", "kd"):
            g = getattr(self, name)
            if isinstance(g, tuple):
                if len(g) != nq:
                    raise ConfigError(
                        f"{name} has {len(g)} per-joint values, expected {nq}", input=name, value=g
                    )
                out.append(np.array(g))
            else:
                out.append(np.full(nq, g))
        return out[0], out[1], out[2]

    def to_dict(self) -> dict[str, Any]:
        """Plain-python representation (gains as floats or lists)."""
        d: dict[str, Any] = {}
        for name in ("kp", "ki", "kd", "speed", "feedforward", "integral_limit", "dt"):
            v = getattr(self, name)
            d[name] = list(v) if isinstance(v, tuple) else v
        return d


def reference_samples(path: Path, velocity: FloatArray, speed: float, dt: float) -> FloatArray:
    """The tracker's reference sampled every ``dt``: positions [rad], shape (M, nq).

    Row ``k`` is the reference at ``t = k * dt``; the last row is the path's end, reached at
    ``T = sum_k max_i |dw_{k,i}| / (speed * v_i)``, and ``M = floor(T / dt) + 2`` (so the last
    row is the first sample at or after ``T``, clamped to the end).
    """
    wp = path.waypoints
    d = np.diff(wp, axis=0)
    dur = np.max(np.abs(d) / (speed * np.asarray(velocity, dtype=np.float64)), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(dur)])
    m = math.floor(cum[-1] / dt) + 2
    t = np.minimum(np.arange(m) * dt, cum[-1])
    seg = np.clip(np.searchsorted(cum, t, side="right") - 1, 0, len(wp) - 2)
    frac = np.divide(t - cum[seg], dur[seg], out=np.ones(m), where=dur[seg] > 0)
    ref = wp[seg] + np.clip(frac, 0.0, 1.0)[:, None] * d[seg]
    ref[-1] = wp[-1]
    return ref


class PIDTracker:
    """Per-joint PID tracking of a reference moving along ``path`` (see the module docstring).

    Args:
        path: the joint-space path [rad], normally from the task's start to its goal.
        config: gains and reference speed; default :class:`PIDConfig()`.

    Attributes:
        dt: control period [s].
        saturated_steps: steps of the current episode whose command was clipped to the
            velocity limits on some joint.

    Raises:
        ConfigError: per-joint gains of the wrong length; :meth:`reset` raises it when the
            path's joint count differs from the task's.
    """

    def __init__(self, path: Path, config: PIDConfig | None = None) -> None:
        from reftraj.planning.path import Path as PathType

        if not isinstance(path, PathType):
            raise ConfigError(f"path must be a Path, got {type(path).__name__}", input="path")
        self.path = path
        self.config = config if config is not None else PIDConfig()
        if not isinstance(self.config, PIDConfig):
            raise ConfigError(
                f"config must be a PIDConfig, got {type(self.config).__name__}", input="config"
            )
        self.dt = self.config.dt
        n = path.nq
        self._kp, self._ki, self._kd = self.config.gains(n)
        self._use_i = bool(np.any(self._ki > 0))
        self._use_d = bool(np.any(self._kd > 0))
        self._kd_dt = self._kd / self.dt
        self._ilim = self.config.integral_limit
        self._e = np.zeros(n)
        self._e_prev = np.zeros(n)
        self._integral = np.zeros(n)
        self._tmp = np.zeros(n)
        self._cmd = np.zeros(n)
        self._sat = np.zeros(n, dtype=bool)
        self._ref: FloatArray | None = None
        self._ff: FloatArray | None = None
        self._v: FloatArray = np.ones(n)
        self._vkey: bytes | None = None
        self._last = 0
        self._k = 0
        self.saturated_steps = 0

    @property
    def reference(self) -> FloatArray:
        """The reference positions [rad] sampled every dt, shape (M, nq) (after :meth:`reset`)."""
        if self._ref is None:
            raise ConfigError("the tracker has no reference before reset(task)", input="reset")
        return self._ref

    @property
    def reference_duration(self) -> float:
        """Time [s] the reference takes to reach the end of the path (after :meth:`reset`)."""
        if self._ref is None:
            raise ConfigError("the tracker has no reference before reset(task)", input="reset")
        return self.path.time_bound(self._v) / self.config.speed

    def reset(self, task: Task) -> None:
        """Start an episode: step clock, integral and derivative memory to zero; the reference
        is built from the task robot's velocity limits (once per robot limits)."""
        check_nq(task.robot.nq, self.path.nq, "path", task)
        v = np.asarray(task.robot.limits.velocity, dtype=np.float64)
        key = v.tobytes()
        if key != self._vkey:
            self._v = v.copy()
            ref = reference_samples(self.path, v, self.config.speed, self.dt)
            ff = np.zeros_like(ref)
            if self.config.feedforward:
                ff[:-1] = np.diff(ref, axis=0) / self.dt
            self._ref, self._ff, self._vkey = ref, ff, key
            self._last = len(ref) - 1
        self._integral[:] = 0.0
        self._k = 0
        self.saturated_steps = 0

    def act(self, q: FloatArray, qd: FloatArray) -> FloatArray:
        """Velocity command [rad/s], shape (nq,), for state ``q`` [rad] (``qd`` is unused).

        Returns an internal buffer overwritten by the next call.
        """
        ref, ff = self._ref, self._ff
        if ref is None or ff is None:
            raise ConfigError("call reset(task) before act()", input="reset")
        k = self._k if self._k < self._last else self._last
        e, tmp, cmd = self._e, self._tmp, self._cmd
        np.subtract(ref[k], q, out=e)
        if self._k == 0:
            self._e_prev[:] = e
        np.multiply(self._kp, e, out=cmd)
        if self._use_i:
            np.multiply(e, self.dt, out=tmp)
            self._integral += tmp
            np.clip(self._integral, -self._ilim, self._ilim, out=self._integral)
            np.multiply(self._ki, self._integral, out=tmp)
            cmd += tmp
        if self._use_d:
            np.subtract(e, self._e_prev, out=tmp)
            tmp *= self._kd_dt
            cmd += tmp
        cmd += ff[k]
        np.abs(cmd, out=tmp)
        np.greater(tmp, self._v, out=self._sat)
        if self._sat.any():
            self.saturated_steps += 1
            np.clip(cmd, -self._v, self._v, out=cmd)
        self._e_prev[:] = e
        self._k += 1
        return cmd

    def __repr__(self) -> str:
        return f"PIDTracker({self.path!r}, {self.config!r})"


# ---------------------------------------------------------------------------------- tuning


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
