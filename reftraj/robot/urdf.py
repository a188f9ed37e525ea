"""URDF checking: every element and number of a URDF file is checked before Pinocchio reads it."""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

from reftraj.errors import RobotError

__all__ = []


def _read_xml(path: Path, what: str) -> ET.Element:
    if not path.is_file():
        raise RobotError(f"{what} {path} does not exist", input=str(path))
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise RobotError(f"{what} {path} is not well-formed XML: {exc}", input=str(path)) from exc
    except OSError as exc:
        raise RobotError(f"{what} {path} cannot be read: {exc}", input=str(path)) from exc
    if root.tag != "robot":
        raise RobotError(
            f"{what} {path}: root element is <{root.tag}>, expected <robot>", input=str(path)
        )
    return root


#: A decimal number as URDF writes one (what urdfdom parses); "nan", "inf", "1,5" are not.
_URDF_NUMBER = re.compile(r"[-+]?(\d+(\.\d*)?|\.\d+)([eE][-+]?\d+)?")
_URDF_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
#: geometry element -> (attribute, count, required) of its numbers, all > 0.
_URDF_SHAPES: dict[str, tuple[tuple[str, int, bool], ...]] = {
    "box": (("size", 3, True),),
    "sphere": (("radius", 1, True),),
    "cylinder": (("radius", 1, True), ("length", 1, True)),
    "mesh": (("scale", 3, False),),
}


def _urdf_numbers(
    el: ET.Element, attr: str, n: int, where: str, *, sign: str = "", required: bool = False
) -> tuple[float, ...] | None:
    """The ``n`` numbers of attribute ``attr`` of ``el`` (None when absent and not required).

    Args:
        el: the URDF element.
        attr: the attribute's name.
        n: how many numbers the attribute must hold.
        where: the element for messages (file, element, name).
        required: raise when the attribute is absent (else return None).
        sign: "" any finite value, ">=0" or ">0" a bound every number must meet.

    Raises:
        RobotError: naming ``where`` (file, element, name) and the attribute: missing, not
            ``n`` decimal numbers, not finite (``nan``, ``inf``, ``1e400``), or out of bounds.
    """
    text = el.get(attr)
    if text is None and not required:
        return None
    parts = (text or "").split()
    vals = [float(t) for t in parts if _URDF_NUMBER.fullmatch(t)]
    ok = len(parts) == n and len(vals) == n and all(math.isfinite(v) for v in vals)
    if sign == ">0":
        ok = ok and all(v > 0.0 for v in vals)
    elif sign == ">=0":
        ok = ok and all(v >= 0.0 for v in vals)
    if not ok:
        count = "a finite number" if n == 1 else f"{n} finite numbers separated by spaces"
        bound = {"": "", ">=0": " (>= 0)", ">0": " (> 0)"}[sign]
        got = "it is missing" if text is None else f"got {text!r}"
        raise RobotError(
            f"{where}: <{el.tag}> {attr} must be {count}{bound}; {got}",
            input=where,
            value=text,
        )
    return tuple(vals)


def _check_origin(parent: ET.Element, where: str) -> None:
    for origin in parent.findall("origin"):
        _urdf_numbers(origin, "xyz", 3, where)
        _urdf_numbers(origin, "rpy", 3, where)


def _check_name_attr(el: ET.Element, where: str) -> str:
    name = el.get("name")
    if name is None or not name.strip():
        raise RobotError(f"{where}: a <{el.tag}> has no name (got {name!r})", input=where)
    return name


def _is_text(value: Any) -> bool:
    return isinstance(value, str) and bool(value.strip())


def _check_unique(names: list[str], what: str, path: Path) -> None:
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise RobotError(f"URDF {path}: {what} names {twice} are used twice", input=str(path))


def _check_urdf(root: ET.Element, path: Path) -> None:
    """Refuse what urdfdom would drop silently or refuse without saying where.

    Refuse, naming the element and attribute, what urdfdom would drop silently (a collision
    shape it cannot parse, a zero axis, a negative size, a capsule) or refuse without saying
    where (a NaN limit, a missing velocity).
    """
    for link in root.findall("link"):
        where = f"URDF {path}: link {_check_name_attr(link, f'URDF {path}')!r}"
        for part in ("inertial", "visual", "collision"):
            for el in link.findall(part):
                _check_origin(el, f"{where} <{part}>")
                if part == "inertial":
                    for mass in el.findall("mass"):
                        _urdf_numbers(mass, "value", 1, where, sign=">=0", required=True)
                    for inertia in el.findall("inertia"):
                        for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
                            _urdf_numbers(inertia, key, 1, where)
                    continue
                geom = el.find("geometry")
                shapes = list(geom) if geom is not None else []
                if len(shapes) != 1 or shapes[0].tag not in _URDF_SHAPES:
                    found = [s.tag for s in shapes]
                    hint = (
                        " (URDF has no capsule: write a cylinder and load with "
                        "cylinders_as_capsules=True)"
                        if "capsule" in found
                        else ""
                    )
                    raise RobotError(
                        f"{where}: <{part}> needs a <geometry> holding exactly one of "
                        f"{', '.join(_URDF_SHAPES)}, got {found}{hint}",
                        input=str(path),
                        value=found,
                    )
                shape = shapes[0]
                for attr, n, required in _URDF_SHAPES[shape.tag]:
                    sign = ">0" if shape.tag != "mesh" else ""
                    vals = _urdf_numbers(
                        shape, attr, n, f"{where} <{part}>", sign=sign, required=required
                    )
                    if shape.tag == "mesh" and vals is not None and 0.0 in vals:
                        raise RobotError(
                            f"{where} <{part}>: <mesh> scale must be non-zero, got "
                            f"{shape.get(attr)!r}",
                            input=str(path),
                        )
                if shape.tag == "mesh" and not (shape.get("filename") or "").strip():
                    raise RobotError(f"{where} <{part}>: <mesh> needs a filename", input=str(path))
    links = [str(link.get("name")) for link in root.findall("link")]
    _check_unique(links, "link", path)
    joints = root.findall("joint")
    _check_unique([_check_name_attr(j, f"URDF {path}") for j in joints], "joint", path)
    for joint in joints:
        jname = str(joint.get("name"))
        where = f"URDF {path}: joint {jname!r}"
        for end in ("parent", "child"):
            end_el = joint.find(end)
            name = end_el.get("link") if end_el is not None else None
            if name not in links:
                raise RobotError(
                    f"{where}: <{end} link=...> must name a link of the URDF, got {name!r}; "
                    f"links are {links}",
                    input=str(path),
                    value=name,
                )
        kind = joint.get("type")
        if kind not in _URDF_JOINT_TYPES:
            raise RobotError(
                f"{where}: type {kind!r} is not a URDF joint type ({', '.join(_URDF_JOINT_TYPES)})",
                input=str(path),
                value=kind,
            )
        _check_origin(joint, where)
        for axis in joint.findall("axis"):
            xyz = _urdf_numbers(axis, "xyz", 3, where, required=True)
            if kind != "fixed" and xyz is not None and math.hypot(*xyz) < 1e-9:
                raise RobotError(
                    f"{where}: <axis> xyz must be a non-zero direction, got {axis.get('xyz')!r}",
                    input=str(path),
                )
        limit = joint.find("limit")
        if limit is None and kind in ("revolute", "prismatic"):
            raise RobotError(
                f"{where}: a {kind} joint needs a <limit lower= upper= velocity= effort=>",
                input=str(path),
            )
        if limit is not None:
            _urdf_numbers(limit, "lower", 1, where)
            _urdf_numbers(limit, "upper", 1, where)
            for attr in ("velocity", "effort"):
                _urdf_numbers(limit, attr, 1, where, sign=">=0", required=True)
        for dyn in joint.findall("dynamics"):
            _urdf_numbers(dyn, "damping", 1, where)
            _urdf_numbers(dyn, "friction", 1, where)
