"""Engines of TD3's update step: the fast one here, the reference in :mod:`reftraj.learners.td3`.

An engine performs a step of the standard variant on the learner's networks
(:class:`~reftraj.learners.networks.TD3Networks`, updated in place) through two methods, which
the one update loop of :meth:`reftraj.learners.td3.TD3.update` calls:

* ``critic_step(replay, idx, w, noise) -> (td (2, B), critic_loss, q_mean)``;
* ``actor_step(bc) -> (actor_loss, bc_loss, q_filter_fraction)``, on the states of the last
  critic step, with the top-K rows ``bc`` = (obs, actions, rows) or None; it also moves the
  targets.

``TD3Config.engine`` chooses: ``"fast"`` (:class:`FastEngine`, the CPU), ``"reference"``
(autograd, any device) or ``"auto"`` (fast where :func:`supports` holds); :func:`runs_fast`
decides.
"""

from reftraj.learners.engine.fast import FastEngine, runs_fast, supports

__all__ = ["FastEngine", "runs_fast", "supports"]
