"""Robots derived without a URDF: tools, joint-limit overrides, locked joints (issue #10).

The UR5 of example-robot-data: its ``tool0`` frame is carried by ``wrist_3_joint`` together
with ``wrist_3_link`` and ``ee_link`` (a small box at the flange); ``wrist_3_link``'s own frame
has its z axis across the wrist, so a tool mounted there overlaps ``wrist_2_link`` whatever the
configuration.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from reftraj import Box, CollisionChecker, Obstacle, Pose, Robot, Scene, Tool
from reftraj.errors import ReftrajError, RobotError

Q = np.array([0.0, -1.57, 1.57, -1.57, -1.57, 0.0])  # a collision-free UR5 configuration


def raw_collisions(robot: Robot, geom: str, others: list[str], q: np.ndarray) -> list[bool]:
    """Whether geometry ``geom`` touches each of ``others`` at ``q``, whatever the pairs."""
    cm = robot.collision_model.copy()
    cm.removeAllCollisionPairs()
    gi = cm.getGeometryId(geom)
    for name in others:
        cm.addCollisionPair(pin.CollisionPair(cm.getGeometryId(name), gi))
    gd = pin.GeometryData(cm)
    pin.computeCollisions(robot.model, robot.model.createData(), cm, gd, q, False)
    return [r.isCollision() for r in gd.collisionResults]


# ------------------------------------------------------------------------------------ tools


def test_tool_adds_a_tcp_at_its_tip_and_leaves_the_robot_alone(ur5: Robot) -> None:
    n_geoms, n_pairs = ur5.collision_model.ngeoms, len(ur5.collision_model.collisionPairs)
    robot = ur5.with_tool(Tool(length=0.15, radius=0.03))
    assert robot.tcp_frame == "tool_tcp" and ur5.tcp_frame == "tool0"
    flange = robot.frame_pose(Q, "tool0")
    tip = robot.frame_pose(Q)
    np.testing.assert_allclose(
        tip.translation, flange.translation + 0.15 * flange.rotation[:, 2], atol=1e-12
    )
    np.testing.assert_allclose(tip.rotation, flange.rotation, atol=1e-12)
    assert (
        ur5.collision_model.ngeoms == n_geoms and len(ur5.collision_model.collisionPairs) == n_pairs
    )
    assert robot.collision_model.ngeoms == n_geoms + 1
    assert [t.name for t in robot.tools] == ["tool"] and ur5.tools == ()
    assert robot.describe()["tools"][0]["length"] == 0.15
    # a tcp offset of the user's: 5 cm to the side, turned 90 degrees about z
    offset = Pose.from_xyz_rpy([0.05, 0.0, 0.1], [0.0, 0.0, math.pi / 2])
    side = ur5.with_tool(Tool(name="gun", length=0.1, tcp_offset=offset))
    expected = flange.act(offset.to_se3())
    got = side.frame_pose(Q)
    np.testing.assert_allclose(got.translation, expected.translation, atol=1e-12)
    np.testing.assert_allclose(got.rotation, expected.rotation, atol=1e-12)


def test_tool_is_not_checked_against_the_link_it_is_mounted_on(ur5: Robot) -> None:
    robot = ur5.with_tool(Tool(parent_frame="ee_link", length=0.1, radius=0.05))
    # the tool overlaps the wrist's last link and the flange box it is bolted to ...
    assert raw_collisions(robot, "tool_0", ["wrist_3_link_0", "ee_link_0"], Q) == [True, True]
    checker = CollisionChecker(robot)
    assert not checker.in_collision(Q)  # ... which is no collision
    tool_pairs = {b if a == "tool_0" else a for a, b in checker.pair_names if "tool_0" in (a, b)}
    assert not tool_pairs & {"wrist_3_link_0", "ee_link_0"}
    assert {"base_link_0", "shoulder_link_0", "upper_arm_link_0", "forearm_link_0"} <= tool_pairs


def test_tool_touching_a_link_in_every_configuration_is_not_checked_against_it(
    ur5: Robot,
) -> None:
    robot = ur5.with_tool(Tool(name="w", parent_frame="wrist_3_link", length=0.2, radius=0.04))
    assert raw_collisions(robot, "w_0", ["wrist_2_link_0"], Q) == [True]
    assert robot.disabled_pairs - ur5.disabled_pairs == {("w", "wrist_2_link")}
    checker = CollisionChecker(robot)
    assert not checker.in_collision(Q)
    assert ("wrist_2_link_0", "w_0") not in checker.pair_names
    assert ("forearm_link_0", "w_0") in checker.pair_names


def test_tool_collides_with_obstacles_and_the_arm(ur5: Robot) -> None:
    robot = ur5.with_tool(Tool(length=0.3, radius=0.02))
    tip = robot.frame_position(Q)
    box = Scene([Obstacle("box", Box((0.05, 0.05, 0.05)), Pose(tip))])
    assert not CollisionChecker(ur5, box).in_collision(Q)  # the bare arm does not reach it
    assert CollisionChecker(robot, box).colliding_pairs(Q) == [("tool_0", "box")]
    # a long tool folds into the arm in some configurations
    long = CollisionChecker(ur5.with_tool(Tool(length=0.6, radius=0.03)))
    hits = {
        pair
        for q in ur5.random_configurations(np.random.default_rng(0), 300)
        for pair in long.colliding_pairs(q)
        if "tool_0" in pair
    }
    assert hits, "a 0.6 m tool never touched the arm in 300 configurations"


def test_tool_survives_locking_and_limits(ur5: Robot) -> None:
    robot = ur5.with_tool(Tool(length=0.15)).with_locked_joints({"wrist_3_joint": 0.3})
    robot = robot.with_joint_limits({"elbow_joint": {"upper": 2.0}})
    assert robot.nq == 5 and robot.tcp_frame == "tool_tcp" and robot.limits.upper[2] == 2.0
    full = ur5.with_tool(Tool(length=0.15))
    q6 = np.append(Q[:5], 0.3)
    np.testing.assert_allclose(robot.frame_position(Q[:5]), full.frame_position(q6), atol=1e-12)
    assert any("tool_0" in p for p in CollisionChecker(robot).pair_names)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"shape": "cone"}, r"shape must be one of \['cylinder', 'capsule', 'box'\], got 'cone'"),
        ({"length": -0.1}, r"length must be a positive finite number \[m\], got -0.1"),
        ({"radius": math.nan}, "radius must be a positive finite number"),
        ({"length": True}, r"length .* \(a boolean\)"),
        ({"size": (0.1, 0.1, 0.1)}, "size is for a box"),
        ({"shape": "box", "size": (0.1, 0.0, 0.1)}, r"size must be 3 numbers > 0"),
        ({"shape": "box", "size": (0.1, 0.1)}, r"size must have shape \(3,\)"),
        ({"shape": "capsule", "length": 0.03, "radius": 0.02}, "at least twice its radius"),
        ({"name": " "}, "tool name must be a non-empty string"),
        ({"parent_frame": 3}, "parent_frame must be a frame name"),
        ({"tcp_offset": (0.0, 0.1)}, r"tcp_offset must have shape \(3,\)"),
    ],
)
def test_bad_tool_is_refused_naming_the_argument(kwargs: dict, match: str) -> None:
    with pytest.raises(RobotError, match=match):
        Tool(**kwargs)


@pytest.mark.parametrize(
    ("tool", "kwargs", "match"),
    [
        (Tool(name="tool0"), {}, r"already has a frame named 'tool0'"),
        (Tool(name="b"), {}, r"already has a frame named 'b_tcp'"),
        (Tool(parent_frame="flange"), {}, r"parent_frame 'flange' is not a frame.*'tool0'"),
        (Tool(parent_frame="base_link"), {}, "fixed to the robot's base"),
        (Tool(), {"samples": 0}, "samples must be an int >= 1"),
    ],
)
def test_bad_mounting_is_refused(ur5: Robot, tool: Tool, kwargs: dict, match: str) -> None:
    robot = ur5.with_tool(Tool(name="b_tcp"))  # frames b_tcp and b_tcp_tcp
    with pytest.raises(RobotError, match=match):
        robot.with_tool(tool, **kwargs)


def test_two_tools_and_a_tool_on_a_tool(ur5: Robot) -> None:
    one = ur5.with_tool(Tool(name="a", length=0.1))
    two = one.with_tool(Tool(name="b", length=0.05, radius=0.01))  # mounted on a_tcp
    assert two.tcp_frame == "b_tcp" and [t.name for t in two.tools] == ["a", "b"]
    flange = two.frame_pose(Q, "tool0")
    np.testing.assert_allclose(
        two.frame_position(Q), flange.translation + 0.15 * flange.rotation[:, 2], atol=1e-12
    )
    assert not CollisionChecker(two).in_collision(Q)  # a and b are bolted together


# ------------------------------------------------------------------------ joint limit overrides


def test_joint_limits_tightened_in_radians_and_degrees(ur5: Robot) -> None:
    robot = ur5.with_joint_limits(
        {
            "shoulder_pan_joint": {"lower_deg": -90, "upper_deg": 90, "velocity": 1.0},
            "wrist_3_joint": {"acceleration": 100.0, "jerk": 5000.0},
        }
    )
    np.testing.assert_allclose(robot.limits.lower[0], -math.pi / 2)
    np.testing.assert_allclose(robot.limits.upper[0], math.pi / 2)
    assert robot.limits.velocity[0] == 1.0 and robot.limits.acceleration[0] == pytest.approx(
        3.15 / 0.2
    )  # the acceleration is not rescaled with the velocity
    assert robot.limits.acceleration[5] == 100.0 and robot.limits.jerk[5] == 5000.0
    assert robot.model is ur5.model and ur5.limits.velocity[0] == 3.15
    assert robot.loaded_limits is ur5.loaded_limits
    # a second override may widen back up to the loaded limits, not beyond
    back = robot.with_joint_limits({"shoulder_pan_joint": {"velocity": 3.15}})
    assert back.limits.velocity[0] == 3.15


@pytest.mark.parametrize(
    ("overrides", "match"),
    [
        ({"elbow": {"lower": 0.0}}, r"names joints \['elbow'\] that the model lacks; joints are"),
        ({"elbow_joint": {"lowr": 0.0}}, r"elbow_joint.lowr = 0.0 is not a known numeric limit"),
        ({"elbow_joint": {"lower": -7.0}}, r"elbow_joint.lower = -7 widens .* >= -3.14159"),
        ({"elbow_joint": {"upper_deg": 200}}, r"elbow_joint.upper = 3.49066 widens"),
        ({"elbow_joint": {"velocity": 4.0}}, r"elbow_joint.velocity = 4 widens .* <= 3.15"),
        ({"elbow_joint": {"lower": 1.0, "upper": 0.5}}, "upper position limit 0.5 must exceed"),
        ({"elbow_joint": {"jerk": 0.0}}, "jerk limit of joint 'elbow_joint' must be > 0"),
        ({"elbow_joint": {"acceleration": math.inf}}, "must be a finite number, not NaN"),
        ({"elbow_joint": {"velocity": True}}, "must be a finite number, not a boolean"),
        ({"elbow_joint": 3.0}, r"\[elbow_joint\] must be a table"),
        ([("elbow_joint", {})], "must map joint names to tables"),
    ],
)
def test_bad_joint_limit_overrides_name_the_joint_and_key(
    ur5: Robot, overrides: object, match: str
) -> None:
    with pytest.raises(RobotError, match=match) as err:
        ur5.with_joint_limits(overrides)  # type: ignore[arg-type]
    assert err.value.input == "joint_limits"


# ----------------------------------------------------------------------------- locked joints


def test_locked_joints_leave_the_configuration(ur5: Robot) -> None:
    tight = ur5.with_joint_limits({"wrist_1_joint": {"velocity": 2.0}})
    robot = tight.with_locked_joints({"wrist_2_joint": -1.57, "shoulder_pan_joint": 0.0})
    assert robot.joint_names == (
        "shoulder_lift_joint",
        "elbow_joint",
        "wrist_1_joint",
        "wrist_3_joint",
    )
    assert robot.locked == {"wrist_2_joint": -1.57, "shoulder_pan_joint": 0.0}
    assert robot.limits.velocity.tolist() == [3.15, 3.15, 2.0, 3.2]  # the override is kept
    np.testing.assert_allclose(
        robot.frame_position(Q[[1, 2, 3, 5]]), ur5.frame_position(Q), atol=1e-12
    )
    # links now rigidly attached are no longer a pair
    objs = robot.collision_model.geometryObjects
    assert all(
        objs[p.first].parentJoint != objs[p.second].parentJoint
        for p in robot.collision_model.collisionPairs
    )
    assert ur5.nq == 6 and robot.with_locked_joints({}).nq == 4


@pytest.mark.parametrize(
    ("locked", "match"),
    [
        ({"elbow": 0.0}, r"locked joint 'elbow' is not in the model; joints are"),
        ({"elbow_joint": 3.5}, r"locked joint 'elbow_joint' = 3.5 .* range \[-3.14159, 3.14159\]"),
        ({"elbow_joint": "0"}, r"locked joint 'elbow_joint' = '0' must be a finite number"),
        ({"shoulder_pan_joint": 2.0}, r"range \[-1, 1\]"),  # the tightened range
        (dict.fromkeys(("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
                        "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"), 0.0),
         "would leave no movable joint"),
    ],
)  # fmt: skip
def test_bad_locked_joints(ur5: Robot, locked: dict, match: str) -> None:
    robot = ur5.with_joint_limits({"shoulder_pan_joint": {"lower": -1.0, "upper": 1.0}})
    with pytest.raises(RobotError, match=match):
        robot.with_locked_joints(locked)


def test_derived_robot_errors_are_reftraj_errors(ur5: Robot) -> None:
    for call in (
        lambda: ur5.with_tool("tool"),  # type: ignore[arg-type]
        lambda: ur5.with_locked_joints([("elbow_joint", 0.0)]),  # type: ignore[arg-type]
    ):
        with pytest.raises(ReftrajError):
            call()


def test_visual_geometry_is_read_on_first_use() -> None:
    robot = Robot.load("panda")  # its visual meshes are most of the loading time
    assert not isinstance(robot._visual, pin.GeometryModel)
    tooled = robot.with_tool(Tool(length=0.05)).with_locked_joints({"panda_joint7": 0.0})
    visual = tooled.visual_model
    assert visual is tooled.visual_model  # read once
    names = [g.name for g in visual.geometryObjects]
    assert names[-1] == "tool_0" and "panda_link0_0" in names
    assert not isinstance(robot._visual, pin.GeometryModel)  # the parent's untouched
    assert robot.visual_model.ngeoms == visual.ngeoms - 1


def test_with_tcp_frame_keeps_tools_and_locks(ur5: Robot) -> None:
    robot = ur5.with_tool(Tool(length=0.1)).with_locked_joints({"wrist_3_joint": 0.0})
    flange = robot.with_tcp_frame("tool0")
    assert flange.tcp_frame == "tool0" and flange.tools == robot.tools
    assert flange.locked == robot.locked and flange.model is robot.model
    with pytest.raises(RobotError, match="tcp frame 'tool9' not in the model"):
        robot.with_tcp_frame("tool9")
