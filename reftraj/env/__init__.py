"""The learning environment: ReachEnv, its reward and curriculum, and Gymnasium registration."""

from reftraj.env.action_repeat import HeldController
from reftraj.env.curriculum import CURRICULUM_KINDS, Curriculum, CurriculumConfig
from reftraj.env.episode_length import EpisodeLengthWarning, episode_steps_for
from reftraj.env.goal_dict import GoalDictWrapper
from reftraj.env.reach import EnvConfig, ReachEnv
from reftraj.env.registration import ENV_IDS, make_env, make_goal_env, make_reach_env, register_envs
from reftraj.env.residual import ResidualController, ResidualSpec, as_trained
from reftraj.env.reward import (
    GOAL_DISTANCES,
    PathProgress,
    RewardTerms,
    RewardWeights,
    reward_terms,
    step_measures,
)

register_envs()

__all__ = [
    "CURRICULUM_KINDS",
    "ENV_IDS",
    "GOAL_DISTANCES",
    "Curriculum",
    "CurriculumConfig",
    "EnvConfig",
    "EpisodeLengthWarning",
    "GoalDictWrapper",
    "HeldController",
    "PathProgress",
    "ReachEnv",
    "ResidualController",
    "ResidualSpec",
    "RewardTerms",
    "RewardWeights",
    "as_trained",
    "episode_steps_for",
    "make_env",
    "make_goal_env",
    "make_reach_env",
    "register_envs",
    "reward_terms",
    "step_measures",
]
