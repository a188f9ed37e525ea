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
  (:mod:`reftraj.scene.formats`), in the robot's base frame; their ``package://`` meshes are
  searched in the top-level ``package_dirs`` (folders, relative to the file).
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
  reference's Ruckig time, at least the paper's 300 steps, :func:`episode_steps_for`);
  ``factor`` >= 1 (default :data:`DEFAULT_EPISODE_FACTOR`, 2). A set length shorter than the
  Ruckig time warns (:class:`~reftraj.env.episode_length.EpisodeLengthWarning`).
- ``[training.<section>]``: overrides of any field of the training settings by name:
  ``env`` (:class:`~reftraj.env.EnvConfig`), ``reward`` (:class:`~reftraj.env.RewardWeights`),
  ``curriculum`` (:class:`~reftraj.env.CurriculumConfig`), ``td3``
  (:class:`~reftraj.learners.td3_config.TD3Config`), ``train``
  (:class:`~reftraj.learners.train.TrainConfig`); see :data:`OVERRIDE_SECTIONS`.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from reftraj._io import read_toml
from reftraj.errors import ReftrajError, TaskError
from reftraj.limits import shown
from reftraj.tasks.goals import GoalRegion, GoalSet, sample_goals
from reftraj.tasks.task import Task
from reftraj.tasks.taskfile_episode import EPISODE_KEYS, EpisodeSettings
from reftraj.tasks.taskfile_goal import read_goal
from reftraj.tasks.taskfile_overrides import OVERRIDE_SECTIONS, apply_overrides
from reftraj.tasks.taskfile_reader import TaskFileReader
from reftraj.tasks.taskfile_robot import read_robot
from reftraj.tasks.taskfile_scene import read_pairs, read_scene
from reftraj.tasks.taskfile_template import TEMPLATE, write_template

if TYPE_CHECKING:
    from reftraj.learners.train import TrainConfig

__all__ = [
    "OVERRIDE_SECTIONS",
    "TEMPLATE",
    "EpisodeSettings",
    "TaskFile",
    "apply_overrides",
    "load_task",
    "load_task_file",
    "task_file_from_dict",
    "write_template",
]

PathLike = str | Path


def __getattr__(name: str) -> Any:
    """``DEFAULT_EPISODE_FACTOR``, ``episode_steps_for``: :mod:`reftraj.env.episode_length`'s.

    Imported on first use: :mod:`reftraj.env` imports :mod:`reftraj.tasks`.
    """
    if name in ("DEFAULT_EPISODE_FACTOR", "episode_steps_for"):
        from reftraj.env import episode_length

        return getattr(episode_length, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


#: The top-level keys of a task file.
TOP_KEYS = (
    "name",
    "description",
    "margin",
    "plant",
    "robot",
    "scene",
    "obstacle",
    "allowed_collisions",
    "package_dirs",
    "start",
    "goal",
    "episode",
    "training",
)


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

        steps = EnvConfig().max_steps
        return cls(task, episode=EpisodeSettings("auto" if steps is None else steps))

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

    r = TaskFileReader(source, Path(base_dir))
    d = r.table(dict(data), "", TOP_KEYS)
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
    robot = read_robot(r, d["robot"])
    scene = read_scene(r, d, name)
    pairs = read_pairs(r, d["allowed_collisions"]) if "allowed_collisions" in d else []
    if "start" not in d:
        raise r.error("start", "missing: give [start] with deg = [...] or rad = [...]")
    start = r.angles(
        r.table(d["start"], "start", ("deg", "rad")), "start", robot.nq, ("deg", "rad")
    )
    if "goal" not in d:
        raise r.error("goal", "missing: give [goal] with joint angles or a Cartesian pose")
    goal = read_goal(r, d["goal"], robot, scene, start, margin, pairs)
    episode = _read_episode(r, d.get("episode", {}))
    overrides = r.table(d.get("training", {}), "training")
    try:
        task = Task(
            name,
            robot,
            scene,
            start,
            goal.q,
            goal_radius=goal.radius,
            margin=margin,
            description=description,
            allowed_collisions=pairs,
        )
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
        episode=episode,
        overrides={k: dict(v) if isinstance(v, dict) else v for k, v in overrides.items()},
        goal_region=goal.region,
        goal_count=goal.count,
        goal_seed=goal.seed,
        source=path,
        text=text,
    )
    if tf.overrides:  # validated now, naming the file (the learners load torch: only then)
        from reftraj.learners.train_config import TrainConfig

        tf.train_config(TrainConfig())
    return tf


def _read_episode(r: TaskFileReader, raw: Any) -> EpisodeSettings:
    """``[episode]``: ``steps`` (an integer >= 1 or ``"auto"``) and ``factor``."""
    ep = r.table(raw, "episode", EPISODE_KEYS)
    steps = ep.get("steps", "auto")
    if steps != "auto":
        steps = r.integer(steps, "episode.steps", 1) if not isinstance(steps, str) else None
        if steps is None:
            raise r.error(
                "episode.steps",
                f'must be an integer >= 1 or "auto", got {shown(ep["steps"])}',
                ep["steps"],
            )
    if "factor" not in ep:
        return EpisodeSettings(steps)
    return EpisodeSettings(steps, r.real(ep["factor"], "episode.factor", minimum=1.0))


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
