"""Tests for reftraj.timing.trajectory: finite differences, sampling and limit checks."""

from __future__ import annotations

import math
import re
from pathlib import Path as FilePath

import numpy as np
import pytest

from reftraj.errors import ConfigError
from reftraj.limits import Limits
from reftraj.planning.path import Path
from reftraj.timing.trajectory import Trajectory

DT = 0.0035


def constant_acceleration(m: int = 200) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """q(t) = q0 + v0 t + a t^2 / 2 sampled every DT: (t, q, v(t), a), q of shape (m, 3)."""
    q0 = np.array([0.3, -1.0, 2.0])
    v0 = np.array([0.5, 0.0, -1.0])
    a = np.array([2.0, -3.0, 0.5])
    t = np.arange(m) * DT
    q = q0 + v0 * t[:, None] + 0.5 * a * t[:, None] ** 2
    return t, q, v0 + a * t[:, None], a


def limits3(**kw: float) -> Limits:
    values = {"velocity": 2.0, "acceleration": 20.0, "jerk": 500.0, **kw}
    return Limits(
        ("a", "b", "c"),
        [-3.0] * 3,
        [3.0] * 3,
        [values["velocity"]] * 3,
        [values["acceleration"]] * 3,
        [values["jerk"]] * 3,
    )


# -------------------------------------------------------------------------- from_positions


def test_from_positions_constant_acceleration() -> None:
    """Backward differences of a quadratic: qd[k] = v(t_k - dt/2) = v(t_k) - a dt/2 exactly,
    qdd[k] = a for k >= 2, jerk[k] = 0 for k >= 3. Rounding tolerances: 1e-9 rad/s on qd,
    1e-6 rad/s^2 on qdd, 1e-2 rad/s^3 on jerk (differences amplify rounding by 1/dt each)."""
    t, q, v, a = constant_acceleration()
    traj = Trajectory.from_positions(q, DT)
    assert len(traj) == 200 and traj.nq == 3 and traj.dt == DT
    np.testing.assert_allclose(traj.qd[1:], v[1:] - a * DT / 2, atol=1e-9)
    assert np.all(np.abs(traj.qd[1:] - v[1:]) <= np.abs(a) * DT / 2 + 1e-9)
    np.testing.assert_allclose(traj.qdd[2:], np.broadcast_to(a, (198, 3)), atol=1e-6)
    np.testing.assert_allclose(traj.jerk[3:], 0.0, atol=1e-2)
    # the first sample is at rest by convention
    np.testing.assert_array_equal(traj.qd[0], 0.0)
    np.testing.assert_array_equal(traj.qdd[0], 0.0)
    np.testing.assert_array_equal(traj.jerk[0], 0.0)
    np.testing.assert_array_equal(traj.q, q)
    np.testing.assert_allclose(traj.t, t, atol=1e-15)
    assert traj.duration == pytest.approx(199 * DT)


def test_from_positions_single_sample() -> None:
    traj = Trajectory.from_positions(np.ones((1, 4)), DT)
    assert len(traj) == 1 and traj.duration == 0.0
    np.testing.assert_array_equal(traj.qd, np.zeros((1, 4)))
    np.testing.assert_array_equal(traj.sample(1.0), np.ones(4))


def test_arrays_are_read_only_copies() -> None:
    q = np.zeros((3, 2))
    traj = Trajectory.from_positions(q, DT)
    q[0, 0] = 5.0
    assert traj.q[0, 0] == 0.0
    for name in ("q", "qd", "qdd", "jerk"):
        with pytest.raises(ValueError):
            getattr(traj, name)[0, 0] = 1.0


# ------------------------------------------------------------------------- from_velocities


def test_from_velocities_integrates_the_held_velocities() -> None:
    rng = np.random.default_rng(0)
    q0 = np.array([0.1, 0.2, 0.3])
    qd = rng.uniform(-1.0, 1.0, (50, 3))
    traj = Trajectory.from_velocities(q0, qd, DT)
    assert len(traj) == 51
    np.testing.assert_array_equal(traj.q[0], q0)
    expected_q = q0 + np.cumsum(qd, axis=0) * DT
    np.testing.assert_allclose(traj.q[1:], expected_q, atol=1e-12)
    # velocities come back (to the rounding of differencing positions): 1e-9 rad/s
    np.testing.assert_allclose(traj.qd[1:], qd, atol=1e-9)
    np.testing.assert_array_equal(traj.qd[0], 0.0)
    # accelerations are the velocity differences: 1e-6 rad/s^2
    np.testing.assert_allclose(traj.qdd[2:], np.diff(qd, axis=0) / DT, atol=1e-6)
    np.testing.assert_allclose(traj.qdd[1], qd[0] / DT, atol=1e-6)


def test_from_velocities_constant_acceleration_ramp() -> None:
    """qd_k = a (k+1) dt from rest: every acceleration sample, the first included, is a."""
    a = np.array([1.0, -2.0, 4.0])
    qd = a * (np.arange(1, 101) * DT)[:, None]
    traj = Trajectory.from_velocities(np.zeros(3), qd, DT)
    np.testing.assert_allclose(traj.qdd[1:], np.broadcast_to(a, (100, 3)), atol=1e-6)
    np.testing.assert_allclose(traj.jerk[1], a / DT, rtol=1e-6)
    np.testing.assert_allclose(traj.jerk[2:], 0.0, atol=1e-2)


def test_from_velocities_without_steps() -> None:
    traj = Trajectory.from_velocities(np.ones(3), np.zeros((0, 3)), DT)
    assert len(traj) == 1


@pytest.mark.parametrize(
    ("q0", "qd"),
    [
        (np.zeros(6), np.zeros((4, 3))),  # 12 values: could be reshaped silently to (2, 6)
        (np.zeros(6), np.zeros((4, 5))),
        (np.zeros(6), np.zeros(6)),
        (np.zeros((1, 6)), np.zeros((4, 6))),
        (0.0, np.zeros((4, 1))),
    ],
)
def test_from_velocities_bad_shapes(q0: object, qd: np.ndarray) -> None:
    with pytest.raises(ConfigError, match="shape"):
        Trajectory.from_velocities(q0, qd, DT)  # type: ignore[arg-type]


def test_from_velocities_nan() -> None:
    qd = np.zeros((4, 3))
    qd[2, 1] = math.nan
    with pytest.raises(ConfigError, match="NaN"):
        Trajectory.from_velocities(np.zeros(3), qd, DT)


# ---------------------------------------------------------------------------------- queries


def test_sample_interpolates_linearly_and_clamps() -> None:
    _, q, _, _ = constant_acceleration(20)
    traj = Trajectory.from_positions(q, DT)
    for k in (0, 7, 19):
        np.testing.assert_allclose(traj.sample(k * DT), q[k], atol=1e-12)
    np.testing.assert_allclose(traj.sample(3.5 * DT), (q[3] + q[4]) / 2, atol=1e-12)
    np.testing.assert_allclose(traj.sample(3.25 * DT), 0.75 * q[3] + 0.25 * q[4], atol=1e-12)
    np.testing.assert_array_equal(traj.sample(-1.0), q[0])
    np.testing.assert_array_equal(traj.sample(100.0), q[-1])
    np.testing.assert_allclose(traj.sample(traj.duration), q[-1], atol=1e-12)


def test_as_path() -> None:
    _, q, _, _ = constant_acceleration(20)
    path = Trajectory.from_positions(q, DT).as_path()
    assert isinstance(path, Path)
    np.testing.assert_array_equal(path.waypoints, q)


def test_repr() -> None:
    assert "M=3" in repr(Trajectory.from_positions(np.zeros((3, 2)), DT))


# ------------------------------------------------------------------------- limit violations


def gentle() -> Trajectory:
    """q = A (1 - cos(w t)) with A = 0.1 rad, w = 1 rad/s for 1 s (q_a rises to 0.046 rad):
    far inside ``limits3()`` (|qd| <= 0.1 rad/s, |qdd| <= 0.1 rad/s^2, first-step jerk about
    A w^2 / (2 dt) = 14 rad/s^3)."""
    t = np.arange(286) * DT
    q = 0.1 * (1.0 - np.cos(t))[:, None] * np.array([1.0, -1.0, 0.5])
    return Trajectory.from_positions(q, DT)


def test_valid_trajectory_has_no_violation() -> None:
    assert gentle().limit_violations(limits3()) == []


def test_velocity_breach_is_found() -> None:
    qd = np.zeros((100, 3))
    qd[:, 1] = 1.0
    qd[40:45, 1] = 2.5  # above the 2 rad/s limit for 5 steps
    traj = Trajectory.from_velocities(np.zeros(3), qd, DT)
    lim = limits3(acceleration=1e6, jerk=1e9)
    out = traj.limit_violations(lim)
    assert len(out) == 1
    assert "velocity limit of joint 'b'" in out[0]
    assert "(5 samples)" in out[0]
    assert f"t={41 * DT:.4f} s" in out[0]  # sample k+1 holds qd[k]
    assert "2.5" in out[0]
    # within a relative tolerance of 30% it passes
    assert traj.limit_violations(lim, tol=0.3) == []


def test_each_kind_of_violation_is_found() -> None:
    g = gentle()
    assert any("acceleration" in v for v in g.limit_violations(limits3(acceleration=0.05)))
    assert any("jerk" in v for v in g.limit_violations(limits3(jerk=5.0)))
    assert any("velocity" in v for v in g.limit_violations(limits3(velocity=0.05)))
    tight = Limits(
        ("a", "b", "c"), [-3.0, -3.0, -3.0], [0.03, 3.0, 3.0], [2.0] * 3, [20.0] * 3, [500.0] * 3
    )
    out = g.limit_violations(tight)
    assert len(out) == 1 and out[0].startswith("position limit of joint 'a'")


def test_melfa_limits_on_a_task_line(bookshelf2: object) -> None:
    """A straight start -> goal line at the velocity-only time bound is within the velocity
    limits (1e-6 relative) and far beyond the acceleration limits (it starts at full speed)."""
    from reftraj.tasks import Task

    assert isinstance(bookshelf2, Task)
    lim = bookshelf2.robot.limits
    n = math.ceil(bookshelf2.time_bound() / DT)
    q = np.linspace(bookshelf2.start, bookshelf2.goal, n + 1)
    traj = Trajectory.from_positions(q, DT)
    kinds = {v.split()[0] for v in traj.limit_violations(lim)}
    assert "velocity" not in kinds and "position" not in kinds
    assert "acceleration" in kinds and "jerk" in kinds


# ----------------------------------------------------------------------------- bad inputs


@pytest.mark.parametrize("dt", [0.0, -0.01, math.nan, math.inf])
@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # from_positions differences first
def test_bad_dt(dt: float) -> None:
    with pytest.raises(ConfigError, match="dt"):
        Trajectory.from_positions(np.zeros((3, 2)), dt)
    with pytest.raises(ConfigError, match="dt"):
        Trajectory(np.zeros((3, 2)), np.zeros((3, 2)), np.zeros((3, 2)), np.zeros((3, 2)), dt)


@pytest.mark.parametrize(
    ("arrays", "match"),
    [
        ((np.zeros((0, 2)),) * 4, r"q must have shape \(M, nq\)"),
        ((np.zeros(3),) * 4, r"q must have shape \(M, nq\)"),
        ((np.zeros((3, 2)), np.zeros((3, 3)), np.zeros((3, 2)), np.zeros((3, 2))), "qd must"),
        ((np.zeros((3, 2)), np.zeros((3, 2)), np.zeros((2, 2)), np.zeros((3, 2))), "qdd must"),
        ((np.zeros((3, 2)), np.zeros((3, 2)), np.zeros((3, 2)), np.zeros(3)), "jerk must"),
    ],
)
def test_bad_shapes(arrays: tuple[np.ndarray, ...], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        Trajectory(*arrays, DT)


def test_nan_entries() -> None:
    q = np.zeros((3, 2))
    q[1, 1] = math.nan
    with pytest.raises(ConfigError, match="q contains NaN"):
        Trajectory.from_positions(q, DT)
    qd = np.zeros((3, 2))
    qd[2, 0] = math.inf
    with pytest.raises(ConfigError, match="qd contains NaN or infinite"):
        Trajectory(np.zeros((3, 2)), qd, np.zeros((3, 2)), np.zeros((3, 2)), DT)
    with pytest.raises(ConfigError, match="q must have shape"):
        Trajectory.from_positions(np.zeros(5), DT)


# ----------------------------------------------------------------------------------- files

NAMES = ("J1", "J2", "J3")


def rich() -> Trajectory:
    """Random positions (every bit matters for the round trips), with joint names."""
    rng = np.random.default_rng(7)
    q = np.cumsum(rng.normal(0.0, 1e-3, (40, 3)), axis=0) + np.array([0.1, -2.0, 1.0 / 3.0])
    t = Trajectory.from_positions(q, DT)
    return Trajectory(t.q, t.qd, t.qdd, t.jerk, DT, NAMES)


def assert_same(a: Trajectory, b: Trajectory) -> None:
    for name in ("q", "qd", "qdd", "jerk"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert a.dt == b.dt and a.joint_names == b.joint_names


def test_npz_round_trip_is_bit_exact(tmp_path: FilePath) -> None:
    traj = rich()
    meta = {
        "method": "ruckig-blend",
        "task": "bookshelf-1",
        "plant": "acceleration",
        "seed": np.int64(3),
        "ratios": np.array([0.5, 1.0]),
    }
    p = traj.save(tmp_path / "sub" / "ruckig.npz", meta)
    back = Trajectory.load(p)
    assert_same(traj, back)
    assert back.joint_names == NAMES
    assert Trajectory.load_metadata(p) == {
        "method": "ruckig-blend",
        "task": "bookshelf-1",
        "plant": "acceleration",
        "seed": 3,
        "ratios": [0.5, 1.0],
    }
    # no joint names: j1..jn, and an empty metadata dictionary
    plain = Trajectory.from_positions(traj.q, DT)
    q = plain.save(tmp_path / "plain.npz")
    assert Trajectory.load(q).joint_names == ("j1", "j2", "j3")
    assert Trajectory.load_metadata(q) == {}
    assert not list(tmp_path.glob(".*.tmp"))  # the atomic write left nothing behind


def test_npz_bad_files(tmp_path: FilePath) -> None:
    d = tmp_path
    good = rich().save(d / "good.npz", {"method": "x"})
    data = good.read_bytes()
    cases = {
        "truncated.npz": data[: len(data) // 2],
        "empty.npz": b"",
        "text.npz": b"not a zip file at all",
    }
    for name, content in cases.items():
        (d / name).write_bytes(content)
        with pytest.raises(ConfigError, match=name):
            Trajectory.load(d / name)
        with pytest.raises(ConfigError, match=name):
            Trajectory.load_metadata(d / name)
    np.savez(d / "other.npz", q=np.zeros((3, 2)))
    with pytest.raises(ConfigError, match=r"other\.npz.*not a reftraj trajectory"):
        Trajectory.load(d / "other.npz")
    with pytest.raises(ConfigError, match=r"missing\.npz.*does not exist"):
        Trajectory.load(d / "missing.npz")
    # consistent shapes are checked, naming the file
    t = rich()
    np.savez(
        d / "shapes.npz",
        format=np.array("reftraj-trajectory"),
        version=np.array(1),
        t=t.t,
        q=t.q,
        qd=t.qd[:-1],
        qdd=t.qdd,
        jerk=t.jerk,
        dt=np.array(DT),
        joint_names=np.array(NAMES),
        metadata=np.array("{}"),
    )
    with pytest.raises(ConfigError, match=r"shapes\.npz.*qd must have shape"):
        Trajectory.load(d / "shapes.npz")


def test_save_refuses_bad_metadata_and_keeps_the_old_file(tmp_path: FilePath) -> None:
    p = rich().save(tmp_path / "t.npz", {"method": "old"})
    with pytest.raises(ConfigError, match="metadata must be JSON-serializable"):
        rich().save(p, {"method": object()})
    with pytest.raises(ConfigError, match="metadata must be a mapping"):
        rich().save(p, ["method"])  # type: ignore[arg-type]
    assert Trajectory.load_metadata(p) == {"method": "old"}


def test_csv_round_trip(tmp_path: FilePath) -> None:
    traj = rich()
    p = traj.write_csv(tmp_path / "traj.csv")
    lines = p.read_text().splitlines()
    assert lines[0] == ",".join(
        ["t"] + [f"{k}_{n}" for k in ("q", "qd", "qdd", "jerk") for n in NAMES]
    )
    assert len(lines) == len(traj) + 1 and all(len(x.split(",")) == 13 for x in lines)
    assert float(lines[2].split(",")[0]) == DT  # one row per 3.5 ms sample
    back = Trajectory.read_csv(p)
    assert_same(traj, back)  # repr floats: exact
    # other names, given explicitly
    q = traj.write_csv(tmp_path / "named.csv", joint_names=("a", "b", "c"))
    assert Trajectory.read_csv(q).joint_names == ("a", "b", "c")
    # a single row needs dt
    one = Trajectory.from_positions(np.ones((1, 3)), DT)
    r = one.write_csv(tmp_path / "one.csv")
    with pytest.raises(ConfigError, match=r"one\.csv.*single row"):
        Trajectory.read_csv(r)
    assert len(Trajectory.read_csv(r, dt=DT)) == 1


def test_csv_bad_files(tmp_path: FilePath) -> None:
    d = tmp_path
    good = rich().write_csv(d / "good.csv").read_text()
    lines = good.splitlines()
    cases = {
        "truncated.csv": (good[: len(good) // 2], "values, expected 13"),
        "empty.csv": ("", "empty"),
        "header.csv": ("\n".join(["x,y", *lines[1:]]), "header"),
        "order.csv": ("\n".join([lines[0].replace("qd_J1", "qd_J9"), *lines[1:]]), "header"),
        "number.csv": ("\n".join([*lines[:3], lines[3].replace(",", ",abc", 1)]), "line 4"),
        "nan.csv": ("\n".join([*lines[:3], "0.007," + ",".join(["nan"] * 12)]), "NaN"),
        "times.csv": ("\n".join([*lines[:3], "1.0" + lines[3][lines[3].index(",") :]]), "line 4"),
        "nodata.csv": (lines[0] + "\n", "no sample rows"),
    }
    for name, (content, match) in cases.items():
        (d / name).write_text(content)
        with pytest.raises(ConfigError, match=f"{re.escape(name)}.*{match}"):
            Trajectory.read_csv(d / name)
    with pytest.raises(ConfigError, match=r"missing\.csv.*does not exist"):
        Trajectory.read_csv(d / "missing.csv")


@pytest.mark.parametrize(
    ("names", "match"),
    [
        (("a", "b"), "3 joints"),
        (("a", "a", "b"), "distinct"),
        (("a", "b,c", "d"), "commas"),
        (("a", "", "d"), "non-empty"),
    ],
)
def test_bad_joint_names(names: tuple[str, ...], match: str, tmp_path: FilePath) -> None:
    t = Trajectory.from_positions(np.zeros((3, 3)), DT)
    with pytest.raises(ConfigError, match=match):
        Trajectory(t.q, t.qd, t.qdd, t.jerk, DT, names)
    with pytest.raises(ConfigError, match=match):
        t.write_csv(tmp_path / "unused.csv", joint_names=names)
    assert not list(tmp_path.iterdir())
