"""Tests for reftraj.robot: loading by name and from files, forward kinematics, randomness.

The forward-kinematics table is FACTS.md's (the paper's joint angles on the MELFA RV-4FRL),
checked to 2 mm in position and 0.05 in tool-axis direction (norm of the difference of unit
vectors).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from reftraj.errors import ConfigError, ReftrajError, RobotError, UnknownNameError
from reftraj.robot import Robot, available_robots

ROBOT_DATA = Path(__file__).parent / "data" / "robots"  # small test robot files
MELFA_DIR = Path(__file__).resolve().parents[1] / "robots" / "melfa_rv4frl"

POS_TOL = 0.002  # [m]
AXIS_TOL = 0.05  # norm of the difference of unit vectors
DOWN = (0.0, 0.0, -1.0)
MINUS_Y = (0.0, -1.0, 0.0)

#: pose name -> (angles [deg], flange position [m], tool axis); FACTS.md.
FK_TABLE = {
    "start": ((0, 8, 131, 0, 41, 180), (0.301, 0.000, 0.352), DOWN),
    "BL": ((-52, 59, 106, -141, 78, 170), (0.247, -0.401, 0.199), MINUS_Y),
    "ML": ((-52, 28, 111, -134, 60, 152), (0.247, -0.403, 0.405), MINUS_Y),
    "TL": ((-52, 13, 95, -111, 42, 117), (0.248, -0.403, 0.596), MINUS_Y),
    "BR": ((-128, 59, 106, 141, 78, 190), (-0.247, -0.401, 0.199), MINUS_Y),
    "MR": ((-128, 28, 111, 134, 60, 208), (-0.247, -0.403, 0.405), MINUS_Y),
    "TR": ((-128, 13, 95, 111, 42, 243), (-0.248, -0.403, 0.596), MINUS_Y),
    "OC start": ((-47, -8, 113, 0, 75, -138), (0.200, -0.215, 0.534), DOWN),
    "OC goal": ((-90, -1, 138, -180, 46, 88), (0.000, -0.345, 0.448), MINUS_Y),
}


# ------------------------------------------------------------------------ forward kinematics


@pytest.mark.parametrize("pose", list(FK_TABLE))
def test_flange_forward_kinematics_matches_paper_table(melfa: Robot, pose: str) -> None:
    angles, position, axis = FK_TABLE[pose]
    flange = melfa.frame_pose(np.radians(angles), "flange")
    np.testing.assert_allclose(flange.translation, position, atol=POS_TOL)
    tool_axis = np.asarray(flange.rotation)[:, 2]
    assert np.linalg.norm(tool_axis - np.asarray(axis)) < AXIS_TOL, tool_axis


@pytest.mark.parametrize("pose", list(FK_TABLE))
def test_tcp_is_015_m_along_flange_z(melfa: Robot, pose: str) -> None:
    q = np.radians(FK_TABLE[pose][0])
    flange = melfa.frame_pose(q, "flange")
    tcp = melfa.frame_pose(q, "tcp")
    assert melfa.tcp_frame == "tcp"
    expected = flange.translation + 0.15 * np.asarray(flange.rotation)[:, 2]
    np.testing.assert_allclose(tcp.translation, expected, atol=1e-9)
    np.testing.assert_allclose(tcp.rotation, flange.rotation, atol=1e-12)
    # the default frame is the tcp
    np.testing.assert_allclose(melfa.frame_position(q), tcp.translation, atol=0)


def test_frame_positions_batch_matches_single(melfa: Robot) -> None:
    qs = np.radians([v[0] for v in FK_TABLE.values()])
    batch = melfa.frame_positions(qs, "flange")
    single = np.array([melfa.frame_position(q, "flange") for q in qs])
    np.testing.assert_allclose(batch, single, atol=1e-12)
    with pytest.raises(ConfigError, match="qs"):
        melfa.frame_positions(qs[:, :5])


def test_frame_pose_returns_a_copy(melfa: Robot) -> None:
    q0, q1 = (np.radians(FK_TABLE[k][0]) for k in ("start", "BL"))
    first = melfa.frame_pose(q0)
    kept = np.array(first.translation)
    melfa.frame_pose(q1)
    np.testing.assert_array_equal(first.translation, kept)


def test_unknown_frame_lists_valid_names(melfa: Robot) -> None:
    with pytest.raises(UnknownNameError, match="flange"):
        melfa.frame_pose(np.zeros(6), "no_such_frame")


# ---------------------------------------------------------------------------- load by name


@pytest.mark.parametrize(
    ("name", "nq"), [("melfa_rv4frl", 6), ("ur3", 6), ("ur5", 6), ("ur10", 6), ("panda", 7)]
)
def test_load_by_name(request: pytest.FixtureRequest, name: str, nq: int) -> None:
    fixture = {"melfa_rv4frl": "melfa", "ur5": "ur5", "panda": "panda"}.get(name)
    robot = request.getfixturevalue(fixture) if fixture else Robot.load(name)
    assert robot.nq == nq == robot.model.nv == len(robot.joint_names)
    assert robot.limits.n == nq
    assert np.all(robot.limits.upper > robot.limits.lower)
    assert np.all(robot.limits.velocity > 0)
    assert robot.model.existFrame(robot.tcp_frame)
    assert robot.collision_model.ngeoms > 0
    assert name in available_robots()
    # a configuration inside the limits gives a finite tcp position
    q = (robot.limits.lower + robot.limits.upper) / 2
    assert np.all(np.isfinite(robot.frame_position(q)))


def test_panda_fingers_are_locked(panda: Robot) -> None:
    assert panda.nq == 7
    assert not any("finger" in j for j in panda.joint_names)


def test_load_aliases() -> None:
    assert Robot.load("RV-4FRL").name == "melfa_rv4frl"


def test_unknown_robot_name_lists_valid_names() -> None:
    with pytest.raises(UnknownNameError) as err:
        Robot.load("kuka_iiwa")
    msg = str(err.value)
    assert "kuka_iiwa" in msg
    for name in ("melfa_rv4frl", "ur3", "ur5", "ur10", "panda"):
        assert name in msg
        assert name in err.value.valid
    assert isinstance(err.value, ReftrajError) and isinstance(err.value, KeyError)


# ---------------------------------------------------------------------------- load from files


def test_from_urdf_missing_file(tmp_path: Path) -> None:
    with pytest.raises(RobotError, match=r"nope\.urdf.*does not exist"):
        Robot.from_urdf(tmp_path / "nope.urdf")


def test_from_urdf_malformed_xml() -> None:
    with pytest.raises(RobotError, match=r"malformed\.urdf.*not well-formed XML"):
        Robot.from_urdf(ROBOT_DATA / "malformed.urdf")


def test_from_urdf_root_is_not_robot() -> None:
    with pytest.raises(RobotError, match=r"root element is <sdf>, expected <robot>"):
        Robot.from_urdf(ROBOT_DATA / "not_a_robot.urdf")


def test_continuous_joint_refused_with_a_message_naming_it() -> None:
    with pytest.raises(RobotError) as err:
        Robot.from_urdf(ROBOT_DATA / "two_link_continuous.urdf")
    msg = str(err.value)
    assert "wrist_roll" in msg
    assert "continuous_limits" in msg


def test_continuous_joint_accepted_with_limits() -> None:
    robot = Robot.from_urdf(
        ROBOT_DATA / "two_link_continuous.urdf", continuous_limits=(-3.14, 3.14)
    )
    assert robot.nq == robot.model.nv == 2
    assert robot.joint_names == ("shoulder", "wrist_roll")
    np.testing.assert_allclose(robot.limits.lower, [-1.5, -3.14])
    np.testing.assert_allclose(robot.limits.upper, [1.5, 3.14])
    np.testing.assert_allclose(robot.limits.velocity, [2.0, 3.0])
    # the converted joint still turns about z: the hand frame spins in place
    p0 = robot.frame_position([0.3, 0.0], "hand")
    p1 = robot.frame_position([0.3, 2.0], "hand")
    np.testing.assert_allclose(p0, p1, atol=1e-12)


@pytest.mark.parametrize("bad", [(1.0, -1.0), (0.0, 0.0), (-math.inf, 1.0), (math.nan, 1.0)])
def test_continuous_limits_must_be_finite_and_ordered(bad: tuple[float, float]) -> None:
    with pytest.raises(RobotError, match="continuous_limits"):
        Robot.from_urdf(ROBOT_DATA / "two_link_continuous.urdf", continuous_limits=bad)


def test_from_urdf_with_bundled_files_matches_load(melfa: Robot) -> None:
    robot = Robot.from_urdf(
        MELFA_DIR / "rv4frl.urdf",
        srdf=MELFA_DIR / "rv4frl.srdf",
        limits=MELFA_DIR / "limits.toml",
        tcp_frame="tcp",
        cylinders_as_capsules=True,
    )
    assert robot.joint_names == melfa.joint_names
    np.testing.assert_array_equal(robot.limits.jerk, melfa.limits.jerk)
    assert robot.disabled_pairs == melfa.disabled_pairs
    q = np.radians(FK_TABLE["ML"][0])
    np.testing.assert_allclose(robot.frame_position(q), melfa.frame_position(q), atol=1e-12)


@pytest.mark.parametrize(
    ("srdf", "match"),
    [
        ("malformed.srdf", "not well-formed XML"),
        ("incomplete_pair.srdf", "needs link1 and link2"),
        ("missing.srdf", "does not exist"),
    ],
)
def test_bad_srdf(srdf: str, match: str) -> None:
    with pytest.raises(RobotError, match=match) as err:
        Robot.from_urdf(MELFA_DIR / "rv4frl.urdf", srdf=ROBOT_DATA / srdf)
    assert srdf in str(err.value)


@pytest.mark.parametrize(
    ("limits", "match"),
    [
        ("limits_unknown_joint.toml", r"J7.*the model lacks"),
        ("limits_bad_value.toml", r"joints\.J1\.acceleration = 'fast'"),
        ("limits_bad_key.toml", r"joints\.J1\.torque"),
        ("limits_negative.toml", r"acceleration limit of joint 'J2' must be > 0"),
    ],
)
def test_bad_limits_file(limits: str, match: str) -> None:
    with pytest.raises(RobotError, match=match):
        Robot.from_urdf(MELFA_DIR / "rv4frl.urdf", limits=ROBOT_DATA / limits)


def test_missing_limits_file_is_a_robot_error(tmp_path: Path) -> None:
    with pytest.raises(RobotError, match=r"absent\.toml.*does not exist"):
        Robot.from_urdf(MELFA_DIR / "rv4frl.urdf", limits=tmp_path / "absent.toml")


def test_malformed_limits_toml(tmp_path: Path) -> None:
    path = tmp_path / "limits.toml"
    path.write_text("[joints.J1\nacceleration = 3\n", encoding="utf-8")
    with pytest.raises(RobotError, match="not valid TOML"):
        Robot.from_urdf(MELFA_DIR / "rv4frl.urdf", limits=path)


def test_limits_file_degrees_and_defaults(tmp_path: Path) -> None:
    path = tmp_path / "limits.toml"
    path.write_text("[joints.J2]\nvelocity_deg = 90\nacceleration = 7.5\n", encoding="utf-8")
    robot = Robot.from_urdf(MELFA_DIR / "rv4frl.urdf", limits=path)
    assert robot.limits.velocity[1] == pytest.approx(math.pi / 2)
    assert robot.limits.acceleration[1] == 7.5
    # J1 is not in the file: documented defaults from its URDF speed
    from reftraj.robot import DEFAULT_ACCEL_TIME, DEFAULT_JERK_TIME

    acc = math.radians(420) / DEFAULT_ACCEL_TIME
    assert robot.limits.acceleration[0] == pytest.approx(acc, rel=1e-6)
    assert robot.limits.jerk[0] == pytest.approx(acc / DEFAULT_JERK_TIME, rel=1e-6)


def test_from_description_missing_urdf_entry(tmp_path: Path) -> None:
    desc = tmp_path / "robot.toml"
    desc.write_text('name = "x"\n', encoding="utf-8")
    with pytest.raises(RobotError, match="urdf"):
        Robot.from_description(desc)


def test_bad_tcp_frame_is_refused() -> None:
    with pytest.raises(RobotError, match="no_such_frame"):
        Robot.from_urdf(
            ROBOT_DATA / "two_link_continuous.urdf",
            continuous_limits=(-1.0, 1.0),
            tcp_frame="no_such_frame",
        )


# ------------------------------------------------------------------------ configurations


def test_seeded_random_configuration_repeats_exactly(melfa: Robot) -> None:
    a = [melfa.random_configuration(np.random.default_rng(42)) for _ in range(2)]
    np.testing.assert_array_equal(a[0], a[1])
    rng1, rng2 = np.random.default_rng(7), np.random.default_rng(7)
    seq1 = np.array([melfa.random_configuration(rng1) for _ in range(50)])
    seq2 = np.array([melfa.random_configuration(rng2) for _ in range(50)])
    np.testing.assert_array_equal(seq1, seq2)
    assert not np.array_equal(seq1[0], seq1[1])
    assert all(melfa.limits.within(q) for q in seq1)
    other = melfa.random_configuration(np.random.default_rng(8))
    assert not np.array_equal(other, seq1[0])


def test_random_configurations_batch(melfa: Robot) -> None:
    qs = melfa.random_configurations(np.random.default_rng(3), 500)
    assert qs.shape == (500, 6)
    assert np.all(qs >= melfa.limits.lower) and np.all(qs <= melfa.limits.upper)
    again = melfa.random_configurations(np.random.default_rng(3), 500)
    np.testing.assert_array_equal(qs, again)
    with pytest.raises(ConfigError, match="n must be >= 0"):
        melfa.random_configurations(np.random.default_rng(3), -1)


@pytest.mark.parametrize(
    "bad", [np.zeros(5), np.zeros(7), np.zeros((1, 6)), [0, 0, 0, 0, 0, math.nan], "abc"]
)
def test_check_q_rejects_bad_configurations(melfa: Robot, bad: object) -> None:
    with pytest.raises(ConfigError, match="q"):
        melfa.check_q(bad)  # type: ignore[arg-type]
    with pytest.raises(ConfigError):
        melfa.frame_pose(bad)  # type: ignore[arg-type]


def test_from_degrees(melfa: Robot) -> None:
    np.testing.assert_allclose(
        melfa.from_degrees([180, 90, 0, -90, 45, 360]),
        [math.pi, math.pi / 2, 0, -math.pi / 2, math.pi / 4, 2 * math.pi],
    )
    with pytest.raises(ConfigError, match="angles"):
        melfa.from_degrees([1, 2, 3])


def test_describe(melfa: Robot) -> None:
    d = melfa.describe()
    assert d["name"] == "melfa_rv4frl"
    assert d["joints"] == list(melfa.joint_names)
    assert d["self_collision_pairs"] == len(melfa.collision_model.collisionPairs)


def test_melfa_limits_are_mitsubishis_published_ones(melfa: Robot) -> None:
    # FACTS.md: melfa_rv4frl_moveit_config joint_limits.yaml, 22.5 x the top speed
    published = [164.9, 131.85, 98.1, 211.95, 244.57, 282.6]
    np.testing.assert_allclose(melfa.limits.acceleration, published)
    np.testing.assert_allclose(melfa.limits.acceleration / melfa.limits.velocity, 22.5, rtol=2e-3)
    np.testing.assert_allclose(melfa.limits.jerk, np.asarray(published) / 0.05, rtol=1e-4)


def test_limits_profile_conservative_and_unknown() -> None:
    cons = Robot.load("melfa_rv4frl", limits_profile="conservative")
    np.testing.assert_allclose(cons.limits.acceleration, [49.0, 39.0, 29.0, 63.0, 72.0, 84.0])
    with pytest.raises(UnknownNameError, match="conservative"):
        Robot.load("melfa_rv4frl", limits_profile="gentle")
    with pytest.raises(UnknownNameError, match="limits profile"):
        Robot.load("ur5", limits_profile="conservative")


def test_with_limits_checks_the_joints(melfa: Robot, ur5: Robot) -> None:
    r = melfa.with_limits(melfa.limits.with_values(jerk=100.0))
    assert r.model is melfa.model and np.all(r.limits.jerk == 100.0)
    with pytest.raises(RobotError, match="limits must be"):
        melfa.with_limits(ur5.limits)
