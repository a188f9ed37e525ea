"""The :class:`Scene`: an ordered set of uniquely named obstacles."""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path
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

    def transformed(self, pose: Pose) -> Scene:
        """A new scene with every obstacle placed by ``pose * obstacle.pose``.

        ``pose`` is where this scene's frame lies in the new frame (rotation and translation):
        e.g. a scene file written in a table's frame, placed on the table.
        """
        if not isinstance(pose, Pose):
            msg = f"pose must be a reftraj.scene.Pose, got {pose!r}"
            raise SceneError(msg, input="pose", value=pose)
        moved = (Obstacle(o.name, o.shape, pose * o.pose) for o in self)
        return Scene(moved, name=self.name)

    # ------------------------------------------------------------------------------- files

    @classmethod
    def from_file(
        cls,
        path: PathLike,
        *,
        package_dirs: Sequence[PathLike] = (),
        frames: Mapping[str, Pose] | None = None,
    ) -> Scene:
        """Read a scene file, the format chosen by the suffix.

        ``.toml`` is the own format, ``.yaml``/``.yml`` MoveIt's PlanningScene YAML, ``.scene``
        the text format of MoveIt's RViz plugin; all are described in
        :mod:`reftraj.scene.formats`.

        Args:
            path: the scene file.
            package_dirs: folders that hold ROS packages, searched in order for the package of
                a ``package://pkg/x.stl`` mesh (the folder ``pkg`` inside each).
            frames: MoveIt YAML only: frame name -> :class:`Pose` of that frame in the scene
                frame, for ``header.frame_id``. ``""`` and ``"world"`` are the scene frame
                (identity) unless given here; other frames come from here or from the file's
                ``fixed_frame_transforms`` (``frames`` wins); an unknown frame is a SceneError.

        Raises:
            SceneError: naming the file, the object and the field that is wrong.
        """
        return formats.read_scene_file(cls, path, package_dirs=package_dirs, frames=frames)

    def to_file(self, path: PathLike) -> None:
        """Write the scene in the format of the suffix (``.toml``, ``.yaml``/``.yml``, ``.scene``).

        Written atomically: on any failure an existing file is untouched. MoveIt YAML is
        written with the defaults of :meth:`to_moveit_yaml`.
        """
        formats.write_scene_file(self, path)

    @classmethod
    def from_dict(
        cls,
        data: Mapping[str, Any],
        *,
        base_dir: PathLike | None = None,
        source: str = "scene",
        package_dirs: Sequence[PathLike] = (),
    ) -> Scene:
        """Build a scene from the parsed own format (see :mod:`reftraj.scene.formats.own`).

        Args:
            data: the parsed TOML table.
            base_dir: folder relative mesh paths start from (default: the working directory).
            source: what error messages call the input (e.g. ``scene file x.toml``).
            package_dirs: where ``package://`` mesh paths are searched (see :meth:`from_file`).
        """
        return formats.scene_from_dict(
            cls, data, base_dir=base_dir, source=source, package_dirs=package_dirs
        )

    def to_dict(self, *, base_dir: PathLike | None = None) -> dict[str, Any]:
        """The own format as plain data; mesh paths are written relative to ``base_dir``."""
        return formats.scene_to_dict(self, base_dir=base_dir)

    @classmethod
    def from_moveit_yaml(
        cls,
        path: PathLike,
        *,
        package_dirs: Sequence[PathLike] = (),
        frames: Mapping[str, Pose] | None = None,
    ) -> Scene:
        """Read a MoveIt ``PlanningScene`` (or ``collision_objects``) YAML file.

        Numbers and booleans are read as YAML 1.2 (MoveIt's yaml-cpp) reads them: ``1e-1`` is
        0.1, ``yes``/``no`` are strings; a key given twice in a mapping is an error. The format,
        both pose styles and ``frames`` are described in :mod:`reftraj.scene.formats.moveit`.
        """
        return formats.read_moveit_yaml(cls, path, package_dirs=package_dirs, frames=frames)

    @classmethod
    def from_moveit_dict(
        cls,
        data: Mapping[str, Any],
        *,
        source: str = "MoveIt scene",
        name: str | None = None,
        base_dir: PathLike | None = None,
        package_dirs: Sequence[PathLike] = (),
        frames: Mapping[str, Pose] | None = None,
    ) -> Scene:
        """Build a scene from a parsed MoveIt ``PlanningScene`` or ``{collision_objects: [...]}``.

        Each collision object has an ``id``, an optional ``header.frame_id`` (resolved through
        ``frames``), an optional object ``pose`` and ``primitives`` (``type`` box | sphere |
        cylinder, or SolidPrimitive's 1 | 2 | 3; ``dimensions`` BOX ``[x, y, z]``, SPHERE
        ``[radius]``, CYLINDER ``[height, radius]``) and ``meshes`` placed by
        ``primitive_poses`` / ``mesh_poses`` relative to the object pose; poses as ``{x: ..}``
        maps or ``[x, y, z]`` lists. One shape gives the obstacle ``{id}``, several give
        ``{id}/0``, ``{id}/1``, ... ``operation`` ADD (0, default) adds; REMOVE (1) removes what
        an earlier entry with that id added, else is ignored. Cones, prisms, planes and
        APPEND/MOVE raise SceneError (unsupported). Details: :mod:`reftraj.scene.formats.moveit`.

        Args:
            data: the parsed YAML.
            source: what error messages call the input.
            name: the scene's name if ``data`` has none (default ``"scene"``).
            base_dir: folder relative mesh resources start from (default: working directory).
            package_dirs: where ``package://`` meshes are searched (see :meth:`from_file`).
            frames: frame name -> Pose in the scene frame (see :meth:`from_file`).
        """
        return formats.scene_from_moveit_dict(
            cls,
            data,
            source=source,
            name=name,
            base_dir=base_dir,
            package_dirs=package_dirs,
            frames=frames,
        )

    def to_moveit_dict(
        self,
        *,
        style: formats.PoseStyle = "map",
        frame_id: str = "world",
        base_dir: PathLike | None = None,
        inline_meshes: bool = False,
    ) -> dict[str, Any]:
        """This scene as a ``moveit_msgs/PlanningScene`` dict; see :meth:`to_moveit_yaml`."""
        return formats.scene_to_moveit_dict(
            self, style=style, frame_id=frame_id, base_dir=base_dir, inline_meshes=inline_meshes
        )

    def to_moveit_yaml(
        self,
        path: PathLike,
        *,
        style: formats.PoseStyle = "map",
        frame_id: str = "world",
        inline_meshes: bool = False,
    ) -> None:
        """Write a MoveIt ``PlanningScene`` YAML file, atomically.

        One collision object per obstacle in ``frame_id``, its shapes placed by
        ``primitive_poses`` / ``mesh_poses`` (no object ``pose``, which robowflex and MoveIt
        before 1.1 do not read).
        A capsule (MoveIt has no such primitive) is one object of three primitives, its
        cylinder and a sphere at each end, and reads back as those three shapes
        ``{name}/0..2``.

        Args:
            path: the file (``.yaml`` or ``.yml``).
            style: ``"map"`` poses ``{position: {x: .., y: .., z: ..}, ...}`` (MoveIt's message
                YAML) or ``"list"`` poses ``{position: [x, y, z], orientation: [x, y, z, w]}``
                (robowflex / MotionBenchMaker).
            frame_id: the ``header.frame_id`` written for every object.
            inline_meshes: write mesh files' (scaled) triangles as ``shape_msgs/Mesh``
                vertices and triangles, which MoveIt reads, instead of a ``resource`` path
                relative to the YAML file (a reftraj extension).
        """
        p = Path(path)
        if p.suffix.lower() not in (".yaml", ".yml"):
            msg = f"scene file {p}: MoveIt YAML needs the suffix .yaml or .yml, got {p.suffix!r}"
            raise SceneError(msg, input=str(p), value=p.suffix)
        formats.write_scene_file(
            self, p, style=style, frame_id=frame_id, inline_meshes=inline_meshes
        )

    @classmethod
    def from_rviz_scene(cls, path: PathLike) -> Scene:
        """Read a ``.scene`` file of MoveIt's RViz plugin; see :mod:`reftraj.scene.formats.rviz`."""
        return formats.read_rviz_scene(cls, path)

    def to_rviz_scene(self, path: PathLike) -> None:
        """Write the ``.scene`` text format (MoveIt >= 1.1, with object poses), atomically."""
        p = Path(path)
        if p.suffix.lower() != ".scene":
            msg = f"scene file {p}: the RViz format needs the suffix .scene, got {p.suffix!r}"
            raise SceneError(msg, input=str(p), value=p.suffix)
        formats.write_scene_file(self, p)
