"""Property tests of the run-time inputs (issue 11): every input is accepted or refused with a
ReftrajError, nothing else, and a refused one changes nothing.

Covered: ``KinematicSim.step`` / ``reset`` (every plant), ``ReachEnv.step`` (also after the
episode ended) and ``reset(seed=, options=)``, ``GoalDictWrapper.step``, ``make_task``,
``Task`` construction, ``Task.with_goal`` / ``with_limits``. An accepted input must act as its
float64 values do (nothing silently converted: no boolean read as 1, no imaginary part dropped).

Deterministic (``derandomize=True``) and fast; run more examples by hand with
``REFTRAJ_FUZZ_EXAMPLES=5000 pytest tests/test_fuzz_runtime.py``.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from reftraj import ReftrajError, make_task
from reftraj.env import EnvConfig, GoalDictWrapper, ReachEnv
from reftraj.env.reach import RESET_OPTIONS
from reftraj.limits import Limits
from reftraj.planning.path import Path
from reftraj.sim import KinematicSim
from reftraj.tasks import Task, available_tasks
from tests.test_bad_input_runtime import env_state, sim_state

N = 6
GOAL = make_task("bookshelf-1").goal  # the task of the fixtures
EXAMPLES = int(os.environ.get("REFTRAJ_FUZZ_EXAMPLES", "150"))
FUZZ = settings(
    max_examples=EXAMPLES,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)

# ----------------------------------------------------------------------------- strategies

_numbers = st.one_of(
    st.floats(-3.0, 3.0),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-3, 3),
    st.integers(-(10**500), 10**500),
)
_odd = st.one_of(
    st.booleans(),
    st.none(),
    st.text(max_size=4),
    st.sampled_from(["0.1", "nan", "1e400", b"1"]),
    st.complex_numbers(max_magnitude=3.0),
    st.dictionaries(st.text(max_size=2), st.integers(), max_size=2),
)
_scalars = st.one_of(_numbers, _odd)
_dtypes = st.one_of(
    hnp.floating_dtypes(),
    hnp.integer_dtypes(),
    hnp.unsigned_integer_dtypes(),
    hnp.boolean_dtypes(),
    hnp.complex_number_dtypes(),
    hnp.unicode_string_dtypes(max_len=3),
    hnp.datetime64_dtypes(),
    st.just(np.dtype(object)),
)


def _array(dtype: np.dtype, shape: Any) -> st.SearchStrategy[np.ndarray]:
    if dtype.kind == "O":
        return hnp.arrays(dtype, shape, elements=_scalars)
    return hnp.arrays(dtype, shape)


#: anything a caller may pass where nq numbers are expected, mostly of the right length
vectors = st.one_of(
    st.lists(st.floats(-3.0, 3.0), min_size=N, max_size=N),  # mostly valid
    st.lists(st.one_of(_numbers, _numbers, _odd), min_size=N, max_size=N),
    st.lists(_scalars, max_size=8),
    st.lists(st.lists(st.floats(-1, 1), max_size=3), max_size=N),  # nested, maybe ragged
    st.tuples(_dtypes, st.sampled_from([(N,), (N,), (N,), (), (N - 1,), (1, N), (N, 2)])).flatmap(
        lambda d: _array(*d)
    ),
    _scalars,
)


#: nq small real numbers (valid joint positions, speeds, accelerations of the MELFA)
small = st.lists(st.floats(-0.5, 0.5), min_size=N, max_size=N)
#: in various real types: lists of ints and floats, float32/int arrays, object arrays
small_any = st.one_of(
    small,
    small.map(np.array),
    small.map(lambda v: np.array(v, dtype=np.float32)),
    small.map(lambda v: np.array(v, dtype=object)),
    st.lists(st.integers(-1, 1), min_size=N, max_size=N),
)


REFUSED = object()


def attempt(call: Callable[[], Any], state: Callable[[], dict[str, Any]]) -> Any:
    """``call()``'s result, or REFUSED if it raised a ReftrajError, after checking that
    ``state()`` did not change then. Any other exception fails the test."""
    before = state()
    try:
        out = call()
    except ReftrajError:
        event("refused")
        assert state() == before, "a refused input changed the state"
        return REFUSED
    event("accepted")
    return out


def _as_float(value: Any) -> np.ndarray | None:
    """What an accepted input must mean: its float64 values (None if numpy cannot say)."""
    try:
        return np.asarray(value, dtype=np.float64)
    except Exception:
        return None


# ----------------------------------------------------------------------------- fixtures


@pytest.fixture(scope="module")
def task() -> Task:
    return make_task("bookshelf-1")


@pytest.fixture(scope="module")
def line(task: Task) -> Path:
    return Path(np.array([task.start, task.goal]))


@pytest.fixture(scope="module")
def sims(task: Task) -> dict[str, tuple[KinematicSim, KinematicSim]]:
    """Per plant: the fuzzed simulator and a reference one."""
    return {
        p: (KinematicSim(task.robot, task.checker, plant=p), KinematicSim(task.robot, plant=p))
        for p in ("velocity", "acceleration", "jerk")
    }


def _start_state(sim: KinematicSim, task: Task) -> None:
    sim.reset(task.start)
    sim.step(np.full(N, 0.2))  # moving, and (jerk plant) accelerating


# ----------------------------------------------------------------------------- simulator


@FUZZ
@given(
    command=st.one_of(small_any, vectors),
    plant=st.sampled_from(["velocity", "acceleration", "jerk"]),
)
def test_sim_step_accepts_or_refuses(sims: Any, task: Task, command: Any, plant: str) -> None:
    sim, ref = sims[plant]
    _start_state(sim, task)
    info = attempt(lambda: sim.step(command), lambda: sim_state(sim))
    if info is REFUSED:
        return
    # accepted: real finite numbers of shape (nq,), which acted as their float64 values
    values = _as_float(command)
    assert values is not None and values.shape == (N,) and np.isfinite(values).all()
    assert not isinstance(command, bool) and np.asarray(command).dtype.kind in "iufO"
    _start_state(ref, task)
    ref.step(values)
    assert sim_state(sim)["q"] == sim_state(ref)["q"]
    assert sim_state(sim)["qd"] == sim_state(ref)["qd"]
    assert info.acceleration.tolist() == ref.qdd.tolist()


@FUZZ
@given(
    q=st.one_of(small_any, vectors),
    qd=st.one_of(st.none(), small_any, vectors),
    qdd=st.one_of(st.none(), small_any, vectors),
)
def test_sim_reset_accepts_or_refuses(sims: Any, task: Task, q: Any, qd: Any, qdd: Any) -> None:
    sim, _ = sims["jerk"]
    _start_state(sim, task)
    if attempt(lambda: sim.reset(q, qd, qdd), lambda: sim_state(sim)) is REFUSED:
        return
    assert sim.steps == 0
    assert sim.q.tolist() == _as_float(q).tolist()  # type: ignore[union-attr]
    lim = task.robot.limits
    assert lim.within(sim.q) and bool(np.all(np.abs(sim.qd) <= lim.velocity))


# ----------------------------------------------------------------------------- env


@FUZZ
@given(
    action=st.one_of(small_any, vectors),
    ended=st.sampled_from([False, False, False, True]),
    wrap=st.booleans(),
)
def test_env_step_accepts_or_refuses(
    task: Task, line: Path, action: Any, ended: bool, wrap: bool
) -> None:
    base = ReachEnv(task, line, EnvConfig())
    env: Any = GoalDictWrapper(base) if wrap else base
    env.reset(seed=1)
    env.step(np.full(N, 0.3, dtype=np.float32))
    if ended:
        env.reset(seed=2, options={"start": task.goal + 0.01})
        assert env.step(np.zeros(N))[2]  # terminated
    out = attempt(lambda: env.step(action), lambda: env_state(env))
    if out is REFUSED:
        return
    assert not ended
    values = _as_float(action)
    assert values is not None and values.shape == (N,) and np.isfinite(values).all()
    assert math.isfinite(out[1]) and base.episode_steps == 2


_option_values = st.one_of(vectors, st.integers(-3, 3), st.booleans(), _scalars)
_options = st.one_of(
    st.none(),
    st.fixed_dictionaries(
        {},
        optional={
            "goal_index": st.just(0),
            "start": small,
            "from_reference": st.booleans(),
        },
    ),
    st.dictionaries(
        st.one_of(st.sampled_from(RESET_OPTIONS), st.text(max_size=6)), _option_values, max_size=3
    ),
    st.fixed_dictionaries(
        {},
        optional={
            "goal_index": st.one_of(st.integers(-1, 2), _scalars),
            "start": st.one_of(st.lists(st.floats(-0.5, 0.5), min_size=N, max_size=N), vectors),
            "from_reference": st.one_of(st.booleans(), _scalars),
        },
    ),
    st.lists(st.tuples(st.sampled_from(RESET_OPTIONS), st.integers(0, 1)), max_size=2),
    _scalars,
)


@FUZZ
@given(
    options=_options,
    seed=st.one_of(st.none(), st.none(), st.integers(0, 2**64), st.integers(-3, -1), _scalars),
)
def test_env_reset_accepts_or_refuses(task: Task, line: Path, options: Any, seed: Any) -> None:
    env = ReachEnv(task, line, EnvConfig())
    env.reset(seed=0)
    env.step(np.full(N, 0.3, dtype=np.float32))
    out = attempt(lambda: env.reset(seed=seed, options=options), lambda: env_state(env))
    if out is REFUSED:
        return
    info = out[1]
    assert env.episode_steps == 0 and env.sim.steps == 0
    assert task.robot.limits.within(env.sim.q)
    if isinstance(options, dict) and "start" in options:
        assert env.sim.q.tolist() == _as_float(options["start"]).tolist()  # type: ignore[union-attr]
        assert info["from_reference"] is False
    env.step(np.zeros(N, dtype=np.float32))  # an accepted reset starts an episode


# ----------------------------------------------------------------------------- tasks


@FUZZ
@given(
    name=st.one_of(
        st.sampled_from(available_tasks()),
        st.sampled_from(available_tasks()),
        st.text(max_size=12),
        _scalars,
    )
)
def test_make_task_accepts_or_refuses(name: Any) -> None:
    try:
        t = make_task(name)
    except ReftrajError:
        event("refused")
        assert name not in available_tasks()
        return
    event("accepted")
    assert isinstance(t, Task) and t.name == name


@FUZZ
@given(
    goal=st.one_of(small.map(lambda v: (np.array(v) * 0.2 + GOAL).tolist()), vectors),
    name=st.one_of(st.none(), st.text(max_size=4), _scalars),
    goal_radius=st.one_of(st.floats(0.01, 1.0), _scalars),
    margin=st.one_of(st.just(0.0), st.floats(0.0, 0.01), _scalars),
)
def test_task_construction_accepts_or_refuses(
    task: Task, goal: Any, name: Any, goal_radius: Any, margin: Any
) -> None:
    for build in (
        lambda: task.with_goal(goal, name=name),
        lambda: Task("t", task.robot, task.scene, task.start, goal, goal_radius, margin),
        lambda: Task("t", task.robot, task.scene, goal, task.goal, task.goal_radius),
    ):
        try:
            t = build()
        except ReftrajError:
            event("refused")
            continue
        event("accepted")
        values = _as_float(goal)
        assert values is not None and values.shape == (N,)
        assert values.tolist() in (t.goal.tolist(), t.start.tolist())
        assert t.robot.limits.within(t.goal) and t.checker.is_valid(t.goal)
        assert t.goal_radius > 0 and t.margin >= 0
    assert task.goal.flags.writeable is False  # the original task is untouched


@FUZZ
@given(
    scale=st.one_of(st.floats(0.01, 4.0), st.sampled_from([0.0, -1.0, math.nan, math.inf])),
    lower_shift=st.one_of(st.floats(-0.1, 0.1), st.floats(-2.0, 2.0)),
    limits=st.one_of(st.none(), _scalars, vectors),
)
def test_with_limits_accepts_or_refuses(
    task: Task, scale: float, lower_shift: float, limits: Any
) -> None:
    if limits is None:  # real Limits objects, some excluding the start or the goal
        lim = task.robot.limits
        try:
            limits = Limits(
                lim.names,
                lim.lower + lower_shift,
                np.maximum(lim.upper, lim.lower + lower_shift + 0.1),
                lim.velocity * scale,
                lim.acceleration,
                lim.jerk,
            )
        except ReftrajError:
            event("Limits refused")
            return
    try:
        t = task.with_limits(limits)
    except ReftrajError:
        event("refused")
        return
    event("accepted")
    assert t.robot.limits is limits
    assert limits.within(t.start) and limits.within(t.goal)
    assert t.robot is not task.robot and task.robot.limits is not limits
