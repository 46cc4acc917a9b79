"""Action sampling shared by the neural and symbolic policies (numpy only)."""

from __future__ import annotations

import math

import numpy as np

_SMALL = 32  # below this many actions the draw runs in plain Python (no numpy call overhead)


def sample_categorical(p: np.ndarray, rng: np.random.Generator) -> tuple[int, float]:
    """Inverse-CDF draw from probabilities ``p`` (need not sum exactly to 1).

    a = the number of float64 partial sums c_j <= u * c_{K-1} (capped at K-1), one uniform u per
    draw; the Python loop for small K computes exactly what ``np.cumsum``/``np.searchsorted``
    compute for large K, bit for bit.
    """
    if len(p) > _SMALL:
        c = np.cumsum(p, dtype=np.float64)
        a = min(int(np.searchsorted(c, rng.random() * c[-1], side="right")), len(p) - 1)
        return a, math.log(max(float(p[a]) / c[-1], 1e-300))
    probs = p.tolist()
    sums, total = [], 0.0
    for q in probs:
        total += q
        sums.append(total)
    x = rng.random() * total
    a = 0
    for c in sums:
        if c > x:
            break
        a += 1
    a = min(a, len(probs) - 1)
    return a, math.log(max(probs[a] / total, 1e-300)) if total else math.nan


def sample_gaussian(mean: np.ndarray, std: np.ndarray,
                    rng: np.random.Generator) -> tuple[np.ndarray, float]:
    z = rng.standard_normal(mean.shape[0])
    a = mean + std * z
    return a, float(np.sum(-0.5 * z * z - np.log(std)) - 0.5 * math.log(2 * math.pi) * len(z))
