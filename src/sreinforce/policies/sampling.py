"""Action sampling shared by the neural and symbolic policies (numpy only)."""

from __future__ import annotations

import math

import numpy as np


def sample_categorical(p: np.ndarray, rng: np.random.Generator) -> tuple[int, float]:
    """Inverse-CDF draw from probabilities ``p`` (need not sum exactly to 1)."""
    c = np.cumsum(p, dtype=np.float64)
    a = min(int(np.searchsorted(c, rng.random() * c[-1], side="right")), len(p) - 1)
    return a, math.log(max(float(p[a]) / c[-1], 1e-300))


def sample_gaussian(mean: np.ndarray, std: np.ndarray,
                    rng: np.random.Generator) -> tuple[np.ndarray, float]:
    z = rng.standard_normal(mean.shape[0])
    a = mean + std * z
    return a, float(np.sum(-0.5 * z * z - np.log(std)) - 0.5 * math.log(2 * math.pi) * len(z))
