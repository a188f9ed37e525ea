"""The TD3 networks of the paper (appendix): an actor and twin critics, 128-64 ReLU, tanh actor.

Each network keeps **all its parameters in one flat tensor** (``net.flat``); the layers'
weights and biases are views into it (:meth:`MLPLayout.views`). A second flat tensor with the
same layout holds the target network, a third the gradients, and :class:`FlatAdam` updates a
network with one fused kernel. The twin critics are **one module with stacked weights**: layer
``l`` has weights of shape ``(2, in, out)`` and biases ``(2, 1, out)``, evaluated with
``torch.baddbmm`` so that both critics cost one set of operations.

Two ways to run a network here: ``forward`` (autograd), plain differentiable torch, what the
reference update in :mod:`reftraj.learners.td3` uses; and :func:`numpy_actor`, the actor's
forward in NumPy on a view of its parameters, for acting on one observation at a time. The
fast engine's hand-written passes of the same arithmetic are in
:mod:`reftraj.learners.engine.passes`.

Initialisation is PyTorch's ``nn.Linear`` default (weights and biases uniform in
``+-1/sqrt(fan_in)``), drawn from a passed ``torch.Generator`` (never the global one).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import torch
from numpy.typing import NDArray
from torch import Tensor, nn

from reftraj.errors import ConfigError

if TYPE_CHECKING:
    from reftraj.learners.td3_config import TD3Config

__all__ = [
    "Actor",
    "FlatAdam",
    "Layers",
    "MLPLayout",
    "TD3Networks",
    "TwinCritic",
    "numpy_actor",
]

Layers = list[tuple[Tensor, Tensor]]
F32 = NDArray[np.float32]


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
        """Number of linear layers."""
        return len(self.sizes) - 1

    @property
    def n_params(self) -> int:
        """Number of parameters (weights and biases of every layer, times the stack size)."""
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

        ``flat`` evaluates other parameters of the same layout (e.g. the target network).
        """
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
        """Both critics' values, shape (2, B, 1).

        For obs (B, obs_dim) and act (B, act_dim) (autograd-capable).
        """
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


def numpy_actor(flat: F32, sizes: tuple[int, ...]) -> Callable[[F32], F32]:
    """NumPy forward of an :class:`Actor` with layer ``sizes`` on its parameters ``flat``.

    ``flat`` (shape ``(n_params,)``, float32) is shared, not copied: the returned function
    ``obs (obs_dim,) -> action (act_dim,)`` follows later in-place changes to it. For acting one
    observation at a time, where NumPy costs less per call than torch.
    """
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

    def step(self, grad: Tensor | None = None) -> None:
        """One Adam step with the gradient ``grad``.

        ``grad`` has shape (n,); the default is :attr:`grad`, which the fast engine's passes fill
        in place.
        """
        b1, b2 = self.betas
        g = self.grad if grad is None else grad
        m, v = self.exp_avg, self.exp_avg_sq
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


@dataclass(frozen=True)
class TD3Networks:
    """What a TD3 update step changes: the online networks, their targets and optimisers.

    Attributes:
        actor: the online :class:`Actor` (its parameters: ``actor.flat``).
        critic: the online :class:`TwinCritic`.
        actor_target: the target actor's flat parameters (the layout of ``actor``).
        critic_target: the target critics' flat parameters.
        actor_opt: Adam on ``actor.flat``.
        critic_opt: Adam on ``critic.flat``.
    """

    actor: Actor
    critic: TwinCritic
    actor_target: Tensor
    critic_target: Tensor
    actor_opt: FlatAdam
    critic_opt: FlatAdam

    @classmethod
    def create(
        cls,
        obs_dim: int,
        act_dim: int,
        config: TD3Config,
        generator: torch.Generator,
        device: torch.device,
    ) -> TD3Networks:
        """Fresh networks for ``config``: online ones initialised from ``generator``.

        The actor first, then the critics, both drawn from ``generator`` on the CPU and moved
        to ``device``; the targets start as copies of the online parameters, the optimisers
        with ``config.actor_lr``, ``config.critic_lr`` and ``config.adam_eps``.
        """
        hidden = config.hidden
        actor = Actor(obs_dim, act_dim, hidden, generator=generator).to(device)
        critic = TwinCritic(obs_dim, act_dim, hidden, generator=generator).to(device)
        return cls(
            actor,
            critic,
            actor.flat.detach().clone(),
            critic.flat.detach().clone(),
            FlatAdam(actor.flat.detach(), config.actor_lr, eps=config.adam_eps),
            FlatAdam(critic.flat.detach(), config.critic_lr, eps=config.adam_eps),
        )
