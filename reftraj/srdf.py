"""Find the self-collision pairs to disable, as MoveIt's Setup Assistant does, and write an SRDF.

Sample the joint space uniformly; a pair of links is disabled when the links are adjacent (one
joint apart), when they touch in every sample ("Always") or in none ("Never"). The result is
written as ``<disable_collisions link1= link2= reason=/>`` entries that :meth:`Robot.from_urdf`
reads back.

A pair that never touched in the samples may still touch in a rare configuration; raise
``n_samples`` for more certainty (the MELFA's SRDF used 20,000).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np
import pinocchio as pin

from reftraj._io import atomic_write_text
from reftraj.errors import ConfigError
from reftraj.robot import Robot

__all__ = ["SelfCollisionReport", "self_collision_report", "srdf_text", "write_srdf"]


@dataclass(frozen=True)
class SelfCollisionReport:
    """Contact statistics of every link pair over random configurations.

    Attributes:
        fractions: (link_a, link_b) -> fraction of samples in which the pair touched.
        adjacent: the pairs of links one joint apart.
        n_samples: number of configurations sampled.
    """

    fractions: dict[tuple[str, str], float]
    adjacent: frozenset[tuple[str, str]]
    n_samples: int

    @property
    def disabled(self) -> dict[tuple[str, str], str]:
        """Pairs to disable -> reason ("Adjacent", "Always" or "Never")."""
        out: dict[tuple[str, str], str] = {}
        for pair, frac in sorted(self.fractions.items()):
            if pair in self.adjacent:
                out[pair] = "Adjacent"
            elif frac >= 1.0:
                out[pair] = "Always"
            elif frac <= 0.0:
                out[pair] = "Never"
        return out


def _link(robot: Robot, geom_index: int) -> str:
    obj = robot.collision_model.geometryObjects[geom_index]
    return str(robot.model.frames[obj.parentFrame].name)


def self_collision_report(
    robot: Robot, rng: np.random.Generator, n_samples: int = 20000
) -> SelfCollisionReport:
    """Sample ``n_samples`` configurations and count contacts of every candidate pair.

    Uses every pair of geometries on different joints, whatever the robot's SRDF disabled.
    """
    if n_samples < 1:
        raise ConfigError(f"n_samples must be >= 1, got {n_samples}", input="n_samples")
    model = robot.model
    gm = robot.collision_model.copy()
    gm.removeAllCollisionPairs()
    gm.addAllCollisionPairs()
    gd = pin.GeometryData(gm)
    data = model.createData()
    counts = np.zeros(len(gm.collisionPairs))
    for q in robot.random_configurations(rng, n_samples):
        pin.computeCollisions(model, data, gm, gd, q, False)
        counts += [r.isCollision() for r in gd.collisionResults]
    fractions: dict[tuple[str, str], float] = {}
    adjacent = set()
    for k, cp in enumerate(gm.collisionPairs):
        a, b = _link(robot, cp.first), _link(robot, cp.second)
        if a == b:
            continue
        pair = (min(a, b), max(a, b))
        fractions[pair] = max(fractions.get(pair, 0.0), counts[k] / n_samples)
        ja = gm.geometryObjects[cp.first].parentJoint
        jb = gm.geometryObjects[cp.second].parentJoint
        if model.parents[ja] == jb or model.parents[jb] == ja:
            adjacent.add(pair)
    return SelfCollisionReport(fractions, frozenset(adjacent), n_samples)


def srdf_text(robot_name: str, disabled: dict[tuple[str, str], str]) -> str:
    """SRDF text with one ``disable_collisions`` element per pair."""
    lines = ['<?xml version="1.0"?>', f"<robot name={quoteattr(robot_name)}>"]
    for (a, b), reason in disabled.items():
        lines.append(
            f"  <disable_collisions link1={quoteattr(a)} link2={quoteattr(b)} "
            f"reason={quoteattr(reason)}/>"
        )
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


def write_srdf(path: str | Path, robot_name: str, disabled: dict[tuple[str, str], str]) -> None:
    """Write :func:`srdf_text` to ``path`` atomically."""
    atomic_write_text(path, srdf_text(robot_name, disabled))
