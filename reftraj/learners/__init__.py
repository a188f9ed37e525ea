"""Learners: the paper's TD3 variant behind a small protocol, its buffers and training loop."""

from reftraj.learners.protocol import (
    Episode,
    Learner,
    Policy,
    available_learners,
    make_learner,
    register_learner,
)
from reftraj.learners.replay import (
    Batch,
    GoalTopK,
    PrioritizedReplay,
    SumTree,
    TopKEpisodes,
    UniformReplay,
)
from reftraj.learners.td3 import TD3, TD3Config  # registers "td3"
from reftraj.learners.train import (
    VARIANTS,
    ReferenceRecord,
    TrainConfig,
    TrainResult,
    evaluate_policy,
    make_env_for_task,
    should_update_reference,
    train,
    variant,
)

__all__ = [
    "TD3",
    "VARIANTS",
    "Batch",
    "Episode",
    "GoalTopK",
    "Learner",
    "Policy",
    "PrioritizedReplay",
    "ReferenceRecord",
    "SumTree",
    "TD3Config",
    "TopKEpisodes",
    "TrainConfig",
    "TrainResult",
    "UniformReplay",
    "available_learners",
    "evaluate_policy",
    "make_env_for_task",
    "make_learner",
    "register_learner",
    "should_update_reference",
    "train",
    "variant",
]
