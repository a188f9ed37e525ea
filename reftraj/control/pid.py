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

Acceleration: the velocity command is not shaped. With feed-forward the command steps to
``speed * v_i`` in one period when the reference starts (``speed * v_i / dt``, far beyond most
arms' acceleration limits on the velocity plant); without it, the command's rate is about
``kp * speed * v_i`` when the reference starts, turns or stops. The acceleration plant clips
both to the limits.

The gains and speed are tuned per task by :func:`reftraj.bench.pid_tuning.tune_pid`, whose
default gains scale with the robot's acceleration-to-velocity ratio for that reason.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from reftraj._validate import check_nq
from reftraj.errors import ConfigError
from reftraj.sim import DEFAULT_DT

if TYPE_CHECKING:
    from reftraj.planning.path import Path
    from reftraj.tasks.task import Task

__all__ = ["PIDConfig", "PIDTracker", "reference_samples"]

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
        """Start an episode.

        Step clock, integral and derivative memory to zero; the reference is built from the task
        robot's velocity limits (once per robot limits).
        """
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
