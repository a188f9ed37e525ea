"""The simulator's plants: how a joint-velocity command becomes the next joint state.

:class:`~reftraj.sim.KinematicSim` holds one plant. Every plant shares one discrete model (the
independent verifier checks exactly this one): sample k has the positions ``q[k]``;
``qd[k] = (q[k] - q[k-1]) / dt`` is the velocity held during step k,
``qdd[k] = (qd[k] - qd[k-1]) / dt`` the step's acceleration and
``jerk[k] = (qdd[k] - qdd[k-1]) / dt`` its jerk. A plant picks ``qd[k]`` from the command and
the state, integrates ``q[k] = q[k-1] + qd[k] dt`` and clamps ``q[k]`` into the position limits
(reported as a limit hit; the realised velocity is then ``(q[k] - q[k-1]) / dt``).

``velocity`` (the paper's plant)
    The command, clipped to the velocity limits, is applied exactly.

``acceleration`` (the default)
    Each joint's velocity moves toward the command by at most ``a_max dt`` per step, within
    ``+-v_max``, and is braked near the position limits: ``qd[k]`` is capped so that
    ``q[k] + qd[k] dt + qd[k]^2 / (2 a_max)`` stays inside the limit (the stopping distance from
    ``v`` with velocity decrements ``a_max dt`` per step is at most ``v^2 / (2 a_max)``). The cap
    never leaves the acceleration window empty: from a capped ``v``, ``v - a_max dt`` satisfies
    the next step's cap with ``a_max dt^2 / 2`` to spare (expand
    ``q + v dt + (v - a dt) dt + (v - a dt)^2 / (2a) = q + v dt + v^2/(2a) - a dt^2/2``). So from
    every state the plant reaches, each joint can stop inside its limits with
    ``|qdd| <= a_max``, and it never hits a limit. A state that cannot stop in time (one given to
    ``reset``) gets the strongest braking the window allows, and the joint is clamped at the
    limit (a limit hit) if it still gets there.

``jerk``
    A jerk-limited servo with exact tracking of feasible commands. Per joint, with the last
    acceleration ``a``, the next one must lie in the window
    ``[max(a - j dt, -a_max), min(a + j dt, a_max)]`` and keep two hard conditions, checked by
    simulating the discrete ramp from the new state:

    * velocity: ramping the acceleration to zero at the jerk limit keeps ``|qd| <= v_max``;
    * position: braking to rest keeps the joint inside its position limits. The braking ramp
      takes, each step, the strongest deceleration in the jerk window (down to ``-a_max``) that
      still lets the acceleration return to zero as the velocity reaches zero (closed form in
      ``_rest_floor``), so the joint comes to rest at the limit instead of bouncing off it
      (and the same upwards for the lower limit).

    Both hold again after the ramp's first step whenever they held before (the ramp from the
    next state is the rest of the same ramp), so the plant stays feasible step after step. The
    command asks for ``a_cmd = (cmd - qd) / dt``. If ``a_cmd`` lies in the window (to a rounding
    slack of 1e-9 j dt) and keeps the hard conditions, the command is applied exactly
    (``qd[k] = cmd``), so a trajectory planned within the limits and played as velocity
    commands is tracked exactly - unless the command equals the previous step's (a held
    set-point) and applying it would make the velocity overshoot it afterwards. Otherwise the
    plant takes the acceleration closest to ``a_cmd`` among those that keep the hard conditions
    (bounds found by bisection on the acceleration, the conditions being monotone in it) and,
    among those, that still let the velocity reach the command without overshooting it
    (ramping the acceleration to zero at the jerk limit does not carry the velocity past the
    command), as far as the hard conditions allow. A state that breaks the hard conditions (a
    reset one) gets the strongest correction the window allows and is clamped at a position
    limit if it still gets there.

Hot path: the acceleration plant runs as one compiled kernel (numba, :mod:`reftraj._jit`) with
a numpy fallback giving the same values; the jerk plant's kernel has a pure-Python fallback
(the same code uncompiled, slow: install numba for it). No plant allocates per step (the
numpy paths but for a small margin computation every few steps).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

from reftraj.errors import ConfigError
from reftraj.plants._common import DEFAULT_PLANT, PLANTS, Plant
from reftraj.plants._common import LIMIT_MARGIN as LIMIT_MARGIN
from reftraj.plants.classes import AccelerationPlant, JerkPlant, VelocityPlant
from reftraj.plants.kernels import _acceleration_kernel as _acceleration_kernel
from reftraj.plants.kernels import _jerk_kernel as _jerk_kernel
from reftraj.plants.kernels import _python as _python

if TYPE_CHECKING:
    from reftraj.limits import Limits

__all__ = [
    "DEFAULT_PLANT",
    "PLANTS",
    "AccelerationPlant",
    "JerkPlant",
    "Plant",
    "VelocityPlant",
    "make_plant",
]


def make_plant(name: str, limits: Limits, dt: float) -> Plant:
    """The plant called ``name`` for a robot with these limits and control period [s].

    Raises:
        ConfigError: ``name`` is not one of :data:`PLANTS`.
    """
    factory = _REGISTRY.get(name) if isinstance(name, str) else None
    if factory is None:
        raise ConfigError(
            f"plant must be one of {', '.join(repr(p) for p in PLANTS)}, got {name!r}",
            input="plant",
            value=name,
        )
    return factory(limits, dt)


_REGISTRY: dict[str, Callable[[Limits, float], Plant]] = {
    "velocity": VelocityPlant,
    "acceleration": AccelerationPlant,
    "jerk": JerkPlant,
}
