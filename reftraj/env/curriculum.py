"""The paper's curriculum (appendix A): shrink the goal region, then phase in the collision penalty.

Let t_goal be the number of goals reached so far in training:

* 0 <= t_goal < 100: collisions are not penalised (w3 = 0) and the goal radius falls linearly
  from 0.52 rad to 0.26 rad;
* 100 <= t_goal < 200: the collision penalty w3 grows linearly from 0 to -10;
* t_goal >= 200: goal radius 0.26 rad, w3 = -10;

and a phase of ours after it, for the acceleration term w9 of :class:`~reftraj.env.RewardWeights`
(0 by default, when the phase changes nothing):

* 200 <= t_goal < 300: w9 grows linearly from 0 to its full value (``smoothing_goals`` = 100).

Exploration noise alone makes large accelerations (0.2 of a joint's speed limit changed in
one 3.5 ms step is ~8x its acceleration limit), so a squared acceleration penalty from the start
drowns the goal and collision terms (on BookShelf 1 with w9 = -0.01 from the start, 80 goals
in 150k steps against ~1500 without it); phased in once the agent reaches the goal without
collisions, it shapes a policy that already works.

A curriculum along the reference (``CurriculumConfig(kind="reference")``, ours, for long tasks):
the goal of an episode is a point of the reference, at the fraction ``goal_fraction`` of its
arc length (``reference_start``, 0.25, at first); each time ``success_rate`` (0.5) of the last
``success_window`` (20) episodes reached their goal without collision, the goal moves
``reference_step`` (0.1) further along the reference, until it is the true goal (fraction 1);
when fewer than ``retreat_rate`` (0.1) of them did, it moves one step back (not below
``reference_start``), so that a step too far does not stall the curriculum for good.
Collisions cost the full penalty from the first episode (never free: a policy that learnt to
pass through an obstacle while collisions were free has to unlearn it, which on the UR5
bookcase task it did not), and the goal radius shrinks from ``radius_start`` to ``radius_end``
as the fraction grows. The acceleration weight w9 then phases in over ``smoothing_goals`` goals
reached at the true goal. The training loop's
:class:`~reftraj.learners.schedule.EpisodeSchedule` turns the fraction into the episode's
goal and the reference up to it (reset options ``episode_goal`` and ``reference``).

The curriculum belongs to the training loop, not to the env (which is episode-stateless): the
loop counts the goals reached and passes the values of the next episode to
:meth:`ReachEnv.reset <reftraj.env.ReachEnv.reset>` as options (:meth:`Curriculum.options`).
The state (t_goal) is saved and restored with the loop's checkpoints
(:meth:`Curriculum.state_dict`).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any

from reftraj.env.reward import RewardWeights
from reftraj.errors import CheckpointError, ConfigError

__all__ = ["CURRICULUM_KINDS", "Curriculum", "CurriculumConfig"]

#: the curricula: the paper's, and goals along the reference (long tasks)
CURRICULUM_KINDS = ("paper", "reference")


@dataclass(frozen=True)
class CurriculumConfig:
    """Schedule of the goal radius and the collision penalty.

    Attributes:
        enabled: False = the final values from the start (the "no curriculum" ablation).
        radius_start: goal radius at t_goal = 0 [rad].
        radius_end: goal radius from ``radius_goals`` on [rad].
        radius_goals: goals over which the radius shrinks (and collisions are free).
        penalty_final: collision penalty w3 reached at ``penalty_end_goals`` (<= 0).
        penalty_end_goals: goal count at which the penalty is fully applied (> radius_goals).
        smoothing_goals: goals after ``penalty_end_goals`` over which the acceleration weight w9
            grows from 0 to its full value (0: in full from ``penalty_end_goals`` on).
        kind: ``"paper"`` (the default: the schedule above) or ``"reference"`` (goals along
            the reference, collisions never free; the fields below, the radii and
            ``smoothing_goals`` apply, ``radius_goals`` and ``penalty_end_goals`` do not).
        reference_start: the first goal's fraction of the reference's arc length, in (0, 1].
        reference_step: how far [fraction of the arc length] the goal moves per advance, > 0.
        success_window: episodes over which the success rate is measured, >= 1.
        success_rate: the goal advances when this fraction of the last ``success_window``
            episodes reached their goal without collision, in (0, 1].
        retreat_rate: the goal moves back one step when fewer than this fraction of them did,
            in [0, ``success_rate``] (0: never back).
    """

    enabled: bool = True
    radius_start: float = 0.52
    radius_end: float = 0.26
    radius_goals: int = 100
    penalty_final: float = -10.0
    penalty_end_goals: int = 200
    smoothing_goals: int = 100
    kind: str = "paper"
    reference_start: float = 0.25
    reference_step: float = 0.1
    success_window: int = 20
    success_rate: float = 0.5
    retreat_rate: float = 0.1

    def __post_init__(self) -> None:
        if self.kind not in CURRICULUM_KINDS:
            from reftraj.errors import UnknownNameError

            raise UnknownNameError(
                "curriculum kind", str(self.kind), list(CURRICULUM_KINDS), input="kind"
            )
        for name, ok, want in (
            ("reference_start", lambda x: 0.0 < x <= 1.0, "in (0, 1]"),
            ("reference_step", lambda x: x > 0.0, "> 0"),
            ("success_rate", lambda x: 0.0 < x <= 1.0, "in (0, 1]"),
        ):
            v = getattr(self, name)
            if isinstance(v, bool) or not (math.isfinite(v) and ok(v)):
                raise ConfigError(f"{name} must be {want}, got {v!r}", input=name, value=v)
        r = self.retreat_rate
        if isinstance(r, bool) or not (math.isfinite(r) and 0.0 <= r <= self.success_rate):
            raise ConfigError(
                f"retreat_rate must be in [0, success_rate = {self.success_rate}], got {r!r}",
                input="retreat_rate",
                value=r,
            )
        w = self.success_window
        if isinstance(w, bool) or int(w) != w or w < 1:
            raise ConfigError(
                f"success_window must be an integer >= 1, got {w!r}", input="success_window"
            )
        for name in ("radius_start", "radius_end"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ConfigError(f"{name} must be > 0 [rad], got {v}", input=name, value=v)
        if self.radius_goals < 0:
            raise ConfigError(
                f"radius_goals must be >= 0, got {self.radius_goals}", input="radius_goals"
            )
        if self.penalty_end_goals <= self.radius_goals:
            raise ConfigError(
                f"penalty_end_goals ({self.penalty_end_goals}) must exceed radius_goals "
                f"({self.radius_goals})",
                input="penalty_end_goals",
            )
        if self.smoothing_goals < 0:
            raise ConfigError(
                f"smoothing_goals must be >= 0, got {self.smoothing_goals}", input="smoothing_goals"
            )
        if not (math.isfinite(self.penalty_final) and self.penalty_final <= 0):
            raise ConfigError(
                f"penalty_final must be <= 0, got {self.penalty_final}", input="penalty_final"
            )


class Curriculum:
    """Curriculum state: the number of goals reached, and the values that follow from it.

    Args:
        config: the schedule (default: the paper's).
    """

    def __init__(self, config: CurriculumConfig | None = None) -> None:
        self.config = c = config or CurriculumConfig()
        self.goals_reached = 0
        #: along the reference: the fraction of its arc length at which the goal lies now
        #: (1.0: the true goal; always 1.0 for the paper's curriculum or without curriculum)
        self.goal_fraction = c.reference_start if self._along else 1.0
        #: along the reference: the goals reached at the true goal (fraction 1)
        self.final_goals = 0
        self._recent: deque[bool] = deque(maxlen=c.success_window)

    @property
    def _along(self) -> bool:
        return self.config.enabled and self.config.kind == "reference"

    def record_goal(self) -> None:
        """Count one more goal reached."""
        self.goals_reached += 1
        if self._along and self.goal_fraction >= 1.0:
            self.final_goals += 1

    def end_episode(self, reached: bool, clean: bool) -> None:
        """Count a finished training episode.

        A goal reached counts (:meth:`record_goal`); along the reference the episode also
        enters the success rate (``clean``: its goal reached without collision), and the goal
        moves ``reference_step`` further when the rate reaches ``success_rate``, one step back
        when it is below ``retreat_rate``.
        """
        if reached:
            self.record_goal()
        if not self._along or self.goal_fraction >= 1.0:
            return
        c, recent = self.config, self._recent
        recent.append(bool(clean))
        if len(recent) < c.success_window:
            return
        n = sum(recent)
        if n >= c.success_rate * c.success_window:
            self.goal_fraction = min(1.0, self.goal_fraction + c.reference_step)
            if self.goal_fraction > 1.0 - 1e-9:
                self.goal_fraction = 1.0
            recent.clear()
        elif n < c.retreat_rate * c.success_window and self.goal_fraction > c.reference_start:
            self.goal_fraction = max(c.reference_start, self.goal_fraction - c.reference_step)
            recent.clear()

    def goal_radius(self, goals: int | None = None) -> float:
        """Goal radius [rad] after ``goals`` goals (default: the current count).

        Along the reference: from ``radius_start`` at the first goal to ``radius_end`` at the
        true goal, linearly in the goal's fraction of the arc length.
        """
        c, t = self.config, self.goals_reached if goals is None else goals
        if self._along:
            u0 = c.reference_start
            x = 1.0 if u0 >= 1.0 else (self.goal_fraction - u0) / (1.0 - u0)
            return c.radius_start + (c.radius_end - c.radius_start) * x
        if not c.enabled or t >= c.radius_goals:
            return c.radius_end
        return c.radius_start + (c.radius_end - c.radius_start) * t / c.radius_goals

    def collision_penalty(self, goals: int | None = None) -> float:
        """Collision weight w3 (<= 0) after ``goals`` goals (default: the current count).

        Along the reference: the full penalty from the start.
        """
        c, t = self.config, self.goals_reached if goals is None else goals
        if not c.enabled or t >= c.penalty_end_goals or self._along:
            return c.penalty_final
        if t < c.radius_goals:
            return 0.0
        frac = (t - c.radius_goals) / (c.penalty_end_goals - c.radius_goals)
        return c.penalty_final * frac

    def smoothing_scale(self, goals: int | None = None) -> float:
        """Fraction in [0, 1] of the acceleration weight w9 that applies after ``goals`` goals.

        ``goals`` defaults to the current count; along the reference the fraction counts the
        goals reached at the true goal.
        """
        c, t = self.config, self.goals_reached if goals is None else goals
        if not c.enabled:
            return 1.0
        if self._along:
            if self.goal_fraction < 1.0:
                return 0.0
            return 1.0 if c.smoothing_goals == 0 else min(1.0, self.final_goals / c.smoothing_goals)
        if t < c.penalty_end_goals:
            return 0.0
        if c.smoothing_goals == 0:
            return 1.0
        return min(1.0, (t - c.penalty_end_goals) / c.smoothing_goals)

    def options(self, reward: RewardWeights, training: bool = True) -> dict[str, float]:
        """The values of the next episode, as reset options.

        As :meth:`ReachEnv.reset <reftraj.env.ReachEnv.reset>` takes them: ``goal_radius``
        [rad], ``collision_weight`` (w3) and ``acceleration_weight`` (w9 of ``reward`` scaled
        by :meth:`smoothing_scale`).

        Args:
            reward: the env's reward weights (w3 applies without curriculum, w9 is scaled).
            training: False = the final values whatever the count (an evaluation).
        """
        c = self.config
        if training and c.enabled:
            radius, w3 = self.goal_radius(), self.collision_penalty()
            w9 = reward.w9 * self.smoothing_scale()
        elif c.enabled:
            radius, w3, w9 = c.radius_end, c.penalty_final, reward.w9
        else:  # no curriculum: the final radius, the reward's w3
            radius, w3, w9 = c.radius_end, reward.w3, reward.w9
        return {"goal_radius": radius, "collision_weight": w3, "acceleration_weight": w9}

    @property
    def collisions_checked(self) -> bool:
        """False in the first phase, where collisions are neither penalised nor block success."""
        return self.collision_penalty() != 0.0

    @property
    def finished(self) -> bool:
        """True once the final radius and penalties (w3 and w9) apply."""
        c = self.config
        if self._along:
            return self.goal_fraction >= 1.0 and self.final_goals >= c.smoothing_goals
        return not c.enabled or self.goals_reached >= c.penalty_end_goals + c.smoothing_goals

    def state_dict(self) -> dict[str, Any]:
        """What a checkpoint stores (along the reference: also the fraction and recent episodes)."""
        if not self._along:
            return {"goals_reached": self.goals_reached}
        return {
            "goals_reached": self.goals_reached,
            "goal_fraction": self.goal_fraction,
            "final_goals": self.final_goals,
            "recent": [bool(x) for x in self._recent],
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` output."""
        try:
            value = int(state["goals_reached"])
            if self._along:
                fraction = float(state["goal_fraction"])
                final = int(state["final_goals"])
                recent = [bool(x) for x in state["recent"]]
        except (KeyError, TypeError, ValueError) as exc:
            raise CheckpointError(
                f"curriculum state is malformed: {state!r:.200}", input="curriculum"
            ) from exc
        if value < 0:
            raise CheckpointError(
                f"curriculum goals_reached must be >= 0, got {value}", input="curriculum"
            )
        if self._along:
            c = self.config
            if not (c.reference_start <= fraction <= 1.0) or final < 0:
                raise CheckpointError(
                    f"curriculum goal_fraction must be in [{c.reference_start}, 1] and "
                    f"final_goals >= 0, got {fraction!r} and {final!r}",
                    input="curriculum",
                )
            if len(recent) > c.success_window:
                raise CheckpointError(
                    f"curriculum recent must hold at most {c.success_window} episodes, got "
                    f"{len(recent)}",
                    input="curriculum",
                )
            self.goal_fraction, self.final_goals = fraction, final
            self._recent = deque(recent, maxlen=c.success_window)
        self.goals_reached = value

    def __repr__(self) -> str:
        along = f", goal at {self.goal_fraction:.2f} of the reference" if self._along else ""
        return (
            f"Curriculum(goals_reached={self.goals_reached}, radius={self.goal_radius():.3f}, "
            f"w3={self.collision_penalty():.2f}, w9 x {self.smoothing_scale():.2f}{along})"
        )
