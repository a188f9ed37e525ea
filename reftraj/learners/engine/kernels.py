"""The fast engine's minibatch plumbing (numba kernels).

Replay and top-K rows into the staging buffers, and the Q-filtered behaviour-cloning gradient.
"""

from __future__ import annotations

import numpy as np

from reftraj import _jit
from reftraj.learners._state import F32, F64, I64

__all__: list[str] = []


@_jit.njit
def _stage_kernel(
    idx: I64,
    w: F64,
    obs: F32,
    act: F32,
    rew: F32,
    next_obs: F32,
    dones: F32,
    noise_in: F32,
    x: F32,
    xn: F32,
    r: F32,
    disc: F32,
    w2: F32,
    noise: F32,
    xa: F32,
    gamma: np.float32,
    w_scale: np.float32,
) -> np.float32:  # pragma: no cover - compiled
    """Gather a step's critic inputs from the replay rows ``idx``, in float32.

    Writes ``x = [s | a]``, ``xn[:, :obs_dim] = s'``, ``r``, ``disc = (1 - d) * gamma``,
    ``w2 = float32(w) * w_scale``, ``noise = noise_in`` and the obs columns of the actor rows
    ``xa[:B]``. Returns a checksum of no meaning: the first loop only touches every row (loads
    without stores, so that the random rows' cache misses overlap).
    """
    o = obs.shape[1]
    na = act.shape[1]
    touch = np.float32(0.0)
    for i in range(idx.shape[0]):
        k = idx[i]
        touch += obs[k, 0] + obs[k, o - 1] + next_obs[k, 0] + next_obs[k, o - 1]
        touch += act[k, 0] + act[k, na - 1] + rew[k] + dones[k]
    one = np.float32(1.0)
    for i in range(idx.shape[0]):
        k = idx[i]
        for col in range(o):
            v = obs[k, col]
            x[i, col] = v
            xa[i, col] = v
            xn[i, col] = next_obs[k, col]
        for col in range(na):
            x[i, o + col] = act[k, col]
        r[i, 0] = rew[k]
        disc[i, 0] = (one - dones[k]) * gamma
        w2[i, 0] = np.float32(w[i]) * w_scale
        for col in range(noise.shape[1]):
            noise[i, col] = noise_in[i, col]
    return touch


@_jit.njit
def _stage_bc_kernel(rows: I64, obs: F32, act: F32, xa: F32, b: int) -> None:  # pragma: no cover
    """Gather the actor step's top-K rows.

    ``xa[B:2B, :obs_dim] = xa[2B:, :obs_dim] = obs[rows]`` and ``xa[2B:, obs_dim:] =
    act[rows]``.
    """
    o = obs.shape[1]
    for i in range(rows.shape[0]):
        k = rows[i]
        for col in range(o):
            v = obs[k, col]
            xa[b + i, col] = v
            xa[2 * b + i, col] = v
        for col in range(act.shape[1]):
            xa[2 * b + i, o + col] = act[k, col]


@_jit.njit
def _bc_grad_kernel(
    pi: F32, a: F32, q_sa: F32, q_spi: F32, q_filter: bool, scale: np.float32, g: F32
) -> tuple[int, float]:  # pragma: no cover - compiled
    """The Q-filtered BC gradient, in float32.

    ``g = scale * mask * (pi - a)`` with ``mask = q_sa > q_spi`` (all ones without the
    filter). Returns the number of rows kept and ``sum(mask * (pi - a)^2)`` (float64).
    """
    n_keep = 0
    sq = 0.0
    for i in range(pi.shape[0]):
        keep = (q_sa[i, 0] > q_spi[i, 0]) or not q_filter
        n_keep += 1 if keep else 0
        for col in range(pi.shape[1]):
            d = pi[i, col] - a[i, col] if keep else np.float32(0.0)
            g[i, col] = d * scale
            sq += np.float64(d) * np.float64(d)
    return n_keep, sq
