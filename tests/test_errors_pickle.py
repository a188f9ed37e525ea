"""Every reftraj error crosses a process boundary intact (process pools, Ray)."""

from __future__ import annotations

import pickle
from concurrent.futures import ProcessPoolExecutor

import pytest

import reftraj.errors as errors
from reftraj.errors import ReftrajError, TrainingDivergedError, UnknownNameError


def _raise_unknown() -> None:
    raise UnknownNameError("task", "nope", ["a", "b"], input="task")


def test_every_error_pickles_with_its_message_and_attributes() -> None:
    made = [
        UnknownNameError("task", "nope", ["b", "a"], input="task"),
        TrainingDivergedError("loss is nan", step=12, quantity="critic_loss", value=1.0),
    ] + [
        cls(f"{cls.__name__} message", input="x", value=3)
        for cls in vars(errors).values()
        if isinstance(cls, type)
        and issubclass(cls, ReftrajError)
        and cls not in (UnknownNameError, TrainingDivergedError)
    ]
    assert len(made) >= 10
    for err in made:
        back = pickle.loads(pickle.dumps(err))
        assert type(back) is type(err) and str(back) == str(err)
        assert vars(back) == vars(err), type(err).__name__
    unknown = pickle.loads(pickle.dumps(made[0]))
    assert unknown.valid == ("a", "b") and unknown.value == "nope" and unknown.input == "task"


def test_an_error_raised_in_a_worker_process_arrives_as_itself() -> None:
    with ProcessPoolExecutor(max_workers=1) as pool, pytest.raises(UnknownNameError) as info:
        pool.submit(_raise_unknown).result()
    assert "unknown task 'nope'; valid names are: a, b" in str(info.value)
    assert info.value.valid == ("a", "b")
