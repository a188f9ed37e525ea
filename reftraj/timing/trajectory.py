"""Trajectory: joint positions, velocities, accelerations and jerks sampled at a fixed period."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from reftraj.errors import ConfigError

if TYPE_CHECKING:
    from reftraj.limits import Limits
    from reftraj.planning.path import Path

__all__ = ["Trajectory"]

FloatArray = NDArray[np.float64]


def _diff(x: FloatArray, dt: float) -> FloatArray:
    """Backward difference (x[k] - x[k-1]) / dt with a zero first row, shape of x."""
    out = np.zeros_like(x)
    out[1:] = np.diff(x, axis=0) / dt
    return out


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A joint trajectory sampled every ``dt`` seconds, starting at t = 0.

    Args:
        q: positions [rad], shape (M, nq), M >= 1.
        qd: velocities [rad/s], shape (M, nq).
        qdd: accelerations [rad/s^2], shape (M, nq).
        jerk: jerks [rad/s^3], shape (M, nq).
        dt: sampling period [s], > 0.

    The arrays are stored read-only. Build one from positions alone with
    :meth:`from_positions` (finite differences), or from a velocity-command rollout with
    :meth:`from_velocities`.
    """

    q: FloatArray
    qd: FloatArray
    qdd: FloatArray
    jerk: FloatArray
    dt: float

    def __post_init__(self) -> None:
        if not (np.isfinite(self.dt) and self.dt > 0):
            raise ConfigError(f"dt must be > 0 [s], got {self.dt}", input="dt", value=self.dt)
        q = np.array(self.q, dtype=np.float64)
        if q.ndim != 2 or q.shape[0] < 1:
            raise ConfigError(f"q must have shape (M, nq) with M >= 1, got {q.shape}", input="q")
        for name in ("q", "qd", "qdd", "jerk"):
            arr = q if name == "q" else np.array(getattr(self, name), dtype=np.float64)
            if arr.shape != q.shape:
                raise ConfigError(f"{name} must have shape {q.shape}, got {arr.shape}", input=name)
            if not np.isfinite(arr).all():
                raise ConfigError(f"{name} contains NaN or infinite entries", input=name)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @classmethod
    def from_positions(cls, q: ArrayLike, dt: float) -> Trajectory:
        """Velocities, accelerations and jerks by backward differences of positions (M, nq);
        the first sample has zero velocity, acceleration and jerk (the robot starts at rest)."""
        qa = np.asarray(q, dtype=np.float64)
        qd = _diff(qa, dt)
        qdd = _diff(qd, dt)
        return cls(qa, qd, qdd, _diff(qdd, dt), dt)

    @classmethod
    def from_velocities(cls, q0: ArrayLike, qd: ArrayLike, dt: float) -> Trajectory:
        """A trajectory whose sample k+1 follows from sample k by holding ``qd[k]`` for ``dt``.

        Args:
            q0: start positions [rad], shape (nq,).
            qd: executed velocities [rad/s], shape (K, nq); the trajectory has K + 1 samples,
                starting and ending at rest velocity 0 for the first sample.
        """
        q0a = np.asarray(q0, dtype=np.float64)
        qda = np.asarray(qd, dtype=np.float64)
        if q0a.ndim != 1 or qda.ndim != 2 or qda.shape[1] != q0a.shape[0]:
            msg = f"q0 must have shape (nq,) and qd (K, nq), got {q0a.shape} and {qda.shape}"
            raise ConfigError(msg, input="qd")
        q = np.concatenate([q0a[None], q0a + np.cumsum(qda * dt, axis=0)])
        return cls.from_positions(q, dt)

    # ------------------------------------------------------------------ queries
    def __len__(self) -> int:
        return int(self.q.shape[0])

    @property
    def nq(self) -> int:
        """Number of joints."""
        return int(self.q.shape[1])

    @property
    def t(self) -> FloatArray:
        """Sample times [s], shape (M,)."""
        return np.arange(len(self), dtype=np.float64) * self.dt

    @property
    def duration(self) -> float:
        """Time of the last sample [s]."""
        return (len(self) - 1) * self.dt

    def sample(self, t: float) -> FloatArray:
        """Positions [rad] at time ``t`` [s] by linear interpolation (clamped to the ends)."""
        x = min(max(float(t) / self.dt, 0.0), len(self) - 1.0)
        k = min(int(x), len(self) - 2) if len(self) > 1 else 0
        if len(self) == 1:
            return self.q[0].copy()
        f = x - k
        return (1.0 - f) * self.q[k] + f * self.q[k + 1]

    def as_path(self) -> Path:
        """The positions as a :class:`~reftraj.planning.path.Path` (needs >= 2 samples)."""
        from reftraj.planning.path import Path

        return Path(self.q)

    def limit_violations(self, limits: Limits, tol: float = 1e-6) -> list[str]:
        """Human-readable list of the samples that break a position, velocity, acceleration or
        jerk limit by more than ``tol`` (relative for the derivative limits); empty if none."""
        out: list[str] = []
        checks = (
            ("position", self.q < limits.lower - tol, None),
            ("position", self.q > limits.upper + tol, None),
            ("velocity", np.abs(self.qd) > limits.velocity * (1 + tol), self.qd),
            ("acceleration", np.abs(self.qdd) > limits.acceleration * (1 + tol), self.qdd),
            ("jerk", np.abs(self.jerk) > limits.jerk * (1 + tol), self.jerk),
        )
        for kind, mask, values in checks:
            if mask.any():
                k, j = (int(v) for v in np.argwhere(mask)[0])
                val = self.q[k, j] if values is None else values[k, j]
                out.append(
                    f"{kind} limit of joint {limits.names[j]!r} broken at t={k * self.dt:.4f} s "
                    f"({int(mask.sum())} samples), e.g. {val:.4g}"
                )
        return out

    def __repr__(self) -> str:
        return (
            f"Trajectory(M={len(self)}, nq={self.nq}, dt={self.dt}, duration={self.duration:.4f} s)"
        )
