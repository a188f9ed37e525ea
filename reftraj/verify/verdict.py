"""What the verifier reports: :class:`Violation`, :class:`Verdict`, the kinds and tolerances."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import NDArray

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


def _finite(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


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
