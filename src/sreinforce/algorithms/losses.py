"""The math of Sections 3-4: rewards-to-go, L_mc, L_is and the importance-sampling diagnostics."""

from __future__ import annotations

import numpy as np
import torch


def returns_to_go(rewards: np.ndarray, gamma: float) -> np.ndarray:
    """G_t = sum_{k=t+1}^{T} gamma^(k-t-1) r_k for t = 0..T-1 (float64)."""
    g = np.empty(len(rewards), dtype=np.float64)
    acc = 0.0
    for t in range(len(rewards) - 1, -1, -1):
        acc = float(rewards[t]) + gamma * acc
        g[t] = acc
    return g


def normalize(g: np.ndarray) -> np.ndarray:
    """Standardise returns within an episode (the ``normalize_returns`` option)."""
    return (g - g.mean()) / (g.std() + 1e-8)


def mc_loss(logp: torch.Tensor, g: torch.Tensor) -> torch.Tensor:
    """L_mc = -sum_t log pi_theta(a_t|s_t) G_t."""
    return -(logp * g).sum()


def mc_loss_grad(logp: torch.Tensor, g: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """L_mc and d L_mc / d log pi_theta(a_t|s_t) = -G_t, the values autograd gives for
    :func:`mc_loss`, without building a graph (``logp`` has none)."""
    return -(logp * g).sum(), -g


def is_weights(logp: torch.Tensor, behavior_logp: torch.Tensor,
               clip: float) -> tuple[torch.Tensor, dict[str, float]]:
    """Per-step ratios pi_theta/pi_sym, computed in log space, optionally clipped.

    The returned tensor has the (clipped) ratio as its value and ``clipped_ratio * grad log
    pi_theta`` as its gradient, so ``-(w * G).sum()`` is L_is with the gradient of the paper's
    estimator (eq. 13) and, where clipped, the truncated-IS gradient. ``clip = 0`` disables it.
    """
    log_ratio = logp.detach() - behavior_logp
    ratio = torch.exp(log_ratio.clamp(max=80.0))
    clipped = ratio.clamp(max=clip) if clip > 0 else ratio
    w = clipped * torch.exp(logp - logp.detach())
    r = ratio.double()
    ess = float(r.sum() ** 2 / (r.pow(2).sum() + 1e-300)) / max(len(r), 1)
    stats = {"is_ratio_mean": float(r.mean()), "is_ratio_max": float(r.max()),
             "is_ess": ess,
             "is_clip_frac": float((ratio > clip).double().mean()) if clip > 0 else 0.0}
    return w, stats


def is_loss(logp: torch.Tensor, behavior_logp: torch.Tensor, g: torch.Tensor,
            clip: float) -> tuple[torch.Tensor, dict[str, float]]:
    """L_is = -sum_t (pi_theta(a_t|s_t) / pi_sym(a_t|s_t)) G_t; gradient through pi_theta only."""
    w, stats = is_weights(logp, behavior_logp, clip)
    return -(w * g).sum(), stats


def is_loss_grad(logp: torch.Tensor, behavior_logp: torch.Tensor, g: torch.Tensor, clip: float
                 ) -> tuple[torch.Tensor, torch.Tensor, dict[str, float]]:
    """L_is, d L_is / d log pi_theta = -G_t * min(ratio, clip), and the IS statistics: what
    autograd gives for :func:`is_loss`, bit for bit, without a graph."""
    w, stats = is_weights(logp, behavior_logp, clip)  # no graph: w is the clipped ratio
    return -(w * g).sum(), (-g) * w, stats
