"""The TD3 networks of the paper (appendix): an actor and twin critics, 128-64 ReLU, tanh actor.

Each network keeps **all its parameters in one flat tensor** (``net.flat``); the layers'
weights and biases are views into it (:meth:`MLPLayout.views`). A second flat tensor with the
same layout holds the target network, a third the gradients, and :class:`FlatAdam` updates a
network with one fused kernel. The twin critics are **one module with stacked weights**: layer
``l`` has weights of shape ``(2, in, out)`` and biases ``(2, 1, out)``, evaluated with
``torch.baddbmm`` so that both critics cost one set of operations.

Three ways to run a network:

* ``forward`` (autograd): plain differentiable torch, for tests, inference and anything that
  wants ``loss.backward()``.
* :class:`ActorPass`, :class:`TwinPass`, :class:`Q1Pass`: the same arithmetic with
  hand-written gradients on buffers and views prepared once, no autograd. A step of the TD3
  update then costs a few dozen tensor operations instead of a few hundred (see
  ``benchmarks/perf_learner.py``; the hand gradients are tested against autograd).
* :func:`numpy_actor`: the actor's forward in NumPy on a view of its parameters, for acting
  on one observation at a time.

Initialisation is PyTorch's ``nn.Linear`` default (weights and biases uniform in
``+-1/sqrt(fan_in)``), drawn from a passed ``torch.Generator`` (never the global one).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import torch
from numpy.typing import NDArray
from torch import Tensor, nn

from reftraj.errors import ConfigError

__all__ = [
    "Actor",
    "ActorPass",
    "Arena",
    "FlatAdam",
    "MLPLayout",
    "Q1Pass",
    "TwinCritic",
    "TwinPass",
    "numpy_actor",
]

Layers = list[tuple[Tensor, Tensor]]
F32 = NDArray[np.float32]

_threshold_backward_out = torch.ops.aten.threshold_backward.grad_input
_tanh_backward_out = torch.ops.aten.tanh_backward.grad_input


def _check_sizes(sizes: Sequence[int], name: str) -> tuple[int, ...]:
    out = tuple(int(s) for s in sizes)
    if len(out) < 2 or any(s < 1 for s in out):
        raise ConfigError(f"{name} must be >= 2 positive layer sizes, got {sizes}", input=name)
    return out


@dataclass(frozen=True)
class MLPLayout:
    """Where each layer's weight and bias live in a network's flat parameter vector.

    Layer ``l`` maps ``sizes[l] -> sizes[l+1]``; its weight (shape ``(in, out)``, or
    ``(stack, in, out)`` when ``stack`` > 0) is followed by its bias (``(out,)``, or
    ``(stack, 1, out)``). ``x @ W + b`` is the layer (no transposes).

    Attributes:
        sizes: layer widths, input first, output last.
        stack: number of stacked networks sharing the layout (0: a single network).
    """

    sizes: tuple[int, ...]
    stack: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "sizes", _check_sizes(self.sizes, "sizes"))
        if self.stack < 0:
            raise ConfigError(f"stack must be >= 0, got {self.stack}", input="stack")

    @property
    def n_layers(self) -> int:
        return len(self.sizes) - 1

    @property
    def n_params(self) -> int:
        k = max(self.stack, 1)
        return k * sum((i + 1) * o for i, o in zip(self.sizes[:-1], self.sizes[1:], strict=True))

    def views(self, flat: Tensor) -> Layers:
        """``[(W, b), ...]``: views of ``flat`` (shape ``(n_params,)``) for every layer."""
        if flat.shape != (self.n_params,):
            raise ConfigError(
                f"flat parameters must have shape ({self.n_params},), got {tuple(flat.shape)}",
                input="flat",
            )
        out: Layers = []
        off = 0
        k = self.stack
        for i, o in zip(self.sizes[:-1], self.sizes[1:], strict=True):
            nw, nb = max(k, 1) * i * o, max(k, 1) * o
            w = flat[off : off + nw]
            b = flat[off + nw : off + nw + nb]
            off += nw + nb
            if k:
                out.append((w.view(k, i, o), b.view(k, 1, o)))
            else:
                out.append((w.view(i, o), b.view(o)))
        return out

    def init_(self, flat: Tensor, generator: torch.Generator | None) -> Tensor:
        """Fill ``flat`` with the ``nn.Linear`` default: uniform in ``+-1/sqrt(fan_in)``."""
        with torch.no_grad():
            for w, b in self.views(flat):
                bound = 1.0 / math.sqrt(w.shape[-2])
                w.uniform_(-bound, bound, generator=generator)
                b.uniform_(-bound, bound, generator=generator)
        return flat


class _FlatNet(nn.Module):
    """An MLP of ``layout`` whose parameters are one flat tensor (``self.flat``)."""

    layout: MLPLayout

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        layout: MLPLayout,
        device: torch.device | str,
        generator: torch.Generator | None,
    ) -> None:
        super().__init__()
        self.obs_dim, self.act_dim = int(obs_dim), int(act_dim)
        self.layout = layout
        flat = torch.empty(layout.n_params, device=device)
        self.flat = nn.Parameter(layout.init_(flat, generator))

    def layers(self, flat: Tensor | None = None) -> Layers:
        """Views of ``flat`` (default: this network's parameters, detached) per layer."""
        return self.layout.views(self.flat.detach() if flat is None else flat)


class Actor(_FlatNet):
    """Deterministic policy ``obs -> tanh(MLP(obs))`` in [-1, 1]^act_dim.

    Args:
        obs_dim: observation size.
        act_dim: action size.
        hidden: hidden layer widths (the paper: 128, 64).
        device: torch device of the parameters.
        generator: random initialisation source (None: torch's default generator).
    """

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        hidden: Sequence[int] = (128, 64),
        *,
        device: torch.device | str = "cpu",
        generator: torch.Generator | None = None,
    ) -> None:
        super().__init__(
            obs_dim, act_dim, MLPLayout((obs_dim, *hidden, act_dim)), device, generator
        )

    def forward(self, obs: Tensor, flat: Tensor | None = None) -> Tensor:
        """Actions, shape (B, act_dim), for observations (B, obs_dim) (autograd-capable).

        ``flat`` evaluates other parameters of the same layout (e.g. the target network)."""
        layers = self.layout.views(self.flat if flat is None else flat)
        x = obs
        for w, b in layers[:-1]:
            x = torch.relu(torch.addmm(b, x, w))
        w, b = layers[-1]
        return torch.tanh(torch.addmm(b, x, w))


class TwinCritic(_FlatNet):
    """Two critics ``Q_k(obs, act)``, k = 1, 2, as one module with stacked weights.

    Layer ``l`` holds both critics' weights as ``(2, in, out)``; the input is
    ``concat(obs, act)`` of size ``obs_dim + act_dim``; the output is ``(2, B, 1)``.

    Args:
        obs_dim: observation size.
        act_dim: action size.
        hidden: hidden layer widths (the paper: 128, 64).
        device: torch device of the parameters.
        generator: random initialisation source (None: torch's default generator).
    """

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        hidden: Sequence[int] = (128, 64),
        *,
        device: torch.device | str = "cpu",
        generator: torch.Generator | None = None,
    ) -> None:
        layout = MLPLayout((obs_dim + act_dim, *hidden, 1), stack=2)
        super().__init__(obs_dim, act_dim, layout, device, generator)

    def forward(self, obs: Tensor, act: Tensor, flat: Tensor | None = None) -> Tensor:
        """Both critics' values, shape (2, B, 1), for obs (B, obs_dim) and act (B, act_dim)
        (autograd-capable)."""
        layers = self.layout.views(self.flat if flat is None else flat)
        x = torch.cat([obs, act], dim=1)
        h = x.expand(2, *x.shape)
        for w, b in layers[:-1]:
            h = torch.relu(torch.baddbmm(b, h, w))
        w, b = layers[-1]
        return torch.baddbmm(b, h, w)

    def q1(self, obs: Tensor, act: Tensor, flat: Tensor | None = None) -> Tensor:
        """The first critic alone, shape (B, 1) (autograd-capable)."""
        layers = self.layout.views(self.flat if flat is None else flat)
        h = torch.cat([obs, act], dim=1)
        for w, b in layers[:-1]:
            h = torch.relu(torch.addmm(b[0, 0], h, w[0]))
        w, b = layers[-1]
        return torch.addmm(b[0, 0], h, w[0])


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
        target policy smoothing; no backward then)."""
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
        """Write dLoss/dparameters into the gradient views, given ``grad_out`` = dLoss/dout
        (rows, act_dim) of the last :meth:`forward`."""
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
        """Write dLoss/dparameters (both critics) into the gradient views, given
        ``grad_q`` = dLoss/dq, shape (2, rows, 1), of the last :meth:`forward`."""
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


def numpy_actor(flat: F32, sizes: tuple[int, ...]) -> Callable[[F32], F32]:
    """NumPy forward of an :class:`Actor` with layer ``sizes`` on its parameters ``flat``.

    ``flat`` (shape ``(n_params,)``, float32) is shared, not copied: the returned function
    ``obs (obs_dim,) -> action (act_dim,)`` follows later in-place changes to it. For acting one
    observation at a time, where NumPy costs less per call than torch."""
    layers = []
    off = 0
    for i, o in itertools.pairwise(sizes):
        layers.append((flat[off : off + i * o].reshape(i, o), flat[off + i * o : off + i * o + o]))
        off += i * o + o
    last = len(layers) - 1

    def act(obs: F32) -> F32:
        h = obs
        for k, (w, b) in enumerate(layers):
            h = h @ w
            h += b
            if k < last:
                np.maximum(h, 0.0, out=h)
        return np.tanh(h, out=h)

    return act


class FlatAdam:
    """Adam on one flat parameter tensor (TensorFlow / PyTorch defaults besides ``lr``).

    Two implementations of the same arithmetic as ``torch.optim.Adam``:

    * ``"fused"``: one fused kernel per step (``torch._fused_adam_``, what
      ``torch.optim.Adam(fused=True)`` calls), where this torch build has it;
    * ``"ops"``: six in-place tensor operations, bias corrections as Python floats.

    Args:
        param: the flat parameters (updated in place), shape (n,).
        lr: learning rate.
        betas: moment decay rates.
        eps: denominator offset (TensorFlow 1's default 1e-8, as PyTorch's).
        mode: "fused" (falls back to "ops" where unavailable) or "ops".

    Attributes:
        grad: the gradient buffer the update reads, shape (n,); fill it before :meth:`step`.
        exp_avg, exp_avg_sq: the moments; step_t: the number of steps taken (0-d float32).
    """

    MODES = ("fused", "ops")

    def __init__(
        self,
        param: Tensor,
        lr: float,
        betas: tuple[float, float] = (0.9, 0.999),
        eps: float = 1e-8,
        mode: str = "fused",
    ) -> None:
        if not lr > 0:
            raise ConfigError(f"lr must be > 0, got {lr}", input="lr")
        if not eps > 0:
            raise ConfigError(f"eps must be > 0, got {eps}", input="eps")
        if not all(0.0 <= b < 1.0 for b in betas):
            raise ConfigError(f"betas must be in [0, 1), got {betas}", input="betas")
        if mode not in self.MODES:
            raise ConfigError(f"mode must be one of {self.MODES}, got {mode!r}", input="mode")
        self.param = param
        self.lr, self.betas, self.eps = float(lr), (float(betas[0]), float(betas[1])), float(eps)
        self.grad = torch.zeros_like(param)
        self.exp_avg = torch.zeros_like(param)
        self.exp_avg_sq = torch.zeros_like(param)
        self.step_t = torch.zeros((), dtype=torch.float32, device=param.device)
        self._t = 0  # the step count as a Python int ("ops": no device sync to read it)
        self._denom = torch.empty_like(param)
        if mode == "fused" and not self._fused_available(param.device):
            mode = "ops"
        self.mode = mode

    def _fused_available(self, device: torch.device) -> bool:
        if not hasattr(torch, "_fused_adam_"):
            return False
        try:  # a dry run on scratch tensors: some builds lack the kernel for some devices
            z = [torch.zeros(2, device=device) for _ in range(4)]
            self._fused_call(z[0], z[1], z[2], z[3], torch.ones((), device=device))
        except (RuntimeError, NotImplementedError):
            return False
        return True

    def _fused_call(self, p: Tensor, g: Tensor, m: Tensor, v: Tensor, s: Tensor) -> None:
        torch._fused_adam_(
            [p],
            [g],
            [m],
            [v],
            [],
            [s],
            lr=self.lr,
            beta1=self.betas[0],
            beta2=self.betas[1],
            weight_decay=0.0,
            eps=self.eps,
            amsgrad=False,
            maximize=False,
        )

    def step(self) -> None:
        """One Adam step with the gradient in :attr:`grad`."""
        b1, b2 = self.betas
        g, m, v = self.grad, self.exp_avg, self.exp_avg_sq
        self.step_t.add_(1.0)
        if self.mode == "fused":
            self._fused_call(self.param, g, m, v, self.step_t)
            return
        m.lerp_(g, 1.0 - b1)
        v.mul_(b2).addcmul_(g, g, value=1.0 - b2)
        self._t += 1
        bc1, bc2 = 1.0 - b1**self._t, 1.0 - b2**self._t
        d = self._denom
        torch.sqrt(v, out=d)
        d.div_(math.sqrt(bc2)).add_(self.eps)
        self.param.addcdiv_(m, d, value=-self.lr / bc1)

    def state_dict(self) -> dict[str, Tensor]:
        """Copies of the moments and the step count (on the CPU)."""
        return {
            "exp_avg": self.exp_avg.detach().cpu().clone(),
            "exp_avg_sq": self.exp_avg_sq.detach().cpu().clone(),
            "step": self.step_t.detach().cpu().clone(),
        }

    def load_state_dict(self, state: dict[str, Tensor]) -> None:
        """Restore :meth:`state_dict` output (shapes are the caller's to check)."""
        self.exp_avg.copy_(state["exp_avg"])
        self.exp_avg_sq.copy_(state["exp_avg_sq"])
        self.step_t.copy_(state["step"])
        self._t = round(float(self.step_t))
