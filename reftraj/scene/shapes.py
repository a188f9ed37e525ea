"""Obstacle shapes, the rigid :class:`Pose` that places them and named obstacles.

Obstacle shapes (Box, Sphere, Cylinder, Capsule, Mesh), the rigid :class:`Pose` that places
them and the :class:`Obstacle` that names a placed shape. Metres and radians.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TypeAlias

import coal
import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from reftraj.errors import SceneError
from reftraj.limits import shown
from reftraj.scene.values import ZERO3, FloatArray, check_name, numbers, positive_length

# ----------------------------------------------------------------------------------- shapes


@dataclass(frozen=True)
class Box:
    """Box centred on its frame's origin, edges along the frame's axes.

    Attributes:
        size: full edge lengths (x, y, z) [m], each > 0.
    """

    size: tuple[float, float, float]

    def __post_init__(self) -> None:
        object.__setattr__(self, "size", numbers(self.size, 3, "box size", positive=True))

    def to_coal(self) -> coal.CollisionGeometry:
        """Coal box (``halfSide`` = size / 2)."""
        return coal.Box(*self.size)


@dataclass(frozen=True)
class Sphere:
    """Sphere centred on its frame's origin.

    Attributes:
        radius: radius [m], > 0.
    """

    radius: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius", positive_length(self.radius, "sphere radius"))

    def to_coal(self) -> coal.CollisionGeometry:
        """Coal sphere."""
        return coal.Sphere(self.radius)


@dataclass(frozen=True)
class _RadiusLength:
    """Shared fields and checks of Cylinder and Capsule."""

    radius: float
    length: float

    def __post_init__(self) -> None:
        kind = type(self).__name__.lower()
        object.__setattr__(self, "radius", positive_length(self.radius, f"{kind} radius"))
        object.__setattr__(self, "length", positive_length(self.length, f"{kind} length"))


@dataclass(frozen=True)
class Cylinder(_RadiusLength):
    """Cylinder with its axis along local z, centred on its frame's origin.

    Attributes:
        radius: radius [m], > 0.
        length: full length along z [m], > 0.
    """

    def to_coal(self) -> coal.CollisionGeometry:
        """Coal cylinder (``halfLength`` = length / 2)."""
        return coal.Cylinder(self.radius, self.length)


@dataclass(frozen=True)
class Capsule(_RadiusLength):
    """Capsule: a segment along local z, centred on its frame's origin, swept by a sphere.

    Attributes:
        radius: radius [m], > 0.
        length: segment length [m], > 0; the caps add ``radius`` at each end (total extent
            along z: ``length + 2 * radius``).
    """

    def to_coal(self) -> coal.CollisionGeometry:
        """Coal capsule (``halfLength`` = length / 2)."""
        return coal.Capsule(self.radius, self.length)


@dataclass(frozen=True)
class Mesh:
    """Triangle mesh, used by the collision checker through its convex hull.

    Either a file (STL, OBJ, DAE, ...: what assimp reads) or triangles given inline
    (``vertices`` and ``triangles``, as a MoveIt ``shape_msgs/Mesh`` or a ``.scene`` file
    carries them). :meth:`to_coal` returns the convex hull (``buildConvexHull``): queries on a
    convex shape are much faster than on a triangle soup, at the price of filling concavities;
    split a concave object into convex meshes.

    Attributes:
        path: mesh file, which must exist; stored resolved to an absolute path. None for an
            inline mesh.
        scale: scale factors (x, y, z) applied to the vertices, each > 0.
        vertices: inline vertex positions [m] (before ``scale``), ``((x, y, z), ...)``; None
            for a file mesh.
        triangles: inline triangles, ``((i, j, k), ...)`` indices into ``vertices``; None for a
            file mesh.
    """

    path: str | None = None
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    vertices: tuple[tuple[float, float, float], ...] | None = field(default=None, repr=False)
    triangles: tuple[tuple[int, int, int], ...] | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "scale", numbers(self.scale, 3, "mesh scale", positive=True))
        inline = self.vertices is not None or self.triangles is not None
        if inline and self.path is not None:
            msg = "mesh: give either path or vertices and triangles, not both"
            raise SceneError(msg, input="path", value=self.path)
        if inline:
            vertices, triangles = _check_triangles(self.vertices, self.triangles)
            object.__setattr__(self, "vertices", vertices)
            object.__setattr__(self, "triangles", triangles)
            return
        if self.path is None:
            msg = "mesh needs a path, or vertices and triangles"
            raise SceneError(msg, input="path", value=None)
        if not isinstance(self.path, (str, os.PathLike)) or not Path(self.path).is_file():
            msg = f"mesh path: file {str(self.path)!r} does not exist"
            raise SceneError(msg, input="path", value=self.path)
        object.__setattr__(self, "path", str(Path(self.path).resolve()))

    @classmethod
    def from_triangles(
        cls, vertices: ArrayLike, triangles: ArrayLike, scale: ArrayLike = (1.0, 1.0, 1.0)
    ) -> Mesh:
        """An inline mesh from ``vertices`` [m], shape (V, 3), and ``triangles``, shape (T, 3)."""
        return cls(
            scale=tuple(np.asarray(scale).tolist()),
            vertices=np.asarray(vertices).tolist(),
            triangles=np.asarray(triangles).tolist(),
        )

    def bvh(self) -> coal.BVHModelBase:
        """The triangles as a coal ``BVHModel`` with ``scale`` applied (loaded every call)."""
        if self.path is None:
            assert self.vertices is not None and self.triangles is not None
            model = coal.BVHModelOBBRSS()
            model.beginModel(len(self.triangles), len(self.vertices))
            model.addVertices(np.array(self.vertices) * np.array(self.scale))
            model.addTriangles(np.array(self.triangles, dtype=np.int64))
            model.endModel()
            return model
        try:
            return coal.MeshLoader().load(self.path, np.array(self.scale))
        except Exception as exc:  # coal raises ValueError/RuntimeError with C++ context
            raise SceneError(f"mesh file {self.path!r} cannot be loaded: {exc}") from exc

    def triangle_arrays(self) -> tuple[FloatArray, NDArray[np.int64]]:
        """Scaled vertices [m], shape (V, 3), and triangles, shape (T, 3), of the full mesh."""
        model = self.bvh()
        vertices = np.array(model.vertices(), dtype=np.float64).reshape(-1, 3)
        tris = [model.tri_indices(k) for k in range(model.num_tris)]
        faces = np.array([[t[0], t[1], t[2]] for t in tris], dtype=np.int64).reshape(-1, 3)
        return vertices, faces

    def to_coal(self) -> coal.CollisionGeometry:
        """The mesh's convex hull, a ``coal.Convex`` (the file is loaded every call)."""
        where = f"mesh file {self.path!r}" if self.path is not None else "inline mesh"
        bvh = self.bvh()
        points = np.array(bvh.vertices(), dtype=np.float64).reshape(-1, 3)
        if len(points) < 4 or _flat(points):
            # qhull would crash the process on a flat or degenerate point set
            msg = f"{where} cannot be loaded: its {len(points)} vertices do not span a 3-D volume"
            raise SceneError(f"{msg} (flat or degenerate); a convex hull needs one")
        try:
            bvh.buildConvexHull(True, "Qt")
        except Exception as exc:  # coal raises ValueError/RuntimeError with C++ context
            raise SceneError(f"{where} cannot be loaded: {exc}") from exc
        return bvh.convex


def _flat(points: FloatArray) -> bool:
    """Whether ``points``, shape (N, 3), lie in a plane or on a line (no 3-D volume)."""
    spread = np.linalg.svd(points - points.mean(axis=0), compute_uv=False)
    return bool(spread[2] <= 1e-9 * max(float(spread[0]), 1e-300))


def _check_triangles(
    vertices: object, triangles: object
) -> tuple[tuple[tuple[float, float, float], ...], tuple[tuple[int, int, int], ...]]:
    """Inline mesh data as tuples; SceneError naming the entry that is wrong."""
    if not isinstance(vertices, (list, tuple)) or len(vertices) < 4:
        msg = f"mesh vertices must be a list of at least 4 [x, y, z], got {shown(vertices)}"
        raise SceneError(msg, input="vertices", value=vertices)
    if not isinstance(triangles, (list, tuple)) or not triangles:
        msg = f"mesh triangles must be a non-empty list of [i, j, k], got {shown(triangles)}"
        raise SceneError(msg, input="triangles", value=triangles)
    verts = tuple(numbers(v, 3, f"mesh vertices[{k}]") for k, v in enumerate(vertices))
    n = len(verts)
    tris = []
    for k, tri in enumerate(triangles):
        ok = isinstance(tri, (list, tuple)) and len(tri) == 3
        if not ok or not all(isinstance(i, int) and not isinstance(i, bool) for i in tri):
            msg = f"mesh triangles[{k}] must be 3 vertex indices (integers), got {shown(tri)}"
            raise SceneError(msg, input=f"triangles[{k}]", value=tri)
        if not all(0 <= i < n for i in tri):
            msg = f"mesh triangles[{k}] = {list(tri)} indexes past the {n} vertices"
            raise SceneError(msg, input=f"triangles[{k}]", value=tri)
        tris.append((int(tri[0]), int(tri[1]), int(tri[2])))
    return verts, tuple(tris)  # type: ignore[return-value]


Shape: TypeAlias = Box | Sphere | Cylinder | Capsule | Mesh
SHAPE_TYPES = {"box": Box, "sphere": Sphere, "cylinder": Cylinder, "capsule": Capsule, "mesh": Mesh}
SHAPE_KEYS = {"box": ("size",), "sphere": ("radius",), "cylinder": ("radius", "length")}
SHAPE_KEYS.update(capsule=("radius", "length"), mesh=("path", "scale"))

# ------------------------------------------------------------------------------------- pose


@dataclass(frozen=True, eq=False)
class Pose:
    """Rigid placement of a frame in the world; immutable (the arrays are read-only).

    Poses compare equal when positions and rotations agree to ``np.allclose`` defaults
    (rtol 1e-5, atol 1e-8); compare the arrays directly for a tighter test.

    Attributes:
        position: translation [m], shape (3,).
        rotation: rotation matrix, shape (3, 3): orthonormal with det +1 to within 1e-6, and
            re-orthonormalised (SVD) if off by more than 1e-12.
    """

    position: FloatArray = field(default_factory=lambda: np.zeros(3))
    rotation: FloatArray = field(default_factory=lambda: np.eye(3))

    def __post_init__(self) -> None:
        p = np.array(numbers(self.position, 3, "position"))
        try:
            r = np.array(self.rotation, dtype=np.float64)
        except (TypeError, ValueError):
            r = np.full(1, np.nan)
        if r.shape != (3, 3) or not np.all(np.isfinite(r)):
            msg = f"rotation must be a finite 3x3 matrix, got {self.rotation!r}"
            raise SceneError(msg, input="rotation", value=self.rotation)
        err = float(np.abs(r.T @ r - np.eye(3)).max())
        if err > 1e-6 or np.linalg.det(r) <= 0.0:
            msg = f"rotation must be orthonormal with det +1 (within 1e-6), got {r.tolist()}"
            raise SceneError(msg, input="rotation", value=r)
        if err > 1e-12:  # project onto the nearest rotation
            u, _, vt = np.linalg.svd(r)
            r = u @ vt
        p.flags.writeable = r.flags.writeable = False
        object.__setattr__(self, "position", p)
        object.__setattr__(self, "rotation", r)

    @classmethod
    def identity(cls) -> Pose:
        """The identity pose (origin, no rotation)."""
        return cls()

    @classmethod
    def from_xyz_rpy(cls, xyz: ArrayLike, rpy: ArrayLike = ZERO3) -> Pose:
        """Pose from a position [m] and roll, pitch, yaw [rad] (URDF: R = Rz(y) Ry(p) Rx(r))."""
        angles = np.array(numbers(rpy, 3, "rpy"))
        return cls(xyz, pin.rpy.rpyToMatrix(angles))  # type: ignore[arg-type]

    @classmethod
    def from_xyz_quat(cls, xyz: ArrayLike, quat_xyzw: ArrayLike) -> Pose:
        """Pose from a position [m] and a quaternion (x, y, z, w), normalised here."""
        q = np.array(numbers(quat_xyzw, 4, "quat_xyzw"))
        norm = float(np.linalg.norm(q))
        if norm < 1e-9:
            msg = f"quat_xyzw must be a non-zero quaternion [x, y, z, w], got {q.tolist()}"
            raise SceneError(msg, input="quat_xyzw", value=q.tolist())
        x, y, z, w = q / norm
        return cls(xyz, pin.Quaternion(w, x, y, z).toRotationMatrix())  # type: ignore[arg-type]

    def to_se3(self) -> pin.SE3:
        """The same placement as a ``pinocchio.SE3``."""
        return pin.SE3(self.rotation.copy(), self.position.copy())

    def rpy(self) -> FloatArray:
        """Roll, pitch, yaw [rad], shape (3,), URDF convention."""
        return np.asarray(pin.rpy.matrixToRpy(self.rotation), dtype=np.float64)

    def quat_xyzw(self) -> FloatArray:
        """Unit quaternion (x, y, z, w), shape (4,), with w >= 0."""
        q = np.array(pin.Quaternion(self.rotation).coeffs(), dtype=np.float64)
        return -q if q[3] < 0.0 else q

    def translated(self, offset: ArrayLike) -> Pose:
        """This pose moved by ``offset`` [m], shape (3,), in the world frame."""
        shift = np.array(numbers(offset, 3, "offset"))
        return Pose(self.position + shift, self.rotation)

    def __mul__(self, other: Pose) -> Pose:
        """Composition ``self * other``: ``other`` given in this pose's frame, as in SE3."""
        if not isinstance(other, Pose):
            return NotImplemented
        r = self.rotation
        return Pose(r @ other.position + self.position, r @ other.rotation)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Pose):
            return NotImplemented
        same = np.allclose(self.position, other.position)
        return bool(same and np.allclose(self.rotation, other.rotation))

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return f"Pose(position={self.position.tolist()}, rpy={self.rpy().tolist()})"


@dataclass(frozen=True)
class Obstacle:
    """A named, static obstacle: a shape placed in the world.

    Attributes:
        name: unique name within its scene; not empty or blank.
        shape: the geometry, in its own frame.
        pose: placement of the shape's frame in the world (default identity).
    """

    name: str
    shape: Shape
    pose: Pose = field(default_factory=Pose)

    def __post_init__(self) -> None:
        check_name(self.name, "obstacle name")
        if not isinstance(self.shape, (Box, Sphere, Cylinder, Capsule, Mesh)):
            msg = f"obstacle {self.name!r}: shape must be a Box, Sphere, Cylinder, Capsule or Mesh"
            raise SceneError(f"{msg}, got {self.shape!r}", input="shape", value=self.shape)
        if not isinstance(self.pose, Pose):
            msg = f"obstacle {self.name!r}: pose must be a Pose, got {self.pose!r}"
            raise SceneError(msg, input="pose", value=self.pose)
