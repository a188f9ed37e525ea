"""Learners: the paper's TD3 variant behind a small protocol, its buffers and training loop."""

from reftraj.env.episode_length import EpisodeLengthWarning, episode_steps_for
from reftraj.learners.checkpoint import load_policy, save_policy
from reftraj.learners.demos import ReferenceFollower
from reftraj.learners.protocol import (
    Episode,
    Learner,
    Policy,
    available_learners,
    make_learner,
    policy_loader,
    register_learner,
    register_policy_loader,
)
from reftraj.learners.replay import Batch, PrioritizedReplay, UniformReplay
from reftraj.learners.schedule import EpisodeSchedule
from reftraj.learners.sumtree import SumTree
from reftraj.learners.td3 import TD3  # registers "td3"
from reftraj.learners.td3_config import TD3Config
from reftraj.learners.topk import GoalTopK, TopKEpisodes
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
    "EpisodeLengthWarning",
    "EpisodeSchedule",
    "GoalTopK",
    "Learner",
    "Policy",
    "PrioritizedReplay",
    "ReferenceFollower",
    "ReferenceRecord",
    "SumTree",
    "TD3Config",
    "TopKEpisodes",
    "TrainConfig",
    "TrainResult",
    "UniformReplay",
    "available_learners",
    "episode_steps_for",
    "evaluate_policy",
    "load_policy",
    "make_env_for_task",
    "make_learner",
    "policy_loader",
    "register_learner",
    "register_policy_loader",
    "save_policy",
    "should_update_reference",
    "train",
    "variant",
]
