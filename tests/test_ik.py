"""Tests of reftraj.ik: symbolic forward kinematics, IK accuracy, limits, collisions, errors.

Tolerances: the acceptance test of the brief is 1 mm; the solver's own tolerance is 0.1 mm
(IKConfig.position_tolerance) and 1e-3 rad, and every error is recomputed here with Pinocchio,
independently of what the solver reports.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from reftraj.errors import ConfigError, IKError, ReftrajError
from reftraj.ik import IKConfig, IKResult, IKSolver, frame_pose_function
from reftraj.robot import Robot

MM = 1e-3


@pytest.fixture(scope="module")
def task(bookshelf2):
    return bookshelf2  # the session's BookShelf task 2 (conftest), read-only here


@pytest.fixture(scope="module")
def solver(task):
    return IKSolver(task.robot, checker=task.checker)


@pytest.fixture(scope="module")
def ur5():
    return Robot.load("ur5")


@pytest.fixture(scope="module")
def panda():
    return Robot.load("panda")


def _pose(robot, q, frame=None):
    m = robot.frame_pose(q, frame)
    return np.array(m.translation), np.array(m.rotation)


def _rot_err(r_a, r_b):
    return float(np.linalg.norm(pin.log3(r_a.T @ r_b)))


def _nearby_free_targets(task, n, sigma, rng):
    """Targets by FK of random collision-free configurations near the task goal (reachable)."""
    robot, checker = task.robot, task.checker
    lo, hi = robot.limits.lower + 0.01, robot.limits.upper - 0.01
    out = []
    while len(out) < n:
        q = np.clip(task.goal + rng.normal(0.0, sigma, robot.nq), lo, hi)
        if checker.is_valid(q):
            out.append(q)
    return out


def _synthetic_model():
    """A chain with every supported joint type, random placements and a frame on the tip."""
    rng = np.random.default_rng(3)

    def placement():
        return pin.SE3(pin.exp3(rng.normal(size=3)), rng.uniform(-0.5, 0.5, 3))

    m = pin.Model()
    j = 0
    joints = [
        pin.JointModelRX(),
        pin.JointModelRevoluteUnaligned(np.array([1.0, 2.0, -0.5]) / np.sqrt(5.25)),
        pin.JointModelPY(),
        # not a unit vector: Pinocchio takes the axis as given (translation = axis * q)
        pin.JointModelPrismaticUnaligned(np.array([0.3, -0.4, 0.866]) / 1.04),
        pin.JointModelRY(),
        pin.JointModelPZ(),
        pin.JointModelRZ(),
        pin.JointModelPX(),
    ]
    for k, jm in enumerate(joints):
        j = m.addJoint(j, jm, placement(), f"j{k}")
    m.addFrame(pin.Frame("tip", j, placement(), pin.FrameType.OP_FRAME))
    return m


# ------------------------------------------------------------------------------ config
def test_config_defaults():
    c = IKConfig()
    assert c.position_tolerance < 1 * MM
    assert c.orientation_tolerance == 1e-3
    assert c.restarts == 5 and c.max_iterations == 100 and c.collision_free


@pytest.mark.parametrize(
    ("name", "value"),
    [
        ("position_tolerance", 0.0),
        ("position_tolerance", float("nan")),
        ("orientation_tolerance", -1.0),
        ("orientation_weight", -0.1),
        ("orientation_weight", 0.0),
        ("joint_margin", float("inf")),
        ("regularization", -1e-3),
        ("max_iterations", 0),
        ("max_iterations", 2.5),
        ("restarts", -1),
        ("collision_free", "yes"),
        ("position_tolerance", "small"),
    ],
)
def test_config_rejects_bad_values(name, value):
    with pytest.raises(ConfigError) as exc:
        IKConfig(**{name: value})
    assert exc.value.input == name
    assert name in str(exc.value)


def test_margin_too_large(task):
    with pytest.raises(ConfigError, match="joint_margin"):
        IKSolver(task.robot, config=IKConfig(joint_margin=10.0))


# ------------------------------------------------------------------- symbolic kinematics
@pytest.mark.parametrize("which", ["melfa", "ur5", "panda"])
def test_fk_matches_pinocchio(which, task, ur5, panda):
    robot = {"melfa": task.robot, "ur5": ur5, "panda": panda}[which]
    fk = frame_pose_function(robot.model, robot.tcp_frame)
    rng = np.random.default_rng(1)
    for _ in range(10):
        q = robot.random_configuration(rng)
        p, r = fk(q)
        p_ref, r_ref = _pose(robot, q)
        np.testing.assert_allclose(np.array(p).ravel(), p_ref, atol=1e-12)
        np.testing.assert_allclose(np.array(r), r_ref, atol=1e-12)


def test_fk_all_joint_types():
    m = _synthetic_model()
    d = m.createData()
    fk = frame_pose_function(m, "tip")
    fid = m.getFrameId("tip")
    rng = np.random.default_rng(2)
    for _ in range(10):
        q = rng.uniform(-2.0, 2.0, m.nq)
        pin.framesForwardKinematics(m, d, q)
        p, r = fk(q)
        np.testing.assert_allclose(np.array(p).ravel(), d.oMf[fid].translation, atol=1e-12)
        np.testing.assert_allclose(np.array(r), d.oMf[fid].rotation, atol=1e-12)


def test_fk_rejects_unsupported_joint_and_frame():
    m = pin.Model()
    j = m.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    m.addFrame(pin.Frame("tip", j, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    with pytest.raises(IKError, match="JointModelSpherical") as exc:
        frame_pose_function(m, "tip")
    assert exc.value.input == "ball"
    with pytest.raises(IKError, match="nope"):
        frame_pose_function(m, "nope")


# ------------------------------------------------------------------------- accuracy
def _check_solution(robot, res, target, rotation=None, checker=None, margin=1e-3):
    assert isinstance(res, IKResult)
    assert res.success, res.message
    assert res.q.shape == (robot.nq,)
    p, r = _pose(robot, res.q)
    err = float(np.linalg.norm(p - target))
    assert err <= 1 * MM
    assert err <= IKConfig().position_tolerance + 1e-12
    assert res.position_error == pytest.approx(err, abs=1e-12)
    assert np.all(res.q >= robot.limits.lower + margin - 1e-12)
    assert np.all(res.q <= robot.limits.upper - margin + 1e-12)
    if rotation is not None:
        assert _rot_err(rotation, r) <= 1e-3
    if checker is not None:
        assert not checker.in_collision(res.q)


def test_reaches_random_position_targets(task, solver):
    rng = np.random.default_rng(10)
    for q_true in _nearby_free_targets(task, 15, 0.15, rng):
        target, _ = _pose(task.robot, q_true)
        res = solver.solve(target, q_seed=task.goal, rng=np.random.default_rng(0))
        _check_solution(task.robot, res, target, checker=task.checker)


def test_reaches_random_pose_targets(task, solver):
    rng = np.random.default_rng(11)
    for q_true in _nearby_free_targets(task, 15, 0.15, rng):
        target, rot = _pose(task.robot, q_true)
        res = solver.solve(target, rot, q_seed=task.goal, rng=np.random.default_rng(0))
        _check_solution(task.robot, res, target, rot, checker=task.checker)
        assert res.orientation_error <= 1e-3


def test_default_seed_and_position_only_orientation_error(task):
    s = IKSolver(task.robot)  # no checker
    target, _ = _pose(task.robot, task.goal)
    res = s.solve(target)
    _check_solution(task.robot, res, target)
    assert res.orientation_error == 0.0


def test_ur5_pose_targets(ur5):
    s = IKSolver(ur5)
    rng = np.random.default_rng(5)
    for _ in range(10):
        q_true = ur5.random_configuration(rng)
        seed = np.clip(q_true + rng.normal(0, 0.3, ur5.nq), ur5.limits.lower, ur5.limits.upper)
        target, rot = _pose(ur5, q_true)
        res = s.solve(target, rot, seed, rng)
        _check_solution(ur5, res, target, rot)


def test_panda_redundant_arm(panda):
    s = IKSolver(panda)
    rng = np.random.default_rng(6)
    seed = 0.5 * (panda.limits.lower + panda.limits.upper)
    for _ in range(5):
        q_true = np.clip(
            seed + rng.normal(0, 0.4, panda.nq), panda.limits.lower, panda.limits.upper
        )
        target, rot = _pose(panda, q_true)
        _check_solution(panda, s.solve(target, rot, seed, rng), target, rot)
        _check_solution(panda, s.solve(target, None, seed, rng), target)


def test_other_frame(ur5):
    frame = "wrist_2_link"
    s = IKSolver(ur5, frame=frame)
    q_true = np.array([0.3, -1.2, 1.0, -0.5, 0.8, 0.1])
    target, _ = _pose(ur5, q_true, frame)
    res = s.solve(target, q_seed=np.zeros(6))
    assert res.success, res.message
    p, _ = _pose(ur5, res.q, frame)
    assert np.linalg.norm(p - target) <= IKConfig().position_tolerance


def test_regularization_prefers_solution_near_seed(task, solver):
    # a target near the goal TCP is solved near the goal, not on another IK branch
    target, rot = _pose(task.robot, task.goal)
    res = solver.solve(target + np.array([0.01, 0.0, 0.01]), rot, task.goal)
    assert res.success
    assert np.max(np.abs(res.q - task.goal)) < 0.2


# -------------------------------------------------------------------- determinism
def test_same_seed_same_solution(task, solver):
    targets = [np.array([0.0, 0.0, 1.25]), _pose(task.robot, task.goal)[0] + 0.02]
    for target in targets:
        a = solver.solve(target, q_seed=task.goal, rng=np.random.default_rng(42))
        b = solver.solve(target, q_seed=task.goal, rng=np.random.default_rng(42))
        assert np.array_equal(a.q, b.q)
        assert a.success == b.success and a.iterations == b.iterations
    many = [np.array(t) for t in targets]
    ra = solver.solve_many(many, q_seed=task.goal, rng=np.random.default_rng(1))
    rb = solver.solve_many(many, q_seed=task.goal, rng=np.random.default_rng(1))
    assert all(np.array_equal(x.q, y.q) for x, y in zip(ra, rb, strict=True))


# --------------------------------------------------------------------- unreachable
def test_far_target_is_unreachable(task, solver):
    res = solver.solve([3.0, 0.0, 0.0], q_seed=task.goal)
    assert not res.success
    assert "unreachable" in res.message
    assert res.position_error > 1.0
    assert task.robot.limits.within(res.q)


def test_target_inside_reach_ball_but_unreachable(task, solver):
    # straight above the base, 1.25 m high: the arm's tip stops ~2 cm short (J3 >= 0, offsets)
    res = solver.solve([0.0, 0.0, 1.25], q_seed=task.goal, rng=np.random.default_rng(0))
    assert not res.success
    assert "unreachable" in res.message
    assert 0.005 < res.position_error < 0.05
    assert res.iterations > 0
    assert task.robot.limits.within(res.q)


def test_colliding_solutions_are_rejected(task):
    # the goal TCP moved up into the board above the cube (centre z = 0.5 m), same rotation
    target, rot = _pose(task.robot, task.goal)
    target = np.array([target[0], target[1], 0.5])
    free = IKSolver(task.robot).solve(target, rot, task.goal)
    assert free.success  # kinematically reachable
    assert task.checker.in_collision(free.q)
    s = IKSolver(task.robot, config=IKConfig(restarts=2), checker=task.checker)
    res = s.solve(target, rot, task.goal, np.random.default_rng(0))
    assert not res.success
    assert "collide" in res.message
    # the colliding pairs are named: those of the solutions that reached the target
    assert res.collisions
    assert set(res.collisions) >= set(task.checker.colliding_pairs(free.q))
    a, b = res.collisions[0]
    assert f"{a} <-> {b}" in res.message
    off = IKSolver(task.robot, config=IKConfig(collision_free=False), checker=task.checker)
    assert off.solve(target, rot, task.goal).success


# ----------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"target_position": [0.3, 0.0]}, "target_position"),
        ({"target_position": [0.3, np.nan, 0.4]}, "target_position"),
        ({"target_position": "here"}, "target_position"),
        ({"target_rotation": np.ones((3, 3))}, "target_rotation"),
        ({"target_rotation": -np.eye(3)}, "target_rotation"),
        ({"target_rotation": np.eye(2)}, "target_rotation"),
        ({"q_seed": np.zeros(5)}, "q_seed"),
        ({"q_seed": [0, 0, 0, 0, 0, np.inf]}, "q_seed"),
        ({"q_seed": [0, 0, -0.5, 0, 0, 0]}, "q_seed"),  # J3 lower limit is 0
        ({"rng": 7}, "rng"),
    ],
)
def test_bad_inputs(solver, kwargs, name):
    args = {"target_position": [0.3, 0.0, 0.4]} | kwargs
    with pytest.raises(IKError) as exc:
        solver.solve(**args)
    assert exc.value.input == name
    assert name in str(exc.value)
    assert isinstance(exc.value, ReftrajError)


def test_bad_frame_and_checker(task, ur5):
    with pytest.raises(IKError, match="no_such_frame"):
        IKSolver(task.robot, frame="no_such_frame")
    panda_like = Robot.load("panda")
    from reftraj.collision import CollisionChecker

    with pytest.raises(IKError, match="checker"):
        IKSolver(task.robot, checker=CollisionChecker(panda_like))
    with pytest.raises(ConfigError, match="config"):
        IKSolver(ur5, config={"restarts": 1})  # type: ignore[arg-type]


def test_solve_many_shapes(task, solver):
    target, rot = _pose(task.robot, task.goal)
    targets = np.stack([target, target + np.array([0.01, 0.0, 0.0])])
    out = solver.solve_many(targets, rot, task.goal)
    assert len(out) == 2 and all(r.success for r in out)
    out = solver.solve_many(targets, np.stack([rot, rot]), task.goal)
    assert all(r.orientation_error <= 1e-3 for r in out)
    with pytest.raises(IKError, match="target_positions"):
        solver.solve_many(target)
    with pytest.raises(IKError, match="target_rotations"):
        solver.solve_many(targets, np.stack([rot, rot, rot]))


# ----------------------------------------------------------------------------- speed
def test_targets_around_bookshelf_goal(task, solver):
    """Every target of the benchmark's kind (within 50 mm of BookShelf task 2's goal) is
    reached; its speed is measured by benchmarks/perf_core.py, not asserted here."""
    target, rot = _pose(task.robot, task.goal)
    rng = np.random.default_rng(0)
    for _ in range(20):
        t = target + np.array([rng.uniform(-0.05, 0.05), 0.0, rng.uniform(-0.05, 0.05)])
        res = solver.solve(t, rot, task.goal, rng)
        assert res.success, res.message
        assert res.position_error <= 1e-3


def test_reach_bound_holds(task, ur5, panda):
    """The quick 'unreachable' answer must never refuse a reachable target."""
    from reftraj.ik.kinematics import reach_bound

    m = _synthetic_model()
    lo, hi = np.full(m.nq, -2.0), np.full(m.nq, 2.0)
    cases = [
        (r.model, r.frame_id(r.tcp_frame), r.limits.lower, r.limits.upper)
        for r in (task.robot, ur5, panda)
    ]
    cases.append((m, m.getFrameId("tip"), lo, hi))
    rng = np.random.default_rng(4)
    for model, fid, lower, upper in cases:
        centre, radius = reach_bound(model, fid, upper, lower)
        d = model.createData()
        qs = rng.uniform(lower, upper, size=(200, model.nq))
        qs[:50] = np.where(rng.random((50, model.nq)) < 0.5, lower, upper)  # extremes
        for q in qs:
            pin.framesForwardKinematics(model, d, q)
            assert np.linalg.norm(d.oMf[fid].translation - centre) <= radius + 1e-12


def test_non_unit_revolute_axis_is_refused():
    m = pin.Model()
    j = m.addJoint(
        0, pin.JointModelRevoluteUnaligned(np.array([0.0, 0.0, 2.0])), pin.SE3.Identity(), "bad"
    )
    m.addFrame(pin.Frame("tip", j, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    with pytest.raises(IKError, match="unit vector"):
        frame_pose_function(m, "tip")


def test_dls_fallback_when_ipopt_stops_early(task):
    """With one IPOPT iteration IPOPT cannot converge; the damped-least-squares fallback must
    still reach a nearby target."""
    s = IKSolver(task.robot, config=IKConfig(max_iterations=1), checker=task.checker)
    target, rot = _pose(task.robot, task.goal)
    target = target + np.array([0.03, 0.0, -0.02])
    res = s.solve(target, rot, task.goal)
    _check_solution(task.robot, res, target, rot, checker=task.checker)
    assert "dls fallback" in res.message
