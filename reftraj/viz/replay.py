"""3-D replays of motions as one standalone HTML file (meshcat's viewer, offline).

:func:`replay_html` writes a single ``.html`` file that opens in any browser without a server
or a network connection: it embeds meshcat's WebGL viewer (the one Pinocchio's
``MeshcatVisualizer`` uses; three.js inside) and the scene, the arm of every method, the goal and
the reference path. Each method's arm has its own colour and its tool-centre-point trace; a
panel switches methods on and off (all are shown side by side, overlaid), plays the motions
together in slow motion or real time and scrubs them with a time slider. Drag to orbit, scroll to
zoom, right-drag to pan; meshcat's own control panel (top right) lists every object.

:func:`replay_run` does the same for a folder written by ``reftraj run``.

Needs the ``viz`` extra (``pip install "reftraj[viz]"``) only for meshcat's JavaScript bundle:
the Python side of meshcat (its server) is not used. This module turns a task and motions into
the replay's data; the page around it (template, viewer, playback app) is
:mod:`reftraj.viz._replay_page`.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path as FsPath
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from reftraj._io import atomic_write_text
from reftraj.errors import ConfigError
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
    tube_mesh,
)
from reftraj.viz._replay_page import meshcat_viewer_js, page
from reftraj.viz._style import GOAL_COLOR, REFERENCE_COLOR, method_color

if TYPE_CHECKING:
    from reftraj.planning.path import Path
    from reftraj.tasks.task import Task
    from reftraj.timing.trajectory import Trajectory

__all__ = ["meshcat_viewer_js", "read_run", "replay_html", "replay_run"]

#: Keyframes per second of motion in the replay (the viewer interpolates between them).
REPLAY_FPS = 200.0
#: Radius of the tool-centre-point traces [m].
TRACE_RADIUS = 0.004


def _r(x: ArrayLike, digits: int) -> list[Any]:
    """A rounded, JSON-ready list (short numbers keep the file small)."""
    out: list[Any] = np.round(np.asarray(x, dtype=np.float64), digits).tolist()
    return out


def _mesh_json(mesh: TriMesh) -> dict[str, Any]:
    return {"v": _r(mesh.vertices.reshape(-1), 5), "f": mesh.faces.reshape(-1).tolist()}


def _quaternions(rot: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotations as (N, 4) quaternions x, y, z, w, sign-continuous (for slerp)."""
    out = np.empty((len(rot), 4))
    for i, r in enumerate(rot):
        out[i] = pin.Quaternion(r).coeffs()
        if i and out[i] @ out[i - 1] < 0.0:
            out[i] = -out[i]
    return out


def _resample(traj: Trajectory, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """Times [s] (K,) at ``fps`` plus the last sample, and the positions (K, nq) there."""
    times = np.arange(0.0, traj.duration, 1.0 / fps)
    times = np.append(times, traj.duration) if traj.duration > 0 else np.zeros(1)
    q = np.stack([np.interp(times, traj.t, traj.q[:, j]) for j in range(traj.nq)], axis=1)
    return times, q


def _reference_configs(reference: Path | ArrayLike | None, nq: int) -> np.ndarray | None:
    if reference is None:
        return None
    from reftraj.planning.path import Path as JointPath

    path = reference if isinstance(reference, JointPath) else JointPath(np.asarray(reference))
    if path.nq != nq:
        raise ConfigError(
            f"reference has {path.nq} joints but the robot has {nq}",
            input="reference",
            value=path.nq,
        )
    step = max(path.length() / 400.0, 1e-3)
    return np.asarray(path.resample(step).waypoints)


def _hex(rgba: Sequence[float]) -> str:
    return "#{:02x}{:02x}{:02x}".format(*(round(255 * float(c)) for c in rgba[:3]))


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name) or "_"


def _mesh_index(meshes: list[dict[str, Any]], cache: dict[int, int], mesh: TriMesh) -> int:
    key = id(mesh)
    if key not in cache:
        cache[key] = len(meshes)
        meshes.append(_mesh_json(mesh))
    return cache[key]


def _describe(
    task: Task,
    trajectories: Mapping[str, Trajectory],
    reference: Path | ArrayLike | None,
    geometry: Which,
    fps: float,
) -> dict[str, Any]:
    """The replay as data: meshes (each once), objects, keyframe tracks, camera, legend."""
    robot = task.robot
    parts = robot_parts(robot, geometry)
    meshes: list[dict[str, Any]] = []
    cache: dict[int, int] = {}
    objects: list[dict[str, Any]] = []
    tracks: list[dict[str, Any]] = []

    def add(path: str, part: Part, color: str, opacity: float, matrix: np.ndarray) -> None:
        objects.append(
            {
                "path": path,
                "mesh": _mesh_index(meshes, cache, part.mesh),
                "color": color,
                "opacity": opacity,
                "matrix": _r(matrix.T.reshape(-1), 6),  # three.js: column-major
            }
        )

    obstacles = scene_parts(task.scene)
    for part in obstacles:
        add(f"/reftraj/scene/{_safe(part.name)}", part, _hex(part.rgba), 1.0, part.placement)
    fixed = [p for p in parts if p.joint == 0]  # the base: drawn once, in its own colour
    parts = [p for p in parts if p.joint != 0]
    if fixed:
        base = part_poses(robot, fixed, task.start[None])[0]
        for part, pose in zip(fixed, base, strict=True):
            add(f"/reftraj/robot_base/{_safe(part.name)}", part, _hex(part.rgba), 1.0, pose)
    tcp = robot.tcp_frame
    goal_poses = part_poses(robot, parts, task.goal[None])[0]
    ghost = np.diag([0.975] * 3 + [1.0])  # inside an arm that reached the goal: no flicker
    for part, pose in zip(parts, goal_poses, strict=True):
        add(f"/reftraj/goal/arm/{_safe(part.name)}", part, GOAL_COLOR, 0.25, pose @ ghost)
    reach = robot_reach(robot)
    marker = Part("goal", sphere_mesh(0.012 * max(reach, 0.5)), (0, 0, 0, 1))
    goal_m = np.eye(4)
    goal_m[:3, 3] = robot.frame_position(task.goal, tcp)
    add("/reftraj/goal/tcp", marker, GOAL_COLOR, 1.0, goal_m)
    ref_q = _reference_configs(reference, robot.nq)
    if ref_q is not None:
        trace = Part(
            "reference", tube_mesh(robot.frame_positions(ref_q, tcp), TRACE_RADIUS), (0,) * 4
        )
        add("/reftraj/reference/tcp", trace, REFERENCE_COLOR, 0.6, np.eye(4))
    legend = []
    duration = 0.0
    for i, (name, traj) in enumerate(trajectories.items()):
        if traj.nq != robot.nq:
            raise ConfigError(
                f"trajectory {name!r} has {traj.nq} joints but task {task.name!r} "
                f"(robot {robot.name!r}) has {robot.nq}",
                input=f"trajectories[{name!r}]",
                value=traj.nq,
            )
        color = method_color(i)
        key = f"/reftraj/methods/{_safe(name)}"
        times, qs = _resample(traj, fps)
        poses = part_poses(robot, parts, qs)
        # each further arm 1.2 % thinner: where arms coincide the first one shows, unstriped
        shrink = np.diag([max(1.0 - 0.012 * i, 0.9)] * 3 + [1.0])  # > the facets sagitta
        for k, part in enumerate(parts):
            node = f"{key}/arm/{_safe(part.name)}"
            add(node, part, color, 1.0, shrink)
            tracks.append(
                {
                    "path": node,
                    "times": _r(times, 5),
                    "position": _r(poses[:, k, :3, 3].reshape(-1), 5),
                    "quaternion": _r(_quaternions(poses[:, k, :3, :3]).reshape(-1), 5),
                }
            )
        dense = traj.q if len(traj) <= 4000 else qs
        trace = Part(name, tube_mesh(robot.frame_positions(dense, tcp), TRACE_RADIUS), (0,) * 4)
        add(f"{key}/tcp", trace, color, 0.9, np.eye(4))
        legend.append({"name": name, "key": key, "color": color, "duration": traj.duration})
        duration = max(duration, traj.duration)
    return {
        "title": f"{task.name}: {len(trajectories)} motion(s)",
        "meshes": meshes,
        "objects": objects,
        "tracks": tracks,
        "legend": legend,
        "duration": duration,
        "camera": _camera(task),
        "has_reference": ref_q is not None,
        "has_ground": any(p.rgba[:3] == GROUND_RGB for p in obstacles),
    }


def _camera(task: Task) -> dict[str, list[float]]:
    """Eye and target [m], world frame: the offscreen renderer's default view."""
    from reftraj.viz.render import Camera

    cam = Camera.fit(task.robot, task.scene)
    return {"eye": _r(cam.eye(), 4), "target": _r(cam.target, 4)}


def replay_html(
    task: Task,
    trajectories: Mapping[str, Trajectory] | Sequence[tuple[str, Trajectory]],
    path: str | FsPath,
    reference: Path | ArrayLike | None = None,
    *,
    geometry: Which = "visual",
    title: str | None = None,
    fps: float = REPLAY_FPS,
) -> FsPath:
    """Write a standalone HTML replay of ``trajectories`` in ``task``'s scene.

    Args:
        task: the task: its robot, scene, start and goal (the goal is drawn as a translucent
            green arm and a green ball at the tool centre point).
        trajectories: method name -> motion (joint positions at ``traj.dt``), or pairs; each is
            drawn in its own colour, all played together from t = 0.
        path: the ``.html`` file to write (its folder is created).
        reference: the reference path (a :class:`~reftraj.planning.path.Path` or waypoints
            (N, nq)), drawn as the grey trace of the tool centre point; None: not drawn.
        geometry: draw the robot's ``"visual"`` or ``"collision"`` shapes.
        title: the page's title (default: the task's name and the number of motions).
        fps: keyframes per second of motion; the viewer interpolates in between.

    Returns:
        The path written.

    Raises:
        ConfigError: meshcat is not installed, a trajectory's or the reference's joint count is
            not the robot's, or there is no trajectory.
    """
    items = dict(trajectories)
    if not items:
        raise ConfigError(
            "replay_html needs at least one trajectory, got none", input="trajectories"
        )
    if not (math.isfinite(fps) and fps > 0):
        raise ConfigError(f"fps must be > 0, got {fps}", input="fps", value=fps)
    data = _describe(task, items, reference, geometry, fps)
    if title is not None:
        data["title"] = title
    text = page(data, meshcat_viewer_js())
    out = FsPath(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out, text)
    return out


def read_run(
    run_dir: str | FsPath,
) -> tuple[str, dict[str, Trajectory], np.ndarray | None]:
    """What a ``reftraj run`` folder holds for the viewers.

    The task's name (``config.json``), every ``trajectories/<method>.npz`` and the reference
    waypoints (``reference.npy``, or None).

    Raises:
        ConfigError: the folder has no ``config.json`` naming a task, or no trajectory.
    """
    from reftraj.timing.trajectory import Trajectory

    run = FsPath(run_dir)
    cfg_path = run / "config.json"
    try:
        task_name = json.loads(cfg_path.read_text())["task"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ConfigError(
            f"{cfg_path} must exist and name the task ({{'task': ...}}): {exc}",
            input=str(cfg_path),
        ) from exc
    files = sorted((run / "trajectories").glob("*.npz"))
    if not files:
        raise ConfigError(
            f"{run / 'trajectories'} holds no <method>.npz trajectory; was the run finished?",
            input=str(run),
        )
    ref_file = run / "reference.npy"
    reference = np.load(ref_file) if ref_file.is_file() else None
    return str(task_name), {f.stem: Trajectory.load(f) for f in files}, reference


def replay_run(run_dir: str | FsPath, path: str | FsPath | None = None) -> FsPath:
    """Write the replay of a folder made by ``reftraj run`` (see :func:`read_run`).

    Args:
        run_dir: the run's folder.
        path: where to write (default ``run_dir/replay.html``).

    Returns:
        The path written.

    Raises:
        ConfigError: the folder has no ``config.json`` naming a task, or no trajectory.
    """
    from reftraj.run_folder import run_task_of

    run = FsPath(run_dir)
    task_name, trajectories, reference = read_run(run)
    return replay_html(
        run_task_of(run),
        trajectories,
        path if path is not None else run / "replay.html",
        reference,
        title=f"{task_name}: {run.resolve().name}",
    )
