"""Knowledge transfer NN -> SR: the fit requests, a stateless worker, and fidelity metrics.

A request carries everything a fit needs (X, y, seed, engine parameters, warm-start programs
as JSON), so the result is the same whether it runs in line or in a ``spawn`` worker process.
"""

from __future__ import annotations

import multiprocessing
import time
from concurrent.futures import Future, ProcessPoolExecutor
from typing import Any

import numpy as np

from sreinforce.config import Config


def sr_seed(seed: int, episode: int, output: int) -> int:
    """The SR engine seed of fit (episode, output) in a run with master ``seed``."""
    return int(np.random.SeedSequence([seed, episode, output, 7]).generate_state(1)[0] >> 1)


def regressor_params(config: Config, warm: bool) -> dict[str, Any]:
    """Paper-named GP settings for one fit; a warm refit (sr_budget=fast) runs fewer gens."""
    return dict(backend=config.sr_backend, population_size=config.sr_population,
                generations=config.sr_warm_generations if warm else config.sr_generations,
                tournament_size=config.sr_tournament, p_crossover=config.sr_p_crossover,
                p_subtree_mutation=config.sr_p_subtree, p_hoist_mutation=config.sr_p_hoist,
                p_point_mutation=config.sr_p_point,
                parsimony_coefficient=config.sr_parsimony,
                function_set=tuple(config.sr_functions), max_length=config.sr_max_length)


def fit_one(request: dict[str, Any]) -> dict[str, Any]:
    """Worker entry point: one symbolic regression, returned as plain JSON-able data."""
    from sreinforce.symbolic import SymbolicRegressor

    start = time.process_time()
    reg = SymbolicRegressor(**request["params"], random_state=request["seed"],
                            warm_start_programs=request.get("warm"))
    reg.fit(request["X"], request["y"])
    return {"expression": reg.expression_.to_json(),
            "warm": [expr.to_json() for expr, _ in reg.pareto_],
            "seconds": time.process_time() - start}


class Fitter:
    """Runs fit requests in line (``sync``) or in one background ``spawn`` worker."""

    def __init__(self, sync: bool) -> None:
        self.sync = sync
        self._pool: ProcessPoolExecutor | None = None
        self._pending: dict[int, list[Future] | list[dict[str, Any]]] = {}

    def submit(self, episode: int, requests: list[dict[str, Any]]) -> None:
        if self.sync:
            self._pending[episode] = [fit_one(r) for r in requests]
            return
        if self._pool is None:
            self._pool = ProcessPoolExecutor(
                max_workers=1, mp_context=multiprocessing.get_context("spawn"))
        self._pending[episode] = [self._pool.submit(fit_one, r) for r in requests]

    def has(self, episode: int) -> bool:
        return episode in self._pending

    def result(self, episode: int) -> list[dict[str, Any]]:
        """Wait for fit ``episode`` (never 'whatever is ready')."""
        items = self._pending.pop(episode)
        return [item.result() if isinstance(item, Future) else item for item in items]

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


def r2_score(y: np.ndarray, pred: np.ndarray) -> float:
    """Coefficient of determination; non-finite predictions count as failures (-inf)."""
    if not np.isfinite(pred).all():
        return float("-inf")
    ss_res = float(np.sum((y - pred) ** 2))
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    if ss_tot == 0.0:
        return 1.0 if ss_res == 0.0 else 0.0
    return 1.0 - ss_res / ss_tot
