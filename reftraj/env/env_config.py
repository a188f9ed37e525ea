"""The settings of :class:`~reftraj.env.ReachEnv` (defaults: the paper's)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from reftraj.control.pursuit import check_pursuit
from reftraj.env.curriculum import CurriculumConfig
from reftraj.env.residual import check_residual_scale
from reftraj.env.reward import RewardWeights
from reftraj.errors import ConfigError
from reftraj.sim import DEFAULT_DT, DEFAULT_PLANT, PLANTS

__all__ = ["EnvConfig"]


@dataclass(frozen=True)
class EnvConfig:
    """Settings of :class:`ReachEnv` (defaults: the paper's).

    Attributes:
        max_steps: episode length limit (truncation) of the env itself, > 0 (``gymnasium.make``
            also wraps it in a ``TimeLimit`` of ``spec.max_episode_steps``, 300 too: the
            episode ends at the smaller of the two); None: derived from the references,
            ``episode_factor`` times their Ruckig time, never below 300
            (:func:`~reftraj.env.episode_length.episode_steps_for`; :attr:`ReachEnv.max_steps
            <reftraj.env.ReachEnv.max_steps>` is the length in force).
        episode_factor: with ``max_steps=None``, the multiple of the references' Ruckig time an
            episode lasts, >= 1.
        action_repeat: plant steps of ``dt`` each action (velocity command) is held for, >= 1
            (1: the paper's); the reward is summed over them, the goal and collisions are
            checked at every one, and ``max_steps`` counts actions. A trained policy holds its
            commands the same way (:class:`~reftraj.env.action_repeat.HeldController`).
        p_reset: probability of starting from a point of the reference, in [0, 1].
        dt: control period [s].
        reward: reward weights.
        curriculum: goal radius and collision penalty schedule, run by the training loop
            (:class:`~reftraj.learners.schedule.EpisodeSchedule`); the env itself uses its
            final values (and its largest radius as the default ``end_tolerance``).
        training: read by the training loop: True = the curriculum advances when goals are
            reached; False = its final radius and penalties from the start.
        goal_conditioned: append the goal to the observation.
        start_tolerance: a reference must start this close to the start [rad].
        end_tolerance: a reference must end this close to its goal [rad] (the goal is then
            appended to it); default: the curriculum's largest goal radius.
        plant: the simulator's plant (:data:`reftraj.sim.PLANTS`): ``"acceleration"`` (default),
            ``"velocity"`` (the paper's) or ``"jerk"``.
        arrival_speed: None (the paper's): the goal counts as reached at the first step within
            the goal radius, whatever the speed. A value in (0, 1]: it counts only when also
            every joint's speed is at most this fraction of its velocity limit - the agent
            itself learns to arrive slowly (what the finisher then has to stop is small).
        residual: 0 (the paper's): the action is the velocity command. A value s > 0: the
            command is ``clip(base + s * action, -1, 1)`` over the limits, ``base`` the action of
            a pure pursuit of the goal's reference (:mod:`reftraj.env.residual`): the learner
            learns a correction of a follower that already reaches the goal. Needs a single
            goal (not goal-conditioned training).
        residual_speed: the follower's speed, in (0, 1] of the velocity limits.
        residual_lookahead: the follower's lookahead along the reference [rad], > 0.
    """

    max_steps: int | None = 300
    p_reset: float = 0.3
    dt: float = DEFAULT_DT
    reward: RewardWeights = field(default_factory=RewardWeights)
    curriculum: CurriculumConfig = field(default_factory=CurriculumConfig)
    training: bool = True
    goal_conditioned: bool = False
    start_tolerance: float = 1e-3
    end_tolerance: float | None = None
    plant: str = DEFAULT_PLANT
    arrival_speed: float | None = None
    episode_factor: float = 2.0
    action_repeat: int = 1
    residual: float = 0.0
    residual_speed: float = 0.7
    residual_lookahead: float = 0.3

    def __post_init__(self) -> None:
        check_residual_scale(self.residual)
        check_pursuit(self.residual_speed, self.residual_lookahead, "residual_")
        a = self.arrival_speed
        if a is not None and not (math.isfinite(a) and 0.0 < a <= 1.0):
            raise ConfigError(
                f"arrival_speed must be None or in (0, 1], got {a!r}", input="arrival_speed"
            )
        if self.plant not in PLANTS:
            from reftraj.errors import UnknownNameError

            raise UnknownNameError("plant", str(self.plant), list(PLANTS), input="plant")
        m = self.max_steps
        if m is not None and (isinstance(m, bool) or int(m) != m or m < 1):
            raise ConfigError(
                f"max_steps must be None (from the reference) or an integer >= 1, got {m!r}",
                input="max_steps",
            )
        k = self.action_repeat
        if isinstance(k, bool) or not isinstance(k, int) or k < 1:
            raise ConfigError(
                f"action_repeat must be an integer >= 1 [plant steps], got {k!r}",
                input="action_repeat",
            )
        f = self.episode_factor
        if isinstance(f, bool) or not (math.isfinite(f) and f >= 1.0):
            raise ConfigError(
                f"episode_factor must be a number >= 1, got {f!r}", input="episode_factor"
            )
        if not (0.0 <= self.p_reset <= 1.0):
            raise ConfigError(f"p_reset must be in [0, 1], got {self.p_reset}", input="p_reset")
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise ConfigError(f"dt must be > 0 [s], got {self.dt}", input="dt")
        for name in ("start_tolerance", "end_tolerance"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and v >= 0):
                raise ConfigError(f"{name} must be >= 0 [rad], got {v}", input=name)

    @property
    def reference_end_tolerance(self) -> float:
        """How far [rad] a reference may end from its goal.

        ``end_tolerance`` if set, else the larger of the curriculum's start and end goal radii.
        """
        if self.end_tolerance is not None:
            return self.end_tolerance
        return max(self.curriculum.radius_start, self.curriculum.radius_end)
