"""Suite files: the TOML description of a benchmark suite's grid, read and checked.

A suite file (``benchmarks/suites/<name>.toml``) names the kind of cell it runs, the number of
seeds, the grid (each key a list: the grid is their product with the seeds), the settings every
cell gets (budgets, sample counts) and a ``[quick]`` table whose ``seeds``, ``[quick.grid]`` and
``[quick.settings]`` replace the full values for ``--quick``::

    kind = "methods"
    description = "The paper's Table I on the fair yardstick"
    seeds = 5

    [grid]
    tasks = ["bookshelf-1", "bookshelf-2"]
    methods = ["rrt-ruckig-blend", "rl"]
    plants = ["acceleration", "velocity"]

    [settings]
    train_steps = 300000

    [quick]
    seeds = 1
    [quick.grid]
    tasks = ["bookshelf-1"]
    [quick.settings]
    train_steps = 200

Every key is checked: an unknown key, a grid value that is not a non-empty list, or a setting
of the wrong type is a :class:`~reftraj.errors.ConfigError` naming the file and the key.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from reftraj._io import read_toml
from reftraj.errors import ConfigError

__all__ = ["KINDS", "SUITES_DIR", "SuiteConfig", "find_suite", "load_suite"]

#: The folder of the shipped suite files (in a source checkout).
SUITES_DIR = Path(__file__).resolve().parents[3] / "benchmarks" / "suites"

_TOP = {"kind", "description", "seeds", "grid", "settings", "quick"}
_QUICK = {"seeds", "grid", "settings"}

#: kind -> (grid keys, the grid keys that must be given, settings with their defaults).
KINDS: dict[str, tuple[frozenset[str], frozenset[str], dict[str, Any]]] = {
    "methods": (
        frozenset({"tasks", "methods", "plants"}),
        frozenset({"tasks", "methods", "plants"}),
        {"train_steps": 300_000, "max_time": 0.0, "eval_every": 10_000, "max_steps": 1000},
    ),
    "learning": (
        frozenset({"tasks", "variants"}),
        frozenset({"tasks", "variants"}),
        {"train_steps": 300_000, "max_time": 0.0, "eval_every": 10_000, "plant": "acceleration"},
    ),
    "profiles": (
        frozenset({"tasks", "methods"}),
        frozenset({"tasks", "methods"}),
        {"train_steps": 300_000, "max_time": 0.0, "eval_every": 10_000, "plant": "acceleration"},
    ),
    "generalization": (
        frozenset({"cases"}),
        frozenset({"cases"}),
        {
            "task": "bookshelf-2",
            "n_test": 50,
            "train_steps": 300_000,
            "max_time": 0.0,
            "eval_every": 10_000,
            "plant": "acceleration",
        },
    ),
    "frontier": (
        frozenset({"tasks", "methods", "caps"}),
        frozenset({"tasks", "methods", "caps"}),
        {"train_steps": 300_000, "max_time": 0.0, "eval_every": 10_000},
    ),
    "perf": (
        frozenset({"measures"}),
        frozenset({"measures"}),
        {"n": 20_000, "repeats": 5, "plans": 20, "update_steps": 200, "env_steps": 20_000},
    ),
}


@dataclass(frozen=True)
class SuiteConfig:
    """A suite as a run uses it (the full or the quick values).

    Attributes:
        name: the suite's name (its file's stem).
        kind: which cell function runs its cells (a key of :data:`KINDS`).
        description: one line.
        seeds: seeds 0 .. seeds - 1 of every grid point.
        grid: grid key -> its values (the cells are their product with the seeds).
        settings: what every cell gets (the kind's defaults, then the file's values).
        quick: whether these are the ``[quick]`` values.
        source: the suite file.
    """

    name: str
    kind: str
    description: str
    seeds: int
    grid: dict[str, list[Any]]
    settings: dict[str, Any]
    quick: bool = False
    source: str = ""
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """What the run folder's ``run.json`` records (and a resume compares)."""
        return {
            "name": self.name,
            "kind": self.kind,
            "seeds": self.seeds,
            "grid": self.grid,
            "settings": self.settings,
            "quick": self.quick,
        }


def find_suite(name: str) -> Path:
    """The suite file of ``name``: a path to a ``.toml`` file, or a shipped suite's name."""
    p = Path(name)
    if p.suffix == ".toml":
        if not p.is_file():
            raise ConfigError(f"suite file {p} does not exist", input="suite", value=name)
        return p
    cand = SUITES_DIR / f"{name}.toml"
    if cand.is_file():
        return cand
    known = sorted(q.stem for q in SUITES_DIR.glob("*.toml")) if SUITES_DIR.is_dir() else []
    raise ConfigError(
        f"unknown suite {name!r}: expected one of {known} (files in {SUITES_DIR}) or the path of "
        "a .toml suite file",
        input="suite",
        value=name,
    )


def _unknown(keys: Any, allowed: set[str] | frozenset[str], where: str, path: Path) -> None:
    bad = sorted(set(keys) - set(allowed))
    if bad:
        raise ConfigError(
            f"suite file {path}: unknown key(s) {bad} in {where}; expected some of "
            f"{sorted(allowed)}",
            input=f"{where}.{bad[0]}" if where != "the top level" else bad[0],
        )


def _seeds(value: Any, where: str, path: Path) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ConfigError(
            f"suite file {path}: {where} must be an integer >= 1, got {value!r}", input=where
        )
    return value


def _grid(raw: Any, kind: str, where: str, path: Path) -> dict[str, list[Any]]:
    keys, _, _ = KINDS[kind]
    if not isinstance(raw, dict):
        raise ConfigError(f"suite file {path}: [{where}] must be a table", input=where)
    _unknown(raw, keys, f"[{where}]", path)
    out = {}
    for k, v in raw.items():
        if not isinstance(v, list) or not v:
            raise ConfigError(
                f"suite file {path}: {where}.{k} must be a non-empty list, got {v!r}",
                input=f"{where}.{k}",
            )
        out[k] = list(v)
    return out


def _settings(raw: Any, kind: str, where: str, path: Path) -> dict[str, Any]:
    _, _, defaults = KINDS[kind]
    if not isinstance(raw, dict):
        raise ConfigError(f"suite file {path}: [{where}] must be a table", input=where)
    _unknown(raw, set(defaults), f"[{where}]", path)
    out = {}
    for k, v in raw.items():
        d = defaults[k]
        ok = (
            isinstance(v, str)
            if isinstance(d, str)
            else not isinstance(v, bool) and isinstance(v, int | float)
        )
        if isinstance(d, int) and not isinstance(d, bool) and not isinstance(d, float):
            ok = ok and isinstance(v, int)
        if not ok or (not isinstance(v, str) and v < 0):
            raise ConfigError(
                f"suite file {path}: {where}.{k} must be a {type(d).__name__}"
                f"{'' if isinstance(d, str) else ' >= 0'}, got {v!r}",
                input=f"{where}.{k}",
            )
        out[k] = v
    return out


def load_suite(name: str | Path, quick: bool = False, seeds: int | None = None) -> SuiteConfig:
    """Read and check a suite file; the ``[quick]`` values with ``quick``.

    Args:
        name: a shipped suite's name (``table1``) or the path of a suite file.
        quick: use the file's ``[quick]`` values where it gives them.
        seeds: replace the number of seeds (``--seeds``).

    Raises:
        ConfigError: the file is missing, not TOML, or a key is unknown, missing or of the wrong
            type (the message names the file and the key).
    """
    path = find_suite(str(name))
    raw = read_toml(path, what="suite file")
    _unknown(raw, _TOP, "the top level", path)
    kind = raw.get("kind")
    if kind not in KINDS:
        raise ConfigError(
            f"suite file {path}: kind must be one of {sorted(KINDS)}, got {kind!r}", input="kind"
        )
    grid = _grid(raw.get("grid", {}), kind, "grid", path)
    missing = sorted(KINDS[kind][1] - set(grid))
    if missing:
        raise ConfigError(
            f"suite file {path}: [grid] lacks {missing} (a {kind!r} suite needs them)",
            input=f"grid.{missing[0]}",
        )
    settings = {**KINDS[kind][2], **_settings(raw.get("settings", {}), kind, "settings", path)}
    n_seeds = _seeds(raw.get("seeds", 1), "seeds", path)
    q = raw.get("quick", {})
    if not isinstance(q, dict):
        raise ConfigError(f"suite file {path}: [quick] must be a table", input="quick")
    _unknown(q, _QUICK, "[quick]", path)
    qgrid = _grid(q.get("grid", {}), kind, "quick.grid", path)
    qsettings = _settings(q.get("settings", {}), kind, "quick.settings", path)
    qseeds = _seeds(q.get("seeds", n_seeds), "quick.seeds", path)
    if quick:
        grid, settings, n_seeds = {**grid, **qgrid}, {**settings, **qsettings}, qseeds
    if seeds is not None:
        n_seeds = _seeds(seeds, "--seeds", path)
    description = raw.get("description", "")
    if not isinstance(description, str):
        raise ConfigError(f"suite file {path}: description must be a string", input="description")
    return SuiteConfig(path.stem, kind, description, n_seeds, grid, settings, quick, str(path))
