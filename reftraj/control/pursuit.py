"""Pure pursuit of a joint-space path: the velocity command toward a point a little ahead on it.

:class:`PathPursuit` follows a path given as points a regular ``spacing`` apart (e.g. a
reference subdivided as the env's reward subdivides it). At each call it finds the point
nearest the arm, searched forward only from the last one over a window of a few lookaheads (so a
path that comes back near itself is followed in order), aims at the point ``lookahead`` [rad] of
arc length further on (the last point near the end), and commands the velocity toward it, scaled
so that the joint that needs the most of its limit moves at ``speed`` times its velocity limit.

It serves two users: the demonstrations of :class:`~reftraj.learners.demos.ReferenceFollower`
and the base action of a residual env (``EnvConfig.residual``,
:mod:`reftraj.env.residual`), in the env and in the controller that replays its policy, so the
two compute the same numbers.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from reftraj._validate import finite_float
from reftraj.errors import ConfigError

__all__ = ["PathPursuit", "check_pursuit"]

FloatArray = NDArray[np.float64]


def check_pursuit(speed: Any, lookahead: Any, prefix: str = "") -> tuple[float, float]:
    """(speed, lookahead) as floats: speed in (0, 1], lookahead > 0 [rad]; else ConfigError.

    ``prefix`` is put before the names in the error (e.g. ``"residual_"``).
    """
    out = []
    for name, v, ok, want in (
        ("speed", speed, lambda x: 0.0 < x <= 1.0, "in (0, 1]"),
        ("lookahead", lookahead, lambda x: x > 0.0, "> 0 [rad]"),
    ):
        x = finite_float(v)
        if x is None or not ok(x):
            raise ConfigError(
                f"{prefix}{name} must be a number {want}, got {v!r}", input=prefix + name, value=v
            )
        out.append(x)
    return out[0], out[1]


class PathPursuit:
    """Pure pursuit of ``points`` (module notes), as normalised velocity actions.

    Args:
        points: the path's points [rad], shape (N, nq), N >= 1, ``spacing`` apart.
        velocity_limits: [rad/s], shape (nq,), > 0.
        speed: fraction of the velocity limits the fastest joint moves at, in (0, 1].
        lookahead: arc length [rad] ahead of the nearest point that it aims at, > 0.
        spacing: the distance [rad] between consecutive points, > 0.

    Raises:
        ConfigError: a bad argument (named).
    """

    def __init__(
        self,
        points: ArrayLike,
        velocity_limits: ArrayLike,
        speed: float,
        lookahead: float,
        spacing: float,
    ) -> None:
        self.speed, self.lookahead = check_pursuit(speed, lookahead)
        pts = np.ascontiguousarray(np.asarray(points, dtype=np.float64))
        vmax = np.asarray(velocity_limits, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[0] < 1 or not np.isfinite(pts).all():
            raise ConfigError(
                f"points must be finite, of shape (N >= 1, nq), got shape {pts.shape}",
                input="points",
            )
        if vmax.shape != (pts.shape[1],) or not (np.isfinite(vmax).all() and (vmax > 0).all()):
            raise ConfigError(
                f"velocity_limits must be {pts.shape[1]} finite numbers > 0 [rad/s], got "
                f"{vmax.tolist()}",
                input="velocity_limits",
            )
        h = finite_float(spacing)
        if h is None or h <= 0.0:
            raise ConfigError(
                f"spacing must be a number > 0 [rad], got {spacing!r}", input="spacing"
            )
        self.points = pts
        self._sq = np.einsum("ij,ij->i", pts, pts)
        #: [rad/s], shape (nq,)
        self.velocity_limits = vmax
        self._inv_vmax = 1.0 / vmax
        #: the lookahead in points
        self.ahead = max(1, round(self.lookahead / h))
        self._j = 0

    def reset(self, q: ArrayLike) -> None:
        """Start from the point nearest ``q`` [rad], shape (nq,), over the whole path."""
        q = np.asarray(q, dtype=np.float64)
        self._j = int(np.argmin(self._sq - 2.0 * (self.points @ q)))

    def action(self, q: ArrayLike) -> FloatArray:
        """The action (nq,) in [-1, 1] (a velocity over the limits) at ``q`` [rad], shape (nq,)."""
        pts = self.points
        q = np.asarray(q, dtype=np.float64)
        hi = min(pts.shape[0], self._j + 4 * self.ahead + 1)
        window = pts[self._j : hi]
        self._j += int(np.argmin(np.einsum("ij,ij->i", window - q, window - q)))
        target = pts[min(self._j + self.ahead, pts.shape[0] - 1)]
        need = (target - q) * self._inv_vmax  # [s]: the time each joint needs at full speed
        peak = float(np.max(np.abs(need)))
        if peak < 1e-12:
            return np.zeros(q.shape[0])
        return np.clip(need * (self.speed / peak), -1.0, 1.0)
