"""Every tutorial in docs/tutorials runs to the end in quick mode and prints what it should.

The runs go through ``docs/_tutorials.py`` (the docs build renders the same runs) into a cache
folder of this pytest session, so ``tests/test_docs.py``'s site build reuses them instead of
running every tutorial twice.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "docs"))
import _tutorials  # docs/_tutorials.py  # noqa: E402

TUTORIALS = _tutorials.tutorials()

#: What each tutorial must print in quick mode (regular expressions, searched line by line).
EXPECTED: dict[str, list[str]] = {
    "01_core": [
        r"^in collision: False\s+clearance \[m\]: 0\.\d+$",
        r"^random configurations in collision: \d+ of 1000$",
        r"straight line free: False$",
        r"^bad command refused: ",
    ],
    "02_baselines": [
        r"^reference: \d+ waypoints, [\d.]+ rad",
        r"^Ruckig \(blend\): 0\.\d+ s",
        r"^PID hands over at step \d+: time to rest 0\.\d+ s$",
        r"^\| bookshelf-2 \| rrt-pid \| acceleration \| yes \|",
        r"^\| bookshelf-2 \| rrt-ruckig-blend \| acceleration \| yes \|",
        r"^OK \(acceleration plant\): rest at goal",
    ],
    "03_custom_learner": [
        r"^\d+ episodes, best return -?[\d.]+$",
        r"^greedy evaluation: \{",
        r"^reached: (True|False), max acceleration \d+ rad/s\^2$",
    ],
    "04_training": [
        r"^stopped at step 1\d\d\d; checkpoint: ",
        r"^finished at step \d{4}; \d+ episodes$",
        r"^\| bookshelf-1 \| rrt-ruckig-blend \| acceleration \| yes \|",
        r"^The trained policy is (verified: at rest at the goal after|NOT verified: it )",
    ],
    "05_goals": [
        r"^[1-3] of 3 targets became goals$",
        r"^  target offset from the goal TCP \[mm\]: \[ *-?\d+\. +-?\d+\. +-?0\.\]$",
        r"^observation: \(18,\) - its last 6 entries are the goal$",
        r"^episode goal index: 1$",
        r"^training goals: reached \d/\d, verified \d/\d$",
        r"^test goals: reached \d/\d, verified \d/\d$",
    ],
    "06_optimum": [
        r"^optimal: 0\.3045 s to rest \(bound motion line\); at the bound: True$",
        r"^NLP: 0\.3\d{3} s to rest \(rrt-ruckig-blend seed \d, optimized\); verified starts \d$",
        r"^obstacle-free rest-to-rest bound: 0\.3045 s; optimum / bound = 1\.0\d\d$",
        r"^\| bookshelf-1 \| optimal \| acceleration \| yes \|",
        r"^rrt-ruckig-blend: 1\.\d\d x the optimum$",
    ],
    "07_visualize": [
        r"^rrt-ruckig-blend: 0\.\d{4} s, verified$",
        r"^optimal: 0\.\d{4} s, verified$",
        r"^joint_profiles\.png: 18 panels$",
        r"^learning_curves\.png: \['greedy policy verified \(fraction\)', 'greedy time to rest",
        r"^frontier\.png: acceleration cap",
        r"^image: \(360, 480, 3\) uint8 - differs at the goal: True$",
        r"^replay\.html: \d\.\d MB, opens offline in any browser$",
    ],
    "08_benchmarks": [
        r"^\$ python benchmarks/learning\.py --seeds 0 --budget 2000 ",
        r"^seed 0: \d+ steps in [\d.]+ s$",
        r"^  rrt-ruckig-blend: verified, 0\.3570 s to rest$",
        r"^  cap 1\.0: bound +0\.3045 s$",
        r"^committed: 5 runs, made by `benchmarks/learning\.py",
        r"^\['frontier_bookshelf-1\.jsonl', 'frontier_bookshelf-1\.md', 'learning_",
    ],
    "09_sb3": [
        r"^SB3 TD3, 400 steps: greedy episode reached the goal (True|False), collided "
        r"(True|False), \d+ steps$",
        r"^SB3 TD3 \+ HER, 400 steps: greedy episode reached the goal (True|False), ",
        r"^dict observation keys: \['achieved_goal', 'desired_goal', 'observation'\] goal "
        r"shape \(6,\)$",
    ],
    "10_own_problem": [
        r"^task ur5-crate: robot ur5, obstacles \['crate', 'table'\]$",
        r"^crate at \[0\.45, -0\.3, 0\.15\] \(the cell turned -90 deg\)$",
        r"^allowed pairs: \(\('base_link', 'table'\),\)$",
        r"^goal tcp \[m\]: \[0\.35, 0\.35, 0\.25\]; start valid: True$",
        r"^\| ur5-crate \| rrt-ruckig-blend \| acceleration \| yes \|",
        r"^episode length: \d+ steps \(auto\); task file sha256 [0-9a-f]{12}\.\.\. recorded",
        r"^OK: Ruckig's motion is verified, 0\.\d{3} s to rest$",
    ],
}

#: The files each tutorial saves in its working folder (shown on its docs page).
SAVED = {
    "07_visualize": {
        "frontier.png",
        "joint_profiles.png",
        "learning_curves.png",
        "replay.html",
        "start_and_goal.png",
    },
}


@pytest.fixture(scope="session")
def tutorial_cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """This session's cache of tutorial runs (shared with tests/test_docs.py)."""
    return tmp_path_factory.getbasetemp() / "tutorial-cache"


@pytest.mark.parametrize("script", TUTORIALS, ids=[p.stem for p in TUTORIALS])
def test_tutorial_runs_and_prints(script: Path, tutorial_cache: Path) -> None:
    if script.stem == "09_sb3":
        pytest.importorskip("stable_baselines3", reason="the SB3 tutorial needs stable-baselines3")
    run = _tutorials.run_tutorial(script, tutorial_cache)
    run.check()
    lines = run.stdout.splitlines()
    missing = [pat for pat in EXPECTED[script.stem] if not any(re.search(pat, ln) for ln in lines)]
    assert not missing, f"{script.name} did not print {missing}; it printed:\n{run.stdout}"
    saved = {p.name for p in run.artifacts}
    assert saved == SAVED.get(script.stem, set()), saved
    for p in run.artifacts:
        assert p.stat().st_size > 1000, p


def test_every_tutorial_has_expectations() -> None:
    assert [p.stem for p in TUTORIALS] == sorted(EXPECTED), "add EXPECTED lines for new tutorials"
