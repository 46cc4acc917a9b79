"""Adam over one flat buffer: the same arithmetic as ``torch.optim.Adam``, 8 tensor ops a step.

``torch.optim.Adam`` runs its ~8 elementwise ops once per parameter tensor (4 for CartPole's
network, 8 for LunarLander's), and at one small episode per update that per-op overhead is
most of the update's time. :class:`FlatAdam` makes every parameter (and its ``.grad``) a view
into one contiguous buffer and runs the ops once over it. The update rule, default betas, eps
and the ``state_dict`` format are torch's (a checkpoint written by either loads into the
other).

Bit for bit: torch's CPU kernels process a tensor in vector chunks and finish its last
``numel % chunk`` elements with scalar code, which rounds differently where a fused
multiply-add is involved. Parameters whose size is a multiple of 32 (any chunk width up to
AVX-512) are laid out first and the others last, so when the odd-sized ones add up to fewer
than 32 elements (biases of the action heads in every preset) each element meets the same
instruction as under ``torch.optim.Adam`` and the results are identical; otherwise they agree
to float32 rounding.

Not a ``torch.optim.Optimizer`` (torch's lr schedulers do not take it; change
``param_groups[0]["lr"]``), no weight decay or amsgrad, and a parameter without a gradient
counts as a zero gradient (torch's Adam skips it). The parameters are views into the buffer:
anything that swaps their tensors (``p.data = ...``, ``load_state_dict(assign=True)``, a
``deepcopy`` of the network alone) detaches them from it; copy values in place instead
(``load_state_dict`` without ``assign`` does).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import torch

_CHUNK = 32


class FlatAdam:
    """Adam (Kingma & Ba) with torch's defaults; ``param_groups[0]["lr"]`` may be changed."""

    def __init__(self, params: Iterable[torch.nn.Parameter], lr: float,
                 betas: tuple[float, float] = (0.9, 0.999), eps: float = 1e-8) -> None:
        self.params = list(params)
        self.param_groups = [{"lr": float(lr), "betas": tuple(betas), "eps": float(eps),
                              "weight_decay": 0, "amsgrad": False, "maximize": False,
                              "foreach": None, "capturable": False, "differentiable": False,
                              "fused": None, "decoupled_weight_decay": False,
                              "params": list(range(len(self.params)))}]
        n = sum(p.numel() for p in self.params)
        self._flat = torch.zeros(n)
        self._grad = torch.zeros(n)
        self._exp_avg = torch.zeros(n)
        self._exp_avg_sq = torch.zeros(n)
        self._step = 0
        self._slices: list[slice] = [slice(0, 0)] * len(self.params)
        order = sorted(range(len(self.params)), key=lambda i: self.params[i].numel() % _CHUNK != 0)
        offset = 0
        with torch.no_grad():
            for i in order:
                p = self.params[i]
                if p.dtype != torch.float32 or p.device.type != "cpu":
                    raise TypeError("FlatAdam needs float32 CPU parameters")
                s = slice(offset, offset + p.numel())
                self._flat[s].copy_(p.reshape(-1))
                p.data = self._flat[s].view_as(p)
                offset += p.numel()
                self._slices[i] = s
        self._grad_views = [self._grad[s].view_as(p) for s, p in zip(self._slices, self.params,
                                                                        strict=True)]
        self.zero_grad()

    def zero_grad(self) -> None:
        """Zero the flat gradient (and re-attach any ``.grad`` that was set to None)."""
        self._grad.zero_()
        for p, g in zip(self.params, self._grad_views, strict=True):
            if p.grad is not g:
                p.grad = g

    @torch.no_grad()
    def clip_grad_norm(self, max_norm: float) -> torch.Tensor:
        """Scale the flat gradient to global L2 norm <= ``max_norm`` (what
        ``torch.nn.utils.clip_grad_norm_`` does over all parameters); returns the norm before."""
        norm = self._grad.norm()
        self._grad.mul_(torch.clamp(max_norm / (norm + 1e-6), max=1.0))
        return norm

    @torch.no_grad()
    def step(self) -> None:
        group = self.param_groups[0]
        lr, (beta1, beta2), eps = group["lr"], group["betas"], group["eps"]
        for p, g in zip(self.params, self._grad_views, strict=True):
            if p.grad is not g:  # replaced, e.g. by net.zero_grad() (torch sets it to None)
                if p.grad is None:
                    g.zero_()
                else:
                    g.copy_(p.grad)
                p.grad = g
        self._step += 1
        step = float(self._step)
        self._exp_avg.lerp_(self._grad, 1 - beta1)
        self._exp_avg_sq.mul_(beta2).addcmul_(self._grad, self._grad, value=1 - beta2)
        step_size = lr / (1 - beta1**step)
        bias_correction2_sqrt = (1 - beta2**step) ** 0.5
        denom = (self._exp_avg_sq.sqrt() / bias_correction2_sqrt).add_(eps)
        self._flat.addcdiv_(self._exp_avg, denom, value=-step_size)

    # --- torch.optim.Adam's state_dict format ---------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        state: dict[int, dict[str, torch.Tensor]] = {}
        if self._step:
            for i, (s, p) in enumerate(zip(self._slices, self.params, strict=True)):
                state[i] = {"step": torch.tensor(float(self._step)),
                            "exp_avg": self._exp_avg[s].view_as(p).clone(),
                            "exp_avg_sq": self._exp_avg_sq[s].view_as(p).clone()}
        group = dict(self.param_groups[0], betas=tuple(self.param_groups[0]["betas"]))
        return {"state": state, "param_groups": [group]}

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        groups = state_dict["param_groups"]
        if len(groups) != 1 or len(groups[0]["params"]) != len(self.params):
            raise ValueError("optimizer state does not match this network's parameters")
        state = state_dict["state"]
        steps = {float(s["step"]) for s in state.values()}
        if len(steps) > 1:
            raise ValueError("optimizer state has parameters at different steps")
        with torch.no_grad():
            for i, (s, p) in enumerate(zip(self._slices, self.params, strict=True)):
                entry = state.get(i)
                for buf, key in ((self._exp_avg, "exp_avg"), (self._exp_avg_sq, "exp_avg_sq")):
                    if entry is None:
                        buf[s].zero_()
                    elif entry[key].shape != p.shape:
                        raise ValueError("optimizer state does not match this network's "
                                         "parameters")
                    else:
                        buf[s].copy_(entry[key].reshape(-1))
        self._step = int(steps.pop()) if steps else 0
        g = groups[0]
        self.param_groups[0].update(lr=float(g["lr"]), betas=tuple(g["betas"]),
                                    eps=float(g["eps"]))
