"""The independent verifier: is a sampled trajectory executable on the arm it was made for?

:func:`verify` judges a :class:`~reftraj.timing.trajectory.Trajectory` against a task's robot
limits, scene, start and goal, sharing no code with the methods that produce trajectories. It
trusts the positions only: velocities, accelerations and jerks are recomputed from them by
finite differences, as a position controller that receives one sample every ``dt`` executes
them (the discrete model every plant of the simulator uses):

* the robot rests at ``q[0]`` before the first sample (three virtual samples equal to ``q[0]``
  precede it), so the first step's acceleration is ``qd[1] / dt`` and its jerk ``qdd[1] / dt``;
* ``qd[k] = (q[k] - q[k-1]) / dt`` is the velocity held during step k, ``qdd[k] = (qd[k] -
  qd[k-1]) / dt``, ``jerk[k] = (qdd[k] - qdd[k-1]) / dt``;
* after the last sample the controller holds ``q[-1]``: the two hold samples ``M`` and ``M + 1``
  (times ``M dt`` and ``(M + 1) dt``) are judged too, so stopping abruptly at the end counts
  as the acceleration (or jerk) it takes.

What is judged (each check reports a :class:`Violation` at its first sample):

* limits, by the plant the motion was made for (:data:`PLANT_CONSTRAINTS`): ``"velocity"`` (the
  paper's plant) judges position and velocity, ``"acceleration"`` adds acceleration, ``"jerk"``
  adds jerk. Every kind's ratio to its limit is reported for every plant (``ratios``,
  ``joint_ratios``); the position ratio is ``|q - centre| / half range`` (1 = at a limit).
  Derivative limits are judged with a relative tolerance ``rtol`` (default 1e-6) for rounding,
  positions with an absolute tolerance ``atol`` (default 1e-6 rad);
* collision: the whole straight joint-space motion between consecutive samples must be free
  (``checker.first_collision(q)``, certified continuous by the checker); the minimum
  robot-scene clearance over the samples is reported with its sample;
* start and goal: ``max |q[0] - start|`` and ``max |q[-1] - goal|`` must be <= ``atol``;
* rest at the end: the velocity held during the last step must be no larger, per joint, than
  what one step within the limits can stop: ``a_max dt`` (the acceleration plant's own stops
  end so; a Ruckig rest-to-rest motion sampled at dt leaves at most ``a_max dt / 2``), and with a
  jerk-limited plant ``min(a_max dt, j_max dt^2)``, times ``1 + rtol``; ``rest_tol`` overrides
  it. The hold samples after the end are judged for acceleration and jerk as well, so stopping
  from that speed must keep the limits too. Rest at the start is the convention above.

The stored ``qd``, ``qdd`` and ``jerk`` of the trajectory are not used for judging; their largest
deviation from the finite differences is reported as information (``stored_deviation``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from reftraj.errors import ConfigError
from reftraj.timing.trajectory import Trajectory

if TYPE_CHECKING:
    from reftraj.collision import CollisionChecker
    from reftraj.limits import Limits
    from reftraj.tasks import Task

__all__ = [
    "CHECK_KINDS",
    "DEFAULT_VERIFY_PLANT",
    "HOLD_SAMPLES",
    "LIMIT_KINDS",
    "LIMIT_RTOL",
    "PLANT_CONSTRAINTS",
    "POSITION_TOL",
    "Verdict",
    "Violation",
    "executed_derivatives",
    "verify",
]

FloatArray = NDArray[np.float64]

#: The limit kinds, each reported as a ratio of its limit.
LIMIT_KINDS: tuple[str, ...] = ("position", "velocity", "acceleration", "jerk")
#: The checks judged for every plant besides the limits.
CHECK_KINDS: tuple[str, ...] = ("start", "collision", "goal", "rest")
#: Limit kinds judged for each plant (other modules import this mapping).
PLANT_CONSTRAINTS: Mapping[str, tuple[str, ...]] = MappingProxyType(
    {
        "velocity": ("position", "velocity"),
        "acceleration": ("position", "velocity", "acceleration"),
        "jerk": ("position", "velocity", "acceleration", "jerk"),
    }
)
#: Plant assumed by :func:`verify` when none is named (the simulator's default plant).
DEFAULT_VERIFY_PLANT = "acceleration"
#: Absolute tolerance [rad] on positions: start, goal, position limits.
POSITION_TOL = 1e-6
#: Relative tolerance on the velocity, acceleration and jerk limits (rounding).
LIMIT_RTOL = 1e-6
#: Samples judged after the end, where the controller holds the last position.
HOLD_SAMPLES = 2

# earliest sample first; at the same sample, this order
_ORDER = ("start", "position", "velocity", "acceleration", "jerk", "collision", "goal", "rest")
_UNITS = {
    "position": "rad",
    "velocity": "rad/s",
    "acceleration": "rad/s^2",
    "jerk": "rad/s^3",
    "start": "rad",
    "goal": "rad",
    "rest": "rad/s",
    "collision": "m",
}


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


@dataclass(frozen=True)
class Violation:
    """The first sample at which one check fails.

    Attributes:
        kind: one of :data:`LIMIT_KINDS` or :data:`CHECK_KINDS`.
        joint: name of the joint concerned (the one with the largest excess at that sample);
            None for a collision.
        sample: sample index (``>= M`` for the hold after the end; for a collision, the first
            sample of the colliding segment).
        time: ``sample * dt`` [s].
        value: the offending value: position [rad], velocity [rad/s], acceleration [rad/s^2],
            jerk [rad/s^3] (signed), start/goal error [rad], final velocity [rad/s], or for a
            collision the smaller robot-scene signed distance [m] of the segment's two ends
            (NaN when not computed).
        limit: the limit broken: the position bound, the derivative limit, the tolerance; 0 m
            for a collision.
        ratio: ``|value| / limit`` for derivatives, start, goal and rest; ``|q - centre| /
            half range`` for positions; None for a collision.
        message: one human-readable sentence.
    """

    kind: str
    joint: str | None
    sample: int
    time: float
    value: float
    limit: float
    ratio: float | None
    message: str

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dictionary (non-finite floats become None)."""
        return {
            "kind": self.kind,
            "joint": self.joint,
            "sample": self.sample,
            "time": self.time,
            "value": _finite(self.value),
            "limit": _finite(self.limit),
            "ratio": _finite(self.ratio),
            "message": self.message,
        }


@dataclass(frozen=True)
class Verdict:
    """What :func:`verify` found. ``bool(verdict)`` is ``verdict.ok``.

    Attributes:
        ok: no judged check failed.
        plant: the plant the motion was judged for (a key of :data:`PLANT_CONSTRAINTS`).
        judged: the limit kinds judged for that plant; the checks of :data:`CHECK_KINDS` are
            always judged.
        first_violation: the earliest violation of a judged check (ties in :data:`_ORDER`),
            None when ok.
        first_violations: the first violation of each failed judged check, earliest first.
        violations: number of failing samples per judged kind (limit kinds: samples, hold
            included, where any joint breaks the limit; collision: 1 when a segment collides,
            the first is reported; start, goal, rest: 0 or 1); 0 everywhere when ok.
        ratios: largest ratio to its limit for every kind of :data:`LIMIT_KINDS` (judged or
            not), over all samples and joints.
        joint_ratios: the same per joint, kind -> tuple of nq ratios.
        joint_names: the joints' names (from the limits).
        collision_segment: first segment (samples k -> k+1) whose motion collides, or None.
        min_clearance: smallest robot-scene signed distance [m] over the samples (inf without
            obstacles; None when not computed).
        min_clearance_sample: the sample where it occurs (None when not computed).
        min_clearance_bound: a certified lower bound [m] on the robot-scene clearance along the
            whole motion, between the samples too: on the motion from sample k to k + 1 no
            point of the robot moves more than ``b_k = checker.motion_bound(q[k+1] - q[k])``,
            so the clearance there is at least ``min(d_k, d_k+1, (d_k + d_k+1 - b_k) / 2)``
            with ``d`` the clearances at the samples; pieces whose bound is lowest are halved
            (branch and bound) until the bound is within 0.5 mm of the smallest clearance seen
            (None when not computed, or when the checker cannot bound the motion).
        start_error: ``max |q[0] - start|`` [rad].
        goal_error: ``max |q[-1] - goal|`` [rad].
        final_speed: largest joint speed held during the last step [rad/s].
        duration: time of the last sample [s].
        time_to_rest: time [s] of the first sample from which the robot stays at the goal
            (within ``atol``) until the end, when it ends at rest there; None otherwise.
        dt: sampling period [s].
        n_samples: number of samples M.
        stored_deviation: largest ``|stored - finite difference|`` of the trajectory's own
            ``qd`` [rad/s], ``qdd`` [rad/s^2] and ``jerk`` [rad/s^3] (keys velocity,
            acceleration, jerk), for information only.
        tolerances: ``atol`` [rad], ``rtol`` and the rest tolerance per joint [rad/s] used.
    """

    ok: bool
    plant: str
    judged: tuple[str, ...]
    first_violation: Violation | None
    first_violations: tuple[Violation, ...]
    violations: Mapping[str, int]
    ratios: Mapping[str, float]
    joint_ratios: Mapping[str, tuple[float, ...]]
    joint_names: tuple[str, ...]
    collision_segment: int | None
    min_clearance: float | None
    min_clearance_sample: int | None
    start_error: float
    goal_error: float
    final_speed: float
    duration: float
    time_to_rest: float | None
    dt: float
    n_samples: int
    stored_deviation: Mapping[str, float]
    tolerances: Mapping[str, Any]
    min_clearance_bound: float | None = None

    def __bool__(self) -> bool:
        return self.ok

    @property
    def n_violations(self) -> int:
        """Total number of failing samples over the judged kinds (0 when ok)."""
        return int(sum(self.violations.values()))

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dictionary of every field (non-finite floats become None)."""
        return {
            "ok": self.ok,
            "plant": self.plant,
            "judged": list(self.judged),
            "first_violation": (
                None if self.first_violation is None else self.first_violation.to_dict()
            ),
            "first_violations": [v.to_dict() for v in self.first_violations],
            "violations": dict(self.violations),
            "ratios": {k: _finite(v) for k, v in self.ratios.items()},
            "joint_ratios": {k: [_finite(x) for x in v] for k, v in self.joint_ratios.items()},
            "joint_names": list(self.joint_names),
            "collision_segment": self.collision_segment,
            "min_clearance": _finite(self.min_clearance),
            "min_clearance_sample": self.min_clearance_sample,
            "min_clearance_bound": _finite(self.min_clearance_bound),
            "start_error": self.start_error,
            "goal_error": self.goal_error,
            "final_speed": self.final_speed,
            "duration": self.duration,
            "time_to_rest": self.time_to_rest,
            "dt": self.dt,
            "n_samples": self.n_samples,
            "stored_deviation": {k: _finite(v) for k, v in self.stored_deviation.items()},
            "tolerances": {
                k: (list(v) if isinstance(v, tuple) else v) for k, v in self.tolerances.items()
            },
        }

    def summary(self) -> str:
        """One line: verdict, time to rest, the four ratios (``*`` = not judged), clearance."""
        head = f"{'OK' if self.ok else 'FAIL'} ({self.plant} plant)"
        rest = "never" if self.time_to_rest is None else f"{self.time_to_rest:.4f} s"
        ratios = ", ".join(
            f"{k[:3]} {self.ratios[k]:.3f}{'' if k in self.judged else '*'}" for k in LIMIT_KINDS
        )
        note = "" if len(self.judged) == len(LIMIT_KINDS) else " (* not judged)"
        clear = (
            "" if self.min_clearance is None else f"; clearance {self.min_clearance * 1e3:.1f} mm"
        )
        out = f"{head}: rest at goal {rest}; ratios {ratios}{note}{clear}"
        if self.first_violation is not None:
            failed = ", ".join(f"{k} {n}" for k, n in self.violations.items() if n)
            out += f"; first violation: {self.first_violation.message}; failing: {failed}"
        return out


#: The certified clearance bound is refined until it is within this much of the smallest
#: clearance found at the samples and between them [m] (or the query budget is spent).
CLEARANCE_BOUND_TOL = 5e-4
_CLEARANCE_QUERIES = 2000


def _clearance_bound(
    checker: CollisionChecker, q: FloatArray, clearances: FloatArray | None
) -> float | None:
    """Certified lower bound on the clearance between the samples (see ``Verdict``).

    On a piece of motion from ``a`` to ``b`` (clearances ``d_a``, ``d_b``) no point moves more
    than ``m = motion_bound(b - a)``, so the clearance on it is at least
    ``min(d_a, d_b, (d_a + d_b - m) / 2)``. Branch and bound: the piece with the lowest bound
    is halved (one distance query at its middle) until every piece's bound is within
    :data:`CLEARANCE_BOUND_TOL` of the smallest clearance seen, or the query budget is spent;
    the result is the lowest bound left (always a valid lower bound).
    """
    import heapq

    reach = getattr(checker, "joint_reach", None)
    if clearances is None or reach is None or len(q) == 0:
        return None
    best = float(np.min(clearances))
    if len(q) == 1 or not math.isfinite(best):
        return best

    def lower(a: FloatArray, b: FloatArray, da: float, db: float) -> float:
        m = float((np.abs(b - a) @ reach).max()) if reach.size else 0.0
        return min(da, db, 0.5 * (da + db - m))

    heap = [
        (
            lower(q[k], q[k + 1], clearances[k], clearances[k + 1]),
            k,
            q[k],
            q[k + 1],
            clearances[k],
            clearances[k + 1],
        )
        for k in range(len(q) - 1)
    ]
    heapq.heapify(heap)
    count = len(heap)
    for _ in range(_CLEARANCE_QUERIES):
        lb, _, a, b, da, db = heap[0]
        if lb >= best - CLEARANCE_BOUND_TOL:
            break
        heapq.heappop(heap)
        mid = 0.5 * (a + b)
        dm = float(checker.clearance(mid))
        best = min(best, dm)
        for lo, hi, dlo, dhi in ((a, mid, da, dm), (mid, b, dm, db)):
            count += 1
            heapq.heappush(heap, (lower(lo, hi, dlo, dhi), count, lo, hi, dlo, dhi))
    return float(heap[0][0])


def _finite(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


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
        checker: collision checker, default ``task.checker``.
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
            counts that differ, or bad tolerances.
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
