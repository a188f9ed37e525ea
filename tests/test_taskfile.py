"""Task files (reftraj.tasks.taskfile): every key, each bad key named with its file, overrides."""

from __future__ import annotations

import math
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest

from reftraj.errors import ConfigError, TaskError
from reftraj.planning import Path as JointPath
from reftraj.robot import Robot
from reftraj.scene import Pose, Scene
from reftraj.tasks import (
    DEFAULT_GOAL_RADIUS,
    EpisodeSettings,
    load_task,
    load_task_file,
    make_task,
    resolve_task,
)
from reftraj.tasks.registry import TASK_DATA
from reftraj.tasks.taskfile import (
    OVERRIDE_SECTIONS,
    TEMPLATE,
    apply_overrides,
    episode_steps_for,
    write_template,
)

UR5_START = "deg = [0.0, -90.0, 90.0, -90.0, -90.0, 0.0]"
UR5_GOAL = "deg = [60.0, -100.0, 100.0, -90.0, -90.0, 0.0]"
BASE = f"""
name = "t"
[robot]
name = "ur5"
[start]
{UR5_START}
[goal]
{UR5_GOAL}
"""


def write(folder: Path, text: str, name: str = "task.toml") -> Path:
    p = folder / name
    p.write_text(text)
    return p


def bad(folder: Path, text: str, *words: str, error: type[Exception] = TaskError) -> str:
    """Load ``text``; it must raise ``error`` naming the file and every word."""
    p = write(folder, text)
    with pytest.raises(error) as err:
        load_task_file(p)
    msg = str(err.value)
    assert str(p) in msg, msg
    for w in words:
        assert w in msg, (w, msg)
    return msg


# --------------------------------------------------------------------------- basic keys


def test_minimal_file_gives_the_task(tmp_path: Path) -> None:
    text = BASE.replace('name = "t"\n', "") + 'description = "d"\nmargin = 0.001\nplant = "jerk"\n'
    # top-level keys after a table belong to it: put them first
    text = 'description = "d"\nmargin = 0.001\nplant = "jerk"\n' + BASE.replace('name = "t"\n', "")
    tf = load_task_file(write(tmp_path, text, "my-task.toml"))
    t = tf.task
    assert t.name == "my-task" and t.description == "d" and t.margin == 0.001
    assert t.robot.name == "ur5" and len(t.scene) == 0
    np.testing.assert_allclose(t.start, np.radians([0, -90, 90, -90, -90, 0]), atol=0, rtol=0)
    np.testing.assert_allclose(t.goal, np.radians([60, -100, 100, -90, -90, 0]), atol=0, rtol=0)
    assert t.goal_radius == DEFAULT_GOAL_RADIUS
    assert tf.plant == "jerk" and tf.episode == EpisodeSettings("auto", 2.0)
    assert tf.source == tmp_path / "my-task.toml" and tf.text == text and len(tf.digest) == 64
    assert load_task(tmp_path / "my-task.toml").name == "my-task"


def test_start_and_goal_in_radians_equal_degrees(tmp_path: Path) -> None:
    s = np.radians([0.0, -90.0, 90.0, -90.0, -90.0, 0.0]).tolist()
    text = BASE.replace(UR5_START, f"rad = {s}").replace("[goal]\n", "[goal]\nradius = 0.1\n")
    t = load_task(write(tmp_path, text))
    np.testing.assert_array_equal(t.start, np.asarray(s))
    assert t.goal_radius == 0.1


@pytest.mark.parametrize(
    ("old", "new", "words"),
    [
        ('name = "t"', 'name = "t"\nshape = 3', ["unknown key 'shape'", "valid keys are"]),
        ('name = "t"', "name = 3", ["name", "non-empty string"]),
        ('name = "t"', 'name = "t"\ndescription = 4', ["description", "string"]),
        ('name = "t"', 'name = "t"\nmargin = -1', ["margin", ">= 0"]),
        ('name = "t"', 'name = "t"\nmargin = "x"', ["margin"]),
        ('name = "t"', 'name = "t"\nplant = "torque"', ["plant", "'torque'", "acceleration"]),
        (UR5_START, "deg = [0.0, 1.0]", ["start.deg", "6 numbers"]),
        (UR5_START, f"{UR5_START}\nrad = [0, 0, 0, 0, 0, 0]", ["start", "exactly one", "both"]),
        (UR5_START, "", ["start", "exactly one", "neither"]),
        (UR5_START, "deg = [0, -90, 90, -90, -90, true]", ["start.deg", "boolean"]),
        (UR5_START, "deg = [0, 0, 0, 0, 0, 0]\nunit = 1", ["start.unit", "deg, rad"]),
        (UR5_START, "deg = [0, -90, 500, -90, -90, 0]", ["start", "outside the joint limits"]),
        (UR5_GOAL, f"{UR5_GOAL}\nradius = 0", ["goal.radius", "positive"]),
        (UR5_GOAL, f"{UR5_GOAL}\nspeed = 1", ["goal.speed", "valid keys of [goal]"]),
        (UR5_GOAL, f"{UR5_GOAL}\nxyz = [0.3, 0.3, 0.3]", ["goal.xyz", "not both"]),
        (UR5_GOAL, "radius = 0.2", ["goal", "joint angles", "Cartesian pose"]),
        ('[robot]\nname = "ur5"', '[robot]\nname = "ur55"', ["robot.name", "ur5"]),
        ('[robot]\nname = "ur5"', "[robot]", ["robot", "robot.name", "robot.urdf"]),
        ('name = "ur5"', 'name = "ur5"\ncolour = 1', ["robot.colour", "urdf"]),
        ('name = "ur5"', 'name = "ur5"\nsrdf = "x.srdf"', ["robot.srdf", "URDF robot"]),
        ('name = "ur5"', 'name = "ur5"\ntcp_frame = "nowhere"', ["robot", "nowhere"]),
        ('name = "ur5"', 'name = "ur5"\nlimits_profile = "fast"', ["robot", "fast"]),
        ('name = "ur5"', 'urdf = "missing.urdf"', ["robot.urdf", "does not exist"]),
        ('name = "ur5"', 'urdf = "m.urdf"\nlimits_profile = "x"', ["robot.limits_profile"]),
        ('name = "ur5"', 'name = "ur5"\n[robot.locked_joints]\nelbow_joint = "a"', ["elbow_joint"]),
    ],
)
def test_bad_keys_are_named_with_the_file(
    tmp_path: Path, old: str, new: str, words: list[str]
) -> None:
    (tmp_path / "m.urdf").write_text("<robot/>")
    assert old in BASE
    bad(tmp_path, BASE.replace(old, new, 1), *words)


def test_missing_sections_are_named(tmp_path: Path) -> None:
    bad(tmp_path, 'name = "t"', "robot", "missing")
    bad(tmp_path, '[robot]\nname = "ur5"\n', "start", "missing")
    bad(tmp_path, f'[robot]\nname = "ur5"\n[start]\n{UR5_START}\n', "goal", "missing")
    bad(tmp_path, "robot = 3", "robot", "must be a table")
    bad(tmp_path, "name = [", "not valid TOML")


def test_robot_from_urdf_files_relative_to_the_task_file(tmp_path: Path) -> None:
    melfa_dir = Path(Robot.load("melfa_rv4frl").source["urdf"]).parent
    shutil.copytree(melfa_dir, tmp_path / "arm")
    (tmp_path / "tasks").mkdir()
    text = """
[robot]
urdf = "../arm/rv4frl.urdf"
srdf = "../arm/rv4frl.srdf"
limits = "../arm/limits.toml"
package_dirs = ["../arm"]
name = "my_melfa"
tcp_frame = "tcp"
cylinders_as_capsules = true
[start]
deg = [0.0, 8.0, 131.0, 0.0, 41.0, 180.0]
[goal]
deg = [-52.0, 59.0, 106.0, -141.0, 78.0, 170.0]
"""
    t = load_task(write(tmp_path / "tasks", text))
    melfa = Robot.load("melfa_rv4frl")
    assert t.robot.name == "my_melfa" and t.robot.tcp_frame == "tcp"
    for attr in ("lower", "upper", "velocity", "acceleration", "jerk"):
        np.testing.assert_array_equal(getattr(t.robot.limits, attr), getattr(melfa.limits, attr))
    assert t.robot.disabled_pairs == melfa.disabled_pairs
    bad(tmp_path / "tasks", text.replace("true", '"yes"'), "robot.cylinders_as_capsules")
    bad(tmp_path / "tasks", text.replace('["../arm"]', '"../arm"'), "robot.package_dirs", "list")


def test_registered_robot_with_another_tcp_frame(tmp_path: Path) -> None:
    text = BASE.replace('name = "ur5"', 'name = "ur5"\ntcp_frame = "wrist_3_link"')
    t = load_task(write(tmp_path, text))
    assert t.robot.tcp_frame == "wrist_3_link"
    assert Robot.load("ur5").tcp_frame == "tool0"  # the shared robot is not changed


# ------------------------------------------------------------------------------- scenes


SCENE = """
name = "shelf"
[[obstacle]]
name = "board"
type = "box"
size = [0.3, 0.3, 0.02]
position = [0.5, 0.0, 0.0]
"""


def test_scene_files_placed_by_a_pose_and_inline_obstacles(tmp_path: Path) -> None:
    (tmp_path / "scenes").mkdir()
    write(tmp_path / "scenes", SCENE, "shelf.toml")
    text = (
        BASE
        + """
[[scene]]
file = "scenes/shelf.toml"
xyz = [0.0, 0.0, 0.6]
rpy_deg = [0.0, 0.0, 90.0]

[[obstacle]]
name = "post"
type = "cylinder"
radius = 0.02
length = 0.2
position = [-0.5, -0.5, 0.1]
"""
    )
    tf = load_task_file(write(tmp_path, text))
    scene = tf.task.scene
    assert scene.names == ("board", "post") and scene.name == "t"
    board = scene["board"].pose
    np.testing.assert_allclose(board.position, [0.0, 0.5, 0.6], atol=1e-12)
    np.testing.assert_allclose(board.rpy(), [0.0, 0.0, np.pi / 2], atol=1e-12)
    # the same placement as a quaternion and in radians
    for rot in (
        "quat_xyzw = [0.0, 0.0, 0.7071067811865476, 0.7071067811865476]",
        f"rpy = [0.0, 0.0, {np.pi / 2!r}]",
    ):
        t2 = load_task(write(tmp_path, text.replace("rpy_deg = [0.0, 0.0, 90.0]", rot)))
        assert t2.scene["board"].pose == board
    # one scene file alone keeps its name
    only = load_task(write(tmp_path, BASE + '[[scene]]\nfile = "scenes/shelf.toml"\n'))
    assert only.scene.name == "shelf" and only.scene == Scene.from_file(
        tmp_path / "scenes/shelf.toml"
    )
    assert only.scene["board"].pose == Pose.from_xyz_rpy([0.5, 0.0, 0.0])


@pytest.mark.parametrize(
    ("entry", "words"),
    [
        ('file = "nope.toml"', ["scene[0].file", "does not exist"]),
        ("xyz = [0, 0, 0]", ["scene[0]", "needs file"]),
        ('file = "s.toml"\nrpy = [0, 0, 0]\nrpy_deg = [0, 0, 0]', ["scene[0]", "one rotation"]),
        ('file = "s.toml"\nxyz = [0, 0]', ["scene[0].xyz", "3 numbers"]),
        ('file = "s.toml"\nquat_xyzw = [0, 0, 0, 0]', ["scene[0].quat_xyzw", "non-zero"]),
        ('file = "s.toml"\nscale = 2', ["scene[0].scale", "valid keys of [scene[0]]"]),
        ('file = "bad.toml"', ["scene[0].file", "unknown keys"]),
    ],
)
def test_bad_scene_entries(tmp_path: Path, entry: str, words: list[str]) -> None:
    write(tmp_path, SCENE, "s.toml")
    write(tmp_path, 'name = "b"\ncolour = 1\n', "bad.toml")
    bad(tmp_path, BASE + "[[scene]]\n" + entry + "\n", *words)


def test_bad_inline_obstacles(tmp_path: Path) -> None:
    write(tmp_path, SCENE, "s.toml")
    box = (
        '[[obstacle]]\nname = "board"\ntype = "box"\nsize = [0.1, 0.1, 0.1]\nposition = [2, 2, 2]\n'
    )
    bad(tmp_path, BASE + '[[scene]]\nfile = "s.toml"\n' + box, "obstacle", "board")
    bad(tmp_path, BASE + box.replace('"box"', '"cone"'), "obstacle", "cone")
    on_base = box.replace("[2, 2, 2]", "[0.0, 0.0, 0.0]").replace("0.1, 0.1, 0.1", "0.3, 0.3, 0.3")
    bad(tmp_path, BASE + on_base, "scene", "base_link_0", "'board'")
    at_tcp = box.replace("[2, 2, 2]", "[0.4869, 0.10915, 0.431859]")  # the start's tcp position
    bad(tmp_path, BASE + at_tcp, "start", "in collision", "board")


# -------------------------------------------------------------------- Cartesian goals

CART = f"""
[robot]
name = "ur5"
[[obstacle]]
name = "crate"
type = "box"
size = [0.2, 0.2, 0.3]
position = [0.45, -0.3, 0.15]
[start]
{UR5_START}
[goal]
xyz = [0.35, 0.35, 0.25]
rpy_deg = [180.0, 0.0, 0.0]
"""


def test_cartesian_goal_is_solved_collision_free_and_deterministic(tmp_path: Path) -> None:
    t = load_task(write(tmp_path, CART))
    pose = t.robot.frame_pose(t.goal)
    np.testing.assert_allclose(pose.translation, [0.35, 0.35, 0.25], atol=1e-3)
    np.testing.assert_allclose(pose.rotation, np.diag([1.0, -1.0, -1.0]), atol=1e-2)
    assert t.checker.is_valid(t.goal)
    np.testing.assert_array_equal(load_task(write(tmp_path, CART, "again.toml")).goal, t.goal)
    # another frame, position only, seeded and with restarts
    text = CART.replace(
        "rpy_deg = [180.0, 0.0, 0.0]",
        'frame = "wrist_3_link"\n[goal.ik]\n'
        "seed_deg = [30, -90, 90, -90, -90, 0]\nrestarts = 3\nrng_seed = 7",
    )
    t2 = load_task(write(tmp_path, text))
    np.testing.assert_allclose(
        t2.robot.frame_position(t2.goal, "wrist_3_link"), [0.35, 0.35, 0.25], atol=1e-3
    )


@pytest.mark.parametrize(
    ("old", "new", "words"),
    [
        ("xyz = [0.35, 0.35, 0.25]", "xyz = [3.0, 0.0, 0.0]", ["goal", "unreachable"]),
        ("xyz = [0.35, 0.35, 0.25]", "xyz = [0.45, -0.3, 0.15]", ["goal", "no collision-free"]),
        ("[goal]", '[goal]\nframe = "hand"', ["goal.frame", "'hand'", "tool0"]),
        ("0.0]\n", "0.0]\n[goal.ik]\nrestarts = -1\n", ["goal.ik.restarts", ">= 0"]),
        ("0.0]\n", "0.0]\n[goal.ik]\ntries = 1\n", ["goal.ik.tries", "restarts"]),
        ("0.0]\n", "0.0]\n[goal.ik]\nseed_deg = [0, 0]\n", ["goal.ik.seed_deg", "6 numbers"]),
    ],
)
def test_bad_cartesian_goals(tmp_path: Path, old: str, new: str, words: list[str]) -> None:
    assert old in CART
    bad(tmp_path, CART.replace(old, new, 1), *words)


def test_goal_region_draws_goals_for_goal_conditioned_training(tmp_path: Path) -> None:
    text = CART + "[goal.region]\nwidth_mm = 60\nheight_mm = 40\ncount = 3\nseed = 1\n"
    tf = load_task_file(write(tmp_path, text))
    assert tf.goal_region is not None and tf.goal_region.width_mm == 60.0
    goals = tf.goal_set()
    assert len(goals) == 3 and goals.success_rate > 0
    np.testing.assert_array_equal(goals.targets, load_task_file(tf.source).goal_set().targets)
    bad(tmp_path, CART + "[goal.region]\nwidth_mm = -1\n", "goal.region.width_mm", ">= 0")
    bad(tmp_path, CART + "[goal.region]\ndepth_mm = 1\n", "goal.region.depth_mm", "width_mm")
    bad(tmp_path, CART + "[goal.region]\ncount = 1.5\n", "goal.region.count", "integer")
    with pytest.raises(TaskError, match="no goal region"):
        load_task_file(write(tmp_path, CART)).goal_set()


# ------------------------------------------------------------------- episode, overrides


def test_episode_keys(tmp_path: Path) -> None:
    tf = load_task_file(write(tmp_path, BASE + "[episode]\nsteps = 800\nfactor = 3\n"))
    assert tf.episode == EpisodeSettings(800, 3.0)
    assert tf.episode.env_settings() == {"max_steps": 800, "episode_factor": 3.0}
    bad(tmp_path, BASE + "[episode]\nsteps = 0\n", "episode.steps", ">= 1")
    bad(tmp_path, BASE + '[episode]\nsteps = "long"\n', "episode.steps", '"auto"')
    bad(tmp_path, BASE + "[episode]\nfactor = 0.5\n", "episode.factor", ">= 1")
    bad(tmp_path, BASE + "[episode]\nlength = 3\n", "episode.length", "steps, factor")
    with pytest.raises(ConfigError, match="factor must be >= 1"):
        EpisodeSettings("auto", 0.5)


def test_episode_length_is_the_envs_one_rule() -> None:
    """``"auto"`` is the env's length from the reference (factor 2, at least 300), one code."""
    import reftraj.env.episode_length as el
    from reftraj.env import EnvConfig
    from reftraj.learners import episode_steps_for as learners_rule
    from reftraj.learners.train import TrainConfig, make_env_for_task

    assert episode_steps_for is learners_rule is el.episode_steps_for
    assert EpisodeSettings().factor == el.DEFAULT_EPISODE_FACTOR == EnvConfig().episode_factor
    task = make_task("bookshelf-1")
    line = JointPath(np.stack([task.start, task.goal]))
    one = math.ceil(el.reference_time(task, line) / 0.0035)  # the Ruckig time [steps]
    assert episode_steps_for(task, line, "acceleration", factor=1.0, minimum=1) == one

    def env_steps(episode: EpisodeSettings) -> tuple[int, list[warnings.WarningMessage]]:
        cfg = TrainConfig(env=EnvConfig(**episode.env_settings()))
        with warnings.catch_warnings(record=True) as seen:
            warnings.simplefilter("always")
            env = make_env_for_task(task, line, cfg)
        return env.max_steps, seen

    # the paper's task: a short reference, so "auto" is the paper's 300 steps
    assert env_steps(EpisodeSettings()) == (300, [])
    ten = episode_steps_for(task, line, "acceleration", factor=10.0)
    assert (
        ten > 300
        and abs(ten - 10 * one) <= 10
        and env_steps(EpisodeSettings("auto", 10.0))
        == (
            ten,
            [],
        )
    )
    n, seen = env_steps(EpisodeSettings(one // 2))  # a set length that cannot fit: one warning
    assert n == one // 2 and [w.category for w in seen] == [el.EpisodeLengthWarning]
    assert env_steps(EpisodeSettings(one + 1)) == (one + 1, [])


def test_training_overrides_reach_every_settings_section(tmp_path: Path) -> None:
    from reftraj.learners.train import TrainConfig

    text = (
        BASE
        + """
[training.env]
p_reset = 0.5
arrival_speed = 0.25
residual = 0.5
residual_speed = 0.9
[training.reward]
w6 = -0.2
[training.curriculum]
radius_goals = 50
[training.td3]
batch_size = 64
hidden = [32, 16]
[training.train]
eval_every = 500
update_reference = false
"""
    )
    tf = load_task_file(write(tmp_path, text))
    cfg = tf.train_config(TrainConfig())
    assert cfg.env.p_reset == 0.5 and cfg.env.arrival_speed == 0.25
    assert cfg.env.residual == 0.5 and cfg.env.residual_speed == 0.9
    assert cfg.env.reward.w6 == -0.2 and cfg.env.curriculum.radius_goals == 50
    assert cfg.learner_options == {"batch_size": 64, "hidden": (32, 16)}
    assert cfg.eval_every == 500 and cfg.update_reference is False
    assert set(OVERRIDE_SECTIONS) == {"env", "reward", "curriculum", "td3", "train"}


@pytest.mark.parametrize(
    ("table", "words"),
    [
        ("[training.optimizer]\nlr = 1", ["training.optimizer", "env, reward, curriculum"]),
        ("[training.env]\np_rest = 1", ["training.env.p_rest", "p_reset"]),
        ("[training.env]\nmax_steps = 9", ["training.env.max_steps", "[episode] steps"]),
        ("[training.env]\nplant = 'jerk'", ["training.env.plant", "top-level plant"]),
        ("[training.env]\np_reset = 'x'", ["training.env.p_reset", "a number"]),
        ("[training.env]\np_reset = 2.0", ["training.env.p_reset", "[0, 1]"]),
        ("[training.env]\nresidual = -1", ["training.env.residual", ">= 0"]),
        ("[training.env]\nresidual_speed = 0", ["training.env.residual_speed", "(0, 1]"]),
        ("[training.reward]\nw2 = -1", ["training.reward.w2", ">= 0"]),
        ("[training.curriculum]\nenabled = 1", ["training.curriculum.enabled", "true or false"]),
        ("[training.td3]\nbatch_size = 0", ["training.td3.batch_size", ">= 1"]),
        ("[training.td3]\nhidden = [1.5]", ["training.td3.hidden", "integers"]),
        ("[training.train]\neval_every = -1", ["training.train.eval_every", ">= 0"]),
        ("[training.train]\nenv = 1", ["training.train.env", "total_steps"]),
        ("[training]\nenv = 1", ["training.env", "table"]),
    ],
)
def test_bad_overrides_are_config_errors_naming_the_key(
    tmp_path: Path, table: str, words: list[str]
) -> None:
    bad(tmp_path, BASE + table + "\n", *words, error=ConfigError)


def test_apply_overrides_from_python_names_the_source() -> None:
    from reftraj.learners.train import TrainConfig

    cfg = apply_overrides(TrainConfig(), {"reward": {"w9": -0.01}, "train": {"seed": 3}})
    assert cfg.env.reward.w9 == -0.01 and cfg.seed == 3
    with pytest.raises(ConfigError, match=r"^mine: unknown training section 'training.x'"):
        apply_overrides(TrainConfig(), {"x": {}}, source="mine")


# ------------------------------------------------------------------ template, resolving


def test_template_loads_and_names_every_section(tmp_path: Path) -> None:
    p = write_template(tmp_path / "task.toml")
    assert p.read_text() == TEMPLATE
    tf = load_task_file(p)
    assert tf.task.robot.name == "ur5" and tf.episode.steps == "auto"
    assert tf.task.scene.names == ("table", "crate")
    for key in (
        "[robot.tool]",
        "[robot.joint_limits.",
        "[robot.locked_joints]",
        "[[scene]]",
        "[scene.frames.",
        "[goal.ik]",
        "[goal.region]",
        "[training.env]",
        "[training.reward]",
        "[training.curriculum]",
        "[training.td3]",
        "[training.train]",
        "allowed_collisions",
        "quat_xyzw",
        "rad = [...]",
    ):
        assert key in TEMPLATE, key
    # the mounting table touches the base: the template's allowed pair is what lets it load
    plain = TEMPLATE.replace('allowed_collisions = [["base_link", "table"]]', "")
    bad(tmp_path, plain, "scene", "table")
    with pytest.raises(ConfigError, match="already exists"):
        write_template(p)
    write_template(p, overwrite=True)


def test_resolve_task_takes_names_paths_tasks_and_task_files(tmp_path: Path) -> None:
    p = write(tmp_path, BASE)
    assert resolve_task(str(p)).task.name == "t" and resolve_task(p).source == p
    tf = resolve_task("bookshelf-2")
    assert tf.source == TASK_DATA / "bookshelf-2.toml"
    assert resolve_task(tf) is tf
    bare = resolve_task(tf.task)
    assert bare.task is tf.task and bare.episode.steps == 300 and bare.text == ""
    with pytest.raises(KeyError, match="bookshelf-1"):
        resolve_task("bookshelf-9")
    with pytest.raises(TaskError, match="does not exist"):
        resolve_task(str(tmp_path / "missing.toml"))


# ------------------------------------------------------- tools, limits, locks, allowed pairs


def test_robot_tool_joint_limits_and_locked_joints(tmp_path: Path) -> None:
    text = """
[robot]
name = "ur5"
[robot.tool]
name = "gripper"
shape = "cylinder"
length = 0.12
radius = 0.03
[robot.joint_limits.shoulder_pan_joint]
lower = -2.0
upper = 2.0
velocity = 1.0
acceleration = 4.0
[robot.locked_joints]
wrist_3_joint = 0.5
[start]
deg = [0.0, -90.0, 90.0, -90.0, -90.0]
[goal]
deg = [60.0, -100.0, 100.0, -90.0, -90.0]
"""
    t = load_task(write(tmp_path, text))
    r = t.robot
    assert r.nq == 5 and "wrist_3_joint" not in r.joint_names
    assert r.tcp_frame == "gripper_tcp"
    i = r.joint_names.index("shoulder_pan_joint")
    assert (r.limits.lower[i], r.limits.upper[i]) == (-2.0, 2.0)
    assert (r.limits.velocity[i], r.limits.acceleration[i]) == (1.0, 4.0)
    tool_tip = r.frame_position(t.start)
    bare = Robot.load("ur5")
    flange = bare.frame_position(np.radians([0.0, -90.0, 90.0, -90.0, -90.0, 28.64788975654116]))
    assert abs(np.linalg.norm(tool_tip - flange) - 0.12) < 1e-6
    wrong = {
        "length = 0.12": ("length = -1", "robot.tool", "length"),
        'shape = "cylinder"': ('shape = "cone"', "robot.tool", "cone"),
        "radius = 0.03": ("radius = 0.03\nmass = 1", "robot.tool.mass", "valid keys"),
        "lower = -2.0": ("lower = -20.0", "robot.joint_limits", "shoulder_pan_joint"),
        "velocity = 1.0": ("speed = 1.0", "robot.joint_limits", "speed"),
        "wrist_3_joint = 0.5": ("wrist_4_joint = 0.5", "robot.locked_joints", "wrist_4_joint"),
    }
    for old, (new, *words) in wrong.items():
        assert old in text
        bad(tmp_path, text.replace(old, new), *words)


#: The UR5 on its mounting table (an allowed pair), a crate and a Cartesian goal.
TABLE = (Path(__file__).parent / "data" / "ur5_crate_task.toml").read_text()


def test_allowed_pairs_let_a_mounting_table_touch_the_base(tmp_path: Path) -> None:
    t = load_task(write(tmp_path, TABLE))
    assert ("base_link", "table") in t.allowed_collisions
    assert t.checker.is_valid(t.start)
    bad(tmp_path, TABLE.replace('[["base_link", "table"]]', "[]"), "scene", "table")
    bad(tmp_path, TABLE.replace('"table"]]', '"desk"]]'), "allowed_collisions", "desk", "table")
    bad(
        tmp_path,
        TABLE.replace('[["base_link", "table"]]', '["base_link"]'),
        "allowed_collisions[0]",
        "pair",
    )
    bad(
        tmp_path,
        TABLE.replace('[["base_link", "table"]]', '"base_link"'),
        "allowed_collisions",
        "list",
    )


MOVEIT = """
name: shelf
world:
  collision_objects:
    - id: board
      header: {frame_id: world}
      primitives:
        - {type: box, dimensions: [0.3, 0.3, 0.02]}
      primitive_poses:
        - {position: [0.5, 0.0, 0.0], orientation: [0.0, 0.0, 0.0, 1.0]}
    - id: bottle
      header: {frame_id: shelf_frame}
      primitives:
        - {type: cylinder, dimensions: [0.2, 0.03]}
      primitive_poses:
        - position: {x: 0.0, y: 0.0, z: 0.1}
          orientation: {x: 0.0, y: 0.0, z: 0.0, w: 1.0}
"""


def test_moveit_yaml_scene_with_frames_placed_by_a_rotation(tmp_path: Path) -> None:
    write(tmp_path, MOVEIT, "shelf.yaml")
    entry = """
[[scene]]
file = "shelf.yaml"
xyz = [0.0, 0.0, 0.6]
rpy_deg = [0.0, 0.0, 90.0]
[scene.frames.shelf_frame]
xyz = [0.5, 0.1, 0.01]
"""
    t = load_task(write(tmp_path, BASE + entry))
    assert t.scene.names == ("board", "bottle")
    np.testing.assert_allclose(t.scene["board"].pose.position, [0.0, 0.5, 0.6], atol=1e-12)
    # bottle: (0.5, 0.1, 0.11) in the scene frame, turned 90 deg about z, raised 0.6 m
    np.testing.assert_allclose(t.scene["bottle"].pose.position, [-0.1, 0.5, 0.71], atol=1e-12)
    msg = bad(tmp_path, BASE + entry.split("[scene.frames")[0], "scene[0].file", "shelf_frame")
    assert "world" in msg  # the known frames are listed
    bad(
        tmp_path,
        BASE + entry.replace("xyz = [0.5", "pos = [0.5"),
        "scene[0].frames.shelf_frame.pos",
    )


def _write_props_package(tmp_path: Path) -> None:
    """A ROS-style package ``ws/props`` with a small tetrahedron mesh ``meshes/cube.stl``."""
    mesh = tmp_path / "ws" / "props" / "meshes"
    mesh.mkdir(parents=True)
    (mesh / "cube.stl").write_text(
        "solid c\n"
        + "".join(
            f"facet normal 0 0 1\nouter loop\nvertex {a}\nvertex {b}\nvertex {c}\nendloop\n"
            "endfacet\n"
            for a, b, c in [
                ("0 0 0", "0.1 0 0", "0 0.1 0"),
                ("0 0 0", "0 0.1 0", "0 0 0.1"),
                ("0 0 0", "0 0 0.1", "0.1 0 0"),
                ("0.1 0 0", "0 0 0.1", "0 0.1 0"),
            ]
        )
        + "endsolid c\n"
    )


def test_scene_package_dirs_resolve_package_meshes(tmp_path: Path) -> None:
    _write_props_package(tmp_path)
    (tmp_path / "scenes").mkdir()
    write(
        tmp_path / "scenes",
        """
[[obstacle]]
name = "prop"
type = "mesh"
path = "package://props/meshes/cube.stl"
position = [2.0, 0.0, 0.0]
""",
        "props.toml",
    )
    text = BASE + '[[scene]]\nfile = "scenes/props.toml"\npackage_dirs = ["ws"]\n'
    t = load_task(write(tmp_path, text))
    assert t.scene.names == ("prop",)
    bad(tmp_path, BASE + '[[scene]]\nfile = "scenes/props.toml"\n', "scene[0].file", "package_dirs")
    bad(
        tmp_path,
        text.replace('["ws"]', '["nowhere"]'),
        "scene[0].package_dirs[0]",
        "does not exist",
    )


def test_inline_obstacles_resolve_package_meshes_in_package_dirs(tmp_path: Path) -> None:
    _write_props_package(tmp_path)
    inline = (
        '[[obstacle]]\nname = "prop"\ntype = "mesh"\n'
        'path = "package://props/meshes/cube.stl"\nposition = [2.0, 0.0, 0.0]\n'
    )
    t = load_task(write(tmp_path, 'package_dirs = ["ws"]\n' + BASE + inline))
    assert t.scene.names == ("prop",)
    assert t.scene["prop"].shape.path == str((tmp_path / "ws/props/meshes/cube.stl").resolve())
    bad(tmp_path, BASE + inline, "obstacle", "props", "package_dirs")
    bad(tmp_path, 'package_dirs = ["nowhere"]\n' + BASE, "package_dirs[0]", "does not exist")


def test_goal_region_makes_the_run_goal_conditioned(tmp_path: Path) -> None:
    from dataclasses import replace

    from reftraj.learners.train import TrainConfig
    from reftraj.run import training_env

    text = CART + "[goal.region]\nwidth_mm = 60\nheight_mm = 40\ncount = 2\n"
    tf = load_task_file(write(tmp_path, text))
    line = JointPath(np.stack([tf.task.start, tf.task.goal]))
    cfg = TrainConfig()
    assert len(training_env(tf, line, cfg, 0).goals) == 1  # not asked: the task's goal alone
    cfg = replace(cfg, env=replace(cfg.env, goal_conditioned=True))
    env = training_env(tf, line, cfg, 0)
    assert env.config.goal_conditioned and len(env.goals) == 1 + len(tf.goal_set().goals) > 1
    np.testing.assert_array_equal(env.goals[0], tf.task.goal)


def test_run_settings_file_then_overrides_then_explicit_arguments(tmp_path: Path) -> None:
    from reftraj.run import DEFAULT_BUDGET, run_settings

    text = (
        'plant = "jerk"\n'
        + BASE
        + (
            "[training.train]\ntotal_steps = 1234\nseed = 7\nmax_wall_time = 60.0\n"
            "[training.reward]\nw6 = -0.2\n"
        )
    )
    tf = load_task_file(write(tmp_path, text))
    none = dict(
        budget=None,
        seed=None,
        plant=None,
        max_wall_time=None,
        checkpoint_every=None,
        checkpoint_seconds=None,
        progress=False,
        overrides=None,
    )
    cfg = run_settings(tf, **none)
    assert (cfg.total_steps, cfg.seed, cfg.max_wall_time) == (1234, 7, 60.0)
    assert cfg.env.plant == "jerk" and cfg.env.reward.w6 == -0.2
    given = {**none, "overrides": {"reward": {"w6": -0.3}, "train": {"seed": 8}}}
    cfg = run_settings(tf, **given)
    assert cfg.env.reward.w6 == -0.3 and cfg.seed == 8
    explicit = {**given, "budget": 99, "seed": 3, "plant": "velocity", "max_wall_time": 5.0}
    cfg = run_settings(tf, **explicit)
    assert (cfg.total_steps, cfg.seed, cfg.env.plant, cfg.max_wall_time) == (99, 3, "velocity", 5.0)
    bare = run_settings(resolve_task("bookshelf-1"), **none)
    assert (bare.total_steps, bare.seed, bare.env.plant) == (DEFAULT_BUDGET, 0, "acceleration")


def test_the_template_names_every_key() -> None:
    import re

    from reftraj.robot import Tool
    from reftraj.tasks.taskfile import TOP_KEYS
    from reftraj.tasks.taskfile_episode import EPISODE_KEYS
    from reftraj.tasks.taskfile_goal import GOAL_KEYS, IK_KEYS, REGION_KEYS
    from reftraj.tasks.taskfile_robot import ROBOT_KEYS
    from reftraj.tasks.taskfile_scene import SCENE_KEYS

    keys = {
        *TOP_KEYS,
        *ROBOT_KEYS,
        *SCENE_KEYS,
        *GOAL_KEYS,
        *IK_KEYS,
        *REGION_KEYS,
        *EPISODE_KEYS,
        *(f.name for f in Tool.__dataclass_fields__.values()),
    }
    missing = sorted(k for k in keys if not re.search(rf"\b{k}\b", TEMPLATE))
    assert not missing, missing


def test_command_line_override_items_parse_as_toml_values() -> None:
    from reftraj.learners.train import TrainConfig
    from reftraj.tasks.taskfile_overrides import parse_override_items

    got = parse_override_items(
        ["td3.gamma=0.98", "env.action_repeat=4", "curriculum.kind=reference", 'x.y = "a b"']
    )
    assert got == {
        "td3": {"gamma": 0.98},
        "env": {"action_repeat": 4},
        "curriculum": {"kind": "reference"},
        "x": {"y": "a b"},
    }
    cfg = apply_overrides(TrainConfig(), parse_override_items(["td3.gamma=0.98"]))
    assert cfg.learner_options["gamma"] == 0.98
    for bad in ("gamma=0.9", "td3.=1", ".gamma=1", "td3.gamma"):
        with pytest.raises(ConfigError, match=r"SECTION\.FIELD=VALUE"):
            parse_override_items([bad])
