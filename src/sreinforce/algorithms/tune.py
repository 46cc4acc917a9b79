"""Constants tuned on return: CMA-ES (the ``cma`` package) over a formula policy's constants.

The objective is the mean greedy return on a fixed list of env seeds, the same for every
candidate (common random numbers: with a deterministic controller and a seeded env, two
candidates differ only by their constants, not by the episodes drawn). Each constant c is
searched as c0 + s z with s = ``sigma`` x max(|c0|, 0.1) and z from CMA-ES started at 0 with
step 1; the budget is a number of candidate evaluations. The best candidate evaluated is
returned with its return; whether it replaces the fitted constants is decided by the caller
on other seeds (`api.distill_teacher` keeps it only if it also scores higher there).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from sreinforce.algorithms.select import MakePolicy, returns
from sreinforce.symbolic.expression import Call, Const, Expression, Node


def constants(exprs: list[Expression]) -> list[float]:
    """The constants of ``exprs`` in tree order (pre-order, output by output)."""
    out: list[float] = []

    def walk(node: Node) -> None:
        if isinstance(node, Const):
            out.append(node.value)
        elif isinstance(node, Call):
            for arg in node.args:
                walk(arg)

    for e in exprs:
        walk(e.root)
    return out


def with_constants(exprs: list[Expression], values: Sequence[float]) -> list[Expression]:
    """``exprs`` with their constants replaced, in the order of `constants`."""
    it = iter(float(v) for v in values)

    def build(node: Node) -> Node:
        if isinstance(node, Const):
            return Const(next(it))
        if isinstance(node, Call):
            return Call(node.op, tuple(build(a) for a in node.args))
        return node

    return [Expression(build(e.root), e.variable_names) for e in exprs]


def tune_constants(exprs: list[Expression], make_policy: MakePolicy, env: gym.Env,
                   seeds: Sequence[int], evaluations: int = 60, sigma: float = 0.1,
                   seed: int = 0, scale: Sequence[float] | None = None
                   ) -> tuple[list[Expression], dict[str, Any]]:
    """(best formulas found, report with the return before/after on ``seeds``). ``scale``
    replaces the per-constant step sigma x max(|c0|, 0.1) where given (`refine` sets the step
    of a coefficient that starts at 0)."""
    import cma

    start = time.perf_counter()
    c0 = np.array(constants(exprs), dtype=np.float64)
    before = float(returns(env, make_policy(exprs), seeds).mean())
    report: dict[str, Any] = {"constants": int(len(c0)), "seeds": [int(s) for s in seeds],
                              "return_before": before}
    if len(c0) == 0 or evaluations <= 0:
        return exprs, {**report, "return_after": before, "evaluations": 0,
                       "seconds": time.perf_counter() - start}
    steps = sigma * np.maximum(np.abs(c0), 0.1) if scale is None else \
        np.asarray(scale, dtype=np.float64)
    best_values, best_return = c0, before
    dims = max(2, len(c0))  # CMA-ES needs two dimensions: one constant gets an unused second
    es = cma.CMAEvolutionStrategy(np.zeros(dims), 1.0, {
        "seed": int(seed) + 1, "verbose": -9, "maxfevals": int(evaluations)})
    count = 0
    while not es.stop() and count < evaluations:
        zs = es.ask()
        fitness = []
        for z in zs:
            if count >= evaluations:
                break
            values = c0 + steps * np.asarray(z)[: len(c0)]
            r = float(returns(env, make_policy(with_constants(exprs, values)), seeds).mean())
            count += 1
            fitness.append(-r)
            if r > best_return:
                best_values, best_return = values, r
        if len(fitness) == len(zs):
            es.tell(zs, fitness)
    tuned = with_constants(exprs, best_values)
    return tuned, {**report, "return_after": best_return, "evaluations": count,
                   "seconds": time.perf_counter() - start}
