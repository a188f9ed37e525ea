"""The fast engine: TD3's standard update step on hand-written passes and preallocated buffers.

It does what :class:`reftraj.learners.td3.ReferenceEngine` does with autograd (the tests hold
the two to a tolerance over whole updates and a short training), as a few dozen tensor
operations per step:

* the replay rows of a step go from the buffer's storage straight into staging arrays that
  the passes read (one numba kernel per step, :mod:`reftraj.learners.engine.kernels`);
* every activation lives in one of two arenas, shared by passes that are never alive at the
  same time, so that the working set stays in the L2 cache;
* the gradients are the passes' own (:mod:`reftraj.learners.engine.passes`), written into
  the flat gradient buffers of :class:`~reftraj.learners.networks.FlatAdam` (one fused kernel
  per network);
* the Q-filtered BC gradient is one kernel, and the loss statistics are NumPy reductions on
  views of the CPU tensors (cheaper per call than torch's).

It supports what the standard variant is (any layer widths, batch size, uniform or
prioritized replay, BC with or without the Q-filter) on the CPU; :func:`supports` says so.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor

from reftraj.errors import ConfigError
from reftraj.learners._state import F32, F64, I64
from reftraj.learners.engine.kernels import _bc_grad_kernel, _stage_bc_kernel, _stage_kernel
from reftraj.learners.engine.passes import ActorPass, Arena, Q1Pass, TwinPass
from reftraj.learners.networks import TD3Networks
from reftraj.learners.replay import UniformReplay
from reftraj.learners.td3_config import TD3Config

__all__ = ["FastEngine", "runs_fast", "supports"]


def supports(config: TD3Config) -> bool:
    """Whether the fast engine runs ``config``: the networks live on the CPU."""
    return torch.device(config.device).type == "cpu"


def runs_fast(config: TD3Config) -> bool:
    """Whether TD3 runs ``config`` on the fast engine, as ``config.engine`` asks.

    ``"fast"``: yes; ``"reference"``: no; ``"auto"``: where :func:`supports` holds.

    Raises:
        ConfigError: ``engine="fast"`` where the fast engine does not run (another device
            than the CPU).
    """
    if config.engine == "fast" and not supports(config):
        raise ConfigError(
            f"engine 'fast' runs on the CPU only, got device {config.device!r}; use 'auto' or "
            "'reference'",
            input="engine",
        )
    return config.engine == "fast" or (config.engine == "auto" and supports(config))


class FastEngine:
    """TD3's update step for the networks ``nets``, updated in place.

    The critic step, and the delayed actor step with Q-filtered BC and the Polyak update of
    the targets, on buffers allocated once here for ``config.batch_size``.

    Args:
        config: the learner's hyperparameters (:func:`supports` must hold).
        nets: the online and target parameters and their optimisers.
    """

    name = "fast"

    def __init__(self, config: TD3Config, nets: TD3Networks) -> None:
        self.config, self.nets = config, nets
        o, a, b = nets.actor.obs_dim, nets.actor.act_dim, config.batch_size
        self._b, self._o = b, o

        def staged(*shape: int) -> tuple[Tensor, F32]:
            t = torch.zeros(shape)
            return t, t.numpy()

        # critic step inputs: x = [s | a], xn = [s' | a' (written by the target actor)]
        (self._x, self._x_np), (self._xn, self._xn_np) = staged(b, o + a), staged(b, o + a)
        (self._r, self._r_np), (self._disc, self._disc_np) = staged(b, 1), staged(b, 1)
        (self._w2, self._w2_np), (self._noise, self._noise_np) = staged(b, 1), staged(b, a)
        # actor step: rows [s; s_bc; s_bc] | [pi(s); pi(s_bc); a_bc]
        self._xa, self._xa_np = staged(3 * b, o + a)
        # two arenas hold every activation: first measured, then allocated
        ax, ay = Arena(None), Arena(None)
        self._make_passes(ax, ay)
        self._make_passes(Arena(torch.empty(ax.peak)), Arena(torch.empty(ay.peak)))

        self._minq, self._y = torch.zeros(b, 1), torch.zeros(b, 1)
        self._td, self._dq = torch.zeros(2, b, 1), torch.zeros(2, b, 1)
        self._td_np, self._dq_np = self._td.numpy(), self._dq.numpy()
        self._td_rows = self._td_np[:, :, 0]  # (2, B): what critic_step returns
        self._q1_np = self._p_critic.q1.numpy()
        self._g_out = torch.zeros(2 * b, a)  # dL/dpi for [s; s_bc]
        self._g_out_head, self._g_bc_np = self._g_out[:b], self._g_out[b:].numpy()
        self._pi_bc_np, self._a_bc_np = self._xa_np[b : 2 * b, o:], self._xa_np[2 * b :, o:]
        q1_bc = self._p_q1_bc.q.numpy()
        self._q1_spi_np, self._q1_sa_np = q1_bc[b : 2 * b], q1_bc[2 * b :]
        self._q_head_np = {False: self._p_q1.q_head.numpy(), True: self._p_q1_bc.q_head.numpy()}
        assert config.gamma is not None, "TD3.__init__ resolves gamma from the plant"
        self._gamma, self._w_scale = np.float32(config.gamma), np.float32(2.0 / b)
        self._bc_scale = np.float32(2.0 * config.bc_weight / b)
        self._actor_p, self._critic_p = nets.actor.flat.detach(), nets.critic.flat.detach()

    def _make_passes(self, ax: Arena, ay: Arena) -> None:
        """The hand-written passes of a step on the staging buffers, in the order they run.

        Arena ``ax`` holds the online critic's activations, then the actor's; ``ay`` everything
        short-lived.
        """
        o, b, n = self._o, self._b, self.nets
        x, xn, xa = self._x, self._xn, self._xa
        pa, pa_t = n.actor.layout.views(n.actor.flat.detach()), n.actor.layout.views(n.actor_target)
        pc, pc_t = (
            n.critic.layout.views(n.critic.flat.detach()),
            n.critic.layout.views(n.critic_target),
        )
        ga, gc = n.actor.layout.views(n.actor_opt.grad), n.critic.layout.views(n.critic_opt.grad)
        # critic step: the target actor on s' writes a' into xn; target and online critics
        self._p_target_actor = ActorPass(pa_t, xn[:, :o], xn[:, o:], fwd=ay.reset())
        self._p_target_critic = TwinPass(pc_t, xn, fwd=ay.reset())
        self._p_critic = TwinPass(pc, x, gc, fwd=ax.reset(), bwd=ay.reset())
        # actor step: pi on [s] or [s; s_bc] writes into xa's action columns, then Q1 on the
        # rows [s, pi(s)], [s_bc, pi(s_bc)], [s_bc, a_bc]
        self._p_actor = ActorPass(pa, xa[:b, :o], xa[:b, o:], ga, fwd=ax.reset(), bwd=ay.reset())
        self._p_actor_bc = ActorPass(
            pa, xa[: 2 * b, :o], xa[: 2 * b, o:], ga, fwd=ax.reset(), bwd=ay.reset()
        )
        self._p_q1 = Q1Pass(pc, xa[:b], o, b, arena=ay.reset())
        self._p_q1_bc = Q1Pass(pc, xa[: 3 * b], o, b, arena=ay.reset())

    def critic_step(
        self, replay: UniformReplay, idx: I64, w: F64, noise: F32
    ) -> tuple[F32, float, float]:
        """The critic step on the replay slots ``idx`` with importance weights ``w``.

        ``noise`` is the target-policy smoothing noise (B, act_dim), already clipped. Returns the
        twin TD errors (2, B) (a view, valid until the next step), the critic loss and the
        minibatch's mean Q1.
        """
        x, xn, xa = self._x_np, self._xn_np, self._xa_np
        r, disc, w2, nz = self._r_np, self._disc_np, self._w2_np, self._noise_np
        cols = replay.columns()
        _stage_kernel(idx, w, *cols, noise, x, xn, r, disc, w2, nz, xa, self._gamma, self._w_scale)
        self._p_target_actor.forward(self._noise)  # a' = clip(pi'(s') + noise, -1, 1) into xn
        qn = self._p_target_critic.forward()
        torch.amin(qn, 0, out=self._minq)
        torch.addcmul(self._r, self._disc, self._minq, out=self._y)  # y = r + disc * min Q'
        q = self._p_critic.forward()
        torch.sub(q, self._y, out=self._td)
        torch.mul(self._td, self._w2, out=self._dq)  # dL/dq = 2 w td / B
        loss = 0.5 * float(np.vdot(self._dq_np, self._td_np))
        q_mean = float(self._q1_np.sum()) / self._b
        self._p_critic.backward(self._dq)
        self.nets.critic_opt.step()
        return self._td_rows, loss, q_mean

    def actor_step(self, bc: tuple[F32, F32, I64] | None) -> tuple[float, float, float]:
        """The actor step on the states of the last critic step, and the Polyak update.

        ``bc`` is the top-K minibatch of the BC loss, ``(obs, actions, rows)``, or None. Both
        targets move. Returns the actor loss (``lambda_BC * L_BC`` included), ``L_BC`` and the
        fraction of the top-K minibatch passing the Q-filter.
        """
        c, b, n = self.config, self._b, self.nets
        on = bc is not None
        if bc is not None:
            _stage_bc_kernel(bc[2], bc[0], bc[1], self._xa_np, b)
        actor, q1 = (self._p_actor_bc, self._p_q1_bc) if on else (self._p_actor, self._p_q1)
        actor.forward()
        q1.forward()
        q1.action_grad(-1.0 / b, self._g_out_head)  # d(-mean Q1(s, pi(s)))/dpi
        q_sum = float(self._q_head_np[on].sum())
        n_keep, sq = 0, 0.0
        if on:
            n_keep, sq = _bc_grad_kernel(
                self._pi_bc_np,
                self._a_bc_np,
                self._q1_sa_np,
                self._q1_spi_np,
                c.q_filter,
                self._bc_scale,
                self._g_bc_np,
            )
        actor.backward(self._g_out if on else self._g_out_head)
        n.actor_opt.step()
        n.actor_target.lerp_(self._actor_p, c.tau)
        n.critic_target.lerp_(self._critic_p, c.tau)
        bc_loss = sq / b
        return -q_sum / b + c.bc_weight * bc_loss, bc_loss, n_keep / b
