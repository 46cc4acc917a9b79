"""Neural policies: an MLP trunk with a categorical (softmax) or Gaussian head.

Training samples an episode with :class:`NumpyPolicy`, a no-grad numpy copy of the network's
weights taken at the start of the episode, and then recomputes the log-probabilities of the
whole episode in one batched torch forward pass for the update. Gaussian actions are clipped to
the action space's bounds only when sent to the environment; log-probabilities (and so the
gradient) use the unclipped sample.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from sreinforce.policies.sampling import sample_categorical, sample_gaussian

LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0
_TORCH_ACT = {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU}
_TORCH_FN = {"tanh": torch.tanh, "relu": torch.relu, "elu": F.elu}


def _np_act(name: str):
    if name == "tanh":
        return np.tanh
    if name == "relu":
        return lambda x: np.maximum(x, 0)
    return lambda x: np.where(x > 0, x, np.expm1(np.minimum(x, 0)))


def _mlp(sizes: list[int], activation: str) -> nn.Sequential:
    layers: list[nn.Module] = []
    for n_in, n_out in zip(sizes[:-1], sizes[1:], strict=True):
        layers += [nn.Linear(n_in, n_out), _TORCH_ACT[activation]()]
    return nn.Sequential(*layers)


class ValueNet(nn.Module):
    """V(s): the learned baseline of REINFORCE with baseline (``baseline='value'``)."""

    def __init__(self, obs_dim: int, hidden: tuple[int, ...], activation: str) -> None:
        super().__init__()
        self.trunk = _mlp([obs_dim, *hidden], activation)
        self.head = nn.Linear(hidden[-1], 1)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.head(self.trunk(obs)).squeeze(-1)


class PolicyNet(nn.Module):
    """pi_theta(a|s). Discrete: logits over ``n_actions``. Continuous: mean and log-std.

    ``gaussian_head='shared'`` uses one trunk with separate mean and log-std output layers
    (Table 1's footnote); ``'separate'`` gives the std its own trunk (the paper's "two NNs").
    """

    def __init__(self, obs_dim: int, hidden: tuple[int, ...], activation: str, discrete: bool,
                 n_out: int, gaussian_head: str = "shared") -> None:
        super().__init__()
        self.discrete, self.activation = discrete, activation
        sizes = [obs_dim, *hidden]
        self.trunk = _mlp(sizes, activation)
        self.head = nn.Linear(hidden[-1], n_out)
        self.std_trunk: nn.Module | None = None
        self.std_head: nn.Linear | None = None
        if not discrete:
            if gaussian_head == "separate":
                self.std_trunk = _mlp(sizes, activation)
            self.std_head = nn.Linear(hidden[-1], n_out)
        self._trunk_linears = _linears(self.trunk)  # plain lists: not registered twice
        self._std_linears = _linears(self.std_trunk)

    def _run(self, linears: list[nn.Linear], x: torch.Tensor) -> torch.Tensor:
        # the modules' own kernels, called without nn.Module.__call__'s per-module overhead
        act = _TORCH_FN[self.activation]
        for m in linears:
            x = act(F.linear(x, m.weight, m.bias))
        return x

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        """Logits (discrete) or (mean, log_std) (continuous)."""
        h = self._run(self._trunk_linears, obs)
        out = F.linear(h, self.head.weight, self.head.bias)
        if self.discrete:
            return out, None
        h_std = h if self.std_trunk is None else self._run(self._std_linears, obs)
        log_std = F.linear(h_std, self.std_head.weight, self.std_head.bias)
        return out, log_std.clamp(LOG_STD_MIN, LOG_STD_MAX)

    def log_prob(self, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """log pi_theta(a_t|s_t) for a batch, shape (T,)."""
        out, log_std = self(obs)
        if self.discrete:
            return torch.log_softmax(out, dim=-1).gather(1, actions.long().view(-1, 1)).squeeze(1)
        z = (actions - out) / log_std.exp()
        return (-0.5 * z.pow(2) - log_std - 0.5 * math.log(2 * math.pi)).sum(-1)

    def log_prob_for_update(self, obs: torch.Tensor, actions: torch.Tensor
                            ) -> tuple[torch.Tensor, Any]:
        """log pi_theta(a_t|s_t) without a graph, and what :meth:`accumulate_grad` needs.

        Categorical networks keep their activations and get their gradient from
        :meth:`accumulate_grad`'s hand-written backward pass (the aten backward kernels autograd
        itself calls, in its order, so the gradient is the same to the bit: tests/test_policies
        .py); Gaussian ones keep the autograd graph. The categorical path repeats
        :meth:`forward`'s layers and fills every parameter's gradient (``requires_grad`` and
        hooks are not consulted): a subclass that changes ``forward`` must change it too.
        """
        if not self.discrete:
            logp = self.log_prob(obs, actions)
            return logp.detach(), logp
        act = _TORCH_FN[self.activation]
        with torch.no_grad():
            pre, post, h = [], [obs], obs
            for m in self._trunk_linears:
                z = F.linear(h, m.weight, m.bias)
                h = act(z)
                pre.append(z)
                post.append(h)
            lsm = torch.log_softmax(F.linear(h, self.head.weight, self.head.bias), dim=-1)
            index = actions.long().view(-1, 1)
            logp = lsm.gather(1, index).squeeze(1)
        return logp, (pre, post, lsm, index)

    def accumulate_grad(self, cache: Any, dlogp: torch.Tensor) -> None:
        """Add d loss / d theta to the parameters' ``.grad``, given d loss / d log pi (T,)."""
        if isinstance(cache, torch.Tensor):
            cache.backward(dlogp)
            return
        pre, post, lsm, index = cache
        linears = [*self._trunk_linears, self.head]
        with torch.no_grad():
            grad = torch.zeros_like(lsm).scatter_add_(1, index, dlogp.view(-1, 1))
            d = torch._log_softmax_backward_data(grad, lsm, -1, lsm.dtype)
            for i in range(len(linears) - 1, -1, -1):
                m = linears[i]
                _accumulate(m.weight, d.t().mm(post[i]))
                _accumulate(m.bias, d.sum(0))
                if i:
                    d = _act_backward(self.activation, d.mm(m.weight), pre[i - 1], post[i])

    def probs(self, obs: torch.Tensor) -> torch.Tensor:
        """Discrete action probabilities, shape (T, K)."""
        return torch.softmax(self(obs)[0], dim=-1)

    def numpy_policy(self) -> NumpyPolicy:
        return NumpyPolicy(self)


def _accumulate(p: torch.Tensor, grad: torch.Tensor) -> None:
    # what autograd's AccumulateGrad does: keep the tensor if there is no .grad, else add in place
    if p.grad is None:
        p.grad = grad
    else:
        p.grad.add_(grad)


def _act_backward(name: str, grad: torch.Tensor, pre: torch.Tensor, post: torch.Tensor
                  ) -> torch.Tensor:
    """The backward kernel autograd uses for torch.tanh / torch.relu / F.elu."""
    if name == "tanh":
        return torch.ops.aten.tanh_backward(grad, post)
    if name == "relu":
        return torch.ops.aten.threshold_backward(grad, post, 0)
    return torch.ops.aten.elu_backward(grad, 1.0, 1, 1, False, pre)


def _layers(modules: list[nn.Linear]) -> list[tuple[np.ndarray, np.ndarray]]:
    return [(m.weight.detach().numpy().copy(), m.bias.detach().numpy().copy()) for m in modules]


def _linears(seq: nn.Module | None) -> list[nn.Linear]:
    return [] if seq is None else [m for m in seq.modules() if isinstance(m, nn.Linear)]


class NumpyPolicy:
    """A frozen numpy copy of a :class:`PolicyNet` for fast no-grad rollouts (float32)."""

    def __init__(self, net: PolicyNet) -> None:
        self.discrete = net.discrete
        self._act = _np_act(net.activation)
        self.trunk = _layers(net._trunk_linears)
        (self.head,) = _layers([net.head])
        self.std_trunk = _layers(net._std_linears)
        self.std_head = _layers([net.std_head])[0] if net.std_head else None

    def _run(self, layers, x: np.ndarray) -> np.ndarray:
        for w, b in layers:
            x = self._act(w @ x + b)
        return x

    def params(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """Probabilities (discrete) or (mean, std) (continuous) for one observation."""
        x = np.asarray(obs, dtype=np.float32)
        h = self._run(self.trunk, x)
        w, b = self.head
        out = w @ h + b
        if self.discrete:
            e = np.exp(out - max(out.tolist()))  # max() of floats: the same value, no ufunc call
            return e / e.sum(), None
        h_std = h if not self.std_trunk else self._run(self.std_trunk, x)
        w, b = self.std_head
        log_std = np.clip(w @ h_std + b, LOG_STD_MIN, LOG_STD_MAX)
        return out, np.exp(log_std)

    def sample(self, obs: np.ndarray, rng: np.random.Generator) -> tuple[Any, float]:
        """(action, log-prob of that action)."""
        p, std = self.params(obs)
        if self.discrete:
            return sample_categorical(p, rng)
        return sample_gaussian(p.astype(np.float64), std.astype(np.float64), rng)

    def greedy(self, obs: np.ndarray) -> Any:
        p, _ = self.params(obs)
        return int(np.argmax(p)) if self.discrete else p.astype(np.float64)
