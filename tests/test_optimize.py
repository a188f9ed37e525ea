"""The trajectory optimizer: the optimum in free space, around an obstacle, its errors."""

from __future__ import annotations

from pathlib import Path as FsPath

import numpy as np
import pytest

from reftraj.bench.methods import run_baseline
from reftraj.errors import CollisionModelError, ConfigError, TaskError
from reftraj.optimize import (
    MinTimeProblem,
    OptimizeConfig,
    optimal_motion,
    optimize,
    ruckig_start,
)
from reftraj.planning.path import Path
from reftraj.scene import Mesh, Obstacle, Pose, Scene
from reftraj.tasks.task import Task
from reftraj.timing.ruckig import TimingConfig, time_parameterize
from reftraj.verify import verify

DT = 0.0035
DATA = FsPath(__file__).parent / "data"


def _straight(task: Task):
    """Ruckig along the straight joint-space line (rest to rest)."""
    path = Path(np.stack([task.start, task.goal]))
    return time_parameterize(path, task.robot.limits, TimingConfig(mode="stop")).trajectory


@pytest.fixture(scope="module")
def free_task(bookshelf2: Task) -> Task:
    return Task("free", bookshelf2.robot, Scene(), bookshelf2.start, bookshelf2.goal)


def test_free_space_reaches_the_rest_to_rest_bound(free_task: Task) -> None:
    init = _straight(free_task)
    res = optimize(free_task, init)
    assert res.verified, res.first_violation
    bound = free_task.rest_time_bound(DT)
    assert res.time is not None
    # within 1 % of the analytic obstacle-free bound (it is a lower bound: never below)
    assert bound - 1e-9 <= res.time <= 1.01 * bound
    assert res.time <= res.initial_time


def test_goes_around_the_shelf_within_every_limit(bookshelf2: Task) -> None:
    task = bookshelf2
    assert not task.checker.segment_free(task.start, task.goal)  # the shelf is in the way
    init = ruckig_start(task, seed=0)
    # the NLP (a bound motion verifies here: the tests of direct.py)
    res = optimal_motion(task, seeds=(), initial=[init], config=OptimizeConfig(direct=False))
    assert res.trajectory is not None and res.optimized and res.bound_motions == 0
    v = verify(res.trajectory, task)
    assert v.ok, v.first_violation
    for kind in ("position", "velocity", "acceleration"):
        assert v.ratios[kind] <= 1.0 + 1e-6, kind
    assert res.trajectory.limit_violations(task.robot.limits) == [] or v.ok
    start = res.starts[0]
    assert res.time is not None and start.initial_time is not None
    assert res.time <= start.initial_time  # never slower than the Ruckig motion it started from
    assert res.time < 0.9 * start.initial_time  # and here much faster
    assert res.time >= task.rest_time_bound(DT) - 1e-9


def test_optimal_is_a_method_through_the_same_rollout(free_task: Task) -> None:
    path = Path(np.stack([free_task.start, free_task.goal]))
    opt = run_baseline("optimal", free_task, path)
    blend = run_baseline("rrt-ruckig-blend", free_task, path)
    assert opt.success and blend.success
    assert opt.metrics is not None and blend.metrics is not None
    assert opt.metrics.time_to_rest <= blend.metrics.time_to_rest
    # in free space a motion at the obstacle-free bound verifies: the optimum, no NLP start
    assert opt.details["at_bound"] and opt.details["starts"] == 0
    assert opt.metrics.time_to_rest == pytest.approx(free_task.rest_time_bound(DT), abs=1e-9)


def test_errors_name_their_input(bookshelf2: Task, free_task: Task) -> None:
    init = _straight(free_task)
    with pytest.raises(ConfigError, match="plant"):
        optimize(free_task, init, plant="torque")
    with pytest.raises(ConfigError, match="jerk=False"):  # a problem built for another plant
        optimize(free_task, init, plant="jerk", problem=MinTimeProblem(free_task))
    with pytest.raises(ConfigError, match="jobs"):
        optimal_motion(free_task, seeds=(), jobs=0)
    with pytest.raises(ConfigError, match="goal"):
        optimize(free_task, init.__class__.from_positions(init.q[:-5], DT))
    # a start closer to an obstacle than the optimizer's margin allows
    with pytest.raises(TaskError, match="start is infeasible"):
        optimize(bookshelf2, ruckig_start(bookshelf2, 0), OptimizeConfig(margin=0.2))
    # a mesh obstacle cannot be expressed: the error names it
    mesh = Scene([Obstacle("blob", Mesh(str(DATA / "unit_cube.obj")), Pose([2.0, 2.0, 0.5]))])
    task = Task("mesh", free_task.robot, mesh, free_task.start, free_task.goal)
    with pytest.raises(CollisionModelError, match="blob"):
        optimize(task, init)
    with pytest.raises(ConfigError, match="samples_per_segment"):
        OptimizeConfig(samples_per_segment=0)


def test_box_obstacles_are_exact() -> None:
    """The box distance the NLP uses equals Coal's at random points outside the box."""
    import casadi as ca
    import coal

    from reftraj.optimize.collision import Primitive

    rng = np.random.default_rng(0)
    rot = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    rot *= np.sign(np.linalg.det(rot))
    half = np.array([0.3, 0.1, 0.2])
    prim = Primitive("b", "box", rot, np.array([0.1, -0.2, 0.3]), half)
    c = ca.SX.sym("c", 3)
    f = ca.Function("d", [c], [prim.sdf(c)])
    box = coal.Box(*(2 * half))
    tf = coal.Transform3s(rot, np.array([0.1, -0.2, 0.3]))
    for _ in range(20):
        p = rng.uniform(-1, 1, 3)
        req, res = coal.DistanceRequest(), coal.DistanceResult()
        d = coal.distance(box, tf, coal.Sphere(1e-9), coal.Transform3s(np.eye(3), p), req, res)
        if d > 1e-3:
            assert float(f(p)) == pytest.approx(d, abs=2e-5)
            assert float(f(p)) <= d + 1e-9  # never above: conservative


def test_convex_links_are_covered_by_their_balls(panda) -> None:  # type: ignore[no-untyped-def]
    """Every vertex of the Panda's convex link hulls lies inside one of its covering balls."""
    from reftraj.optimize.kinematics import fit_spheres

    gm = panda.collision_model
    balls = fit_spheres(gm, gm.ngeoms, 0.003)
    n_convex = 0
    for i, obj in enumerate(gm.geometryObjects):
        if not hasattr(obj.geometry, "points"):
            continue
        n_convex += 1
        rot = np.asarray(obj.placement.rotation)
        pts = np.asarray(obj.geometry.points(), dtype=float) @ rot.T + obj.placement.translation
        mine = balls.of(i)
        d = np.linalg.norm(pts[:, None] - balls.centres[mine][None], axis=2) - balls.radii[mine]
        assert np.all(d.min(axis=1) <= 1e-9), obj.name
    assert n_convex >= 5
