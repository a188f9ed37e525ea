"""The ``[episode]`` section of a task file: the episode length of training.

``steps`` is an integer or ``"auto"``: ``factor`` times the reference's Ruckig time, never below
the paper's 300 steps. The length itself comes from :mod:`reftraj.env.episode_length` (one rule
for the env, the learners and task files): :meth:`EpisodeSettings.env_settings` gives the
:class:`~reftraj.env.EnvConfig` fields, and the env derives ``"auto"`` from its references
(``max_steps=None``); a set length that cannot fit the reference's Ruckig time warns
(:class:`~reftraj.env.episode_length.EpisodeLengthWarning`) where the training env is made
(:func:`reftraj.learners.train.make_env_for_task`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from reftraj.errors import ConfigError
from reftraj.limits import as_real, shown

__all__ = ["EPISODE_KEYS", "EpisodeSettings"]

#: The keys of ``[episode]``.
EPISODE_KEYS = ("steps", "factor")


def _default_factor() -> float:
    """The env's default factor, read when a setting is made (reftraj.env imports this package)."""
    from reftraj.env.episode_length import DEFAULT_EPISODE_FACTOR

    return DEFAULT_EPISODE_FACTOR


@dataclass(frozen=True)
class EpisodeSettings:
    """The episode length of training.

    Attributes:
        steps: env steps per episode, >= 1, or ``"auto"``: ``factor`` times the reference's
            Ruckig time, at least 300 (:func:`~reftraj.env.episode_length.episode_steps_for`).
        factor: the multiple of the Ruckig time [-] that ``"auto"`` gives, >= 1 (default
            :data:`~reftraj.env.episode_length.DEFAULT_EPISODE_FACTOR`, 2).
    """

    steps: int | str = "auto"
    factor: float = field(default_factory=_default_factor)

    def __post_init__(self) -> None:
        s = self.steps
        if s != "auto" and (isinstance(s, bool) or not isinstance(s, int) or s < 1):
            raise ConfigError(
                f'episode steps must be an integer >= 1 or "auto", got {shown(s)}',
                input="steps",
                value=s,
            )
        f = as_real(self.factor, "factor")
        if f < 1.0:
            raise ConfigError(
                f"episode factor must be >= 1 (a multiple of the Ruckig time), got {shown(f)}",
                input="factor",
                value=self.factor,
            )
        object.__setattr__(self, "factor", f)

    def env_settings(self) -> dict[str, Any]:
        """The :class:`~reftraj.env.EnvConfig` fields of this length.

        ``max_steps`` (None for ``"auto"``: the env derives it from its references) and
        ``episode_factor``.
        """
        steps = None if self.steps == "auto" else int(self.steps)
        return {"max_steps": steps, "episode_factor": self.factor}
