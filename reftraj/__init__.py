"""reftraj: smooth, fast, collision-free joint trajectories for robot arms.

A planner (RRT + shortcutting) gives a reference path; a reinforcement-learning agent learns,
inside a kinematic simulator built on Pinocchio and Coal (by default an acceleration-limited
plant), a velocity policy that follows and then improves on it; a finisher brings every motion
to rest at the goal, and an independent verifier checks it. Baselines run through the same
simulator, metrics and verifier.

The names a user needs are exported here; see ``docs/`` for tutorials.
"""

from reftraj import env as env  # registers the Gymnasium environments
from reftraj.collision import CollisionChecker, Distance
from reftraj.control import (
    Controller,
    FinishResult,
    PIDConfig,
    PIDTracker,
    TrajectoryPlayer,
    finish,
    ruckig_to_rest,
)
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
    TrainingDivergedError,
    UnknownNameError,
)
from reftraj.ik import IKConfig, IKResult, IKSolver
from reftraj.limits import Limits
from reftraj.metrics import Metrics, metrics
from reftraj.optimize import (
    OptimizeConfig,
    OptimumResult,
    bound_motions,
    optimal_motion,
    optimize,
)
from reftraj.planning import Path
from reftraj.robot import Robot, Tool, available_robots
from reftraj.rollout import Rollout, rollout
from reftraj.scene import Box, Capsule, Cylinder, Mesh, Obstacle, Pose, Scene, Sphere
from reftraj.sim import DEFAULT_DT, DEFAULT_PLANT, PLANTS, KinematicSim, StepInfo
from reftraj.tasks import (
    GoalRegion,
    GoalSet,
    Task,
    TaskFile,
    available_tasks,
    load_task,
    load_task_file,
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
    "DEFAULT_PLANT",
    "PLANTS",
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
    "FinishResult",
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
    "OptimizeConfig",
    "OptimumResult",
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
    "TaskFile",
    "TimingConfig",
    "TimingResult",
    "Tool",
    "TrainingDivergedError",
    "Trajectory",
    "TrajectoryPlayer",
    "UnknownNameError",
    "Verdict",
    "Violation",
    "available_robots",
    "available_tasks",
    "bound_motions",
    "env",
    "finish",
    "load_task",
    "load_task_file",
    "make_task",
    "metrics",
    "optimal_motion",
    "optimize",
    "reach_time_bound",
    "register_task",
    "rest_time_bound",
    "rollout",
    "ruckig_to_rest",
    "sample_goals",
    "time_parameterize",
    "velocity_time_bound",
    "verify",
]
