"""The training loop's side of the episodes: where each starts, the curriculum, the references.

:class:`~reftraj.env.ReachEnv` is episode-stateless; what changes from one episode to the next
while training belongs to :class:`EpisodeSchedule`, which the loop
(:func:`~reftraj.learners.train.train`) holds and checkpoints:

* its random generator draws each episode's goal, whether it starts on the reference (with
  probability ``p_reset``) and where (the same draws, in the same order, as the env's own
  ``reset`` makes: a run seeded ``s`` is the run the env seeded ``s`` would give);
* the :class:`~reftraj.env.Curriculum` counts the goals reached and gives the goal radius and
  the collision and acceleration weights of the next episode;
* the reference of each goal, replaced by a better episode's path (self-imitation of paths,
  :func:`should_update_reference`), with the record of the episode it came from.

All of it reaches the env through ``reset(options=...)`` (:meth:`EpisodeSchedule.options`),
so a wrapped env (``gymnasium.make``, ``TimeLimit``, ``RecordEpisodeStatistics``) trains the
same as the bare one.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from gymnasium.utils.seeding import np_random

from reftraj.env.curriculum import Curriculum
from reftraj.env.reach import ReachEnv
from reftraj.errors import CheckpointError, ConfigError
from reftraj.learners._state import check_state
from reftraj.learners.protocol import Episode
from reftraj.planning.path import Path

__all__ = ["EpisodeSchedule", "ReferenceRecord", "should_update_reference"]


@dataclass(frozen=True)
class ReferenceRecord:
    """The episode the current reference came from.

    Steps, return, and the goal radius then in force (None: the planner's path, which any clean
    episode may replace).
    """

    steps: int | None = None
    episode_return: float = -math.inf
    radius: float = math.inf


def should_update_reference(episode: Episode, record: ReferenceRecord, radius: float) -> bool:
    """Whether the episode's path should replace the reference (the paper's rule).

    The paper's rule: replace the reference by the episode's path when the episode started at
    the task's start, reached the goal without collision, took fewer steps and earned a higher
    return than the reference's episode.

    Returns earned under a larger goal radius (earlier in the curriculum) are not comparable: an
    episode that reached a tighter goal region than the record's replaces it when clean.
    """
    if not (episode.from_start and episode.clean_success):
        return False
    if record.steps is None or radius < record.radius:
        return True
    return episode.length < record.steps and episode.episode_return > record.episode_return


class EpisodeSchedule:
    """What the training loop decides per episode, and carries from one to the next.

    Args:
        env: the training env (its goals, its references given at construction, and its
            settings: ``p_reset``, the curriculum, ``training``, the reward weights).
        seed: seed of the generator of the episodes' starts (the run's seed).
        update_reference: replace references by better episodes (self-imitation of paths).

    Attributes:
        curriculum: the goals reached and the values that follow from them.
        references: the reference of each goal now, as the env uses it (ending at the goal).
        records: the episode each reference came from.
        rng: the generator of the starts.
    """

    def __init__(self, env: ReachEnv, seed: int, update_reference: bool = True) -> None:
        self.env = env
        cfg = env.config
        self.p_reset = cfg.p_reset
        self.training = cfg.training
        self.reward = cfg.reward
        self.update_reference = update_reference
        self.curriculum = Curriculum(cfg.curriculum)
        self.references: list[Path] = [env.reference(k) for k in range(len(env.goals))]
        self.records = [ReferenceRecord() for _ in env.goals]
        self.rng: np.random.Generator = np_random(seed)[0]
        self._values = self.curriculum.options(self.reward, self.training)
        self._sub_goal = False  # the episode of the last options() heads for a point of the ref.
        self._partials: dict[int, tuple[Path, float, Path]] = {}

    @property
    def goal_radius(self) -> float:
        """The goal radius of the next episode [rad] (the curriculum's)."""
        return self._values["goal_radius"]

    @property
    def collision_weight(self) -> float:
        """The collision weight w3 of the next episode."""
        return self._values["collision_weight"]

    def options(self) -> dict[str, Any]:
        """The ``reset`` options of the next episode.

        Its goal, start (on the reference or not, and where), reference, goal radius and weights.
        Draws from :attr:`rng`.
        """
        rng = self.rng
        k = int(rng.integers(len(self.references)))
        u_reset = float(rng.random())
        u_point = float(rng.random())
        opts = {
            "goal_index": k,
            "from_reference": u_reset < self.p_reset,
            "reference_point": u_point,
            "reference": self.references[k],
            **self._values,
        }
        fraction = self.curriculum.goal_fraction if self.training else 1.0
        self._sub_goal = fraction < 1.0
        if self._sub_goal:  # the curriculum along the reference: a point of it, and the way there
            opts["reference"] = path = self._partial(k, fraction)
            opts["episode_goal"] = path.end
        return opts

    def _partial(self, k: int, fraction: float) -> Path:
        """The reference of goal ``k`` up to ``fraction`` of its arc length (memoised)."""
        ref = self.references[k]
        memo = self._partials.get(k)
        if memo is not None and memo[0] is ref and memo[1] == fraction:
            return memo[2]
        s = fraction * ref.length()
        cum = ref.cumulative_length()
        inner = ref.waypoints[1:][cum[1:] < s - 1e-9]
        path = Path(np.vstack([ref.start, inner, ref.interpolate(s)]))
        self._partials[k] = (ref, fraction, path)
        return path

    def end_episode(self, episode: Episode, info: dict[str, Any], count: bool = True) -> bool:
        """Count a goal reached and replace the reference when the episode is better.

        Count a goal reached, and replace the episode's reference by its path when it is
        better (:func:`should_update_reference`, with the goal radius now in force); returns
        whether it was replaced.

        Args:
            episode: the finished episode.
            info: the ``info`` of its last step (``episode_path`` when it terminated).
            count: False: the curriculum does not count it (a demonstration's episode).
        """
        sub_goal, self._sub_goal = self._sub_goal, False
        if self.training and count:
            self.curriculum.end_episode(episode.reached, episode.clean_success)
            self._values = self.curriculum.options(self.reward, self.training)
        k = episode.goal_index
        radius = self.goal_radius
        if sub_goal or not (  # an episode to a point of the reference never replaces it
            self.update_reference and should_update_reference(episode, self.records[k], radius)
        ):
            return False
        self.references[k] = self.env.prepare_reference(info["episode_path"], k)
        self.records[k] = ReferenceRecord(episode.length, episode.episode_return, radius)
        return True

    # ------------------------------------------------------------------ checkpoints
    def state_dict(self) -> dict[str, Any]:
        """What a checkpoint stores.

        The generator's state, the curriculum's, the references' waypoints and the records.
        """
        return {
            "rng": self.rng.bit_generator.state,
            "curriculum": self.curriculum.state_dict(),
            "references": [r.waypoints.copy() for r in self.references],
            "records": [asdict(r) for r in self.records],
        }

    def load_state_dict(self, state: Any, where: str = "train", key: str = "schedule") -> None:
        """Restore :meth:`state_dict` output.

        Everything is checked first (field types and shapes, the generator state, the curriculum
        count, each reference against the env, the records); a refusal changes nothing.

        Raises:
            CheckpointError: naming the bad field as ``{key}.<field>`` (``where``: the owner
                in the message).
        """
        n = self.env.robot.nq
        template = {
            "rng": np.random.Generator(np.random.PCG64()).bit_generator.state,
            "curriculum": self.curriculum.state_dict(),
            "references": [np.zeros((0, n)) for _ in self.references],
            "records": None,
        }
        check_state({key: state}, {key: template}, where, opaque=(f"{key}.records",))
        probe = Curriculum(self.curriculum.config)
        try:
            probe.load_state_dict(state["curriculum"])
        except CheckpointError as exc:
            name = f"{key}.curriculum"
            raise CheckpointError(f"{where} checkpoint key {name!r}: {exc}", input=name) from exc
        refs = []
        for k, wp in enumerate(state["references"]):
            try:
                refs.append(self.env.prepare_reference(Path(wp), k))
            except ConfigError as exc:
                name = f"{key}.references[{k}]"
                raise CheckpointError(
                    f"{where} checkpoint key {name!r} is not a valid reference: {exc}", input=name
                ) from exc
        records = _records(state["records"], len(self.references), where, f"{key}.records")
        rng = np.random.Generator(np.random.PCG64())
        rng.bit_generator.state = state["rng"]
        self.rng, self.curriculum, self.references, self.records = rng, probe, refs, records
        self._values = self.curriculum.options(self.reward, self.training)


def _records(value: Any, n_goals: int, where: str, key: str) -> list[ReferenceRecord]:
    """``value`` as the list of reference records, or a CheckpointError.

    ``value`` as the list of ``n_goals`` reference records, or a CheckpointError naming the
    bad one.
    """
    if not isinstance(value, list) or len(value) != n_goals:
        raise CheckpointError(
            f"{where} checkpoint key {key!r} must be a list of {n_goals} reference records, "
            f"got {type(value).__name__}",
            input=key,
        )
    out = []
    for i, r in enumerate(value):
        name = f"{key}[{i}]"
        if not isinstance(r, dict) or set(r) != {"steps", "episode_return", "radius"}:
            raise CheckpointError(
                f"{where} checkpoint key {name!r} must be a dict of steps, episode_return and "
                f"radius, got {r!r:.80}",
                input=name,
            )
        steps = r["steps"]
        if steps is not None and (
            isinstance(steps, bool) or not isinstance(steps, int | np.integer) or steps < 1
        ):
            raise CheckpointError(
                f"{where} checkpoint key '{name}.steps' must be None or an integer >= 1, got "
                f"{steps!r}",
                input=f"{name}.steps",
            )
        for field_name in ("episode_return", "radius"):
            v = r[field_name]
            if isinstance(v, bool) or not isinstance(v, int | float) or math.isnan(v):
                raise CheckpointError(
                    f"{where} checkpoint key '{name}.{field_name}' must be a number, got {v!r}",
                    input=f"{name}.{field_name}",
                )
        out.append(
            ReferenceRecord(None if steps is None else int(steps), r["episode_return"], r["radius"])
        )
    return out
