"""Allowed-collision pairs: names of robot links and obstacles resolved to geometry indices.

An allowed pair is two names whose geometries are never checked against each other: a robot
link and an obstacle (a mounting table touching the base), or two robot links (a gripper whose
fingers touch its palm). A robot link is the frame a collision geometry is attached to (the
URDF link, e.g. ``"base_link"``); the name of a single collision geometry (``"base_link_0"``)
is accepted as well. Obstacles are named as in the scene. Obstacle-obstacle pairs are never
checked, so naming two obstacles is an error, as is a name that is both a link and an
obstacle (rename the obstacle).

Normalised pairs are ``(link, obstacle)`` or ``(link_a, link_b)`` with ``link_a < link_b``,
sorted and without repeats.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from reftraj.errors import ConfigError

__all__ = ["AllowedPairs", "resolve_allowed"]


@dataclass(frozen=True)
class AllowedPairs:
    """The allowed pairs of one checker, by name and by geometry index.

    Attributes:
        names: the normalised pairs (module docstring), sorted.
        indices: every unordered pair ``frozenset({i, j})`` of geometry indices (robot
            geometries first, then the obstacles in scene order) the names allow.
    """

    names: tuple[tuple[str, str], ...]
    indices: frozenset[frozenset[int]]

    def allows(self, i: int, j: int) -> bool:
        """Whether the geometries ``i`` and ``j`` may touch."""
        return frozenset((i, j)) in self.indices


def _listing(names: Iterable[str]) -> str:
    return ", ".join(repr(n) for n in sorted(names)) or "(none)"


def resolve_allowed(
    pairs: Sequence[Sequence[str]],
    links: Sequence[str],
    geometries: Sequence[str],
    obstacles: Sequence[str],
) -> AllowedPairs:
    """Validate and resolve allowed pairs.

    Args:
        pairs: pairs of names, each a link or geometry name and a link, geometry or obstacle
            name.
        links: per robot geometry (index order), the name of the frame it is attached to.
        geometries: per robot geometry, its name.
        obstacles: per obstacle (scene order), its name; obstacle ``k`` has geometry index
            ``len(links) + k``.

    Raises:
        ConfigError: a pair that is not two strings, an unknown or ambiguous name, a pair of two
            obstacles or a link with itself; the message lists the valid names.
    """
    n_robot = len(links)
    robot: dict[str, set[int]] = {}
    for i, link in enumerate(links):
        robot.setdefault(link, set()).add(i)
    for i, geom in enumerate(geometries):
        robot.setdefault(geom, set()).add(i)
    obstacle = {name: n_robot + k for k, name in enumerate(obstacles)}
    valid = (
        f"robot links: {_listing(set(links))}; obstacles: {_listing(obstacles)} "
        "(a collision geometry's own name is accepted for a robot link)"
    )
    if isinstance(pairs, str | bytes):
        raise ConfigError(
            f"allowed must be a sequence of (name, name) pairs, got the string {pairs!r}",
            input="allowed",
            value=pairs,
        )
    names: set[tuple[str, str]] = set()
    indices: set[frozenset[int]] = set()
    for pair in pairs:
        if (
            isinstance(pair, str | bytes)
            or not isinstance(pair, Sequence)
            or len(pair) != 2
            or not all(isinstance(x, str) for x in pair)
        ):
            raise ConfigError(
                f"each allowed pair must be two names (strings), got {pair!r}",
                input="allowed",
                value=pair,
            )
        a, b = pair
        for x in (a, b):
            if x not in robot and x not in obstacle:
                raise ConfigError(
                    f"allowed pair {tuple(pair)!r}: {x!r} is neither a robot link nor an "
                    f"obstacle; valid names are {valid}",
                    input="allowed",
                    value=x,
                )
            if x in robot and x in obstacle:
                raise ConfigError(
                    f"allowed pair {tuple(pair)!r}: {x!r} names both a robot link and an "
                    "obstacle; rename the obstacle",
                    input="allowed",
                    value=x,
                )
        if a in obstacle and b in obstacle:
            raise ConfigError(
                f"allowed pair {tuple(pair)!r} names two obstacles; obstacle pairs are never "
                f"checked, a pair needs a robot link: {valid}",
                input="allowed",
                value=tuple(pair),
            )
        if a == b:
            raise ConfigError(
                f"allowed pair {tuple(pair)!r} names the same link twice",
                input="allowed",
                value=tuple(pair),
            )
        if a in obstacle:
            a, b = b, a
        if b in obstacle:
            names.add((a, b))
            indices.update(frozenset((i, obstacle[b])) for i in robot[a])
        else:
            names.add((min(a, b), max(a, b)))
            indices.update(frozenset((i, j)) for i in robot[a] for j in robot[b] if i != j)
    return AllowedPairs(tuple(sorted(names)), frozenset(indices))
