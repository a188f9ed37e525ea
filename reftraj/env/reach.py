"""ReachEnv: the paper's reaching environment as a Gymnasium environment.

State: joint angles and velocities (R^12 for six joints), normalised by the limits to [-1, 1],
plus, on the jerk-limited plant (whose state includes it), the joint accelerations over their
limits, plus the goal (normalised like the angles) when goal-conditioned. Action: [-1, 1]^nq,
scaled to the joint velocity limits: the velocity command of one dt = 3.5 ms step of the
:class:`~reftraj.sim.KinematicSim`, whose plant (``EnvConfig.plant``) decides how it is executed:
``"acceleration"`` (the default: the velocity follows the command within the acceleration
limits), ``"velocity"`` (the paper's: applied exactly), ``"jerk"``.
The scaling of observations and actions is :class:`~reftraj.env.codec.ObservationCodec`'s
(shared with :class:`~reftraj.learners.Policy` and :class:`~reftraj.env.GoalDictWrapper`).
An episode ends (terminated) when ||q - goal|| <= the goal radius, or is truncated after
``EnvConfig.max_steps`` (300) steps (None: from the reference's Ruckig time,
:mod:`reftraj.env.episode_length`; :attr:`ReachEnv.max_steps` is the length in force). With
``EnvConfig.action_repeat`` = k each action is held for k plant steps, each measured and
rewarded (:mod:`reftraj.env.stepping`). With ``EnvConfig.residual`` = s > 0 the action is a
correction, s times it added to a follower of the reference (:mod:`reftraj.env.residual`).
The ids registered with Gymnasium also set ``spec.max_episode_steps`` (300), so
``gymnasium.make`` wraps the env in a ``TimeLimit``.
Collisions do not end an episode: they are penalised (by the collision weight in force) and
recorded.

The env is episode-stateless: nothing carries over from one episode to the next but the random
generator of Gymnasium's ``reset(seed=...)``. Whatever changes across episodes while training -
the curriculum's goal radius and weights, the reference a self-imitation update replaced, where
an episode starts - is decided by the training loop and passed in through
``reset(options=...)`` (:data:`RESET_OPTIONS`); without options an episode has the task's final
settings (the curriculum's final radius and penalties, the reference given at construction).

Resets start from the task's start at rest, or, with probability ``p_reset`` (0.3), from a
point of the reference path drawn uniformly (among its subdivision points outside the goal
region).

Goal conditioning: give ``goals`` = [(goal, reference), ...]; each reset draws one uniformly
(or ``options={"goal_index": k}``) and the observation carries it.

Rendering (Gymnasium's ``render_mode``, needs the ``viz`` extra for ``"human"`` only):
``"rgb_array"``: :meth:`ReachEnv.render` returns an offscreen image of the arm in its scene,
(360, 480, 3) uint8, the episode's goal marked by a green ball at its tool centre point, drawn by
:class:`reftraj.viz.Renderer` (numpy only: headless servers and CI too); ``"human"``: every
reset and step shows that image in a matplotlib window (where a display exists).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import ArrayLike, NDArray

from reftraj._validate import real_vector
from reftraj.control.pursuit import PathPursuit
from reftraj.env.codec import ObservationCodec
from reftraj.env.curriculum import Curriculum
from reftraj.env.env_config import EnvConfig
from reftraj.env.references import check_goal_index, episode_steps, make_progress, reference_point
from reftraj.env.rendering import RENDER_MODES, RENDER_SIZE, EnvView, _check_render_mode
from reftraj.env.reset_options import RESET_OPTIONS, check_reset_options
from reftraj.env.residual import ResidualSpec, as_trained, combine
from reftraj.env.reward import PathProgress
from reftraj.env.stepping import run_action
from reftraj.errors import CommandError, ConfigError
from reftraj.planning.path import Path
from reftraj.sim import DEFAULT_DT, KinematicSim
from reftraj.tasks.task import Task

__all__ = ["RENDER_SIZE", "RESET_OPTIONS", "EnvConfig", "ReachEnv"]

FloatArray = NDArray[np.float64]

_ACTION_DTYPES = (np.dtype(np.float32), np.dtype(np.float64))

_NOT_STARTED = "no episode has started"


def _not_finite(a: ArrayLike, action: Any) -> CommandError:
    """The error of a step whose action ``a`` (as given: ``action``) is not finite."""
    return CommandError(
        f"action must be finite, got {np.asarray(a).tolist()}", input="action", value=action
    )


class ReachEnv(gym.Env[NDArray[np.float32], NDArray[np.float32]]):
    """Reach a goal configuration of a :class:`Task` quickly, smoothly and without collision.

    Args:
        task: robot, scene, start and goal.
        reference: reference path from start to goal (e.g. RRT + shortcut); required unless
            ``goals`` is given.
        config: settings.
        goals: for goal-conditioned training, (goal [rad] (nq,), reference Path) pairs.
        render_mode: None (default: no images), ``"rgb_array"`` (:meth:`render` returns an
            (H, W, 3) uint8 image, :data:`RENDER_SIZE`) or ``"human"`` (shown in a window at
            every reset and step; needs a display and matplotlib).

    Raises:
        ConfigError: among others, an unknown ``render_mode``, or ``"human"`` without a display.
    """

    #: ``render_fps``: the control rate, 1 / dt of the default dt (each instance: its own dt)
    metadata = {  # noqa: RUF012 - gymnasium's class attribute
        "render_modes": list(RENDER_MODES),
        "render_fps": 1.0 / DEFAULT_DT,
    }

    def __init__(
        self,
        task: Task,
        reference: Path | None = None,
        config: EnvConfig | None = None,
        goals: Sequence[tuple[ArrayLike, Path]] | None = None,
        *,
        render_mode: str | None = None,
    ) -> None:
        super().__init__()
        self.task = task
        self.config = cfg = config or EnvConfig()
        self.render_mode = _check_render_mode(render_mode)
        self.metadata = {**self.metadata, "render_fps": 1.0 / cfg.dt}
        robot = task.robot
        self.robot = robot
        n = robot.nq
        self._n = n
        lim = robot.limits
        self._vmax = lim.velocity.copy()
        self.sim = KinematicSim(robot, task.checker, dt=cfg.dt, plant=cfg.plant)
        #: the observation carries the accelerations (the jerk plant's state)
        self.observes_acceleration = cfg.plant == "jerk"
        #: the scaling of observations and actions
        self.codec = ObservationCodec(
            lim, acceleration=self.observes_acceleration, goal_conditioned=cfg.goal_conditioned
        )
        if goals is None:
            if reference is None:
                raise ConfigError("ReachEnv needs a reference path (or goals)", input="reference")
            goals = [(task.goal, reference)]
        elif reference is not None:
            raise ConfigError("give either reference or goals, not both", input="goals")
        if len(goals) == 0:
            raise ConfigError("goals is empty", input="goals")
        self.goals: list[FloatArray] = []
        self._progress: list[PathProgress] = []  # the references given at construction
        max_step = float(np.linalg.norm(self._vmax)) * cfg.dt
        self._max_step = max_step
        for k, (goal, ref) in enumerate(goals):
            g = real_vector(goal, n, f"goals[{k}] goal", ConfigError)
            self.goals.append(g)
            self._progress.append(make_progress(self, ref, g, f"goals[{k}] reference"))
        self._view = EnvView(task, self.goals, cfg.dt)  # the renderer and window, when needed
        # the reference last passed in options per goal, and its PathProgress (a memo: the
        # training loop passes the same Path object episode after episode)
        self._passed: list[tuple[Path, PathProgress] | None] = [None] * len(self.goals)
        obs_dim = self.codec.size
        self.observation_space = gym.spaces.Box(-1.0, 1.0, shape=(obs_dim,), dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(n,), dtype=np.float32)
        self._cmd = np.zeros(n)
        self._shape = (n,)
        self._ended: str | None = _NOT_STARTED  # why step() must wait for reset()
        self._inv_vmax = 1.0 / self._vmax
        self._inv_amax = 1.0 / lim.acceleration
        self._obs = self.codec.empty()  # float64 work buffer; observations are float32 copies
        #: the episode length in force [steps] (``config.max_steps``, or derived from the
        #: references when None: the longest of :func:`episode_steps_for` over the goals)
        self.max_steps = episode_steps(self)
        #: plant steps of ``dt`` each action is held for (``config.action_repeat``)
        self._repeat = cfg.action_repeat
        self._traj = np.zeros((self.max_steps * self._repeat + 1, n))
        self._goal_index = 0
        self._goal, self._prog = self.goals[0], self._progress[0]
        self._nni = 0
        self._steps = self._plant_steps = 0
        self._episode_collision = False
        self._episode_return = 0.0
        self._start_from_reference = False
        self._weights = cfg.reward
        self._arrival = cfg.arrival_speed
        self._uses_reference = cfg.reward.needs_reference
        self._along = cfg.reward.goal_distance == "reference"
        # an episode's goal radius [rad], collision weight w3 and acceleration weight w9
        # without options: the curriculum's final values (the reward's w3 without curriculum)
        self._final = Curriculum(cfg.curriculum).options(cfg.reward, training=False)
        self._radius = self._final["goal_radius"]
        self._w3 = self._final["collision_weight"]
        self._w9 = self._final["acceleration_weight"]
        #: the scale of a residual action (``config.residual``; 0: none) and its base pursuit
        self._residual = float(cfg.residual)
        self._pursuit: PathPursuit | None = None
        if self._residual > 0.0:
            if len(self.goals) > 1:
                raise ConfigError(
                    f"EnvConfig.residual needs a single goal (its follower follows the goal's "
                    f"reference), got {len(self.goals)} goals",
                    input="residual",
                    value=cfg.residual,
                )
            spec = self.residual_spec()
            assert spec is not None
            self._pursuit = spec.pursuit(self._vmax)

    # ------------------------------------------------------------------ references
    def reference(self, goal_index: int = 0) -> Path:
        """The reference path of a goal given at construction.

        It ends exactly at the goal; an episode follows it unless
        ``reset(options={"reference": ...})`` passes another.
        """
        return self._progress[check_goal_index(self, goal_index, "goal_index")].reference

    @property
    def episode_progress(self) -> PathProgress:
        """The reference of the current episode (the last reset's), subdivided for the reward.

        The one passed as ``reset(options={"reference": ...})``, else the goal's reference
        given at construction; its ``points`` are ``config.reward.path_step`` apart.
        """
        return self._prog

    def residual_spec(self) -> ResidualSpec | None:
        """What a residual action is added to (``config.residual`` > 0), else None.

        The follower of the reference given at construction, as :class:`~reftraj.env.residual.
        ResidualController` replays a trained policy on it (:func:`~reftraj.env.residual.
        as_trained`).
        """
        cfg = self.config
        if cfg.residual <= 0.0:
            return None
        return ResidualSpec(
            float(cfg.residual),
            float(cfg.residual_speed),
            float(cfg.residual_lookahead),
            float(cfg.reward.path_step),
            self._progress[0].points,
        )

    def as_trained(self, policy: Any) -> Any:
        """``policy`` as a :class:`~reftraj.control.Controller` that acts as it acted here.

        ``policy`` is a :class:`~reftraj.learners.Policy` of this env's learner; the result adds
        its actions to the residual base (if any) and holds each command for
        ``config.action_repeat`` periods (:func:`~reftraj.env.residual.as_trained`).
        """
        return as_trained(policy, self.config.action_repeat, self.residual_spec())

    def prepare_reference(self, path: Path, goal_index: int = 0) -> Path:
        """``path`` as this env uses it as the reference of goal ``goal_index``.

        Checked and ending exactly at the goal (appended when it ends within the tolerance). Changes
        nothing; pass the result as ``reset(options={"reference": ...})``.

        Raises:
            ConfigError: the path does not start at the task start or end near the goal, or
                goal_index is not an index of :attr:`goals`.
        """
        k = check_goal_index(self, goal_index, "goal_index")
        return make_progress(self, path, self.goals[k], "reference").reference

    # ------------------------------------------------------------------ gymnasium API
    @property
    def goal(self) -> FloatArray:
        """The goal of the current episode [rad], shape (nq,) (option ``episode_goal`` if given)."""
        return self._goal

    @property
    def goal_index(self) -> int:
        """Index of the current episode's goal in :attr:`goals`."""
        return self._goal_index

    @property
    def goal_radius(self) -> float:
        """The goal radius of the current episode [rad]."""
        return self._radius

    @property
    def collision_weight(self) -> float:
        """The collision weight w3 of the current episode."""
        return self._w3

    @property
    def acceleration_weight(self) -> float:
        """The acceleration weight w9 of the current episode."""
        return self._w9

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Start an episode.

        Options (:data:`RESET_OPTIONS`; what the training loop passes is marked *):
            goal_index*: which goal of the goal set (default: drawn uniformly).
            episode_goal*: the episode's goal [rad], (nq,), instead of the goal set's (a point
                of the reference, for the curriculum along the reference); the observation of
                a goal-conditioned env still carries the goal set's.
            start: an explicit start configuration [rad] (no reset to the reference).
            from_reference*: force (True) or forbid (False) a start on the reference (default:
                with probability ``p_reset``).
            reference_point*: u in [0, 1): which point of the reference (among its points
                outside the goal region, from the start on) a start on the reference takes:
                the one at ``floor(u * count)`` (default: drawn uniformly).
            reference*: the reference :class:`~reftraj.planning.path.Path` of the episode's
                goal (default: the one given at construction); it must start at the task start
                and end within ``end_tolerance`` of the goal (:meth:`prepare_reference`).
            goal_radius*: the goal radius of the episode [rad], > 0.
            collision_weight*: the collision weight w3 of the episode, finite, <= 0.
            acceleration_weight*: the acceleration weight w9 of the episode, finite, <= 0.
            Defaults of the last three: the curriculum's final values (w3: the reward's w3
            without curriculum; w9: the reward's).

        The random draws (goal, start on the reference or not, point of the reference) are made
        in a fixed order whatever the options, so the same seed gives the same episode.

        Raises:
            ConfigError: ``seed`` is not None or an int >= 0, ``options`` has a key not in
                :data:`RESET_OPTIONS` or a bad value (CommandError for ``start``: not nq real
                finite numbers inside the position limits). A refused reset changes nothing
                (the random generator included).
        """
        opts = self._reset_options(seed, options)  # before anything changes
        super().reset(seed=seed)
        rng = self.np_random
        # draw in a fixed order so the same seed gives the same episode whatever the options
        k_draw = int(rng.integers(len(self.goals)))
        u_reset = float(rng.random())
        u_point = float(rng.random())
        k = int(opts.get("goal_index", k_draw))
        self._goal_index = k
        final = self._final
        self._radius = float(opts.get("goal_radius", final["goal_radius"]))
        self._w3 = float(opts.get("collision_weight", final["collision_weight"]))
        self._w9 = float(opts.get("acceleration_weight", final["acceleration_weight"]))
        if self.config.goal_conditioned:
            self.codec.goal(self.goals[k], out=self._obs)
        if "reference" in opts:
            prog = opts["reference"]
            self._passed[k] = (options["reference"], prog)  # type: ignore[index]
        else:
            prog = self._progress[k]
        self._goal, self._prog = opts.get("episode_goal", self.goals[k]), prog
        from_ref = bool(opts.get("from_reference", u_reset < self.config.p_reset))
        if "start" in opts:
            start = opts["start"]
            from_ref = False
        elif from_ref:
            start = reference_point(self, prog, float(opts.get("reference_point", u_point)))
        else:
            start = self.task.start
        self.sim.reset(start)
        self._start_from_reference = from_ref
        q = self.sim.q
        if self._pursuit is not None:
            self._pursuit.reset(q)
        self._nni = prog.nearest(q)
        self._steps = self._plant_steps = 0
        self._traj[0] = q
        self._episode_collision = self.sim.in_collision()
        self._episode_return = 0.0
        self._ended = None
        if self.render_mode == "human":
            self._show()
        return self._observe(), {"from_reference": from_ref, "goal_index": k}

    def _reset_options(self, seed: Any, options: Any) -> dict[str, Any]:
        """The checked ``seed`` and ``options`` of :meth:`reset` (:func:`check_reset_options`)."""
        return check_reset_options(self, seed, options)

    def _observe(self) -> NDArray[np.float32]:
        # positions and speeds are inside their limits: obs is in [-1, 1] up to float64
        # rounding (~1e-16), which the float32 cast removes
        sim = self.sim
        qdd = sim.qdd if self.observes_acceleration else None
        return self.codec.state(sim.q, sim.qd, qdd, self._obs).astype(np.float32)

    def step(
        self, action: ArrayLike
    ) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        """Apply a normalised velocity action for one period (``action_repeat`` plant steps).

        With ``EnvConfig.action_repeat`` = k the command is held for k plant steps of ``dt``,
        each measured and rewarded (the reward is the sum), the goal and collisions checked at
        every one; the action ends at the first plant step that reaches the goal
        (:mod:`reftraj.env.stepping`). With ``EnvConfig.residual`` = s > 0 the command is
        ``clip(base + s * action, -1, 1)``, ``base`` the reference follower's action
        (:mod:`reftraj.env.residual`).

        Args:
            action: shape (nq,), in [-1, 1] (values outside are clipped).

        Raises:
            CommandError: not real finite numbers of shape (nq,) (the state is left as it was).
            ConfigError: the episode has ended (terminated or truncated) or not started: call
                :meth:`reset` first (nothing changes).

        Returns:
            observation, reward, terminated, truncated, info. ``info`` holds the reward terms
            (``r_*``), ``collision``, ``limit_hit``, ``goal_distance`` [rad],
            ``path_distance`` (the largest over the plant steps), ``progress`` (summed),
            ``reached``, ``is_success`` (reached without a
            collision in the episode), ``episode_collision`` and, when terminated,
            ``episode_path`` (:meth:`episode_path`).
        """
        if self._ended is not None:
            raise ConfigError(
                f"ReachEnv.step: {self._ended}; call reset() first", input="step", value=None
            )
        a = action
        if not (type(a) is np.ndarray and a.dtype in _ACTION_DTYPES and a.shape == self._shape):
            a = real_vector(action, self._n, "action")
        if self._pursuit is not None:  # residual: the follower's action plus the learner's
            if not np.isfinite(a).all():  # before the follower moves on
                raise _not_finite(a, action)
            a = combine(self._pursuit.action(self.sim.q), a, self._residual)
        cmd = self._cmd
        try:
            # the simulator clips |a * v_max| to v_max, which is clipping a to [-1, 1]
            self.codec.command(a, out=cmd)
            info_sim = self.sim.step(cmd)
        except (CommandError, RuntimeWarning):  # the warning: overflow, under -W error
            if not np.isfinite(a).all():
                raise _not_finite(a, action) from None
            # finite, but a * v_max overflows: clip first (the same command)
            self.codec.command(np.clip(a, -1.0, 1.0), out=cmd)
            info_sim = self.sim.step(cmd)
        reward, terminated, info = run_action(self, info_sim, self._repeat)
        self._steps += 1
        self._episode_return += reward
        truncated = not terminated and self._steps >= self.max_steps
        if terminated:
            self._ended = f"the episode terminated (goal reached) at step {self._steps}"
        elif truncated:
            self._ended = f"the episode was truncated after max_steps = {self._steps} steps"
        info["is_success"] = terminated and not self._episode_collision
        info["episode_collision"] = self._episode_collision
        if terminated:  # what a reference update needs (a clean success is a termination)
            info["episode_path"] = self.episode_path()
        if self.render_mode == "human":
            self._show()
        return self._observe(), reward, terminated, truncated, info

    # ------------------------------------------------------------------ rendering
    def render(self) -> NDArray[np.uint8] | None:
        """The image of the arm now, in its scene, with the episode's goal marked.

        The goal is a green ball at its tool centre point; shape (height, width, 3) =
        (360, 480, 3), uint8 (``"rgb_array"``; ``"human"`` also shows it). None without a
        ``render_mode`` (Gymnasium's convention).

        Before the first :meth:`reset` the arm is drawn at the task's start. Raises
        ConfigError: ``"human"`` where no display exists or matplotlib is missing.
        """
        if self.render_mode is None:
            return None
        if self.render_mode == "human":
            return self._show()
        return self._frame()

    def _frame(self) -> NDArray[np.uint8]:
        q = self.task.start if self._ended == _NOT_STARTED else self.sim.q
        return self._view.frame(q, self._goal_index)

    def _show(self) -> NDArray[np.uint8]:
        q = self.task.start if self._ended == _NOT_STARTED else self.sim.q
        return self._view.show(q, self._goal_index)

    def close(self) -> None:
        """Close the ``"human"`` window (if open)."""
        self._view.close()
        super().close()

    # ------------------------------------------------------------------ episode record
    @property
    def episode_steps(self) -> int:
        """Steps taken in the current episode."""
        return self._steps

    @property
    def episode_plant_steps(self) -> int:
        """Plant steps of ``dt`` made in the current episode (``action_repeat`` per action)."""
        return self._plant_steps

    @property
    def episode_collision(self) -> bool:
        """Whether the current episode has collided so far."""
        return self._episode_collision

    @property
    def episode_return(self) -> float:
        """Undiscounted return of the current episode so far."""
        return self._episode_return

    @property
    def started_from_reference(self) -> bool:
        """Whether the current episode started on the reference (not at the task start)."""
        return self._start_from_reference

    def episode_path(self) -> Path:
        """The joint positions visited this episode (start included) as a Path."""
        pts = self._traj[: self._plant_steps + 1]
        if len(pts) < 2:
            raise ConfigError("the episode has no step yet", input="episode")
        return Path(pts.copy())

    def normalize_q(self, q: ArrayLike) -> FloatArray:
        """Joint positions [rad] -> the observation's [-1, 1] scale (:attr:`codec`)."""
        return self.codec.positions(q)
