"""The motions at the obstacle-free bound: within the limits, at the bound, tried first."""

from __future__ import annotations

import numpy as np
import pytest

from reftraj.errors import ConfigError
from reftraj.optimize import OptimizeConfig, optimal_motion
from reftraj.optimize.direct import (
    BOUND_MOTIONS,
    bound_motions,
    rest_bound,
    sampled_bound_motions,
)
from reftraj.scene import Scene
from reftraj.tasks.task import Task
from reftraj.verify import verify

DT = 0.0035


@pytest.fixture(scope="module")
def free_task(bookshelf2: Task) -> Task:
    return Task("free", bookshelf2.robot, Scene(), bookshelf2.start, bookshelf2.goal)


def test_every_bound_motion_is_within_the_limits_and_attains_the_bound(free_task: Task) -> None:
    bound = rest_bound(free_task, "acceleration", DT)
    assert bound == free_task.rest_time_bound(DT)
    motions = dict(bound_motions(free_task, DT))
    assert tuple(motions) == BOUND_MOTIONS
    for name, traj in motions.items():
        v = verify(traj, free_task, "acceleration")
        assert v.ok, (name, v.first_violation)
        assert v.time_to_rest is not None and v.time_to_rest >= bound - 1e-9, name
        if name != "line":  # the line is as long as its shared 1-D limits need
            assert v.time_to_rest == pytest.approx(bound, abs=1e-9), name
        assert np.allclose(traj.q[-1], free_task.goal, atol=1e-9), name
    line = motions["line"].q - free_task.start
    d = free_task.goal - free_task.start
    s = line @ d / (d @ d)
    assert np.allclose(line, np.outer(s, d), atol=1e-9)  # on the segment
    early, late = motions["early"].qd, motions["late"].qd
    moving = np.abs(d) > 0
    # each joint starts at once (early) or arrives at the bound (late)
    assert np.all(early[1][moving] != 0.0)
    k_rest = round(bound / DT)
    assert np.all(late[k_rest][moving] != 0.0) and not late[k_rest + 1 :].any()


def test_no_bound_where_the_plant_has_none(free_task: Task) -> None:
    assert rest_bound(free_task, "velocity", DT) is None
    assert rest_bound(free_task, "jerk", DT) is None
    still = Task("still", free_task.robot, Scene(), free_task.start, free_task.start)
    assert bound_motions(still) == ()


def test_a_bound_motion_that_verifies_is_the_optimum_without_an_nlp(bookshelf2: Task) -> None:
    res = optimal_motion(bookshelf2, seeds=(0,))
    assert res.at_bound and res.optimized and res.starts == ()
    # the "late" motion, the fourth tried: the shelf is in the way of the other three
    assert res.source == "bound motion late" and res.bound_motions == len(BOUND_MOTIONS)
    assert res.trajectory is not None and verify(res.trajectory, bookshelf2).ok
    assert res.time == pytest.approx(bookshelf2.rest_time_bound(DT), abs=1e-9)
    assert res.summary()["at_bound"] is True
    # the shelf is in the way of the straight line: not every bound motion is collision-free
    assert not bookshelf2.checker.segment_free(bookshelf2.start, bookshelf2.goal)


def test_starts_after_one_at_the_bound_are_skipped(tasks: dict[str, Task]) -> None:
    task = tasks["bookshelf-3"]  # the four built motions collide; the NLP reaches the bound
    res = optimal_motion(task, seeds=(0, 1), config=OptimizeConfig(direct_samples=0))
    assert res.bound_motions == len(BOUND_MOTIONS) and res.at_bound
    first, second = res.starts
    assert first.verified and first.rounds >= 1
    assert second.status.startswith("skipped") and second.rounds == 0 and second.time is None
    off = optimal_motion(task, seeds=(0, 1), config=OptimizeConfig(direct=False))
    assert off.bound_motions == 0 and off.starts[1].rounds >= 1  # the second start ran
    assert off.time is not None and res.time is not None and res.time <= off.time + 1e-9


def test_by_default_a_sampled_bound_motion_is_bookshelf_3s_optimum(tasks: dict[str, Task]) -> None:
    task = tasks["bookshelf-3"]
    res = optimal_motion(task, seeds=(0,))
    assert res.source.startswith("bound motion sampled ") and res.at_bound and res.starts == ()
    assert (
        len(BOUND_MOTIONS)
        < res.bound_motions
        <= len(BOUND_MOTIONS) + OptimizeConfig().bound_samples(res.bound or 0.0)
    )
    assert OptimizeConfig().bound_samples(0.2485) == 32 * 72  # 32 per step of the bound
    assert OptimizeConfig(direct_samples=5).bound_samples(0.2485) == 5


def test_sampled_bound_motions_attain_the_bound_within_the_limits(free_task: Task) -> None:
    bound = free_task.rest_time_bound(DT)
    drawn = list(sampled_bound_motions(free_task, 8, DT, seed=3))
    assert [name for name, _ in drawn] == [f"sampled {k}" for k in range(8)]
    for name, traj in drawn:
        v = verify(traj, free_task, "acceleration")
        assert v.ok, (name, v.first_violation)
        assert v.time_to_rest == pytest.approx(bound, abs=1e-9), name
    again = list(sampled_bound_motions(free_task, 8, DT, seed=3))
    assert all(np.array_equal(a.q, b.q) for (_, a), (_, b) in zip(drawn, again, strict=True))
    other = next(iter(sampled_bound_motions(free_task, 1, DT, seed=4)))[1]
    assert not np.array_equal(other.q, drawn[0][1].q)  # the seed draws them
    assert list(sampled_bound_motions(free_task, 0, DT)) == []


def test_a_sampled_bound_motion_is_the_optimum_on_panda_bookshelf_3(
    tasks: dict[str, Task],
) -> None:
    task = tasks["panda-bookshelf-3"]  # the four built motions collide; a sampled one does not
    res = optimal_motion(task, seeds=(0,))
    assert res.source.startswith("bound motion sampled ") and res.at_bound and res.starts == ()
    assert res.trajectory is not None and verify(res.trajectory, task).ok
    none = optimal_motion(task, seeds=(), config=OptimizeConfig(direct_samples=0))
    assert none.trajectory is None and none.bound_motions == len(BOUND_MOTIONS)


def test_direct_settings_are_checked() -> None:
    with pytest.raises(ConfigError, match="direct"):
        OptimizeConfig(direct=1)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="direct_samples"):
        OptimizeConfig(direct_samples=-1)


def test_the_sync_bound_motion_can_be_a_start(tasks: dict[str, Task]) -> None:
    task = tasks["bookshelf-3"]
    res = optimal_motion(
        task, seeds=(0,), config=OptimizeConfig(direct_start=True, direct_samples=0)
    )
    first, seeded = res.starts
    assert first.source == "bound motion sync" and not first.initial_verified  # collides
    assert first.verified and res.source == "bound motion sync, optimized" and res.at_bound
    assert seeded.status.startswith("skipped")
    with pytest.raises(ConfigError, match="direct_start"):
        OptimizeConfig(direct_start="no")  # type: ignore[arg-type]
