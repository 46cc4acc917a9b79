"""`fit_many`: one symbolic regressor per target column, optionally across processes."""

from __future__ import annotations

import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

from sreinforce.symbolic.regressor import SymbolicRegressor


def _fit_one(X: np.ndarray, y: np.ndarray, seed: int, params: dict[str, Any]) -> SymbolicRegressor:
    reg = SymbolicRegressor(**{**params, "random_state": seed}).fit(X, y)
    reg.engine_ = None
    return reg


def fit_many(
    X: Any,
    Y: Any,
    n_jobs: int = 1,
    seeds: list[int] | None = None,
    **regressor_params: Any,
) -> list[SymbolicRegressor]:
    """Fit column j of Y with seed ``seeds[j]``; the results do not depend on ``n_jobs``.

    ``seeds`` defaults to ``random_state + j`` (random_state defaulting to 0). Workers are
    spawned processes; the returned regressors carry no engine object (``engine_`` is None).
    """
    X = np.asarray(X, dtype=np.float64)
    Y = np.asarray(Y, dtype=np.float64)
    if Y.ndim == 1:
        Y = Y[:, None]
    if Y.ndim != 2:
        raise ValueError(f"Y must be 2-D (n_samples, n_targets), got shape {Y.shape}")
    k = Y.shape[1]
    if seeds is None:
        base = regressor_params.get("random_state")
        seeds = [(0 if base is None else int(base)) + j for j in range(k)]
    if len(seeds) != k:
        raise ValueError(f"got {len(seeds)} seeds for {k} target columns")
    if not isinstance(n_jobs, int) or n_jobs < 1:
        raise ValueError(f"n_jobs must be an integer >= 1, got {n_jobs!r}")
    SymbolicRegressor(**regressor_params)._checked_params()
    jobs = [(X, Y[:, j], int(seeds[j]), regressor_params) for j in range(k)]
    if n_jobs == 1 or k == 1:
        return [_fit_one(*job) for job in jobs]
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=min(n_jobs, k), mp_context=ctx) as pool:
        return list(pool.map(_fit_one, *zip(*jobs, strict=True)))
