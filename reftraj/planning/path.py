"""Path: a piecewise-linear joint-space path, the one path type of reftraj.

Planners return it, shortcutting shortens it, the time-parameterization and the controllers
follow it, and the learning environment measures distances and progress along it.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from reftraj.errors import ConfigError

__all__ = ["Path"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]


@dataclass(frozen=True, eq=False)
class Path:
    """Joint-space waypoints joined by straight segments.

    Args:
        waypoints: shape (N, nq) [rad], N >= 2, finite. Stored read-only.

    Raises:
        ConfigError: wrong shape, fewer than two waypoints, NaN/inf entries.
    """

    waypoints: FloatArray

    def __post_init__(self) -> None:
        arr = np.array(self.waypoints, dtype=np.float64)
        if arr.ndim != 2 or arr.shape[1] == 0:
            raise ConfigError(
                f"path waypoints must have shape (N, nq), got {arr.shape}", input="waypoints"
            )
        if arr.shape[0] < 2:
            raise ConfigError(
                f"a path needs at least 2 waypoints, got {arr.shape[0]}", input="waypoints"
            )
        if not np.isfinite(arr).all():
            raise ConfigError("path waypoints contain NaN or infinite entries", input="waypoints")
        arr.setflags(write=False)
        object.__setattr__(self, "waypoints", arr)

    # ------------------------------------------------------------------ basics
    def __len__(self) -> int:
        return int(self.waypoints.shape[0])

    @property
    def nq(self) -> int:
        """Number of joints."""
        return int(self.waypoints.shape[1])

    @property
    def start(self) -> FloatArray:
        """First waypoint, shape (nq,)."""
        return self.waypoints[0]

    @property
    def end(self) -> FloatArray:
        """Last waypoint, shape (nq,)."""
        return self.waypoints[-1]

    def segment_lengths(self) -> FloatArray:
        """Euclidean joint-space length [rad] of each segment, shape (N - 1,)."""
        return np.linalg.norm(np.diff(self.waypoints, axis=0), axis=1)

    def length(self) -> float:
        """Total Euclidean joint-space length [rad]."""
        return float(self.segment_lengths().sum())

    def cumulative_length(self) -> FloatArray:
        """Arc length [rad] at each waypoint, shape (N,), starting at 0."""
        return np.concatenate([[0.0], np.cumsum(self.segment_lengths())])

    def time_bound(self, velocity: ArrayLike) -> float:
        """Velocity-only lower bound [s] on traversing the path.

        Every segment at the speed of its slowest-limited joint, accelerations ignored.

        Args:
            velocity: joint speed limits [rad/s], shape (nq,).
        """
        v = np.asarray(velocity, dtype=float)
        if v.shape != (self.nq,) or not np.all(v > 0):
            raise ConfigError(f"velocity must be positive, shape ({self.nq},)", input="velocity")
        return float(np.sum(np.max(np.abs(np.diff(self.waypoints, axis=0)) / v, axis=1)))

    # ------------------------------------------------------------------ sampling
    def interpolate(self, s: ArrayLike) -> FloatArray:
        """Configurations at arc lengths ``s`` [rad].

        ``s`` is clipped to [0, length]; shape (M, nq) for ``s`` of shape (M,), or (nq,) for a
        scalar.
        """
        sa = np.asarray(s, dtype=float)
        cum = self.cumulative_length()
        flat = np.clip(np.atleast_1d(sa), 0.0, cum[-1])
        k = np.clip(np.searchsorted(cum, flat, side="right") - 1, 0, len(self) - 2)
        seg = cum[k + 1] - cum[k]
        frac = np.divide(flat - cum[k], seg, out=np.zeros_like(flat), where=seg > 0)
        wp = self.waypoints
        out = wp[k] + frac[:, None] * (wp[k + 1] - wp[k])
        return out[0] if sa.ndim == 0 else out

    def resample(self, step: float) -> Path:
        """The path resampled every ``step`` [rad] of arc length.

        The paper's "divide the path at regular intervals": arc length is Euclidean, and the
        original waypoints are kept, so the shape is exactly the same.

        Every segment is divided into ceil(length / step) equal parts, so consecutive points are
        at most ``step`` apart.
        """
        if not (np.isfinite(step) and step > 0):
            raise ConfigError(f"step must be > 0 [rad], got {step}", input="step", value=step)
        wp = self.waypoints
        parts = [wp[:1]]
        for a, b in itertools.pairwise(wp):
            m = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
            s = np.arange(1, m + 1)[:, None] / m
            parts.append(a + s * (b - a))
        return Path(np.concatenate(parts))

    # ------------------------------------------------------------------ nearest vertex
    def nearest_index(self, q: ArrayLike) -> IntArray | int:
        """NNI: index of the waypoint nearest to ``q`` (Euclidean).

        Args:
            q: shape (nq,) or (M, nq).

        Returns:
            An int for one configuration, an array of shape (M,) for several.
        """
        qa = self._configs(q)
        d2 = self._sq_dists(qa)
        idx = np.argmin(d2, axis=1)
        return int(idx[0]) if np.ndim(q) == 1 else idx

    def vertex_distance(self, q: ArrayLike) -> FloatArray | float:
        """Distance [rad] from ``q`` to the nearest waypoint.

        ``q`` has shape (nq,) or (M, nq). On a resampled path this is the paper's D(theta).
        """
        qa = self._configs(q)
        d = np.sqrt(np.min(self._sq_dists(qa), axis=1))
        return float(d[0]) if np.ndim(q) == 1 else d

    def distance(self, q: ArrayLike) -> FloatArray | float:
        """Exact Euclidean distance [rad] from ``q`` (shape (nq,) or (M, nq)) to the polyline."""
        qa = self._configs(q)
        a = self.waypoints[:-1]
        ab = np.diff(self.waypoints, axis=0)
        den = np.einsum("ij,ij->i", ab, ab)
        rel = qa[:, None, :] - a[None, :, :]
        t = np.divide(
            np.einsum("mij,ij->mi", rel, ab), den, out=np.zeros((len(qa), len(a))), where=den > 0
        )
        t = np.clip(t, 0.0, 1.0)
        closest = a[None] + t[..., None] * ab[None]
        d = np.sqrt(np.min(np.sum((qa[:, None, :] - closest) ** 2, axis=2), axis=1))
        return float(d[0]) if np.ndim(q) == 1 else d

    def _configs(self, q: ArrayLike) -> FloatArray:
        qa = np.asarray(q, dtype=np.float64)
        if qa.ndim == 1:
            qa = qa[None]
        if qa.ndim != 2 or qa.shape[1] != self.nq:
            raise ConfigError(
                f"q must have shape ({self.nq},) or (M, {self.nq}), got {np.shape(q)}", input="q"
            )
        return qa

    def _sq_dists(self, qa: FloatArray) -> FloatArray:
        wp = self.waypoints
        return (
            np.sum(qa * qa, axis=1)[:, None] - 2.0 * qa @ wp.T + np.sum(wp * wp, axis=1)[None, :]
        ).clip(min=0.0)

    # ------------------------------------------------------------------ combining
    def reversed(self) -> Path:
        """The same path traversed from end to start."""
        return Path(self.waypoints[::-1].copy())

    def concatenate(self, other: Path, tol: float = 1e-9) -> Path:
        """This path followed by ``other``.

        ``other`` must start where this one ends (a shared point is kept once) within ``tol`` [rad],
        else ConfigError.
        """
        return Path.join([self, other], tol=tol)

    @staticmethod
    def join(paths: Iterable[Path], tol: float = 1e-9) -> Path:
        """Concatenate paths end to start (see :meth:`concatenate`)."""
        plist = list(paths)
        if not plist:
            raise ConfigError("join needs at least one path", input="paths")
        parts = [plist[0].waypoints]
        for k, p in enumerate(plist[1:], start=1):
            if p.nq != plist[0].nq:
                raise ConfigError(
                    f"path {k} has {p.nq} joints, expected {plist[0].nq}", input="paths"
                )
            gap = float(np.linalg.norm(p.start - parts[-1][-1]))
            if gap > tol:
                raise ConfigError(
                    f"path {k} starts {gap:.3g} rad away from where path {k - 1} ends",
                    input="paths",
                    value=gap,
                )
            parts.append(p.waypoints[1:])
        return Path(np.concatenate(parts))

    def __repr__(self) -> str:
        return f"Path(N={len(self)}, nq={self.nq}, length={self.length():.3f} rad)"
