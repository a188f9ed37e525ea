"""The :class:`Scene`: an ordered set of uniquely named obstacles."""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping
from typing import Any

from numpy.typing import ArrayLike

from reftraj.errors import SceneError, UnknownNameError
from reftraj.scene import formats
from reftraj.scene.shapes import Box, Capsule, Cylinder, Obstacle, Pose, Sphere
from reftraj.scene.values import ZERO3, PathLike, check_name

# ------------------------------------------------------------------------------------ scene


class Scene:
    """An ordered collection of uniquely named obstacles; iterates in insertion order.

    Args:
        obstacles: initial obstacles, added in order.
        name: the scene's name (attribute ``name``).
    """

    def __init__(self, obstacles: Iterable[Obstacle] = (), name: str = "scene") -> None:
        self.name: str = check_name(name, "scene name")
        self._obstacles: dict[str, Obstacle] = {}
        self._revision = 0
        for obstacle in obstacles:
            self.add(obstacle)

    @property
    def revision(self) -> int:
        """Counter incremented by every add and remove (lets users detect a changed scene)."""
        return self._revision

    @property
    def names(self) -> tuple[str, ...]:
        """Obstacle names in insertion order."""
        return tuple(self._obstacles)

    def add(self, obstacle: Obstacle) -> Obstacle:
        """Add and return ``obstacle``; SceneError if its name is already taken."""
        if not isinstance(obstacle, Obstacle):
            raise SceneError(f"expected an Obstacle, got {obstacle!r}", input="obstacle")
        if obstacle.name in self._obstacles:
            msg = f"scene {self.name!r} already has an obstacle named {obstacle.name!r}"
            raise SceneError(msg, input="name", value=obstacle.name)
        self._obstacles[obstacle.name] = obstacle
        self._revision += 1
        return obstacle

    def add_box(
        self, name: str, size: ArrayLike, position: ArrayLike, rpy: ArrayLike = ZERO3
    ) -> Obstacle:
        """Add a box of full edge lengths ``size`` [m] at ``position`` [m], turned ``rpy`` [rad]."""
        box = Box(size)  # type: ignore[arg-type]
        return self.add(Obstacle(name, box, Pose.from_xyz_rpy(position, rpy)))

    def add_sphere(self, name: str, radius: float, position: ArrayLike) -> Obstacle:
        """Add a sphere of ``radius`` [m] centred at ``position`` [m]."""
        return self.add(Obstacle(name, Sphere(radius), Pose.from_xyz_rpy(position)))

    def add_cylinder(
        self, name: str, radius: float, length: float, position: ArrayLike, rpy: ArrayLike = ZERO3
    ) -> Obstacle:
        """Add a cylinder (axis = local z) of ``radius`` and full ``length`` [m]."""
        return self.add(Obstacle(name, Cylinder(radius, length), Pose.from_xyz_rpy(position, rpy)))

    def add_capsule(
        self, name: str, radius: float, length: float, position: ArrayLike, rpy: ArrayLike = ZERO3
    ) -> Obstacle:
        """Add a capsule: segment of ``length`` [m] along local z plus caps of ``radius`` [m]."""
        return self.add(Obstacle(name, Capsule(radius, length), Pose.from_xyz_rpy(position, rpy)))

    def remove(self, name: str) -> Obstacle:
        """Remove and return the obstacle ``name``; UnknownNameError if there is none."""
        obstacle = self[name]
        del self._obstacles[name]
        self._revision += 1
        return obstacle

    def __getitem__(self, name: str) -> Obstacle:
        try:
            return self._obstacles[name]
        except KeyError:
            raise UnknownNameError("obstacle", name, self.names) from None

    def __contains__(self, name: object) -> bool:
        return name in self._obstacles

    def __iter__(self) -> Iterator[Obstacle]:
        return iter(tuple(self._obstacles.values()))

    def __len__(self) -> int:
        return len(self._obstacles)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Scene):
            return NotImplemented
        return self.name == other.name and list(self) == list(other)

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return f"Scene({self.name!r}, obstacles={list(self.names)})"

    def copy(self) -> Scene:
        """An independent copy (obstacles are immutable, so they are shared)."""
        return Scene(self, name=self.name)

    def translated(self, offset: ArrayLike) -> Scene:
        """A new scene with every obstacle moved by ``offset`` [m], shape (3,)."""
        moved = (Obstacle(o.name, o.shape, o.pose.translated(offset)) for o in self)
        return Scene(moved, name=self.name)

    @classmethod
    def from_file(cls, path: PathLike) -> Scene:
        """Read a scene file: ``.toml`` (own format) or ``.yaml``/``.yml`` (MoveIt).

        The formats are described in :mod:`reftraj.scene.formats`.
        """
        return formats.read_scene_file(cls, path)

    @classmethod
    def from_dict(
        cls, data: Mapping[str, Any], *, base_dir: PathLike | None = None, source: str = "scene"
    ) -> Scene:
        """Build a scene from the parsed own format (see :mod:`reftraj.scene.formats`).

        Args:
            data: the parsed TOML table.
            base_dir: folder relative mesh paths start from (default: the working directory).
            source: what error messages call the input (e.g. ``scene file x.toml``).
        """
        return formats.scene_from_dict(cls, data, base_dir=base_dir, source=source)

    def to_dict(self, *, base_dir: PathLike | None = None) -> dict[str, Any]:
        """The own format as plain data; mesh paths are written relative to ``base_dir``."""
        return formats.scene_to_dict(self, base_dir=base_dir)

    def to_file(self, path: PathLike) -> None:
        """Write the own TOML format atomically: on any failure an existing file is untouched."""
        formats.write_scene_file(self, path)

    @classmethod
    def from_moveit_yaml(cls, path: PathLike) -> Scene:
        """Read a MoveIt ``PlanningScene`` (or ``collision_objects``) YAML file.

        Numbers and booleans are read as YAML 1.2 (MoveIt's yaml-cpp) reads them: ``1e-1`` is
        0.1, ``yes``/``no`` are strings; a key given twice in a mapping is an error.
        """
        return formats.read_moveit_yaml(cls, path)

    @classmethod
    def from_moveit_dict(
        cls, data: Mapping[str, Any], *, source: str = "MoveIt scene", name: str | None = None
    ) -> Scene:
        """Build a scene from a parsed MoveIt ``PlanningScene`` or ``{collision_objects: [...]}``.

        Each collision object has an ``id``, an optional object ``pose`` and ``primitives``
        (``type`` box | sphere | cylinder, or SolidPrimitive's 1 | 2 | 3; ``dimensions`` BOX
        ``[x, y, z]``, SPHERE ``[radius]``, CYLINDER ``[height, radius]``) placed by
        ``primitive_poses`` relative to the object pose. One primitive gives the obstacle
        ``{id}``, several give ``{id}/0``, ``{id}/1``, ... ``operation`` ADD (0, default) adds;
        REMOVE (1) removes what an earlier entry with that id added, else is ignored.
        ``header.frame_id`` is not resolved: poses are taken in the scene's world frame.
        Cones, prisms, meshes, planes and APPEND/MOVE raise SceneError (unsupported).

        Args:
            data: the parsed YAML.
            source: what error messages call the input.
            name: the scene's name if ``data`` has none (default ``"scene"``).
        """
        return formats.scene_from_moveit_dict(cls, data, source=source, name=name)
