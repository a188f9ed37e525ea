"""Bad input to the loaders (limits files, URDF, locked joints, SRDF, robot.toml, scene files):
each is refused with a ReftrajError naming the file, the key and the value, or loads exactly
as written; nothing is replaced by a default or dropped silently (issue 11)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from reftraj.errors import ConfigError, RobotError, SceneError
from reftraj.limits import as_vector
from reftraj.robot import Robot
from reftraj.scene import Box, Scene

MELFA = Path(__file__).resolve().parents[1] / "robots" / "melfa_rv4frl"
TWO_LINK = Path(__file__).resolve().parent / "data" / "robots" / "two_link_continuous.urdf"
BIG = "1" + "0" * 400  # a 400-digit integer: float() raises OverflowError


def write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def two_link(tmp_path: Path, old: str = "", new: str = "") -> Path:
    """The two-link test arm with both joints revolute (the wrist limited to [-2, 2] rad),
    with ``old`` replaced by ``new`` once."""
    text = TWO_LINK.read_text(encoding="utf-8").replace('type="continuous"', 'type="revolute"')
    text = text.replace('<limit velocity="3.0"', '<limit lower="-2" upper="2" velocity="3.0"')
    if old:
        assert old in text
        text = text.replace(old, new, 1)
    return write(tmp_path / "arm.urdf", text)


# ------------------------------------------------------------------------------ limits files


@pytest.mark.parametrize("key", ["acceleration", "jerk"])
@pytest.mark.parametrize(
    ("value", "why"),
    [
        ("nan", "NaN or infinite"),  # used to be replaced by the default silently
        ("inf", "NaN or infinite"),
        ("-inf", "NaN or infinite"),
        ("-1.0", "must be > 0"),
        ("0", "must be > 0"),
        ('"fast"', "not a string"),
        ("true", "not a boolean"),
        (BIG, "too large for a float"),  # used to raise OverflowError
        ("[1.0, 2.0]", "not a list"),
    ],
)
def test_bad_limit_value_names_file_key_and_joint(
    tmp_path: Path, key: str, value: str, why: str
) -> None:
    path = write(tmp_path / "limits.toml", f"[joints.J2]\n{key} = {value}\n")
    with pytest.raises(RobotError, match=why) as err:
        Robot.from_urdf(MELFA / "rv4frl.urdf", limits=path)
    msg = str(err.value)
    assert str(path) in msg and f"joints.J2.{key}" in msg and "joint 'J2'" in msg


def test_limit_given_in_radians_and_degrees_is_refused(tmp_path: Path) -> None:
    path = write(tmp_path / "limits.toml", "[joints.J1]\nvelocity = 2.0\nvelocity_deg = 90\n")
    with pytest.raises(RobotError, match=r"joints\.J1\.velocity_deg.*velocity limit twice"):
        Robot.from_urdf(MELFA / "rv4frl.urdf", limits=path)


def test_limits_crossing_the_urdf_name_both_files(tmp_path: Path) -> None:
    path = write(tmp_path / "limits.toml", "[joints.J2]\nlower = 3.0\n")
    with pytest.raises(RobotError, match="upper position limit") as err:
        Robot.from_urdf(MELFA / "rv4frl.urdf", limits=path)
    assert str(path) in str(err.value) and "rv4frl.urdf" in str(err.value)


# ------------------------------------------------------------------------------------- URDF


@pytest.mark.parametrize(
    ("old", "new", "match"),
    [
        ('lower="-1.5"', 'lower="nan"', r"joint 'shoulder': <limit> lower .*'nan'"),
        ('upper="1.5"', 'upper="inf"', r"joint 'shoulder': <limit> upper .*'inf'"),
        ('velocity="2.0"', 'velocity="-2"', r"joint 'shoulder': <limit> velocity .*>= 0.*'-2'"),
        ('velocity="2.0"', 'velocity="1e400"', r"<limit> velocity .*'1e400'"),
        ('velocity="2.0"', "", r"joint 'shoulder': <limit> velocity .*missing"),
        ('xyz="0 1 0"', 'xyz="0 0 0"', r"joint 'shoulder': <axis> xyz must be a non-zero"),
        ('xyz="0 0 0.1"', 'xyz="0 0 0.1" rpy="nan 0 0"', r"<origin> rpy must be 3 finite"),
        ('<parent link="base"/>', '<parent link="bse"/>', r"<parent link=...> .*'bse'"),
        ('name="shoulder"', 'name=""', "has no name"),
    ],
)
def test_bad_urdf_values_name_the_element(tmp_path: Path, old: str, new: str, match: str) -> None:
    path = two_link(tmp_path, old, new)
    with pytest.raises(RobotError, match=match) as err:
        Robot.from_urdf(path)
    assert str(path) in str(err.value)


@pytest.mark.parametrize(
    ("old", "new", "match"),
    [
        ('size="0.04 0.04 0.3"', 'size="nan 0.04 0.3"', r"link 'arm' <collision>: <box> size"),
        ('size="0.04 0.04 0.3"', 'size="-1 0.04 0.3"', r"<box> size must be 3 .*\(> 0\)"),
        ('radius="0.03"', 'radius="x"', r"link 'hand' <collision>: <sphere> radius"),
        ('<box size="0.04 0.04 0.3"/>', '<capsule radius="0.02" length="0.3"/>', "no capsule"),
        ('<box size="0.04 0.04 0.3"/>', "", r"exactly one of box, sphere, cylinder, mesh"),
    ],
)
def test_collision_shapes_urdfdom_would_drop_are_refused(
    tmp_path: Path, old: str, new: str, match: str
) -> None:
    # urdfdom skips a collision element it cannot parse (and Pinocchio loads the robot
    # without it), or takes a negative size: both would check collisions against another arm
    path = two_link(tmp_path, old, new)
    with pytest.raises(RobotError, match=match):
        Robot.from_urdf(path)


def test_continuous_joint_without_limit_needs_a_velocity(tmp_path: Path) -> None:
    text = TWO_LINK.read_text(encoding="utf-8").replace('<limit velocity="3.0" effort="5"/>', "")
    path = write(tmp_path / "arm.urdf", text)
    # used to invent a 1 rad/s velocity limit; now the limits file must give one
    with pytest.raises(RobotError, match=r"joint 'wrist_roll' has velocity limit 0\.0"):
        Robot.from_urdf(path, continuous_limits=(-1.0, 1.0))
    limits = write(tmp_path / "limits.toml", "[joints.wrist_roll]\nvelocity = 2.5\n")
    robot = Robot.from_urdf(path, limits=limits, continuous_limits=(-1.0, 1.0))
    assert robot.limits.velocity.tolist() == [2.0, 2.5]


@pytest.mark.parametrize("bad", [("a", 1.0), (0.0, int(BIG)), (True, 2.0), (1.0,)])
def test_bad_continuous_limits(bad: tuple) -> None:
    with pytest.raises(RobotError, match="continuous_limits"):  # ValueError, OverflowError
        Robot.from_urdf(TWO_LINK, continuous_limits=bad)


# ----------------------------------------------------------------------------- locked joints


@pytest.mark.parametrize("value", [math.nan, math.inf, 2.5, -3.0, "0.1", True, int(BIG), None])
def test_bad_locked_joint_value_names_joint_value_and_range(tmp_path: Path, value: object) -> None:
    with pytest.raises(RobotError, match=r"locked joint 'wrist_roll' = .* range \[-2, 2\]"):
        Robot.from_urdf(two_link(tmp_path), locked_joints={"wrist_roll": value})


def test_locked_joint_within_range_is_used(tmp_path: Path) -> None:
    robot = Robot.from_urdf(two_link(tmp_path), locked_joints={"shoulder": 0.5})
    assert robot.joint_names == ("wrist_roll",)
    z = 0.1 + 0.3 * math.cos(0.5)  # the hand sits 0.3 m along the tilted arm
    assert robot.frame_position([0.0], "hand")[2] == pytest.approx(z, abs=1e-12)


# -------------------------------------------------------------------------------------- SRDF


def test_srdf_pair_naming_an_unknown_link_is_refused(tmp_path: Path) -> None:
    text = (MELFA / "rv4frl.srdf").read_text(encoding="utf-8")
    bad = text.replace('link2="link4" reason="Always"', 'link2="lnk4" reason="Always"')
    path = write(tmp_path / "typo.srdf", bad)
    with pytest.raises(RobotError, match=r"\('link2', 'lnk4'\).*links are \['base_link'") as err:
        Robot.from_urdf(MELFA / "rv4frl.urdf", srdf=path)
    assert str(path) in str(err.value)


# -------------------------------------------------------------------------------- robot.toml


@pytest.mark.parametrize(
    ("line", "match"),
    [
        ('cylinders_as_capsules = "no"', r"cylinders_as_capsules = 'no' must be true or false"),
        ("cylinder_as_capsules = true", r"unknown keys \['cylinder_as_capsules'\]"),
        ("tcp_frame = 5", "tcp_frame = 5 must be a non-empty string"),
        ("[limit_profiles]\nfast = 3", "limit_profiles = .* must be a table of file names"),
    ],
)
def test_bad_robot_description(tmp_path: Path, line: str, match: str) -> None:
    path = write(tmp_path / "robot.toml", f'urdf = "{MELFA / "rv4frl.urdf"}"\n{line}\n')
    with pytest.raises(RobotError, match=match) as err:
        Robot.from_description(path)
    assert str(path) in str(err.value)


def test_robot_description_urdf_not_a_string(tmp_path: Path) -> None:
    path = write(tmp_path / "robot.toml", "urdf = 5\n")
    with pytest.raises(RobotError, match="urdf = 5 must be a non-empty string"):  # was a TypeError
        Robot.from_description(path)


# ---------------------------------------------------------------------------- MoveIt scenes


def moveit_yaml(tmp_path: Path, prim_type: str = "box", dims: str = "[1, 1, 1]", **extra) -> Path:
    lines = [
        "collision_objects:",
        "  - id: a",
        f"    primitives: [{{type: {prim_type}, dimensions: {dims}}}]",
        *(f"    {k}: {v}" for k, v in extra.items()),
    ]
    return write(tmp_path / "scene.yaml", "\n".join(lines) + "\n")


@pytest.mark.parametrize("key", ["type", "operation"])
def test_yaml_boolean_enum_is_refused(tmp_path: Path, key: str) -> None:
    # True == 1: `type: true` was read as a box, `operation: true` as REMOVE
    path = moveit_yaml(tmp_path, **({"prim_type": "true"} if key == "type" else {key: "true"}))
    with pytest.raises(SceneError, match=f"{key} must be a name or a number, got the boolean"):
        Scene.from_file(path)


def test_yaml_exponent_without_dot_is_a_number(tmp_path: Path) -> None:
    path = moveit_yaml(tmp_path, dims="[1e-1, 2E0, 3e+0]", pose="{position: {x: 5e-1, y: 0, z: 0}}")
    obstacle = Scene.from_file(path)["a"]
    assert obstacle.shape == Box((0.1, 2.0, 3.0))
    assert obstacle.pose.position.tolist() == [0.5, 0.0, 0.0]


def test_yaml_12_strings_and_integers(tmp_path: Path) -> None:
    text = "collision_objects:\n  - id: no\n    primitives: [{type: sphere, dimensions: [010]}]\n"
    scene = Scene.from_file(write(tmp_path / "s.yaml", text))
    assert scene.names == ("no",)  # YAML 1.1 made it False
    assert scene["no"].shape.radius == 10.0  # YAML 1.1 made it octal 8


def test_yaml_duplicate_key_is_refused(tmp_path: Path) -> None:
    path = moveit_yaml(tmp_path, primitive_poses="[{position: {x: 1, x: 2, y: 0, z: 0}}]")
    with pytest.raises(SceneError, match=r"(?s)not valid YAML.*found the key 'x' twice"):
        Scene.from_file(path)


def test_string_number_in_a_parsed_dict_says_why() -> None:
    data = yaml.safe_load(
        "collision_objects: [{id: a, primitives: [{type: box, dimensions: [1e-1, 1, 1]}]}]"
    )
    with pytest.raises(
        SceneError, match=r"entry 0 is a string\); '1e-1' is text because YAML 1\.1"
    ):
        Scene.from_moveit_dict(data)


@pytest.mark.parametrize(
    ("fields", "match"),
    [
        ({"dims": f"[{BIG}, 1, 1]"}, r"box dimensions .*entry 0 is an integer too large"),
        ({"pose": f"{{position: {{x: {BIG}, y: 0, z: 0}}}}"}, r"pose: position .*too large"),
        ({"dims": "[.nan, 1, 1]"}, r"box dimensions .*NaN or infinite"),
        ({"pose": "{orientation: {x: 0, y: 0, z: 0, w: .inf}}"}, r"pose: quat_xyzw .*NaN"),
        ({"dims": "[true, 1, 1]"}, r"box dimensions .*entry 0 is a boolean"),
        ({"primitive_poses": "5"}, r"'primitive_poses' must be a list, got 5"),
    ],
)
def test_bad_yaml_numbers(tmp_path: Path, fields: dict, match: str) -> None:
    path = moveit_yaml(tmp_path, **fields)
    with pytest.raises(SceneError, match=match) as err:
        Scene.from_file(path)
    assert str(err.value).startswith(f"scene file {path}: collision object 'a': ")


def test_yaml_primitives_not_a_list(tmp_path: Path) -> None:
    path = write(tmp_path / "s.yaml", "collision_objects: [{id: a, primitives: 5}]\n")
    with pytest.raises(SceneError, match=r"non-empty 'primitives' list, got 5"):  # a TypeError
        Scene.from_file(path)


# ------------------------------------------------------------------------------ TOML scenes


@pytest.mark.parametrize(
    ("body", "match"),
    [
        (f'type = "box"\nsize = [{BIG}, 1, 1]', r"box size .*entry 0 is an integer too large"),
        (f'type = "sphere"\nradius = {BIG}', r"sphere radius .*too large for a float"),
        (f'type = "sphere"\nradius = 1\nposition = [0, {BIG}, 0]', r"position .*entry 1"),
        ('type = "sphere"\nradius = 1\nrpy_deg = [0, inf, 0]', r"rpy_deg .*NaN or infinite"),
        ('type = "box"\nsize = [1, true, 1]', r"box size .*entry 1 is a boolean"),
        ('type = "sphere"\nradius = 9007199254740993', "an integer a float cannot hold exactly"),
    ],
)
def test_bad_toml_scene_numbers(tmp_path: Path, body: str, match: str) -> None:
    path = write(tmp_path / "s.toml", f'[[obstacle]]\nname = "o"\n{body}\n')
    with pytest.raises(SceneError, match=match) as err:
        Scene.from_file(path)
    assert str(err.value).startswith(f"scene file {path}: obstacle 'o': ")


# --------------------------------------------------------------------------------- as_vector


@pytest.mark.parametrize(
    "value",
    [[True, False], ["1.5", "2"], [1j, 2.0], [int(BIG), 1.0], np.array([1, None], dtype=object)],
)
def test_as_vector_refuses_what_it_would_convert(value: object) -> None:
    with pytest.raises(ConfigError, match=r"x must be real finite numbers \(int or float\)"):
        as_vector(value, 2, "x")


def test_a_toml_file_that_is_not_utf8_is_named(tmp_path: Path) -> None:
    from reftraj._io import read_toml

    bad = tmp_path / "limits.toml"
    bad.write_bytes(b'name = "\xff\xfe"\n')
    with pytest.raises(ConfigError, match=r"limits.toml is not UTF-8 text"):
        read_toml(bad)
