"""`SymbolicRegressor`: one sklearn-style interface over pyoperon and gplearn.

Hyperparameters carry the paper's names (Appendix A, Table 1); docs/symbolic.md maps each onto
the engines. Whatever the engine, the result is an `Expression` evaluated by our own evaluator,
and a Pareto front (complexity vs training MSE) computed by this layer from the engine's final
population.
"""

from __future__ import annotations

import time
from numbers import Integral, Real
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.utils.validation import check_is_fitted, validate_data

from sreinforce.symbolic.backends import BACKENDS
from sreinforce.symbolic.expression import Call, Const, Expression, Node, default_names
from sreinforce.symbolic.functions import FUNCTIONS, check_function_set


def scores(expr: Expression, X: np.ndarray, y: np.ndarray) -> dict[str, Any]:
    """Complexity, MSE and R2 of ``expr`` on (X, y), by our evaluator."""
    pred = expr.evaluate(X)
    mse = float(np.mean((pred - y) ** 2)) if np.all(np.isfinite(pred)) else float("inf")
    var = float(np.var(y))
    r2 = 1.0 - mse / var if var > 0 else (1.0 if mse == 0 else float("-inf"))
    return {"complexity": expr.complexity, "mse": mse, "r2": r2}


def _constants(node: Node) -> list[float]:
    if isinstance(node, Const):
        return [node.value]
    if isinstance(node, Call):
        return [v for a in node.args for v in _constants(a)]
    return []


def _param_source(node: Node, counter: list[int]) -> str:
    """Numpy source of ``node`` with its constants read from a vector ``c``, in pre-order."""
    if isinstance(node, Const):
        counter[0] += 1
        return f"c[{counter[0] - 1}]"
    if isinstance(node, Call):
        return f"_{node.op}({', '.join(_param_source(a, counter) for a in node.args)})"
    return f"X[:, {node.index}]"


def _with_constants(node: Node, values: list[float]) -> Node:
    """``node`` with its constants replaced, in pre-order, by ``values`` (consumed)."""
    if isinstance(node, Const):
        return Const(float(values.pop(0)))
    if isinstance(node, Call):
        return Call(node.op, tuple(_with_constants(a, values) for a in node.args))
    return node


def polish_constants(expr: Expression, X: np.ndarray, y: np.ndarray,
                     max_nfev: int = 10) -> Expression:
    """Refit the constants of ``expr`` by least squares (scipy, trust-region reflective),
    keeping its structure; returns ``expr`` itself if that does not lower the MSE."""
    from scipy.optimize import least_squares

    x0 = np.array(_constants(expr.root), dtype=np.float64)
    if x0.size == 0:
        return expr
    namespace: dict[str, Any] = {f"_{name}": p.impl for name, p in FUNCTIONS.items()}
    exec(f"def f(c, X):\n    return {_param_source(expr.root, [0])}\n", namespace)  # noqa: S102
    f = namespace["f"]

    def residuals(C: np.ndarray) -> np.ndarray:
        """Residuals for a batch of constant vectors C (k, n) in one call: (k, rows)."""
        with np.errstate(all="ignore"):
            r = np.broadcast_to(f([C[:, i:i + 1] for i in range(C.shape[1])], X),
                                (C.shape[0], len(y))) - y
        return np.where(np.isfinite(r), r, 1e6)

    def jac(c: np.ndarray) -> np.ndarray:
        """Forward differences, all constants perturbed in one batched evaluation."""
        h = np.sqrt(np.finfo(float).eps) * np.maximum(1.0, np.abs(c))
        R = residuals(np.vstack([c, c + np.diag(h)]))
        return ((R[1:] - R[0]) / h[:, None]).T

    try:
        sol = least_squares(lambda c: residuals(c[None, :])[0], x0, jac=jac, method="trf",
                            max_nfev=max_nfev)
    except (ValueError, FloatingPointError):
        return expr
    if not np.all(np.isfinite(sol.x)):
        return expr
    out = Expression(_with_constants(expr.root, list(sol.x)), expr.variable_names)
    return out if scores(out, X, y)["mse"] < scores(expr, X, y)["mse"] else expr


def pareto_front(
    entries: list[tuple[Expression, dict[str, Any]]],
) -> list[tuple[Expression, dict[str, Any]]]:
    """Entries not beaten by a simpler-or-equal one with lower MSE, sorted by complexity."""
    front: list[tuple[Expression, dict[str, Any]]] = []
    best = float("inf")
    ordered = sorted(entries, key=lambda e: (e[1]["complexity"], e[1]["mse"], str(e[0])))
    for expr, score in ordered:
        if score["mse"] < best * (1.0 - 1e-9):
            front.append((expr, score))
            best = score["mse"]
    return front


def _linear_fold(raw: Node, X: np.ndarray, y: np.ndarray, names: list[str]) -> Node:
    """``offset + scale * raw`` with least squares in float64 (operon's linear scaling)."""
    pred = Expression(raw, names).evaluate(X)
    if not np.all(np.isfinite(pred)):
        return raw
    var = float(np.var(pred))
    scale = float(np.cov(pred, y, bias=True)[0, 1] / var) if var > 0 else 0.0
    offset = float(np.mean(y) - scale * np.mean(pred))
    node = raw if scale == 1.0 else Call("mul", (Const(scale), raw))
    return node if offset == 0.0 else Call("add", (Const(offset), node))


def _strip_scaling(node: Node) -> Node:
    """Drop an outer ``c + ...`` and ``c * ...``: operon refits them, seeds must not nest them."""
    if isinstance(node, Call) and node.op == "add" and isinstance(node.args[0], Const):
        node = node.args[1]
    if isinstance(node, Call) and node.op == "mul" and isinstance(node.args[0], Const):
        node = node.args[1]
    return node


class SymbolicRegressor(RegressorMixin, BaseEstimator):
    """Genetic-programming symbolic regression with the paper's hyperparameter names.

    ``backend="operon"`` (pyoperon, default, fast) or ``"gplearn"`` (the paper's engine).
    ``warm_start_programs``: Expression JSON dicts (or Expressions) placed in the initial
    population, e.g. the previous fit's Pareto front when refitting on similar data.
    After `fit`: ``expression_``, ``pareto_``, ``stats_``, ``engine_`` (the engine's estimator,
    not pickled) and ``n_features_in_``.
    """

    def __init__(
        self,
        backend: str = "operon",
        population_size: int = 2000,
        generations: int = 20,
        tournament_size: int = 20,
        p_crossover: float = 0.7,
        p_subtree_mutation: float = 0.1,
        p_hoist_mutation: float = 0.05,
        p_point_mutation: float = 0.1,
        parsimony_coefficient: float = 0.001,
        function_set: tuple[str, ...] = ("add", "sub", "mul", "div", "inv", "cos"),
        max_length: int = 30,
        optimizer_iterations: int = 0,
        polish: bool = False,
        random_state: int | None = 0,
        variable_names: list[str] | None = None,
        warm_start_programs: list[dict[str, Any]] | None = None,
    ) -> None:
        self.backend = backend
        self.population_size = population_size
        self.generations = generations
        self.tournament_size = tournament_size
        self.p_crossover = p_crossover
        self.p_subtree_mutation = p_subtree_mutation
        self.p_hoist_mutation = p_hoist_mutation
        self.p_point_mutation = p_point_mutation
        self.parsimony_coefficient = parsimony_coefficient
        self.function_set = function_set
        self.max_length = max_length
        self.optimizer_iterations = optimizer_iterations
        self.polish = polish
        self.random_state = random_state
        self.variable_names = variable_names
        self.warm_start_programs = warm_start_programs

    # ------------------------------------------------------------------ validation
    def check_params(self) -> dict[str, Any]:
        """Validate every hyperparameter (ValueError naming the bad one) without fitting."""
        return self._checked_params()

    def _checked_params(self) -> dict[str, Any]:
        if self.backend not in BACKENDS:
            raise ValueError(f"unknown backend {self.backend!r}; valid: {', '.join(BACKENDS)}")
        backend = BACKENDS[self.backend]
        p = self.get_params()
        for name, low in (("population_size", 2), ("generations", 1), ("tournament_size", 1),
                          ("max_length", 3), ("optimizer_iterations", 0)):
            v = p[name]
            if not isinstance(v, Integral) or isinstance(v, bool) or v < low:
                raise ValueError(f"{name} must be an integer >= {low}, got {v!r}")
        if self.tournament_size > self.population_size:
            raise ValueError(
                f"tournament_size={self.tournament_size} exceeds "
                f"population_size={self.population_size}"
            )
        probs = ("p_crossover", "p_subtree_mutation", "p_hoist_mutation", "p_point_mutation")
        for name in probs:
            v = p[name]
            if not isinstance(v, Real) or not 0.0 <= v <= 1.0:
                raise ValueError(f"{name} must be a probability in [0, 1], got {v!r}")
        total = sum(p[n] for n in probs)
        if total > 1.0 + 1e-12:
            raise ValueError(f"p_crossover + the three mutation probabilities = {total} > 1")
        c = self.parsimony_coefficient
        if not isinstance(c, Real) or not np.isfinite(c) or c < 0:
            raise ValueError(f"parsimony_coefficient must be a finite number >= 0, got {c!r}")
        functions = check_function_set(self.function_set)
        missing = [f for f in functions if f not in backend.supported]
        if missing:
            raise ValueError(
                f"function(s) {', '.join(missing)} not available with backend {self.backend!r}; "
                f"available: {', '.join(sorted(backend.supported))}"
            )
        if self.optimizer_iterations and not backend.optimizer:
            raise ValueError(f"optimizer_iterations > 0 is not available with backend "
                             f"{self.backend!r}")
        rs = self.random_state
        if rs is not None and (not isinstance(rs, Integral) or isinstance(rs, bool) or rs < 0):
            raise ValueError(f"random_state must be None or an integer >= 0, got {rs!r}")
        p["function_set"] = functions
        return p

    def _names(self, d: int) -> list[str]:
        if self.variable_names is None:
            return default_names(d)
        names = [str(n) for n in self.variable_names]
        if len(names) != d:
            raise ValueError(f"variable_names has {len(names)} names but X has {d} columns")
        if len(set(names)) != d:
            raise ValueError(f"variable_names must be unique, got {names}")
        return names

    def _warm(self, d: int) -> list[Expression]:
        out = []
        for item in self.warm_start_programs or []:
            expr = item if isinstance(item, Expression) else Expression.from_json(item)
            if expr.n_features != d:
                raise ValueError(
                    f"warm-start program {expr} has {expr.n_features} inputs, X has {d} columns"
                )
            out.append(expr)
        return out

    # ------------------------------------------------------------------ fit / predict
    def fit(self, X: Any, y: Any) -> SymbolicRegressor:
        """Evolve formulas for y ~ f(X); returns self. X and y are checked the sklearn way
        (2-D numeric X, finite, same length, at least 2 samples, no sparse input)."""
        params = self._checked_params()
        X, y = validate_data(self, X, y, dtype=np.float64, y_numeric=True, order="C",
                             ensure_min_samples=2)
        # writable C copies: pyoperon evaluates a read-only array in float32 and then fails
        X, y = (np.require(a, np.float64, ["C", "W", "O"]) for a in (X, y))
        backend = BACKENDS[self.backend]
        names = self._names(X.shape[1])
        warm = self._warm(X.shape[1])
        seed = (
            int(self.random_state)
            if self.random_state is not None
            else int(np.random.SeedSequence().entropy % 2**32)
        )
        start = time.perf_counter()
        if np.ptp(y) == 0:
            const = Expression(Const(float(y[0])), names)
            self._finish([(const, scores(const, X, y))], const, None, 0, 0, seed, start)
            return self
        if backend.linear_scaling:
            result = backend.fit(X, y, params, seed, [_strip_scaling(e.root) for e in warm])
            raw = [Expression(_linear_fold(c, X, y, names), names) for c in result.candidates]
        else:
            result = backend.fit(X, y, params, seed, [e.root for e in warm])
            raw = [Expression(c, names) for c in result.candidates]
        best = Expression(result.best, names)
        pool = {e.to_json()["infix"] + repr(e.root): e for e in [best, *raw, *warm]}
        entries = [(e, scores(e, X, y)) for e in pool.values()]
        front = pareto_front(entries)
        if self.polish:
            polished = [polish_constants(e, X, y) for e, _ in front]
            front = pareto_front(entries + [(e, scores(e, X, y)) for e in polished])
        if backend.trust_best and not warm:
            chosen = best
        else:
            chosen = min(
                front,
                key=lambda e: (1.0 - e[1]["r2"]) + self.parsimony_coefficient * e[1]["complexity"],
            )[0]
        self._finish(front, chosen, result.engine, result.evaluations, result.generations,
                     seed, start)
        return self

    def _finish(self, front: list[tuple[Expression, dict[str, Any]]], chosen: Expression,
                engine: Any, evaluations: int, generations: int, seed: int,
                start: float) -> None:
        self.pareto_ = front
        self.expression_ = chosen
        self.engine_ = engine
        self.stats_ = {
            "backend": self.backend,
            "seed": seed,
            "evaluations": int(evaluations),
            "generations": int(generations),
            "fit_time_s": time.perf_counter() - start,
        }

    def predict(self, X: Any) -> np.ndarray:
        """``expression_`` evaluated by our evaluator, float64 of shape (n,)."""
        check_is_fitted(self, "expression_")
        X = validate_data(self, X, dtype=np.float64, reset=False)
        return np.asarray(self.expression_.evaluate(X), dtype=np.float64)

    def select(self, complexity: int) -> Expression:
        """The Pareto-front expression with the largest complexity <= ``complexity``."""
        check_is_fitted(self, "expression_")
        fitting = [e for e, s in self.pareto_ if s["complexity"] <= complexity]
        if not fitting:
            simplest = self.pareto_[0][1]["complexity"]
            raise ValueError(f"no expression of complexity <= {complexity}; simplest is {simplest}")
        return fitting[-1]

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state.pop("engine_", None)
        return state
