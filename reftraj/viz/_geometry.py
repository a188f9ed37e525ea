"""Triangle meshes of the robot's and the scene's shapes, for the viewers (internal).

Both viewers (the HTML replay and the offscreen renderer) draw the same triangles: this module
turns coal shapes (the primitives of a URDF or a scene, mesh BVHs, convex hulls) into
:class:`TriMesh` objects in their local frame, lists the robot's parts with the joint that
carries each, and computes the parts' world placements along a motion with Pinocchio. Numpy,
coal and Pinocchio only: no plotting or browser code here.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

import coal
import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from reftraj.errors import ConfigError

if TYPE_CHECKING:
    from reftraj.robot import Robot
    from reftraj.scene import Scene

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
Which = Literal["visual", "collision", "auto"]

#: ``geometry="auto"`` draws the visual shapes up to this many triangles, else the collision ones.
AUTO_MAX_TRIANGLES = 20_000
#: Segments around a cylinder, capsule or sphere (a smooth look at a few hundred triangles).
SEGMENTS = 24
#: Colour of obstacles [r, g, b] in [0, 1]: light wood.
OBSTACLE_RGB = (0.80, 0.68, 0.50)
#: Colour of the ground (an obstacle whose top is at or below the robot base and wider than 1 m).
GROUND_RGB = (0.55, 0.57, 0.60)


@dataclass(frozen=True)
class TriMesh:
    """A triangle mesh.

    Attributes:
        vertices: vertex positions [m], shape (V, 3).
        faces: vertex indices of each triangle, shape (F, 3).
        outward: the mesh is closed and every triangle is counter-clockwise seen from outside
            (the primitives made here), so that the renderer may skip the triangles facing
            away; False for loaded meshes, whose winding is not trusted.
    """

    vertices: FloatArray
    faces: IntArray
    outward: bool = False

    def transformed(self, matrix: ArrayLike) -> TriMesh:
        """This mesh moved by a homogeneous transform, shape (4, 4)."""
        m = np.asarray(matrix, dtype=np.float64)
        return TriMesh(self.vertices @ m[:3, :3].T + m[:3, 3], self.faces, self.outward)

    @staticmethod
    def concat(meshes: Sequence[TriMesh]) -> TriMesh:
        """One mesh holding all of ``meshes``' triangles."""
        if not meshes:
            return TriMesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64))
        offsets = np.cumsum([0] + [len(m.vertices) for m in meshes[:-1]])
        return TriMesh(
            np.concatenate([m.vertices for m in meshes]),
            np.concatenate([m.faces + o for m, o in zip(meshes, offsets, strict=True)]),
            all(m.outward for m in meshes),
        )


def box_mesh(size: ArrayLike) -> TriMesh:
    """Box of full edge lengths ``size`` [m] (3,), centred; 4 vertices per face (flat faces)."""
    h = 0.5 * np.asarray(size, dtype=np.float64)
    verts: list[FloatArray] = []
    faces: list[list[int]] = []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            u, v = (axis + 1) % 3, (axis + 2) % 3
            quad = []
            for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                p = np.zeros(3)
                p[axis], p[u], p[v] = sign * h[axis], a * h[u], b * h[v]
                quad.append(p)
            base = len(verts)
            verts += quad
            tri = [[0, 1, 2], [0, 2, 3]] if sign > 0 else [[0, 2, 1], [0, 3, 2]]
            faces += [[base + i for i in t] for t in tri]
    return TriMesh(np.array(verts), np.array(faces, dtype=np.int64), outward=True)


def _ring(radius: float, z: float, n: int) -> FloatArray:
    a = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    return np.stack([radius * np.cos(a), radius * np.sin(a), np.full(n, z)], axis=1)


def _disc(radius: float, z: float, n: int, up: bool) -> TriMesh:
    verts = np.vstack([[0.0, 0.0, z], _ring(radius, z, n)])
    idx = np.arange(n)
    faces = np.stack([np.zeros(n, dtype=np.int64), 1 + idx, 1 + (idx + 1) % n], axis=1)
    return TriMesh(verts, faces if up else faces[:, [0, 2, 1]])


def _band(rings: Sequence[FloatArray]) -> TriMesh:
    """Quads between consecutive rings of equal size (a surface of revolution)."""
    n = len(rings[0])
    idx = np.arange(n)
    faces = []
    for k in range(len(rings) - 1):
        a, b = k * n + idx, k * n + (idx + 1) % n
        c, d = a + n, b + n
        faces += [np.stack([a, b, d], axis=1), np.stack([a, d, c], axis=1)]
    return TriMesh(np.vstack(rings), np.vstack(faces).astype(np.int64))


def cylinder_mesh(radius: float, length: float, n: int = SEGMENTS) -> TriMesh:
    """Cylinder along z, centred, with its caps (separate vertices: sharp rims)."""
    h = 0.5 * length
    side = _band([_ring(radius, -h, n), _ring(radius, h, n)])
    mesh = TriMesh.concat([side, _disc(radius, -h, n, False), _disc(radius, h, n, True)])
    return TriMesh(mesh.vertices, mesh.faces, outward=True)


def _cap_rings(radius: float, z0: float, sign: float, n: int) -> list[FloatArray]:
    """Rings of a hemisphere from its equator at ``z0`` towards ``sign`` (pole excluded)."""
    return [
        _ring(radius * math.cos(b), z0 + sign * radius * math.sin(b), n)
        for b in np.linspace(0.0, 0.5 * math.pi, n // 4 + 1)[:-1]
    ]


def _capped(rings: list[FloatArray], bottom: float, top: float, n: int) -> TriMesh:
    """Rings from bottom to top closed by a vertex at each pole."""
    band = _band(rings)
    m = len(band.vertices)
    idx = np.arange(n)
    verts = np.vstack([band.vertices, [[0.0, 0.0, bottom], [0.0, 0.0, top]]])
    low = np.stack([np.full(n, m), (idx + 1) % n, idx], axis=1)
    high_base = m - n
    high = np.stack([np.full(n, m + 1), high_base + idx, high_base + (idx + 1) % n], axis=1)
    return TriMesh(verts, np.vstack([band.faces, low, high]).astype(np.int64), outward=True)


def sphere_mesh(radius: float, n: int = SEGMENTS) -> TriMesh:
    """Sphere, centred (latitude-longitude)."""
    rings = _cap_rings(radius, 0.0, -1.0, n)[::-1] + _cap_rings(radius, 0.0, 1.0, n)[1:]
    return _capped(rings, -radius, radius, n)


def capsule_mesh(radius: float, length: float, n: int = SEGMENTS) -> TriMesh:
    """Capsule along z, centred: a cylinder of ``length`` [m] with hemispheres on both ends."""
    h = 0.5 * length
    rings = _cap_rings(radius, -h, -1.0, n)[::-1] + _cap_rings(radius, h, 1.0, n)
    return _capped(rings, -h - radius, h + radius, n)


def cone_mesh(radius: float, length: float, n: int = SEGMENTS) -> TriMesh:
    """Cone along z, centred, apex at +length/2."""
    h = 0.5 * length
    side = _band([_ring(radius, -h, n), _ring(1e-9, h, n)])
    mesh = TriMesh.concat([side, _disc(radius, -h, n, False)])
    return TriMesh(mesh.vertices, mesh.faces, outward=True)


def tube_mesh(points: ArrayLike, radius: float, n: int = 8) -> TriMesh:
    """A tube of ``radius`` [m] along a polyline ``points`` (N, 3), N >= 2 (for traces)."""
    p = np.asarray(points, dtype=np.float64)
    keep = np.concatenate([[True], np.linalg.norm(np.diff(p, axis=0), axis=1) > 1e-9])
    p = p[keep]
    if len(p) < 2:
        return TriMesh.concat([])
    tangent = np.gradient(p, axis=0)
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-12)
    ref = np.array([0.0, 0.0, 1.0])
    if np.abs(tangent @ ref).max() > 0.9:
        ref = np.array([1.0, 0.0, 0.0])
    rings = []
    normal = np.cross(tangent[0], ref)
    for i in range(len(p)):  # parallel transport of the normal: no twist
        normal = normal - tangent[i] * (normal @ tangent[i])
        normal /= max(float(np.linalg.norm(normal)), 1e-12)
        binormal = np.cross(tangent[i], normal)
        a = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
        rings.append(p[i] + radius * (np.outer(np.cos(a), normal) + np.outer(np.sin(a), binormal)))
    return _band(rings)


def _bvh_mesh(geom: coal.BVHModelBase) -> TriMesh:
    verts = np.array(geom.vertices(), dtype=np.float64).reshape(-1, 3)
    tris = [geom.tri_indices(i) for i in range(geom.num_tris)]
    faces = np.array([[t[0], t[1], t[2]] for t in tris], dtype=np.int64).reshape(-1, 3)
    return TriMesh(verts, faces)


def _convex_mesh(geom: coal.ConvexBase) -> TriMesh:
    verts = np.array(geom.points(), dtype=np.float64).reshape(-1, 3)
    faces: list[list[int]] = []
    for i in range(int(getattr(geom, "num_polygons", 0))):
        poly = geom.polygons(i)
        idx = [int(poly[k]) for k in range(poly.size())]
        faces += [[idx[0], idx[k], idx[k + 1]] for k in range(1, len(idx) - 1)]
    return TriMesh(verts, np.array(faces, dtype=np.int64).reshape(-1, 3))


def shape_mesh(geom: coal.CollisionGeometry, name: str = "shape") -> TriMesh | None:
    """Triangles of a coal shape in its own frame, or None.

    None, with a warning, for a shape the viewers do not draw (planes, half-spaces, height
    fields).
    """
    if isinstance(geom, coal.Box):
        return box_mesh(2.0 * np.asarray(geom.halfSide))
    if isinstance(geom, coal.Sphere):
        return sphere_mesh(float(geom.radius))
    if isinstance(geom, coal.Capsule):
        return capsule_mesh(float(geom.radius), 2.0 * float(geom.halfLength))
    if isinstance(geom, coal.Cylinder):
        return cylinder_mesh(float(geom.radius), 2.0 * float(geom.halfLength))
    if isinstance(geom, coal.Cone):
        return cone_mesh(float(geom.radius), 2.0 * float(geom.halfLength))
    if isinstance(geom, coal.Ellipsoid):
        s = sphere_mesh(1.0)
        return TriMesh(s.vertices * np.asarray(geom.radii), s.faces, outward=True)
    if isinstance(geom, coal.BVHModelBase):
        return _bvh_mesh(geom)
    if isinstance(geom, coal.ConvexBase):
        return _convex_mesh(geom)
    warnings.warn(
        f"viewer: {name}: shape {type(geom).__name__} is not drawn", RuntimeWarning, stacklevel=2
    )
    return None


@dataclass(frozen=True)
class Part:
    """One rigid piece to draw.

    Attributes:
        name: the geometry object's or obstacle's name.
        mesh: triangles in the part's own frame.
        rgba: colour, each in [0, 1].
        joint: index of the Pinocchio joint that carries it (0: the world, fixed).
        placement: the part's frame relative to that joint, shape (4, 4).
    """

    name: str
    mesh: TriMesh
    rgba: tuple[float, float, float, float]
    joint: int = 0
    placement: FloatArray = field(default_factory=lambda: np.eye(4))


def _geometry_model(robot: Robot, which: Which) -> pin.GeometryModel:
    if which == "visual":
        return robot.visual_model
    if which == "collision":
        return robot.collision_model
    raise ConfigError(
        f"geometry must be 'visual', 'collision' or 'auto', got {which!r}",
        input="geometry",
        value=which,
    )


def robot_parts(robot: Robot, which: Which = "visual") -> list[Part]:
    """The robot's geometry objects as parts.

    Args:
        robot: the robot.
        which: ``"visual"`` or ``"collision"`` shapes; ``"auto"``: the visual ones unless they
            hold more than :data:`AUTO_MAX_TRIANGLES` triangles (detailed meshes: slow to
            rasterise), then the collision ones. An empty visual model falls back to the
            collision one.
    """
    parts = _parts(robot, "visual" if which == "auto" else which)
    if which == "auto" and sum(len(p.mesh.faces) for p in parts) > AUTO_MAX_TRIANGLES:
        parts = _parts(robot, "collision")
    return parts


def _parts(robot: Robot, which: Which) -> list[Part]:
    model = _geometry_model(robot, which)
    if model.ngeoms == 0 and which == "visual":
        model = robot.collision_model
    parts = []
    for obj in model.geometryObjects:
        mesh = shape_mesh(obj.geometry, obj.name)
        if mesh is None or len(mesh.faces) == 0:
            continue
        c = [float(x) for x in np.clip(np.asarray(obj.meshColor, dtype=float), 0, 1)]
        rgba = (c[0], c[1], c[2], c[3]) if len(c) == 4 and c[3] > 0.0 else (0.9, 0.9, 0.9, 1.0)
        placement = np.asarray(obj.placement.homogeneous, dtype=np.float64)
        parts.append(Part(obj.name, mesh, rgba, int(obj.parentJoint), placement))
    return parts


def part_poses(robot: Robot, parts: Sequence[Part], qs: ArrayLike) -> FloatArray:
    """World placements of ``parts`` for each configuration of ``qs`` (N, nq): (N, P, 4, 4)."""
    q = np.asarray(qs, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] != robot.nq:
        raise ConfigError(
            f"configurations must have shape (N, {robot.nq}), got {q.shape}", input="q"
        )
    data = robot.model.createData()
    local = np.stack([p.placement for p in parts]) if parts else np.zeros((0, 4, 4))
    joints = [p.joint for p in parts]
    out = np.empty((len(q), len(parts), 4, 4))
    for i, qi in enumerate(q):
        pin.forwardKinematics(robot.model, data, qi)
        world = np.stack([data.oMi[j].homogeneous for j in joints]) if parts else local
        out[i] = world @ local
    return out


def _is_ground(mesh: TriMesh) -> bool:
    lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    return bool(hi[2] <= 0.01 and min(hi[0] - lo[0], hi[1] - lo[1]) > 1.0)


def scene_parts(scene: Scene) -> list[Part]:
    """The scene's obstacles as parts fixed in the world.

    Meshes are drawn as loaded, not as the convex hull the collision checker uses.
    """
    from reftraj.scene import Mesh

    parts = []
    for ob in scene:
        if isinstance(ob.shape, Mesh):
            geom: coal.CollisionGeometry = ob.shape.bvh()  # a file or inline triangles
        else:
            geom = ob.shape.to_coal()
        mesh = shape_mesh(geom, ob.name)
        if mesh is None:
            continue
        pose = np.eye(4)
        pose[:3, :3], pose[:3, 3] = ob.pose.rotation, ob.pose.position
        world = mesh.transformed(pose)
        rgb = GROUND_RGB if _is_ground(world) else OBSTACLE_RGB
        parts.append(Part(ob.name, mesh, (*rgb, 1.0), 0, pose))
    return parts


def robot_reach(robot: Robot) -> float:
    """A size of the robot [m].

    The length of its kinematic chain (the joint offsets and the tcp frame's offset added up), at
    least 0.1 m.
    """
    model = robot.model
    chain = sum(
        float(np.linalg.norm(model.jointPlacements[j].translation)) for j in range(1, model.njoints)
    )
    tcp = model.frames[robot.frame_id(robot.tcp_frame)]
    chain += float(np.linalg.norm(tcp.placement.translation))
    return max(chain, 0.1)
