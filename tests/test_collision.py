"""Tests for reftraj.collision: CollisionChecker against raw Pinocchio/Coal calls.

References used here are computed independently of the checker's fast paths: the naive
all-pairs ``pinocchio.computeCollisions`` on a fresh ``GeometryData`` and ``coal.distance`` on
the placed geometries. Distances are compared to 1e-6 m.

The raw reference turns ``enable_contact`` on (coal's own default; Pinocchio's GeometryData
turns it off): with it off, Coal 3.0.3's GJK misses a few deep capsule-box penetrations (two in
20,000 random BookShelf configurations, 2.6 cm and 7 cm deep), and which ones depends on the
GJK guess left by earlier queries. ``test_deep_penetration_regression`` pins one of them.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
import pytest

from reftraj.collision import CollisionChecker, interpolate_segment
from reftraj.collision.motion import MotionQueries
from reftraj.errors import CollisionModelError, ConfigError
from reftraj.robot import Robot
from reftraj.scene import Scene
from reftraj.tasks import BOOKSHELF_GOALS_DEG, BOOKSHELF_START_DEG, Task, bookshelf_scene

DIST_TOL = 1e-6  # [m]
N_RANDOM = 2000


# ------------------------------------------------------------------------------- references


def raw_geom_data(checker: CollisionChecker) -> pin.GeometryData:
    """A fresh GeometryData of the checker's model, with the documented margins per pair
    (and coal's default ``enable_contact=True``, see the module docstring)."""
    gd = pin.GeometryData(checker.geom_model)
    for req, kind in zip(gd.collisionRequests, checker.pair_kinds, strict=True):
        req.security_margin = checker.self_margin if kind == "self" else checker.margin
        req.enable_contact = True
    return gd


def raw_collisions(checker: CollisionChecker, qs: np.ndarray) -> np.ndarray:
    """Naive all-pairs collision status of each configuration of ``qs`` (N, nq)."""
    model = checker.robot.model
    data, gd = model.createData(), raw_geom_data(checker)
    return np.array(
        [pin.computeCollisions(model, data, checker.geom_model, gd, q, True) for q in qs]
    )


def placed(checker: CollisionChecker, q: np.ndarray) -> tuple[list[str], pin.GeometryData]:
    """Geometry names (obstacles without the 'scene/' prefix) and placements at ``q``."""
    model = checker.robot.model
    data, gd = model.createData(), pin.GeometryData(checker.geom_model)
    pin.updateGeometryPlacements(model, data, checker.geom_model, gd, q)
    names = [g.name.removeprefix("scene/") for g in checker.geom_model.geometryObjects]
    return names, gd


def coal_distance(checker: CollisionChecker, q: np.ndarray, a: str, b: str) -> float:
    """Signed distance [m] between geometries ``a`` and ``b`` at ``q``, by coal.distance."""
    names, gd = placed(checker, q)
    i, j = names.index(a), names.index(b)
    gi, gj = checker.geom_model.geometryObjects[i], checker.geom_model.geometryObjects[j]
    req, res = coal.DistanceRequest(), coal.DistanceResult()
    return float(coal.distance(gi.geometry, gd.oMg[i], gj.geometry, gd.oMg[j], req, res))


def link_of(robot: Robot, geom_name: str) -> str:
    """The link (body frame) a robot collision geometry is attached to."""
    gm = robot.collision_model
    obj = gm.geometryObjects[gm.getGeometryId(geom_name)]
    return str(robot.model.frames[obj.parentFrame].name)


@pytest.fixture(scope="module")
def random_qs(bookshelf2: Task) -> np.ndarray:
    return bookshelf2.robot.random_configurations(np.random.default_rng(2019), N_RANDOM)


@pytest.fixture(scope="module")
def raw_status(bookshelf_checker: CollisionChecker, random_qs: np.ndarray) -> np.ndarray:
    return raw_collisions(bookshelf_checker, random_qs)


def start_q() -> np.ndarray:
    return np.radians([0.0, 8.0, 131.0, 0.0, 41.0, 180.0])


# ------------------------------------------------------------------------- pairs and model


def test_pairs_are_self_pairs_plus_moving_geometry_vs_obstacles(
    bookshelf_checker: CollisionChecker,
) -> None:
    c, robot = bookshelf_checker, bookshelf_checker.robot
    gm = robot.collision_model
    names = [g.name for g in gm.geometryObjects]
    self_pairs = {(names[p.first], names[p.second]) for p in gm.collisionPairs}
    moving = [g.name for g in gm.geometryObjects if g.parentJoint != 0]
    obstacles = list(c.scene.names)  # type: ignore[union-attr]
    scene_pairs = {(m, o) for m in moving for o in obstacles}
    got_self = {p for p, k in zip(c.pair_names, c.pair_kinds, strict=True) if k == "self"}
    got_scene = {p for p, k in zip(c.pair_names, c.pair_kinds, strict=True) if k == "scene"}
    assert got_self == self_pairs
    assert got_scene == scene_pairs
    assert c.n_pairs == len(self_pairs) + len(scene_pairs) == len(c.pair_names)
    assert "base_link_0" not in {a for a, _ in scene_pairs}  # the fixed base is checked once


@pytest.mark.parametrize("robot_fixture", ["melfa", "ur5", "panda"])
def test_srdf_disabled_pairs_are_not_checked(
    request: pytest.FixtureRequest, robot_fixture: str
) -> None:
    robot: Robot = request.getfixturevalue(robot_fixture)
    checker = CollisionChecker(robot)
    assert robot.disabled_pairs
    checked = set()
    for (a, b), kind in zip(checker.pair_names, checker.pair_kinds, strict=True):
        assert kind == "self"
        la, lb = link_of(robot, a), link_of(robot, b)
        checked.add((min(la, lb), max(la, lb)))
    assert not checked & set(robot.disabled_pairs)
    # not vacuous: some disabled pair has geometry on both links, so the SRDF removed it
    with_geometry = {link_of(robot, g.name) for g in robot.collision_model.geometryObjects}
    assert any(a in with_geometry and b in with_geometry for a, b in robot.disabled_pairs)


def test_bookshelf_checker_has_no_disabled_pair(bookshelf_checker: CollisionChecker) -> None:
    robot = bookshelf_checker.robot
    for (a, b), kind in zip(
        bookshelf_checker.pair_names, bookshelf_checker.pair_kinds, strict=True
    ):
        if kind == "self":
            la, lb = sorted((link_of(robot, a), link_of(robot, b)))
            assert (la, lb) not in robot.disabled_pairs


def test_overlapping_disabled_pair_is_not_a_collision(melfa: Robot) -> None:
    q = start_q()
    checker = CollisionChecker(melfa)
    assert ("link2", "link4") in melfa.disabled_pairs
    # link2 and link4 overlap at the start (and always): check it with coal directly
    assert coal_distance(checker, q, "link2_0", "link4_0") < 0.0
    # every pair that is checked is free, so nothing else collides
    assert all(coal_distance(checker, q, a, b) > 0.0 for a, b in checker.pair_names)
    assert not checker.in_collision(q)
    assert not checker.in_collision_batch(q[None])[0]
    assert checker.colliding_pairs(q) == []
    # control: with every pair enabled, the naive check does report the overlap
    full = melfa.collision_model.copy()
    full.addAllCollisionPairs()
    data, gd = melfa.model.createData(), pin.GeometryData(full)
    assert pin.computeCollisions(melfa.model, data, full, gd, q, False)


# ----------------------------------------------------------------------- single and batch


@pytest.mark.parametrize(("margin", "self_margin"), [(0.0, 0.0), (0.03, 0.0), (0.03, 0.01)])
def test_in_collision_agrees_with_raw_pinocchio(
    bookshelf2: Task, random_qs: np.ndarray, margin: float, self_margin: float
) -> None:
    checker = CollisionChecker(
        bookshelf2.robot, bookshelf2.scene, margin=margin, self_margin=self_margin
    )
    expected = raw_collisions(checker, random_qs)
    got = np.array([checker.in_collision(q) for q in random_qs])
    mismatch = np.flatnonzero(got != expected)
    assert mismatch.size == 0, f"{mismatch.size} mismatches, first at {random_qs[mismatch[0]]}"
    # both outcomes are well represented, so the comparison means something
    assert 0.1 < expected.mean() < 0.9
    unchecked = np.array([checker.collides_unchecked(q) for q in random_qs[:200]])
    np.testing.assert_array_equal(unchecked, expected[:200])


@pytest.mark.parametrize("margin", [0.0, 0.03])
def test_in_collision_agrees_with_signed_distance(
    bookshelf2: Task, random_qs: np.ndarray, margin: float
) -> None:
    """Collision within the margin <=> some pair's signed distance is below its margin."""
    checker = CollisionChecker(bookshelf2.robot, bookshelf2.scene, margin=margin)
    margins = np.array([margin if k == "scene" else 0.0 for k in checker.pair_kinds])
    qs = random_qs[:500]
    below = np.array([np.any(checker.distances(q) < margins) for q in qs])
    got = np.array([checker.in_collision(q) for q in qs])
    np.testing.assert_array_equal(got, below)
    np.testing.assert_array_equal(checker.in_collision_batch(qs), below)


#: A configuration whose tool capsule is 2.6 cm deep in the BookShelf floor (found among
#: seeded random samples); Pinocchio's default request (GJK only) reports it free.
DEEP_IN_FLOOR = [
    0.12806201026761865,
    1.3569131899330715,
    1.21111157984793,
    -1.222095381874031,
    -0.14345568785767449,
    -5.749157854415106,
]


def test_deep_penetration_regression(bookshelf2: Task) -> None:
    q = np.array(DEEP_IN_FLOOR)
    checker = CollisionChecker(bookshelf2.robot, bookshelf2.scene)
    assert coal_distance(checker, q, "tool_0", "floor") == pytest.approx(-0.0265, abs=1e-3)
    assert checker.in_collision(q)
    assert checker.in_collision_batch(q[None])[0]
    assert ("tool_0", "floor") in checker.colliding_pairs(q)
    assert checker.distance(q).distance < 0
    assert not checker.segment_free(q, q)


def test_margin_makes_more_collisions(
    bookshelf2: Task, random_qs: np.ndarray, raw_status: np.ndarray
) -> None:
    wide = CollisionChecker(bookshelf2.robot, bookshelf2.scene, margin=0.03)
    wide_status = wide.in_collision_batch(random_qs)
    assert np.all(wide_status >= raw_status)  # a collision at margin 0 is one at 0.03
    assert wide_status.sum() > raw_status.sum()


def test_batch_agrees_with_single_calls(
    bookshelf_checker: CollisionChecker, random_qs: np.ndarray, raw_status: np.ndarray
) -> None:
    single = np.array([bookshelf_checker.in_collision(q) for q in random_qs])
    batch = bookshelf_checker.in_collision_batch(random_qs)
    assert batch.shape == (N_RANDOM,) and batch.dtype == np.bool_
    np.testing.assert_array_equal(batch, single)
    np.testing.assert_array_equal(batch, raw_status)
    assert bookshelf_checker.in_collision_batch(np.zeros((0, 6))).shape == (0,)


def test_any_in_collision(
    bookshelf_checker: CollisionChecker, random_qs: np.ndarray, raw_status: np.ndarray
) -> None:
    free = random_qs[~raw_status]
    hit = random_qs[raw_status]
    assert not bookshelf_checker.any_in_collision(free[:500])
    assert not bookshelf_checker.any_in_collision(free[:3])  # small batches go one by one
    assert not bookshelf_checker.any_in_collision(np.zeros((0, 6)))
    mixed = np.concatenate([free[:300], hit[:1], free[300:600]])
    assert bookshelf_checker.any_in_collision(mixed)
    assert bookshelf_checker.any_in_collision(np.concatenate([free[:2], hit[:1]]))


def test_is_valid_combines_limits_and_collision(
    bookshelf_checker: CollisionChecker, random_qs: np.ndarray, raw_status: np.ndarray
) -> None:
    free_q = random_qs[np.argmin(raw_status)]
    hit_q = random_qs[np.argmax(raw_status)]
    assert bookshelf_checker.is_valid(free_q)
    assert not bookshelf_checker.is_valid(hit_q)
    outside = free_q.copy()
    outside[2] = -0.1  # J3 lower limit is 0
    assert not bookshelf_checker.is_valid(outside)


# -------------------------------------------------------------------------------- distance


def test_distance_sign_pair_and_coal_agreement(
    bookshelf_checker: CollisionChecker, random_qs: np.ndarray, raw_status: np.ndarray
) -> None:
    c = bookshelf_checker
    hits = random_qs[raw_status][:20]
    frees = random_qs[~raw_status][:20]
    for q, colliding in [(q, True) for q in hits] + [(q, False) for q in frees]:
        d = c.distance(q)
        assert (d.distance < 0.0) if colliding else (d.distance > 0.0), (q, d)
        assert d.pair in c.pair_names
        assert d.kind == c.pair_kinds[c.pair_names.index(d.pair)]
        assert d.distance == pytest.approx(coal_distance(c, q, *d.pair), abs=DIST_TOL)


def test_distances_are_per_pair_and_minimum_is_distance(
    bookshelf_checker: CollisionChecker, random_qs: np.ndarray
) -> None:
    c = bookshelf_checker
    for q in random_qs[:5]:
        ds = c.distances(q)
        assert ds.shape == (c.n_pairs,)
        expected = [coal_distance(c, q, a, b) for a, b in c.pair_names]
        np.testing.assert_allclose(ds, expected, atol=DIST_TOL)
        assert c.distance(q).distance == pytest.approx(ds.min(), abs=1e-9)
        scene = [d for d, k in zip(ds, c.pair_kinds, strict=True) if k == "scene"]
        self_ = [d for d, k in zip(ds, c.pair_kinds, strict=True) if k == "self"]
        assert c.clearance(q) == pytest.approx(min(scene), abs=1e-9)
        assert c.distance(q, kind="self").distance == pytest.approx(min(self_), abs=1e-9)
        assert c.distance(q, kind="scene").kind == "scene"


def test_distance_kind_is_validated(bookshelf_checker: CollisionChecker) -> None:
    with pytest.raises(ConfigError, match="kind"):
        bookshelf_checker.distance(start_q(), kind="obstacles")


def test_distance_without_pairs_is_infinite(melfa: Robot) -> None:
    checker = CollisionChecker(melfa)
    assert math.isinf(checker.clearance(start_q()))  # no obstacle


def test_colliding_pairs(
    bookshelf_checker: CollisionChecker, random_qs: np.ndarray, raw_status: np.ndarray
) -> None:
    c = bookshelf_checker
    q = random_qs[np.argmax(raw_status)]
    pairs = c.colliding_pairs(q)
    assert pairs
    for a, b in pairs:
        assert coal_distance(c, q, a, b) <= DIST_TOL
    assert c.colliding_pairs(random_qs[np.argmin(raw_status)]) == []


# --------------------------------------------------------------------------------- margins


def probe_scene(melfa: Robot, gap: float) -> Scene:
    """A 0.1 m box whose top face is ``gap`` [m] below the tool tip at the start pose (tool
    pointing straight down: the tip of the tool capsule is the tcp)."""
    tcp = melfa.frame_position(start_q(), "tcp")
    scene = Scene(name="probe")
    scene.add_box("block", (0.1, 0.1, 0.1), tcp - (0.0, 0.0, gap + 0.05))
    return scene


def test_margin_semantics(melfa: Robot) -> None:
    scene = probe_scene(melfa, 0.02)
    exact = CollisionChecker(melfa, scene)
    q = start_q()
    assert exact.clearance(q) == pytest.approx(0.02, abs=DIST_TOL)
    assert exact.distance(q, kind="scene").pair == ("tool_0", "block")
    assert not CollisionChecker(melfa, scene, margin=0.01).in_collision(q)
    assert not CollisionChecker(melfa, scene, margin=0.0199).in_collision(q)
    assert CollisionChecker(melfa, scene, margin=0.0201).in_collision(q)
    wide = CollisionChecker(melfa, scene, margin=0.03)
    assert wide.in_collision(q)
    assert wide.in_collision_batch(q[None])[0]
    assert wide.colliding_pairs(q) == [("tool_0", "block")]
    # the distance itself does not subtract the margin
    assert wide.clearance(q) == pytest.approx(0.02, abs=DIST_TOL)


def test_self_margin_applies_to_self_pairs_only(melfa: Robot) -> None:
    q = start_q()
    plain = CollisionChecker(melfa)
    d = plain.distance(q, kind="self")
    assert d.distance > 0
    assert not CollisionChecker(melfa, self_margin=0.9 * d.distance).in_collision(q)
    assert CollisionChecker(melfa, self_margin=1.1 * d.distance).in_collision(q)
    scene = probe_scene(melfa, 0.02)
    assert not CollisionChecker(melfa, scene, margin=0.0, self_margin=0.0).in_collision(q)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"margin": -0.01}, "margin must be a finite number >= 0"),
        ({"margin": math.nan}, "margin must be a finite number >= 0"),
        ({"margin": math.inf}, "margin must be a finite number >= 0"),
        ({"self_margin": -1.0}, "self_margin"),
        ({"resolution": 0.0}, "resolution must be > 0"),
        ({"resolution": -0.1}, "resolution must be > 0"),
        ({"resolution": math.nan}, "resolution must be > 0"),
        ({"n_threads": 0}, "n_threads must be >= 1"),
        ({"dt": 0.0}, "dt must be a finite number > 0"),
        ({"dt": math.inf}, "dt must be a finite number > 0"),
        ({"tolerance": -1e-4}, "tolerance must be a finite number > 0"),
    ],
)
def test_bad_checker_settings(melfa: Robot, kwargs: dict[str, float], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        CollisionChecker(melfa, None, **kwargs)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "bad", [np.zeros(5), np.zeros(7), np.zeros((2, 6)), [0, 0, math.nan, 0, 0, 0], [math.inf] * 6]
)
def test_bad_configurations_are_config_errors(
    bookshelf_checker: CollisionChecker, bad: object
) -> None:
    c = bookshelf_checker
    for call in (c.in_collision, c.is_valid, c.distance, c.distances, c.colliding_pairs):
        with pytest.raises(ConfigError, match="q"):
            call(bad)  # type: ignore[operator]
    with pytest.raises(ConfigError, match="q1"):
        c.segment_free(start_q(), bad)  # type: ignore[arg-type]


@pytest.mark.parametrize("bad", [np.zeros((3, 5)), np.zeros(6), np.full((2, 6), math.nan)])
def test_bad_batches_are_config_errors(bookshelf_checker: CollisionChecker, bad: object) -> None:
    with pytest.raises(ConfigError, match="qs"):
        bookshelf_checker.in_collision_batch(bad)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="qs"):
        bookshelf_checker.any_in_collision(bad)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="path"):
        bookshelf_checker.first_collision(bad)


# ------------------------------------------------------------------------ segments, paths


def test_interpolate_segment_spacing() -> None:
    q0, q1 = np.zeros(3), np.array([0.3, -0.4, 0.0])  # length 0.5
    pts = interpolate_segment(q0, q1, 0.07)
    np.testing.assert_array_equal(pts[0], q0)
    np.testing.assert_allclose(pts[-1], q1, atol=1e-15)
    steps = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    assert steps.max() <= 0.07 + 1e-12
    assert len(pts) == 9  # ceil(0.5 / 0.07) = 8 equal parts
    assert len(interpolate_segment(q0, q0, 0.1)) == 2


def random_segments(checker: CollisionChecker, n: int, seed: int) -> list[np.ndarray]:
    """``n`` seeded segments with free ends, shape (2, nq) each: half anywhere in the joint
    range (up to 1 rad long), half from near the BookShelf start towards a goal (more often
    blocked)."""
    robot, rng = checker.robot, np.random.default_rng(seed)
    lo, hi = robot.limits.lower, robot.limits.upper
    start = np.radians(BOOKSHELF_START_DEG)
    goals = [np.radians(g) for g in BOOKSHELF_GOALS_DEG.values()]
    out: list[np.ndarray] = []
    while len(out) < n:
        if len(out) % 2:
            q0 = robot.random_configuration(rng)
            step = rng.normal(size=robot.nq)
            q1 = q0 + step * rng.uniform(0.2, 1.0) / np.linalg.norm(step)
        else:
            q0 = start + rng.normal(0.0, 0.15, robot.nq)
            q1 = goals[len(out) % 6] + rng.normal(0.0, 0.15, robot.nq)
            q1 = q0 + rng.uniform(0.3, 1.0) * (q1 - q0)
        q0, q1 = np.clip(q0, lo, hi), np.clip(q1, lo, hi)
        if not raw_collisions(checker, np.stack([q0, q1])).any():
            out.append(np.stack([q0, q1]))
    return out


def test_segment_free_matches_dense_manual_check(bookshelf_checker: CollisionChecker) -> None:
    """On 60 seeded segments, a segment certified free has no collision in a naive check of
    points 0.0025 rad apart, whatever the piece length (``resolution``); the certificate is
    conservative only within its tolerance, so it agrees with the dense check on these
    segments (none grazes an obstacle that closely)."""
    c = bookshelf_checker
    n_blocked = 0
    for q0, q1 in random_segments(c, 60, seed=5):
        length = float(np.linalg.norm(q1 - q0))
        dense = np.linspace(0, 1, math.ceil(length / 0.0025) + 1)[:, None] * (q1 - q0) + q0
        dense_free = not raw_collisions(c, dense).any()
        free = c.segment_free(q0, q1)
        for res in (0.01, 1.0):
            assert c.segment_free(q0, q1, resolution=res) == free, (q0, q1, res)
        assert not (free and not dense_free), (q0, q1)  # never free where samples collide
        assert free == dense_free, (q0, q1)
        n_blocked += not free
    assert n_blocked >= 3  # some segments are blocked, so the test has teeth


def test_segment_free_finds_a_collision_in_the_middle(melfa: Robot) -> None:
    """A small sphere at the tool tip of the start pose; turning J1 by +-0.2 rad moves the tip
    0.06 m to either side, so both ends are free and only the middle collides."""
    tcp = melfa.frame_position(start_q(), "tcp")
    scene = Scene(name="ball")
    scene.add_sphere("ball", 0.01, tcp)
    c = CollisionChecker(melfa, scene)
    q0, q1 = start_q(), start_q()
    q0[0] -= 0.2
    q1[0] += 0.2
    assert not c.in_collision(q0) and not c.in_collision(q1)
    assert c.in_collision(start_q())
    assert not c.segment_free(q0, q1)
    assert not c.segment_free(q0, q1, resolution=0.05)
    # certified: a piece length longer than the segment changes the cost, not the answer
    assert not c.segment_free(q0, q1, resolution=1.0)
    assert c.segment_free(q0, q0)
    coarse = CollisionChecker(melfa, scene, resolution=1.0)
    assert not coarse.segment_free(q0, q1)
    assert not coarse.segment_free(q0, q1, resolution=0.01)
    for bad in (0.0, -0.01, math.nan):
        with pytest.raises(ConfigError, match="resolution"):
            c.segment_free(q0, q1, resolution=bad)


def test_path_free_and_first_collision(tasks: dict[str, Task]) -> None:
    bs1, bs2 = tasks["bookshelf-1"], tasks["bookshelf-2"]
    c = bs2.checker
    start = bs2.start
    # independently: the BS1 line is free and the BS2 line collides, at 0.002 rad
    line1 = interpolate_segment(bs1.goal, start, 0.002)
    line2 = interpolate_segment(start, bs2.goal, 0.002)
    assert not raw_collisions(c, line1).any()
    assert raw_collisions(c, line2).any()

    path = np.stack([bs1.goal, start, bs2.goal])
    assert c.first_collision(path) == 1
    assert not c.path_free(path)
    assert c.first_collision(np.stack([bs2.goal, start, bs1.goal])) == 0
    assert c.first_collision(np.stack([bs1.goal, start])) is None
    assert c.path_free(np.stack([bs1.goal, start, bs1.goal]))

    class HasWaypoints:
        waypoints = path

    assert c.first_collision(HasWaypoints()) == 1
    # one waypoint
    assert c.first_collision(start[None]) is None
    hit = line2[np.argmax(raw_collisions(c, line2))]
    assert c.first_collision(hit[None]) == 0
    with pytest.raises(ConfigError, match="no waypoint"):
        c.first_collision(np.zeros((0, 6)))


# ---------------------------------------------------------------------- construction errors


def test_fixed_base_colliding_with_obstacle(melfa: Robot) -> None:
    scene = Scene(name="bad")
    scene.add_box("crate", (0.2, 0.2, 0.1), (0.0, 0.0, 0.16))  # around the base cylinder
    with pytest.raises(CollisionModelError, match=r"base_link_0.*crate") as err:
        CollisionChecker(melfa, scene)
    assert err.value.input == "crate"


def test_obstacle_near_but_clear_of_base_is_fine(melfa: Robot) -> None:
    scene = Scene(name="ok")
    scene.add_box("crate", (0.2, 0.2, 0.1), (0.3, 0.0, 0.16))  # base radius 0.09
    CollisionChecker(melfa, scene)


def test_stale_after_scene_change(melfa: Robot) -> None:
    scene = bookshelf_scene()
    c = CollisionChecker(melfa, scene)
    assert not c.stale
    scene.add_box("extra", (0.1, 0.1, 0.1), (0.5, 0.5, 0.5))
    assert c.stale
    fresh = CollisionChecker(melfa, scene)
    assert not fresh.stale
    assert "extra" in {b for _, b in fresh.pair_names}
    assert "extra" not in {b for _, b in c.pair_names}
    assert not CollisionChecker(melfa).stale  # no scene, never stale


# ------------------------------------------------------------------ continuous (certified)


def test_default_dt_is_the_simulators() -> None:
    from reftraj import collision, sim

    assert collision.DEFAULT_DT == sim.DEFAULT_DT


def board_scene(melfa: Robot, height: float, thickness: float = 0.02) -> Scene:
    """A vertical board ``thickness`` [m] thick (along y, the direction the tool tip moves when
    J1 turns at the start pose), 0.2 m deep (x) and 0.3 m tall, its top ``height`` [m] above the
    tool tip at the start pose; centred under the tip."""
    tcp = melfa.frame_position(start_q(), "tcp")
    scene = Scene(name="board")
    scene.add_box("board", (0.2, thickness, 0.3), tcp - (0.0, 0.0, 0.15 - height))
    return scene


def j1_step(delta: float) -> tuple[np.ndarray, np.ndarray]:
    q0, q1 = start_q(), start_q()
    q0[0] -= delta / 2
    q1[0] += delta / 2
    return q0, q1


def test_step_through_a_board_is_a_collision(melfa: Robot) -> None:
    """The tool tip crosses a 20 mm board (its top 5 cm above the tip, so the board cuts the
    tool): both ends are free, only the middle collides; every certified check says so."""
    c = CollisionChecker(melfa, board_scene(melfa, 0.05))
    q0, q1 = j1_step(0.3)  # the tip moves ~90 mm sideways
    assert not c.in_collision(q0) and not c.in_collision(q1)
    assert c.in_collision(start_q())
    assert c.motion_function()(q0, q1)
    assert c.motion_function()(q1, q0)
    assert not c.motion_free(q0, q1)
    assert not c.segment_free(q0, q1)
    assert not c.path_free(np.stack([q0, q1]))
    assert c.first_collision(np.stack([q0, q0, q1])) == 1
    assert c.first_colliding_segment(np.stack([q0, q0]), np.stack([q0, q1])) == 1
    # the board moved away: the same motion is free
    far = CollisionChecker(melfa, board_scene(melfa, -0.05))
    assert far.motion_free(q0, q1) and far.segment_free(q0, q1)
    assert not far.motion_function()(q0, q1)


def test_margin_applies_along_the_motion(melfa: Robot) -> None:
    """The tip passes 20 mm above a 20 mm board; at the ends it is > 30 mm from it. A 30 mm
    margin makes the motion a collision, a 10 mm margin leaves it free."""
    scene = board_scene(melfa, -0.02)
    q0, q1 = j1_step(0.3)
    exact = CollisionChecker(melfa, scene)
    assert exact.clearance(start_q()) == pytest.approx(0.02, abs=1e-3)
    assert min(exact.clearance(q0), exact.clearance(q1)) > 0.03
    wide = CollisionChecker(melfa, scene, margin=0.03)
    assert not wide.in_collision(q0) and not wide.in_collision(q1)
    assert not wide.motion_free(q0, q1) and not wide.segment_free(q0, q1)
    narrow = CollisionChecker(melfa, scene, margin=0.01)
    assert narrow.motion_free(q0, q1) and narrow.segment_free(q0, q1)


def test_level_margins_and_self_pair_bounds(bookshelf_checker: CollisionChecker) -> None:
    c = CollisionChecker(
        bookshelf_checker.robot, bookshelf_checker.scene, margin=0.01, self_margin=0.005
    )
    base = np.array([0.005 if k == "self" else 0.01 for k in c.pair_kinds])
    assert c.step_bound is not None and c.joint_reach is not None
    vdt = c.robot.limits.velocity * c.dt
    np.testing.assert_allclose(c.pair_motion_bounds(vdt), c.step_bound, rtol=1e-12)
    np.testing.assert_allclose(c.level_margins(0), base + c.step_bound, rtol=1e-8)
    np.testing.assert_allclose(c.level_margins(2), base + c.step_bound / 2, rtol=1e-8)
    finest = c.level_margins(c.n_levels - 1) - base
    assert finest.max() <= c.tolerance < 1.5 * finest.max()
    model, gm = c.robot.model, c.geom_model
    names = [g.name for g in gm.geometryObjects]

    def moved_by(name: str) -> np.ndarray:  # q indices of the joints above the geometry
        mask, j = np.zeros(model.nq, dtype=bool), gm.geometryObjects[names.index(name)].parentJoint
        while j > 0:
            mask[model.joints[j].idx_q] = True
            j = model.parents[j]
        return mask

    for p, ((a, b), kind) in enumerate(zip(c.pair_names, c.pair_kinds, strict=True)):
        ra = c.joint_reach[:, names.index(a)]
        if kind == "scene":
            np.testing.assert_array_equal(c._certifier.pair_reach[:, p], ra)
        else:  # the joints above the common ancestor move both rigidly: they do not count
            rb = c.joint_reach[:, names.index(b)]
            keep = ~(moved_by(a) & moved_by(b))
            np.testing.assert_allclose(c._certifier.pair_reach[:, p], (ra + rb) * keep, rtol=1e-12)
    # J1 moves link1 and the tool together: their self pair bound leaves J1 out
    p = c.pair_names.index(("link1_0", "tool_0"))
    assert c._certifier.pair_reach[0, p] == 0.0 and c._certifier.pair_reach[1:, p].sum() > 0.0
    with pytest.raises(ConfigError, match="level"):
        c.level_margins(c.n_levels)


def capsule_points(c: CollisionChecker, q: np.ndarray) -> list[tuple[np.ndarray, float]]:
    """World positions of the two ends of each robot capsule at ``q`` and its radius."""
    _, gd = placed(c, q)
    out = []
    for g, obj in enumerate(c.geom_model.geometryObjects[: c.robot.collision_model.ngeoms]):
        h = obj.geometry.halfLength
        ends = np.array([gd.oMg[g].act(np.array([0.0, 0.0, s * h])) for s in (-1.0, 1.0)])
        out.append((ends, float(obj.geometry.radius)))
    return out


def test_joint_reach_bounds_the_distance_from_each_axis(
    bookshelf_checker: CollisionChecker,
) -> None:
    """Over 300 random configurations, every capsule's ends (plus its radius) stay within
    R[j, g] of joint j's axis, and along random steps no capsule end moves farther than the
    step's motion bound."""
    c = bookshelf_checker
    robot, model = c.robot, c.robot.model
    assert c.joint_reach is not None
    rng = np.random.default_rng(11)
    data = model.createData()
    axes = {"JointModelRX": 0, "JointModelRY": 1, "JointModelRZ": 2}
    worst = 0.0
    for q in robot.random_configurations(rng, 300):
        pin.forwardKinematics(model, data, q)
        caps = capsule_points(c, q)
        for j in range(1, model.njoints):
            o = data.oMi[j].translation
            a = data.oMi[j].rotation[:, axes[model.joints[j].shortname()]]
            for g, (ends, r) in enumerate(caps):
                reach = c.joint_reach[model.joints[j].idx_q, g]
                if reach == 0.0:
                    continue
                rel = ends - o
                dist = np.linalg.norm(rel - np.outer(rel @ a, a), axis=1).max() + r
                assert dist <= reach + 1e-12, (j, g, dist, reach)
                worst = max(worst, dist / reach)
        dq = rng.uniform(-1, 1, robot.nq) * robot.limits.velocity * c.dt * 3
        sub = [capsule_points(c, q + s * dq) for s in np.linspace(0.0, 1.0, 9)]
        moved = max(
            np.linalg.norm(sub[k][g][0] - sub[0][g][0], axis=1).max()
            for k in range(9)
            for g in range(len(caps))
        )
        assert moved <= c.motion_bound(dq) + 1e-12
    assert worst > 0.7  # the bound is not absurdly loose somewhere


def random_steps(c: CollisionChecker, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """``n`` random steps of up to a full-speed step (each joint uniform in +-v dt) from
    configurations drawn by ``robot.random_configuration``, clipped into the limits."""
    robot, rng = c.robot, np.random.default_rng(seed)
    q0 = np.stack([robot.random_configuration(rng) for _ in range(n)])
    dq = rng.uniform(-1.0, 1.0, (n, robot.nq)) * robot.limits.velocity * c.dt
    return q0, np.clip(q0 + dq, robot.limits.lower, robot.limits.upper)


def dense_collides(c: CollisionChecker, q0: np.ndarray, q1: np.ndarray, n_sub: int) -> np.ndarray:
    """Whether any of ``n_sub + 1`` equally spaced configurations of each step collides."""
    frac = np.linspace(0.0, 1.0, n_sub + 1)[:, None, None]
    pts = (q0[None] + frac * (q1 - q0)[None]).reshape(-1, q0.shape[1])
    return c.in_collision_batch(pts).reshape(n_sub + 1, -1).any(axis=0)


def check_random_steps(c: CollisionChecker, n: int, seed: int) -> dict[str, float]:
    """Certified (motion_function) vs 200 dense sub-steps on ``n`` random steps: the
    certificate never says free where a sub-step collides. Returns the counts."""
    q0, q1 = random_steps(c, n, seed)
    motion = c.motion_function()
    cert = np.array([motion(a, b) for a, b in zip(q0, q1, strict=True)])
    start = c.in_collision_batch(q0)
    cert |= start  # motion_function does not check q_from itself
    dense = np.zeros(n, dtype=bool)
    dense[cert] = True  # placeholder: only the certified-free steps need the dense check
    free = np.flatnonzero(~cert)
    dense[free] = dense_collides(c, q0[free], q1[free], 200)
    unsound = int(dense[free].sum())
    assert unsound == 0, f"{unsound} steps certified free collide at a sub-step"
    # the false-positive rate needs the dense status of the certified-colliding steps too
    hit = np.flatnonzero(cert)
    dense[hit] = dense_collides(c, q0[hit], q1[hit], 200)
    n_free = int((~dense).sum())
    false_pos = int((cert & ~dense).sum())
    ends_free = ~start & ~c.in_collision_batch(q1)
    return {
        "n": n,
        "dense_free": n_free,
        "false_positives": false_pos,
        "rate": false_pos / max(n_free, 1),
        "middle_only": int((dense & ends_free).sum()),
    }


def test_random_steps_certified_vs_dense(bookshelf_checker: CollisionChecker, kernels: str) -> None:
    """1,500 random steps (the 10,000-step version is marked slow): no step certified free
    collides at one of 200 sub-steps; false positives stay rare."""
    out = check_random_steps(bookshelf_checker, 1500, seed=3)
    assert out["dense_free"] > 500  # both outcomes are well represented
    assert out["rate"] < 0.02, out


@pytest.mark.slow
def test_random_steps_certified_vs_dense_10k(bookshelf_checker: CollisionChecker) -> None:
    out = check_random_steps(bookshelf_checker, 10_000, seed=4)
    print("certified vs dense on 10k random steps:", out)
    assert out["rate"] < 0.02, out


def test_motion_function_kernel_matches_numpy(bookshelf_checker: CollisionChecker) -> None:
    from reftraj import _jit
    from reftraj.collision.certify import half_step_kernel, half_step_numpy

    if not _jit.available():
        pytest.skip("numba is not installed")
    c = bookshelf_checker
    q0, q1 = random_steps(c, 200, seed=8)
    q1 = q0 + 3.0 * (q1 - q0)
    mid_a, mid_b, absd = np.zeros(6), np.zeros(6), np.zeros(6)
    acc = np.zeros(c.n_pairs)
    for a, b in zip(q0, q1, strict=True):
        s_a = half_step_kernel(a, b, c._certifier.unit, mid_a, absd)
        s_b = half_step_numpy(a, b, c._certifier.unit, mid_b, absd, acc)
        assert s_a == pytest.approx(s_b, rel=1e-12)
        assert mid_a.tobytes() == mid_b.tobytes()
        # the fraction bounds the step for every pair, and is at most the max joint fraction
        bound = c.pair_motion_bounds(b - a) / 2
        assert np.all(bound <= s_a * c.step_bound * (1 + 1e-12))
        assert s_a <= 0.5 * np.max(np.abs(b - a) / (c.robot.limits.velocity * c.dt)) + 1e-12


def test_motion_function_handles_long_and_zero_motions(bookshelf_checker: CollisionChecker) -> None:
    c = bookshelf_checker
    motion = c.motion_function()
    q = np.array(DEEP_IN_FLOOR)
    free_q = start_q()
    assert motion(free_q, q)  # ends in collision
    assert motion(q, q) and not motion(free_q, free_q)  # no motion: the end itself
    assert c.motion_free(free_q, free_q) and not c.motion_free(q, q)
    assert not c.motion_free(q, free_q)  # motion_free checks the first end too
    # five full-speed steps in one call: cut into pieces, same answer as segment_free
    task_goal = np.radians(BOOKSHELF_GOALS_DEG[1])
    far = free_q + 5 * c.robot.limits.velocity * c.dt * np.sign(task_goal - free_q)
    assert motion(free_q, far) == (not c.segment_free(free_q, far))
    with pytest.raises(ConfigError, match="q1"):
        c.motion_free(free_q, np.zeros(5))


def test_unsupported_joint_is_reported(melfa: Robot, monkeypatch: pytest.MonkeyPatch) -> None:
    import reftraj.collision.reach as reach

    monkeypatch.setattr(reach, "_REVOLUTE_AXES", {})
    c = CollisionChecker(melfa)
    assert c.joint_reach is None
    assert not c.in_collision(start_q())  # the point checks still work
    with pytest.raises(CollisionModelError, match="revolute and prismatic"):
        c.motion_function()
    with pytest.raises(CollisionModelError, match="J1"):
        c.segment_free(start_q(), start_q())


def test_steps_near_the_shelf_certified_vs_dense(tasks: dict[str, Task]) -> None:
    """500 full-speed-bounded steps from around the six BookShelf goals (inside the shelf, near
    its boards, where certificates are hardest): never free where a sub-step collides."""
    c = tasks["bookshelf-2"].checker
    lim = c.robot.limits
    rng = np.random.default_rng(6)
    goals = [tasks[f"bookshelf-{k}"].goal for k in range(1, 7)]
    q0 = np.clip(
        [goals[i % 6] + rng.normal(0.0, 0.08, 6) for i in range(500)], lim.lower, lim.upper
    )
    dq = rng.uniform(-1.0, 1.0, q0.shape) * lim.velocity * c.dt
    q1 = np.clip(q0 + dq, lim.lower, lim.upper)
    motion = c.motion_function()
    cert = np.array([motion(a, b) for a, b in zip(q0, q1, strict=True)]) | c.in_collision_batch(q0)
    dense = dense_collides(c, q0, q1, 200)
    assert not np.any(~cert & dense)
    assert 100 < int((~dense).sum()) < 490  # both outcomes are well represented
    assert int((cert & ~dense).sum()) <= 0.02 * int((~dense).sum())


def test_api_page_lists_the_inherited_motion_queries() -> None:
    # mkdocs documents no inherited member unless docs/api/index.md names it
    page = (Path(__file__).resolve().parents[1] / "docs" / "api" / "index.md").read_text()
    listed = re.search(r"inherited_members: \[([^\]]*)\]", page)
    assert listed is not None
    names = {n.strip() for n in listed.group(1).split(",")}
    public = {n for n in vars(MotionQueries) if not n.startswith("_")}
    assert names == public
