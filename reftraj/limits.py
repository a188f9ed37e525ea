"""Per-joint kinematic limits: position, velocity, acceleration and jerk.

URDF carries position and velocity limits only; acceleration and jerk limits come from the
robot's limits file (``limits.toml`` beside the URDF) or from the user. All values are in SI
units of the joint (radians for revolute joints, metres for prismatic ones).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from reftraj._validate import as_real, as_vector, finite_float, not_a_number, shown
from reftraj.errors import ConfigError, RobotError

__all__ = [
    "Limits",
    "apply_overrides",
    "as_real",
    "as_vector",
    "finite_float",
    "not_a_number",
    "shown",
]

FloatArray = NDArray[np.float64]

#: The limits a file or a URDF may give per joint, and those that must be > 0.
_LIMIT_KEYS = ("lower", "upper", "velocity", "acceleration", "jerk")
_POSITIVE_KEYS = ("velocity", "acceleration", "jerk")


def _positive(arr: FloatArray, name: str, names: Sequence[str]) -> None:
    bad = np.flatnonzero(~(arr > 0.0))
    if bad.size:
        i = int(bad[0])
        raise ConfigError(
            f"{name} limit of joint {names[i]!r} must be > 0, got {arr[i]}",
            input=name,
            value=arr[i],
        )


@dataclass(frozen=True, eq=False)
class Limits:
    """Kinematic limits of a robot's joints, one entry per joint (shape ``(n,)`` each).

    Attributes:
        names: joint names, length n.
        lower: lower position limits [rad or m].
        upper: upper position limits [rad or m], each > lower.
        velocity: maximum speed [rad/s or m/s], > 0.
        acceleration: maximum acceleration magnitude [rad/s^2 or m/s^2], > 0.
        jerk: maximum jerk magnitude [rad/s^3 or m/s^3], > 0.
    """

    names: tuple[str, ...]
    lower: FloatArray
    upper: FloatArray
    velocity: FloatArray
    acceleration: FloatArray
    jerk: FloatArray
    _frozen: bool = field(default=True, repr=False)

    def __post_init__(self) -> None:
        n = len(self.names)
        if n == 0:
            raise ConfigError("Limits need at least one joint", input="names", value=self.names)
        for attr in _LIMIT_KEYS:
            arr = as_vector(getattr(self, attr), n, attr)
            arr.setflags(write=False)
            object.__setattr__(self, attr, arr)
        object.__setattr__(self, "names", tuple(self.names))
        bad = np.flatnonzero(~(self.upper > self.lower))
        if bad.size:
            i = int(bad[0])
            raise ConfigError(
                f"joint {self.names[i]!r}: upper position limit {self.upper[i]} must exceed "
                f"lower limit {self.lower[i]}",
                input="upper",
                value=self.upper[i],
            )
        for attr in _POSITIVE_KEYS:
            _positive(getattr(self, attr), attr, self.names)

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.names)

    @property
    def range(self) -> FloatArray:
        """``upper - lower``, shape (n,)."""
        return self.upper - self.lower

    def within(self, q: ArrayLike, tol: float = 0.0) -> bool:
        """Whether every joint of ``q`` (shape (n,)) lies in ``[lower - tol, upper + tol]``."""
        qa = np.asarray(q, dtype=np.float64)
        return bool(np.all(qa >= self.lower - tol) and np.all(qa <= self.upper + tol))

    def violations(self, q: ArrayLike, tol: float = 0.0) -> list[str]:
        """Human-readable list of the position limits ``q`` violates (empty when none)."""
        qa = as_vector(q, self.n, "q")
        out = []
        for i, name in enumerate(self.names):
            if qa[i] < self.lower[i] - tol:
                out.append(f"{name}={qa[i]:.4f} < lower {self.lower[i]:.4f}")
            elif qa[i] > self.upper[i] + tol:
                out.append(f"{name}={qa[i]:.4f} > upper {self.upper[i]:.4f}")
        return out

    def excess(self, kind: str, x: ArrayLike, name: str, rtol: float = 0.0) -> str | None:
        """A message for the first joint that exceeds its ``kind`` limit, else None.

        ``kind`` is ``"velocity"``, ``"acceleration"`` or ``"jerk"``; a joint exceeds it when
        ``|x_i|`` is above the limit by more than ``rtol`` (relative).

        Args:
            kind: which derivative limit.
            x: values per joint (qd [rad/s], qdd [rad/s^2] or jerk [rad/s^3]), shape (n,).
            name: the input's name, for the message.
            rtol: relative tolerance on the limit.
        """
        units = {"velocity": "rad/s", "acceleration": "rad/s^2", "jerk": "rad/s^3"}
        if kind not in units:
            raise ConfigError(f"unknown limit {kind!r}", input="kind", value=kind)
        xa = np.asarray(x, dtype=np.float64)
        lim = getattr(self, kind)
        over = np.flatnonzero(np.abs(xa) > lim * (1.0 + rtol))
        if not over.size:
            return None
        i = int(over[0])
        return (
            f"{name} of joint {self.names[i]!r} is {xa[i]:.6g} {units[kind]}, beyond its {kind} "
            f"limit {lim[i]:.6g} {units[kind]}"
        )

    def with_values(self, **values: ArrayLike | float) -> Limits:
        """A copy with some arrays replaced; a scalar applies to every joint.

        Example: ``limits.with_values(acceleration=20.0)``.
        """
        kwargs: dict[str, Any] = {}
        for key, val in values.items():
            if key not in _LIMIT_KEYS:
                raise ConfigError(f"unknown limit {key!r}", input=key, value=val)
            arr = np.asarray(val, dtype=np.float64)
            kwargs[key] = np.full(self.n, float(arr)) if arr.ndim == 0 else arr
        return replace(self, **kwargs)

    def overridden(
        self,
        overrides: Mapping[str, Mapping[str, float]],
        where: str,
        *,
        within: Limits | None = None,
        input: str | None = None,
    ) -> Limits:
        """A copy with checked per-joint overrides (:meth:`parse_overrides`) applied.

        Args:
            overrides: joint name -> {limit name -> value}, as :meth:`parse_overrides` returns.
            where: what the overrides are, for messages.
            within: bounds the overrides may not widen: each overridden position range must lie
                within ``within``'s and each overridden velocity must not exceed its; None: no
                bounds. Acceleration and jerk limits are not bounded.
            input: the error's ``input``; default ``where``.

        Raises:
            RobotError: naming the joint and key: an unknown joint, lower >= upper, or a
                value beyond ``within``.
        """
        name = where if input is None else input
        arrays = {key: np.array(getattr(self, key)) for key in _LIMIT_KEYS}
        apply_overrides(arrays, self.names, overrides, where, input=name)
        if within is not None:
            for jn, table in overrides.items():
                i = self.names.index(jn)
                bounds = {
                    "lower": (arrays["lower"][i] < within.lower[i], f">= {within.lower[i]:.6g}"),
                    "upper": (arrays["upper"][i] > within.upper[i], f"<= {within.upper[i]:.6g}"),
                    "velocity": (
                        arrays["velocity"][i] > within.velocity[i],
                        f"<= {within.velocity[i]:.6g}",
                    ),
                }
                for key, (wider, want) in bounds.items():
                    if key in table and wider:
                        raise RobotError(
                            f"{where}: {jn}.{key} = {table[key]:.6g} widens the loaded limit; it "
                            f"must be {want} (the URDF's or limits file's); to change the hardware "
                            "limits load the robot with a limits file or use with_limits",
                            input=name,
                            value=table[key],
                        )
        try:
            return Limits(self.names, *(arrays[key] for key in _LIMIT_KEYS))  # type: ignore[arg-type]
        except ConfigError as exc:
            raise RobotError(f"{where}: {exc}", input=name, value=overrides) from exc

    def select(self, names: Sequence[str]) -> Limits:
        """The limits of the joints ``names`` only, in that order (e.g. after locking joints).

        Raises:
            ConfigError: a name that is not one of :attr:`names` (the message lists them).
        """
        unknown = [n for n in names if n not in self.names]
        if unknown:
            raise ConfigError(
                f"joints {unknown} are not among {list(self.names)}", input="names", value=unknown
            )
        idx = [self.names.index(n) for n in names]
        return Limits(
            tuple(names),
            *(getattr(self, key)[idx] for key in _LIMIT_KEYS),
        )

    def scaled(self, velocity: float = 1.0, acceleration: float = 1.0, jerk: float = 1.0) -> Limits:
        """A copy with velocity, acceleration and jerk limits multiplied by the given factors."""
        for name, f in (("velocity", velocity), ("acceleration", acceleration), ("jerk", jerk)):
            if not (math.isfinite(f) and f > 0):
                raise ConfigError(f"{name} scale must be a finite number > 0, got {f}", input=name)
        return replace(
            self,
            velocity=self.velocity * velocity,
            acceleration=self.acceleration * acceleration,
            jerk=self.jerk * jerk,
        )

    def to_dict(self) -> dict[str, Any]:
        """Plain-python representation (lists), e.g. for TOML or JSON."""
        return {
            "names": list(self.names),
            "lower": self.lower.tolist(),
            "upper": self.upper.tolist(),
            "velocity": self.velocity.tolist(),
            "acceleration": self.acceleration.tolist(),
            "jerk": self.jerk.tolist(),
        }

    @staticmethod
    def read_overrides(path: str | Path) -> dict[str, dict[str, float]]:
        """Read a limits file: a TOML table per joint with any of the five keys.

        The file looks like::

            [joints.J1]
            acceleration = 15.0   # rad/s^2
            jerk = 300.0          # rad/s^3

        Values are in radians (or metres) and seconds unless a key ends in ``_deg``, in which
        case it is in degrees (``velocity_deg = 420``). Every value must be a finite number
        (not a boolean or a string); velocity, acceleration and jerk must be > 0; a limit may
        be given once per joint (not both ``velocity`` and ``velocity_deg``).

        Returns:
            joint name -> {limit name -> value in SI units}.

        Raises:
            RobotError: naming the file, the key (``joints.J1.jerk``) and the joint, for a
                missing or malformed file and for any value that is not a valid limit.
        """
        from reftraj._io import read_toml

        p = Path(path)
        data = read_toml(p, what="limits file", error=RobotError)
        joints = data.get("joints")
        if not isinstance(joints, dict):
            raise RobotError(
                f"limits file {p} needs a [joints.<name>] table per joint", input=str(p)
            )
        return Limits.parse_overrides(joints, f"limits file {p}", prefix="joints.", input=str(p))

    @staticmethod
    def parse_overrides(
        joints: Mapping[str, Any], where: str, *, prefix: str = "", input: str | None = None
    ) -> dict[str, dict[str, float]]:
        """Check per-joint limit overrides ``{joint: {limit: value}}`` as a limits file gives them.

        The same rules as :meth:`read_overrides` (which calls this on its ``[joints]`` table):
        keys among ``lower``, ``upper``, ``velocity``, ``acceleration``, ``jerk``, each optionally
        with ``_deg``; finite numbers; velocity, acceleration and jerk > 0; a limit once per joint.

        Args:
            joints: joint name -> {limit name -> value}.
            where: what the overrides are, for messages (``"limits file x.toml"``).
            prefix: shown before ``joint.key`` in messages (``"joints."`` for a file).
            input: the error's ``input``; default ``where``.

        Returns:
            joint name -> {limit name -> value in SI units}.

        Raises:
            RobotError: naming ``where``, the key and the joint for any value that is not a
                valid limit, and for an entry that is not a table.
        """
        name = where if input is None else input
        if not isinstance(joints, Mapping):
            raise RobotError(
                f"{where} must map joint names to tables of limits, got {shown(joints)}",
                input=name,
                value=joints,
            )
        out: dict[str, dict[str, float]] = {}
        for jname, table in joints.items():
            if not isinstance(table, Mapping):
                raise RobotError(f"{where}: [{prefix}{jname}] must be a table", input=name)
            entry: dict[str, float] = {}
            for key, val in table.items():
                base, deg = (key[:-4], True) if str(key).endswith("_deg") else (key, False)
                x = finite_float(val)
                x = math.radians(x) if deg and x is not None else x
                if base not in _LIMIT_KEYS:
                    problem = (
                        f" is not a known numeric limit (expected one of {sorted(_LIMIT_KEYS)}, "
                        "optionally with _deg)"
                    )
                elif base in entry:
                    problem = (
                        f": joint {jname!r} gives its {base} limit twice ({base} and "
                        f"{base}_deg); keep one"
                    )
                elif x is None:
                    problem = (
                        f": the {base} limit of joint {jname!r} must be a finite number, not "
                        f"{not_a_number(val)}"
                    )
                elif base in _POSITIVE_KEYS and not x > 0.0:
                    problem = f": {base} limit of joint {jname!r} must be > 0"
                else:
                    entry[base] = x
                    continue
                raise RobotError(
                    f"{where}: {prefix}{jname}.{key} = {shown(val)}{problem}",
                    input=name,
                    value=val,
                )
            out[str(jname)] = entry
        return out


def apply_overrides(
    arrays: Mapping[str, FloatArray],
    names: Sequence[str],
    overrides: Mapping[str, Mapping[str, float]],
    where: str,
    input: str | None = None,
) -> None:
    """Write checked overrides (:meth:`Limits.parse_overrides`) into per-joint arrays, in place.

    Args:
        arrays: limit name -> array of shape (n,), written in place.
        names: the joint names, length n.
        overrides: joint name -> {limit name -> value}.
        where: what the overrides are, for the message.
        input: the error's ``input``; default ``where``.

    Raises:
        RobotError: an override names a joint not in ``names`` (the message lists them).
    """
    unknown = sorted(set(overrides) - set(names))
    if unknown:
        raise RobotError(
            f"{where} names joints {unknown} that the model lacks; joints are {list(names)}",
            input=where if input is None else input,
            value=unknown,
        )
    index = {jn: i for i, jn in enumerate(names)}
    for jn, table in overrides.items():
        for key, val in table.items():
            arrays[key][index[jn]] = val
