"""Task files: a whole reaching problem (robot, scene, start, goal, settings) in one TOML file.

One mechanism serves the paper's tasks (shipped as task files in ``reftraj/tasks/data/``, the
registry is built from them) and the user's: :func:`load_task_file` reads a file into a
:class:`TaskFile` (the validated :class:`~reftraj.tasks.Task` plus its plant, episode length,
training overrides and goal region), :func:`load_task` returns the Task alone, and
``reftraj run task.toml`` trains and evaluates it. ``reftraj template`` writes a commented file
with every key (:data:`TEMPLATE`). Paths in a task file are relative to the file. Every key is
checked: an unknown key, a value of the wrong kind or out of range is a
:class:`~reftraj.errors.TaskError` (a :class:`~reftraj.errors.ConfigError` for the
``[training.*]`` overrides) naming the file and the dotted key.

The keys (units: metres, radians unless a key ends in ``_deg``/``deg`` or ``_mm``):

- ``name``, ``description``: strings (``name`` defaults to the file's stem).
- ``margin``: collision margin [m] of the task's checker, >= 0 (default 0).
- ``plant``: the simulator plant of ``reftraj run`` (:data:`reftraj.sim.PLANTS`); default: the
  run's (``"acceleration"``).
- ``[robot]``: ``name`` (a registered robot, :func:`reftraj.available_robots`, with an optional
  ``limits_profile``), or ``urdf`` with optional ``srdf``, ``limits`` (a limits TOML file),
  ``package_dirs``, ``name``, ``cylinders_as_capsules``, ``continuous_limits = [lo, hi]`` [rad];
  ``tcp_frame``; ``[robot.tool]`` (the keyword arguments of :class:`reftraj.robot.Tool`);
  ``[robot.joint_limits.<joint>]`` (``lower``, ``upper`` [rad or m], ``velocity``,
  ``acceleration``, ``jerk``); ``[robot.locked_joints]`` (joint = position [rad or m]).
- ``[[scene]]``: scene files (``file``: ``.toml`` own format, ``.yaml``/``.yml`` MoveIt,
  ``.scene`` RViz), each placed by a pose (``xyz`` [m]; ``rpy`` [rad], ``rpy_deg`` [deg] or
  ``quat_xyzw``), with ``package_dirs`` for ``package://`` meshes and ``[scene.frames.<name>]``
  poses for MoveIt's ``header.frame_id``.
- ``[[obstacle]]``: inline obstacles, the scene format's ``[[obstacle]]`` tables
  (:mod:`reftraj.scene.formats`), in the robot's base frame.
- ``allowed_collisions = [["link", "obstacle"], ["link", "link"], ...]``: pairs never checked.
- ``[start]``: ``deg = [...]`` or ``rad = [...]`` (one of them: the unit is explicit).
- ``[goal]``: ``deg``/``rad`` joint angles, or a Cartesian pose of ``frame`` (default the tcp
  frame): ``xyz`` [m] with an optional rotation (``rpy``, ``rpy_deg`` or ``quat_xyzw``; none:
  position only) solved by inverse kinematics, collision-free, with ``[goal.ik]`` ``seed_deg``
  / ``seed_rad`` (default: the start), ``restarts`` (default 10) and ``rng_seed`` (default 0):
  the same file always gives the same goal. ``radius`` [rad]: the goal radius (default
  :data:`~reftraj.tasks.DEFAULT_GOAL_RADIUS`). ``[goal.region]``: Cartesian goals around the
  goal for goal-conditioned training (:class:`~reftraj.tasks.GoalRegion`: ``width_mm``,
  ``height_mm``, ``center`` [m], ``axes``; ``count`` goals drawn with ``seed``,
  :meth:`TaskFile.goal_set`); ``reftraj run`` then trains one goal-conditioned policy on the
  task's goal and those, and evaluates it on the task's goal.
- ``[episode]``: ``steps`` (an integer, or ``"auto"``, the default: ``factor`` times the
  reference's Ruckig time, :func:`episode_steps_for`); ``factor`` (default
  :data:`DEFAULT_EPISODE_FACTOR`). A set length shorter than the Ruckig time warns.
- ``[training.<section>]``: overrides of any field of the training settings by name:
  ``env`` (:class:`~reftraj.env.EnvConfig`), ``reward`` (:class:`~reftraj.env.RewardWeights`),
  ``curriculum`` (:class:`~reftraj.env.CurriculumConfig`), ``td3``
  (:class:`~reftraj.learners.td3_config.TD3Config`), ``train``
  (:class:`~reftraj.learners.train.TrainConfig`); see :data:`OVERRIDE_SECTIONS`.
"""

from __future__ import annotations

import hashlib
import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, fields, replace
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from reftraj._io import read_toml
from reftraj.errors import CollisionModelError, ConfigError, ReftrajError, TaskError
from reftraj.limits import as_real, as_vector, shown
from reftraj.tasks.goals import GoalRegion, GoalSet, sample_goals
from reftraj.tasks.task import DEFAULT_GOAL_RADIUS, Task
from reftraj.tasks.taskfile_overrides import OVERRIDE_SECTIONS, apply_overrides
from reftraj.tasks.taskfile_template import TEMPLATE, write_template

if TYPE_CHECKING:
    from reftraj.learners.train import TrainConfig
    from reftraj.planning.path import Path as JointPath
    from reftraj.robot import Robot, Tool
    from reftraj.scene import Pose, Scene

__all__ = [
    "DEFAULT_EPISODE_FACTOR",
    "OVERRIDE_SECTIONS",
    "TEMPLATE",
    "EpisodeSettings",
    "TaskFile",
    "apply_overrides",
    "episode_steps_for",
    "load_task",
    "load_task_file",
    "task_file_from_dict",
    "write_template",
]

PathLike = str | Path

#: Default ``[episode] factor``: the episode lasts this many times the reference's Ruckig time.
DEFAULT_EPISODE_FACTOR = 1.5

_TOP_KEYS = (
    "name",
    "description",
    "margin",
    "plant",
    "robot",
    "scene",
    "obstacle",
    "allowed_collisions",
    "start",
    "goal",
    "episode",
    "training",
)
_ROBOT_FILE_KEYS = ("urdf", "srdf", "limits", "package_dirs", "cylinders_as_capsules")
_ROBOT_KEYS = (
    "name",
    "limits_profile",
    *_ROBOT_FILE_KEYS,
    "continuous_limits",
    "tcp_frame",
    "tool",
    "joint_limits",
    "locked_joints",
)
_ROTATION_KEYS = ("rpy", "rpy_deg", "quat_xyzw")
_POSE_KEYS = ("xyz", *_ROTATION_KEYS)
_SCENE_KEYS = ("file", *_POSE_KEYS, "package_dirs", "frames")
_GOAL_KEYS = ("deg", "rad", "frame", *_POSE_KEYS, "radius", "ik", "region")
_IK_KEYS = ("seed_deg", "seed_rad", "restarts", "rng_seed")
_REGION_KEYS = ("width_mm", "height_mm", "center", "axes", "count", "seed")
_EPISODE_KEYS = ("steps", "factor")


# --------------------------------------------------------------------------- the result


@dataclass(frozen=True)
class EpisodeSettings:
    """The episode length of training.

    Attributes:
        steps: env steps per episode, >= 1, or ``"auto"``: ``factor`` times the reference's
            Ruckig time (:func:`episode_steps_for`).
        factor: the multiple of the Ruckig time [-] that ``"auto"`` gives, > 0.
    """

    steps: int | str = "auto"
    factor: float = DEFAULT_EPISODE_FACTOR

    def __post_init__(self) -> None:
        s = self.steps
        if s != "auto" and (isinstance(s, bool) or not isinstance(s, int) or s < 1):
            raise ConfigError(
                f'episode steps must be an integer >= 1 or "auto", got {shown(s)}',
                input="steps",
                value=s,
            )
        object.__setattr__(self, "factor", as_real(self.factor, "factor", positive=True))

    def resolve(self, task: Task, reference: JointPath, plant: str, dt: float) -> int:
        """The episode length [steps] for ``reference``.

        ``steps`` itself (with a :class:`UserWarning` when ``steps * dt`` is shorter than the
        reference's Ruckig time: the episode cannot fit the motion), or the ``"auto"`` length.
        """
        ruckig = reference_time(task, reference, dt)
        if self.steps == "auto":
            return episode_steps_for(task, reference, plant, factor=self.factor, dt=dt)
        steps = int(self.steps)
        if steps * dt < ruckig:
            need = math.ceil(ruckig / dt)
            warnings.warn(
                f"task {task.name!r}: an episode of {steps} steps ({steps * dt:.3f} s) cannot fit "
                f"the reference, whose Ruckig time is {ruckig:.3f} s ({need} steps at dt = "
                f'{dt * 1e3:g} ms); set [episode] steps = "auto" or at least {need}',
                UserWarning,
                stacklevel=2,
            )
        return steps


@dataclass(frozen=True, eq=False)
class TaskFile:
    """A task and the settings a task file gives it.

    Attributes:
        task: the validated task.
        plant: the simulator plant (:data:`reftraj.sim.PLANTS`) or None (the run's default).
        episode: the episode length.
        overrides: ``[training.<section>]`` overrides, section -> field -> value (validated).
        goal_region: Cartesian goals around the goal for goal-conditioned training, or None.
        goal_count: how many goals :meth:`goal_set` draws in ``goal_region``.
        goal_seed: the seed of those draws.
        source: the file read, or None (built in Python).
        text: the file's content ("" when built in Python).
    """

    task: Task
    plant: str | None = None
    episode: EpisodeSettings = field(default_factory=EpisodeSettings)
    overrides: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    goal_region: GoalRegion | None = None
    goal_count: int = 0
    goal_seed: int = 0
    source: Path | None = None
    text: str = ""

    @classmethod
    def from_task(cls, task: Task) -> TaskFile:
        """A bare task's settings: the run's plant, the env's episode length, no overrides."""
        from reftraj.env import EnvConfig

        return cls(task, episode=EpisodeSettings(steps=EnvConfig().max_steps or "auto"))

    @property
    def digest(self) -> str:
        """SHA-256 of :attr:`text` (hex): what a resumed run checks the file against."""
        return hashlib.sha256(self.text.encode("utf-8")).hexdigest()

    def goal_set(self) -> GoalSet:
        """The ``goal_count`` goals drawn in ``goal_region`` (IK, collision-free; seeded).

        Raises:
            TaskError: the file has no ``[goal.region]``.
        """
        if self.goal_region is None:
            raise TaskError(
                f"task {self.task.name!r} has no goal region ([goal.region] in its task file)",
                input="goal.region",
            )
        rng = np.random.default_rng(self.goal_seed)
        return sample_goals(self.task, self.goal_count, rng, self.goal_region)

    def train_config(self, base: TrainConfig) -> TrainConfig:
        """``base`` with this file's plant and ``[training.*]`` overrides applied."""
        cfg = base
        if self.plant is not None:
            cfg = replace(cfg, env=replace(cfg.env, plant=self.plant))
        return apply_overrides(cfg, self.overrides, source=self._where())

    def record(self) -> dict[str, Any]:
        """What a run folder's ``config.json`` stores of the file: path, SHA-256 and content.

        The path is absolute (a run rebuilds the task from the content, its relative paths
        resolved from there); a resume checks the content, wherever the file now lies.
        """
        return {
            "path": str(self.source.resolve()) if self.source else None,
            "sha256": self.digest,
            "text": self.text,
        }

    def _where(self) -> str:
        return f"task file {self.source}" if self.source else f"task {self.task.name!r}"


# ----------------------------------------------------------------------- episode length


def reference_time(task: Task, reference: JointPath, dt: float) -> float:
    """The Ruckig time [s] of ``reference``: blended through its waypoints at the robot's limits."""
    from reftraj.timing import TimingConfig, time_parameterize

    timed = time_parameterize(reference, task.robot.limits, TimingConfig(dt=dt), task.checker)
    return float(timed.trajectory.duration)


def episode_steps_for(
    task: Task,
    reference: JointPath,
    plant: str,
    factor: float = DEFAULT_EPISODE_FACTOR,
    *,
    dt: float | None = None,
) -> int:
    """Episode length [steps] for a reference: ``ceil(factor * T / dt)``, at least 1.

    ``T`` is the reference's Ruckig time (:func:`reference_time`: jerk-limited, blended through
    its waypoints at the robot's velocity, acceleration and jerk limits), the time the fastest
    of the baselines takes along it; ``factor`` leaves the learner room to explore around it.

    Args:
        task: the task (its robot's limits and checker).
        reference: the reference path [rad], shape (N, nq).
        plant: the plant of the episode (:data:`reftraj.sim.PLANTS`); every plant gets the same
            length, so the velocity plant's episodes are as long as the executable ones.
        factor: multiple of the Ruckig time, > 0.
        dt: control period [s]; default :data:`reftraj.sim.DEFAULT_DT`.
    """
    from reftraj.sim import DEFAULT_DT, PLANTS

    if plant not in PLANTS:
        from reftraj.errors import UnknownNameError

        raise UnknownNameError("plant", str(plant), list(PLANTS), input="plant")
    f = as_real(factor, "factor", positive=True)
    step = DEFAULT_DT if dt is None else as_real(dt, "dt", positive=True)
    return max(1, math.ceil(f * reference_time(task, reference, step) / step - 1e-9))


# -------------------------------------------------------------------------------- reading


class _Reader:
    """Checks of one task file's values: every refusal a TaskError naming the file and key."""

    def __init__(self, where: str, base_dir: Path) -> None:
        self.where = where
        self.base = base_dir

    def error(self, key: str, msg: str, value: Any = None) -> TaskError:
        return TaskError(f"{self.where}: {key}: {msg}", input=key, value=value)

    def table(self, value: Any, key: str, allowed: Sequence[str] | None = None) -> dict[str, Any]:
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
        if not isinstance(value, str) or not value.strip():
            raise self.error(key, f"must be a non-empty string, got {shown(value)}", value)
        return value

    def flag(self, value: Any, key: str) -> bool:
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
        try:
            x = as_real(value, key, positive=positive, unit=unit, error=TaskError)
        except TaskError as exc:
            raise self.error(key, str(exc).removeprefix(f"{key} "), value) from None
        if minimum is not None and x < minimum:
            raise self.error(key, f"must be >= {minimum:g}{unit}, got {shown(value)}", value)
        return x

    def integer(self, value: Any, key: str, minimum: int) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
            raise self.error(key, f"must be an integer >= {minimum}, got {shown(value)}", value)
        return value

    def vector(self, value: Any, n: int, key: str, unit: str = "") -> np.ndarray:
        if not isinstance(value, list) or len(value) != n:
            raise self.error(
                key, f"must be a list of {n} numbers{unit}, got {shown(value, 120)}", value
            )
        try:
            return as_vector(value, n, key)
        except ConfigError as exc:
            raise self.error(key, str(exc).removeprefix(f"{key} "), value) from None

    def path(self, value: Any, key: str, *, must_exist: bool = True) -> Path:
        p = Path(self.text(value, key)).expanduser()
        p = p if p.is_absolute() else self.base / p
        if must_exist and not p.exists():
            raise self.error(
                key, f"{p} does not exist (paths are relative to the task file)", value
            )
        return p

    def paths(self, value: Any, key: str) -> list[Path]:
        if not isinstance(value, list):
            raise self.error(key, f"must be a list of folder paths, got {shown(value)}", value)
        return [self.path(v, f"{key}[{i}]") for i, v in enumerate(value)]

    def pose(self, table: Mapping[str, Any], key: str) -> Pose:
        """``xyz`` [m] and at most one of ``rpy`` [rad], ``rpy_deg`` [deg], ``quat_xyzw``."""
        from reftraj.errors import SceneError
        from reftraj.scene import Pose

        xyz = self.vector(table.get("xyz", [0.0, 0.0, 0.0]), 3, f"{key}.xyz", " [m]")
        given = [k for k in _ROTATION_KEYS if k in table]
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


@cache
def _registered_robot(name: str, limits_profile: str | None) -> Robot:
    """A registered robot, loaded once per process (a task never changes its robot)."""
    from reftraj.robot import Robot

    return Robot.load(name, limits_profile)


def _read_robot(r: _Reader, raw: Any) -> Robot:
    from reftraj.robot import Robot

    t = r.table(raw, "robot", _ROBOT_KEYS)
    locked = _locked(r, t)
    try:
        if "urdf" in t:
            if "limits_profile" in t:
                raise r.error(
                    "robot.limits_profile",
                    "applies to a registered robot (robot.name without robot.urdf)",
                )
            cl = t.get("continuous_limits")
            dirs = t.get("package_dirs")
            robot = Robot.from_urdf(
                r.path(t["urdf"], "robot.urdf"),
                srdf=r.path(t["srdf"], "robot.srdf") if "srdf" in t else None,
                limits=r.path(t["limits"], "robot.limits") if "limits" in t else None,
                package_dirs=None if dirs is None else list(r.paths(dirs, "robot.package_dirs")),
                tcp_frame=r.text(t["tcp_frame"], "robot.tcp_frame") if "tcp_frame" in t else None,
                name=r.text(t["name"], "robot.name") if "name" in t else None,
                locked_joints=locked or None,
                continuous_limits=None
                if cl is None
                else _pair(r.vector(cl, 2, "robot.continuous_limits", " [rad]")),
                cylinders_as_capsules=r.flag(
                    t.get("cylinders_as_capsules", False), "robot.cylinders_as_capsules"
                ),
            )
        else:
            if "name" not in t:
                raise r.error(
                    "robot", "give a registered robot name (robot.name) or a URDF (robot.urdf)"
                )
            for k in (*_ROBOT_FILE_KEYS, "continuous_limits"):
                if k in t:
                    raise r.error(f"robot.{k}", "applies to a URDF robot (robot.urdf)")
            profile = t.get("limits_profile")
            if profile is not None:
                r.text(profile, "robot.limits_profile")
            robot = _registered_robot(r.text(t["name"], "robot.name"), profile)
            if locked:
                robot = _robot_step(r, "robot.locked_joints", robot.with_locked_joints, locked)
            if "tcp_frame" in t:
                tcp = r.text(t["tcp_frame"], "robot.tcp_frame")
                robot = _robot_step(r, "robot.tcp_frame", robot.with_tcp_frame, tcp)
    except TaskError:
        raise
    except ReftrajError as exc:
        key = f"robot.{exc.input}" if exc.input in _ROBOT_KEYS else "robot"
        raise r.error(key, str(exc), exc.value) from None
    if "joint_limits" in t:
        jl = r.table(t["joint_limits"], "robot.joint_limits")
        for joint, vals in jl.items():
            r.table(vals, f"robot.joint_limits.{joint}")
        robot = _robot_step(r, "robot.joint_limits", robot.with_joint_limits, jl)
    if "tool" in t:
        robot = _robot_step(r, "robot.tool", robot.with_tool, _tool(r, t["tool"]))
    return robot


def _pair(v: np.ndarray) -> tuple[float, float]:
    return float(v[0]), float(v[1])


def _locked(r: _Reader, t: Mapping[str, Any]) -> dict[str, float]:
    if "locked_joints" not in t:
        return {}
    lj = r.table(t["locked_joints"], "robot.locked_joints")
    return {j: r.real(v, f"robot.locked_joints.{j}", unit=" [rad or m]") for j, v in lj.items()}


def _tool(r: _Reader, raw: Any) -> Tool:
    from reftraj.robot import Tool

    t = r.table(raw, "robot.tool", [f.name for f in fields(Tool)])
    kw = dict(t)
    if "size" in kw:
        kw["size"] = tuple(r.vector(kw["size"], 3, "robot.tool.size", " [m]"))
    if "tcp_offset" in kw:
        kw["tcp_offset"] = tuple(r.vector(kw["tcp_offset"], 3, "robot.tool.tcp_offset", " [m]"))
    try:
        return Tool(**kw)
    except ReftrajError as exc:
        key = f"robot.tool.{exc.input}" if exc.input in t else "robot.tool"
        raise r.error(key, str(exc), exc.value) from None


def _robot_step(r: _Reader, key: str, step: Callable[[Any], Robot], arg: Any) -> Robot:
    """``step(arg)``, a RobotError turned into a TaskError naming the file and ``key``."""
    try:
        return step(arg)
    except ReftrajError as exc:
        raise r.error(key, str(exc), exc.value) from None


def _read_scene(r: _Reader, data: Mapping[str, Any], task_name: str) -> Scene:
    from reftraj.errors import SceneError
    from reftraj.scene import Scene

    entries = data.get("scene", [])
    if isinstance(entries, dict):
        entries = [entries]
    if not isinstance(entries, list):
        raise r.error("scene", f"must be an array of tables ([[scene]]), got {shown(entries)}")
    parts: list[Scene] = []
    for i, raw in enumerate(entries):
        key = f"scene[{i}]"
        t = r.table(raw, key, _SCENE_KEYS)
        if "file" not in t:
            raise r.error(key, 'needs file = "path/to/scene.toml|.yaml|.scene"')
        path = r.path(t["file"], f"{key}.file")
        pose = r.pose(t, key)
        dirs = r.paths(t.get("package_dirs", []), f"{key}.package_dirs")
        frames = {
            name: r.pose(r.table(v, f"{key}.frames.{name}", _POSE_KEYS), f"{key}.frames.{name}")
            for name, v in r.table(t.get("frames", {}), f"{key}.frames").items()
        }
        try:
            scene = Scene.from_file(path, package_dirs=dirs, frames=frames or None)
        except SceneError as exc:
            raise r.error(f"{key}.file", str(exc), exc.value) from None
        parts.append(scene.transformed(pose))
    if "obstacle" in data:
        try:
            inline = Scene.from_dict(
                {"obstacle": data["obstacle"]}, base_dir=r.base, source="inline"
            )
        except SceneError as exc:
            raise r.error("obstacle", str(exc).removeprefix("inline: "), exc.value) from None
        parts.append(inline)
    name = parts[0].name if len(parts) == 1 and "obstacle" not in data else task_name
    combined = Scene(name=name)
    for i, part in enumerate(parts):
        for o in part:
            try:
                combined.add(o)
            except SceneError as exc:
                where = "obstacle" if i == len(parts) - 1 and "obstacle" in data else f"scene[{i}]"
                raise r.error(where, str(exc), o.name) from None
    return combined


def _read_pairs(r: _Reader, raw: Any) -> list[tuple[str, str]]:
    if not isinstance(raw, list):
        raise r.error(
            "allowed_collisions", f"must be a list of [name, name] pairs, got {shown(raw)}", raw
        )
    pairs = []
    for i, p in enumerate(raw):
        if not (isinstance(p, list) and len(p) == 2 and all(isinstance(x, str) and x for x in p)):
            raise r.error(
                f"allowed_collisions[{i}]",
                f'must be a pair of names ["link", "obstacle or link"], got {shown(p)}',
                p,
            )
        pairs.append((p[0], p[1]))
    return pairs


def _solve_goal(
    r: _Reader,
    g: Mapping[str, Any],
    robot: Robot,
    scene: Scene,
    start: np.ndarray,
    margin: float,
    pairs: Sequence[tuple[str, str]],
) -> np.ndarray:
    """The joint goal [rad] of a Cartesian ``[goal]``: collision-free IK with restarts."""
    from reftraj.collision import CollisionChecker
    from reftraj.ik import IKConfig, IKSolver

    if "xyz" not in g:
        raise r.error(
            "goal",
            "give joint angles (deg = [...] or rad = [...]) or a Cartesian pose (xyz = [...] [m], "
            "with frame and a rotation rpy, rpy_deg or quat_xyzw)",
        )
    pose = r.pose(g, "goal")
    frame = r.text(g["frame"], "goal.frame") if "frame" in g else robot.tcp_frame
    if not robot.model.existFrame(frame):
        names = sorted({f.name for f in robot.model.frames})
        raise r.error(
            "goal.frame",
            f"{frame!r} is not a frame of robot {robot.name!r}; frames are {', '.join(names)}",
            frame,
        )
    ik = r.table(g.get("ik", {}), "goal.ik", _IK_KEYS)
    seed = start
    if "seed_deg" in ik or "seed_rad" in ik:
        seed = r.angles(ik, "goal.ik", robot.nq, ("seed_deg", "seed_rad"))
    restarts = r.integer(ik.get("restarts", 10), "goal.ik.restarts", 0)
    rng_seed = r.integer(ik.get("rng_seed", 0), "goal.ik.rng_seed", 0)
    try:
        checker = CollisionChecker(robot, scene, margin=margin, allowed=pairs)
        solver = IKSolver(robot, frame, IKConfig(restarts=restarts), checker=checker)
        rotation = pose.rotation if any(k in g for k in _ROTATION_KEYS) else None
        res = solver.solve(pose.position, rotation, seed, np.random.default_rng(rng_seed))
    except ReftrajError as exc:
        where = "allowed_collisions" if exc.input == "allowed" else "goal"
        if isinstance(exc, CollisionModelError):  # e.g. the base touches an obstacle
            where = "scene"
        key = f"goal.{exc.input}" if exc.input in g else where
        raise r.error(key, str(exc), exc.value) from None
    if not res.success:
        raise r.error(
            "goal",
            f"no collision-free joint goal puts frame {frame!r} at xyz = "
            f"{np.round(pose.position, 6).tolist()}: {res.message}",
            pose.position.tolist(),
        )
    return np.asarray(res.q, dtype=float)


def task_file_from_dict(
    data: Mapping[str, Any],
    *,
    base_dir: PathLike = ".",
    source: str = "task file",
    default_name: str = "task",
    text: str = "",
    path: Path | None = None,
) -> TaskFile:
    """Build a :class:`TaskFile` from a parsed task file (see the module docstring for the keys).

    Args:
        data: the parsed TOML document.
        base_dir: the folder relative paths start from (the file's folder).
        source: what messages call the input (``task file x.toml``).
        default_name: the task's name when ``name`` is not given.
        text: the file's content (recorded by runs).
        path: the file read, if any.

    Raises:
        TaskError: an unknown key, a bad value, a start or goal outside the limits or in
            collision, an unsolvable Cartesian goal; the message names the file and the key.
        ConfigError: a bad ``[training.*]`` override (named).
    """
    from reftraj.sim import PLANTS

    r = _Reader(source, Path(base_dir))
    d = r.table(dict(data), "", _TOP_KEYS)
    name = r.text(d["name"], "name") if "name" in d else default_name
    description = d.get("description", "")
    if not isinstance(description, str):
        raise r.error("description", f"must be a string, got {shown(description)}", description)
    margin = r.real(d.get("margin", 0.0), "margin", minimum=0.0, unit=" [m]")
    plant = None
    if "plant" in d:
        plant = r.text(d["plant"], "plant")
        if plant not in PLANTS:
            raise r.error(
                "plant", f"unknown plant {plant!r}; valid plants are {', '.join(PLANTS)}", plant
            )
    if "robot" not in d:
        raise r.error("robot", 'missing: give [robot] with name = "ur5" (or urdf = "...")')
    robot = _read_robot(r, d["robot"])
    scene = _read_scene(r, d, name)
    pairs = _read_pairs(r, d["allowed_collisions"]) if "allowed_collisions" in d else []
    if "start" not in d:
        raise r.error("start", "missing: give [start] with deg = [...] or rad = [...]")
    start = r.angles(
        r.table(d["start"], "start", ("deg", "rad")), "start", robot.nq, ("deg", "rad")
    )
    if "goal" not in d:
        raise r.error("goal", "missing: give [goal] with joint angles or a Cartesian pose")
    g = r.table(d["goal"], "goal", _GOAL_KEYS)
    radius = r.real(
        g.get("radius", DEFAULT_GOAL_RADIUS), "goal.radius", positive=True, unit=" [rad]"
    )
    joint_goal = "deg" in g or "rad" in g
    if joint_goal:
        cartesian = [k for k in ("frame", *_POSE_KEYS, "ik") if k in g]
        if cartesian:
            raise r.error(
                f"goal.{cartesian[0]}",
                "belongs to a Cartesian goal; give joint angles (deg/rad) or a pose, not both",
            )
        goal = r.angles(g, "goal", robot.nq, ("deg", "rad"))
    else:
        goal = _solve_goal(r, g, robot, scene, start, margin, pairs)
    region, count, region_seed = None, 0, 0
    if "region" in g:
        rt = r.table(g["region"], "goal.region", _REGION_KEYS)
        count = r.integer(rt.get("count", 10), "goal.region.count", 0)
        region_seed = r.integer(rt.get("seed", 0), "goal.region.seed", 0)
        kw = {k: v for k, v in rt.items() if k not in ("count", "seed")}
        try:
            region = GoalRegion(**kw)
        except ConfigError as exc:
            raise r.error(f"goal.region.{exc.input}", str(exc), exc.value) from None
    ep = r.table(d.get("episode", {}), "episode", _EPISODE_KEYS)
    steps = ep.get("steps", "auto")
    if steps != "auto":
        steps = r.integer(steps, "episode.steps", 1) if not isinstance(steps, str) else None
        if steps is None:
            raise r.error(
                "episode.steps",
                f'must be an integer >= 1 or "auto", got {shown(ep["steps"])}',
                ep["steps"],
            )
    factor = r.real(ep.get("factor", DEFAULT_EPISODE_FACTOR), "episode.factor", positive=True)
    overrides = r.table(d.get("training", {}), "training")
    task_kwargs: dict[str, Any] = {
        "goal_radius": radius,
        "margin": margin,
        "description": description,
    }
    task_kwargs["allowed_collisions"] = pairs
    try:
        task = Task(name, robot, scene, start, goal, **task_kwargs)
    except ReftrajError as exc:
        known = {
            "goal_radius": "goal.radius",
            "margin": "margin",
            "start": "start",
            "goal": "goal",
            "allowed_collisions": "allowed_collisions",
        }
        key = known.get(str(exc.input), "scene")
        raise r.error(key, str(exc), exc.value) from None
    tf = TaskFile(
        task,
        plant=plant,
        episode=EpisodeSettings(steps, factor),
        overrides={k: dict(v) if isinstance(v, dict) else v for k, v in overrides.items()},
        goal_region=region,
        goal_count=count,
        goal_seed=region_seed,
        source=path,
        text=text,
    )
    if tf.overrides:  # validated now, naming the file (the learners load torch: only then)
        from reftraj.learners.train_config import TrainConfig

        tf.train_config(TrainConfig())
    return tf


def load_task_file(path: PathLike) -> TaskFile:
    """Read a task file (TOML) into a :class:`TaskFile`: the task and its settings.

    Raises:
        TaskError: the file is missing or not TOML, or a key is unknown or bad (named, with the
            file).
        ConfigError: a bad ``[training.*]`` override (named, with the file).
    """
    p = Path(path)
    data = read_toml(p, what="task file", error=TaskError)
    text = p.read_text(encoding="utf-8")
    return task_file_from_dict(
        data, base_dir=p.parent, source=f"task file {p}", default_name=p.stem, text=text, path=p
    )


def load_task(path: PathLike) -> Task:
    """The :class:`~reftraj.tasks.Task` of a task file (:func:`load_task_file` without settings)."""
    return load_task_file(path).task
