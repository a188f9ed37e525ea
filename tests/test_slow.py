"""The slow tier: a short training of every named variant at a realistic scale.

Not part of the default run (``-m 'not slow'`` in pyproject); run with
``pytest -m slow`` (about 3-5 minutes on 2 cores). Each variant trains 10k env steps on
BookShelf 1 (acceleration plant): past the warm-up, with thousands of gradient steps through the
fast engine, prioritized replay, top-K self-imitation and reference updates as the variant has
them. Checked: the run interrupted half-way and resumed is bit-identical to the uninterrupted
one, every loss stays finite, and each variant's switches show in its log.
"""

from __future__ import annotations

import math
from pathlib import Path as FsPath

import numpy as np
import pytest
import torch

from reftraj.learners.train import VARIANTS, TrainConfig, make_env_for_task, train, variant
from reftraj.planning.reference import plan_reference
from reftraj.tasks import make_task

pytestmark = pytest.mark.slow

STEPS = 10_000


@pytest.fixture(scope="module")
def problem():  # type: ignore[no-untyped-def]
    task = make_task("bookshelf-1")
    return task, plan_reference(task, np.random.default_rng(0)).path


def _flat(state: object) -> list[torch.Tensor]:
    out: list[torch.Tensor] = []
    if isinstance(state, torch.Tensor):
        out.append(state)
    elif isinstance(state, np.ndarray):
        out.append(torch.from_numpy(np.ascontiguousarray(state)))
    elif isinstance(state, dict):
        for k in sorted(state):
            out += _flat(state[k])
    elif isinstance(state, list | tuple):
        for v in state:
            out += _flat(v)
    return out


@pytest.mark.parametrize("name", sorted(VARIANTS))
def test_variant_trains_and_resumes_at_scale(problem, name: str, tmp_path: FsPath) -> None:  # type: ignore[no-untyped-def]
    task, ref = problem
    cfg = variant(name, TrainConfig(total_steps=STEPS, seed=3, eval_every=5_000))
    full = train(make_env_for_task(task, ref, cfg), cfg)
    part = train(
        make_env_for_task(task, ref, cfg), cfg, out_dir=tmp_path, stop_after_steps=STEPS // 2
    )
    assert part.steps < STEPS
    resumed = train(make_env_for_task(task, ref, cfg), cfg, out_dir=tmp_path, resume=True)

    assert resumed.steps == full.steps >= STEPS
    assert [h["return"] for h in resumed.history] == [h["return"] for h in full.history]
    a, b = _flat(full.learner.policy_state()), _flat(resumed.learner.policy_state())
    assert a and len(a) == len(b) and all(torch.equal(x, y) for x, y in zip(a, b, strict=True))

    losses = [
        v for h in full.history for k, v in h.items() if k.endswith("_loss") and v is not None
    ]
    assert losses and all(math.isfinite(v) for v in losses)  # updates ran, nothing diverged
    hist = full.history
    if not cfg.update_reference:
        assert not any(h["reference_updated"] for h in hist)
    if not cfg.env.curriculum.enabled:  # the full collision penalty from the first episode
        assert len({h["collision_weight"] for h in hist}) == 1
    else:
        assert hist[0]["collision_weight"] <= hist[-1]["collision_weight"]
    bc = [h.get("bc_loss") for h in hist if h.get("bc_loss") is not None]
    if cfg.learner_options.get("self_imitation", True):
        assert bc, "self-imitation on, but no behaviour-cloning loss was logged"
    else:
        assert all(v == 0.0 for v in bc)
    assert full.evaluations and full.evaluations[-1]["step"] >= STEPS
