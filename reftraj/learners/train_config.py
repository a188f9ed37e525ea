"""The settings of a training run and the paper's named variants of them."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field, replace
from typing import Any

from reftraj._validate import finite_float
from reftraj.env.curriculum import CurriculumConfig
from reftraj.env.reach import EnvConfig
from reftraj.errors import ConfigError
from reftraj.learners._state import check_int

__all__ = ["RESUME_FREE_KEYS", "VARIANTS", "TrainConfig", "variant"]

#: TrainConfig fields that cannot change the numbers of a run: they may differ on resume.
RESUME_FREE_KEYS: tuple[str, ...] = (
    "progress",
    "max_wall_time",
    "checkpoint_every",
    "checkpoint_seconds",
)


@dataclass(frozen=True)
class TrainConfig:
    """Settings of a training run.

    Attributes:
        total_steps: env steps of training (the paper trains at most 1e6).
        max_wall_time: stop at the first episode boundary after this many seconds (None: no
            limit). A run stopped by time is not reproducible step for step; one stopped by steps
            is.
        learner: registered learner name.
        learner_options: keyword arguments of the learner's config (e.g. ``{"bc_weight": 2}``).
        env: the environment settings (reward weights, curriculum, p_reset, ...).
        update_reference: replace the reference by better episodes (self-imitation of paths).
        eval_every: greedy evaluation every this many env steps (0: only at the end). An
            evaluation is one rollout per goal (~10 ms each); the best evaluated policy is kept
            (:attr:`TrainResult.best_policy`), since TD3's greedy policy can fluctuate between
            evaluations. On an executable plant "best" is the fastest verified motion (handed
            over to the finisher, rest to rest within the limits, collision-free, see
            :func:`evaluate_policy`), from any evaluation that verified one; on the velocity
            plant the best by the paper's criterion among the evaluations after the curriculum
            finished (collision penalty fully applied).
        eval_max_steps: step budget of an evaluation rollout [plant steps of ``dt``]; never
            less than the env's episode (``max_steps`` times ``action_repeat`` plant steps).
        checkpoint_every: checkpoint every this many env steps (0: only at the end).
        checkpoint_seconds: also checkpoint at the first episode boundary after this many
            seconds of wall time since the last checkpoint (or the start) (None: by steps
            alone). Neither cadence changes the numbers of the run; a kill -9 loses at most the
            work since the last checkpoint.
        seed: the one seed of the run.
        progress: show a progress bar (tqdm when installed, else a line per evaluation).
        demonstrations: the first this many training episodes are driven along their
            reference by :class:`~reftraj.learners.demos.ReferenceFollower` instead of the
            learner (into the replay buffer and, when clean successes, the top-K of
            self-imitation; the curriculum does not count them), >= 0 (0: the paper's).
        demo_speeds: the followers' speeds [fraction of the velocity limits], in (0, 1],
            used in turn, episode by episode.
    """

    total_steps: int = 200_000
    max_wall_time: float | None = None
    learner: str = "td3"
    learner_options: Mapping[str, Any] = field(default_factory=dict)
    env: EnvConfig = field(default_factory=EnvConfig)
    update_reference: bool = True
    eval_every: int = 2_000
    eval_max_steps: int = 300
    checkpoint_every: int = 50_000
    checkpoint_seconds: float | None = 60.0
    seed: int = 0
    progress: bool = False
    demonstrations: int = 0
    demo_speeds: tuple[float, ...] = (0.5, 0.7, 0.9)

    def __post_init__(self) -> None:
        check_int(self.demonstrations, "demonstrations", 0)
        speeds = self.demo_speeds
        values = [finite_float(v) for v in speeds] if isinstance(speeds, tuple | list) else []
        if not values or not all(v is not None and 0.0 < v <= 1.0 for v in values):
            raise ConfigError(
                f"demo_speeds must be a non-empty list of numbers in (0, 1], got {speeds!r}",
                input="demo_speeds",
            )
        object.__setattr__(self, "demo_speeds", tuple(float(v) for v in speeds))
        for name in ("total_steps", "eval_max_steps"):
            if int(getattr(self, name)) < 1:
                raise ConfigError(f"{name} must be >= 1, got {getattr(self, name)}", input=name)
        for name in ("eval_every", "checkpoint_every"):
            if int(getattr(self, name)) < 0:
                raise ConfigError(f"{name} must be >= 0, got {getattr(self, name)}", input=name)
        if self.checkpoint_seconds is not None and not self.checkpoint_seconds > 0:
            raise ConfigError(
                f"checkpoint_seconds must be > 0 [s] or None, got {self.checkpoint_seconds}",
                input="checkpoint_seconds",
            )
        if self.max_wall_time is not None and not self.max_wall_time > 0:
            raise ConfigError(
                f"max_wall_time must be > 0 [s], got {self.max_wall_time}", input="max_wall_time"
            )

    def to_dict(self) -> dict[str, Any]:
        """The configuration as a plain dict (what ``config.json`` and checkpoints store)."""
        d = asdict(self)
        d["learner_options"] = dict(self.learner_options)
        return d


# ---------------------------------------------------------------------------- named variants
def _no_reference(c: TrainConfig) -> TrainConfig:
    w = replace(c.env.reward, w7=0.0, w8=0.0)
    return replace(c, env=replace(c.env, reward=w, p_reset=0.0), update_reference=False)


def _reference(c: TrainConfig) -> TrainConfig:
    return replace(c, update_reference=False)


def _full(c: TrainConfig) -> TrainConfig:
    return c


def _no_curriculum(c: TrainConfig) -> TrainConfig:
    return replace(c, env=replace(c.env, curriculum=CurriculumConfig(enabled=False)))


def _no_self_imitation(c: TrainConfig) -> TrainConfig:
    return replace(c, learner_options={**c.learner_options, "self_imitation": False})


def _plain_td3(c: TrainConfig) -> TrainConfig:
    c = _no_self_imitation(_no_curriculum(_no_reference(c)))
    return replace(c, learner_options={**c.learner_options, "prioritized": False})


#: The paper's comparisons: name -> transformation of a base config.
VARIANTS: dict[str, Callable[[TrainConfig], TrainConfig]] = {
    "full": _full,  # reference + updates + curriculum + self-imitation + PER
    "no-reference": _no_reference,  # w7 = w8 = 0, no resets to / updates of the reference
    "reference": _reference,  # reference reward and resets, the reference never updated
    "no-curriculum": _no_curriculum,
    "no-self-imitation": _no_self_imitation,
    "plain-td3": _plain_td3,  # none of the paper's additions
}


def variant(name: str, base: TrainConfig | None = None) -> TrainConfig:
    """The named configuration of the paper's comparisons, built on ``base``."""
    from reftraj.errors import UnknownNameError

    fn = VARIANTS.get(name)
    if fn is None:
        raise UnknownNameError("variant", name, list(VARIANTS), input="variant")
    return fn(base or TrainConfig())
