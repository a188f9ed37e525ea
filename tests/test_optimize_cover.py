"""Covers of convex robot shapes by several balls: they contain the shape, are tighter than one
capsule, and let the optimizer express the UR5 (issue 14)."""

from __future__ import annotations

import importlib
import math

import coal
import numpy as np
import pinocchio as pin
import pytest

from reftraj.optimize import MinTimeProblem, OptimizeConfig, optimal_motion
from reftraj.optimize.cover import clip_slab, hull_cover
from reftraj.optimize.kinematics import fit_spheres
from reftraj.robot import Robot
from reftraj.verify import verify


def _hull_samples(points: np.ndarray, rng: np.random.Generator, n: int = 2000) -> np.ndarray:
    """The points and random convex combinations of 2-4 of them (inside their hull, many near
    its boundary)."""
    out = [points]
    for k in (2, 3, 4):
        idx = rng.integers(0, points.shape[0], size=(n, k))
        w = rng.dirichlet(np.ones(k), size=n)
        out.append(np.einsum("nk,nkd->nd", w, points[idx]))
    return np.concatenate(out)


def _outside(samples: np.ndarray, centres: np.ndarray, radii: np.ndarray) -> float:
    """How far [m] the sample farthest from every ball is outside its nearest one."""
    d = np.linalg.norm(samples[:, None] - centres[None], axis=2) - radii[None]
    return float(d.min(axis=1).max())


def _sphere(n: int) -> np.ndarray:
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    phi = math.pi * (3.0 - math.sqrt(5.0)) * k
    rho = np.sqrt(1.0 - z**2)
    return np.stack([rho * np.cos(phi), rho * np.sin(phi), z], axis=1)


def _reach(shape: coal.CollisionGeometry, centres: np.ndarray, radii: np.ndarray) -> float:
    """How far [m] the balls reach beyond ``shape``: the largest exact (Coal) distance of a
    point sampled on their spheres (independent of the cover's own measure)."""
    point, ident, tf = coal.Sphere(1e-12), coal.Transform3s(), coal.Transform3s()
    req, res = coal.DistanceRequest(), coal.DistanceResult()
    worst = 0.0
    for c, r in zip(centres, radii, strict=True):
        for p in c + r * _sphere(100):
            tf.setTranslation(p)
            res.clear()
            worst = max(worst, coal.distance(shape, ident, point, tf, req, res))
    return worst


def _local_cover(robot: Robot) -> dict[str, tuple[coal.CollisionGeometry, np.ndarray, np.ndarray]]:
    """Per convex robot geometry: its shape and its balls in the shape's own frame."""
    gm = robot.collision_model
    balls = fit_spheres(gm, gm.ngeoms, 0.003)
    out = {}
    for i, obj in enumerate(gm.geometryObjects):
        if not isinstance(obj.geometry, coal.ConvexBase | coal.Box | coal.Cylinder):
            continue
        mine = balls.of(i)
        rot, pos = np.asarray(obj.placement.rotation), np.asarray(obj.placement.translation)
        out[obj.name] = (obj.geometry, (balls.centres[mine] - pos) @ rot, balls.radii[mine])
    return out


def test_clip_slab_is_the_exact_piece() -> None:
    """A cube cut between two planes: the piece's points span exactly the slab of the cube."""
    cube = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    u = np.array([1.0, 1.0, 1.0]) / math.sqrt(3.0)
    piece = clip_slab(cube, u, -0.2, 0.5)
    s = piece @ u
    assert s.min() == pytest.approx(-0.2) and s.max() == pytest.approx(0.5)
    assert np.all(np.abs(piece) <= 1.0 + 1e-12)  # inside the cube
    # every point of the cube in the slab is a convex combination of the piece: its support
    # in any direction is at most the piece's
    rng = np.random.default_rng(1)
    inner = rng.uniform(-1, 1, (20000, 3))
    inner = inner[(inner @ u >= -0.2) & (inner @ u <= 0.5)]
    dirs = _sphere(200)
    assert np.all((inner @ dirs.T).max(axis=0) <= (piece @ dirs.T).max(axis=0) + 1e-12)


@pytest.mark.parametrize("robot_name", ["ur5", "panda"])
def test_the_cover_contains_every_link_hull(robot_name: str, ur5, panda) -> None:  # type: ignore[no-untyped-def]
    """Vertices and random convex combinations of each hull lie inside one of its balls."""
    robot = {"ur5": ur5, "panda": panda}[robot_name]
    rng = np.random.default_rng(0)
    covers = _local_cover(robot)
    assert len(covers) >= 7
    for name, (shape, centres, radii) in covers.items():
        pts = (
            np.asarray(shape.points(), float)
            if isinstance(shape, coal.ConvexBase)
            else np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
            * np.asarray(shape.halfSide)
        )
        assert _outside(_hull_samples(pts, rng), centres, radii) <= 1e-12, name


def test_box_and_cylinder_covers_contain_them() -> None:
    rng = np.random.default_rng(2)
    box = coal.Box(0.3, 0.1, 0.05)
    c, r = hull_cover(box)
    pts = rng.uniform(-1, 1, (20000, 3)) * np.asarray(box.halfSide)
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    assert _outside(np.concatenate([pts, corners * box.halfSide]), c, r) <= 1e-12
    cyl = coal.Cylinder(0.05, 0.3)
    c, r = hull_cover(cyl)
    a = rng.uniform(0, 2 * math.pi, 20000)
    rad = 0.05 * np.sqrt(rng.uniform(0, 1, 20000))
    rad[:2000] = 0.05  # on the rim
    z = rng.uniform(-0.15, 0.15, 20000)
    z[:1000] = 0.15
    pts = np.stack([rad * np.cos(a), rad * np.sin(a), z], axis=1)
    assert _outside(pts, c, r) <= 1e-12
    assert _reach(cyl, c, r) < 0.03  # one capsule around it reaches 5 cm beyond its ends


def test_the_cover_is_tighter_than_one_capsule(ur5) -> None:  # type: ignore[no-untyped-def]
    """The balls reach at most ~3 cm beyond each UR5 link (one capsule: 2.7-9.7 cm; the
    shoulder's 5.5 cm), at most 16 per link."""
    covers = _local_cover(ur5)
    reach = {name: _reach(shape, c, r) for name, (shape, c, r) in covers.items()}
    assert reach["shoulder_link_0"] < 0.03, reach
    assert max(reach.values()) < 0.035, reach
    assert max(r.shape[0] for _, _, r in covers.values()) <= 16


def test_the_ur5_start_and_goal_fit_the_optimizer() -> None:
    """The shoulder's cover no longer cuts into the table it stands above (it did by 13.5 mm
    with one capsule, and the optimizer refused every UR5 task)."""
    from reftraj.tasks import make_task

    task = make_task("ur5-bookshelf-1")
    prob = MinTimeProblem(task)
    assert prob.clearances(np.stack([task.start, task.goal])).min() >= 0.0
    # checks the endpoints, runs no start (a bound motion verifies here with direct=True)
    res = optimal_motion(task, seeds=(), config=OptimizeConfig(direct=False))
    assert res.trajectory is None and res.starts == ()


@pytest.mark.slow
def test_the_ur5_optimizes() -> None:
    """ur5-bookshelf-2, one start: a verified motion, faster than its Ruckig warm start (the
    obstacle-free bound, 0.7525 s, against 0.8085 s; 13 CPU seconds)."""
    from reftraj.tasks import make_task

    task = make_task("ur5-bookshelf-2")
    # the NLP (a bound motion verifies here: tests/test_optimize_direct.py)
    res = optimal_motion(task, seeds=(0,), config=OptimizeConfig(direct=False))
    assert res.trajectory is not None and res.optimized
    assert verify(res.trajectory, task, res.plant, clearance=False).ok
    start = res.starts[0]
    assert start.initial_time is not None and res.time is not None
    assert res.time < start.initial_time


def test_a_placement_keeps_the_cover_in_the_link_frame(ur5) -> None:  # type: ignore[no-untyped-def]
    """A geometry placed off its joint: the balls move with the placement (world check)."""
    gm = pin.GeometryModel()
    shape = coal.Box(0.2, 0.1, 0.1)
    place = pin.SE3(pin.utils.rotate("z", 0.7), np.array([0.1, -0.2, 0.3]))
    gm.addGeometryObject(pin.GeometryObject("b", 0, 0, place, shape))
    balls = fit_spheres(gm, 1, 0.003)
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    world = (corners * shape.halfSide) @ place.rotation.T + place.translation
    assert _outside(world, balls.centres, balls.radii) <= 1e-12


def test_bad_cover_settings_are_config_errors() -> None:
    from reftraj.errors import ConfigError

    box = coal.Box(0.1, 0.1, 0.1)
    with pytest.raises(ConfigError, match="tolerance must be > 0"):
        hull_cover(box, tolerance=0.0)
    with pytest.raises(ConfigError, match="max_balls must be >= 1"):
        hull_cover(box, max_balls=0)
    with pytest.raises(ConfigError, match="max_balls must be an integer"):
        hull_cover(box, max_balls=2.5)  # type: ignore[arg-type]


def test_covers_are_cached_on_disk(tmp_path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """A cover is written once and read back the same in a fresh process (here: with the
    in-process cache emptied and the rule made to fail); a damaged file is computed again;
    ``REFTRAJ_CACHE_DIR=off`` writes nothing."""
    cover = importlib.import_module("reftraj.optimize.cover")

    box = coal.Box(0.31, 0.12, 0.07)
    monkeypatch.setenv("REFTRAJ_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(cover, "_CACHE", {})
    c0, r0 = hull_cover(box)
    (path,) = (tmp_path / "covers").glob("*.npz")
    monkeypatch.setattr(cover, "_CACHE", {})

    def fail(*_: object) -> None:
        raise AssertionError("the cover was computed, not read")

    with monkeypatch.context() as m:
        m.setattr(cover, "_split", fail)
        c1, r1 = hull_cover(box)
    np.testing.assert_array_equal(c0, c1)
    np.testing.assert_array_equal(r0, r1)
    path.write_bytes(b"not an npz")  # damaged: computed again, the file replaced
    monkeypatch.setattr(cover, "_CACHE", {})
    c2, _ = hull_cover(box)
    np.testing.assert_array_equal(c0, c2)
    assert cover._load(path) is not None
    other = tmp_path / "off"
    monkeypatch.setenv("REFTRAJ_CACHE_DIR", "off")
    assert cover.cache_dir() is None
    monkeypatch.setattr(cover, "_CACHE", {})
    hull_cover(box)
    assert not other.exists() and len(list((tmp_path / "covers").glob("*.npz"))) == 1
