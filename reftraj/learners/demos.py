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

The follower is a pure-pursuit controller in joint space: it aims at the point of the episode's
reference ``lookahead`` [rad] of arc length ahead of its last nearest point (searched forward
only, so a reference that comes back near itself is followed in order) and commands the
velocity toward it, scaled so that the joint that needs the most of its limit moves at
``speed`` times its velocity limit. The plant keeps the acceleration limits; collisions are
the env's to count (a follower that cuts a corner into an obstacle makes an episode that is
not a clean success, so it never enters the top-K).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from reftraj._validate import finite_float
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
        for name, v, ok, want in (
            ("speed", speed, lambda x: 0.0 < x <= 1.0, "in (0, 1]"),
            ("lookahead", lookahead, lambda x: x > 0.0, "> 0 [rad]"),
        ):
            x = finite_float(v)
            if x is None or not ok(x):
                raise ConfigError(f"{name} must be a number {want}, got {v!r}", input=name, value=v)
        self.env = env
        self.speed = float(speed)
        self.lookahead = float(lookahead)
        self._inv_vmax = 1.0 / np.asarray(env.robot.limits.velocity, dtype=float)
        self._points: NDArray[np.float64] = np.zeros((0, env.robot.nq))
        self._ahead = 1
        self._j = 0

    def reset(self) -> None:
        """Start following the env's current episode reference from its point nearest the arm."""
        prog = self.env.episode_progress
        self._points = prog.points
        step = float(self.env.config.reward.path_step)
        self._ahead = max(1, round(self.lookahead / step))
        self._j = prog.nearest(self.env.sim.q)

    def act(self) -> NDArray[np.float32]:
        """The action (nq,) in [-1, 1] for the env's current configuration."""
        pts = self._points
        if pts.shape[0] == 0:
            raise ConfigError("ReferenceFollower.act before reset()", input="act")
        q = self.env.sim.q
        # the nearest point, searched forward from the last one over a window of a few lookaheads
        hi = min(pts.shape[0], self._j + 4 * self._ahead + 1)
        window = pts[self._j : hi]
        self._j += int(np.argmin(np.einsum("ij,ij->i", window - q, window - q)))
        target = pts[min(self._j + self._ahead, pts.shape[0] - 1)]
        need = (target - q) * self._inv_vmax  # [s]: the time each joint needs at full speed
        peak = float(np.max(np.abs(need)))
        if peak < 1e-12:
            return np.zeros(q.shape[0], dtype=np.float32)
        return np.clip(need * (self.speed / peak), -1.0, 1.0).astype(np.float32)
