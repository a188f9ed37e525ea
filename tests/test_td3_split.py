"""TD3 split across td3.py, td3_buffers.py, td3_state.py: what the split fixed on the way."""

from __future__ import annotations

import numpy as np
import pytest

from reftraj.errors import ConfigError
from reftraj.learners.td3 import TD3, TD3Config

OBS, ACT = 4, 2


@pytest.mark.parametrize("explore", [True, False])
@pytest.mark.parametrize(
    "observation",
    ["abc", np.array([np.nan, 0.0, 0.0, 0.0]), np.array([0.0, np.inf, 0.0, 0.0])],
    ids=["text", "nan", "inf"],
)
def test_act_refuses_bad_observations_during_warm_up_too(
    observation: object, explore: bool
) -> None:
    # the random warm-up (env_steps < start_steps) used to return an action for a NaN
    # observation, and a non-numeric one leaked numpy's ValueError
    learner = TD3(OBS, ACT, TD3Config(start_steps=5, buffer_size=100), seed=0)
    with pytest.raises(ConfigError, match="observation"):
        learner.act(observation, explore=explore)  # type: ignore[arg-type]
    # a refused observation draws nothing: the next action is the first one drawn
    fresh = TD3(OBS, ACT, TD3Config(start_steps=5, buffer_size=100), seed=0)
    obs = np.zeros(OBS, np.float32)
    np.testing.assert_array_equal(learner.act(obs, explore=True), fresh.act(obs, explore=True))
