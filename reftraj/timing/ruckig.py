"""Time-parameterization of a :class:`~reftraj.planning.path.Path` with Ruckig.

The path is cut at its waypoints and every segment becomes one point-to-point, time-optimal,
jerk-limited Ruckig motion (the community edition computes no intermediate waypoints offline,
so the segments are chained here). Every segment duration is rounded up to a multiple of ``dt``
(``DurationDiscretization.Discrete``), so the segments chain exactly on the sample grid and the
result is a :class:`~reftraj.timing.trajectory.Trajectory` sampled every ``dt`` with Ruckig's
exact positions, velocities and accelerations; jerks are backward differences of the
accelerations (the mean jerk over each period, so within the jerk limit whenever Ruckig is).

Two modes:

* ``"stop"``: rest at every waypoint. Each segment is a rest-to-rest motion solved in its arc
  length s (q = q0 + s e, e the unit direction, under the joint limits projected on e): what
  Ruckig's phase synchronization does, but exactly on the segment in every case. The motion
  stays on the path, so it is as collision-free as the path and always valid. Blended segments
  whose end velocities lie along the segment (collinear waypoints) are solved the same way.
* ``"blend"``: pass through the interior waypoints at a chosen velocity (zero acceleration).
  The velocity points along the bisector of the two adjacent segments, measured in
  velocity-normalized joint space (displacement / velocity limit), at
  ``blend_velocity_fraction * cos(turn angle / 2)`` of the velocity limits, and capped so that
  it can be reached (jerk- and acceleration-limited) within half of each adjacent segment. The
  motion then leaves the straight lines near the waypoints, so every blended segment is verified:
  position extrema (Ruckig ignores position limits), velocity, acceleration and jerk of every
  sample, and, with a checker, collisions along the whole motion between consecutive samples
  (certified, :meth:`~reftraj.collision.CollisionChecker.first_collision`). A failing segment
  makes the waypoint nearer its first failure stop (the other end if that one already stops)
  and the affected segments are recomputed, until all pass; in the worst case every waypoint
  stops, which is the always-valid ``"stop"`` trajectory.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import ruckig
from numpy.typing import NDArray

from reftraj.errors import ConfigError, PlanningError
from reftraj.timing.trajectory import Trajectory

if TYPE_CHECKING:
    from reftraj.collision import CollisionChecker
    from reftraj.limits import Limits
    from reftraj.planning.path import Path

__all__ = ["MODES", "TimingConfig", "TimingResult", "time_parameterize"]

FloatArray = NDArray[np.float64]

#: The timing modes.
MODES = ("stop", "blend")
_TOL = 1e-6  # relative tolerance on the derivative limits, absolute [rad] on positions
_OK = (ruckig.Result.Working, ruckig.Result.Finished)
#: Ruckig plans within the velocity and acceleration limits shrunk by this fraction, so that the
#: commands of the sampled positions (their differences over dt, exact up to a round-off of
#: ~1e-13 rad/s) stay inside the acceleration plant's window ``|qd_k - qd_(k-1)| <= a dt`` while
#: Ruckig runs at the limit (arms whose acceleration limit binds for long, e.g. the UR5).
_SHRINK = 1e-9


@dataclass(frozen=True)
class TimingConfig:
    """Settings of :func:`time_parameterize`.

    Attributes:
        mode: ``"stop"`` (rest at every waypoint, stays on the path, always valid) or
            ``"blend"`` (move through interior waypoints, faster; verified, with fallbacks).
        dt: sampling period [s], > 0; every segment duration is a multiple of it.
        velocity_scale: fraction of the robot's velocity limits used, in (0, 1].
        acceleration_scale: fraction of the acceleration limits used, in (0, 1].
        jerk_scale: fraction of the jerk limits used, in (0, 1].
        blend_velocity_fraction: waypoint speed in blend mode as a fraction of the (scaled)
            velocity limits for a straight pass-through, in [0, 1]; multiplied by
            cos(turn angle / 2), so a reversal stops. 0 makes blend mode equal to stop mode.
        check_resolution: the first subdivision [rad] of the certified collision check between
            the samples of a blended segment (:meth:`CollisionChecker.first_collision`: it sets
            the cost, not the answer); None uses the checker's resolution.
    """

    mode: str = "blend"
    dt: float = 0.0035
    velocity_scale: float = 1.0
    acceleration_scale: float = 1.0
    jerk_scale: float = 1.0
    blend_velocity_fraction: float = 0.5
    check_resolution: float | None = None

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ConfigError(
                f"mode must be one of {MODES}, got {self.mode!r}", input="mode", value=self.mode
            )
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise ConfigError(f"dt must be > 0 [s], got {self.dt}", input="dt", value=self.dt)
        for name in ("velocity_scale", "acceleration_scale", "jerk_scale"):
            val = getattr(self, name)
            if not (math.isfinite(val) and 0.0 < val <= 1.0):
                raise ConfigError(f"{name} must be in (0, 1], got {val}", input=name, value=val)
        f = self.blend_velocity_fraction
        if not (math.isfinite(f) and 0.0 <= f <= 1.0):
            raise ConfigError(
                f"blend_velocity_fraction must be in [0, 1], got {f}",
                input="blend_velocity_fraction",
                value=f,
            )
        r = self.check_resolution
        if r is not None and not (math.isfinite(r) and r > 0):
            raise ConfigError(
                f"check_resolution must be None or > 0 [rad], got {r}",
                input="check_resolution",
                value=r,
            )


@dataclass(frozen=True)
class TimingResult:
    """Output of :func:`time_parameterize`.

    Attributes:
        trajectory: samples every ``dt`` from the path's start to its end, at rest at both ends.
        mode: the requested mode.
        segment_modes: ``"stop"`` or ``"blend"`` per waypoint (length N, after fallbacks); the
            first and last are always ``"stop"``.
        fallbacks: number of interior waypoints planned as blends that had to stop.
        segment_durations: duration [s] of each of the N - 1 segments, multiples of ``dt``.
    """

    trajectory: Trajectory
    mode: str
    segment_modes: tuple[str, ...]
    fallbacks: int
    segment_durations: tuple[float, ...]


@dataclass
class _Segment:
    q: FloatArray  # (n + 1, nq) samples at j * dt, both ends included
    qd: FloatArray
    qdd: FloatArray
    duration: float
    failure: float | None = None  # time [s] of the first failure found by verification


def _path_limits(e: FloatArray, limits: Limits) -> tuple[float, float, float]:
    """Velocity, acceleration and jerk limits of the speed along the unit direction ``e``.

    The joint limits divided by the joint's share of the direction, the smallest governs.
    """
    share = np.maximum(np.abs(e), 1e-300)
    return tuple(
        float(np.min(x / share)) for x in (limits.velocity, limits.acceleration, limits.jerk)
    )  # type: ignore[return-value]


class _Segmenter:
    """Reusable Ruckig calculators for the segments of a path.

    A 1-DoF one for straight segments (rest or velocities along the segment), an nq-DoF one for the
    others.
    """

    def __init__(self, limits: Limits, dt: float) -> None:
        self.dt, self.limits = dt, limits
        self.calc = {
            n: (ruckig.Ruckig(n, dt), ruckig.InputParameter(n), ruckig.Trajectory(n))
            for n in {1, limits.n}
        }
        for _, inp, _ in self.calc.values():
            inp.synchronization = ruckig.Synchronization.Time
            inp.duration_discretization = ruckig.DurationDiscretization.Discrete
        inp = self.calc[limits.n][1]
        inp.max_velocity = limits.velocity.tolist()
        inp.max_acceleration = limits.acceleration.tolist()
        inp.max_jerk = limits.jerk.tolist()

    def compute(
        self, k: int, q0: FloatArray, v0: FloatArray, q1: FloatArray, v1: FloatArray
    ) -> _Segment | None:
        """Segment k from (q0, v0, 0) to (q1, v1, 0).

        None when Ruckig finds no motion for a blended segment; PlanningError when it fails for a
        rest-to-rest one.

        A straight segment (end velocities zero or along it) is solved in its arc length; see
        the module docstring.
        """
        delta = q1 - q0
        length = float(np.linalg.norm(delta))
        zero = np.zeros((1, len(q0)))
        if length < 1e-15:
            return _Segment(q1[None].copy(), zero, zero.copy(), 0.0)
        e = delta / length
        straight = all(
            np.linalg.norm(v - (v @ e) * e) <= 1e-9 * (1.0 + np.linalg.norm(v)) for v in (v0, v1)
        )
        otg, inp, traj = self.calc[1 if straight else len(q0)]
        if straight:
            vm, am, jm = _path_limits(e, self.limits)
            inp.max_velocity, inp.max_acceleration, inp.max_jerk = [vm], [am], [jm]
            x0, xd0, x1, xd1 = [0.0], [float(v0 @ e)], [length], [float(v1 @ e)]
        else:
            x0, xd0, x1, xd1 = q0.tolist(), v0.tolist(), q1.tolist(), v1.tolist()
        inp.current_position, inp.current_velocity = x0, xd0
        inp.target_position, inp.target_velocity = x1, xd1
        inp.current_acceleration = inp.target_acceleration = [0.0] * len(x0)
        try:
            result = otg.calculate(inp, traj)
            code = result.name
        except (ruckig.RuckigError, ValueError) as exc:  # ValueError: a code the enum lacks
            result, code = None, f"{type(exc).__name__}: {str(exc).strip().splitlines()[0]}"
        if result not in _OK:
            if v0.any() or v1.any():
                return None
            raise PlanningError(
                f"Ruckig failed on segment {k} of the path ({code}) from "
                f"{np.round(q0, 6).tolist()} to {np.round(q1, 6).tolist()}",
                input="path",
                value=code,
            )
        n = round(traj.duration / self.dt)
        st = np.array([traj.at_time(j * self.dt) for j in range(n)]).reshape(n, 3, len(x0))
        ext = [(x.min, x.t_min, x.max, x.t_max) for x in traj.position_extrema]
        if straight:  # back to joint space; the extrema of s bound those of every joint
            st = st * e
            st[:, 0] += q0
            lo, hi = q0 + ext[0][0] * e, q0 + ext[0][2] * e
            ext = [
                (min(a, b), ext[0][1 if a <= b else 3], max(a, b), ext[0][3 if a <= b else 1])
                for a, b in zip(lo, hi, strict=True)
            ]
        end = np.stack([q1, v1, np.zeros_like(q1)])[None]
        st = np.concatenate([st, end])
        seg = _Segment(st[:, 0], st[:, 1], st[:, 2], n * self.dt)
        lim, times = self.limits, []
        for j, (lo_j, t_lo, hi_j, t_hi) in enumerate(ext):  # Ruckig ignores position limits
            if lo_j < lim.lower[j] - _TOL:
                times.append(t_lo)
            if hi_j > lim.upper[j] + _TOL:
                times.append(t_hi)
        seg.failure = min(times) if times else None
        return seg


def _reach_speed(direction: FloatArray, distance: float, limits: Limits) -> float:
    """Largest speed [rad/s] along ``direction`` reachable from rest within ``distance``.

    The speed is Euclidean, ``direction`` a unit vector and ``distance`` [rad]; under the
    joint acceleration and jerk limits, path-wise (the slowest joint governs).
    """
    _, a, j = _path_limits(direction, limits)
    if distance * j * j <= a**3:  # maximum acceleration never reached
        return float((distance * distance * j) ** (1.0 / 3.0))
    return 0.5 * (-a * a / j + math.sqrt((a * a / j) ** 2 + 8.0 * a * distance))


def _blend_velocities(wp: FloatArray, limits: Limits, fraction: float) -> FloatArray:
    """Waypoint velocities [rad/s], shape (N, nq); zero at both ends and where no blend fits."""
    v_max = limits.velocity
    out = np.zeros_like(wp)
    delta = np.diff(wp, axis=0)
    norm_d = delta / v_max  # time-normalized displacements
    lens = np.linalg.norm(norm_d, axis=1)
    for i in range(1, len(wp) - 1):
        if fraction == 0.0 or lens[i - 1] < 1e-12 or lens[i] < 1e-12:
            continue
        bis = norm_d[i - 1] / lens[i - 1] + norm_d[i] / lens[i]
        nb = float(np.linalg.norm(bis))
        if nb < 1e-9:  # reversal
            continue
        u = bis / nb  # unit in normalized space; velocity = s * u * v_max, |s * u_j| <= 1
        v = fraction * (nb / 2.0) / float(np.max(np.abs(u))) * u * v_max
        speed = float(np.linalg.norm(v))
        cap = min(
            _reach_speed(v / speed, 0.5 * float(np.linalg.norm(delta[i - 1])), limits),
            _reach_speed(v / speed, 0.5 * float(np.linalg.norm(delta[i])), limits),
        )
        out[i] = v * min(1.0, cap / speed)
    return out


def _verify(
    seg: _Segment,
    limits: Limits,
    dt: float,
    checker: CollisionChecker | None,
    resolution: float | None,
) -> None:
    """Set ``seg.failure`` to the time of the first limit violation or collision, if any."""
    times = []
    bad = np.any(np.abs(seg.qd) > limits.velocity * (1 + _TOL), axis=1, keepdims=False)
    bad |= (np.abs(seg.qdd) > limits.acceleration * (1 + _TOL)).any(axis=1)
    bad[1:] |= (np.abs(np.diff(seg.qdd, axis=0)) > limits.jerk * dt * (1 + _TOL)).any(axis=1)
    bad |= ((seg.q < limits.lower - _TOL) | (seg.q > limits.upper + _TOL)).any(axis=1)
    if bad.any():
        times.append(float(np.argmax(bad)) * dt)
    if checker is not None and len(seg.q) > 1:
        # certified: the whole straight motion between consecutive samples (what the
        # simulator and the verifier check), not a sampling of it
        k = checker.first_collision(seg.q, resolution)
        if k is not None:
            times.append(float(k) * dt)
    if times:
        seg.failure = min(times + ([seg.failure] if seg.failure is not None else []))


def time_parameterize(
    path: Path,
    limits: Limits,
    config: TimingConfig | None = None,
    checker: CollisionChecker | None = None,
) -> TimingResult:
    """Time-optimal, jerk-limited trajectory through the waypoints of ``path``.

    ``config.mode`` picks ``"stop"`` (rest at every waypoint) or ``"blend"`` (pass through the
    interior ones where the blended segments pass their checks); the module docstring has the
    details.

    Args:
        path: waypoints [rad], shape (N, nq), all inside the position limits.
        limits: the robot's limits (scaled by the config's fractions before use).
        config: settings; None uses ``TimingConfig()`` (blend mode, dt = 3.5 ms).
        checker: in blend mode, blended segments are checked against it; stop segments lie on
            the path and are as collision-free as the path itself.

    Returns:
        The trajectory (from ``path.start`` to ``path.end`` at rest, every sample within the
        scaled limits) and the mode chosen at each waypoint.

    Raises:
        ConfigError: joint counts differ, or a waypoint lies outside the position limits.
        PlanningError: Ruckig fails on a rest-to-rest segment (its result code is named).
    """
    cfg = config if config is not None else TimingConfig()
    if path.nq != limits.n:
        raise ConfigError(
            f"path has {path.nq} joints but limits have {limits.n}", input="path", value=path.nq
        )
    wp = path.waypoints
    for i, q in enumerate(wp):
        bad = limits.violations(q)
        if bad:
            raise ConfigError(
                f"path waypoint {i} is outside the position limits: {'; '.join(bad)}",
                input="path",
                value=i,
            )
    keep = 1.0 - _SHRINK
    lim = limits.scaled(cfg.velocity_scale * keep, cfg.acceleration_scale * keep, cfg.jerk_scale)
    if cfg.mode == "blend":
        vel = _blend_velocities(wp, lim, cfg.blend_velocity_fraction)
    else:
        vel = np.zeros_like(wp)
    planned = vel.any(axis=1)
    segmenter = _Segmenter(lim, cfg.dt)
    segments: list[_Segment | None] = [None] * (len(wp) - 1)
    keys: list[tuple[bool, bool] | None] = [None] * (len(wp) - 1)
    while True:
        failed: list[tuple[int, float]] = []
        for k in range(len(wp) - 1):
            key = (bool(vel[k].any()), bool(vel[k + 1].any()))
            if keys[k] != key:
                seg = segmenter.compute(k, wp[k], vel[k], wp[k + 1], vel[k + 1])
                if seg is not None and any(key):
                    _verify(seg, lim, cfg.dt, checker, cfg.check_resolution)
                segments[k], keys[k] = seg, key
            seg = segments[k]
            if any(key) and (seg is None or seg.failure is not None):
                where = 0.0 if seg is None else (seg.failure or 0.0) / max(seg.duration, 1e-12)
                failed.append((k, where))
        if not failed:
            break
        for k, where in failed:  # stop the end nearer the failure, or the one still blended
            first = k if where < 0.5 else k + 1
            i = first if vel[first].any() else (2 * k + 1 - first)
            vel[i] = 0.0
    segs = [s for s in segments if s is not None]
    q = np.concatenate([segs[0].q[:1]] + [s.q[1:] for s in segs])
    qd = np.concatenate([segs[0].qd[:1]] + [s.qd[1:] for s in segs])
    qdd = np.concatenate([segs[0].qdd[:1]] + [s.qdd[1:] for s in segs])
    jerk = np.zeros_like(qdd)
    jerk[1:] = np.diff(qdd, axis=0) / cfg.dt
    traj = Trajectory(q, qd, qdd, jerk, cfg.dt)
    broken = traj.limit_violations(lim, tol=_TOL)
    if broken:  # Ruckig guarantees the limits; this guards against a silent change
        raise PlanningError(f"time-parameterized path breaks limits: {broken}", input="path")
    modes = tuple("blend" if v.any() else "stop" for v in vel)
    return TimingResult(
        trajectory=traj,
        mode=cfg.mode,
        segment_modes=modes,
        fallbacks=int(np.sum(planned & ~vel.any(axis=1))),
        segment_durations=tuple(s.duration for s in segs),
    )
