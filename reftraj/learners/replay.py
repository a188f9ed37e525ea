"""Replay buffers of transitions: uniform and prioritized.

* :class:`UniformReplay` is a preallocated ring buffer of transitions (float32 arrays, the
  oldest transition is overwritten once it is full); :meth:`UniformReplay.sample` draws a
  :class:`Batch` uniformly with replacement.
* :class:`PrioritizedReplay` is the proportional variant of prioritized experience replay
  (Schaul et al. 2015, "Prioritized Experience Replay"): transition ``i`` is drawn with
  probability ``P(i) = p_i / sum_j p_j`` where the stored priority is
  ``p_i = (|delta_i| + eps) ** alpha``; new transitions get the largest priority seen so far
  (1 before the first update), so every transition is replayed at least once in expectation.
  Batches are drawn by stratified sampling (the total priority is split into ``batch_size``
  equal segments, one uniform draw in each) and carry importance-sampling weights
  ``w_i = (N P(i)) ** -beta / max_j w_j``, the maximum taken over the batch (as in Schaul
  et al.'s Algorithm 1), so the largest weight of every batch is 1. The priorities live in a
  :class:`~reftraj.learners.sumtree.SumTree`.

The top-K episode buffers of self-imitation are in :mod:`reftraj.learners.topk`.

Every buffer draws its randomness from the ``numpy.random.Generator`` it is given, and its
``state_dict`` carries that generator's state, so a restored buffer produces the same future
samples as the original. ``load_state_dict`` validates the whole dict before changing
anything and raises :class:`~reftraj.errors.CheckpointError` naming the offending key.

Hot paths (``add``, ``sample``, ``update_priorities``) check shapes and scalars but not
every array entry for NaN; ``add_batch`` checks everything. The learner samples through
:meth:`UniformReplay.draw` (the randomness of many minibatches in one generator call),
:meth:`UniformReplay.slots` (the slots and importance weights those draws select now) and
:meth:`UniformReplay.update_from_td`, which both buffers implement, so that its update loop
treats them alike; prioritized sampling and the priority update are numba kernels.
"""

from reftraj.learners.replay_prioritized import PrioritizedReplay
from reftraj.learners.replay_uniform import Batch, UniformReplay

__all__ = ["Batch", "PrioritizedReplay", "UniformReplay"]
