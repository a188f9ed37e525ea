"""The learner registry's own errors are reftraj errors that name the input."""

from __future__ import annotations

import pytest

from reftraj.errors import ConfigError, ReftrajError
from reftraj.learners import TD3, available_learners, register_learner
from reftraj.learners.protocol import _LEARNERS


def test_registering_a_taken_name_is_a_config_error_naming_it() -> None:
    assert "td3" in available_learners()
    before = _LEARNERS["td3"]
    with pytest.raises(ConfigError, match=r"'td3' is already registered.*overwrite=True") as info:
        register_learner("td3", lambda env, seed, **kw: TD3(3, 2))
    assert isinstance(info.value, ReftrajError) and info.value.input == "name"
    assert info.value.value == "td3"
    assert _LEARNERS["td3"] is before  # nothing replaced
