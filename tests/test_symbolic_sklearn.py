"""SymbolicRegressor against sklearn's own estimator checks, and the backend protocol."""

import numpy as np
import pytest
from sklearn.exceptions import NotFittedError
from sklearn.utils.estimator_checks import check_estimator

from sreinforce.symbolic import SymbolicRegressor
from sreinforce.symbolic._engine import Backend, EngineResult
from sreinforce.symbolic.backends import BACKENDS
from sreinforce.symbolic.nodes import Call, Const, Var

SKIPPED_ON_PURPOSE = {
    "check_array_api_input": "sklearn runs it only with SCIPY_ARRAY_API=1; the regressor "
                             "converts to numpy float64 (our evaluator is numpy)",
}
EXPECTED_FAILURES = {
    "gplearn": {"check_regressors_train": "needs R2 > 0.5: gplearn at this CI budget (40 x 2) "
                                          "does not get there; it passes at 200 x 5 (26 s here)"},
    "operon": {},
}


@pytest.mark.parametrize("backend", sorted(BACKENDS))
def test_check_estimator_passes(backend):
    budget = {"operon": (200, 10), "gplearn": (40, 2)}[backend]
    results = check_estimator(SymbolicRegressor(backend=backend, population_size=budget[0],
                                                generations=budget[1], tournament_size=5),
                              on_fail=None, on_skip=None,
                              expected_failed_checks=EXPECTED_FAILURES[backend])
    failed = [(r["check_name"], str(r["exception"])[:200]) for r in results
              if r["status"] == "failed"]
    assert failed == []
    skipped = {r["check_name"] for r in results if r["status"] == "skipped"}
    assert skipped <= set(SKIPPED_ON_PURPOSE), skipped
    expected = {r["check_name"] for r in results if r["status"] == "xfail"}
    assert expected == set(EXPECTED_FAILURES[backend])
    assert len(results) >= 50


def test_messages_sklearn_users_know():
    reg = SymbolicRegressor(population_size=20, generations=1, tournament_size=2)
    with pytest.raises(NotFittedError):
        reg.predict(np.zeros((2, 2)))
    with pytest.raises(ValueError, match="Found input variables with inconsistent numbers"):
        reg.fit(np.zeros((5, 2)), np.zeros(4))
    with pytest.raises(ValueError, match="Expected 2D array, got 1D array"):
        reg.fit(np.zeros(5), np.zeros(5))
    with pytest.raises(ValueError, match="minimum of 2 is required"):
        reg.fit(np.zeros((1, 2)), np.zeros(1))
    with pytest.raises(ValueError, match="Input X contains NaN"):
        reg.fit(np.array([[np.nan, 1.0], [0.0, 1.0]]), np.zeros(2))
    X = np.random.default_rng(0).normal(size=(30, 2))
    reg.fit(X, X[:, 0])
    with pytest.raises(ValueError, match="X has 3 features, but SymbolicRegressor is expecting 2"):
        reg.predict(np.zeros((2, 3)))


def _least_squares_line(X, y, params, seed, warm):
    """A whole backend in a few lines: y ~ a + b * x_j for the best single column j."""
    best = None
    for j in range(X.shape[1]):
        b, a = np.polyfit(X[:, j], y, 1)
        err = float(np.mean((a + b * X[:, j] - y) ** 2))
        if best is None or err < best[0]:
            best = (err, Call("add", (Const(float(a)), Call("mul", (Const(float(b)), Var(j))))))
    return EngineResult(best=best[1], candidates=[best[1]], engine=None, evaluations=X.shape[1],
                        generations=1)


def test_a_new_backend_is_one_definition_and_one_registry_entry(monkeypatch):
    line = Backend("line", frozenset({"add", "mul"}), _least_squares_line, linear_scaling=False,
                   trust_best=True, optimizer=False)
    monkeypatch.setitem(BACKENDS, "line", line)
    X = np.random.default_rng(1).normal(size=(50, 3))
    reg = SymbolicRegressor(backend="line", function_set=("add", "mul")).fit(X, 2 - 3 * X[:, 1])
    assert str(reg.expression_) == "2 - 3*s1"
    assert reg.stats_["backend"] == "line"
    with pytest.raises(ValueError, match="not available with backend 'line'"):
        SymbolicRegressor(backend="line", function_set=("add", "cos")).fit(X, X[:, 0])
