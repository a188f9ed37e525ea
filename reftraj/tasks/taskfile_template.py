"""The commented task file ``reftraj template`` writes (:data:`TEMPLATE`): every key, its unit.

The template loads as it is (a UR5 on its mounting table reaching over a crate): the tests
check it.
"""

from __future__ import annotations

from pathlib import Path

from reftraj._io import atomic_write_text
from reftraj.errors import ConfigError

__all__ = ["TEMPLATE", "write_template"]


#: The commented task file ``reftraj template`` writes: every key, its unit and its default.
TEMPLATE = """\
# reftraj task file: one reaching problem. Run it with `reftraj run THIS_FILE`, check it with
# `reftraj tasks THIS_FILE`, load it with `reftraj.load_task("THIS_FILE")`.
# Units: metres and radians, unless a key says deg or mm. Paths are relative to this file.
# Commented keys show their defaults.

name = "my-task"                 # default: the file name without .toml
description = "UR5 reaching over a box on its mounting table"
# margin = 0.0                   # collision margin of the checker [m]
# plant = "acceleration"         # acceleration | velocity | jerk (default: the run's)
# Pairs never checked: [robot link, obstacle] or [robot link, robot link].
allowed_collisions = [["base_link", "table"]]
# package_dirs = []              # folders for package:// meshes of the inline [[obstacle]]s

[robot]
name = "ur5"                     # a registered robot: reftraj.available_robots()
# limits_profile = "conservative"  # a named limits profile of a registered robot
# Or your own files instead of name (then name = "..." only names it):
# urdf = "my_arm.urdf"
# srdf = "my_arm.srdf"           # disables self-collision pairs
# limits = "limits.toml"         # acceleration and jerk limits (see Limits.read_overrides)
# package_dirs = ["."]           # folders for package:// meshes
# cylinders_as_capsules = false
# continuous_limits = [-6.283, 6.283]   # [rad] for continuous joints
# tcp_frame = "tool0"            # frame of Cartesian goals (default: the robot's)

# [robot.tool]                   # a tool on the tcp frame; its tcp becomes the robot's
# name = "tool"                  # its frame is "<name>_tcp"
# shape = "cylinder"             # cylinder | capsule | box
# length = 0.1                   # along the frame's z axis [m]
# radius = 0.02                  # cylinder, capsule [m]
# size = [0.04, 0.04, 0.1]       # box instead of radius [m]
# parent_frame = "tool0"         # default: the robot's tcp frame
# tcp_offset = [0.0, 0.0, 0.1]   # the tool's tcp in the parent frame [m]; default: its tip

# [robot.joint_limits.shoulder_pan_joint]   # tighten one joint's limits (or lower_deg, ...)
# lower = -1.5                   # [rad or m], within the URDF's
# upper = 1.5                    # [rad or m]
# velocity = 1.0                 # [rad/s or m/s], at most the URDF's
# acceleration = 2.0             # [rad/s^2]
# jerk = 20.0                    # [rad/s^3]

# [robot.locked_joints]          # joints fixed at a position [rad or m]
# wrist_3_joint = 0.0

# Scene files: .toml (reftraj's own), .yaml/.yml (MoveIt PlanningScene), .scene (RViz).
# [[scene]]
# file = "scene.yaml"
# xyz = [0.0, 0.0, 0.0]          # where the scene's frame lies in the robot base frame [m]
# rpy_deg = [0.0, 0.0, 0.0]      # or rpy = [...] [rad], or quat_xyzw = [x, y, z, w]
# package_dirs = []              # folders for package:// mesh resources
# [scene.frames.table]           # pose of a frame_id that MoveIt objects refer to
# xyz = [0.0, 0.0, 0.0]

# Inline obstacles (the scene format's [[obstacle]] tables), in the robot base frame.
[[obstacle]]
name = "table"
type = "box"                     # box | sphere | cylinder | capsule | mesh
size = [1.0, 1.0, 0.05]          # box: edge lengths [m]
position = [0.0, 0.0, -0.025]    # [m]; the top touches the robot base

[[obstacle]]
name = "crate"
type = "box"
size = [0.2, 0.2, 0.3]
position = [0.45, 0.0, 0.15]
# rpy_deg = [0, 0, 0]            # or quat_xyzw

[start]
deg = [0.0, -90.0, 90.0, -90.0, -90.0, 0.0]   # or rad = [...]: one value per joint

[goal]
# Joint angles (deg = [...] or rad = [...]), or a pose solved by inverse kinematics:
xyz = [0.35, 0.35, 0.25]         # position of the frame [m]
rpy_deg = [180.0, 0.0, 0.0]      # or rpy = [...] [rad], quat_xyzw = [...]; none: position only
# frame = "tool0"                # default: the robot's tcp frame
# radius = 0.26                  # goal radius [rad] (joint-space distance)

# [goal.ik]                      # how the pose is solved (collision-free)
# seed_deg = [...]               # or seed_rad; default: the start
# restarts = 10
# rng_seed = 0

# [goal.region]                  # goals around the goal for goal-conditioned training
# width_mm = 100.0               # along axes[0] [mm]
# height_mm = 100.0              # along axes[1] [mm]
# axes = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
# center = [0.35, 0.35, 0.25]    # [m]; default: the goal's tcp position
# count = 10                     # goals drawn
# seed = 0

[episode]
steps = "auto"                   # env steps per episode, or "auto": factor x Ruckig time,
                                 # at least 300 (a set length too short for the reference warns)
# factor = 2.0                   # >= 1

# Overrides of any training setting by name (reftraj run); the valid fields are those of
# EnvConfig (env), RewardWeights (reward), CurriculumConfig (curriculum), TD3Config (td3) and
# TrainConfig (train).
# [training.env]
# p_reset = 0.3
# [training.reward]
# w6 = -0.1
# [training.curriculum]
# radius_goals = 100
# [training.td3]
# batch_size = 100
# [training.train]
# eval_every = 2000
"""


def write_template(path: str | Path, *, overwrite: bool = False) -> Path:
    """Write :data:`TEMPLATE` to ``path`` (atomically); it loads as it is.

    Raises:
        ConfigError: ``path`` exists (unless ``overwrite``) or cannot be written.
    """
    p = Path(path)
    if p.exists() and not overwrite:
        raise ConfigError(
            f"{p} already exists; choose another path or overwrite it", input="path", value=str(p)
        )
    try:
        atomic_write_text(p, TEMPLATE)
    except OSError as exc:
        raise ConfigError(
            f"cannot write {p}: {exc.strerror or exc}", input="path", value=str(p)
        ) from exc
    return p
