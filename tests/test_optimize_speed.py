"""The optimizer's work per start: stacked distance expressions, rounds, parallel starts,
the fastest verified time shared by the starts."""

from __future__ import annotations

import math
import multiprocessing as mp
from dataclasses import replace
from typing import Any

import casadi as ca
import numpy as np
import pytest

from reftraj.errors import ConfigError
from reftraj.optimize import (
    MinTimeProblem,
    OptimizeConfig,
    StartResult,
    optimal_motion,
    optimize,
    ruckig_start,
)
from reftraj.optimize.collision import BallPairs, pair_distances
from reftraj.optimize.problem import knots_from_trajectory
from reftraj.optimize.solve import _active, _Best
from reftraj.tasks.task import Task

#: The NLP starts alone: without the bound motions, which verify on BookShelf 1 and 2, and
#: without skipping the starts once the bound is verified (tests/test_optimize_direct.py).
NLP = OptimizeConfig(direct=False)


def test_stacked_distances_equal_each_configurations(bookshelf2: Task) -> None:
    """The NLP's one expression for the pairs of several points equals the per-point values."""
    prob = MinTimeProblem(bookshelf2)
    rng = np.random.default_rng(1)
    qs = bookshelf2.start + rng.uniform(-0.3, 0.3, (2, bookshelf2.robot.nq))
    ref = prob.clearances(qs)
    n_pairs = len(prob.pairs)
    picks = [np.sort(rng.choice(n_pairs, 40, replace=False)) for _ in range(2)]
    n_balls = len(prob.spheres)
    parts = [prob._parts(idx)[2].offset(n_balls * k) for k, idx in enumerate(picks)]
    q = ca.SX.sym("q", bookshelf2.robot.nq, 2)
    centres = ca.horzcat(prob.centres(q[:, 0]), prob.centres(q[:, 1]))
    expr = pair_distances(
        centres, np.tile(prob.spheres.radii, 2), prob.primitives, BallPairs.join(parts)
    )
    got = np.asarray(ca.Function("d", [q], [expr])(qs.T), dtype=float).ravel()
    # self pairs of both points first, then the scene pairs of both, each in the given order
    want = []
    ns = prob.pairs.self_a.shape[0]
    for selfs in (True, False):
        for k, idx in enumerate(picks):
            want += list(ref[k, idx[idx < ns] if selfs else idx[idx >= ns]])
    np.testing.assert_allclose(got, want, atol=1e-12)


def test_a_verified_round_ends_the_start(tasks: dict[str, Task]) -> None:
    """On BookShelf 3 (RRT seed 1) the second round is verified: no third NLP is built."""
    task = tasks["bookshelf-3"]
    res = optimize(task, ruckig_start(task, 1))
    assert res.verified
    assert res.rounds <= 2  # the code before ran a third round after the verified second
    assert res.time == pytest.approx(task.rest_time_bound(0.0035))


def test_parallel_starts_give_the_same_motion(tasks: dict[str, Task]) -> None:
    task = tasks["bookshelf-1"]
    one = optimal_motion(task, seeds=(0, 1), config=NLP)
    two = optimal_motion(task, seeds=(0, 1), jobs=2, config=NLP)
    assert two.jobs == 2 and one.jobs == 1
    assert one.time == two.time and one.source == two.source
    assert [s.row()["time"] for s in one.starts] == [s.row()["time"] for s in two.starts]
    assert one.trajectory is not None and two.trajectory is not None
    np.testing.assert_array_equal(one.trajectory.q, two.trajectory.q)
    assert two.cpu_time > 0.0 and all(s.cpu_time > 0.0 for s in two.starts)


def test_share_best_must_be_a_bool() -> None:
    with pytest.raises(ConfigError, match="share_best"):
        OptimizeConfig(share_best=1)  # type: ignore[arg-type]
    assert OptimizeConfig().rounds == 2 and OptimizeConfig().share_best


def test_a_round_no_faster_than_a_verified_time_ends_the_start(tasks: dict[str, Task]) -> None:
    """BookShelf 3, RRT seed 1: round 1 is not verified, round 2 is (at the obstacle-free bound).

    Another start that verified the bound already leaves nothing to gain: no round at all with
    ``direct``. Without it, round 1's miss is deep (a board cut through), so round 2 starts
    again from the warm start, a different solve that round 1 does not bound: the start goes
    on, and verifies the bound. Counted as shallow (``restart_depth`` 1 m: round 2 would go on
    from round 1's solution, only adding constraints), round 1 no faster than the known time
    ends the start. Without sharing it goes on as well.
    """
    task = tasks["bookshelf-3"]
    init = ruckig_start(task, 1)
    bound = task.rest_time_bound(0.0035)
    skipped = optimize(task, init, known_best=lambda: bound)
    assert skipped.rounds == 0 and skipped.status.startswith("skipped")
    shallow = optimize(task, init, replace(NLP, restart_depth=1.0), known_best=lambda: bound)
    assert shallow.rounds == 1 and not shallow.verified
    assert shallow.time is not None and shallow.time >= bound - 1e-9
    assert "start ended: round 1 not verified" in shallow.status
    deep = optimize(task, init, NLP, known_best=lambda: bound)
    on = optimize(task, init, known_best=lambda: math.inf)
    off = optimize(
        task, init, OptimizeConfig(share_best=False, direct=False), known_best=lambda: bound
    )
    for res in (deep, on, off):
        assert res.rounds == 2 and res.verified
        assert res.time == pytest.approx(bound)


def test_shared_best_keeps_the_fastest_time(tasks: dict[str, Task]) -> None:
    """BookShelf 2, seeds 0 and 1, misses counted as shallow (``restart_depth`` 1 m): seed 1
    ends after its first round (seed 0 verified the bound before), with the same optimum as
    when every start runs its rounds."""
    task = tasks["bookshelf-2"]
    nlp = replace(NLP, restart_depth=1.0)
    shared = optimal_motion(task, seeds=(0, 1), config=nlp)
    alone = optimal_motion(task, seeds=(0, 1), config=replace(nlp, share_best=False))
    assert shared.time is not None and shared.time == alone.time
    assert shared.time == pytest.approx(task.rest_time_bound(0.0035))
    assert sum(s.rounds for s in shared.starts) < sum(s.rounds for s in alone.starts)
    assert shared.starts[0].verified and "start ended" in shared.starts[1].status


def test_the_best_time_is_shared_across_processes() -> None:
    """A time a forked worker verifies is seen by the parent and by later workers."""
    ctx = mp.get_context("fork")
    best = _Best(ctx)
    assert best.get() == math.inf
    res = StartResult("s", 0.5, True, 0.3, True, "Solve_Succeeded", 1, 10, 100, 1.0)
    proc = ctx.Process(target=best.offer, args=(res,))
    proc.start()
    proc.join()
    assert proc.exitcode == 0
    assert best.get() == pytest.approx(0.3)
    best.offer(replace(res, time=0.4, initial_time=0.35))  # slower: no change
    assert best.get() == pytest.approx(0.3)
    best.offer(replace(res, verified=False, time=0.1, initial_time=0.2))  # initial verified
    assert best.get() == pytest.approx(0.2)


@pytest.mark.parametrize("jerk", [False, True])
def test_chain_rule_derivatives_equal_casadis(
    bookshelf2: Task, jerk: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The chain-rule Jacobian and Hessian given to IPOPT are CasADi's own, entry for entry.

    On the NLP of a BookShelf 2 round (its active pairs from the Ruckig start), at random
    unknowns and multipliers; both transcriptions.
    """
    cfg = OptimizeConfig(segments=12)
    prob = MinTimeProblem(bookshelf2, cfg, jerk=jerk)
    init = ruckig_start(bookshelf2, 0)
    guess = knots_from_trajectory(init, 12, jerk=jerk)
    active = _active(prob, guess, cfg.activation)
    assert sum(a.size for a in active.values()) > 50
    built: list[tuple[dict[str, Any], dict[str, Any]]] = []
    real = ca.nlpsol

    def capture(name: str, plugin: str, nlp: dict[str, Any], opts: dict[str, Any]) -> Any:
        built.append((nlp, opts))
        return real(name, plugin, nlp, opts)

    monkeypatch.setattr(ca, "nlpsol", capture)  # the real one, the NLP it is given kept
    prob.solve(guess, active, 1.5 * init.duration / 12)
    monkeypatch.undo()
    nlp, opts = built[0]
    plain = {k: v for k, v in opts.items() if k not in ("hess_lag", "jac_g")}
    ref = real("ref", "ipopt", nlp, plain)
    rng = np.random.default_rng(0)
    nx, ng = nlp["x"].numel(), nlp["g"].numel()
    for _ in range(2):
        x, lam = rng.uniform(0.1, 1.0, nx), rng.normal(size=ng)
        mine = opts["hess_lag"](x, [], 1.3, lam)
        theirs = ref.get_function("nlp_hess_l")(x, [], 1.3, lam)
        assert mine.sparsity() == theirs.sparsity()
        np.testing.assert_allclose(mine.full(), theirs.full(), atol=1e-12, rtol=1e-12)
        for a, b in zip(opts["jac_g"](x, []), ref.get_function("nlp_jac_g")(x, []), strict=True):
            assert a.sparsity() == b.sparsity()
            np.testing.assert_allclose(a.full(), b.full(), atol=1e-12, rtol=1e-12)


def test_chain_rule_must_be_a_bool() -> None:
    with pytest.raises(ConfigError, match="chain_rule"):
        OptimizeConfig(chain_rule="yes")  # type: ignore[arg-type]
