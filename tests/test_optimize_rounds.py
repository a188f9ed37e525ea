"""The optimizer's rounds after a motion the verifier rejects: the pairs inside their margin on
the played motion, a round budget that grows when they are new, the next round's start."""

from __future__ import annotations

import math

import numpy as np
import pytest

from reftraj.errors import ConfigError
from reftraj.optimize import MinTimeProblem, OptimizeConfig, optimize, ruckig_start
from reftraj.optimize.problem import knots_from_trajectory
from reftraj.optimize.solve import _played_inside
from reftraj.tasks.task import Task
from reftraj.timing.trajectory import Trajectory


def test_a_round_with_new_pairs_inside_earns_another(tasks: dict[str, Task]) -> None:
    """BookShelf 3, RRT seed 1: round 1 cuts through the shelf (pairs it did not constrain).

    With one round and no extra one the start ends unverified; one extra round, earned by the
    new pairs, is verified at the obstacle-free bound.
    """
    task = tasks["bookshelf-3"]
    init = ruckig_start(task, 1)
    bound = task.rest_time_bound(0.0035)
    one = optimize(
        task, init, OptimizeConfig(rounds=1, extra_rounds=0), known_best=lambda: math.inf
    )
    assert one.rounds == 1 and not one.verified
    more = optimize(
        task, init, OptimizeConfig(rounds=1, extra_rounds=1), known_best=lambda: math.inf
    )
    assert more.rounds == 2 and more.verified
    assert more.time == pytest.approx(bound)


def test_played_pairs_inside_reach_the_evaluation_points_around_them(bookshelf2: Task) -> None:
    """A straight line from start to goal through the shelf: every control-grid sample with a
    ball pair inside its margin gives that pair to the evaluation points on either side."""
    task = bookshelf2
    prob = MinTimeProblem(task)
    q = np.linspace(task.start, task.goal, 121)
    knots = knots_from_trajectory(Trajectory.from_positions(q, 0.0035), 30)
    traj = knots.to_trajectory(task.start, task.goal, 0.0035)
    found, c_min = _played_inside(prob, knots, traj)
    c = prob.clearances(traj.q)
    assert c_min == pytest.approx(float(c.min())) and c_min < 0.0  # the line hits the shelf
    last = knots.n * prob.config.samples_per_segment
    k_last = traj.q.shape[0] - 1
    for k in np.flatnonzero((c < -1e-7).any(axis=1)):
        u = k / k_last * last
        for p in (math.floor(u), math.ceil(u)):
            assert set(np.flatnonzero(c[k] < -1e-7)) <= set(found[p])
    # nothing where the motion is clear, far from the colliding samples
    bad_u = np.flatnonzero((c < -1e-7).any(axis=1)) / k_last * last
    for p in found:
        assert np.min(np.abs(bad_u - p)) < 2.0


def test_round_settings_are_checked() -> None:
    with pytest.raises(ConfigError, match="extra_rounds"):
        OptimizeConfig(extra_rounds=-1)
    with pytest.raises(ConfigError, match="extra_rounds"):
        OptimizeConfig(extra_rounds=True)
    with pytest.raises(ConfigError, match="restart_depth"):
        OptimizeConfig(restart_depth=-0.01)


@pytest.mark.slow
def test_panda_bookshelf_2_verifies() -> None:
    """panda-bookshelf-2, RRT seed 0 (about 70 CPU seconds): round 2 misses by 11 mm where its
    pairs were not constrained (the left finger against a shelf side); the third round, earned
    by them, is verified at the obstacle-free bound. Before, the Ruckig motion was kept."""
    from reftraj.tasks import make_task
    from reftraj.verify import verify

    task = make_task("panda-bookshelf-2")
    res = optimize(task, ruckig_start(task, 0), known_best=lambda: math.inf)
    assert res.verified and res.rounds == 3 and res.trajectory is not None
    assert verify(res.trajectory, task, "acceleration", clearance=False).ok
    assert res.time == pytest.approx(task.rest_time_bound(0.0035))


def test_a_deep_miss_no_faster_than_the_start_does_not_end_it(tasks: dict[str, Task]) -> None:
    """bookshelf-6, RRT seed 4 (about 17 CPU seconds): round 1 converges through a board at
    2.275 s, slower than its verified 1.827 s start. The next round starts again from the warm
    start, a solve round 1 does not bound: ``share_best`` lets it run, and round 3 is verified
    at 0.350 s (5.2x faster). Before, the start ended after round 1 and the start was kept."""
    task = tasks["bookshelf-6"]
    init = ruckig_start(task, 4)
    res = optimize(task, init, known_best=lambda: math.inf)
    assert res.initial_verified and res.initial_time is not None
    assert res.verified and res.time is not None and res.rounds >= 2
    assert res.time < 0.5 * res.initial_time
    assert "start ended" not in res.status


def test_large_solves_get_an_iteration_budget_not_a_time_limit() -> None:
    cfg = OptimizeConfig()
    assert cfg.iteration_cap(3000) == cfg.max_iter  # the paper tasks' sizes: unchanged
    assert cfg.iteration_cap(19563) == 102  # the UR5 tasks': ~100 iterations, on any machine
    assert cfg.iteration_cap(10**9) == 50  # never fewer than 50
    assert OptimizeConfig(work_limit=1e9, max_iter=80).iteration_cap(19563) == 80
    with pytest.raises(ConfigError, match="work_limit"):
        OptimizeConfig(work_limit=0.0)
