"""gplearn backend: the paper's engine, with its programs converted to and from our nodes.

A gplearn program is a flat prefix list of `_Function` objects, feature indices (int) and
constants (float). gplearn's protected operators are exactly the rules in `functions.py`
(``div``, ``inv``, ``log``, ``sqrt``); gplearn has no ``exp``, so ours is registered with
`make_function`, and the two evaluators agree to the last bit.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sreinforce.symbolic._engine import Backend, EngineResult
from sreinforce.symbolic.expression import Call, Const, Node, Var
from sreinforce.symbolic.functions import FUNCTIONS

SUPPORTED = frozenset(FUNCTIONS)


def _functions(function_set: tuple[str, ...]) -> list[Any]:
    from gplearn.functions import make_function

    return [
        make_function(function=FUNCTIONS["exp"].impl, name="exp", arity=1, wrap=False)
        if name == "exp"
        else name
        for name in function_set
    ]


def to_node(program: list[Any]) -> Node:
    """Convert a gplearn prefix program into our nodes."""
    pos = 0

    def build() -> Node:
        nonlocal pos
        item = program[pos]
        pos += 1
        if isinstance(item, (int, np.integer)):
            return Var(int(item))
        if isinstance(item, (float, np.floating)):
            return Const(float(item))
        return Call(item.name, tuple(build() for _ in range(item.arity)))

    return build()


def from_node(node: Node, by_name: dict[str, Any]) -> list[Any]:
    """gplearn prefix program for one of our trees; ValueError if it uses an unavailable op."""
    if isinstance(node, Const):
        return [float(node.value)]
    if isinstance(node, Var):
        return [int(node.index)]
    if node.op not in by_name:
        raise ValueError(f"{node.op} is not in this fit's gplearn function set")
    out = [by_name[node.op]]
    for arg in node.args:
        out += from_node(arg, by_name)
    return out


def fit(
    X: np.ndarray,
    y: np.ndarray,
    params: dict[str, Any],
    seed: int,
    warm: list[Node],
) -> EngineResult:
    """Run gplearn once; gplearn's defaults (MAE metric, init depth 2-6, constants in [-1, 1])."""
    from gplearn._program import _Program
    from gplearn.genetic import SymbolicRegressor as GplearnRegressor
    from sklearn.utils import check_random_state

    generations = params["generations"]
    est = GplearnRegressor(
        population_size=params["population_size"],
        generations=1 if warm else generations,
        tournament_size=params["tournament_size"],
        function_set=_functions(params["function_set"]),
        p_crossover=params["p_crossover"],
        p_subtree_mutation=params["p_subtree_mutation"],
        p_hoist_mutation=params["p_hoist_mutation"],
        p_point_mutation=params["p_point_mutation"],
        parsimony_coefficient=params["parsimony_coefficient"],
        low_memory=True,
        n_jobs=1,
        random_state=seed,
    )
    est.fit(X, y)
    if warm:
        by_name = {f.name: f for f in est._function_set}
        population = est._programs[-1]
        ones = np.ones(len(y))
        seeded = []
        for node in warm:
            try:
                program = from_node(node, by_name)
            except ValueError:
                continue
            prog = _Program(
                function_set=est._function_set,
                arities=est._arities,
                init_depth=est.init_depth,
                init_method=est.init_method,
                n_features=X.shape[1],
                const_range=est.const_range,
                metric=est._metric,
                p_point_replace=est.p_point_replace,
                parsimony_coefficient=est.parsimony_coefficient,
                random_state=check_random_state(seed),
                program=program,
            )
            prog.raw_fitness_ = prog.raw_fitness(X, y, ones)
            prog.fitness_ = prog.fitness()
            seeded.append(prog)
        population[: len(seeded)] = seeded[: len(population)]
        est.set_params(warm_start=True, generations=1 + generations)
        est.fit(X, y)
    evaluations = params["population_size"] * len(est.run_details_["generation"])
    best_by_length: dict[int, tuple[float, Any]] = {}
    for prog in est._programs[-1]:
        fitness = prog.raw_fitness_
        if np.isfinite(fitness) and (
            prog.length_ not in best_by_length or fitness < best_by_length[prog.length_][0]
        ):
            best_by_length[prog.length_] = (fitness, prog.program)
    return EngineResult(
        best=to_node(est._program.program),
        candidates=[to_node(p) for _, (_, p) in sorted(best_by_length.items())],
        engine=est,
        evaluations=evaluations,
        generations=len(est.run_details_["generation"]),
    )


BACKEND = Backend("gplearn", SUPPORTED, fit, linear_scaling=False, trust_best=True,
                  optimizer=False)
