"""Gymnasium rendering of ReachEnv: ``render_mode="rgb_array"`` images (offscreen, headless),
``"human"``'s refusal without a display, and ``gymnasium.make(id, render_mode=...)`` for every
registered id."""

from __future__ import annotations

import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from reftraj.env import EnvConfig, ReachEnv
from reftraj.env.reach import RENDER_SIZE
from reftraj.env.registration import ENV_IDS, GOAL_ENV_ID
from reftraj.errors import ConfigError
from reftraj.planning.path import Path
from reftraj.tasks import Task

SHAPE = (RENDER_SIZE[1], RENDER_SIZE[0], 3)


@pytest.fixture(scope="module")
def task(tasks: dict[str, Task]) -> Task:
    return tasks["bookshelf-1"]


@pytest.fixture(scope="module")
def line(task: Task) -> Path:
    return Path(np.array([task.start, task.goal]))


def _changed(a: np.ndarray, b: np.ndarray) -> float:
    """Fraction of pixels that differ."""
    return float(np.any(a != b, axis=2).mean())


def test_rgb_array_image_shape_and_motion(task: Task, line: Path) -> None:
    env = ReachEnv(task, line, EnvConfig(p_reset=0.0), render_mode="rgb_array")
    assert env.render_mode == "rgb_array"
    assert env.metadata["render_modes"] == ["rgb_array", "human"]
    assert env.metadata["render_fps"] == pytest.approx(1.0 / env.config.dt)
    before_reset = env.render()
    env.reset(seed=0)
    start = env.render()
    assert start is not None and start.shape == SHAPE and start.dtype == np.uint8
    assert np.array_equal(start, before_reset)  # before the first reset: the task's start
    assert np.array_equal(env.render(), start)  # the arm has not moved: the same image
    assert len(np.unique(start.reshape(-1, 3), axis=0)) > 20  # a scene, not a flat colour
    for _ in range(40):
        env.step(np.ones(6, dtype=np.float32))
    moved = env.render()
    assert moved is not None and moved.shape == SHAPE
    assert _changed(start, moved) > 0.02, "the image must change when the arm moves"
    env.reset(seed=0)
    assert np.array_equal(env.render(), start)  # back at the start: the start's image
    env.close()


def test_the_goal_is_drawn(task: Task, line: Path) -> None:
    """Two goals, the arm at the same start: the goal mark moves between the images."""
    far = task.goal.copy()
    far[0] += 0.6
    goals = [(task.goal, line), (far, Path(np.array([task.start, far])))]
    env = ReachEnv(task, config=EnvConfig(p_reset=0.0), goals=goals, render_mode="rgb_array")
    env.reset(seed=0, options={"goal_index": 0})
    first = env.render()
    env.reset(seed=0, options={"goal_index": 1})
    second = env.render()
    assert first is not None and second is not None
    assert 0.0 < _changed(first, second) < 0.05  # the arm is where it was: only the mark moved
    green = (second[..., 1].astype(int) - second[..., 0] > 60) & (second[..., 2] < 140)
    assert green.any(), "the goal is marked by a green ball"


def test_no_render_mode_and_bad_modes(
    task: Task, line: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    env = ReachEnv(task, line)
    assert env.render_mode is None and env.render() is None  # Gymnasium's convention
    with pytest.raises(ConfigError, match=r"'rgb_array', 'human'.*got 'rgb'"):
        ReachEnv(task, line, render_mode="rgb")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    if sys.platform in ("darwin", "win32"):
        pytest.skip("a display always exists here")
    with pytest.raises(ConfigError, match=r"needs a display.*render_mode='rgb_array'"):
        ReachEnv(task, line, render_mode="human")


@pytest.mark.filterwarnings("ignore:.*not having a spec")  # "human" needs a display: not here
def test_check_env_with_rendering(task: Task, line: Path) -> None:
    check_env(ReachEnv(task, line, render_mode="rgb_array"))  # the render check included


def test_gym_make_passes_render_mode_for_every_id() -> None:
    for env_id in [*ENV_IDS, GOAL_ENV_ID]:
        kwargs = {"n_goals": 2} if env_id == GOAL_ENV_ID else {}
        env = gym.make(env_id, render_mode="rgb_array", **kwargs)
        assert env.render_mode == "rgb_array", env_id
        env.reset(seed=0)
        if env_id in ("reftraj/BookShelf-1-v0", "reftraj/OpenComputer-v0", GOAL_ENV_ID):
            img = env.render()
            assert isinstance(img, np.ndarray) and img.shape == SHAPE, env_id
        env.close()
    # Gymnasium's frame collection works on top of it
    env = gym.make("reftraj/BookShelf-1-v0", render_mode="rgb_array_list")
    env.reset(seed=0)
    env.step(env.action_space.sample())
    frames = env.render()
    assert isinstance(frames, list) and len(frames) == 2 and frames[0].shape == SHAPE
