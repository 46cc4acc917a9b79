"""Knowledge transfer NN -> SR: the fit requests, a stateless worker, and fidelity metrics.

A request carries everything a fit needs (X, y, seed, engine parameters, warm-start programs
as JSON), so the result is the same whether it runs in line or in a ``spawn`` worker process.
"""

from __future__ import annotations

import os
import pickle
import signal
import subprocess
import sys
import time
import traceback
from typing import Any

import numpy as np

from sreinforce.config import Config


def sr_seed(seed: int, episode: int, output: int) -> int:
    """The SR engine seed of fit (episode, output) in a run with master ``seed``."""
    return int(np.random.SeedSequence([seed, episode, output, 7]).generate_state(1)[0] >> 1)


def regressor_params(config: Config, warm: bool) -> dict[str, Any]:
    """Paper-named GP settings for one fit; a warm refit (sr_budget=fast) runs fewer gens."""
    return dict(backend=config.sr_backend,
                population_size=config.sr_warm_population if warm else config.sr_population,
                generations=config.sr_warm_generations if warm else config.sr_generations,
                tournament_size=config.sr_tournament, p_crossover=config.sr_p_crossover,
                p_subtree_mutation=config.sr_p_subtree, p_hoist_mutation=config.sr_p_hoist,
                p_point_mutation=config.sr_p_point,
                parsimony_coefficient=config.sr_parsimony,
                function_set=tuple(config.sr_functions), max_length=config.sr_max_length,
                polish=config.sr_polish)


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
    """Runs fit requests in line (``sync``) or in one background worker process.

    The worker is a fresh interpreter (``python -m sreinforce.algorithms.distill``), stateless,
    fed pickled requests on stdin; unlike multiprocessing's spawn it never re-imports the
    user's ``__main__``, so scripts without an ``if __name__ == "__main__"`` guard work.
    """

    def __init__(self, sync: bool) -> None:
        self.sync = sync
        self._proc: subprocess.Popen | None = None
        self._pending: dict[int, list[dict[str, Any]] | None] = {}
        self._requests: dict[int, list[dict[str, Any]]] = {}

    def submit(self, episode: int, requests: list[dict[str, Any]]) -> None:
        self._requests[episode] = requests
        if self.sync:
            self._pending[episode] = [fit_one(r) for r in requests]
            return
        self.start()
        pickle.dump(requests, self._proc.stdin, protocol=pickle.HIGHEST_PROTOCOL)
        self._proc.stdin.flush()
        self._pending[episode] = None

    def start(self) -> None:
        """Start the worker now, so its imports overlap with the episodes before the first fit."""
        if not self.sync and self._proc is None:
            self._proc = subprocess.Popen([sys.executable, "-m", "sreinforce.algorithms.distill"],
                                          stdin=subprocess.PIPE, stdout=subprocess.PIPE)

    def has(self, episode: int) -> bool:
        return episode in self._pending

    def result(self, episode: int) -> list[dict[str, Any]]:
        """Wait for fit ``episode`` (never 'whatever is ready'). Fits finish in order."""
        if min(self._pending) != episode:
            raise RuntimeError(f"fit {min(self._pending)} is still pending before {episode}")
        done = self._pending.pop(episode)
        self._requests.pop(episode)
        return done if done is not None else self._read(episode)

    def _read(self, episode: int) -> list[dict[str, Any]]:
        try:
            status, payload = pickle.load(self._proc.stdout)
        except EOFError:
            raise RuntimeError("the SR worker process died; rerun with --sr-sync to see why") \
                from None
        if status != "ok":
            raise RuntimeError(f"SR fit of episode {episode} failed in the worker:\n{payload}")
        return payload

    def pending_requests(self) -> dict[int, list[dict[str, Any]]]:
        """The requests of fits not yet collected. A fit is a pure function of its request,
        so a checkpoint stores these instead of waiting for the results."""
        return dict(self._requests)

    def restore(self, requests: dict[int, list[dict[str, Any]]]) -> None:
        """Submit again the fits a checkpoint had in flight (same requests, same results)."""
        for episode in sorted(requests):
            self.submit(episode, requests[episode])

    def restore_results(self, results: dict[int, list[dict[str, Any]]]) -> None:
        """Fits a checkpoint holds as finished results (the older checkpoint form)."""
        for episode, done in results.items():
            self._pending[episode], self._requests[episode] = done, []

    def close(self) -> None:
        if self._proc is not None:
            self._proc.stdin.close()
            self._proc.wait(timeout=60)
            self._proc = None
        self._pending.clear()
        self._requests.clear()


def _worker_main() -> None:
    """Serve pickled request lists from stdin until EOF; anything printed goes to stderr."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C: the parent checkpoints, then closes us
    out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)
    import pyoperon  # noqa: F401  - pay the imports while the parent trains its first episodes

    import sreinforce.symbolic.regressor  # noqa: F401
    while True:
        try:
            requests = pickle.load(sys.stdin.buffer)
        except EOFError:
            return
        try:
            reply = ("ok", [fit_one(r) for r in requests])
        except Exception:  # report to the parent, which raises
            reply = ("error", traceback.format_exc())
        pickle.dump(reply, out, protocol=pickle.HIGHEST_PROTOCOL)
        out.flush()


def r2_score(y: np.ndarray, pred: np.ndarray) -> float:
    """Coefficient of determination; non-finite predictions count as failures (-inf)."""
    if not np.isfinite(pred).all():
        return float("-inf")
    ss_res = float(np.sum((y - pred) ** 2))
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    if ss_tot == 0.0:
        return 1.0 if ss_res == 0.0 else 0.0
    return 1.0 - ss_res / ss_tot


if __name__ == "__main__":
    _worker_main()
