"""Selection by control: score Pareto-front candidates by the return they earn, not their fit.

One output at a time (the others fixed at the current choice; or, with ``anchor``, driven by the
teacher, as DSP's anchoring: Landajuela et al. 2021 fix the other action dimensions to the
"anchor" policy while one dimension's formula is searched), each of the front's largest
``candidates`` formulas drives ``len(seeds)`` greedy episodes; the chosen one is the smallest
(nodes after folding) whose mean return is within ``tolerance`` x |best| of the best. Every
candidate scored is a row of the equation table (PySR's hall of fame plus a return column):
output, complexity, loss (1 - R2 on the training rows), return, formula.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from sreinforce.algorithms.rollout import clip_action, rollout
from sreinforce.policies.symbolic import SymbolicPolicy
from sreinforce.symbolic.expression import Expression
from sreinforce.symbolic.simplify import fold_constants

MakePolicy = Callable[[list[Expression]], SymbolicPolicy]


def folded(expr: Expression) -> Expression:
    """``expr`` with its constants folded (the tree that is printed and tuned)."""
    return Expression(fold_constants(expr.root), expr.variable_names)


def returns(env: gym.Env, policy: Any, seeds: Sequence[int]) -> np.ndarray:
    """Greedy episode returns on the env seeds ``seeds`` (deterministic: common random numbers
    for every policy scored on the same seeds). A policy with ``act_batch`` and ``make`` (a
    `Teacher`) runs the episodes side by side, one batched call per step."""
    if hasattr(policy, "act_batch"):
        return lockstep_returns(policy.make, policy.act_batch, seeds)
    return np.array([rollout(env, policy, int(s), None, greedy=True).ret for s in seeds])


def lockstep_returns(make: Callable[[], gym.Env], act_batch: Callable[[np.ndarray], Any],
                     seeds: Sequence[int]) -> np.ndarray:
    """The returns of one env per seed stepped together (the same episodes as one by one)."""
    envs = [make() for _ in seeds]
    obs = [e.reset(seed=int(s))[0] for e, s in zip(envs, seeds, strict=True)]
    box = isinstance(envs[0].action_space, gym.spaces.Box) if envs else False
    total = np.zeros(len(envs))
    alive = list(range(len(envs)))
    while alive:
        actions = act_batch(np.stack([obs[i] for i in alive]))
        still = []
        for j, i in enumerate(alive):
            a = actions[j]
            space = envs[i].action_space
            a = clip_action(a, space.low, space.high) if box else int(a)
            obs[i], r, terminated, truncated, _ = envs[i].step(a)
            total[i] += r
            if not (terminated or truncated):
                still.append(i)
        alive = still
    for e in envs:
        e.close()
    return total


class Anchored:
    """Greedy controller: action dimension ``k`` from the formula policy, the others from the
    anchor (a Box `Teacher`)."""

    def __init__(self, formula: SymbolicPolicy, anchor: Any, k: int) -> None:
        self.formula, self.anchor, self.k = formula, anchor, k

    def greedy(self, obs: np.ndarray) -> np.ndarray:
        action = np.array(self.anchor.greedy(obs), dtype=np.float64)
        action[self.k] = np.asarray(self.formula.greedy(obs), dtype=np.float64)[self.k]
        return action


def select_by_return(fronts: list[list[tuple[Expression, dict[str, Any]]]],
                     current: list[Expression], names: list[str], make_policy: MakePolicy,
                     env: gym.Env, seeds: Sequence[int], candidates: int = 16,
                     tolerance: float = 0.02, max_nodes: int = 30, anchor: Any = None
                     ) -> tuple[list[Expression], list[dict[str, Any]],
                                list[tuple[float, int, Expression]]]:
    """(chosen formula per output, equation table rows, the candidates not chosen as
    (return, output, formula), best return first); see the module docstring."""
    chosen = list(current)
    table: list[dict[str, Any]] = []
    for k, front in enumerate(fronts):
        pool = [(folded(e), s) for e, s in front]
        pool = [(e, s) for e, s in pool if e.complexity <= max_nodes][-candidates:]
        if not pool:
            continue
        rows = []
        for expr, score in pool:
            trial = make_policy(chosen[:k] + [expr] + chosen[k + 1:])
            r = returns(env, trial if anchor is None else Anchored(trial, anchor, k), seeds)
            rows.append({"output": names[k], "complexity": expr.complexity,
                         "loss": float(1.0 - score["r2"]), "return": float(r.mean()),
                         "formula": str(expr), "chosen": False, "_expr": expr})
        best = max(row["return"] for row in rows)
        ok = [row for row in rows if row["return"] >= best - tolerance * abs(best)]
        pick = min(ok, key=lambda row: (row["complexity"], -row["return"]))
        pick["chosen"] = True
        chosen[k] = pick["_expr"]
        table += rows
    others = sorted(((row["return"], names.index(row["output"]), row["_expr"])
                     for row in table if not row["chosen"]),
                    key=lambda t: (-t[0], t[2].complexity))
    for row in table:
        row.pop("_expr")
    return chosen, table, others
