"""Self-collision pair report and SRDF writing."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from reftraj import ConfigError, Robot
from reftraj.srdf import self_collision_report, srdf_text, write_srdf

ROBOTS = Path(__file__).resolve().parents[1] / "robots" / "melfa_rv4frl"


@pytest.fixture(scope="module")
def report():
    robot = Robot.load("melfa_rv4frl")
    return robot, self_collision_report(robot, np.random.default_rng(0), n_samples=3000)


def test_bundled_srdf_matches_sampling(report) -> None:
    robot, rep = report
    # the shipped SRDF was made with 20,000 samples; 3,000 must agree on Adjacent/Always and
    # may only find fewer "touching" pairs, i.e. every shipped pair is still disabled here
    disabled = rep.disabled
    assert set(robot.disabled_pairs) <= set(disabled)
    for pair, reason in disabled.items():
        if reason == "Adjacent":
            assert pair in robot.disabled_pairs


def test_adjacency_and_fractions(report) -> None:
    _, rep = report
    assert ("link1", "link2") in rep.adjacent
    assert ("base_link", "link4") not in rep.adjacent
    assert rep.fractions[("link2", "link4")] == 1.0  # upper arm and forearm overlap at the elbow
    assert 0.0 < rep.fractions[("base_link", "link5")] < 1.0  # the wrist can hit the base


def test_srdf_round_trip(tmp_path: Path, report) -> None:
    robot, rep = report
    out = tmp_path / "arm.srdf"
    write_srdf(out, robot.name, rep.disabled)
    again = Robot.from_urdf(ROBOTS / "rv4frl.urdf", srdf=out, cylinders_as_capsules=True)
    assert set(again.disabled_pairs) == set(rep.disabled)
    assert len(again.collision_model.collisionPairs) == len(robot.collision_model.collisionPairs)
    assert 'reason="Adjacent"' in srdf_text("x", rep.disabled)


def test_bad_sample_count() -> None:
    with pytest.raises(ConfigError, match="n_samples"):
        self_collision_report(Robot.load("melfa_rv4frl"), np.random.default_rng(0), n_samples=0)
