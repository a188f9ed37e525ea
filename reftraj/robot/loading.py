"""Building a :class:`~reftraj.robot.Robot` by name, from a ``robot.toml`` or from a URDF.

The :class:`Robot` classmethods ``load``, ``from_description`` and ``from_urdf`` call these.
"""

from __future__ import annotations

import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from reftraj._io import read_toml
from reftraj.errors import ConfigError, RobotError, UnknownNameError
from reftraj.limits import Limits, apply_overrides, finite_float, shown
from reftraj.robot.locking import lock_geometry, lock_joints, lock_plan
from reftraj.robot.registry import (
    _ALIASES,
    _DESCRIPTION_KEYS,
    _REGISTRY,
    DEFAULT_ACCEL_TIME,
    DEFAULT_JERK_TIME,
    _erd_share,
    _robots_dir,
)
from reftraj.robot.urdf import _check_urdf, _is_text, _read_xml

if TYPE_CHECKING:
    from reftraj.robot.model import Robot

__all__: list[str] = []


def load(cls: type[Robot], name: str, limits_profile: str | None) -> Robot:
    """:meth:`Robot.load`."""
    key = _ALIASES.get(name.lower(), name.lower()) if isinstance(name, str) else name
    spec = _REGISTRY.get(key)
    if spec is None:
        raise UnknownNameError("robot", str(name), list(_REGISTRY), input="name")
    if spec.source == "bundled":
        return from_description(cls, _robots_dir() / spec.urdf, limits_profile)
    if limits_profile is not None:
        raise UnknownNameError("limits profile", str(limits_profile), [], input="limits_profile")
    share = _erd_share()
    srdf = None
    if spec.srdf is not None:
        own = spec.srdf.startswith("reftraj/")
        srdf = _robots_dir() / spec.srdf.removeprefix("reftraj/") if own else share / spec.srdf
    return cls.from_urdf(
        share / spec.urdf,
        srdf=srdf,
        package_dirs=[share],
        tcp_frame=spec.tcp_frame,
        locked_joints=dict(spec.locked),
        continuous_limits=spec.continuous_limits,
        name=key,
    )


def from_description(cls: type[Robot], path: str | Path, limits_profile: str | None) -> Robot:
    """:meth:`Robot.from_description`."""
    p = Path(path)
    data = read_toml(p, what="robot description", error=RobotError)
    if "urdf" not in data:
        raise RobotError(f"robot description {p} needs a 'urdf' entry", input=str(p))
    extra = sorted(set(data) - set(_DESCRIPTION_KEYS))
    if extra:
        raise RobotError(
            f"robot description {p}: unknown keys {extra}; allowed: {', '.join(_DESCRIPTION_KEYS)}",
            input=str(p),
            value=extra,
        )
    for key, val in data.items():
        if key == "cylinders_as_capsules":
            ok, want = isinstance(val, bool), "true or false"
        elif key == "limit_profiles":
            ok = isinstance(val, dict) and all(_is_text(v) for v in val.values())
            want = "a table of file names"
        else:
            ok, want = _is_text(val), "a non-empty string"
        if not ok:
            raise RobotError(
                f"robot description {p}: {key} = {shown(val)} must be {want}",
                input=str(p),
                value=val,
            )

    def rel(key: str) -> Path | None:
        return p.parent / data[key] if key in data else None

    limits = rel("limits")
    if limits_profile is not None:
        profiles = data.get("limit_profiles", {})
        if limits_profile not in profiles:
            raise UnknownNameError(
                "limits profile", str(limits_profile), list(profiles), input="limits_profile"
            )
        limits = p.parent / profiles[limits_profile]

    return cls.from_urdf(
        rel("urdf"),  # type: ignore[arg-type]
        srdf=rel("srdf"),
        limits=limits,
        tcp_frame=data.get("tcp_frame"),
        cylinders_as_capsules=data.get("cylinders_as_capsules", False),
        name=data.get("name"),
    )


def _limit_continuous(
    root: ET.Element, urdf_path: Path, continuous_limits: tuple[float, float] | None
) -> bool:
    """Turn the URDF's continuous joints into revolute ones limited to ``continuous_limits``.

    Returns whether there were any (``root`` is changed in place).
    """
    continuous = [j.get("name", "?") for j in root.iter("joint") if j.get("type") == "continuous"]
    if not continuous:
        return False
    if continuous_limits is None:
        raise RobotError(
            f"URDF {urdf_path}: continuous joints {continuous} are not supported "
            "(Pinocchio represents them with nq=2 != nv=1); pass "
            "continuous_limits=(lower, upper) to treat them as limited revolute joints",
            input=str(urdf_path),
            value=continuous,
        )
    pair = tuple(continuous_limits) if isinstance(continuous_limits, tuple | list) else ()
    lo, hi = (finite_float(v) for v in pair) if len(pair) == 2 else (None, None)
    if lo is None or hi is None or not hi > lo:
        raise RobotError(
            f"continuous_limits must be finite with upper > lower, got {continuous_limits}",
            input="continuous_limits",
            value=continuous_limits,
        )
    for j in root.iter("joint"):
        if j.get("type") == "continuous":
            j.set("type", "revolute")
            el = j.find("limit")
            if el is None:  # no velocity limit: the limits file must give one
                el = ET.SubElement(j, "limit", effort="0", velocity="0")
            el.set("lower", repr(lo))
            el.set("upper", repr(hi))
    return True


def _rename_locked(root: ET.Element, locked: Mapping[str, float]) -> dict[str, str]:
    """Rename the locked joints that share their name with a link (``root`` changed in place).

    Pinocchio cannot lock such a joint (its frame name is ambiguous); once locked, the joint
    leaves the model, so only the name of its fixed frame changes (to ``f"{name}_joint"``).
    Returns old name -> new name.
    """
    links = {str(el.get("name")) for el in root.findall("link")}
    names = {str(j.get("name")) for j in root.findall("joint")}
    out: dict[str, str] = {}
    for j in root.findall("joint"):
        old = str(j.get("name"))
        if old in locked and old in links:
            new = f"{old}_joint"
            while new in names or new in links:
                new += "_"
            j.set("name", new)
            out[old] = new
    for mimic in root.iter("mimic"):
        if mimic.get("joint") in out:
            mimic.set("joint", out[str(mimic.get("joint"))])
    return out


def read_urdf(
    urdf_path: Path,
    package_dirs: list[str | Path] | None,
    continuous_limits: tuple[float, float] | None,
    locked_joints: Mapping[str, float] | None,
) -> tuple[ET.Element, pin.Model, pin.GeometryModel, Callable[[], pin.GeometryModel]]:
    """The checked URDF, its model and collision geometry, and a loader of its visual geometry.

    The first half of :meth:`Robot.from_urdf`, whose arguments these are (continuous joints
    limited, joints locked): the collision pairs, SRDF and limits come after. The visual
    geometry, which only viewers use, is read on the first call of the loader: its meshes are
    often most of a URDF's loading time.

    Raises:
        RobotError: a missing or malformed URDF, unsupported joints, no movable joint.
    """
    root = _read_xml(urdf_path, "URDF")
    _check_urdf(root, urdf_path)
    load_path = urdf_path
    tmp: tempfile.TemporaryDirectory[str] | None = None
    changed = _limit_continuous(root, urdf_path, continuous_limits)
    locked = dict(locked_joints or {})
    renamed = _rename_locked(root, locked)
    if renamed:
        locked = {renamed.get(k, k): v for k, v in locked.items()}
    if changed or renamed:
        tmp = tempfile.TemporaryDirectory()
        load_path = Path(tmp.name) / urdf_path.name
        ET.ElementTree(root).write(load_path)
    dirs = [str(d) for d in (package_dirs or [])] + [str(urdf_path.parent)]
    try:
        full = pin.buildModelFromUrdf(str(load_path))
        cm = pin.buildGeomFromUrdf(full, str(load_path), pin.COLLISION, package_dirs=dirs)
    except (ValueError, RuntimeError) as exc:
        raise RobotError(
            f"URDF {urdf_path} could not be loaded: {exc}", input=str(urdf_path)
        ) from exc
    finally:
        if tmp is not None:
            tmp.cleanup()
    model = full
    plan = lock_plan(full, locked, f"URDF {urdf_path}") if locked else None
    if plan is not None:
        model, cm = lock_joints(full, cm, plan, f"URDF {urdf_path}")
    bad = [
        model.names[j] for j in range(1, model.njoints) if model.joints[j].nq != model.joints[j].nv
    ]
    if bad:  # e.g. free-flyer or spherical joints
        raise RobotError(
            f"URDF {urdf_path}: joints {bad} have nq != nv; only revolute and prismatic joints "
            "are supported",
            input=str(urdf_path),
            value=bad,
        )
    if model.nq == 0:
        raise RobotError(f"URDF {urdf_path} has no movable joint", input=str(urdf_path))

    def visual() -> pin.GeometryModel:
        # the visual elements name links only, which the changed copy kept
        try:
            vm = pin.buildGeomFromUrdf(full, str(urdf_path), pin.VISUAL, package_dirs=dirs)
        except (ValueError, RuntimeError) as exc:
            raise RobotError(
                f"URDF {urdf_path}: its visual geometry could not be loaded: {exc}",
                input=str(urdf_path),
            ) from exc
        return vm if plan is None else lock_geometry(full, vm, plan)

    return root, model, cm, visual


def make_limits(
    model: pin.Model,
    names: tuple[str, ...],
    limits: str | Path | Limits | None,
    urdf: Path,
) -> Limits:
    """The robot's limits from the URDF, a limits file and the documented defaults.

    Positions and velocities from the URDF, the limits file's overrides, and the documented
    defaults for the acceleration and jerk limits the file leaves out.
    """
    if isinstance(limits, Limits):
        if limits.names != names:
            raise RobotError(
                f"limits are for joints {list(limits.names)}, the model has {list(names)}",
                input="limits",
            )
        return limits
    lower = np.array(model.lowerPositionLimit, dtype=float)
    upper = np.array(model.upperPositionLimit, dtype=float)
    vel = np.array(model.velocityLimit, dtype=float)
    overrides = Limits.read_overrides(limits) if limits is not None else {}
    source = f"URDF {urdf}" + (f" with limits file {limits}" if limits is not None else "")
    acc = np.full(len(names), np.nan)
    jerk = np.full(len(names), np.nan)
    arrays = {"lower": lower, "upper": upper, "velocity": vel, "acceleration": acc, "jerk": jerk}
    # values finite (and > 0 where they must be): read_overrides checked them
    apply_overrides(arrays, names, overrides, f"limits file {limits}", input=str(limits))
    for i, jn in enumerate(names):
        if not all(np.isfinite(x) and abs(x) < 1e10 for x in (lower[i], upper[i])):
            raise RobotError(
                f"{source}: joint {jn!r} has no finite position limits (got [{lower[i]}, "
                f"{upper[i]}]); give lower and upper in the URDF or the limits file",
                input=str(limits or urdf),
                value=jn,
            )
        if not vel[i] > 0:
            raise RobotError(
                f"{source}: joint {jn!r} has velocity limit {vel[i]}; give a positive one in "
                "the URDF or the limits file",
                input=str(limits or urdf),
                value=vel[i],
            )
    missing = np.isnan(acc)  # joints the limits file leaves out get the documented defaults
    acc[missing] = vel[missing] / DEFAULT_ACCEL_TIME
    missing = np.isnan(jerk)
    jerk[missing] = acc[missing] / DEFAULT_JERK_TIME
    try:
        return Limits(names, lower, upper, vel, acc, jerk)
    except ConfigError as exc:
        raise RobotError(f"{source}: invalid limits: {exc}", input=str(limits or urdf)) from exc
