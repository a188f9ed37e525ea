"""The top-K episode buffers of the paper's self-imitation (behaviour-cloning) loss.

* :class:`TopKEpisodes` keeps the K best clean successes (reached the goal, never collided),
  ranked by return, for the behaviour-cloning loss of the paper (Ota et al. 2019, K = 5);
* :class:`GoalTopK` keeps one such buffer per training goal (K = 2) and is ready once 20% of
  its slots are filled.

Both sample ``(obs[t], action[t])`` pairs uniformly over the stored transitions from the
``numpy.random.Generator`` they are given; ``state_dict`` carries that generator's state, so a
restored buffer produces the same future samples. ``load_state_dict`` validates the whole dict
before changing anything and raises :class:`~reftraj.errors.CheckpointError` naming the key.
``offer`` checks every array entry of the episode.
"""

from __future__ import annotations

import bisect
import math
from typing import Any

import numpy as np

from reftraj.errors import CheckpointError, ConfigError
from reftraj.learners._state import (
    F32,
    I64,
    check_batch_size,
    check_float,
    check_generator,
    check_int,
    check_state,
)
from reftraj.learners.protocol import Episode

__all__ = ["GoalTopK", "TopKEpisodes"]


def _draw_rows(rng: np.random.Generator, n_rows: int, batch_size: int, what: str) -> I64:
    """``batch_size`` row indices in [0, n_rows), uniform with replacement."""
    if n_rows == 0:
        raise ConfigError(
            f"cannot sample from an empty {what} buffer; check `ready` first",
            input="batch_size",
            value=batch_size,
        )
    return rng.integers(0, n_rows, size=batch_size)


def _draw_pairs(
    rng: np.random.Generator, obs: F32, act: F32, batch_size: int, what: str
) -> tuple[F32, F32]:
    """``batch_size`` rows of ``(obs, act)`` drawn uniformly with replacement."""
    idx = _draw_rows(rng, obs.shape[0], batch_size, what)
    return obs.take(idx, axis=0), act.take(idx, axis=0)


class TopKEpisodes:
    """The K best clean successes, by return, for behaviour cloning (self-imitation).

    An offered episode is accepted if it reached the goal without any collision, has at least
    one transition, and either the buffer holds fewer than ``k`` episodes or its return beats
    the worst stored return (which it then replaces). Ties keep the older episode: an equal
    return is rejected, and among equally worst stored episodes the newest is replaced.

    Args:
        k: number of episodes kept (the paper uses 5).
        obs_dim: observation size.
        act_dim: action size.
        rng: the generator samples are drawn from.

    Raises:
        ConfigError: a size is not a positive integer or ``rng`` is not a Generator.
    """

    def __init__(self, k: int, obs_dim: int, act_dim: int, rng: np.random.Generator) -> None:
        self.k = check_int(k, "k")
        self.obs_dim = check_int(obs_dim, "obs_dim")
        self.act_dim = check_int(act_dim, "act_dim")
        self._rng = check_generator(rng)
        # Kept sorted best first; sort key (-return, age) so that ties put the older first.
        self._keys: list[tuple[float, int]] = []
        self._obs: list[F32] = []
        self._act: list[F32] = []
        self._counter = 0  # age stamp of the next accepted episode
        self._cache: tuple[F32, F32] | None = None

    def __len__(self) -> int:
        return len(self._keys)

    @property
    def ready(self) -> bool:
        """True once ``k`` episodes are stored."""
        return len(self._keys) == self.k

    @property
    def worst_return(self) -> float:
        """Lowest stored return (-inf while empty)."""
        return -self._keys[-1][0] if self._keys else -math.inf

    @property
    def n_transitions(self) -> int:
        """Stored (obs, action) pairs over all episodes."""
        return sum(a.shape[0] for a in self._act)

    def returns(self) -> list[float]:
        """Stored returns, best first (ties: older first)."""
        return [-key[0] for key in self._keys]

    def _check(self, episode: Episode) -> float:
        if not isinstance(episode, Episode):
            raise ConfigError(
                f"episode must be an Episode, got {type(episode).__name__}", input="episode"
            )
        t = np.shape(episode.actions)[0] if np.ndim(episode.actions) == 2 else -1
        if t < 0 or np.shape(episode.actions) != (t, self.act_dim):
            raise ConfigError(
                f"episode.actions must have shape (T, {self.act_dim}), got "
                f"{np.shape(episode.actions)}",
                input="episode.actions",
            )
        if np.shape(episode.observations) != (t + 1, self.obs_dim):
            raise ConfigError(
                f"episode.observations must have shape ({t + 1}, {self.obs_dim}) (T + 1 rows), "
                f"got {np.shape(episode.observations)}",
                input="episode.observations",
            )
        if np.shape(episode.rewards) != (t,):
            raise ConfigError(
                f"episode.rewards must have shape ({t},), got {np.shape(episode.rewards)}",
                input="episode.rewards",
            )
        ret = episode.episode_return
        if not math.isfinite(ret):
            raise ConfigError(
                f"episode.rewards must sum to a finite return, got {ret}",
                input="episode.rewards",
                value=ret,
            )
        return ret

    def offer(self, episode: Episode) -> bool:
        """Offer a finished episode; returns True if it was stored.

        Raises:
            ConfigError: the episode's arrays have the wrong shapes or its return is not finite.
        """
        ret = self._check(episode)
        if not episode.clean_success or episode.length == 0:
            return False
        if len(self._keys) >= self.k and ret <= self.worst_return:
            return False
        t = episode.length
        obs = np.array(episode.observations[:t], dtype=np.float32)
        act = np.array(episode.actions, dtype=np.float32)
        if not (np.all(np.isfinite(obs)) and np.all(np.isfinite(act))):
            raise ConfigError("episode observations and actions must be finite", input="episode")
        if len(self._keys) >= self.k:
            # Remove the worst; the list's last entry is the newest among the equally worst.
            self._keys.pop()
            self._obs.pop()
            self._act.pop()
        key = (-ret, self._counter)
        self._counter += 1
        pos = bisect.bisect_right(self._keys, key)
        self._keys.insert(pos, key)
        self._obs.insert(pos, obs)
        self._act.insert(pos, act)
        self._cache = None
        return True

    def _arrays(self) -> tuple[F32, F32]:
        if self._cache is None:
            if self._obs:
                self._cache = (np.concatenate(self._obs), np.concatenate(self._act))
            else:
                self._cache = (
                    np.zeros((0, self.obs_dim), dtype=np.float32),
                    np.zeros((0, self.act_dim), dtype=np.float32),
                )
        return self._cache

    def sample(self, batch_size: int) -> tuple[F32, F32]:
        """Draw (obs[t], action[t]) pairs uniformly over all stored transitions.

        Returns:
            ``(obs (B, obs_dim), actions (B, act_dim))``, float32.

        Raises:
            ConfigError: ``batch_size`` is not a positive integer, or the buffer is empty.
        """
        b = check_batch_size(batch_size)
        return _draw_pairs(self._rng, *self._arrays(), b, "top-K")

    def draw_rows(self, batch_size: int) -> tuple[F32, F32, I64]:
        """Unchecked :meth:`sample` before the gather: the stored arrays and the drawn rows.

        Unchecked: ``batch_size`` >= 1 and the buffer not empty. The arrays are all stored
        ``(obs, actions)``, read only; ``obs[rows], actions[rows]`` is what :meth:`sample` returns
        for the same generator state. For a learner that gathers the rows itself, many minibatches
        per call.
        """
        obs, act = self._arrays()
        return obs, act, _draw_rows(self._rng, obs.shape[0], batch_size, "top-K")

    _KIND = "TopKEpisodes"

    def state_dict(self) -> dict[str, Any]:
        """Stored episodes (concatenated, best first), their returns and ages, and the rng."""
        obs, act = self._arrays()
        return {
            "k": self.k,
            "obs_dim": self.obs_dim,
            "act_dim": self.act_dim,
            "observations": obs.copy(),
            "actions": act.copy(),
            "lengths": np.array([a.shape[0] for a in self._act], dtype=np.int64),
            "returns": np.array(self.returns(), dtype=np.float64),
            "ages": np.array([key[1] for key in self._keys], dtype=np.int64),
            "counter": self._counter,
            "rng": self._rng.bit_generator.state,
        }

    def _validate_state(self, state: dict[str, Any]) -> dict[str, Any]:
        """Check ``state`` against a fresh buffer's own; return the episodes.

        Nothing is changed (the caller commits).
        """
        w = self._KIND
        fresh = TopKEpisodes(self.k, self.obs_dim, self.act_dim, self._rng)
        check_state(state, fresh.state_dict(), w, equal=("k", "obs_dim", "act_dim"))
        lengths, returns, ages = state["lengths"], state["returns"], state["ages"]
        n, total, counter = len(lengths), int(lengths.sum()), state["counter"]
        for key, ok, want in (
            ("lengths", n <= self.k and not (lengths < 1).any(), f"at most {self.k}, each >= 1"),
            ("observations", len(state["observations"]) == total, f"{total} rows (the lengths)"),
            ("actions", len(state["actions"]) == total, f"{total} rows (the lengths)"),
            ("returns", len(returns) == n == len(ages), f"{n} entries, as 'ages'"),
        ):
            if not ok:
                raise CheckpointError(f"{w} checkpoint key {key!r} must have {want}", input=key)
        keys = [(-float(r), int(a)) for r, a in zip(returns, ages, strict=True)]
        if keys != sorted(keys) or len(set(ages.tolist())) != n or (n and counter <= ages.max()):
            raise CheckpointError(
                f"{w} checkpoint keys 'returns'/'ages'/'counter' are inconsistent (episodes "
                "must be sorted best first with distinct ages below counter)",
                input="returns",
            )
        split = np.cumsum(lengths)[:-1]
        return {
            "keys": keys,
            "obs": list(np.split(state["observations"].copy(), split)) if n else [],
            "act": list(np.split(state["actions"].copy(), split)) if n else [],
            "counter": int(counter),
            "rng": state["rng"],
        }

    def _apply_state(self, v: dict[str, Any], rng: bool = True) -> None:
        self._keys = v["keys"]
        self._obs = v["obs"]
        self._act = v["act"]
        self._counter = v["counter"]
        self._cache = None
        if rng:
            self._rng.bit_generator.state = v["rng"]

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` output (validated first; nothing changes on error).

        Raises:
            CheckpointError: a key is missing or malformed; the message names it.
        """
        self._apply_state(self._validate_state(state))


class GoalTopK:
    """One :class:`TopKEpisodes` per goal, for goal-conditioned training.

    Args:
        n_goals: number of training goals (``Episode.goal_index`` in [0, n_goals)).
        k: episodes kept per goal (the paper uses 2).
        obs_dim: observation size.
        act_dim: action size.
        rng: the generator samples are drawn from (shared by the per-goal buffers).
        min_fill: fraction in (0, 1] of the ``n_goals * k`` slots that must be filled before
            :attr:`ready` (the paper: 20%).

    Raises:
        ConfigError: any argument out of range.
    """

    _KIND = "GoalTopK"

    def __init__(
        self,
        n_goals: int,
        k: int = 2,
        obs_dim: int | None = None,
        act_dim: int | None = None,
        rng: np.random.Generator | None = None,
        min_fill: float = 0.2,
    ) -> None:
        self.n_goals = check_int(n_goals, "n_goals")
        self.k = check_int(k, "k")
        for name, value in (("obs_dim", obs_dim), ("act_dim", act_dim), ("rng", rng)):
            if value is None:
                raise ConfigError(f"GoalTopK needs {name}", input=name)
        assert obs_dim is not None and act_dim is not None and rng is not None
        self._rng = check_generator(rng)
        fill = check_float(min_fill, "min_fill")
        if not 0.0 < fill <= 1.0:
            raise ConfigError(f"min_fill must be in (0, 1], got {fill}", input="min_fill")
        self.min_fill = fill
        self.buffers = [
            TopKEpisodes(self.k, obs_dim, act_dim, self._rng) for _ in range(self.n_goals)
        ]
        self.obs_dim = self.buffers[0].obs_dim
        self.act_dim = self.buffers[0].act_dim
        # Episodes needed: ceil(min_fill * slots), with a little slack for 0.2 * 10 = 2.0000...
        self.required = max(1, math.ceil(fill * self.n_goals * self.k - 1e-9))
        self._cache: tuple[F32, F32] | None = None

    def __len__(self) -> int:
        return sum(len(b) for b in self.buffers)

    @property
    def ready(self) -> bool:
        """True once at least ``min_fill`` of the ``n_goals * k`` slots hold episodes."""
        return len(self) >= self.required

    def offer(self, episode: Episode) -> bool:
        """Offer an episode to the buffer of its ``goal_index``; True if stored.

        Raises:
            ConfigError: ``goal_index`` outside [0, n_goals), or a malformed episode.
        """
        g = getattr(episode, "goal_index", None)
        if isinstance(g, bool) or not isinstance(g, int | np.integer) or not 0 <= g < self.n_goals:
            raise ConfigError(
                f"episode.goal_index must be an integer in [0, {self.n_goals}), got {g!r}",
                input="episode.goal_index",
                value=g,
            )
        accepted = self.buffers[int(g)].offer(episode)
        if accepted:
            self._cache = None
        return accepted

    def sample(self, batch_size: int) -> tuple[F32, F32]:
        """Draw (obs, action) pairs uniformly over the transitions of all goals' episodes.

        Raises:
            ConfigError: ``batch_size`` is not a positive integer, or nothing is stored.
        """
        b = check_batch_size(batch_size)
        return _draw_pairs(self._rng, *self._arrays(), b, "goal top-K")

    def _arrays(self) -> tuple[F32, F32]:
        if self._cache is None:
            parts = [buf._arrays() for buf in self.buffers]
            self._cache = (
                np.concatenate([p[0] for p in parts]),
                np.concatenate([p[1] for p in parts]),
            )
        return self._cache

    def draw_rows(self, batch_size: int) -> tuple[F32, F32, I64]:
        """As :meth:`TopKEpisodes.draw_rows`, over all goals' transitions."""
        obs, act = self._arrays()
        return obs, act, _draw_rows(self._rng, obs.shape[0], batch_size, "goal top-K")

    def state_dict(self) -> dict[str, Any]:
        """The per-goal buffers' states and the shared rng state."""
        return {
            "n_goals": self.n_goals,
            "k": self.k,
            "buffers": [b.state_dict() for b in self.buffers],
            "rng": self._rng.bit_generator.state,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` output (validated first; nothing changes on error).

        Raises:
            CheckpointError: a key is missing or malformed; the message names it.
        """
        w = self._KIND
        check_state(state, self.state_dict(), w, equal=("n_goals", "k"), opaque=("buffers",))
        subs = state["buffers"]
        if not isinstance(subs, list | tuple) or len(subs) != self.n_goals:
            raise CheckpointError(
                f"{w} checkpoint key 'buffers' must be a list of {self.n_goals} buffer states",
                input="buffers",
            )
        values = []
        for i, (buf, sub) in enumerate(zip(self.buffers, subs, strict=True)):
            try:
                values.append(buf._validate_state(sub))
            except CheckpointError as exc:
                raise CheckpointError(
                    f"{w} checkpoint key 'buffers[{i}]': {exc}", input=f"buffers[{i}].{exc.input}"
                ) from exc
        for buf, v in zip(self.buffers, values, strict=True):
            buf._apply_state(v, rng=False)
        self._rng.bit_generator.state = state["rng"]
        self._cache = None
