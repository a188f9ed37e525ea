"""The options of :meth:`ReachEnv.reset <reftraj.env.ReachEnv.reset>`: their keys and checks."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from reftraj._validate import real_vector
from reftraj.env.references import check_goal_index, make_progress
from reftraj.errors import CommandError, ConfigError
from reftraj.limits import finite_float

if TYPE_CHECKING:
    from reftraj.env.reach import ReachEnv

__all__ = ["RESET_OPTIONS", "check_reset_options"]

#: the keys :meth:`ReachEnv.reset` takes in ``options`` (see its docstring)
RESET_OPTIONS = (
    "goal_index",
    "episode_goal",
    "start",
    "from_reference",
    "reference_point",
    "reference",
    "goal_radius",
    "collision_weight",
    "acceleration_weight",
)
#: the reset options that set a weight of the reward (finite, <= 0)
_WEIGHT_OPTIONS = ("collision_weight", "acceleration_weight")


def check_reset_options(env: ReachEnv, seed: Any, options: Any) -> dict[str, Any]:
    """The checked ``seed`` and ``options`` of :meth:`ReachEnv.reset <reftraj.env.ReachEnv.reset>`.

    ``options`` with a valid ``goal_index`` (an int), ``episode_goal`` and ``start`` (float64
    configurations inside the position limits), ``from_reference`` (a bool),
    ``reference_point`` (a float in [0, 1)), ``reference`` (its PathProgress), the radius and
    the weights (floats); a ConfigError (CommandError for ``start``, ``episode_goal``)
    otherwise.
    """
    if seed is not None and (
        isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0
    ):
        raise ConfigError(
            f"seed must be None or an int >= 0, got {type(seed).__name__} {seed!r}",
            input="seed",
            value=seed,
        )
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise ConfigError(
            f"options must be a dict with keys among {list(RESET_OPTIONS)}, got "
            f"{type(options).__name__}",
            input="options",
        )
    unknown = [key for key in options if key not in RESET_OPTIONS]
    if unknown:
        raise ConfigError(
            f"unknown reset option(s) {', '.join(map(repr, unknown))}; valid options are: "
            f"{', '.join(RESET_OPTIONS)}",
            input="options",
            value=unknown,
        )
    opts = dict(options)
    if "goal_index" in opts:
        check_goal_index(env, opts["goal_index"], "options['goal_index']")
    if "from_reference" in opts and not isinstance(opts["from_reference"], bool | np.bool_):
        v = opts["from_reference"]
        raise ConfigError(
            f"options['from_reference'] must be True or False, got {type(v).__name__} {v!r}",
            input="from_reference",
            value=v,
        )
    for name, ok, expected in (
        ("reference_point", lambda x: 0.0 <= x < 1.0, "a number in [0, 1)"),
        ("goal_radius", lambda x: x > 0.0, "a number > 0 [rad]"),
        *((w, lambda x: x <= 0.0, "a number <= 0") for w in _WEIGHT_OPTIONS),
    ):
        if name in opts:
            v = opts[name]
            x = finite_float(v)
            if x is None or not ok(x):
                raise ConfigError(
                    f"options[{name!r}] must be {expected}, got {type(v).__name__} {v!r}",
                    input=name,
                    value=v,
                )
            opts[name] = x
    for name in ("episode_goal", "start"):
        if name in opts:
            q = real_vector(opts[name], env._n, f"options[{name!r}]")
            bad = env.robot.limits.violations(q)
            if bad:
                raise CommandError(
                    f"options[{name!r}] is outside the position limits: {'; '.join(bad)}",
                    input=f"options[{name!r}]",
                    value=q.tolist(),
                )
            opts[name] = q
    if "reference" in opts:
        k = opts.get("goal_index", 0 if len(env.goals) == 1 else None)
        if k is None:
            raise ConfigError(
                "options['reference'] needs options['goal_index'] (the goal it leads to)",
                input="reference",
            )
        path = opts["reference"]
        memo = env._passed[k]
        goal = opts.get("episode_goal", env.goals[k])
        if memo is not None and memo[0] is path and np.array_equal(memo[1].reference.end, goal):
            opts["reference"] = memo[1]
        else:
            opts["reference"] = make_progress(env, path, goal, "options['reference']")
    return opts
