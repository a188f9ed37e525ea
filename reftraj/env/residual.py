"""Residual actions: the learner corrects a follower of the reference instead of acting alone.

With ``EnvConfig.residual`` = s > 0 the env's velocity command is

    clip(base(q) + s * clip(a, -1, 1), -1, 1) * v_max,

where ``a`` is the learner's action and ``base(q)`` the action of a
:class:`~reftraj.control.pursuit.PathPursuit` of the goal's reference (the one given at
construction, subdivided as the reward subdivides it), at ``residual_speed`` times the velocity
limits with a lookahead of ``residual_lookahead`` [rad]. The pursuit restarts at every reset
from the reference point nearest the start, so an episode that starts on the reference follows
it from there.

Why (residual reinforcement learning: Johannink et al., ICRA 2019; Silver et al., 2018). On a long
task TD3 alone rarely reaches the goal, so it has nothing to learn from (issue 10's UR5 task:
0 of 30 greedy evaluations verified in every configuration tried). The follower alone reaches
it cleanly, but slowly; the learner starts from that behaviour (a zero action is the follower)
and learns what to add: speed where the path allows it, corners cut where the obstacles leave
room. ``s`` bounds how far it can move away from the follower (s >= 2 lets it override the
follower entirely).

A trained policy replays the same way outside the env: :class:`ResidualController` adds the
same base (same points, same pursuit) to its actions; :func:`as_trained` wraps a policy as its
training env ran it (residual, then held for ``action_repeat`` periods), and policy files record
what it needs (:class:`ResidualSpec`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from reftraj._validate import finite_float
from reftraj.control.pursuit import PathPursuit, check_pursuit
from reftraj.errors import ConfigError

if TYPE_CHECKING:
    from reftraj.control.controller import Controller
    from reftraj.tasks.task import Task

__all__ = ["ResidualController", "ResidualSpec", "as_trained"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class ResidualSpec:
    """What a residual policy adds its actions to: the base pursuit of its training env.

    Attributes:
        scale: the factor s of the learner's action, > 0.
        speed: the pursuit's speed, in (0, 1] of the velocity limits.
        lookahead: the pursuit's lookahead [rad], > 0.
        spacing: the distance between the points [rad], > 0 (the reward's ``path_step``).
        points: the reference's points [rad], shape (N, nq).
    """

    scale: float
    speed: float
    lookahead: float
    spacing: float
    points: FloatArray

    def pursuit(self, velocity_limits: FloatArray) -> PathPursuit:
        """A new :class:`PathPursuit` of these settings."""
        return PathPursuit(self.points, velocity_limits, self.speed, self.lookahead, self.spacing)

    def follower(self, plant: str = "acceleration") -> ResidualController:
        """The follower alone: a :class:`ResidualController` of a policy whose actions are 0.

        A :class:`~reftraj.control.Controller` of joint velocities, to compare a residual
        policy with its own base; ``plant`` is the plant evaluations run it on.
        """
        return ResidualController(_ZeroPolicy(plant), self)

    def to_dict(self) -> dict[str, Any]:
        """Plain values and the points array (what a policy file stores)."""
        return {
            "scale": self.scale,
            "speed": self.speed,
            "lookahead": self.lookahead,
            "spacing": self.spacing,
            "points": np.array(self.points),
        }

    @staticmethod
    def from_dict(d: Any) -> ResidualSpec:
        """The inverse of :meth:`to_dict`; ConfigError naming the field that is missing or bad."""
        if not isinstance(d, dict):
            raise ConfigError(f"residual must be a table, got {type(d).__name__}", input="residual")
        try:
            spec = ResidualSpec(
                float(d["scale"]),
                float(d["speed"]),
                float(d["lookahead"]),
                float(d["spacing"]),
                np.asarray(d["points"], dtype=np.float64),
            )
        except KeyError as exc:
            raise ConfigError(f"residual lacks {exc}", input=f"residual.{exc.args[0]}") from exc
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"residual is malformed: {exc}", input="residual") from exc
        check_residual_scale(spec.scale, "residual.scale")
        check_pursuit(spec.speed, spec.lookahead, "residual.")
        return spec


def check_residual_scale(scale: Any, name: str = "residual") -> float:
    """``scale`` as a float >= 0 (0: no residual); ConfigError naming ``name`` otherwise."""
    x = finite_float(scale)
    if x is None or x < 0.0:
        raise ConfigError(
            f"{name} must be a number >= 0 (0: off; the learner's action scale over the "
            f"reference follower's), got {scale!r}",
            input=name,
            value=scale,
        )
    return x


class _ZeroPolicy:
    """A policy whose every action is zero (:meth:`ResidualSpec.follower`)."""

    name = "follower"

    def __init__(self, plant: str) -> None:
        self.plant = plant
        self._n = 0

    def reset(self, task: Task) -> None:
        self._n = task.robot.nq

    def action(self, q: FloatArray, qd: FloatArray) -> FloatArray:
        return np.zeros(self._n)


class ResidualController:
    """``inner``'s normalised action times ``spec.scale``, added to the base pursuit's.

    A :class:`~reftraj.control.Controller` of joint velocities [rad/s]; the pursuit restarts at
    the first :meth:`act` of each episode from the point nearest the arm. The wrapped
    controller's other attributes (``plant``, ``dt``, ``name``, ...) are its own.

    Args:
        inner: a :class:`~reftraj.learners.Policy` (anything with ``reset(task)`` and
            ``action(q, qd)`` giving the normalised action in [-1, 1]).
        spec: the base and the scale (:class:`ResidualSpec`).
    """

    def __init__(self, inner: Any, spec: ResidualSpec) -> None:
        if not callable(getattr(inner, "action", None)):
            raise ConfigError(
                f"a residual controller needs a policy with action(q, qd), got "
                f"{type(inner).__name__}",
                input="inner",
            )
        self.inner = inner
        self.spec = spec
        self._pursuit: PathPursuit | None = None
        self._fresh = True

    def reset(self, task: Task) -> None:
        """Reset the wrapped policy; the pursuit restarts at the next :meth:`act`."""
        self.inner.reset(task)
        vmax = task.robot.limits.velocity
        if self.spec.points.shape[1] != vmax.shape[0]:
            raise ConfigError(
                f"the residual's reference has {self.spec.points.shape[1]} joints, the task's "
                f"robot {vmax.shape[0]}",
                input="task",
            )
        self._pursuit = self.spec.pursuit(vmax)
        self._fresh = True

    def action(self, q: FloatArray, qd: FloatArray) -> FloatArray:
        """The combined normalised action (nq,) in [-1, 1]."""
        p = self._pursuit
        if p is None:
            raise ConfigError("ResidualController.act before reset(task)", input="reset")
        if self._fresh:
            p.reset(q)
            self._fresh = False
        return combine(p.action(q), self.inner.action(q, qd), self.spec.scale)

    def act(self, q: FloatArray, qd: FloatArray) -> FloatArray:
        """The joint-velocity command [rad/s], shape (nq,)."""
        a = self.action(q, qd)
        assert self._pursuit is not None
        return a * self._pursuit.velocity_limits

    def __getattr__(self, name: str) -> Any:
        if name in ("inner", "spec", "_pursuit", "_fresh"):  # not yet set
            raise AttributeError(name)
        return getattr(self.inner, name)


def combine(base: FloatArray, action: Any, scale: float) -> FloatArray:
    """``clip(base + scale * clip(action, -1, 1), -1, 1)`` in float64.

    The env's and the controller's one formula (a float32 action is widened first, so both
    round alike).
    """
    a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
    return np.clip(base + scale * a, -1.0, 1.0)


def as_trained(policy: Any, repeat: int = 1, residual: ResidualSpec | None = None) -> Controller:
    """``policy`` as its training env ran it: on its residual base, held ``repeat`` periods.

    ``residual`` None (no residual) and ``repeat`` 1 give ``policy`` itself.
    """
    from reftraj.env.action_repeat import held

    inner = policy if residual is None else ResidualController(policy, residual)
    return held(inner, repeat)
