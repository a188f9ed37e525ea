"""The checks and :func:`verify` itself (see :mod:`reftraj.verify` for what is judged)."""

from __future__ import annotations

import math
from types import MappingProxyType
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from reftraj.errors import ConfigError
from reftraj.timing.trajectory import Trajectory
from reftraj.verify.clearance import _clearance_bound
from reftraj.verify.verdict import (
    _ORDER,
    _UNITS,
    CHECK_KINDS,
    DEFAULT_VERIFY_PLANT,
    HOLD_SAMPLES,
    LIMIT_RTOL,
    PLANT_CONSTRAINTS,
    POSITION_TOL,
    FloatArray,
    Verdict,
    Violation,
)

if TYPE_CHECKING:
    from reftraj.collision import CollisionChecker
    from reftraj.limits import Limits
    from reftraj.tasks import Task

__all__ = ["executed_derivatives", "verify"]


def executed_derivatives(
    q: ArrayLike, dt: float, hold: int = HOLD_SAMPLES
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Velocities, accelerations and jerks a position controller executes from samples ``q``.

    Backward differences with the robot at rest at ``q[0]`` before the first sample and
    holding ``q[-1]`` for ``hold`` samples after the last one.

    Args:
        q: positions [rad], shape (M, nq), M >= 1.
        dt: sampling period [s], > 0.
        hold: number of hold samples appended after the end, >= 0.

    Returns:
        ``(qd, qdd, jerk)`` in [rad/s], [rad/s^2], [rad/s^3], each of shape (M + hold, nq);
        row k belongs to sample k (rows >= M to the hold).
    """
    qa = np.asarray(q, dtype=np.float64)
    if qa.ndim != 2 or qa.shape[0] < 1:
        raise ConfigError(f"q must have shape (M, nq) with M >= 1, got {qa.shape}", input="q")
    if not (math.isfinite(dt) and dt > 0):
        raise ConfigError(f"dt must be > 0 [s], got {dt}", input="dt", value=dt)
    if hold < 0:
        raise ConfigError(f"hold must be >= 0, got {hold}", input="hold", value=hold)
    padded = np.concatenate([np.repeat(qa[:1], 3, axis=0), qa, np.repeat(qa[-1:], hold, axis=0)])
    v = np.diff(padded, axis=0) / dt  # row i: sample i - 2
    a = np.diff(v, axis=0) / dt  # row i: sample i - 1
    j = np.diff(a, axis=0) / dt  # row i: sample i
    return v[2:], a[1:], j


def _rest_tolerance(
    limits: Limits, dt: float, jerk_judged: bool, rtol: float, rest_tol: ArrayLike | None
) -> FloatArray:
    if rest_tol is not None:
        arr = np.broadcast_to(np.asarray(rest_tol, dtype=np.float64), (limits.n,)).copy()
        if not (np.isfinite(arr).all() and (arr >= 0).all()):
            raise ConfigError(
                f"rest_tol must be >= 0 [rad/s], got {rest_tol}", input="rest_tol", value=rest_tol
            )
        return arr
    tol = limits.acceleration * dt
    if jerk_judged:
        tol = np.minimum(tol, limits.jerk * dt * dt)
    return tol * (1.0 + rtol)


def _limit_check(
    kind: str,
    x: FloatArray,
    limit: FloatArray,
    rtol: float,
    names: tuple[str, ...],
    dt: float,
    m: int,
) -> tuple[FloatArray, int, Violation | None]:
    """Per-joint max ratio, failing samples and first violation of one derivative kind.

    Per-joint max ratio, number of failing samples and the first violation of one
    derivative kind; ``x`` of shape (M + hold, nq).
    """
    ratio = np.abs(x) / limit
    bad = np.abs(x) > limit * (1.0 + rtol)
    rows = np.flatnonzero(bad.any(axis=1))
    first = None
    if rows.size:
        k = int(rows[0])
        j = int(np.argmax(np.where(bad[k], ratio[k], -np.inf)))
        where = f"sample {k}" if k < m else f"hold sample {k} (after the end, q[-1] held)"
        first = Violation(
            kind,
            names[j],
            k,
            k * dt,
            float(x[k, j]),
            float(limit[j]),
            float(ratio[k, j]),
            f"{kind} of joint {names[j]!r} at {where}, t = {k * dt:.4f} s: {x[k, j]:.6g} "
            f"{_UNITS[kind]}, limit {limit[j]:.6g} ({ratio[k, j]:.3f}x)",
        )
    return ratio.max(axis=0), int(rows.size), first


def _position_check(
    q: FloatArray, limits: Limits, atol: float, dt: float
) -> tuple[FloatArray, int, Violation | None]:
    centre = (limits.upper + limits.lower) / 2.0
    half = (limits.upper - limits.lower) / 2.0
    ratio = np.abs(q - centre) / half
    low, high = q < limits.lower - atol, q > limits.upper + atol
    bad = low | high
    rows = np.flatnonzero(bad.any(axis=1))
    first = None
    if rows.size:
        k = int(rows[0])
        j = int(np.argmax(np.where(bad[k], ratio[k], -np.inf)))
        bound = float(limits.lower[j] if low[k, j] else limits.upper[j])
        side = "below the lower" if low[k, j] else "above the upper"
        name = limits.names[j]
        first = Violation(
            "position",
            name,
            k,
            k * dt,
            float(q[k, j]),
            bound,
            float(ratio[k, j]),
            f"position of joint {name!r} at sample {k}, t = {k * dt:.4f} s: {q[k, j]:.6g} rad, "
            f"{side} limit {bound:.6g}",
        )
    return ratio.max(axis=0), int(rows.size), first


def _error_check(
    kind: str, error: FloatArray, tol: FloatArray, k: int, dt: float, names: tuple[str, ...]
) -> Violation | None:
    """A Violation at sample k when some |error_j| > tol_j (the worst joint by ratio)."""
    bad = np.abs(error) > tol
    if not bad.any():
        return None
    with np.errstate(divide="ignore"):
        ratio = np.abs(error) / tol
    j = int(np.argmax(np.where(bad, ratio, -np.inf)))
    what = {
        "start": "the first sample is not the task's start",
        "goal": "the last sample is not the task's goal",
        "rest": "not at rest at the end: velocity held during the last step",
    }[kind]
    return Violation(
        kind,
        names[j],
        k,
        k * dt,
        float(error[j]),
        float(tol[j]),
        float(ratio[j]),
        f"{what} (joint {names[j]!r}: {error[j]:.6g} {_UNITS[kind]}, tolerance {tol[j]:.3g})",
    )


def verify(
    trajectory: Trajectory,
    task: Task,
    plant: str = DEFAULT_VERIFY_PLANT,
    *,
    limits: Limits | None = None,
    checker: CollisionChecker | None = None,
    atol: float = POSITION_TOL,
    rtol: float = LIMIT_RTOL,
    rest_tol: ArrayLike | None = None,
    clearance: bool = True,
) -> Verdict:
    """Judge ``trajectory`` on ``task`` as executed by a position controller (module docstring).

    Args:
        trajectory: the samples; only ``q`` and ``dt`` are used for judging.
        task: gives the start, goal, robot limits and collision checker.
        plant: the plant the motion was made for, a key of :data:`PLANT_CONSTRAINTS`; it selects
            the judged limit kinds.
        limits: limits to judge against (shape nq each), default ``task.robot.limits``.
        checker: collision checker, default ``task.checker``; it must leave out exactly the
            task's allowed-collision pairs (``checker.allowed == task.allowed_collisions``).
        atol: absolute tolerance [rad] on start, goal and position limits, >= 0.
        rtol: relative tolerance on the velocity, acceleration and jerk limits, >= 0.
        rest_tol: largest velocity [rad/s] (scalar or shape (nq,)) held during the last step
            that counts as at rest; None: the plant's stop bound (module docstring).
        clearance: compute the minimum clearance over the samples (one distance query per
            sample); False leaves ``min_clearance`` None.

    Returns:
        The :class:`Verdict`.

    Raises:
        ConfigError: an unknown plant (the valid ones are listed), not a Trajectory, joint
            counts that differ, bad tolerances, or a checker whose allowed pairs are not the
            task's.
    """
    if plant not in PLANT_CONSTRAINTS:
        raise ConfigError(
            f"unknown plant {plant!r}; valid plants are: {', '.join(PLANT_CONSTRAINTS)}",
            input="plant",
            value=plant,
        )
    if not isinstance(trajectory, Trajectory):
        raise ConfigError(
            f"trajectory must be a reftraj Trajectory, got {type(trajectory).__name__}",
            input="trajectory",
        )
    lim = task.robot.limits if limits is None else limits
    if trajectory.nq != lim.n:
        raise ConfigError(
            f"trajectory has {trajectory.nq} joints but the limits of robot "
            f"{task.robot.name!r} have {lim.n}",
            input="trajectory",
            value=trajectory.nq,
        )
    for name, tol in (("atol", atol), ("rtol", rtol)):
        if not (math.isfinite(tol) and tol >= 0):
            raise ConfigError(f"{name} must be >= 0, got {tol}", input=name, value=tol)
    judged = PLANT_CONSTRAINTS[plant]
    q, dt, m, names = trajectory.q, trajectory.dt, len(trajectory), lim.names
    qd, qdd, jerk = executed_derivatives(q, dt)

    # limits: ratios of every kind, violations of the judged ones
    joint_ratios: dict[str, tuple[float, ...]] = {}
    counts: dict[str, int] = {}
    firsts: dict[str, Violation | None] = {}
    pos = _position_check(q, lim, atol, dt)
    derivs = {"velocity": qd, "acceleration": qdd, "jerk": jerk}
    per_kind = {"position": pos}
    for kind, x in derivs.items():
        per_kind[kind] = _limit_check(kind, x, getattr(lim, kind), rtol, names, dt, m)
    for kind, (ratio, count, first) in per_kind.items():
        joint_ratios[kind] = tuple(float(r) for r in ratio)
        if kind in judged:
            counts[kind], firsts[kind] = count, first

    # start, goal, rest
    zero = np.full(lim.n, atol)
    start_err = q[0] - task.start
    goal_err = q[-1] - task.goal
    rest_tols = _rest_tolerance(lim, dt, "jerk" in judged, rtol, rest_tol)
    firsts["start"] = _error_check("start", start_err, zero, 0, dt, names)
    firsts["goal"] = _error_check("goal", goal_err, zero, m - 1, dt, names)
    firsts["rest"] = _error_check("rest", qd[m - 1], rest_tols, m - 1, dt, names)

    # collision and clearance
    chk = task.checker if checker is None else checker
    if tuple(chk.allowed) != tuple(task.allowed_collisions):
        raise ConfigError(
            f"checker allows the collision pairs {list(chk.allowed)}, task {task.name!r} allows "
            f"{list(task.allowed_collisions)}; judge with a checker built with the task's pairs "
            "(task.checker)",
            input="checker",
            value=list(chk.allowed),
        )
    seg = chk.first_collision(q)
    collision_segment = None if seg is None else int(seg)
    clearances = np.array([chk.clearance(x) for x in q]) if clearance else None
    firsts["collision"] = None
    if collision_segment is not None:
        k = collision_segment
        ends = clearances[k : k + 2] if clearances is not None else np.array([math.nan])
        firsts["collision"] = Violation(
            "collision",
            None,
            k,
            k * dt,
            float(np.min(ends)),
            0.0,
            None,
            f"collision on the motion from sample {k} to {min(k + 1, m - 1)}, t = {k * dt:.4f} s",
        )
    for kind in CHECK_KINDS:
        counts[kind] = int(firsts[kind] is not None)

    found = [v for v in firsts.values() if v is not None]
    found.sort(key=lambda v: (v.sample, _ORDER.index(v.kind)))
    if clearances is not None and clearances.size:
        k_min = int(np.argmin(clearances))
        min_clear: float | None = float(clearances[k_min])
        min_sample: int | None = k_min
    else:
        min_clear, min_sample = None, None
    clear_bound = _clearance_bound(chk, q, clearances)

    at_goal = np.abs(q - task.goal).max(axis=1) <= atol
    time_to_rest = None
    if firsts["goal"] is None and firsts["rest"] is None:
        away = np.flatnonzero(~at_goal)
        time_to_rest = float((int(away[-1]) + 1 if away.size else 0) * dt)

    stored = {
        "velocity": float(np.abs(trajectory.qd - qd[:m]).max()),
        "acceleration": float(np.abs(trajectory.qdd - qdd[:m]).max()),
        "jerk": float(np.abs(trajectory.jerk - jerk[:m]).max()),
    }
    ordered_counts = {k: counts[k] for k in (*judged, *CHECK_KINDS)}
    return Verdict(
        ok=not found,
        plant=plant,
        judged=judged,
        first_violation=found[0] if found else None,
        first_violations=tuple(found),
        violations=MappingProxyType(ordered_counts),
        ratios=MappingProxyType({k: max(v) for k, v in joint_ratios.items()}),
        joint_ratios=MappingProxyType(joint_ratios),
        joint_names=names,
        collision_segment=collision_segment,
        min_clearance=min_clear,
        min_clearance_sample=min_sample,
        min_clearance_bound=clear_bound,
        start_error=float(np.abs(start_err).max()),
        goal_error=float(np.abs(goal_err).max()),
        final_speed=float(np.abs(qd[m - 1]).max()),
        duration=(m - 1) * dt,
        time_to_rest=time_to_rest,
        dt=dt,
        n_samples=m,
        stored_deviation=MappingProxyType(stored),
        tolerances=MappingProxyType(
            {"atol": atol, "rtol": rtol, "rest": tuple(float(x) for x in rest_tols)}
        ),
    )
