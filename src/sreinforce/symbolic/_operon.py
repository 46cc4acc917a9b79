"""pyoperon backend: engine trees <-> our nodes, and one seeded, optionally warm-started fit.

Operon stores a tree in postfix order; a node's first operand is the node just before it.
Variable nodes carry a weight (``w * x``). Operon computes in float32 and its ``/`` is
unprotected; `to_node` maps ``/`` onto our protected `div`, so the two agree away from
``|b| <= 0.001``. In pyoperon 0.6.2 the symbol names ``fmin``/``fmax`` of the sklearn wrapper
are swapped with respect to what the nodes compute, so symbols are chosen by the node's own name.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sreinforce.symbolic._engine import Backend, EngineResult
from sreinforce.symbolic.expression import Call, Const, Node, Var

_NAME_TO_OP = {
    "+": "add", "-": "sub", "*": "mul", "/": "div", "cos": "cos", "sin": "sin", "exp": "exp",
    "logabs": "log", "sqrtabs": "sqrt", "fmin": "min", "fmax": "max",
}
_OP_TO_NAME = {
    "add": "+", "sub": "-", "mul": "*", "div": "/", "inv": "/", "cos": "cos", "sin": "sin",
    "exp": "exp", "log": "logabs", "sqrt": "sqrtabs", "min": "fmin", "max": "fmax",
}
SUPPORTED = frozenset(_OP_TO_NAME)
"""Our primitives that have an operon counterpart (`inv` runs as ``div(1, x)``)."""


def _symbol_table() -> dict[str, tuple[str, Any]]:
    """Operon node name -> (sklearn symbol, NodeType), read from the nodes themselves."""
    import pyoperon as op
    from pyoperon.sklearn import _KNOWN_SYMBOLS

    table = {}
    for symbol, node_type in _KNOWN_SYMBOLS.items():
        table[op.Node(node_type).Name] = (symbol, node_type)
    return table


def allowed_symbols(function_set: tuple[str, ...]) -> str:
    table = _symbol_table()
    symbols = {table[_OP_TO_NAME[f]][0] for f in function_set}
    return ",".join(sorted(symbols) + ["constant", "variable"])


def to_node(tree: Any, hash_to_index: dict[int, int]) -> Node:
    """Convert an operon Tree into our nodes, constants at the engine's own (float32) values."""
    nodes = list(tree.Nodes)

    def build(i: int) -> Node:
        n = nodes[i]
        if n.IsConstant:
            return Const(float(n.Value))
        if n.IsVariable:
            var = Var(hash_to_index[n.HashValue])
            w = float(n.Value)
            return var if w == 1.0 else Call("mul", (Const(w), var))
        op = _NAME_TO_OP.get(n.Name)
        if op is None:
            raise ValueError(f"operon node {n.Name!r} has no counterpart in FUNCTIONS")
        args, j = [], i - 1
        for _ in range(n.Arity):
            args.append(build(j))
            j -= nodes[j].Length + 1
        if n.Arity == 1:
            return Call({"sub": "neg", "div": "inv"}.get(op, op), (args[0],))
        acc = args[0]
        for nxt in args[1:]:
            acc = Call(op, (acc, nxt))
        return acc

    return build(len(nodes) - 1)


def from_node(node: Node, index_to_hash: list[int], function_set: frozenset[str]) -> list[Any]:
    """Postfix operon nodes for one of our trees; ValueError if it uses an unavailable op."""
    import pyoperon as op

    table = _symbol_table()

    def variable(i: int, w: float) -> Any:
        n = op.Node.Variable(w)
        n.HashValue = index_to_hash[i]
        return n

    def post(nd: Node) -> list[Any]:
        if isinstance(nd, Const):
            return [op.Node.Constant(nd.value)]
        if isinstance(nd, Var):
            return [variable(nd.index, 1.0)]
        if nd.op == "mul":
            a, b = nd.args
            if isinstance(a, Const) and isinstance(b, Var):
                return [variable(b.index, a.value)]
            if isinstance(b, Const) and isinstance(a, Var):
                return [variable(a.index, b.value)]
        if nd.op not in function_set or nd.op not in SUPPORTED:
            raise ValueError(f"{nd.op} is not in this fit's operon function set")
        if nd.op == "inv":
            return post(nd.args[0]) + [op.Node.Constant(1.0), op.Node.Div()]
        out: list[Any] = []
        for arg in reversed(nd.args):
            out += post(arg)
        return out + [op.Node(table[_OP_TO_NAME[nd.op]][1])]

    return post(node)


def fit(
    X: np.ndarray,
    y: np.ndarray,
    params: dict[str, Any],
    seed: int,
    warm: list[Node],
) -> EngineResult:
    """Run pyoperon once (single objective R2 with linear scaling, one thread)."""
    import pyoperon as op
    from pyoperon.sklearn import SymbolicRegressor as OperonRegressor

    function_set = frozenset(params["function_set"])
    weights = {
        "replacesubtree": params["p_subtree_mutation"],
        "removesubtree": params["p_hoist_mutation"],
        "onepoint": params["p_point_mutation"] / 3,
        "changevar": params["p_point_mutation"] / 3,
        "changefunc": params["p_point_mutation"] / 3,
    }
    weights = {k: v for k, v in weights.items() if v > 0}
    pop = params["population_size"]
    est = OperonRegressor(
        allowed_symbols=allowed_symbols(params["function_set"]),
        population_size=pop,
        pool_size=pop,
        generations=params["generations"],
        tournament_size=params["tournament_size"],
        crossover_probability=params["p_crossover"],
        mutation_probability=sum(weights.values()),
        mutation=weights or None,
        max_length=params["max_length"],
        optimizer_iterations=params["optimizer_iterations"],
        objectives=["r2"],
        max_evaluations=2**62,
        n_threads=1,
        random_state=seed,
    )
    evaluations = 0
    if warm:
        est.set_params(generations=0).fit(X, y)
        evaluations += est.stats_["evaluation_count"]
        hashes = list(est.variables_)
        seeded = []
        for node in warm:
            try:
                nodes = from_node(node, hashes, function_set)
            except ValueError:
                continue
            ind = op.Individual(1)
            ind.Genotype = op.Tree(nodes).UpdateNodes()
            seeded.append(ind)
        individuals = list(est.individuals_)
        individuals[: min(len(seeded), pop)] = seeded[:pop]
        est.individuals_ = individuals
        est.set_params(generations=params["generations"], warm_start=True)
    est.fit(X, y)
    evaluations += est.stats_["evaluation_count"]
    hash_to_index = {h: i for i, h in enumerate(est.variables_)}
    best_by_length: dict[int, tuple[float, Any]] = {}
    for ind in est.individuals_:
        length, fitness = ind.Genotype.Length, ind.GetFitness(0)
        if np.isfinite(fitness) and (
            length not in best_by_length or fitness < best_by_length[length][0]
        ):
            best_by_length[length] = (fitness, ind.Genotype)
    candidates = [to_node(t, hash_to_index) for _, (_, t) in sorted(best_by_length.items())]
    return EngineResult(
        best=to_node(est.model_, hash_to_index),
        candidates=candidates,
        engine=est,
        evaluations=evaluations,
        generations=est.stats_["generations"],
    )


BACKEND = Backend("operon", SUPPORTED, fit, linear_scaling=True, trust_best=False, optimizer=True)
