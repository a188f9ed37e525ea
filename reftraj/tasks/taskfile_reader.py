"""The strict reader of task-file values: each refusal a TaskError naming the file and the key.

:class:`TaskFileReader` checks one parsed TOML value at a time (a table and its allowed keys, a
string, a number in range, a vector, a path relative to the file, a pose, joint angles in
degrees or radians); the section readers (:mod:`~reftraj.tasks.taskfile_robot`,
:mod:`~reftraj.tasks.taskfile_scene`, :mod:`~reftraj.tasks.taskfile_goal`) are built on it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from reftraj.errors import ConfigError, TaskError
from reftraj.limits import as_real, as_vector, shown

if TYPE_CHECKING:
    from reftraj.scene import Pose

__all__ = ["POSE_KEYS", "ROTATION_KEYS", "TaskFileReader"]

#: The rotation keys of a pose: ``rpy`` [rad], ``rpy_deg`` [deg], ``quat_xyzw``.
ROTATION_KEYS = ("rpy", "rpy_deg", "quat_xyzw")
#: The keys of a pose: ``xyz`` [m] and one rotation.
POSE_KEYS = ("xyz", *ROTATION_KEYS)


class TaskFileReader:
    """Checks of one task file's values: every refusal a TaskError naming the file and key.

    Args:
        where: what messages call the file (``task file x.toml``).
        base_dir: the folder relative paths start from (the file's folder).
    """

    def __init__(self, where: str, base_dir: Path) -> None:
        self.where = where
        self.base = base_dir

    def error(self, key: str, msg: str, value: Any = None) -> TaskError:
        """The TaskError ``"<file>: <key>: <msg>"`` (``input=key``), to raise."""
        return TaskError(f"{self.where}: {key}: {msg}", input=key, value=value)

    def table(self, value: Any, key: str, allowed: Sequence[str] | None = None) -> dict[str, Any]:
        """``value`` as a table whose keys are all in ``allowed`` (None: any keys)."""
        if not isinstance(value, dict):
            raise self.error(key, f"must be a table, got {shown(value)}", value)
        if allowed is not None:
            extra = sorted(set(value) - set(allowed))
            if extra:
                dotted = f"{key}.{extra[0]}" if key else extra[0]
                raise TaskError(
                    f"{self.where}: unknown key {dotted!r}; valid keys"
                    f"{' of [' + key + ']' if key else ''} are {', '.join(allowed)}",
                    input=dotted,
                    value=extra,
                )
        return value

    def text(self, value: Any, key: str) -> str:
        """``value`` as a non-empty string."""
        if not isinstance(value, str) or not value.strip():
            raise self.error(key, f"must be a non-empty string, got {shown(value)}", value)
        return value

    def flag(self, value: Any, key: str) -> bool:
        """``value`` as true or false."""
        if not isinstance(value, bool):
            raise self.error(key, f"must be true or false, got {shown(value)}", value)
        return value

    def real(
        self,
        value: Any,
        key: str,
        *,
        positive: bool = False,
        minimum: float | None = None,
        unit: str = "",
    ) -> float:
        """``value`` as a finite number (> 0 with ``positive``, >= ``minimum``), in ``unit``."""
        try:
            x = as_real(value, key, positive=positive, unit=unit, error=TaskError)
        except TaskError as exc:
            raise self.error(key, str(exc).removeprefix(f"{key} "), value) from None
        if minimum is not None and x < minimum:
            raise self.error(key, f"must be >= {minimum:g}{unit}, got {shown(value)}", value)
        return x

    def integer(self, value: Any, key: str, minimum: int) -> int:
        """``value`` as an integer >= ``minimum`` (not a bool)."""
        if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
            raise self.error(key, f"must be an integer >= {minimum}, got {shown(value)}", value)
        return value

    def vector(self, value: Any, n: int, key: str, unit: str = "") -> np.ndarray:
        """``value`` as ``n`` finite numbers, shape (n,)."""
        if not isinstance(value, list) or len(value) != n:
            raise self.error(
                key, f"must be a list of {n} numbers{unit}, got {shown(value, 120)}", value
            )
        try:
            return as_vector(value, n, key)
        except ConfigError as exc:
            raise self.error(key, str(exc).removeprefix(f"{key} "), value) from None

    def path(self, value: Any, key: str, *, must_exist: bool = True) -> Path:
        """``value`` as a path, relative ones from :attr:`base`; it must exist by default."""
        p = Path(self.text(value, key)).expanduser()
        p = p if p.is_absolute() else self.base / p
        if must_exist and not p.exists():
            raise self.error(
                key, f"{p} does not exist (paths are relative to the task file)", value
            )
        return p

    def paths(self, value: Any, key: str) -> list[Path]:
        """``value`` as a list of existing paths (:meth:`path`), e.g. ``package_dirs``."""
        if not isinstance(value, list):
            raise self.error(key, f"must be a list of folder paths, got {shown(value)}", value)
        return [self.path(v, f"{key}[{i}]") for i, v in enumerate(value)]

    def pose(self, table: Mapping[str, Any], key: str) -> Pose:
        """``xyz`` [m] and at most one of ``rpy`` [rad], ``rpy_deg`` [deg], ``quat_xyzw``."""
        from reftraj.errors import SceneError
        from reftraj.scene import Pose

        xyz = self.vector(table.get("xyz", [0.0, 0.0, 0.0]), 3, f"{key}.xyz", " [m]")
        given = [k for k in ROTATION_KEYS if k in table]
        if len(given) > 1:
            raise self.error(
                key, f"give one rotation, not {' and '.join(given)}", [table[k] for k in given]
            )
        try:
            if not given:
                return Pose(xyz)
            rot = given[0]
            if rot == "quat_xyzw":
                return Pose.from_xyz_quat(xyz, self.vector(table[rot], 4, f"{key}.{rot}"))
            angles = self.vector(table[rot], 3, f"{key}.{rot}", " [deg]" if "deg" in rot else "")
            return Pose.from_xyz_rpy(xyz, np.radians(angles) if rot == "rpy_deg" else angles)
        except SceneError as exc:
            raise self.error(f"{key}.{given[0]}", str(exc), exc.value) from None

    def angles(
        self, table: Mapping[str, Any], key: str, n: int, names: tuple[str, str]
    ) -> np.ndarray:
        """Joint positions [rad] from exactly one of ``deg``-like and ``rad``-like keys."""
        deg, rad = names
        given = [k for k in names if k in table]
        if len(given) != 1:
            what = "both" if given else "neither"
            raise self.error(
                key,
                f"give the joint positions with exactly one of {deg} = [...] [deg] or "
                f"{rad} = [...] [rad], got {what}",
            )
        k = given[0]
        v = self.vector(table[k], n, f"{key}.{k}", f" [{'deg' if k == deg else 'rad'}]")
        return np.radians(v) if k == deg else v
