"""Demonstrations: episodes driven along the reference, to seed what the learner learns from.

``TrainConfig(demonstrations=N)`` drives the first N training episodes with a
:class:`ReferenceFollower` instead of the learner's exploring policy. They go through the env,
the learner and the schedule as the learner's own episodes do: every transition into the replay
buffer (the critic learns the value of following the reference), each clean success offered to
the top-K of the self-imitation loss (whose Q-filtered behaviour cloning then pulls the actor
toward it while the critic rates it higher than the actor's own action), and the learner's
updates run after each of them. Only the curriculum does not count them: its goal radius,
penalties and goal along the reference move on the learner's own successes.

Why. On a long task TD3's exploration rarely reaches the goal at all (issue 10's UR5 task:
about one episode in eight reached the first goal a quarter of the way along its reference in
300k steps), so neither the replay buffer nor the top-K holds the behaviour to learn; a
scripted follower of the reference reaches it every time.

The follower is :class:`~reftraj.control.pursuit.PathPursuit` (pure pursuit in joint space) of
the episode's reference as the reward subdivides it: it aims at the point ``lookahead`` [rad]
of arc length ahead of its last nearest point and commands the velocity toward it, scaled so
that the joint that needs the most of its limit moves at ``speed`` times its velocity limit.
The plant keeps the acceleration limits; collisions are the env's to count (a follower that
cuts a corner into an obstacle makes an episode that is not a clean success, so it never enters
the top-K).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from reftraj.control.pursuit import PathPursuit, check_pursuit
from reftraj.errors import ConfigError

if TYPE_CHECKING:
    from reftraj.env.reach import ReachEnv

__all__ = ["ReferenceFollower"]


class ReferenceFollower:
    """Pure pursuit of the episode's reference (module notes), as normalised velocity actions.

    Args:
        env: the env whose episodes it drives (reads its configuration and its episode's
            reference; :meth:`reset` after each ``env.reset``).
        speed: fraction of the velocity limits the fastest joint moves at, in (0, 1].
        lookahead: arc length [rad] ahead of the nearest reference point that it aims at, > 0.
    """

    def __init__(self, env: ReachEnv, speed: float = 0.7, lookahead: float = 0.3) -> None:
        self.speed, self.lookahead = check_pursuit(speed, lookahead)
        self.env = env
        self._pursuit: PathPursuit | None = None

    def reset(self) -> None:
        """Start following the env's current episode reference from its point nearest the arm."""
        env = self.env
        self._pursuit = PathPursuit(
            env.episode_progress.points,
            env.robot.limits.velocity,
            self.speed,
            self.lookahead,
            env.config.reward.path_step,
        )
        self._pursuit.reset(env.sim.q)

    def act(self) -> NDArray[np.float32]:
        """The action (nq,) in [-1, 1] for the env's current configuration."""
        if self._pursuit is None:
            raise ConfigError("ReferenceFollower.act before reset()", input="act")
        return self._pursuit.action(self.env.sim.q).astype(np.float32)
