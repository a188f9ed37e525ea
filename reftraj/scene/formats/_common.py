"""Pieces the scene formats share: key checks, enums, frames, mesh resources, writing."""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any
from urllib.parse import unquote, urlsplit

from reftraj._io import atomic_write_text
from reftraj.errors import SceneError
from reftraj.limits import shown
from reftraj.scene.shapes import Capsule, Cylinder, Mesh, Obstacle, Pose, Shape, Sphere
from reftraj.scene.values import PathLike, numbers

#: Frames every scene file knows: the empty frame id and ``world`` are the scene's own frame.
DEFAULT_FRAMES: tuple[str, ...] = ("", "world")
#: How far from 1 the norm of a quaternion in another tool's file may be.
QUATERNION_TOLERANCE = 1e-3


def no_extra(entry: Mapping[str, Any], allowed: Iterable[str]) -> None:
    """SceneError naming the keys of ``entry`` outside ``allowed`` (and listing those)."""
    extra = sorted(set(entry) - set(allowed), key=str)
    if extra:
        msg = f"unknown keys {extra}; allowed: {', '.join(sorted(allowed))}"
        raise SceneError(msg, input=str(extra[0]), value=extra)


def enum_name(raw: Any, codes: Mapping[int, str], what: str) -> str | None:
    """A MoveIt enum given as its number or (any case) its name -> the name; None if neither.

    A boolean is refused: ``True == 1`` in Python, so ``type: true`` would read as a box.
    """
    if isinstance(raw, bool):
        msg = f"{what} must be a name or a number, got the boolean {raw!r}"
        raise SceneError(msg, input=what, value=raw)
    if isinstance(raw, int):
        return codes.get(raw)
    return raw.lower() if isinstance(raw, str) else None


def unit_pose(xyz: Any, quat_xyzw: Any) -> Pose:
    """A pose from another tool's file: the quaternion must have norm 1 within 1e-3.

    MoveIt normalises any non-zero quaternion silently; a norm far from 1 in a file is a typo or
    a wrong field order more often than an intent, so it is refused here.
    """
    q = numbers(quat_xyzw, 4, "quat_xyzw")
    norm = math.sqrt(sum(c * c for c in q))
    if abs(norm - 1.0) > QUATERNION_TOLERANCE:
        msg = (
            "orientation (x, y, z, w) must be a unit quaternion (norm 1 within "
            f"{QUATERNION_TOLERANCE:g}), got {list(q)} of norm {norm:.6g}"
        )
        raise SceneError(msg, input="orientation", value=list(q))
    return Pose.from_xyz_quat(xyz, q)


def check_package_dirs(package_dirs: Any) -> tuple[Path, ...]:
    """``package_dirs`` as paths: a list (or tuple) of folders, not one string."""
    ok = isinstance(package_dirs, (list, tuple))
    if not ok or not all(isinstance(d, (str, os.PathLike)) for d in package_dirs):
        msg = f"package_dirs must be a list of folders, got {shown(package_dirs, 200)}"
        hint = " (one folder: package_dirs=[...])" if isinstance(package_dirs, (str, Path)) else ""
        raise SceneError(msg + hint, input="package_dirs", value=package_dirs)
    return tuple(Path(d) for d in package_dirs)


def check_frames(frames: Mapping[str, Pose] | None) -> dict[str, Pose]:
    """The known frames: the defaults (identity) updated with ``frames`` (name -> Pose)."""
    known = dict.fromkeys(DEFAULT_FRAMES, Pose())
    if frames is None:
        return known
    if not isinstance(frames, Mapping):
        msg = f"frames must be a mapping of frame name -> Pose, got {shown(frames)}"
        raise SceneError(msg, input="frames", value=frames)
    for name, pose in frames.items():
        if not isinstance(name, str) or not isinstance(pose, Pose):
            msg = f"frames must map frame names (str) to Pose, got {name!r}: {shown(pose)}"
            raise SceneError(msg, input="frames", value=name)
        known[name.removeprefix("/")] = pose
    return known


def frame_pose(frame_id: Any, known: Mapping[str, Pose]) -> Pose:
    """The pose of ``header.frame_id`` in the scene frame; a leading ``/`` is dropped (as MoveIt).

    An absent frame id (None) is the empty one, the scene frame.
    """
    if frame_id is None:
        frame_id = ""
    if not isinstance(frame_id, str):
        msg = f"header.frame_id must be a string, got {shown(frame_id)}"
        raise SceneError(msg, input="header.frame_id", value=frame_id)
    name = frame_id.removeprefix("/")
    if name not in known:
        listing = ", ".join(repr(k) for k in sorted(known))
        msg = (
            f"header.frame_id {frame_id!r} is not a known frame; known frames: {listing} "
            f"(pass frames={{{name!r}: Pose(...)}} to Scene.from_file to place it)"
        )
        raise SceneError(msg, input="header.frame_id", value=frame_id)
    return known[name]


# ------------------------------------------------------------------------- mesh resources


def resolve_resource(
    ref: Any, *, base_dir: Path, package_dirs: Sequence[PathLike], what: str
) -> str:
    """The file a mesh reference names; SceneError naming ``what`` and where it looked.

    ``package://pkg/sub/x.stl`` is ``sub/x.stl`` inside package ``pkg``, searched as ROS does in
    each of ``package_dirs`` in order: the folder ``pkg`` inside it (at any depth below it when
    it holds a ``package.xml``), or the package dir itself when it is named ``pkg``.
    ``file:///abs/x.stl`` is an absolute path; anything else is a path, relative to
    ``base_dir`` (the scene file's folder) unless absolute.
    """
    if not isinstance(ref, str) or not ref.strip():
        msg = f"{what} must be a non-empty string (a path or a package:// or file:// URI)"
        raise SceneError(f"{msg}, got {shown(ref)}", input=what, value=ref)
    parts = urlsplit(ref)
    scheme = parts.scheme.lower()
    if scheme == "package":
        return _package_file(ref, parts.netloc, unquote(parts.path).lstrip("/"), package_dirs, what)
    if scheme == "file":
        if parts.netloc not in ("", "localhost"):
            msg = f"{what} {ref!r}: a file:// URI must be file:///absolute/path (no host)"
            raise SceneError(msg, input=what, value=ref)
        path = Path(unquote(parts.path))
    elif len(scheme) > 1:  # one letter: a Windows drive
        msg = f"{what} {ref!r}: unsupported URI scheme {parts.scheme!r}; use package://, file://"
        raise SceneError(f"{msg} or a path", input=what, value=ref)
    else:
        path = base_dir / ref
    if not path.is_file():
        raise SceneError(
            f"{what} {ref!r}: file {str(path)!r} does not exist", input=what, value=ref
        )
    return str(path)


def _package_file(
    ref: str, package: str, rest: str, package_dirs: Sequence[PathLike], what: str
) -> str:
    if not package or not rest:
        msg = f"{what} {ref!r}: a package URI must be package://PACKAGE/path/to/file"
        raise SceneError(msg, input=what, value=ref)
    tried = []
    for d in (Path(p) for p in package_dirs):
        for root in _package_roots(d, package):
            tried.append(str(root))
            if (root / rest).is_file():
                return str(root / rest)
    if not package_dirs:
        why = "no package_dirs were given (pass package_dirs=[...] to Scene.from_file)"
    elif not tried:
        dirs = ", ".join(str(p) for p in package_dirs)
        why = f"package {package!r} is in none of the package_dirs: {dirs}"
    else:
        why = f"{rest!r} is not in package {package!r} at {', '.join(tried)}"
    raise SceneError(f"{what} {ref!r}: {why}", input=what, value=ref)


def _package_roots(d: Path, package: str, depth: int = 4) -> list[Path]:
    """Folders named ``package`` for ``package://`` in the package dir ``d``."""
    found = [d] if d.name == package and d.is_dir() else []
    if (d / package).is_dir():
        found.append(d / package)
    if not found and d.is_dir():  # ROS crawls for package.xml; bounded depth here
        for sub, dirs, files in os.walk(d):
            level = len(Path(sub).relative_to(d).parts)
            if Path(sub).name == package and "package.xml" in files:
                found.append(Path(sub))
            if level >= depth:
                dirs.clear()
    return found


def mesh_from_entry(
    entry: Mapping[str, Any],
    ref_key: str,
    base_dir: Path,
    package_dirs: Sequence[PathLike],
    *,
    vertex: Callable[[Any, int], Any] = lambda v, k: v,
    triangle: Callable[[Any], Any] = lambda t: t,
) -> Mesh:
    """A mesh entry: a file named by ``entry[ref_key]`` or inline ``vertices``, ``triangles``.

    ``scale`` is optional; ``vertex(v, k)`` and ``triangle(t)`` turn a format's entries into
    ``[x, y, z]`` and ``[i, j, k]``.
    """
    scale = entry.get("scale", (1.0, 1.0, 1.0))
    if ref_key in entry:
        if "vertices" in entry or "triangles" in entry:
            msg = f"give either {ref_key} or vertices and triangles, not both"
            raise SceneError(msg, input=ref_key)
        where = resolve_resource(
            entry[ref_key], base_dir=base_dir, package_dirs=package_dirs, what=ref_key
        )
        return Mesh(where, scale)
    for key in ("vertices", "triangles"):
        if not isinstance(entry.get(key), list):
            msg = f"mesh needs a '{key}' list (or a '{ref_key}'), got {shown(entry.get(key))}"
            raise SceneError(msg, input=key)
    vertices = [vertex(v, k) for k, v in enumerate(entry["vertices"])]
    triangles = [triangle(t) for t in entry["triangles"]]
    return Mesh(scale=scale, vertices=vertices, triangles=triangles)  # type: ignore[arg-type]


def relative_path(path: str, base_dir: PathLike | None) -> str:
    """``path`` relative to ``base_dir`` (default: the working directory), with ``/``."""
    return Path(os.path.relpath(path, Path(base_dir or ".").resolve())).as_posix()


# ------------------------------------------------------------------------------- writing


def primitive_parts(obstacle: Obstacle) -> list[tuple[Shape, Pose]]:
    """The shapes that write ``obstacle`` in a format without capsules, in its own frame.

    A capsule is its cylinder plus a sphere at each end of the segment: three shapes of one
    object, read back as those three shapes. Every other shape is itself at the identity.
    """
    shape = obstacle.shape
    if isinstance(shape, Capsule):
        half = shape.length / 2.0
        return [
            (Cylinder(shape.radius, shape.length), Pose()),
            (Sphere(shape.radius), Pose((0.0, 0.0, half))),  # type: ignore[arg-type]
            (Sphere(shape.radius), Pose((0.0, 0.0, -half))),  # type: ignore[arg-type]
        ]
    return [(shape, Pose())]


def write_text(path: Path, text: str) -> None:
    """Write ``text`` atomically; SceneError naming the file if that fails."""
    try:
        atomic_write_text(path, text)
    except (OSError, TypeError, ValueError) as exc:
        raise SceneError(f"cannot write scene file {path}: {exc}", input=str(path)) from exc


def part_name(object_id: str, index: int, count: int) -> str:
    """The obstacle name of shape ``index`` of ``count`` in an object: ``id`` or ``id/index``."""
    return object_id if count == 1 else f"{object_id}/{index}"
