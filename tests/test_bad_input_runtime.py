"""Run-time inputs that are no valid input raise a named ReftrajError and change nothing.

One test per defect of issue 11 (each failed on the code before the fix): the simulator's
commands and resets, the task registry, Task construction, ReachEnv steps after the episode
ended, bad actions and reset options, GoalDictWrapper. The helpers ``sim_state`` and
``env_state`` (also used by ``test_fuzz_runtime.py``) capture everything a refused input must
leave as it was.
"""

from __future__ import annotations

import pickle
from typing import Any

import numpy as np
import pytest

from reftraj import CommandError, ConfigError, ReftrajError, TaskError, make_task
from reftraj.env import EnvConfig, GoalDictWrapper, ReachEnv
from reftraj.planning.path import Path
from reftraj.sim import KinematicSim
from reftraj.tasks import Task, register_task
from reftraj.tasks.registry import _FACTORIES

N = 6  # the MELFA's joints

# inputs numpy turns into float64 without a word (or with a raw numpy/Python exception)
NOT_REAL: dict[str, Any] = {
    "strings": np.array(["0.1"] * N),
    "string list": ["0.1"] * N,
    "complex": np.full(N, 0.1 + 0.5j),
    "object array of strings": np.array(["a"] * N, dtype=object),
    "object array with None": np.array([0.1] * (N - 1) + [None], dtype=object),
    "booleans": np.ones(N, dtype=bool),
    "bool list": [True] * N,
    "ragged nesting": [[0.1, 0.2], [0.3]],
    "400-digit integers": [10**400] * N,
    "one 400-digit integer": [0.0] * (N - 1) + [-(10**400)],
    "datetimes": np.zeros(N, dtype="datetime64[s]"),
    "None": None,
    "a dict": {"J1": 0.1},
}


def sim_state(sim: KinematicSim) -> dict[str, Any]:
    """Everything a simulator step or reset changes."""
    out = {
        "q": sim.q.tolist(),
        "qd": sim.qd.tolist(),
        "qdd": sim.qdd.tolist(),
        "steps": sim.steps,
    }
    acc = getattr(sim.plant_model, "acceleration", None)  # the jerk plant's own state
    if acc is not None:
        out["plant_acceleration"] = np.asarray(acc).tolist()
    return out


def env_state(env: Any) -> dict[str, Any]:
    """Everything a ReachEnv (or a wrapper of one) step or reset changes; the env must have
    been reset with a seed (reading ``np_random`` would otherwise seed it)."""
    base = env.unwrapped
    return {
        "sim": sim_state(base.sim),
        "episode_steps": base.episode_steps,
        "episode_return": base.episode_return,
        "episode_collision": base.episode_collision,
        "path": base._traj[: base.episode_steps + 1].tolist(),
        "goal_index": base.goal_index,
        "goal_radius": base.goal_radius,
        "weights": (base.collision_weight, base.acceleration_weight),
        "rng": base.np_random.bit_generator.state,
    }


@pytest.fixture(scope="module")
def task() -> Task:
    return make_task("bookshelf-1")  # its straight start-goal line is collision-free


@pytest.fixture(scope="module")
def line(task: Task) -> Path:
    return Path(np.array([task.start, task.goal]))


def _env(task: Task, line: Path, **kw: Any) -> ReachEnv:
    env = ReachEnv(task, line, EnvConfig(**kw))
    env.reset(seed=0)
    return env


# ----------------------------------------------------------------------------- simulator


@pytest.mark.parametrize("plant", ["velocity", "acceleration", "jerk"])
@pytest.mark.parametrize("label", list(NOT_REAL))
def test_sim_step_refuses_what_is_no_real_vector(task: Task, plant: str, label: str) -> None:
    sim = KinematicSim(task.robot, task.checker, plant=plant)
    sim.reset(task.start)
    sim.step(np.full(N, 0.1))
    before = sim_state(sim)
    with pytest.raises(
        CommandError, match=r"command must be real finite numbers \(int or float\), shape \(6,\)"
    ):
        sim.step(NOT_REAL[label])
    assert sim_state(sim) == before


@pytest.mark.parametrize("label", list(NOT_REAL))
def test_sim_reset_refuses_what_is_no_real_vector(task: Task, label: str) -> None:
    sim = KinematicSim(task.robot, task.checker, plant="jerk")
    sim.reset(task.start)
    sim.step(np.full(N, 0.1))
    before = sim_state(sim)
    for kw in ("q", "qd", "qdd") if label != "None" else ("q",):  # qd=None: at rest
        args = {"q": task.start, kw: NOT_REAL[label]}
        with pytest.raises(CommandError, match=rf"{kw} must be real finite numbers") as err:
            sim.reset(**args)
        assert err.value.input == kw
        assert sim_state(sim) == before


def test_sim_reset_no_longer_drops_imaginary_parts(task: Task) -> None:
    sim = KinematicSim(task.robot, task.checker)
    with pytest.raises(CommandError, match="complex numbers"):
        sim.reset(task.start + 0.5j)  # was accepted, the imaginary part silently dropped


def test_sim_names_the_huge_integer(task: Task) -> None:
    sim = KinematicSim(task.robot, task.checker)
    with pytest.raises(
        CommandError, match=r"entry 5 is an integer too large for a float \(401 digits\)"
    ):
        sim.step([0, 0, 0, 0, 0, 10**400])


def test_sim_accepts_every_real_dtype_alike(task: Task) -> None:
    """The fast path (float64 ndarray) and the checked path give the same step."""
    ref = KinematicSim(task.robot, task.checker)
    ref.reset(task.start)
    ref.step(np.full(N, 1.0))
    expected = sim_state(ref)
    same = [
        np.full(N, 1.0),
        [1] * N,
        np.ones(N, dtype=np.int8),
        np.ones(N, dtype=np.float32),
        np.ones(N, dtype=">f8"),  # another byte order
        pickle.loads(pickle.dumps(np.ones(N))),  # an equal, not identical, float64 dtype
        np.ones(2 * N)[::2],  # not contiguous
        np.array([1.0] * N, dtype=object),
    ]
    for command in same:
        sim = KinematicSim(task.robot, task.checker)
        sim.reset(task.start)
        sim.step(command)
        assert sim_state(sim) == expected, repr(command)


@pytest.mark.parametrize("dt", ["0.0035", True, 10**400, None, [0.0035]])
def test_sim_dt_must_be_a_real_number(task: Task, dt: Any) -> None:
    with pytest.raises(ConfigError, match="dt must be"):
        KinematicSim(task.robot, task.checker, dt=dt)


# ----------------------------------------------------------------------------- registry


@pytest.mark.parametrize("name", [["x"], {"a": 1}, None, 1, b"bookshelf-1"])
def test_make_task_refuses_a_name_that_is_no_string(name: Any) -> None:
    with pytest.raises(TaskError, match="task name must be a string") as err:
        make_task(name)
    assert err.value.input == "name"


def test_register_task_refusals(task: Task) -> None:
    with pytest.raises(ConfigError, match="'bookshelf-1' is already registered") as err:
        register_task("bookshelf-1", lambda: task)
    assert isinstance(err.value, ValueError) and err.value.input == "name"
    for name in ("", None, ["x"]):
        with pytest.raises(ConfigError, match="non-empty string"):
            register_task(name, lambda: task)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="must be callable"):
        register_task("c2-not-callable", task)  # type: ignore[arg-type]
    assert "c2-not-callable" not in _FACTORIES


def test_make_task_checks_what_the_factory_returns() -> None:
    register_task("c2-returns-none", lambda: None)  # type: ignore[arg-type,return-value]
    try:
        with pytest.raises(TaskError, match="returned NoneType, not a Task"):
            make_task("c2-returns-none")
    finally:
        del _FACTORIES["c2-returns-none"]


# ----------------------------------------------------------------------------- Task


@pytest.mark.parametrize("label", list(NOT_REAL))
def test_with_goal_refuses_what_is_no_real_vector(task: Task, label: str) -> None:
    with pytest.raises(TaskError, match=r"goal must be real finite numbers") as err:
        task.with_goal(NOT_REAL[label])
    assert err.value.input == "goal"


@pytest.mark.parametrize("value", ["0.2", True, 10**400, None, 0.2 + 0j, [0.2]])
@pytest.mark.parametrize("attr", ["goal_radius", "margin"])
def test_task_scalars_must_be_real_numbers(task: Task, attr: str, value: Any) -> None:
    with pytest.raises(TaskError, match=rf"{attr} must be") as err:
        Task("t", task.robot, task.scene, task.start, task.goal, **{attr: value})
    assert err.value.input == attr


def test_task_parts_are_checked(task: Task) -> None:
    with pytest.raises(TaskError, match="robot must be a Robot"):
        Task("t", None, task.scene, task.start, task.goal)  # type: ignore[arg-type]
    with pytest.raises(TaskError, match="scene must be a Scene"):
        Task("t", task.robot, [], task.start, task.goal)  # type: ignore[arg-type]
    with pytest.raises(TaskError, match="task name must be a string"):
        task.with_goal(task.goal, name=5)  # type: ignore[arg-type]
    with pytest.raises(ReftrajError, match="limits must be a Limits"):
        task.with_limits("fast")  # type: ignore[arg-type]


# ----------------------------------------------------------------------------- ReachEnv


def test_step_after_termination_is_refused_and_counts_no_goal(task: Task, line: Path) -> None:
    env = _env(task, line)
    env.reset(options={"start": task.goal + 0.01})
    _, _, terminated, _, info = env.step(np.zeros(N, dtype=np.float32))
    assert terminated and info["reached"]
    before = env_state(env)
    for _ in range(50):  # each of these used to count one more goal (in the env's curriculum)
        with pytest.raises(ConfigError, match=r"terminated .* call reset\(\) first"):
            env.step(np.zeros(N, dtype=np.float32))
    assert env_state(env) == before
    env.reset(options={"start": task.goal + 0.01})
    assert env.step(np.zeros(N, dtype=np.float32))[2]


def test_step_after_truncation_is_refused(task: Task, line: Path) -> None:
    env = _env(task, line, max_steps=3, p_reset=0.0)
    for _ in range(3):
        _, _, terminated, truncated, _ = env.step(np.zeros(N, dtype=np.float32))
    assert truncated and not terminated
    before = env_state(env)
    with pytest.raises(ConfigError, match=r"truncated after max_steps = 3 .* reset\(\)"):
        env.step(np.zeros(N, dtype=np.float32))  # an IndexError before
    assert env_state(env) == before


def test_step_before_the_first_reset_is_refused(task: Task, line: Path) -> None:
    env = ReachEnv(task, line)
    with pytest.raises(ConfigError, match=r"no episode has started; call reset\(\) first"):
        env.step(np.zeros(N, dtype=np.float32))
    assert env.episode_steps == 0 and env.sim.steps == 0


@pytest.mark.parametrize("label", [*NOT_REAL, "NaN", "inf", "wrong shape"])
def test_bad_actions_change_nothing(task: Task, line: Path, label: str) -> None:
    bad = {
        **NOT_REAL,
        "NaN": np.array([0.1, np.nan, 0, 0, 0, 0], dtype=np.float32),
        "inf": np.full(N, -np.inf),
        "wrong shape": np.zeros((1, N), dtype=np.float32),
    }[label]
    env = _env(task, line)
    env.step(np.full(N, 0.3, dtype=np.float32))
    before = env_state(env)
    with pytest.raises(CommandError, match="action must") as err:
        env.step(bad)
    assert err.value.input == "action"
    assert env_state(env) == before


@pytest.mark.filterwarnings("ignore:overflow encountered in multiply")  # numpy's, expected
def test_huge_finite_actions_are_clipped_not_refused(task: Task, line: Path) -> None:
    env, ref = _env(task, line), _env(task, line)
    env.step(np.full(N, 1e308))  # a * v_max overflows to inf: same as a = 1
    ref.step(np.ones(N))
    assert env_state(env) == env_state(ref)


BAD_OPTIONS: list[tuple[Any, str]] = [
    ({"goal": 0}, r"unknown reset option\(s\) 'goal'; valid options are: goal_index"),
    ({"start": None, "strat": 1}, "unknown reset option"),
    ([("goal_index", 0)], "options must be a dict"),
    ({"goal_index": 1}, r"must be in \[0, 1\), got 1"),
    ({"goal_index": -1}, r"must be in \[0, 1\)"),
    ({"goal_index": "0"}, r"goal_index'\] must be an int"),
    ({"goal_index": 0.0}, r"goal_index'\] must be an int"),
    ({"goal_index": True}, r"goal_index'\] must be an int"),
    ({"from_reference": "no"}, "from_reference'] must be True or False"),
    ({"from_reference": 1}, "from_reference'] must be True or False"),
    ({"start": [0.0] * 5}, r"start'\] must have shape \(6,\)"),
    ({"start": "home"}, r"start'\] must be real finite numbers"),
    ({"start": [np.nan] * N}, r"start'\] must be finite"),
    ({"start": [10.0] * N}, r"start'\] is outside the position limits"),
]


@pytest.mark.parametrize(("options", "match"), BAD_OPTIONS)
def test_bad_reset_options_change_nothing(task: Task, line: Path, options: Any, match: str) -> None:
    env = _env(task, line)
    env.step(np.full(N, 0.3, dtype=np.float32))
    before = env_state(env)
    with pytest.raises(ConfigError, match=match):
        env.reset(options=options)
    assert env_state(env) == before
    env.step(np.full(N, 0.3, dtype=np.float32))  # the episode goes on


@pytest.mark.parametrize("seed", [-1, 1.5, "0", True])
def test_bad_reset_seed(task: Task, line: Path, seed: Any) -> None:
    env = _env(task, line)
    before = env_state(env)
    with pytest.raises(ConfigError, match="seed must be None or an int >= 0"):
        env.reset(seed=seed)
    assert env_state(env) == before


def test_goal_dict_wrapper_refuses_alike(task: Task, line: Path) -> None:
    env = GoalDictWrapper(_env(task, line))
    env.reset(seed=0, options={"start": task.goal + 0.01})
    before = env_state(env)
    with pytest.raises(CommandError, match="action must be"):
        env.step([[0.1, 0.2], [0.3]])  # np.asarray raised a raw ValueError here before
    with pytest.raises(ConfigError, match="unknown reset option"):
        env.reset(options={"goal_idx": 0})
    assert env_state(env) == before
    _, _, terminated, _, _ = env.step(np.zeros(N, dtype=np.float32))
    assert terminated
    before = env_state(env)
    with pytest.raises(ConfigError, match=r"call reset\(\) first"):
        env.step(np.zeros(N, dtype=np.float32))
    assert env_state(env) == before
    with pytest.raises(ConfigError, match="must be real numbers"):
        env.compute_reward(["a"] * N, np.zeros(N), {"r_goal_free": 0.0, "goal_radius": 0.1})


# ----------------------------------------------------------------------------- rollout


class Still:
    """A controller that holds the robot still."""

    def reset(self, task: Task) -> None:
        pass

    def act(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return np.zeros(N)


def test_rollout_checks_task_and_sim(task: Task) -> None:
    from reftraj.rollout import rollout

    with pytest.raises(ConfigError, match="task must be a Task, got str"):
        rollout(Still(), "bookshelf-1")  # type: ignore[arg-type]  # an AttributeError before
    with pytest.raises(ConfigError, match="sim must be a KinematicSim, got dict"):
        rollout(Still(), task, sim={})  # type: ignore[arg-type]
    assert rollout(Still(), task, max_steps=3).steps == 3
