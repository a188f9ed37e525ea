"""The ``[training.<section>]`` overrides of a task file: any training setting by name, validated.

:func:`apply_overrides` applies ``section -> field -> value`` to a
:class:`~reftraj.learners.train.TrainConfig`; :func:`reftraj.run.run_task` takes the same
mapping as ``overrides=``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import fields, replace
from typing import TYPE_CHECKING, Any, get_type_hints

from reftraj._io import tomllib
from reftraj.errors import ConfigError
from reftraj.limits import shown

if TYPE_CHECKING:
    from reftraj.learners.train import TrainConfig

__all__ = ["OVERRIDE_SECTIONS", "apply_overrides", "parse_override_items"]


def _override_sections() -> dict[str, tuple[type, tuple[str, ...], Callable[..., Any]]]:
    """Per section: (settings class, fields left out, how the new value goes in a TrainConfig)."""
    from reftraj.env import CurriculumConfig, EnvConfig, RewardWeights
    from reftraj.learners.td3_config import TD3Config
    from reftraj.learners.train import TrainConfig

    def env(c: Any, v: EnvConfig) -> Any:
        return replace(c, env=v)

    def reward(c: Any, v: RewardWeights) -> Any:
        return replace(c, env=replace(c.env, reward=v))

    def curriculum(c: Any, v: CurriculumConfig) -> Any:
        return replace(c, env=replace(c.env, curriculum=v))

    def td3(c: Any, v: dict[str, Any]) -> Any:
        return replace(c, learner_options=v)

    def train(c: Any, v: Any) -> Any:
        return v

    return {
        "env": (EnvConfig, ("reward", "curriculum", *_ELSEWHERE), env),
        "reward": (RewardWeights, (), reward),
        "curriculum": (CurriculumConfig, (), curriculum),
        "td3": (TD3Config, (), td3),
        "train": (TrainConfig, ("env", "learner_options"), train),
    }


#: The ``[training.<section>]`` names: env, reward, curriculum, td3, train. ``env.plant`` and
#: ``env.max_steps`` are left out (the top-level ``plant`` and ``[episode] steps`` set them).
OVERRIDE_SECTIONS = ("env", "reward", "curriculum", "td3", "train")
_WHERE_INSTEAD = {
    "env.plant": "the top-level plant key",
    "env.max_steps": "[episode] steps",
    "env.episode_factor": "[episode] factor",
}
#: EnvConfig fields a task file sets elsewhere (:data:`_WHERE_INSTEAD` says where).
_ELSEWHERE = ("plant", "max_steps", "episode_factor")


def _current(cfg: TrainConfig, section: str) -> Any:
    """The settings object that ``[training.<section>]`` changes."""
    return {
        "env": cfg.env,
        "reward": cfg.env.reward,
        "curriculum": cfg.env.curriculum,
        "train": cfg,
    }[section]


def _valid_fields(cls: type, left_out: Sequence[str]) -> list[str]:
    return [f.name for f in fields(cls) if f.name not in left_out]


def _coerce(hint: Any, value: Any, key: str) -> Any:
    """``value`` checked against a settings field's type (bool, int, float, str, tuple)."""
    text = str(hint)
    optional = value is None and "None" in text
    if optional:
        return None
    kinds = {
        "bool": (lambda v: isinstance(v, bool), "true or false"),
        "int": (lambda v: isinstance(v, int) and not isinstance(v, bool), "an integer"),
        "float": (
            lambda v: isinstance(v, int | float) and not isinstance(v, bool),
            "a number",
        ),
        "str": (lambda v: isinstance(v, str), "a string"),
    }
    base = text.replace(" | None", "").replace("typing.", "")
    if base in ("<class 'bool'>", "bool"):
        base = "bool"
    for name in ("int", "float", "str"):
        if base in (f"<class '{name}'>", name):
            base = name
    if base in kinds:
        ok, want = kinds[base]
        if not ok(value):
            raise ConfigError(f"{key} must be {want}, got {shown(value)}", input=key, value=value)
        return float(value) if base == "float" else value
    if base.startswith("tuple[int"):
        if not isinstance(value, list | tuple) or not all(
            isinstance(v, int) and not isinstance(v, bool) for v in value
        ):
            raise ConfigError(
                f"{key} must be a list of integers, got {shown(value)}", input=key, value=value
            )
        return tuple(value)
    return value


def apply_overrides(
    config: TrainConfig, overrides: Mapping[str, Mapping[str, Any]], *, source: str = "overrides"
) -> TrainConfig:
    """``config`` with ``overrides`` (section -> field -> value) applied, every one validated.

    Sections (:data:`OVERRIDE_SECTIONS`): ``env`` (:class:`~reftraj.env.EnvConfig` but its
    ``reward``, ``curriculum``, ``plant`` and ``max_steps``), ``reward``, ``curriculum``, ``td3``
    (the learner options, checked against :class:`~reftraj.learners.td3_config.TD3Config`) and
    ``train`` (:class:`~reftraj.learners.train.TrainConfig` but ``env`` and
    ``learner_options``).

    Raises:
        ConfigError: an unknown section or field (the message lists the valid ones), or a bad
            value; the message starts with ``source`` and names the dotted key.
    """
    if not isinstance(overrides, Mapping):
        raise ConfigError(
            f"{source}: training overrides must be a table of sections, got {shown(overrides)}",
            input="training",
            value=overrides,
        )
    sections = _override_sections()
    cfg = config
    for section, values in overrides.items():
        spec = sections.get(section)
        if spec is None:
            raise ConfigError(
                f"{source}: unknown training section 'training.{section}'; valid sections are "
                f"{', '.join(OVERRIDE_SECTIONS)}",
                input=f"training.{section}",
                value=section,
            )
        cls, left_out, put = spec
        if not isinstance(values, Mapping):
            raise ConfigError(
                f"{source}: training.{section} must be a table of field = value, got "
                f"{shown(values)}",
                input=f"training.{section}",
                value=values,
            )
        valid = _valid_fields(cls, left_out)
        hints = get_type_hints(cls)
        checked: dict[str, Any] = {}
        for name, value in values.items():
            key = f"training.{section}.{name}"
            if name not in valid:
                instead = _WHERE_INSTEAD.get(f"{section}.{name}")
                hint = f" (set it with {instead})" if instead else ""
                raise ConfigError(
                    f"{source}: unknown field {key!r}{hint}; valid fields of training.{section} "
                    f"are {', '.join(valid)}",
                    input=key,
                    value=name,
                )
            try:
                checked[name] = _coerce(hints[name], value, key)
            except ConfigError as exc:
                raise ConfigError(f"{source}: {exc}", input=key, value=value) from None
        if not checked:
            continue
        try:
            if section == "td3":
                current = {k: v for k, v in cfg.learner_options.items() if k in valid}
                cls(**{**current, **checked})  # validates
                new: Any = {**cfg.learner_options, **checked}
            else:
                new = replace(_current(cfg, section), **checked)
        except (ConfigError, TypeError, ValueError) as exc:
            bad = str(getattr(exc, "input", None) or "")
            key = f"training.{section}.{bad}" if bad in checked else f"training.{section}"
            raise ConfigError(
                f"{source}: {key}: {exc}", input=key, value=checked.get(bad)
            ) from None
        cfg = put(cfg, new)
    return cfg


def parse_override_items(
    items: Sequence[str], *, source: str = "--set"
) -> dict[str, dict[str, Any]]:
    """Command-line ``SECTION.FIELD=VALUE`` items as overrides for :func:`apply_overrides`.

    ``VALUE`` is a TOML value (``0.98``, ``4``, ``true``, ``"reference"``, ``[1, 2]``); a bare
    word that is not one (``reference``) is taken as a string. The items are only parsed here:
    :func:`apply_overrides` checks the sections, fields and values.

    Example: ``["td3.gamma=0.98", "env.action_repeat=4"]`` gives
    ``{"td3": {"gamma": 0.98}, "env": {"action_repeat": 4}}``.

    Raises:
        ConfigError: an item is not ``SECTION.FIELD=VALUE`` (named, with ``source``).
    """
    out: dict[str, dict[str, Any]] = {}
    for item in items:
        key, sep, text = str(item).partition("=")
        section, dot, name = key.strip().partition(".")
        if not (sep and dot and section and name.strip()):
            raise ConfigError(
                f"{source}: expected SECTION.FIELD=VALUE (e.g. td3.gamma=0.98), got {item!r}",
                input=source,
                value=item,
            )
        try:
            value: Any = tomllib.loads(f"v = {text.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            value = text.strip()
        out.setdefault(section, {})[name.strip()] = value
    return out
