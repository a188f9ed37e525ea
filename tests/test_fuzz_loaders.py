"""Property tests of every file loader (issue 11): any generated input either loads, with the
values the input says, or raises a ReftrajError; no other exception (TypeError, KeyError,
OverflowError, a Pinocchio error) gets out, and nothing is replaced or dropped silently.

Deterministic (``derandomize=True``) and small enough for CI; raise ``REFTRAJ_FUZZ_EXAMPLES``
in the environment for a longer run by hand
(``REFTRAJ_FUZZ_EXAMPLES=3000 pytest tests/test_fuzz_loaders.py``).
"""

from __future__ import annotations

import json
import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Callable
from decimal import Decimal
from pathlib import Path
from typing import Any, TypeVar

import pytest
import tomli_w
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from reftraj.errors import ReftrajError
from reftraj.limits import Limits
from reftraj.robot import DEFAULT_ACCEL_TIME, DEFAULT_JERK_TIME, Robot
from reftraj.scene import Box, Cylinder, Scene, Sphere

T = TypeVar("T")
TWO_LINK = Path(__file__).resolve().parent / "data" / "robots" / "two_link_continuous.urdf"
FUZZ = settings(
    max_examples=int(os.environ.get("REFTRAJ_FUZZ_EXAMPLES", "120")),
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)


def loads_or_refuses(load: Callable[[], T]) -> T | None:
    """``load()``, or None when it raises a ReftrajError; any other exception fails the test."""
    try:
        out = load()
    except ReftrajError:
        event("refused")  # --hypothesis-show-statistics shows how many of each
        return None
    event("loaded")
    return out


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("fuzz")


# Values a careless or hostile file may hold where a number is expected.
_JUNK = (
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(10**400), max_value=10**400),
    st.booleans(),
    st.text(max_size=8),
    st.sampled_from(["1e-1", "nan", "-inf", "0x10", "1,5", "", " ", "1 2", "010"]),
    st.lists(st.floats(-10, 10), max_size=3),
)
junk = st.one_of(*_JUNK, st.none())
toml_junk = st.one_of(*_JUNK)  # TOML has no null


def mostly(good: st.SearchStrategy[Any], bad: st.SearchStrategy[Any] = junk) -> Any:
    """``good`` three times in four, else ``bad`` (``one_of`` would flatten ``bad``'s own
    alternatives and draw mostly from them)."""
    return st.integers(0, 3).flatmap(lambda k: good if k else bad)


def real(x: Any) -> float | None:
    """The float a value stands for if it is a finite real number (not a bool), else None."""
    if isinstance(x, bool) or not isinstance(x, int | float):
        return None
    try:
        f = float(x)
    except OverflowError:
        return None
    exact = not isinstance(x, int) or int(f) == x  # no silent rounding of 2**53 + 1
    return f if math.isfinite(f) and exact else None


# ------------------------------------------------------------------------------------- URDF


def base_urdf() -> ET.Element:
    """The two-link test arm with both joints revolute and limited."""
    text = TWO_LINK.read_text(encoding="utf-8").replace('type="continuous"', 'type="revolute"')
    text = text.replace('<limit velocity="3.0"', '<limit lower="-2" upper="2" velocity="3.0"')
    return ET.fromstring(text)


def urdf_value() -> st.SearchStrategy[str]:
    number = st.floats(allow_nan=True, allow_infinity=True).map(repr)
    triple = st.lists(st.floats(-2, 2).map(repr), min_size=0, max_size=4).map(" ".join)
    return st.one_of(
        number, triple, st.text(max_size=10), st.sampled_from(["nan", "inf", "-1", "0", "1e400"])
    )


@st.composite
def mutated_urdf(draw: st.DrawFn) -> ET.Element:
    root = base_urdf()
    for _ in range(draw(st.integers(1, 3))):
        elements = list(root.iter())
        el = draw(st.sampled_from(elements))
        if draw(st.booleans()) and el.attrib:  # replace an attribute
            el.set(draw(st.sampled_from(sorted(el.attrib))), draw(urdf_value()))
        elif el is not root:  # drop an element
            parent = next(p for p in root.iter() if el in list(p))
            parent.remove(el)
    return root


@FUZZ
@given(root=mutated_urdf())
def test_fuzz_urdf(folder: Path, root: ET.Element) -> None:
    path = folder / "arm.urdf"
    ET.ElementTree(root).write(path)
    robot = loads_or_refuses(lambda: Robot.from_urdf(path))
    if robot is None:
        return
    moving = [j for j in root.findall("joint") if j.get("type") in ("revolute", "prismatic")]
    assert robot.joint_names == tuple(j.get("name") for j in moving)
    for i, joint in enumerate(moving):
        limit = joint.find("limit")
        assert limit is not None
        assert robot.limits.lower[i] == float(limit.get("lower", "0"))
        assert robot.limits.upper[i] == float(limit.get("upper", "0"))
        assert robot.limits.velocity[i] == float(limit.get("velocity", "nan"))
    # every collision element of the file is a shape of the model (none dropped)
    n_collision = sum(len(link.findall("collision")) for link in root.findall("link"))
    assert len(robot.collision_model.geometryObjects) == n_collision


# -------------------------------------------------------------------------------------- SRDF

LINKS = ("base", "arm", "hand")


@st.composite
def srdf_text(draw: st.DrawFn) -> str:
    root = ET.Element("robot", name="two_link")
    for _ in range(draw(st.integers(0, 4))):
        attrs = {}
        for key in ("link1", "link2", "reason"):
            if draw(st.integers(0, 5)):
                attrs[key] = draw(st.one_of(st.sampled_from(LINKS), st.text(max_size=6)))
        ET.SubElement(root, draw(st.sampled_from(["disable_collisions", "group"])), attrs)
    text = ET.tostring(root, encoding="unicode")
    if draw(st.integers(0, 9)) == 0:  # sometimes cut it short
        text = text[: draw(st.integers(0, len(text)))]
    return text


@FUZZ
@given(text=srdf_text())
def test_fuzz_srdf(folder: Path, text: str) -> None:
    urdf = folder / "srdf_arm.urdf"
    if not urdf.exists():
        ET.ElementTree(base_urdf()).write(urdf)
    srdf = folder / "arm.srdf"
    srdf.write_text(text, encoding="utf-8")
    robot = loads_or_refuses(lambda: Robot.from_urdf(urdf, srdf=srdf))
    if robot is None:
        return
    pairs = {
        tuple(sorted((el.get("link1", ""), el.get("link2", ""))))
        for el in ET.fromstring(text).iter("disable_collisions")
    }
    assert set(robot.disabled_pairs) == pairs
    assert all(a in LINKS and b in LINKS for a, b in pairs)
    # the arm and hand shapes are checked against each other unless the SRDF disabled them
    assert len(robot.collision_model.collisionPairs) == (0 if ("arm", "hand") in pairs else 1)


# ------------------------------------------------------------------------------ limits TOML

JOINTS = ("shoulder", "wrist_roll")
LIMIT_KEYS = ("lower", "upper", "velocity", "acceleration", "jerk")


@st.composite
def limits_table(draw: st.DrawFn) -> dict[str, Any]:
    keys = mostly(st.sampled_from(LIMIT_KEYS), st.sampled_from([f"{k}_deg" for k in LIMIT_KEYS]))
    keys = mostly(keys, st.text(max_size=6))
    value = mostly(st.floats(0.01, 500.0), toml_junk)
    joints = st.dictionaries(st.sampled_from(JOINTS), st.dictionaries(keys, value, max_size=2))
    return {"joints": draw(joints)}


def expected_limits(table: dict[str, Any], base: Limits) -> dict[str, list[float]] | None:
    """The limits the file asks for, or None if any value of it must be refused."""
    out = {k: list(getattr(base, k)) for k in LIMIT_KEYS}
    given: dict[str, set[str]] = {j: set() for j in JOINTS}
    for joint, entries in table["joints"].items():
        i = JOINTS.index(joint)
        for key, val in entries.items():
            name = key.removesuffix("_deg")
            x = real(val)
            if name not in LIMIT_KEYS or name in given[joint] or x is None:
                return None
            x = math.radians(x) if key.endswith("_deg") else x
            if name not in ("lower", "upper") and not x > 0:
                return None
            out[name][i] = x
            given[joint].add(name)
    for i, joint in enumerate(JOINTS):
        if "acceleration" not in given[joint]:
            out["acceleration"][i] = out["velocity"][i] / DEFAULT_ACCEL_TIME
        if "jerk" not in given[joint]:
            out["jerk"][i] = out["acceleration"][i] / DEFAULT_JERK_TIME
        lo, up = out["lower"][i], out["upper"][i]
        if not (abs(lo) < 1e10 and abs(up) < 1e10 and up > lo):
            return None
    return out


@FUZZ
@given(table=limits_table())
def test_fuzz_limits_file(folder: Path, table: dict[str, Any]) -> None:
    urdf = folder / "limits_arm.urdf"
    if not urdf.exists():
        ET.ElementTree(base_urdf()).write(urdf)
    base = Robot.from_urdf(urdf).limits
    path = folder / "limits.toml"
    path.write_text(tomli_w.dumps(table), encoding="utf-8")
    robot = loads_or_refuses(lambda: Robot.from_urdf(urdf, limits=path))
    want = expected_limits(table, base)
    if robot is None:
        assert want is None, f"refused a valid limits file {table}"
        return
    assert want is not None, f"loaded a limits file that should be refused: {table}"
    for key in LIMIT_KEYS:
        assert getattr(robot.limits, key).tolist() == pytest.approx(want[key], rel=1e-15), key


# --------------------------------------------------------------------------------- scenes

SHAPE_KEYS = {"box": ("size", 3), "sphere": ("radius", 1), "cylinder": ("radius", 1)}


def number_text(x: float) -> str:
    """An exact YAML spelling of ``x``: ``repr``, or an exponent without a dot (``44921875e-9``,
    which PyYAML's YAML 1.1 reads as a string), or with one (``44921875.0E-9``)."""
    sign, digits, exp = Decimal(repr(x)).as_tuple()
    mantissa = "-" * sign + "".join(map(str, digits))
    forms = (repr(x), f"{mantissa}e{exp}", f"{mantissa}.0E{exp}")
    return forms[int(abs(x) * 1000) % 3]


def yaml_value(v: Any) -> str:
    """``v`` in YAML flow syntax; finite floats in one of several number spellings."""
    if isinstance(v, float) and math.isfinite(v):
        return number_text(v)
    if isinstance(v, list):
        return "[" + ", ".join(yaml_value(x) for x in v) + "]"
    return json.dumps(v) if not isinstance(v, float) else {"nan": ".nan"}.get(repr(v), repr(v))


@st.composite
def moveit_object(draw: st.DrawFn) -> dict[str, Any]:
    kind = draw(st.sampled_from(["box", "sphere", "cylinder", 1, 2, 3, "BOX", True, "cone"]))
    n = {"box": 3, 1: 3, "BOX": 3, "sphere": 1, 2: 1}.get(kind, 2)  # type: ignore[call-overload]
    dims = draw(mostly(st.lists(st.floats(0.001, 5.0), min_size=n, max_size=n)))
    xyz = draw(mostly(st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3)))
    return {"type": kind, "dimensions": dims, "xyz": xyz}


def expected_moveit(obj: dict[str, Any]) -> tuple[Any, list[float]] | None:
    kind = obj["type"]
    if isinstance(kind, bool):
        return None
    name = {1: "box", 2: "sphere", 3: "cylinder"}.get(kind, str(kind).lower())  # type: ignore[call-overload]
    dims = obj["dimensions"]
    xyz = [0.0, 0.0, 0.0] if obj["xyz"] is None else obj["xyz"]  # position: null is the origin
    n = {"box": 3, "sphere": 1, "cylinder": 2}.get(name)
    if n is None or not isinstance(dims, list) or len(dims) != n:
        return None
    vals = [real(d) for d in dims]
    if not all(v is not None and v > 0 for v in vals):
        return None
    if not isinstance(xyz, list) or len(xyz) != 3 or any(real(x) is None for x in xyz):
        return None
    shape = {"box": lambda: Box(vals), "sphere": lambda: Sphere(vals[0])}.get(  # type: ignore[arg-type]
        name, lambda: Cylinder(radius=vals[1], length=vals[0])
    )()
    return shape, [float(x) for x in xyz]


@FUZZ
@given(objects=st.lists(moveit_object(), min_size=1, max_size=3))
def test_fuzz_moveit_yaml(folder: Path, objects: list[dict[str, Any]]) -> None:
    lines = ["world:", "  collision_objects:"]
    for k, obj in enumerate(objects):
        xyz = obj["xyz"]
        pos = (
            "{" + ", ".join(f"{a}: {yaml_value(v)}" for a, v in zip("xyz", xyz, strict=True)) + "}"
            if isinstance(xyz, list) and len(xyz) == 3
            else yaml_value(xyz)
        )
        lines.append(
            f"    - {{id: o{k}, primitives: [{{type: {yaml_value(obj['type']).strip(chr(34))},"
            f" dimensions: {yaml_value(obj['dimensions'])}}}],"
            f" primitive_poses: [{{position: {pos}}}]}}"
        )
    path = folder / "scene.yaml"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    scene = loads_or_refuses(lambda: Scene.from_file(path))
    wanted = [expected_moveit(o) for o in objects]
    if scene is None:
        assert None in wanted, f"refused a valid scene:\n{path.read_text()}"
        return
    assert None not in wanted, f"loaded a scene that should be refused:\n{path.read_text()}"
    for k, want in enumerate(wanted):
        assert want is not None
        obstacle = scene[f"o{k}"]
        assert obstacle.shape == want[0]
        assert obstacle.pose.position.tolist() == pytest.approx(want[1], abs=1e-15)


@pytest.mark.parametrize(
    ("name", "load"),
    [
        ("limits.toml", Limits.read_overrides),
        ("robot.toml", Robot.from_description),
        ("scene.toml", Scene.from_file),
        ("scene.yaml", Scene.from_file),
        ("arm.urdf", Robot.from_urdf),
    ],
)
@FUZZ
@given(text=st.text(max_size=80))
def test_fuzz_any_text(folder: Path, name: str, load: Callable[[Path], Any], text: str) -> None:
    path = folder / f"text_{name}"
    path.write_text(text, encoding="utf-8")
    loads_or_refuses(lambda: load(path))


@st.composite
def toml_obstacle(draw: st.DrawFn) -> dict[str, Any]:
    kind = draw(mostly(st.sampled_from(["box", "sphere", "cylinder", "capsule"]), toml_junk))
    name = draw(mostly(st.sampled_from(["a", "b", "c"]), st.sampled_from(["", " ", "a"])))
    entry: dict[str, Any] = {"name": name, "type": kind}
    good = {"size": st.lists(st.floats(0.001, 5.0), min_size=3, max_size=3)}
    good.update(radius=st.floats(0.001, 5.0), length=st.floats(0.001, 5.0))
    mine = {"box": ("size",), "sphere": ("radius",)}.get(str(kind), ("radius", "length"))
    for key in ("size", "radius", "length"):
        if (key in mine) != (draw(st.integers(0, 19)) == 0):  # sometimes missing or extra
            entry[key] = draw(mostly(good[key], toml_junk))
    entry["position"] = draw(mostly(st.lists(st.floats(-3, 3), min_size=3, max_size=3), toml_junk))
    return entry


def toml_valid(entries: list[dict[str, Any]]) -> bool:
    """Whether the scene file the entries make must load (else it must be refused)."""
    names: set[str] = set()
    keys = {"box": ("size",), "sphere": ("radius",), "cylinder": ("radius", "length")}
    keys["capsule"] = keys["cylinder"]
    for e in entries:
        kind = e["type"]
        if not isinstance(kind, str) or kind not in keys or not e["name"].strip():
            return False
        if e["name"] in names:
            return False
        names.add(e["name"])
        if set(e) - {"name", "type", "position", *keys[kind]} or any(
            k not in e for k in keys[kind]
        ):
            return False
        pos = e["position"]
        if not isinstance(pos, list) or len(pos) != 3 or any(real(x) is None for x in pos):
            return False
        values = e["size"] if kind == "box" else [e[k] for k in keys[kind]]
        if not isinstance(values, list) or len(values) != (3 if kind == "box" else len(keys[kind])):
            return False
        if not all((v := real(x)) is not None and v > 0 for x in values):
            return False
    return True


@FUZZ
@given(entries=st.lists(toml_obstacle(), min_size=1, max_size=2))
def test_fuzz_toml_scene(folder: Path, entries: list[dict[str, Any]]) -> None:
    path = folder / "scene.toml"
    path.write_text(tomli_w.dumps({"name": "fuzz", "obstacle": entries}), encoding="utf-8")
    scene = loads_or_refuses(lambda: Scene.from_file(path))
    if scene is None:
        assert not toml_valid(entries), f"refused a valid scene {entries}"
        return
    assert toml_valid(entries), f"loaded a scene that should be refused {entries}"
    for obstacle, entry in zip(scene, entries, strict=True):
        assert obstacle.name == entry["name"]
        for key in ("size", "radius", "length"):
            if key in entry:
                got = getattr(obstacle.shape, key)
                assert (list(got) if isinstance(got, tuple) else got) == entry[key]
        assert obstacle.pose.position.tolist() == [float(x) for x in entry["position"]]
