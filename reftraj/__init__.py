"""reftraj: smooth, fast, collision-free joint trajectories for robot arms.

A planner (RRT + shortcutting) gives a reference path; a reinforcement-learning agent learns,
inside a kinematic simulator built on Pinocchio and Coal, a velocity policy that follows and
then improves on it. Baselines run through the same simulator and metrics.

The names a user needs are exported here; see ``docs/`` for tutorials.
"""

from reftraj import env as env  # registers the Gymnasium environments
from reftraj.collision import CollisionChecker, Distance
from reftraj.control import Controller, PIDConfig, PIDTracker, TrajectoryPlayer
from reftraj.env import CurriculumConfig, EnvConfig, ReachEnv, RewardWeights
from reftraj.errors import (
    CheckpointError,
    CollisionModelError,
    CommandError,
    ConfigError,
    IKError,
    PlanningError,
    ReftrajError,
    RobotError,
    SceneError,
    TaskError,
    UnknownNameError,
)
from reftraj.ik import IKConfig, IKResult, IKSolver
from reftraj.limits import Limits
from reftraj.metrics import Metrics, metrics
from reftraj.planning import Path
from reftraj.robot import Robot, available_robots
from reftraj.rollout import Rollout, rollout
from reftraj.scene import Box, Capsule, Cylinder, Mesh, Obstacle, Pose, Scene, Sphere
from reftraj.sim import DEFAULT_DT, KinematicSim, StepInfo
from reftraj.tasks import (
    GoalRegion,
    GoalSet,
    Task,
    available_tasks,
    make_task,
    reach_time_bound,
    register_task,
    rest_time_bound,
    sample_goals,
    velocity_time_bound,
)
from reftraj.timing import TimingConfig, TimingResult, Trajectory, time_parameterize
from reftraj.verify import Verdict, Violation, verify

__version__ = "0.1.0"

__all__ = [
    "DEFAULT_DT",
    "Box",
    "Capsule",
    "CheckpointError",
    "CollisionChecker",
    "CollisionModelError",
    "CommandError",
    "ConfigError",
    "Controller",
    "CurriculumConfig",
    "Cylinder",
    "Distance",
    "EnvConfig",
    "GoalRegion",
    "GoalSet",
    "IKConfig",
    "IKError",
    "IKResult",
    "IKSolver",
    "KinematicSim",
    "Limits",
    "Mesh",
    "Metrics",
    "Obstacle",
    "PIDConfig",
    "PIDTracker",
    "Path",
    "PlanningError",
    "Pose",
    "ReachEnv",
    "ReftrajError",
    "RewardWeights",
    "Robot",
    "RobotError",
    "Rollout",
    "Scene",
    "SceneError",
    "Sphere",
    "StepInfo",
    "Task",
    "TaskError",
    "TimingConfig",
    "TimingResult",
    "Trajectory",
    "TrajectoryPlayer",
    "UnknownNameError",
    "Verdict",
    "Violation",
    "available_robots",
    "available_tasks",
    "env",
    "make_task",
    "metrics",
    "reach_time_bound",
    "register_task",
    "rest_time_bound",
    "rollout",
    "sample_goals",
    "time_parameterize",
    "velocity_time_bound",
    "verify",
]
