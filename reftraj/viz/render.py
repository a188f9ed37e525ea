"""Offscreen images of the robot in its scene: numpy only, no display, no GPU, no OpenGL.

:func:`render_rgb` (and :class:`Renderer`, which keeps the meshes between frames) draws the
robot's and the scene's shapes as flat-shaded triangles with a small z-buffer rasteriser
written in numpy, through a pinhole :class:`Camera`. It works wherever numpy does: headless
servers, CI, subprocess workers. Its cost grows with the triangles drawn and the image size
(``docs/visualization.md`` has timings).

:class:`HumanWindow` shows such images in a matplotlib window where a display exists (the
Gymnasium ``"human"`` render mode).
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from reftraj.errors import ConfigError
from reftraj.limits import as_vector
from reftraj.viz._geometry import (
    GROUND_RGB,
    Part,
    TriMesh,
    Which,
    part_poses,
    robot_parts,
    robot_reach,
    scene_parts,
    sphere_mesh,
)
from reftraj.viz._style import GOAL_COLOR, hex_to_rgb

if TYPE_CHECKING:
    from reftraj.robot import Robot
    from reftraj.scene import Scene
    from reftraj.tasks.task import Task

__all__ = ["Camera", "HumanWindow", "Renderer", "render_rgb"]

FloatArray = NDArray[np.float64]
#: Vertices (V, 3), faces (F, 3), colours (F, 3), cullable (F,) of the triangles to draw.
_Flat = tuple[FloatArray, NDArray[np.int64], FloatArray, NDArray[np.bool_]]
#: Background colours, top and bottom of the image (r, g, b in [0, 1]).
SKY_TOP = (0.86, 0.90, 0.95)
SKY_BOTTOM = (0.98, 0.98, 0.99)


@dataclass(frozen=True)
class Camera:
    """A pinhole camera orbiting a target point, z up.

    Attributes:
        target: the point looked at [m], world frame, shape (3,).
        distance: from the target to the eye [m], > 0.
        azimuth: direction of the eye around the vertical through the target [deg]; 0 puts
            the eye on the +x side, 90 on the +y side.
        elevation: angle of the eye above the horizontal plane of the target [deg], in
            (-90, 90).
        fov: vertical field of view [deg], in (0, 180).
    """

    target: tuple[float, float, float] = (0.0, 0.0, 0.4)
    distance: float = 2.5
    azimuth: float = 135.0
    elevation: float = 25.0
    fov: float = 45.0

    def __post_init__(self) -> None:
        t = np.asarray(self.target, dtype=np.float64)
        if t.shape != (3,) or not np.isfinite(t).all():
            raise ConfigError(
                f"camera target must be 3 finite numbers [m], got {self.target!r}",
                input="target",
                value=self.target,
            )
        object.__setattr__(self, "target", tuple(float(x) for x in t))
        checks = (
            ("distance", self.distance, 0.0, math.inf),
            ("azimuth", self.azimuth, -math.inf, math.inf),
            ("elevation", self.elevation, -90.0, 90.0),
            ("fov", self.fov, 0.0, 180.0),
        )
        for name, value, lo, hi in checks:
            v = float(value)
            if not (math.isfinite(v) and lo < v < hi):
                raise ConfigError(
                    f"camera {name} must be finite and in ({lo}, {hi}), got {value!r}",
                    input=name,
                    value=value,
                )

    @classmethod
    def fit(cls, robot: Robot, scene: Scene | None = None, **overrides: Any) -> Camera:
        """A camera that frames the robot's workspace and the obstacles within its reach.

        Seen across the robot towards them (the same view for every configuration); ``overrides``
        set any attribute.

        Args:
            robot: the robot (its reach sets the size of the view).
            scene: obstacles to frame (the ground is left out of the framing).
            overrides: ``target``, ``distance``, ``azimuth``, ``elevation`` or ``fov``.
        """
        reach = robot_reach(robot)
        pts = [np.array([0.0, 0.0, 0.0]), np.array([0.0, 0.0, 0.8 * reach])]
        near = []
        for part in scene_parts(scene) if scene is not None else []:
            if part.rgba[:3] == GROUND_RGB:
                continue
            v = part.mesh.transformed(part.placement).vertices
            v = v[np.linalg.norm(v[:, :2], axis=1) < 1.2 * reach]
            if len(v):
                near += [v.min(axis=0), v.max(axis=0)]
        azimuth = 135.0
        if near:
            centre = np.mean(near, axis=0)
            azimuth = math.degrees(math.atan2(-centre[1], -centre[0])) - 35.0
            pts += near
        else:
            for a in np.linspace(0.0, 2.0 * math.pi, 4, endpoint=False):
                pts.append(np.array([0.5 * reach * math.cos(a), 0.5 * reach * math.sin(a), 0.0]))
        arr = np.array(pts)
        lo, hi = arr.min(axis=0), arr.max(axis=0)
        radius = max(0.5 * float(np.linalg.norm(hi - lo)), 0.4 * reach)
        fov = float(overrides.get("fov", cls.fov))
        params: dict[str, Any] = {
            "target": tuple(0.5 * (lo + hi)),
            "distance": 0.8 * radius / math.sin(math.radians(0.5 * fov)),
            "azimuth": azimuth,
        }
        params.update(overrides)
        return cls(**params)

    def eye(self) -> FloatArray:
        """Eye position [m], shape (3,)."""
        az, el = math.radians(self.azimuth), math.radians(self.elevation)
        offset = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
        return np.asarray(self.target) + self.distance * offset

    def view(self) -> FloatArray:
        """World-to-camera rotation and translation as a (3, 4) matrix.

        X right, y down, z forward (the optical axis).
        """
        eye = self.eye()
        fwd = np.asarray(self.target) - eye
        fwd /= np.linalg.norm(fwd)
        right = np.cross(fwd, [0.0, 0.0, 1.0])
        right /= np.linalg.norm(right)
        down = np.cross(fwd, right)
        rot = np.stack([right, down, fwd])
        return np.hstack([rot, (-rot @ eye)[:, None]])


def _check_size(width: int, height: int) -> None:
    for name, v in (("width", width), ("height", height)):
        if not isinstance(v, (int, np.integer)) or not 1 <= int(v) <= 8192:
            raise ConfigError(
                f"image {name} must be an integer in [1, 8192] pixels, got {v!r}",
                input=name,
                value=v,
            )


@dataclass
class Renderer:
    """Keeps a robot's and a scene's meshes and draws frames of the robot at configurations.

    Args:
        robot: the robot.
        scene: obstacles to draw (None: none).
        width: image width [pixels], in [1, 8192].
        height: image height [pixels], in [1, 8192].
        camera: the view (default :meth:`Camera.fit` of the robot and the scene).
        geometry: draw the robot's ``"visual"`` or ``"collision"`` shapes; ``"auto"``
            (default): the visual ones unless they are detailed meshes (over 20 000
            triangles: Franka Panda's take 0.4 s a frame), then the collision ones.
    """

    robot: Robot
    scene: Scene | None = None
    width: int = 480
    height: int = 360
    camera: Camera | None = None
    geometry: Which = "auto"
    _parts: list[Part] = field(init=False, repr=False)
    _static: _Flat = field(init=False, repr=False)

    def __post_init__(self) -> None:
        _check_size(self.width, self.height)
        if self.camera is None:
            self.camera = Camera.fit(self.robot, self.scene)
        self._parts = robot_parts(self.robot, self.geometry)
        obstacles = scene_parts(self.scene) if self.scene is not None else []
        meshes = [p.mesh.transformed(p.placement) for p in obstacles]
        self._static = _flatten(meshes, [p.rgba[:3] for p in obstacles])

    def render(self, q: ArrayLike, goal: ArrayLike | None = None) -> NDArray[np.uint8]:
        """The image of the robot at ``q``.

        Args:
            q: joint positions [rad], shape (nq,).
            goal: a point to mark with a green ball [m], shape (3,) (e.g. the goal's tool
                centre point); None: no mark.

        Returns:
            RGB image, shape (height, width, 3), uint8.
        """
        qa = self.robot.check_q(q)
        poses = part_poses(self.robot, self._parts, qa[None])[0]
        moving = [p.mesh.transformed(m) for p, m in zip(self._parts, poses, strict=True)]
        rgbs = [p.rgba[:3] for p in self._parts]
        if goal is not None:
            at = np.eye(4)
            at[:3, 3] = as_vector(goal, 3, "goal")
            moving.append(sphere_mesh(0.025 * robot_reach(self.robot), 12).transformed(at))
            rgbs.append(hex_to_rgb(GOAL_COLOR))
        verts, faces, colors, cull = _flatten(moving, rgbs)
        sv, sf, sc, scull = self._static
        assert self.camera is not None
        return _rasterize(
            np.vstack([sv, verts]),
            np.vstack([sf, faces + len(sv)]),
            np.vstack([sc, colors]),
            np.concatenate([scull, cull]),
            self.camera,
            self.width,
            self.height,
        )


def _flatten(meshes: Sequence[TriMesh], rgbs: Sequence[Sequence[float]]) -> _Flat:
    """Vertices, faces, one colour per face and whether each face may be culled."""
    mesh = TriMesh.concat(list(meshes))
    colors = [
        np.tile(np.asarray(c, dtype=np.float64), (len(m.faces), 1))
        for m, c in zip(meshes, rgbs, strict=True)
    ]
    cull = [np.full(len(m.faces), m.outward) for m in meshes]
    return (
        mesh.vertices,
        mesh.faces,
        np.vstack(colors) if colors else np.zeros((0, 3)),
        np.concatenate(cull) if cull else np.zeros(0, dtype=bool),
    )


def _background(width: int, height: int) -> FloatArray:
    s = np.linspace(0.0, 1.0, height)[:, None, None]
    top, bottom = np.asarray(SKY_TOP), np.asarray(SKY_BOTTOM)
    return np.broadcast_to((1 - s) * top + s * bottom, (height, width, 3)).copy()


def _clip_near(
    ids: NDArray[np.int64], tris: FloatArray, near: float
) -> tuple[NDArray[np.int64], FloatArray]:
    """Clip camera-frame triangles (F, 3, 3) against the plane z = near.

    Those wholly in front stay, those behind go, and those crossing become one or two triangles.
    Returns the source index of every output triangle and the triangles.
    """
    behind = tris[:, :, 2] <= near
    count = behind.sum(axis=1)
    out_ids, out = [ids[count == 0]], [tris[count == 0]]
    for k in (1, 2):  # the odd vertex out first: the one behind (k = 1) or in front (k = 2)
        sel = np.flatnonzero(count == k)
        if len(sel) == 0:
            continue
        odd = np.argmax(behind[sel] if k == 1 else ~behind[sel], axis=1)
        order = (odd[:, None] + np.arange(3)[None, :]) % 3  # keeps the winding
        t = np.take_along_axis(tris[sel], order[:, :, None], axis=1)
        a, b, c = t[:, 0], t[:, 1], t[:, 2]

        def cut(p: FloatArray, q: FloatArray) -> FloatArray:
            u = (near - p[:, 2]) / (q[:, 2] - p[:, 2])
            return p + u[:, None] * (q - p)

        ab, ac = cut(a, b), cut(a, c)
        if k == 1:  # a behind: the quad b, c, ac, ab
            out += [np.stack([ab, b, c], axis=1), np.stack([ab, c, ac], axis=1)]
            out_ids += [ids[sel], ids[sel]]
        else:  # a alone in front
            out.append(np.stack([a, ab, ac], axis=1))
            out_ids.append(ids[sel])
    return np.concatenate(out_ids), np.concatenate(out)


def _rasterize(
    verts: FloatArray,
    faces: NDArray[np.int64],
    colors: FloatArray,
    cull: NDArray[np.bool_],
    camera: Camera,
    width: int,
    height: int,
) -> NDArray[np.uint8]:
    """Flat-shaded triangles with a z-buffer (inverse depth interpolated in screen space)."""
    image = _background(width, height)
    if len(faces) == 0:
        return (255 * image).round().astype(np.uint8)
    view = camera.view()
    # shading: ambient, a head light above-left of the eye and a light from above (both sides)
    e1, e2 = verts[faces[:, 1]] - verts[faces[:, 0]], verts[faces[:, 2]] - verts[faces[:, 0]]
    n = np.cross(e1, e2)
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-15)
    light = view[:, :3].T @ np.array([-0.35, -0.55, 1.0])
    light /= np.linalg.norm(light)
    head = np.abs(n @ light)
    sun = np.abs(n @ np.array([0.26, 0.17, 0.95]))
    shade = np.clip((0.32 + 0.43 * head + 0.35 * sun)[:, None] * colors, 0.0, 1.0)
    to_eye = camera.eye() - verts[faces[:, 0]]
    front = ~cull | (np.einsum("ij,ij->i", n, to_eye) > 0.0)  # closed meshes: front faces
    cam = (verts @ view[:, :3].T + view[:, 3])[faces[front]]  # (F, 3, 3) camera frame
    tri_ids, cam = _clip_near(np.flatnonzero(front), cam, 1e-3)
    shade = shade[tri_ids]
    f = 0.5 * height / math.tan(math.radians(0.5 * camera.fov))
    z = cam[:, :, 2]
    x = f * cam[:, :, 0] / z + 0.5 * width  # (F, 3) each
    y = f * cam[:, :, 1] / z + 0.5 * height
    w = 1.0 / z
    keep = np.ones(len(cam), dtype=bool)
    y0 = np.ceil(y.min(axis=1) - 0.5).clip(0, height).astype(np.int64)  # first row centre in
    y1 = np.floor(y.max(axis=1) - 0.5).clip(-1, height - 1).astype(np.int64)  # last row
    keep &= y1 >= y0
    tri = np.flatnonzero(keep)
    if len(tri) == 0:
        return (255 * image).round().astype(np.uint8)
    # inverse depth is affine in screen space on a flat triangle: w = a x + b y + c
    xs, ys, ws = x[tri], y[tri], w[tri]
    m = np.stack([xs, ys, np.ones_like(xs)], axis=2)  # (T, 3, 3)
    det = np.linalg.det(m)
    ok = np.abs(det) > 1e-9
    tri, xs, ys, ws, m = tri[ok], xs[ok], ys[ok], ws[ok], m[ok]
    plane = np.linalg.solve(m, ws[:, :, None])[:, :, 0]  # (T, 3): a, b, c
    # one entry per (triangle, pixel row); the row's span from the three edges
    rows = (y1 - y0 + 1)[tri]
    t_of_row = np.repeat(np.arange(len(tri)), rows)
    row_y = np.arange(len(t_of_row)) - np.repeat(np.cumsum(rows) - rows, rows)
    row_y = row_y + y0[tri][t_of_row]
    py = row_y + 0.5
    lo = np.full(len(py), np.inf)
    hi = np.full(len(py), -np.inf)
    for i, j in ((0, 1), (1, 2), (2, 0)):
        xa, ya = xs[t_of_row, i], ys[t_of_row, i]
        xb, yb = xs[t_of_row, j], ys[t_of_row, j]
        dy = yb - ya
        with np.errstate(divide="ignore", invalid="ignore"):
            u = (py - ya) / dy
        hit = (dy != 0) & (u >= 0) & (u <= 1)
        xe = np.where(hit, xa + u * (xb - xa), np.nan)
        lo = np.where(hit, np.fmin(lo, xe), lo)
        hi = np.where(hit, np.fmax(hi, xe), hi)
    c0 = np.ceil(lo - 0.5).clip(0, width)
    c1 = np.floor(hi - 0.5).clip(-1, width - 1)
    width_of = np.where(np.isfinite(c0) & np.isfinite(c1), c1 - c0 + 1, 0).clip(0)
    cols = width_of.astype(np.int64)  # pixels in each row's span
    if cols.sum() == 0:
        return (255 * image).round().astype(np.uint8)
    span = np.repeat(np.arange(len(cols)), cols)
    px = np.arange(len(span)) - np.repeat(np.cumsum(cols) - cols, cols) + c0[span].astype(np.int64)
    pyy = row_y[span]
    owner = t_of_row[span]
    depth = plane[owner, 0] * (px + 0.5) + plane[owner, 1] * (pyy + 0.5) + plane[owner, 2]
    pix = pyy * width + px
    zbuf = np.zeros(height * width)  # inverse depth; 0 = infinitely far
    np.maximum.at(zbuf, pix, depth)
    win = depth >= zbuf[pix]
    cbuf = image.reshape(-1, 3)
    cbuf[pix[win]] = shade[tri[owner[win]]]
    return (255 * np.clip(image, 0.0, 1.0)).round().astype(np.uint8)


def render_rgb(
    robot_or_task: Robot | Task,
    q: ArrayLike | None = None,
    width: int = 480,
    height: int = 360,
    camera: Camera | None = None,
    *,
    scene: Scene | None = None,
    geometry: Which = "auto",
) -> NDArray[np.uint8]:
    """An offscreen image of the robot at ``q`` in its scene.

    Args:
        robot_or_task: a :class:`~reftraj.robot.Robot`, or a :class:`~reftraj.tasks.task.Task`
            (its robot and scene).
        q: joint positions [rad], shape (nq,); default: the task's start (a robot: the middle
            of its position limits).
        width: image width [pixels], in [1, 8192].
        height: image height [pixels], in [1, 8192].
        camera: the view (default :meth:`Camera.fit`: the robot's workspace and the obstacles
            within its reach).
        scene: obstacles to draw with a robot (default: a task's scene; a robot's: none).
        geometry: ``"visual"``, ``"collision"`` or ``"auto"`` (see :class:`Renderer`).

    Returns:
        RGB image, shape (height, width, 3), dtype uint8.

    For many frames of the same robot build a :class:`Renderer` once and call its
    :meth:`~Renderer.render`: that keeps the meshes and the camera.
    """
    from reftraj.tasks.task import Task

    if isinstance(robot_or_task, Task):
        robot, scene = robot_or_task.robot, scene if scene is not None else robot_or_task.scene
        default_q = robot_or_task.start
    else:
        robot = robot_or_task
        default_q = 0.5 * (robot.limits.lower + robot.limits.upper)
    renderer = Renderer(robot, scene, width, height, camera, geometry)
    return renderer.render(default_q if q is None else q)


def has_display() -> bool:
    """Whether a window can be opened.

    macOS and Windows always; elsewhere an X11 or Wayland display must be set.
    """
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


class HumanWindow:
    """A matplotlib window that shows one image after another (the ``"human"`` render mode).

    Raises:
        ConfigError: on :meth:`show` where no display exists (headless: use ``"rgb_array"``)
            or matplotlib is not installed.
    """

    def __init__(self, title: str = "reftraj") -> None:
        self.title = title
        self._fig: Any = None
        self._image: Any = None

    def show(self, rgb: NDArray[np.uint8], pause: float = 0.001) -> None:
        """Draw ``rgb`` (H, W, 3) uint8 and let the window process events for ``pause`` [s]."""
        if not has_display():
            raise ConfigError(
                "render_mode 'human' needs a display (DISPLAY or WAYLAND_DISPLAY is not set); "
                "use render_mode='rgb_array' for offscreen images",
                input="render_mode",
                value="human",
            )
        try:
            import matplotlib.pyplot as plt
        except ImportError as exc:
            raise ConfigError(
                "render_mode 'human' needs matplotlib: pip install 'reftraj[viz]'",
                input="render_mode",
                value="human",
            ) from exc
        if self._fig is None or not plt.fignum_exists(self._fig.number):
            plt.ion()
            self._fig = plt.figure(self.title)
            ax = self._fig.add_axes((0.0, 0.0, 1.0, 1.0))
            ax.set_axis_off()
            self._image = ax.imshow(rgb)
        else:
            self._image.set_data(rgb)
        self._fig.canvas.draw_idle()
        plt.pause(pause)

    def close(self) -> None:
        """Close the window (if open)."""
        if self._fig is not None:
            import matplotlib.pyplot as plt

            plt.close(self._fig)
            self._fig = None
