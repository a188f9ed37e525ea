"""Hand-written forward and backward passes of the TD3 networks on preallocated buffers.

The same arithmetic as the networks' autograd ``forward`` (:mod:`reftraj.learners.networks`),
with the gradients written out and every view and activation prepared once, so that a pass is
only its tensor operations: a step of the update then costs a few dozen of them instead of a
few hundred. The tests compare every pass with autograd.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import torch
from torch import Tensor

from reftraj.errors import ConfigError
from reftraj.learners.networks import Layers

__all__ = ["ActorPass", "Arena", "Q1Pass", "TwinPass"]

_threshold_backward_out = torch.ops.aten.threshold_backward.grad_input
_tanh_backward_out = torch.ops.aten.tanh_backward.grad_input


class Arena:
    """Buffers carved out of one preallocated 1-D tensor.

    Passes whose buffers are never alive at the same time take them from the same arena (after
    :meth:`reset`), which keeps the update's working set small enough for the CPU caches.
    ``Arena(None)`` only measures: it allocates separately and counts the elements needed
    (:attr:`peak`), to size a real arena.

    Args:
        storage: the memory to carve (None: measuring mode).
    """

    def __init__(self, storage: Tensor | None) -> None:
        self.storage = storage
        self.used = 0
        self.peak = 0

    def reset(self) -> Arena:
        """Start carving from the beginning again (earlier buffers are dead); returns self."""
        self.used = 0
        return self

    def empty(self, *shape: int, device: torch.device | str = "cpu") -> Tensor:
        """A new buffer of ``shape`` (uninitialised)."""
        n = math.prod(shape)
        start = self.used
        self.used += n
        self.peak = max(self.peak, self.used)
        if self.storage is None:
            return torch.empty(shape, device=device)
        if self.used > self.storage.numel():
            raise ConfigError(
                f"arena of {self.storage.numel()} elements is too small (needs {self.used})",
                input="arena",
            )
        return self.storage[start : self.used].view(shape)


def _alloc(arena: Arena | None, device: torch.device) -> Callable[..., Tensor]:
    if arena is None:
        return lambda *shape: torch.empty(shape, device=device)
    return lambda *shape: arena.empty(*shape, device=device)


class ActorPass:
    """Hand-written forward and backward of an :class:`Actor` on fixed buffers (no autograd).

    All views and activations are prepared once, so a pass is only the tensor operations:
    ``L`` ``addmm`` + ReLU + ``tanh`` forward, ``2L - 1`` matmuls, ``L`` sums and the ReLU/tanh
    masks backward.

    Args:
        layers: parameter views (:meth:`Actor.layers`) of the network to run (online or target;
            updated in place by the optimiser, the views stay valid).
        x: the input buffer, shape (rows, obs_dim) (any row stride).
        out: where the actions go, shape (rows, act_dim) (any strides).
        grads: gradient views of the same layout (None: forward only).
        fwd: arena of the activations (alive from :meth:`forward` to :meth:`backward`).
        bwd: arena of the backward's scratch buffers (alive during :meth:`backward` only).
    """

    def __init__(
        self,
        layers: Layers,
        x: Tensor,
        out: Tensor,
        grads: Layers | None = None,
        fwd: Arena | None = None,
        bwd: Arena | None = None,
    ) -> None:
        rows, dev = x.shape[0], x.device
        new, scratch = _alloc(fwd, dev), _alloc(bwd, dev)
        self.x, self.out = x, out
        self.hidden = [new(rows, w.shape[1]) for w, _ in layers[:-1]]
        self.pre = new(rows, layers[-1][0].shape[1])
        ins = [x, *self.hidden]
        self._fw = [(b, ins[k], w, self.hidden[k]) for k, (w, b) in enumerate(layers[:-1])]
        self._last = (layers[-1][1], ins[-1], layers[-1][0], self.pre)
        self._bw: list[tuple[Tensor, Tensor, Tensor, Tensor | None, Tensor | None, Tensor | None]]
        self._bw = []
        if grads is not None:
            self._d = scratch(rows, layers[-1][0].shape[1])
            for k in range(len(layers) - 1, -1, -1):
                gw, gb = grads[k]
                if k:
                    buf = scratch(*self.hidden[k - 1].shape)
                    self._bw.append((ins[k].t(), gw, gb, layers[k][0].t(), buf, ins[k]))
                else:
                    self._bw.append((ins[k].t(), gw, gb, None, None, None))

    def forward(self, noise: Tensor | None = None) -> Tensor:
        """``out = tanh(MLP(x))``; returns ``out``.

        With ``noise`` (rows, act_dim): ``out = clip(tanh(MLP(x)) + noise, -1, 1)`` (TD3's
        target policy smoothing; no backward then).
        """
        for b, inp, w, buf in self._fw:
            torch.addmm(b, inp, w, out=buf)
            buf.relu_()
        b, inp, w, pre = self._last
        torch.addmm(b, inp, w, out=pre)
        pre.tanh_()  # elementwise work on the contiguous buffer, one copy to ``out``
        if noise is not None:
            pre.add_(noise).clamp_(-1.0, 1.0)
        return self.out.copy_(pre)

    def backward(self, grad_out: Tensor) -> None:
        """Write dLoss/dparameters into the gradient views.

        Given ``grad_out`` = dLoss/dout (rows, act_dim) of the last :meth:`forward`.
        """
        d = _tanh_backward_out(grad_out, self.pre, grad_input=self._d)
        for inp_t, gw, gb, wt, buf, h in self._bw:
            torch.mm(inp_t, d, out=gw)
            torch.sum(d, 0, out=gb)
            if wt is not None:
                torch.mm(d, wt, out=buf)
                d = _threshold_backward_out(buf, h, 0.0, grad_input=buf)


class TwinPass:
    """Hand-written forward and backward of both critics of a :class:`TwinCritic`.

    Args:
        layers: stacked parameter views (:meth:`TwinCritic.layers`).
        x: the input buffer ``concat(obs, act)``, shape (rows, obs_dim + act_dim).
        grads: gradient views of the same layout (None: forward only).
        fwd: arena of the activations and ``q`` (alive from :meth:`forward` to
            :meth:`backward`).
        bwd: arena of the backward's scratch buffers.

    Attributes:
        q: both critics' outputs of the last :meth:`forward`, shape (2, rows, 1).
        q1: the first critic's outputs (a view of ``q``), shape (rows, 1).
    """

    def __init__(
        self,
        layers: Layers,
        x: Tensor,
        grads: Layers | None = None,
        fwd: Arena | None = None,
        bwd: Arena | None = None,
    ) -> None:
        rows, dev = x.shape[0], x.device
        new, scratch = _alloc(fwd, dev), _alloc(bwd, dev)
        self.x = x
        self.hidden = [new(2, rows, w.shape[2]) for w, _ in layers[:-1]]
        self.q = new(2, rows, 1)
        self.q1 = self.q[0]
        xe = x.expand(2, *x.shape)
        ins = [xe, *self.hidden]
        outs = [*self.hidden, self.q]
        self._fw = [(b, ins[k], w, outs[k]) for k, (w, b) in enumerate(layers)]
        self._bw: list[tuple[Tensor, Tensor, Tensor, Tensor | None, Tensor | None, Tensor | None]]
        self._bw = []
        if grads is not None:
            for k in range(len(layers) - 1, -1, -1):
                gw, gb = grads[k]
                inp_t = ins[k].transpose(1, 2)
                if k:
                    buf = scratch(*self.hidden[k - 1].shape)
                    self._bw.append((inp_t, gw, gb, layers[k][0].transpose(1, 2), buf, ins[k]))
                else:
                    self._bw.append((inp_t, gw, gb, None, None, None))

    def forward(self) -> Tensor:
        """Both critics on ``x``; returns :attr:`q` (2, rows, 1)."""
        last = len(self._fw) - 1
        for k, (b, inp, w, buf) in enumerate(self._fw):
            torch.baddbmm(b, inp, w, out=buf)
            if k < last:
                buf.relu_()
        return self.q

    def backward(self, grad_q: Tensor) -> None:
        """Write dLoss/dparameters (both critics) into the gradient views.

        Given ``grad_q`` = dLoss/dq, shape (2, rows, 1), of the last :meth:`forward`.
        """
        d = grad_q
        for inp_t, gw, gb, wt, buf, h in self._bw:
            torch.bmm(inp_t, d, out=gw)
            torch.sum(d, 1, keepdim=True, out=gb)
            if wt is not None:
                torch.bmm(d, wt, out=buf)
                d = _threshold_backward_out(buf, h, 0.0, grad_input=buf)


class Q1Pass:
    """The first critic of a :class:`TwinCritic` alone, and its gradient w.r.t. the action.

    For the actor loss: the critic's parameters are constants there, so only
    ``dQ1/dact`` is needed, for the first ``grad_rows`` inputs.

    Args:
        layers: stacked parameter views (:meth:`TwinCritic.layers`); critic 1 is index 0.
        x: the input buffer ``concat(obs, act)``, shape (rows, obs_dim + act_dim).
        obs_dim: where the action columns of ``x`` start.
        grad_rows: how many leading rows :meth:`action_grad` differentiates.
        arena: where all its buffers go (alive from :meth:`forward` to the use of ``q`` and
            :meth:`action_grad`'s result).

    Attributes:
        q: critic 1's outputs of the last :meth:`forward`, shape (rows, 1).
        q_head: its first ``grad_rows`` rows (a view).
    """

    def __init__(
        self, layers: Layers, x: Tensor, obs_dim: int, grad_rows: int, arena: Arena | None = None
    ) -> None:
        rows, dev = x.shape[0], x.device
        if not 0 < grad_rows <= rows:
            raise ConfigError(
                f"grad_rows must be in [1, {rows}], got {grad_rows}", input="grad_rows"
            )
        new = _alloc(arena, dev)
        single = [(w[0], b[0, 0]) for w, b in layers]
        self.x = x
        self.hidden = [new(rows, w.shape[1]) for w, _ in single[:-1]]
        self.q = new(rows, 1)
        self.q_head = self.q[:grad_rows]
        ins = [x, *self.hidden]
        outs = [*self.hidden, self.q]
        self._fw = [(b, ins[k], w, outs[k]) for k, (w, b) in enumerate(single)]
        n = grad_rows
        hid = [h[:n] for h in self.hidden]
        self._g_last = (single[-1][0].t().expand(n, -1), hid[-1], new(*hid[-1].shape))
        self._g_mid = [
            (single[k][0].t(), new(*hid[k - 1].shape), hid[k - 1])
            for k in range(len(single) - 2, 0, -1)
        ]
        self._w_act_t = single[0][0][obs_dim:].t()

    def forward(self) -> Tensor:
        """Critic 1 on ``x``; returns :attr:`q` (rows, 1)."""
        last = len(self._fw) - 1
        for k, (b, inp, w, buf) in enumerate(self._fw):
            torch.addmm(b, inp, w, out=buf)
            if k < last:
                buf.relu_()
        return self.q

    def action_grad(self, scale: float, out: Tensor) -> Tensor:
        """``out = scale * dQ1/dact`` (grad_rows, act_dim) at the last :meth:`forward`."""
        w_last, h, d = self._g_last
        _threshold_backward_out(w_last, h, 0.0, grad_input=d)
        for wt, buf, hk in self._g_mid:
            torch.mm(d, wt, out=buf)
            d = _threshold_backward_out(buf, hk, 0.0, grad_input=buf)
        return torch.addmm(out, d, self._w_act_t, beta=0.0, alpha=scale, out=out)
