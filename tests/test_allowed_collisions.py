"""Allowed-collision pairs: checker, task, verifier and everything built on the task's checker.

The references are independent of the checker: the naive all-pairs ``pinocchio.computeCollisions``
on a GeometryModel built here from the robot's own collision model and the scene, with the pairs
chosen by hand.
"""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from reftraj.collision import CollisionChecker
from reftraj.errors import CollisionModelError, ConfigError, TaskError
from reftraj.planning.path import Path
from reftraj.robot import Robot
from reftraj.scene import Scene
from reftraj.tasks import Task
from reftraj.timing import TimingConfig, time_parameterize
from reftraj.verify import verify

#: An arm-up configuration of the UR5, clear of the table and of itself [rad].
UP = np.array([0.0, -np.pi / 2, 0.0, -np.pi / 2, 0.0, 0.0])
#: A UR5 configuration where only the forearm and the ee_link geometry touch [rad].
FOLDED = np.array([-1.199, -3.789, -2.571, 1.009, -2.53, 2.161])


def table_scene() -> Scene:
    """A 30 cm table whose top is at z = 0: the UR5's base geometry reaches 3 mm into it."""
    s = Scene(name="table")
    s.add_box("table", (0.3, 0.3, 0.2), (0.0, 0.0, -0.1))
    return s


def sweep_scene() -> Scene:
    """Two boxes in the horizontal arm's sweep, at pan angle 0 (``ahead``) and pi (``behind``)."""
    s = Scene(name="sweep")
    s.add_box("ahead", (0.1, 0.1, 0.1), (0.6, 0.0, 0.089))
    s.add_box("behind", (0.1, 0.1, 0.1), (-0.6, 0.0, 0.089))
    return s


def moving_links(robot: Robot) -> list[str]:
    m = robot.model
    return [
        str(m.frames[g.parentFrame].name)
        for g in robot.collision_model.geometryObjects
        if g.parentJoint != 0
    ]


def naive_collides(robot: Robot, scene: Scene, q: np.ndarray, skip: set[str]) -> bool:
    """All-pairs reference: the robot's self pairs plus every robot geometry against every
    obstacle not in ``skip`` (built here, not by the checker)."""
    gm = robot.collision_model.copy()
    n = gm.ngeoms
    for obs in scene:
        gm.addGeometryObject(
            pin.GeometryObject(obs.name, 0, 0, obs.pose.to_se3(), obs.shape.to_coal())
        )
    for k, obs in enumerate(scene):
        if obs.name not in skip:
            for i in range(n):
                gm.addCollisionPair(pin.CollisionPair(i, n + k))
    gd = pin.GeometryData(gm)
    for req in gd.collisionRequests:
        req.enable_contact = True
    return bool(pin.computeCollisions(robot.model, robot.model.createData(), gm, gd, q, False))


def test_table_under_the_base_is_refused_without_the_pair(ur5: Robot) -> None:
    with pytest.raises(CollisionModelError, match=r"base_link.*table.*allowed=\[\('base_link'"):
        CollisionChecker(ur5, table_scene())
    with pytest.raises(CollisionModelError, match="table"):
        Task("t", ur5, table_scene(), UP, UP)


def test_table_under_the_base_is_accepted_with_the_pair(ur5: Robot) -> None:
    c = CollisionChecker(ur5, table_scene(), allowed=[("table", "base_link")])
    assert c.allowed == (("base_link", "table"),)
    assert ("base_link_0", "table") not in c.pair_names
    assert ("shoulder_link_0", "table") in c.pair_names  # only the named link is allowed
    assert not c.in_collision(UP)
    task = Task("t", ur5, table_scene(), UP, UP, allowed_collisions=[("base_link", "table")])
    assert task.allowed_collisions == (("base_link", "table"),)
    assert task.checker.allowed == task.allowed_collisions
    # the allowed pair is out of the distances too: the clearance is the shoulder's, positive
    d = task.checker.distance(UP, kind="scene")
    assert d.pair[1] == "table" and d.pair[0] != "base_link_0" and d.distance > 0
    # kept by the copies
    other = task.with_goal(UP + 0.1)
    assert other.allowed_collisions == task.allowed_collisions
    assert task.with_limits(ur5.limits).checker.allowed == task.allowed_collisions
    # the geometry's own name is accepted for its link
    g = CollisionChecker(ur5, table_scene(), allowed=[("base_link_0", "table")])
    assert g.allowed == (("base_link_0", "table"),) and g.pair_names == c.pair_names


def test_allowed_link_link_pair(ur5: Robot) -> None:
    plain = CollisionChecker(ur5)
    assert plain.colliding_pairs(FOLDED) == [("forearm_link_0", "ee_link_0")]
    c = CollisionChecker(ur5, allowed=[("forearm_link", "ee_link")])
    assert c.allowed == (("ee_link", "forearm_link"),)
    assert not c.in_collision(FOLDED)
    assert c.n_pairs == plain.n_pairs - 1
    assert c.checked_pairs() == tuple(
        p
        for p, n in zip(plain.checked_pairs(), plain.pair_names, strict=True)
        if n != ("forearm_link_0", "ee_link_0")
    )
    # the geometry model handed to the optimizer holds exactly the checked pairs
    assert [(p.first, p.second) for p in c.geom_model.collisionPairs] == list(c.checked_pairs())
    with pytest.raises(TaskError, match="start is in collision"):
        Task("t", ur5, Scene(), FOLDED, UP)
    t = Task("t", ur5, Scene(), FOLDED, UP, allowed_collisions=[("ee_link", "forearm_link")])
    assert t.checker.is_valid(FOLDED)


@pytest.mark.parametrize(
    ("pairs", "match"),
    [
        (
            [("base_link", "chair")],
            r"'chair' is neither a robot link nor an obstacle.*"
            r"robot links: .*'base_link'.*obstacles: 'table'",
        ),
        ([("tool0", "table")], r"'tool0' is neither.*'wrist_3_link'"),
        ([("table", "table")], "names two obstacles"),
        ([("base_link", "base_link")], "same link twice"),
        ([("base_link",)], "two names"),
        ("base_link", "sequence of"),
        ([("base_link", 3)], "two names"),
    ],
)
def test_bad_allowed_pairs_are_task_errors(ur5: Robot, pairs: object, match: str) -> None:
    with pytest.raises(TaskError, match=match) as info:
        Task("t", ur5, table_scene(), UP, UP, allowed_collisions=pairs)  # type: ignore[arg-type]
    assert info.value.input == "allowed_collisions"


def pan(angle: float) -> np.ndarray:
    return np.array([angle, 0.0, 0.0, 0.0, 0.0, 0.0])


def test_motion_through_an_allowed_obstacle(ur5: Robot) -> None:
    allowed = [(link, "ahead") for link in moving_links(ur5)]
    task = Task(
        "sweep", ur5, sweep_scene(), pan(-np.pi / 2), pan(np.pi / 2), allowed_collisions=allowed
    )
    c = task.checker
    through_ahead = np.stack([pan(-np.pi / 2), pan(np.pi / 2)])
    through_behind = np.stack([pan(np.pi / 2), pan(3 * np.pi / 2)])
    # the reference agrees that the first crosses only 'ahead', the second 'behind'
    assert naive_collides(ur5, sweep_scene(), pan(0.0), set())
    assert not naive_collides(ur5, sweep_scene(), pan(0.0), {"ahead"})
    assert naive_collides(ur5, sweep_scene(), pan(np.pi), {"ahead"})
    assert c.path_free(through_ahead)
    assert not c.path_free(through_behind)
    assert c.clearance(pan(0.0)) > 0  # the allowed obstacle is not in the clearance
    # the verifier judges with the task's pairs
    for path, ok in ((through_ahead, True), (through_behind, False)):
        traj = time_parameterize(Path(path), ur5.limits, TimingConfig(mode="stop")).trajectory
        verdict = verify(traj, Task("v", ur5, task.scene, *path, allowed_collisions=allowed))
        assert verdict.ok is ok, verdict.first_violation
        assert (verdict.collision_segment is None) is ok
        qs = traj.q[:: max(1, len(traj) // 200)]
        hits = [naive_collides(ur5, sweep_scene(), q, {"ahead"}) for q in qs]
        assert any(hits) is not ok
    # a checker that allows other pairs than the task's cannot judge it
    with pytest.raises(ConfigError, match="allows the collision pairs"):
        verify(traj, task, checker=CollisionChecker(ur5, sweep_scene()))
    plain = Task("plain", ur5, Scene(), *through_behind)
    with pytest.raises(ConfigError, match=r"task 'plain' allows \[\]"):
        verify(traj, plain, checker=CollisionChecker(ur5, allowed=[("ee_link", "forearm_link")]))


def test_stale_checker_rebuilt_with_the_pairs_and_a_removed_obstacle_is_a_task_error(
    ur5: Robot,
) -> None:
    scene = table_scene()
    scene.add_box("post", (0.05, 0.05, 0.05), (1.0, 1.0, 0.5))
    task = Task("t", ur5, scene, UP, UP, allowed_collisions=[("base_link", "table")])
    scene.add_sphere("ball", 0.05, (1.0, -1.0, 0.5))
    assert (
        task.checker.allowed == (("base_link", "table"),) and "ball" in task.checker.pair_names[-1]
    )
    scene.remove("table")
    with pytest.raises(TaskError, match="'table' is neither"):
        _ = task.checker


def test_tasks_command_lists_the_allowed_pairs(
    ur5: Robot, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from reftraj.cli import main
    from reftraj.tasks import registry

    # a registered task (the registry restored afterwards)
    monkeypatch.setattr(registry, "_FACTORIES", dict(registry._FACTORIES))
    pairs = [("base_link", "table")]
    registry.register_task(
        "mounted", lambda: Task("mounted", ur5, table_scene(), UP, UP, allowed_collisions=pairs)
    )
    assert main(["tasks", "mounted"]) == 0
    out = capsys.readouterr().out
    assert "    allowed: base_link <-> table" in out
    assert main(["tasks", "--json", "mounted"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data[0]["allowed_collisions"] == [["base_link", "table"]]


@settings(max_examples=15, deadline=None)
@given(data=st.data())
def test_random_allowed_pairs_against_the_reference(bookshelf2: Task, data: st.DataObject) -> None:
    """Any set of allowed pairs: the checker answers as the naive all-pairs check without them."""
    robot, scene = bookshelf2.robot, bookshelf2.scene
    links = sorted(set(moving_links(robot)))
    candidates = [(a, b) for a in links for b in scene.names] + [
        (a, b) for a in links for b in links if a < b
    ]
    allowed = data.draw(st.lists(st.sampled_from(candidates), max_size=12, unique=True))
    seed = data.draw(st.integers(0, 2**31 - 1))
    full = CollisionChecker(robot, scene)
    c = CollisionChecker(robot, scene, allowed=allowed)
    # the reference: every pair of the unrestricted model whose links are not allowed
    m = robot.model
    n_robot = robot.collision_model.ngeoms
    link = [str(m.frames[g.parentFrame].name) for g in robot.collision_model.geometryObjects]
    ok = {frozenset(p) for p in allowed}

    def name(i: int) -> str:
        return link[i] if i < n_robot else scene.names[i - n_robot]

    keep = [(i, j) for i, j in full.checked_pairs() if frozenset((name(i), name(j))) not in ok]
    assert c.checked_pairs() == tuple(keep)
    gm = full.geom_model.copy()
    gm.removeAllCollisionPairs()
    for i, j in keep:
        gm.addCollisionPair(pin.CollisionPair(i, j))
    gd = pin.GeometryData(gm)
    for req in gd.collisionRequests:
        req.enable_contact = True
    qs = robot.random_configurations(np.random.default_rng(seed), 40)
    ref = [pin.computeCollisions(m, m.createData(), gm, gd, q, False) for q in qs]
    assert [c.in_collision(q) for q in qs] == ref
    assert c.in_collision_batch(qs).tolist() == ref
