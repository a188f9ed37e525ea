"""Tests for reftraj.limits: the MELFA's limits against FACTS.md, and the Limits type itself."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from reftraj.errors import ConfigError, RobotError
from reftraj.limits import Limits, as_vector
from reftraj.robot import Robot

MELFA_DIR = Path(__file__).resolve().parents[1] / "robots" / "melfa_rv4frl"

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

#: FACTS.md: joint -> (lower [deg], upper [deg], max speed [deg/s]).
MELFA_LIMITS_DEG = {
    "J1": (-240, 240, 420),
    "J2": (-120, 120, 336),
    "J3": (0, 164, 250),
    "J4": (-200, 200, 540),
    "J5": (-120, 120, 623),
    "J6": (-360, 360, 720),
}
#: Tolerance [rad, rad/s] of the comparison with FACTS.md (0.0006 deg): the URDF's J5 speed,
#: 10.87339625 rad/s, is 622.9997 deg/s.
FACTS_TOL = 1e-5


# ------------------------------------------------------------------------------ MELFA limits


def test_melfa_position_and_velocity_limits_match_facts(melfa: Robot) -> None:
    lim = melfa.limits
    assert lim.names == tuple(MELFA_LIMITS_DEG) == melfa.joint_names
    for i, (lo, hi, vel) in enumerate(MELFA_LIMITS_DEG.values()):
        name = lim.names[i]
        assert lim.lower[i] == pytest.approx(math.radians(lo), abs=FACTS_TOL), name
        assert lim.upper[i] == pytest.approx(math.radians(hi), abs=FACTS_TOL), name
        assert lim.velocity[i] == pytest.approx(math.radians(vel), abs=FACTS_TOL), name
    assert lim.upper[2] == pytest.approx(2.8623, abs=1e-4)  # J3, as FACTS.md states it
    assert lim.lower[2] == 0.0


def test_melfa_acceleration_and_jerk_come_from_limits_file(melfa: Robot) -> None:
    with (MELFA_DIR / "limits.toml").open("rb") as fh:
        table = tomllib.load(fh)["joints"]
    assert set(table) == set(melfa.joint_names)
    for i, name in enumerate(melfa.joint_names):
        assert melfa.limits.acceleration[i] == table[name]["acceleration"], name
        assert melfa.limits.jerk[i] == table[name]["jerk"], name


def test_limits_arrays_are_read_only(melfa: Robot) -> None:
    for attr in ("lower", "upper", "velocity", "acceleration", "jerk"):
        with pytest.raises(ValueError):
            getattr(melfa.limits, attr)[0] = 1.0


# ------------------------------------------------------------------------------- Limits type


def make(**overrides: object) -> Limits:
    """Two-joint limits, with some fields replaced."""
    kw: dict[str, object] = {
        "names": ("a", "b"),
        "lower": [-1.0, 0.0],
        "upper": [1.0, 2.0],
        "velocity": [2.0, 3.0],
        "acceleration": [10.0, 20.0],
        "jerk": [100.0, 200.0],
    }
    kw.update(overrides)
    return Limits(**kw)  # type: ignore[arg-type]


def test_limits_basics() -> None:
    lim = make()
    assert lim.n == 2
    np.testing.assert_array_equal(lim.range, [2.0, 2.0])
    assert lim.lower.dtype == np.float64
    assert lim.to_dict() == {
        "names": ["a", "b"],
        "lower": [-1.0, 0.0],
        "upper": [1.0, 2.0],
        "velocity": [2.0, 3.0],
        "acceleration": [10.0, 20.0],
        "jerk": [100.0, 200.0],
    }


def test_limits_copy_their_inputs() -> None:
    vel = np.array([2.0, 3.0])
    lim = make(velocity=vel)
    vel[0] = 99.0
    assert lim.velocity[0] == 2.0


@pytest.mark.parametrize(
    ("overrides", "match"),
    [
        ({"names": ()}, "at least one joint"),
        ({"lower": [0.0]}, r"lower must have shape \(2,\)"),
        ({"upper": [1.0, math.nan]}, "upper must be finite"),
        ({"upper": [1.0, 0.0]}, r"joint 'b': upper position limit 0.0 must exceed lower"),
        ({"velocity": [2.0, 0.0]}, r"velocity limit of joint 'b' must be > 0"),
        ({"acceleration": [-1.0, 1.0]}, r"acceleration limit of joint 'a' must be > 0"),
        ({"jerk": [1.0, math.inf]}, "jerk must be finite"),
        ({"jerk": ["x", 1.0]}, "jerk must be real finite numbers"),
    ],
)
def test_limits_validation(overrides: dict[str, object], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        make(**overrides)


def test_within_and_violations() -> None:
    lim = make()
    assert lim.within([0.0, 1.0])
    assert lim.within([-1.0, 2.0])  # the bounds are inside
    assert not lim.within([1.01, 1.0])
    assert lim.within([1.01, 1.0], tol=0.02)
    assert lim.violations([0.0, 1.0]) == []
    v = lim.violations([1.5, -0.5])
    assert len(v) == 2
    assert v[0].startswith("a=1.5000 > upper 1.0000")
    assert v[1].startswith("b=-0.5000 < lower 0.0000")
    assert lim.violations([1.5, 1.0], tol=0.6) == []
    with pytest.raises(ConfigError, match="q"):
        lim.violations([0.0])


def test_with_values_and_scaled() -> None:
    lim = make()
    acc = lim.with_values(acceleration=5.0)
    np.testing.assert_array_equal(acc.acceleration, [5.0, 5.0])
    np.testing.assert_array_equal(acc.velocity, lim.velocity)
    both = lim.with_values(jerk=[1.0, 2.0], upper=[3.0, 4.0])
    np.testing.assert_array_equal(both.jerk, [1.0, 2.0])
    np.testing.assert_array_equal(both.upper, [3.0, 4.0])
    with pytest.raises(ConfigError, match="unknown limit 'torque'"):
        lim.with_values(torque=1.0)
    with pytest.raises(ConfigError, match="must be > 0"):
        lim.with_values(velocity=0.0)
    s = lim.scaled(velocity=0.5, acceleration=2.0, jerk=3.0)
    np.testing.assert_allclose(s.velocity, [1.0, 1.5])
    np.testing.assert_allclose(s.acceleration, [20.0, 40.0])
    np.testing.assert_allclose(s.jerk, [300.0, 600.0])
    np.testing.assert_array_equal(s.lower, lim.lower)
    for bad in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(ConfigError, match="velocity scale"):
            lim.scaled(velocity=bad)


def test_as_vector() -> None:
    out = as_vector([1, 2, 3], 3, "x")
    assert out.dtype == np.float64 and out.shape == (3,)
    np.testing.assert_array_equal(as_vector(2.5, 1, "x"), [2.5])
    with pytest.raises(ConfigError, match=r"x must have shape \(3,\), got shape \(2,\)") as err:
        as_vector([1, 2], 3, "x")
    assert err.value.input == "x"
    with pytest.raises(ConfigError, match="x must be finite"):
        as_vector([1, math.nan, 3], 3, "x")
    np.testing.assert_array_equal(as_vector([1, math.inf], 2, "x", finite=False), [1, math.inf])
    with pytest.raises(ConfigError, match="x must be real finite numbers"):
        as_vector(["a", "b"], 2, "x")


def test_read_overrides(tmp_path: Path) -> None:
    path = tmp_path / "limits.toml"
    path.write_text(
        "[joints.J1]\nacceleration = 15\njerk = 300.0\n[joints.J2]\nvelocity_deg = 180\n",
        encoding="utf-8",
    )
    out = Limits.read_overrides(path)
    assert out == {"J1": {"acceleration": 15.0, "jerk": 300.0}, "J2": {"velocity": math.pi}}
    assert isinstance(out["J1"]["acceleration"], float)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("title = 'x'\n", r"needs a \[joints.<name>\] table"),
        ("joints = 3\n", r"needs a \[joints.<name>\] table"),
        ("[joints]\nJ1 = 3\n", r"\[joints.J1\] must be a table"),
        ("[joints.J1]\nacceleration = true\n", "must be a finite number, not a boolean"),
        ("[joints.J1\n", "not valid TOML"),
    ],
)
def test_read_overrides_errors(tmp_path: Path, text: str, match: str) -> None:
    path = tmp_path / "limits.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(RobotError, match=match):
        Limits.read_overrides(path)


def test_limits_object_given_to_from_urdf(melfa: Robot) -> None:
    custom = melfa.limits.with_values(acceleration=1.0)
    robot = Robot.from_urdf(MELFA_DIR / "rv4frl.urdf", limits=custom)
    np.testing.assert_array_equal(robot.limits.acceleration, np.ones(6))
    wrong = make()
    with pytest.raises(RobotError, match="limits are for joints"):
        Robot.from_urdf(MELFA_DIR / "rv4frl.urdf", limits=wrong)


def test_excess_names_the_first_joint_over_its_limit() -> None:
    from reftraj.robot import Robot

    lim = Robot.load("melfa_rv4frl").limits
    assert lim.excess("velocity", lim.velocity, "qd") is None
    msg = lim.excess("acceleration", [0, 0, 1.5 * lim.acceleration[2], 0, 0, 0], "qdd")
    assert msg is not None and "'J3'" in msg and "acceleration limit" in msg
    assert lim.excess("velocity", 1.0000001 * lim.velocity, "qd", rtol=1e-6) is None
    with pytest.raises(ConfigError, match="unknown limit"):
        lim.excess("snap", lim.velocity, "x")


def test_as_vector_refuses_a_boolean_numpy_would_turn_into_a_float() -> None:
    from reftraj.limits import as_vector

    with pytest.raises(ConfigError, match="entry 0 is a boolean"):
        as_vector([True, 1.0], 2, "q")
    np.testing.assert_array_equal(as_vector((1, 2.5), 2, "q"), [1.0, 2.5])
