"""Trajectory: joint positions, velocities, accelerations and jerks sampled at a fixed period.

Files (see :meth:`Trajectory.save`, :meth:`Trajectory.load`, :meth:`Trajectory.write_csv`,
:meth:`Trajectory.read_csv`):

* ``.npz`` (NumPy archive, no pickles): arrays ``t`` (M,), ``q``, ``qd``, ``qdd``, ``jerk``
  (M, nq), ``dt`` (scalar), ``joint_names`` (nq,) and ``metadata``, a JSON string (the caller's
  dictionary: method, task, plant, ...). A round trip is bit-exact.
* ``.csv`` for a position controller: a header ``t,q_<name>...,qd_<name>...,qdd_<name>...,
  jerk_<name>...`` and one row per sample (every ``dt``, 3.5 ms by default), each number printed
  as Python's shortest round-trip ``repr``, so reading it back gives the same floats.

Both are written atomically (temporary file + rename); a missing, truncated or malformed file
raises :class:`~reftraj.errors.ConfigError` naming the file.
"""

from __future__ import annotations

import io
import json
import math
import zipfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path as FilePath
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from reftraj._io import atomic_write_bytes, atomic_write_text
from reftraj.errors import ConfigError

if TYPE_CHECKING:
    from reftraj.limits import Limits
    from reftraj.planning.path import Path

__all__ = ["Trajectory"]

FloatArray = NDArray[np.float64]

#: Value of the ``format`` entry of a trajectory ``.npz`` file.
FILE_FORMAT = "reftraj-trajectory"
#: Version of the file layout written by :meth:`Trajectory.save`.
FILE_VERSION = 1
_ARRAYS = ("q", "qd", "qdd", "jerk")
_NPZ_KEYS = ("format", "version", "t", *_ARRAYS, "dt", "joint_names", "metadata")


def _file_error(path: FilePath, what: str) -> ConfigError:
    return ConfigError(f"trajectory file {path}: {what}", input=str(path))


def _check_names(names: Sequence[str], nq: int, input: str) -> tuple[str, ...]:
    """Joint names as a tuple: nq distinct non-empty strings without ',', quotes or newlines."""
    out = tuple(names) if not isinstance(names, str) else (names,)
    if len(out) != nq:
        raise ConfigError(f"{input} must name {nq} joints, got {len(out)}", input=input, value=out)
    for n in out:
        if not isinstance(n, str) or not n or any(c in n for c in ",\"'\n\r"):
            raise ConfigError(
                f"{input}: a joint name must be a non-empty string without commas, quotes or "
                f"line breaks, got {n!r}",
                input=input,
                value=n,
            )
    if len(set(out)) != len(out):
        raise ConfigError(f"{input} must be distinct, got {out}", input=input, value=out)
    return out


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic | np.ndarray):
        return obj.tolist()
    if isinstance(obj, FilePath):
        return str(obj)
    raise TypeError(f"{type(obj).__name__} is not JSON serializable")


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
        joint_names: optional names of the nq joints (used by the files; None: ``j1..jn``).

    The arrays are stored read-only. Build one from positions alone with
    :meth:`from_positions` (finite differences), or from a velocity-command rollout with
    :meth:`from_velocities`.
    """

    q: FloatArray
    qd: FloatArray
    qdd: FloatArray
    jerk: FloatArray
    dt: float
    joint_names: tuple[str, ...] | None = None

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
        object.__setattr__(self, "dt", float(self.dt))
        if self.joint_names is not None:
            names = _check_names(self.joint_names, q.shape[1], "joint_names")
            object.__setattr__(self, "joint_names", names)

    @classmethod
    def from_positions(cls, q: ArrayLike, dt: float) -> Trajectory:
        """Velocities, accelerations and jerks by backward differences of positions.

        ``q`` has shape (M, nq); the first sample has zero velocity, acceleration and jerk (the
        robot starts at rest).
        """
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
            dt: sampling period [s] (> 0).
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
        """Human-readable list of the samples that break a limit by more than ``tol``.

        Position, velocity, acceleration and jerk limits; ``tol`` is relative for the derivative
        limits. Empty if none is broken.
        """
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

    # ------------------------------------------------------------------ files
    def resolved_joint_names(self, joint_names: Sequence[str] | None = None) -> tuple[str, ...]:
        """The joint names used in files.

        ``joint_names`` if given (validated), else the trajectory's own :attr:`joint_names`, else
        ``("j1", ..., "jn")``.
        """
        if joint_names is not None:
            return _check_names(joint_names, self.nq, "joint_names")
        if self.joint_names is not None:
            return self.joint_names
        return tuple(f"j{i + 1}" for i in range(self.nq))

    def save(
        self,
        path: str | FilePath,
        metadata: Mapping[str, Any] | None = None,
        *,
        joint_names: Sequence[str] | None = None,
    ) -> FilePath:
        """Write the trajectory to an ``.npz`` file, atomically (see the module docstring).

        Args:
            path: file to write (written as given: no suffix is added); folders are created.
            metadata: JSON-serializable dictionary stored with the samples, e.g.
                ``{"method": "ruckig-blend", "task": "bookshelf-1", "plant": "acceleration"}``
                (NumPy scalars and arrays are converted to lists); read it back with
                :meth:`load_metadata`.
            joint_names: names of the joints (default: see :meth:`resolved_joint_names`).

        Returns:
            The path written.

        Raises:
            ConfigError: metadata not a JSON-serializable mapping, or bad joint names.
        """
        p = FilePath(path)
        names = self.resolved_joint_names(joint_names)
        if metadata is not None and not isinstance(metadata, Mapping):
            raise ConfigError("metadata must be a mapping", input="metadata", value=metadata)
        meta = dict(metadata) if metadata is not None else {}
        try:
            text = json.dumps(meta, default=_json_default, allow_nan=True, sort_keys=True)
        except (TypeError, ValueError) as exc:
            raise ConfigError(
                f"metadata must be JSON-serializable: {exc}", input="metadata"
            ) from None
        buf = io.BytesIO()
        np.savez(
            buf,
            format=np.array(FILE_FORMAT),
            version=np.array(FILE_VERSION),
            t=self.t,
            q=self.q,
            qd=self.qd,
            qdd=self.qdd,
            jerk=self.jerk,
            dt=np.array(self.dt),
            joint_names=np.array(names, dtype=str),
            metadata=np.array(text),
        )
        atomic_write_bytes(p, buf.getvalue())
        return p

    @staticmethod
    def _read_npz(path: str | FilePath) -> dict[str, np.ndarray]:
        p = FilePath(path)
        if not p.is_file():
            raise _file_error(p, "does not exist")
        try:
            with np.load(p, allow_pickle=False) as data:
                missing = [k for k in _NPZ_KEYS if k not in data.files]
                if missing:
                    raise _file_error(p, f"is not a reftraj trajectory file (missing {missing})")
                out = {k: np.asarray(data[k]) for k in _NPZ_KEYS}
        except ConfigError:
            raise
        except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as exc:
            raise _file_error(p, f"cannot be read ({type(exc).__name__}: {exc})") from None
        if out["format"].shape != () or str(out["format"]) != FILE_FORMAT:
            raise _file_error(p, f"is not a reftraj trajectory file (format {out['format']!r})")
        if out["version"].shape != () or int(out["version"]) != FILE_VERSION:
            raise _file_error(p, f"has version {out['version']}, this reftraj reads {FILE_VERSION}")
        return out

    @classmethod
    def load(cls, path: str | FilePath) -> Trajectory:
        """Read a trajectory written by :meth:`save` (bit-exact, joint names included).

        Raises:
            ConfigError: the file is missing, truncated, not a trajectory file or inconsistent
                (shapes, dt, sample times); the message names the file.
        """
        p = FilePath(path)
        d = cls._read_npz(p)
        dt = d["dt"]
        if dt.shape != () or dt.dtype.kind != "f":
            raise _file_error(p, f"dt must be a float scalar, got {dt!r}")
        for k in _ARRAYS:
            if d[k].dtype != np.float64:
                raise _file_error(p, f"{k} must be float64, got {d[k].dtype}")
        try:
            traj = cls(
                d["q"], d["qd"], d["qdd"], d["jerk"], float(dt), tuple(d["joint_names"].tolist())
            )
        except ConfigError as exc:
            raise _file_error(p, str(exc)) from None
        if d["t"].shape != (len(traj),) or not np.array_equal(d["t"], traj.t):
            raise _file_error(p, "its sample times t are not k * dt")
        return traj

    @classmethod
    def load_metadata(cls, path: str | FilePath) -> dict[str, Any]:
        """The metadata dictionary given to :meth:`save` (empty if none was given).

        Raises:
            ConfigError: as :meth:`load`, or the metadata is not a JSON object.
        """
        p = FilePath(path)
        d = cls._read_npz(p)
        try:
            meta = json.loads(str(d["metadata"]))
        except json.JSONDecodeError as exc:
            raise _file_error(p, f"its metadata is not valid JSON ({exc})") from None
        if not isinstance(meta, dict):
            raise _file_error(p, "its metadata is not a JSON object")
        return meta

    def csv_header(self, joint_names: Sequence[str] | None = None) -> list[str]:
        """Column names of :meth:`write_csv`.

        ``t``, then ``q_<name>``, ``qd_<name>``, ``qdd_<name>`` and ``jerk_<name>`` for every joint
        (4 nq + 1 columns).
        """
        names = self.resolved_joint_names(joint_names)
        return ["t"] + [f"{k}_{n}" for k in _ARRAYS for n in names]

    def write_csv(self, path: str | FilePath, joint_names: Sequence[str] | None = None) -> FilePath:
        """Write the samples as CSV for a position controller, atomically.

        One header line (:meth:`csv_header`) and one row per sample, every ``dt`` seconds:
        ``t`` [s], positions [rad], velocities [rad/s], accelerations [rad/s^2], jerks
        [rad/s^3]. Numbers are shortest round-trip ``repr`` floats (``read_csv`` gives the
        same values back, bit for bit).

        Args:
            path: file to write; folders are created.
            joint_names: names of the joints (default: see :meth:`resolved_joint_names`).

        Returns:
            The path written.
        """
        p = FilePath(path)
        header = self.csv_header(joint_names)
        table = np.column_stack([self.t, self.q, self.qd, self.qdd, self.jerk])
        lines = [",".join(header)]
        lines.extend(",".join(map(repr, row)) for row in table.tolist())
        atomic_write_text(p, "\n".join(lines) + "\n")
        return p

    @classmethod
    def read_csv(cls, path: str | FilePath, dt: float | None = None) -> Trajectory:
        """Read a CSV file written by :meth:`write_csv` (joint names from its header).

        Args:
            path: the file.
            dt: sampling period [s]; None takes it from the file (``t`` of the second row,
                which is ``dt`` exactly), required for a single-row file.

        Raises:
            ConfigError: missing file, bad header, a row of the wrong length or with a value that
                is not a number (line number given), sample times that are not ``k * dt``.
        """
        p = FilePath(path)
        if not p.is_file():
            raise _file_error(p, "does not exist")
        try:
            text = p.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise _file_error(p, f"cannot be read ({type(exc).__name__}: {exc})") from None
        lines = text.splitlines()
        if not lines or not lines[0].strip():
            raise _file_error(p, "is empty (no header)")
        header = [h.strip() for h in lines[0].split(",")]
        n_cols = len(header)
        nq = (n_cols - 1) // 4
        if header[0] != "t" or nq < 1 or n_cols != 4 * nq + 1:
            raise _file_error(p, f"header must be t, q_*, qd_*, qdd_*, jerk_*; got {lines[0]!r}")
        names = [h[2:] for h in header[1 : nq + 1]]
        for i, kind in enumerate(_ARRAYS):
            expected = [f"{kind}_{n}" for n in names]
            if header[1 + i * nq : 1 + (i + 1) * nq] != expected:
                raise _file_error(p, f"header columns of {kind} must be {expected}")
        rows = []
        for lineno, line in enumerate(lines[1:], start=2):
            if not line.strip():
                continue
            cells = line.split(",")
            if len(cells) != n_cols:
                raise _file_error(p, f"line {lineno} has {len(cells)} values, expected {n_cols}")
            try:
                rows.append([float(c) for c in cells])
            except ValueError as exc:
                raise _file_error(p, f"line {lineno}: {exc}") from None
        if not rows:
            raise _file_error(p, "has no sample rows")
        table = np.array(rows, dtype=np.float64)
        if dt is None:
            if len(table) < 2:
                raise _file_error(p, "has a single row: give dt")
            dt = float(table[1, 0])
        if not (math.isfinite(dt) and dt > 0):
            raise _file_error(p, f"dt must be > 0 [s], got {dt}")
        t = np.arange(len(table), dtype=np.float64) * dt
        if not np.allclose(table[:, 0], t, rtol=1e-12, atol=1e-12 * dt):
            bad = int(np.argmax(~np.isclose(table[:, 0], t, rtol=1e-12, atol=1e-12 * dt)))
            raise _file_error(
                p, f"line {bad + 2}: t = {table[bad, 0]!r} is not {bad} * dt = {t[bad]!r}"
            )
        blocks = [table[:, 1 + i * nq : 1 + (i + 1) * nq] for i in range(4)]
        try:
            return cls(blocks[0], blocks[1], blocks[2], blocks[3], dt, tuple(names))
        except ConfigError as exc:
            raise _file_error(p, str(exc)) from None

    def __repr__(self) -> str:
        return (
            f"Trajectory(M={len(self)}, nq={self.nq}, dt={self.dt}, duration={self.duration:.4f} s)"
        )
