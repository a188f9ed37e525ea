"""A YAML loader with the YAML 1.2 core schema's numbers and booleans, as MoveIt reads them."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml

try:  # libyaml's parser: ~5x faster on large scenes; the schema below is Python either way
    from yaml import CSafeLoader as _SafeLoader
except ImportError:  # PyYAML built without libyaml
    from yaml import SafeLoader as _SafeLoader

from reftraj.errors import SceneError
from reftraj.scene.values import YAML12_FLOAT

_INT, _FLOAT, _BOOL = (f"tag:yaml.org,2002:{t}" for t in ("int", "float", "bool"))
# PyYAML matches a resolver at the start only: each pattern is anchored at the end.
_YAML_INT = re.compile(r"(?:[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+)$")


class Yaml12Loader(_SafeLoader):
    """``yaml.SafeLoader`` with the YAML 1.2 core schema's numbers and booleans.

    As MoveIt's yaml-cpp reads them: ``1e-1`` is a float (YAML 1.1 makes it a string), ``010`` is
    ten (not octal eight), ``yes``/``no``/``on``/``off`` are strings; a key given twice in a mapping
    is an error (PyYAML keeps the last one silently).
    """

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: set[Any] = set()
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue
            key = self.construct_object(key_node, deep=True)
            try:
                dup = key in seen
                seen.add(key)
            except TypeError:  # unhashable: the base class reports it
                continue
            if dup:
                raise yaml.constructor.ConstructorError(
                    "while constructing a mapping",
                    node.start_mark,
                    f"found the key {key!r} twice",
                    key_node.start_mark,
                )
        return super().construct_mapping(node, deep)


def _yaml12_int(loader: yaml.SafeLoader, node: yaml.ScalarNode) -> int:
    text = str(loader.construct_scalar(node))
    sign, digits = (-1, text[1:]) if text[0] == "-" else (1, text.lstrip("+"))
    base = {"0o": 8, "0x": 16}.get(digits[:2], 10)
    return sign * int(digits[2:] if base != 10 else digits, base)


Yaml12Loader.yaml_implicit_resolvers = {
    first: [(tag, rx) for tag, rx in resolvers if tag not in (_INT, _FLOAT, _BOOL)]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
Yaml12Loader.add_implicit_resolver(
    _BOOL, re.compile(r"(?:true|True|TRUE|false|False|FALSE)$"), list("tTfF")
)
Yaml12Loader.add_implicit_resolver(_INT, _YAML_INT, list("-+0123456789"))
Yaml12Loader.add_implicit_resolver(_FLOAT, YAML12_FLOAT, list("-+0123456789."))
Yaml12Loader.add_constructor(_INT, _yaml12_int)


def read_yaml12(path: Path) -> Any:
    """The parsed YAML file at ``path``; SceneError naming it if it is missing or malformed."""
    if not path.is_file():
        raise SceneError(f"scene file {path} does not exist", input=str(path))
    try:
        return yaml.load(path.read_text(encoding="utf-8"), Loader=Yaml12Loader)
    except (yaml.YAMLError, UnicodeDecodeError, RecursionError) as exc:
        raise SceneError(f"scene file {path} is not valid YAML: {exc}", input=str(path)) from exc
    except OSError as exc:
        raise SceneError(f"scene file {path} cannot be read: {exc}", input=str(path)) from exc


class _Yaml12Dumper(yaml.SafeDumper):
    """``yaml.SafeDumper`` quoting every string a YAML 1.2 reader takes for another type.

    PyYAML's YAML 1.1 rules leave ``1e-1`` or ``0o17`` bare, which MoveIt (and
    :class:`Yaml12Loader`) read as numbers.
    """


_RESOLVER = Yaml12Loader("")


def _represent_str(dumper: yaml.SafeDumper, value: str) -> yaml.ScalarNode:
    tag = _RESOLVER.resolve(yaml.ScalarNode, value, (True, False))
    style = '"' if tag != "tag:yaml.org,2002:str" else None
    return dumper.represent_scalar("tag:yaml.org,2002:str", value, style=style)


_Yaml12Dumper.add_representer(str, _represent_str)


def dump_yaml12(data: Any) -> str:
    """``data`` as block YAML (leaf lists and maps in flow style) that YAML 1.2 reads back."""
    return yaml.dump(
        data, Dumper=_Yaml12Dumper, sort_keys=False, default_flow_style=None, width=100
    )
